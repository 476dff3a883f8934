"""The CI gate: its tolerance floors, directions, and an expected.json that cannot switch it off.

Pure functions on small hand-made documents (no leaderboard run). The tolerances are written
here as literals, not read from ``DEFAULT_TOLERANCES``: a test must fail when a constant of the
gate (or of the committed expected.json) changes, which a test that reads the constant cannot.
"""

from __future__ import annotations

import copy
import json
import math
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

#: value -> (rel, abs, True: higher is better / False: lower / None: two-sided); "other" is a
#: metric without an entry of its own (the "default" tolerance, two-sided)
PINNED: dict[str, tuple[float, float, bool | None]] = {
    "return_mean": (0.05, 0.5, True),
    "rmse_mm": (0.05, 0.02, False),
    "relative_rms": (0.05, 0.01, False),
    "tremor_reduction_pct": (0.05, 2.0, True),
    "itae": (0.1, 1e-3, False),
    "overshoot_pct": (0.1, 2.0, False),
    "unstable_fraction": (0.0, 0.05, False),
    "other": (0.05, 1e-3, None),
}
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
def test_the_absolute_floor_is_pinned(name: str, tolerances: Any) -> None:
    """At an expected value of 0 the tolerance is the floor: 0.9 x floor passes, 1.1 x fails
    (in the worse direction). Catches a changed floor, rel and abs swapped, min for max."""
    _, floor, higher = PINNED[name]
    worse = -1.0 if higher else 1.0
    assert _gate(name, 0.0, worse * 0.9 * floor, tolerances).ok
    res = _gate(name, 0.0, worse * 1.1 * floor, tolerances)
    assert not res.ok and name in res.failures[0]


@pytest.mark.parametrize("tolerances", SOURCES)
@pytest.mark.parametrize("name", sorted(PINNED))
def test_the_relative_tolerance_is_pinned(name: str, tolerances: Any) -> None:
    """Far above the floor the tolerance is rel x |expected|. Catches a changed rel, |expected|
    taken with its sign (a negative return made the tolerance negative)."""
    rel, floor, higher = PINNED[name]
    worse = -1.0 if higher else 1.0
    for expected in (1000.0, -1000.0):
        tol = max(floor, rel * abs(expected))
        assert _gate(name, expected, expected + worse * 0.9 * tol, tolerances).ok
        assert not _gate(name, expected, expected + worse * 1.1 * tol, tolerances).ok


@pytest.mark.parametrize("name", sorted(PINNED))
def test_direction_an_improvement_passes_with_a_note(name: str) -> None:
    """Catches a flipped direction (a better score failing the gate, a worse one passing)."""
    rel, floor, higher = PINNED[name]
    res = _gate(name, 10.0, 10.0 + (1.0 if higher else -1.0) * 10 * max(floor, rel * 10.0), None)
    if higher is None:  # an unknown metric: a change either way fails
        assert not res.ok and "changed" in res.failures[0]
    else:
        assert res.ok and any("improved" in n for n in res.notes), res.report()


def test_the_defaults_are_what_the_committed_file_says() -> None:
    """The gate's defaults and the committed file's tolerances must not drift apart."""
    assert DEFAULT_TOLERANCES == _committed_tolerances()
    assert set(DEFAULT_TOLERANCES) == set(PINNED) - {"other"} | {"default"}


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
        (_set("tolerances/rmse_mm/abs", math.inf), r"tolerances\['rmse_mm'\]: 'abs' must be"),
        (_set("tolerances/default/rel", -math.inf), r"'rel' must be a finite number >= 0"),
        (_set("tolerances/return_mean/abs", -1.0), r"'abs' must be a finite number >= 0"),
        (_set("tolerances/return_mean/abs", "0.5"), r"'abs' must be a finite number >= 0"),
        (_set("tolerances/return_mean/slack", 1.0), r"unknown key\(s\) 'slack'"),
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
