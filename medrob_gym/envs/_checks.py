"""Input checks shared by every environment: actions, helper inputs, constructor limits.

One rule for every env, the Tracking vector env and their conversion helpers
(``prediction_to_action``, ``gains_to_action``, ...): an action must be an array (or a list)
of numbers of exactly the action space's shape, and every entry must be finite; NaN and
±inf are refused with :class:`~medrob_gym.errors.InvalidArgumentError` *before* the env
changes anything, so the env stays usable and a following valid step is unaffected. Finite
values outside the action box are each env's business (documented per env: clipped or not).

:func:`check_action` runs on ``env.step``'s hot path (a Tracking step costs a few µs), so it
is hand-written rather than built on :func:`~medrob_gym._validation.as_finite_array`: a
float ndarray of the right shape is checked in ~0.3 µs (``np.isfinite(a).all()`` alone costs
~1 µs on a 1-element array) and returned as is, anything else takes the general path. A
large array (the vector env's) is tested through its sum, which is finite only if every
entry is (NaN and ±inf propagate), falling back to ``np.isfinite`` only on overflow.

:func:`check_reset_options` is the one check of ``reset(options=...)`` of every env here
(single and native vector): None or a dict whose keys are all options the env takes; a
string, a list or an unknown key is refused, naming the options the env does take.

The constructor checks add what :mod:`medrob_gym._validation` lacks for documented limits:
half-open ranges, one message naming the argument and its limit, and no silent conversion of
strings or booleans to numbers.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from math import isfinite
from typing import Any

import numpy as np

from medrob_gym._validation import brief, check_flag, check_int, check_number
from medrob_gym.errors import InvalidArgumentError

__all__ = [
    "MAX_BUFFER_BYTES",
    "brief",
    "check_action",
    "check_buffer",
    "check_count",
    "check_flag",
    "check_instance",
    "check_limit",
    "check_real",
    "check_render_mode",
    "check_reset_options",
]

#: the most memory the precomputed arrays of one env (or one vector env) may take (1 GiB)
MAX_BUFFER_BYTES = 1 << 30

# on a 1-D array this short, a Python loop over tolist() is the fastest exact finite test
_SHORT = 8


def _shape_text(shape: tuple[int, ...]) -> str:
    return "(" + ", ".join(map(str, shape)) + (",)" if len(shape) == 1 else ")")


def check_action(action: Any, shape: tuple[int, ...], name: str = "action") -> Any:
    """``action`` as a float array of ``shape`` whose entries are all finite.

    A float ndarray of the right shape is returned unchanged (no copy: callers must not
    write into it); anything else (lists, integer arrays) is converted to a new float64
    array. Raises InvalidArgumentError, naming ``name`` and the expected shape, for a wrong
    shape or type (a string, None, a nested or ragged list) and for NaN or ±inf.
    """
    if type(action) is np.ndarray and action.shape == shape and action.dtype.kind == "f":
        if len(shape) == 1 and shape[0] <= _SHORT:
            for v in action.tolist():
                if not isfinite(v):
                    raise _not_finite(action, name)
            return action
        # a finite sum means every entry is finite; on an overflow, the exact test
        if isfinite(np.add.reduce(action, axis=None)) or np.isfinite(action).all():
            return action
        raise _not_finite(action, name)
    return _convert(action, shape, name)


def _not_finite(arr: Any, name: str) -> InvalidArgumentError:
    arr = np.asarray(arr)
    bad = ~np.isfinite(arr)
    first = tuple(int(i) for i in np.argwhere(bad)[0])
    where = first[0] if len(first) == 1 else first
    return InvalidArgumentError(
        f"{name}: must be finite (NaN and ±inf are refused); {int(bad.sum())} of {arr.size} "
        f"entries are not, the first at index {where}: {arr[first]}"
    )


def _convert(value: Any, shape: tuple[int, ...], name: str) -> Any:
    want = _shape_text(shape)
    if value is None or isinstance(value, str | bytes):
        raise InvalidArgumentError(
            f"{name}: expected an array of {want} numbers, got {type(value).__name__} {brief(value, 40)}"
        )
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError) as exc:  # ragged lists, objects numpy cannot read
        raise InvalidArgumentError(
            f"{name}: expected an array of {want} numbers, got {brief(value, 60)}"
        ) from exc
    if arr.dtype.kind not in "iuf":
        raise InvalidArgumentError(
            f"{name}: expected an array of {want} numbers, got {arr.dtype} values {brief(value, 60)}"
        )
    if arr.shape != shape:
        raise InvalidArgumentError(f"{name}: expected shape {want}, got shape {arr.shape}")
    out = arr.astype(np.float64)
    if not np.isfinite(out).all():
        raise _not_finite(out, name)
    return out


def _interval(low: float, high: float, open_low: bool) -> str:
    return f"{'(' if open_low else '['}{low:g}, {high:g}]"


def check_limit(
    value: Any, name: str, low: float, high: float, *, unit: str = "", open_low: bool = False
) -> float:
    """``value`` as a float in ``[low, high]`` (``(low, high]`` with ``open_low``).

    Refuses non-numbers (strings, booleans, None) and NaN/inf; the message names the
    argument and its documented limit, e.g. ``"latency_ms: must be in [0, 2000] ms, got 1e9"``.
    """
    x = check_real(value, name, finite=False)
    inside = (low < x if open_low else low <= x) and x <= high
    if not (isfinite(x) and inside):
        suffix = f" {unit}" if unit else ""
        raise InvalidArgumentError(
            f"{name}: must be in {_interval(low, high, open_low)}{suffix}, got {brief(value)}"
        )
    return x


def check_real(value: Any, name: str, *, finite: bool = True) -> float:
    """``value`` as a float: a real number (not a string, a bool or None), finite by default."""
    x = float(check_number(value, name))
    if finite and not isfinite(x):
        raise InvalidArgumentError(f"{name}: must be finite (NaN and ±inf are refused), got {x}")
    return x


def check_count(value: Any, name: str, low: int, high: int) -> int:
    """``value`` as an int in ``[low, high]`` (booleans and floats refused)."""
    n = check_int(value, name, minimum=low)
    if n > high:
        raise InvalidArgumentError(f"{name}: must be at most {high}, got {brief(value)}")
    return n


def check_instance(value: Any, name: str, cls: type, *, optional: bool = True) -> Any:
    """``value`` if it is a ``cls`` (or None when ``optional``); InvalidArgumentError otherwise."""
    if (value is None and optional) or isinstance(value, cls):
        return value
    want = f"a {cls.__name__}" + (" or None" if optional else "")
    raise InvalidArgumentError(
        f"{name}: expected {want}, got {type(value).__name__} {brief(value, 40)}"
    )


def check_buffer(nbytes: float, name: str, what: str, fix: str) -> None:
    """Refuse a configuration whose precomputed arrays would exceed :data:`MAX_BUFFER_BYTES`.

    ``what`` describes the arrays (e.g. ``"an episode of 1560 steps"``), ``fix`` how to
    shrink them; the message starts with ``name``, the argument most likely to blame.
    """
    if nbytes > MAX_BUFFER_BYTES:
        raise InvalidArgumentError(
            f"{name}: {what} needs {nbytes / 2**20:,.0f} MiB of precomputed arrays, more "
            f"than the limit of {MAX_BUFFER_BYTES / 2**20:,.0f} MiB; {fix}"
        )


def check_render_mode(render_mode: str | None, modes: Sequence[str]) -> str | None:
    """``render_mode`` if it is None or one of ``modes``; InvalidArgumentError otherwise."""
    if render_mode is not None and render_mode not in modes:
        allowed = ", ".join(repr(m) for m in (None, *modes))
        raise InvalidArgumentError(f"render_mode: must be one of {allowed}; got {render_mode!r}")
    return render_mode


def check_reset_options(
    options: Any, env: str, known: Mapping[str, str] | None = None, hint: str = ""
) -> dict[str, Any]:
    """The options of ``env.reset(options=...)`` as a dict (``{}`` for None), checked.

    ``known`` maps each option the env takes to what it means (for the message; None or
    empty: the env takes none). Anything but None or a dict (a string, a list, ...) and any
    key not in ``known`` raise InvalidArgumentError, which names ``env`` and the options it
    takes (``hint``, if given, is appended: how to do what the caller may have meant). The
    values are the env's to check.
    """
    known = known or {}
    if options is None:
        return {}
    if known:
        listed = ", ".join(f"{name!r} ({meaning})" for name, meaning in known.items())
        takes = f"{env} takes only {listed}"
    else:
        takes = f"{env} takes no reset options (pass options=None)"
    takes += f"; {hint}" if hint else ""
    if not isinstance(options, Mapping):
        raise InvalidArgumentError(
            f"options: expected a dict of reset options or None, got "
            f"{type(options).__name__} {brief(options, 40)}; {takes}"
        )
    unknown = sorted(repr(key) for key in options if key not in known)
    if unknown:
        raise InvalidArgumentError(
            f"options: unknown reset option(s) {', '.join(unknown)}; {takes}"
        )
    return dict(options)
