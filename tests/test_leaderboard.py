"""The leaderboard machinery: grid, runner, cache/resume, report, gate, CLI.

The tests run on a tiny environment defined here (a 1-D random walk seen one step late, the
action a prediction of the next position), so they do not depend on the real environments.
This module doubles as a leaderboard *plugin*: ``--import test_leaderboard`` registers the
env, its agents and the test profiles (worker processes and the CLI subprocess import it).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from importlib import resources
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from medrob_gym.baselines import registry
from medrob_gym.baselines.agent import Agent, RandomAgent

from medrob_gym import cli
from medrob_gym.envs._checks import check_action
from medrob_gym.envs.task import Task
from medrob_gym.errors import DataError, DataRepairWarning, InvalidArgumentError
from medrob_gym.leaderboard import PROFILES, run_leaderboard
from medrob_gym.leaderboard.cache import CellCache, cell_key, code_fingerprint
from medrob_gym.leaderboard.gate import check, make_expected
from medrob_gym.leaderboard.grid import Cell, EnvPlan, Profile, build_cells
from medrob_gym.leaderboard.report import (
    README_BEGIN,
    README_END,
    aggregate_rows,
    strip_timing,
    update_readme,
)
from medrob_gym.leaderboard.runner import run_cell, run_cell_safe

TESTS = Path(__file__).resolve().parent
WALK = "LBTest/Walk-v0"
PLAIN = "LBTest/Plain-v0"
#: a WalkEnv that checks its actions (not in profile lbtest: profile lbtest-actions)
CHECKED = "LBTest/Checked-v0"
DRIFT_MM = 0.3


class WalkEnv(gym.Env[np.ndarray, np.ndarray]):
    """Target x[n+1] = x[n] + drift + N(0, 0.5²) mm; obs = x[n]; action = prediction of x[n+1]."""

    def __init__(self, steps: int = 40, dataset: str = "synthetic", slow_ms: float = 0.0) -> None:
        self.steps = steps
        # a dataset changes the start position (a --data folder: by its number of files)
        path = Path(dataset)
        if (path / "broken.csv").exists():
            raise DataError(f"{path / 'broken.csv'}: line 2: not a number")
        self.start_mm = float(len(list(path.iterdir()))) if path.is_dir() else float(len(dataset))
        self.slow_ms = slow_ms
        #: the task description an agent receives (a foreign env's own, see envs.task)
        self.task_params = {"slow_ms": slow_ms}
        self.observation_space = gym.spaces.Box(-1e6, 1e6, (1,), np.float64)
        self.action_space = gym.spaces.Box(-1e6, 1e6, (1,), np.float64)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):  # type: ignore[no-untyped-def]
        super().reset(seed=seed)
        self._x = self.start_mm
        self._err: list[float] = []
        self._hold: list[float] = []
        return np.array([self._x]), {}

    def step(self, action: np.ndarray):  # type: ignore[no-untyped-def]
        nxt = self._x + DRIFT_MM + float(self.np_random.normal(0.0, 0.5))
        err = abs(float(np.asarray(action).ravel()[0]) - nxt)
        self._err.append(err)
        self._hold.append(abs(self._x - nxt))
        self._x = nxt
        return np.array([nxt]), -err, False, len(self._err) >= self.steps, {}

    def episode_metrics(self) -> dict[str, float]:
        rmse = float(np.sqrt(np.mean(np.square(self._err))))
        return {
            "rmse_mm": rmse,
            "relative_rms": rmse / float(np.sqrt(np.mean(np.square(self._hold)))),
        }


class CheckedWalkEnv(WalkEnv):
    """WalkEnv whose ``step`` refuses a NaN or a wrong shape, by the check every env here runs."""

    def step(self, action: np.ndarray):  # type: ignore[no-untyped-def]
        return super().step(check_action(action, (1,)))


class HoldAgent(Agent):
    def act(self, observation: Any, info: dict[str, Any]) -> np.ndarray:
        return np.asarray(observation, dtype=np.float64)


class DriftAgent(Agent):
    def act(self, observation: Any, info: dict[str, Any]) -> np.ndarray:
        return np.asarray(observation, dtype=np.float64) + DRIFT_MM


class CrashAgent(Agent):
    def act(self, observation: Any, info: dict[str, Any]) -> np.ndarray:
        raise RuntimeError("crash agent: deliberate failure")


class SlowAgent(HoldAgent):
    def reset(self, task: Task, *, seed: int | None = None) -> None:
        self._sleep_s = task.slow_ms * 1e-3

    def act(self, observation: Any, info: dict[str, Any]) -> np.ndarray:
        time.sleep(self._sleep_s)
        return super().act(observation, info)


class NanAtStep3Agent(HoldAgent):
    """Holds, but its third action is NaN."""

    def reset(self, task: Task, *, seed: int | None = None) -> None:
        self._calls = 0

    def act(self, observation: Any, info: dict[str, Any]) -> np.ndarray:
        self._calls += 1
        return np.array([np.nan]) if self._calls == 3 else super().act(observation, info)


class WideAgent(Agent):
    """Three numbers where the env takes one."""

    def act(self, observation: Any, info: dict[str, Any]) -> np.ndarray:
        return np.zeros(3)


def register() -> None:
    """Register the test envs, agents and profiles (idempotent)."""
    for env_id in (WALK, PLAIN):
        if env_id not in gym.registry:
            gym.register(env_id, entry_point="test_leaderboard:WalkEnv")
        registry._REGISTRY.setdefault(env_id, {})
        registry.register_agent(env_id, "random", RandomAgent, "random", kind="reference")
        registry.register_agent(env_id, "hold", HoldAgent, "hold the newest sample")
        registry.register_agent(env_id, "drift", DriftAgent, "hold + known drift")
    registry.register_agent(PLAIN, "crash", CrashAgent, "raises")
    registry.register_agent(PLAIN, "slow", SlowAgent, "sleeps in act")
    if CHECKED not in gym.registry:
        gym.register(CHECKED, entry_point="test_leaderboard:CheckedWalkEnv")
    registry._REGISTRY.setdefault(CHECKED, {})
    registry.register_agent(CHECKED, "hold", HoldAgent, "hold the newest sample")
    registry.register_agent(CHECKED, "nan-at-3", NanAtStep3Agent, "NaN at its third step")
    registry.register_agent(CHECKED, "wide", WideAgent, "actions of the wrong shape")
    PROFILES["lbtest"] = Profile(
        "lbtest",
        (
            EnvPlan(WALK, (0, 1), {"steps": 30}, ("synthetic", "extmarker")),
            EnvPlan(PLAIN, (0, 1, 2), {"steps": 20}),
        ),
    )
    PROFILES["lbtest-slow"] = Profile(
        "lbtest-slow", (EnvPlan(PLAIN, tuple(range(12)), {"steps": 40, "slow_ms": 10.0}),)
    )
    PROFILES["lbtest-actions"] = Profile(
        "lbtest-actions", (EnvPlan(CHECKED, (0, 1), {"steps": 8}),)
    )


register()

KILL_AGENTS = ["slow"]
SANITY = [{"env": WALK, "dataset": "*", "better": "drift", "worse": "hold"}]


def _run(tmp_path: Path, **kw: Any) -> Any:
    kw.setdefault("agents", ["random", "hold", "drift"])
    kw.setdefault("workers", 1)
    kw.setdefault("progress", False)
    kw.setdefault("imports", ["test_leaderboard"])
    kw.setdefault("plots", False)
    return run_leaderboard("lbtest", out=tmp_path, **kw)


def _cli(*argv: str) -> int:
    return cli.main(["leaderboard", "--profile", "lbtest", "--import", "test_leaderboard", *argv])


# -- grid -----------------------------------------------------------------------------------


def test_grid_is_env_x_dataset_x_agent_x_seed_in_a_fixed_order() -> None:
    cells = build_cells(PROFILES["lbtest"], agents=["hold", "drift"])
    assert len(cells) == 2 * 2 * 2 + 2 * 3  # walk: datasets x agents x seeds; plain: agents x seeds
    assert cells == build_cells(PROFILES["lbtest"], agents=["drift", "hold"])
    walk = [c for c in cells if c.env_id == WALK]
    assert {c.dataset for c in walk} == {"synthetic", "extmarker"}
    assert all(c.env_kwargs == {"steps": 30, "dataset": c.dataset} for c in walk)
    assert all(c.dataset is None and c.env_kwargs == {"steps": 20} for c in cells if c not in walk)


def test_grid_filters_envs_by_short_or_full_id() -> None:
    a = build_cells(PROFILES["lbtest"], envs=["Walk-v0"], agents=["hold"])
    b = build_cells(PROFILES["lbtest"], envs=[WALK], agents=["hold"])
    assert a == b and {c.env_id for c in a} == {WALK}
    with pytest.raises(InvalidArgumentError, match=r"--envs: unknown environment 'Nope-v0'.*Walk"):
        build_cells(PROFILES["lbtest"], envs=["Nope-v0"])


def test_unknown_agent_lists_the_available_ones() -> None:
    with pytest.raises(InvalidArgumentError, match=r"'nlms-typo'.*available: .*drift, hold"):
        build_cells(PROFILES["lbtest"], agents=["hold", "nlms-typo"])


def test_every_registered_agent_is_on_the_grid_by_default() -> None:
    cells = build_cells(PROFILES["lbtest"], envs=[PLAIN])
    assert sorted({c.agent for c in cells}) == sorted(registry.agents_for(PLAIN))


def test_data_folder_replaces_builtin_datasets(tmp_path: Path) -> None:
    folder = tmp_path / "my_traces"
    folder.mkdir()
    (folder / "a.csv").write_text("time,x\n0,1\n")
    cells = build_cells(PROFILES["lbtest"], envs=[WALK], agents=["hold"], data=[folder])
    assert {c.dataset for c in cells} == {"my_traces"}
    assert all(c.env_kwargs["dataset"] == str(folder.resolve()) and c.data_hash for c in cells)
    (folder / "b.csv").write_text("time,x\n0,2\n")  # new data -> new cells (new cache keys)
    again = build_cells(PROFILES["lbtest"], envs=[WALK], agents=["hold"], data=[folder])
    assert {cell_key(c) for c in again}.isdisjoint(cell_key(c) for c in cells)
    with pytest.raises(InvalidArgumentError, match=r"--data: .* is not a folder"):
        build_cells(PROFILES["lbtest"], data=[tmp_path / "missing"])
    (tmp_path / "empty").mkdir()
    with pytest.raises(InvalidArgumentError, match="holds no files"):
        build_cells(PROFILES["lbtest"], data=[tmp_path / "empty"])


def test_builtin_profiles_cover_every_env_with_fixed_seeds() -> None:
    import medrob_gym

    tasks = {env_id.rsplit("-v", 1)[0] for env_id in medrob_gym.ENV_IDS}
    for name in ("quick", "full"):
        prof = PROFILES[name]
        # one id per task, its newest version (v1 of Tracking: causal measurements)
        ids = [p.env_id for p in prof.envs]
        assert {i.rsplit("-v", 1)[0] for i in ids} == tasks and len(ids) == len(tasks)
        for env_id in ids:
            newest = max(i for i in medrob_gym.ENV_IDS if i.rsplit("-v", 1)[0] == env_id[:-3])
            assert env_id == newest
        assert all(len(p.seeds) >= 3 and len(set(p.seeds)) == len(p.seeds) for p in prof.envs)
        assert prof.plan("MedRob/Tracking-v1").datasets == ("synthetic", "extmarker")
    assert len(PROFILES["full"].envs[0].seeds) > len(PROFILES["quick"].envs[0].seeds)


def test_committed_expected_json_matches_the_registry() -> None:
    path = Path(str(resources.files("medrob_gym.leaderboard").joinpath("expected.json")))
    exp = json.loads(path.read_text())
    assert exp["profile"] == "quick"
    quick = PROFILES["quick"]
    episodes: dict[tuple[str, str | None], list[int]] = {}
    for c in build_cells(quick, agents=["random"]):
        episodes.setdefault((c.env_id, c.dataset), []).append(c.seed)
    for row in exp["rows"]:  # a renamed or removed agent must update expected.json
        assert row["agent"] in registry.agents_for(row["env"]), row
        assert row["seeds"] == episodes[row["env"], row["dataset"]], row
    assert {r["env"] for r in exp["rows"]} == {p.env_id for p in quick.envs}
    for rule in exp["sanity"]:  # "@best" / "@above" select rows of the table, not an agent
        named = {rule["better"], rule["worse"]} - {"@best", "@above"}
        assert named <= set(registry.agents_for(rule["env"])), rule
        assert rule["worse"] in named, rule


# -- runner ---------------------------------------------------------------------------------


def test_run_cell_is_deterministic_and_complete() -> None:
    cell = build_cells(PROFILES["lbtest"], envs=[WALK], agents=["drift"])[0]
    a, b = run_cell(cell), run_cell(cell)
    assert a["return"] == b["return"] and a["metrics"] == b["metrics"]
    assert a["steps"] == 30 and len(a["rewards"]) == 30
    assert a["return"] == pytest.approx(sum(a["rewards"]), rel=1e-3)
    assert set(a["metrics"]) == {"rmse_mm", "relative_rms"}
    assert a["act_s"] > 0
    other_seed = build_cells(PROFILES["lbtest"], envs=[WALK], agents=["drift"])[1]
    assert other_seed.seed != cell.seed and run_cell(other_seed)["return"] != a["return"]


def test_a_failing_agent_comes_back_as_an_error() -> None:
    cell = next(c for c in build_cells(PROFILES["lbtest"], agents=["crash"]))
    out = run_cell_safe(cell)
    assert "deliberate failure" in out["error"] and out["cell"] == cell.as_dict()


# -- the whole run: JSON, determinism, cache ------------------------------------------------


def test_json_has_the_documented_shape_and_order(tmp_path: Path) -> None:
    lb = _run(tmp_path)
    doc = json.loads((tmp_path / "leaderboard.json").read_text())
    assert doc == lb.document
    assert set(doc) == {"profile", "versions", "protocol", "rows"} and doc["profile"] == "lbtest"
    keys = {
        "env",
        "agent",
        "dataset",
        "split",
        "seeds",
        "episodes",
        "return_mean",
        "return_std",
        "primary_metric",
        "metrics",
        "metrics_ci95",
        "rank",
        "tied_with_best",
        "us_per_step",
    }
    assert all(set(r) == keys for r in doc["rows"])
    assert len(doc["rows"]) == 3 * 2 + 3
    walk_syn = [r for r in doc["rows"] if r["env"] == WALK and r["dataset"] == "synthetic"]
    assert [r["agent"] for r in walk_syn] == ["drift", "hold", "random"]  # best first
    # no primary metric declared for the plugin env: ranked by return
    assert [r["rank"] for r in walk_syn] == [1, 2, 3] and walk_syn[0]["primary_metric"] is None
    assert walk_syn[0]["tied_with_best"] is True and walk_syn[0]["episodes"] == 2
    returns = [r["return_mean"] for r in walk_syn]
    assert returns == sorted(returns, reverse=True)
    # dataset groups are contiguous, envs in profile order
    assert [r["env"] for r in doc["rows"]] == [WALK] * 6 + [PLAIN] * 3
    drift = walk_syn[0]
    per_seed = [
        run_cell(c)["return"] for c in lb.cells if c.row_key == (WALK, "drift", "synthetic")
    ]
    assert drift["seeds"] == [0, 1]
    assert drift["return_mean"] == pytest.approx(np.mean(per_seed), rel=1e-5)
    assert drift["return_std"] == pytest.approx(np.std(per_seed, ddof=1), rel=1e-5)
    assert drift["metrics"]["relative_rms"] < 1.0  # knowing the drift beats holding


def test_same_command_twice_gives_the_same_json(tmp_path: Path) -> None:
    first = _run(tmp_path / "a", cache=False).document
    second = _run(tmp_path / "b", cache=False).document
    assert strip_timing(first["rows"]) == strip_timing(second["rows"])
    assert first["versions"] == second["versions"]
    # a rerun on the cache: byte-identical, timings included
    _run(tmp_path / "c")
    before = (tmp_path / "c" / "leaderboard.json").read_bytes()
    _run(tmp_path / "c")
    assert (tmp_path / "c" / "leaderboard.json").read_bytes() == before


def test_local_processes_match_in_process(tmp_path: Path) -> None:
    inline = _run(tmp_path / "inline", workers=1, cache=False).document
    procs = _run(tmp_path / "procs", workers=2, cache=False).document
    assert strip_timing(procs["rows"]) == strip_timing(inline["rows"])


def test_cache_resumes_and_ignores_broken_or_foreign_files(tmp_path: Path) -> None:
    part = _run(tmp_path, agents=["hold"])
    cache_dir = tmp_path / "cache"
    assert len(list(cache_dir.glob("*.json"))) == len(part.cells)
    calls: list[Cell] = []
    import medrob_gym.leaderboard.backends as backends

    real = backends.run_cell_safe

    def counting(cell: Cell) -> dict[str, Any]:
        calls.append(cell)
        return real(cell)

    cache = CellCache(cache_dir)
    victim = part.cells[0]
    path = cache.path(victim)
    assert path is not None
    path.write_text('{"truncated": ')  # a broken file is recomputed, not trusted
    (cache_dir / "0123stale.json").write_text('{"code": "older code"}')  # pruned after the run
    backends.run_cell_safe = counting  # type: ignore[assignment]
    try:
        full = _run(tmp_path, agents=["hold", "drift"])
    finally:
        backends.run_cell_safe = real  # type: ignore[assignment]
    assert victim in calls
    assert not (cache_dir / "0123stale.json").exists()
    assert not any(c.agent == "hold" and c != victim for c in calls)
    assert sum(c.agent == "drift" for c in calls) == 2 * 2 + 3
    fresh = _run(tmp_path / "fresh", agents=["hold", "drift"], cache=False)
    assert strip_timing(full.document["rows"]) == strip_timing(fresh.document["rows"])
    assert cache.get(victim) is not None
    other = Cell(victim.env_id, victim.agent, victim.dataset, victim.seed + 100, "{}")
    assert cache.get(other) is None and cell_key(other) != cell_key(victim)


def test_failed_cells_leave_their_row_out_and_fail_the_cli(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    status = _cli(
        "--envs",
        PLAIN,
        "--agents",
        "hold",
        "crash",
        "--workers",
        "1",
        "--out",
        str(tmp_path),
        "--no-plots",
    )
    assert status == 1
    err = capsys.readouterr().err
    assert "cell failed: LBTest/Plain-v0 crash seed 0" in err and "deliberate failure" in err
    rows = json.loads((tmp_path / "leaderboard.json").read_text())["rows"]
    assert [r["agent"] for r in rows] == ["hold"]
    assert not any("crash" in p.read_text() for p in (tmp_path / "cache").glob("*.json"))


@pytest.mark.parametrize("workers", [1, 2])  # in this process; in worker processes
def test_a_bad_action_is_a_failed_cell_of_one_line_not_a_stopped_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], workers: int
) -> None:
    """An action the env refuses (NaN, wrong shape) fails the agent's cells like an exception
    of the agent: the other cells run, nothing of it is cached, exit 1 (it stopped the whole
    run with exit 2, as a mistake in the command)."""
    argv = ["leaderboard", "--profile", "lbtest-actions", "--import", "test_leaderboard"]
    argv += ["--agents", "hold", "nan-at-3", "wide", "--workers", str(workers)]
    assert cli.main([*argv, "--out", str(tmp_path), "--no-plots", "--no-html"]) == 1
    err = capsys.readouterr().err
    failed = [line for line in err.splitlines() if "cell failed" in line]
    fix = "make the agent's act() return a finite array of shape (1,) (task.action_space.shape)"
    for seed in (0, 1):
        assert (
            f"medrob leaderboard: cell failed: {CHECKED} nan-at-3 seed {seed}, step 3: agent "
            f"'nan-at-3' returned an action that {CHECKED} refuses (action: must be finite (NaN "
            f"and ±inf are refused); 1 of 1 entries are not, the first at index 0: nan); {fix}"
        ) in failed
        assert (
            f"medrob leaderboard: cell failed: {CHECKED} wide seed {seed}, step 1: agent 'wide' "
            f"returned an action that {CHECKED} refuses (action: expected shape (1,), got shape "
            f"(3,)); {fix}"
        ) in failed
    assert len(failed) == 4 and "Traceback" not in err and "error:" not in err
    assert "4 of 6 cells failed; their rows are missing" in err
    rows = json.loads((tmp_path / "leaderboard.json").read_text())["rows"]
    assert [(r["agent"], r["seeds"]) for r in rows] == [("hold", [0, 1])]
    cached = [json.loads(p.read_text()) for p in (tmp_path / "cache").glob("*.json")]
    assert sorted(e["cell"]["agent"] for e in cached) == ["hold", "hold"]


# -- report ---------------------------------------------------------------------------------


def test_markdown_plots_and_readme_block(tmp_path: Path) -> None:
    lb = _run(tmp_path, plots=True)
    md = (tmp_path / "leaderboard.md").read_text()
    assert f"## {WALK}" in md and f"## {PLAIN}" in md
    assert "dataset `synthetic`" in md and "dataset `extmarker`" in md
    assert "RMSE (mm) ↓" in md and "µs/step" in md and " ± " in md
    first = md.split("dataset `synthetic`")[1].split("\n| 1 | ")[1]
    assert first.startswith("`drift`")
    for png in ("plots/lbtest-walk-v0-returns.png", "plots/lbtest-walk-v0-episode.png"):
        data = (tmp_path / png).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and f"]({png})" in md
    readme = tmp_path / "README.md"
    readme.write_text(f"# title\n\n{README_BEGIN}\nSTALE-TABLE\n{README_END}\n\nafter\n")
    update_readme(readme, "lbtest", lb.document["rows"])
    text = readme.read_text()
    assert "STALE-TABLE" not in text and text.startswith("# title\n") and text.endswith("\nafter\n")
    block = text.split(README_BEGIN)[1].split(README_END)[0]
    assert "`drift`" in block and "µs/step" not in block  # timings stay out of the README
    update_readme(readme, "lbtest", lb.document["rows"])
    assert readme.read_text() == text
    (tmp_path / "bare.md").write_text("# no markers\n")
    with pytest.raises(InvalidArgumentError, match="markers"):
        update_readme(tmp_path / "bare.md", "lbtest", lb.document["rows"])


def test_rows_skip_non_finite_metrics() -> None:
    cell = Cell(WALK, "hold", None, 0)
    res = {"return": -1.0, "steps": 2, "act_s": 1e-6, "metrics": {"rmse_mm": None, "x": 2.0}}
    (row,) = aggregate_rows({cell: res}, [cell])
    assert row["metrics"] == {"rmse_mm": None, "x": 2.0} and row["return_std"] == 0.0


# -- gate -----------------------------------------------------------------------------------


def _doc(tmp_path: Path) -> dict[str, Any]:
    doc: dict[str, Any] = _run(tmp_path).document
    return doc


def _expected(doc: dict[str, Any]) -> dict[str, Any]:
    exp = make_expected(doc)
    exp["sanity"] = SANITY
    return exp


def test_gate_passes_on_the_same_run_and_ignores_timing(tmp_path: Path) -> None:
    doc = _doc(tmp_path)
    exp = _expected(doc)
    assert all("us_per_step" not in r for r in exp["rows"])
    for row in doc["rows"]:
        row["us_per_step"] *= 50
    res = check(doc, exp)
    assert res.ok, res.report()
    assert res.checked == len(doc["rows"]) and "PASSED" in res.report()


def test_gate_fails_on_a_drop_past_tolerance_but_not_within(tmp_path: Path) -> None:
    doc = _doc(tmp_path)
    exp = _expected(doc)
    row = next(r for r in doc["rows"] if r["agent"] == "hold" and r["env"] == PLAIN)
    tol = 1e-6 * abs(row["return_mean"])
    row["return_mean"] -= 0.5 * tol
    assert check(doc, exp).ok
    row["return_mean"] -= tol
    row["metrics"]["rmse_mm"] *= 1.01
    res = check(doc, exp)
    assert not res.ok
    text = res.report()
    assert f"{PLAIN} hold: return_mean got worse" in text
    assert f"{PLAIN} hold: rmse_mm got worse" in text and "FAILED" in text
    assert "--update-expected" in text


def test_gate_fails_on_improvements_and_notes_new_rows(tmp_path: Path) -> None:
    doc = _doc(tmp_path)
    exp = _expected(doc)
    exp["rows"] = [r for r in exp["rows"] if r["agent"] != "random"]
    assert check(doc, exp).ok and any("new row" in n for n in check(doc, exp).notes)
    next(r for r in doc["rows"] if r["agent"] == "drift")["return_mean"] += 100.0
    res = check(doc, exp)  # an unexplained improvement is a change too
    assert not res.ok and any("improved" in f for f in res.failures)


def test_gate_fails_on_missing_row_sanity_and_profile(tmp_path: Path) -> None:
    doc = _doc(tmp_path)
    exp = _expected(doc)
    doc["rows"] = [r for r in doc["rows"] if not (r["agent"] == "random" and r["env"] == PLAIN)]
    res = check(doc, exp)
    assert not res.ok and f"{PLAIN} random: missing row" in res.report()
    # sanity: swap drift and hold's returns on one dataset
    doc = _doc(tmp_path)
    rows = {(r["agent"], r["dataset"]): r for r in doc["rows"] if r["env"] == WALK}
    d, h = rows["drift", "extmarker"], rows["hold", "extmarker"]
    exp2 = _expected(doc)
    exp2["tolerances"] = {"default": {"rel": 10.0, "abs": 1e9}, "return_mean": {"abs": 1e9}}
    d["return_mean"], h["return_mean"] = h["return_mean"], d["return_mean"]
    res = check(doc, exp2)
    assert not res.ok
    assert "[extmarker]: sanity order broken: 'drift' must beat 'hold'" in res.report()
    doc["profile"] = "other"
    assert "profile" in check(doc, exp2).report()


def test_cli_check_and_update_expected(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out, expected = tmp_path / "out", tmp_path / "expected.json"
    base = ("--agents", "hold", "drift", "--workers", "1", "--out", str(out), "--no-plots")
    assert _cli(*base, "--check", str(expected), "--update-expected") == 0
    exp = json.loads(expected.read_text())
    assert exp["profile"] == "lbtest" and len(exp["rows"]) == 2 * 2 + 2
    row_lines = [ln for ln in expected.read_text().splitlines() if '"seeds"' in ln]
    assert len(row_lines) == len(exp["rows"])  # one row per line: readable diffs
    assert _cli(*base, "--check", str(expected)) == 0
    assert "leaderboard gate: PASSED" in capsys.readouterr().out
    exp["rows"][0]["return_mean"] += 1000.0
    expected.write_text(json.dumps(exp))
    assert _cli(*base, "--check", str(expected)) == 1
    captured = capsys.readouterr().out
    assert "got worse" in captured and "leaderboard gate: FAILED" in captured
    # a filtered update rewrites the rows of the filter and keeps the rows outside it
    hold = next(r for r in exp["rows"] if r["agent"] == "hold")
    run_value = hold["return_mean"]
    hold["return_mean"] -= 5.0
    expected.write_text(json.dumps(exp))
    assert _cli(*base[:1], "hold", *base[3:], "--check", str(expected), "--update-expected") == 0
    again = json.loads(expected.read_text())
    assert len(again["rows"]) == len(exp["rows"])
    by_key = {(r["env"], r["dataset"], r["agent"]): r for r in again["rows"]}
    edited = exp["rows"][0]  # the +1000 above: outside the filter, kept as the file had it
    assert edited["agent"] != "hold"
    assert by_key[edited["env"], edited["dataset"], edited["agent"]] == edited
    assert by_key[hold["env"], hold["dataset"], "hold"]["return_mean"] == run_value  # rewritten


def test_cli_checks_the_readme_markers_before_running(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "README.md").write_text("# no markers\n")
    argv = (
        "--agents",
        "hold",
        "--out",
        str(tmp_path / "out"),
        "--readme",
        str(tmp_path / "README.md"),
    )
    assert _cli(*argv) == 2
    assert "markers" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()  # failed before running anything


def test_cli_user_errors_exit_2_with_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert _cli("--agents", "nope", "--out", str(tmp_path)) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("medrob leaderboard: error: --agents: unknown agent(s) 'nope'")
    assert "\n" not in err
    assert cli.main(["leaderboard", "--profile", "nope", "--out", str(tmp_path)]) == 2
    assert "available: quick, full" in capsys.readouterr().err
    assert _cli("--update-expected", "--out", str(tmp_path)) == 2


def test_an_agent_of_other_envs_says_where_it_is_registered_and_what_the_env_has(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Not "unknown agent": the name exists, for other envs (in the profile or not)."""
    assert _cli("--envs", WALK, "--agents", "crash", "--out", str(tmp_path)) == 2
    walk = ", ".join(sorted(registry.agents_for(WALK)))
    assert capsys.readouterr().err == (
        f"medrob leaderboard: error: --agents: agent 'crash' exists but is registered for "
        f"{PLAIN} only, not for {WALK} (run it with --envs {PLAIN}); available: {WALK}: {walk}\n"
    )
    assert _cli("--agents", "wide", "nope", "--out", str(tmp_path)) == 2
    plain = ", ".join(sorted(registry.agents_for(PLAIN)))
    assert capsys.readouterr().err == (
        f"medrob leaderboard: error: --agents: unknown agent(s) 'nope'; agent 'wide' exists "
        f"but is registered for {CHECKED} only, not for {WALK}, {PLAIN} (profile 'lbtest' does "
        f"not score {CHECKED}: register it for one of those); available: {WALK}: {walk}; "
        f"{PLAIN}: {plain}\n"
    )
    assert not tmp_path.joinpath("leaderboard.json").exists()


PLUGIN_ERRORS = {
    "syntax": ("x = = 1\n", ":1: SyntaxError: invalid syntax: x = = 1"),
    "indentation": (
        "def f():\nreturn 1\n",
        ":2: IndentationError: expected an indented block after function definition on line 1: "
        "return 1",
    ),
    "missing dependency": (
        "import os\nimport no_such_dependency_of_a_plugin\n",
        ":2: ModuleNotFoundError: No module named 'no_such_dependency_of_a_plugin'",
    ),
    "import error": (
        "import json\nfrom json import no_such_name\n",
        ":2: ImportError: cannot import name 'no_such_name' from 'json'",
    ),
    "raises": (
        "def setup():\n    raise RuntimeError('no GPU here')\n\n\nsetup()\n",
        ":2: RuntimeError: no GPU here",
    ),
    # the plugin's line, not the line of medrob_gym's register_agent that raised
    "register_agent refuses": (
        "from medrob_gym.baselines.agent import RandomAgent\n"
        "from medrob_gym.baselines.registry import register_agent\n"
        "register_agent('MedRob/Tracking-v1', 'my agent', RandomAgent, 'random')\n",
        ":3: InvalidArgumentError: name: 'my agent' is not an agent name;",
    ),
}


@pytest.mark.parametrize("case", list(PLUGIN_ERRORS))
def test_a_plugin_that_fails_to_import_is_one_line_exit_2_before_any_cell(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], case: str
) -> None:
    """Its file:line and error, not a traceback with exit 1."""
    source, where = PLUGIN_ERRORS[case]
    (tmp_path / "plugins").mkdir()
    plugin = tmp_path / "plugins" / "broken_plugin.py"
    plugin.write_text(source)
    monkeypatch.syspath_prepend(str(plugin.parent))
    assert _cli("broken_plugin", "--agents", "hold", "--out", str(tmp_path / "out")) == 2
    err = capsys.readouterr().err
    assert err.startswith(
        f"medrob leaderboard: error: --import: cannot import 'broken_plugin': {plugin}{where}"
    ), err
    assert err.endswith(" (python -c 'import broken_plugin' shows the whole traceback)\n")
    assert err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "out").exists()  # before any cell ran


def test_a_missing_plugin_package_is_one_line_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert _cli("no_such_plugin_pkg.agents", "--out", "unused") == 2
    assert capsys.readouterr().err == (
        "medrob leaderboard: error: --import: no module 'no_such_plugin_pkg.agents' on the "
        "Python path (PYTHONPATH)\n"
    )


def test_a_plugin_that_fails_to_import_in_the_workers_is_one_line_exit_2(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """The worker processes import the plugins again: the same one line, exit 2."""
    (tmp_path / "plugins").mkdir()
    plugin = tmp_path / "plugins" / "worker_broken.py"
    plugin.write_text(
        "import multiprocessing\n\n"
        "if multiprocessing.parent_process() is not None:  # a spawned worker\n"
        "    raise RuntimeError('only in a worker')\n"
    )
    monkeypatch.syspath_prepend(str(plugin.parent))
    argv = ("worker_broken", "--envs", PLAIN, "--agents", "hold", "--workers", "2")
    assert _cli(*argv, "--out", str(tmp_path / "out"), "--no-plots") == 2
    err = capsys.readouterr().err
    assert err.startswith(f"medrob leaderboard: error: {PLAIN} hold seed "), err
    assert err.endswith(
        f": --import: cannot import 'worker_broken': {plugin}:4: RuntimeError: only in a worker "
        "(python -c 'import worker_broken' shows the whole traceback)\n"
    ), err
    assert err.count("\n") == 1


def test_a_broken_data_file_is_one_line_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "traces").mkdir()
    (tmp_path / "traces" / "broken.csv").write_text("time,x\n0,abc\n")
    argv = ("--envs", WALK, "--agents", "hold", "--data", str(tmp_path / "traces"))
    assert _cli(*argv, "--workers", "1", "--out", str(tmp_path / "out")) == 2
    err = capsys.readouterr().err.strip()
    assert err == (
        f"medrob leaderboard: error: {WALK} hold [traces] seed 0: "
        f"{tmp_path / 'traces' / 'broken.csv'}: line 2: not a number"
    )


# -- kill -9 and resume ---------------------------------------------------------------------


def _cli_proc(out: Path, workers: int = 2) -> subprocess.Popen[bytes]:
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(TESTS), os.environ.get("PYTHONPATH", "")]),
    }
    argv = [sys.executable, "-m", "medrob_gym", "leaderboard", "--profile", "lbtest-slow"]
    argv += ["--import", "test_leaderboard", "--agents", *KILL_AGENTS, "--out", str(out)]
    argv += ["--no-plots", "--workers", str(workers)]
    return subprocess.Popen(
        argv,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        start_new_session=True,
        # a shell may start us with SIGINT ignored; the CLI must see Ctrl-C
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )


def _interrupt(proc: subprocess.Popen[bytes], cache: Path, n: int, sig: int) -> bytes:
    """Send ``sig`` to the CLI and its workers once ``n`` cells are cached; return stderr."""
    deadline = time.monotonic() + 60
    try:
        while len(list(cache.glob("*.json"))) < n:
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, f"fewer than {n} cells cached within 60 s"
            time.sleep(0.02)
        os.killpg(proc.pid, sig)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    return err


def test_ctrl_c_and_kill_9_then_rerun_give_the_rows_of_an_uninterrupted_run(
    tmp_path: Path,
) -> None:
    total = len(build_cells(PROFILES["lbtest-slow"], agents=KILL_AGENTS))
    cache = tmp_path / "cache"
    code_before = code_fingerprint.__wrapped__()
    # Ctrl-C: the CLI stops at once (exit 130, one line), finished cells stay cached
    err = _interrupt(_cli_proc(tmp_path), cache, 2, signal.SIGINT)
    assert err.decode().strip() == "medrob leaderboard: interrupted"
    after_ctrl_c = len(list(cache.glob("*.json")))
    assert 2 <= after_ctrl_c < total
    # kill -9 (the CLI and its worker processes) after at least one more cell
    proc = _cli_proc(tmp_path)
    _interrupt(proc, cache, after_ctrl_c + 1, signal.SIGKILL)
    assert proc.returncode == -signal.SIGKILL
    cached = sorted(cache.glob("*.json"))
    assert after_ctrl_c < len(cached) < total, "the kill came too late to test resuming"
    assert not (tmp_path / "leaderboard.json").exists()
    stamps = {p: p.stat().st_mtime_ns for p in cached}
    proc = _cli_proc(tmp_path, workers=1)
    assert proc.wait(timeout=120) == 0, proc.communicate()
    if code_fingerprint.__wrapped__() == code_before:  # (else the tree was edited meanwhile)
        assert all(p.stat().st_mtime_ns == t for p, t in stamps.items())  # not recomputed
        assert len(list(cache.glob("*.json"))) == total
    resumed = json.loads((tmp_path / "leaderboard.json").read_text())
    straight = run_leaderboard(
        "lbtest-slow", out=None, agents=KILL_AGENTS, workers=1, progress=False
    ).document
    assert strip_timing(resumed["rows"]) == strip_timing(straight["rows"])
    assert [r["agent"] for r in resumed["rows"]] == KILL_AGENTS


# -- no orphans: the workers and the resource tracker die with the run ----------------------


def _proc_start(pid: int) -> str | None:
    """The start time of a living process (None: gone or a zombie), from /proc."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = text[text.rindex(")") + 2 :].split()
    return None if fields[0] in ("Z", "X") else fields[19]


def _children_of(pid: int) -> dict[int, str]:
    """pid -> start time of every descendant of ``pid``."""
    parent_of: dict[int, int] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                text = (entry / "stat").read_text()
            except OSError:
                continue
            parent_of[int(entry.name)] = int(text[text.rindex(")") + 2 :].split()[1])
    found: set[int] = set()
    todo = [pid]
    while todo:
        root = todo.pop()
        kids = [p for p, pp in parent_of.items() if pp == root and p not in found]
        found.update(kids)
        todo += kids
    starts = {p: _proc_start(p) for p in found}
    return {p: s for p, s in starts.items() if s is not None}


def _proc_file(pid: int, name: str) -> bytes:
    """``/proc/<pid>/<name>`` (b"" once the process is gone)."""
    try:
        return Path(f"/proc/{pid}/{name}").read_bytes()
    except OSError:
        return b""


def _survivors(procs: dict[int, str], within_s: float) -> dict[int, str]:
    """The processes of ``procs`` still alive (same pid and start time) after ``within_s``."""
    deadline = time.monotonic() + within_s
    alive = dict(procs)
    while alive and time.monotonic() < deadline:
        time.sleep(0.1)
        alive = {p: s for p, s in alive.items() if _proc_start(p) == s}
    return alive


def _kill_all(procs: dict[int, str]) -> None:
    for pid, start in procs.items():
        if _proc_start(pid) == start:
            os.kill(pid, signal.SIGKILL)


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc")
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_killing_the_run_leaves_no_worker_or_resource_tracker(tmp_path: Path, sig: int) -> None:
    """Only the parent gets the signal (as from `kill <pid>` or the OOM killer), not its group.

    Catches workers blocked forever on their task queue once the parent is gone (they, and the
    resource tracker that waits for them, ran on for ever), and SIGTERM skipping the cleanup.
    """
    proc = _cli_proc(tmp_path, workers=2)
    cache = tmp_path / "cache"
    children: dict[int, str] = {}
    try:
        deadline = time.monotonic() + 60
        while not list(cache.glob("*.json")):  # the workers are running cells
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "no cell cached within 60 s"
            time.sleep(0.02)
        children = _children_of(proc.pid)
        cmdlines = [_proc_file(p, "cmdline") for p in children]
        assert sum(b"spawn_main" in c for c in cmdlines) == 2, cmdlines
        assert sum(b"resource_tracker" in c for c in cmdlines) == 1, cmdlines
        os.kill(proc.pid, sig)
        _, err = proc.communicate(timeout=30)
        assert proc.returncode == -sig if sig == signal.SIGKILL else 128 + sig
        assert b"Traceback" not in err, err.decode()
        assert _survivors(children, within_s=5.0) == {}
    finally:
        if proc.poll() is None:
            proc.kill()
        _kill_all(children)


@pytest.mark.parametrize("workers", ["1", "2"])
def test_cell_timeout_holds_with_any_number_of_workers(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], workers: str
) -> None:
    """Catches --cell-timeout being ignored in-process (--workers 1 ran a hung cell for ever).

    Each lbtest-slow cell sleeps 40 x 10 ms: a 0.1 s timeout must stop the first one.
    """
    argv = ["leaderboard", "--profile", "lbtest-slow", "--import", "test_leaderboard"]
    argv += ["--agents", "slow", "--out", str(tmp_path), "--no-plots", "--workers", workers]
    t0 = time.monotonic()
    assert cli.main([*argv, "--cell-timeout", "0.1"]) == 2
    err = capsys.readouterr().err.strip()
    assert (
        err.startswith(
            "medrob leaderboard: error: --cell-timeout: no cell finished within 0.1 s (in flight: "
            f"{PLAIN} slow seed 0"
        )
        and "\n" not in err
    )
    assert time.monotonic() - t0 < 30
    assert not list((tmp_path / "cache").glob("*.json"))  # the interrupted cell is not cached


def test_cell_timeout_off_the_main_thread_runs_in_a_worker(tmp_path: Path) -> None:
    """Off the main thread no SIGALRM can be set: one worker process keeps the timeout."""
    from medrob_gym.leaderboard.backends import CellTimeoutError, run_cells

    cells = build_cells(PROFILES["lbtest-slow"], agents=["slow"], imports=["test_leaderboard"])
    caught: list[BaseException] = []

    def target() -> None:
        try:
            run_cells(cells[:2], workers=1, timeout_s=0.2, progress=False)
        except BaseException as exc:
            caught.append(exc)

    import threading

    thread = threading.Thread(target=target)
    thread.start()
    thread.join(timeout=60)
    assert not thread.is_alive()
    assert len(caught) == 1 and isinstance(caught[0], CellTimeoutError), caught


def test_a_nan_in_expected_json_is_a_config_error_not_a_pass(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Catches the gate comparing NaN as "not worse" (every check passed)."""
    out, expected = tmp_path / "out", tmp_path / "expected.json"
    base = ("--agents", "hold", "--envs", PLAIN, "--workers", "1", "--out", str(out), "--no-plots")
    assert _cli(*base, "--check", str(expected), "--update-expected") == 0
    doc = json.loads(expected.read_text())
    doc["rows"][0]["return_mean"] = float("nan")
    expected.write_text(json.dumps(doc))  # NaN: what json.dumps writes by default
    capsys.readouterr()
    assert _cli(*base, "--check", str(expected)) == 2
    err = capsys.readouterr().err.strip()
    # the gate's schema check ("must be a finite number, got nan") or, reading the file
    # strictly (gate.load_expected), the JSON parser ("NaN is not a JSON number")
    assert "must be a finite number, got nan" in err or "NaN is not a JSON number" in err, err
    assert err.startswith("medrob leaderboard: error: ") and "\n" not in err


def test_builtin_profiles_score_the_test_split_and_every_test_recording_whole(
    tmp_path: Path,
) -> None:
    from medrob_gym.leaderboard.grid import WHOLE_TRACE_S

    quick, full = PROFILES["quick"], PROFILES["full"]
    for plan in quick.envs:
        assert len(plan.seeds) == 10 and len(full.plan(plan.env_id).seeds) == 50
    cells = build_cells(quick, envs=["Tracking-v1"], agents=["none"])
    rec = [c for c in cells if c.dataset == "extmarker"]
    syn = [c for c in cells if c.dataset == "synthetic"]
    # six test recordings (sessions 1522 and 1536), each once and whole: trace k is episode k
    assert [(c.seed, c.options) for c in rec] == [(k, {"trace": k}) for k in range(6)]
    assert all(
        c.env_kwargs == {"dataset": "extmarker", "split": "test", "episode_s": WHOLE_TRACE_S}
        for c in rec
    )
    assert [c.seed for c in syn] == list(range(10)) and all(c.options is None for c in syn)
    assert all(c.env_kwargs == {"dataset": "synthetic", "split": "test"} for c in syn)
    # a user's folder has no split: every file whole, once
    for name in ("a", "b"):
        t = np.arange(0.0, 20.0, 0.1)
        np.savetxt(tmp_path / f"{name}.csv", np.c_[t, np.sin(t)], delimiter=",")
    mine = build_cells(quick, envs=["Tracking-v1"], agents=["none"], data=[tmp_path])
    assert [c.options for c in mine] == [{"trace": 0}, {"trace": 1}]
    assert all("split" not in c.env_kwargs for c in mine)
    assert rec[0].label().endswith("seed 0 trace 0")
    assert rec[0].as_dict()["options"] == {"trace": 0}


# -- fixes from the user test of the wheel ------------------------------------------------------


def _traces(folder: Path, n: int = 1) -> Path:
    folder.mkdir(parents=True)
    for k in range(n):
        t = np.arange(0.0, 20.0, 0.1)
        np.savetxt(folder / f"t{k}.csv", np.c_[t, np.sin(t + k)], delimiter=",")
    return folder


@pytest.mark.parametrize("name", ["extmarker", "synthetic"])
def test_a_data_folder_named_like_a_builtin_dataset_is_its_own_dataset(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], name: str
) -> None:
    """Caught: ``--data ./extmarker`` (one folder, named like the bundled recordings) was
    refused with "two datasets would be called 'extmarker'; rename one of the folders"."""
    folder = _traces(tmp_path / name, 2)
    label = f"{name} (folder)"
    # the real Tracking env: a folder is played whole, once per file, also one named synthetic
    cells = build_cells(PROFILES["quick"], envs=["Tracking-v1"], agents=["none"], data=[folder])
    assert {c.dataset for c in cells} == {label}
    assert [c.options for c in cells] == [{"trace": 0}, {"trace": 1}]
    builtin = build_cells(PROFILES["quick"], envs=["Tracking-v1"], agents=["none"])
    assert {cell_key(c) for c in cells}.isdisjoint(cell_key(c) for c in builtin)
    # the CLI: the rows say which dataset they are, apart from the built-in one
    out = tmp_path / "out"
    argv = ("--envs", WALK, "--agents", "hold", "--workers", "1", "--no-plots", "--out", str(out))
    assert _cli(*argv, "--data", str(folder)) == 0
    rows = json.loads((out / "leaderboard.json").read_text())["rows"]
    assert {r["dataset"] for r in rows} == {label}
    assert f"dataset `{label}`" in (out / "leaderboard.md").read_text()
    # two folders of one name: the message says so, and names the second one
    other = _traces(tmp_path / "copy" / name)
    capsys.readouterr()
    assert _cli(*argv, "--data", str(folder), str(other)) == 2
    err = capsys.readouterr().err.strip()
    assert err == (
        f"medrob leaderboard: error: --data: two of the folders given would both be called "
        f"{label!r} (the second: {other}); rename one of them"
    )


def test_a_subset_check_and_update_keep_the_ranks_of_the_whole_table(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Caught: ``--agents random --check`` failed on "rank changed: expected 3, got 1" (ranks
    within the subset), and ``--agents random --update-expected`` wrote rank 1 for random, so
    the next full run's gate failed."""
    out, expected = tmp_path / "out", tmp_path / "expected.json"
    base = ("--envs", PLAIN, "--workers", "1", "--out", str(out), "--no-plots")
    every = ("--agents", "random", "hold", "drift")
    assert _cli(*base, *every, "--check", str(expected), "--update-expected") == 0
    ranks = {r["agent"]: r["rank"] for r in json.loads(expected.read_text())["rows"]}
    assert ranks["random"] == 3
    capsys.readouterr()
    assert _cli(*base, "--agents", "random", "--check", str(expected)) == 0
    text = capsys.readouterr().out
    assert "leaderboard gate: PASSED" in text and "1 of the table's 3 agents ran" in text
    assert _cli(*base, "--agents", "random", "--check", str(expected), "--update-expected") == 0
    assert "ranks of its rows were recomputed" in capsys.readouterr().out
    again = {r["agent"]: r["rank"] for r in json.loads(expected.read_text())["rows"]}
    assert again == ranks
    assert _cli(*base, *every, "--check", str(expected)) == 0  # the full gate still passes


def test_update_expected_refuses_to_write_into_an_installed_package(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """Caught: ``--check --update-expected`` (no FILE) wrote into site-packages' copy."""
    from medrob_gym.commands import leaderboard as command

    site = tmp_path / "lib" / "site-packages" / "medrob_gym" / "leaderboard" / "expected.json"
    site.parent.mkdir(parents=True)
    site.write_text("{}")
    out = tmp_path / "out"
    argv = ("--envs", PLAIN, "--agents", "hold", "--workers", "1", "--no-plots", "--out", str(out))
    monkeypatch.setattr(command, "_shipped_expected", lambda: site)
    assert _cli(*argv, "--check", "--update-expected") == 2
    err = capsys.readouterr().err.strip()
    assert err == (
        f"medrob leaderboard: error: --update-expected: {site.resolve()} is the expected scores "
        "shipped with the installed package (in site-packages); write your own file instead: "
        "--check FILE --update-expected (and check with --check FILE)"
    )
    assert site.read_text() == "{}" and not out.exists()  # refused before running
    named = site.parent / "mine.json"  # a file named inside site-packages: likewise
    assert _cli(*argv, "--check", str(named), "--update-expected") == 2
    assert "a file inside an installed package" in capsys.readouterr().err
    # an installed copy outside site-packages (no source checkout around it): refused too
    loose = tmp_path / "prefix" / "medrob_gym" / "leaderboard" / "expected.json"
    loose.parent.mkdir(parents=True)
    monkeypatch.setattr(command, "_shipped_expected", lambda: loose)
    assert _cli(*argv, "--check", "--update-expected") == 2
    assert "(not in a source checkout)" in capsys.readouterr().err
    # a source checkout's file is the one to update (make leaderboard ... --update-expected)
    (tmp_path / "prefix" / "pyproject.toml").write_text("[project]\nname = 'medrob_gym'\n")
    assert _cli(*argv, "--check", "--update-expected") == 0
    assert json.loads(loose.read_text())["rows"][0]["agent"] == "hold"


def _png(path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(b"\x89PNG\r\n\x1a\n")
    return path


def test_a_run_into_an_earlier_out_folder_removes_only_its_own_stale_outputs(
    tmp_path: Path,
) -> None:
    """Caught: after a Walk run, a Plain-only run into the same --out left the Walk plots and
    replays there, which its index.html and JSON do not describe."""
    from medrob_gym.leaderboard.report import prune_stale_outputs

    stale = [
        _png(tmp_path / "plots" / "lbtest-walk-v0-returns.png"),
        _png(tmp_path / "plots" / "lbtest-walk-v0-episode.png"),
        _png(tmp_path / "replays" / "LBTest_Walk-v0-synthetic-drift.png"),
    ]
    mine = [
        _png(tmp_path / "plots" / "my plot.png"),
        _png(tmp_path / "plots" / "Overview.png"),
        _png(tmp_path / "replays" / "figure.png"),
        tmp_path / "plots" / "notes.txt",
        tmp_path / "replays" / "keep" / "LBTest_Walk-v0-synthetic-drift.png",
    ]
    mine[3].write_text("mine")
    _png(mine[4])
    # a run with a failed cell keeps what it did not rewrite
    lb = _run(tmp_path, envs=[PLAIN], agents=["hold", "crash"], plots=True)
    assert lb.errors and all(p.exists() for p in stale)
    lb = _run(tmp_path, envs=[PLAIN], agents=["hold", "drift"], plots=True)
    assert not lb.errors
    assert not any(p.exists() for p in stale)
    assert all(p.exists() for p in mine)
    assert (tmp_path / "plots" / "lbtest-plain-v0-returns.png").is_file()
    assert (tmp_path / "index.html").is_file()
    # --no-plots --no-html: this run's outputs are the JSON and the Markdown only
    _run(tmp_path, envs=[PLAIN], agents=["hold"], plots=False, html=False)
    assert not (tmp_path / "plots" / "lbtest-plain-v0-returns.png").exists()
    assert not (tmp_path / "index.html").exists()
    assert all(p.exists() for p in mine)
    # an index.html the leaderboard did not write is kept
    (tmp_path / "index.html").write_text("<html><title>my site</title></html>")
    assert prune_stale_outputs(tmp_path, []) == []
    assert (tmp_path / "index.html").exists()


def test_the_docs_commands_name_envs_of_the_profile_and_its_seeds() -> None:
    """Caught: docs/leaderboard.md said ``--envs Tracking-v0`` (not in the profile: an error)
    and seeds 0-2 / 0-9 for quick / full (the code runs 0-9 / 0-49)."""
    import re

    from medrob_gym.leaderboard.grid import resolve_env_ids

    text = (TESTS.parent / "docs" / "leaderboard.md").read_text(encoding="utf-8")
    named = re.findall(r"--envs ((?:[\w/.-]+-v\d+ ?)+)", text)
    named += [" ".join(re.findall(r'"([^"]+)"', m)) for m in re.findall(r"envs=\[([^]]*)\]", text)]
    assert len(named) >= 2
    for ids in named:
        resolve_env_ids(PROFILES["quick"], ids.split())  # raises on an id not in the profile
    for name in ("quick", "full"):
        seeds = PROFILES[name].envs[0].seeds
        assert f"| `{name}` | {seeds[0]} … {seeds[-1]} |" in text
        assert f"{len(build_cells(PROFILES[name]))} cells" in text
    register = re.findall(r'register_agent\("([^"]+)"', text)
    assert register and all(e in [p.env_id for p in PROFILES["quick"].envs] for e in register)


def test_an_env_of_another_version_says_the_profile_does_not_score_it() -> None:
    with pytest.raises(
        InvalidArgumentError,
        match=r"^--envs: MedRob/Tracking-v0 is registered, but profile 'quick' does not score "
        r"it; available: MedRob/Tracking-v1, ",
    ):
        resolve = build_cells(PROFILES["quick"], envs=["Tracking-v0"])
        del resolve


def test_the_repairs_of_a_data_folder_are_told_once_per_file(tmp_path: Path) -> None:
    """Caught: a --data folder's DataRepairWarning came again from every env made (the grid's
    trace listing, each cell, each replay): 5 times for one file and two agents."""
    folder = _traces(tmp_path / "mine", 2)
    with (folder / "t1.csv").open("a") as fh:  # a sentinel row: removed and reported
        fh.write("0,0\n")
    with pytest.warns(DataRepairWarning) as caught:
        run_leaderboard(
            "quick",
            out=tmp_path / "out",
            envs=["Tracking-v1"],
            agents=["none", "rls"],
            data=[folder],
            workers=1,
            progress=False,
        )
    repairs = [str(w.message) for w in caught if issubclass(w.category, DataRepairWarning)]
    assert repairs == [f"{folder / 't1.csv'}: removed the all-zero sentinel row (line 201)"]
