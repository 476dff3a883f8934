"""The reference predictor ``none`` and MULIN (multi-step linear prediction).

MULIN (Ernst & Schweikard 2008, "multi-step linear interpolation") is not
in any maintained library, so it is written here; it is a few lines of NumPy.
"""

from __future__ import annotations

from math import comb

import numpy as np
from scipy.signal import lfilter

from medrob_gym._validation import check_in_range, check_int
from medrob_gym.predictors.base import Predictor, _History, check_half_open, lagged
from medrob_gym.typing import FloatArray

__all__ = ["MulinPredictor", "NonePredictor"]


class NonePredictor(Predictor):
    """No prediction: ``ŷ[n + h] = y[n]`` (hold the newest sample).

    The reference of every relative figure (``relative_rms`` of ``none`` is 1 by definition).
    """

    name = "none"

    def __init__(self, horizon: int = 1, sample_rate_hz: float = 26.0) -> None:
        super().__init__(horizon=horizon, sample_rate_hz=sample_rate_hz)

    def _step(self, y: FloatArray) -> FloatArray:
        return y.copy()

    def _run(self, Y: FloatArray) -> FloatArray:
        return Y.copy()


def mulin_coefficients(order: int) -> FloatArray:
    """Weights ``a_j`` with ``ŷ(n + h) = Σ_j a_j y(n - j h)``, ``j = 0..order+1``, for MULIN_order.

    From the notes: ``p(n+h) = p(n) + e*(n+h)`` with the error ``e(n) = p(n) - p(n-h)``
    extrapolated by finite differences of order ``order`` (order 0: ``e* = e(n)``; order 1:
    ``e* = e(n) + [e(n) - e(n-h)]``; ...). Expanded, MULIN_k is the (k+1)-th order forward
    difference extrapolation ``a_j = (-1)^j C(k+2, j+1)``: exact on polynomials of degree ``k+1``.
    """
    return np.array([(-1) ** j * comb(order + 2, j + 1) for j in range(order + 2)], dtype=float)


class MulinPredictor(Predictor):
    """MULIN of order 0-3 with exponential smoothing (Ernst & Schweikard 2008).

    ``ŷ(n+h) = y(n) + c̄(n)``, where the MULIN correction ``c(n) = Σ_j a_j y(n - j h) - y(n)``
    (see :func:`mulin_coefficients`; exact on polynomials of degree ``order + 1``) is smoothed by
    exponential averaging ``c̄(n) = μ c(n) + (1 - μ) c̄(n-1)``. ``μ = 1`` is the unsmoothed MULIN;
    smaller ``μ`` damps the noise that the higher orders amplify. Before ``(order+1)·h`` samples
    have been seen, the missing past repeats the first sample.

    Args:
        order: 0 (linear extrapolation of the signal) to 3.
        mu: Exponential smoothing weight of the newest correction, in (0, 1].
    """

    name = "mulin"

    def __init__(
        self, horizon: int = 1, sample_rate_hz: float = 26.0, order: int = 1, mu: float = 0.3
    ) -> None:
        super().__init__(horizon=horizon, sample_rate_hz=sample_rate_hz)
        self.order = order
        self.mu = mu

    def _check_params(self) -> None:
        super()._check_params()
        check_int(self.order, "order", minimum=0)
        check_in_range(self.order, "order", 0, 3)
        check_half_open(self.mu, "mu", 0.0, 1.0)

    def _start(self, n_streams: int, n_axes: int) -> None:
        self.coef_ = mulin_coefficients(self.order)
        self.coef_[0] -= 1.0  # the correction c = Σ a_j y(n - jh) - y(n)
        self.lags_ = np.arange(self.order + 2) * self.horizon
        self.history_ = _History(int(self.lags_[-1]) + 1, (n_streams, n_axes))
        self.smoothed_ = np.zeros((n_streams, n_axes))

    def _step(self, y: FloatArray) -> FloatArray:
        self.history_.push(y)
        c = np.tensordot(self.coef_, self.history_.lags(self.lags_), axes=1)
        if self.n_seen_ == 0:
            self.smoothed_ = c
        else:
            self.smoothed_ = self.mu * c + (1.0 - self.mu) * self.smoothed_
        return y + self.smoothed_

    def _run(self, Y: FloatArray) -> FloatArray:
        c = np.tensordot(self.coef_, lagged(Y, self.lags_), axes=1)  # (T, S, d)
        mu = float(self.mu)
        zi = ((1.0 - mu) * c[0])[None]
        sm = lfilter([mu], [1.0, -(1.0 - mu)], c, axis=0, zi=zi)[0]
        # leave the online state where the per-sample path would be
        n_t = Y.shape[0]
        for row in Y[max(0, n_t - self.history_.size) :]:
            self.history_.push(row)
        self.history_.count = n_t
        self.smoothed_ = sm[-1].copy()
        return np.asarray(Y + sm)
