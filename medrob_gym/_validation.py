"""Argument checks shared by the whole package.

Each check raises :class:`~medrob_gym.errors.InvalidArgumentError` (a ``ValueError``) whose
message begins with the argument's name, so a user sees at once which argument to fix.
"""

from __future__ import annotations

import difflib
import functools
import inspect
import math
import numbers
from collections.abc import Callable, Iterable, Sequence
from typing import Any, TypeVar

import numpy as np

from medrob_gym.errors import InvalidArgumentError
from medrob_gym.typing import FloatArray

__all__ = [
    "as_finite_array",
    "brief",
    "check_axes",
    "check_choice",
    "check_flag",
    "check_in_range",
    "check_int",
    "check_number",
    "check_positive",
    "check_sample",
    "checked_keywords",
    "did_you_mean",
    "unknown_argument_error",
]


def as_finite_array(
    value: Any,
    name: str,
    *,
    shape: Sequence[int | None] | None = None,
    ndim: int | None = None,
    dtype: type = np.float64,
    layout: str | None = None,
) -> FloatArray:
    """Return ``value`` as a float array, checking that it is finite and of the expected shape.

    ``shape`` may contain ``None`` for a free dimension, e.g. ``(None, 3)``. ``layout`` names
    the dimensions in the error of a wrong ``ndim`` (e.g. ``"(samples, axes)"``); a NaN or inf
    is reported with the index of the first one.
    """
    try:
        arr: FloatArray = np.asarray(value, dtype=dtype)
    except (TypeError, ValueError) as exc:
        raise InvalidArgumentError(f"{name}: expected numbers, got {value!r:.80}") from exc
    if ndim is not None and arr.ndim != ndim:
        what = f"a {ndim}-D array" + (f" {layout}" if layout else "")
        hint = ""
        if layout and arr.ndim == ndim - 1:  # e.g. one axis given as a 1-D trace
            hint = "; one series needs a last dimension of length 1: x[..., None]"
        raise InvalidArgumentError(f"{name}: expected {what}, got shape {arr.shape}{hint}")
    if shape is not None:
        ok = arr.ndim == len(shape) and all(
            want is None or want == got for want, got in zip(shape, arr.shape, strict=False)
        )
        if not ok:
            want_s = "(" + ", ".join("n" if s is None else str(s) for s in shape)
            want_s += ",)" if len(shape) == 1 else ")"  # as Python writes a 1-tuple: (2,)
            raise InvalidArgumentError(f"{name}: expected shape {want_s}, got {arr.shape}")
    finite = np.isfinite(arr)
    if not np.all(finite):
        first = tuple(int(i) for i in np.argwhere(~finite)[0])
        where = first[0] if len(first) == 1 else first
        raise InvalidArgumentError(
            f"{name}: contains NaN or inf ({int(np.sum(~finite))} of {arr.size} values; the "
            f"first at index {where}: {float(arr[first])})"
        )
    return arr


def _as_float(value: Any, name: str) -> float:
    """``value`` as a float; InvalidArgumentError for a bool (``float(True)`` is 1.0, never
    meant as a number) or anything ``float`` refuses."""
    if isinstance(value, bool | np.bool_):
        raise InvalidArgumentError(f"{name}: expected a number, got {value!r}")
    try:
        return float(value)
    except (TypeError, ValueError) as exc:
        raise InvalidArgumentError(f"{name}: expected a number, got {value!r}") from exc


def check_positive(value: Any, name: str, *, allow_zero: bool = False) -> float:
    """Return ``value`` as a float, checking that it is finite and > 0 (or >= 0)."""
    x = _as_float(value, name)
    if not np.isfinite(x) or (x < 0 if allow_zero else x <= 0):
        bound = ">= 0" if allow_zero else "> 0"
        raise InvalidArgumentError(f"{name}: must be finite and {bound}, got {value!r}")
    return x


def check_in_range(
    value: Any,
    name: str,
    low: float,
    high: float,
    *,
    inclusive: bool = True,
    low_open: bool = False,
) -> float:
    """Return ``value`` as a float, checking ``low <= value <= high`` (``inclusive=False``:
    ``low < value < high``; ``low_open``: ``low < value <= high``)."""
    x = _as_float(value, name)
    above = x > low if low_open or not inclusive else x >= low
    below = x <= high if inclusive else x < high
    if not np.isfinite(x) or not (above and below):
        left = "(" if low_open or not inclusive else "["
        right = "]" if inclusive else ")"
        raise InvalidArgumentError(f"{name}: must be in {left}{low}, {high}{right}, got {value!r}")
    return x


def check_int(value: Any, name: str, *, minimum: int | None = None) -> int:
    """Return ``value`` as an int (bools rejected), checking ``value >= minimum``."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise InvalidArgumentError(f"{name}: expected an integer, got {value!r}")
    if minimum is not None and value < minimum:
        raise InvalidArgumentError(f"{name}: must be >= {minimum}, got {value!r}")
    return int(value)


def check_choice(value: Any, name: str, choices: Sequence[Any]) -> Any:
    """Return ``value``, checking that it is one of ``choices``."""
    if value not in choices:
        raise InvalidArgumentError(
            f"{name}: must be one of {', '.join(map(repr, choices))}; got {value!r}"
        )
    return value


def did_you_mean(key: str, names: Iterable[str]) -> str:
    """``" (did you mean 'x'?)"`` for the name in ``names`` closest to a typo ``key``, or
    ``""`` when none is close."""
    close = difflib.get_close_matches(key, list(names), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def unknown_argument_error(owner: str, key: str, known: Iterable[str]) -> InvalidArgumentError:
    """The error for a keyword argument ``key`` that ``owner`` does not take: the closest
    known name (a typo such as ``latency`` for ``latency_ms``) and the whole list."""
    names = sorted(known)
    return InvalidArgumentError(
        f"{key}: not an argument of {owner}{did_you_mean(key, names)}; its arguments: "
        f"{', '.join(names)}"
    )


_Init = TypeVar("_Init", bound=Callable[..., None])


def checked_keywords(init: _Init) -> _Init:
    """Decorate an ``__init__``: an unknown keyword argument raises
    :func:`unknown_argument_error` instead of Python's bare ``TypeError``, which gymnasium
    re-raises from ``gym.make`` as "... was raised from the environment creator".

    The signature is unchanged (``inspect.signature`` sees the wrapped function)."""
    params = list(inspect.signature(init).parameters.values())[1:]  # without self
    names = {p.name for p in params if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)}

    @functools.wraps(init)
    def wrapper(self: Any, *args: Any, **kwargs: Any) -> None:
        for key in kwargs:
            if key not in names:
                raise unknown_argument_error(type(self).__name__, key, names)
        init(self, *args, **kwargs)

    return wrapper  # type: ignore[return-value]


def check_sample(y: Any, name: str = "y", n_axes: int | None = None) -> FloatArray:
    """One sample ``y`` as a float64 array ``(d,)``: ``d >= 1`` finite numbers (``d == n_axes``
    if given); InvalidArgumentError naming ``name`` otherwise.

    Per sample on the hot path of the online estimators (update() at 100+ Hz): a float
    ndarray of the right shape is checked in < 1 µs (its square sum is finite only if every
    entry is), anything else takes :func:`~medrob_gym._validation.as_finite_array`'s path and
    its message. The array is ``np.asarray(y, dtype=np.float64)``, as before the check.
    """
    try:
        arr: FloatArray = np.asarray(y, dtype=np.float64)
    except (TypeError, ValueError):
        arr = as_finite_array(y, name, ndim=1, layout="(axes,)")  # raises: not numbers
    if arr.ndim != 1 or not math.isfinite(arr @ arr):
        # the general check: its message (or a huge finite sample, whose square overflows)
        arr = as_finite_array(arr, name, ndim=1, layout="(axes,)")
    d = arr.shape[0]
    if d == 0 or (n_axes is not None and d != n_axes):
        if d == 0:
            raise InvalidArgumentError(
                f"{name}: has 0 axes (shape (0,)); a sample needs at least one value"
            )
        raise InvalidArgumentError(
            f"{name}: expected {n_axes} axes (as in the first sample), got shape {arr.shape}; "
            "call reset() to start a new signal"
        )
    return arr


def check_axes(arr: FloatArray, name: str) -> FloatArray:
    """``arr`` (its last dimension: the axes) if it has at least one axis."""
    if arr.shape[-1] == 0:
        raise InvalidArgumentError(
            f"{name}: has 0 axes (shape {arr.shape}); a signal needs at least one axis, its "
            "last dimension"
        )
    return arr


def brief(value: Any, width: int = 60) -> str:
    """``repr(value)`` on one line, cut to ``width`` characters (for one-line messages)."""
    text = " ".join(repr(value).split())
    return text if len(text) <= width else text[: width - 3] + "..."


def check_flag(value: Any, name: str) -> bool:
    """``value`` if it is a bool (NumPy's included); InvalidArgumentError otherwise."""
    if not isinstance(value, bool | np.bool_):
        raise InvalidArgumentError(f"{name}: expected True or False, got {brief(value, 60)}")
    return bool(value)


def check_number(value: Any, name: str) -> Any:
    """``value`` if it is a real number (not a string, a bool or None), as the envs' keyword
    arguments require; InvalidArgumentError otherwise."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise InvalidArgumentError(f"{name}: expected a number, got {brief(value, 60)}")
    return value
