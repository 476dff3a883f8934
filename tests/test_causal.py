"""The single rule for recorded data: the value at t is the newest recorded sample at or before t."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from medrob_gym.errors import InvalidArgumentError
from medrob_gym.signals.causal import hold, newest_at_or_before


@st.composite
def _recording(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray, float]:
    n = draw(st.integers(2, 60))
    gaps = draw(st.lists(st.floats(0.01, 0.5), min_size=n - 1, max_size=n - 1))
    t = np.concatenate([[0.0], np.cumsum(gaps)])
    values = np.asarray(draw(st.lists(st.floats(-50, 50), min_size=n, max_size=n)))
    tau = draw(st.floats(0.0, float(t[-1])))
    return t, values[:, None], tau


@settings(max_examples=200, deadline=None)
@given(_recording(), st.floats(-1e3, 1e3))
def test_perturbing_samples_after_tau_changes_nothing_held_at_or_before_tau(rec, delta) -> None:  # type: ignore[no-untyped-def]
    t, v, tau = rec
    q = np.linspace(0.0, t[-1], 97)
    held, age = hold(t, v, q)
    v2 = v.copy()
    v2[t > tau] += delta + 1.0  # every recorded sample after tau changes
    held2, age2 = hold(t, v2, q)
    seen = q <= tau
    np.testing.assert_array_equal(held[seen], held2[seen])
    np.testing.assert_array_equal(age, age2)
    assert np.all(age >= 0.0)


def test_a_sample_at_the_query_time_is_seen_and_the_next_is_not() -> None:
    t = np.array([0.0, 0.1, 0.2, 0.3])
    # off-by-one bugs (side="left", or +1) shift one of these
    assert newest_at_or_before(t, np.array([0.1, 0.1 + 1e-6, 0.2 - 1e-6])).tolist() == [1, 1, 1]
    # a grid built as t0 + k / rate lands a hair below a recorded time: still "at" it
    assert newest_at_or_before(t, np.array([3 * (1 / 10) - 1e-12])).tolist() == [3]


def test_held_ramp_lags_by_exactly_the_age() -> None:
    # a recorded ramp x = 2 t at 10 Hz, held on a 26 Hz grid: x_true(t) - held = 2 * age
    t = np.arange(0.0, 5.0, 0.1)
    q = np.arange(0.0, 4.9, 1 / 26)
    held, age = hold(t, 2.0 * t[:, None], q)
    np.testing.assert_allclose(2.0 * q - held[:, 0], 2.0 * age, atol=1e-12)
    assert age.max() == pytest.approx(0.1, abs=1 / 26)
    assert age.max() < 0.1


def test_nothing_is_seen_before_the_first_sample() -> None:
    with pytest.raises(InvalidArgumentError, match=r"^t_query_s: .* before the first recorded"):
        hold(np.array([1.0, 2.0]), np.zeros((2, 1)), np.array([0.5, 1.5]))
    with pytest.raises(InvalidArgumentError, match="strictly increasing"):
        newest_at_or_before(np.array([0.0, 0.2, 0.1]), np.array([0.0]))


@settings(max_examples=25, deadline=None)
@given(st.floats(5.0, 40.0), st.integers(0, 2**31 - 1))
def test_medrob_predict_inputs_and_predictions_never_use_a_later_sample(
    tau: float, seed: int
) -> None:
    # the protocol of `medrob predict` on an irregular ~10 Hz recording: perturbing every
    # recorded sample after tau changes no grid input and no prediction made at a grid time <= tau
    from medrob_gym.predictors import make_predictor
    from medrob_gym.predictors.protocol import uniform
    from medrob_gym.signals import Trace

    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.choice([0.1, 0.1167], size=500))
    pos = np.stack([5 * np.sin(2 * np.pi * t / 4), np.cos(t), 0.1 * t], axis=1)
    other = pos.copy()
    other[t > tau] += rng.normal(0, 3, size=other[t > tau].shape)
    a = uniform(Trace("a", t, pos, 10.0))
    b = uniform(Trace("b", t, other, 10.0))
    seen = a.t_s <= tau
    np.testing.assert_array_equal(a.position_mm[seen], b.position_mm[seen])
    p = make_predictor("nlms", horizon=4, sample_rate_hz=10.0)
    np.testing.assert_array_equal(
        p.predict_trace(a.position_mm)[seen], p.predict_trace(b.position_mm)[seen]
    )
