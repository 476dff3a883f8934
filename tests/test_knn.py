"""The nearest-neighbour (analogue) predictor: the library, both fits, parameter checks."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.neighbors import KNeighborsRegressor

from medrob_gym.errors import InvalidArgumentError
from medrob_gym.predictors import make_predictor
from medrob_gym.predictors.knn import KNNPredictor
from medrob_gym.signals import synthetic_trace
from medrob_gym.typing import FloatArray

LAGS = (1, 3, 7)


def signal(n: int = 260, seed: int = 5) -> FloatArray:
    return synthetic_trace(n / 10.0, 10.0, axes=3, seed=seed, noise_mm=0.2).position_mm[:n]


def pairs(y: FloatArray, h: int, n: int) -> tuple[FloatArray, FloatArray]:
    """Every pair known at sample ``n``: embedding of ``i``, ``y[i + h] - y[i]``, for
    ``max(LAGS) <= i <= n - h``, built explicitly."""
    rows = range(max(LAGS), n - h + 1)
    Z = np.array([np.concatenate([y[i] - y[i - lag] for lag in LAGS]) for i in rows])
    T = np.array([y[i + h] - y[i] for i in rows])
    return Z, T


def embed(y: FloatArray, n: int) -> FloatArray:
    return np.concatenate([y[n] - y[n - lag] for lag in LAGS])


@pytest.mark.parametrize("h", [1, 4])
def test_degree0_equals_sklearn_knn_on_the_pairs_known_at_n(h: int) -> None:
    # Catches: a pair whose target has not arrived yet in the library (i = n - h + 1: one
    # sample of the future), the embedding's lags or sign, increments over h - 1 or h + 1.
    y = signal()
    k = 6
    out = KNNPredictor(h, 10.0, lags=LAGS, k=k, degree=0).predict_trace(y)
    for n in (60, 151, 250):
        Z, T = pairs(y, h, n)
        ref = KNeighborsRegressor(n_neighbors=k, algorithm="brute").fit(Z, T)
        np.testing.assert_allclose(out[n], y[n] + ref.predict(embed(y, n)[None])[0], rtol=1e-10)


def test_degree1_is_the_local_ridge_intercept() -> None:
    # The k nearest pairs (as sklearn finds them), centred at z[n], a ridge fit with an
    # unpenalised intercept: the prediction is y[n] + intercept. Catches a penalised intercept,
    # regressors not centred at z[n] (then the intercept is not the value at z[n]), α not
    # scaled by the mean diagonal.
    y, h, k, alpha, n = signal(), 3, 12, 0.5, 200
    out = KNNPredictor(h, 10.0, lags=LAGS, k=k, degree=1, alpha=alpha).predict_trace(y)
    Z, T = pairs(y, h, n)
    z = embed(y, n)
    nn = KNeighborsRegressor(n_neighbors=k, algorithm="brute").fit(Z, T).kneighbors(z[None])[1][0]
    X = Z[nn] - z
    A = np.hstack([np.ones((k, 1)), X])
    reg = alpha * np.trace(X.T @ X) / X.shape[1] * np.diag([0.0] + [1.0] * X.shape[1])
    coef = np.linalg.solve(A.T @ A + reg, A.T @ T[nn])
    np.testing.assert_allclose(out[n], y[n] + coef[0], rtol=1e-6, atol=1e-9)
    # and it is not the degree-0 mean (the test separates the two fits)
    assert np.max(np.abs(coef[0] - T[nn].mean(axis=0))) > 1e-3


def test_starts_as_none_until_k_pairs_are_known() -> None:
    # The first pair enters at n = max(lags) + h, the k-th at n = max(lags) + h + k - 1.
    # Catches an off-by-one in the library's start or a pair with an incomplete window.
    y, h, k = signal(), 2, 5
    out = KNNPredictor(h, 10.0, lags=LAGS, k=k, degree=0).predict_trace(y)
    first = max(LAGS) + h + k - 1
    np.testing.assert_array_equal(out[:first], y[:first])
    assert np.max(np.abs(out[first] - y[first])) > 1e-6


def test_nearest_neighbour_forecasts_a_periodic_signal_exactly() -> None:
    # A sharp, non-sinusoidal cycle of 20 samples (a linear AR model of short memory cannot
    # extrapolate it 8 samples ahead): after one cycle is in the library, k = 1 finds the
    # exact repetition. Catches the increment taken over the wrong horizon.
    n, period, h = 200, 20, 8
    phase = (np.arange(n) % period) / period
    s = np.where(phase < 0.3, phase / 0.3, (1 - phase) / 0.7) ** 3 * 10.0
    y = np.stack([s, 0.5 * s, -s], axis=1)
    out = KNNPredictor(h, 10.0, lags=(2, 5, 9), k=1, degree=0).predict_trace(y)
    start = 9 + h + period + 1
    np.testing.assert_allclose(out[start : n - h], y[start + h :], atol=1e-9)


def test_the_library_keeps_the_newest_max_library_pairs() -> None:
    # k = max_library, degree 0: the prediction is y[n] + the mean increment of the last
    # max_library pairs. Catches a ring buffer that overwrites the newest slot, or keeps all.
    y, h, m = signal(), 2, 9
    out = KNNPredictor(h, 10.0, lags=LAGS, k=m, degree=0, max_library=m).predict_trace(y)
    for n in (40, 123, 259):
        _, T = pairs(y, h, n)
        np.testing.assert_allclose(out[n], y[n] + T[-m:].mean(axis=0), rtol=1e-10)


def test_rejects_bad_parameters() -> None:
    with pytest.raises(InvalidArgumentError, match="degree"):
        make_predictor("knn", 2, 10.0, degree=2)
    with pytest.raises(InvalidArgumentError, match="lags"):
        make_predictor("knn", 2, 10.0, lags=())
    with pytest.raises(InvalidArgumentError, match="max_library"):
        make_predictor("knn", 2, 10.0, k=50, max_library=20)
    with pytest.raises(InvalidArgumentError, match="alpha"):
        make_predictor("knn", 2, 10.0, alpha=0.0)
