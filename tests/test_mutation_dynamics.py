"""Mutation-driven tests of ``medrob_gym.models.dynamics``: closed forms written out by hand
(the 1- and 2-link Lagrange equations, the pendulum's energy), batched shapes, the MJCF's
numbers as MuJoCo reads them, and the exact argument messages."""

from __future__ import annotations

from collections.abc import Callable
from xml.etree import ElementTree

import mujoco
import numpy as np
import pytest

from medrob_gym.errors import InvalidArgumentError
from medrob_gym.models.dynamics import (
    GRAVITY,
    PlanarArm,
    pendulum_acceleration,
    pendulum_energy,
    pendulum_torque,
)

# a 2-link arm with every parameter distinct from the defaults and from 1
L1, L2 = 0.7, 0.45
M1, M2 = 1.3, 0.6
C1, C2 = 0.4, 0.7
I1, I2 = 0.05, 0.02
B1, B2 = 0.3, 0.1
G = 7.5


def two_link() -> PlanarArm:
    return PlanarArm(
        lengths=(L1, L2),
        masses=(M1, M2),
        com_fractions=(C1, C2),
        inertias=(I1, I2),
        damping=(B1, B2),
        g=G,
    )


def closed_form(
    q: np.ndarray, qd: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, float]:
    """M, h (Coriolis + centrifugal + gravity), g(q), kinetic and potential energy of the
    2-link arm from the Lagrangian written out by hand (a_i = c_i l_i the COM distances)."""
    a1, a2 = C1 * L1, C2 * L2
    q1, q2 = q
    d1, d2 = qd
    c2, s2 = np.cos(q2), np.sin(q2)
    m11 = I1 + I2 + M1 * a1**2 + M2 * (L1**2 + a2**2 + 2 * L1 * a2 * c2)
    m12 = I2 + M2 * (a2**2 + L1 * a2 * c2)
    m22 = I2 + M2 * a2**2
    mass = np.array([[m11, m12], [m12, m22]])
    grav = np.array(
        [
            G * ((M1 * a1 + M2 * L1) * np.cos(q1) + M2 * a2 * np.cos(q1 + q2)),
            G * M2 * a2 * np.cos(q1 + q2),
        ]
    )
    hk = M2 * L1 * a2 * s2
    cor = np.array([-hk * (2 * d1 * d2 + d2**2), hk * d1**2])
    ke = 0.5 * qd @ mass @ qd
    pe = G * ((M1 * a1 + M2 * L1) * np.sin(q1) + M2 * a2 * np.sin(q1 + q2))
    return mass, cor + grav, grav, float(ke), float(pe)


STATES = np.array([[[0.3, -0.8], [1.1, 2.0], [-2.4, 0.6]], [[0.0, 0.0], [-0.5, 1.7], [2.9, -1.3]]])
VELS = np.array([[[1.2, -0.7], [-2.0, 0.4], [0.5, 3.0]], [[0.0, 1.0], [2.2, -1.1], [-0.3, -0.9]]])


def test_two_link_matches_hand_written_lagrangian_batched() -> None:
    # bugs: a wrong lever, a wrong sign or factor in M or h, an axis mixed up in a batch
    # (every method is called on a (2, 3, 2) batch and compared state by state)
    arm = two_link()
    mass = arm.mass_matrix(STATES)
    bias = arm.bias(STATES, VELS)
    grav = arm.gravity(STATES)
    ke = arm.kinetic_energy(STATES, VELS)
    pe = arm.potential_energy(STATES)
    en = arm.energy(STATES, VELS)
    qdd = np.array([0.9, -1.4])
    tau = arm.inverse_dynamics(STATES, VELS, np.broadcast_to(qdd, STATES.shape))
    assert mass.shape == (2, 3, 2, 2) and bias.shape == grav.shape == tau.shape == (2, 3, 2)
    assert ke.shape == pe.shape == en.shape == (2, 3)
    for i in range(2):
        for j in range(3):
            m_ref, h_ref, g_ref, ke_ref, pe_ref = closed_form(STATES[i, j], VELS[i, j])
            np.testing.assert_allclose(mass[i, j], m_ref, rtol=1e-12)
            np.testing.assert_allclose(bias[i, j], h_ref, rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(grav[i, j], g_ref, rtol=1e-12, atol=1e-12)
            assert ke[i, j] == pytest.approx(ke_ref, rel=1e-12)
            assert pe[i, j] == pytest.approx(pe_ref, rel=1e-12, abs=1e-12)
            assert en[i, j] == pytest.approx(ke_ref + pe_ref, rel=1e-12, abs=1e-12)
            damp = np.array([B1, B2]) * VELS[i, j]
            np.testing.assert_allclose(tau[i, j], m_ref @ qdd + h_ref + damp, rtol=1e-12)
    fd = arm.forward_dynamics(STATES, VELS, tau)
    np.testing.assert_allclose(fd, np.broadcast_to(qdd, STATES.shape), atol=1e-12)


def test_one_link_rod_closed_forms() -> None:
    # bugs: the default inertia m l²/12 or COM 1/2 wrong, damping or torque sign in q̈
    m, ln, b = 2.0, 0.8, 0.25
    rod = PlanarArm([ln], [m], damping=b, g=G)
    q, qd, tau = 0.6, -1.5, 0.9
    inertia = m * ln**2 / 12 + m * (ln / 2) ** 2  # about the joint: m l² / 3
    assert float(rod.mass_matrix([q])[0, 0]) == pytest.approx(inertia, rel=1e-12)
    expected = (tau - b * qd - m * G * ln / 2 * np.cos(q)) / inertia
    assert float(rod.forward_dynamics([q], [qd], [tau])[0]) == pytest.approx(expected, rel=1e-12)
    assert float(rod.potential_energy([q])) == pytest.approx(m * G * ln / 2 * np.sin(q))


def test_joint_positions_batched_closed_form() -> None:
    # bugs: cumsum over the whole batch (axis=None), the (x, z) pair stacked on the wrong
    # axis, the batch shape cut wrongly
    arm = two_link()
    pts = arm.joint_positions(STATES)
    assert pts.shape == (2, 3, 3, 2)
    for i in range(2):
        for j in range(3):
            q1, q2 = STATES[i, j]
            elbow = [L1 * np.cos(q1), L1 * np.sin(q1)]
            tip = [elbow[0] + L2 * np.cos(q1 + q2), elbow[1] + L2 * np.sin(q1 + q2)]
            np.testing.assert_allclose(pts[i, j], [[0, 0], elbow, tip], atol=1e-15)
    np.testing.assert_allclose(arm.tip_position(STATES), pts[..., -1, :], atol=1e-15)


def test_gravity_levers_values_and_read_only() -> None:
    # bugs: w not Aᵀ m, or the documented read-only array left writable
    w = two_link().gravity_levers
    np.testing.assert_allclose(w, [M1 * C1 * L1 + M2 * L1, M2 * C2 * L2], rtol=1e-12)
    with pytest.raises(ValueError, match="read-only"):
        w[0] = 1.0


def test_rk4_one_step_by_hand() -> None:
    # bugs: a wrong stage weight or half step in the RK4 tableau (one step, 1-link rod)
    m, ln, b, tau = 1.5, 0.6, 0.2, 0.4
    rod = PlanarArm([ln], [m], damping=b, g=G)
    inertia = m * ln**2 / 3

    def f(q: float, v: float) -> float:
        return (tau - b * v - m * G * ln / 2 * np.cos(q)) / inertia

    q0, v0, h = 0.3, 1.2, 0.05
    k1q, k1v = v0, f(q0, v0)
    k2q, k2v = v0 + h / 2 * k1v, f(q0 + h / 2 * k1q, v0 + h / 2 * k1v)
    k3q, k3v = v0 + h / 2 * k2v, f(q0 + h / 2 * k2q, v0 + h / 2 * k2v)
    k4q, k4v = v0 + h * k3v, f(q0 + h * k3q, v0 + h * k3v)
    q1 = q0 + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
    v1 = v0 + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    q, v = rod.rk4_step([q0], [v0], [tau], h)
    assert float(q[0]) == pytest.approx(q1, rel=1e-13)
    assert float(v[0]) == pytest.approx(v1, rel=1e-13)


# -- pendulum ----------------------------------------------------------------------------------


def test_pendulum_closed_forms_and_defaults() -> None:
    # bugs: energy's ½ or sign, a mass factor inverted (m = 1 hides it), default damping ≠ 0
    m, ln, g = 1.7, 0.9, 4.0
    th, thd = 0.8, -2.1
    e = pendulum_energy(th, thd, m, ln, g)
    assert float(e) == pytest.approx(0.5 * m * ln**2 * thd**2 - m * g * ln * np.cos(th))
    assert float(pendulum_energy(th, thd, m, ln)) == pytest.approx(
        0.5 * m * ln**2 * thd**2 - m * GRAVITY * ln * np.cos(th)
    )
    # default damping is 0: a moving, unaccelerated pendulum needs only m g l sin θ
    assert float(pendulum_torque(th, thd, 0.0, m, ln)) == pytest.approx(
        m * GRAVITY * ln * np.sin(th)
    )
    assert float(pendulum_acceleration(th, thd, 0.0, m, ln)) == pytest.approx(
        -GRAVITY / ln * np.sin(th)
    )
    # g = 0 is allowed (no gravity): only inertia and damping remain
    assert float(pendulum_torque(th, thd, 2.0, m, ln, 0.3, 0.0)) == pytest.approx(
        m * ln**2 * 2.0 + 0.3 * thd
    )
    assert float(pendulum_acceleration(th, thd, 1.0, m, ln, 0.3, 0.0)) == pytest.approx(
        (1.0 - 0.3 * thd) / (m * ln**2)
    )
    assert float(pendulum_energy(th, thd, m, ln, 0.0)) == pytest.approx(0.5 * m * ln**2 * thd**2)


@pytest.mark.parametrize(
    ("func", "kwargs", "message"),
    [
        (pendulum_torque, {"theta_dot": np.nan}, "theta_dot: "),
        (pendulum_torque, {"theta_ddot": np.inf}, "theta_ddot: "),
        (pendulum_torque, {"g": -1.0}, "g: must be >= 0, got -1.0"),
        (pendulum_torque, {"mass": -2}, "mass: must be > 0, got -2.0"),
        (pendulum_torque, {"length": [1.0, 0.0]}, "length: must be > 0, got [1.0, 0.0]"),
        (pendulum_acceleration, {"theta": np.nan}, "theta: "),
        (pendulum_acceleration, {"theta_dot": np.nan}, "theta_dot: "),
        (pendulum_acceleration, {"torque": np.nan}, "torque: "),
        (pendulum_acceleration, {"g": -1.0}, "g: must be >= 0, got -1.0"),
        (pendulum_acceleration, {"damping": -0.5}, "damping: must be >= 0, got -0.5"),
        (pendulum_acceleration, {"mass": 0.0}, "mass: must be > 0, got 0.0"),
        (pendulum_acceleration, {"length": 0.0}, "length: must be > 0, got 0.0"),
        (pendulum_energy, {"theta": np.nan}, "theta: "),
        (pendulum_energy, {"theta_dot": np.nan}, "theta_dot: "),
        (pendulum_energy, {"g": -1.0}, "g: must be >= 0, got -1.0"),
        (pendulum_energy, {"mass": 0.0}, "mass: must be > 0, got 0.0"),
        (pendulum_energy, {"length": -1.0}, "length: must be > 0, got -1.0"),
    ],
)
def test_pendulum_messages_name_the_argument(
    func: Callable[..., object], kwargs: dict[str, object], message: str
) -> None:
    # bugs: an argument checked under another name, a wrong bound in the message
    args: dict[str, object] = {"theta": 0.1, "theta_dot": 0.0, "mass": 1.0, "length": 1.0}
    if func is pendulum_torque:
        args["theta_ddot"] = 0.0
    if func is pendulum_acceleration:
        args["torque"] = 0.0
    args.update(kwargs)
    with pytest.raises(InvalidArgumentError) as exc:
        func(**args)
    assert str(exc.value).startswith(message)
    if not message.endswith(": "):
        assert str(exc.value) == message


def test_long_bad_sequence_is_cut_at_80_characters() -> None:
    # bug: the message's width of 80 characters changed
    lengths = [0.125 + k for k in range(20)] + [-1.0]
    text = repr([float(v) for v in lengths])
    with pytest.raises(InvalidArgumentError) as exc:
        PlanarArm(lengths=lengths, masses=[1.0] * 21)
    assert str(exc.value) == f"lengths: must be > 0, got {text[:77]}..."


# -- PlanarArm parameters ------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (
            {"lengths": [[0.3, 0.2]], "masses": [1.0]},
            "lengths: expected a 1-D sequence of at least one link length, got shape (1, 2)",
        ),
        (
            {"lengths": [], "masses": []},
            "lengths: expected a 1-D sequence of at least one link length, got shape (0,)",
        ),
        (
            {"masses": [1.0]},
            "masses: expected 2 values (one per link, like lengths), got shape (1,)",
        ),
        ({"com_fractions": [0.5, 1.5]}, "com_fractions: must be in [0, 1], got [0.5, 1.5]"),
        ({"com_fractions": [-0.1, 0.5]}, "com_fractions: must be in [0, 1], got [-0.1, 0.5]"),
        (
            {"com_fractions": [0.5, 0.5, 0.5]},
            "com_fractions: expected a number or 2 values (one per link), got shape (3,)",
        ),
        (
            {"inertias": [[0.1, 0.1]]},
            "inertias: expected a number or 2 values (one per link), got shape (1, 2)",
        ),
        ({"inertias": [0.1, -0.2]}, "inertias: must be > 0, got [0.1, -0.2]"),
        (
            {"damping": [0.1, 0.1, 0.1]},
            "damping: expected a number or 2 values (one per link), got shape (3,)",
        ),
        ({"damping": [0.1, -0.2]}, "damping: must be >= 0, got [0.1, -0.2]"),
        ({"g": -1.0}, "g: must be finite and >= 0, got -1.0"),
        ({"link_radius": 0.0}, "link_radius: must be finite and > 0, got 0.0"),
        ({"masses": [1.0, -0.5]}, "masses: must be > 0, got [1.0, -0.5]"),
        ({"com_fractions": [0.5, np.nan]}, "com_fractions: "),
    ],
)
def test_planar_arm_parameter_messages(kwargs: dict[str, object], message: str) -> None:
    # bugs: a parameter checked under another name, a wrong bound or shape in the message
    args: dict[str, object] = {"lengths": [0.3, 0.2], "masses": [1.0, 0.5]}
    args.update(kwargs)
    with pytest.raises(InvalidArgumentError) as exc:
        PlanarArm(**args)  # type: ignore[arg-type]
    if message.endswith(": "):
        assert str(exc.value).startswith(message)
    else:
        assert str(exc.value) == message


def test_planar_arm_boundary_parameters_are_accepted() -> None:
    # bugs: com_fractions = 0 or 1, zero damping or g = 0 refused (`<=` for `<`); a scalar not
    # broadcast to every link; the stored values not plain tuples of floats
    # (a number for com_fractions or inertias is accepted, as for damping)
    arm = PlanarArm(
        [0.3, 0.2],
        [1.0, 0.5],
        com_fractions=0.0,  # type: ignore[arg-type]
        inertias=0.01,  # type: ignore[arg-type]
        damping=0.0,
        g=0.0,
    )
    assert arm.com_fractions == (0.0, 0.0)
    assert arm.inertias == (0.01, 0.01)
    assert arm.damping == (0.0, 0.0)
    assert arm.g == 0.0 and type(arm.g) is float
    assert type(arm.lengths) is tuple and type(arm.lengths[0]) is float
    np.testing.assert_allclose(arm.gravity([0.4, 0.2]), 0.0)
    one = PlanarArm([0.3], [1.0], com_fractions=[1.0], damping=2.5, link_radius=0.05)
    assert one.damping == (2.5,) and one.link_radius == 0.05 and one.n == 1


def test_numpy_scalar_g_and_radius_are_stored_as_floats() -> None:
    # bug: the checked g or link_radius not stored back: a NumPy scalar then stays one, and
    # to_mjcf writes its repr (``np.float64(-5.0)``) into the XML
    arm = PlanarArm([0.3], [1.0], g=np.float64(5.0), link_radius=np.float32(0.25))  # type: ignore[arg-type]
    assert type(arm.g) is float and type(arm.link_radius) is float
    assert arm.g == 5.0 and arm.link_radius == 0.25
    xml = arm.to_mjcf()
    assert 'gravity="0 0 -5.0"' in xml and 'size="0.25"' in xml
    model = mujoco.MjModel.from_xml_string(xml)
    np.testing.assert_allclose(model.opt.gravity, [0, 0, -5.0])
    np.testing.assert_allclose(model.geom_size[0, 0], 0.25)


# -- call arguments ------------------------------------------------------------------------


CALLS = [
    ("joint_positions", ("BAD",), "q"),
    ("tip_position", ("BAD",), "q"),
    ("jacobian", ("BAD",), "q"),
    ("mass_matrix", ("BAD",), "q"),
    ("gravity", ("BAD",), "q"),
    ("potential_energy", ("BAD",), "q"),
    ("bias", ("BAD", "OK"), "q"),
    ("bias", ("OK", "BAD"), "qd"),
    ("inverse_dynamics", ("BAD", "OK", "OK"), "q"),
    ("inverse_dynamics", ("OK", "BAD", "OK"), "qd"),
    ("inverse_dynamics", ("OK", "OK", "BAD"), "qdd"),
    ("forward_dynamics", ("BAD", "OK", "OK"), "q"),
    ("forward_dynamics", ("OK", "BAD", "OK"), "qd"),
    ("forward_dynamics", ("OK", "OK", "BAD"), "tau"),
    ("kinetic_energy", ("BAD", "OK"), "q"),
    ("kinetic_energy", ("OK", "BAD"), "qd"),
    ("energy", ("BAD", "OK"), "q"),
    ("energy", ("OK", "BAD"), "qd"),
    ("rk4_step", ("BAD", "OK", "OK", 0.01), "q"),
    ("rk4_step", ("OK", "BAD", "OK", 0.01), "qd"),
    ("rk4_step", ("OK", "OK", "BAD", 0.01), "tau"),
]


@pytest.mark.parametrize(("method", "args", "name"), CALLS)
def test_every_call_argument_is_named_in_its_message(
    method: str, args: tuple[object, ...], name: str
) -> None:
    # bug: an argument checked under another name (or None): the message must name it
    arm = PlanarArm([0.3, 0.2], [1.0, 0.5])
    real = [[0.1, 0.2, 0.3] if a == "BAD" else [0.1, 0.2] if a == "OK" else a for a in args]
    with pytest.raises(InvalidArgumentError) as exc:
        getattr(arm, method)(*real)
    assert str(exc.value) == f"{name}: expected shape (..., 2) for this 2-link arm, got (3,)"


# -- inverse kinematics ----------------------------------------------------------------------


def test_ik_redundant_q0_strict_and_message() -> None:
    # bugs: q0 ignored or checked under another name, strict=False still raising, the
    # iteration budget (500) or the message's numbers changed
    arm = PlanarArm([0.4, 0.3, 0.2], [1.0, 1.0, 1.0])
    q_exact = np.array([0.5, -0.7, 0.9])
    target = arm.tip_position(q_exact)
    # starting at a solution: no iteration, exactly q0 back
    np.testing.assert_array_equal(arm.inverse_kinematics(target, q_exact), q_exact)
    with pytest.raises(InvalidArgumentError) as exc:
        arm.inverse_kinematics(target, q0=[[0.1, 0.2, 0.3]])
    assert str(exc.value) == "q0: expected shape (3,), got (1, 3)"
    with pytest.raises(InvalidArgumentError, match=r"^q0: expected shape \(\.\.\., 3\)"):
        arm.inverse_kinematics(target, q0=[0.1, 0.2])
    # unreachable: the message gives the error left (that of strict=False's answer), the
    # iteration budget and the reach
    q = arm.inverse_kinematics([1.0, 0.0], strict=False)
    err = float(np.linalg.norm(arm.tip_position(q) - [1.0, 0.0]))
    assert 0.1 <= err < 0.2
    with pytest.raises(InvalidArgumentError) as exc:
        arm.inverse_kinematics([1.0, 0.0])
    assert str(exc.value) == (
        f"target: [1.0, 0.0] not reached (error {err:.3g} m after 500 iterations; reach is 0.9 m)"
    )
    # tol reaches the solver: it stops at the first step within 1e-3, well short of 1e-9
    q = arm.inverse_kinematics([0.3, 0.4], tol=1e-3)
    assert 1e-6 < np.linalg.norm(arm.tip_position(q) - [0.3, 0.4]) <= 1e-3
    q = arm.inverse_kinematics([0.3, 0.4])
    assert np.linalg.norm(arm.tip_position(q) - [0.3, 0.4]) <= 1e-10


@pytest.mark.parametrize("target", [(0.3, 0.4), (0.5, -0.2)])
def test_ik_redundant_elbows_are_mirror_images(target: tuple[float, float]) -> None:
    # bugs: the default start not aimed at the target (arctan2 of the wrong coordinates, the
    # wrong joint) or not bent by the same amount up and down, the elbow choice inverted:
    # the start is symmetric about the line to the target, so the two answers are reflections
    # of each other about it (bends negated, base angle mirrored)
    arm = PlanarArm([0.4, 0.3, 0.2], [1.0, 1.0, 1.0])
    down = arm.inverse_kinematics(target)
    up = arm.inverse_kinematics(target, elbow="up")
    assert np.all(down[1:] > 0.1) and np.all(up[1:] < -0.1)
    np.testing.assert_allclose(up[1:], -down[1:], atol=1e-9)
    aim = np.arctan2(target[1], target[0])
    np.testing.assert_allclose(up[0] + down[0], 2 * aim, atol=1e-9)


def test_ik_bad_elbow_and_target_messages() -> None:
    # bugs: elbow or target checked under another name, the choices misquoted
    arm = PlanarArm([0.4, 0.3], [1.0, 1.0])
    with pytest.raises(InvalidArgumentError) as exc:
        arm.inverse_kinematics([0.3, 0.2], elbow="left")  # type: ignore[arg-type]
    assert str(exc.value) == "elbow: must be one of 'down', 'up'; got 'left'"
    for a in (arm, PlanarArm([0.4, 0.3, 0.2], [1.0, 1.0, 1.0])):
        with pytest.raises(InvalidArgumentError) as exc:
            a.inverse_kinematics([0.3, 0.2, 0.1])
        assert str(exc.value) == "target: expected shape (2,), got (3,)"


# -- MJCF ------------------------------------------------------------------------------------


def test_mjcf_numbers_as_mujoco_reads_them() -> None:
    # bugs: a wrong gravity, model name, axis, COM, inertia, capsule, site, camera or light
    # number written into the MJCF (MuJoCo loads whatever it is given)
    arm = PlanarArm(
        [0.5, 0.3],
        [1.2, 0.4],
        com_fractions=[0.3, 0.8],
        inertias=[0.02, 0.01],
        damping=[0.4, 0.2],
        g=5.0,
        link_radius=0.03,
    )
    xml = arm.to_mjcf(0.004, integrator="implicitfast", model_name="my arm")
    model = mujoco.MjModel.from_xml_string(xml)
    assert '<mujoco model="my arm">' in xml
    # clean XML: no stray text between the elements (MuJoCo would silently ignore it)
    root = ElementTree.fromstring(xml)
    assert root.tag == "mujoco"
    for el in root.iter():
        assert not (el.text or "").strip() and not (el.tail or "").strip(), el.tag
    assert xml.endswith("</mujoco>\n")
    default = ElementTree.fromstring(arm.to_mjcf())
    for el in default.iter():
        assert not (el.text or "").strip() and not (el.tail or "").strip(), el.tag
    np.testing.assert_allclose(model.opt.gravity, [0, 0, -5.0])
    assert model.opt.timestep == 0.004
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    assert model.vis.global_.offwidth == 640 and model.vis.global_.offheight == 480
    np.testing.assert_allclose(model.jnt_axis, [[0, -1, 0], [0, -1, 0]])
    np.testing.assert_allclose(model.dof_damping, [0.4, 0.2])
    np.testing.assert_allclose(model.dof_armature, [0, 0])
    assert not model.jnt_limited.any()
    np.testing.assert_allclose(model.body_pos[1:], [[0.0, 0.0, 0.0], [0.5, 0.0, 0.0]])
    np.testing.assert_allclose(model.body_ipos[1:], [[0.15, 0, 0], [0.24, 0, 0]])
    np.testing.assert_allclose(model.body_mass[1:], [1.2, 0.4])
    # MuJoCo sorts diaginertia; the hinge's (y) and z values are the link's, x is 1e-3 of it
    np.testing.assert_allclose(
        np.sort(model.body_inertia[1:], axis=1), [[2e-5, 0.02, 0.02], [1e-5, 0.01, 0.01]]
    )
    assert [model.geom(i).name for i in range(model.ngeom)] == ["link0", "link1"]
    np.testing.assert_allclose(model.geom_size[:, 0], [0.03, 0.03])
    np.testing.assert_allclose(model.geom_size[:, 1], [0.25, 0.15])  # half lengths
    np.testing.assert_allclose(model.geom_rgba, [[0.2, 0.5, 0.8, 1]] * 2)
    assert not model.geom_contype.any() and not model.geom_conaffinity.any()
    base, tip = model.site("base"), model.site("tip")
    np.testing.assert_allclose(base.pos, 0)
    np.testing.assert_allclose(base.size[0], 1.5 * 0.03)
    np.testing.assert_allclose(base.rgba, [0.3, 0.3, 0.3, 1])
    np.testing.assert_allclose(tip.pos, [0.3, 0, 0])
    np.testing.assert_allclose(tip.size[0], 1.2 * 0.03)
    np.testing.assert_allclose(tip.rgba, [0.9, 0.2, 0.2, 1])
    cam = model.camera("side")
    np.testing.assert_allclose(cam.pos, [0, -3 * 0.8, 0])
    # xyaxes "1 0 0 0 0 1": camera looking along +y (its -z axis is world +y)
    np.testing.assert_allclose(cam.quat, [np.sqrt(0.5), np.sqrt(0.5), 0, 0], atol=1e-12)
    light = model.light("top")
    np.testing.assert_allclose(light.pos, [0, -1.6, 1.6])
    np.testing.assert_allclose(light.dir, np.array([0, 1, -1]) / np.sqrt(2), atol=1e-12)
    assert [model.actuator(i).name for i in range(model.nu)] == ["motor0", "motor1"]
    np.testing.assert_allclose(model.actuator_gear[:, 0], [1, 1])
    assert not model.actuator_ctrllimited.any()
    assert [model.joint(i).name for i in range(model.njnt)] == ["joint0", "joint1"]
    assert [model.body(i).name for i in range(1, model.nbody)] == ["link0", "link1"]


def test_mjcf_scalar_torque_limit_and_tiny_inertia() -> None:
    # bugs: a scalar limit not broadcast to every motor, a limit of 0 accepted, the axial
    # inertia's 1e-12 floor lost (MuJoCo then rejects a point mass)
    arm = PlanarArm([0.6], [1.5], com_fractions=[1.0], inertias=[1e-12])
    model = mujoco.MjModel.from_xml_string(arm.to_mjcf(torque_limits=2.5))
    np.testing.assert_allclose(model.actuator_ctrlrange, [[-2.5, 2.5]])
    assert model.actuator_ctrllimited.all()
    assert float(np.min(model.body_inertia[1])) == pytest.approx(1e-12)
    with pytest.raises(InvalidArgumentError) as exc:
        arm.to_mjcf(torque_limits=0.0)
    assert str(exc.value) == "torque_limits: must be > 0, got [0.0]"
    with pytest.raises(InvalidArgumentError) as exc:
        arm.to_mjcf(integrator="rk4")  # type: ignore[arg-type]
    assert str(exc.value) == (
        "integrator: must be one of 'Euler', 'RK4', 'implicit', 'implicitfast'; got 'rk4'"
    )
    with pytest.raises(InvalidArgumentError, match=r"^torque_limits: "):
        arm.to_mjcf(torque_limits=np.nan)
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4  # the default
    assert model.opt.timestep == 0.002
    assert '<mujoco model="planar_arm">' in arm.to_mjcf()
