"""Import a study script of docs/scripts/ (not part of the package) as a module, for its tests."""

from __future__ import annotations

import importlib.util
from functools import cache
from pathlib import Path
from types import ModuleType


@cache
def doc_script(name: str) -> ModuleType:
    """The module ``docs/scripts/<name>.py``, imported once per test session."""
    path = Path(__file__).parents[1] / "docs" / "scripts" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
