"""The CI gate: its tolerance floors, directions, and an expected.json that cannot switch it off.

Pure functions on small hand-made documents (no leaderboard run). The tolerances are written
here as literals, not read from ``DEFAULT_TOLERANCES``: a test must fail when a constant of the
gate (or of the committed expected.json) changes, which a test that reads the constant cannot.
"""

from __future__ import annotations

import copy
import json
import math
import os
import subprocess
import sys
from importlib import resources
from pathlib import Path
from typing import Any

import pytest

from medrob_gym.errors import ConfigError
from medrob_gym.leaderboard.gate import (
    DEFAULT_TOLERANCES,
    check,
    load_expected,
    make_expected,
    validate_expected,
)
from medrob_gym.numpy_kernels import NUMPY_KERNELS_OFF

#: the metrics the gate compares (the return, the contract metrics, "other": a metric without
#: a METRICS entry) -> True: higher is better / False: lower / None: two-sided; every one is
#: compared at the exact tolerance rel = 1e-6, abs = 0
PINNED: dict[str, bool | None] = {
    "return_mean": True,
    "rmse_mm": False,
    "relative_rms": False,
    "tremor_reduction_pct": True,
    "itae": False,
    "overshoot_pct": False,
    "unstable_fraction": False,
    "other": None,
}
REL = 1e-6
COMMITTED = Path(str(resources.files("medrob_gym.leaderboard").joinpath("expected.json")))


def _row(name: str, value: float) -> dict[str, Any]:
    row: dict[str, Any] = {
        "env": "E-v0",
        "agent": "a",
        "dataset": None,
        "seeds": [0, 1],
        "return_mean": -100.0,
        "metrics": {},
    }
    if name == "return_mean":
        row["return_mean"] = value
    else:
        row["metrics"][name] = value
    return row


def _gate(name: str, expected: float, current: float, tolerances: Any) -> Any:
    exp: dict[str, Any] = {"profile": "p", "rows": [_row(name, expected)], "sanity": []}
    if tolerances is not None:
        exp["tolerances"] = tolerances
    return check({"profile": "p", "rows": [_row(name, current)]}, exp)


def _committed_tolerances() -> Any:
    return json.loads(COMMITTED.read_text())["tolerances"]


SOURCES = [
    pytest.param(None, id="gate-defaults"),
    pytest.param(_committed_tolerances(), id="committed-expected.json"),
]


@pytest.mark.parametrize("tolerances", SOURCES)
@pytest.mark.parametrize("name", sorted(PINNED))
def test_the_gate_is_exact(name: str, tolerances: Any) -> None:
    """rel 1e-6: a change of 0.9e-6 (float round-off) passes, 1.1e-6 fails, either way, and a
    1 % change of one metric of one row fails. Catches a loosened tolerance (the 0.1 gate let a
    3 % change through), |expected| taken with its sign, an improvement let through."""
    for expected in (1000.0, -1000.0, 0.37):
        tol = REL * abs(expected)
        for sign in (1.0, -1.0):
            assert _gate(name, expected, expected + sign * 0.9 * tol, tolerances).ok
            res = _gate(name, expected, expected + sign * 1.1 * tol, tolerances)
            assert not res.ok and name in res.failures[0] and "--update-expected" in res.failures[0]
        assert not _gate(name, expected, expected * 1.01, tolerances).ok


@pytest.mark.parametrize("name", sorted(PINNED))
def test_the_failure_says_which_way_the_score_moved(name: str) -> None:
    """Catches a flipped direction in the message (an improvement reported as worse)."""
    higher = PINNED[name]
    up = _gate(name, 10.0, 10.1, None).failures[0]
    down = _gate(name, 10.0, 9.9, None).failures[0]
    if higher is None:
        assert "changed" in up and "changed" in down
    else:
        assert ("improved" in up) == higher and ("got worse" in down) == higher


def test_a_zero_expected_value_must_stay_zero() -> None:
    # abs = 0: an expected 0 (e.g. unstable_fraction) tolerates no change at all
    assert _gate("unstable_fraction", 0.0, 0.0, None).ok
    assert not _gate("unstable_fraction", 0.0, 1e-12, None).ok


def test_the_defaults_are_what_the_committed_file_says() -> None:
    """The gate's defaults and the committed file's tolerances must not drift apart."""
    assert DEFAULT_TOLERANCES == _committed_tolerances() == {"default": {"rel": 1e-6, "abs": 0.0}}


def test_the_committed_expected_json_is_valid_and_strict() -> None:
    doc = load_expected(COMMITTED)
    assert doc["profile"] == "quick" and len(doc["rows"]) >= 40


# -- expected.json cannot switch the gate off -------------------------------------------------


def _expected() -> dict[str, Any]:
    rows = [_row("rmse_mm", 1.0), {**_row("rmse_mm", 2.0), "agent": "b", "return_mean": -200.0}]
    current = {"profile": "p", "rows": rows}
    exp = make_expected(current)
    exp["sanity"] = [{"env": "E-v0", "dataset": "*", "better": "a", "worse": "b"}]
    return exp


def _set(path: str, value: Any) -> Any:
    def edit(doc: dict[str, Any]) -> None:
        *parents, last = path.split("/")
        node: Any = doc
        for part in parents:
            node = node[int(part)] if part.isdigit() else node[part]
        if value is _DELETE:
            del node[int(last) if last.isdigit() else last]
        else:
            node[int(last) if last.isdigit() else last] = value

    return edit


_DELETE = object()


@pytest.mark.parametrize(
    ("edit", "pattern"),
    [
        # NaN / infinities: NaN compared as "not worse", so any current value passed
        (_set("rows/0/return_mean", math.nan), r"rows\[0\].*'return_mean' must be a finite"),
        (_set("rows/0/return_mean", -math.inf), r"'return_mean' must be a finite number"),
        (_set("rows/0/metrics/rmse_mm", math.nan), r"metric 'rmse_mm' must be a finite"),
        (_set("tolerances/rmse_mm", {"abs": math.inf}), r"tolerances\['rmse_mm'\]: 'abs' must"),
        (_set("tolerances/default/rel", -math.inf), r"'rel' must be a finite number >= 0"),
        (_set("tolerances/default/abs", -1.0), r"'abs' must be a finite number >= 0"),
        (_set("tolerances/default/abs", "0.5"), r"'abs' must be a finite number >= 0"),
        (_set("tolerances/default/slack", 1.0), r"unknown key\(s\) 'slack'"),
        (_set("tolerances/rmse_m", {"abs": 1.0}), r"tolerances\['rmse_m'\]: no such value"),
        # required keys (a missing key was a KeyError traceback, or skipped a check)
        (_set("rows/0/return_mean", _DELETE), r"rows\[0\]: missing key\(s\) 'return_mean'"),
        (_set("rows/0/metrics", _DELETE), r"missing key\(s\) 'metrics'"),
        (_set("rows/0/seeds", []), r"'seeds' must be a non-empty list of distinct ints"),
        (_set("rows/0/seeds", [0, 0]), r"'seeds' must be a non-empty list of distinct ints"),
        (_set("rows/0/seeds", [0.0, 1.0]), r"'seeds' must be a non-empty list of distinct ints"),
        (_set("rows/0/agent", ""), r"'env' and 'agent' must be non-empty strings"),
        (_set("rows/1/agent", "a"), r"rows\[1\]: E-v0 a is listed twice"),
        (_set("rows/0/skip", True), r"rows\[0\]: unknown key\(s\) 'skip'"),
        (_set("rows", []), r"'rows' must be a non-empty list"),
        (_set("rows", _DELETE), r"missing key\(s\) 'rows'"),
        (_set("profile", _DELETE), r"missing key\(s\) 'profile'"),
        (_set("tolerance", {}), r"unknown key\(s\) 'tolerance'"),  # a typo, silently unused
        (_set("sanity/0/worse", _DELETE), r"sanity\[0\]: missing key\(s\) 'worse'"),
        (_set("sanity/0/by", 3), r"sanity\[0\]: 'by' must be non-empty strings"),
        (_set("sanity", {}), r"'sanity' must be a list"),
        (_set("versions", ["numpy", "2.4.6"]), r"'versions' must map package names to version"),
        (_set("versions", {"numpy": 2.4}), r"'versions' must map package names to version"),
    ],
)
def test_a_malformed_expected_json_is_a_config_error_never_a_pass(edit: Any, pattern: str) -> None:
    exp = _expected()
    current = {"profile": "p", "rows": copy.deepcopy(exp["rows"])}
    assert check(current, exp).ok
    edit(exp)
    with pytest.raises(ConfigError, match=pattern):
        check(current, exp, source="my/expected.json")
    with pytest.raises(ConfigError, match=r"^my/expected.json: "):
        validate_expected(exp, "my/expected.json")


def test_a_non_finite_current_value_fails() -> None:
    """Catches NaN in the run's own rows comparing as "not worse"."""
    exp = _expected()
    current = {"profile": "p", "rows": copy.deepcopy(exp["rows"])}
    current["rows"][0]["metrics"]["rmse_mm"] = math.nan
    res = check(current, exp)
    assert not res.ok and "rmse_mm expected 1.0, got nan (not a finite number)" in res.report()


@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        ('{"profile": "p", "rows": [], "rows": []}', r"duplicate key 'rows'"),
        ('{"profile": "p", "rows": [{"return_mean": NaN}]}', r"NaN is not a JSON number"),
        ('{"profile": "p", "rows": [{"return_mean": -Infinity}]}', r"-Infinity is not a JSON"),
        ('{"profile": "p", "rows": [', r"not valid JSON"),
    ],
)
def test_load_expected_reads_strict_json(tmp_path: Path, text: str, pattern: str) -> None:
    path = tmp_path / "expected.json"
    path.write_text(text)
    with pytest.raises(ConfigError, match=pattern):
        load_expected(path)


def test_update_keeps_rows_outside_the_run_only_for_envs_still_in_the_profile() -> None:
    # bug caught: an env dropped from the profile (Tracking-v0 after benchmark v1) kept its
    # stale rows in expected.json forever, and the gate then failed on "row missing"
    old = [{**_row("rmse_mm", 1.0), "env": "Old-v0"}, {**_row("rmse_mm", 1.0), "env": "Kept-v0"}]
    previous = {"profile": "p", "rows": old}
    current = {"profile": "p", "rows": [_row("rmse_mm", 3.0)]}

    def only_e(env: str, agent: str) -> bool:
        return env == "E-v0"

    new = make_expected(current, previous, only_e, ["E-v0", "Kept-v0"])
    assert sorted(r["env"] for r in new["rows"]) == ["E-v0", "Kept-v0"]
    assert [r["metrics"]["rmse_mm"] for r in new["rows"] if r["env"] == "E-v0"] == [3.0]
    every = make_expected(current, previous, only_e)  # no profile given: all kept
    assert sorted(r["env"] for r in every["rows"]) == ["E-v0", "Kept-v0", "Old-v0"]


def test_expected_json_records_the_versions_and_a_failure_names_the_ones_that_differ() -> None:
    recorded = {"numpy": "2.4.6", "mujoco": "4.2.0", "torch": "2.13.0"}
    exp = make_expected({"profile": "p", "rows": [_row("rmse_mm", 1.0)], "versions": recorded})
    assert exp["versions"] == recorded
    recorded["numpy"] = "0"  # a copy: the caller's dict is not the file's
    assert exp["versions"]["numpy"] == "2.4.6"
    newer = {"numpy": "2.4.6", "mujoco": "4.3.0", "scipy": "1.18"}  # torch not recorded now

    def notes(current_value: float, versions: dict[str, str]) -> list[str]:
        current = {"profile": "p", "rows": [_row("rmse_mm", current_value)], "versions": versions}
        return [n for n in check(current, exp).notes if "library versions" in n]

    (note,) = notes(1.01, newer)  # a failure on another stack: the differences, sorted
    assert "mujoco 4.2.0 -> 4.3.0, torch 2.13.0 -> not recorded;" in note
    assert "numpy" not in note and "scipy" not in note and "constraints.txt" in note
    assert notes(1.0, newer) == []  # the scores pass: nothing to explain
    assert notes(1.01, dict(exp["versions"])) == []  # same stack: the change is real


def test_a_failure_on_other_numpy_kernels_says_how_to_select_the_recorded_ones() -> None:
    """``numpy_simd`` is not a package: a difference gets its own note naming the variable that
    selects the recorded kernels (not "pip install -c constraints.txt"), and only on a failure."""
    recorded = {"numpy": "2.4.6", "numpy_simd": "X86_V3"}
    exp = make_expected({"profile": "p", "rows": [_row("rmse_mm", 1.0)], "versions": recorded})
    avx512 = {"numpy": "2.4.6", "numpy_simd": "X86_V3 X86_V4 AVX512_ICL"}

    def notes(current_value: float, versions: dict[str, str]) -> list[str]:
        current = {"profile": "p", "rows": [_row("rmse_mm", current_value)], "versions": versions}
        return check(current, exp).notes

    (note,) = notes(1.01, avx512)
    assert "NumPy's X86_V3 SIMD kernels, this run used X86_V3 X86_V4 AVX512_ICL" in note
    assert f'NPY_DISABLE_CPU_FEATURES="{NUMPY_KERNELS_OFF}"' in note
    assert "library versions" not in note  # numpy itself is the same version
    assert notes(1.0, avx512) == []  # the scores pass: nothing to explain
    assert notes(1.01, recorded) == []  # same kernels: the change is real
    (old,) = notes(1.01, {"numpy": "2.4.6"})  # a run from before numpy_simd was recorded
    assert "this run used kernels not recorded" in old


def test_make_and_ci_select_the_numpy_kernels_the_gate_was_recorded_with() -> None:
    """The value exported by the Makefile and .ci/run is NUMPY_KERNELS_OFF (catches one of the
    three drifting), and on any CPU it turns off exactly its groups, which leaves AVX2 (X86_V3)
    on an AVX-512 CPU: catches a misspelt group, which NumPy ignores without a word, and a
    value that also turns off AVX2."""
    root = Path(__file__).parents[1]
    assert f"export NPY_DISABLE_CPU_FEATURES ?= {NUMPY_KERNELS_OFF}\n" in (
        root / "Makefile"
    ).read_text(encoding="utf-8")
    assert f'export NPY_DISABLE_CPU_FEATURES="{NUMPY_KERNELS_OFF}"\n' in (
        root / ".ci" / "run"
    ).read_text(encoding="utf-8")
    code = "from medrob_gym.leaderboard.report import versions; print(versions()['numpy_simd'])"
    env = {k: v for k, v in os.environ.items() if k != "NPY_DISABLE_CPU_FEATURES"}
    free = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert free.returncode == 0, free.stderr
    env["NPY_DISABLE_CPU_FEATURES"] = NUMPY_KERNELS_OFF
    pinned = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    off = NUMPY_KERNELS_OFF.split()
    kept = [g for g in free.stdout.split() if g not in off]
    assert pinned.stdout.split() == (kept or ["baseline"]), pinned.stderr
    if "X86_V4" in free.stdout.split():  # an AVX-512 CPU: the gate's kernels, AVX2
        assert pinned.stdout.strip() == "X86_V3"
    assert (
        json.loads(
            (resources.files("medrob_gym.leaderboard") / "expected.json").read_text(
                encoding="utf-8"
            )
        )["versions"]["numpy_simd"]
        == "X86_V3"
    )


# -- an --agents subset: ranks within the whole table ----------------------------------------

PID = "MedRob/PIDTuning-v0"


def _pid_table() -> list[dict[str, Any]]:
    rows = [r for r in json.loads(COMMITTED.read_text())["rows"] if r["env"] == PID]
    assert len(rows) > 2 and {r["agent"] for r in rows} >= {"random", "ziegler-nichols"}
    return rows


def _subset_run(agents: set[str]) -> dict[str, Any]:
    """What ``--envs PIDTuning-v0 --agents <agents>`` reports: the same values, but ranks
    within the subset (1, 2, ...), as report.aggregate_rows gives them."""
    rows = copy.deepcopy([r for r in _pid_table() if r["agent"] in agents])
    for i, r in enumerate(sorted(rows, key=lambda r: r["rank"]), 1):
        r["rank"] = i
    return {"profile": "quick", "rows": rows}


def _only(agents: set[str]) -> Any:
    return lambda env, agent: env == PID and agent in agents


def test_a_subset_check_compares_ranks_within_the_whole_table() -> None:
    """Caught: ``--envs MedRob/PIDTuning-v0 --agents random --check`` failed with "rank
    changed: expected 9, got 1" (ranks within the subset), so a subset check always failed."""
    expected = {"profile": "quick", "rows": _pid_table(), "sanity": []}
    agents = {"random"}
    res = check(_subset_run(agents), expected, _only(agents), source="exp.json")
    assert res.ok, res.report()
    assert res.checked == 1
    assert any("1 of the table's" in n and "exp.json's rows of the others" in n for n in res.notes)
    # the rank is still compared: random's ITAE below every other row's moves it to rank 1
    current = _subset_run(agents)
    current["rows"][0]["metrics"]["itae"] = 1e-9
    current["rows"][0]["metrics"]["unstable_fraction"] = 0.0
    loose = {**expected, "tolerances": {"default": {"rel": 1e9, "abs": 1e9}}}
    res = check(current, loose, _only(agents), source="exp.json")
    assert [f for f in res.failures if "rank" in f] == [
        f"{PID} random: rank changed: expected 9, got 1 (among exp.json's rows of the agents "
        "that did not run); if intended, run --update-expected and commit expected.json"
    ]


def test_a_full_table_check_still_compares_the_runs_own_ranks() -> None:
    rows = _pid_table()
    expected = {"profile": "quick", "rows": rows, "sanity": []}
    current = {"profile": "quick", "rows": copy.deepcopy(rows)}
    assert check(current, expected).ok
    a, b = current["rows"][0], current["rows"][1]
    a["rank"], b["rank"] = b["rank"], a["rank"]
    res = check(current, expected)
    assert sum("rank changed" in f for f in res.failures) == 2
    assert not any("agents ran" in n for n in res.notes)


def test_a_subset_update_writes_the_ranks_of_the_whole_table() -> None:
    """Caught: ``--agents random --check FILE --update-expected`` wrote rank 1 for random into
    FILE, so the next full run's gate failed on it."""
    table = _pid_table()
    previous = {"profile": "quick", "rows": table, "sanity": []}
    for agents in ({"random"}, {"random", "ziegler-nichols"}):
        new = make_expected(_subset_run(agents), previous, _only(agents), [PID])
        assert {r["agent"]: r["rank"] for r in new["rows"]} == {
            r["agent"]: r["rank"] for r in table
        }
        full = {"profile": "quick", "rows": copy.deepcopy(table)}
        assert check(full, {**new, "sanity": []}).ok  # the next full run passes
    # a subset whose value moved: its rank, and the kept rows' ranks, follow
    run = _subset_run({"random"})
    run["rows"][0]["metrics"].update(itae=1e-9, unstable_fraction=0.0)
    new = make_expected(run, previous, _only({"random"}), [PID])
    ranks = {r["agent"]: r["rank"] for r in new["rows"]}
    assert ranks["random"] == 1
    assert all(ranks[r["agent"]] == r["rank"] + 1 for r in table if r["agent"] != "random")
    assert previous["rows"] == _pid_table()  # the previous document is not edited
