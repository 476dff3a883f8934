"""SVRpred against scikit-learn's SVR on training pairs built by hand from its documented
definition (medrob_gym/predictors/svr.py, docs/predictors.md), and a quality bound.

Definition: the input of sample ``t`` is its last ``taps`` one-sample increments
``u[t] = (y[t]-y[t-1], ..., y[t-taps+1]-y[t-taps])`` (of every axis, in axis order, with
``cross_axis``), the target the increment over the horizon ``y[t+h] - y[t]``. A fit at sample
``n`` uses the pairs whose target is known (``t + h <= n``), the newest ``window_s · f_s`` of
them; inputs and targets are divided by each axis's RMS increment over those inputs. The
prediction is ``y[n] + scale · svr(u[n] / scale)`` with the model of the last fit.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from sklearn.svm import SVR

import medrob_gym.predictors.svr as svr_module
from medrob_gym.errors import InvalidArgumentError
from medrob_gym.predictors import make_predictor
from medrob_gym.predictors.metrics import score_prediction
from medrob_gym.predictors.svr import SVRPredictor
from medrob_gym.signals import synthetic_trace
from medrob_gym.typing import FloatArray

RATE = 10.0
TAPS = 6
WINDOW_S = 8.0  # 80 pairs at 10 Hz
RETRAIN_EVERY = 15
MIN_TRAIN = 30
# The predictor's default tol (1e-2) stops libsvm far from the optimum, where a rounding-level
# difference in the scaled data (1e-16, another summation order of the RMS) moves the fitted
# model by ~1e-3 mm. At 1e-12 the fit is the unique optimum (the reference and the predictor
# agree to < 1e-12 mm), so the comparison can be tight without copying the package's arithmetic.
TOL = 1e-12


def signal(n: int = 260, seed: int = 2) -> FloatArray:
    return synthetic_trace(n / RATE, RATE, axes=3, seed=seed, noise_mm=0.1).position_mm[:n]


def increments(y: FloatArray, t: int, taps: int = TAPS) -> FloatArray:
    """``(d, taps)``: ``y[t-j] - y[t-j-1]`` for ``j = 0 .. taps-1`` (newest first), per axis."""
    return np.stack([y[t - j] - y[t - j - 1] for j in range(taps)], axis=1)


def known_pairs(
    y: FloatArray, h: int, n: int, taps: int = TAPS, window_s: float = WINDOW_S
) -> tuple[FloatArray, FloatArray]:
    """The training pairs of a fit at sample ``n``, written out one by one: inputs
    ``(N, d, taps)`` and targets ``(N, d)`` for the newest ``window`` samples ``t`` with a full
    input window (``t >= taps``) and a known target (``t + h <= n``)."""
    window = round(window_s * RATE)
    ts = list(range(taps, n - h + 1))[-window:]
    X = np.array([increments(y, t, taps) for t in ts])
    T = np.array([y[t + h] - y[t] for t in ts])
    return X, T


def reference_prediction(
    y: FloatArray, h: int, n_fit: int, n: int, cross_axis: bool, predictor: SVRPredictor
) -> FloatArray:
    """``y[n] + scale · SVR(u[n] / scale)`` with sklearn's SVR fitted at sample ``n_fit``."""
    X, T = known_pairs(y, h, n_fit, predictor.taps, predictor.window_s)
    scale = np.sqrt(np.mean(X * X, axis=(0, 2))) + 1e-9  # (d,): RMS increment of each axis
    Xs = X / scale[None, :, None]
    us = increments(y, n, predictor.taps) / scale[:, None]
    out = np.array(y[n], dtype=float)
    for a in range(y.shape[1]):
        inputs = Xs.reshape(len(Xs), -1) if cross_axis else Xs[:, a]
        query = us.reshape(1, -1) if cross_axis else us[a][None]
        svr = SVR(
            kernel="rbf",
            C=predictor.C,
            epsilon=predictor.epsilon,
            gamma=predictor.gamma,
            tol=predictor.tol,
        ).fit(inputs, T[:, a] / scale[a])
        out[a] += scale[a] * float(svr.predict(query)[0])
    return out


def run_with_fits(p: SVRPredictor, y: FloatArray) -> tuple[FloatArray, list[int]]:
    """Predictions sample by sample and, for each sample, the sample of the last fit (-1: none)."""
    out, last_fit, fit_at, n_fits = [], [], -1, 0
    for n, v in enumerate(y):
        out.append(p.update(v))
        if int(p.n_fits_[0]) != n_fits:
            n_fits, fit_at = int(p.n_fits_[0]), n
        last_fit.append(fit_at)
    return np.array(out), last_fit


def make(h: int, cross_axis: bool = True) -> SVRPredictor:
    return SVRPredictor(
        h,
        RATE,
        taps=TAPS,
        window_s=WINDOW_S,
        retrain_every=RETRAIN_EVERY,
        min_train=MIN_TRAIN,
        cross_axis=cross_axis,
        tol=TOL,
    )


@pytest.mark.parametrize(("h", "cross_axis"), [(1, True), (4, True), (3, False)])
def test_predictions_equal_sklearn_svr_on_the_hand_built_pairs(h: int, cross_axis: bool) -> None:
    # Catches: the intercept's sign (`coef @ k - b`), a target one sample short
    # (`ys[idx + h - 1]`) or long, a pair whose target is not known yet, the wrong window of
    # pairs, the input lags or their order, the scaling of inputs or of the output, and an
    # evaluation of the support vectors that is not sklearn's RBF decision function. Checked at
    # the sample of each fit and 1, 5 and 10 samples after it (the stored model, between fits).
    y = signal()
    p = make(h, cross_axis)
    out, last_fit = run_with_fits(p, y)
    fits = sorted({f for f in last_fit if f >= 0})
    assert len(fits) >= 10  # every retrain_every samples (or earlier) after the first
    checked = 0
    for f in fits[::3]:
        for n in (f, f + 1, f + 5, f + 10):
            if n >= len(y) or last_fit[n] != f:
                continue
            ref = reference_prediction(y, h, f, n, cross_axis, p)
            np.testing.assert_allclose(out[n], ref, rtol=1e-9, atol=1e-9, err_msg=f"n={n}")
            checked += 1
    assert checked >= 12
    # the predictions are not trivially y[n] (the SVR adds a real increment)
    assert np.median(np.abs(out[fits[0] :] - y[fits[0] :])) > 0.05


def test_first_fit_once_min_train_pairs_are_known() -> None:
    # The first pair is t = taps (a full input window), its target arrives at n = taps + h;
    # the min_train-th at n = taps + h + min_train - 1: before it the prediction is `none`.
    # Catches an off-by-one in the pairs' range (a first pair without a full input window, or
    # one dropped) or in the min_train comparison.
    y, h = signal(), 4
    p = make(h)
    out, last_fit = run_with_fits(p, y)
    first = TAPS + h + MIN_TRAIN - 1
    assert last_fit[first - 1] == -1
    assert last_fit[first] == first
    np.testing.assert_array_equal(out[:first], y[:first])
    assert np.max(np.abs(out[first] - y[first])) > 1e-6


def test_relative_rms_at_h4_on_synthetic_breathing() -> None:
    # Default hyperparameters, 4 samples (0.4 s) ahead, scored from the first sample (the
    # `none` start included). Measured 0.458; the bound is ~15 % above. A coarse guard against
    # anything that spoils the forecast: the flipped intercept (`coef @ k - b`) scores 1.25 and
    # fails it; the target one sample short (0.515) passes it, and is caught by the exact test.
    y = synthetic_trace(60.0, 10.0, seed=1).position_mm
    out = SVRPredictor(4, 10.0).predict_trace(y)
    assert score_prediction(y, out, 4).relative_rms < 0.53


@pytest.mark.parametrize(
    "params",
    [
        # taps > min_train: the first samples (no full input window yet) must give an empty
        # training set, not one with taps pairs; and a numeric gamma reaches sklearn
        {"taps": 8, "min_train": 3, "gamma": 0.5},
        # a 0.2 s window at 10 Hz is 2 pairs (the window floor is 2, not 3)
        {"window_s": 0.2, "min_train": 2},
    ],
)
def test_unusual_settings_equal_sklearn_svr_on_the_hand_built_pairs(
    params: dict[str, Any],
) -> None:
    # Catches: `_training_set`'s empty result shaped (d, 0, taps) instead of (S, d, 0, taps)
    # (with taps >= min_train the fit then runs on no pairs and crashes), `gamma` not passed to
    # sklearn's SVR (its default "scale" used instead of 0.5), and the window floor
    # max(round(window_s f_s), 3) instead of 2 (a 2-pair window trained on 3 pairs).
    y, h = signal(120), 2
    p = SVRPredictor(h, RATE, **{"taps": TAPS, "retrain_every": 7, "tol": TOL, **params})
    out, last_fit = run_with_fits(p, y)
    first = p.taps + h + p.min_train - 1  # the min_train-th pair's target arrives
    assert last_fit[first - 1] == -1 and last_fit[first] == first
    np.testing.assert_array_equal(out[:first], y[:first])
    fits = sorted({f for f in last_fit if f >= 0})
    assert len(fits) >= 5
    for f in fits[:4]:
        for n in (f, f + 3):
            ref = reference_prediction(y, h, f, n, True, p)
            np.testing.assert_allclose(out[n], ref, rtol=1e-9, atol=1e-9, err_msg=f"n={n}")
    if not isinstance(p.gamma, str):
        assert p.models_[0] is not None and p.models_[0][3] == p.gamma


def changing_breath(n: int = 300) -> FloatArray:
    """Two axes of a breath that changes at 15 s: 0.25 Hz, 4 mm, then 0.45 Hz, 9 mm (the
    error grows after the change, so the early retraining must fire)."""
    t = np.arange(n) / RATE
    f = np.where(t < 15.0, 0.25, 0.45)
    amp = np.where(t < 15.0, 4.0, 9.0)
    phase = 2 * np.pi * np.cumsum(f) / RATE
    noise = 0.05 * np.random.default_rng(0).standard_normal((n, 2))
    return np.stack([amp * np.sin(phase), 0.5 * amp * np.cos(phase)], axis=1) + noise


def documented_schedule(
    y: FloatArray, out: FloatArray, p: SVRPredictor
) -> tuple[list[int], list[float]]:
    """The fit samples and, per fit, the mean absolute error of the period before it, from the
    documented policy applied to the predictions ``out`` (``out[n]`` predicts ``y[n + h]``):
    the first fit once min_train pairs are known; then a fit when ``retrain_every`` samples
    have been predicted since the last one, or earlier when at least 5 have and their mean
    absolute error (over the axes, then the samples) exceeds ``error_factor`` times the one of
    the period before the last fit. The sample of a fit belongs to the period before it."""
    h = p.horizon
    first = p.taps + h + p.min_train - 1
    fits: list[int] = []
    befores: list[float] = []
    err_sum, count, before = 0.0, 0, np.inf
    for n in range(len(y)):
        if n >= h:  # the prediction of y[n] (made at n - h) is checked
            err_sum += float(np.mean(np.abs(y[n] - out[n - h])))
            count += 1
        if not fits:
            fit = n >= first
        else:
            grown = count >= 5 and err_sum / count > p.error_factor * before
            fit = count >= p.retrain_every or grown
        if fit:
            before = err_sum / count
            fits.append(n)
            befores.append(before)
            err_sum, count = 0.0, 0
    return fits, befores


def run_counting_fits(
    p: SVRPredictor, y: FloatArray, monkeypatch: pytest.MonkeyPatch
) -> tuple[FloatArray, list[int], list[float]]:
    """Predictions, the samples at which sklearn's ``SVR.fit`` ran (counted in sklearn, not
    from the predictor's own bookkeeping) and ``err_before_`` after each of them."""
    calls: list[None] = []

    class CountingSVR(SVR):  # type: ignore[misc]
        def fit(self, *args: Any, **kwargs: Any) -> CountingSVR:
            calls.append(None)
            super().fit(*args, **kwargs)
            return self

    monkeypatch.setattr(svr_module, "SVR", CountingSVR)
    out, fit_samples, befores = [], [], []
    for n, v in enumerate(y):
        before = len(calls)
        out.append(p.update(v))
        if len(calls) != before:
            assert len(calls) - before == y.shape[1]  # one SVR per axis
            fit_samples.append(n)
            befores.append(float(p.err_before_[0]))
        assert int(p.n_fits_[0]) == len(fit_samples)  # n_fits_ counts the fits
    return np.array(out), fit_samples, befores


def test_retraining_follows_the_documented_policy(monkeypatch: pytest.MonkeyPatch) -> None:
    # Catches any slip in the retraining policy or its error bookkeeping: the error of the
    # prediction of y[n] taken against another pending prediction (lag h - 2 or h + 1) or as
    # |y + ŷ|, the first checked prediction skipped (n > h), the error sum replaced or
    # subtracted instead of added, the count stepped by 2 or restarted at 1, the "mean error
    # before" stored as sum × count, as inf or NaN, the error sum not reset (or reset to 1),
    # the threshold error_factor / before, `|` for `&` or 6 for 5 in the early condition,
    # `>` for `>=` in the regular one, the first fit waiting for retrain_every, a second fit at
    # once, n_fits_ counting by -1 or 2, and pending predictions not stored. The breath changes
    # at 15 s: early fits after 5 samples and after more happen, and regular ones.
    y = changing_breath()
    p = SVRPredictor(
        2, RATE, taps=6, window_s=8.0, retrain_every=40, min_train=30, error_factor=1.2
    )
    out, fits, befores = run_counting_fits(p, y, monkeypatch)
    want_fits, want_befores = documented_schedule(y, out, p)
    assert fits == want_fits
    np.testing.assert_allclose(befores, want_befores, rtol=1e-12, atol=0)
    gaps = np.diff(fits).tolist()
    assert fits[0] == 37 and 40 in gaps and 5 in gaps  # regular and 5-sample early fits
    assert any(5 < g < 40 for g in gaps)  # and an early fit after more than 5 samples


def test_a_perfectly_predicted_signal_is_retrained_only_every_retrain_every(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # A still marker: every prediction is exact, the error since the last fit is 0 and so is
    # the error before it. "Exceeds error_factor x" is strict: 0 > 1.5 x 0 is false, so no
    # early fit. Catches `>=` for `>` in the early-retraining condition (a fit every 5 samples).
    y = np.full((90, 2), 3.0)
    p = SVRPredictor(1, RATE, taps=3, window_s=2.0, retrain_every=20, min_train=5)
    out, fits, befores = run_counting_fits(p, y, monkeypatch)
    np.testing.assert_array_equal(out, y)
    assert fits == [8, 28, 48, 68, 88]  # taps + h + min_train - 1, then every 20
    assert befores == [0.0] * 5


def test_defaults_are_the_documented_ones() -> None:
    # docs/predictors.md and the class signature (chosen on synthetic breathing and the
    # ExtMarker warm-up segments). Catches a changed default (taps 13, window 21 s, ...),
    # which would move every score recorded with the defaults.
    assert SVRPredictor().get_params() == {
        "horizon": 1,
        "sample_rate_hz": 26.0,
        "taps": 12,
        "window_s": 20.0,
        "retrain_every": 30,
        "error_factor": 1.5,
        "min_train": 30,
        "C": 10.0,
        "epsilon": 0.05,
        "gamma": "scale",
        "cross_axis": True,
        "tol": 1e-2,
    }


@pytest.mark.parametrize(
    ("params", "message"),
    [
        ({"taps": 0}, "taps: must be >= 1, got 0"),
        ({"window_s": 0.0}, "window_s: must be finite and > 0, got 0.0"),
        ({"retrain_every": 0}, "retrain_every: must be >= 1, got 0"),
        ({"error_factor": -1.0}, "error_factor: must be finite and > 0, got -1.0"),
        ({"min_train": 1}, "min_train: must be >= 2, got 1"),
        ({"C": 0.0}, "C: must be finite and > 0, got 0.0"),
        ({"epsilon": -0.1}, "epsilon: must be finite and >= 0, got -0.1"),
        ({"gamma": -2.0}, "gamma: must be finite and > 0, got -2.0"),
    ],
)
def test_bad_hyperparameters_are_refused_by_name(params: dict[str, Any], message: str) -> None:
    # Every check names its own argument with its own bound. Catches a check given another
    # name (None, "TAPS", ...), a dropped or shifted minimum (taps or retrain_every >= 2,
    # min_train >= 3), and epsilon's allow_zero dropped.
    with pytest.raises(InvalidArgumentError) as info:
        make_predictor("svr", 2, RATE, **params)
    assert str(info.value) == message


@pytest.mark.parametrize(
    "params",
    [{"taps": 1}, {"retrain_every": 1}, {"min_train": 2}, {"epsilon": 0.0}, {"gamma": 0.5}],
)
def test_boundary_hyperparameters_are_accepted(params: dict[str, Any]) -> None:
    # The documented lower bounds are allowed: catches taps/retrain_every >= 2, min_train >= 3,
    # epsilon > 0, and a numeric gamma refused (the check applied to None or given no value).
    out = make_predictor("svr", 1, RATE, **params).predict_trace(signal(40))
    assert out.shape == (40, 3)


def test_a_min_train_the_window_cannot_hold_is_refused() -> None:
    # bug caught: window_s=2 at 10 Hz keeps 20 pairs; min_train=22 never fitted (the prediction
    # stayed at none for ever, no error), min_train=21 fitted on 20 pairs
    with pytest.raises(InvalidArgumentError, match=r"^min_train: 21 pairs, but the training "
                       r"window holds 20 \(window_s=2 s at 10 Hz\).*min_train <= 20 or "
                       r"window_s >= 2\.1 s$"):  # fmt: skip
        SVRPredictor(horizon=1, sample_rate_hz=10.0, window_s=2.0, min_train=21).predict_trace(
            np.zeros((5, 1))
        )
    p = SVRPredictor(horizon=1, sample_rate_hz=10.0, window_s=2.0, min_train=20, taps=3)
    y = synthetic_trace(30, 10, seed=0).position_mm
    p.predict_trace(y)
    assert p.n_fits_[0] > 0  # the largest min_train the window holds does fit
