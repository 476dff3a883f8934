"""LMS / nLMS / RLS / MULIN against plain per-sample loops of their docstring formulas (and metrics).

The library runs every stream and axis at once with ring buffers, a scaled ``P`` and masked
updates; the references below are the textbook recursions, one sample and one axis at a time,
so a wrong sign, index, lag, constant or skipped update changes the predictions (found by a
mutation run of predictors/lms.py, which the convergence tests alone did not see; MULIN's
tests after a run of predictors/simple.py).
"""

from __future__ import annotations

import re
from typing import Any

import numpy as np
import pytest

from medrob_gym.errors import InvalidArgumentError
from medrob_gym.predictors.lms import LMSPredictor, NLMSPredictor, RLSPredictor
from medrob_gym.predictors.metrics import (
    error_norms,
    jitter,
    p95_error,
    prediction_errors,
    relative_rms,
    rmse,
    score_prediction,
)
from medrob_gym.predictors.simple import MulinPredictor, NonePredictor, mulin_coefficients


def _signal(n: int = 260, axes: int = 2, seed: int = 0) -> np.ndarray:
    """Breathing-like, with a constant stretch (zero increments: RLS must skip those steps)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 10.0
    y = np.stack([(3 + k) * np.sin(2 * np.pi * t / (4 + k)) for k in range(axes)], axis=1)
    y += 0.05 * rng.standard_normal(y.shape) + 100.0  # an offset the increments must ignore
    y[80:120] = y[80]
    return y


def _lag(y: np.ndarray, n: int) -> np.ndarray:
    """``y[n]``, with the first sample held before the start."""
    return y[max(n, 0)]


def _u(y: np.ndarray, n: int, taps: int) -> np.ndarray:
    """``(y[n-j] - y[n-j-1])_{j<taps}`` per axis: shape (d, taps); 0 before the start."""
    return np.stack([_lag(y, n - j) - _lag(y, n - j - 1) for j in range(taps)], axis=-1)


def lms_reference(y: np.ndarray, h: int, mu: float, normalized: bool, eps: float) -> np.ndarray:
    w = np.ones(y.shape[1])
    out = np.empty_like(y)
    for n in range(y.shape[0]):
        if n >= h:
            old = y[n - h]
            step = mu * (y[n] - w * old) * old
            w = w + (step / (eps + old * old) if normalized else step)
        out[n] = w * y[n]
    return out


def nlms_reference(y: np.ndarray, h: int, mu: float, taps: int, eps: float) -> np.ndarray:
    out = np.empty_like(y)
    for a in range(y.shape[1]):
        w = np.zeros(taps)
        for n in range(y.shape[0]):
            u_old = _u(y, n - h, taps)[a]
            e = (y[n, a] - _lag(y, n - h)[a]) - w @ u_old
            w = w + mu * e * u_old / (eps + u_old @ u_old)
            out[n, a] = y[n, a] + w @ _u(y, n, taps)[a]
    return out


def rls_reference(
    y: np.ndarray, h: int, taps: int, lam: float, delta: float, cross_axis: bool
) -> np.ndarray:
    d = y.shape[1]
    groups = [list(range(d))] if cross_axis else [[a] for a in range(d)]
    out = np.empty_like(y)
    for axes in groups:
        m = taps * d if cross_axis else taps
        w = np.zeros((len(axes), m))
        P = np.eye(m) / delta
        for n in range(y.shape[0]):
            u_old = (
                _u(y, n - h, taps)[axes].reshape(-1) if cross_axis else _u(y, n - h, taps)[axes[0]]
            )
            u_now = _u(y, n, taps).reshape(-1) if cross_axis else _u(y, n, taps)[axes[0]]
            e = (y[n, axes] - _lag(y, n - h)[axes]) - w @ u_old
            if u_old @ u_old > 1e-18:  # a zero regressor: no update (P would only grow)
                k = P @ u_old / (lam + u_old @ P @ u_old)
                w = w + np.outer(e, k)
                P = (P - np.outer(k, u_old @ P)) / lam
            out[n, axes] = y[n, axes] + w @ u_now
    return out


@pytest.mark.parametrize(
    ("h", "normalized", "mu"), [(1, True, 0.3), (3, True, 0.1), (2, False, 1e-5)]
)
def test_lms_equals_the_scalar_weight_recursion(h: int, normalized: bool, mu: float) -> None:
    y = _signal()
    got = LMSPredictor(horizon=h, mu=mu, normalized=normalized, eps=1e-3).predict_trace(y)
    np.testing.assert_allclose(got, lms_reference(y, h, mu, normalized, 1e-3), rtol=1e-12)


@pytest.mark.parametrize(("h", "taps"), [(1, 1), (3, 4), (5, 2)])
def test_nlms_equals_the_per_axis_recursion(h: int, taps: int) -> None:
    y = _signal()
    got = NLMSPredictor(horizon=h, mu=0.2, taps=taps, eps=1e-3).predict_trace(y)
    np.testing.assert_allclose(got, nlms_reference(y, h, 0.2, taps, 1e-3), rtol=1e-10, atol=1e-9)


@pytest.mark.parametrize("cross_axis", [True, False])
@pytest.mark.parametrize(("h", "taps"), [(1, 2), (3, 3)])
def test_rls_equals_the_textbook_recursion(cross_axis: bool, h: int, taps: int) -> None:
    # 260 samples: P's scale is folded back 4 times (every 64 samples); the constant stretch
    # (samples 80-120) gives zero regressors, which must leave w and P alone
    y = _signal()
    p = RLSPredictor(horizon=h, taps=taps, forgetting=0.97, delta=0.5, cross_axis=cross_axis)
    ref = rls_reference(y, h, taps, 0.97, 0.5, cross_axis)
    np.testing.assert_allclose(p.predict_trace(y), ref, rtol=1e-8, atol=1e-8)


@pytest.mark.parametrize("cross_axis", [True, False])
def test_rls_streams_with_and_without_updates_at_the_same_step(cross_axis: bool) -> None:
    # stream 0 is constant where stream 1 moves: the masked update (some streams active,
    # some not) must give each stream its own single-stream result
    a, b = _signal(seed=1), _signal(seed=2)
    b[80:120] = b[80] + np.linspace(0.0, 1.0, 40)[:, None]  # b keeps moving there
    p = RLSPredictor(horizon=2, taps=3, forgetting=0.98, delta=2.0, cross_axis=cross_axis)
    both = p.predict_streams(np.stack([a, b]))
    for s, y in enumerate((a, b)):
        ref = rls_reference(y, 2, 3, 0.98, 2.0, cross_axis)
        np.testing.assert_allclose(both[s], ref, rtol=1e-8, atol=1e-8)


def test_documented_defaults() -> None:
    # the defaults the docstrings (and the leaderboard's configs) rely on
    lms, nlms, rls = LMSPredictor(), NLMSPredictor(), RLSPredictor()
    assert (lms.horizon, lms.mu, lms.normalized, lms.eps) == (1, 0.01, True, 1e-6)
    assert (nlms.mu, nlms.taps, nlms.eps) == (0.05, 15, 1e-4)
    assert (rls.taps, rls.forgetting, rls.delta, rls.cross_axis) == (32, 0.999, 1.0, True)
    assert lms.sample_rate_hz == nlms.sample_rate_hz == rls.sample_rate_hz == 26.0


# -- predictors.metrics ------------------------------------------------------------------------
def test_one_d_signals_are_one_axis() -> None:
    # (T,) truth with (T,) or (T, 1) predictions: one axis either way, |error| per sample
    truth = np.array([0.0, 1.0, 2.0, 3.0])
    pred = np.array([0.0, 1.0, 2.0, 7.0])
    assert rmse(truth, pred) == pytest.approx(2.0)  # sqrt(16 / 4)
    assert rmse(truth, pred[:, None]) == pytest.approx(2.0)
    np.testing.assert_array_equal(error_norms(truth, pred), [0.0, 0.0, 0.0, 4.0])


def test_p95_is_the_95th_percentile() -> None:
    errors = np.arange(101.0)  # percentile q of 0..100 is q itself
    assert p95_error(np.zeros(101), errors) == pytest.approx(95.0)


@pytest.mark.parametrize(
    ("pred", "expected"),
    [
        (np.array([0.0, 3.0, 1.0]), 2.5),  # 1-D: mean(|3|, |-2|), not the norm of the steps
        (np.array([[0.0, 0.0], [3.0, 4.0]]), 5.0),  # two samples: one step of 5 mm
        (np.array([[1.0, 1.0]]), 0.0),  # one sample: no step
    ],
)
def test_jitter_closed_forms(pred: np.ndarray, expected: float) -> None:
    assert jitter(pred) == pytest.approx(expected)


def test_prediction_errors_start_at_sample_0_by_default() -> None:
    Y = np.arange(6.0)[:, None]
    truth, pred, ref = prediction_errors(Y, Y, horizon=2)
    np.testing.assert_array_equal(truth[:, 0], [2.0, 3.0, 4.0, 5.0])
    np.testing.assert_array_equal(ref[:, 0], [0.0, 1.0, 2.0, 3.0])
    assert pred.shape == (4, 1)


@pytest.mark.parametrize(
    ("call", "pattern"),
    [
        (lambda: rmse(np.array([np.nan]), np.zeros(1)), r"^y_true:"),
        (lambda: rmse(np.zeros(1), np.array([np.inf])), r"^y_pred:"),
        (lambda: jitter(np.array([0.0, np.nan])), r"^y_pred:"),
        (
            lambda: relative_rms(np.ones(3), np.zeros(3), np.ones(3)),
            r"^y_ref: the reference error is 0",
        ),
        (lambda: prediction_errors(np.zeros((9, 1)), np.zeros((9, 1)), horizon=0), r"^horizon:"),
        (lambda: prediction_errors(np.zeros((9, 1)), np.zeros((9, 1)), 1, -1), r"^start:"),
        (lambda: prediction_errors(np.zeros(9), np.zeros(9), horizon=1), r"^Y:"),
        (lambda: prediction_errors(np.zeros((9, 1)), np.zeros((9, 2)), horizon=1), r"^Y_hat:"),
    ],
)
def test_metric_arguments_are_named_in_errors(call: Any, pattern: str) -> None:
    with pytest.raises(InvalidArgumentError, match=pattern):
        call()


def test_score_prediction_fills_every_metric_from_sample_0() -> None:
    # a ramp predicted one sample ahead, exactly except one 4 mm miss at n = 2
    Y = np.arange(6.0)[:, None]
    Y_hat = Y + 1.0
    Y_hat[2] += 4.0
    s = score_prediction(Y, Y_hat, horizon=1)
    assert s.n_samples == 5  # n = 0..4 (start 0 by default)
    assert s.rmse_mm == pytest.approx(np.sqrt(16 / 5))
    assert s.relative_rms == pytest.approx(np.sqrt(16 / 5))  # none misses by 1 mm everywhere
    assert s.max_error_mm == 4.0
    assert s.p95_error_mm == pytest.approx(3.2)  # errors 0, 0, 0, 0, 4: 0.8 of the way to 4
    assert s.jitter_mm == pytest.approx(2.5)  # predictions 1, 2, 7, 4, 5


@pytest.mark.parametrize(
    ("cls", "kwargs", "name"),
    [
        (LMSPredictor, {"mu": 0.0}, "mu"),
        (LMSPredictor, {"eps": -1.0}, "eps"),
        (NLMSPredictor, {"mu": 2.01}, "mu"),  # (0, 2]
        (NLMSPredictor, {"mu": 0.0}, "mu"),
        (NLMSPredictor, {"taps": 0}, "taps"),
        (NLMSPredictor, {"eps": 0.0}, "eps"),
        (RLSPredictor, {"taps": 0}, "taps"),
        (RLSPredictor, {"forgetting": 1.01}, "forgetting"),  # (0, 1]
        (RLSPredictor, {"forgetting": 0.0}, "forgetting"),
        (RLSPredictor, {"delta": 0.0}, "delta"),
    ],
)
def test_bad_filter_parameters_are_named(cls: type, kwargs: dict[str, Any], name: str) -> None:
    with pytest.raises(InvalidArgumentError, match=f"^{name}:"):
        cls(**kwargs).update([1.0])


@pytest.mark.parametrize(
    ("cls", "kwargs"),
    [
        (NLMSPredictor, {"mu": 2.0, "taps": 1}),
        (RLSPredictor, {"forgetting": 1.0, "taps": 1}),  # no forgetting is allowed
    ],
)
def test_the_edges_of_the_parameter_ranges_are_allowed(cls: type, kwargs: dict[str, Any]) -> None:
    p = cls(horizon=2, **kwargs)
    assert p.update([1.0]).shape == (1,) and p.horizon == 2


def test_rls_folds_its_growing_scale_back_before_it_overflows() -> None:
    # λ = 0.9: the scalar P_scale_ grows by 1/λ per step and would overflow after ~6700 steps
    # (then NaN) if it were not folded back into P every 64 steps
    rng = np.random.default_rng(7)
    y = np.cumsum(np.sin(np.arange(7000) / 5.0) + 0.3 * rng.standard_normal(7000))[:, None]
    p = RLSPredictor(horizon=1, taps=2, forgetting=0.9, delta=1.0, cross_axis=False)
    got = p.predict_trace(y)
    ref = rls_reference(y, 1, 2, 0.9, 1.0, False)
    np.testing.assert_allclose(got[-200:], ref[-200:], rtol=1e-6)


def test_the_constructor_arguments_reach_the_base_class() -> None:
    for cls in (LMSPredictor, NLMSPredictor, RLSPredictor):
        p = cls(horizon=4, sample_rate_hz=10.0)
        assert (p.horizon, p.sample_rate_hz, p.dt_s) == (4, 10.0, 0.1)
        assert cls().horizon == 1  # the default horizon is one sample


# -- predictors.simple (none, MULIN) -----------------------------------------------------------
def mulin_reference(y: np.ndarray, h: int, order: int, mu: float) -> np.ndarray:
    """The notes' MULIN, one sample at a time: ``e(n) = y(n) - y(n-h)`` extrapolated one step
    by backward differences up to order ``order`` (order 1: ``e* = e + [e(n) - e(n-h)]``),
    ``c = e*``, ``c̄(n) = μ c(n) + (1 - μ) c̄(n-1)`` from ``c̄ = 0``, ``ŷ(n+h) = y(n) + c̄(n)``."""
    out = np.empty_like(y)
    c_bar = np.zeros(y.shape[1])
    for n in range(y.shape[0]):
        diffs = [_lag(y, n - i * h) - _lag(y, n - (i + 1) * h) for i in range(order + 1)]
        e_star = np.zeros(y.shape[1])
        for _ in range(order + 1):  # Newton's backward extrapolation: Σ_i ∇^i e(n)
            e_star = e_star + diffs[0]
            diffs = [diffs[m] - diffs[m + 1] for m in range(len(diffs) - 1)]
        c_bar = mu * e_star + (1.0 - mu) * c_bar
        out[n] = y[n] + c_bar
    return out


@pytest.mark.parametrize("order", [0, 1, 2, 3])
@pytest.mark.parametrize(("h", "mu"), [(1, 0.3), (3, 1.0), (2, 0.05)])
def test_mulin_equals_the_per_sample_recursion(order: int, h: int, mu: float) -> None:
    # catches a wrong coefficient, lag (j·h), smoothing weight or start in either code path
    y = _signal()[:120]
    ref = mulin_reference(y, h, order, mu)
    p = MulinPredictor(horizon=h, order=order, mu=mu)
    np.testing.assert_allclose(p.predict_trace(y), ref, rtol=1e-12, atol=1e-9)
    q = MulinPredictor(horizon=h, order=order, mu=mu)
    np.testing.assert_allclose([q.update(v) for v in y], ref, rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("n_first", [1, 2, 4, 7, 8, 20])
def test_mulin_update_continues_a_short_predict_trace(n_first: int) -> None:
    # catches _run leaving a wrong ring buffer (e.g. Y[1:] pushed, not Y[0:]) when the trace
    # is shorter than the history ((order + 1)·h + 1 = 7 samples here): update() continues it
    y = _signal()[:30]
    p = MulinPredictor(horizon=3, order=1, mu=0.4)
    head = p.predict_trace(y[:n_first])
    tail = [p.update(v) for v in y[n_first:]]
    ref = mulin_reference(y, 3, 1, 0.4)
    np.testing.assert_allclose(np.concatenate([head, tail]), ref, rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("mu", [0.25, 1.0])
def test_mulin_order_0_on_a_ramp_closed_form(mu: float) -> None:
    # y = n, h = 1: c(0) = 0 (the first sample held), c(n ≥ 1) = 1, so c̄(n) = 1 - (1 - μ)^n and
    # ŷ(n+1) = n + 1 - (1 - μ)^n; catches a smoothing that does not start from c(0) = 0
    n = np.arange(12.0)
    expected = n + 1.0 - (1.0 - mu) ** n
    p = MulinPredictor(horizon=1, order=0, mu=mu)
    np.testing.assert_allclose(p.predict_trace(n[:, None])[:, 0], expected, rtol=1e-12)
    q = MulinPredictor(horizon=1, order=0, mu=mu)
    np.testing.assert_allclose([q.update([v])[0] for v in n], expected, rtol=1e-12)


def test_mulin_coefficients_are_floats() -> None:
    # catches dtype=float dropped (an int array: documented FloatArray; in-place float updates
    # such as `coef *= mu` would then fail or truncate)
    for k in range(4):
        assert mulin_coefficients(k).dtype == np.float64


def test_simple_predictors_defaults_and_constructor_arguments() -> None:
    # catches changed documented defaults (docs/predictors.md: order 1, mu 0.3) and arguments
    # not passed on to the base class
    none, mulin = NonePredictor(), MulinPredictor()
    assert (none.horizon, none.sample_rate_hz) == (1, 26.0)
    assert (mulin.horizon, mulin.sample_rate_hz, mulin.order, mulin.mu) == (1, 26.0, 1, 0.3)
    none = NonePredictor(horizon=4, sample_rate_hz=10.0)
    assert (none.horizon, none.sample_rate_hz, none.dt_s) == (4, 10.0, 0.1)
    mulin = MulinPredictor(horizon=4, sample_rate_hz=10.0, order=2, mu=0.5)
    assert (mulin.horizon, mulin.sample_rate_hz, mulin.order, mulin.mu) == (4, 10.0, 2, 0.5)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"order": 1.5}, "order: expected an integer, got 1.5"),
        ({"order": -1}, "order: must be >= 0, got -1"),
        ({"order": 4}, "order: must be in [0, 3], got 4"),
        ({"mu": 0.0}, "mu: must be in (0.0, 1.0], got 0.0"),
        ({"mu": 1.01}, "mu: must be in (0.0, 1.0], got 1.01"),
    ],
)
def test_bad_mulin_parameters_exact_messages(kwargs: dict[str, Any], message: str) -> None:
    # catches a wrong parameter name in the message, a dropped `minimum=0`, or a widened mu range
    with pytest.raises(InvalidArgumentError, match=f"^{re.escape(message)}$"):
        MulinPredictor(**kwargs).update([1.0])


def test_mulin_edges_of_the_parameter_ranges_are_allowed() -> None:
    # catches mu = 1 (unsmoothed MULIN) or orders 0 / 3 refused
    for order in (0, 3):
        p = MulinPredictor(order=order, mu=1.0)
        assert p.update([2.0])[0] == 2.0  # the first prediction holds the first sample
