"""Every ``>>>`` example in the package's docstrings runs and prints what it shows."""

from __future__ import annotations

import doctest
import importlib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FOLDERS = {"medrob_gym": "medrob_gym", "baselines": "medrob_gym.baselines"}


def _modules_with_examples() -> list[str]:
    found = []
    for folder, name in FOLDERS.items():
        for path in sorted((ROOT / folder).rglob("*.py")):
            if ">>> " not in path.read_text(encoding="utf-8"):
                continue
            parts = list(path.relative_to(ROOT / folder).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            found.append(".".join([name, *parts]))
    return found


MODULES = _modules_with_examples()


def test_the_leaderboard_example_is_among_them() -> None:
    assert "medrob_gym.leaderboard" in MODULES


@pytest.mark.parametrize("module", MODULES)
def test_docstring_examples_run(module: str) -> None:
    result = doctest.testmod(importlib.import_module(module), optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0, f"{module}: no example was run"
    assert result.failed == 0, f"{module}: {result.failed} of {result.attempted} examples failed"
