"""Dynamics: the pendulum joint and PlanarArm, checked against closed forms and MuJoCo."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from medrob_gym.errors import InvalidArgumentError
from medrob_gym.models.dynamics import (
    GRAVITY,
    PlanarArm,
    pendulum_acceleration,
    pendulum_energy,
    pendulum_torque,
)

RTOL = 1e-6  # the bound for analytic vs MuJoCo


def random_arm(rng: np.random.Generator, n: int, *, damping: bool = True) -> PlanarArm:
    return PlanarArm(
        lengths=rng.uniform(0.1, 1.0, n),
        masses=rng.uniform(0.2, 3.0, n),
        com_fractions=rng.uniform(0.1, 1.0, n),
        inertias=rng.uniform(1e-3, 0.1, n),
        damping=rng.uniform(0.0, 1.0, n) if damping else 0.0,
    )


def mujoco_state(arm: PlanarArm, q, qd, tau):
    model = mujoco.MjModel.from_xml_string(arm.to_mjcf())
    data = mujoco.MjData(model)
    data.qpos[:] = q
    data.qvel[:] = qd
    data.ctrl[:] = tau
    mujoco.mj_forward(model, data)
    mass = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, mass)
    return model, data, mass


def assert_rel(actual, expected, rtol=RTOL):
    scale = max(1.0, float(np.max(np.abs(expected))))
    np.testing.assert_allclose(actual, expected, rtol=0, atol=rtol * scale)


# -- pendulum -----------------------------------------------------------------------------


def test_pendulum_torque_matches_lagrangian_terms():
    m, ln, b = 2.0, 0.5, 0.3
    th, thd, thdd = 0.7, -1.2, 3.0
    expected = m * ln**2 * thdd + b * thd + m * GRAVITY * ln * np.sin(th)
    assert pendulum_torque(th, thd, thdd, m, ln, b) == pytest.approx(expected)
    # holding still needs exactly m g l sin θ; hanging straight down needs nothing
    assert pendulum_torque(th, 0.0, 0.0, m, ln) == pytest.approx(m * GRAVITY * ln * np.sin(th))
    assert pendulum_torque(0.0, 0.0, 0.0, m, ln) == 0.0


def test_free_swing_acceleration_is_minus_g_over_l_sin():
    th = np.linspace(-3, 3, 7)
    np.testing.assert_allclose(
        pendulum_acceleration(th, 0.0, 0.0, 1.3, 0.8), -GRAVITY / 0.8 * np.sin(th)
    )


@settings(max_examples=60, deadline=None)
@given(
    th=st.floats(-10, 10),
    thd=st.floats(-20, 20),
    thdd=st.floats(-50, 50),
    m=st.floats(0.01, 100),
    ln=st.floats(0.01, 10),
    b=st.floats(0, 5),
)
def test_pendulum_acceleration_inverts_torque(th, thd, thdd, m, ln, b):
    tau = pendulum_torque(th, thd, thdd, m, ln, b)
    assert pendulum_acceleration(th, thd, tau, m, ln, b) == pytest.approx(thdd, abs=1e-7, rel=1e-7)


def test_pendulum_vectorised_over_plants():
    rng = np.random.default_rng(1)
    m = rng.uniform(0.5, 2, 100)
    ln = rng.uniform(0.2, 1, 100)
    b = rng.uniform(0, 1, 100)
    th, thd, tau = rng.normal(size=(3, 100))
    vec = pendulum_acceleration(th, thd, tau, m, ln, b)
    assert vec.shape == (100,)
    for i in (0, 17, 99):
        assert vec[i] == pytest.approx(
            float(pendulum_acceleration(th[i], thd[i], tau[i], m[i], ln[i], b[i]))
        )


def test_pendulum_matches_one_link_mujoco_arm():
    # a point mass at the end of a link: arm angle q from +x, pendulum θ = q + π/2 from down
    arm = PlanarArm([0.6], [1.5], com_fractions=[1.0], inertias=[1e-9], damping=0.2)
    q, qd, tau = -0.4, 1.1, 0.7
    _, data, _ = mujoco_state(arm, [q], [qd], [tau])
    expected = pendulum_acceleration(q + np.pi / 2, qd, tau, 1.5, 0.6, 0.2)
    assert data.qacc[0] == pytest.approx(float(expected), rel=1e-6)


def test_pendulum_free_swing_conserves_energy():
    m, ln = 1.0, 0.7

    def rhs(_t, y):
        return [y[1], float(pendulum_acceleration(y[0], y[1], 0.0, m, ln))]

    sol = solve_ivp(rhs, (0, 10), [2.5, 0.0], rtol=1e-10, atol=1e-12)
    e = pendulum_energy(sol.y[0], sol.y[1], m, ln)
    assert np.max(np.abs(e - e[0])) < 1e-7 * abs(e[0])


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"mass": 0.0}, "mass"),
        ({"mass": -1.0}, "mass"),
        ({"length": np.array([1.0, 0.0])}, "length"),
        ({"theta": np.nan}, "theta"),
        ({"damping": -0.1}, "damping"),
    ],
)
def test_pendulum_bad_input_names_argument(kwargs, name):
    args = {"theta": 0.1, "theta_dot": 0.0, "theta_ddot": 0.0, "mass": 1.0, "length": 1.0}
    args.update(kwargs)
    with pytest.raises(InvalidArgumentError, match=f"^{name}:"):
        pendulum_torque(**args)


def test_a_bad_sequence_is_quoted_as_the_user_wrote_it():
    # docs/models.md quotes `lengths: must be > 0, got [0.3, -1.0]`; the message read
    # `got array([ 0.3, -1. ])`
    with pytest.raises(InvalidArgumentError) as exc:
        PlanarArm(lengths=(0.3, -1.0), masses=(1.0, 1.0))
    assert str(exc.value) == "lengths: must be > 0, got [0.3, -1.0]"
    with pytest.raises(InvalidArgumentError, match=r"^damping: must be >= 0, got -0\.1$"):
        pendulum_torque(0.1, 0.0, 0.0, 1.0, 1.0, damping=-0.1)


# -- PlanarArm vs MuJoCo ------------------------------------------------------------------


@pytest.mark.parametrize("n", [2, 3])
@pytest.mark.parametrize("seed", range(5))
def test_planar_arm_matches_mujoco(n, seed):
    rng = np.random.default_rng(100 * n + seed)
    arm = random_arm(rng, n)
    q = rng.uniform(-np.pi, np.pi, n)
    qd = rng.uniform(-5, 5, n)
    tau = rng.uniform(-10, 10, n)
    model, data, mass = mujoco_state(arm, q, qd, tau)
    assert_rel(arm.mass_matrix(q), mass)
    assert_rel(arm.bias(q, qd), data.qfrc_bias)
    assert_rel(arm.forward_dynamics(q, qd, tau), data.qacc)
    assert_rel(-arm.as_joint_array(arm.damping, "damping") * qd, data.qfrc_passive)
    assert_rel(arm.tip_position(q), data.site("tip").xpos[[0, 2]])
    jacp = np.zeros((3, n))
    mujoco.mj_jacSite(model, data, jacp, None, model.site("tip").id)
    assert_rel(arm.jacobian(q), jacp[[0, 2]])
    # the y coordinate (out of the plane) stays 0
    assert abs(data.site("tip").xpos[1]) < 1e-12
    # gravity = bias at rest; energy = MuJoCo's (potential relative to the base height)
    _, data0, _ = mujoco_state(arm, q, np.zeros(n), np.zeros(n))
    assert_rel(arm.gravity(q), data0.qfrc_bias)


def test_inverse_dynamics_matches_mj_inverse():
    rng = np.random.default_rng(7)
    arm = random_arm(rng, 3)
    q, qd, qdd = rng.uniform(-2, 2, (3, 3))
    model = mujoco.MjModel.from_xml_string(arm.to_mjcf())
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:], data.qacc[:] = q, qd, qdd
    mujoco.mj_inverse(model, data)
    assert_rel(arm.inverse_dynamics(q, qd, qdd), data.qfrc_inverse)
    # forward dynamics inverts inverse dynamics
    np.testing.assert_allclose(
        arm.forward_dynamics(q, qd, arm.inverse_dynamics(q, qd, qdd)), qdd, atol=1e-10
    )


def test_mujoco_energy_matches():
    rng = np.random.default_rng(3)
    arm = random_arm(rng, 3)
    q, qd = rng.uniform(-2, 2, (2, 3))
    xml = arm.to_mjcf().replace(
        '<flag contact="disable"/>', '<flag contact="disable" energy="enable"/>'
    )
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:] = q, qd
    mujoco.mj_forward(model, data)
    assert arm.potential_energy(q) == pytest.approx(data.energy[0], rel=1e-9, abs=1e-12)
    assert arm.kinetic_energy(q, qd) == pytest.approx(data.energy[1], rel=1e-9)


def test_mujoco_simulation_follows_analytic_rk4():
    arm = PlanarArm([0.4, 0.3], [1.0, 0.7], damping=0.05)
    dt = 1e-3
    model = mujoco.MjModel.from_xml_string(arm.to_mjcf(dt, integrator="RK4"))
    data = mujoco.MjData(model)
    q, qd = np.array([0.3, -0.5]), np.zeros(2)
    data.qpos[:] = q
    tau = np.array([0.5, -0.2])
    data.ctrl[:] = tau
    for _ in range(500):
        mujoco.mj_step(model, data)
        q, qd = arm.rk4_step(q, qd, tau, dt)
    np.testing.assert_allclose(data.qpos, q, atol=1e-9)
    np.testing.assert_allclose(data.qvel, qd, atol=1e-8)


@pytest.mark.parametrize("integrator", ["Euler", "implicitfast", "implicit"])
def test_mjcf_loads_with_every_integrator_and_limits(integrator):
    arm = PlanarArm([0.3, 0.2, 0.1], [1.0, 0.5, 0.2], damping=0.1)
    model = mujoco.MjModel.from_xml_string(
        arm.to_mjcf(0.005, integrator=integrator, torque_limits=[5, 3, 1])
    )
    assert model.opt.timestep == 0.005
    assert model.nu == 3 and model.nq == 3
    np.testing.assert_allclose(model.actuator_ctrlrange, [[-5, 5], [-3, 3], [-1, 1]])
    assert model.site("tip").id >= 0
    np.testing.assert_allclose(model.body_mass[1:], arm.masses)


def test_worldbody_extra_is_inserted():
    arm = PlanarArm([0.3, 0.2], [1.0, 0.5])
    xml = arm.to_mjcf(worldbody_extra='<site name="target" pos="0.2 0 0.1" size="0.01"/>')
    model = mujoco.MjModel.from_xml_string(xml)
    np.testing.assert_allclose(model.site("target").pos, [0.2, 0, 0.1])


# -- properties -----------------------------------------------------------------------------


@settings(max_examples=40, deadline=None)
@given(
    n=st.integers(1, 6),
    seed=st.integers(0, 2**32 - 1),
)
def test_mass_matrix_symmetric_positive_definite(n, seed):
    rng = np.random.default_rng(seed)
    arm = random_arm(rng, n)
    q = rng.uniform(-np.pi, np.pi, n)
    mass = arm.mass_matrix(q)
    np.testing.assert_allclose(mass, mass.T, atol=1e-12)
    assert np.min(np.linalg.eigvalsh(mass)) > 0


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 5))
def test_mass_matrix_from_kinetic_energy(seed, n):
    """K(q, qd) = ½ Σ m_i |v_ci|² + ½ Σ I_i φ̇_i², from finite differences of COM positions."""
    rng = np.random.default_rng(seed)
    arm = random_arm(rng, n)
    q, qd = rng.uniform(-2, 2, (2, n))
    com = arm.com_fractions
    h = 1e-6

    def com_positions(qq):
        pts = arm.joint_positions(qq)
        return pts[:-1] + np.array(com)[:, None] * (pts[1:] - pts[:-1])

    v = (com_positions(q + h * qd) - com_positions(q - h * qd)) / (2 * h)
    phid = np.cumsum(qd)
    ke = 0.5 * np.sum(np.array(arm.masses) * np.sum(v**2, axis=1)) + 0.5 * np.sum(
        np.array(arm.inertias) * phid**2
    )
    assert arm.kinetic_energy(q, qd) == pytest.approx(ke, rel=1e-7)


def test_batched_calls_equal_single_calls():
    rng = np.random.default_rng(11)
    arm = random_arm(rng, 3)
    q, qd, tau = rng.uniform(-2, 2, (3, 8, 3))
    batch = arm.forward_dynamics(q, qd, tau)
    assert batch.shape == (8, 3)
    for i in range(8):
        np.testing.assert_allclose(batch[i], arm.forward_dynamics(q[i], qd[i], tau[i]))
    assert arm.mass_matrix(q).shape == (8, 3, 3)
    assert arm.jacobian(q).shape == (8, 2, 3)
    assert arm.energy(q, qd).shape == (8,)


def test_free_swing_conserves_energy():
    """No damping, no torque: RK4 at dt = 1 ms keeps energy within 1e-6 of its scale over 5 s."""
    arm = PlanarArm([0.5, 0.4, 0.3], [1.0, 0.8, 0.5])
    q, qd = np.array([0.2, 0.5, -0.3]), np.zeros(3)
    e0 = float(arm.energy(q, qd))
    scale = arm.g * float(np.sum(arm.masses)) * arm.reach  # J: the size of the energy swings
    worst = 0.0
    for _ in range(5000):
        q, qd = arm.rk4_step(q, qd, np.zeros(3), 1e-3)
        worst = max(worst, abs(float(arm.energy(q, qd)) - e0))
    assert worst < 1e-6 * scale
    assert np.max(np.abs(qd)) > 1.0  # it really swung


def test_damping_dissipates_energy():
    arm = PlanarArm([0.5, 0.4], [1.0, 0.8], damping=0.2)
    q, qd = np.array([0.2, 0.5]), np.zeros(2)
    energies = []
    for _ in range(2000):
        q, qd = arm.rk4_step(q, qd, np.zeros(2), 1e-3)
        energies.append(float(arm.energy(q, qd)))
    assert np.all(np.diff(energies) <= 1e-12)
    assert energies[-1] < energies[0] - 0.1


def test_gravity_torque_holds_arm_still():
    arm = PlanarArm([0.5, 0.4, 0.2], [1.0, 0.8, 0.3], damping=0.3)
    q = np.array([0.4, -0.9, 1.3])
    np.testing.assert_allclose(arm.forward_dynamics(q, np.zeros(3), arm.gravity(q)), 0, atol=1e-12)
    # horizontal 1-link rod: τ = m g l / 2
    # the public levers reproduce it: g(q)_j = g Σ_{k≥j} w_k cos φ_k
    phi = np.cumsum(q)
    levers = arm.g * arm.gravity_levers * np.cos(phi)
    np.testing.assert_allclose(arm.gravity(q), np.cumsum(levers[::-1])[::-1], atol=1e-12)
    rod = PlanarArm([0.8], [2.0])
    assert float(rod.gravity([0.0])[0]) == pytest.approx(2.0 * GRAVITY * 0.4)
    assert float(rod.gravity([np.pi / 2])[0]) == pytest.approx(0.0, abs=1e-12)


def test_defaults_are_uniform_rods():
    arm = PlanarArm([0.6, 0.3], [3.0, 1.0])
    assert arm.com_fractions == (0.5, 0.5)
    assert arm.inertias == pytest.approx((3.0 * 0.36 / 12, 1.0 * 0.09 / 12))
    assert arm.damping == (0.0, 0.0)
    assert arm.n == 2 and arm.reach == pytest.approx(0.9)
    # frozen and hashable
    with pytest.raises(AttributeError):
        arm.lengths = (1.0, 1.0)  # type: ignore[misc]
    assert hash(arm) == hash(PlanarArm((0.6, 0.3), (3.0, 1.0)))


# -- inverse kinematics of the arm ----------------------------------------------------------


@pytest.mark.parametrize("elbow", ["down", "up"])
def test_arm_ik_two_links_both_elbows(elbow):
    arm = PlanarArm([0.4, 0.3], [1.0, 1.0])
    rng = np.random.default_rng(5)
    for _ in range(50):
        r = rng.uniform(0.12, 0.69)
        a = rng.uniform(-np.pi, np.pi)
        target = r * np.array([np.cos(a), np.sin(a)])
        q = arm.inverse_kinematics(target, elbow=elbow)
        np.testing.assert_allclose(arm.tip_position(q), target, atol=1e-12)
        assert (q[1] >= 0) if elbow == "down" else (q[1] <= 0)


def test_arm_ik_redundant_chain():
    arm = PlanarArm([0.3, 0.3, 0.2, 0.1], [1.0] * 4)
    rng = np.random.default_rng(6)
    for _ in range(20):
        r = rng.uniform(0.1, 0.8)
        a = rng.uniform(-np.pi, np.pi)
        target = r * np.array([np.cos(a), np.sin(a)])
        q = arm.inverse_kinematics(target)
        np.testing.assert_allclose(arm.tip_position(q), target, atol=1e-9)


def test_arm_ik_unreachable_raises():
    with pytest.raises(InvalidArgumentError, match=r"^target:"):
        PlanarArm([0.4, 0.3], [1, 1]).inverse_kinematics([0.8, 0.0])
    with pytest.raises(InvalidArgumentError, match=r"^target:"):
        PlanarArm([0.4, 0.3, 0.2], [1, 1, 1]).inverse_kinematics([1.0, 0.0])


# -- bad input ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"lengths": [0.3, 0.0]}, "lengths"),
        ({"lengths": [0.3, -1.0]}, "lengths"),
        ({"lengths": [0.3, np.nan]}, "lengths"),
        ({"lengths": []}, "lengths"),
        ({"masses": [1.0, 0.0]}, "masses"),
        ({"masses": [1.0]}, "masses"),
        ({"com_fractions": [0.5, 1.5]}, "com_fractions"),
        ({"inertias": [0.1, 0.0]}, "inertias"),
        ({"damping": -0.1}, "damping"),
        ({"damping": [0.1, 0.1, 0.1]}, "damping"),
        ({"g": -9.81}, "g"),
    ],
)
def test_planar_arm_bad_params(kwargs, name):
    args = {"lengths": [0.3, 0.2], "masses": [1.0, 0.5]}
    args.update(kwargs)
    with pytest.raises(InvalidArgumentError, match=f"^{name}:"):
        PlanarArm(**args)


@pytest.mark.parametrize(
    ("method", "args", "name"),
    [
        ("mass_matrix", ([0.1, 0.2, 0.3],), "q"),
        ("mass_matrix", ([0.1, np.nan],), "q"),
        ("bias", ([0.1, 0.2], [0.1]), "qd"),
        ("forward_dynamics", ([0.1, 0.2], [0.0, 0.0], [np.inf, 0.0]), "tau"),
        ("inverse_dynamics", ([0.1, 0.2], [0.0, 0.0], [[1.0]]), "qdd"),
        ("tip_position", (0.3,), "q"),
        ("inverse_kinematics", ([0.1, 0.2, 0.3],), "target"),
        ("rk4_step", ([0.1, 0.2], [0.0, 0.0], [0.0, 0.0], 0.0), "dt"),
        ("to_mjcf", (-0.01,), "timestep"),
    ],
)
def test_planar_arm_bad_call_arguments(method, args, name):
    arm = PlanarArm([0.3, 0.2], [1.0, 0.5])
    with pytest.raises(InvalidArgumentError, match=f"^{name}:"):
        getattr(arm, method)(*args)


def test_to_mjcf_bad_options():
    arm = PlanarArm([0.3, 0.2], [1.0, 0.5])
    with pytest.raises(InvalidArgumentError, match=r"^integrator:"):
        arm.to_mjcf(integrator="RK2")  # type: ignore[arg-type]
    with pytest.raises(InvalidArgumentError, match=r"^torque_limits:"):
        arm.to_mjcf(torque_limits=[1.0, 0.0])


# -- documentation ----------------------------------------------------------------------------


def test_docs_examples_and_doctests_run():
    import doctest
    import re
    from pathlib import Path

    import medrob_gym.models.control as control
    import medrob_gym.models.dynamics as dynamics
    import medrob_gym.models.kinematics as kinematics

    for mod in (kinematics, dynamics, control):
        result = doctest.testmod(mod)
        assert result.failed == 0 and result.attempted > 0, mod.__name__
    doc = Path(__file__).resolve().parents[1] / "docs" / "models.md"
    blocks = re.findall(r"```python\n(.*?)```", doc.read_text(encoding="utf-8"), re.S)
    assert len(blocks) >= 2
    for block in blocks:
        exec(compile(block, str(doc), "exec"), {})


@pytest.mark.parametrize(
    ("pattern", "target"),
    [
        (r"### `PlanarArm\((.*?)\)`", "PlanarArm"),
        (r"### `PID\((.*?)\)`", "PID"),
        (r"`to_mjcf\((timestep=.*?)\)` \(the", "PlanarArm.to_mjcf"),
    ],
)
def test_models_doc_signatures_match_the_code(pattern: str, target: str) -> None:
    """docs/models.md's signatures name every argument, in order, with the code's defaults and
    its keyword-only marker (a new argument, a moved ``*`` or a changed default fails here)."""
    import ast
    import inspect
    import re
    from pathlib import Path

    from medrob_gym.models import control, dynamics

    doc = (Path(__file__).resolve().parents[1] / "docs" / "models.md").read_text("utf-8")
    match = re.search(pattern, doc, re.S)
    assert match, pattern
    documented = ast.parse(f"def f({' '.join(match.group(1).split())}): pass").body[0].args
    owner, _, method = target.partition(".")
    obj = getattr(dynamics, owner, None) or getattr(control, owner)
    params = list(inspect.signature(getattr(obj, method) if method else obj).parameters.values())
    params = [p for p in params if p.name != "self"]
    doc_pos = [a.arg for a in documented.args]
    doc_kw = [a.arg for a in documented.kwonlyargs]
    code_pos = [p.name for p in params if p.kind is not p.KEYWORD_ONLY]
    code_kw = [p.name for p in params if p.kind is p.KEYWORD_ONLY]
    assert (doc_pos, doc_kw) == (code_pos, code_kw)
    doc_defaults = dict(
        zip(doc_pos[len(doc_pos) - len(documented.defaults) :], documented.defaults, strict=True)
    )
    doc_defaults |= {
        a.arg: d for a, d in zip(documented.kwonlyargs, documented.kw_defaults, strict=True) if d
    }
    code_defaults = {p.name: p.default for p in params if p.default is not p.empty}
    assert set(doc_defaults) == set(code_defaults)
    for name, node in doc_defaults.items():
        assert ast.literal_eval(node) == code_defaults[name], name
