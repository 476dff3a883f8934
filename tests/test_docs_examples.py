"""The Python examples in docs/*.md run as shown (README.md's: tests/test_readme.py).

The blocks of one page run in order in one namespace, as a reader pastes them into one
session, in an empty working folder that holds only ``my_traces/`` (one bundled recording:
the pages' stand-in for "your own CSV files").
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path
from typing import Any

import pytest

from medrob_gym.signals.datasets import dataset_path

DOCS = Path(__file__).resolve().parents[1] / "docs"
PAGES = {
    page.name: blocks
    for page in sorted(DOCS.glob("*.md"))
    if (blocks := re.findall(r"```python\n(.*?)```", page.read_text(encoding="utf-8"), re.S))
}
#: (page, block) -> why it does not run here
NOT_RUN = {
    ("rl.md", 0): "it trains TD3 for 20 000 steps (80 s); tests/test_rl_train.py trains "
    "through the same train(Args(...)) with small budgets",
}


RUN = sorted(
    p for p, blocks in PAGES.items() if any((p, i) not in NOT_RUN for i in range(len(blocks)))
)


def test_the_docs_have_python_examples() -> None:
    assert {"pid.md", "teleop.md", "tracking.md", "predictors.md"} <= set(RUN)
    # a stale entry (the block moved or went) would silently skip another block
    assert all(index < len(PAGES.get(page, ())) for page, index in NOT_RUN)


@pytest.mark.parametrize("page", RUN)
def test_docs_python_examples_run(
    page: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    (tmp_path / "my_traces").mkdir()
    shutil.copy(sorted(dataset_path("extmarker").glob("*.csv"))[0], tmp_path / "my_traces")
    monkeypatch.chdir(tmp_path)
    namespace: dict[str, Any] = {}
    ran = 0
    for index, block in enumerate(PAGES[page]):
        if (page, index) in NOT_RUN:
            continue
        exec(compile(block, f"docs/{page}[python block {index}]", "exec"), namespace)
        ran += 1
    assert ran
