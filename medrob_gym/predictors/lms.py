"""Adaptive linear filters: the notes' scalar LMS, normalised LMS (nLMS) and RLS.

nLMS and RLS predict the *increment* over the horizon, ``y[n+h] - y[n]``, from the last ``M``
one-sample increments ``y[n-j] - y[n-j-1]`` (``j = 0..M-1``), as is usual in the respiratory
motion literature (Ernst et al.): the increments have no offset (the marker's absolute position
in mm, often hundreds of mm, is irrelevant), so the filter starts as ``none`` (zero weights) and
adapts to the breathing shape. The error of a prediction is only known ``h`` samples later, so
the weights are updated at sample ``n`` with the regressor of sample ``n - h``.

Why hand-written: there is no maintained, batched LMS/nLMS/RLS in the field's libraries
(padasip has per-sample Python filters without many-stream batching); the update rules are a few
lines of NumPy and run here on all streams and axes at once.
"""

from __future__ import annotations

import numpy as np

from medrob_gym._validation import check_flag, check_int, check_positive
from medrob_gym.predictors.base import Predictor, _History, check_half_open
from medrob_gym.typing import FloatArray

__all__ = ["LMSPredictor", "NLMSPredictor", "RLSPredictor", "increment_regressors"]


class _Increments:
    """The last ``size`` one-sample increments ``y[n-j] - y[n-j-1]`` (newest first), ``(S, d, size)``.

    Increments before the first sample are 0 (the signal "held" its first value), the same
    convention as :class:`~medrob_gym.predictors.base._History`. A double-length ring (each
    value written twice) keeps the window contiguous without shifting the buffer.
    """

    def __init__(self, size: int, shape: tuple[int, ...]) -> None:
        self.size = size
        self.buf = np.zeros((*shape, 2 * size))
        self.pos = size  # the window is buf[..., pos : pos + size]
        self.prev: FloatArray | None = None

    def push(self, y: FloatArray) -> FloatArray:
        self.pos = self.pos - 1 if self.pos > 0 else self.size - 1
        pos, buf = self.pos, self.buf
        if self.prev is None:
            buf[..., pos] = 0.0
        else:
            np.subtract(y, self.prev, out=buf[..., pos])
        buf[..., pos + self.size] = buf[..., pos]
        self.prev = y.copy()
        return buf[..., pos : pos + self.size]


def increment_regressors(
    inc: FloatArray, taps: int, horizon: int
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``(u_now, u_old, target)`` from the increments ``inc`` (``(S, d, >= taps + horizon)``).

    ``u_now[..., j] = y[n-j] - y[n-j-1]`` and ``u_old`` the same at ``n - horizon``, both
    ``(S, d, taps)``; ``target = y[n] - y[n - horizon]`` (``(S, d)``): what ``u_old`` should have
    predicted.
    """
    return inc[..., :taps], inc[..., horizon : horizon + taps], inc[..., :horizon].sum(axis=-1)


class LMSPredictor(Predictor):
    """Scalar-weight LMS (Schweikard & Ernst 2015): ``ŷ[n+h] = w_n · y[n]``, ``w_0 = 1``.

    Update (gradient descent on ``E = e²``, delayed by the horizon):
    ``e = y[n] - w · y[n-h]``, ``w ← w + μ e y[n-h] / (ε + y[n-h]²)`` with ``normalized=True``
    (default: scale-free, stable for ``0 < μ < 2``), or ``w ← w + μ e y[n-h]`` with
    ``normalized=False`` (the notes' literal rule; ``μ`` then has units 1/mm² and must be tiny for
    signals far from 0 mm). One weight per axis. As the notes say, it is not robust: a scalar gain
    on the raw position cannot model the breathing dynamics. Kept as the textbook baseline.
    """

    name = "lms"

    def __init__(
        self,
        horizon: int = 1,
        sample_rate_hz: float = 26.0,
        mu: float = 0.01,
        normalized: bool = True,
        eps: float = 1e-6,
    ) -> None:
        super().__init__(horizon=horizon, sample_rate_hz=sample_rate_hz)
        self.mu = mu
        self.normalized = normalized
        self.eps = eps

    def _check_params(self) -> None:
        super()._check_params()
        check_positive(self.mu, "mu")
        check_positive(self.eps, "eps")
        check_flag(self.normalized, "normalized")

    def _start(self, n_streams: int, n_axes: int) -> None:
        self.w_ = np.ones((n_streams, n_axes))
        self.history_ = _History(self.horizon + 1, (n_streams, n_axes))

    def _step(self, y: FloatArray) -> FloatArray:
        self.history_.push(y)
        if self.n_seen_ >= self.horizon:
            y_old = self.history_.lag(self.horizon)
            e = y - self.w_ * y_old
            step = self.mu * e * y_old
            if self.normalized:
                step = step / (self.eps + y_old * y_old)
            self.w_ = self.w_ + step
        return self.w_ * y


class NLMSPredictor(Predictor):
    """Normalised LMS with ``M`` taps on the signal increments (the clinically used predictor).

    ``ŷ[n+h] = y[n] + wᵀ u[n]`` with ``u[n] = (y[n]-y[n-1], ..., y[n-M+1]-y[n-M])``; update
    ``e = (y[n] - y[n-h]) - wᵀ u[n-h]``, ``w ← w + μ e u[n-h] / (ε + ‖u[n-h]‖²)``.
    One weight vector per axis, starting at 0 (the ``none`` prediction).

    Args:
        mu: Step size, in (0, 2) for stability; the respiratory literature uses (0, 0.3].
        taps: ``M``, the number of past increments (1-15 typical).
        eps: Regulariser of the normalisation, mm².

    The defaults (``mu=0.05``, ``taps=15``) were chosen on synthetic breathing and on the
    warm-up segments of the ExtMarker traces (never on their scored part).
    """

    name = "nlms"

    def __init__(
        self,
        horizon: int = 1,
        sample_rate_hz: float = 26.0,
        mu: float = 0.05,
        taps: int = 15,
        eps: float = 1e-4,
    ) -> None:
        super().__init__(horizon=horizon, sample_rate_hz=sample_rate_hz)
        self.mu = mu
        self.taps = taps
        self.eps = eps

    def _check_params(self) -> None:
        super()._check_params()
        check_half_open(self.mu, "mu", 0.0, 2.0)
        check_int(self.taps, "taps", minimum=1)
        check_positive(self.eps, "eps")

    def _start(self, n_streams: int, n_axes: int) -> None:
        self.w_ = np.zeros((n_streams, n_axes, self.taps))
        self.increments_ = _Increments(self.taps + self.horizon, (n_streams, n_axes))

    def _step(self, y: FloatArray) -> FloatArray:
        inc = self.increments_.push(y)
        u_now, u_old, target = increment_regressors(inc, self.taps, self.horizon)
        w = self.w_
        e = target - (w * u_old).sum(axis=-1)
        norm = self.eps + (u_old * u_old).sum(axis=-1)
        w += (self.mu * e / norm)[..., None] * u_old
        return y + (w * u_now).sum(axis=-1)


class RLSPredictor(Predictor):
    """Recursive least squares with forgetting on the signal increments.

    ``k = P u / (λ + uᵀ P u)``, ``w ← w + k e``, ``P ← (P - k uᵀ P) / λ`` with ``u = u[n-h]`` and
    ``e`` the delayed error as in :class:`NLMSPredictor`; ``P_0 = I / δ``. With
    ``cross_axis=True`` (default) the regressor of every axis holds the last ``taps``
    increments of *all* axes (``d·taps`` weights per axis): the axes of one marker move with
    the same breath, so each helps to predict the others (and ``P``, which depends only on the
    regressor, is shared by the axes of a stream). Steps whose regressor is (numerically) zero
    are skipped, so ``P`` does not blow up on a constant signal.

    Args:
        taps: Number of past increments per axis.
        forgetting: ``λ`` in (0, 1]; the memory is about ``1 / (1 - λ)`` samples.
        delta: Initial regularisation ``δ`` (mm²).
        cross_axis: Use the increments of all axes for each axis (see above).
    """

    name = "rls"

    def __init__(
        self,
        horizon: int = 1,
        sample_rate_hz: float = 26.0,
        taps: int = 32,
        forgetting: float = 0.999,
        delta: float = 1.0,
        cross_axis: bool = True,
    ) -> None:
        super().__init__(horizon=horizon, sample_rate_hz=sample_rate_hz)
        self.taps = taps
        self.forgetting = forgetting
        self.delta = delta
        self.cross_axis = cross_axis

    def _check_params(self) -> None:
        super()._check_params()
        check_int(self.taps, "taps", minimum=1)
        check_half_open(self.forgetting, "forgetting", 0.0, 1.0)
        check_positive(self.delta, "delta")
        check_flag(self.cross_axis, "cross_axis")

    def _start(self, n_streams: int, n_axes: int) -> None:
        m = self.taps * n_axes if self.cross_axis else self.taps
        lead = (n_streams,) if self.cross_axis else (n_streams, n_axes)
        self.w_ = np.zeros((n_streams, n_axes, m))
        # P = P_scale_ · P_: the forgetting factor 1/λ goes into the scalar P_scale_, which saves
        # one pass over the m×m matrix per step (folded back into P_ when it grows large)
        self.P_ = np.broadcast_to(np.eye(m) / self.delta, (*lead, m, m)).copy()
        self.P_scale_ = np.ones(lead)
        self.outer_ = np.empty_like(self.P_)  # scratch for the rank-1 update
        self.increments_ = _Increments(self.taps + self.horizon, (n_streams, n_axes))

    def _step(self, y: FloatArray) -> FloatArray:
        inc = self.increments_.push(y)
        u_now, u_old, target = increment_regressors(inc, self.taps, self.horizon)
        lam = float(self.forgetting)
        if self.cross_axis:  # one regressor (S, d·taps) shared by the axes of a stream
            u_now = u_now.reshape(u_now.shape[0], -1)
            u_old = u_old.reshape(u_old.shape[0], -1)
            e = target - (self.w_ @ u_old[..., None])[..., 0]  # (S, d)
        else:
            e = target - (self.w_ * u_old).sum(axis=-1)
        P, c = self.P_, self.P_scale_
        Ptu = (P @ u_old[..., None])[..., 0]  # P_ u (unscaled)
        Pu = c[..., None] * Ptu
        k = Pu / (lam + (u_old * Pu).sum(axis=-1))[..., None]
        dw = e[..., None] * k[:, None, :] if self.cross_axis else k * e[..., None]
        active = (u_old * u_old).sum(axis=-1) > 1e-18
        # P ← (P - k uᵀ P) / λ  ⇔  P_ ← P_ - k (P_ u)ᵀ,  P_scale_ ← P_scale_ / λ
        np.multiply(k[..., :, None], Ptu[..., None, :], out=self.outer_)
        if active.all():  # the usual case: update in place
            self.w_ += dw
            P -= self.outer_
            c *= 1.0 / lam
        else:
            act_w = active[:, None, None] if self.cross_axis else active[..., None]
            self.w_ += np.where(act_w, dw, 0.0)
            self.P_ = P = np.where(active[..., None, None], P - self.outer_, P)
            self.P_scale_ = c = np.where(active, c * (1.0 / lam), c)
        if self.n_seen_ % 64 == 63:  # fold the scale back; keep P symmetric against round-off
            self.P_ = (0.5 * c)[..., None, None] * (P + np.swapaxes(P, -1, -2))
            self.P_scale_ = np.ones_like(c)
        if self.cross_axis:
            return y + (self.w_ @ u_now[..., None])[..., 0]
        return y + (self.w_ * u_now).sum(axis=-1)
