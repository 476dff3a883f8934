"""Closed-form checks of the PID step-response metrics, the cost and the identification
experiments, written against the survivors of a mutation run (``make mutation``).

The metric tests use hand-made angle traces (staircases, a constant error, a ripple) and the
setpoint r = 25/32 rad, for which every band of the module docstring (2 %, 10 %, 20 %, 50 %,
90 % of |r|) is an exact binary fraction: a sample can sit exactly on a band's edge, so the
strict / non-strict comparisons of the documented definitions are checked too.
"""

from __future__ import annotations

import numpy as np
import pytest

from medrob_gym.errors import InvalidArgumentError
from medrob_gym.pid import (
    CostWeights,
    JointParams,
    Response,
    StepScenario,
    fit_fopdt,
    identify,
    joint_frequency_response,
    relay_experiment,
    relay_feedback_linear,
    response_cost,
    response_metrics,
    simulate_open_loop,
    simulate_relay,
    step_experiment,
    ultimate_point,
    unstable_cost,
)
from medrob_gym.pid.experiments import analyse_relay

R = 25 / 32  # 0.78125 rad: 2 % = 1/64, 10 % = 5/64, 20 % = 5/32, 50 % = 25/64, 90 % = 45/64
SC = StepScenario(setpoint_rad=R, duration_s=1.0, disturbance_time_s=0.5)
N, KD, TAIL = SC.n_steps, SC.disturbance_step, 100  # 1000 samples, load at 500, last 10 %
DT = SC.dt_s


def _metrics(
    theta: np.ndarray,
    sc: StepScenario = SC,
    *,
    torque: np.ndarray | None = None,
    limit: float | None = None,
    diverged: bool = False,
) -> dict[str, float]:
    """Metrics of one hand-made angle trace (no saturation unless ``torque``/``limit``)."""
    n = len(theta)
    resp = Response(
        sc.time_s(),
        theta[None],
        np.zeros((1, n)) if torque is None else torque[None],
        sc.reference_rad(),
        np.zeros(1),
        np.array([diverged]),
        None if limit is None else np.array([limit]),
    )
    return {k: float(v[0]) for k, v in response_metrics(resp, sc).items()}


def _at_setpoint() -> np.ndarray:
    return np.full(N, R)


# ----------------------------------------------------------------------------- rise time


def test_a_response_already_at_the_setpoint_has_zero_rise_settling_and_error() -> None:
    # catches: t90 re-armed when it is 0 (t90 <= 0 / < 1), rise t_d for t90 = 0, a settling
    # time of one sample (or 1 s) when |e| never leaves the 2 % band
    m = _metrics(_at_setpoint())
    assert m["rise_time_s"] == 0.0
    assert m["settling_time_s"] == 0.0
    assert m["overshoot_pct"] == 0.0
    assert m["iae"] == 0.0 and m["itae"] == 0.0
    assert m["steady_state_error_rad"] == 0.0 and m["disturbance_peak_rad"] == 0.0
    assert m["unstable"] == 0.0


def test_rise_time_counts_samples_exactly_at_10_and_90_percent() -> None:
    # 0 until k = 100, exactly 10 % until 300, 50 % until 400, exactly 90 % until 450, then r:
    # 10 % is reached at k = 100 and 90 % at k = 400, so rise = 300 samples
    # catches: prog > 0.1 |r| (t10 = 300) and prog > 0.9 |r| (t90 never: rise = t_d)
    theta = _at_setpoint()
    theta[:100] = 0.0
    theta[100:300] = 0.1 * R
    theta[300:400] = 0.5 * R
    theta[400:450] = 0.9 * R
    m = _metrics(theta)
    assert m["rise_time_s"] == pytest.approx(300 * DT, rel=1e-12)
    # |e| = 10 % > 2 % until k = 449: settled from sample 450 on
    assert m["settling_time_s"] == pytest.approx(450 * DT, rel=1e-12)


def test_rise_time_starts_at_sample_0_when_the_response_starts_above_10_percent() -> None:
    # half the step from k = 0, the full step from k = 200: t10 = 0, t90 = 200
    # catches: t10 re-armed while it is 0 (t10 <= 0 / < 1) and max(t10, 1): rise 199 samples
    theta = _at_setpoint()
    theta[:200] = 0.5 * R
    m = _metrics(theta)
    assert m["rise_time_s"] == pytest.approx(200 * DT, rel=1e-12)
    assert m["settling_time_s"] == pytest.approx(200 * DT, rel=1e-12)


def test_rise_time_is_the_load_time_when_90_percent_is_never_reached() -> None:
    # 50 % of the step during the whole step segment: rise = t_d = kd dt = 0.5 s (docstring)
    # catches: the cap computed as kd / dt, and rise = 0 when 90 % is never reached
    theta = _at_setpoint()
    theta[:KD] = 0.5 * R
    m = _metrics(theta)
    assert m["rise_time_s"] == pytest.approx(0.5, rel=1e-12)
    assert m["settling_time_s"] == pytest.approx(0.5, rel=1e-12)


# ----------------------------------------------------------------------------- settling


def test_settling_time_is_one_sample_after_the_last_sample_outside_the_band() -> None:
    # catches: (last_out - 1) dt, (last_out + 2) dt, |e| >= 2 % (a sample on the band edge
    # counted as outside), and last_out = 0 treated as "never outside"
    theta = _at_setpoint()
    theta[:250] = R - 2 / 64  # |e| = 4 % of |r|: outside until k = 249
    assert _metrics(theta)["settling_time_s"] == pytest.approx(250 * DT, rel=1e-12)
    only_first = _at_setpoint()
    only_first[0] = 0.0
    assert _metrics(only_first)["settling_time_s"] == pytest.approx(DT, rel=1e-12)
    # exactly on the 2 % edge (|e| = 1/64 = 2 % of |r|) is inside the band
    edge = only_first.copy()
    edge[1:300] = R - 1 / 64
    assert R - edge[1] == 0.02 * R  # the trace really sits on the edge
    assert _metrics(edge)["settling_time_s"] == pytest.approx(DT, rel=1e-12)
    # an error after the load step does not count for settling (step segment only)
    late = only_first.copy()
    late[KD : KD + 100] = R - 0.2 * R
    assert _metrics(late)["settling_time_s"] == pytest.approx(DT, rel=1e-12)


# ----------------------------------------------------------------------------- overshoot


def test_overshoot_is_the_step_segment_peak_beyond_the_setpoint_in_percent() -> None:
    # a peak of 1.25 r at k = 100: overshoot 25 % exactly; a larger peak after the load step
    # (2 r, before the tail) does not count
    theta = _at_setpoint()
    theta[100] = 1.25 * R
    theta[KD + 10] = 2.0 * R
    m = _metrics(theta)
    assert m["overshoot_pct"] == pytest.approx(25.0, rel=1e-12)
    assert m["disturbance_peak_rad"] == pytest.approx(R, rel=1e-12)
    assert m["unstable"] == 0.0


# ----------------------------------------------------------------------------- unstable


def test_a_non_finite_sample_makes_the_response_unstable_and_costs_the_maximum() -> None:
    # one NaN sample mid-step (tail perfect): counted as an error of π in IAE, flagged unstable
    theta = _at_setpoint()
    theta[200] = np.nan
    m = _metrics(theta)
    assert m["iae"] == pytest.approx(np.pi * DT, rel=1e-12)
    assert m["itae"] == pytest.approx(np.pi * 200 * DT * DT, rel=1e-12)
    assert m["unstable"] == 1.0
    arrays = {k: np.array([v]) for k, v in m.items()}
    assert response_cost(arrays, SC)[0] == unstable_cost(SC)


def test_the_diverged_flag_alone_makes_a_response_unstable_batch_of_two() -> None:
    # two perfect responses, the second flagged diverged by the simulator; no torque limit
    # catches: diverged[i] combined with "and" (non-finite only), the flag array dropped, and
    # a missing torque limit turned into a length-1 array (the second response then fails)
    resp = Response(
        SC.time_s(),
        np.full((2, N), R),
        np.zeros((2, N)),
        SC.reference_rad(),
        np.zeros(2),
        np.array([False, True]),
    )
    m = response_metrics(resp, SC)
    np.testing.assert_array_equal(m["unstable"], [0.0, 1.0])
    np.testing.assert_array_equal(m["iae"], [0.0, 0.0])


def test_a_tail_error_above_half_the_step_is_unstable_exactly_half_is_not() -> None:
    # "never settled: |e| above 50 % of |r|" in the last 10 %; strict, either sign
    theta = _at_setpoint()
    theta[KD:] = R - 0.5 * R  # e = 25/64 = exactly 50 % of |r|
    assert R - theta[-1] == 0.5 * R
    assert _metrics(theta)["unstable"] == 0.0
    theta[KD:] = R - 0.5 * R - 1 / 64
    assert _metrics(theta)["unstable"] == 1.0
    theta[KD:] = R + 0.5 * R + 1 / 64
    assert _metrics(theta)["unstable"] == 1.0


def test_a_symmetric_limit_cycle_in_the_tail_is_unstable_above_20_percent_peak_to_peak() -> None:
    # catches: the peak-to-peak taken as e_max + e_min (0 for a symmetric cycle), the band
    # scaled as 0.2 / |r|, ">=" on the edge, and the cycle test and-ed with the saturation one
    k = np.arange(N)
    sign = np.where(k % 2 == 0, 1.0, -1.0)
    theta = _at_setpoint()
    tail = k >= N - TAIL
    theta[tail] = R - (5 / 64) * sign[tail]  # ±10 %: peak-to-peak exactly 20 % of |r|
    assert _metrics(theta)["unstable"] == 0.0
    theta[tail] = R - (6 / 64) * sign[tail]  # ±12 %: peak-to-peak 24 %
    m = _metrics(theta)
    assert m["unstable"] == 1.0
    # the mean of the symmetric cycle is zero: no steady-state error
    assert m["steady_state_error_rad"] == pytest.approx(0.0, abs=1e-15)


def test_saturated_more_than_half_the_tail_is_unstable() -> None:
    # a perfect angle, the torque at ±limit (0.8 N·m, below 1) on some tail samples
    # catches: n_lim starting at 1 or counting by 2, ">=" half, 0.5 / tail, 1.5 * tail,
    # a torque exactly at the limit not counted (limit · (1 ± 1e-12), limit / ...), the
    # limit test "limit > 1", and the torque limit dropped or replaced by zeros
    lim = 0.8
    theta = _at_setpoint()

    def unstable(n_sat: int, value: float = lim, start: int = N - TAIL) -> float:
        torque = np.zeros(N)
        idx = np.arange(start, start + n_sat)
        torque[idx] = np.where(idx % 2 == 0, value, -value)
        return _metrics(theta, torque=torque, limit=lim)["unstable"]

    assert unstable(TAIL) == 1.0
    assert unstable(TAIL // 2 + 1) == 1.0
    assert unstable(TAIL // 2) == 0.0  # exactly half: not "more than half"
    assert unstable(1) == 0.0
    assert unstable(TAIL, value=0.79) == 0.0  # below the limit
    assert unstable(N - TAIL, start=0) == 0.0  # saturated before the tail only
    # without a known limit nothing counts as saturated
    torque = np.full(N, lim)
    assert _metrics(theta, torque=torque)["unstable"] == 0.0


# ----------------------------------------------------------------------------- steady state


def test_the_tail_of_a_ten_sample_response_is_its_last_sample() -> None:
    # 10 samples: the last 10 % is round(1.0) = 1 sample; catches a 2-sample floor
    sc = StepScenario(setpoint_rad=R, duration_s=0.01, disturbance_time_s=0.005)
    assert sc.n_steps == 10
    theta = np.full(10, R)
    theta[-1] = R - 1 / 128
    assert _metrics(theta, sc)["steady_state_error_rad"] == pytest.approx(1 / 128, rel=1e-12)


# ----------------------------------------------------------------------------- cost


def _cost(itae: float, os_pct: float, sat: float, w: CostWeights | None = None) -> float:
    m = {
        "itae": np.array([itae]),
        "overshoot_pct": np.array([os_pct]),
        "saturation_fraction": np.array([sat]),
        "unstable": np.zeros(1),
    }
    return float(response_cost(m, SC, w)[0])


def test_cost_is_clipped_to_the_documented_interval() -> None:
    # [log10(itae_floor / itae_ref), unstable_cost]: a NaN ITAE costs the maximum (not the
    # floor), a huge ITAE is clipped to the maximum, a negative weight cannot go below -3
    hi = unstable_cost(SC)
    assert _cost(np.nan, 0.0, 0.0) == hi
    assert _cost(1e9, 0.0, 0.0) == hi
    assert _cost(1e-9, 50.0, 0.0, CostWeights(overshoot=-1.0)) == pytest.approx(-3.0, abs=1e-12)
    w = CostWeights(itae_floor=1e-5, saturation=-2.0)
    assert _cost(1e-9, 0.0, 0.5, w) == pytest.approx(-2.0, abs=1e-12)


# ============================================================================ experiments


def _relay_record(
    n: int, period: float, amp: float, offset: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """A stationary relay limit cycle: y = offset + amp sin(2πk/period), u = +1 while the
    sine is >= 0 (upward relay switches where it crosses zero upwards)."""
    k = np.arange(n)
    s = np.sin(2 * np.pi * k / period)
    return offset + amp * s, np.where(s >= 0, 1.0, -1.0)


def test_analyse_relay_measures_period_and_fundamental_of_a_sine_cycle() -> None:
    # a non-integer period (100.5 samples) around a large offset: the mean must be removed
    # before the fundamental is taken (catches seg + mean: the offset leaks into it)
    dt = 1e-3
    y, u = _relay_record(6000, 100.5, 0.02, offset=5.0)
    a, period = analyse_relay(y, u, dt)
    assert period == pytest.approx(100.5 * dt, rel=1e-3)
    assert a == pytest.approx(0.02, rel=2e-3)
    # only the second half is analysed: a transient twice as large in the first half is
    # ignored (catches the switch indices taken from the start of the record)
    y2 = np.where(np.arange(6000) < 3000, 2.0 * y - 5.0, y)
    assert analyse_relay(y2, u, dt)[0] == pytest.approx(0.02, rel=2e-3)
    # and with discard = 0.25 only the first quarter is skipped
    y3 = np.where(np.arange(6000) < 1500, 2.0 * y - 5.0, y)
    assert analyse_relay(y3, u, dt, discard=0.25)[0] == pytest.approx(0.02, rel=2e-3)
    assert analyse_relay(y2, u, dt, discard=0.25)[0] > 0.021


def test_analyse_relay_rejects_a_record_without_a_limit_cycle() -> None:
    u = np.ones(1000)
    u[700] = -1.0  # one dip: a single upward switch in the analysed half
    with pytest.raises(
        InvalidArgumentError,
        match=r"^relay: fewer than 2 whole limit-cycle periods \(3 upward relay switches\) in "
        r"the analysed record; increase duration_s or the relay height$",
    ):
        analyse_relay(np.zeros(1000), u, 1e-3)
    # 3 upward switches (600, 750, 900) are 2 whole periods: enough, as the message says
    # (it said "fewer than 3 periods" for this check)
    u3 = np.ones(1000)
    for k in (600, 750, 900):
        u3[k - 75 : k] = -1.0
    y3 = -np.cumsum(u3) * 1e-3
    assert analyse_relay(y3, u3, 1e-3)[1] == pytest.approx(0.15, rel=1e-9)
    u2 = u3.copy()
    u2[825:900] = 1.0  # the third switch gone: 2 upward switches, 1 period
    with pytest.raises(InvalidArgumentError, match=r"^relay: fewer than 2 whole"):
        analyse_relay(-np.cumsum(u2) * 1e-3, u2, 1e-3)


def test_linear_relay_loop_obeys_the_relay_law_with_hysteresis() -> None:
    # u[k] = -h if y[k] > ε, +h if y[k] < -ε, else u[k-1] (starting at +h, as the joint kernel)
    # catches: the upward switch at y < +ε, ">= ε", a non-+h start, the record fields dropped
    h, eps = 0.7, 0.05
    r = relay_feedback_linear(
        [1.0], [1.0, 3.0, 3.0, 1.0], relay_height=h, hysteresis=eps, duration_s=30.0, dt_s=1e-2
    )
    y, u = r.y_rad, r.u_nm
    assert len(y) == len(u) == 3000 and r.dt_s == 1e-2
    assert r.relay_height_nm == h and r.hysteresis_rad == eps
    prev = np.concatenate([[h], u[:-1]])
    expected = np.where(y > eps, -h, np.where(y < -eps, h, prev))
    np.testing.assert_array_equal(u, expected)
    assert (u == -h).any() and (u == h).any()
    # without hysteresis the loop starts at +h on y = 0 (no switch at y == 0), like the joint
    r0 = relay_feedback_linear([1.0], [1.0, 3.0, 3.0, 1.0], duration_s=30.0, dt_s=1e-2)
    _, _, u_joint = simulate_relay(JointParams(sensor_noise_rad=0.0), 1.0, 0.01)
    assert r0.u_nm[0] == 1.0 and u_joint[0, 0] == 1.0


def test_linear_relay_loop_delays_the_input_by_whole_samples() -> None:
    # 1/(s+1) under a zero-order hold: y[k+1] = a y[k] + (1 - a) u[k - d], a = e^{-dt},
    # d = round(delay / dt), u before the record = 0 (catches a 1-sample delay ignored)
    dt = 1e-2
    a = np.exp(-dt)
    for d in (0, 1, 3):
        r = relay_feedback_linear([1.0], [1.0, 1.0], delay_s=d * dt, duration_s=20.0, dt_s=dt)
        y, u = r.y_rad, r.u_nm
        applied = np.concatenate([np.zeros(d), u])[: len(u)]
        np.testing.assert_allclose(y[1:], a * y[:-1] + (1 - a) * applied[:-1], atol=1e-12)


def test_linear_relay_defaults_are_40_s_at_10_ms_with_unit_height() -> None:
    r = relay_feedback_linear([1.0], [1.0, 3.0, 3.0, 1.0])
    assert len(r.y_rad) == 4000 and r.dt_s == 1e-2 and r.relay_height_nm == 1.0
    assert r.ultimate_gain == pytest.approx(8.0, rel=0.05)
    with pytest.raises(InvalidArgumentError, match=r"^duration_s: "):
        relay_feedback_linear([1.0], [1.0, 1.0], duration_s=0.0)


def test_ultimate_point_of_a_slow_plant_and_of_one_without_crossing() -> None:
    # 1 / (10 s + 1)³: ω_u = √3 / 10 rad/s (below 1 rad/s), K_u = 8
    ku, pu = ultimate_point(lambda w: 1.0 / (10j * w + 1.0) ** 3)
    assert ku == pytest.approx(8.0, rel=1e-9)
    assert pu == pytest.approx(2 * np.pi * 10 / np.sqrt(3), rel=1e-9)
    with pytest.raises(
        InvalidArgumentError, match=r"^freq_response: the phase never crosses −180°$"
    ):
        ultimate_point(lambda w: 1.0 / (1j * w + 1.0))


def test_joint_frequency_response_is_the_delayed_linearised_joint() -> None:
    # G(jω) = e^{-jω(L + extra)} / (I (jω)² + b jω + m g l), I = m l² + J
    p = JointParams()
    w = np.array([0.5, 3.0, 40.0])
    inertia = p.mass_kg * p.length_m**2 + p.motor_inertia_kgm2
    mgl = p.mass_kg * p.gravity_mps2 * p.length_m
    for extra in (0.0, 1e-3):
        s = 1j * w
        g = np.exp(-s * (p.motor_delay_s + extra)) / (inertia * s**2 + p.damping_nms * s + mgl)
        kw = {} if extra == 0.0 else {"extra_delay_s": extra}
        np.testing.assert_allclose(joint_frequency_response(p, w, **kw), g, rtol=1e-12)


# ----------------------------------------------------------------------------- FOPDT fit


def _fopdt(t: np.ndarray, k: float, step: float, tau: float, dead: float) -> np.ndarray:
    return np.where(t > dead, k * step * (1 - np.exp(-(t - dead) / tau)), 0.0)


def test_fopdt_fit_is_exact_on_noise_free_fopdt_data() -> None:
    # the least-squares optimum is the true (T, L), not the two-point starting guess (which is
    # a few samples off); a short record (1 s) too
    dt = 1e-3
    t = np.arange(6000) * dt
    y = _fopdt(t, 0.3, 0.5, 0.4567, 0.1234)
    k, tau, dead = fit_fopdt(y, dt, 0.5, gain=0.3)
    assert k == 0.3
    assert tau == pytest.approx(0.4567, rel=1e-6)
    assert dead == pytest.approx(0.1234, abs=1e-6)
    ts = np.arange(1000) * dt
    _, tau, dead = fit_fopdt(_fopdt(ts, 0.3, 0.5, 0.1, 0.05), dt, 0.5, gain=0.3)
    assert tau == pytest.approx(0.1, rel=1e-6)
    assert dead == pytest.approx(0.05, abs=1e-6)


def test_fopdt_gain_is_the_mean_of_the_last_fifth_unless_given() -> None:
    # an unsettled record (T = 1 s over 3 s): K = mean(y over the last 20 %) / step
    dt = 1e-2
    t = np.arange(300) * dt
    y = _fopdt(t, 0.3, 0.5, 1.0, 0.0)
    tail = t[240:]
    expected = 0.3 * (1 - np.mean(np.exp(-tail / 1.0)))
    assert fit_fopdt(y, dt, 0.5)[0] == pytest.approx(expected, rel=1e-12)
    assert fit_fopdt(y, dt, 0.5, gain=0.3)[0] == 0.3  # a given gain is used as is
    with pytest.raises(
        InvalidArgumentError, match=r"^step response: zero steady-state change; cannot fit$"
    ):
        fit_fopdt(np.zeros(300), dt, 0.5)


# ----------------------------------------------------------------------------- step test


def test_step_experiment_is_a_rest_segment_then_the_torque_step() -> None:
    # the documented composition: pre_s = 0.2 s at rest (noise std estimated there), then
    # the step; defaults 0.5 N·m, 10 s at 1 ms (the nominal joint settles within 10 s)
    p = JointParams(sensor_noise_rad=3e-4)
    s = step_experiment(p, rng=np.random.default_rng(1))
    torque = np.concatenate([np.zeros(200), np.full(10000, 0.5)])
    _, y_all, _ = simulate_open_loop(p, torque, rng=np.random.default_rng(1))
    np.testing.assert_array_equal(s.y_rad, y_all[0, 200:])
    assert s.noise_std_rad == float(np.std(y_all[0, :200]))
    assert s.step_torque_nm == 0.5 and s.dt_s == 1e-3
    # another sample time: the same 10 s, twice the samples
    s2 = step_experiment(JointParams(sensor_noise_rad=0.0), dt_s=5e-4)
    assert len(s2.y_rad) == 20000 and s2.dt_s == 5e-4
    # ... and the same physics: time constants in seconds do not depend on the sample time
    s1 = step_experiment(JointParams(sensor_noise_rad=0.0))
    assert s2.time_constant_s == pytest.approx(s1.time_constant_s, rel=1e-2)
    assert s2.tangent_time_constant_s == pytest.approx(s1.tangent_time_constant_s, rel=1e-2)
    # static gain: m g l sin θ_ss = τ0, K = θ_ss / τ0
    assert s2.gain_rad_per_nm == pytest.approx(np.arcsin(0.5 / p.gravity_torque_nm) / 0.5, rel=1e-3)


def test_step_reaction_curve_tangent_from_the_steepest_point() -> None:
    # noise-free record: the steepest slope s*, at t*, of the (barely smoothed) response;
    # L_tan = t* - y(t*)/s*, T_tan = K τ0 / s*
    p = JointParams(sensor_noise_rad=0.0)
    s = step_experiment(p)
    dt, y = s.dt_s, s.y_rad
    slope = np.gradient(y, dt)
    i = int(np.argmax(slope))
    assert s.max_slope_rads == pytest.approx(slope[i], rel=1e-3)
    assert s.tangent_dead_time_s == pytest.approx(i * dt - y[i] / slope[i], abs=1e-3)
    assert s.tangent_time_constant_s == pytest.approx(s.gain_rad_per_nm * 0.5 / slope[i], rel=1e-3)
    assert s.final_angle_rad == pytest.approx(s.gain_rad_per_nm * 0.5, rel=1e-12)


def test_step_experiment_doubles_the_duration_until_the_record_settles() -> None:
    # settled: |mean(last 10 %) - mean(the 10 % before)| <= 0.5 % |mean(last 10 %)|
    def settled(y: np.ndarray) -> bool:
        w = len(y) // 10
        end, before = np.mean(y[-w:]), np.mean(y[-2 * w : -w])
        return bool(abs(end - before) <= 5e-3 * abs(end))

    slow = JointParams(mass_kg=0.2, length_m=0.1, damping_nms=0.5, sensor_noise_rad=0.0)
    tau0 = 0.1 * slow.gravity_torque_nm
    s = step_experiment(slow, step_torque_nm=tau0, duration_s=5.0)
    n = len(s.y_rad)
    assert n in (10000, 20000, 40000, 80000)  # 5 s · 2^k, k >= 1
    assert settled(s.y_rad) and not settled(s.y_rad[: n // 2])
    # the nominal joint is settled at once: no doubling
    assert len(step_experiment(JointParams(sensor_noise_rad=0.0)).y_rad) == 10000
    # capped at max_duration_s: never longer, even unsettled
    capped = step_experiment(slow, step_torque_nm=tau0, duration_s=2.0, max_duration_s=4.0)
    assert len(capped.y_rad) == 4000


def test_experiment_argument_errors_name_the_argument() -> None:
    p = JointParams()
    for kw, name in [
        ({"relay_height_nm": 0.0}, "relay_height_nm"),
        ({"duration_s": 0.0}, "duration_s"),
        ({"target_amplitude_rad": -1.0}, "target_amplitude_rad"),
    ]:
        with pytest.raises(InvalidArgumentError, match=f"^{name}: "):
            relay_experiment(p, **kw)
    for kw, name in [
        ({"step_torque_nm": 0.0}, "step_torque_nm"),
        ({"pre_s": 0.0}, "pre_s"),
        ({"duration_s": -1.0}, "duration_s"),
    ]:
        with pytest.raises(InvalidArgumentError, match=f"^{name}: "):
            step_experiment(p, **kw)


# ----------------------------------------------------------------------------- relay test


def test_relay_experiment_without_target_is_one_analysed_relay_run() -> None:
    # one pass (no adaptation), the given height, hysteresis, dt and generator
    p = JointParams(sensor_noise_rad=3e-4)
    r = relay_experiment(
        p, hysteresis_rad=1e-3, target_amplitude_rad=None, dt_s=5e-4, rng=np.random.default_rng(2)
    )
    _, y, u = simulate_relay(
        p, 1.0, 4.0, hysteresis_rad=1e-3, dt_s=5e-4, rng=np.random.default_rng(2)
    )
    np.testing.assert_array_equal(r.y_rad, y[0])
    np.testing.assert_array_equal(r.u_nm, u[0])
    a, period = analyse_relay(y[0], u[0], 5e-4)
    assert (r.amplitude_rad, r.period_s) == (a, period)
    assert r.relay_height_nm == 1.0 and r.hysteresis_rad == 1e-3 and r.dt_s == 5e-4


def test_relay_height_is_rescaled_twice_towards_the_target_amplitude() -> None:
    # pass 1 at h0, then h ← clip(h · target / a, 0.05, 0.8 · limit) twice; the last pass
    # (third) is returned with the height it ran at
    p = JointParams(sensor_noise_rad=0.0)
    target, h = 0.01, 1.0
    for _ in range(2):
        _, y, u = simulate_relay(p, h, 4.0)
        a, _ = analyse_relay(y[0], u[0], 1e-3)
        h = float(np.clip(h * target / a, 0.05, 0.8 * p.torque_limit_nm))
    _, y, u = simulate_relay(p, h, 4.0)
    a, _ = analyse_relay(y[0], u[0], 1e-3)
    r = relay_experiment(p, target_amplitude_rad=target)
    assert r.relay_height_nm == h
    assert r.amplitude_rad == a
    # the clip bounds: at most 0.8 of the torque limit, at least 0.05 N·m
    weak = JointParams(sensor_noise_rad=0.0, torque_limit_nm=2.0)
    assert relay_experiment(weak, target_amplitude_rad=1.0).relay_height_nm == 0.8 * 2.0
    assert relay_experiment(p, target_amplitude_rad=1e-7).relay_height_nm == 0.05


def test_relay_experiment_defaults() -> None:
    # default: 1 N·m, 4 s, adapted towards a 0.02 rad amplitude
    p = JointParams(sensor_noise_rad=0.0)
    assert relay_experiment(p, target_amplitude_rad=None).relay_height_nm == 1.0
    r = relay_experiment(p)
    assert len(r.y_rad) == 4000
    assert r.amplitude_rad == pytest.approx(0.02, rel=0.05)


def test_relay_experiment_doubles_a_too_short_record_up_to_max_duration() -> None:
    # the nominal joint's cycle (P ≈ 0.17 s) needs more than 0.3 s and 0.6 s of record:
    # 0.3 → 0.6 → 1.2 s; max_duration_s = 1.2 allows that last doubling, 1.1 does not
    p = JointParams(sensor_noise_rad=0.0)
    r = relay_experiment(p, target_amplitude_rad=None, duration_s=0.3, max_duration_s=1.2)
    assert len(r.y_rad) == 1200
    with pytest.raises(
        InvalidArgumentError,
        match=r"analysed half of 0.6 s of relay feedback .*does not settle into a limit cycle$",
    ):
        relay_experiment(p, target_amplitude_rad=None, duration_s=0.3, max_duration_s=1.1)


# ----------------------------------------------------------------------------- identify


def test_identify_passes_its_settings_to_both_experiments() -> None:
    p = JointParams(sensor_noise_rad=3e-4)
    ident = identify(p, rng=np.random.default_rng(0))
    s, r = ident.step, ident.relay
    assert len(s.y_rad) == 10000 and len(r.y_rad) == 4000  # 10 s step, 4 s relay
    assert r.hysteresis_rad == 3.0 * s.noise_std_rad
    assert r.amplitude_rad == pytest.approx(0.02, rel=0.1)
    # the relay's record is noisy too (the generator is passed on): the second difference of
    # a 0.02 rad, 0.17 s cycle is ~3e-5 rad, that of the noise ~√6 · 3e-4
    assert np.std(np.diff(r.y_rad, 2)) > 3e-4
    other = identify(
        p,
        step_torque_nm=0.3,
        step_duration_s=5.0,
        relay_duration_s=2.0,
        relay_target_amplitude_rad=0.01,
        dt_s=5e-4,
        rng=np.random.default_rng(0),
    )
    assert other.features["step_torque_nm"] == 0.3
    assert other.step.dt_s == other.relay.dt_s == 5e-4
    assert len(other.relay.y_rad) == 4000  # 2 s at 0.5 ms
    assert len(other.step.y_rad) == 10000  # 5 s at 0.5 ms (settled: no doubling)
    assert other.relay.amplitude_rad == pytest.approx(0.01, rel=0.1)


def test_identify_rejects_a_step_torque_at_the_gravity_torque() -> None:
    p = JointParams()
    with pytest.raises(
        InvalidArgumentError,
        match=r"^plant: the step test's torque .* instead of settling; give a heavier or longer "
        r"link \(mass_kg · length_m\), or a smaller step_torque_nm$",
    ):
        identify(p, step_torque_nm=p.gravity_torque_nm)
