"""Control: discrete PID against closed-form closed loops; gravity compensation; computed torque."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from medrob_gym.errors import InvalidArgumentError
from medrob_gym.models.control import (
    PID,
    computed_torque,
    gravity_compensation,
    pd_gravity_compensation,
)
from medrob_gym.models.dynamics import PlanarArm


def first_order_plant(tau_s: float, gain: float, dt: float):
    """Exact zero-order-hold discretisation of ``tau ẏ = −y + K u``."""
    a = np.exp(-dt / tau_s)
    return lambda y, u: a * y + gain * (1.0 - a) * u


def simulate(pid: PID, plant, setpoint, steps: int, y0=0.0):
    y = np.asarray(y0, dtype=float)
    ys, us = [], []
    for _ in range(steps):
        u = pid.update(setpoint, y)
        ys.append(y)
        us.append(u)
        y = plant(y, u)
    return np.array(ys), np.array(us)


def test_p_control_matches_exact_discrete_closed_loop():
    tau_s, gain, kp, dt, r = 0.4, 2.0, 3.0, 0.01, 1.5
    a = np.exp(-dt / tau_s)
    ys, _ = simulate(PID(kp, dt=dt), first_order_plant(tau_s, gain, dt), r, 300)
    lam = a - gain * (1 - a) * kp
    y_ss = gain * kp * r / (1 + gain * kp)
    k = np.arange(300)
    np.testing.assert_allclose(ys, y_ss * (1 - lam**k), atol=1e-12)


def test_p_control_matches_continuous_closed_loop():
    """y(t) = K kp r / (1 + K kp) · (1 − exp(−(1 + K kp) t / τ)) up to O(dt)."""
    tau_s, gain, kp, dt, r = 0.4, 2.0, 3.0, 1e-4, 1.0
    ys, _ = simulate(PID(kp, dt=dt), first_order_plant(tau_s, gain, dt), r, 20000)
    t = np.arange(ys.size) * dt
    closed = gain * kp * r / (1 + gain * kp) * (1 - np.exp(-(1 + gain * kp) * t / tau_s))
    assert np.max(np.abs(ys - closed)) < 2e-3


@pytest.mark.parametrize("dt", [2e-3, 1e-3])
def test_pi_step_response_matches_closed_form(dt):
    """PI with ki/kp = 1/τ cancels the plant pole: y(t) = r (1 − exp(−K kp t / τ))."""
    tau_s, gain, kp, r = 0.5, 1.5, 2.0, 1.0
    pid = PID(kp, ki=kp / tau_s, dt=dt)
    steps = int(3.0 / dt)
    ys, _ = simulate(pid, first_order_plant(tau_s, gain, dt), r, steps)
    t = np.arange(steps) * dt
    closed = r * (1 - np.exp(-gain * kp * t / tau_s))
    err = np.max(np.abs(ys - closed))
    assert err < 5 * dt  # first-order accurate discretisation
    assert abs(ys[-1] - r) < 1e-3  # integral action: no steady-state error


def test_pi_error_shrinks_linearly_with_dt():
    tau_s, gain, kp = 0.5, 1.5, 2.0
    errs = []
    for dt in (4e-3, 2e-3, 1e-3):
        steps = int(2.0 / dt)
        ys, _ = simulate(
            PID(kp, ki=kp / tau_s, dt=dt), first_order_plant(tau_s, gain, dt), 1.0, steps
        )
        t = np.arange(steps) * dt
        errs.append(np.max(np.abs(ys - (1 - np.exp(-gain * kp * t / tau_s)))))
    assert errs[0] / errs[1] == pytest.approx(2.0, rel=0.15)
    assert errs[1] / errs[2] == pytest.approx(2.0, rel=0.15)


def test_derivative_acts_on_measurement_and_is_filtered():
    pid = PID(kp=0.0, kd=2.0, dt=0.01, derivative_filter_s=0.05)
    # a set-point step with a constant measurement gives no derivative kick
    assert float(pid.update(0.0, 1.0)) == 0.0
    assert float(pid.update(5.0, 1.0)) == 0.0
    pid.reset()
    # a measurement ramp y = c t: the filtered derivative term tends to −kd c
    c = 3.0
    outs = [float(pid.update(0.0, c * k * 0.01)) for k in range(400)]
    assert outs[-1] == pytest.approx(-2.0 * c, rel=1e-9)
    # first-order filter: after one time constant (5 samples) ~ (1 − (Tf/(Tf+h))^5) of the way
    ratio = 0.05 / 0.06
    assert outs[5] == pytest.approx(-2.0 * c * (1 - ratio**5), rel=1e-9)
    # no filter: the pure backward difference at once
    raw = PID(kp=0.0, kd=2.0, dt=0.01, derivative_filter_s=0.0)
    raw.update(0.0, 0.0)
    assert float(raw.update(0.0, 0.03)) == pytest.approx(-2.0 * 3.0)


@pytest.mark.parametrize("mode", ["clamping", "back_calculation"])
def test_anti_windup_keeps_integral_bounded(mode):
    dt = 0.01
    plant = first_order_plant(0.2, 1.0, dt)
    # set-point 3 is unreachable with |u| <= 1 and plant gain 1: the output saturates for good
    kw = {"kp": 1.0, "ki": 5.0, "dt": dt, "output_limits": (-1.0, 1.0)}
    wound = PID(**kw, anti_windup="none")
    guarded = PID(**kw, anti_windup=mode)
    simulate(wound, plant, 3.0, 2000)
    _, us = simulate(guarded, plant, 3.0, 2000)
    assert np.all(np.abs(us) <= 1.0)
    assert wound.integral_ is not None and guarded.integral_ is not None
    assert float(wound.integral_) > 150.0  # ≈ ki ∫ e dt = 5 · 2 · 20 s: it winds up
    assert abs(float(guarded.integral_)) <= 1.0 + 3.0  # ≤ u_max + |P| at most
    # history: bounded all along, not only at the end
    guarded.reset()
    integrals = []
    y = 0.0
    for _ in range(2000):
        u = guarded.update(3.0, y)
        integrals.append(float(guarded.integral_))
        y = plant(y, u)
    assert max(abs(i) for i in integrals) <= 4.0


def test_anti_windup_recovers_faster_after_saturation():
    dt = 0.01
    plant = first_order_plant(0.2, 1.0, dt)

    def run(mode: str) -> float:
        pid = PID(1.0, 5.0, dt=dt, output_limits=(-1.0, 1.0), anti_windup=mode)
        y = 0.0
        for k in range(1500):
            r = 3.0 if k < 500 else 0.5  # saturate for 5 s, then a reachable set-point
            u = pid.update(r, y)
            y = plant(y, u)
            if k >= 500 and abs(y - 0.5) < 0.02:
                return k * dt
        return np.inf

    assert run("clamping") < run("none")
    assert run("back_calculation") < run("none")


def test_output_limits_are_respected_elementwise():
    pid = PID(kp=[1.0, 10.0], dt=0.01, output_limits=([-0.5, -2.0], [0.5, 2.0]))
    np.testing.assert_allclose(pid.update([1.0, 1.0], [0.0, 0.0]), [0.5, 2.0])
    np.testing.assert_allclose(pid.update([-1.0, -1.0], [0.0, 0.0]), [-0.5, -2.0])
    # array limits alone set the number of controllers, scalar signals broadcast
    per_limit = PID(kp=1.0, ki=1.0, dt=0.1, output_limits=(None, np.array([0.5, 1.0, 2.0])))
    for _ in range(3):
        out = per_limit.update(5.0, 0.0)
    np.testing.assert_allclose(out, [0.5, 1.0, 2.0])
    assert per_limit.integral_ is not None and per_limit.integral_.shape == (3,)


@settings(max_examples=25, deadline=None)
@given(
    kp=st.lists(st.floats(0, 10), min_size=4, max_size=4),
    ki=st.lists(st.floats(0, 10), min_size=4, max_size=4),
    kd=st.lists(st.floats(0, 1), min_size=4, max_size=4),
)
def test_vectorised_pid_equals_independent_pids(kp, ki, kd):
    dt = 0.01
    plant = first_order_plant(0.3, 1.2, dt)
    vec = PID(kp, ki, kd, dt=dt, output_limits=(-2.0, 2.0))
    ys_vec, _ = simulate(vec, plant, 1.0, 100, y0=np.zeros(4))
    for i in range(4):
        single = PID(kp[i], ki[i], kd[i], dt=dt, output_limits=(-2.0, 2.0))
        ys, _ = simulate(single, plant, 1.0, 100)
        np.testing.assert_allclose(ys_vec[:, i], ys, rtol=1e-12, atol=1e-12)


def test_reset_gives_identical_runs():
    plant = first_order_plant(0.3, 1.2, 0.01)
    pid = PID(2.0, 1.0, 0.1, dt=0.01, output_limits=(-1.0, 1.0))
    a, _ = simulate(pid, plant, 1.0, 200)
    pid.reset()
    assert pid.integral_ is None
    b, _ = simulate(pid, plant, 1.0, 200)
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"kp": -1.0}, "kp"),
        ({"ki": np.nan}, "ki"),
        ({"kd": [0.1, -0.1]}, "kd"),
        ({"dt": 0.0}, "dt"),
        ({"output_limits": (1.0, -1.0)}, "output_limits"),
        ({"output_limits": (0.0,)}, "output_limits"),
        ({"anti_windup": "integrator_reset"}, "anti_windup"),
        ({"derivative_filter_s": -0.1}, "derivative_filter_s"),
        ({"tracking_time_s": 0.0}, "tracking_time_s"),
    ],
)
def test_pid_bad_params(kwargs, name):
    args = {"kp": 1.0}
    args.update(kwargs)
    with pytest.raises(InvalidArgumentError, match=f"^{name}:"):
        PID(**args)


def test_pid_bad_update_arguments():
    pid = PID(1.0)
    with pytest.raises(InvalidArgumentError, match=r"^measurement:"):
        pid.update(1.0, np.nan)
    pid.update(np.zeros(3), np.zeros(3))
    with pytest.raises(InvalidArgumentError, match=r"^measurement:"):
        pid.update(np.zeros(2), np.zeros(2))  # shape change without reset()


# -- arm controllers ------------------------------------------------------------------------


def test_gravity_compensation_makes_the_arm_float():
    arm = PlanarArm([0.4, 0.3], [1.0, 0.6], damping=0.1)
    q = np.array([0.3, 0.8])
    np.testing.assert_allclose(
        arm.forward_dynamics(q, np.zeros(2), gravity_compensation(arm, q)), 0.0, atol=1e-12
    )


def test_pd_gravity_compensation_converges():
    arm = PlanarArm([0.4, 0.3], [1.0, 0.6])
    q, qd = np.array([-1.0, 0.5]), np.zeros(2)
    q_ref = np.array([0.7, -0.4])
    for _ in range(4000):
        tau = pd_gravity_compensation(arm, q, qd, q_ref, kp=20.0, kd=3.0)
        q, qd = arm.rk4_step(q, qd, tau, 2e-3)
    np.testing.assert_allclose(q, q_ref, atol=1e-4)


def test_computed_torque_linearises_the_arm():
    rng = np.random.default_rng(2)
    arm = PlanarArm([0.4, 0.3, 0.2], [1.0, 0.6, 0.3], damping=0.2)
    q, qd, q_ref, qd_ref, qdd_ref = rng.uniform(-1, 1, (5, 3))
    kp, kd = 25.0, 10.0
    tau = computed_torque(arm, q, qd, q_ref, qd_ref, qdd_ref, kp, kd)
    qdd = arm.forward_dynamics(q, qd, tau)
    # closed loop: ë + kd ė + kp e = 0 with e = q_ref − q
    np.testing.assert_allclose(qdd, qdd_ref + kd * (qd_ref - qd) + kp * (q_ref - q), atol=1e-10)


def test_computed_torque_tracks_a_trajectory():
    arm = PlanarArm([0.4, 0.3], [1.0, 0.6], damping=0.05)
    dt, w = 1e-3, 2.0
    q, qd = np.zeros(2), np.zeros(2)
    worst = 0.0
    for k in range(3000):
        t = k * dt
        ref = np.array([0.5 * np.sin(w * t), 0.3 * np.cos(w * t)])
        ref_d = np.array([0.5 * w * np.cos(w * t), -0.3 * w * np.sin(w * t)])
        ref_dd = -(w**2) * ref
        tau = computed_torque(arm, q, qd, ref, ref_d, ref_dd, kp=100.0, kd=20.0)
        q, qd = arm.rk4_step(q, qd, tau, dt)
        if t > 1.0:
            worst = max(
                worst,
                float(
                    np.max(
                        np.abs(
                            q - np.array([0.5 * np.sin(w * (t + dt)), 0.3 * np.cos(w * (t + dt))])
                        )
                    )
                ),
            )
    assert worst < 5e-3


@settings(max_examples=40, deadline=None)
@given(
    kp=st.floats(0, 20),
    ki=st.floats(0.01, 50),
    kd=st.floats(0, 0.5),
    u_max=st.floats(0.1, 5),
    r=st.floats(-10, 10),
    mode=st.sampled_from(["clamping", "back_calculation"]),
)
def test_integral_stays_bounded_under_saturation_property(kp, ki, kd, u_max, r, mode):
    """|I| ≤ u_max + sup|P + D| + ki·H·sup|e| with H = h (clamping) or H = Tt
    (back-calculation: I moves by a convex combination towards u_max − P − D + ki Tt e)."""
    dt = 0.01
    plant = first_order_plant(0.2, 1.0, dt)
    pid = PID(kp, ki, kd, dt=dt, output_limits=(-u_max, u_max), anti_windup=mode)
    y, sup_pd, sup_e, worst = 0.0, 0.0, 0.0, 0.0
    for _ in range(500):
        e = r - y
        u = pid.update(r, y)
        assert pid.derivative_ is not None and pid.integral_ is not None
        sup_pd = max(sup_pd, abs(kp * e + float(pid.derivative_)))
        sup_e = max(sup_e, abs(e))
        worst = max(worst, abs(float(pid.integral_)))
        assert abs(float(u)) <= u_max
        y = plant(y, float(u))
    horizon = dt if mode == "clamping" else max(float(pid.tt), dt)
    assert worst <= u_max + sup_pd + ki * horizon * sup_e + 1e-9


@pytest.mark.parametrize(
    "tracking_time_s, integral",
    [
        (0.5, 1.0 - 0.9 / 0.5),  # I_1 = ki h e + (h / Tt)(u - v) = 1 + 0.2 * (1 - 10)
        (2.0, 1.0 - 0.9 / 2.0),
        (0.05, 1.0 - 9.0),  # h / Tt capped at 1: the whole excess (u - v) is bled at once
        (None, 1.0 - 0.9 / 1.0),  # default Tt = Ti = kp / ki = 1 s (kd = 0)
    ],
)
def test_back_calculation_bleeds_the_integrator_with_the_tracking_time(
    tracking_time_s: float | None, integral: float
) -> None:
    pid = PID(
        1.0,
        1.0,
        0.0,
        dt=0.1,
        output_limits=(-1.0, 1.0),
        anti_windup="back_calculation",
        tracking_time_s=tracking_time_s,
    )
    assert float(pid.update(setpoint=10.0, measurement=0.0)) == 1.0  # v = 10 saturates at 1
    assert float(pid.integral_) == pytest.approx(integral, rel=1e-12)
