"""constraints.txt, the exact stack `make` installs, stays consistent with pyproject.toml.

The CI gate compares scores to 1e-6, so the checkout's venv is installed from a lock
(constraints.txt) while pyproject.toml keeps open ranges for users. These tests catch a stale
lock: a dependency added to pyproject.toml but not pinned, a range moved past its pin, a pin
written twice or not as ``name==version``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
from packaging.version import Version

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]


def read_pins(text: str) -> dict[str, Version]:
    """``name -> version`` of a constraints file; raises ValueError on a line that is no pin."""
    pins: dict[str, Version] = {}
    for number, raw in enumerate(text.splitlines(), 1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        req = Requirement(line)
        specs = list(req.specifier)
        if len(specs) != 1 or specs[0].operator != "==" or "*" in specs[0].version:
            raise ValueError(f"constraints.txt:{number}: {raw!r} is not an exact name==version pin")
        name = canonicalize_name(req.name)
        if name in pins:
            raise ValueError(f"constraints.txt:{number}: {req.name} is pinned twice")
        pins[name] = Version(specs[0].version)
    return pins


def project_requirements() -> list[Requirement]:
    """The dependencies `make` installs: the core ones and the dev extra."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    return [
        Requirement(r) for r in [*project["dependencies"], *project["optional-dependencies"]["dev"]]
    ]


def test_read_pins_refuses_what_is_not_an_exact_pin() -> None:
    assert read_pins("# c\nNumPy==2.4.6  # why\n\nfoo_bar==1.0\n") == {
        "numpy": Version("2.4.6"),
        "foo-bar": Version("1.0"),
    }
    for bad in ("numpy>=2.4", "numpy==2.*", "numpy", "numpy==2.4,<3"):
        with pytest.raises(ValueError, match="not an exact"):
            read_pins(bad)
    with pytest.raises(ValueError, match="pinned twice"):
        read_pins("numpy==2.4.6\nnumpy==2.4.5")


def test_every_dependency_is_pinned_inside_its_range() -> None:
    pins = read_pins((ROOT / "constraints.txt").read_text(encoding="utf-8"))
    problems = []
    for req in project_requirements():
        name = canonicalize_name(req.name)
        if name not in pins:
            problems.append(f"{req.name} is not pinned")
        elif not req.specifier.contains(pins[name], prereleases=True):
            problems.append(f"{req.name}=={pins[name]} is outside pyproject's {req.specifier}")
    assert not problems, "constraints.txt is stale (refresh it as its header says): " + "; ".join(
        problems
    )


def test_the_torch_pin_is_the_makefiles() -> None:
    pins = read_pins((ROOT / "constraints.txt").read_text(encoding="utf-8"))
    makefile = (ROOT / "Makefile").read_text(encoding="utf-8")
    assert f"TORCH_PIN := torch=={pins['torch']}" in makefile
    assert "-c constraints.txt" in makefile and "constraints.txt" in makefile.split("STAMP")[1]


def test_the_lock_is_used_on_the_python_it_was_frozen_on() -> None:
    text = (ROOT / "constraints.txt").read_text(encoding="utf-8")
    makefile = (ROOT / "Makefile").read_text(encoding="utf-8")
    (lock_py,) = [
        ln.split(":=")[1].strip() for ln in makefile.splitlines() if ln.startswith("LOCK_PY")
    ]
    assert f"Frozen on Python {lock_py}." in text
    assert "$(CONSTRAIN) -e '.[dev]'" in makefile
