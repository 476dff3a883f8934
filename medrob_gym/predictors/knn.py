"""Nearest-neighbour ("method of analogues") prediction in a delay embedding.

At sample ``n`` the signal's recent shape is embedded as ``z[n] = (y[n] - y[n - l])`` for the
lags ``l`` of ``lags`` (all axes, so the embedding is invariant to a baseline offset). The
library holds the pairs ``(z[i], y[i + h] - y[i])`` whose target ``y[i + h]`` has arrived
(``i + h <= n``): the pair of ``i = n - h`` is added at sample ``n``, before predicting. The
prediction is ``ŷ[n + h] = y[n] + c``, with ``c`` from the ``k`` library pairs nearest to ``z[n]``
(Euclidean distance):

- ``degree=0``: the mean of their increments (Lorenz's analogues; kNN regression);
- ``degree=1``: the intercept of a ridge regression of their increments on ``z_i - z[n]``
  (local linear regression, as LOESS), regularised by ``alpha · tr(XᵀX) / D`` (scale-free,
  as :class:`~medrob_gym.predictors.ridge.RidgePredictor`; the intercept is not penalised).

A quasi-periodic breathing trace repeats its shapes, so the increments that followed the most
similar past shapes are a nonlinear forecast that a linear AR model cannot make (the amplitude
and the period of a cycle change together). Farmer & Sidorowich, Phys. Rev. Lett. 59 (1987) 845
("Predicting chaotic time series") describe the local linear form.

Why hand-written: scikit-learn's ``KNeighborsRegressor`` has a fixed training set (a refit per
sample rebuilds its index) and no local linear fit; here the library is a ring buffer that
grows by one pair per sample, the distances to it are one batched matrix product per sample
(the same ``‖a‖² − 2a·b + ‖b‖²`` form as scikit-learn's brute-force search) and the local fits
of all streams are one batched solve. ``degree=0`` equals ``KNeighborsRegressor`` on the same
pairs (tested).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from medrob_gym._validation import check_choice, check_int, check_positive
from medrob_gym.errors import InvalidArgumentError
from medrob_gym.predictors.base import Predictor, _History, check_sequence
from medrob_gym.typing import FloatArray

__all__ = ["KNNPredictor"]


class KNNPredictor(Predictor):
    """k-nearest-neighbour analogue forecasting of the increment over the horizon (the module).

    Policy: until the library holds ``k`` pairs the prediction is ``none`` (hold ``y[n]``).
    A pair enters the library only once its window is full (``i >= max(lags)``) and its target
    has arrived; when ``max_library`` pairs are stored the oldest is overwritten. Ties among
    equal distances go to the lower library slot (NumPy's ``argpartition``, deterministic).

    Args:
        lags: Lags ``l`` in samples of the embedding ``y[n] - y[n - l]`` (at 10 Hz the default
            spans 0.2–4 s, about one breath).
        k: Number of neighbours.
        degree: 0 (mean of the neighbours' increments) or 1 (local linear regression).
        alpha: Scale-free ridge regularisation of the local linear fit (``degree=1`` only).
        max_library: Most pairs kept (the newest); bounds the memory and the cost per sample.
    """

    name = "knn"

    def __init__(
        self,
        horizon: int = 1,
        sample_rate_hz: float = 26.0,
        lags: Sequence[int] = (2, 4, 6, 8, 10, 14, 18, 24, 30, 40),
        k: int = 40,
        degree: int = 1,
        alpha: float = 1.0,
        max_library: int = 3000,
    ) -> None:
        super().__init__(horizon=horizon, sample_rate_hz=sample_rate_hz)
        self.lags = lags
        self.k = k
        self.degree = degree
        self.alpha = alpha
        self.max_library = max_library

    def _check_params(self) -> None:
        super()._check_params()
        lags = check_sequence(self.lags, "lags")
        if not lags:
            raise InvalidArgumentError("lags: needs at least one lag, e.g. (2, 4, 8)")
        for lag in lags:
            check_int(lag, "lags", minimum=1)
        check_int(self.k, "k", minimum=1)
        check_choice(self.degree, "degree", (0, 1))
        check_positive(self.alpha, "alpha")
        check_int(self.max_library, "max_library", minimum=int(self.k))

    def _start(self, n_streams: int, n_axes: int) -> None:
        lags = np.asarray([int(v) for v in self.lags])
        self.lag_idx_ = lags
        dim = lags.size * n_axes
        self.y_hist_ = _History(int(lags.max()) + 1, (n_streams, n_axes))
        self.z_hist_ = _History(self.horizon + 1, (n_streams, dim))
        cap = int(self.max_library)
        self.lib_z_ = np.zeros((n_streams, cap, dim))
        self.lib_sq_ = np.zeros((n_streams, cap))  # ‖z_i‖² of every stored pair
        self.lib_t_ = np.zeros((n_streams, cap, n_axes))
        self.lib_n_ = 0  # pairs stored (at most cap)
        self.lib_pos_ = 0  # the slot the next pair is written to
        self.rows_ = np.arange(n_streams)[:, None]  # stream index of each neighbour
        reg = np.ones(dim + 1)
        reg[0] = 1e-12  # the intercept is (almost) not penalised
        self.reg_ = np.diag(reg)[None]  # (1, 1 + D, 1 + D): the local fit's ridge pattern

    def _step(self, y: FloatArray) -> FloatArray:
        h, n, first = self.horizon, self.n_seen_, int(self.lag_idx_.max())
        self.y_hist_.push(y)
        z = (y[:, None, :] - self.y_hist_.lags(self.lag_idx_).transpose(1, 0, 2)).reshape(
            y.shape[0], -1
        )
        self.z_hist_.push(z)
        if n - h >= first:  # the pair of i = n - h: a full window, its target y[n] has arrived
            slot = self.lib_pos_
            z_old = self.z_hist_.lag(h)
            self.lib_z_[:, slot] = z_old
            self.lib_sq_[:, slot] = np.einsum("sd,sd->s", z_old, z_old)
            self.lib_t_[:, slot] = y - self.y_hist_.lag(h)
            self.lib_pos_ = (slot + 1) % self.lib_z_.shape[1]
            self.lib_n_ = min(self.lib_n_ + 1, self.lib_z_.shape[1])
        k, m = int(self.k), self.lib_n_
        if m < k or (self.degree == 1 and k < 2):
            return y.copy()
        # squared distances to the stored pairs (the ‖z‖² term is common to a row: left out)
        d2 = self.lib_sq_[:, :m] - 2.0 * np.einsum("smd,sd->sm", self.lib_z_[:, :m], z)
        nn = np.argpartition(d2, k - 1, axis=1)[:, :k]  # (S, k)
        rows = self.rows_
        T = self.lib_t_[rows, nn]  # (S, k, d)
        if self.degree == 0:
            return np.asarray(y + T.mean(axis=1))
        X = self.lib_z_[rows, nn] - z[:, None, :]  # (S, k, D)
        A = np.concatenate([np.ones((*X.shape[:2], 1)), X], axis=2)  # (S, k, 1 + D)
        G = np.swapaxes(A, 1, 2) @ A
        scale = np.einsum("skd,skd->s", X, X) / X.shape[2] + 1e-12
        G += (float(self.alpha) * scale)[:, None, None] * self.reg_
        coef = np.linalg.solve(G, np.swapaxes(A, 1, 2) @ T)  # (S, 1 + D, d)
        return np.asarray(y + coef[:, 0])
