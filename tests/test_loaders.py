"""Loading traces: every bundled ExtMarker file, plain CSV files, and broken files."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from medrob_gym.errors import DataError, DataRepairWarning
from medrob_gym.signals import (
    dataset_path,
    load_dataset,
    load_trace,
    load_traces,
    principal_axis,
    recording_of,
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
