"""Argument checks shared by the whole package.

Each check raises :class:`~medrob_gym.errors.InvalidArgumentError` (a ``ValueError``) whose
message begins with the argument's name, so a user sees at once which argument to fix.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from medrob_gym.errors import InvalidArgumentError
from medrob_gym.typing import FloatArray

__all__ = [
    "as_finite_array",
    "check_choice",
    "check_in_range",
    "check_int",
    "check_positive",
]


def as_finite_array(
    value: Any,
    name: str,
    *,
    shape: Sequence[int | None] | None = None,
    ndim: int | None = None,
    dtype: type = np.float64,
) -> FloatArray:
    """Return ``value`` as a float array, checking that it is finite and of the expected shape.

    ``shape`` may contain ``None`` for a free dimension, e.g. ``(None, 3)``.
    """
    try:
        arr: FloatArray = np.asarray(value, dtype=dtype)
    except (TypeError, ValueError) as exc:
        raise InvalidArgumentError(f"{name}: expected numbers, got {value!r:.80}") from exc
    if ndim is not None and arr.ndim != ndim:
        raise InvalidArgumentError(f"{name}: expected a {ndim}-D array, got shape {arr.shape}")
    if shape is not None:
        ok = arr.ndim == len(shape) and all(
            want is None or want == got for want, got in zip(shape, arr.shape, strict=False)
        )
        if not ok:
            want_s = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ")"
            raise InvalidArgumentError(f"{name}: expected shape {want_s}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InvalidArgumentError(f"{name}: contains NaN or inf ({value!r:.80})")
    return arr


def check_positive(value: Any, name: str, *, allow_zero: bool = False) -> float:
    """Return ``value`` as a float, checking that it is finite and > 0 (or >= 0)."""
    try:
        x = float(value)
    except (TypeError, ValueError) as exc:
        raise InvalidArgumentError(f"{name}: expected a number, got {value!r}") from exc
    if not np.isfinite(x) or (x < 0 if allow_zero else x <= 0):
        bound = ">= 0" if allow_zero else "> 0"
        raise InvalidArgumentError(f"{name}: must be finite and {bound}, got {value!r}")
    return x


def check_in_range(
    value: Any, name: str, low: float, high: float, *, inclusive: bool = True
) -> float:
    """Return ``value`` as a float, checking ``low <= value <= high`` (or strict)."""
    try:
        x = float(value)
    except (TypeError, ValueError) as exc:
        raise InvalidArgumentError(f"{name}: expected a number, got {value!r}") from exc
    ok = (low <= x <= high) if inclusive else (low < x < high)
    if not np.isfinite(x) or not ok:
        br = ("[", "]") if inclusive else ("(", ")")
        raise InvalidArgumentError(f"{name}: must be in {br[0]}{low}, {high}{br[1]}, got {value!r}")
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
