"""``medrob predict``: run the online predictors on recorded breathing traces.

Example::

    medrob predict --data extmarker --json results/predict.json --plot results/predict.png

``--data`` takes built-in dataset names (``extmarker``) and trace files or folders, mixed
(:func:`medrob_gym.signals.datasets.load_data`). ``--json`` and ``--plot`` are checked before
any trace is read (:func:`medrob_gym.io.check_output_paths`).

The default protocol (``--protocol warmup``: warm-up, resampling, horizon rounding) is in
:mod:`medrob_gym.predictors.protocol`; ``--protocol pohl2022`` (the split, grid search and
metrics of Pohl et al. 2022, per recording of three markers) is in
:mod:`medrob_gym.predictors.pohl2022`. Both are written into the JSON.

    medrob predict --protocol pohl2022 --data extmarker --json results/pohl2022.json
"""

from __future__ import annotations

import argparse
import sys
import warnings
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from medrob_gym._validation import check_positive
from medrob_gym.envs._checks import check_limit
from medrob_gym.envs._tracking_core import MAX_SAMPLE_RATE_HZ
from medrob_gym.errors import DataError, InvalidArgumentError
from medrob_gym.io import (
    atomic_path,
    atomic_write_json,
    check_output_paths,
    check_outputs_not_inputs,
    file_argument,
)

HELP = "run the online motion predictors on breathing traces (files or folders)"

#: the values of ``--protocol``
PROTOCOLS: tuple[str, ...] = ("warmup", "pohl2022")


def configure(parser: argparse.ArgumentParser) -> None:
    from medrob_gym.predictors import EXTRA_PREDICTORS, PREDICTORS
    from medrob_gym.predictors.protocol import DEFAULT_WARMUP_S

    parser.add_argument(
        "--data",
        nargs="+",
        required=True,
        metavar="PATH",
        help="built-in dataset names (extmarker) or trace files or folders of them (ExtMarker "
        "format or time,x[,y,z] CSV)",
    )
    parser.add_argument(
        "--protocol",
        choices=PROTOCOLS,
        default="warmup",
        help="warmup (default): every predictor with its defaults after a warm-up; pohl2022: "
        "the split (300 training / 300 validation rows / test), per-sequence grid search and "
        "metrics (RMSE, nRMSE, MAE, max, jitter) of Pohl et al. 2022, horizons 0.1-2.0 s, with "
        "their LMS and linear regression as references (docs/predictors.md)",
    )
    parser.add_argument(
        "--horizon-ms",
        nargs="+",
        type=float,
        default=None,
        metavar="H",
        help="prediction horizons in ms, rounded to whole samples (default: 200 400 1000; "
        "with --protocol pohl2022: 100 200 ... 2000)",
    )
    parser.add_argument(
        "--predictor",
        nargs="+",
        default=None,
        metavar="NAME",
        help=f"predictors to run (default: all: {', '.join(PREDICTORS)}; also: "
        f"{', '.join(EXTRA_PREDICTORS)}; a predictor that cannot serve a trace, e.g. gru at a "
        "sample rate it has no weights for, is skipped on that trace with a note, and a named "
        "one that can serve none is an error; --protocol pohl2022 has its own list, "
        "docs/predictors.md)",
    )
    parser.add_argument(
        "--warmup-s",
        type=float,
        default=None,
        metavar="S",
        help=f"seconds at the start of each trace used for learning only, not scored (default "
        f"{DEFAULT_WARMUP_S:g}; not with --protocol pohl2022, which has its own split)",
    )
    parser.add_argument(
        "--rate-hz",
        type=float,
        default=None,
        metavar="R",
        help="put every trace on a uniform grid at R Hz first, by causal sample-and-hold (each "
        "grid point holds the newest sample recorded at or before it), e.g. 10 or 26 to run gru "
        "on a recording at another rate (default: each trace at its own rate; not with "
        "--protocol pohl2022)",
    )
    parser.add_argument(
        "--gru-weights",
        type=Path,
        default=None,
        metavar="FILE",
        help="run gru with these weights (a file written by python -m "
        "medrob_gym.predictors.gru_pretrain --out FILE) instead of the shipped ones; gru then "
        "serves the traces at the file's sample rate (--rate-hz puts the others on it); the JSON "
        "records the file and its SHA-256 (not with --protocol pohl2022)",
    )
    parser.add_argument(
        "--json", type=file_argument, metavar="FILE", help="write the results as JSON"
    )
    parser.add_argument(
        "--plot",
        type=file_argument,
        metavar="FILE",
        help="write a plot; its format from the extension (.png, .svg, .pdf, ...; none: PNG)",
    )
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")


def _load(paths: list[str]) -> list[Any]:
    from medrob_gym.errors import DataWarning
    from medrob_gym.signals.datasets import load_data

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", DataWarning)
        traces = load_data(paths)
    for w in caught:
        if issubclass(w.category, DataWarning):
            print(f"medrob predict: note: {w.message}", file=sys.stderr)
    return traces


#: a step longer than this many nominal periods is a gap worth a note (the grid holds across it)
GAP_NOTE_PERIODS = 2.0


def _note_gaps(traces: list[Any]) -> None:
    """A note for each trace with steps over :data:`GAP_NOTE_PERIODS` periods: the loader lets
    them through (up to its ``max_gap_periods``), and the grid holds the last sample across
    them, so the predictors see the marker stand still there."""
    for tr in traces:
        t = np.asarray(tr.t_s, dtype=np.float64)
        dt = np.diff(t)
        period = 1.0 / float(tr.sample_rate_hz)
        gaps = np.flatnonzero(dt > GAP_NOTE_PERIODS * period)
        if gaps.size:
            k = int(gaps[np.argmax(dt[gaps])])
            print(
                f"medrob predict: note: {tr.name}: {gaps.size} gap(s) of more than "
                f"{GAP_NOTE_PERIODS:g} sample periods, the longest {dt[k]:.3g} s after "
                f"t = {t[k] - t[0]:.4g} s; the grid holds the last sample across them (the "
                "predictors see the marker stand still there, and those samples are scored)",
                file=sys.stderr,
            )


def _check_not_data(outputs: dict[str, Any], data: list[str]) -> None:
    """An output that is a --data file (or a trace file in a --data folder) is refused."""
    from medrob_gym.signals.loaders import TRACE_SUFFIXES

    check_outputs_not_inputs(outputs, data, "--data", TRACE_SUFFIXES)


def format_table(results: list[Any]) -> str:
    """The per-run table and the mean over traces, as Markdown."""
    lines = [
        "| trace | predictor | horizon ms | RMSE mm | rel. RMS | max mm | p95 mm | jitter mm "
        "| µs/sample |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in results:
        lines.append(
            f"| {r.trace} | {r.predictor} | {r.horizon_ms:g} | {r.rmse_mm:.3f} | "
            f"{r.relative_rms:.3f} | {r.max_error_mm:.2f} | {r.p95_error_mm:.2f} | "
            f"{r.jitter_mm:.3f} | {r.us_per_sample:.1f} |"
        )
    return "\n".join(lines) + "\n"


def format_summary(results: list[Any]) -> str:
    """Mean relative RMS (and mean µs/sample) per predictor and requested horizon."""
    horizons = sorted({r.requested_ms for r in results})
    by: dict[tuple[str, float], list[float]] = defaultdict(list)
    speed: dict[str, list[float]] = defaultdict(list)
    for r in results:
        by[(r.predictor, r.requested_ms)].append(r.relative_rms)
        speed[r.predictor].append(r.us_per_sample)
    names = list(dict.fromkeys(r.predictor for r in results))
    head = " | ".join(f"{h:g} ms" for h in horizons)
    lines = [
        f"| predictor | {head} | µs/sample |",
        "|---|" + "---:|" * (len(horizons) + 1),
    ]
    n_traces = len({r.trace for r in results})
    for name in names:
        cells = " | ".join(
            f"{np.mean(by[(name, h)]):.3f}" if by[(name, h)] else "–" for h in horizons
        )
        counts = {len(by[(name, h)]) for h in horizons}
        fewer = f" (on {max(counts)} of {n_traces} traces)" if max(counts) < n_traces else ""
        lines.append(f"| {name}{fewer} | {cells} | {np.mean(speed[name]):.1f} |")
    notes = []
    for h in horizons:  # each trace rounds the horizon to its own whole samples
        used = sorted({round(r.horizon_ms, 2) for r in results if r.requested_ms == h})
        if used != [round(h, 2)]:
            shown = " / ".join(f"{u:g}" for u in used)
            notes.append(f"{h:g} ms is {shown} ms on these traces (whole samples at each rate)")
    trace_word = "trace" if n_traces == 1 else "traces"
    return (
        f"mean relative RMS over {n_traces} {trace_word} (lower is better; none = 1):\n\n"
        + "\n".join(lines)
        + "\n"
        + "".join(f"\nnote: {n}" for n in notes)
        + ("\n" if notes else "")
    )


def plot_format(path: Path) -> str:
    """The image format of ``--plot`` ``path``, from its extension (none: ``png``)."""
    from matplotlib.backend_bases import FigureCanvasBase

    fmt = path.suffix.lower().lstrip(".") or "png"
    formats = FigureCanvasBase.get_supported_filetypes()
    if fmt not in formats:
        raise InvalidArgumentError(
            f"--plot: {path}: {path.suffix!r} is not an image format matplotlib writes; use "
            f"one of {', '.join('.' + f for f in sorted(formats))}"
        )
    return fmt


def plot(results: list[Any], traces: list[Any], path: Path, warmup_s: float) -> None:
    """Truth against predictions (first trace, first horizon) and the error per predictor."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from medrob_gym.predictors.protocol import uniform

    first = uniform(traces[0])
    h0 = results[0].requested_ms
    runs = [r for r in results if r.trace == first.name and r.requested_ms == h0]
    Y = np.asarray(first.position_mm)
    axis = int(np.argmax(Y.var(axis=0)))
    fs = first.sample_rate_hz
    start = round(float(warmup_s) * float(fs))
    stop = min(Y.shape[0], start + int(40 * fs))
    t = np.asarray(first.t_s) - first.t_s[0]
    names = list(dict.fromkeys(r.predictor for r in results))
    color = {n: f"C{i % 10}" for i, n in enumerate(names)}  # one colour per predictor
    fig, (ax0, ax1, ax2) = plt.subplots(3, 1, figsize=(10, 10))
    ax0.plot(t[start:stop], Y[start:stop, axis], "k", lw=2, label="measured")
    for r in runs:
        if r.predictor == "none" or r.prediction is None:
            continue
        h = round(float(r.horizon_ms) * float(fs) / 1000.0)
        # a prediction made at n is for n + h: draw it at its target time
        ax0.plot(
            t[start + h : stop],
            r.prediction[start : stop - h, axis],
            lw=1,
            color=color[r.predictor],
            label=r.predictor,
        )
    ax0.set(
        xlabel="time (s)",
        ylabel=f"{'xyz'[axis] if Y.shape[1] <= 3 else f'axis {axis}'} (mm)",
        title=f"{first.name}: predictions {runs[0].horizon_ms:g} ms ahead",
    )
    ax0.legend(fontsize=7, ncol=4)
    for r in runs:
        if r.prediction is None:
            continue
        h = round(float(r.horizon_ms) * float(fs) / 1000.0)
        err = np.linalg.norm(r.prediction[start : stop - h] - Y[start + h : stop], axis=1)
        ax1.plot(t[start + h : stop], err, lw=1, color=color[r.predictor], label=r.predictor)
    ax1.set(xlabel="time (s)", ylabel="3-D error (mm)", title="prediction error")
    ax1.legend(fontsize=7, ncol=4)
    horizons = sorted({r.requested_ms for r in results})
    width = 0.8 / len(horizons)
    for j, hz in enumerate(horizons):
        per = [
            [r.relative_rms for r in results if r.predictor == n and r.requested_ms == hz]
            for n in names
        ]
        vals = [np.mean(v) if v else np.nan for v in per]  # nan: skipped there, no bar
        ax2.bar(np.arange(len(names)) + j * width, vals, width, label=f"{hz:g} ms")
    ax2.axhline(1.0, color="k", lw=0.8)
    n_traces = len({r.trace for r in results})
    labels = []
    for n in names:  # a mean over fewer traces says so, as the summary table does
        k = len({r.trace for r in results if r.predictor == n})
        labels.append(n if k == n_traces else f"{n}\n({k} of {n_traces} traces)")
    ax2.set_xticks(np.arange(len(names)) + 0.4 - width / 2, labels)
    ax2.set(ylabel="mean relative RMS", title="error per predictor (none = 1)")
    ax2.legend(fontsize=8)
    fig.tight_layout()
    fmt = plot_format(path)
    with atomic_path(path, suffix=f".{fmt}") as tmp:
        fig.savefig(tmp, format=fmt, dpi=110)
    plt.close(fig)


def _check_scorable(trace: Any, start: int, h: int, warmup_s: float) -> None:
    """DataError naming the file if ``none``'s error is 0 on the scored samples (the relative
    RMS divides by it): the position ``h`` samples ahead always equals the current one."""
    y = np.asarray(trace.position_mm)
    if np.all(y[start + h :] == y[start:-h]):
        raise DataError(
            f"{trace.source or trace.name}: the position does not change {h} samples ahead "
            f"anywhere after the {warmup_s:g} s warm-up (a constant stretch?); nothing to "
            "predict, the relative RMS would be 0/0"
        )


def format_pohl_tables(summary: list[dict[str, Any]]) -> str:
    """The ``--protocol pohl2022`` tables: nRMSE per horizon, then every metric averaged."""
    if not summary:
        return ""
    horizons = list(summary[0]["per_horizon"])
    lines = [
        "nRMSE per horizon (s), mean over the sequences (lower is better):",
        "",
        "| method | form | " + " | ".join(horizons) + " | mean |",
        "|---|---|" + "---:|" * (len(horizons) + 1),
    ]
    for s in summary:
        cells = " | ".join(f"{s['per_horizon'][h]['nrmse']:.3f}" for h in horizons)
        lines.append(f"| {s['method']} | {s['form']} | {cells} | {s['mean']['nrmse']:.3f} |")
    lines += [
        "",
        "mean over the horizons and sequences:",
        "",
        "| method | form | causal | RMSE mm | nRMSE | MAE mm | max mm | jitter mm |",
        "|---|---|---|---:|---:|---:|---:|---:|",
    ]
    for s in summary:
        m = s["mean"]
        lines.append(
            f"| {s['method']} | {s['form']} | {'yes' if s['causal'] else 'no'} | "
            f"{m['rmse_mm']:.3f} | {m['nrmse']:.3f} | {m['mae_mm']:.3f} | "
            f"{m['max_error_mm']:.2f} | {m['jitter_mm']:.3f} |"
        )
    return "\n".join(lines) + "\n"


def _run_pohl(args: argparse.Namespace) -> int:
    from medrob_gym.predictors import pohl2022
    from medrob_gym.predictors.protocol import horizon_samples

    if args.warmup_s is not None:
        raise InvalidArgumentError(
            "--warmup-s: not used by --protocol pohl2022 (its split is 300 training rows, 300 "
            "validation rows, then the test part); leave it out"
        )
    if args.plot is not None:
        raise InvalidArgumentError(
            "--plot: not available with --protocol pohl2022; use --json and plot from it"
        )
    if args.rate_hz is not None:
        raise InvalidArgumentError(
            "--rate-hz: not used by --protocol pohl2022 (it runs at the recordings' 10 Hz, as "
            "the paper); leave it out"
        )
    if args.gru_weights is not None:
        raise InvalidArgumentError(
            "--gru-weights: not used by --protocol pohl2022 (gru is not among its methods, "
            "docs/predictors.md); leave it out, or use the default --protocol warmup"
        )
    methods = list(pohl2022.METHODS) if args.predictor is None else list(args.predictor)
    pohl2022.check_methods(methods)
    hms = args.horizon_ms or [100.0 * k for k in pohl2022.HORIZONS]
    for h in hms:
        check_positive(h, "--horizon-ms")
    horizons = sorted({horizon_samples(h, pohl2022.SAMPLE_RATE_HZ) for h in hms})
    check_output_paths({"--json": args.json})
    _check_not_data({"--json": args.json}, args.data)
    traces = _load(args.data)
    for tr in traces:  # the protocol reads rows as 10 Hz samples (as the paper's code)
        rate = tr.sample_rate_hz
        if abs(rate - pohl2022.SAMPLE_RATE_HZ) > 0.05 * pohl2022.SAMPLE_RATE_HZ:
            ms = 1e3 / rate
            print(
                f"medrob predict: note: {tr.name}: {rate:.4g} Hz, but --protocol pohl2022 reads "
                f"every row as a 10 Hz sample (timestamps ignored, as in Pohl et al.): its "
                f"horizons are rows, so '100 ms' is {ms:.3g} ms of this trace; put it on 10 Hz "
                "first or use the default --protocol warmup",
                file=sys.stderr,
            )
    seqs = pohl2022.sequences(traces, pohl2022.VAL_END + max(horizons) + 2)
    total = pohl2022.n_units(len(seqs), methods)
    results = []
    with tqdm(total=total, desc="pohl2022", unit="run", disable=args.no_progress) as bar:
        for seq in seqs:
            results.extend(pohl2022.evaluate_sequence(seq, methods, horizons, progress=bar))
    summary = pohl2022.summarise(results)
    print(format_pohl_tables(summary))
    if args.json is not None:
        atomic_write_json(
            args.json,
            {
                "protocol": pohl2022.protocol_dict(seqs, methods, horizons),
                "results": [r.as_dict() for r in results],
                "summary": summary,
            },
        )
        print(f"wrote {args.json}")
    return 0


def _check_serves_a_trace(
    traces: list[Any], predictors: list[str], horizons_ms: list[float], params: dict[str, Any]
) -> None:
    """Each named predictor must serve at least one (trace, horizon); the others of its runs
    are skipped with a note (e.g. gru on a trace at a rate it has no weights for)."""
    from medrob_gym.predictors import make_predictor
    from medrob_gym.predictors.protocol import horizon_samples, uniform

    rates = sorted({uniform(tr).sample_rate_hz for tr in traces})
    combos = [(fs, hms) for fs in rates for hms in horizons_ms]
    for name in predictors:
        reasons = []
        for fs, hms in combos:
            try:
                make_predictor(name, horizon_samples(hms, fs), fs, **params.get(name, {}))
                break  # it serves this rate and horizon
            except InvalidArgumentError as exc:
                reasons.append(f"{fs:g} Hz, {hms:g} ms: {exc}")
        else:
            raise InvalidArgumentError(
                f"--predictor: {name} cannot run on any of these traces and horizons ({reasons[0]})"
            )


def _gru_in_sample(traces: list[Any], params: dict[str, Any]) -> list[str]:
    """The traces of a session whose recordings gru's network (for the trace's rate) was
    pre-trained on: its figures on them are in-sample (the weights' ``meta`` lists them)."""
    from medrob_gym.predictors import make_predictor
    from medrob_gym.predictors.protocol import uniform
    from medrob_gym.signals import recording_of

    inside = []
    for tr in traces:
        try:
            net = make_predictor("gru", 1, uniform(tr).sample_rate_hz, **params.get("gru", {}))
            seen = net.network().meta.get("data", {}).get("recordings", [])
        except InvalidArgumentError:  # gru does not run on this trace
            continue
        if recording_of(tr) in {str(name).split("-", 1)[0] for name in seen}:
            inside.append(tr.name)
    return inside


def _gru_weights(
    path: Path | None, predictors: list[str]
) -> tuple[dict[str, dict[str, Any]], dict[str, Any] | None]:
    """``--gru-weights``: the ``params`` for :func:`~medrob_gym.predictors.protocol.evaluate`
    and the JSON's ``gru_weights`` block (path, SHA-256, rate), or ``({}, None)`` without it.
    The file is read here, before any trace, so a bad one fails at once."""
    if path is None:
        return {}, None
    import hashlib

    from medrob_gym.errors import DataError
    from medrob_gym.predictors.gru import load_weights

    if "gru" not in predictors:
        raise InvalidArgumentError(
            f"--gru-weights: gru is not among --predictor ({' '.join(predictors)}); add gru or "
            "leave --gru-weights out"
        )
    try:
        net = load_weights(str(path))
        digest = hashlib.sha256(path.read_bytes()).hexdigest()
    except (DataError, OSError) as exc:
        raise InvalidArgumentError(f"--gru-weights: {exc}") from None
    block = {
        "path": str(path.resolve()),
        "sha256": digest,
        "sample_rate_hz": net.sample_rate_hz,
        "max_horizon": net.max_horizon,
    }
    return {"gru": {"weights": str(path)}}, block


def run(args: argparse.Namespace) -> int:
    from medrob_gym.predictors import ALL_PREDICTORS, PREDICTORS
    from medrob_gym.predictors.protocol import (
        DEFAULT_HORIZONS_MS,
        DEFAULT_WARMUP_S,
        check_trace,
        evaluate,
        horizon_samples,
        protocol_dict,
        uniform,
    )

    if args.protocol == "pohl2022":
        return _run_pohl(args)
    if args.horizon_ms is None:
        args.horizon_ms = list(DEFAULT_HORIZONS_MS)
    if args.warmup_s is None:
        args.warmup_s = DEFAULT_WARMUP_S
    named = args.predictor is not None
    if args.predictor is None:
        args.predictor = list(PREDICTORS)
    twice = [n for k, n in enumerate(args.predictor) if n in args.predictor[:k]]
    if twice:
        raise InvalidArgumentError(
            f"--predictor: {twice[0]!r} is listed twice; name each predictor once"
        )
    # the default runs the leaderboard's predictors; the extra ones (knn) run when named
    unknown = [n for n in args.predictor if n not in ALL_PREDICTORS]
    if unknown:
        raise InvalidArgumentError(
            f"--predictor: unknown predictor {unknown[0]!r}; available: {', '.join(ALL_PREDICTORS)}"
        )
    for h in args.horizon_ms:
        check_positive(h, "--horizon-ms")
    check_positive(args.warmup_s, "--warmup-s", allow_zero=True)
    if args.rate_hz is not None:  # the Tracking env's range (a 10 MHz grid filled the memory)
        check_limit(args.rate_hz, "--rate-hz", 1.0, MAX_SAMPLE_RATE_HZ, unit="Hz")
    params, gru_weights = _gru_weights(args.gru_weights, args.predictor)
    check_output_paths({"--json": args.json, "--plot": args.plot})
    _check_not_data({"--json": args.json, "--plot": args.plot}, args.data)
    if args.plot is not None:
        plot_format(args.plot)  # an unknown extension fails now, not after the runs
    traces = _load(args.data)
    _note_gaps(traces)
    if args.rate_hz is not None:  # before the checks: every later step sees the new grid
        for k, tr in enumerate(traces):
            try:
                traces[k] = uniform(tr, args.rate_hz)
            except InvalidArgumentError as exc:
                raise InvalidArgumentError(f"--rate-hz: {tr.source or tr.name}: {exc}") from None
            if traces[k] is not tr:
                print(
                    f"medrob predict: note: {tr.name}: {tr.sample_rate_hz:.4g} Hz put on a "
                    f"{args.rate_hz:g} Hz grid (causal sample-and-hold)",
                    file=sys.stderr,
                )
    for tr in traces:  # fail fast, before any long run
        u = uniform(tr)
        for hms in args.horizon_ms:
            h = horizon_samples(hms, u.sample_rate_hz)
            _check_scorable(u, check_trace(u, args.warmup_s, h), h, args.warmup_s)
    if named:  # a named predictor that can serve no trace at all is an error, before any run
        _check_serves_a_trace(traces, args.predictor, args.horizon_ms, params)
    protocol = protocol_dict(traces, args.horizon_ms, args.warmup_s, args.predictor, args.rate_hz)
    protocol["gru_weights"] = gru_weights
    if "gru" in args.predictor:
        inside = _gru_in_sample(traces, params)
        protocol["gru_in_sample"] = inside
        if inside:
            print(
                f"medrob predict: note: gru's network was pre-trained on recordings of the "
                f"sessions of {len(inside)} of these {len(traces)} traces (sessions "
                f"{', '.join(sorted({name.split('-', 1)[0] for name in inside}))}): "
                "its figures on them are in-sample; for out-of-sample figures pass only other "
                "recordings, e.g. the test split's (sessions 201205101522 and 201205101536, "
                "docs/predictors.md)",
                file=sys.stderr,
            )
    if gru_weights is not None:
        protocol["hyperparameters"] += "; gru with the weights in gru_weights, not the shipped ones"
    for item in protocol["horizon_rounding"]:
        print(
            f"medrob predict: note: {item['trace']}: horizon {item['requested_ms']:g} ms rounded "
            f"to {item['samples']} samples = {item['used_ms']:g} ms",
            file=sys.stderr,
        )
    total = len(traces) * len(args.horizon_ms) * len(args.predictor)
    with tqdm(total=total, desc="predict", unit="run", disable=args.no_progress) as bar:
        results = evaluate(
            traces,
            args.predictor,
            args.horizon_ms,
            args.warmup_s,
            keep_predictions=args.plot is not None,
            progress=bar,
            skip_unsupported=True,
            on_skip=lambda msg: tqdm.write(f"medrob predict: note: {msg}", file=sys.stderr),
            params=params,
        )
    print(format_table(results))
    print(format_summary(results))
    if args.json is not None:
        atomic_write_json(
            args.json, {"protocol": protocol, "results": [r.as_dict() for r in results]}
        )
        print(f"wrote {args.json}")
    if args.plot is not None:
        plot(results, traces, args.plot, args.warmup_s)
        print(f"wrote {args.plot}")
    return 0
