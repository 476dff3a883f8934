"""Shared pytest configuration."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

# `make mutation` runs one core module's mutants against the few fast test files that exercise
# it (the Makefile's table); mutmut's pytest runs have no other way to take a per-run file list.
_MUTATION_TESTS = frozenset(
    Path(p).name for p in os.environ.get("MEDROB_MUTATION_TESTS", "").split()
)


@pytest.fixture(autouse=True, scope="session")
def _sb3_log_folder(tmp_path_factory: pytest.TempPathFactory) -> None:
    """SB3 models made directly in the tests (no ``tensorboard_log``, no logger of ours) log
    into pytest's temporary folder, not into a new ``/tmp/SB3-<date>`` folder per ``learn()``."""
    os.environ.setdefault("SB3_LOGDIR", str(tmp_path_factory.mktemp("sb3-logs")))


def pytest_ignore_collect(collection_path: Path) -> bool | None:
    """Skip collecting test files outside ``MEDROB_MUTATION_TESTS`` when it is set."""
    if (
        _MUTATION_TESTS
        and collection_path.suffix == ".py"
        and collection_path.name.startswith("test_")
    ):
        return collection_path.name not in _MUTATION_TESTS
    return None
