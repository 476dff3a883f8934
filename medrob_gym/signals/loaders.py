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

**Checks on every trace** (each failure is one :class:`~medrob_gym.errors.DataError` naming the
file and the line or lines). They reject recordings that would otherwise turn into plausible-looking
numbers: resampling fills every gap by interpolation, so one stray timestamp would invent
thousands of samples.

* Only regular files are read (not folders, FIFOs, devices such as ``/dev/zero``), of at most
  :data:`MAX_TRACE_BYTES` (64 MiB, ~1.5 million rows; split longer recordings). This check
  names the file only.
* No gap between two samples may exceed :data:`MAX_GAP_PERIODS` (5) nominal sample periods
  (``1 / sample_rate_hz``: the median step, or the mean step of timestamps rounded to a clock
  tick, :func:`_nominal_period`). The bundled ExtMarker files' largest step is 117 ms = 1.17
  periods of 100 ms (a dropped camera frame), well inside. A longer gap is an
  error, not a split or a fill: split the file there into two traces yourself, or pass a larger
  ``max_gap_periods`` if interpolating across it is what you want.
* No position may lie beyond :data:`MAX_ABS_POSITION_MM` (10 m) from the origin on any axis:
  no tracker measures there, so it is a unit mistake (µm) or a stray value (a frame number in
  a position column). The bundled files stay within 500 mm.
* A trace whose position never changes (a lost marker, a stuck recorder) holds no motion.
* A trace whose every axis moves less than :data:`MIN_MOTION_MM` (0.1 mm) peak to peak is
  read, with a :class:`~medrob_gym.errors.DataUnitWarning`: it is probably in metres.
* The nominal sample rate must lie in :data:`SAMPLE_RATE_RANGE_HZ` (1 Hz to 10 kHz): outside,
  the time is in another unit than the file says (milliseconds under a header ``timestamp``
  read as seconds give 0.01 Hz).
* A plain CSV header whose first field names a position (``x``, ``z_mm``, ...) is refused: the
  columns are read by position, time first, whatever the header calls them.

Anything that cannot be read raises one :class:`~medrob_gym.errors.DataError` that names the
file, the line (1-based) and what is wrong. Nothing is dropped or invented silently.
:func:`load_traces` names each trace after its file (without extension); two files with the
same name in different folders are told apart by their folders (``A/rec`` and ``B/rec``).
"""

from __future__ import annotations

import dataclasses
import math
import os
import stat
import warnings
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import NamedTuple

import numpy as np

from medrob_gym._validation import check_positive
from medrob_gym.errors import DataError, DataRepairWarning, DataUnitWarning
from medrob_gym.signals.trace import Trace
from medrob_gym.typing import FloatArray

__all__ = [
    "MAX_ABS_POSITION_MM",
    "MAX_GAP_PERIODS",
    "MAX_TRACE_BYTES",
    "MIN_MOTION_MM",
    "SAMPLE_RATE_RANGE_HZ",
    "TRACE_SUFFIXES",
    "load_trace",
    "load_traces",
]

#: file suffixes :func:`load_traces` picks up in a folder
TRACE_SUFFIXES: tuple[str, ...] = (".csv",)

_EXT_FRAME_RATE_HZ = 60.0
#: a timestamp further than this from Frame/60 s is "in another unit" and is repaired
_EXT_TIMESTAMP_TOL_MS = 20.0
_MS_HEADERS = ("time_ms", "t_ms", "timestamp_ms")
#: the largest file load_trace reads, bytes (a 3-D trace at 10 Hz for a day is ~35 MB)
MAX_TRACE_BYTES = 64 * 2**20
#: the longest step between two samples, in nominal sample periods (ExtMarker: 1.17)
MAX_GAP_PERIODS = 5.0
#: below this peak-to-peak range on every axis (mm) a trace is probably in metres: breathing
#: moves a marker by millimetres (the bundled files: 2.8-31 mm on their most moving axis), so 10 mm in
#: metres reads as 0.01 "mm"; a DataUnitWarning, not an error (the data are kept as they are)
MIN_MOTION_MM = 0.1
#: the largest |position| on any axis, mm (10 m; the bundled files stay within 500 mm)
MAX_ABS_POSITION_MM = 10_000.0
#: the nominal sample rates (Hz) a trace may have: breathing (~0.25 Hz) needs >= 1 Hz, and no
#: tracker of the field samples at 10 kHz; outside, the time is in another unit (ms read as s)
SAMPLE_RATE_RANGE_HZ = (1.0, 10_000.0)
#: first header fields that name a position, not the time (plain CSV reads time,x[,y,z])
_POSITION_HEADERS = ("x", "y", "z", "x_mm", "y_mm", "z_mm", "pos", "position", "position_mm")


def _rows_text(lines: list[str]) -> str:
    shown = ", ".join(lines[:12])
    return shown + (f", ... ({len(lines)} rows)" if len(lines) > 12 else "")


def _read_bytes(path: Path) -> bytes:
    """The bytes of a regular file of at most MAX_TRACE_BYTES; DataError otherwise."""
    try:
        # O_NONBLOCK: opening a FIFO must not wait for a writer; it is then refused by fstat
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except FileNotFoundError:
        raise DataError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise DataError(f"{path}: is a folder; use load_traces() for folders") from None
    except OSError as exc:
        raise DataError(f"{path}: cannot read ({exc.strerror})") from None
    mode = os.fstat(fd).st_mode  # before fdopen, which raises its own error on a folder
    if stat.S_ISDIR(mode):
        os.close(fd)
        raise DataError(f"{path}: is a folder; use load_traces() for folders")
    with os.fdopen(fd, "rb") as fh:
        if not stat.S_ISREG(mode):
            raise DataError(
                f"{path}: not a regular file (a pipe, socket or device); copy the trace into a "
                "file and give that"
            )
        data = fh.read(MAX_TRACE_BYTES + 1)  # bounded: the file may grow while it is read
    if len(data) > MAX_TRACE_BYTES:
        raise DataError(
            f"{path}: larger than {MAX_TRACE_BYTES // 2**20} MiB (MAX_TRACE_BYTES); split the "
            "recording into several trace files"
        )
    return data


def _read_lines(path: Path) -> list[tuple[int, str]]:
    """Non-blank lines with their 1-based line numbers; DataError if unreadable or empty."""
    try:
        text = _read_bytes(path).decode("utf-8-sig")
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


class _Parsed(NamedTuple):
    """What a format reader found: times (s), positions (mm), their column names, the line of
    each sample and the repairs made."""

    t_s: FloatArray
    position_mm: FloatArray
    columns: tuple[str, ...]
    line_nos: list[int]
    repairs: list[str]


def _is_extmarker_header(first: str) -> bool:
    low = first.lower().replace('"', "")
    return "frame" in low and "timestamp" in low


def _load_extmarker(path: Path, lines: list[tuple[int, str]]) -> _Parsed:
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
    return _Parsed(t_ms / 1000.0, values[:, 2:5], tuple(names[2:5]), line_nos, repairs)


def _load_plain_csv(path: Path, lines: list[tuple[int, str]]) -> _Parsed:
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
        if first_fields[0].lower() in _POSITION_HEADERS:
            raise DataError(
                f"{path}: line {first_no}: the first column is {first_fields[0]!r}, but plain "
                "CSV traces read time,x[,y,z]: put the time first (in s, or in ms with the "
                "header time_ms)"
            )
        if first_fields[0].lower() in _MS_HEADERS:
            scale_to_s = 1e-3
        body = lines[1:]
        if not body:
            raise DataError(f"{path}: line {first_no}: header only, the file holds no samples")
    else:
        body = lines
    n_cols = None
    cols = ("time", "x", "y", "z")
    # a bad value is named by the file's own header (the user's 'z_mm', not our 'x')
    named = tuple(first_fields) if has_header and 2 <= len(first_fields) <= 4 else cols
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
        names = named if len(named) == len(fields) else cols
        values.append([_number(path, no, names[c], f, comma=False) for c, f in enumerate(fields)])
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
    axes = (named if len(named) == arr.shape[1] else cols)[1 : arr.shape[1]]
    return _Parsed(arr[:, 0] * scale_to_s, arr[:, 1:], axes, line_nos, repairs)


def _nominal_period(dt: FloatArray) -> float:
    """The nominal sample period (s) of the steps ``dt``: their median, unless the timestamps
    are rounded to a clock tick.

    Whole milliseconds at 26 Hz give steps of 38 and 39 ms; their median, 38 ms, reads as
    26.3 Hz (a 400 ms horizon became 11 samples = 418 ms, and the grid held one sample in 80
    twice). When the regular steps (within ±50 % of the median) take two or three values at
    most two ticks apart, the tick being at most a tenth of the period, their mean is the
    period. The bundled ExtMarker steps (100 ms, and 116-117 ms where the camera took 7 frames
    instead of 6) are not rounded in this sense and keep their median (tested).
    """
    period = float(np.median(dt))
    regular = dt[(dt > 0.5 * period) & (dt < 1.5 * period)]
    values = np.unique(np.round(regular, 9))
    if 2 <= values.size <= 3:
        tick = float(np.min(np.diff(values)))
        if tick <= 0.1 * period and values[-1] - values[0] <= 2.0 * tick + 1e-9:
            return float(regular.mean())
    return period


def _check_samples(path: Path, parsed: _Parsed, max_gap_periods: float) -> float:
    """The nominal sample rate (Hz) of ``parsed``, after the checks of the module docstring."""
    t, pos, lines = parsed.t_s, parsed.position_mm, parsed.line_nos
    far = np.abs(pos) > MAX_ABS_POSITION_MM
    if far.any():
        r, c = (int(i) for i in np.argwhere(far)[0])
        raise DataError(
            f"{path}: line {lines[r]}: column {parsed.columns[c]!r} is {pos[r, c]:g} mm, beyond "
            f"±{MAX_ABS_POSITION_MM:g} mm (10 m); positions must be in mm (a unit mistake, or "
            "a stray value in the row?)"
        )
    if np.all(pos == pos[0]):
        raise DataError(
            f"{path}: lines {lines[0]}-{lines[-1]}: every sample is at the same position "
            f"{np.array2string(pos[0], separator=', ')} mm; a constant trace holds no motion "
            "(a lost marker or a stuck recorder?)"
        )
    dt = np.diff(t)
    period = _nominal_period(dt)
    low, high = SAMPLE_RATE_RANGE_HZ
    if not low <= 1.0 / period <= high:
        if period >= 1000.0:  # steps of thousands of "s": microseconds
            hint = "is the time in µs? convert it to s, or to ms under a header time_ms"
        elif 1.0 / period < low:
            hint = "is the time in ms? name the first header field time_ms (or t_ms, timestamp_ms)"
        else:
            hint = "is the time in s under a header time_ms (or in µs)?"
        raise DataError(
            f"{path}: lines {lines[0]}-{lines[-1]}: the nominal step is {period:g} s, a sample "
            f"rate of {1.0 / period:.3g} Hz, outside [{low:g}, {high:g}] Hz; {hint}"
        )
    gaps = np.flatnonzero(dt > max_gap_periods * period)
    if gaps.size:
        i = int(gaps[0])
        raise DataError(
            f"{path}: line {lines[i + 1]}: the time jumps from {t[i]:g} s (line {lines[i]}) to "
            f"{t[i + 1]:g} s, {dt[i] / period:.3g} sample periods of {period * 1000:.4g} ms; at "
            f"most {max_gap_periods:g} are bridged (max_gap_periods; the grid holds the last "
            "sample across them, or resample interpolates). Split "
            "the file there into two traces, or fix the time"
            + (f" ({gaps.size} such gaps)" if gaps.size > 1 else "")
        )
    return 1.0 / period


def load_trace(
    path: str | Path, *, warn: bool = True, max_gap_periods: float = MAX_GAP_PERIODS
) -> Trace:
    """Read one trace file (ExtMarker or plain CSV, detected from its first line).

    Repairs are reported by one :class:`~medrob_gym.errors.DataRepairWarning` naming the file
    and the rows (``warn=False`` skips the warning; ``Trace.repairs`` lists them either way).
    Raises :class:`~medrob_gym.errors.DataError` (file, line, problem) if it cannot be read or
    fails a check of the module docstring; ``max_gap_periods`` (> 0) is the longest step
    between two samples, in nominal sample periods, that resampling may bridge.
    """
    max_gap = check_positive(max_gap_periods, "max_gap_periods")
    p = Path(path)
    lines = _read_lines(p)
    if _is_extmarker_header(lines[0][1]):
        parsed = _load_extmarker(p, lines)
    else:
        parsed = _load_plain_csv(p, lines)
    rate = _check_samples(p, parsed, max_gap)
    trace = Trace(
        name=p.stem,
        t_s=parsed.t_s,
        position_mm=parsed.position_mm,
        sample_rate_hz=rate,
        source=str(p),
        repairs=tuple(parsed.repairs),
    )
    if warn and trace.repairs:
        warnings.warn(DataRepairWarning(f"{p}: " + "; ".join(trace.repairs)), stacklevel=2)
    unit = _unit_note(parsed)
    if warn and unit is not None:
        warnings.warn(DataUnitWarning(f"{p}: {unit}"), stacklevel=2)
    return trace


def _unit_note(parsed: _Parsed) -> str | None:
    """Why the positions look like metres, not mm (every axis moves less than
    :data:`MIN_MOTION_MM` peak to peak), or None."""
    span = np.ptp(parsed.position_mm, axis=0)
    if span.max() >= MIN_MOTION_MM:
        return None
    axis = int(np.argmax(span))
    return (
        f"every axis moves less than {MIN_MOTION_MM:g} mm peak to peak (the most, column "
        f"{parsed.columns[axis]!r}: {span[axis]:.3g} mm); positions must be in mm: if the file "
        "is in metres, multiply them by 1000 (read as they are)"
    )


def _trace_files(items: list[str | Path]) -> list[Path]:
    """The files ``items`` name (a folder: its trace files, sorted); each file at most once."""
    files: list[Path] = []
    seen: dict[Path, str] = {}  # resolved file -> how it was given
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
        elif p.exists():
            found = [p]
        else:
            raise DataError(f"{p}: no such file or folder")
        for f in found:
            key, given = f.resolve(), (f"as {p}" if f is p else f"in folder {p}")
            if key in seen:
                raise DataError(
                    f"{f}: given twice ({seen[key]} and {given}); give each trace file once"
                )
            seen[key] = given
            files.append(f)
    return files


def _label_candidates(file: Path) -> list[str]:
    """``rec``, ``B/rec``, ``A/B/rec``, ... (the root left out), then the full path."""
    path = file.resolve()
    folders = path.parent.parts
    deeper = ["/".join((*folders[-d:], file.stem)) for d in range(1, len(folders))]
    return [file.stem, *deeper, str(path)]


def _labels(files: list[Path]) -> list[str]:
    """Each file's name without extension; a name shared by several files gets as few of its
    folders in front as tell it apart (``A/rec``, ``B/rec``), or else its full path (the
    folders of ``rec.csv`` and ``rec.CSV`` are the same). Labels with different numbers of
    folders never collide, so the labels are distinct."""
    candidates = [_label_candidates(f) for f in files]
    labels = []
    for i, mine in enumerate(candidates):
        rivals = [c for j, c in enumerate(candidates) if j != i and c[0] == mine[0]]
        labels.append(
            next(
                label
                for k, label in enumerate(mine)
                if all(k >= len(c) or c[k] != label for c in rivals)
            )
        )
    return labels


def load_traces(
    paths: str | Path | Iterable[str | Path],
    *,
    warn: bool = True,
    max_gap_periods: float = MAX_GAP_PERIODS,
) -> list[Trace]:
    """Read trace files; a folder contributes its ``*.csv`` files in sorted order.

    ``paths`` is one path or several (files and folders mixed, kept in the given order).
    Each trace is named after its file without extension; files of the same name from
    different folders get their folders in front (``A/rec``, ``B/rec``), so every name is
    distinct. Raises :class:`~medrob_gym.errors.DataError` if a folder holds no trace file, a
    path does not exist, a file is given twice or a file cannot be read (see
    :func:`load_trace`).
    """
    items = [paths] if isinstance(paths, str | Path) else list(paths)
    return _load_files(items, lambda _: warn, max_gap_periods)


def _load_files(
    items: list[str | Path], warn: Callable[[Path], bool], max_gap_periods: float
) -> list[Trace]:
    """:func:`load_traces`, with ``warn(file)`` deciding per file whether repairs are announced."""
    if not items:
        raise DataError("paths: no trace file given")
    files = _trace_files(items)
    traces, errors = [], []
    for f in files:  # every file is read, so that one run names all the broken ones
        try:
            traces.append(load_trace(f, warn=warn(f), max_gap_periods=max_gap_periods))
        except DataError as exc:
            errors.append(str(exc))
    if len(errors) == 1:
        raise DataError(errors[0])
    if errors:
        raise DataError(
            f"{len(errors)} of {len(files)} trace files cannot be read: " + "; ".join(errors)
        )
    return [
        tr if tr.name == label else dataclasses.replace(tr, name=label)
        for tr, label in zip(traces, _labels(files), strict=True)
    ]
