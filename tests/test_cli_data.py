"""``--data`` takes built-in dataset names, as the envs' ``dataset="extmarker"`` does.

The bug: ``medrob predict --data extmarker`` and ``medrob leaderboard --data extmarker`` said
"no such file or folder" / "is not a folder".
"""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path
from typing import Any

import pytest

from medrob_gym.cli import main
from medrob_gym.signals import dataset_path, load_dataset

#: the CI gate's expected scores (package data)
EXPECTED = resources.files("medrob_gym.leaderboard").joinpath("expected.json")


def _predict_json(
    data: str, out: Path, capsys: pytest.CaptureFixture[str]
) -> tuple[dict[str, Any], str]:
    args = ["predict", "--data", data, "--predictor", "none", "--horizon-ms", "200"]
    rc = main([*args, "--json", str(out), "--no-progress"])
    assert rc == 0
    return json.loads(out.read_text()), capsys.readouterr().err


def test_predict_data_extmarker_is_the_bundled_dataset(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # bugs caught: the name read as a path; another dataset or a resampled copy loaded; the
    # bundled files' documented repairs announced again as notes
    by_name, err = _predict_json("extmarker", tmp_path / "a.json", capsys)
    assert "note:" not in err  # no repair notes; 200 ms is exactly 2 samples at 10 Hz
    names = [r["trace"] for r in by_name["results"]]
    assert names == [t.name for t in load_dataset("extmarker")]
    by_path, _ = _predict_json(str(dataset_path("extmarker")), tmp_path / "b.json", capsys)
    assert [r["rmse_mm"] for r in by_name["results"]] == [r["rmse_mm"] for r in by_path["results"]]


def test_predict_notes_a_trace_that_looks_like_metres(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # bug caught: a recording in metres scored without a word (errors 1000 times too small)
    f = tmp_path / "in_metres.csv"
    rows = [f"{0.1 * i:.1f},{0.004 * (i % 40 < 20)}" for i in range(400)]  # 4 mm, in m
    f.write_text("time,x\n" + "\n".join(rows) + "\n")
    doc, err = _predict_json(str(f), tmp_path / "m.json", capsys)
    assert err.splitlines()[0] == (
        f"medrob predict: note: {f}: every axis moves less than 0.1 mm peak to peak (the most, "
        "column 'x': 0.004 mm); positions must be in mm: if the file is in metres, multiply "
        "them by 1000 (read as they are)"
    )
    assert [r["trace"] for r in doc["results"]] == ["in_metres"]  # and still scored


def test_leaderboard_data_extmarker_runs_only_that_dataset(tmp_path: Path) -> None:
    # bugs caught: the name read as a folder; the other built-in datasets still run; the
    # numbers differ from the shipped expected scores (a different profile or dataset)
    rc = main(
        [
            "leaderboard",
            "--envs",
            "Tracking-v1",
            "--agents",
            "none",
            "--data",
            "extmarker",
            "--no-plots",
            "--no-cache",
            "--out",
            str(tmp_path),
        ]
    )
    assert rc == 0
    rows = json.loads((tmp_path / "leaderboard.json").read_text())["rows"]
    assert [(r["env"], r["agent"], r["dataset"]) for r in rows] == [
        ("MedRob/Tracking-v1", "none", "extmarker")
    ]
    expected = {
        (r["env"], r["agent"], r["dataset"]): r for r in json.loads(EXPECTED.read_text())["rows"]
    }
    want = expected[("MedRob/Tracking-v1", "none", "extmarker")]
    assert rows[0]["seeds"] == want["seeds"]
    assert rows[0]["return_mean"] == pytest.approx(want["return_mean"], abs=0.01)


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (
            ["leaderboard", "--data", "extmarker", "{folder}"],
            "--data: give built-in dataset names (extmarker, synthetic) or folders",
        ),
        (["predict", "--data", "synthetic"], "synthetic: no such file or folder, nor a built-in"),
        (["predict", "--data", "extmarker", "{bundled}"], "given twice"),
    ],
)
def test_data_names_mistakes_are_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str], needle: str
) -> None:
    # bugs caught: a name and a folder silently mixed (the folder replaces the built-in
    # datasets, so the name would be ignored); the bundled files counted twice
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "a.csv").write_text("time,x\n0,1\n0.1,2\n")
    fill = {"folder": str(tmp_path / "mine"), "bundled": str(dataset_path("extmarker"))}
    rc = main([a.format(**fill) for a in argv])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1, err
    assert err[0].startswith(f"medrob {argv[0]}: error: ") and needle in err[0]
