"""``--backend ray`` on a local Ray gives the same leaderboard as the local backend."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest

ray = pytest.importorskip("ray")

from medrob_gym.leaderboard import run_leaderboard  # noqa: E402
from medrob_gym.leaderboard.report import strip_timing  # noqa: E402

TESTS = Path(__file__).resolve().parent
AGENTS = ["random", "hold", "drift"]


@pytest.fixture
def local_ray(monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    # the Ray workers import the test plugin module (test_leaderboard) from this folder
    monkeypatch.setenv(
        "PYTHONPATH", os.pathsep.join(p for p in (str(TESTS), os.environ.get("PYTHONPATH")) if p)
    )
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
    try:
        yield
    finally:
        ray.shutdown()


def _run(out: Path, backend: str, workers: int) -> dict:  # type: ignore[type-arg]
    doc: dict = run_leaderboard(  # type: ignore[type-arg]
        "lbtest",
        out=out,
        backend=backend,
        workers=workers,
        agents=AGENTS,
        imports=["test_leaderboard"],
        plots=False,
        progress=False,
        timeout_s=120,
    ).document
    return doc


def test_ray_backend_gives_the_same_json_as_local(tmp_path: Path, local_ray: None) -> None:
    import test_leaderboard  # noqa: F401  (registers the test env, agents and profile here too)

    on_ray = _run(tmp_path / "ray", "ray", workers=2)
    assert ray.is_initialized()  # run_leaderboard leaves a Ray it did not start running
    # local with one worker runs in this process (processes == in-process: test_leaderboard.py)
    local = _run(tmp_path / "local", "local", workers=1)
    assert len(on_ray["rows"]) == 3 * 2 + 3
    assert strip_timing(on_ray["rows"]) == strip_timing(local["rows"])
    assert on_ray["profile"] == local["profile"] and on_ray["versions"] == local["versions"]
    assert len(list((tmp_path / "ray" / "cache").glob("*.json"))) == 2 * 3 * 2 + 3 * 3
