"""Loading traces: every bundled ExtMarker file, plain CSV files, and broken files."""

from __future__ import annotations

import os
import threading
import warnings
from pathlib import Path

import numpy as np
import pytest

from medrob_gym.errors import DataError, DataRepairWarning, DataUnitWarning, DataWarning
from medrob_gym.signals import (
    dataset_path,
    load_dataset,
    load_trace,
    load_traces,
    loaders,
    principal_axis,
    recording_of,
)
from medrob_gym.signals.datasets import load_data
from medrob_gym.signals.loaders import (
    MAX_ABS_POSITION_MM,
    MAX_GAP_PERIODS,
    MAX_TRACE_BYTES,
    SAMPLE_RATE_RANGE_HZ,
)

BUNDLED = sorted(dataset_path("extmarker").glob("*.csv"))
HEADER = '"Frame";"Timestamp";"x";"y";"z"'


def test_dataset_holds_six_recordings_of_three_markers() -> None:
    traces = load_dataset("extmarker")
    assert len(traces) == 18 == len(BUNDLED)
    assert [t.name for t in traces] == [p.stem for p in BUNDLED]
    recordings = {recording_of(t) for t in traces}
    assert len(recordings) == 6
    assert load_dataset("extmarker") is traces  # cached, immutable
    assert (dataset_path("extmarker") / "README.md").read_text().count("CC BY 4.0") == 1


@pytest.mark.parametrize("path", BUNDLED, ids=lambda p: p.stem)
def test_every_bundled_file_loads(path: Path) -> None:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        tr = load_trace(path)
    assert tr.n_axes == 3
    assert np.all(np.diff(tr.t_s) > 0)
    assert 9.5 < tr.sample_rate_hz < 10.5
    declared_s = int(path.stem.split("-")[4])
    assert tr.duration_s == pytest.approx(declared_s, abs=1.5)
    assert np.all(np.abs(tr.position_mm) < 1000.0)  # no sentinel zeros, no garbage
    assert not np.any(np.all(tr.position_mm == 0.0, axis=1))
    dt = np.diff(tr.t_s)
    assert dt.min() > 0.09 and dt.max() < 0.125  # 6 or 7 frames of a 60 Hz camera
    # every repair is reported once, naming the file
    if tr.repairs:
        assert len(caught) == 1 and issubclass(caught[0].category, DataRepairWarning)
        assert path.name in str(caught[0].message)
    else:
        assert not caught
    amplitude = np.ptp(tr.position_mm @ principal_axis(tr))
    assert 60.0 > amplitude > 1.0


def test_known_glitches_are_repaired_and_reported() -> None:
    by_name = {t.name: t for t in load_dataset("extmarker")}
    lac34 = by_name["201205101534-LAC-1-NO-130-6"]
    text = " ".join(lac34.repairs)
    assert "sentinel" in text and "line 1299" in text
    assert "replaced 5 timestamps" in text
    assert "line 130 (25.6 ms -> 12800 ms)" in text
    assert "look interpolated" in text
    lac55 = by_name["201205111055-LAC-1-N-117-6"]
    assert "sentinel" not in " ".join(lac55.repairs)
    assert lac55.t_s[10] == pytest.approx(1.0)  # line 12: "2" ms -> frame 60 -> 1000 ms
    n_rows = len(BUNDLED[0].read_text().splitlines()) - 1
    assert by_name[BUNDLED[0].stem].n_samples == n_rows - 1  # only the sentinel removed


def test_a_folder_with_several_broken_files_names_them_all(tmp_path: Path) -> None:
    # the run stopped at the first broken file: the next ones showed up one rerun at a time
    (tmp_path / "a.csv").write_text("time,x\n0,1\n0.2,2\n0.1,3\n")
    (tmp_path / "b.csv").write_text("time,x\n0,1\n0.1,2\n")
    (tmp_path / "c.csv").write_text("time,x\n0,1\n0.1,nan\n")
    with pytest.raises(DataError) as exc:
        load_traces(tmp_path, warn=False)
    text = str(exc.value)
    assert text.startswith("2 of 3 trace files cannot be read: ")
    assert f"{tmp_path / 'a.csv'}: line 4: time 0.1 does not increase" in text
    assert f"{tmp_path / 'c.csv'}: line 3: column 'x' is 'nan'" in text
    assert "b.csv" not in text
    (tmp_path / "a.csv").unlink()  # one broken file: its own message, as before
    with pytest.raises(DataError, match=r"^\S*c\.csv: line 3"):
        load_traces(tmp_path, warn=False)


def test_load_traces_takes_files_and_folders(tmp_path: Path) -> None:
    (tmp_path / "b.csv").write_text("time,x\n0,1\n0.1,2\n")
    (tmp_path / "a.csv").write_text("time,x\n0,1\n0.1,2\n")
    (tmp_path / "notes.txt").write_text("not a trace")
    traces = load_traces([tmp_path, BUNDLED[0]], warn=False)
    assert [t.name for t in traces] == ["a", "b", BUNDLED[0].stem]
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(DataError, match="no trace file"):
        load_traces(empty)
    with pytest.raises(DataError, match="no such file"):
        load_traces(tmp_path / "missing.csv")


def test_plain_csv_variants(tmp_path: Path) -> None:
    f = tmp_path / "s.csv"
    f.write_text("time,x,y,z\n0.0,1,2,3\n0.5,1.5,2,3\n1.0,2,2,3\n")
    tr = load_trace(f)
    assert tr.n_axes == 3 and tr.sample_rate_hz == pytest.approx(2.0)
    f.write_text("time_ms,x\n0,1\n40,2\n80,3\n")
    tr = load_trace(f)
    np.testing.assert_allclose(tr.t_s, [0.0, 0.04, 0.08])
    f.write_text("0,1\n1,2\n")  # no header
    assert load_trace(f).n_samples == 2


def _write(tmp_path: Path, text: str, name: str = "broken.csv") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("", "line 1: the file is empty"),
        ("\n\n", "the file is empty"),
        ("time,x\n", "line 1: header only"),
        (HEADER + "\n", "line 1: header only"),
        ("time,x\n0,1\n0.1,nan\n", "line 3: column 'x' is 'nan'"),
        ("time,x\n0,1\n0.1,abc\n", "line 3: column 'x' is not a number: 'abc'"),
        # the file's own header names the column; without one (or not fitting), time/x/y/z
        ("time_s,z_mm\n0,1\n0.1,abc\n", "line 3: column 'z_mm' is not a number: 'abc'"),
        ("t,a,b\n0,1,2\n0.1,2,abc\n", "line 3: column 'b' is not a number"),
        ("0,1\n0.1,abc\n", "line 2: column 'x' is not a number"),
        ("t,a\n0,1,2\n0.1,2,abc\n", "line 3: column 'y' is not a number"),
        (HEADER + "\n0;0;1,5;2;3\n6;100;1;x;3\n", "line 3: column 'y' is not a number"),
        (HEADER + "\n0;0;NaN;2;3\n", "line 2: column 'x' is 'NaN'"),
        ("time;x\n0;1\n0,1;2\n", "line 1: fields are separated by ';'"),
        ("0;1\n1;2\n", "line 1: fields are separated by ';'"),
        ('"Frame","Timestamp","x","y","z"\n0,0,1,2,3\n', "not separated by ';'"),
        (HEADER + "\n0,0,1,2,3\n", "line 2: expected 5 fields separated by ';', got 1"),
        ("time,x\n0,1\n0.2,2\n0.1,3\n", "line 4: time 0.1 does not increase"),
        ("time,x\n0,1\n0.1,2,3\n", "line 3: 3 fields, but the first sample has 2"),
        ("time,a,b,c,d\n0,1,2,3,4\n", "line 2: expected 2 to 4 fields"),
        (HEADER + "\n0;0;1;2;3\n6;100;1;2;3\n3;50;1;2;3\n", "line 4: Frame 3 does not increase"),
        ("time,x\n0,1\n", "only one sample"),
        # milliseconds under a header the loader reads as seconds: a 0.01 Hz "trace"
        ("timestamp,x,y,z\n0,1,2,3\n100,2,2,3\n200,3,2,3\n", r"0\.01 Hz.*time in ms\?"),
        # microseconds under a header read as seconds: not "is the time in ms?"
        ("time_us,x\n0,1\n38462,2\n76924,3\n", r"2\.6e-05 Hz.*is the time in µs\? convert"),
        # seconds under time_ms: 10 Hz read as 10 kHz is in range; 1 kHz read as 1 MHz is not
        ("time_ms,x\n0,1\n0.001,2\n0.002,3\n", r"1e\+06 Hz.*in s under a header time_ms"),
        # the columns in another order than time,x[,y,z] (the header is not used to reorder)
        ("x,y,z,time\n4.9,1,2,0\n5.0,1,2,0.1\n", "the first column is 'x'.*put the time first"),
        ("z_mm,time\n1,0\n2,0.1\n", "the first column is 'z_mm'"),
    ],
)
def test_broken_files_raise_one_clear_error(tmp_path: Path, text: str, match: str) -> None:
    p = _write(tmp_path, text)
    with pytest.raises(DataError, match=match) as exc:
        load_trace(p)
    assert str(p) in str(exc.value)


def test_binary_file_raises(tmp_path: Path) -> None:
    p = tmp_path / "x.csv"
    p.write_bytes(b"\xff\xfe\x00\x01")
    with pytest.raises(DataError, match="not a text file"):
        load_trace(p)


def test_extmarker_sentinel_and_timestamp_unit_are_repaired(tmp_path: Path) -> None:
    rows = [
        "0;0;-490,7;4,1;64,7",
        "6;100;-490,7;4,3;64,2",
        "12;0,4;-490,65;4,25;63,95",  # timestamp in another unit, interpolated coordinates
        "18;300;-490,7;4,2;63,7",
        "0;0;0;0;0",  # sentinel
    ]
    p = _write(tmp_path, HEADER + "\n" + "\n".join(rows) + "\n", "rec.csv")
    with pytest.warns(DataRepairWarning) as rec:
        tr = load_trace(p)
    msg = str(rec[0].message)
    assert "rec.csv" in msg and "line 6" in msg and "line 4 (0.4 ms -> 200 ms)" in msg
    assert "lines 4 look interpolated" in msg
    np.testing.assert_allclose(tr.t_s, [0.0, 0.1, 0.2, 0.3])
    np.testing.assert_allclose(tr.position_mm[2], [-490.65, 4.25, 63.95])  # kept, not invented
    assert tr.n_samples == 4


def test_plain_csv_sentinel_is_removed_and_reported(tmp_path: Path) -> None:
    p = _write(tmp_path, "time,x\n0,1\n0.1,2\n0,0\n")
    with pytest.warns(DataRepairWarning, match="line 4"):
        tr = load_trace(p)
    assert tr.n_samples == 2
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert load_trace(p, warn=False).repairs  # recorded even without the warning


def test_a_trace_in_metres_is_noted_not_changed(tmp_path: Path) -> None:
    """Caught: a user's recording in metres (10 mm of breathing read as 0.01 mm) loaded without
    a word, and every predictor's error came out 1000 times too small."""
    t = np.arange(50) * 0.1
    z_m = 0.005 * np.sin(2 * np.pi * 0.25 * t)  # 10 mm peak to peak, in m
    f = tmp_path / "rec_m.csv"
    f.write_text(
        "time,x,y,z\n" + "".join(f"{a},0.001,{0.2 * b},{b}\n" for a, b in zip(t, z_m, strict=True))
    )
    with pytest.warns(DataUnitWarning) as rec:
        tr = load_trace(f)
    assert len(rec) == 1 and issubclass(rec[0].category, DataWarning)
    span = float(np.ptp(z_m))
    assert str(rec[0].message) == (
        f"{f}: every axis moves less than 0.1 mm peak to peak (the most, column 'z': "
        f"{span:.3g} mm); positions must be in mm: if the file is in metres, multiply them by "
        "1000 (read as they are)"
    )
    np.testing.assert_array_equal(tr.position_mm[:, 2], z_m)  # nothing converted
    assert tr.repairs == ()  # not a repair
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        load_trace(f, warn=False)  # as for repairs: warn=False is quiet
        # in mm: the same motion ×1000 says nothing; nor does one axis of 0.1 mm exactly
        f.write_text("time,x\n" + "".join(f"{a},{1000 * b}\n" for a, b in zip(t, z_m, strict=True)))
        load_trace(f)
        f.write_text("time,x,y\n0,0,0\n0.1,0.1,0.05\n0.2,0,0\n")
        load_trace(f)
    f.write_text("time,x,y\n0,0,0\n0.1,0.0999,0.05\n0.2,0,0\n")
    with pytest.warns(DataUnitWarning, match="column 'x': 0.0999 mm"):
        load_trace(f)


# --- checks that keep a broken recording from becoming plausible numbers -----------------


def _csv(path: Path, t_s: np.ndarray, pos: np.ndarray) -> Path:
    rows = np.column_stack([t_s, pos])
    path.write_text("time,x,y,z\n" + "\n".join(",".join(repr(float(v)) for v in r) for r in rows))
    return path


def _breathing(n: int, period_s: float = 0.125) -> tuple[np.ndarray, np.ndarray]:
    """n samples at 8 Hz (0.125 s is exact in binary, so gap boundaries are exact)."""
    t = np.arange(n) * period_s
    z = 10.0 * np.sin(2 * np.pi * t / 4.0)
    return t, np.column_stack([np.full(n, -490.0), np.cos(t), z])


def test_bundled_gaps_lie_well_inside_the_gap_limit() -> None:
    # bug caught: a limit set below the bundled data's dropped frames (1.17 periods), which
    # would reject the shipped dataset, or no margin above it
    worst = max(float(np.max(np.diff(t.t_s)) * t.sample_rate_hz) for t in load_dataset("extmarker"))
    assert worst == pytest.approx(7 / 6, abs=0.005)  # 7 frames among 6-frame steps
    assert MAX_GAP_PERIODS >= 4 * worst


def test_one_time_jump_is_an_error_not_a_million_interpolated_samples(tmp_path: Path) -> None:
    # the original bug: last timestamp 100000 s in a 60 s trace was filled by interpolation;
    # a mean (not median) period would also let it through (the jump inflates the mean)
    t, pos = _breathing(480)
    t[-1] = 100_000.0
    p = _csv(tmp_path / "jump.csv", t, pos)
    with pytest.raises(DataError, match=r"line 481: the time jumps from 59\.75 s") as exc:
        load_trace(p)
    assert str(p) in str(exc.value) and "line 480" in str(exc.value)


@pytest.mark.parametrize(
    ("gap_periods", "limit", "ok"),
    [(5.0, None, True), (5.008, None, False), (8.0, 10.0, True), (8.0, 7.5, False)],
)
def test_gap_limit_boundary(
    tmp_path: Path, gap_periods: float, limit: float | None, ok: bool
) -> None:
    # bugs caught: >= instead of > at the documented limit, max_gap_periods ignored, the
    # limit counted in seconds instead of sample periods
    t, pos = _breathing(200)
    t[100:] += (gap_periods - 1.0) * 0.125
    p = _csv(tmp_path / "gap.csv", t, pos)
    kwargs = {} if limit is None else {"max_gap_periods": limit}
    if ok:
        assert load_trace(p, **kwargs).n_samples == 200
        assert load_traces([p], **kwargs)[0].n_samples == 200
    else:
        with pytest.raises(DataError, match="line 102: the time jumps"):
            load_trace(p, **kwargs)
        with pytest.raises(DataError, match="line 102"):
            load_traces([p], **kwargs)


def test_extmarker_frame_jump_is_an_error(tmp_path: Path) -> None:
    # the timestamp repair must not hide a jump: Frame and Timestamp agree, 10 min apart
    rows = [f"{6 * k};{100 * k};-490,7;4,{k % 10};{60 + k % 7},5" for k in range(30)]
    rows.append("36000;600000;-490,7;4,3;64,2")
    p = _write(tmp_path, HEADER + "\n" + "\n".join(rows) + "\n", "rec.csv")
    with pytest.raises(DataError, match=r"rec\.csv: line 32: the time jumps from 2\.9 s"):
        load_trace(p)


@pytest.mark.parametrize(
    ("value", "column", "ok"),
    [(10_000.0, 1, True), (10_000.5, 1, False), (-2.0e4, 3, False), (-10_000.0, 3, True)],
)
def test_absurd_positions_are_errors(tmp_path: Path, value: float, column: int, ok: bool) -> None:
    # bugs caught: no bound, the bound applied without abs() (negative values pass), only the
    # first axis checked, a bound in other units than mm
    t, pos = _breathing(50)
    pos[20, column - 1] = value
    p = _csv(tmp_path / "far.csv", t, pos)
    if ok:
        assert load_trace(p).position_mm[20, column - 1] == value
    else:
        name = "xyz"[column - 1]
        with pytest.raises(DataError, match=f"line 22: column '{name}' is .* beyond ±10000 mm"):
            load_trace(p)
    assert MAX_ABS_POSITION_MM == 10_000.0


def test_absurd_position_is_named_by_the_files_header(tmp_path: Path) -> None:
    # bug caught: the message names our internal axis ('y') instead of the user's column
    t, pos = _breathing(50)
    pos[20, 1] = 2.0e4
    rows = np.column_stack([t, pos])
    p = tmp_path / "far.csv"
    p.write_text("t_s,lr_mm,ap_mm,si_mm\n" + "\n".join(",".join(map(str, r)) for r in rows))
    with pytest.raises(DataError, match="line 22: column 'ap_mm' is 20000 mm, beyond"):
        load_trace(p)


def test_constant_trace_error_names_the_file(tmp_path: Path) -> None:
    t, _ = _breathing(50)
    p = _csv(tmp_path / "stuck.csv", t, np.tile([1.0, 2.0, 3.0], (50, 1)))
    with pytest.raises(DataError, match="lines 2-51: every sample is at the same position") as e:
        load_trace(p)
    assert str(p) in str(e.value)
    # one constant axis is fine (a 1-D motion written as x,y,z): the check is on all axes
    t, pos = _breathing(50)
    pos[:, 1] = 7.0
    assert load_trace(_csv(tmp_path / "flat_y.csv", t, pos)).n_axes == 3


def test_fifo_is_refused_without_blocking(tmp_path: Path) -> None:
    # bug caught: open() on a FIFO waits for a writer forever (the thread keeps a regression
    # from hanging the suite); read_bytes() of /dev/zero fills the memory (/dev/null stands
    # in for it: the same device check, but a regression only reads an empty file)
    fifo = tmp_path / "pipe.csv"
    os.mkfifo(fifo)
    outcome: list[BaseException] = []

    def read() -> None:
        try:
            load_traces([fifo])
        except DataError as exc:
            outcome.append(exc)

    worker = threading.Thread(target=read, daemon=True)
    worker.start()
    worker.join(10.0)
    assert not worker.is_alive(), "load_trace blocked on a FIFO"
    assert len(outcome) == 1 and "not a regular file" in str(outcome[0])
    assert str(fifo) in str(outcome[0])
    with pytest.raises(DataError, match="/dev/null: not a regular file"):
        load_trace("/dev/null")


def test_size_limit_is_documented_and_exact(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # bugs caught: no limit, an off-by-one at the limit (the file may have exactly the limit)
    assert MAX_TRACE_BYTES == 64 * 2**20
    big = tmp_path / "big.csv"
    with open(big, "wb") as fh:  # sparse: no 64 MiB written to the disk
        fh.truncate(MAX_TRACE_BYTES + 1)
    with pytest.raises(DataError, match=r"big\.csv: larger than 64 MiB"):
        load_trace(big)
    text = "time,x\n0,1\n0.1,2\n"
    monkeypatch.setattr(loaders, "MAX_TRACE_BYTES", len(text))
    p = _write(tmp_path, text, "exact.csv")
    assert load_trace(p).n_samples == 2
    p.write_text(text + "\n")
    with pytest.raises(DataError, match="larger than"):
        load_trace(p)


def test_same_file_name_in_two_folders_gets_two_names(tmp_path: Path) -> None:
    # bug caught: both traces called "rec", so results and plots of one overwrite the other
    t, pos = _breathing(50)
    for folder in ("A", "B", "x/C", "y/C"):
        (tmp_path / folder).mkdir(parents=True)
        _csv(tmp_path / folder / "rec.csv", t, pos)
    _csv(tmp_path / "A" / "solo.csv", t, pos)
    names = [tr.name for tr in load_traces([tmp_path / "A", tmp_path / "B"])]
    assert names == ["A/rec", "solo", "B/rec"]  # only shared names get folders
    names = [tr.name for tr in load_traces([tmp_path / "x/C", tmp_path / "y/C", tmp_path / "B"])]
    assert names == ["x/C/rec", "y/C/rec", "B/rec"]
    # same folder, names differing only in the suffix's case: only the full paths differ
    _csv(tmp_path / "A" / "rec.CSV", t, pos)
    names = [tr.name for tr in load_traces([tmp_path / "A"])]
    assert len(set(names)) == 3 and str(tmp_path / "A" / "rec.CSV") in names


def test_a_file_given_twice_is_an_error(tmp_path: Path) -> None:
    t, pos = _breathing(50)
    p = _csv(tmp_path / "rec.csv", t, pos)
    with pytest.raises(DataError, match=r"rec\.csv: given twice \(as .* and in folder"):
        load_traces([p, tmp_path])


def test_load_data_takes_dataset_names_and_paths(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # bug caught: "extmarker" read as a path (the `medrob predict --data extmarker` bug)
    t, pos = _breathing(50)
    own = _csv(tmp_path / "own.csv", t, pos)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the bundled repairs are not re-announced
        traces = load_data(["extmarker", own])
    bundled = load_dataset("extmarker")
    assert [tr.name for tr in traces] == [tr.name for tr in bundled] + ["own"]
    for a, b in zip(traces, bundled, strict=False):
        np.testing.assert_array_equal(a.position_mm, b.position_mm)
        assert a.repairs == b.repairs
    with pytest.raises(DataError, match="given twice"):
        load_data(["extmarker", dataset_path("extmarker") / BUNDLED[0].name])
    with pytest.raises(DataError, match="synthetic: no such file or folder, nor a built-in"):
        load_data("synthetic")
    # a folder spelled like a dataset name: ./extmarker
    (tmp_path / "extmarker").mkdir()
    _csv(tmp_path / "extmarker" / "mine.csv", t, pos)
    monkeypatch.chdir(tmp_path)
    assert [tr.name for tr in load_data("./extmarker")] == ["mine"]
    assert len(load_data("extmarker")) == 18


@pytest.mark.parametrize("period_s", [1.0, 1e-4])  # the ends of SAMPLE_RATE_RANGE_HZ
def test_the_sample_rate_range_is_inclusive(tmp_path: Path, period_s: float) -> None:
    t = np.arange(20) * period_s
    text = "time,x\n" + "".join(f"{float(ti)!r},{float(np.sin(ti))!r}\n" for ti in t)
    assert SAMPLE_RATE_RANGE_HZ == (1.0, 10_000.0)
    assert load_trace(_write(tmp_path, text)).sample_rate_hz == pytest.approx(1 / period_s)


def test_a_folder_given_to_load_trace_is_named(tmp_path: Path) -> None:
    # os.fdopen raised IsADirectoryError ("Is a directory: 3", the descriptor) first
    with pytest.raises(DataError, match=r"is a folder; use load_traces\(\)") as exc:
        load_trace(tmp_path)
    assert str(tmp_path) in str(exc.value)


@pytest.mark.parametrize(
    ("rate_hz", "decimals", "scale", "header"),
    [(26.0, 0, 1e3, "time_ms"), (15.0, 4, 1.0, "time"), (15.0, 0, 1e3, "time_ms")],
)
def test_rounded_timestamps_give_the_true_rate(
    tmp_path: Path, rate_hz: float, decimals: int, scale: float, header: str
) -> None:
    # whole ms at 26 Hz: steps of 38 and 39 ms, whose median read as 26.3 Hz (a 400 ms horizon
    # became 11 samples = 418 ms); 4-decimal seconds at 15 Hz read as 14.99 Hz
    t = np.round(np.arange(0.0, 60.0, 1.0 / rate_hz) * scale, decimals)
    x = 5.0 * np.sin(2 * np.pi * 0.25 * t / scale)
    path = tmp_path / "r.csv"
    rows = [f"{a:.{decimals}f},{b:.4f}" for a, b in zip(t, x, strict=True)]
    path.write_text(f"{header},x\n" + "\n".join(rows))
    assert load_trace(path).sample_rate_hz == pytest.approx(rate_hz, rel=2e-4)


def test_the_bundled_rates_are_their_median_steps() -> None:
    # their steps (100 ms, and 116-117 ms where the camera took 7 frames) are not a rounded
    # clock: the rounding rule must leave them at the median, 10 Hz, as every figure assumes
    for path in BUNDLED:
        tr = load_trace(path, warn=False)
        assert tr.sample_rate_hz == 1.0 / float(np.median(np.diff(tr.t_s)))
        assert tr.sample_rate_hz == pytest.approx(10.0, abs=1e-9)
