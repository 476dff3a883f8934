"""The CI gate: compare a leaderboard run with the committed ``medrob_gym/leaderboard/expected.json``.

``expected.json`` holds the rows (without timings), the tolerances and the sanity orders::

    {"profile": "quick",
     "tolerances": {"default": {"rel": 0.05, "abs": 0.001}, "return_mean": {...}, ...},
     "sanity": [{"env": "MedRob/Tracking-v0", "dataset": "*", "better": "mulin",
                 "worse": "none", "by": "return_mean"}],
     "rows": [{"env", "agent", "dataset", "seeds", "return_mean", "metrics"}]}

A value may move by ``max(abs, rel * |expected|)``; the default is ``rel = 1e-6, abs = 0``.
The file also records ``"versions"``, the library versions of the run that wrote it (the
leaderboard's ``versions``); when a score fails on a run with other versions, the report names
the differences (the checkout's venv is installed from ``constraints.txt``, the recorded stack).
Its ``numpy_simd`` is NumPy's SIMD kernels (per CPU, chosen at import); a failing run on other
kernels gets a note saying how to select the recorded ones (``NPY_DISABLE_CPU_FEATURES``).
Every cell is a seeded, deterministic episode, so on the same library versions a score is
reproduced to the last bit; 1e-6 only absorbs the float round-off of summing the same numbers
in another order, far below any real change (a 1 % change of one metric of one row fails). No
metric needs more. The gate fails on

- any change of a score (return, a contract metric, the rank) beyond its tolerance, better or
  worse: run ``--update-expected`` and commit the new file with the change that caused it (the
  rows are written sorted, one per line, so the diff shows exactly the rows that changed),
- an expected row that is missing (or ran other seeds),
- a broken sanity order (e.g. ``mulin`` must have a higher return than ``none``; ``"@best"`` as
  ``better`` means the table's top-ranked row, and ``"@above"`` every row ranked above
  ``worse``: ``{"better": "@above", "worse": "passthrough", "by": "tremor_reduction_pct"}``
  says no Teleop row above ``passthrough`` passes more tremor).

The file itself cannot switch the gate off: :func:`validate_expected` checks it before any
comparison (finite numbers, non-negative finite tolerances, the required keys, no unknown or
duplicate entries), and a malformed file is a :class:`~medrob_gym.errors.ConfigError` (exit 2),
never a pass. (A NaN expected value used to compare as "not worse", an infinite tolerance
accepts anything.)

A new row passes with a note: run ``medrob leaderboard ... --check --update-expected`` and
commit the new expected.json.

A run of some of a table's agents (``--agents``) ranks them among themselves; the check and the
update rank them among the file's rows of the table's other agents instead
(:func:`partial_tables`), so a subset neither fails on its ranks nor writes subset ranks into
the file.
"""

from __future__ import annotations

import copy
import json
import math
from collections.abc import Callable, Collection, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from medrob_gym.errors import ConfigError
from medrob_gym.leaderboard.report import METRICS, table_ranks
from medrob_gym.numpy_kernels import NUMPY_KERNELS_OFF

__all__ = [
    "DEFAULT_SANITY",
    "DEFAULT_TOLERANCES",
    "GateResult",
    "check",
    "dumps_expected",
    "load_expected",
    "make_expected",
    "partial_tables",
    "sanity_failures",
    "validate_expected",
]

#: exact: deterministic cells reproduce bit for bit (module docstring)
DEFAULT_TOLERANCES: dict[str, dict[str, float]] = {"default": {"rel": 1e-6, "abs": 0.0}}

#: orders any sensible implementation satisfies; each compares two agents' rows
_TRACKING, _TELEOP, _PID = "MedRob/Tracking-v1", "MedRob/Teleop-v1", "MedRob/PIDTuning-v0"
DEFAULT_SANITY: list[dict[str, str]] = [
    # every Tracking dataset: the best predictor beats no prediction, which beats random
    {"env": _TRACKING, "dataset": "*", "better": "mulin", "worse": "none"},
    {"env": _TRACKING, "dataset": "*", "better": "@best", "worse": "none", "by": "rmse_mm"},
    {"env": _TRACKING, "dataset": "*", "better": "none", "worse": "random"},
    {"env": "MedRob/Correlation-v0", "dataset": "*", "better": "linear", "worse": "random"},
    {"env": _TELEOP, "dataset": "*", "better": "passthrough", "worse": "random"},
    {
        "env": _TELEOP,
        "dataset": "*",
        "better": "wflc",
        "worse": "passthrough",
        "by": "tremor_reduction_pct",
    },
    # no Teleop row ranked above passthrough passes more tremor than it
    {
        "env": _TELEOP,
        "dataset": "*",
        "better": "@above",
        "worse": "passthrough",
        "by": "tremor_reduction_pct",
    },
    {"env": _PID, "dataset": "*", "better": "ziegler-nichols", "worse": "random"},
    {"env": _PID, "dataset": "*", "better": "search", "worse": "ziegler-nichols", "by": "itae"},
    # the best tuner's ITAE is below Ziegler-Nichols's
    {"env": _PID, "dataset": "*", "better": "@best", "worse": "ziegler-nichols", "by": "itae"},
]

Scope = Callable[[str, str], bool]


# -- the schema of expected.json --------------------------------------------------------------

_TOP_KEYS = {
    "profile": True,
    "rows": True,
    "tolerances": False,
    "sanity": False,
    "about": False,
    "versions": False,
}
_ROW_KEYS = ("env", "agent", "dataset", "seeds", "return_mean", "metrics")
_OPTIONAL_ROW_KEYS = ("rank",)
_SANITY_KEYS = {"env": True, "better": True, "worse": True, "dataset": False, "by": False}


def _finite(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)


def _nonempty_str(x: Any) -> bool:
    return isinstance(x, str) and bool(x)


def _check_keys(where: str, obj: Any, keys: Mapping[str, bool], what: str) -> None:
    if not isinstance(obj, dict):
        raise ConfigError(f"{where}: must be a JSON object ({what}), got {obj!r:.60}")
    missing = [k for k, required in keys.items() if required and k not in obj]
    unknown = sorted(set(obj) - set(keys))
    problems = [f"missing key(s) {', '.join(map(repr, missing))}"] if missing else []
    problems += [f"unknown key(s) {', '.join(map(repr, unknown))}"] if unknown else []
    if problems:
        raise ConfigError(f"{where}: {'; '.join(problems)} (a {what} has {', '.join(keys)})")


def _check_row(where: str, row: Any) -> None:
    _check_keys(
        where,
        row,
        {**dict.fromkeys(_ROW_KEYS, True), **dict.fromkeys(_OPTIONAL_ROW_KEYS, False)},
        "row",
    )
    if "rank" in row and not (
        isinstance(row["rank"], int) and not isinstance(row["rank"], bool) and row["rank"] >= 1
    ):
        raise ConfigError(f"{where}: 'rank' must be an int >= 1, got {row['rank']!r}")
    if not (_nonempty_str(row["env"]) and _nonempty_str(row["agent"])):
        raise ConfigError(f"{where}: 'env' and 'agent' must be non-empty strings")
    if row["dataset"] is not None and not _nonempty_str(row["dataset"]):
        raise ConfigError(f"{where}: 'dataset' must be a string or null, got {row['dataset']!r}")
    seeds = row["seeds"]
    if not (
        isinstance(seeds, list)
        and seeds
        and all(isinstance(s, int) and not isinstance(s, bool) for s in seeds)
        and len(set(seeds)) == len(seeds)
    ):
        raise ConfigError(
            f"{where}: 'seeds' must be a non-empty list of distinct ints, got {seeds!r}"
        )
    if not _finite(row["return_mean"]):
        raise ConfigError(
            f"{where}: 'return_mean' must be a finite number, got {row['return_mean']!r}"
        )
    metrics = row["metrics"]
    if not isinstance(metrics, dict):
        raise ConfigError(f"{where}: 'metrics' must be a JSON object, got {metrics!r:.60}")
    for name, value in metrics.items():
        if value is not None and not _finite(value):
            raise ConfigError(
                f"{where}: metric {name!r} must be a finite number or null, got {value!r}"
            )


def validate_expected(doc: Any, source: str = "expected.json") -> None:
    """Raise :class:`ConfigError` unless ``doc`` is a well-formed expected.json document."""
    _check_keys(source, doc, _TOP_KEYS, "expected.json document")
    if not _nonempty_str(doc["profile"]):
        raise ConfigError(f"{source}: 'profile' must be a profile name, got {doc['profile']!r}")
    rows = doc["rows"]
    if not isinstance(rows, list) or not rows:
        raise ConfigError(
            f"{source}: 'rows' must be a non-empty list; write it with --update-expected"
        )
    seen: set[tuple[str, str, str | None]] = set()
    metric_names: set[str] = set()
    for i, row in enumerate(rows):
        _check_row(f"{source}: rows[{i}]", row)
        key = _key(row)
        if key in seen:
            raise ConfigError(f"{source}: rows[{i}]: {_name(key)} is listed twice")
        seen.add(key)
        metric_names |= set(row["metrics"])
    tolerances = doc.get("tolerances", {})
    if not isinstance(tolerances, dict):
        raise ConfigError(f"{source}: 'tolerances' must be a JSON object")
    names = {"default", "return_mean"} | set(METRICS) | metric_names
    for name, tol in tolerances.items():
        where = f"{source}: tolerances[{name!r}]"
        if name not in names:
            raise ConfigError(
                f"{where}: no such value to compare; known: {', '.join(sorted(names))}"
            )
        _check_keys(where, tol, {"rel": False, "abs": False}, "tolerance")
        for part, value in tol.items():
            if not (_finite(value) and value >= 0):
                raise ConfigError(
                    f"{where}: {part!r} must be a finite number >= 0, got {value!r} "
                    "(a negative or infinite tolerance changes what the gate lets through)"
                )
    versions = doc.get("versions", {})
    if not isinstance(versions, dict) or not all(
        _nonempty_str(k) and _nonempty_str(v) for k, v in versions.items()
    ):
        raise ConfigError(
            f"{source}: 'versions' must map package names to version strings, got {versions!r}"
        )
    sanity = doc.get("sanity", [])
    if not isinstance(sanity, list):
        raise ConfigError(f"{source}: 'sanity' must be a list of rules")
    for i, rule in enumerate(sanity):
        where = f"{source}: sanity[{i}]"
        _check_keys(where, rule, _SANITY_KEYS, "sanity rule")
        bad = [k for k, v in rule.items() if not _nonempty_str(v)]
        if bad:
            raise ConfigError(f"{where}: {', '.join(map(repr, bad))} must be non-empty strings")


def _no_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a JSON number")


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise ValueError(f"duplicate key {key!r} (JSON keeps the last silently)")
        out[key] = value
    return out


def load_expected(path: str | Path) -> dict[str, Any]:
    """Read and check an expected.json file (strict JSON: no NaN, no key twice)."""
    file = Path(path)
    try:
        text = file.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{file}: cannot read the expected scores ({exc})") from exc
    try:
        doc = json.loads(text, parse_constant=_no_constant, object_pairs_hook=_unique_keys)
    except ValueError as exc:
        raise ConfigError(f"{file}: not valid JSON ({exc})") from None
    validate_expected(doc, str(file))
    result: dict[str, Any] = doc
    return result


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


def partial_tables(
    run_rows: Sequence[Mapping[str, Any]], file_rows: Sequence[Mapping[str, Any]], scope: Scope
) -> dict[tuple[str, str | None], list[Mapping[str, Any]]]:
    """The (env, dataset) tables of ``file_rows`` that ``scope`` cuts (an ``--agents`` subset:
    some of their agents ran, some did not), each as the whole table to rank: this run's rows
    of it and the file's rows of the agents that did not run.

    A subset's own ranks are ranks within the subset (``--agents random`` alone ranks 1); its
    rows are ranked in these tables instead (:func:`~medrob_gym.leaderboard.report.table_ranks`),
    by the check and by ``--update-expected``.
    """
    tables: dict[tuple[str, str | None], list[Mapping[str, Any]]] = {}
    for r in file_rows:
        tables.setdefault((r["env"], r.get("dataset")), []).append(r)
    out: dict[tuple[str, str | None], list[Mapping[str, Any]]] = {}
    for (env, ds), rows in tables.items():
        outside = [r for r in rows if not scope(r["env"], r["agent"])]
        run = [r for r in run_rows if r["env"] == env and r.get("dataset") == ds]
        if not outside or not run:
            continue  # wholly run, or not run at all: nothing to merge
        have = {r["agent"] for r in run}
        out[env, ds] = [*run, *(r for r in outside if r["agent"] not in have)]
    return out


def _merged_ranks(
    tables: Mapping[tuple[str, str | None], Sequence[Mapping[str, Any]]],
) -> dict[tuple[str, str, str | None], int]:
    """(env, agent, dataset) -> rank of each row of ``tables`` (:func:`partial_tables`)."""
    ranks: dict[tuple[str, str, str | None], int] = {}
    for (env, _ds), rows in tables.items():
        for row, rank in zip(rows, table_ranks(env, rows), strict=True):
            ranks[_key(row)] = rank
    return ranks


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
    if not (_finite(exp) and _finite(cur)):  # NaN compares as "not worse" with anything
        res.failures.append(f"{where}: {name} expected {exp}, got {cur} (not a finite number)")
        return
    tol = _tol(tolerances, name, exp)
    higher = _direction(name)
    delta = cur - exp
    if abs(delta) > tol:
        how = (
            "changed"
            if higher is None
            else ("improved" if (delta > 0) == bool(higher) else "got worse")
        )
        res.failures.append(
            f"{where}: {name} {how}: expected {exp:.9g}, got {cur:.9g} (by {abs(delta):.3g} > "
            f"tolerance {tol:.3g}); if intended, run --update-expected and commit expected.json"
        )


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
            w = by_key.get((env, worse, ds))
            table = [r for r in rows if r["env"] == env and (r.get("dataset") or None) == ds]
            if better == "@best":
                top = min(table, key=lambda r: r.get("rank", 0), default=None)
                candidates = [] if top is None else [top]
            elif better == "@above":
                candidates = [
                    r
                    for r in table
                    if w is not None and r.get("rank", 0) < w.get("rank", 0) and r is not w
                ]
            else:
                b = by_key.get((env, better, ds))
                candidates = [] if b is None else [b]
            if w is None or not candidates:
                continue
            higher = _direction(by) is not False
            vw = _metric(w, by)
            for b in candidates:
                if b is w:
                    continue
                vb = _metric(b, by)
                ok = vb is not None and vw is not None and (vb > vw if higher else vb < vw)
                if better == "@above":  # "no worse than" the reference
                    ok = vb is not None and vw is not None and (vb >= vw if higher else vb <= vw)
                if not ok:
                    where = f"{env}{f' [{ds}]' if ds else ''}"
                    who = f"{b['agent']!r} ({better})" if better.startswith("@") else repr(better)
                    out.append(
                        f"{where}: sanity order broken: {who} must beat {worse!r} on {by} "
                        f"({'higher' if higher else 'lower'} is better), got {vb} vs {vw}"
                    )
    return out


def check(
    current: Mapping[str, Any],
    expected: Mapping[str, Any],
    scope: Scope = _all,
    *,
    source: str = "expected.json",
) -> GateResult:
    """Compare a ``leaderboard.json`` document with an ``expected.json`` document.

    ``expected`` is checked first (:func:`validate_expected`; ``source`` names it in errors).
    """
    res = GateResult()
    validate_expected(expected, source)
    if expected.get("profile") != current.get("profile"):
        res.failures.append(
            f"profile: expected.json is for profile {expected.get('profile')!r}, "
            f"this run is {current.get('profile')!r}"
        )
        return res
    tolerances = {**DEFAULT_TOLERANCES, **expected.get("tolerances", {})}
    cur_rows = {_key(r): r for r in current["rows"]}
    # an --agents subset: its rows ranked among the file's rows of the agents that did not run
    partial = partial_tables(current["rows"], expected["rows"], scope)
    merged_ranks = _merged_ranks(partial)
    for (env, ds), rows in partial.items():
        ran = sum(1 for r in rows if _key(r) in cur_rows)
        res.notes.append(
            f"{env}{f' [{ds}]' if ds else ''}: {ran} of the table's {len(rows)} agents ran "
            f"(--agents): their ranks are compared as ranks among {source}'s rows of the "
            "others, not among this run's rows only"
        )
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
        rank = merged_ranks.get(key, cur.get("rank"))
        if "rank" in exp and exp["rank"] != rank:
            among = (
                f" (among {source}'s rows of the agents that did not run)"
                if key in merged_ranks
                else ""
            )
            res.failures.append(
                f"{where}: rank changed: expected {exp['rank']}, got {rank}{among}; if "
                "intended, run --update-expected and commit expected.json"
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
    if res.failures:
        recorded = dict(expected.get("versions", {}))
        simd = recorded.pop("numpy_simd", None)
        differ = version_differences(recorded, current.get("versions", {}))
        if differ:
            res.notes.append(
                "expected.json was recorded with other library versions: "
                + ", ".join(differ)
                + "; a dependency release can move scores past the tolerance, so compare on the "
                "recorded stack (pip install -c constraints.txt, as make does)"
            )
        now = current.get("versions", {}).get("numpy_simd")
        if simd is not None and now != simd:
            res.notes.append(
                f"expected.json was recorded with NumPy's {simd} SIMD kernels, this run used "
                f"{now or 'kernels not recorded'}: they differ in the last bits, which can move "
                "a score past the tolerance; run with "
                f'NPY_DISABLE_CPU_FEATURES="{NUMPY_KERNELS_OFF}" set before Python starts '
                "(make and .ci/run export it; the medrob command sets it itself when it is "
                "unset, not when it is set to another value, the empty one included)"
            )
    return res


def version_differences(recorded: Mapping[str, str], current: Mapping[str, str]) -> list[str]:
    """``"name recorded -> current"`` for each package whose version differs (sorted)."""
    return [
        f"{name} {recorded[name]} -> {current.get(name, 'not recorded')}"
        for name in sorted(recorded)
        if current.get(name) != recorded[name]
    ]


def make_expected(
    current: Mapping[str, Any],
    previous: Mapping[str, Any] | None = None,
    scope: Scope = _all,
    profile_envs: Collection[str] | None = None,
) -> dict[str, Any]:
    """A new expected.json from ``current``; rows outside ``scope`` are kept from ``previous``,
    unless their env is no longer one of the profile's ``profile_envs`` (then they are dropped).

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
            **({"rank": r["rank"]} if "rank" in r else {}),
        }
        for r in current["rows"]
    ]

    if previous.get("profile") == current["profile"]:
        kept = [
            r for r in previous.get("rows", []) if profile_envs is None or r["env"] in profile_envs
        ]
        keep = [r for r in kept if not scope(r["env"], r["agent"])]
        have = {_key(r) for r in rows}
        # a table run in part (--agents): its rows, new and kept, ranked as one table
        ranks = _merged_ranks(partial_tables(rows, kept, scope))
        rows += [copy.deepcopy(r) for r in keep if _key(r) not in have]
        for r in rows:
            if _key(r) in ranks:
                r["rank"] = ranks[_key(r)]
    rows.sort(key=lambda r: (r["env"], r["dataset"] or "", r["agent"]))
    return {
        "profile": current["profile"],
        "about": (
            "Expected leaderboard rows for the CI gate (.ci/run). Refresh with: "
            "medrob leaderboard --profile quick --out results/leaderboard "
            "--check --update-expected"
        ),
        # copies: a caller editing the result must not edit the defaults
        "tolerances": copy.deepcopy(DEFAULT_TOLERANCES),
        "sanity": copy.deepcopy(previous.get("sanity", DEFAULT_SANITY)),
        "versions": dict(current.get("versions", {})),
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
