"""Synthetic vs recorded breathing: the cycle statistics of docs/tracking.md (issue 16).

The same estimator on both sides: each trace projected on its principal axis (mm), low-passed
at 1 Hz (order-2 Butterworth, forward-backward: an offline analysis, not a predictor), cycles
cut at end-inhale peaks (``scipy.signal.find_peaks``, prominence 30 % of the 5-95 % range,
peaks >= 1.5 s apart). Per trace: the median period (s) and the coefficient of variation of the
periods; the median cycle amplitude (end-inhale minus the preceding end-exhale, mm) and its
CV; the drift (slope of the end-exhale positions, mm/min); the irregular fraction (cycles
longer than 1.5x the median period plus cycles larger than 1.5x the median amplitude, per
cycle). Reported: median [10th, 90th percentile] over the traces.

Sides: the 12 train recordings of ExtMarker (``split_traces(..., "train")``, the glitches
repaired by the loader), and 40 synthetic train patients as the envs draw them
(``BreathingModel.draw(split_rng("train", k))`` = the ``"literature"`` prior, 120 s at 26 Hz,
0.2 mm noise, the SI axis), and as many drawn from the ``"extmarker"`` prior
(``BREATHING_PRIORS["extmarker"]``, what ``breathing="extmarker"`` gives the Tracking envs),
the calibration this table was made for.
Run: ``python docs/scripts/breathing_stats.py`` (~5 s).
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy.signal import butter, find_peaks, sosfiltfilt

from medrob_gym.errors import DataRepairWarning
from medrob_gym.signals.breathing import BREATHING_PRIORS, BreathingPrior
from medrob_gym.signals.datasets import load_dataset
from medrob_gym.signals.splits import split_rng, split_traces
from medrob_gym.signals.trace import project_1d

KEYS = ("period_s", "period_cv", "amplitude_mm", "amplitude_cv", "drift_mm_per_min", "irregular")


def cycle_stats(t_s: np.ndarray, y_mm: np.ndarray) -> dict[str, float]:
    """The statistics of one 1-D trace (see the module docstring)."""
    fs = 1.0 / float(np.median(np.diff(t_s)))
    z = sosfiltfilt(butter(2, 1.0, fs=fs, output="sos"), y_mm - y_mm.mean())
    prominence = 0.3 * float(np.percentile(z, 95) - np.percentile(z, 5))
    peaks, _ = find_peaks(z, prominence=prominence, distance=int(1.5 * fs))
    troughs, _ = find_peaks(-z, prominence=prominence, distance=int(1.5 * fs))
    periods = np.diff(t_s[peaks])
    amps, rest_t, rest_y = [], [], []
    for p in peaks:
        before = troughs[troughs < p]
        if before.size:
            amps.append(z[p] - z[before[-1]])
            rest_t.append(t_s[before[-1]])
            rest_y.append(y_mm[before[-1]])
    a = np.asarray(amps)
    drift = float(np.polyfit(np.asarray(rest_t) / 60.0, np.asarray(rest_y), 1)[0])
    p_med, a_med = float(np.median(periods)), float(np.median(a))
    irregular = (np.sum(periods > 1.5 * p_med) + np.sum(a > 1.5 * a_med)) / periods.size
    return {
        "period_s": p_med,
        "period_cv": float(periods.std() / periods.mean()),
        "amplitude_mm": a_med,
        "amplitude_cv": float(a.std() / a.mean()),
        "drift_mm_per_min": drift,
        "irregular": float(irregular),
    }


def recorded() -> list[dict[str, float]]:
    rows = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DataRepairWarning)  # the README's glitches, repaired
        traces = split_traces(load_dataset("extmarker"), "train")
    for trace in traces:  # finite by construction (the loader refuses NaN)
        p = project_1d(trace)
        rows.append(cycle_stats(np.asarray(p.t_s), np.asarray(p.position_mm).ravel()))
    return rows


def synthetic(
    prior: BreathingPrior = BREATHING_PRIORS["literature"],
    n: int = 40,
    duration_s: float = 120.0,
    rate_hz: float = 26.0,
) -> list[dict[str, float]]:
    rows = []
    for k in range(n):
        rng = split_rng("train", k)
        trace = prior.draw(rng).sample(duration_s, rate_hz, rng, noise_mm=0.2)
        rows.append(cycle_stats(np.asarray(trace.t_s), np.asarray(trace.position_mm).ravel()))
    return rows


def summary(rows: list[dict[str, float]], key: str) -> str:
    v = np.array([r[key] for r in rows])
    lo, med, hi = np.percentile(v, [10, 50, 90])
    return f"{med:.3g} [{lo:.3g}, {hi:.3g}]"


def main() -> None:
    rec, syn, cal = recorded(), synthetic(), synthetic(BREATHING_PRIORS["extmarker"])
    print(
        f"| statistic | ExtMarker train ({len(rec)} recordings) | synthetic train ({len(syn)}, "
        f'`"literature"`) | synthetic train ({len(cal)}, `"extmarker"`) |'
    )
    print("|---|---:|---:|---:|")
    for key in KEYS:
        print(f"| {key} | {summary(rec, key)} | {summary(syn, key)} | {summary(cal, key)} |")


if __name__ == "__main__":
    main()
