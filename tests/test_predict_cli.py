"""``medrob predict``: output schema, protocol, horizon rounding, bad input."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from medrob_gym.cli import main
from medrob_gym.signals import synthetic_trace
from medrob_gym.typing import FloatArray

KEYS = {
    "trace",
    "predictor",
    "horizon_ms",
    "rmse_mm",
    "relative_rms",
    "max_error_mm",
    "p95_error_mm",
    "jitter_mm",
    "us_per_sample",
    "n_samples",
    "params",
}


def write_csv(
    path: Path,
    seconds: float = 40.0,
    rate: float = 10.0,
    seed: int = 0,
    edit: Callable[[FloatArray], None] | None = None,
) -> Path:
    """A synthetic 3-D trace as time,x,y,z CSV; ``edit(rows)`` may break it first."""
    tr = synthetic_trace(seconds, rate, axes=3, seed=seed, noise_mm=0.05)
    rows = np.column_stack([tr.t_s, tr.position_mm])
    if edit is not None:
        edit(rows)
    path.write_text("time,x,y,z\n" + "\n".join(",".join(f"{v:.5f}" for v in r) for r in rows))
    return path


def _last_time(t_s: float) -> Callable[[FloatArray], None]:
    def edit(rows: FloatArray) -> None:
        rows[-1, 0] = t_s

    return edit


def _far(row: int) -> Callable[[FloatArray], None]:
    def edit(rows: FloatArray) -> None:
        rows[row, 1] = 5e7  # 50 km

    return edit


def _constant(start: int) -> Callable[[FloatArray], None]:
    """Positions frozen from row ``start`` on (0: the whole trace; 150: after the warm-up)."""

    def edit(rows: FloatArray) -> None:
        rows[start:, 1:] = rows[start, 1:]

    return edit


def test_json_schema_protocol_and_rounding(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    a = write_csv(tmp_path / "a.csv")
    (tmp_path / "sub").mkdir()
    write_csv(tmp_path / "sub" / "b.csv", seed=1)
    out = tmp_path / "r.json"
    png = tmp_path / "r.png"
    rc = main(
        [
            "predict",
            "--data",
            str(a),
            str(tmp_path / "sub"),
            "--horizon-ms",
            "250",
            "400",
            "--predictor",
            "none",
            "nlms",
            "fast-lane",
            "--warmup-s",
            "10",
            "--json",
            str(out),
            "--plot",
            str(png),
            "--no-progress",
        ]
    )
    assert rc == 0
    doc = json.loads(out.read_text())
    assert set(doc) == {"protocol", "results"}
    assert len(doc["results"]) == 2 * 2 * 3
    for r in doc["results"]:
        assert set(r) == KEYS
        if r["predictor"] == "none":
            assert r["relative_rms"] == 1.0
        assert r["n_samples"] == 401 - 100 - round(
            r["horizon_ms"] / 100
        )  # 401 samples, 10 s warm-up
    assert {r["horizon_ms"] for r in doc["results"]} == {300.0, 400.0}  # 250 ms -> 3 samples
    proto = doc["protocol"]
    assert proto["warmup_s"] == 10.0
    assert {(x["requested_ms"], x["used_ms"]) for x in proto["horizon_rounding"]} == {
        (250.0, 300.0)
    }
    captured = capsys.readouterr()
    assert "rounded to 3 samples = 300 ms" in captured.err
    assert "| fast-lane |" in captured.out
    assert png.stat().st_size > 10_000 and png.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--data", "{missing}"], "no such file"),
        (["--data", "{bad}"], "bad.csv"),
        (["--data", "{short}"], "too short"),
        (["--data", "{good}", "--predictor", "oracle"], "unknown predictor 'oracle'"),
        (["--data", "{good}", "--horizon-ms", "-5"], "--horizon-ms"),
        (["--data", "{good}", "--warmup-s", "-1"], "--warmup-s"),
        (["--data", "{empty_dir}"], "no trace file"),
        # the checks of the loaders (each one a silent-garbage bug before): a time jump was
        # interpolated into ~1e6 samples, a position of 50 km was scored, a constant trace
        # failed without naming its file (a FIFO: tests/test_loaders.py, guarded by a timeout)
        (["--data", "{jump}"], "jump.csv: line 402: the time jumps"),
        (["--data", "{far}"], "far.csv: line 12: column 'x' is 5e+07 mm"),
        (["--data", "{constant}"], "constant.csv: lines 2-402: every sample is at the same"),
        (["--data", "{good}", "{good}"], "good.csv: given twice"),
        (["--data", "{still}"], "still.csv: the position does not change 2 samples ahead"),
        (["--data", "synthetic"], "synthetic: no such file or folder, nor a built-in dataset"),
        (["--data", "{good}", "--rate-hz", "0"], "--rate-hz: must be in [1, 1000] Hz, got 0.0"),
        (["--data", "{good}", "--rate-hz", "0.5"], "--rate-hz: must be in [1, 1000] Hz"),
        # 1e7 Hz filled the 24 GiB memory (killed by the kernel) before any message
        (
            ["--data", "{good}", "--rate-hz", "1e7"],
            "--rate-hz: must be in [1, 1000] Hz, got 10000000.0",
        ),
    ],
)
def test_bad_input_is_one_line_without_traceback(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], needle: str
) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_text("time,x\n0,1\n0.1,abc\n0.2,3\n")
    (tmp_path / "empty").mkdir()
    paths = {
        "missing": str(tmp_path / "nope.csv"),
        "bad": str(bad),
        "short": str(write_csv(tmp_path / "short.csv", seconds=15.0)),
        "good": str(write_csv(tmp_path / "good.csv")),
        "empty_dir": str(tmp_path / "empty"),
        "jump": str(write_csv(tmp_path / "jump.csv", edit=_last_time(100_000.0))),
        "far": str(write_csv(tmp_path / "far.csv", edit=_far(10))),
        "constant": str(write_csv(tmp_path / "constant.csv", edit=_constant(0))),
        "still": str(write_csv(tmp_path / "still.csv", edit=_constant(150))),
    }
    rc = main(["predict", *[a.format(**paths) for a in args], "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc != 0
    assert len(err) == 1, err
    assert needle in err[0]
    assert "Traceback" not in err[0]


def test_uniform_grid_keeps_the_recorded_samples_of_the_majority_phase() -> None:
    from medrob_gym.predictors.protocol import uniform
    from medrob_gym.signals import Trace, grid_phase_s

    # 10 Hz; one 117 ms step after sample 5 offsets every later timestamp by 17 ms
    t = np.concatenate([np.arange(6) * 0.1, 0.517 + np.arange(60) * 0.1])
    pos = np.random.default_rng(0).standard_normal((t.size, 3))
    tr = Trace(name="x", t_s=t, position_mm=pos, sample_rate_hz=10.0)
    assert grid_phase_s(tr) == pytest.approx(0.017)
    u = uniform(tr)
    assert u.is_uniform and u.sample_rate_hz == 10.0
    np.testing.assert_allclose(u.t_s[5:], t[6:], atol=1e-9)
    np.testing.assert_allclose(u.position_mm[5:], pos[6:], atol=1e-9)  # not blended
    # the first stretch (minority phase) holds the sample before each grid point, never blends in
    # the next one (recorded 83 ms after the grid point)
    np.testing.assert_array_equal(u.position_mm[:5], pos[:5])


def test_the_default_predictor_list_skips_a_predictor_without_weights_for_the_rate(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # a 20 Hz trace: gru ships weights for 10 and 26 Hz only; the default run skips it with a
    # note instead of failing, and asking for it explicitly is a one-line error
    t = np.arange(0, 60, 0.05)
    (tmp_path / "a.csv").write_text(
        "time,x\n" + "\n".join(f"{ti:.3f},{5 * np.sin(2 * np.pi * ti / 4):.4f}" for ti in t)
    )
    from medrob_gym import cli

    args = ["predict", "--data", str(tmp_path / "a.csv"), "--horizon-ms", "400", "--no-progress"]
    assert cli.main(args) == 0
    out = capsys.readouterr()
    assert "gru skipped on" in out.err and "| nlms |" in out.out and "| gru |" not in out.out
    assert "| knn |" not in out.out  # the default runs the leaderboard's predictors only
    assert cli.main([*args, "--predictor", "nlms", "gru"]) == 2
    out = capsys.readouterr()
    # a named predictor that serves none of the traces: one line, the rate, horizon and why
    assert (
        "error: --predictor: gru cannot run on any of these traces and horizons (20 Hz, 400 ms: "
        "sample_rate_hz: gru has pretrained weights for 10 Hz, 26 Hz"
    ) in out.err, out.err
    assert "| nlms |" not in out.out  # before any run
    # and before any run (here nlms's would come first): the progress never moved
    from medrob_gym.errors import InvalidArgumentError
    from medrob_gym.predictors.protocol import evaluate
    from medrob_gym.signals import load_trace

    class Count:
        n = 0

        def update(self, k: int) -> None:
            self.n += k

    bar = Count()
    with pytest.raises(InvalidArgumentError, match="gru on"):
        evaluate([load_trace(tmp_path / "a.csv")], ["nlms", "gru"], [400.0], progress=bar)
    assert bar.n == 0
    # an extra predictor runs when named (bug caught: the CLI checked the leaderboard's list)
    assert cli.main([*args, "--predictor", "knn", "none"]) == 0
    assert "| knn |" in capsys.readouterr().out


def test_uniform_at_another_rate_holds_the_newest_sample_at_or_before_each_grid_point() -> None:
    # bugs caught: the next sample taken (interpolation's look-ahead), an off-by-one grid,
    # the native rate kept, the grid not starting at the first sample
    from medrob_gym.predictors.protocol import uniform
    from medrob_gym.signals import Trace

    t = np.arange(250) / 25.0  # 25 Hz, 10 s; sample k holds the value k
    tr = Trace(name="x", t_s=t, position_mm=np.arange(250.0)[:, None], sample_rate_hz=25.0)
    down = uniform(tr, 10.0)
    assert down.sample_rate_hz == 10.0 and down.is_uniform and down.t_s[0] == 0.0
    j = np.arange(down.n_samples)
    np.testing.assert_array_equal(down.position_mm[:, 0], np.floor(2.5 * j + 1e-9))
    up = uniform(tr, 26.0)  # one sample in 25 repeated
    k = np.arange(up.n_samples)
    np.testing.assert_array_equal(up.position_mm[:, 0], np.floor(k * 25.0 / 26.0 + 1e-9))
    assert uniform(tr, 25.0) is tr  # its own rate: unchanged


def test_rate_hz_lets_gru_run_on_a_recording_at_another_rate(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # a 25 Hz trace: gru has no weights for it (a one-line error); --rate-hz 26 runs it on a
    # 26 Hz grid, and the JSON says so (bug caught: the option parsed but not applied)
    path = write_csv(tmp_path / "r25.csv", seconds=60.0, rate=25.0)
    args = ["predict", "--data", str(path), "--predictor", "gru", "none", "--horizon-ms", "400"]
    assert main([*args, "--no-progress"]) == 2
    assert "not 25 Hz" in capsys.readouterr().err
    out = tmp_path / "r.json"
    assert main([*args, "--rate-hz", "26", "--json", str(out), "--no-progress"]) == 0
    err = capsys.readouterr().err
    assert "r25: 25 Hz put on a 26 Hz grid (causal sample-and-hold)" in err
    doc = json.loads(out.read_text())
    assert doc["protocol"]["rate_hz"] == 26.0
    assert doc["protocol"]["sample_rates_hz"] == {"r25": 26.0}
    assert "at 26 Hz" in doc["protocol"]["resampling"]
    gru = next(r for r in doc["results"] if r["predictor"] == "gru")
    assert gru["horizon_ms"] == pytest.approx(10 * 1000 / 26)  # 400 ms -> 10 samples at 26 Hz
    # a 60 s span at 26 Hz: 1561 grid points; 20 s warm-up (520), the horizon (10)
    assert gru["n_samples"] == 1561 - 520 - 10
    assert 0.0 < gru["relative_rms"] < 1.0


def _sine_recording(folder: Path, n_rows: int, period: int = 23) -> list[str]:
    """Three marker files of one recording ``rec1`` (10 Hz rows), ``sin(2π n / period)``."""
    folder.mkdir(exist_ok=True)
    t = np.arange(n_rows)
    paths = []
    for p, (amp, phase) in enumerate([(8.0, 0.0), (3.0, 0.5), (1.0, 2.0)]):
        s = amp * np.sin(2 * np.pi * t / period + phase)
        rows = np.column_stack([t / 10.0, 0.2 * s + p, 0.5 * s, s - 400.0])
        path = folder / f"rec1-M{p}.csv"
        path.write_text("time,x,y,z\n" + "\n".join(",".join(f"{v:.9f}" for v in r) for r in rows))
        paths.append(str(path))
    return paths


def test_pohl2022_protocol_json_tables_and_closed_form(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # 600 + 10 periods + 1 rows: the last row is dropped (no sentinel), so the test part is 10
    # whole periods and none's nRMSE is 2|sin(π h / 23)|. Catches a split not applied through
    # the CLI, the last row kept, horizons in ms not converted to 10 Hz samples.
    files = _sine_recording(tmp_path / "rec", 600 + 230 + 1)
    out = tmp_path / "p.json"
    rc = main(
        [
            "predict",
            "--protocol",
            "pohl2022",
            "--data",
            *files,
            "--predictor",
            "none",
            "pohl-lms",
            "--horizon-ms",
            "100",
            "300",
            "--json",
            str(out),
            "--no-progress",
        ]
    )
    assert rc == 0
    doc = json.loads(out.read_text())
    assert set(doc) == {"protocol", "results", "summary"}
    assert doc["protocol"]["split"] == {
        "train": [0, 300],
        "validation": [300, 600],
        "test": [600, None],
    }
    res = {(r["method"], r["form"], r["horizon_samples"]): r for r in doc["results"]}
    assert set(res) == {
        (m, f, h)
        for m, f in [("none", "causal"), ("pohl-lms", "published"), ("pohl-lms", "causal")]
        for h in (1, 3)
    }
    for h in (1, 3):
        assert res[("none", "causal", h)]["nrmse"] == pytest.approx(2 * abs(np.sin(np.pi * h / 23)))
        assert res[("none", "causal", h)]["n_test"] == 230
    assert res[("pohl-lms", "published", 1)]["nrmse"] == res[("pohl-lms", "causal", 1)]["nrmse"]
    assert res[("pohl-lms", "published", 1)]["causal"] is True
    assert res[("pohl-lms", "published", 3)]["causal"] is False
    text = capsys.readouterr().out
    assert "| pohl-lms | published | no |" in text and "| none | causal | yes |" in text


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--plot", "{tmp}/x.png"], "--plot: not available with --protocol pohl2022"),
        (["--warmup-s", "5"], "--warmup-s: not used by --protocol pohl2022"),
        (["--predictor", "gru"], "--predictor: gru is not run by --protocol pohl2022"),
        (["--predictor", "oracle"], "unknown predictor 'oracle'"),
        (["--horizon-ms", "3000"], "needs at least 632"),  # 30 samples: 600 + 30 + 2 rows
        (["--rate-hz", "26"], "--rate-hz: not used by --protocol pohl2022"),
    ],
)
def test_pohl2022_bad_input_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: list[str], needle: str
) -> None:
    files = _sine_recording(tmp_path / "rec", 625)
    args = [a.format(tmp=tmp_path) for a in extra]
    rc = main(["predict", "--protocol", "pohl2022", "--data", *files, *args, "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert len(err) == 1, err
    assert needle in err[0]


@pytest.mark.parametrize("command", ["medrob predict", "gru_pretrain"])
def test_output_into_a_closed_pipe_ends_quietly(tmp_path: Path, command: str) -> None:
    # `medrob predict ... | head`: the reader quits before the table is printed. The command
    # must end with 128 + SIGPIPE and no traceback (Python's default: a BrokenPipeError
    # traceback, then "Exception ignored ... BrokenPipeError" from the flush at exit)
    import os
    import subprocess
    import sys

    from medrob_gym.io import EXIT_BROKEN_PIPE

    trace = write_csv(tmp_path / "t.csv", seconds=30.0)
    argv = {
        "medrob predict": [
            "medrob_gym.cli",
            "predict",
            "--data",
            str(trace),
            "--predictor",
            "none",
            "--horizon-ms",
            "200",
            "--no-progress",
        ],
        # its first line ("pre-training gru at 10 Hz -> ...") meets the closed pipe
        "gru_pretrain": [
            "medrob_gym.predictors.gru_pretrain",
            "--rate-hz",
            "10",
            "--out",
            str(tmp_path / "w.npz"),
            "--steps",
            "1",
        ],
    }[command]
    read, write = os.pipe()
    os.close(read)  # the reader has quit before the command writes anything: EPIPE, always
    try:
        proc = subprocess.run(
            [sys.executable, "-m", *argv],
            stdout=write,
            stderr=subprocess.PIPE,
            text=True,
            timeout=120,
            check=False,
        )
    finally:
        os.close(write)
    assert "Traceback" not in proc.stderr and "BrokenPipe" not in proc.stderr, proc.stderr
    assert proc.returncode == EXIT_BROKEN_PIPE == 141
    assert not (tmp_path / "w.npz").exists()  # gru_pretrain stopped before it trained


def test_gru_weights_runs_gru_with_that_file_and_records_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``--gru-weights F``: gru's predictions are those of ``GRUPredictor(weights=F)`` (not the
    shipped network's), the other predictors are untouched, and the JSON names the file and its
    SHA-256. Bugs caught: the flag ignored, passed to every predictor, the wrong file recorded."""
    import hashlib
    from dataclasses import replace
    from importlib import resources

    from medrob_gym.predictors import make_predictor
    from medrob_gym.predictors.gru import load_weights
    from medrob_gym.predictors.metrics import score_prediction
    from medrob_gym.signals import load_trace

    shipped = load_weights(
        resources.files("medrob_gym.predictors").joinpath("weights", "gru-10hz.npz")
    )
    weights = replace(shipped, W_out=0.5 * shipped.W_out).save(tmp_path / "mine.npz")
    data = write_csv(tmp_path / "a.csv", seconds=60.0)
    args = ["predict", "--data", str(data), "--horizon-ms", "400", "--no-progress"]
    args += ["--predictor", "gru", "ridge"]
    assert main([*args, "--json", str(tmp_path / "shipped.json")]) == 0
    assert main([*args, "--gru-weights", str(weights), "--json", str(tmp_path / "mine.json")]) == 0
    capsys.readouterr()
    ran = {n: json.loads((tmp_path / f"{n}.json").read_text()) for n in ("shipped", "mine")}
    rel = {n: {r["predictor"]: r["relative_rms"] for r in d["results"]} for n, d in ran.items()}
    trace = load_trace(data)
    Y = np.asarray(trace.position_mm)
    own = make_predictor("gru", 4, trace.sample_rate_hz, weights=str(weights)).predict_trace(Y)
    assert rel["mine"]["gru"] == pytest.approx(score_prediction(Y, own, 4, 200).relative_rms)
    assert abs(rel["mine"]["gru"] - rel["shipped"]["gru"]) > 1e-4
    assert rel["mine"]["ridge"] == rel["shipped"]["ridge"]
    block = ran["mine"]["protocol"]["gru_weights"]
    assert block["path"] == str(weights.resolve()) and block["sample_rate_hz"] == 10.0
    assert block["sha256"] == hashlib.sha256(weights.read_bytes()).hexdigest()
    assert "not the shipped ones" in ran["mine"]["protocol"]["hyperparameters"]
    assert ran["shipped"]["protocol"]["gru_weights"] is None
    gru_params = [r["params"] for r in ran["mine"]["results"] if r["predictor"] == "gru"]
    assert gru_params[0]["weights"] == str(weights)


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--gru-weights", "{tmp}/missing.npz"], "--gru-weights: {tmp}/missing.npz: no such"),
        (["--gru-weights", "{tmp}/bad.npz"], "not a gru weights file"),
        (["--gru-weights", "{tmp}/bad.npz", "--predictor", "ridge"], "gru is not among"),
        (["--gru-weights", "{tmp}/bad.npz", "--protocol", "pohl2022"], "not used by --protocol"),
    ],
)
def test_gru_weights_mistakes_are_one_line_errors_before_any_trace_is_read(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: list[str], message: str
) -> None:
    (tmp_path / "bad.npz").write_bytes(b"not a zip file")
    # a missing data file: had a trace been read first, the error would name it instead
    args = ["predict", "--data", str(tmp_path / "no-such-trace.csv"), "--no-progress"]
    assert main([*args, *(a.format(tmp=tmp_path) for a in extra)]) == 2
    err = capsys.readouterr().err
    assert message.format(tmp=tmp_path) in err and len(err.strip().splitlines()) == 1, err


def test_the_summary_says_when_a_mean_is_over_fewer_traces_or_rounded_horizons() -> None:
    from types import SimpleNamespace

    from medrob_gym.commands.predict import format_summary

    def run(trace: str, predictor: str, used_ms: float, rel: float) -> SimpleNamespace:
        return SimpleNamespace(
            trace=trace,
            predictor=predictor,
            requested_ms=10.0,
            horizon_ms=used_ms,
            relative_rms=rel,
            us_per_sample=2.0,
        )

    # gru skipped on the 25 Hz trace; 10 ms is one sample: 40 ms there, 100 ms at 10 Hz
    results = [run("r25", "ridge", 40.0, 0.2), run("b10", "ridge", 100.0, 0.4)]
    text = format_summary([*results, run("b10", "gru", 100.0, 0.3)])
    assert "| ridge | 0.300 | 2.0 |" in text
    assert "| gru (on 1 of 2 traces) | 0.300 | 2.0 |" in text
    assert "note: 10 ms is 40 / 100 ms on these traces (whole samples at each rate)" in text
    same = format_summary([run("a", "ridge", 10.0, 0.2), run("b", "ridge", 10.0, 0.4)])
    assert "note:" not in same and "(on " not in same and "over 2 traces" in same
    assert "over 1 trace (" in format_summary([run("a", "ridge", 10.0, 0.2)])


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--json", "newdir/"], "argument --json: 'newdir/' ends with '/', a folder"),
        (["--plot", "out.txt"], "--plot: out.txt: '.txt' is not an image format"),
    ],
)
def test_output_names_that_would_write_the_wrong_thing_are_refused_first(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    args: list[str],
    needle: str,
) -> None:
    # --json newdir/ wrote a file named newdir; --plot out.txt wrote PNG bytes named out.txt
    monkeypatch.chdir(tmp_path)
    good = str(write_csv(tmp_path / "good.csv"))
    try:
        code = main(["predict", "--data", good, "--predictor", "none", "--no-progress", *args])
    except SystemExit as exc:  # argparse's own errors (a bad --json FILE)
        code = exc.code
    assert code == 2
    assert needle in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["good.csv"]


@pytest.mark.parametrize(
    ("name", "magic"), [("p.svg", b"<?xml"), ("p.pdf", b"%PDF"), ("p", b"\x89PNG")]
)
def test_the_plot_is_written_in_the_format_its_extension_names(
    tmp_path: Path, name: str, magic: bytes
) -> None:
    good = str(write_csv(tmp_path / "good.csv"))
    out = tmp_path / name
    assert (
        main(
            [
                "predict",
                "--data",
                good,
                "--predictor",
                "none",
                "ridge",
                "--no-progress",
                "--plot",
                str(out),
            ]
        )
        == 0
    )
    assert out.read_bytes().startswith(magic)


def test_a_named_predictor_is_skipped_on_the_traces_it_cannot_serve(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # `--predictor gru ridge` on a 10 Hz and a 15 Hz trace stopped the whole run (no ridge
    # figures either) because gru has no 15 Hz weights; now gru runs on the 10 Hz one only
    a = write_csv(tmp_path / "a10.csv", seconds=40.0, rate=10.0)
    b = write_csv(tmp_path / "b15.csv", seconds=40.0, rate=15.0)
    args = ["predict", "--data", str(a), str(b), "--predictor", "gru", "ridge"]
    out_json = tmp_path / "o.json"
    assert main([*args, "--horizon-ms", "400", "--no-progress", "--json", str(out_json)]) == 0
    out = capsys.readouterr()
    assert "note: gru skipped on b15 (400 ms): sample_rate_hz:" in out.err
    rows = json.loads(out_json.read_text())["results"]
    assert sorted((r["predictor"], r["trace"]) for r in rows) == [
        ("gru", "a10"),
        ("ridge", "a10"),
        ("ridge", "b15"),
    ]
    assert "| gru (on 1 of 2 traces) |" in out.out


def test_a_predictor_named_twice_is_refused(capsys: pytest.CaptureFixture[str]) -> None:
    # it ran twice: duplicate rows in the table and the JSON
    assert main(["predict", "--data", "extmarker", "--predictor", "ridge", "none", "ridge"]) == 2
    assert "--predictor: 'ridge' is listed twice; name each predictor once" in (
        capsys.readouterr().err
    )


def test_outputs_never_overwrite_the_data(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    # `--data victim.csv --json victim.csv` replaced the recording by the JSON (exit 0)
    monkeypatch.chdir(tmp_path)
    victim = write_csv(tmp_path / "victim.csv")
    before = victim.read_bytes()
    folder = tmp_path / "traces"
    folder.mkdir()
    write_csv(folder / "one.csv")
    cases = [
        (["--data", "victim.csv", "--json", "victim.csv"], "--json: victim.csv is one of the"),
        (["--data", "victim.csv", "--plot", str(victim)], f"--plot: {victim} is one of the"),
        (["--data", "traces", "--json", "traces/r.csv"], "lies in the --data folder"),
        (
            ["--protocol", "pohl2022", "--data", "victim.csv", "--json", "./victim.csv"],
            "--json: victim.csv is one of the --data files; writing it would destroy",
        ),
    ]
    for args, needle in cases:
        assert main(["predict", "--predictor", "none", "--no-progress", *args]) == 2, args
        assert needle in capsys.readouterr().err
    assert victim.read_bytes() == before
    assert sorted(p.name for p in folder.iterdir()) == ["one.csv"]
    # a JSON beside the traces is not read as one: allowed
    assert main(["predict", "--predictor", "none", "--no-progress", "--data", "traces",
                 "--json", "traces/r.json"]) == 0  # fmt: skip


def test_gru_on_recordings_it_was_pre_trained_on_is_flagged_in_sample(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # `--data extmarker --predictor gru ridge` printed gru 0.900 x ridge with no word that 12 of
    # the 18 traces were its training data (the out-of-sample figure is 0.909)
    from importlib import resources

    data = resources.files("medrob_gym.signals").joinpath("data", "extmarker")
    train = str(data / "201205111055-LAR-1-N-117-6.csv")  # a train session
    test = str(data / "201205101522-UAC-1-N-138-6.csv")  # a test session
    out_json = tmp_path / "o.json"
    args = ["predict", "--data", train, test, "--predictor", "gru", "none", "--horizon-ms", "400"]
    assert main([*args, "--no-progress", "--json", str(out_json)]) == 0
    err = capsys.readouterr().err
    assert (
        "note: gru's network was pre-trained on recordings of the sessions of 1 of these 2 traces "
        "(sessions 201205111055): its figures on them are in-sample"
    ) in err
    protocol = json.loads(out_json.read_text())["protocol"]
    assert protocol["gru_in_sample"] == ["201205111055-LAR-1-N-117-6"]
    assert main([*args[:2], test, *args[4:], "--no-progress", "--json", str(out_json)]) == 0
    assert "in-sample" not in capsys.readouterr().err
    assert json.loads(out_json.read_text())["protocol"]["gru_in_sample"] == []


def test_pohl2022_says_when_a_trace_is_not_10_hz(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # the protocol reads rows as 10 Hz samples: a 26 Hz file ran with "100 ms" horizons of 38 ms
    path = write_csv(tmp_path / "fast.csv", seconds=60.0, rate=26.0)
    args = ["predict", "--protocol", "pohl2022", "--data", str(path), "--predictor", "none"]
    assert main([*args, "--horizon-ms", "100", "--no-progress"]) == 0
    err = capsys.readouterr().err
    assert (
        "note: fast: 26 Hz, but --protocol pohl2022 reads every row as a 10 Hz sample "
        "(timestamps ignored, as in Pohl et al.): its horizons are rows, so '100 ms' is 38.5 ms"
    ) in err
    ten = write_csv(tmp_path / "ten.csv", seconds=80.0, rate=10.0)
    assert main([*args[:4], str(ten), *args[5:], "--horizon-ms", "100", "--no-progress"]) == 0
    assert "reads every row" not in capsys.readouterr().err


def test_the_plot_names_the_axis_and_marks_a_mean_over_fewer_traces(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # the bar of gru averaged 1 of 2 traces with no word of it, the y axis read "axis 0", and a
    # horizon gru serves nowhere (1100 ms > its 1000 ms) took a mean of nothing (RuntimeWarning)
    import warnings

    from matplotlib.figure import Figure

    figures: list[Figure] = []
    save = Figure.savefig

    def keep(self: Figure, *args: object, **kwargs: object) -> None:
        figures.append(self)
        save(self, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", keep)
    a = write_csv(tmp_path / "a10.csv", seconds=40.0, rate=10.0)
    b = write_csv(tmp_path / "b15.csv", seconds=40.0, rate=15.0)
    args = ["predict", "--data", str(a), str(b), "--predictor", "gru", "ridge"]
    args += ["--horizon-ms", "400", "1100", "--no-progress", "--plot", str(tmp_path / "p.png")]
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        assert main(args) == 0
    (fig,) = figures
    labels = [t.get_text() for t in fig.axes[2].get_xticklabels()]
    assert labels == ["gru\n(1 of 2 traces)", "ridge"]
    Y = np.loadtxt(a, delimiter=",", skiprows=1)[:, 1:]
    assert fig.axes[0].get_ylabel() == f"{'xyz'[int(np.argmax(Y.var(axis=0)))]} (mm)"


def test_a_gap_the_loader_lets_through_gets_a_note(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # a 0.45 s gap in a 10 Hz trace (4.5 periods, under the loader's limit of 5) was held by the
    # grid without a word: the predictors saw the marker stand still, and that was scored
    def cut(rows: FloatArray) -> None:
        rows[300:, 0] += 0.35  # after t = 30 s the clock jumps by 0.35 s: a 0.45 s step

    path = write_csv(tmp_path / "gappy.csv", seconds=60.0, edit=cut)
    args = ["predict", "--data", str(path), "--predictor", "none", "--horizon-ms", "400"]
    assert main([*args, "--no-progress"]) == 0
    assert (
        "note: gappy: 1 gap(s) of more than 2 sample periods, the longest 0.45 s after t = 29.9 s"
    ) in capsys.readouterr().err
    assert main([*args[:2], str(write_csv(tmp_path / "even.csv")), *args[3:]]) == 0
    assert "gap(s)" not in capsys.readouterr().err
