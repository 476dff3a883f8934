"""The evaluation protocol of ``medrob predict`` (also usable from Python).

- Each trace is put on a uniform grid at its own nominal rate (``Trace.sample_rate_hz``:
  ~10 Hz for ExtMarker), the grid's phase chosen to hit the most recorded samples
  (:func:`uniform`); a trace already uniform is used as is. A grid point holds the newest
  recorded sample at or before it (:func:`medrob_gym.signals.causal.hold`): no grid point ever
  contains a sample recorded after it, so inputs and targets are what a real-time system has
  seen at that time (interpolation would blend in the next sample, up to one period later). The
  predictors run at that native rate — no up-sampling that would invent samples. Only when
  asked (``rate_hz``, ``medrob predict --rate-hz``: e.g. a 25 Hz recording for ``gru``, which
  has weights for 10 and 26 Hz) is the grid at another rate, with the same causal hold: grid
  point ``t0 + k / rate_hz`` holds the newest sample recorded at or before it (down-sampling
  keeps a subset of the samples, without a low-pass filter; up-sampling repeats samples).
- A horizon in ms becomes ``h = round(horizon_ms · f_s / 1000)`` samples (half up, at least 1); when that
  is not exact, the horizon actually used (``h / f_s``) is reported.
- Every predictor runs causally over the whole trace with its *default* hyperparameters (fixed in
  the code, tuned on synthetic breathing and warm-up data only). The first ``warmup_s`` seconds
  are warm-up: predictors learn or tune there, and they are not scored. Every metric is over the
  predictions made at samples ``n ≥ warmup_s · f_s`` whose target ``n + h`` exists.
- ``relative_rms`` divides by the RMS error of ``none`` on exactly these samples.
- ``us_per_sample`` is the wall time of the whole causal run (vectorised path
  :meth:`~medrob_gym.predictors.base.Predictor.predict_trace`, one core) divided by the samples.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from medrob_gym._validation import check_positive
from medrob_gym.errors import DataError, InvalidArgumentError
from medrob_gym.predictors import ALL_PREDICTORS, PREDICTORS, make_predictor
from medrob_gym.predictors.base import Predictor
from medrob_gym.predictors.metrics import score_prediction
from medrob_gym.signals import Trace, grid_phase_s, resample
from medrob_gym.signals.causal import hold
from medrob_gym.typing import FloatArray

__all__ = [
    "DEFAULT_HORIZONS_MS",
    "DEFAULT_WARMUP_S",
    "EvalResult",
    "evaluate",
    "horizon_samples",
    "protocol_dict",
    "uniform",
]

DEFAULT_HORIZONS_MS: tuple[float, ...] = (200.0, 400.0, 1000.0)
DEFAULT_WARMUP_S = 20.0

PROTOCOL_TEXT = (
    "Each trace is put on a uniform grid at its native rate, each grid point holding the newest "
    "recorded sample at or before it (causal sample-and-hold); horizons are rounded "
    "to whole samples; predictors run causally over the whole trace with fixed default "
    "hyperparameters; the first warmup_s seconds are warm-up (learning allowed, not scored); "
    "metrics use the predictions made after the warm-up whose target exists; relative_rms = "
    "RMS(error)/RMS(error of none) on the same samples; errors are 3-D Euclidean, mm."
)


def uniform(trace: Trace, rate_hz: float | None = None) -> Trace:
    """``trace`` on a uniform grid at its nominal rate (unchanged if already uniform), or at
    ``rate_hz`` (Hz) if given.

    At the nominal rate the grid's phase is :func:`medrob_gym.signals.grid_phase_s`: the one
    that keeps the most recorded samples as they are; at another rate the grid starts at the
    first sample. Each grid point holds the newest recorded sample at or before it (never a
    later one: an interpolated point would contain the next recorded sample, which a real-time
    system has not seen yet at that time).
    """
    if rate_hz is not None:
        rate = check_positive(rate_hz, "rate_hz")
        if abs(rate - trace.sample_rate_hz) > 1e-9 * rate:
            grid = resample(trace, rate)  # the grid times from t_s[0] (and validation)
            held, _ = hold(trace.t_s, trace.position_mm, grid.t_s)
            return Trace(trace.name, grid.t_s, held, rate, trace.source, trace.repairs)
    if trace.is_uniform:
        return trace
    rate = trace.sample_rate_hz
    grid = resample(trace, rate, phase_s=grid_phase_s(trace))  # the grid times (and validation)
    held, _ = hold(trace.t_s, trace.position_mm, grid.t_s)
    return Trace(trace.name, grid.t_s, held, rate, trace.source, trace.repairs)


def horizon_samples(horizon_ms: float, sample_rate_hz: float) -> int:
    """The horizon in whole samples (rounded half up, at least 1)."""
    check_positive(horizon_ms, "horizon_ms")
    return max(1, int(np.floor(float(horizon_ms) * float(sample_rate_hz) / 1000.0 + 0.5 + 1e-9)))


@dataclass
class EvalResult:
    """One (trace, predictor, horizon) run. ``as_dict`` is the JSON schema of ``medrob predict``."""

    trace: str
    predictor: str
    horizon_ms: float
    rmse_mm: float
    relative_rms: float
    max_error_mm: float
    p95_error_mm: float
    jitter_mm: float
    us_per_sample: float
    n_samples: int
    params: dict[str, Any]
    #: the horizon asked for (ms) and the predictions (not part of the JSON)
    requested_ms: float = 0.0
    prediction: FloatArray | None = field(default=None, repr=False)

    def as_dict(self) -> dict[str, Any]:
        keys = (
            "trace",
            "predictor",
            "horizon_ms",
            "rmse_mm",
            "relative_rms",
            "max_error_mm",
            "p95_error_mm",
            "jitter_mm",
            "us_per_sample",
            "n_samples",
            "params",
        )
        return {k: getattr(self, k) for k in keys}


def _json_params(params: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in params.items():
        if isinstance(v, tuple | list):
            out[k] = [x.item() if isinstance(x, np.generic) else x for x in v]
        elif isinstance(v, np.generic):
            out[k] = v.item()
        else:
            out[k] = v
    return out


def check_trace(trace: Trace, warmup_s: float, horizon: int) -> int:
    """The first scored sample of ``trace``, the first ``n ≥ warmup_s · f_s``;
    :class:`DataError` if fewer than two predictions are left to score (one has no jitter)."""
    # ⌈warmup_s · f_s⌉, not round(): round(2.5) = 2 scored a sample inside the warm-up. The
    # product is taken within 1e-9 of an integer as that integer: ExtMarker's rates read as
    # 10.000000000000568 Hz, and 20 s of them is 200 samples, not 201
    x = float(warmup_s) * float(trace.sample_rate_hz)
    start = math.ceil(x - 1e-9 * max(1.0, x))
    if start >= trace.n_samples - horizon - 1:
        raise DataError(
            f"{trace.source or trace.name}: trace is {trace.duration_s:.1f} s long, too short for "
            f"a {warmup_s:g} s warm-up and a {horizon}-sample horizon; use a smaller --warmup-s"
        )
    return start


def evaluate(
    traces: Sequence[Trace],
    predictors: Sequence[str] = tuple(PREDICTORS),
    horizons_ms: Sequence[float] = DEFAULT_HORIZONS_MS,
    warmup_s: float = DEFAULT_WARMUP_S,
    *,
    keep_predictions: bool = False,
    progress: Iterable[Any] | None = None,
    skip_unsupported: bool = False,
    on_skip: Callable[[str], None] | None = None,
    params: Mapping[str, Mapping[str, Any]] | None = None,
) -> list[EvalResult]:
    """Run the protocol (module docstring) on ``traces``; one :class:`EvalResult` per run.

    ``params``: hyperparameters by predictor name that replace its defaults (e.g. ``{"gru":
    {"weights": path}}``); ``medrob predict --gru-weights FILE`` passes gru's.

    ``progress``: an optional tqdm-like object with ``update(n)`` called after each run.
    ``skip_unsupported``: a predictor that refuses a trace's rate or horizon (e.g. ``gru``
    without weights for that rate) is skipped on it, and ``on_skip`` gets the reason; otherwise
    its :class:`InvalidArgumentError`, naming the predictor, trace and horizon, is raised
    before any predictor runs.
    """
    for name in predictors:
        if name not in ALL_PREDICTORS:
            raise InvalidArgumentError(
                f"--predictor: unknown predictor {name!r}; available: {', '.join(ALL_PREDICTORS)}"
            )
    check_positive(warmup_s, "warmup_s", allow_zero=True)
    # every run is built before any runs: a predictor that refuses a trace (its rate or
    # horizon) is skipped, or fails at once naming the trace, not after the runs before it
    runs: list[tuple[Trace, float, int, int, str, Predictor]] = []
    for raw in traces:
        trace = uniform(raw)
        fs = trace.sample_rate_hz
        for hms in horizons_ms:
            h = horizon_samples(hms, fs)
            start = check_trace(trace, warmup_s, h)
            for name in predictors:
                try:
                    predictor = make_predictor(name, h, fs, **(params or {}).get(name, {}))
                except InvalidArgumentError as exc:
                    if not skip_unsupported:
                        raise InvalidArgumentError(
                            f"{name} on {raw.source or raw.name} ({hms:g} ms): {exc}"
                        ) from None
                    if on_skip is not None:
                        on_skip(f"{name} skipped on {trace.name} ({hms:g} ms): {exc}")
                    if progress is not None:
                        progress.update(1)  # type: ignore[attr-defined]
                    continue
                runs.append((trace, float(hms), h, start, name, predictor))
    results: list[EvalResult] = []
    runs.reverse()
    while runs:  # popped: a predictor's state is freed after its run, as before
        trace, hms, h, start, name, predictor = runs.pop()
        fs = trace.sample_rate_hz
        Y = np.asarray(trace.position_mm)
        t0 = time.perf_counter()
        pred = predictor.predict_trace(Y)
        elapsed = time.perf_counter() - t0
        score = score_prediction(Y, pred, h, start)
        results.append(
            EvalResult(
                trace=trace.name,
                predictor=name,
                horizon_ms=round(h * 1000.0 / fs, 6),
                us_per_sample=elapsed / Y.shape[0] * 1e6,
                params=_json_params(predictor.get_params()),
                requested_ms=hms,
                prediction=pred if keep_predictions else None,
                rmse_mm=score.rmse_mm,
                relative_rms=score.relative_rms,
                max_error_mm=score.max_error_mm,
                p95_error_mm=score.p95_error_mm,
                jitter_mm=score.jitter_mm,
                n_samples=score.n_samples,
            )
        )
        if progress is not None:
            progress.update(1)  # type: ignore[attr-defined]
    return results


def protocol_dict(
    traces: Sequence[Trace],
    horizons_ms: Sequence[float],
    warmup_s: float,
    predictors: Sequence[str],
    rate_hz: float | None = None,
) -> dict[str, Any]:
    """The ``"protocol"`` block of the JSON output (``traces`` already at ``rate_hz`` if the
    run asked for one)."""
    rounding = []
    for tr in traces:
        fs = tr.sample_rate_hz  # uniform() keeps the nominal rate
        for hms in horizons_ms:
            h = horizon_samples(hms, fs)
            used = round(h * 1000.0 / fs, 6)
            if abs(used - float(hms)) > 1e-6:
                rounding.append(
                    {"trace": tr.name, "requested_ms": float(hms), "used_ms": used, "samples": h}
                )
    return {
        "description": PROTOCOL_TEXT,
        "warmup_s": float(warmup_s),
        "horizons_ms": [float(h) for h in horizons_ms],
        "predictors": list(predictors),
        "resampling": (
            "causal sample-and-hold onto a uniform grid at each trace's native rate (each grid "
            "point holds the newest recorded sample at or before it), its phase chosen to hit "
            "the most recorded samples"
            if rate_hz is None
            else f"causal sample-and-hold onto a uniform grid at {float(rate_hz):g} Hz from each "
            "trace's first sample (--rate-hz; each grid point holds the newest recorded sample "
            "at or before it)"
        ),
        "rate_hz": None if rate_hz is None else float(rate_hz),
        "sample_rates_hz": {tr.name: tr.sample_rate_hz for tr in traces},
        "horizon_rounding": rounding,
        "error": "3-D Euclidean distance, mm",
        "reference": "none (hold the newest sample)",
        "hyperparameters": "defaults of medrob_gym.predictors, never tuned on the scored part",
    }
