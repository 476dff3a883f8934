"""What a real-time system has seen at time t: the newest recorded sample at or before t.

Interpolating a recording onto another grid blends in the *next* recorded sample, up to one
recording period after the grid point: a measurement built that way contains the future. Every
data-driven measurement in medrob_gym goes through this module instead: the value at time ``t``
is the newest recorded sample whose timestamp is ``<= t`` (sample-and-hold at the recording's
own rate), with its age ``t - t_sample`` (s). Ground truth used only for scoring may still be
interpolated; anything an agent or predictor sees may not.
"""

from __future__ import annotations

import numpy as np

from medrob_gym._validation import as_finite_array
from medrob_gym.errors import InvalidArgumentError
from medrob_gym.typing import FloatArray, IntArray

__all__ = ["hold", "newest_at_or_before"]

#: timestamps within this many seconds of a query count as "at" it (float round-off of grids
#: built as t0 + k / rate); far below any recording period (ExtMarker: ~0.1 s)
TIME_EPS_S = 1e-9


def newest_at_or_before(t_recorded_s: FloatArray, t_query_s: FloatArray) -> IntArray:
    """For each query time, the index of the newest recorded sample at or before it (-1: none).

    ``t_recorded_s`` must be strictly increasing (a loaded :class:`~medrob_gym.signals.Trace`
    is). A recorded sample exactly at the query time (within :data:`TIME_EPS_S`) counts.

    >>> newest_at_or_before(np.array([0.0, 0.1, 0.2]), np.array([-0.05, 0.0, 0.15, 0.2, 9.0]))
    array([-1,  0,  1,  2,  2])
    """
    t = np.asarray(t_recorded_s, dtype=np.float64)
    q = np.asarray(t_query_s, dtype=np.float64)
    if t.ndim != 1 or t.size == 0:
        raise InvalidArgumentError(f"t_recorded_s: expected a non-empty 1-D array, got {t.shape}")
    if t.size > 1 and not np.all(np.diff(t) > 0):
        raise InvalidArgumentError("t_recorded_s: timestamps must be strictly increasing")
    return np.searchsorted(t, q + TIME_EPS_S, side="right").astype(np.int64) - 1


def hold(
    t_recorded_s: FloatArray, values: FloatArray, t_query_s: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Sample-and-hold ``values`` (one row per recorded sample) at the query times.

    Returns ``(held, age_s)``: ``held[i]`` is the row of the newest recorded sample at or before
    ``t_query_s[i]`` and ``age_s[i] = t_query_s[i] - t_sample >= 0`` its age. A query before the
    first recorded sample is an error: nothing has been seen then.

    >>> held, age = hold(np.array([0.0, 0.1]), np.array([[1.0], [2.0]]), np.array([0.05, 0.3]))
    >>> held.ravel().tolist(), np.round(age, 3).tolist()
    ([1.0, 2.0], [0.05, 0.2])
    """
    t = np.asarray(t_recorded_s, dtype=np.float64)
    v = as_finite_array(values, "values")
    if v.shape[0] != t.shape[0]:
        raise InvalidArgumentError(
            f"values: expected one row per timestamp ({t.shape[0]}), got {v.shape[0]}"
        )
    q = as_finite_array(t_query_s, "t_query_s", ndim=1)
    idx = newest_at_or_before(t, q)
    if idx.size and idx.min() < 0:
        first = float(q[int(np.argmin(idx))])
        raise InvalidArgumentError(
            f"t_query_s: {first:.6g} s lies before the first recorded sample ({t[0]:.6g} s)"
        )
    age = np.maximum(q - t[idx], 0.0)
    return v[idx], age
