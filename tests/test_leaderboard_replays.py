"""Replay strips of the web page: the top agents of each table, their scored episode."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from medrob_gym.leaderboard.grid import PROFILES, build_cells
from medrob_gym.leaderboard.replays import (
    FRAMES,
    ReplayWarning,
    frame_steps,
    replay_frames,
    write_replays,
)


def test_frame_steps_end_at_the_last_step_and_never_repeat() -> None:
    for n in (1, 2, 3, 7, 10, 600):
        steps = frame_steps(n)
        assert steps[-1] == n and steps == sorted(set(steps))
        assert len(steps) == min(FRAMES, n) and steps[0] >= 1


def _cells(agents: list[str]) -> list:  # type: ignore[type-arg]
    cells = build_cells(PROFILES["quick"], envs=["Tracking-v1"], agents=agents)
    # short: the first 40 s of each recording (a replay shows at most MAX_STEPS steps anyway)
    return [
        dataclasses.replace(c, env_kwargs_json=json.dumps({**c.env_kwargs, "episode_s": 40.0}))
        for c in cells
        if c.dataset == "extmarker"
    ]


def test_the_top_three_of_a_table_get_a_strip_of_their_first_episode(tmp_path: Path) -> None:
    agents = ["none", "nlms", "mulin", "random"]
    cells = _cells(agents)
    rows = [
        {"env": "MedRob/Tracking-v1", "dataset": "extmarker", "agent": a, "rank": r}
        for a, r in (("nlms", 1), ("mulin", 2), ("none", 3), ("random", 4))
    ]
    strips = write_replays(tmp_path, rows, cells)
    listed = strips[("MedRob/Tracking-v1", "extmarker")]
    assert [a for _, a in listed] == ["nlms", "mulin", "none"]  # rank order, random left out
    import imageio.v3 as iio

    for rel, _ in listed:
        img = iio.imread(tmp_path / rel)
        assert img.ndim == 3 and 100 <= img.shape[0] <= 400
        assert img.shape[1] > 3 * img.shape[0]  # four frames side by side
        assert img.std() > 5  # not blank
    assert not list((tmp_path / "replays").glob("*random*"))
    # the replay plays the scored episode: its reset options (trace) matter
    first = next(c for c in cells if c.agent == "none" and c.seed == 0)
    other = next(c for c in cells if c.agent == "none" and c.seed == 5)
    a, b = replay_frames(first), replay_frames(first)
    np.testing.assert_array_equal(a[-1], b[-1])  # deterministic
    assert not np.array_equal(a[-1], replay_frames(other)[-1])


def test_an_agent_that_fails_loses_only_its_replay(tmp_path: Path) -> None:
    cells = _cells(["none"])
    broken = [dataclasses.replace(c, agent="no-such-agent") for c in cells]
    rows = [{"env": "MedRob/Tracking-v1", "dataset": "extmarker", "agent": "no-such-agent"}]
    with pytest.warns(ReplayWarning, match="no-such-agent.*no replay"):
        assert write_replays(tmp_path, rows, broken) == {}


def test_a_rerun_keeps_its_own_replays_and_deletes_the_stale_ones(tmp_path: Path) -> None:
    """Caught: a PIDTuning run into the --out of a Tracking run kept replays/*Tracking*."""
    from medrob_gym.leaderboard import run_leaderboard

    stale = tmp_path / "replays" / "MedRob_Tracking-v1-extmarker-nlms.png"
    stale.parent.mkdir(parents=True)
    stale.write_bytes(b"\x89PNG\r\n\x1a\n")
    lb = run_leaderboard(
        "quick", out=tmp_path, envs=["PIDTuning-v0"], agents=["random"], workers=1, progress=False
    )
    assert not lb.errors and not stale.exists()
    page = (tmp_path / "index.html").read_text()
    replays = sorted(p.name for p in (tmp_path / "replays").iterdir())
    assert replays == ["MedRob_PIDTuning-v0-all-random.png"]
    assert f"replays/{replays[0]}" in page
    plots = sorted(p.name for p in (tmp_path / "plots").iterdir())
    assert plots == ["medrob-pidtuning-v0-episode.png", "medrob-pidtuning-v0-returns.png"]
