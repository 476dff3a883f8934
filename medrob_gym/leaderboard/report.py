"""From cell results to the leaderboard: rows, ``leaderboard.json``, ``leaderboard.md``, plots.

A row aggregates the episodes (seeds) of one (env, agent, dataset): the mean and the sample
standard deviation (ddof=1) of the episodic return, the mean of each physical metric and its 95 %
bootstrap interval over the episodes, and the agent's µs per step (time inside ``agent.act`` /
steps, over all episodes). Rows are ranked within their (env, dataset) table by the env's
primary metric (:data:`PRIMARY_METRICS`, lower is better; :func:`_rank_last` for unstable PID
loops and tremor amplifiers), and ``tied_with_best`` marks the rows a paired test cannot
separate from the top row (:mod:`medrob_gym.leaderboard.stats`). Numbers are rounded to 9
significant digits (well above the CI gate's 1e-6 relative tolerance); rows are ordered env
(profile order), dataset, rank, then agent name, so the same run gives byte-identical JSON.
``us_per_step`` is the only timing field; :func:`strip_timing` removes it for comparisons.
"""

from __future__ import annotations

import platform
import re
from collections.abc import Iterable, Mapping, Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from medrob_gym.io import atomic_path, atomic_write_json, atomic_write_text
from medrob_gym.leaderboard.columns import METRICS, fmt
from medrob_gym.leaderboard.grid import Cell
from medrob_gym.numpy_kernels import NUMPY_KERNELS_OFF, numpy_simd

__all__ = [
    "METRICS",
    "NUMPY_KERNELS_OFF",
    "aggregate_rows",
    "check_readme",
    "numpy_simd",
    "prune_stale_outputs",
    "render_markdown",
    "render_readme_table",
    "strip_timing",
    "table_ranks",
    "update_readme",
    "versions",
    "write_outputs",
]

README_BEGIN = "<!-- leaderboard:begin -->"
README_END = "<!-- leaderboard:end -->"

#: the distributions whose versions a leaderboard run records (the ones that compute its numbers:
#: the envs, the SVR and Kalman baselines, the numba PID simulator, the RL policies)
_VERSION_OF = (
    "medrob_gym",
    "gymnasium",
    "numpy",
    "scipy",
    "mujoco",
    "scikit-learn",
    "filterpy",
    "numba",
    "stable_baselines3",
    "sb3_contrib",
    "torch",
)


def _sig(x: float | None, digits: int = 9) -> float | None:
    if x is None:
        return None
    return float(f"{x:.{digits}g}")


def versions() -> dict[str, str]:
    """Python, the versions of the packages that produce the numbers and NumPy's SIMD kernels
    (``numpy_simd``: :func:`numpy_simd`)."""
    out = {"python": platform.python_version()}
    for dist in _VERSION_OF:
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = "not installed"
    out["numpy_simd"] = numpy_simd()
    return out


#: env name (the id without its version) -> its primary metric (lower is better); the rows of
#: a table are ranked by it (see :func:`_rank_last` for the rows that rank after all others)
PRIMARY_METRICS: dict[str, str] = {
    "MedRob/Tracking": "rmse_mm",
    "MedRob/Correlation": "rmse_mm",
    "MedRob/Teleop": "rmse_mm",
    "MedRob/PIDTuning": "itae",
}
#: the Teleop row every tremor-amplifying row ranks after
TELEOP_REFERENCE = "passthrough"


def primary_metric(env_id: str) -> str | None:
    """The primary metric of ``env_id`` (None for an env that declares none: ranked by return)."""
    return PRIMARY_METRICS.get(env_id.rsplit("-v", 1)[0])


def _rank_last(env_id: str, rows: Sequence[Mapping[str, Any]]) -> list[bool]:
    """Which rows of one table rank after every other row, whatever their primary metric.

    PIDTuning: a row with an unstable closed loop in any episode (``unstable_fraction > 0``).
    Teleop: a row that passes more tremor than no filtering at all (``tremor_reduction_pct``
    below ``passthrough``'s), so a tremor amplifier can never rank above ``passthrough``.
    """
    name = env_id.rsplit("-v", 1)[0]
    if name == "MedRob/PIDTuning":
        return [bool((r["metrics"].get("unstable_fraction") or 0.0) > 0.0) for r in rows]
    if name == "MedRob/Teleop":
        ref = next((r for r in rows if r["agent"] == TELEOP_REFERENCE), None)
        floor = None if ref is None else ref["metrics"].get("tremor_reduction_pct")
        if floor is None:
            return [False] * len(rows)
        return [bool((r["metrics"].get("tremor_reduction_pct") or -np.inf) < floor) for r in rows]
    return [False] * len(rows)


def _primary_mean(env_id: str, row: Mapping[str, Any]) -> float:
    """What a row is ranked by, lower is better: the mean of the env's primary metric, or
    (no primary metric, a plugin env; or no value) minus the mean return."""
    metric = primary_metric(env_id)
    value = row["metrics"].get(metric) if metric else None
    return float(value) if value is not None else -float(row["return_mean"] or 0.0)


def table_ranks(env_id: str, rows: Sequence[Mapping[str, Any]]) -> list[int]:
    """The ``rank`` of each of ``rows`` (one (env, dataset) table, in their order), computed
    from the rows' means as :func:`aggregate_rows` ranks them (the primary metric,
    :func:`_rank_last`, competition ranking, ties broken by name).

    The gate uses it to rank a subset's rows (``--agents``) among the other rows of their table
    in expected.json, so a subset is not ranked among itself only.
    """
    from medrob_gym.leaderboard.stats import rank_rows

    table = [
        {"agent": r["agent"], "primary_mean": _primary_mean(env_id, r), "_i": i}
        for i, r in enumerate(rows)
    ]
    # per-episode values are only used by the tie test: equal dummies skip it (p = 1)
    ranked = rank_rows(table, [[0.0]] * len(table), rank_last=_rank_last(env_id, rows))
    ranks = [0] * len(rows)
    for r in ranked:
        ranks[r["_i"]] = int(r["rank"])
    return ranks


def aggregate_rows(
    results: Mapping[Cell, Mapping[str, Any]], cells: Sequence[Cell]
) -> list[dict[str, Any]]:
    """One row per (env, agent, dataset), ordered as ``cells`` (env, dataset), then by rank.

    Each row: the mean and sample std of the return over its episodes, the mean of each metric,
    ``metrics_ci95`` (bootstrap interval of each metric's mean over the episodes), the env's
    ``primary_metric``, ``rank`` and ``tied_with_best`` within its (env, dataset) table
    (:mod:`medrob_gym.leaderboard.stats`), ``split``, ``episodes`` and ``us_per_step``.
    """
    from medrob_gym.leaderboard.stats import bootstrap_ci, rank_rows

    groups: dict[tuple[str, str, str | None], list[tuple[Cell, Mapping[str, Any]]]] = {}
    for cell, res in results.items():
        groups.setdefault(cell.row_key, []).append((cell, res))
    rows: list[dict[str, Any]] = []
    per_episode: dict[tuple[str, str, str | None], dict[str, list[float]]] = {}
    for (env, agent, dataset), members in groups.items():
        members.sort(key=lambda m: m[0].seed)
        returns = np.array([float(m[1]["return"]) for m in members])
        keys = sorted({k for _, r in members for k in r["metrics"]})
        metrics: dict[str, float | None] = {}
        ci: dict[str, list[float | None]] = {}
        values: dict[str, list[float]] = {}
        for k in keys:
            vals = [r["metrics"].get(k) for _, r in members]
            finite = [float(v) for v in vals if v is not None and np.isfinite(v)]
            metrics[k] = _sig(float(np.mean(finite))) if finite else None
            if finite:
                low, high = bootstrap_ci(finite)
                ci[k] = [_sig(low), _sig(high)]
            values[k] = [np.nan if v is None else float(v) for v in vals]
        values["return"] = [float(x) for x in returns]
        per_episode[env, agent, dataset] = values
        steps = sum(int(r["steps"]) for _, r in members)
        act_s = sum(float(r["act_s"]) for _, r in members)
        split = members[0][0].env_kwargs.get("split")
        rows.append(
            {
                "env": env,
                "agent": agent,
                "dataset": dataset,
                "split": split,
                "seeds": [m[0].seed for m in members],
                "episodes": len(members),
                "return_mean": _sig(float(returns.mean())),
                "return_std": _sig(float(returns.std(ddof=1)) if len(returns) > 1 else 0.0),
                "primary_metric": primary_metric(env),
                "metrics": metrics,
                "metrics_ci95": ci,
                "us_per_step": _sig(act_s / max(steps, 1) * 1e6, 3),
            }
        )
    order = {e: i for i, e in enumerate(dict.fromkeys(c.env_id for c in cells))}
    ds_order = {k: i for i, k in enumerate(dict.fromkeys((c.env_id, c.dataset) for c in cells))}
    out: list[dict[str, Any]] = []
    for env, ds in sorted({(r["env"], r["dataset"]) for r in rows}, key=lambda k: ds_order[k]):
        table = [r for r in rows if r["env"] == env and r["dataset"] == ds]
        metric = primary_metric(env)
        for r in table:
            r["primary_mean"] = _primary_mean(env, r)
        key = metric if metric else "return"
        sign = 1.0 if metric else -1.0
        paired = [
            [sign * v for v in per_episode[r["env"], r["agent"], r["dataset"]].get(key, [])]
            for r in table
        ]
        ranked = rank_rows(table, paired, rank_last=_rank_last(env, table))
        for r in ranked:
            r.pop("primary_mean")
        out += ranked
    out.sort(
        key=lambda r: (order[r["env"]], ds_order[r["env"], r["dataset"]], r["rank"], r["agent"])
    )
    return out


#: the version of the evaluation protocol (what is scored, how rows are ranked and compared):
#: 2 = benchmark v1 (test split, fixed test episodes, whole test recordings)
PROTOCOL_VERSION = 2


def protocol_of(profile: str, cells: Sequence[Cell]) -> dict[str, Any]:
    """The ``"protocol"`` block of ``leaderboard.json``: what was scored and how it was ranked."""
    envs: dict[str, dict[str, Any]] = {}
    for c in cells:
        e = envs.setdefault(c.env_id, {"primary_metric": primary_metric(c.env_id), "datasets": {}})
        kwargs = c.env_kwargs
        d = e["datasets"].setdefault(
            c.dataset or "-",
            {
                "split": kwargs.get("split"),
                "episodes": "whole traces, once each" if c.options else "seeded episodes",
                "seeds": [],
                "env_kwargs": {k: v for k, v in kwargs.items() if k != "dataset"},
            },
        )
        if c.seed not in d["seeds"]:
            d["seeds"].append(c.seed)
    for e in envs.values():
        for d in e["datasets"].values():
            d["seeds"].sort()
            d["n_episodes"] = len(d["seeds"])
    return {
        "version": PROTOCOL_VERSION,
        "profile": profile,
        "splits": "train/test (medrob_gym.signals.splits): learned agents (RL, the gru weights) "
        "learn on 'train' only; every row is scored on 'test' (a --data folder: its own files)",
        "envs": envs,
        "ranking": "by the env's primary metric (lower is better), mean over the episodes; "
        "unstable PID loops and Teleop rows passing more tremor than passthrough rank last",
        "intervals": "95 % BCa bootstrap interval of each metric's mean over the episodes "
        "(scipy.stats.bootstrap, 2000 resamples, seed 0)",
        "ties": "tied_with_best: two-sided Wilcoxon signed-rank test of the primary metric "
        "against the top row on the same episodes, p >= 0.05",
    }


def strip_timing(rows: Iterable[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """The rows without their timing field (what must be identical between two runs)."""
    return [{k: v for k, v in row.items() if k != "us_per_step"} for row in rows]


def _episodes_line(row: Mapping[str, Any]) -> str:
    """What a table's rows were scored on, e.g. "dataset `extmarker`, split `test`: 6
    recordings, each whole once (episodes 0-5)"."""
    from medrob_gym.leaderboard.stats import few_episodes_note  # scipy: imported on use

    ds, split, seeds = row["dataset"], row.get("split"), list(row["seeds"])
    consecutive = seeds == list(range(seeds[0], seeds[0] + len(seeds)))
    span = f"{seeds[0]}–{seeds[-1]}" if consecutive else ", ".join(map(str, seeds))
    head = ", ".join(p for p in (ds and f"dataset `{ds}`", split and f"split `{split}`") if p)
    n = len(seeds)
    if ds is not None and ds != "synthetic":
        what = (
            f"{n} recordings, each whole once (episodes {span})"
            if n != 1
            else f"1 recording, whole, once (episode {seeds[0]})"
        )
    else:
        what = f"{n} episodes (seeds {span})" if n != 1 else f"1 episode (seed {seeds[0]})"
    note = few_episodes_note(n)
    if note is not None:
        what += f" — {note}"
    return f"{head}: {what}" if head else what


def _tables(rows: Sequence[Mapping[str, Any]], *, timing: bool, level: str) -> list[str]:
    """Markdown: a heading per env, one table per dataset, best first."""
    lines: list[str] = []
    envs = list(dict.fromkeys(r["env"] for r in rows))
    for env in envs:
        env_rows = [r for r in rows if r["env"] == env]
        lines += [f"{level} {env}", ""]
        datasets = list(dict.fromkeys(r["dataset"] for r in env_rows))
        # the contract metrics (all metrics stay in the JSON); an env with none: all of them
        present = {k for r in env_rows for k in r["metrics"]}
        keys = [k for k in METRICS if k in present] or sorted(present)
        for ds in datasets:
            sub = [r for r in env_rows if r["dataset"] == ds]
            lines += [_episodes_line(sub[0]), ""]
            primary = sub[0].get("primary_metric")
            others = [k for k in keys if k != primary]
            head = ["#", "agent"]
            if primary:
                head.append(f"{METRICS.get(primary, (primary, False))[0]} ↓ [95 % CI]")
            head.append("return (mean ± std)")
            for k in others:
                title, higher = METRICS.get(k, (k, False))
                head.append(f"{title} {'↑' if higher else '↓'}" if k in METRICS else k)
            if timing:
                head.append("µs/step")
            lines.append("| " + " | ".join(head) + " |")
            lines.append("|" + "|".join(["---:", ":---"] + ["---:"] * (len(head) - 2)) + "|")
            for i, r in enumerate(sub, 1):
                rank = r.get("rank", i)
                tie = " ≈" if r.get("tied_with_best") and rank != 1 else ""
                cells = [f"{rank}{tie}", f"`{r['agent']}`"]
                if primary:
                    ci = (r.get("metrics_ci95") or {}).get(primary)
                    interval = f" [{fmt(ci[0])}, {fmt(ci[1])}]" if ci else ""
                    cells.append(f"{fmt(r['metrics'].get(primary))}{interval}")
                cells.append(f"{fmt(r['return_mean'])} ± {fmt(r['return_std'])}")
                cells += [fmt(r["metrics"].get(k)) for k in others]
                if timing:
                    cells.append(fmt(r["us_per_step"]))
                lines.append("| " + " | ".join(cells) + " |")
            lines.append("")
    return lines


def render_markdown(
    profile: str, rows: Sequence[Mapping[str, Any]], vers: Mapping[str, str], plots: Sequence[str]
) -> str:
    """The text of ``leaderboard.md``."""
    lines = [
        f"# medrob_gym leaderboard (profile `{profile}`)",
        "",
        "Each row: one agent on one env (and dataset), scored on the test split: the same "
        "seeded test episodes for every agent, or every test recording whole, once. Rows are "
        "ranked by the env's primary metric (lower is better; its mean over the episodes with a "
        "95 % bootstrap interval); ≈ marks a row that a paired Wilcoxon test on the same "
        "episodes cannot separate from the top row (p ≥ 0.05). Unstable PID loops, and Teleop "
        "rows that pass more tremor than `passthrough`, rank last. Return = the episode's summed "
        "reward (higher is better; ± std over the episodes); the other metrics are means (↓ "
        "lower is better, ↑ higher is better); µs/step is the time inside `agent.act` only.",
        "",
        "Versions: " + ", ".join(f"{k} {v}" for k, v in vers.items()),
        "",
    ]
    lines += _tables(rows, timing=True, level="##")
    if plots:
        lines += ["## Plots", ""] + [f"![{Path(p).stem}]({p})" for p in plots] + [""]
    return "\n".join(lines)


def render_readme_table(profile: str, rows: Sequence[Mapping[str, Any]]) -> str:
    """The README's leaderboard block (without timings: they depend on the machine)."""
    intro = (
        f"Profile `{profile}` (`make leaderboard`), scored on the test split only (learned "
        "agents saw only the train split; classical baselines keep their 0.1 defaults). Ranked "
        "by each env's primary metric (lower is better, mean over the episodes [95 % "
        "bootstrap interval]); ≈: statistically tied with "
        "the top row (paired Wilcoxon test, p ≥ 0.05); unstable PID loops and Teleop rows that "
        "pass more tremor than `passthrough` rank last. Return = summed reward, ± std over "
        "episodes. Full table with timings, plots and the web page: `results/leaderboard/`."
    )
    return "\n".join([intro, "", *_tables(rows, timing=False, level="####")]).rstrip() + "\n"


_README_BLOCK = re.compile(re.escape(README_BEGIN) + r".*?" + re.escape(README_END), re.S)


def check_readme(readme: str | Path) -> str:
    """The README's text, checked to hold the leaderboard markers (call it before a long run)."""
    from medrob_gym.errors import InvalidArgumentError

    path = Path(readme)
    if not path.is_file():
        raise InvalidArgumentError(f"--readme: no file {readme}")
    text = path.read_text(encoding="utf-8")
    if not _README_BLOCK.search(text):
        raise InvalidArgumentError(
            f"--readme: {readme} has no {README_BEGIN} ... {README_END} markers; add them where "
            "the table should go"
        )
    return text


def update_readme(readme: str | Path, profile: str, rows: Sequence[Mapping[str, Any]]) -> None:
    """Replace the text between the README's leaderboard markers by the current table."""
    text = check_readme(readme)
    block = f"{README_BEGIN}\n{render_readme_table(profile, rows)}{README_END}"
    atomic_write_text(readme, _README_BLOCK.sub(lambda _m: block, text, count=1))


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "-", text).strip("-").lower()


#: bar colours by agent kind (medrob_gym.baselines.registry.AgentSpec.kind)
_KIND_COLOURS = {"classical": "tab:blue", "rl": "tab:orange", "reference": "tab:gray"}


def _agent_kinds(env: str) -> dict[str, str]:
    from medrob_gym.baselines.registry import agents_for

    try:
        return {name: spec.kind for name, spec in agents_for(env).items()}
    except Exception:  # an env unknown to the registry (a plugin's): default colours
        return {}


def _plot_bars(env: str, rows: Sequence[Mapping[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    kinds = _agent_kinds(env)
    datasets = list(dict.fromkeys(r["dataset"] for r in rows))
    fig, axes = plt.subplots(
        1, len(datasets), figsize=(5.5 * len(datasets), 0.45 * max(len(rows), 6) + 1.5)
    )
    axes = np.atleast_1d(axes)
    for ax, ds in zip(axes, datasets, strict=True):
        sub = [r for r in rows if r["dataset"] == ds][::-1]  # best at the top
        y = np.arange(len(sub))
        means = np.array([r["return_mean"] for r in sub])
        nonzero = np.abs(means[means != 0])
        wide = bool(nonzero.size) and nonzero.max() > 20 * nonzero.min()  # e.g. random far behind
        as_cost = wide and bool(np.all(means < 0))  # all negative: bars of -return, log scale
        ax.barh(
            y,
            -means if as_cost else means,
            xerr=[r["return_std"] for r in sub],
            color=[_KIND_COLOURS.get(kinds.get(r["agent"], ""), "tab:blue") for r in sub],
            ecolor="black",
            capsize=3,
        )
        ax.set_yticks(y, [r["agent"] for r in sub])
        if as_cost:
            ax.set_xscale("log")
            ax.set_xlabel("−return (mean ± std over seeds; shorter is better, log scale)")
        else:
            if wide:
                ax.set_xscale("symlog", linthresh=float(nonzero.min()))
            scale = ", symlog scale" if wide else ""
            ax.set_xlabel(f"episodic return (mean ± std over seeds{scale})")
        ax.set_title(f"{env}" + (f" [{ds}]" if ds else ""))
        ax.grid(axis="x", alpha=0.3)
    from matplotlib.patches import Patch

    shown = sorted({kinds.get(r["agent"], "") for r in rows} & set(_KIND_COLOURS))
    if len(shown) > 1:
        handles = [Patch(color=_KIND_COLOURS[k], label=k) for k in shown]
        axes[-1].legend(handles=handles, loc="lower right", fontsize=8)
    fig.tight_layout()
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=90)
    plt.close(fig)


def _plot_episode(
    env: str,
    rows: Sequence[Mapping[str, Any]],
    results: Mapping[Cell, Mapping[str, Any]],
    path: Path,
    top: int = 3,
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ds = rows[0]["dataset"]
    best = [r for r in rows if r["dataset"] == ds][:top]
    fig, ax = plt.subplots(figsize=(9, 3.5))
    for r in best:
        seed = r["seeds"][0]
        res = next(
            v
            for c, v in results.items()
            if c.row_key == (env, r["agent"], r["dataset"]) and c.seed == seed
        )
        rewards = np.asarray(res["rewards"], dtype=float)
        window = max(1, len(rewards) // 100)  # a moving mean: the noise would hide the curves
        smooth = np.convolve(rewards, np.ones(window) / window, mode="valid")
        ax.plot(
            np.arange(smooth.size) + (window - 1),
            smooth,
            lw=1.1,
            label=f"{r['agent']} (return {fmt(r['return_mean'])})",
        )
    ax.set_xlabel("step")
    ax.set_ylabel("reward per step" + (f" (moving mean, {window} steps)" if window > 1 else ""))
    ax.set_title(
        f"{env}" + (f" [{ds}]" if ds else "") + f": one episode (seed {best[0]['seeds'][0]})"
    )
    ax.legend(loc="lower right", fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=90)
    plt.close(fig)


def write_outputs(
    out: str | Path,
    profile: str,
    rows: Sequence[Mapping[str, Any]],
    results: Mapping[Cell, Mapping[str, Any]],
    *,
    plots: bool = True,
    html: bool = True,
    protocol: Mapping[str, Any] | None = None,
    prune: bool = False,
) -> dict[str, Path]:
    """Write leaderboard.json, leaderboard.md, the plots and index.html into ``out``.

    With ``plots`` and ``html``, the page also shows a replay strip of each table's top three
    agents (:mod:`medrob_gym.leaderboard.replays`). With ``prune`` (a run without failed
    cells), the leaderboard's own outputs of an earlier run into ``out`` that this one did not
    write are deleted (:func:`prune_stale_outputs`), so ``out`` shows this run only.

    Returns the written files by kind (``json``, ``md``, ``html``).
    """
    out = Path(out)
    vers = versions()
    written: dict[str, Path] = {}
    replay_paths: list[str] = []
    doc: dict[str, Any] = {"profile": profile, "versions": vers}
    if protocol is not None:
        doc["protocol"] = dict(protocol)
    doc["rows"] = list(rows)
    atomic_write_json(out / "leaderboard.json", doc)
    written["json"] = out / "leaderboard.json"
    plot_paths: list[str] = []
    env_plots: dict[str, list[tuple[str, str]]] = {}
    if plots:
        for env in dict.fromkeys(r["env"] for r in rows):
            env_rows = [r for r in rows if r["env"] == env]
            bars = Path("plots") / f"{_slug(env)}-returns.png"
            episode = Path("plots") / f"{_slug(env)}-episode.png"
            _plot_bars(env, env_rows, out / bars)
            _plot_episode(env, env_rows, results, out / episode)
            plot_paths += [bars.as_posix(), episode.as_posix()]
            env_plots[env] = [
                (bars.as_posix(), f"{env}: return per agent (mean and std over the episodes)"),
                (episode.as_posix(), f"{env}: reward per step in one episode of the top agents"),
            ]
    atomic_write_text(out / "leaderboard.md", render_markdown(profile, rows, vers, plot_paths))
    written["md"] = out / "leaderboard.md"
    if html:
        from medrob_gym.leaderboard.html import render_html

        strips = {}
        if plots:  # the replays are images too: made with the plots (replays.py)
            from medrob_gym.leaderboard.replays import write_replays

            strips = write_replays(out, rows, list(results))
        kinds = {env: _agent_kinds(env) for env in dict.fromkeys(r["env"] for r in rows)}
        page = render_html(doc, plots=env_plots, replays=strips, kinds=kinds)
        atomic_write_text(out / "index.html", page)
        written["html"] = out / "index.html"
        replay_paths = [rel for strip in strips.values() for rel, _agent in strip]
    if prune:
        keep = {out / rel for rel in [*plot_paths, *replay_paths]} | set(written.values())
        prune_stale_outputs(out, keep)
    return written


#: the files a run writes into the subfolders of its ``--out`` (named by :func:`_slug` and
#: :func:`medrob_gym.leaderboard.replays.write_replays`); nothing else there is ever deleted
_OWN_OUTPUTS: dict[str, re.Pattern[str]] = {
    "plots": re.compile(r"[a-z0-9][a-z0-9-]*-(returns|episode)\.png"),
    "replays": re.compile(r"[A-Za-z0-9.+_-]+-[A-Za-z0-9.+_-]+-[A-Za-z0-9.+_-]+\.png"),
}
#: how the first bytes of the web page a run writes start (see html.render_html)
_PAGE_MARK = "<title>medrob_gym leaderboard ("


def _own_page(path: Path) -> bool:
    try:
        with path.open(encoding="utf-8", errors="replace") as fh:
            return _PAGE_MARK in fh.read(4096)
    except OSError:
        return False


def prune_stale_outputs(out: str | Path, keep: Iterable[Path]) -> list[Path]:
    """Delete the leaderboard's own outputs in ``out`` that are not in ``keep`` (this run's
    files): in ``plots/`` and ``replays/`` the PNGs named as a run names them
    (:data:`_OWN_OUTPUTS`), and an ``index.html`` written by a run (a run with ``--no-html``).

    A run into the ``--out`` of an earlier one would otherwise leave the earlier run's plots
    and replays (of envs, datasets or agents it did not run) beside an index.html and a JSON
    that do not describe them. Any other file (a user's notes, an image of another name, a
    subfolder) is kept. Returns the deleted files.
    """
    out = Path(out)
    keep = {Path(p).resolve() for p in keep}
    stale: list[Path] = []
    for folder, pattern in _OWN_OUTPUTS.items():
        where = out / folder
        if not where.is_dir() or where.is_symlink():
            continue
        for path in sorted(where.iterdir()):
            if (
                pattern.fullmatch(path.name)
                and path.is_file()
                and not path.is_symlink()
                and path.resolve() not in keep
            ):
                stale.append(path)
    page = out / "index.html"
    if page.is_file() and not page.is_symlink() and page.resolve() not in keep and _own_page(page):
        stale.append(page)
    for path in stale:
        path.unlink(missing_ok=True)
    return stale
