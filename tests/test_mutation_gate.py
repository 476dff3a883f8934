"""The leaderboard gate: the cases a mutation run of leaderboard/gate.py showed unchecked.

Tolerance floors (``max(abs, rel·|expected|)``, per value or default), every failure kind of
:func:`check` with its exact message, the sanity orders (named, ``@best``, ``@above``, lower- or
higher-is-better, per dataset, scoped), and :func:`make_expected` / :func:`dumps_expected`.
Small hand-made documents; no leaderboard run.
"""

from __future__ import annotations

import copy
import json
from typing import Any

import pytest

from medrob_gym.errors import ConfigError
from medrob_gym.leaderboard.gate import (
    DEFAULT_SANITY,
    DEFAULT_TOLERANCES,
    GateResult,
    check,
    dumps_expected,
    load_expected,
    make_expected,
    sanity_failures,
    validate_expected,
)

_DEL = object()  # a key to delete from a row


def _row(agent: str, ret: float = -10.0, ds: str | None = None, **metrics: Any) -> dict[str, Any]:
    return {
        "env": "E-v0",
        "agent": agent,
        "dataset": ds,
        "seeds": [0, 1],
        "return_mean": ret,
        "metrics": dict(metrics),
    }


def _doc(*rows: dict[str, Any], **extra: Any) -> dict[str, Any]:
    return {"profile": "p", "rows": list(rows), "sanity": [], **extra}


def _gate(exp_rows: list[Any], cur_rows: list[Any], **extra: Any) -> GateResult:
    return check({"profile": "p", "rows": cur_rows}, _doc(*exp_rows, **extra))


# -- tolerance floors ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("expected", "current", "ok"),
    [
        (1.0, 1.45, True),  # rel part 0.1, the abs floor 0.5 wins
        (1.0, 1.55, False),
        (1.0, 0.55, True),  # either way
        (1.0, 0.45, False),
        (-20.0, -21.9, True),  # rel part 0.1 · |−20| = 2 wins over the floor
        (-20.0, -22.1, False),
        (-20.0, -17.9, False),  # better by more than the tolerance fails too
    ],
)
def test_the_tolerance_is_the_larger_of_abs_and_rel(expected, current, ok) -> None:
    tol = {"default": {"rel": 0.1, "abs": 0.5}}
    assert _gate([_row("a", expected)], [_row("a", current)], tolerances=tol).ok is ok


def test_a_tolerance_per_value_overrides_the_default_and_parts_default_to_zero() -> None:
    tol = {"default": {"rel": 0.0, "abs": 0.0}, "rmse_mm": {"abs": 1.0}, "itae": {"rel": 0.5}}
    exp = [_row("a", rmse_mm=2.0, itae=4.0)]
    assert _gate(exp, [_row("a", rmse_mm=2.9, itae=5.9)], tolerances=tol).ok
    res = _gate(exp, [_row("a", rmse_mm=3.1, itae=4.0)], tolerances=tol)
    assert [f.split(":")[1].strip() for f in res.failures] == ["rmse_mm got worse"]
    # the return has no entry: the exact default (0) applies
    assert not _gate(exp, [_row("a", -10.0 + 1e-9, rmse_mm=2.0, itae=4.0)], tolerances=tol).ok


def test_without_a_default_entry_the_gates_exact_default_applies() -> None:
    tol = {"rmse_mm": {"abs": 5.0}}  # only a per-value entry: the return falls back to 1e-6
    assert _gate([_row("a", -10.0)], [_row("a", -10.0 - 9e-6)], tolerances=tol).ok
    assert not _gate([_row("a", -10.0)], [_row("a", -10.0 - 1.1e-5)], tolerances=tol).ok


def test_the_failure_message_gives_both_values_the_change_and_the_tolerance() -> None:
    tol = {"default": {"rel": 0.0, "abs": 0.25}}
    res = _gate([_row("a", -10.0)], [_row("a", -11.0)], tolerances=tol)
    assert res.failures == [
        "E-v0 a: return_mean got worse: expected -10, got -11 (by 1 > tolerance 0.25); if "
        "intended, run --update-expected and commit expected.json"
    ]


# -- what check() compares ----------------------------------------------------------------------


def test_every_kind_of_row_failure_has_its_message() -> None:
    exp = [
        _row("gone"),
        {**_row("seeds"), "seeds": [0, 1]},
        {**_row("ranked"), "rank": 1},
        _row("lost-metric", rmse_mm=1.0),
        _row("null", rmse_mm=None),
        _row("ds", ds="set-1"),
    ]
    cur = [
        {**_row("seeds"), "seeds": [0, 2]},
        {**_row("ranked"), "rank": 2},
        _row("lost-metric"),
        _row("null", rmse_mm=1.0),
        _row("ds", ds="set-1"),
        _row("fresh"),
    ]
    res = _gate(exp, cur)
    assert res.checked == 6
    assert res.failures == [
        "E-v0 gone: missing row (expected return -10.0)",
        "E-v0 seeds: seeds [0, 2] != expected [0, 1]",
        "E-v0 ranked: rank changed: expected 1, got 2; if intended, run --update-expected and "
        "commit expected.json",
        "E-v0 lost-metric: metric rmse_mm missing",
        "E-v0 null: rmse_mm expected None, got 1.0",
    ]
    assert res.notes == ["E-v0 fresh: new row (not in expected.json)"]
    assert not res.ok


def test_a_dataset_row_is_named_with_its_dataset_and_null_equals_null() -> None:
    res = _gate([_row("a", ds="s1", rmse_mm=None)], [_row("a", -9.0, ds="s1", rmse_mm=None)])
    assert res.failures[0].startswith("E-v0 [s1] a: return_mean improved:")
    assert len(res.failures) == 1  # None == None is no failure


def test_a_profile_mismatch_compares_nothing() -> None:
    res = check({"profile": "full", "rows": [_row("a")]}, _doc(_row("a")))
    assert (
        res.failures == ["profile: expected.json is for profile 'p', this run is 'full'"]
        and res.checked == 0
    )


def test_the_scope_limits_the_rows_checked() -> None:
    only_b = lambda env, agent: (env, agent) == ("E-v0", "b")  # noqa: E731
    exp = _doc(_row("a"), _row("b"))
    res = check({"profile": "p", "rows": [_row("b")]}, exp, only_b)
    assert res.ok and res.checked == 1  # row a is out of scope: not "missing"


def test_the_report() -> None:
    ok = GateResult(notes=["E-v0 x: new row (not in expected.json)"], checked=3)
    assert ok.report().splitlines() == [
        "leaderboard gate: 3 expected rows checked",
        "  note  E-v0 x: new row (not in expected.json)",
        "  -> improvements/new rows: consider --update-expected",
        "leaderboard gate: PASSED",
    ]
    bad = GateResult(failures=["boom"], checked=1)
    assert bad.report().splitlines() == [
        "leaderboard gate: 1 expected rows checked",
        "  FAIL  boom",
        "  -> if the change is intended, rerun with --update-expected and commit "
        "medrob_gym/leaderboard/expected.json with it",
        "leaderboard gate: FAILED",
    ]
    assert GateResult(checked=2).report().splitlines()[-1] == "leaderboard gate: PASSED"
    assert len(GateResult(checked=2).report().splitlines()) == 2


# -- sanity orders ------------------------------------------------------------------------------


def _rank(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [{**r, "rank": i + 1} for i, r in enumerate(rows)]


@pytest.mark.parametrize(
    ("better_value", "by", "ok"),
    [
        (-5.0, "return_mean", True),  # higher return is better
        (-20.0, "return_mean", False),
        (-10.0, "return_mean", False),  # a tie does not beat
        (1.0, "rmse_mm", True),  # lower RMSE is better
        (3.0, "rmse_mm", False),
        (2.0, "rmse_mm", False),
    ],
)
def test_a_named_sanity_order(better_value: float, by: str, ok: bool) -> None:
    if by == "return_mean":
        rows = [_row("good", better_value, rmse_mm=2.0), _row("ref", -10.0, rmse_mm=2.0)]
    else:
        rows = [_row("good", rmse_mm=better_value), _row("ref", rmse_mm=2.0)]
    rule = {"env": "E-v0", "dataset": "*", "better": "good", "worse": "ref", "by": by}
    out = sanity_failures(rows, [rule])
    assert (out == []) is ok
    if not ok:
        higher = "higher" if by == "return_mean" else "lower"
        assert out[0].startswith(
            f"E-v0: sanity order broken: 'good' must beat 'ref' on {by} ({higher} is better)"
        )


def test_sanity_by_defaults_to_the_return_and_skips_absent_rows() -> None:
    rule = {"env": "E-v0", "better": "good", "worse": "ref"}
    assert sanity_failures([_row("good", -20.0), _row("ref", -10.0)], [rule]) != []
    assert sanity_failures([_row("good", -20.0)], [rule]) == []  # no "ref" row: skipped
    assert sanity_failures([_row("ref", -10.0)], [rule]) == []
    other_env = {**rule, "env": "F-v0"}
    assert sanity_failures([_row("good", -20.0), _row("ref", -10.0)], [other_env]) == []


def test_sanity_per_dataset_and_a_named_dataset() -> None:
    rows = [
        _row("good", -5.0, ds="s1"),
        _row("ref", -10.0, ds="s1"),
        _row("good", -50.0, ds="s2"),
        _row("ref", -10.0, ds="s2"),
    ]
    star = {"env": "E-v0", "dataset": "*", "better": "good", "worse": "ref"}
    out = sanity_failures(rows, [star])
    assert len(out) == 1 and out[0].startswith("E-v0 [s2]: sanity order broken")
    assert out[0].endswith("got -50.0 vs -10.0")
    assert sanity_failures(rows, [{**star, "dataset": "s1"}]) == []
    assert len(sanity_failures(rows, [{**star, "dataset": "s2"}])) == 1


def test_sanity_best_is_the_top_ranked_row() -> None:
    rule = {"env": "E-v0", "dataset": "*", "better": "@best", "worse": "ref", "by": "rmse_mm"}
    good = _rank([_row("x", rmse_mm=1.0), _row("ref", rmse_mm=2.0), _row("y", rmse_mm=9.0)])
    assert sanity_failures(good, [rule]) == []
    bad = _rank([_row("x", rmse_mm=3.0), _row("ref", rmse_mm=2.0)])
    out = sanity_failures(bad, [rule])
    assert out == [
        "E-v0: sanity order broken: 'x' (@best) must beat 'ref' on rmse_mm (lower is better), "
        "got 3.0 vs 2.0"
    ]
    assert sanity_failures(_rank([_row("ref", rmse_mm=2.0)]), [rule]) == []  # ref is the best


def test_sanity_above_means_no_row_ranked_above_is_worse() -> None:
    rule = {"env": "E-v0", "better": "@above", "worse": "ref", "by": "tremor_reduction_pct"}
    rows = _rank(
        [
            _row("x", tremor_reduction_pct=50.0),
            _row("tie", tremor_reduction_pct=20.0),  # equal is allowed ("no worse than")
            _row("ref", tremor_reduction_pct=20.0),
            _row("below", tremor_reduction_pct=0.0),  # ranked below: not compared
        ]
    )
    assert sanity_failures(rows, [rule]) == []
    rows[1]["metrics"]["tremor_reduction_pct"] = 19.0
    out = sanity_failures(rows, [rule])
    assert len(out) == 1 and out[0].startswith("E-v0: sanity order broken: 'tie' (@above)")


def test_sanity_with_a_missing_metric_fails_and_the_scope_skips() -> None:
    rule = {"env": "E-v0", "better": "good", "worse": "ref", "by": "rmse_mm"}
    rows = [_row("good"), _row("ref", rmse_mm=1.0)]
    assert sanity_failures(rows, [rule])[0].endswith("got None vs 1.0")
    assert sanity_failures(rows, [rule], lambda env, agent: agent != "good") == []
    assert sanity_failures(rows, [rule], lambda env, agent: agent != "ref") == []


def test_check_applies_the_default_sanity_when_the_file_has_none() -> None:
    first = DEFAULT_SANITY[0]  # the tracking env's "mulin beats none", on every dataset
    assert (first["better"], first["worse"], first["dataset"]) == ("mulin", "none", "*")
    rows = [
        {**_row("mulin", -20.0), "env": first["env"]},
        {**_row("none", -10.0), "env": first["env"]},
    ]
    exp = {"profile": "p", "rows": copy.deepcopy(rows)}  # no "sanity" key
    res = check({"profile": "p", "rows": rows}, exp)
    assert any("'mulin' must beat 'none'" in f for f in res.failures)
    assert not check({"profile": "p", "rows": rows}, {**exp, "sanity": []}).failures


# -- make_expected / dumps_expected --------------------------------------------------------------


def test_make_expected_keeps_the_gated_values_sorted_with_fresh_defaults() -> None:
    cur = {
        "profile": "p",
        "rows": [
            {**_row("b", ds="s2", rmse_mm=1.0, seconds=3.0), "rank": 2, "timing_s": 1.0},
            _row("a", ds="s2"),
            {**_row("z"), "env": "A-v0"},
            _row("c", ds=None),
        ],
    }
    exp = make_expected(cur)
    assert [(r["env"], r["dataset"], r["agent"]) for r in exp["rows"]] == [
        ("A-v0", None, "z"),
        ("E-v0", None, "c"),
        ("E-v0", "s2", "a"),
        ("E-v0", "s2", "b"),
    ]
    b = exp["rows"][3]
    assert b["metrics"] == {"rmse_mm": 1.0} and b["rank"] == 2 and "timing_s" not in b
    assert "rank" not in exp["rows"][0]
    assert exp["tolerances"] == DEFAULT_TOLERANCES and exp["tolerances"] is not DEFAULT_TOLERANCES
    exp["tolerances"]["default"]["rel"] = 1.0
    assert DEFAULT_TOLERANCES["default"]["rel"] == 1e-6  # a copy, not the defaults
    assert exp["sanity"] == DEFAULT_SANITY and exp["sanity"] is not DEFAULT_SANITY
    assert exp["about"].startswith("Expected leaderboard rows for the CI gate")
    assert exp["profile"] == "p"


def test_make_expected_keeps_out_of_scope_rows_of_the_same_profile_only() -> None:
    prev = make_expected({"profile": "p", "rows": [_row("old"), _row("a", -1.0)]})
    prev["sanity"] = [{"env": "E-v0", "better": "a", "worse": "old"}]
    cur = {"profile": "p", "rows": [_row("a", -2.0)]}
    only_a = lambda env, agent: (env, agent) == ("E-v0", "a")  # noqa: E731
    new = make_expected(cur, prev, only_a)
    assert [(r["agent"], r["return_mean"]) for r in new["rows"]] == [("a", -2.0), ("old", -10.0)]
    assert new["sanity"] == prev["sanity"]
    other = make_expected({"profile": "q", "rows": [_row("a", -2.0)]}, prev, only_a)
    assert [r["agent"] for r in other["rows"]] == ["a"]  # another profile: nothing kept
    # in scope, a row the run no longer has is dropped (not kept from previous)
    assert [r["agent"] for r in make_expected(cur, prev)["rows"]] == ["a"]
    # the sanity rules are a deep copy; a previous document without rows keeps nothing
    new["sanity"][0]["better"] = "zzz"
    assert prev["sanity"][0]["better"] == "a"
    assert [r["agent"] for r in make_expected(cur, {"profile": "p"}, only_a)["rows"]] == ["a"]


def test_dumps_expected_is_sorted_one_row_per_line_and_round_trips() -> None:
    doc = make_expected({"profile": "p", "rows": [_row("b", rmse_mm=1.5), _row("a")]})
    doc["sanity"] = []
    text = dumps_expected(doc)
    assert json.loads(text) == doc
    lines = text.splitlines()
    assert lines[0] == "{" and lines[-1] == "}" and text.endswith("}\n")
    keys = [ln.split('"')[1] for ln in lines if ln.startswith('  "')]
    assert keys == ["about", "profile", "rows", "sanity", "tolerances", "versions"]
    assert '  "sanity": [],' in lines  # an empty list on one line
    row_lines = [ln for ln in lines if ln.startswith("    {")]
    assert len(row_lines) == 2 and row_lines[0].startswith('    {"agent": "a"')
    assert row_lines[0].endswith("},") and row_lines[1].endswith("}")
    with pytest.raises(ValueError):
        dumps_expected({**doc, "rows": [_row("a", float("nan"))]})  # strict JSON, no NaN


# -- what validate_expected / load_expected accept and how they say no ----------------------------


def _valid(**extra: Any) -> dict[str, Any]:
    rows = [_row("a", other=1.0), _row("b", rmse_mm=2.0)]
    return {"profile": "p", "rows": rows, **extra}


@pytest.mark.parametrize(
    "tolerances",
    [
        {"return_mean": {"rel": 0.1}},  # the return, rel only (abs is optional)
        {"itae": {"abs": 0.1}},  # a contract metric no row has
        {"other": {"abs": 0.1}, "rmse_mm": {}},  # metrics of the first and the second row
        {"default": {"rel": 0.0, "abs": 0.0}},
    ],
)
def test_valid_tolerances_are_accepted(tolerances: dict[str, Any]) -> None:
    assert check({"profile": "p", "rows": _valid()["rows"]}, _valid(tolerances=tolerances)).ok


def test_a_document_without_sanity_or_tolerances_is_valid() -> None:
    validate_expected(_valid())  # no "sanity", no "tolerances": defaults
    validate_expected(_valid(about="text", sanity=[]))


@pytest.mark.parametrize(
    ("doc", "message"),
    [
        (
            {"extra": 1, "more": 2},
            "expected.json: missing key(s) 'profile', 'rows'; unknown key(s) 'extra', 'more' (a "
            "expected.json document has profile, rows, tolerances, sanity, about, versions)",
        ),
        (_valid(profile=""), "expected.json: 'profile' must be a profile name, got ''"),
        (
            _valid(tolerances={"rmse_mm": {"abs": -1.0}}),
            "expected.json: tolerances['rmse_mm']: 'abs' must be a finite number >= 0, got -1.0 "
            "(a negative or infinite tolerance changes what the gate lets through)",
        ),
        (
            _valid(tolerances={"rmse_mm": {"abs": 1.0, "slack": 2}}),
            "expected.json: tolerances['rmse_mm']: unknown key(s) 'slack' (a tolerance has rel, "
            "abs)",
        ),
        (
            _valid(tolerances={"nope": {"abs": 1.0}}),
            "expected.json: tolerances['nope']: no such value to compare; known: default, itae, "
            "other, overshoot_pct, relative_rms, return_mean, rmse_mm, tremor_reduction_pct, "
            "unstable_fraction",
        ),
        (
            _valid(sanity=[{"env": "E", "better": "", "worse": 3}]),
            "expected.json: sanity[0]: 'better', 'worse' must be non-empty strings",
        ),
        (
            _valid(sanity=[{"env": "E", "better": "a"}]),
            "expected.json: sanity[0]: missing key(s) 'worse' (a sanity rule has env, better, "
            "worse, dataset, by)",
        ),
        (_valid(tolerances=[]), "expected.json: 'tolerances' must be a JSON object"),
    ],
)
def test_validation_messages(doc: dict[str, Any], message: str) -> None:
    with pytest.raises(ConfigError) as info:
        validate_expected(doc)  # the default source name is expected.json
    assert str(info.value) == message


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        ({"rank": 0}, "'rank' must be an int >= 1, got 0"),
        ({"rank": True}, "'rank' must be an int >= 1, got True"),
        ({"rank": 1.0}, "'rank' must be an int >= 1, got 1.0"),
        ({"dataset": ""}, "'dataset' must be a string or null, got ''"),
        ({"dataset": 3}, "'dataset' must be a string or null, got 3"),
        ({"env": ""}, "'env' and 'agent' must be non-empty strings"),
        ({"seeds": [True]}, "'seeds' must be a non-empty list of distinct ints, got [True]"),
        ({"return_mean": "1"}, "'return_mean' must be a finite number, got '1'"),
        ({"metrics": []}, "'metrics' must be a JSON object, got []"),
        ({"metrics": {"x": True}}, "metric 'x' must be a finite number or null, got True"),
        (
            {"extra": 1, "seeds": _DEL},
            "missing key(s) 'seeds'; unknown key(s) 'extra' (a row has env, agent, dataset, "
            "seeds, return_mean, metrics, rank)",
        ),
    ],
)
def test_row_validation_messages(edit: dict[str, Any], message: str) -> None:
    row = {**_row("a", rmse_mm=None), **edit}
    row = {k: v for k, v in row.items() if v is not _DEL}
    with pytest.raises(ConfigError) as info:
        validate_expected({"profile": "p", "rows": [_row("b"), row]}, "x.json")
    assert str(info.value) == f"x.json: rows[1]: {message}"


def test_valid_ranks_and_datasets() -> None:
    validate_expected({"profile": "p", "rows": [{**_row("a", ds="s"), "rank": 1}]})


def test_load_expected_names_the_file(tmp_path: Any) -> None:
    missing = tmp_path / "none.json"
    with pytest.raises(ConfigError, match=r"none\.json: cannot read the expected scores \("):
        load_expected(missing)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"profile": "", "rows": [_row("a")]}), encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        load_expected(bad)
    assert str(info.value) == f"{bad}: 'profile' must be a profile name, got ''"
    good = tmp_path / "good.json"
    good.write_text(json.dumps({"profile": "p", "rows": [_row("é")]}), encoding="utf-8")
    assert load_expected(good)["rows"][0]["agent"] == "é"


def test_sanity_by_return_std_reads_the_row_not_its_metrics() -> None:
    rule = {"env": "E-v0", "better": "good", "worse": "ref", "by": "return_std"}
    rows = [
        {**_row("good", return_std=9.0), "return_std": 2.0},  # a same-named metric is ignored
        {**_row("ref"), "return_std": 1.0},
    ]
    assert sanity_failures(rows, [rule]) == []  # higher is "better" for an unknown value
    rows[0]["return_std"] = 0.5
    assert sanity_failures(rows, [rule])[0].endswith("got 0.5 vs 1.0")


def test_sanity_above_for_a_lower_is_better_metric_and_rank_ties() -> None:
    rule = {"env": "E-v0", "better": "@above", "worse": "ref", "by": "rmse_mm"}
    rows = [
        {**_row("x", rmse_mm=1.0), "rank": 1},
        {**_row("same", rmse_mm=2.0), "rank": 2},  # equal RMSE above: "no worse", fine
        {**_row("ref", rmse_mm=2.0), "rank": 3},
        {**_row("tied", rmse_mm=9.0), "rank": 3},  # the same rank as ref is not "above"
    ]
    assert sanity_failures(rows, [rule]) == []
    rows[1]["metrics"]["rmse_mm"] = 2.5
    out = sanity_failures(rows, [rule])
    assert out == [
        "E-v0: sanity order broken: 'same' (@above) must beat 'ref' on rmse_mm (lower is "
        "better), got 2.5 vs 2.0"
    ]
