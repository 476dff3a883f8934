"""The evaluation protocol of M. Pohl et al. (2022) on ExtMarker (``--protocol pohl2022``).

Source: M. Pohl et al., Computer Methods and Programs in Biomedicine (2022) 106908
(arXiv:2106.01100), and their MATLAB code (GitHub
``pohl-michel/time-series-forecasting-with-UORO-RTRL-LMS-and-linear-regression``:
``pred_eval.m`` for the metrics, the per-sequence ``pred_par.xlsx`` for the split,
``train_eval_predictor_mult_param.m`` for the grid search). Re-written, not copied.

- **Sequences.** One sequence is one recording: its marker files (three) predicted together
  and scored together. The CSV **rows** are the samples, taken as 10 Hz (timestamps are not
  used); like their ``convert_csv_to_mat.m``, which drops the last row of every file (the
  ``0;0;0;0;0`` sentinel where there is one), the last row of a file without a sentinel is
  dropped — the bundled recordings then equal their ``data.mat`` (checked: to float32
  precision, same lengths).
- **Split** (``pred_par.xlsx``: ``tmax_training = 300``, ``tmax_cv = 600``): training = the
  first 300 samples, validation = the next 300, test = the rest. A split refers to **target
  times**: the validation score uses the predictions of the samples 300–599, the test score
  those of samples 600 to the end.
- **Hyperparameters**: for each sequence, method and horizon, the grid point with the smallest
  validation RMSE (their criterion) is chosen; the grid search only ever sees the first 600
  samples (the sequence is cut there), so no test sample can influence the choice. The chosen
  point is then run on the whole sequence (online methods learn through the training and
  validation parts into the test part, as in their code).
- **Horizons**: 1–20 samples (0.1–2.0 s).
- **Metrics** over the test part, pooled over the markers (``pred_eval.m``), with ``e[t, p]``
  the 3-D Euclidean error of marker ``p`` at target time ``t``: MAE = mean ``e``, RMSE =
  ``sqrt(mean e²)``, max = max ``e``, nRMSE = ``sqrt(Σ e²) / sqrt(Σ ‖y[t, p] − μ_p‖²)`` with
  ``μ_p`` the mean 3-D position of marker ``p`` over the test part, jitter = mean over markers
  and consecutive test target times of ``‖ŷ[t + 1, p] − ŷ[t, p]‖``. Averages over horizons and
  sequences are plain means of these per-(sequence, horizon) figures, as their tables.
- **Methods.** The project's predictors (:data:`medrob_gym.predictors.ALL_PREDICTORS`, all
  causal; ``knn`` is one of them) predict **each marker separately** (one 3-D stream per marker, run together with
  ``predict_streams``), on a small grid each (:data:`GRIDS`). The reference methods of
  :mod:`medrob_gym.predictors.pohl_reference` predict the markers **jointly** (one 9-D
  regressor), as published: ``pohl-lms`` in its published and its causal form, and
  ``pohl-linreg`` (published = causal) with their own grids (:data:`REFERENCE_GRIDS`) and their
  own split for linear regression (fitted on the first 540 samples, validated on 540–599:
  ``load_pred_par.m``).
- **Combinations** (:data:`COMBINATIONS`): ``ridge+knn`` is ``(1 − w) · ridge + w · knn``,
  both with their defaults, per marker; the weight ``w`` is a grid point like any other
  (:data:`COMBINATION_GRIDS`), chosen on validation. A mean of two causal predictions is
  causal.
- ``gru`` is not run: its shipped weights cover 1–10 samples at 10 Hz, and it was pre-trained
  on 12 of the 18 bundled files.
"""

from __future__ import annotations

import itertools
from collections import defaultdict
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from medrob_gym._validation import check_int
from medrob_gym.errors import DataError, InvalidArgumentError
from medrob_gym.predictors import ALL_PREDICTORS, make_predictor
from medrob_gym.predictors.pohl_reference import (
    REFERENCE_PREDICTORS,
    linreg_predictions,
    lms_predictions,
    standardise,
)
from medrob_gym.signals import Trace
from medrob_gym.signals.datasets import recording_of
from medrob_gym.typing import FloatArray

__all__ = [
    "COMBINATIONS",
    "COMBINATION_GRIDS",
    "GRIDS",
    "HORIZONS",
    "LINREG_TRAIN_END",
    "METHODS",
    "REFERENCE_GRIDS",
    "SAMPLE_RATE_HZ",
    "TRAIN_END",
    "VAL_END",
    "PohlResult",
    "PohlSequence",
    "evaluate",
    "evaluate_sequence",
    "pohl_metrics",
    "protocol_dict",
    "sequences",
    "summarise",
]

SAMPLE_RATE_HZ = 10.0
TRAIN_END = 300  #: samples [0, 300): training
VAL_END = 600  #: samples [300, 600): validation; [600, T): test
LINREG_TRAIN_END = 540  #: their linear regression is fitted on [0, 540), validated on [540, 600)
HORIZONS: tuple[int, ...] = tuple(range(1, 21))  #: samples (0.1-2.0 s)

#: the grid of each project predictor (a list of keyword dicts; ``{}`` = the defaults), chosen
#: before any ExtMarker validation or test score was looked at: the defaults and a few values
#: around them, at most 12 points (the machine is small)
GRIDS: dict[str, list[dict[str, Any]]] = {
    "none": [{}],
    "mulin": [{"order": o, "mu": m} for o in (0, 1, 2) for m in (0.1, 0.3, 1.0)],
    "lms": [{"mu": m} for m in (0.003, 0.01, 0.03)],
    "nlms": [{"mu": m, "taps": k} for m in (0.02, 0.05, 0.1, 0.2) for k in (8, 15, 24)],
    "rls": [{"taps": k, "forgetting": f} for k in (16, 32) for f in (0.995, 0.999)],
    "ridge": [{"forgetting": f} for f in (0.998, 0.999, 0.9995)],
    "kalman": [{"model": md, "q": q} for md in ("cv", "ca") for q in (30.0, 300.0, 3000.0)],
    "svr": [{}],
    "fast-lane": [{}],
    # added AFTER the first ExtMarker test figures were published (docs/predictors.md, ridge
    # 0.582): knn and its three points were chosen from experiments on the validation parts
    # (samples 300-599) only; the choice among the points is on validation, as for every grid
    "knn": [{}, {"degree": 0, "k": 15}, {"k": 80, "alpha": 3.0}],
}

#: protocol-level combinations: name -> the two predictors whose per-marker predictions are
#: mixed as ``(1 - weight) · first + weight · second`` (both with their defaults). Added after
#: the first test figures were published, like ``knn`` (the same validation-only experiments
#: chose the pair and the weights); ``weight`` 0 and 1 are the two predictors alone
COMBINATIONS: dict[str, tuple[str, str]] = {"ridge+knn": ("ridge", "knn")}

#: the grid of each combination (the weight of its second predictor)
COMBINATION_GRIDS: dict[str, list[dict[str, Any]]] = {
    "ridge+knn": [{"weight": w} for w in (0.0, 0.25, 0.5, 0.75, 1.0)],
}

#: the reference methods' grids, as their ``load_hyperpar_cv_info.m``
REFERENCE_GRIDS: dict[str, dict[str, tuple[float, ...]]] = {
    "pohl-lms": {
        "shl": (10, 30, 50, 70, 90),
        "learn_rate": (0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2),
    },
    "pohl-linreg": {"shl": (10, 20, 30, 40, 50, 60, 70, 80, 90)},
}

#: every method this protocol runs by default, in table order
METHODS: tuple[str, ...] = (*GRIDS, *COMBINATIONS, *REFERENCE_PREDICTORS)

_NOT_HERE = {
    "gru": "its shipped weights cover 1-10 samples at 10 Hz and it was pre-trained on 12 of "
    "the 18 bundled files"
}


@dataclass(frozen=True)
class PohlSequence:
    """One recording: ``position_mm[t, p]`` is the 3-D position of marker ``p`` at row ``t``."""

    name: str
    markers: tuple[str, ...]
    position_mm: FloatArray


@dataclass
class PohlResult:
    """One (sequence, method, form, horizon) run; ``as_dict`` is the JSON schema."""

    sequence: str
    method: str
    form: str  #: "causal" or "published"
    causal: bool
    horizon_samples: int
    horizon_s: float
    params: dict[str, Any]
    val_rmse_mm: float
    rmse_mm: float
    nrmse: float
    mae_mm: float
    max_error_mm: float
    jitter_mm: float
    n_test: int
    predictions: FloatArray | None = field(default=None, repr=False)

    @property
    def label(self) -> str:
        return f"{self.method} ({self.form})"

    def as_dict(self) -> dict[str, Any]:
        out = asdict(self)
        del out["predictions"]
        return out


def _rows_as_in_their_data(trace: Trace) -> FloatArray:
    Y = np.asarray(trace.position_mm, dtype=float)
    if any(r.startswith("removed the sentinel row") for r in trace.repairs):
        return Y  # their converter dropped the sentinel, which the loader removed already
    return Y[:-1]


def sequences(traces: Sequence[Trace], min_samples: int | None = None) -> list[PohlSequence]:
    """The traces grouped into recordings (:func:`~medrob_gym.signals.recording_of`), rows as
    samples (module docstring). :class:`DataError` for a trace that is not 3-D, markers of one
    recording with different lengths, or a recording too short for the split and the longest
    horizon (``min_samples``, default ``VAL_END + max(HORIZONS) + 2``)."""
    need = VAL_END + max(HORIZONS) + 2 if min_samples is None else int(min_samples)
    groups: dict[str, list[Trace]] = defaultdict(list)
    for tr in traces:
        groups[recording_of(tr)].append(tr)
    out: list[PohlSequence] = []
    for rec, members in groups.items():
        rows = []
        for tr in members:
            Y = _rows_as_in_their_data(tr)
            if Y.ndim != 2 or Y.shape[1] != 3:
                raise DataError(
                    f"{tr.source or tr.name}: --protocol pohl2022 needs 3-D marker positions "
                    f"(x, y, z), got {Y.shape[1] if Y.ndim == 2 else 1} axis/axes"
                )
            rows.append(Y)
        lengths = {len(Y) for Y in rows}
        if len(lengths) != 1:
            raise DataError(
                f"{rec}: the markers of one recording must have the same number of rows, got "
                f"{', '.join(f'{m.name}: {len(Y)}' for m, Y in zip(members, rows, strict=True))}"
            )
        n = lengths.pop()
        if n < need:
            raise DataError(
                f"{members[0].source or rec}: {n} rows; --protocol pohl2022 needs at least {need} "
                f"(300 training + 300 validation rows, then a test part longer than the horizon)"
            )
        out.append(PohlSequence(rec, tuple(m.name for m in members), np.stack(rows, axis=1)))
    return out


def pohl_metrics(
    truth: FloatArray, pred: FloatArray, start: int, stop: int | None = None
) -> dict[str, float]:
    """The metrics of ``pred`` (target-time indexed, ``(T, P, 3)``, mm) over targets
    ``[start, stop)``, pooled over the ``P`` markers (module docstring)."""
    Yt = truth[start:stop]
    Pt = pred[start:stop]
    if not np.all(np.isfinite(Pt)):
        raise InvalidArgumentError("pred: no prediction for some scored target (NaN)")
    e = np.linalg.norm(Yt - Pt, axis=-1)  # (N, P)
    spread = np.linalg.norm(Yt - Yt.mean(axis=0), axis=-1)
    jit = np.linalg.norm(np.diff(Pt, axis=0), axis=-1)
    return {
        "rmse_mm": float(np.sqrt(np.mean(e**2))),
        "nrmse": float(np.sqrt(np.sum(e**2)) / np.sqrt(np.sum(spread**2))),
        "mae_mm": float(np.mean(e)),
        "max_error_mm": float(np.max(e)),
        "jitter_mm": float(np.mean(jit)) if jit.size else 0.0,
        "n_test": int(e.shape[0]),
    }


def _rmse(truth: FloatArray, pred: FloatArray, start: int, stop: int) -> float:
    e2 = np.sum((truth[start:stop] - pred[start:stop]) ** 2, axis=-1)
    value = float(np.sqrt(np.mean(e2)))
    return value if np.isfinite(value) else float("inf")  # a diverged grid point loses


# ------------------------------------------------------------------ the methods
def _project_runner(name: str) -> Callable[[FloatArray, int, dict[str, Any]], FloatArray]:
    def run(Y: FloatArray, h: int, params: dict[str, Any]) -> FloatArray:
        predictor = make_predictor(name, h, SAMPLE_RATE_HZ, **params)
        out = predictor.predict_streams(Y.transpose(1, 0, 2))  # (P, T, 3): out[:, n] -> n + h
        P = np.full_like(Y, np.nan)
        P[h:] = out[:, : Y.shape[0] - h].transpose(1, 0, 2)
        return P

    return run


def mix(first: FloatArray, second: FloatArray, weight: float) -> FloatArray:
    """``(1 - weight) · first + weight · second`` (``weight`` 0: ``first`` exactly)."""
    return (1.0 - weight) * first + weight * second


def _combination_runner(name: str) -> Callable[[FloatArray, int], tuple[FloatArray, FloatArray]]:
    first, second = (_project_runner(m) for m in COMBINATIONS[name])

    def run(Y: FloatArray, h: int) -> tuple[FloatArray, FloatArray]:
        return first(Y, h, {}), second(Y, h, {})

    return run


def _flat(Y: FloatArray) -> FloatArray:
    """``(T, P, 3)`` -> ``(T, 3P)``, relative to the first row (as their ``data.mat``)."""
    return (Y - Y[0]).reshape(Y.shape[0], -1)


def _lms(
    Y: FloatArray, horizons: Sequence[int], grid: list[dict[str, Any]], form: str
) -> dict[tuple[int, int], FloatArray]:
    """``{(h, grid index): predictions (T, P, 3)}`` of the clipped LMS (one batched run)."""
    Zs, mu, sd = standardise(_flat(Y), TRAIN_END)
    shls = sorted({g["shl"] for g in grid})
    rates = sorted({g["learn_rate"] for g in grid})
    P = lms_predictions(Zs, horizons, shls, rates, form=form)
    lanes = list(itertools.product(horizons, shls, rates))
    out = {}
    for i, g in enumerate(grid):
        for h in horizons:
            flat = P[lanes.index((h, g["shl"], g["learn_rate"]))] * sd + mu
            out[(h, i)] = flat.reshape(Y.shape) + Y[0]
    return out


def _linreg(
    Y: FloatArray, horizons: Sequence[int], grid: list[dict[str, Any]]
) -> dict[tuple[int, int], FloatArray]:
    shls = [g["shl"] for g in grid]
    P = linreg_predictions(_flat(Y), horizons, shls, train_end=LINREG_TRAIN_END)
    return {
        (h, j): P[i * len(shls) + j].reshape(Y.shape) + Y[0]
        for i, h in enumerate(horizons)
        for j in range(len(shls))
    }


def _reference(
    method: str, form: str, Y: FloatArray, horizons: Sequence[int], grid: list[dict[str, Any]]
) -> dict[tuple[int, int], FloatArray]:
    if method == "pohl-lms":
        return _lms(Y, horizons, grid, form)
    return _linreg(Y, horizons, grid)


def _grid_points(grid: Mapping[str, Sequence[Any]]) -> list[dict[str, Any]]:
    keys = list(grid)
    return [dict(zip(keys, values, strict=True)) for values in itertools.product(*grid.values())]


def forms_of(method: str) -> tuple[str, ...]:
    """The forms ``method`` is run in (project predictors: ``("causal",)``)."""
    return REFERENCE_PREDICTORS.get(method, ("causal",))


def check_methods(methods: Sequence[str]) -> None:
    """:class:`InvalidArgumentError` for a method this protocol cannot run."""
    for name in methods:
        if name in _NOT_HERE:
            raise InvalidArgumentError(
                f"--predictor: {name} is not run by --protocol pohl2022: {_NOT_HERE[name]}"
            )
        if name not in METHODS and name not in ALL_PREDICTORS:
            raise InvalidArgumentError(
                f"--predictor: unknown predictor {name!r}; available with --protocol pohl2022: "
                f"{', '.join(METHODS)}"
            )


def evaluate_sequence(
    seq: PohlSequence,
    methods: Sequence[str] = METHODS,
    horizons: Sequence[int] = HORIZONS,
    *,
    grids: Mapping[str, Any] | None = None,
    keep_predictions: bool = False,
    progress: Any | None = None,
) -> list[PohlResult]:
    """Run the protocol on one sequence; one :class:`PohlResult` per method, form and horizon.

    ``grids`` overrides :data:`GRIDS` / :data:`REFERENCE_GRIDS` per method (tests use small
    ones). ``progress``: a tqdm-like object, ``update(1)`` after each method and form.
    """
    check_methods(methods)
    hs = [check_int(h, "horizons", minimum=1) for h in horizons]
    Y = np.asarray(seq.position_mm, dtype=float)
    n_t = Y.shape[0]
    if n_t < VAL_END + max(hs) + 2:
        raise DataError(f"{seq.name}: {n_t} rows, too short for the split and horizon {max(hs)}")
    head = Y[:VAL_END]  # all the grid search ever sees
    results: list[PohlResult] = []
    for method in methods:
        own = (grids or {}).get(method)
        for form in forms_of(method):
            if method in REFERENCE_PREDICTORS:
                points = _grid_points(own if own is not None else REFERENCE_GRIDS[method])
                val_start = LINREG_TRAIN_END if method == "pohl-linreg" else TRAIN_END
                val = _reference(method, form, head, hs, points)
                best, final, val_rmse = {}, {}, {}
                for h in hs:
                    scores = [
                        _rmse(head, val[(h, i)], val_start, VAL_END) for i in range(len(points))
                    ]
                    best[h] = int(np.argmin(scores))  # ties: the first grid point
                    val_rmse[h] = scores[best[h]]
                    final[h] = _reference(method, form, Y, [h], [points[best[h]]])[(h, 0)]
            elif method in COMBINATIONS:
                points = list(own if own is not None else COMBINATION_GRIDS[method])
                both = _combination_runner(method)
                best, final, val_rmse = {}, {}, {}
                for h in hs:
                    a, b = both(head, h)  # the two predictors run once; every weight mixes them
                    scores = [
                        _rmse(head, mix(a, b, p["weight"]), TRAIN_END, VAL_END) for p in points
                    ]
                    best[h] = int(np.argmin(scores))
                    val_rmse[h] = scores[best[h]]
                    final[h] = mix(*both(Y, h), points[best[h]]["weight"])
            else:
                points = list(own if own is not None else GRIDS.get(method, [{}]))
                run = _project_runner(method)
                best, final, val_rmse = {}, {}, {}
                for h in hs:
                    scores = [_rmse(head, run(head, h, p), TRAIN_END, VAL_END) for p in points]
                    best[h] = int(np.argmin(scores))
                    val_rmse[h] = scores[best[h]]
                    final[h] = run(Y, h, points[best[h]])
            for h in hs:
                m = pohl_metrics(Y, final[h], VAL_END)
                results.append(
                    PohlResult(
                        sequence=seq.name,
                        method=method,
                        form=form,
                        causal=form == "causal" or method == "pohl-linreg" or h == 1,
                        horizon_samples=h,
                        horizon_s=round(h / SAMPLE_RATE_HZ, 6),
                        params=dict(points[best[h]]),
                        val_rmse_mm=val_rmse[h],
                        predictions=final[h] if keep_predictions else None,
                        rmse_mm=m["rmse_mm"],
                        nrmse=m["nrmse"],
                        mae_mm=m["mae_mm"],
                        max_error_mm=m["max_error_mm"],
                        jitter_mm=m["jitter_mm"],
                        n_test=int(m["n_test"]),
                    )
                )
            if progress is not None:
                progress.update(1)
    return results


def evaluate(
    traces: Sequence[Trace],
    methods: Sequence[str] = METHODS,
    horizons: Sequence[int] = HORIZONS,
    *,
    progress: Any | None = None,
) -> list[PohlResult]:
    """The protocol on every recording of ``traces`` (module docstring)."""
    check_methods(methods)
    out: list[PohlResult] = []
    for seq in sequences(traces, VAL_END + max(horizons) + 2):
        out.extend(evaluate_sequence(seq, methods, horizons, progress=progress))
    return out


def n_units(n_sequences: int, methods: Sequence[str]) -> int:
    """How many ``progress.update(1)`` calls :func:`evaluate` makes."""
    return n_sequences * sum(len(forms_of(m)) for m in methods)


def summarise(results: Sequence[PohlResult]) -> list[dict[str, Any]]:
    """Per method and form: every metric averaged over the sequences, per horizon and over
    all horizons (``"mean"``), as their tables."""
    keys = ("rmse_mm", "nrmse", "mae_mm", "max_error_mm", "jitter_mm")
    by: dict[tuple[str, str], list[PohlResult]] = defaultdict(list)
    for r in results:
        by[(r.method, r.form)].append(r)
    out = []
    for (method, form), rs in by.items():
        horizons = sorted({r.horizon_samples for r in rs})
        per_h = {
            h: {
                k: float(np.mean([getattr(r, k) for r in rs if r.horizon_samples == h]))
                for k in keys
            }
            for h in horizons
        }
        out.append(
            {
                "method": method,
                "form": form,
                "causal": all(r.causal for r in rs),
                "n_sequences": len({r.sequence for r in rs}),
                "per_horizon": {f"{h / SAMPLE_RATE_HZ:g}": v for h, v in per_h.items()},
                "mean": {k: float(np.mean([v[k] for v in per_h.values()])) for k in keys},
            }
        )
    return out


def protocol_dict(
    seqs: Sequence[PohlSequence], methods: Sequence[str], horizons: Sequence[int]
) -> dict[str, Any]:
    """The ``"protocol"`` block of the JSON output."""
    return {
        "name": "pohl2022",
        "source": "M. Pohl et al., Comput. Methods Programs Biomed. (2022) 106908, "
        "arXiv:2106.01100; their pred_eval.m / pred_par.xlsx",
        "samples": "CSV rows taken as 10 Hz samples (timestamps unused); last row dropped "
        "unless it was the 0;0;0;0;0 sentinel, as their convert_csv_to_mat.m",
        "split": {
            "train": [0, TRAIN_END],
            "validation": [TRAIN_END, VAL_END],
            "test": [VAL_END, None],
        },
        "split_refers_to": "target times",
        "horizons_samples": list(horizons),
        "selection": "per sequence, method and horizon: the grid point with the smallest "
        "validation RMSE; the grid search sees the first 600 samples only",
        "markers": "project predictors: each marker separately (3-D streams); pohl-lms, "
        "pohl-linreg: all markers jointly (one regressor), as published",
        "combinations": {m: list(COMBINATIONS[m]) for m in methods if m in COMBINATIONS},
        "metrics": "over the test part, pooled over the markers (pred_eval.m): RMSE, nRMSE "
        "(sqrt(sum e^2) / sqrt(sum |y - mean_test(y)|^2) per marker's mean), MAE, max, jitter",
        "grids": {m: GRIDS[m] for m in methods if m in GRIDS}
        | {m: COMBINATION_GRIDS[m] for m in methods if m in COMBINATION_GRIDS}
        | {m: REFERENCE_GRIDS[m] for m in methods if m in REFERENCE_GRIDS},
        "linreg_split": {"train": [0, LINREG_TRAIN_END], "validation": [LINREG_TRAIN_END, VAL_END]},
        "sequences": {
            s.name: {"markers": list(s.markers), "rows": int(s.position_mm.shape[0])} for s in seqs
        },
    }
