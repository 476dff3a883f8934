"""The train/test splits are disjoint, complete and stable."""

from __future__ import annotations

import numpy as np

from medrob_gym.signals import load_dataset
from medrob_gym.signals.splits import (
    EXTMARKER_SESSIONS,
    SPLIT_ENTROPY,
    SPLITS,
    episode_rng,
    recording_of,
    split_rng,
    split_seed_sequence,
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


# -- the documented definitions, written out (README "Train and test splits", the module doc) ---

_TRAIN_FILES = (
    "201205101519-LAC-1-T-222-6",
    "201205101519-UAC-1-T-222-6",
    "201205101519-UCC-1-T-222-6",
    "201205101534-LAC-1-NO-130-6",
    "201205101534-UAC-1-NO-130-6",
    "201205101534-UCC-1-NO-130-6",
    "201205101541-LAC-1-N-130-6",
    "201205101541-UAC-1-N-130-6",
    "201205101541-UCC-1-N-130-6",
    "201205111055-LAC-1-N-117-6",
    "201205111055-LAR-1-N-117-6",
    "201205111055-UAR-1-N-117-6",
)
_TEST_FILES = (
    "201205101522-LAC-1-N-138-6",
    "201205101522-UAC-1-N-138-6",
    "201205101522-UCC-1-N-138-6",
    "201205101536-LAC-1-LT-142-6",
    "201205101536-UAC-1-LT-142-6",
    "201205101536-UCC-1-LT-142-6",
)


def test_the_documented_sessions_and_files_of_each_split() -> None:
    # catches: a session moved to the other split (a test recording trained on), a session
    # dropped, the split names swapped or renamed, a reordered split (the table of the README)
    assert SPLITS == ("train", "test")
    assert EXTMARKER_SESSIONS == {
        "train": ("201205101519", "201205101534", "201205101541", "201205111055"),
        "test": ("201205101522", "201205101536"),
    }
    traces = load_dataset("extmarker")
    assert tuple(t.name for t in split_traces(traces, "train")) == _TRAIN_FILES
    assert tuple(t.name for t in split_traces(traces, "test")) == _TEST_FILES
    # "in their order": the input order is kept, not re-sorted
    backwards = tuple(reversed(traces))
    assert tuple(t.name for t in split_traces(backwards, "test")) == _TEST_FILES[::-1]
    # the module doc: one "N" (138 s) and one "LT" (142 s) test session, the longest (222 s)
    # recording is trained on
    assert {"-".join(n.split("-")[3:5]) for n in _TEST_FILES} == {"N-138", "LT-142"}
    assert max(traces, key=lambda t: t.duration_s).name in _TRAIN_FILES


def test_split_seed_sequences_are_spawn_keys_0_and_1_of_the_documented_entropy() -> None:
    # catches: another entropy, the spawn keys swapped or shared (one stream for both splits),
    # the episode seed not appended to the split's spawn key (module doc: "spawn keys 0 and 1
    # of the entropy SPLIT_ENTROPY"; gru_pretrain documents split_rng("train", k))
    assert SPLIT_ENTROPY == 20_260_101
    for key, split in enumerate(("train", "test")):
        root = split_seed_sequence(split)
        assert (root.entropy, root.spawn_key) == (20_260_101, (key,))
        # numpy's own spawn tree: child `key` of the entropy, then its child `seed`
        child = np.random.SeedSequence(20_260_101).spawn(2)[key]
        for seed in (0, 5, 2**40):
            expected = np.random.default_rng(
                np.random.SeedSequence(20_260_101, spawn_key=(key, seed))
            )
            got = split_rng(split, seed).random(3)
            np.testing.assert_array_equal(got, expected.random(3))
        np.testing.assert_array_equal(
            split_rng(split, 5).random(3), np.random.default_rng(child.spawn(6)[5]).random(3)
        )


def test_episode_rng_of_a_seeded_reset_is_the_split_stream_of_that_seed() -> None:
    # catches: the reset seed ignored (the episode index drawn from the env's generator even
    # when seeded), or the env's generator consumed by a seeded split reset
    g = np.random.default_rng(5)
    state = g.bit_generator.state
    assert episode_rng(None, 3, g) is g
    for split in SPLITS:
        for seed in (0, 3):
            np.testing.assert_array_equal(
                episode_rng(split, seed, g).random(4), split_rng(split, seed).random(4)
            )
    assert g.bit_generator.state == state


def test_episode_rng_of_an_unseeded_reset_draws_the_index_from_the_env_generator() -> None:
    # catches: a narrower index range (2 * 62: only 124 distinct unseeded episodes, so long
    # training runs repeat patients) or another draw (2**63), which would change every
    # unseeded episode after a seeded reset. Index of default_rng(5).integers(2**62), pinned:
    np.testing.assert_array_equal(
        episode_rng("train", None, np.random.default_rng(5)).random(4),
        split_rng("train", 3712420728229738858).random(4),
    )
    g = np.random.default_rng(0)
    heads = {float(episode_rng("test", None, g).random()) for _ in range(300)}
    assert len(heads) == 300  # a new episode each unseeded reset


def test_a_bad_split_name_is_refused_with_the_argument_named() -> None:
    import pytest

    from medrob_gym.errors import InvalidArgumentError

    # catches: the error message naming another argument (or None) than `split`
    msg = r"^split: must be one of 'train', 'test'; got 'validation'$"
    traces = load_dataset("extmarker")
    with pytest.raises(InvalidArgumentError, match=msg):
        split_traces(traces, "validation")
    with pytest.raises(InvalidArgumentError, match=msg):
        split_seed_sequence("validation")
    with pytest.raises(InvalidArgumentError, match=msg):
        split_rng("validation", 0)
    with pytest.raises(InvalidArgumentError, match=msg):
        episode_rng("validation", None, np.random.default_rng(0))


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


# -- Correlation-v0 -----------------------------------------------------------------------------


def _correlation_patient(split: str | None, seed: int, **kwargs: object) -> np.ndarray:
    """The synthetic patient of the episode reset with ``seed``: its internal target trace and
    its initial X-rays (what a train/test leak would share)."""
    import gymnasium as gym

    env = gym.make("MedRob/Correlation-v0", split=split, episode_s=5.0, **kwargs)
    _, info = env.reset(seed=seed)
    ep = env.unwrapped._episode
    return np.concatenate([ep["target_mm"].ravel(), info["xray_history_mm"].ravel()])


def test_correlation_train_and_test_patients_are_disjoint() -> None:
    # catches: both splits drawing from the env's own generator (split ignored), or from one
    # stream (same spawn key): then the patient of seed k would be the same in both
    train = np.array([_correlation_patient("train", k)[:40] for k in range(20)])
    test = np.array([_correlation_patient("test", k)[:40] for k in range(20)])
    assert not np.isin(train, test).any()  # no trace sample of a train patient in the test set
    assert len({tuple(r) for r in train}) == 20  # each seed its own patient


def test_correlation_split_none_keeps_the_v0_numbers() -> None:
    import gymnasium as gym

    # pinned from version 0.1 (before `split` existed): catches a changed draw order, or
    # split=None drawing from a split stream
    env = gym.make("MedRob/Correlation-v0", split=None)
    env.reset(seed=3)
    total = 0.0
    for _ in range(40):
        obs, r, _, _, info = env.step(np.full(1, 0.1, np.float32))
        total += float(r)
    assert total == -135.4789119844431
    assert float(obs.astype(np.float64).sum()) == 0.15206965245306492
    assert float(info["xray_mm"][0]) == 0.26306722794797516
    assert float(env.unwrapped.reference_mm[0]) == -5.697340792203491


def test_correlation_split_episodes_are_reproducible_and_differ_between_splits() -> None:
    import gymnasium as gym

    # same split + seed: the same episode (catches a split stream keyed on something else,
    # e.g. the env's generator state instead of the reset seed)
    np.testing.assert_array_equal(_correlation_patient("test", 4), _correlation_patient("test", 4))
    assert not np.array_equal(_correlation_patient("train", 4), _correlation_patient("test", 4))
    # a split stream is not the original stream of the same seed
    assert not np.array_equal(_correlation_patient("test", 4), _correlation_patient(None, 4))
    # an unseeded reset draws its episode seed from the env's generator: reproducible after a
    # seeded reset, and a new patient each episode
    env = gym.make("MedRob/Correlation-v0", split="train", episode_s=5.0)
    runs = []
    for _ in range(2):
        env.reset(seed=9)
        env.reset()
        runs.append(env.unwrapped._episode["target_mm"].copy())
    np.testing.assert_array_equal(runs[0], runs[1])
    env.reset(seed=9)
    assert not np.array_equal(runs[0], env.unwrapped._episode["target_mm"])


def test_a_bad_correlation_split_is_refused() -> None:
    import gymnasium as gym
    import pytest

    from medrob_gym.errors import InvalidArgumentError

    for bad in ("validation", "Train", 1):
        with pytest.raises(InvalidArgumentError, match=r"^split"):
            gym.make("MedRob/Correlation-v0", split=bad)
