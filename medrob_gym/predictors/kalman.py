"""Kalman-filter predictors built on filterpy.

Each axis of each stream is filtered independently with the same linear-Gaussian model, so the
covariance ``P`` and the gain ``K`` follow one data-independent recursion shared by all of them.
That recursion is run by :class:`filterpy.kalman.KalmanFilter` (its ``predict``/``update``); the
state means of all streams and axes are then advanced together in NumPy with filterpy's gain::

    x⁻ = F x                    (predict)
    y  = z - H x⁻               (innovation)
    x  = x⁻ + K y               (update, K from filterpy: K = P⁻Hᵀ(H P⁻ Hᵀ + R)⁻¹)
    ŷ[n+h] = H Fʰ x             (h-step prediction)

Once the gain has converged (max change < 1e-12), it is frozen: the steady-state Kalman filter.
As the gain sequence depends only on the model (not on the data), it is computed once per model
by filterpy and cached, so the per-sample cost is a few NumPy operations. The numbers are the
same in every code path because every path uses this one gain sequence.

State models (``model``):

- ``"cv"``: constant velocity, ``x = (p, v)``, ``F = [[1, dt], [0, 1]]``;
- ``"ca"``: constant acceleration, ``x = (p, v, a)``;
- ``"harmonic"``: a sinusoid of frequency ``frequency_hz`` on a slowly drifting baseline,
  ``x = (b, s, c)``, ``p = b + s``; ``(s, c)`` rotates by ``ω dt`` per sample.

``Q`` is filterpy's ``Q_discrete_white_noise`` (variance ``q``) for ``cv``/``ca``, and
``q·dt·diag(0.1, 1, 1)`` for ``harmonic``; ``R = r`` (mm²).
"""

from __future__ import annotations

import numpy as np
from filterpy.common import Q_discrete_white_noise
from filterpy.kalman import KalmanFilter

from medrob_gym._validation import check_choice, check_positive
from medrob_gym.predictors.base import Predictor
from medrob_gym.typing import FloatArray

_GAIN_CACHE: dict[tuple[object, ...], FloatArray] = {}
_MAX_GAIN_STEPS = 100_000


def gain_sequence(kf: KalmanFilter, tol: float = 1e-12) -> FloatArray:
    """Kalman gains ``K_1, K_2, ...`` (``(n, dim_x)``) of ``kf`` until they change < ``tol``.

    Runs filterpy's ``predict()``/``update()`` (the covariance recursion does not depend on the
    measurements, so ``z = 0`` is fed). The last row is the steady-state gain.
    """
    key: tuple[object, ...] = (
        *(np.asarray(m, dtype=float).tobytes() for m in (kf.F, kf.H, kf.Q, kf.R, kf.P)),
        tol,
    )
    if key not in _GAIN_CACHE:
        gains = []
        prev = np.full(kf.dim_x, np.inf)
        z = np.zeros(1)
        for _ in range(_MAX_GAIN_STEPS):
            kf.predict()
            kf.update(z)
            K = np.asarray(kf.K, dtype=float)[:, 0].copy()
            gains.append(K)
            if np.max(np.abs(K - prev)) < tol:
                break
            prev = K
        _GAIN_CACHE[key] = np.array(gains)
    return _GAIN_CACHE[key]


__all__ = ["KALMAN_MODELS", "KalmanPredictor"]

KALMAN_MODELS = ("cv", "ca", "harmonic")


class KalmanPredictor(Predictor):
    """Kalman predictor (constant velocity / acceleration or harmonic state model, filterpy).

    Args:
        model: ``"cv"``, ``"ca"`` or ``"harmonic"`` (see the module docstring).
        q: Process-noise variance: filterpy's ``var`` of ``Q_discrete_white_noise``, the variance of
            the unmodelled acceleration (``cv``, mm²/s⁴) or jerk (``ca``); for ``harmonic`` the
            random-walk intensity of the oscillator state (mm²/s). The default (300, ``cv``) was
            chosen on synthetic breathing and warm-up data.
        r: Measurement-noise variance, mm².
        frequency_hz: Breathing frequency of the ``harmonic`` model.
        p0: Initial state variance (mm², mm²/s², ...).
    """

    name = "kalman"

    def __init__(
        self,
        horizon: int = 1,
        sample_rate_hz: float = 26.0,
        model: str = "cv",
        q: float = 300.0,
        r: float = 0.05,
        frequency_hz: float = 0.25,
        p0: float = 100.0,
    ) -> None:
        super().__init__(horizon=horizon, sample_rate_hz=sample_rate_hz)
        self.model = model
        self.q = q
        self.r = r
        self.frequency_hz = frequency_hz
        self.p0 = p0

    def _check_params(self) -> None:
        super()._check_params()
        check_choice(self.model, "model", KALMAN_MODELS)
        check_positive(self.q, "q")
        check_positive(self.r, "r")
        check_positive(self.frequency_hz, "frequency_hz")
        check_positive(self.p0, "p0")

    def build_filter(self) -> KalmanFilter:
        """A fresh :class:`filterpy.kalman.KalmanFilter` (one axis) for this model."""
        dt = self.dt_s
        if self.model == "harmonic":
            kf = KalmanFilter(dim_x=3, dim_z=1)
            w = 2.0 * np.pi * float(self.frequency_hz) * dt
            kf.F = np.array([[1.0, 0, 0], [0, np.cos(w), np.sin(w)], [0, -np.sin(w), np.cos(w)]])
            kf.H = np.array([[1.0, 1.0, 0.0]])
            kf.Q = float(self.q) * dt * np.diag([0.1, 1.0, 1.0])
        else:
            dim = 2 if self.model == "cv" else 3
            kf = KalmanFilter(dim_x=dim, dim_z=1)
            if dim == 2:
                F = np.array([[1.0, dt], [0.0, 1.0]])
            else:
                F = np.array([[1.0, dt, 0.5 * dt * dt], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
            kf.F = F
            kf.H = np.eye(1, dim)
            kf.Q = Q_discrete_white_noise(dim=dim, dt=dt, var=float(self.q))
        kf.R = np.array([[float(self.r)]])
        kf.P = np.eye(kf.dim_x) * float(self.p0)
        return kf

    def _start(self, n_streams: int, n_axes: int) -> None:
        kf = self.build_filter()
        self.F_ = np.asarray(kf.F, dtype=float)
        self.H_ = np.asarray(kf.H, dtype=float)[0]
        self.Hh_ = self.H_ @ np.linalg.matrix_power(self.F_, self.horizon)
        self.gains_ = gain_sequence(kf)
        self.x_ = np.zeros((n_streams, n_axes, kf.dim_x))

    @property
    def gain_frozen_(self) -> bool:
        """Whether the filter runs on its steady-state gain now."""
        return bool(self.n_seen_ >= len(self.gains_))

    def _step(self, y: FloatArray) -> FloatArray:
        n = self.n_seen_
        if n == 0:
            self.x_[..., 0] = y
        gains = self.gains_
        self.K_ = gains[n] if n < len(gains) else gains[-1]
        x_prior = self.x_ @ self.F_.T
        innovation = y - x_prior @ self.H_
        self.x_ = x_prior + innovation[..., None] * self.K_
        return np.asarray(self.x_ @ self.Hh_)
