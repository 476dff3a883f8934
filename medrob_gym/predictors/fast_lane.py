"""The fast-lane predictor (Ernst et al. 2008): follow the best of a bank of predictors.

A bank of *lanes* runs in parallel on the same signal — nLMS over a grid of step sizes ``μ`` and
tap counts ``M``, MULIN over a grid of orders and smoothing weights, and ``none``. Each lane's
squared 3D prediction error is tracked with exponential forgetting over ``window_s`` seconds,

    E_l[n] = λ E_l[n-1] + (1 - λ) ‖y[n] - ŷ_l[n]‖²,   λ = exp(-1 / (window_s · f_s)),

(``ŷ_l[n]`` is the prediction lane ``l`` made ``h`` samples earlier), and the output at sample
``n`` is the prediction of the lane with the smallest ``E_l[n]`` (ties: the first lane, ``none``,
which is also the choice before any error is known). Lanes are chosen per stream (all axes of a
stream follow one lane), like the driver on the motorway of the notes who keeps his lane until
another one is faster.

Why hand-written: no library implements it. For speed the nLMS lanes are not separate objects but
one batched filter: weights ``(S, d, lanes, M_max)`` with the taps beyond each lane's ``M``
masked to zero; the MULIN lanes are one matrix product and one exponential average.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy.signal import lfilter

from medrob_gym._validation import check_int, check_positive
from medrob_gym.errors import InvalidArgumentError
from medrob_gym.predictors.base import Predictor, _History, check_sequence, lagged
from medrob_gym.predictors.lms import _Increments, increment_regressors
from medrob_gym.predictors.simple import mulin_coefficients
from medrob_gym.typing import FloatArray

__all__ = ["FastLanePredictor"]


def _as_tuple(values: Any, name: str) -> tuple[float, ...]:
    items = check_sequence(values, name)
    try:
        return tuple(float(v) for v in items)
    except (TypeError, ValueError) as exc:
        raise InvalidArgumentError(
            f"{name}: expected a sequence of numbers, got {values!r}"
        ) from exc


class FastLanePredictor(Predictor):
    """Fast lane over nLMS (``mus`` × ``taps``), MULIN (``mulin_orders`` × ``mulin_mus``) and none.

    Args:
        mus: nLMS step sizes, each in (0, 2) (Ernst et al.: (0, 0.3]).
        taps: nLMS tap counts ``M`` (Ernst et al.: 1-15; 24 added for long horizons).
        mulin_orders, mulin_mus: MULIN lanes (empty tuples: no MULIN lanes).
        window_s: Time constant of the exponential forgetting of the lane errors, seconds.
        eps: nLMS normalisation regulariser, mm².
    """

    name = "fast-lane"

    def __init__(
        self,
        horizon: int = 1,
        sample_rate_hz: float = 26.0,
        mus: Sequence[float] = (0.01, 0.02, 0.05, 0.1, 0.2, 0.3),
        taps: Sequence[int] = (1, 2, 4, 8, 12, 15, 24),
        mulin_orders: Sequence[int] = (0, 1, 2),
        mulin_mus: Sequence[float] = (0.1, 0.3, 0.6, 1.0),
        window_s: float = 10.0,
        eps: float = 1e-4,
    ) -> None:
        super().__init__(horizon=horizon, sample_rate_hz=sample_rate_hz)
        self.mus = mus
        self.taps = taps
        self.mulin_orders = mulin_orders
        self.mulin_mus = mulin_mus
        self.window_s = window_s
        self.eps = eps

    def _check_params(self) -> None:
        super()._check_params()
        mus = _as_tuple(self.mus, "mus")
        if not mus or any(not 0 < m < 2 for m in mus):
            raise InvalidArgumentError(f"mus: need at least one step size in (0, 2), got {mus}")
        taps = [check_int(t, "taps", minimum=1) for t in check_sequence(self.taps, "taps")]
        if not taps:
            raise InvalidArgumentError("taps: need at least one tap count")
        for o in check_sequence(self.mulin_orders, "mulin_orders"):
            if check_int(o, "mulin_orders", minimum=0) > 3:
                raise InvalidArgumentError(f"mulin_orders: orders are 0-3, got {o}")
        if any(not 0 < m <= 1 for m in _as_tuple(self.mulin_mus, "mulin_mus")):
            raise InvalidArgumentError(f"mulin_mus: each must be in (0, 1], got {self.mulin_mus}")
        check_positive(self.window_s, "window_s")
        check_positive(self.eps, "eps")

    # ------------------------------------------------------------------ lanes
    def lane_params(self) -> list[dict[str, Any]]:
        """One dict per lane, in lane order: ``{"predictor": name, **hyperparameters}``."""
        lanes: list[dict[str, Any]] = [{"predictor": "none"}]
        lanes += [
            {"predictor": "nlms", "mu": float(mu), "taps": int(m), "eps": float(self.eps)}
            for mu in self.mus
            for m in self.taps
        ]
        lanes += [
            {"predictor": "mulin", "order": int(o), "mu": float(mu)}
            for o in self.mulin_orders
            for mu in self.mulin_mus
        ]
        return lanes

    def _start(self, n_streams: int, n_axes: int) -> None:
        h = self.horizon
        taps = np.array([int(t) for t in self.taps])
        mus = np.array(_as_tuple(self.mus, "mus"))
        self.m_max_ = int(taps.max())
        lane_mu = np.repeat(mus, len(taps))
        lane_taps = np.tile(taps, len(mus))
        self.lane_mu_ = lane_mu
        self.lane_tap_index_ = lane_taps - 1
        self.mask_ = (np.arange(self.m_max_)[None, :] < lane_taps[:, None]).astype(float)
        self.norm_matrix_ = np.ascontiguousarray(self.mask_.T)  # (M_max, lanes)
        self.w_ = np.zeros((n_streams, n_axes, lane_mu.size, self.m_max_))
        self.step_ = np.empty_like(self.w_)
        orders = [int(o) for o in self.mulin_orders]
        mmus = np.array(_as_tuple(self.mulin_mus, "mulin_mus"))
        self.n_mulin_ = len(orders) * mmus.size
        k_max = (max(orders) + 2) if orders else 1
        coef = np.zeros((len(orders), k_max))
        for i, o in enumerate(orders):
            c = mulin_coefficients(o)
            c[0] -= 1.0
            coef[i, : c.size] = c
        self.mulin_coef_ = coef
        self.mulin_lags_ = np.arange(k_max) * h
        self.mulin_mu_ = mmus
        self.mulin_smoothed_ = np.zeros((n_streams, n_axes, len(orders), mmus.size))
        self.increments_ = _Increments(self.m_max_ + h, (n_streams, n_axes))
        self.history_ = _History(int(self.mulin_lags_[-1]) + 1, (n_streams, n_axes))
        self.n_lanes_ = 1 + lane_mu.size + self.n_mulin_
        self.lane_predictions_ = np.zeros((n_streams, n_axes, self.n_lanes_))
        self.pred_history_ = _History(h + 1, (n_streams, n_axes, self.n_lanes_))
        self.lane_error_ = np.zeros((n_streams, self.n_lanes_))
        self.forget_ = float(np.exp(-1.0 / (float(self.window_s) * float(self.sample_rate_hz))))
        self.lane_ = np.zeros(n_streams, dtype=int)
        self.stream_index_ = np.arange(n_streams)

    def _nlms_step(self, y: FloatArray) -> FloatArray:
        """Advance the batched nLMS lanes by one sample; their predictions ``(S, d, L_nlms)``."""
        # the nLMS lanes, one batched filter (weights beyond a lane's taps stay 0)
        inc = self.increments_.push(y)
        u_now, u_old, target = increment_regressors(inc, self.m_max_, self.horizon)
        w = self.w_
        e = target[..., None] - (w @ u_old[..., None])[..., 0]
        norm = self.eps + (u_old * u_old) @ self.norm_matrix_  # Σ_{j < M_l} u_j²
        step = self.step_  # scratch (S, d, lanes, M_max): the masked, scaled regressor
        np.multiply(u_old[..., None, :], self.mask_, out=step)
        step *= (self.lane_mu_ * e / norm)[..., None]
        w += step
        return np.asarray(y[..., None] + (w @ u_now[..., None])[..., 0])

    def _step(self, y: FloatArray) -> FloatArray:
        h = self.horizon
        hist = self.history_
        hist.push(y)
        nlms = self._nlms_step(y)
        preds = self.lane_predictions_
        preds[..., 0] = y
        preds[..., 1 : 1 + nlms.shape[-1]] = nlms
        # the MULIN lanes: corrections of every order, smoothed with every mu
        if self.n_mulin_:
            lags = hist.lags(self.mulin_lags_)  # (k, S, d)
            n_s, n_d = y.shape
            c = (self.mulin_coef_ @ lags.reshape(lags.shape[0], -1)).reshape(-1, n_s, n_d)
            c = c.transpose(1, 2, 0)[..., None]  # (S, d, orders, 1)
            if self.n_seen_ == 0:
                self.mulin_smoothed_ = np.broadcast_to(c, self.mulin_smoothed_.shape).copy()
            else:
                mu = self.mulin_mu_
                self.mulin_smoothed_ = mu * c + (1.0 - mu) * self.mulin_smoothed_
            preds[..., 1 + nlms.shape[-1] :] = y[..., None] + self.mulin_smoothed_.reshape(
                *y.shape, -1
            )
        # lane errors (of the predictions made h samples ago) and the choice
        if self.n_seen_ >= h:
            err = y[..., None] - self.pred_history_.lag(h - 1)  # made at n - h
            sq = np.einsum("sdl,sdl->sl", err, err)
            lam = self.forget_
            self.lane_error_ = lam * self.lane_error_ + (1.0 - lam) * sq
            self.lane_ = np.argmin(self.lane_error_, axis=-1)
        self.pred_history_.push(preds)
        return np.asarray(preds[self.stream_index_, :, self.lane_])  # (S, d)

    def _run(self, Y: FloatArray) -> FloatArray:
        """The whole block at once: only the nLMS recursion loops; the MULIN lanes, the lane
        errors and the choice are vectorised over time (same numbers as :meth:`_step`)."""
        h, n_t = self.horizon, Y.shape[0]
        n_nlms = self.lane_mu_.size
        preds = np.empty((*Y.shape, self.n_lanes_))
        preds[..., 0] = Y
        for n in range(n_t):
            preds[n, ..., 1 : 1 + n_nlms] = self._nlms_step(Y[n])
        if self.n_mulin_:
            lags = lagged(Y, self.mulin_lags_)  # (k, T, S, d)
            c = np.moveaxis(np.tensordot(self.mulin_coef_, lags, axes=(1, 0)), 0, -1)
            mus = self.mulin_mu_
            sm = np.empty((*c.shape, mus.size))
            for j, mu in enumerate(mus):
                zi = ((1.0 - mu) * c[0])[None]
                sm[..., j] = lfilter([mu], [1.0, -(1.0 - mu)], c, axis=0, zi=zi)[0]
            preds[..., 1 + n_nlms :] = Y[..., None] + sm.reshape(*Y.shape, -1)
            self.mulin_smoothed_ = sm[-1].copy()
        lam = self.forget_
        lane_error = np.zeros((n_t, Y.shape[1], self.n_lanes_))
        if n_t > h:
            err = Y[h:, ..., None] - preds[:-h]
            sq = np.einsum("tsdl,tsdl->tsl", err, err)
            zi = np.zeros((1, *sq.shape[1:]))
            lane_error[h:] = lfilter([1.0 - lam], [1.0, -lam], sq, axis=0, zi=zi)[0]
        lane = np.argmin(lane_error, axis=-1)  # (T, S); before n = h: all 0 -> lane 0 (none)
        out = np.take_along_axis(preds, lane[:, None, :, None].transpose(0, 2, 1, 3), axis=-1)
        # leave the online state where the per-sample path would be
        for row in Y[max(0, n_t - self.history_.size) :]:
            self.history_.push(row)
        for row in preds[max(0, n_t - self.pred_history_.size) :]:
            self.pred_history_.push(row)
        self.lane_predictions_ = preds[-1].copy()
        if getattr(self, "_keep_lanes", False):
            self.lane_trace_ = preds
        self.lane_error_ = lane_error[-1].copy()
        self.lane_ = lane[-1].copy()
        return np.asarray(out[..., 0])

    def predict_lanes(self, Y: Any) -> tuple[FloatArray, FloatArray]:
        """``(predict_trace(Y), lanes)`` with every lane's predictions ``lanes`` (``(T, d, L)``),
        in :meth:`lane_params` order — to compare the fast lane with each of its lanes."""
        self._keep_lanes = True
        try:
            out = self.predict_trace(Y)
        finally:
            self._keep_lanes = False
        return out, self.lane_trace_[:, 0]

    @property
    def current_lane(self) -> list[dict[str, Any]]:
        """The lane each stream follows now (its :meth:`lane_params` entry)."""
        lanes = self.lane_params()
        return [lanes[int(i)] for i in self.lane_]
