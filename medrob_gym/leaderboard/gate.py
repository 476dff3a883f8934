"""The CI gate: compare a leaderboard run with the committed ``medrob_gym/leaderboard/expected.json``.

``expected.json`` holds the rows (without timings), the tolerances and the sanity orders::

    {"profile": "quick",
     "tolerances": {"default": {"rel": 0.05, "abs": 0.001}, "return_mean": {...}, ...},
     "sanity": [{"env": "MedRob/Tracking-v0", "dataset": "*", "better": "mulin",
                 "worse": "none", "by": "return_mean"}],
     "rows": [{"env", "agent", "dataset", "seeds", "return_mean", "metrics"}]}

A value may move by ``max(abs, rel * |expected|)``. The gate fails on

- a score that got *worse* by more than its tolerance (return and ``tremor_reduction_pct``:
  higher is better; the other contract metrics: lower is better; any other metric: a change
  either way),
- an expected row that is missing (or ran other seeds),
- a broken sanity order (e.g. ``mulin`` must have a higher return than ``none``).

An improvement beyond the tolerance, or a new row, passes with a note: run
``medrob leaderboard ... --check --update-expected`` and commit the
new expected.json with the change that caused it.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from medrob_gym.errors import ConfigError
from medrob_gym.leaderboard.report import METRICS

__all__ = [
    "DEFAULT_SANITY",
    "DEFAULT_TOLERANCES",
    "GateResult",
    "check",
    "dumps_expected",
    "make_expected",
    "sanity_failures",
]

DEFAULT_TOLERANCES: dict[str, dict[str, float]] = {
    "default": {"rel": 0.05, "abs": 1e-3},
    "return_mean": {"rel": 0.05, "abs": 0.5},
    "rmse_mm": {"rel": 0.05, "abs": 0.02},
    "relative_rms": {"rel": 0.05, "abs": 0.01},
    "tremor_reduction_pct": {"rel": 0.05, "abs": 2.0},
    "itae": {"rel": 0.1, "abs": 1e-3},
    "overshoot_pct": {"rel": 0.1, "abs": 2.0},
    "unstable_fraction": {"rel": 0.0, "abs": 0.05},
}

#: orders any sensible implementation satisfies; each compares two agents' rows
DEFAULT_SANITY: list[dict[str, str]] = [
    {"env": "MedRob/Tracking-v0", "dataset": "*", "better": "mulin", "worse": "none"},
    {"env": "MedRob/Tracking-v0", "dataset": "*", "better": "none", "worse": "random"},
    {"env": "MedRob/Correlation-v0", "dataset": "*", "better": "linear", "worse": "random"},
    {"env": "MedRob/Teleop-v0", "dataset": "*", "better": "passthrough", "worse": "random"},
    {
        "env": "MedRob/Teleop-v0",
        "dataset": "*",
        "better": "wflc",
        "worse": "passthrough",
        "by": "tremor_reduction_pct",
    },
    {"env": "MedRob/PIDTuning-v0", "dataset": "*", "better": "ziegler-nichols", "worse": "random"},
    {
        "env": "MedRob/PIDTuning-v0",
        "dataset": "*",
        "better": "search",
        "worse": "ziegler-nichols",
        "by": "itae",
    },
]

Scope = Callable[[str, str], bool]


def _all(env: str, agent: str) -> bool:
    return True


@dataclass
class GateResult:
    """What the gate found; ``ok`` is False when anything failed."""

    failures: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    checked: int = 0

    @property
    def ok(self) -> bool:
        return not self.failures

    def report(self) -> str:
        lines = [f"leaderboard gate: {self.checked} expected rows checked"]
        lines += [f"  FAIL  {f}" for f in self.failures]
        lines += [f"  note  {n}" for n in self.notes]
        if self.failures:
            lines.append(
                "  -> if the change is intended, rerun with --update-expected and commit "
                "medrob_gym/leaderboard/expected.json with it"
            )
        elif any("improved" in n or "new row" in n for n in self.notes):
            lines.append("  -> improvements/new rows: consider --update-expected")
        lines.append("leaderboard gate: " + ("PASSED" if self.ok else "FAILED"))
        return "\n".join(lines)


def _key(row: Mapping[str, Any]) -> tuple[str, str, str | None]:
    return (row["env"], row["agent"], row.get("dataset"))


def _name(key: tuple[str, str, str | None]) -> str:
    env, agent, ds = key
    return f"{env}{f' [{ds}]' if ds else ''} {agent}"


def _tol(tolerances: Mapping[str, Mapping[str, float]], name: str, expected: float) -> float:
    t = tolerances.get(name) or tolerances.get("default") or DEFAULT_TOLERANCES["default"]
    return max(float(t.get("abs", 0.0)), float(t.get("rel", 0.0)) * abs(expected))


def _direction(name: str) -> bool | None:
    """True: higher is better, False: lower is better, None: unknown (two-sided)."""
    if name == "return_mean":
        return True
    return METRICS[name][1] if name in METRICS else None


def _compare_value(
    res: GateResult,
    where: str,
    name: str,
    exp: float | None,
    cur: float | None,
    tolerances: Mapping[str, Mapping[str, float]],
) -> None:
    if exp is None or cur is None:
        if exp != cur:
            res.failures.append(f"{where}: {name} expected {exp}, got {cur}")
        return
    tol = _tol(tolerances, name, exp)
    higher = _direction(name)
    delta = cur - exp
    worse = -delta if higher else delta if higher is False else abs(delta)
    if worse > tol:
        res.failures.append(
            f"{where}: {name} {'changed' if higher is None else 'got worse'}: "
            f"expected {exp:.6g}, got {cur:.6g} (by {abs(delta):.3g} > tolerance {tol:.3g})"
        )
    elif higher is not None and -worse > tol:
        res.notes.append(f"{where}: {name} improved: {exp:.6g} -> {cur:.6g}")


def _metric(row: Mapping[str, Any], by: str) -> float | None:
    if by in ("return_mean", "return_std"):
        value: float | None = row[by]
        return value
    return row["metrics"].get(by)


def sanity_failures(
    rows: Sequence[Mapping[str, Any]], sanity: Sequence[Mapping[str, str]], scope: Scope = _all
) -> list[str]:
    """The sanity orders that ``rows`` break (a rule whose rows are absent is skipped)."""
    by_key = {_key(r): r for r in rows}
    out: list[str] = []
    for rule in sanity:
        env, better, worse = rule["env"], rule["better"], rule["worse"]
        by = rule.get("by", "return_mean")
        if not (scope(env, better) and scope(env, worse)):
            continue
        datasets = sorted(
            {r.get("dataset") or "" for r in rows if r["env"] == env}
            if rule.get("dataset", "*") == "*"
            else {rule["dataset"]}
        )
        for ds_label in datasets:
            ds = ds_label or None
            b, w = by_key.get((env, better, ds)), by_key.get((env, worse, ds))
            if b is None or w is None:
                continue
            vb, vw = _metric(b, by), _metric(w, by)
            higher = _direction(by) is not False
            ok = vb is not None and vw is not None and (vb > vw if higher else vb < vw)
            if not ok:
                where = f"{env}{f' [{ds}]' if ds else ''}"
                out.append(
                    f"{where}: sanity order broken: {better!r} must beat {worse!r} on {by} "
                    f"({'higher' if higher else 'lower'} is better), got {vb} vs {vw}"
                )
    return out


def check(
    current: Mapping[str, Any], expected: Mapping[str, Any], scope: Scope = _all
) -> GateResult:
    """Compare a ``leaderboard.json`` document with an ``expected.json`` document."""
    res = GateResult()
    if "rows" not in expected:
        raise ConfigError("expected.json: no 'rows'; write it with --update-expected")
    if expected.get("profile") != current.get("profile"):
        res.failures.append(
            f"profile: expected.json is for profile {expected.get('profile')!r}, "
            f"this run is {current.get('profile')!r}"
        )
        return res
    tolerances = {**DEFAULT_TOLERANCES, **expected.get("tolerances", {})}
    cur_rows = {_key(r): r for r in current["rows"]}
    for exp in expected["rows"]:
        key = _key(exp)
        if not scope(key[0], key[1]):
            continue
        res.checked += 1
        where = _name(key)
        cur = cur_rows.get(key)
        if cur is None:
            res.failures.append(f"{where}: missing row (expected return {exp['return_mean']})")
            continue
        if list(cur["seeds"]) != list(exp["seeds"]):
            res.failures.append(f"{where}: seeds {cur['seeds']} != expected {exp['seeds']}")
            continue
        _compare_value(
            res, where, "return_mean", exp["return_mean"], cur["return_mean"], tolerances
        )
        for name, value in sorted(exp["metrics"].items()):
            if name not in cur["metrics"]:
                res.failures.append(f"{where}: metric {name} missing")
                continue
            _compare_value(res, where, name, value, cur["metrics"][name], tolerances)
    expected_keys = {_key(r) for r in expected["rows"]}
    for key in cur_rows:
        if key not in expected_keys:
            res.notes.append(f"{_name(key)}: new row (not in expected.json)")
    res.failures += sanity_failures(
        list(current["rows"]), expected.get("sanity", DEFAULT_SANITY), scope
    )
    return res


def make_expected(
    current: Mapping[str, Any], previous: Mapping[str, Any] | None = None, scope: Scope = _all
) -> dict[str, Any]:
    """A new expected.json from ``current``; rows outside ``scope`` are kept from ``previous``.

    Tolerances and sanity orders are kept from ``previous`` (defaults otherwise).
    """
    previous = previous or {}
    # the gate guards the return and the contract metrics (METRICS); other keys stay out
    rows = [
        {
            "env": r["env"],
            "agent": r["agent"],
            "dataset": r["dataset"],
            "seeds": list(r["seeds"]),
            "return_mean": r["return_mean"],
            "metrics": {k: v for k, v in r["metrics"].items() if k in METRICS},
        }
        for r in current["rows"]
    ]

    if previous.get("profile") == current["profile"]:
        keep = [r for r in previous.get("rows", []) if not scope(r["env"], r["agent"])]
        have = {_key(r) for r in rows}
        rows += [r for r in keep if _key(r) not in have]
    return {
        "profile": current["profile"],
        "about": (
            "Expected leaderboard rows for the CI gate (.ci/run). Refresh with: "
            "medrob leaderboard --profile quick --out results/leaderboard "
            "--check --update-expected"
        ),
        "tolerances": previous.get("tolerances", DEFAULT_TOLERANCES),
        "sanity": previous.get("sanity", DEFAULT_SANITY),
        "rows": rows,
    }


def dumps_expected(doc: Mapping[str, Any]) -> str:
    """``expected.json`` text: sorted keys, one row / sanity rule per line (readable diffs)."""

    def line(obj: Any) -> str:
        return json.dumps(obj, sort_keys=True, allow_nan=False)

    parts = []
    for key in sorted(doc):
        value = doc[key]
        if key in ("rows", "sanity") and isinstance(value, list):
            body = ",\n".join(f"    {line(v)}" for v in value)
            parts.append(f'  "{key}": [\n{body}\n  ]' if value else f'  "{key}": []')
        else:
            parts.append(f'  "{key}": {line(value)}')
    return "{\n" + ",\n".join(parts) + "\n}\n"
