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

import numpy as np
import pytest
from sklearn.svm import SVR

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


def increments(y: FloatArray, t: int) -> FloatArray:
    """``(d, taps)``: ``y[t-j] - y[t-j-1]`` for ``j = 0 .. taps-1`` (newest first), per axis."""
    return np.stack([y[t - j] - y[t - j - 1] for j in range(TAPS)], axis=1)


def known_pairs(y: FloatArray, h: int, n: int) -> tuple[FloatArray, FloatArray]:
    """The training pairs of a fit at sample ``n``, written out one by one: inputs
    ``(N, d, taps)`` and targets ``(N, d)`` for the newest ``window`` samples ``t`` with a full
    input window (``t >= taps``) and a known target (``t + h <= n``)."""
    window = round(WINDOW_S * RATE)
    ts = list(range(TAPS, n - h + 1))[-window:]
    X = np.array([increments(y, t) for t in ts])
    T = np.array([y[t + h] - y[t] for t in ts])
    return X, T


def reference_prediction(
    y: FloatArray, h: int, n_fit: int, n: int, cross_axis: bool, predictor: SVRPredictor
) -> FloatArray:
    """``y[n] + scale · SVR(u[n] / scale)`` with sklearn's SVR fitted at sample ``n_fit``."""
    X, T = known_pairs(y, h, n_fit)
    scale = np.sqrt(np.mean(X * X, axis=(0, 2))) + 1e-9  # (d,): RMS increment of each axis
    Xs = X / scale[None, :, None]
    us = increments(y, n) / scale[:, None]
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
