"""The Python examples in README.md run as shown."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"
BLOCKS = re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), flags=re.S)


def test_readme_has_python_examples() -> None:
    assert len(BLOCKS) >= 2


@pytest.mark.parametrize("index", range(len(BLOCKS)))
def test_readme_python_example_runs(index: int) -> None:
    namespace: dict[str, Any] = {}
    exec(compile(BLOCKS[index], f"README.md[python block {index}]", "exec"), namespace)
    if "env" in namespace:  # the gym.make example
        assert namespace["env"].observation_space.contains(namespace["obs"])
    if "y_hat" in namespace:  # the predictor example: one prediction per sample
        assert namespace["y_hat"].shape == namespace["trace"].position_mm.shape
