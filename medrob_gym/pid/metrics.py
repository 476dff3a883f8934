"""Step-response metrics and the tuning cost, vectorised over a batch of responses.

Every metric is computed on the *true* joint angle θ of a :class:`~medrob_gym.pid.simulate.Response`
(what a precise test-bench encoder would record; the controller itself sees the noisy angle).
The response has two segments: the setpoint step (t < t_d) and the load disturbance (t ≥ t_d).

====================  =====================================================================
metric                definition
====================  =====================================================================
``iae``               ∫ |e| dt over the whole response, rad·s
``itae``              ∫ τ |e| dt, τ = time since the segment's event (step at 0, load at t_d):
                      each segment is weighted from its own start, rad·s²
``overshoot_pct``     max(0, peak of θ beyond r during the step segment) / |r| · 100, %
``rise_time_s``       10 % → 90 % of the step (t_d when 90 % is never reached), s
``settling_time_s``   last time |e| > 2 % of |r| in the step segment (+ one sample), s
``steady_state_error_rad``  |mean e| over the last 10 % of the response (after the load), rad
``saturation_fraction``  fraction of samples with the torque at its limit
``disturbance_peak_rad``  max |e| after the load step, rad
``unstable``          1.0 if, in the last 10 % of the response, the loop has diverged (went
                      over the top), never settled (|e| above 50 % of |r|), limit-cycles
                      (peak-to-peak e above 20 % of |r|) or bangs against the torque limit
                      (saturated more than half of the time); else 0.0
====================  =====================================================================

The **cost** (lower is better; the env's reward is its improvement)::

    cost = log10(max(ITAE, itae_floor) / itae_ref) + w_os · min(overshoot_pct, 100) / 100
           + w_sat · saturation_fraction

with ``itae_ref = 1e-3 rad·s²``, ``itae_floor = 1e-6 rad·s²``, ``w_os = 1``, ``w_sat = 1``;
an unstable response costs :func:`unstable_cost` (that of an error stuck at the full step for the
whole response, plus both penalties at their maximum). Cost is clipped to
[log10(itae_floor / itae_ref), unstable_cost], so it is always finite.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from medrob_gym.pid.simulate import Response, StepScenario
from medrob_gym.typing import FloatArray

__all__ = [
    "METRIC_NAMES",
    "CostWeights",
    "response_cost",
    "response_metrics",
    "unstable_cost",
]


#: metric names in the env's observation order
METRIC_NAMES: tuple[str, ...] = (
    "iae",
    "itae",
    "overshoot_pct",
    "rise_time_s",
    "settling_time_s",
    "steady_state_error_rad",
    "saturation_fraction",
)

_SETTLE_BAND = 0.02
_UNSTABLE_BAND = 0.5
_CYCLE_BAND = 0.2
_TAIL = 0.1


@dataclass(frozen=True)
class CostWeights:
    """Weights of the tuning cost (see the module docstring)."""

    overshoot: float = 1.0
    saturation: float = 1.0
    itae_ref: float = 1e-3
    itae_floor: float = 1e-6


@njit(cache=True)
def _metrics_kernel(  # type: ignore[no-untyped-def]
    theta, torque, ref, limit, diverged, kd, dt, r, tail, out
):  # fmt: skip
    """One pass per response; out[:, j] = iae, itae, overshoot, rise, settling, sse,
    disturbance peak, unstable (compiled: ~30 NumPy reductions per env step cost more than
    the simulation itself)."""
    n_batch, n = theta.shape
    amp = abs(r)
    sgn = 1.0 if r > 0 else -1.0
    t_cap = kd * dt
    for i in range(n_batch):
        iae = 0.0
        itae = 0.0
        peak = -np.inf
        t10 = -1
        t90 = -1
        last_out = -1
        finite = True
        for k in range(n):
            e = ref[k] - theta[i, k]
            if not np.isfinite(e):
                finite = False
                e = np.pi
            ae = abs(e)
            iae += ae
            itae += ae * ((k if k < kd else k - kd) * dt)
            if k < kd:
                prog = sgn * theta[i, k]
                peak = max(peak, prog)
                if t10 < 0 and prog >= 0.1 * amp:
                    t10 = k
                if t90 < 0 and prog >= 0.9 * amp:
                    t90 = k
                if ae > _SETTLE_BAND * amp:
                    last_out = k
        dist_peak = 0.0
        for k in range(kd, n):
            dist_peak = max(dist_peak, abs(ref[k] - theta[i, k]))
        e_sum = 0.0
        e_max = -np.inf
        e_min = np.inf
        n_lim = 0
        for k in range(n - tail, n):
            e = ref[k] - theta[i, k]
            e_sum += e
            e_max = max(e_max, e)
            e_min = min(e_min, e)
            if limit[i] > 0 and abs(torque[i, k]) >= limit[i] * (1.0 - 1e-12):
                n_lim += 1
        rise = t_cap if t90 < 0 else max((t90 - max(t10, 0)) * dt, 0.0)
        settling = 0.0 if last_out < 0 else min((last_out + 1) * dt, t_cap)
        unstable = (
            diverged[i]
            or not finite
            or max(abs(e_max), abs(e_min)) > _UNSTABLE_BAND * amp
            or (e_max - e_min) > _CYCLE_BAND * amp
            or n_lim > 0.5 * tail
        )
        out[i, 0] = iae * dt
        out[i, 1] = itae * dt
        out[i, 2] = max(peak - amp, 0.0) / amp * 100.0
        out[i, 3] = rise
        out[i, 4] = settling
        out[i, 5] = abs(e_sum / tail)
        out[i, 6] = dist_peak
        out[i, 7] = 1.0 if unstable else 0.0


def response_metrics(resp: Response, scenario: StepScenario) -> dict[str, FloatArray]:
    """Every metric of the module table, each an array (N,)."""
    theta = np.ascontiguousarray(resp.theta_rad, dtype=np.float64)
    n_batch, n = theta.shape
    limit = (
        np.zeros(n_batch)
        if resp.torque_limit_nm is None
        else np.ascontiguousarray(resp.torque_limit_nm, dtype=np.float64)
    )
    out = np.empty((n_batch, 8))
    _metrics_kernel(
        theta,
        np.ascontiguousarray(resp.torque_nm, dtype=np.float64),
        np.ascontiguousarray(resp.reference_rad, dtype=np.float64),
        limit,
        np.ascontiguousarray(resp.diverged, dtype=np.bool_),
        scenario.disturbance_step,
        float(scenario.dt_s),
        float(scenario.setpoint_rad),
        max(1, round(_TAIL * n)),
        out,
    )
    return {
        "iae": out[:, 0],
        "itae": out[:, 1],
        "overshoot_pct": out[:, 2],
        "rise_time_s": out[:, 3],
        "settling_time_s": out[:, 4],
        "steady_state_error_rad": out[:, 5],
        "saturation_fraction": np.asarray(resp.saturation_fraction, dtype=np.float64),
        "disturbance_peak_rad": out[:, 6],
        "unstable": out[:, 7],
    }


def itae_cap(scenario: StepScenario) -> float:
    """ITAE of an error stuck at the full step for the whole response (rad·s²)."""
    t1 = scenario.disturbance_time_s
    t2 = scenario.duration_s - t1
    return abs(scenario.setpoint_rad) * (t1**2 + t2**2) / 2.0


def unstable_cost(scenario: StepScenario, weights: CostWeights | None = None) -> float:
    """Cost of an unstable response (the largest cost)."""
    w = weights or CostWeights()
    return float(np.log10(itae_cap(scenario) / w.itae_ref) + w.overshoot * 1.0 + w.saturation)


def response_cost(
    metrics: dict[str, FloatArray], scenario: StepScenario, weights: CostWeights | None = None
) -> FloatArray:
    """The documented cost of each response (N,); finite for any response."""
    w = weights or CostWeights()
    itae = np.nan_to_num(metrics["itae"], nan=np.inf)
    c = (
        np.log10(np.maximum(itae, w.itae_floor) / w.itae_ref)
        + w.overshoot * np.minimum(metrics["overshoot_pct"], 100.0) / 100.0
        + w.saturation * metrics["saturation_fraction"]
    )
    hi = unstable_cost(scenario, w)
    c = np.where(metrics["unstable"] > 0, hi, c)
    return np.clip(c, np.log10(w.itae_floor / w.itae_ref), hi)
