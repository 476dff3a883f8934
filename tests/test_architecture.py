"""The layers of docs/architecture.md, enforced on the import graph of the whole package.

The graph is read from the source (``ast``) of every module of the installed layout: the
``medrob_gym/`` folder plus ``baselines/`` (``medrob_gym.baselines``) and ``configs/``
(``medrob_gym.configs``). Imports inside functions count as much as module-level ones: a lazy
import of the harness from the library is still an import of the harness.
"""

from __future__ import annotations

import ast
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import medrob_gym

ROOT = Path(__file__).resolve().parents[1]

#: package folder -> import name (pyproject's package-dir mapping)
FOLDERS: dict[str, str] = {
    "medrob_gym": "medrob_gym",
    "baselines": "medrob_gym.baselines",
    "configs": "medrob_gym.configs",
}

#: layer -> rank; a module may import only modules of its own rank or lower
RANK = {"core": 0, "library": 1, "agents": 2, "harness": 3}

#: module prefix -> layer (the longest matching prefix wins)
LAYERS: dict[str, str] = {
    "medrob_gym.errors": "core",
    "medrob_gym.io": "core",
    "medrob_gym._validation": "core",
    "medrob_gym.typing": "core",
    "medrob_gym.numpy_kernels": "core",
    "medrob_gym": "library",  # the package's __init__: registers the envs
    "medrob_gym.envs": "library",
    "medrob_gym.signals": "library",
    "medrob_gym.models": "library",
    "medrob_gym.predictors": "library",
    "medrob_gym.teleop": "library",
    "medrob_gym.pid": "library",
    "medrob_gym.baselines": "agents",
    "medrob_gym.configs": "harness",
    "medrob_gym.leaderboard": "harness",
    "medrob_gym.rl": "harness",
    "medrob_gym.bench": "harness",
    "medrob_gym.commands": "harness",
    "medrob_gym.cli": "harness",
    "medrob_gym.__main__": "harness",
}


def _modules() -> dict[str, Path]:
    found: dict[str, Path] = {}
    for folder, name in FOLDERS.items():
        for path in sorted((ROOT / folder).rglob("*.py")):
            parts = list(path.relative_to(ROOT / folder).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            found[".".join([name, *parts])] = path
    return found


MODULES = _modules()


def _layer(module: str) -> str | None:
    best = max(
        (p for p in LAYERS if module == p or module.startswith(p + ".")), key=len, default=None
    )
    return None if best is None else LAYERS[best]


def _imports(module: str, path: Path) -> set[str]:
    """The medrob_gym modules that ``module`` imports (anywhere in the file)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    is_pkg = path.name == "__init__.py"
    out: set[str] = set()
    for node in ast.walk(tree):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                pkg = module.split(".") if is_pkg else module.split(".")[:-1]
                pkg = pkg[: len(pkg) - (node.level - 1)]
                base = ".".join([*pkg, base] if base else pkg)
            names = [base] + [f"{base}.{a.name}" for a in node.names]
        for n in names:
            # the longest prefix that is a module of ours (``from x import name`` names a
            # module only when x.name is one)
            while n and n not in MODULES:
                n = n.rpartition(".")[0]
            if n and n != module:
                out.add(n)
    return out


GRAPH = {m: _imports(m, p) for m, p in MODULES.items()}


def test_the_graph_sees_the_known_imports() -> None:
    # the reader itself: a known edge of each kind (absolute, lazy, from-package import)
    assert "medrob_gym.envs" in GRAPH["medrob_gym"]
    assert "medrob_gym.baselines.registry" in GRAPH["medrob_gym.leaderboard.grid"]
    assert "medrob_gym.predictors" in GRAPH["medrob_gym.baselines.tracking"]
    assert len(MODULES) > 60


def test_every_module_belongs_to_a_layer() -> None:
    unplaced = [m for m in MODULES if _layer(m) is None]
    assert not unplaced, f"add these to LAYERS and docs/architecture.md: {unplaced}"


def test_no_module_imports_a_higher_layer() -> None:
    bad = []
    for module, deps in GRAPH.items():
        mine = RANK[_layer(module)]  # type: ignore[index]
        for dep in sorted(deps):
            theirs = RANK[_layer(dep)]  # type: ignore[index]
            if theirs > mine:
                bad.append(f"{module} ({_layer(module)}) imports {dep} ({_layer(dep)})")
    assert not bad, "\n".join(bad)


def _unit(module: str) -> str:
    """The package a module belongs to, for the cycle check (``medrob_gym.envs``, ...)."""
    parts = module.split(".")
    return ".".join(parts[:2]) if len(parts) > 1 else module


def test_no_import_cycles_between_modules_or_packages() -> None:
    import graphlib

    for name, graph in (
        ("modules", GRAPH),
        (
            "packages",
            {
                _unit(m): {_unit(d) for d in deps if _unit(d) != _unit(m)}
                for m, deps in GRAPH.items()
            },
        ),
    ):
        merged: dict[str, set[str]] = {}
        for k, v in graph.items():
            merged.setdefault(k, set()).update(v - {"medrob_gym"})
        try:
            tuple(graphlib.TopologicalSorter(merged).static_order())
        except graphlib.CycleError as exc:
            pytest.fail(f"import cycle between {name}: {' -> '.join(exc.args[1])}")


def test_a_wheel_installs_one_top_level_package() -> None:
    import tomllib

    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["tool"]["setuptools"]
    listed = set(cfg["packages"])
    folders = {m for m, p in MODULES.items() if p.name == "__init__.py"}
    # data folders (no __init__.py) are listed too, each with its package-data patterns, so
    # that setuptools does not warn "Package would be ignored"; they hold no Python code
    data = {name for name in listed if name not in folders}
    for name in sorted(data):
        folder = ROOT.joinpath(*name.split("."))
        assert folder.is_dir(), f"pyproject lists {name}, but {folder} is no folder"
        assert not list(folder.glob("*.py")), f"{name} holds code: it needs an __init__.py"
        patterns = cfg["package-data"].get(name, [])
        assert patterns and all(list(folder.glob(g)) for g in patterns), (name, patterns)
    assert folders <= listed, f"pyproject's packages list is stale: {sorted(folders - listed)}"
    data_folders = {  # every folder of package data under a listed package is listed
        ".".join(d.relative_to(ROOT).parts)
        for d in (ROOT / "medrob_gym").rglob("*")
        if d.is_dir()
        and d.name != "__pycache__"
        and not (d / "__init__.py").exists()
        and any(f.is_file() for f in d.iterdir())
    }
    assert data_folders == data, f"data folders not listed: {sorted(data_folders ^ data)}"
    assert {p.split(".")[0] for p in listed} == {"medrob_gym"}
    assert cfg["package-dir"] == {v: k for k, v in FOLDERS.items() if k != v}


def test_the_library_loads_neither_torch_nor_sb3() -> None:
    code = textwrap.dedent(
        """
        import sys, gymnasium as gym, numpy as np
        import medrob_gym
        for env_id in medrob_gym.ENV_IDS:
            env = gym.make(env_id)
            env.reset(seed=0)
            env.step(env.action_space.sample())
            env.close()
        heavy = sorted(m for m in ("torch", "stable_baselines3") if m in sys.modules)
        print("loaded:", heavy)
        """
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=300
    ).stdout
    assert out.strip().endswith("loaded: []"), out
    assert medrob_gym.ENV_IDS  # the ids the subprocess made


def test_array_aliases_are_defined_once() -> None:
    import re

    alias = re.compile(r"^\w+(: TypeAlias)? = (npt\.)?NDArray\[", re.M)
    own = [
        m for m, p in MODULES.items() if m != "medrob_gym.typing" and alias.search(p.read_text())
    ]
    assert not own, f"import the aliases from medrob_gym.typing instead: {own}"


def test_one_docstring_style() -> None:
    import re

    # Google style (``Args:``, ``Returns:``, ``Raises:``); numpy-style sections and Sphinx
    # ``:param x:`` fields are the other styles that creep in
    other = re.compile(r"^\s*(Parameters|Returns|Raises|Attributes)\n\s*-{3,}$|:param \w+:", re.M)
    mixed = [m for m, p in MODULES.items() if other.search(p.read_text(encoding="utf-8"))]
    assert not mixed, f"use Google-style sections (Args:, Returns:) in {mixed}"
