"""Classical PID tuning rules, returning parallel-form gains (K_p, K_i, K_d).

The rules are stated for the ideal (ISA) form K_c (1 + 1/(T_i s) + T_d s); the parallel gains
are K_p = K_c, K_i = K_c / T_i, K_d = K_c T_d (N·m/rad, N·m/(rad·s), N·m·s/rad for the joint).

* :func:`ziegler_nichols_relay` — Ziegler & Nichols (1942) ultimate-sensitivity rule, with
  (K_u, P_u) from a relay experiment (Åström & Hägglund 1984): K_c = 0.6 K_u, T_i = P_u / 2,
  T_d = P_u / 8.
* :func:`ziegler_nichols_step` — Z–N reaction-curve rule from the tangent fit (K, T, L):
  a = K L / T, K_c = 1.2 / a, T_i = 2 L, T_d = L / 2.
* :func:`cohen_coon` — Cohen & Coon (1953) PID for an FOPDT model:
  K_c = (T / (K L)) (4/3 + L / (4T)), T_i = L (32 + 6 L/T) / (13 + 8 L/T),
  T_d = 4 L / (11 + 2 L/T).
* :func:`simc` — Skogestad's SIMC (2003) for an FOPDT model, with the closed-loop time
  constant τ_c (default τ_c = L, "tight control"): K_c = T / (K (τ_c + L)),
  T_i = min(T, 4 (τ_c + L)). SIMC is a PI rule for FOPDT models (T_d = 0); with
  ``second_time_constant_s`` (an SOPDT model) it adds T_d = τ₂ (the series-form
  derivative, converted to parallel form).
"""

from __future__ import annotations

import numpy as np

from medrob_gym._validation import check_positive
from medrob_gym.errors import InvalidArgumentError
from medrob_gym.typing import FloatArray

__all__ = [
    "RULES",
    "cohen_coon",
    "ideal_to_parallel",
    "rule_gains",
    "simc",
    "ziegler_nichols_relay",
    "ziegler_nichols_step",
]


def ideal_to_parallel(kc: float, ti: float, td: float) -> FloatArray:
    """(K_p, K_i, K_d) = (K_c, K_c / T_i, K_c T_d); T_i = inf means no integral action."""
    return np.array([kc, 0.0 if np.isinf(ti) else kc / ti, kc * td])


def ziegler_nichols_relay(ultimate_gain: float, ultimate_period_s: float) -> FloatArray:
    """Z–N PID from the ultimate gain K_u and period P_u."""
    ku = check_positive(ultimate_gain, "ultimate_gain")
    pu = check_positive(ultimate_period_s, "ultimate_period_s")
    return ideal_to_parallel(0.6 * ku, pu / 2.0, pu / 8.0)


def ziegler_nichols_step(gain: float, time_constant_s: float, dead_time_s: float) -> FloatArray:
    """Z–N reaction-curve PID from the tangent fit (K, T, L)."""
    k = check_positive(gain, "gain")
    t = check_positive(time_constant_s, "time_constant_s")
    l_ = check_positive(dead_time_s, "dead_time_s")
    a = k * l_ / t
    return ideal_to_parallel(1.2 / a, 2.0 * l_, 0.5 * l_)


def cohen_coon(gain: float, time_constant_s: float, dead_time_s: float) -> FloatArray:
    """Cohen–Coon PID from an FOPDT model (K, T, L)."""
    k = check_positive(gain, "gain")
    t = check_positive(time_constant_s, "time_constant_s")
    l_ = check_positive(dead_time_s, "dead_time_s")
    r = l_ / t
    kc = (t / (k * l_)) * (4.0 / 3.0 + r / 4.0)
    ti = l_ * (32.0 + 6.0 * r) / (13.0 + 8.0 * r)
    td = 4.0 * l_ / (11.0 + 2.0 * r)
    return ideal_to_parallel(kc, ti, td)


def simc(
    gain: float,
    time_constant_s: float,
    dead_time_s: float,
    *,
    tau_c_s: float | None = None,
    second_time_constant_s: float = 0.0,
) -> FloatArray:
    """SIMC PI (or series PID with an SOPDT's second time constant) from (K, T, L)."""
    k = check_positive(gain, "gain")
    t = check_positive(time_constant_s, "time_constant_s")
    l_ = check_positive(dead_time_s, "dead_time_s")
    tc = l_ if tau_c_s is None else check_positive(tau_c_s, "tau_c_s")
    t2 = check_positive(second_time_constant_s, "second_time_constant_s", allow_zero=True)
    kc = t / (k * (tc + l_))
    ti = min(t, 4.0 * (tc + l_))
    # series form Kc (1 + 1/(Ti s))(1 + Td s) -> ideal form (Åström & Hägglund)
    f = 1.0 + t2 / ti
    return ideal_to_parallel(kc * f, ti * f, t2 / f)


#: the smallest dead time handed to the FOPDT rules (one controller sample would be 1 ms)
_MIN_DEAD_TIME_S = 1e-3
#: the rules :func:`rule_gains` knows
RULES: tuple[str, ...] = ("ziegler-nichols", "zn-step", "cohen-coon", "simc")


def rule_gains(rule: str, f: dict[str, float]) -> FloatArray:
    """Gains (K_p, K_i, K_d) of the rule named ``rule`` (one of :data:`RULES`) from the features.

    ``f`` holds the identification features of ``PIDTuning-v0`` (``info["identification"]``):
    the relay's ultimate gain and period, the tangent and least-squares FOPDT fits. Dead times
    below one controller sample (1 ms) are raised to it, so the FOPDT rules stay finite.
    """
    if rule == "ziegler-nichols":
        return ziegler_nichols_relay(f["ultimate_gain"], f["ultimate_period_s"])
    if rule == "zn-step":
        return ziegler_nichols_step(
            f["fopdt_gain_rad_per_nm"],
            f["tangent_time_constant_s"],
            max(f["tangent_dead_time_s"], _MIN_DEAD_TIME_S),
        )
    k, t, dead = (
        f["fopdt_gain_rad_per_nm"],
        f["fopdt_time_constant_s"],
        max(f["fopdt_dead_time_s"], _MIN_DEAD_TIME_S),
    )
    if rule == "cohen-coon":
        return cohen_coon(k, t, dead)
    if rule == "simc":
        return simc(k, t, dead)
    raise InvalidArgumentError(f"rule: unknown tuning rule {rule!r}")
