"""The shared Predictor API of ``medrob_gym.predictors.base`` against independent expectations.

A tiny test-only predictor (``_LagSum``) keeps its past in ``_History`` and uses the default
``_run`` loop, so every number below is checked against a hand-written per-sample loop.
"""

from __future__ import annotations

import re
from typing import Any

import numpy as np
import pytest

from medrob_gym.errors import InvalidArgumentError
from medrob_gym.predictors.base import (
    Predictor,
    _History,
    _same,
    check_half_open,
    check_sequence,
    lagged,
)
from medrob_gym.typing import FloatArray


class _LagSum(Predictor):
    """``ŷ = y[n] + 10 * y[n - horizon] + 1000 * n`` (older samples hold ``y[0]``)."""

    def _start(self, n_streams: int, n_axes: int) -> None:
        self.history_ = _History(self.horizon + 1, (n_streams, n_axes))

    def _step(self, y: FloatArray) -> FloatArray:
        self.history_.push(y)
        return self.history_.lag(0) + 10.0 * self.history_.lag(self.horizon) + 1000.0 * self.n_seen_


def _by_hand(trace: list[list[float]], horizon: int) -> list[list[float]]:
    """The per-sample loop of ``_LagSum`` on one stream, in plain Python."""
    out = []
    for n, y in enumerate(trace):
        old = trace[max(n - horizon, 0)]
        out.append([y[a] + 10.0 * old[a] + 1000.0 * n for a in range(len(y))])
    return out


_Y = np.array(
    [
        [[1.0, 2.0], [3.0, 5.0], [7.0, 11.0], [13.0, 17.0]],
        [[-1.0, 0.5], [4.0, 8.0], [0.0, 2.0], [6.0, 1.0]],
    ]
)  # (S=2, T=4, d=2)


def _raises(match: str) -> Any:
    return pytest.raises(InvalidArgumentError, match="^" + re.escape(match) + "$")


# Bug: changed defaults (horizon 2, 27 Hz) or a wrong dt_s formula.
def test_defaults_and_dt_s() -> None:
    p = Predictor()
    assert p.get_params() == {"horizon": 1, "sample_rate_hz": 26.0}
    assert p.dt_s == 1.0 / 26.0
    assert Predictor(sample_rate_hz=4).dt_s == 0.25
    assert repr(Predictor(horizon=3)) == "Predictor(horizon=3)"


# Bug: horizon minimum off by one / unchecked, wrong parameter names in the messages.
@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"horizon": 0}, "horizon: must be >= 1, got 0"),
        ({"horizon": 1.5}, "horizon: expected an integer, got 1.5"),
        ({"sample_rate_hz": 0}, "sample_rate_hz: must be finite and > 0, got 0"),
        ({"sample_rate_hz": "x"}, "sample_rate_hz: expected a number, got 'x'"),
    ],
)
def test_bad_hyperparameters_are_refused_at_first_data(
    kwargs: dict[str, Any], message: str
) -> None:
    p = _LagSum(**kwargs)  # only stored in __init__
    with _raises(message):
        p.update([1.0])
    with _raises(message):
        p.predict_streams(np.zeros((1, 2, 1)))


# Bug: horizon=1 refused (minimum 2) or the check dropped.
def test_horizon_one_is_accepted() -> None:
    np.testing.assert_array_equal(_LagSum(horizon=1).update([2.0]), [22.0])


# Bug: reset deleting hyperparameters / dunder-like names, keeping learned state, not returning self.
def test_reset_forgets_only_learned_state() -> None:
    p = _LagSum(horizon=2)
    p.update([1.0])
    p.__dict__["__meta__"] = 1
    assert p.is_started
    assert p.reset() is p
    assert not p.is_started
    assert not hasattr(p, "history_") and not hasattr(p, "n_streams_") and not hasattr(p, "n_axes_")
    assert p.horizon == 2 and p.sample_rate_hz == 26.0
    assert p.__dict__["__meta__"] == 1


# Bug: set_params refusing nothing / everything on a started predictor, wrong message.
def test_set_params_on_a_started_predictor() -> None:
    p = _LagSum(horizon=2)
    assert p.set_params(horizon=3) is p  # not started: allowed
    assert p.horizon == 3
    p.update([1.0])
    p.update([2.0])
    with _raises(
        "set_params: _LagSum has seen 2 samples with horizon=3; its learned state is built for "
        "these values, so call reset() first (p.reset().set_params(...)) to start over with the new ones"
    ):
        p.set_params(horizon=4, sample_rate_hz=26.0)
    assert p.horizon == 3
    with _raises(
        "set_params: _LagSum has seen 2 samples with horizon=3, sample_rate_hz=26.0; its learned "
        "state is built for these values, so call reset() first (p.reset().set_params(...)) to "
        "start over with the new ones"
    ):
        p.set_params(horizon=4, sample_rate_hz=30.0)
    assert p.set_params(horizon=3, sample_rate_hz=26.0) is p  # unchanged values: allowed
    with pytest.raises(ValueError, match="Invalid parameter 'bogus'"):  # sklearn's own error
        p.set_params(bogus=1)
    assert p.reset().set_params(horizon=4).horizon == 4


# Bug: _same comparing identity / arrays wrongly (sequence vs tuple, ragged fallback).
def test_same() -> None:
    assert _same((1, 2), [1, 2])
    assert _same(np.array([1.0, 2.0]), [1, 2])
    assert not _same([1, 2], [1, 3])
    assert not _same(1, 2)
    # as plain arrays ("a", 1) would become the strings ["a", "1"]: objects keep 1 != "1"
    assert not _same(("a", 1), ("a", "1"))
    assert not _same(("a", "1"), ("a", 1))
    ragged = [np.array([1, 2]), np.array([3])]  # array_equal raises: falls back to identity
    assert _same(ragged, ragged)
    assert not _same(ragged, [np.array([1, 2]), np.array([3])])


# Bug: update messages, axis / stream checks, n_seen_ counting, aliasing the returned array.
def test_update_checks_and_counts() -> None:
    p = _LagSum(horizon=1)
    out = p.update([1.0, 2.0])
    assert out.dtype == np.float64 and out.shape == (2,)
    np.testing.assert_array_equal(out, [11.0, 22.0])
    assert (p.n_streams_, p.n_axes_, p.n_seen_) == (1, 2, 1)
    out[:] = -5.0  # a copy: the state is untouched
    np.testing.assert_array_equal(p.update([3.0, 5.0]), [1013.0, 1025.0])
    assert p.n_seen_ == 2
    with _raises(
        "y: expected 2 axes (as in the first sample), got shape (3,); call reset() to start a new signal"
    ):
        p.update([1.0, 2.0, 3.0])
    p.predict_streams(_Y)
    with _raises(
        "y: update() feeds one stream, but the predictor holds the state of 2 streams (left by "
        "predict_streams); call reset() first to start a single stream, or use a new predictor for it"
    ):
        p.update([1.0, 2.0])


class _Float32(Predictor):
    def _step(self, y: FloatArray) -> FloatArray:
        return (y * 0.5).astype(np.float32)


# Bug: update returning the hook's dtype (float32) instead of float64.
def test_update_returns_float64() -> None:
    out = _Float32().update([3.0])
    assert out.dtype == np.float64
    np.testing.assert_array_equal(out, [1.5])


# Bug: predict_streams transposing wrongly, not resetting, miscounting n_seen_ in _run.
@pytest.mark.parametrize("horizon", [1, 2])
def test_streams_equal_per_stream_trace_and_hand_loop(horizon: int) -> None:
    p = _LagSum(horizon=horizon)
    p.update([9.0])  # stale 1-axis state: predict_streams starts afresh
    out = p.predict_streams(_Y)
    assert out.shape == (2, 4, 2) and out.dtype == np.float64 and out.flags.c_contiguous
    assert (p.n_streams_, p.n_axes_, p.n_seen_) == (2, 2, 4)
    for s in range(2):
        expected = _by_hand(_Y[s].tolist(), horizon)
        np.testing.assert_array_equal(out[s], expected)
        q = _LagSum(horizon=horizon)
        trace = q.predict_trace(_Y[s])
        assert trace.shape == (4, 2)
        np.testing.assert_array_equal(trace, expected)
        assert (q.n_streams_, q.n_axes_, q.n_seen_) == (1, 2, 4)
        # the state after predict_trace continues the stream like update did all along
        nxt = [2.0, -3.0]
        np.testing.assert_array_equal(q.update(nxt), _by_hand([*_Y[s].tolist(), nxt], horizon)[-1])


# Bug: an empty block not returning zeros of shape (S, 0, d) or not starting the predictor.
def test_predict_streams_on_zero_samples() -> None:
    p = _LagSum()
    out = p.predict_streams(np.zeros((3, 0, 2)))
    assert out.shape == (3, 0, 2)
    assert (p.n_streams_, p.n_axes_, p.n_seen_) == (3, 2, 0)
    assert p.predict_trace(np.zeros((0, 1))).shape == (0, 1)


# Bug: wrong ndim / layout in the vectorised paths' messages.
def test_vectorised_paths_check_dimensions() -> None:
    hint = "; one series needs a last dimension of length 1: x[..., None]"
    with _raises("Y: expected a 2-D array (samples, axes), got shape (3,)" + hint):
        _LagSum().predict_trace(np.zeros(3))
    with _raises("Y: expected a 3-D array (streams, samples, axes), got shape (2, 3)" + hint):
        _LagSum().predict_streams(np.zeros((2, 3)))
    with pytest.raises(InvalidArgumentError, match=r"^Y: has 0 axes \(shape \(2, 0\)\)"):
        _LagSum().predict_trace(np.zeros((2, 0)))
    with pytest.raises(InvalidArgumentError, match=r"^Y: has 0 axes \(shape \(1, 2, 0\)\)"):
        _LagSum().predict_streams(np.zeros((1, 2, 0)))


# Bug: the ring buffer's start (hold the first sample), wrap-around or lag arithmetic.
def test_history_equals_a_hand_ring_buffer() -> None:
    h = _History(3, (2,))
    assert (h.size, h.count) == (3, 0)
    assert h.buf.shape == (3, 2)
    pushed: list[list[float]] = []
    for n in range(7):
        x = [float(n + 1), float(-10 * (n + 1))]
        h.push(np.array(x))
        pushed.append(x)
        assert h.count == n + 1  # the number pushed (MulinPredictor._run keeps it in step)
        for k in range(3):
            np.testing.assert_array_equal(h.lag(k), pushed[max(n - k, 0)])
        np.testing.assert_array_equal(h.lags([2, 0, 1]), [pushed[max(n - k, 0)] for k in (2, 0, 1)])


# Bug: lagged clipping at the wrong index or lag sign flipped.
def test_lagged() -> None:
    Y = np.array([[1.0], [2.0], [4.0], [8.0]])
    out = lagged(Y, [0, 1, 3])
    assert out.shape == (3, 4, 1)
    np.testing.assert_array_equal(out[..., 0], [[1, 2, 4, 8], [1, 1, 2, 4], [1, 1, 1, 1]])


# Bug: check_half_open including low or excluding high.
def test_check_half_open() -> None:
    assert check_half_open(1.0, "mu", 0.0, 1.0) == 1.0
    assert check_half_open(0.5, "mu", 0.0, 1.0) == 0.5
    with _raises("mu: must be in (0.0, 1.0], got 0.0"):
        check_half_open(0.0, "mu", 0.0, 1.0)
    with _raises("mu: must be in (0.0, 1.0], got 1.5"):
        check_half_open(1.5, "mu", 0.0, 1.0)


# Bug: check_sequence accepting a string / a scalar, or its message changed.
def test_check_sequence() -> None:
    assert check_sequence([1, 2], "lags") == (1, 2)
    assert check_sequence(iter((3, 4)), "lags") == (3, 4)
    with _raises("lags: expected a sequence of numbers, e.g. (1, 2), got '12'"):
        check_sequence("12", "lags")
    with _raises("lags: expected a sequence of numbers, e.g. (1, 2), got 3"):
        check_sequence(3, "lags")
