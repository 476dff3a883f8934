"""Online ridge regression on lagged increments; its lag window and regularisation chosen online.

A bank of ridge regressions (a "fast lane" of ridge lanes) shares one set of sufficient
statistics: the exponentially forgotten Gram matrix ``G = Σ λ^(n-i) u_i u_iᵀ`` and cross-moment
``b = Σ λ^(n-i) u_i t_iᵀ`` of the regressor ``u`` (the last ``max(taps)`` one-sample increments of
*all* axes, newest first) and the target ``t = y[i+h] - y[i]`` (the increment over the horizon).
Every ``refit_every`` samples each lane ``(M, α)`` solves
``(G_M + α · tr(G_M)/(dM) · I) W = b_M`` on the leading ``d·M`` regressors (``M`` taps), so ``α``
is scale-free; the prediction is ``ŷ[n+h] = y[n] + Wᵀ u[n]`` (direct multi-step: one regression
per horizon, no recursion). The output follows the lane with the smallest exponentially forgotten
3-D squared error over the last ``window_s`` seconds (the fast-lane rule of
:class:`~medrob_gym.predictors.fast_lane.FastLanePredictor`), so the window length and the
regularisation are tuned online on past data only (during ``medrob predict``'s warm-up and
after it), never on the future.

Why hand-written: scikit-learn's ``Ridge`` refits from the raw samples and has no forgetting;
here all lanes share one exponentially forgotten Gram matrix (the new pairs are folded in once
per fit by one matrix product) and each lane is a Cholesky solve (SciPy), which keeps the cost
per sample low. The weights equal ``sklearn.linear_model.Ridge`` on the same pairs (tested).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy.linalg import cho_factor, cho_solve
from threadpoolctl import ThreadpoolController

from medrob_gym._validation import check_int, check_positive
from medrob_gym.errors import InvalidArgumentError
from medrob_gym.predictors.base import Predictor, check_half_open, check_sequence
from medrob_gym.typing import FloatArray

__all__ = ["RidgePredictor"]


class RidgePredictor(Predictor):
    """Online ridge regression over a grid of lag windows × regularisations (see the module).

    Policy: every sample contributes the pair whose target just became known (regressor of
    ``n - h``, increment ``y[n] - y[n-h]``), forgotten by ``λ`` per sample; every
    ``refit_every`` such pairs they are folded into the Gram matrix and the lanes are re-solved
    (until the first fit every lane predicts ``none``); the output is the lane with the smallest recent error (exponential forgetting
    with time constant ``window_s``; ties and the start: the first lane). Lanes are chosen per
    stream.

    Args:
        taps: Lag windows ``M`` of the lanes, in samples (each lane uses the last ``M`` increments
            of every axis). At 10 Hz the default spans 1–4 s of history.
        alphas: Scale-free ridge regularisations ``α`` of the lanes (relative to the mean diagonal
            of ``G``).
        forgetting: ``λ`` in (0, 1] of the sufficient statistics (memory about ``1 / (1 - λ)``
            samples).
        refit_every: Samples between two solves of the lanes.
        window_s: Time constant in seconds of the lane errors that choose the output lane.
    """

    name = "ridge"

    def __init__(
        self,
        horizon: int = 1,
        sample_rate_hz: float = 26.0,
        taps: Sequence[int] = (10, 20, 40),
        alphas: Sequence[float] = (0.01, 0.1, 1.0),
        forgetting: float = 0.999,
        refit_every: int = 100,
        window_s: float = 10.0,
    ) -> None:
        super().__init__(horizon=horizon, sample_rate_hz=sample_rate_hz)
        self.taps = taps
        self.alphas = alphas
        self.forgetting = forgetting
        self.refit_every = refit_every
        self.window_s = window_s

    def _check_params(self) -> None:
        super()._check_params()
        taps = check_sequence(self.taps, "taps")
        alphas = check_sequence(self.alphas, "alphas")
        if not taps or not alphas:
            raise InvalidArgumentError("taps, alphas: each needs at least one value")
        for m in taps:
            check_int(m, "taps", minimum=1)
        for a in alphas:
            check_positive(a, "alphas")
        check_half_open(self.forgetting, "forgetting", 0.0, 1.0)
        check_int(self.refit_every, "refit_every", minimum=1)
        check_positive(self.window_s, "window_s")

    @property
    def lanes(self) -> list[tuple[int, float]]:
        """The ``(taps, alpha)`` of every lane, in lane order."""
        return [(int(m), float(a)) for m in self.taps for a in self.alphas]

    def _start(self, n_streams: int, n_axes: int) -> None:
        m_max = max(int(m) for m in self.taps)
        dim = m_max * n_axes
        n_lanes = len(self.lanes)
        ring = int(self.refit_every) + self.horizon
        self.G_ = np.zeros((n_streams, dim, dim))
        self.b_ = np.zeros((n_streams, dim, n_axes))
        # the last m_max one-sample increments, lag-major (newest first); a double-length ring
        # (each value written twice) keeps the window contiguous
        self.inc_ = np.zeros((n_streams, 2 * m_max, n_axes))
        self.inc_pos_ = m_max
        self.prev_: FloatArray | None = None
        # regressors u[n] and samples y[n] of the last refit_every + horizon samples: the pairs
        # (u[n-h], y[n] - y[n-h]) of a block are folded into G_, b_ at the next fit (the same
        # sums as a rank-1 update per sample, in one matrix product)
        self.ring_u_ = np.zeros((n_streams, ring, dim))
        self.ring_y_ = np.zeros((n_streams, ring, n_axes))
        self.block_n_ = 0
        # the weights of every lane side by side, lane l in columns l·d .. l·d + d - 1; a lane
        # with fewer taps has zero rows beyond its d·M regressors (one matmul predicts all lanes)
        self.W_ = np.zeros((n_streams, dim, n_lanes * n_axes))
        # lane errors without the constant factor (1 - β) of the forgetting rule (same argmin)
        self.lane_error_ = np.zeros((n_streams, n_lanes))
        self.lane_pred_ = np.zeros((self.horizon + 1, n_streams, n_lanes, n_axes))
        self.lane_ = np.zeros(n_streams, dtype=np.int64)
        self.beta_ = float(np.exp(-1.0 / (float(self.window_s) * float(self.sample_rate_hz))))
        self.streams_ = np.arange(n_streams)

    def _refit(self) -> None:
        n1, nb, h = self.n_seen_, self.block_n_, self.horizon
        ring = self.ring_u_.shape[1]
        n = np.arange(n1 - nb + 1, n1 + 1)  # the samples whose pairs are new
        U = self.ring_u_[:, (n - h) % ring]  # (S, B, dim)
        T = self.ring_y_[:, n % ring] - self.ring_y_[:, (n - h) % ring]  # (S, B, d)
        lam = float(self.forgetting)
        # G ← λ^B G + Σ_i λ^(B-1-i) u_i u_iᵀ  (and b likewise): B per-sample forgetting steps
        Uw = np.swapaxes(U * (lam ** np.arange(nb - 1, -1, -1.0))[None, :, None], 1, 2)
        self.block_n_ = 0
        n_s, d, n_a = self.n_streams_, self.n_axes_, len(self.alphas)
        with _single_thread():
            self.G_ = lam**nb * self.G_ + Uw @ U
            self.b_ = lam**nb * self.b_ + Uw @ T
            for i, m in enumerate(self.taps):
                k = int(m) * d
                for s in range(n_s):
                    G, b = self.G_[s, :k, :k], self.b_[s, :k]
                    scale = np.trace(G) / k + 1e-12
                    for a, alpha in enumerate(self.alphas):
                        A = G + (float(alpha) * scale) * np.eye(k)
                        col = (i * n_a + a) * d
                        try:  # A is symmetric positive definite: Cholesky (half an LU)
                            w = cho_solve(cho_factor(A, check_finite=False), b, check_finite=False)
                        except np.linalg.LinAlgError:  # round-off on a degenerate signal
                            continue  # keep the lane's previous weights
                        self.W_[s, :k, col : col + d] = w

    def _step(self, y: FloatArray) -> FloatArray:
        h, n = self.horizon, self.n_seen_
        m_max = self.inc_.shape[1] // 2
        pos = self.inc_pos_ = (self.inc_pos_ - 1) % m_max
        if self.prev_ is not None:
            inc = y - self.prev_
            self.inc_[:, pos] = inc
            self.inc_[:, pos + m_max] = inc
        self.prev_ = y.copy()
        u_now = self.inc_[:, pos : pos + m_max].reshape(y.shape[0], -1)  # (S, M·d), lag-major
        ring = self.ring_u_.shape[1]
        self.ring_u_[:, n % ring] = u_now
        self.ring_y_[:, n % ring] = y
        if n >= h:  # the predictions made at n - h can be scored now
            err = y[:, None, :] - self.lane_pred_[(n - h) % (h + 1)]
            self.lane_error_ *= self.beta_
            self.lane_error_ += np.einsum("sld,sld->sl", err, err)
            self.lane_ = np.argmin(self.lane_error_, axis=1)
            self.block_n_ += 1
            if self.block_n_ == ring - h:
                self._refit()
        lane_pred = (u_now[:, None, :] @ self.W_).reshape(self.lane_pred_.shape[1:])
        lane_pred += y[:, None, :]  # (S, lanes, d)
        self.lane_pred_[n % (h + 1)] = lane_pred
        return np.asarray(lane_pred[self.streams_, self.lane_])


_CONTROLLER: ThreadpoolController | None = None


def _single_thread() -> Any:
    """Limit BLAS to one thread for the small solves: on a loaded machine a multi-threaded
    OpenBLAS is 10-60× slower on 120×120 systems than one thread (measured)."""
    global _CONTROLLER
    if _CONTROLLER is None:
        _CONTROLLER = ThreadpoolController()
    return _CONTROLLER.limit(limits=1, user_api="blas")
