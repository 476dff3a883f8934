"""The predictor API shared by every online motion predictor.

A predictor is online and causal: at sample ``n`` it has seen ``y[0..n]`` and outputs the
prediction of ``y[n + horizon]`` (``horizon`` in samples). It follows the scikit-learn / river
idiom:

- only hyperparameters in ``__init__`` (``get_params`` / ``set_params`` from
  :class:`sklearn.base.BaseEstimator`), checked when the predictor first sees data (and by
  :func:`medrob_gym.predictors.make_predictor` at once);
- learned state in attributes ending in ``_``; :meth:`Predictor.reset` forgets it;
- a per-sample path :meth:`Predictor.update` and two vectorised paths,
  :meth:`Predictor.predict_trace` (one trace ``(T, d)``) and :meth:`Predictor.predict_streams`
  (``S`` independent streams ``(S, T, d)`` at once), which give the same numbers as calling
  ``update`` sample by sample on a fresh predictor (tested).

Subclasses implement three hooks that work on a *batch* of ``S`` streams of ``d`` axes:

- ``_start(n_streams, n_axes)``: create the learned state (attributes ending in ``_``);
- ``_step(y)``: take the newest samples ``y`` (``(S, d)``, mm) and return the predictions
  ``(S, d)`` of the samples ``horizon`` steps ahead;
- optionally ``_run(Y)``: the same over a whole block ``Y`` (``(T, S, d)``) at once; the default
  loops over ``_step``. Subclasses override it only with a truly vectorised equivalent.

Because one code path (``_step`` on a batch) serves the single stream and the many-streams case,
``update`` on stream ``s`` and ``predict_streams(...)[s]`` agree exactly.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray
from sklearn.base import BaseEstimator

from medrob_gym._validation import (
    as_finite_array,
    check_axes,
    check_in_range,
    check_int,
    check_number,
    check_positive,
    check_sample,
)
from medrob_gym.errors import InvalidArgumentError
from medrob_gym.typing import FloatArray

__all__ = [
    "FloatArray",
    "Predictor",
    "check_axes",
    "check_half_open",
    "check_number",
    "check_sample",
    "check_sequence",
    "lagged",
]


class Predictor(BaseEstimator):  # type: ignore[misc]
    """Base class of the online predictors (see the module docstring).

    Args:
        horizon: Prediction horizon in samples (``>= 1``): ``update(y[n])`` returns ``ŷ[n +
            horizon]``.
        sample_rate_hz: Sample rate of the signal in Hz (used by predictors with a time-based model,
            e.g. Kalman, or with windows given in seconds).
    """

    #: registry name (set by subclasses)
    name: str = ""

    def __init__(self, horizon: int = 1, sample_rate_hz: float = 26.0) -> None:
        self.horizon = horizon
        self.sample_rate_hz = sample_rate_hz

    # ---------------------------------------------------------------- hyperparameter checks
    def _check_params(self) -> None:
        """Raise :class:`InvalidArgumentError` for a bad hyperparameter. Subclasses extend it."""
        check_int(self.horizon, "horizon", minimum=1)
        check_positive(check_number(self.sample_rate_hz, "sample_rate_hz"), "sample_rate_hz")

    @property
    def dt_s(self) -> float:
        """The sample period in seconds."""
        return 1.0 / float(self.sample_rate_hz)

    # ---------------------------------------------------------------- public API
    def reset(self) -> Predictor:
        """Forget everything learned (every attribute ending in ``_``); return ``self``."""
        for key in [k for k in vars(self) if k.endswith("_") and not k.startswith("__")]:
            delattr(self, key)
        return self

    def set_params(self, **params: Any) -> Predictor:
        """Set hyperparameters (scikit-learn's ``set_params``); return ``self``.

        On a started predictor a change is refused: its learned state was built for the old
        values (a ring buffer of ``horizon`` samples, a filter of ``taps`` weights), so carrying
        on would predict with a mix of both. Call :meth:`reset` first
        (``p.reset().set_params(...)``) to start over with the new values. Setting a value it
        already has is allowed.
        """
        if self.is_started:
            current = self.get_params(deep=False)
            changed = [k for k, v in params.items() if k in current and not _same(current[k], v)]
            if changed:
                olds = ", ".join(f"{k}={current[k]!r}" for k in changed)
                raise InvalidArgumentError(
                    f"set_params: {type(self).__name__} has seen {self.n_seen_} samples with "
                    f"{olds}; its learned state is built for these values, so call reset() "
                    f"first (p.reset().set_params(...)) to start over with the new ones"
                )
        super().set_params(**params)
        return self

    @property
    def is_started(self) -> bool:
        """Whether the predictor has seen data since construction or the last :meth:`reset`."""
        return hasattr(self, "n_seen_")

    def _begin(self, n_streams: int, n_axes: int) -> None:
        self._check_params()
        self.n_streams_ = n_streams
        self.n_axes_ = n_axes
        self.n_seen_ = 0
        self._start(n_streams, n_axes)

    def update(self, y: Any) -> FloatArray:
        """Feed the newest sample ``y`` (``(d,)``, mm); return the prediction of ``y[n+horizon]``."""
        arr = check_sample(y, "y")
        if not self.is_started:
            self._begin(1, arr.shape[0])
        elif self.n_streams_ != 1:
            raise InvalidArgumentError(
                f"y: update() feeds one stream, but the predictor holds the state of "
                f"{self.n_streams_} streams (left by predict_streams); call reset() first to "
                "start a single stream, or use a new predictor for it"
            )
        elif self.n_axes_ != arr.shape[0]:
            raise InvalidArgumentError(
                f"y: expected {self.n_axes_} axes (as in the first sample), got shape "
                f"{arr.shape}; call reset() to start a new signal"
            )
        out = self._step(arr[None, :])
        self.n_seen_ += 1
        return np.array(out[0], dtype=np.float64)

    def predict_trace(self, Y: Any) -> FloatArray:
        """Predictions for a whole trace ``Y`` (``(T, d)``, mm) from a fresh state.

        ``out[n]`` is the prediction of ``Y[n + horizon]`` made after seeing ``Y[0..n]``; equal to
        ``reset()`` followed by ``[update(y) for y in Y]``. The predictor is left in the state
        after the last sample, so :meth:`update` can continue the stream.
        """
        arr = check_axes(as_finite_array(Y, "Y", ndim=2, layout="(samples, axes)"), "Y")
        return self.predict_streams(arr[None])[0]

    def predict_streams(self, Y: Any) -> FloatArray:
        """Predictions for ``S`` independent streams ``Y`` (``(S, T, d)``, mm) at once.

        ``out[s]`` equals ``predict_trace(Y[s])``; all streams are advanced together in NumPy.
        """
        arr = check_axes(as_finite_array(Y, "Y", ndim=3, layout="(streams, samples, axes)"), "Y")
        self.reset()
        n_streams, n_t, n_axes = arr.shape
        self._begin(n_streams, n_axes)
        if n_t == 0:
            return np.zeros_like(arr)
        out = self._run(np.ascontiguousarray(arr.transpose(1, 0, 2)))
        self.n_seen_ = n_t
        return np.ascontiguousarray(out.transpose(1, 0, 2))

    # ---------------------------------------------------------------- hooks
    def _start(self, n_streams: int, n_axes: int) -> None:
        """Create the learned state for ``n_streams`` streams of ``n_axes`` axes."""

    def _step(self, y: FloatArray) -> FloatArray:  # pragma: no cover - abstract
        """Take samples ``y`` (``(S, d)``); return predictions ``(S, d)``."""
        raise NotImplementedError

    def _run(self, Y: FloatArray) -> FloatArray:
        """Predictions for a block ``Y`` (``(T, S, d)``); default: loop over :meth:`_step`."""
        out = np.empty_like(Y)
        for n in range(Y.shape[0]):
            out[n] = self._step(Y[n])
            self.n_seen_ += 1
        return out

    def __repr__(self, N_CHAR_MAX: int = 700) -> str:
        return str(super().__repr__(N_CHAR_MAX=N_CHAR_MAX))


def _same(a: Any, b: Any) -> bool:
    """Whether two hyperparameter values are equal (sequences element-wise, never an array)."""
    try:
        return bool(np.array_equal(np.asarray(a, dtype=object), np.asarray(b, dtype=object)))
    except (TypeError, ValueError):
        return a is b


def check_half_open(value: Any, name: str, low: float, high: float) -> float:
    """Return ``value`` as a float, checking ``low < value <= high``."""
    return check_in_range(value, name, low, high, low_open=True)


def check_sequence(values: Any, name: str) -> tuple[Any, ...]:
    """``values`` as a tuple; InvalidArgumentError if it is a single value or a string."""
    if isinstance(values, str) or not isinstance(values, Iterable):
        raise InvalidArgumentError(
            f"{name}: expected a sequence of numbers, e.g. (1, 2), got {values!r}"
        )
    return tuple(values)


class _History:
    """A ring buffer of the last ``size`` arrays of one shape (newest at index 0 of ``get``).

    Before ``size`` samples have been pushed, the missing older entries repeat the first one
    (a causal "hold the first sample" start, the same in every code path).
    """

    def __init__(self, size: int, shape: tuple[int, ...]) -> None:
        self.size = size
        self.buf: FloatArray = np.zeros((size, *shape))
        self.pos = -1  # index of the newest entry
        self.count = 0

    def push(self, x: FloatArray) -> None:
        if self.count == 0:
            self.buf[:] = x
        self.pos = (self.pos + 1) % self.size
        self.buf[self.pos] = x
        self.count += 1

    def lag(self, k: int) -> FloatArray:
        """The entry pushed ``k`` pushes ago (``k = 0``: the newest); ``k < size``."""
        return self.buf[(self.pos - k) % self.size]

    def lags(self, ks: NDArray[Any] | Sequence[int]) -> FloatArray:
        """Entries at the lags ``ks`` stacked on a new first axis."""
        return self.buf[(self.pos - np.asarray(ks)) % self.size]


def lagged(Y: FloatArray, lags: NDArray[Any] | Sequence[int]) -> FloatArray:
    """``out[j, n] = Y[max(n - lags[j], 0)]`` for a block ``Y`` of shape ``(T, ...)``.

    The vectorised twin of :class:`_History` (samples before the start repeat ``Y[0]``).
    """
    n_t = Y.shape[0]
    idx = np.maximum(np.arange(n_t)[None, :] - np.asarray(lags)[:, None], 0)
    return Y[idx]
