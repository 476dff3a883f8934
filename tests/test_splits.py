"""The train/test splits are disjoint, complete and stable."""

from __future__ import annotations

import numpy as np

from medrob_gym.signals import load_dataset
from medrob_gym.signals.splits import (
    EXTMARKER_SESSIONS,
    SPLITS,
    recording_of,
    split_rng,
    split_traces,
)


def test_recordings_split_by_session_disjoint_and_complete() -> None:
    traces = load_dataset("extmarker")
    parts = {s: split_traces(traces, s) for s in SPLITS}
    names = {s: {t.name for t in parts[s]} for s in SPLITS}
    assert not names["train"] & names["test"]
    assert names["train"] | names["test"] == {t.name for t in traces}
    sessions = {s: {recording_of(t) for t in parts[s]} for s in SPLITS}
    assert not sessions["train"] & sessions["test"]  # no marker of a test session is trained on
    assert sessions == {s: set(EXTMARKER_SESSIONS[s]) for s in SPLITS}
    assert [len(parts[s]) for s in SPLITS] == [12, 6]  # three markers per session


def test_seed_streams_of_the_splits_never_share_a_draw() -> None:
    train = np.array([split_rng("train", k).random(4) for k in range(200)])
    test = np.array([split_rng("test", k).random(4) for k in range(200)])
    assert not np.isin(train, test).any()
    # each episode seed is its own stream, and reproducible
    assert len({tuple(r) for r in train}) == 200
    np.testing.assert_array_equal(split_rng("test", 7).random(4), test[7])


# -- the envs' split argument -------------------------------------------------------------------


def _pid_plant(split: str | None, seed: int) -> tuple[float, ...]:
    import dataclasses

    import gymnasium as gym

    env = gym.make("MedRob/PIDTuning-v0", split=split)
    env.reset(seed=seed)
    return tuple(float(v) for v in dataclasses.astuple(env.unwrapped.plant))


def _teleop_master(split: str | None, seed: int) -> np.ndarray:
    import gymnasium as gym

    env = gym.make("MedRob/Teleop-v0", split=split)
    env.reset(seed=seed)
    return np.array(env.unwrapped._intended[:50])


def test_env_splits_draw_disjoint_episodes_and_none_keeps_the_original_draws() -> None:
    import gymnasium as gym

    for seed in (0, 1):
        assert _pid_plant("train", seed) != _pid_plant("test", seed)
        assert not np.array_equal(_teleop_master("train", seed), _teleop_master("test", seed))
        # reproducible per split and seed
        assert _pid_plant("test", seed) == _pid_plant("test", seed)
    # split=None is the original env: same draws as without the argument
    plain = gym.make("MedRob/PIDTuning-v0")
    plain.reset(seed=3)
    import dataclasses

    assert _pid_plant(None, 3) == tuple(
        float(v) for v in dataclasses.astuple(plain.unwrapped.plant)
    )
    assert np.array_equal(_teleop_master(None, 3), _teleop_master(None, 3))


def test_changing_the_train_stream_leaves_a_test_score_unchanged(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    import medrob_gym.signals.splits as splits

    test_before, train_before = _pid_plant("test", 5), _pid_plant("train", 5)
    original = splits.split_seed_sequence

    def other_train(split: str) -> np.random.SeedSequence:
        if split == "train":
            return np.random.SeedSequence(12345, spawn_key=(0,))
        return original(split)

    monkeypatch.setattr(splits, "split_seed_sequence", other_train)
    assert _pid_plant("train", 5) != train_before  # the train draws did change
    assert _pid_plant("test", 5) == test_before  # and the test draws did not


def test_a_bad_split_is_refused() -> None:
    import gymnasium as gym
    import pytest

    from medrob_gym.errors import InvalidArgumentError

    for env_id in ("MedRob/PIDTuning-v0", "MedRob/Teleop-v0"):
        with pytest.raises(InvalidArgumentError, match=r"^split"):
            gym.make(env_id, split="validation")
