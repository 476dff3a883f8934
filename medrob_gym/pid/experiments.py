"""Identification experiments on the joint: relay feedback and the open-loop step (reaction curve).

Both work only from what a real set-up measures: the commanded torque and the noisy angle.

**Relay feedback** (Åström & Hägglund 1984). A relay u = ±h (with hysteresis ε against noise)
closes the loop around θ = 0; the loop settles into a limit cycle at the frequency where the
plant's phase is −180°. With the describing function of the relay, N(a) = 4h / (π a), the
ultimate gain and period are::

    K_u ≈ 4 h / (π a),   P_u = period of the limit cycle

where a is the amplitude of the angle oscillation. The first half of the record is discarded
(transient); P_u is the mean time between upward relay switches, a the amplitude of the
oscillation's fundamental (first Fourier harmonic over whole periods, robust to sensor noise).
Optionally the relay height is adapted (twice) so that a reaches ``target_amplitude_rad`` (an
auto-tuner's usual first pass), keeping the angle small and well above the noise.

**Open-loop step / reaction curve**. After ``pre_s`` at rest (from which the sensor-noise std
is estimated), a torque step τ₀ is applied. From the record:

* static gain K = θ_ss / τ₀ (rad/N·m; θ_ss = mean angle over the last 20 %), and the gravity-torque
  estimate m g l ≈ τ₀ / sin θ_ss (the static holding torque, solved for m g l);
* FOPDT fit K e^{−Ls} / (T s + 1): T and L by least squares (``scipy.optimize.least_squares``)
  started from the two-point (28.3 % / 63.2 %) method, with K fixed at its static value;
* the tangent at the steepest point (Ziegler–Nichols reaction curve): apparent dead time
  L_tan = t* − θ(t*)/s_max and time constant T_tan = K τ₀ / s_max.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import brentq, least_squares

from medrob_gym._validation import check_positive
from medrob_gym.errors import InvalidArgumentError
from medrob_gym.pid.plant import JointParams
from medrob_gym.pid.simulate import PlantArrays, simulate_open_loop, simulate_relay
from medrob_gym.typing import FloatArray

__all__ = [
    "IDENTIFICATION_FEATURES",
    "Identification",
    "RelayResult",
    "StepResult",
    "analyse_relay",
    "fit_fopdt",
    "identify",
    "joint_frequency_response",
    "relay_experiment",
    "relay_feedback_linear",
    "step_experiment",
    "ultimate_point",
]

Plant = JointParams | Sequence[JointParams] | PlantArrays


@dataclass(frozen=True)
class RelayResult:
    """Outcome of a relay-feedback experiment."""

    relay_height_nm: float
    hysteresis_rad: float
    #: amplitude a of the angle limit cycle (fundamental), rad
    amplitude_rad: float
    #: period of the limit cycle ≈ ultimate period P_u, s
    period_s: float
    #: measured angle, rad, and relay torque, N·m, sampled every dt_s
    y_rad: FloatArray
    u_nm: FloatArray
    dt_s: float

    @property
    def ultimate_gain(self) -> float:
        """K_u ≈ 4 h / (π a), N·m/rad."""
        return 4.0 * self.relay_height_nm / (np.pi * self.amplitude_rad)

    @property
    def ultimate_period_s(self) -> float:
        return self.period_s


@dataclass(frozen=True)
class StepResult:
    """Outcome of an open-loop torque step test, with its FOPDT and reaction-curve fits."""

    step_torque_nm: float
    #: sensor-noise std estimated from the rest segment, rad
    noise_std_rad: float
    final_angle_rad: float
    #: FOPDT static gain K, rad/(N·m)
    gain_rad_per_nm: float
    #: FOPDT time constant T, s
    time_constant_s: float
    #: FOPDT dead time L, s
    dead_time_s: float
    #: steepest slope of the angle, rad/s
    max_slope_rads: float
    #: reaction-curve (tangent) apparent dead time, s
    tangent_dead_time_s: float
    #: reaction-curve (tangent) time constant, s
    tangent_time_constant_s: float
    #: measured angle after the step, rad (t = 0 at the step), sampled every dt_s
    y_rad: FloatArray
    dt_s: float

    @property
    def gravity_torque_estimate_nm(self) -> float:
        """m g l ≈ τ₀ / sin θ_ss (N·m), from the static holding-torque balance."""
        s = np.sin(np.clip(self.final_angle_rad, 1e-6, np.pi / 2))
        return float(self.step_torque_nm / s)


def analyse_relay(
    y: FloatArray, u: FloatArray, dt_s: float, *, discard: float = 0.5
) -> tuple[float, float]:
    """(amplitude a, period P) of a relay limit cycle, from the record after ``discard``·n."""
    start = int(discard * len(y))
    up = np.flatnonzero((u[start + 1 :] > 0) & (u[start:-1] <= 0)) + start + 1
    if len(up) < 3:
        raise InvalidArgumentError(
            "relay: fewer than 2 whole limit-cycle periods (3 upward relay switches) in the "
            "analysed record; "
            "increase duration_s or the relay height"
        )
    period = float(np.diff(up).mean() * dt_s)
    seg = y[up[0] : up[-1]]
    t = np.arange(len(seg)) * dt_s
    w = 2 * np.pi / period
    seg = seg - seg.mean()
    c = 2.0 / len(seg) * np.abs(np.sum(seg * np.exp(-1j * w * t)))
    return float(c), period


def relay_experiment(
    plant: JointParams,
    *,
    relay_height_nm: float = 1.0,
    hysteresis_rad: float = 0.0,
    duration_s: float = 4.0,
    target_amplitude_rad: float | None = 0.02,
    max_height_fraction: float = 0.8,
    max_duration_s: float = 32.0,
    dt_s: float = 1e-3,
    rng: np.random.Generator | None = None,
) -> RelayResult:
    """Run a relay-feedback experiment on ``plant`` and estimate (K_u, P_u).

    With ``target_amplitude_rad``, a first pass with ``relay_height_nm`` measures the amplitude
    and two more passes rescale the height towards ``target_amplitude_rad`` (capped at
    ``max_height_fraction`` of the torque limit); the last pass is returned. A pass whose
    analysed half holds fewer than 2 whole limit-cycle periods (3 upward relay switches; a
    lightly damped joint's cycle is slower) is run again with twice the duration, up to
    ``max_duration_s``; passes that succeed at ``duration_s`` are unchanged by this.
    """
    check_positive(relay_height_nm, "relay_height_nm")
    h = relay_height_nm
    passes = 1 if target_amplitude_rad is None else 3
    for p in range(passes):
        dur = check_positive(duration_s, "duration_s")
        while True:
            _, y, u = simulate_relay(
                plant, h, dur, hysteresis_rad=hysteresis_rad, dt_s=dt_s, rng=rng
            )
            try:
                a, period = analyse_relay(y[0], u[0], dt_s)
                break
            except InvalidArgumentError:
                if 2 * dur > max_duration_s:
                    raise InvalidArgumentError(
                        f"relay: fewer than 2 whole limit-cycle periods (3 upward relay "
                        f"switches) in the analysed half of "
                        f"{dur:g} s of relay feedback (max_duration_s) on {plant}; the joint "
                        "does not settle into a limit cycle"
                    ) from None
                dur *= 2
        if p < passes - 1 and target_amplitude_rad is not None:
            h_new = h * check_positive(target_amplitude_rad, "target_amplitude_rad") / a
            h = float(np.clip(h_new, 0.05, max_height_fraction * plant.torque_limit_nm))
    return RelayResult(h, float(hysteresis_rad), a, period, y[0], u[0], dt_s)


def relay_feedback_linear(
    num: Sequence[float],
    den: Sequence[float],
    *,
    delay_s: float = 0.0,
    relay_height: float = 1.0,
    hysteresis: float = 0.0,
    duration_s: float = 40.0,
    dt_s: float = 1e-2,
) -> RelayResult:
    """Relay feedback on any linear plant num(s)/den(s) e^{−s·delay}, sampled like the joint's.

    The same discrete loop as the compiled joint kernel (relay on the sampled output, zero-order
    hold, a delay of round(delay/dt) samples), but on an exactly discretised state-space model
    (``scipy.signal.cont2discrete``), so relay identification can be checked against the
    analytic ultimate point of textbook plants. A plain Python loop: for validation, not speed.
    """
    from scipy.signal import cont2discrete, tf2ss

    a_c, b_c, c_c, d_c = tf2ss(num, den)
    a_d, b_d, c_d, d_d, _ = cont2discrete((a_c, b_c, c_c, d_c), dt_s, method="zoh")
    n = round(check_positive(duration_s, "duration_s") / dt_s)
    d = round(delay_s / dt_s)
    x = np.zeros(a_d.shape[0])
    buf = np.zeros(d + 1)
    y = np.empty(n)
    u = np.empty(n)
    state = 1.0
    applied = 0.0
    for k in range(n):
        yk = float((c_d @ x)[0]) + float(d_d[0, 0]) * applied
        y[k] = yk
        if state > 0 and yk > hysteresis:
            state = -1.0
        elif state < 0 and yk < -hysteresis:
            state = 1.0
        u[k] = state * relay_height
        buf[k % (d + 1)] = u[k]
        applied = buf[(k + 1) % (d + 1)] if d > 0 else u[k]
        x = a_d @ x + b_d[:, 0] * applied
    a, period = analyse_relay(y, u, dt_s)
    return RelayResult(relay_height, hysteresis, a, period, y, u, dt_s)


def fit_fopdt(
    y: FloatArray, dt_s: float, step: float, *, gain: float | None = None
) -> tuple[float, float, float]:
    """Fit K e^{−Ls}/(Ts + 1) to a step response ``y`` (t = 0 at the step of size ``step``).

    Returns (K, T, L). K defaults to the mean of the last 20 % divided by ``step``; T and L are
    least-squares fits started from the two-point (28.3 % / 63.2 %) method.
    """
    n = len(y)
    t = np.arange(n) * dt_s
    yss = float(np.mean(y[-max(1, n // 5) :]))
    k = yss / step if gain is None else gain
    if k * step == 0:
        raise InvalidArgumentError("step response: zero steady-state change; cannot fit")
    frac = y / (k * step)
    i28 = int(np.argmax(frac >= 0.283))
    i63 = int(np.argmax(frac >= 0.632))
    t0 = max(1.5 * (t[i63] - t[i28]), dt_s)
    l0 = float(np.clip(t[i63] - t0, 0.0, t[-1] / 2))
    dec = slice(None, None, 4)
    tt, yy = t[dec], frac[dec]

    def resid(p: FloatArray) -> FloatArray:
        tau, dead = p
        return np.where(tt > dead, 1.0 - np.exp(-(tt - dead) / tau), 0.0) - yy

    sol = least_squares(
        resid, x0=[t0, l0], bounds=([dt_s, 0.0], [max(10 * t[-1], 2 * t0), t[-1] / 2])
    )
    return float(k), float(sol.x[0]), float(sol.x[1])


def step_experiment(
    plant: JointParams,
    *,
    step_torque_nm: float = 0.5,
    duration_s: float = 10.0,
    max_duration_s: float = 80.0,
    pre_s: float = 0.2,
    dt_s: float = 1e-3,
    rng: np.random.Generator | None = None,
) -> StepResult:
    """Apply a torque step to ``plant`` at rest and fit FOPDT and reaction-curve models.

    The record lasts ``duration_s``; while it has not settled (the mean of its last 10 %
    differs by more than 0.5 % from that of the 10 % before), the test is repeated with twice
    the duration, up to ``max_duration_s`` (slow, low-gravity joints).
    """
    check_positive(step_torque_nm, "step_torque_nm")
    n_pre = round(check_positive(pre_s, "pre_s") / dt_s)
    dur = check_positive(duration_s, "duration_s")
    while True:
        n = round(dur / dt_s)
        torque = np.concatenate([np.zeros(n_pre), np.full(n, step_torque_nm)])
        _, y_all, _ = simulate_open_loop(plant, torque, dt_s=dt_s, rng=rng)
        y = y_all[0, n_pre:]
        w = max(1, n // 10)
        end, before = float(np.mean(y[-w:])), float(np.mean(y[-2 * w : -w]))
        if abs(end - before) <= 5e-3 * abs(end) or 2 * dur > max_duration_s:
            break
        dur *= 2
    noise = float(np.std(y_all[0, :n_pre]))
    k, tc, dead = fit_fopdt(y, dt_s, step_torque_nm)
    # reaction curve: tangent at the steepest point of the (lightly smoothed) response
    win = 11
    ys = np.convolve(y, np.ones(win) / win, mode="same")
    slope = np.gradient(ys, dt_s)
    slope[: win // 2] = slope[-(win // 2) :] = 0.0
    i = int(np.argmax(slope))
    s_max = float(max(slope[i], 1e-12))
    l_tan = float(max(i * dt_s - ys[i] / s_max, 0.0))
    t_tan = float(k * step_torque_nm / s_max)
    yss = k * step_torque_nm
    return StepResult(step_torque_nm, noise, yss, k, tc, dead, s_max, l_tan, t_tan, y, dt_s)


def joint_frequency_response(
    plant: JointParams, w_rads: FloatArray, *, extra_delay_s: float = 0.0
) -> NDArray[np.complex128]:
    """G(jω) = e^{−jω(L + extra)} / (I (jω)² + b jω + m g l) of the small-angle joint."""
    inertia, b, k = plant.linearised()
    s = 1j * np.asarray(w_rads, dtype=np.complex128)
    delay = plant.motor_delay_s + extra_delay_s
    return np.asarray(np.exp(-s * delay) / (inertia * s**2 + b * s + k), dtype=np.complex128)


def ultimate_point(
    freq_response: Callable[[FloatArray], NDArray[np.complex128]],
    *,
    w_lo: float = 1e-2,
    w_hi: float = 1e4,
) -> tuple[float, float]:
    """Analytic ultimate gain and period (K_u, P_u) of a stable linear plant.

    The lowest frequency ω_u where the (unwrapped) phase of G(jω) crosses −π;
    K_u = 1 / |G(jω_u)|, P_u = 2π / ω_u.
    """
    w = np.geomspace(w_lo, w_hi, 20000)
    ph = np.unwrap(np.angle(freq_response(w)))
    idx = np.flatnonzero((ph[:-1] > -np.pi) & (ph[1:] <= -np.pi))
    if len(idx) == 0:
        raise InvalidArgumentError("freq_response: the phase never crosses −180°")
    i = int(idx[0])
    ph0 = ph[i]

    def f(x: float) -> float:
        p = np.angle(freq_response(np.array([x]))[0] / freq_response(np.array([w[i]]))[0])
        return float(ph0 + p + np.pi)

    wu = float(brentq(f, w[i], w[i + 1], xtol=1e-12))
    ku = 1.0 / float(np.abs(freq_response(np.array([wu]))[0]))
    return ku, 2 * np.pi / wu


#: names of :attr:`Identification.features`, in the env's observation order
IDENTIFICATION_FEATURES: tuple[str, ...] = (
    "relay_height_nm",
    "relay_amplitude_rad",
    "ultimate_gain",
    "ultimate_period_s",
    "step_torque_nm",
    "fopdt_gain_rad_per_nm",
    "fopdt_time_constant_s",
    "fopdt_dead_time_s",
    "tangent_dead_time_s",
    "tangent_time_constant_s",
    "gravity_torque_estimate_nm",
    "noise_std_rad",
)


@dataclass(frozen=True)
class Identification:
    """Both experiments on one joint: the step test first, then the relay test (whose
    hysteresis is 3 × the noise std estimated at rest during the step test)."""

    step: StepResult
    relay: RelayResult

    @property
    def features(self) -> dict[str, float]:
        s, r = self.step, self.relay
        return {
            "relay_height_nm": r.relay_height_nm,
            "relay_amplitude_rad": r.amplitude_rad,
            "ultimate_gain": r.ultimate_gain,
            "ultimate_period_s": r.period_s,
            "step_torque_nm": s.step_torque_nm,
            "fopdt_gain_rad_per_nm": s.gain_rad_per_nm,
            "fopdt_time_constant_s": s.time_constant_s,
            "fopdt_dead_time_s": s.dead_time_s,
            "tangent_dead_time_s": s.tangent_dead_time_s,
            "tangent_time_constant_s": s.tangent_time_constant_s,
            "gravity_torque_estimate_nm": s.gravity_torque_estimate_nm,
            "noise_std_rad": s.noise_std_rad,
        }


def identify(
    plant: JointParams,
    *,
    step_torque_nm: float = 0.5,
    step_duration_s: float = 10.0,
    relay_duration_s: float = 4.0,
    relay_target_amplitude_rad: float = 0.02,
    dt_s: float = 1e-3,
    rng: np.random.Generator | None = None,
) -> Identification:
    """Run the step test and then the relay test on ``plant`` (measurements only).

    The step torque must stay below the joint's gravity torque ``m g l``: above it no angle
    holds the torque (``m g l sin θ = τ`` has no solution) and the joint swings over.
    """
    if step_torque_nm >= plant.gravity_torque_nm:
        raise InvalidArgumentError(
            f"plant: the step test's torque {step_torque_nm:g} N·m is not below the joint's "
            f"gravity torque m g l = {plant.gravity_torque_nm:.3g} N·m, so the joint swings over "
            "instead of settling; give a heavier or longer link (mass_kg · length_m), or a "
            "smaller step_torque_nm"
        )
    step = step_experiment(
        plant, step_torque_nm=step_torque_nm, duration_s=step_duration_s, dt_s=dt_s, rng=rng
    )
    relay = relay_experiment(
        plant,
        hysteresis_rad=3.0 * step.noise_std_rad,
        duration_s=relay_duration_s,
        target_amplitude_rad=relay_target_amplitude_rad,
        dt_s=dt_s,
        rng=rng,
    )
    return Identification(step, relay)
