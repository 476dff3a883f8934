"""The joint plant, the vectorised closed-loop simulator, the experiments and the metrics."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.signal import cont2discrete, lsim

from medrob_gym.errors import InvalidArgumentError
from medrob_gym.models.control import PID
from medrob_gym.models.dynamics import PlanarArm, pendulum_acceleration
from medrob_gym.pid import (
    DEFAULT_RANGES,
    GRAVITY_MPS2,
    CostWeights,
    JointParams,
    Response,
    StepScenario,
    fit_fopdt,
    identify,
    joint_frequency_response,
    joint_from_planar_arm,
    relay_experiment,
    relay_feedback_linear,
    response_cost,
    response_metrics,
    sample_joint_params,
    simulate_closed_loop,
    simulate_open_loop,
    ultimate_point,
    unstable_cost,
)

QUIET = {"sensor_noise_rad": 0.0, "motor_delay_s": 0.0, "torque_limit_nm": 1e6}


# --------------------------------------------------------------------------------- plant


def test_sampled_joints_stay_in_their_ranges_and_are_seeded() -> None:
    rng = np.random.default_rng(0)
    joints = [sample_joint_params(rng) for _ in range(200)]
    for name, (lo, hi) in DEFAULT_RANGES.items():
        vals = np.array([getattr(j, name) for j in joints])
        assert vals.min() >= lo and vals.max() <= hi, name
        assert vals.max() - vals.min() > 0.5 * (hi - lo), name  # actually randomised
    g = np.array([j.gravity_mps2 for j in joints])
    assert 9.78 <= g.min() and g.max() <= 9.83
    again = sample_joint_params(np.random.default_rng(0))
    assert again == joints[0]
    moon = sample_joint_params(np.random.default_rng(1), body="moon")
    assert moon.gravity_mps2 == pytest.approx(GRAVITY_MPS2["moon"][0])


def test_plant_argument_errors() -> None:
    with pytest.raises(InvalidArgumentError, match="mass_kg"):
        JointParams(mass_kg=-1.0)
    with pytest.raises(InvalidArgumentError, match="body"):
        sample_joint_params(np.random.default_rng(0), body="jupiter")
    with pytest.raises(InvalidArgumentError, match="ranges"):
        sample_joint_params(np.random.default_rng(0), ranges={"colour": (0, 1)})


def test_holding_torque_is_the_lagrange_static_torque() -> None:
    p = JointParams()
    assert p.holding_torque_nm(np.pi / 2) == pytest.approx(p.mass_kg * p.gravity_mps2 * p.length_m)
    # a constant torque m g l sin θ₀ from rest: the (overdamped) joint settles at θ₀
    th0 = 0.4
    torque = np.full(10000, p.holding_torque_nm(th0))
    th, _, _ = simulate_open_loop(p.replace(**QUIET), torque)
    assert th[0, -1] == pytest.approx(th0, abs=1e-6)


def test_planar_arm_joint_has_the_arms_inertia_and_gravity_torque() -> None:
    arm = PlanarArm(lengths=(0.3, 0.25), masses=(1.0, 0.8), damping=0.5)
    for joint, locked in ((0, 0.4), (1, 0.0), (0, -1.0)):
        p = joint_from_planar_arm(arm, joint, locked_rad=locked, motor_inertia_kgm2=0.1)
        q = np.zeros(2)
        q[1 - joint] = locked
        assert p.inertia_kgm2 == pytest.approx(arm.mass_matrix(q)[joint, joint] + 0.1)
        qs = np.tile(q, (50, 1))
        qs[:, joint] = np.linspace(-np.pi, np.pi, 50)
        g = arm.gravity(qs)[:, joint]
        assert p.gravity_torque_nm == pytest.approx(np.abs(g).max(), rel=1e-3)


# ----------------------------------------------------------------------- closed forms


def _zoh_linear_loop(p: JointParams, kp: float, sc: StepScenario) -> np.ndarray:
    """Exact sampled response of the small-angle joint under u_k = Kp (r − θ_k) + load_k."""
    inertia, b, k = p.linearised()
    a = np.array([[0.0, 1.0], [-k / inertia, -b / inertia]])
    bm = np.array([[0.0], [1.0 / inertia]])
    ad, bd, *_ = cont2discrete((a, bm, np.eye(2), np.zeros((2, 1))), sc.dt_s, method="zoh")
    x = np.zeros(2)
    out = np.empty(sc.n_steps)
    ref, load = sc.reference_rad(), sc.load_nm()
    for i in range(sc.n_steps):
        out[i] = x[0]
        u = kp * (ref[i] - x[0]) + load[i]
        x = ad @ x + bd[:, 0] * u
    return out


def test_p_control_matches_the_exact_linear_closed_loop() -> None:
    # small angles (sin θ ≈ θ to 1e-8 relative), no delay, noise or saturation
    p = JointParams(**QUIET)
    sc = StepScenario(
        setpoint_rad=1e-3, disturbance_nm=-2e-3, duration_s=4.0, disturbance_time_s=3.0
    )
    resp = simulate_closed_loop(p, [40.0, 0.0, 0.0], sc)
    ref = _zoh_linear_loop(p, 40.0, sc)
    err = np.abs(resp.theta_rad[0] - ref).max()
    assert err < 1e-6 * 1e-3, err
    # P control leaves the static offset: θ → Kp r / (m g l + Kp), then (Kp r + load)/(k + Kp)
    k = p.gravity_torque_nm
    assert resp.theta_rad[0, 2990] == pytest.approx(40 / (k + 40) * 1e-3, rel=1e-4)
    assert resp.theta_rad[0, -1] == pytest.approx((40e-3 - 2e-3) / (k + 40), rel=1e-3)


def test_open_loop_step_matches_the_analytic_linear_response() -> None:
    p = JointParams(**QUIET)
    inertia, b, k = p.linearised()
    n = 4000
    tau0 = 1e-3
    th, y, u = simulate_open_loop(p, np.full(n, tau0))
    t = np.arange(n) * 1e-3
    _, ref, _ = lsim(([1.0], [inertia, b, k]), np.full(n, tau0), t)
    assert np.abs(th[0] - ref).max() < 1e-7 * tau0 / k
    np.testing.assert_array_equal(th, y)  # no noise: measured == true
    np.testing.assert_array_equal(u[0], np.full(n, tau0))


def test_delay_shifts_the_open_loop_response_by_whole_samples() -> None:
    base = JointParams(**QUIET)
    torque = np.full(1000, 0.3)
    th0, _, _ = simulate_open_loop(base, torque)
    th7, _, _ = simulate_open_loop(base.replace(motor_delay_s=0.007), torque)
    np.testing.assert_allclose(th7[0, 7:], th0[0, :-7], atol=1e-15)
    assert np.all(th7[0, :8] == 0.0)


def _reference_loop(
    p: JointParams, gains: tuple[float, float, float], sc: StepScenario, noise: np.ndarray
) -> np.ndarray:
    """The same closed loop with the issue-2 scalar PID and pendulum functions (no J)."""
    kp, ki, kd = gains
    pid = PID(
        kp,
        ki,
        kd,
        dt=sc.dt_s,
        output_limits=(-p.torque_limit_nm, p.torque_limit_nm),
        derivative_filter_s=sc.derivative_filter_s,
    )
    d = round(p.motor_delay_s / sc.dt_s)
    queue = [0.0] * d
    h = sc.dt_s
    th, om = 0.0, 0.0
    out = np.empty(sc.n_steps)
    ref, load = sc.reference_rad(), sc.load_nm()

    def f(x: float, v: float, tau: float) -> float:
        return float(
            pendulum_acceleration(x, v, tau, p.mass_kg, p.length_m, p.damping_nms, p.gravity_mps2)
        )

    for k in range(sc.n_steps):
        out[k] = th
        u = float(pid.update(ref[k], th + noise[k]))
        queue.append(u)
        tau = queue.pop(0) + load[k]
        k1 = (om, f(th, om, tau))
        k2 = (om + h / 2 * k1[1], f(th + h / 2 * k1[0], om + h / 2 * k1[1], tau))
        k3 = (om + h / 2 * k2[1], f(th + h / 2 * k2[0], om + h / 2 * k2[1], tau))
        k4 = (om + h * k3[1], f(th + h * k3[0], om + h * k3[1], tau))
        th += h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        om += h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
    return out


def test_compiled_loop_matches_the_scalar_pid_and_pendulum_reference() -> None:
    # full nonlinear loop: large step, saturation, delay, noise, derivative filter, anti-windup
    p = JointParams(motor_inertia_kgm2=0.0, torque_limit_nm=6.0, motor_delay_s=0.004)
    sc = StepScenario(setpoint_rad=1.0, duration_s=1.5, disturbance_time_s=0.8)
    gains = (120.0, 300.0, 4.0)
    resp = simulate_closed_loop(p, gains, sc, rng=np.random.default_rng(5))
    noise = np.random.default_rng(5).standard_normal((1, sc.n_steps))[0] * p.sensor_noise_rad
    ref = _reference_loop(p, gains, sc, noise)
    assert resp.saturation_fraction[0] > 0.02  # the test exercises saturation
    np.testing.assert_allclose(resp.theta_rad[0], ref, atol=1e-9)


def test_batch_equals_single_runs() -> None:
    rng = np.random.default_rng(2)
    plants = [sample_joint_params(rng).replace(sensor_noise_rad=0.0) for _ in range(5)]
    gains = rng.uniform([10, 10, 0.5], [300, 2000, 5], size=(5, 3))
    sc = StepScenario()
    batch = simulate_closed_loop(plants, gains, sc)
    for i in range(5):
        one = simulate_closed_loop(plants[i], gains[i], sc)
        np.testing.assert_array_equal(batch.theta_rad[i], one.theta_rad[0])
        np.testing.assert_array_equal(batch.torque_nm[i], one.torque_nm[0])
    # one plant broadcast against many gain sets
    many = simulate_closed_loop(plants[0], gains, sc)
    assert many.theta_rad.shape == (5, sc.n_steps)


@settings(max_examples=15, deadline=None)
@given(
    kp=st.floats(0.5, 2000.0),
    ki=st.floats(0.5, 20000.0),
    kd=st.floats(0.005, 50.0),
    seed=st.integers(0, 2**31 - 1),
)
def test_any_gains_give_finite_bounded_metrics_and_cost(
    kp: float, ki: float, kd: float, seed: int
) -> None:
    sc = StepScenario()
    p = sample_joint_params(np.random.default_rng(seed))
    resp = simulate_closed_loop(p, [kp, ki, kd], sc, rng=np.random.default_rng(seed))
    assert np.all(np.abs(resp.torque_nm) <= p.torque_limit_nm)
    m = response_metrics(resp, sc)
    for name, v in m.items():
        assert np.all(np.isfinite(v)), name
    c = response_cost(m, sc)
    assert np.isfinite(c).all() and c[0] <= unstable_cost(sc)
    if resp.diverged[0]:
        assert m["unstable"][0] == 1.0 and c[0] == unstable_cost(sc)


def test_unstable_loops_are_flagged() -> None:
    sc = StepScenario()
    # a saturated limit cycle (too much gain for a 10 ms delay) and a linear divergence
    p = JointParams(motor_delay_s=0.01)
    cyc = simulate_closed_loop(p, [2000.0, 20000.0, 0.005], sc)
    div = simulate_closed_loop(p.replace(torque_limit_nm=1e6), [2000.0, 20000.0, 0.005], sc)
    assert div.diverged[0] and not cyc.diverged[0]
    for resp in (cyc, div):
        m = response_metrics(resp, sc)
        assert m["unstable"][0] == 1.0
        assert np.isfinite(resp.theta_rad).all()
    # while a well-tuned loop is not
    good = simulate_closed_loop(JointParams(), [150.0, 500.0, 5.0], sc)
    assert response_metrics(good, sc)["unstable"][0] == 0.0


def test_simulator_argument_errors() -> None:
    with pytest.raises(InvalidArgumentError, match="gains"):
        simulate_closed_loop(JointParams(), [1.0, 2.0])
    with pytest.raises(InvalidArgumentError, match="gains"):
        simulate_closed_loop(JointParams(), [1.0, -2.0, 0.0])
    with pytest.raises(InvalidArgumentError, match="dt_s"):
        StepScenario(dt_s=0.01)
    with pytest.raises(InvalidArgumentError, match="plant"):
        simulate_closed_loop([JointParams()] * 2, np.ones((3, 3)))


# ----------------------------------------------------------------------------- metrics


def test_metrics_of_a_first_order_response_match_closed_forms() -> None:
    sc = StepScenario(setpoint_rad=0.5, duration_s=4.0, disturbance_time_s=2.0)
    t = sc.time_s()
    tau = 0.1
    theta = 0.5 * (1 - np.exp(-t / tau))
    resp = Response(
        t,
        theta[None],
        np.zeros((1, len(t))),
        sc.reference_rad(),
        np.array([0.25]),
        np.zeros(1, bool),
    )
    m = response_metrics(resp, sc)
    # ITAE = ∫ t · 0.5 e^{-t/τ} dt = 0.5 τ² (step segment; the tail after t_d is ~e^{-20})
    assert m["itae"][0] == pytest.approx(0.5 * tau**2, rel=2e-2)
    assert m["iae"][0] == pytest.approx(0.5 * tau, rel=2e-2)
    assert m["overshoot_pct"][0] == 0.0
    assert m["rise_time_s"][0] == pytest.approx(tau * np.log(9), abs=2e-3)
    assert m["settling_time_s"][0] == pytest.approx(tau * np.log(50), abs=2e-3)
    assert m["steady_state_error_rad"][0] < 1e-6
    assert m["saturation_fraction"][0] == 0.25
    assert m["unstable"][0] == 0.0
    over = Response(
        t,
        (theta + 0.1 * np.exp(-t / 0.5) * np.sin(t / 0.05) * (t > 0))[None],
        np.zeros((1, len(t))),
        sc.reference_rad(),
        np.zeros(1),
        np.zeros(1, bool),
    )
    assert response_metrics(over, sc)["overshoot_pct"][0] > 5.0
    stuck = Response(
        t,
        np.zeros((1, len(t))),
        np.zeros((1, len(t))),
        sc.reference_rad(),
        np.zeros(1),
        np.zeros(1, bool),
    )
    ms = response_metrics(stuck, sc)
    assert ms["unstable"][0] == 1.0
    assert response_cost(ms, sc)[0] == unstable_cost(sc)


def test_itae_weights_the_load_segment_from_the_load_step() -> None:
    # a constant error c only after the load step: ITAE = c dt² Σ_{j<m} j = c dt² m (m - 1) / 2
    # with j counted from the load step (weighting from t = 0 would add c dt² m kd, 4x more here)
    sc = StepScenario(setpoint_rad=0.5, duration_s=2.0, disturbance_time_s=1.0)
    t = sc.time_s()
    kd, n, dt, c = sc.disturbance_step, len(t), sc.dt_s, 0.01
    theta = sc.reference_rad() - np.where(np.arange(n) >= kd, c, 0.0)
    resp = Response(
        t, theta[None], np.zeros((1, n)), sc.reference_rad(), np.zeros(1), np.zeros(1, bool)
    )
    m = n - kd
    assert response_metrics(resp, sc)["itae"][0] == pytest.approx(
        c * dt**2 * m * (m - 1) / 2, rel=1e-12
    )
    # and the same error in the step segment is weighted from t = 0
    theta2 = sc.reference_rad() - np.where(np.arange(n) < kd, c, 0.0)
    resp2 = Response(
        t, theta2[None], np.zeros((1, n)), sc.reference_rad(), np.zeros(1), np.zeros(1, bool)
    )
    assert response_metrics(resp2, sc)["itae"][0] == pytest.approx(
        c * dt**2 * kd * (kd - 1) / 2, rel=1e-12
    )


def _metrics_of(theta: np.ndarray, sc: StepScenario) -> dict[str, np.ndarray]:
    """Metrics of a constructed angle trace (no torque, no saturation)."""
    n = len(theta)
    resp = Response(
        sc.time_s(),
        theta[None],
        np.zeros((1, n)),
        sc.reference_rad(),
        np.zeros(1),
        np.zeros(1, bool),
    )
    return response_metrics(resp, sc)


def test_disturbance_peak_is_the_largest_error_after_the_load_step_only() -> None:
    # catches: the disturbance-peak loop run over the whole response (range(0, n) instead of
    # range(kd, n)), which would count the setpoint-step error as a load-disturbance peak
    sc = StepScenario(setpoint_rad=0.5, duration_s=2.0, disturbance_time_s=1.0)
    n, kd, c = sc.n_steps, sc.disturbance_step, 0.03
    k = np.arange(n)
    # a big (0.4 rad) error during the step segment, exactly r before the load, then r - c
    theta = np.where(k < kd // 2, 0.1, 0.5)
    theta = np.where(k >= kd, 0.5 - c, theta)
    m = _metrics_of(theta, sc)
    assert m["disturbance_peak_rad"][0] == pytest.approx(c, rel=1e-12)
    # a transient peak after the load step is found, wherever it is in the load segment
    theta2 = theta.copy()
    theta2[kd + 200] = 0.5 - 0.2
    assert _metrics_of(theta2, sc)["disturbance_peak_rad"][0] == pytest.approx(0.2, rel=1e-12)
    # a response exactly on the setpoint after the load has no disturbance peak at all
    theta3 = np.where(k >= kd, 0.5, theta)
    assert _metrics_of(theta3, sc)["disturbance_peak_rad"][0] == 0.0


def test_steady_state_error_is_the_mean_error_over_the_last_tenth() -> None:
    # catches: the tail mean divided by the whole length n instead of the tail length
    # (e_sum / n gives a tenth of the true error)
    sc = StepScenario(setpoint_rad=0.5, duration_s=2.0, disturbance_time_s=1.0)
    n, kd, c = sc.n_steps, sc.disturbance_step, 0.004
    k = np.arange(n)
    theta = np.where(k >= kd, 0.5 - c, 0.5)
    assert _metrics_of(theta, sc)["steady_state_error_rad"][0] == pytest.approx(c, rel=1e-12)
    # the sign of the error does not matter (|mean e|)
    theta_up = np.where(k >= kd, 0.5 + c, 0.5)
    assert _metrics_of(theta_up, sc)["steady_state_error_rad"][0] == pytest.approx(c, rel=1e-12)
    # an error only before the last 10 % does not count
    tail = n // 10
    theta_early = np.where((k >= kd) & (k < n - tail), 0.5 - c, 0.5)
    assert _metrics_of(theta_early, sc)["steady_state_error_rad"][0] == pytest.approx(
        0.0, abs=1e-15
    )
    # the mean error, not the mean |error|: a symmetric ±c ripple in the tail has none
    theta_ripple = np.where(k >= n - tail, 0.5 + c * (-1.0) ** k, 0.5)
    assert _metrics_of(theta_ripple, sc)["steady_state_error_rad"][0] == pytest.approx(
        0.0, abs=1e-15
    )


def test_a_mirrored_response_to_a_negative_setpoint_has_the_same_metrics() -> None:
    # catches: the step-segment progress taken as θ instead of sgn(r)·θ, which mishandles a
    # negative setpoint (no overshoot, 10 %/90 % never reached)
    pos = StepScenario(setpoint_rad=0.5, duration_s=2.0, disturbance_time_s=1.0)
    neg = StepScenario(setpoint_rad=-0.5, duration_s=2.0, disturbance_time_s=1.0)
    t = pos.time_s()
    # an underdamped step with a load dip and a small offset after the load step
    theta = 0.5 * (1 - np.exp(-t / 0.08) * np.cos(t / 0.05))
    theta = theta - np.where(t >= 1.0, 0.02 * np.exp(-(t - 1.0) / 0.1) + 0.001, 0.0)
    mp = _metrics_of(theta, pos)
    mn = _metrics_of(-theta, neg)
    assert mp["overshoot_pct"][0] > 10.0 and 0.0 < mp["rise_time_s"][0] < 0.1  # exercised
    assert 0.0 < mp["settling_time_s"][0] < 1.0 and mp["disturbance_peak_rad"][0] > 0.01
    for name in mp:
        np.testing.assert_allclose(mn[name], mp[name], rtol=1e-12, atol=0.0, err_msg=name)


def _cost(itae: float, os_pct: float, sat: float, /, **weights: float) -> float:
    """The cost of one stable response with these metrics, under CostWeights(**weights)."""
    m = {
        "itae": np.array([itae]),
        "overshoot_pct": np.array([os_pct]),
        "saturation_fraction": np.array([sat]),
        "unstable": np.zeros(1),
    }
    return float(response_cost(m, StepScenario(), CostWeights(**weights))[0])


def test_cost_matches_the_documented_formula_at_closed_form_points() -> None:
    # cost = log10(max(ITAE, 1e-6) / 1e-3) + w_os min(OS %, 100)/100 + w_sat sat (docs/pid.md)
    # catches: the overshoot divided by 10 instead of 100, and the saturation term subtracted
    assert _cost(1e-2, 20.0, 0.25) == pytest.approx(1.45, abs=1e-12)
    # each term alone
    assert _cost(1e-3, 0.0, 0.0) == pytest.approx(0.0, abs=1e-12)
    assert _cost(1e-1, 0.0, 0.0) == pytest.approx(2.0, abs=1e-12)
    assert _cost(1e-3, 30.0, 0.0) == pytest.approx(0.3, abs=1e-12)
    assert _cost(1e-3, 0.0, 0.4) == pytest.approx(0.4, abs=1e-12)
    # overshoot counts at most 100 %
    assert _cost(1e-3, 250.0, 0.0) == pytest.approx(1.0, abs=1e-12)
    # the ITAE floor: any ITAE below 1e-6 costs log10(1e-6 / 1e-3) = -3 (and so does 0)
    assert _cost(1e-9, 0.0, 0.0) == pytest.approx(-3.0, abs=1e-12)
    assert _cost(0.0, 0.0, 0.0) == pytest.approx(-3.0, abs=1e-12)
    assert _cost(1e-9, 10.0, 0.5) == pytest.approx(-3.0 + 0.1 + 0.5, abs=1e-12)


def test_cost_weights_scale_their_own_term_only() -> None:
    # catches: a weight applied to the wrong term, or the overshoot / saturation scale or sign
    assert _cost(1e-2, 20.0, 0.25, overshoot=3.0) == pytest.approx(1 + 0.6 + 0.25, abs=1e-12)
    assert _cost(1e-2, 20.0, 0.25, saturation=4.0) == pytest.approx(1 + 0.2 + 1.0, abs=1e-12)
    assert _cost(1e-2, 20.0, 0.25, overshoot=0.0, saturation=0.0) == pytest.approx(1.0, abs=1e-12)
    assert _cost(1e-2, 0.0, 0.0, itae_ref=1e-4) == pytest.approx(2.0, abs=1e-12)
    assert _cost(1e-7, 0.0, 0.0, itae_floor=1e-5) == pytest.approx(-2.0, abs=1e-12)
    # unstable costs the maximum: log10(ITAE_cap / 1e-3) + w_os + w_sat (5.05 by default)
    sc = StepScenario()
    cap = 0.5 * (1.5**2 + 1.5**2) / 2
    assert unstable_cost(sc) == pytest.approx(np.log10(cap / 1e-3) + 2.0, abs=1e-12)
    assert unstable_cost(sc) == pytest.approx(5.05, abs=5e-3)
    w = CostWeights(overshoot=2.0, saturation=3.0)
    assert unstable_cost(sc, w) == pytest.approx(np.log10(cap / 1e-3) + 5.0, abs=1e-12)
    m = {
        "itae": np.array([1e-2]),
        "overshoot_pct": np.array([20.0]),
        "saturation_fraction": np.array([0.25]),
        "unstable": np.ones(1),
    }
    assert response_cost(m, sc, w)[0] == unstable_cost(sc, w)


# ------------------------------------------------------------------------- experiments


def test_relay_recovers_the_ultimate_point_of_a_third_order_plant() -> None:
    # 1 / (s + 1)³: K_u = 8, P_u = 2π/√3 exactly
    r = relay_feedback_linear([1.0], [1.0, 3.0, 3.0, 1.0], duration_s=40.0, dt_s=1e-2)
    ku, pu = ultimate_point(lambda w: 1.0 / (1j * w + 1.0) ** 3)
    assert ku == pytest.approx(8.0, rel=1e-6) and pu == pytest.approx(
        2 * np.pi / np.sqrt(3), rel=1e-6
    )
    assert r.ultimate_gain == pytest.approx(ku, rel=0.05)
    assert r.ultimate_period_s == pytest.approx(pu, rel=0.05)


def test_relay_recovers_the_ultimate_point_of_a_delayed_plant() -> None:
    # FOPDT e^{-0.5 s} / (s + 1) and a third-order lag with delay
    r = relay_feedback_linear([1.0], [1.0, 1.0], delay_s=0.5, duration_s=30.0, dt_s=1e-3)
    ku, pu = ultimate_point(lambda w: np.exp(-0.5j * w) / (1j * w + 1))
    assert r.ultimate_gain == pytest.approx(ku, rel=0.05)
    assert r.ultimate_period_s == pytest.approx(pu, rel=0.05)
    den = np.polymul(np.polymul([1, 1], [0.5, 1]), [0.2, 1])
    r = relay_feedback_linear([1.0], den, delay_s=0.3, duration_s=40.0, dt_s=1e-2)
    ku, pu = ultimate_point(
        lambda w: np.exp(-0.3j * w) / ((1j * w + 1) * (0.5j * w + 1) * (0.2j * w + 1))
    )
    assert r.ultimate_gain == pytest.approx(ku, rel=0.05)
    assert r.ultimate_period_s == pytest.approx(pu, rel=0.05)


def test_joint_relay_kernel_matches_the_linear_reference_loop() -> None:
    p = JointParams(sensor_noise_rad=0.0)
    r = relay_experiment(p, relay_height_nm=5.0, target_amplitude_rad=None)
    inertia, b, k = p.linearised()
    ref = relay_feedback_linear(
        [1.0], [inertia, b, k], delay_s=p.motor_delay_s, relay_height=5.0, duration_s=4.0, dt_s=1e-3
    )
    assert r.ultimate_gain == pytest.approx(ref.ultimate_gain, rel=1e-3)
    assert r.period_s == pytest.approx(ref.period_s, rel=1e-3)
    # and the describing-function estimate is near the analytic ultimate point of the joint
    ku, pu = ultimate_point(lambda w: joint_frequency_response(p, w, extra_delay_s=5e-4))
    assert r.ultimate_gain == pytest.approx(ku, rel=0.2)
    assert r.period_s == pytest.approx(pu, rel=0.1)


def test_relay_height_adapts_to_the_target_amplitude() -> None:
    p = JointParams()
    r = relay_experiment(
        p, hysteresis_rad=6e-4, target_amplitude_rad=0.02, rng=np.random.default_rng(0)
    )
    assert r.amplitude_rad == pytest.approx(0.02, rel=0.1)
    assert r.relay_height_nm <= 0.8 * p.torque_limit_nm


def test_fopdt_fit_recovers_a_true_fopdt_response() -> None:
    dt = 1e-3
    t = np.arange(8000) * dt
    k, tc, dead = 0.3, 0.6, 0.12
    y = np.where(t > dead, k * 0.5 * (1 - np.exp(-(t - dead) / tc)), 0.0)
    kf, tf, lf = fit_fopdt(y, dt, 0.5)
    assert kf == pytest.approx(k, rel=1e-3)
    assert tf == pytest.approx(tc, rel=1e-2)
    assert lf == pytest.approx(dead, abs=2e-3)


def test_identification_estimates_gravity_torque_and_noise() -> None:
    p = JointParams(sensor_noise_rad=3e-4)
    ident = identify(p, rng=np.random.default_rng(0))
    f = ident.features
    assert f["gravity_torque_estimate_nm"] == pytest.approx(p.gravity_torque_nm, rel=0.02)
    assert f["noise_std_rad"] == pytest.approx(3e-4, rel=0.2)
    assert f["fopdt_gain_rad_per_nm"] == pytest.approx(1 / p.gravity_torque_nm, rel=0.02)
    assert all(np.isfinite(v) and v >= 0 for v in f.values())
