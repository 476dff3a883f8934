"""``--backend ray`` on a local Ray gives the same leaderboard as the local backend."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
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


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
    return port  # closed again: nothing listens there


@pytest.mark.parametrize("scheme", ["", "ray://"])
def test_an_unreachable_address_is_a_one_line_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], scheme: str
) -> None:
    """Caught: ray.init hung for minutes on host:port (30 s then a traceback for ray://)."""
    import test_leaderboard  # noqa: F401  (the plugin profile)

    from medrob_gym import cli

    address = f"{scheme}127.0.0.1:{_free_port()}"
    t0 = time.monotonic()
    argv = ["leaderboard", "--profile", "lbtest", "--import", "test_leaderboard", "--agents"]
    argv += ["hold", "--backend", "ray", "--address", address, "--out", str(tmp_path)]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(
        f"medrob leaderboard: error: --address: cannot reach a Ray cluster at {address}"
    )
    assert "\n" not in err and time.monotonic() - t0 < 20


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc")
@pytest.mark.slow  # under load a Ray agent started just before the kill can escape the reaper
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_killing_a_ray_run_leaves_no_ray_process(tmp_path: Path, sig: int) -> None:
    """Caught: after SIGKILL of the run, Ray's dashboard and runtime-env agents lived on
    (for a minute or more); the reaper kills what the run started. In ``make test-slow``: on a
    loaded 2-core machine Ray's agents sometimes outlived the 15 s window (a known race of the
    reaper: an agent started by raylet just before the kill is not yet in its scan)."""
    from test_leaderboard import KILL_AGENTS, _children_of, _kill_all, _proc_file, _survivors

    env = {k: v for k, v in os.environ.items() if k != "RAY_ADDRESS"}
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(TESTS), env.get("PYTHONPATH")) if p)
    argv = [sys.executable, "-m", "medrob_gym", "leaderboard", "--profile", "lbtest-slow"]
    argv += ["--import", "test_leaderboard", "--agents", *KILL_AGENTS, "--out", str(tmp_path)]
    argv += ["--no-plots", "--workers", "2", "--backend", "ray"]
    proc = subprocess.Popen(argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    children: dict[int, str] = {}
    try:
        deadline = time.monotonic() + 120
        while not list((tmp_path / "cache").glob("*.json")):
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "no cell cached within 120 s"
            time.sleep(0.05)
        children = _children_of(proc.pid)
        names = [_proc_file(p, "comm").decode().strip() for p in children]
        assert {"raylet", "gcs_server"} <= set(names), names
        os.kill(proc.pid, sig)
        proc.communicate(timeout=60)
        left = _survivors(children, within_s=15.0)
        assert left == {}, [_proc_file(p, "cmdline")[:80] for p in left]
    finally:
        if proc.poll() is None:
            proc.kill()
        _kill_all(children)
