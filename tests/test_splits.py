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
