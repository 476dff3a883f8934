"""The online ridge predictor: closed-form weights, lane choice, parameter checks."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.linear_model import Ridge
from test_predictors import ar2_increments  # the AR(2)-increments signal of the nLMS/RLS test

from medrob_gym.errors import InvalidArgumentError
from medrob_gym.predictors import make_predictor
from medrob_gym.predictors.ridge import RidgePredictor
from medrob_gym.signals import synthetic_trace


def test_weights_equal_sklearn_ridge_on_the_known_pairs() -> None:
    # no forgetting, one lane: after a fit the weights are the ridge solution on every pair
    # (regressor of i, increment y[i+h] - y[i]) whose target was known at that fit
    y = synthetic_trace(40.0, 10.0, axes=3, seed=3, noise_mm=0.1).position_mm[:300]
    h, taps, alpha, every = 3, 5, 0.1, 40
    p = RidgePredictor(h, 10.0, taps=(taps,), alphas=(alpha,), forgetting=1.0, refit_every=every)
    n_fit = h + 7 * every  # the 7th fit happens at sample n_fit - 1
    p.predict_trace(y[:n_fit])
    inc = np.diff(y, axis=0, prepend=y[:1])
    X = np.stack(
        [
            np.concatenate([inc[i - j] if i >= j else np.zeros(3) for j in range(taps)])
            for i in range(n_fit - h)
        ]
    )
    T = y[h:n_fit] - y[: n_fit - h]
    scale = np.trace(X.T @ X) / X.shape[1]
    ref = Ridge(alpha=alpha * scale, fit_intercept=False).fit(X, T).coef_.T  # (3·taps, 3)
    np.testing.assert_allclose(p.W_[0], ref, rtol=1e-7, atol=1e-10)
    # and the prediction is y[n] + Wᵀ u[n]
    n = n_fit - 1
    u = np.concatenate([inc[n - j] for j in range(taps)])
    q = RidgePredictor(h, 10.0, taps=(taps,), alphas=(alpha,), forgetting=1.0, refit_every=every)
    np.testing.assert_allclose(q.predict_trace(y[:n_fit])[n], y[n] + u @ ref, rtol=1e-9)


def test_recovers_ar2_weights_and_chooses_the_lane_that_can_model_it() -> None:
    a1, a2 = 1.2, -0.5
    y = ar2_increments(6000, a1, a2)
    p = RidgePredictor(1, 10.0, taps=(1, 4), alphas=(1e-6,), forgetting=0.9995)
    pred = p.predict_trace(y)
    assert p.lanes == [(1, 1e-6), (4, 1e-6)]
    assert p.lane_[0] == 1  # one tap cannot model an AR(2) process
    np.testing.assert_allclose(p.W_[0, :, 1], [a1, a2, 0.0, 0.0], atol=0.05)
    err = y[1:] - pred[:-1]
    assert np.sqrt(np.mean(err[-2000:] ** 2)) < 0.11  # the innovation noise is 0.1


def test_starts_as_none_and_rejects_bad_parameters() -> None:
    y = synthetic_trace(10.0, 10.0, axes=3, seed=0).position_mm
    out = make_predictor("ridge", 4, 10.0).predict_trace(y[:60])
    np.testing.assert_array_equal(out[:50], y[:50])  # no fit before refit_every pairs
    for bad in (
        {"taps": ()},
        {"taps": (0,)},
        {"alphas": (-1.0,)},
        {"forgetting": 0.0},
        {"refit_every": 0},
        {"window_s": 0.0},
    ):
        with pytest.raises(InvalidArgumentError):
            make_predictor("ridge", 4, 10.0, **bad)
