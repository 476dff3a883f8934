"""Read motion traces from files: ExtMarker recordings and plain ``time,x[,y,z]`` CSV files.

Two formats are recognised from the first line:

**ExtMarker** (header ``"Frame";"Timestamp";"x";"y";"z"``): fields separated by ``;``,
decimal comma, ``Timestamp`` in ms, ``Frame`` counting frames of a 60 Hz camera. One file is
one trace of one marker, 3-D (``x, y, z`` in mm). Known glitches are repaired and reported in
one :class:`~medrob_gym.errors.DataRepairWarning` per file (and in ``Trace.repairs``):

* a final sentinel row ``0;0;0;0;0`` is not a sample: it is removed;
* rows whose timestamp disagrees with ``Frame / 60`` s by more than 20 ms (it is in another
  unit: ``25,6`` instead of ``12800``) get the timestamp ``Frame * 1000 / 60`` ms. Their
  coordinates (interpolated by the recorder, many decimals) are kept and flagged.

**Plain CSV**: fields separated by ``,``, decimal point, 2 to 4 columns ``time, x[, y, z]``,
an optional header line. Time is in seconds, or in milliseconds if the first header field is
``time_ms``, ``t_ms`` or ``timestamp_ms``. Positions are in mm. A final all-zero row after
positive times (a sentinel) is removed and reported like above. Nothing else is repaired: times
must increase strictly.

Anything that cannot be read raises one :class:`~medrob_gym.errors.DataError` that names the
file, the line (1-based) and what is wrong. Nothing is dropped or invented silently.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from medrob_gym.errors import DataError, DataRepairWarning
from medrob_gym.signals.trace import Trace
from medrob_gym.typing import FloatArray

__all__ = ["TRACE_SUFFIXES", "load_trace", "load_traces"]

#: file suffixes :func:`load_traces` picks up in a folder
TRACE_SUFFIXES: tuple[str, ...] = (".csv",)

_EXT_FRAME_RATE_HZ = 60.0
#: a timestamp further than this from Frame/60 s is "in another unit" and is repaired
_EXT_TIMESTAMP_TOL_MS = 20.0
_MS_HEADERS = ("time_ms", "t_ms", "timestamp_ms")


def _rows_text(lines: list[str]) -> str:
    shown = ", ".join(lines[:12])
    return shown + (f", ... ({len(lines)} rows)" if len(lines) > 12 else "")


def _read_lines(path: Path) -> list[tuple[int, str]]:
    """Non-blank lines with their 1-based line numbers; DataError if unreadable or empty."""
    try:
        text = path.read_bytes().decode("utf-8-sig")
    except FileNotFoundError:
        raise DataError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise DataError(f"{path}: is a folder; use load_traces() for folders") from None
    except UnicodeDecodeError as exc:
        raise DataError(
            f"{path}: not a text file (byte {exc.start} is not UTF-8); expected a CSV trace"
        ) from None
    lines = [(i + 1, ln.strip()) for i, ln in enumerate(text.splitlines()) if ln.strip()]
    if not lines:
        raise DataError(f"{path}: line 1: the file is empty; expected a header and samples")
    return lines


def _number(path: Path, line_no: int, column: str, text: str, *, comma: bool) -> float:
    s = text.strip().strip('"')
    if comma:
        s = s.replace(",", ".")
    try:
        x = float(s)
    except ValueError:
        raise DataError(
            f"{path}: line {line_no}: column {column!r} is not a number: {text!r}"
        ) from None
    if not math.isfinite(x):
        raise DataError(
            f"{path}: line {line_no}: column {column!r} is {text!r}; every value must be a "
            "finite number (fix or delete the row)"
        )
    return x


def _is_extmarker_header(first: str) -> bool:
    low = first.lower().replace('"', "")
    return "frame" in low and "timestamp" in low


def _load_extmarker(path: Path, lines: list[tuple[int, str]]) -> Trace:
    header_no, header = lines[0]
    if ";" not in header:
        raise DataError(
            f"{path}: line {header_no}: ExtMarker header {header!r} is not separated by ';'; "
            'ExtMarker files read "Frame";"Timestamp";"x";"y";"z" with decimal commas'
        )
    names = [h.strip().strip('"') for h in header.split(";")]
    if len(names) != 5:
        raise DataError(
            f"{path}: line {header_no}: expected the 5 columns Frame;Timestamp;x;y;z, "
            f"got {len(names)}: {header!r}"
        )
    body = lines[1:]
    if not body:
        raise DataError(f"{path}: line {header_no}: header only, the file holds no samples")
    values = np.empty((len(body), 5))
    for r, (no, ln) in enumerate(body):
        fields = ln.split(";")
        if len(fields) != 5:
            hint = " (wrong separator? ExtMarker uses ';')" if len(fields) == 1 else ""
            raise DataError(
                f"{path}: line {no}: expected 5 fields separated by ';', got {len(fields)}"
                f"{hint}: {ln!r}"
            )
        for c, (name, f) in enumerate(zip(names, fields, strict=True)):
            values[r, c] = _number(path, no, name, f, comma=True)
    line_nos = [no for no, _ in body]
    repairs: list[str] = []
    if len(values) > 1 and np.all(values[-1] == 0.0) and values[-2, 0] > 0:
        repairs.append(f"removed the sentinel row 0;0;0;0;0 (line {line_nos[-1]})")
        values = values[:-1]
        line_nos = line_nos[:-1]
    if len(values) < 2:
        raise DataError(f"{path}: line {line_nos[0]}: only one sample; a trace needs >= 2")
    frame = values[:, 0]
    back = np.flatnonzero(np.diff(frame) <= 0)
    if back.size:
        i = int(back[0]) + 1
        raise DataError(
            f"{path}: line {line_nos[i]}: Frame {frame[i]:g} does not increase (previous "
            f"{frame[i - 1]:g}); the 60 Hz frame counter must increase, cannot repair timestamps"
        )
    t_ms = values[:, 1].copy()
    t_frame_ms = frame * (1000.0 / _EXT_FRAME_RATE_HZ)
    bad = np.flatnonzero(np.abs(t_ms - t_frame_ms) > _EXT_TIMESTAMP_TOL_MS)
    if bad.size:
        rows = [f"line {line_nos[i]} ({t_ms[i]:g} ms -> {t_frame_ms[i]:.0f} ms)" for i in bad]
        interp = [
            str(line_nos[i])
            for i in bad
            if any("," in f and len(f.split(",")[1]) > 1 for f in body[i][1].split(";")[2:])
        ]
        msg = f"replaced {bad.size} timestamps in another unit by Frame*1000/60: {_rows_text(rows)}"
        if interp:
            msg += f"; coordinates of lines {', '.join(interp)} look interpolated (kept)"
        repairs.append(msg)
        t_ms[bad] = t_frame_ms[bad]
    return _make_trace(path, t_ms / 1000.0, values[:, 2:5], repairs)


def _load_plain_csv(path: Path, lines: list[tuple[int, str]]) -> Trace:
    first_no, first = lines[0]
    first_fields = [f.strip().strip('"') for f in first.split(",")]
    has_header = False
    try:
        [float(f) for f in first_fields]
    except ValueError:
        has_header = True
    scale_to_s = 1.0
    if has_header:
        if len(first_fields) == 1 and (";" in first or "\t" in first):
            sep = ";" if ";" in first else "\\t"
            raise DataError(
                f"{path}: line {first_no}: fields are separated by {sep!r}, expected ','; "
                "plain CSV traces read time,x[,y,z] (ExtMarker files need their own header "
                '"Frame";"Timestamp";"x";"y";"z")'
            )
        if first_fields[0].lower() in _MS_HEADERS:
            scale_to_s = 1e-3
        body = lines[1:]
        if not body:
            raise DataError(f"{path}: line {first_no}: header only, the file holds no samples")
    else:
        body = lines
    n_cols = None
    values: list[list[float]] = []
    for no, ln in body:
        fields = ln.split(",")
        if len(fields) == 1 and (";" in ln or "\t" in ln):
            sep = ";" if ";" in ln else "\\t"
            raise DataError(
                f"{path}: line {no}: fields are separated by {sep!r}, expected ',' "
                f"(time,x[,y,z] with a decimal point): {ln!r}"
            )
        if not 2 <= len(fields) <= 4:
            raise DataError(
                f"{path}: line {no}: expected 2 to 4 fields time,x[,y,z], got {len(fields)}: {ln!r}"
            )
        if n_cols is None:
            n_cols = len(fields)
        elif len(fields) != n_cols:
            raise DataError(
                f"{path}: line {no}: {len(fields)} fields, but the first sample has {n_cols}"
            )
        cols = ("time", "x", "y", "z")
        values.append([_number(path, no, cols[c], f, comma=False) for c, f in enumerate(fields)])
    arr = np.asarray(values, dtype=np.float64)
    line_nos = [no for no, _ in body]
    repairs: list[str] = []
    if len(arr) > 1 and np.all(arr[-1] == 0.0) and arr[-2, 0] > 0:
        repairs.append(f"removed the all-zero sentinel row (line {line_nos[-1]})")
        arr = arr[:-1]
        line_nos = line_nos[:-1]
    if len(arr) < 2:
        raise DataError(f"{path}: line {line_nos[0]}: only one sample; a trace needs >= 2")
    back = np.flatnonzero(np.diff(arr[:, 0]) <= 0)
    if back.size:
        i = int(back[0]) + 1
        raise DataError(
            f"{path}: line {line_nos[i]}: time {arr[i, 0]:g} does not increase (previous "
            f"{arr[i - 1, 0]:g}); times must increase strictly"
        )
    return _make_trace(path, arr[:, 0] * scale_to_s, arr[:, 1:], repairs)


def _make_trace(path: Path, t_s: FloatArray, pos: FloatArray, repairs: list[str]) -> Trace:
    rate = 1.0 / float(np.median(np.diff(t_s)))
    return Trace(
        name=path.stem,
        t_s=t_s,
        position_mm=pos,
        sample_rate_hz=rate,
        source=str(path),
        repairs=tuple(repairs),
    )


def load_trace(path: str | Path, *, warn: bool = True) -> Trace:
    """Read one trace file (ExtMarker or plain CSV, detected from its first line).

    Repairs are reported by one :class:`~medrob_gym.errors.DataRepairWarning` naming the file
    and the rows (``warn=False`` skips the warning; ``Trace.repairs`` lists them either way).
    Raises :class:`~medrob_gym.errors.DataError` (file, line, problem) if it cannot be read.
    """
    p = Path(path)
    lines = _read_lines(p)
    if _is_extmarker_header(lines[0][1]):
        trace = _load_extmarker(p, lines)
    else:
        trace = _load_plain_csv(p, lines)
    if warn and trace.repairs:
        warnings.warn(DataRepairWarning(f"{p}: " + "; ".join(trace.repairs)), stacklevel=2)
    return trace


def load_traces(paths: str | Path | Iterable[str | Path], *, warn: bool = True) -> list[Trace]:
    """Read trace files; a folder contributes its ``*.csv`` files in sorted order.

    ``paths`` is one path or several (files and folders mixed, kept in the given order).
    Raises :class:`~medrob_gym.errors.DataError` if a folder holds no trace file or a path
    does not exist.
    """
    items = [paths] if isinstance(paths, str | Path) else list(paths)
    if not items:
        raise DataError("paths: no trace file given")
    files: list[Path] = []
    for item in items:
        p = Path(item)
        if p.is_dir():
            found = sorted(
                f for f in p.iterdir() if f.is_file() and f.suffix.lower() in TRACE_SUFFIXES
            )
            if not found:
                raise DataError(
                    f"{p}: folder holds no trace file (*{', *'.join(TRACE_SUFFIXES)}); "
                    "put time,x[,y,z] CSV or ExtMarker files there"
                )
            files.extend(found)
        elif p.exists():
            files.append(p)
        else:
            raise DataError(f"{p}: no such file or folder")
    return [load_trace(f, warn=warn) for f in files]
