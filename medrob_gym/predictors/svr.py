"""SVRpred: support vector regression on lagged windows, retrained online (scikit-learn SVR).

For each axis, an RBF :class:`sklearn.svm.SVR` maps the last ``taps`` one-sample increments
``u[n] = (y[n]-y[n-1], ..., y[n-taps+1]-y[n-taps])`` (of every axis with ``cross_axis``) to the
increment over the horizon ``y[n+h] - y[n]``. It is trained on the pairs whose target is already known — the last
``window_s`` seconds — and **retrained** (documented policy):

- every ``retrain_every`` samples, or
- earlier, as soon as at least 5 samples have been predicted since the last fit and their mean
  absolute error exceeds ``error_factor`` × the mean absolute error of the period before the
  last fit (the error grows: the breathing pattern changed).

Inputs and targets are divided by the RMS of the window's increments (refreshed at each fit), so
``C`` and ``epsilon`` are scale-free. Until ``min_train`` pairs exist, the prediction is
``none``. Between fits the trained model is evaluated directly from its support vectors
(``dual_coef_``, ``support_vectors_``, ``intercept_``: the RBF decision function of sklearn),
which is what makes the per-sample cost small.
"""

from __future__ import annotations

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from numpy.typing import NDArray
from sklearn.svm import SVR

from medrob_gym._validation import check_flag, check_int, check_positive
from medrob_gym.errors import InvalidArgumentError
from medrob_gym.predictors.base import Predictor, _History
from medrob_gym.typing import FloatArray

__all__ = ["SVRPredictor"]


class SVRPredictor(Predictor):
    """SVRpred (scikit-learn RBF SVR on lagged increments, sliding-window online retraining).

    Args:
        taps: Number of past increments in the input window.
        window_s: Length of the training window, seconds.
        retrain_every: Retrain at least every this many samples.
        error_factor: Retrain early when the error since the last fit grows beyond this factor (see
            above).
        min_train: Pairs needed before the first fit (at most the window's pairs, ``window_s`` ×
            the sample rate).
        C, epsilon, gamma: :class:`sklearn.svm.SVR` hyperparameters (on the scaled data; ``gamma``
            as in sklearn).
        cross_axis: Give each axis's SVR the increments of all axes (the axes of a marker share the
            breath).
        tol: :class:`sklearn.svm.SVR` stopping tolerance (larger: faster refits).

    The defaults were chosen on synthetic breathing and on the warm-up segments of the
    ExtMarker traces.
    """

    name = "svr"

    def __init__(
        self,
        horizon: int = 1,
        sample_rate_hz: float = 26.0,
        taps: int = 12,
        window_s: float = 20.0,
        retrain_every: int = 30,
        error_factor: float = 1.5,
        min_train: int = 30,
        C: float = 10.0,
        epsilon: float = 0.05,
        gamma: float | str = "scale",
        cross_axis: bool = True,
        tol: float = 1e-2,
    ) -> None:
        super().__init__(horizon=horizon, sample_rate_hz=sample_rate_hz)
        self.taps = taps
        self.window_s = window_s
        self.retrain_every = retrain_every
        self.error_factor = error_factor
        self.min_train = min_train
        self.C = C
        self.epsilon = epsilon
        self.gamma = gamma
        self.cross_axis = cross_axis
        self.tol = tol

    def _check_params(self) -> None:
        super()._check_params()
        check_int(self.taps, "taps", minimum=1)
        check_positive(self.window_s, "window_s")
        check_flag(self.cross_axis, "cross_axis")
        check_int(self.retrain_every, "retrain_every", minimum=1)
        check_positive(self.error_factor, "error_factor")
        check_int(self.min_train, "min_train", minimum=2)
        # the history keeps the window's pairs (and one more): a larger min_train never fits
        window = self._window_pairs()
        if self.min_train > window:
            fs = float(self.sample_rate_hz)
            raise InvalidArgumentError(
                f"min_train: {self.min_train} pairs, but the training window holds {window} "
                f"(window_s={float(self.window_s):g} s at {fs:g} Hz), so the model would never "
                f"be fitted; use min_train <= {window} or window_s >= "
                f"{self.min_train / fs:g} s"
            )
        check_positive(self.C, "C")
        check_positive(self.epsilon, "epsilon", allow_zero=True)
        if not isinstance(self.gamma, str):
            check_positive(self.gamma, "gamma")

    def _window_pairs(self) -> int:
        """The training pairs the window holds: ``window_s`` × the sample rate, at least 2."""
        return max(round(float(self.window_s) * float(self.sample_rate_hz)), 2)

    def _start(self, n_streams: int, n_axes: int) -> None:
        self.window_ = self._window_pairs()
        size = self.window_ + self.taps + self.horizon + 1
        self.history_ = _History(size, (n_streams, n_axes))
        self.lag_index_ = np.arange(self.taps + 1)
        self.models_: list[tuple[FloatArray, FloatArray, float, float] | None] = [None] * (
            n_streams * n_axes
        )
        self.scale_ = np.ones((n_streams, n_axes))
        self.pending_ = _History(self.horizon + 1, (n_streams, n_axes))
        # retraining bookkeeping, per stream (streams are independent)
        self.since_fit_ = np.zeros(n_streams, dtype=int)
        self.err_sum_ = np.zeros(n_streams)
        self.err_before_ = np.full(n_streams, np.inf)
        self.n_fits_ = np.zeros(n_streams, dtype=int)

    def _training_set(self, n_avail: int) -> tuple[FloatArray, FloatArray]:
        """Inputs ``(S, d, N, taps)`` and targets ``(S, d, N)`` of the known pairs (oldest first)."""
        k = min(n_avail, self.history_.size)
        ys = self.history_.lags(np.arange(k)[::-1])  # (k, S, d) oldest first
        inc = ys[1:] - ys[:-1]  # inc[i] = y[i+1] - y[i]
        h, m = self.horizon, self.taps
        # sample i (index in ys) has input inc[i-m .. i-1] (newest first) and target ys[i+h]-ys[i]
        idx = np.arange(m, k - h)
        if idx.size == 0:
            return np.zeros((*ys.shape[1:], 0, m)), np.zeros((*ys.shape[1:], 0))
        win = sliding_window_view(inc, m, axis=0)  # (k-m, S, d, m): inc[j .. j+m-1]
        X = win[idx - m][..., ::-1]  # newest increment first
        target = ys[idx + h] - ys[idx]
        return np.moveaxis(X, 0, 2), np.moveaxis(target, 0, 2)

    def _fit(self, streams: NDArray[np.intp]) -> None:
        """Retrain the models of the streams ``streams`` (indices) on their windows."""
        X, target = self._training_set(self.n_seen_ + 1)
        if X.shape[2] < self.min_train:
            return
        X, target = X[..., -self.window_ :, :], target[..., -self.window_ :]
        n_d = X.shape[1]
        for s in streams:
            scale = np.sqrt(np.mean(X[s] * X[s], axis=(1, 2))) + 1e-9  # (d,)
            self.scale_[s] = scale
            scaled = X[s] / scale[:, None, None]  # (d, N, taps)
            for a in range(n_d):
                model = SVR(
                    kernel="rbf", C=self.C, epsilon=self.epsilon, gamma=self.gamma, tol=self.tol
                )
                inputs = self._inputs(scaled, a)
                model.fit(inputs, target[s, a] / scale[a])
                self.models_[s * n_d + a] = (
                    np.asarray(model.support_vectors_, dtype=float),
                    np.asarray(model.dual_coef_, dtype=float)[0],
                    float(np.asarray(model.intercept_)[0]),
                    float(model._gamma),
                )
            n_since = self.since_fit_[s]
            self.err_before_[s] = self.err_sum_[s] / n_since if n_since else np.inf
            self.n_fits_[s] += 1
            self.since_fit_[s] = 0
            self.err_sum_[s] = 0.0

    def _inputs(self, scaled: FloatArray, axis: int) -> FloatArray:
        """SVR inputs for ``axis`` from scaled windows ``(d, ..., taps)``: its own increments,
        or (``cross_axis``) those of all axes side by side (in axis order, the same for every
        axis: the RBF kernel does not care about the order, only that it is fixed)."""
        if not self.cross_axis:
            return np.asarray(scaled[axis])
        return np.concatenate(list(scaled), axis=-1)

    def _step(self, y: FloatArray) -> FloatArray:
        self.history_.push(y)
        if self.n_seen_ >= self.horizon:
            err = np.abs(y - self.pending_.lag(self.horizon - 1)).mean(axis=-1)
            self.err_sum_ += err
            self.since_fit_ += 1
        n_since = np.maximum(self.since_fit_, 1)
        due = (self.n_fits_ == 0) | (self.since_fit_ >= self.retrain_every)
        grown = (self.since_fit_ >= 5) & (
            self.err_sum_ / n_since > float(self.error_factor) * self.err_before_
        )
        if np.any(due | grown):
            self._fit(np.flatnonzero(due | grown))
        out = y.copy()
        if np.any(self.n_fits_):
            lags = self.history_.lags(self.lag_index_)
            u = np.moveaxis(lags[:-1] - lags[1:], 0, -1) / self.scale_[..., None]  # (S, d, m)
            n_d = y.shape[1]
            for s in range(y.shape[0]):
                shared = self._inputs(u[s], 0) if self.cross_axis else None
                for a in range(n_d):
                    model = self.models_[s * n_d + a]
                    if model is None:
                        continue
                    sv, coef, b, g = model
                    x = shared if shared is not None else u[s, a]
                    diff = sv - x
                    k = np.exp(-g * np.einsum("ij,ij->i", diff, diff))
                    out[s, a] += self.scale_[s, a] * (float(coef @ k) + b)
        self.pending_.push(out)
        return out
