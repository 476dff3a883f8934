"""The per-cell result cache that lets an interrupted leaderboard run resume.

Each finished cell is one JSON file ``<cache>/<key>.json``, written atomically (a run killed
with ``kill -9`` leaves either the whole file or none). The key hashes everything the result
depends on: the cell's definition (env, agent, dataset, seed, env kwargs, plugins), the package
version, and a fingerprint of the code and data that produce the numbers (the sources and data
files of ``medrob_gym`` with its ``baselines`` (the trained agents included) and ``configs``,
and the plugin modules). Editing an env or an agent therefore invalidates its cells; editing the
report or the gate does not.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
import json
from pathlib import Path
from typing import Any

from medrob_gym.io import atomic_write_json
from medrob_gym.leaderboard.grid import Cell

__all__ = ["CellCache", "cell_key", "code_fingerprint"]

#: the packages whose files determine the numbers (``medrob_gym.baselines`` and
#: ``medrob_gym.configs`` live in the repository's ``baselines/`` and ``configs/`` folders)
_PACKAGES = ("medrob_gym", "medrob_gym.baselines", "medrob_gym.configs")
#: files (as package paths, ``medrob_gym/...``) that do not change any number
_NOT_IN_FINGERPRINT = (
    "medrob_gym/leaderboard/backends.py",
    "medrob_gym/leaderboard/cache.py",
    "medrob_gym/leaderboard/gate.py",
    "medrob_gym/leaderboard/report.py",
    "medrob_gym/leaderboard/expected.json",
    "medrob_gym/commands",
    "medrob_gym/bench",
)


def _package_root(name: str) -> Path:
    spec = importlib.util.find_spec(name)
    if spec is None or spec.origin is None:  # pragma: no cover - the packages are installed
        raise RuntimeError(f"cannot locate package {name}")
    return Path(spec.origin).parent


def _hash_tree(h: Any, root: Path, prefix: str, skip: tuple[Path, ...]) -> None:
    for path in sorted(root.rglob("*")):
        rel = f"{prefix}/{path.relative_to(root).as_posix()}"
        if (
            not path.is_file()
            or any(path.is_relative_to(s) for s in skip)
            or "__pycache__" in path.parts
            or path.suffix in (".pyc", ".pyo")
            or any(rel == x or rel.startswith(x + "/") for x in _NOT_IN_FINGERPRINT)
        ):
            continue
        h.update(rel.encode())
        h.update(b"\0")
        h.update(path.read_bytes())


@functools.cache
def code_fingerprint() -> str:
    """A hash of the code and data files that determine a cell's numbers."""
    h = hashlib.sha256()
    roots = {name: _package_root(name) for name in _PACKAGES}
    for name, root in roots.items():
        # files are named by their package path, so a checkout and a wheel hash the same; a
        # subpackage inside the installed medrob_gym/ folder is hashed once, under its own name
        inner = tuple(r for n, r in roots.items() if n.startswith(name + "."))
        _hash_tree(h, root, name.replace(".", "/"), inner)
    return h.hexdigest()[:16]


@functools.cache
def _module_hash(module: str) -> str:
    spec = importlib.util.find_spec(module)
    if spec is None or spec.origin is None or not Path(spec.origin).is_file():
        return ""
    return hashlib.sha256(Path(spec.origin).read_bytes()).hexdigest()[:16]


def cell_key(cell: Cell) -> str:
    """The cache key of ``cell`` (hex)."""
    from medrob_gym import __version__

    payload = {
        "cell": cell.as_dict(),
        "version": __version__,
        "code": code_fingerprint(),
        "plugins": {m: _module_hash(m) for m in cell.imports},
    }
    blob = json.dumps(payload, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()[:24]


class CellCache:
    """Cell results on disk; ``folder=None`` disables caching (every get misses)."""

    def __init__(self, folder: str | Path | None) -> None:
        self.folder = None if folder is None else Path(folder)

    def path(self, cell: Cell) -> Path | None:
        return None if self.folder is None else self.folder / f"{cell_key(cell)}.json"

    def get(self, cell: Cell) -> dict[str, Any] | None:
        """The cached result of ``cell``, or None (missing, unreadable or for another cell)."""
        path = self.path(cell)
        if path is None or not path.is_file():
            return None
        try:
            result: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None
        if result.get("cell") != cell.as_dict() or "error" in result:
            return None
        return result

    def prune(self, keep: set[str] | frozenset[str] = frozenset()) -> int:
        """Delete the cached results made by other code than this one (never read again).

        ``keep``: file stems to keep whatever their code. Returns the number of deleted files.
        """
        if self.folder is None or not self.folder.is_dir():
            return 0
        current, deleted = code_fingerprint(), 0
        for path in self.folder.glob("*.json"):
            if path.stem in keep:
                continue
            try:
                stale = json.loads(path.read_text(encoding="utf-8")).get("code") != current
            except (OSError, ValueError):
                stale = True
            if stale:
                path.unlink(missing_ok=True)
                deleted += 1
        return deleted

    def put(self, cell: Cell, result: dict[str, Any]) -> None:
        path = self.path(cell)
        if path is not None and "error" not in result:
            atomic_write_json(path, result, indent=0)
