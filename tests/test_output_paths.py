"""Output paths are checked before the work (one line, exit 2), and JSON never crashes on NaN.

Every command's output flag is tried with each kind of unwritable path. The function that does
the command's work is replaced by one that raises ``WorkStarted``: a check that comes after the
work (the bug: a directory given as ``--json`` failed after minutes of computing) lets it run.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from medrob_gym.cli import main
from medrob_gym.errors import InvalidArgumentError
from medrob_gym.io import atomic_write_json, check_output_path, check_output_paths


class WorkStarted(Exception):
    """Raised by the stand-in for a command's work."""


def _work(*args: object, **kwargs: object) -> None:
    raise WorkStarted


_PREDICT = ["predict", "--data", "{trace}", "--predictor", "none", "--horizon-ms", "200"]
_LEADERBOARD = ["leaderboard", "--envs", "PIDTuning-v0", "--agents", "random", "--no-plots"]
_TRAIN = ["train", "--algo", "ppo", "--env", "MedRob/PIDTuning-v0", "--timesteps", "64"]

#: (argv before the flag, flag, is a folder, suffix of the file name, what does the work)
OUTPUTS = [
    (_PREDICT, "--json", False, ".json", "medrob_gym.predictors.protocol.evaluate"),
    (_PREDICT, "--plot", False, ".png", "medrob_gym.predictors.protocol.evaluate"),
    (_LEADERBOARD, "--out", True, "", "medrob_gym.leaderboard.run_leaderboard"),
    (_LEADERBOARD, "--readme", False, ".md", "medrob_gym.leaderboard.run_leaderboard"),
    (
        [*_LEADERBOARD, "--update-expected"],
        "--check",
        False,
        ".json",
        "medrob_gym.leaderboard.run_leaderboard",
    ),
    (_TRAIN, "--out", True, "", "medrob_gym.rl.train.train"),
    (_TRAIN, "--export", True, "", "medrob_gym.rl.train.train"),
    (
        ["evaluate", "--agent", "{agent}"],
        "--video",
        False,
        ".gif",
        "medrob_gym.rl.evaluate.evaluate_agent",
    ),
    (["evaluate", "--rescore"], "--agent", False, ".zip", "medrob_gym.rl.evaluate.rescore_agent"),
    (
        ["bench", "--only", "models", "--quick"],
        "--out",
        True,
        "",
        "medrob_gym.commands.bench.Bench",
    ),
]
IDS = [f"{argv[0]}{flag}" for argv, flag, *_ in OUTPUTS]

#: kind -> (path template, words the error must contain); {tmp} is a fresh folder holding a
#: file "afile" and a folder "adir"; /proc refuses new files for every user, root included
#: (chmod does not stop root, and the tests may run as root)
BAD_FILE = {
    "a folder": ("{tmp}/adir{suffix}", "is a folder"),
    "under a file": ("{tmp}/afile/out{suffix}", "afile is a file, not a folder"),
    "unwritable": ("/proc/medrob-test/out{suffix}", "no new file can be created in /proc"),
    "a device": ("/dev/null", "not a regular file"),
}
BAD_FOLDER = {
    "a file": ("{tmp}/afile", "exists and is not a folder"),
    "under a file": ("{tmp}/afile/sub", "afile is a file, not a folder"),
    "unwritable": ("/proc/medrob-test/sub", "no new file can be created in /proc"),
    "a device": ("/dev/null", "exists and is not a folder"),
}


def _setup(tmp_path: Path, suffix: str) -> dict[str, str]:
    (tmp_path / "afile").write_text("x")
    (tmp_path / f"adir{suffix}").mkdir()
    trace = tmp_path / "trace.csv"
    t = np.arange(400) * 0.1
    trace.write_text("time,x\n" + "\n".join(f"{a:.1f},{np.sin(a):.4f}" for a in t))
    (tmp_path / "agent.zip").write_bytes(b"PK")
    return {"tmp": str(tmp_path), "trace": str(trace), "agent": str(tmp_path / "agent.zip")}


def _cases() -> list[object]:
    out = []
    for (argv, flag, folder, suffix, work), case_id in zip(OUTPUTS, IDS, strict=True):
        for kind, (template, words) in (BAD_FOLDER if folder else BAD_FILE).items():
            out.append(
                pytest.param(argv, flag, suffix, work, template, words, id=f"{case_id}-{kind}")
            )
    return out


@pytest.mark.parametrize(("argv", "flag", "suffix", "work", "template", "words"), _cases())
def test_bad_output_path_fails_at_once_in_one_line(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    argv: list[str],
    flag: str,
    suffix: str,
    work: str,
    template: str,
    words: str,
) -> None:
    # bugs caught: the path checked only when the result is written (after the work), a
    # folder flag checked as a file or the reverse, a device node replaced by the rename,
    # a check that leaves its probe file behind
    monkeypatch.setattr(work, _work)
    fill = _setup(tmp_path, suffix)
    bad = template.format(suffix=suffix, **fill)
    before = sorted(p.name for p in tmp_path.rglob("*"))
    rc = main([*(a.format(**fill) for a in argv), flag, bad])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert len(err) == 1, err
    assert err[0].startswith(f"medrob {argv[0]}: error: {flag}: "), err[0]
    assert bad in err[0] and words in err[0]
    assert sorted(p.name for p in tmp_path.rglob("*")) == before


@pytest.mark.parametrize(("argv", "flag", "folder", "suffix", "work"), OUTPUTS, ids=IDS)
def test_good_output_path_reaches_the_work_and_creates_nothing(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    argv: list[str],
    flag: str,
    folder: bool,
    suffix: str,
    work: str,
) -> None:
    # bug caught: a check that refuses missing folders (the writers create them) or creates
    # them before the work is known to succeed
    monkeypatch.setattr(work, _work)
    fill = _setup(tmp_path, suffix)
    target = tmp_path / "new" / "deeper" / f"out{suffix}"
    if flag == "--readme":  # the README must exist, with the markers
        target = tmp_path / "README.md"
        target.write_text("<!-- leaderboard:begin -->\n<!-- leaderboard:end -->\n")
    if flag == "--agent":  # --rescore rewrites the agent it reads
        target = Path(fill["agent"])
    args = [a.format(**fill) for a in argv]
    if argv[0] == "leaderboard" and flag != "--out":
        args += ["--out", str(tmp_path / "lb")]
    with pytest.raises(WorkStarted):
        main([*args, flag, str(target)])
    assert not (tmp_path / "new").exists() and not (tmp_path / "lb").exists()
    assert not list(tmp_path.glob(".medrob-write-check.*"))


def test_two_flags_naming_one_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # bug caught: --plot silently overwriting the --json written a moment before
    fill = _setup(tmp_path, "")
    out = str(tmp_path / "r.out")
    argv = [a.format(**fill) for a in _PREDICT]
    assert main([*argv, "--json", out, "--plot", out]) == 2
    err = capsys.readouterr().err.strip()
    assert err.endswith(
        "--plot: " + out + " is also the --json path; one would overwrite the other"
    )


def test_check_output_path_accepts_what_can_be_written(tmp_path: Path) -> None:
    # bugs caught: an existing file refused (it is replaced atomically), a missing folder
    # refused, a folder refused where a folder is wanted
    existing = tmp_path / "old.json"
    existing.write_text("{}")
    assert check_output_path(existing, "--json") == existing
    assert check_output_path(tmp_path / "a" / "b" / "c.json", "--json").name == "c.json"
    assert check_output_path(tmp_path, "--out", folder=True) == tmp_path
    assert check_output_path(tmp_path / "a" / "b", "--out", folder=True).name == "b"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.json"]
    with pytest.raises(InvalidArgumentError, match=r"^--out: .* exists and is not a folder"):
        check_output_path(existing, "--out", folder=True)
    check_output_paths({"--json": existing, "--plot": None, "--out": tmp_path}, folders=("--out",))
    with pytest.raises(InvalidArgumentError, match=r"^--plot: .* is also the --json path"):
        check_output_paths({"--json": existing, "--plot": tmp_path / "x" / ".." / "old.json"})


def test_json_writes_null_for_nan_and_inf(tmp_path: Path) -> None:
    # bugs caught: the writer crashing on NaN after the work (allow_nan=False), writing the
    # non-standard NaN/Infinity tokens, converting only the top level, missing -inf or a
    # NumPy float32, or replacing a finite value
    target = tmp_path / "r.json"
    atomic_write_json(
        target,
        {
            "nan": float("nan"),
            "runs": [{"rmse_mm": math.inf, "ok": 1.5}, (-math.inf, 2)],
            "f32": np.float32("nan"),
            "f64": np.float64(0.25),
            "n": 3,
            "s": "NaN",
        },
    )
    text = target.read_text()

    def refuse(token: str) -> None:
        raise AssertionError(f"non-standard JSON token {token}")

    doc = json.loads(text, parse_constant=refuse)
    assert doc == {
        "nan": None,
        "runs": [{"rmse_mm": None, "ok": 1.5}, [None, 2]],
        "f32": None,
        "f64": 0.25,
        "n": 3,
        "s": "NaN",
    }
    with pytest.raises(TypeError):  # what JSON cannot hold still fails, the old file kept
        atomic_write_json(target, {"x": object()})
    assert target.read_text() == text
