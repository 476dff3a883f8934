"""Kinematics: transforms, DH chains, Jacobians, static torques, IK, the C-arm preset."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from medrob_gym.errors import InvalidArgumentError
from medrob_gym.models.dynamics import PlanarArm
from medrob_gym.models.kinematics import (
    DHJoint,
    c_arm_dh,
    dh,
    forward_kinematics,
    geometric_jacobian,
    inverse_kinematics_dls,
    planar_2link_ik,
    rot,
    static_torques,
    trans,
)

angles = st.floats(-10.0, 10.0)
axes = st.sampled_from(["x", "y", "z"])


def random_chain(rng: np.random.Generator, n: int) -> tuple[DHJoint, ...]:
    return tuple(
        DHJoint(
            kind="revolute" if rng.random() < 0.6 else "prismatic",
            theta=rng.uniform(-np.pi, np.pi),
            d=rng.uniform(-0.5, 0.5),
            a=rng.uniform(-0.5, 0.5),
            alpha=rng.uniform(-np.pi, np.pi),
        )
        for _ in range(n)
    )


# a 6-axis arm (PUMA 560-like standard DH, m) for full-pose IK
PUMA = (
    DHJoint(alpha=np.pi / 2),
    DHJoint(a=0.4318),
    DHJoint(d=0.15, a=0.0203, alpha=-np.pi / 2),
    DHJoint(d=0.4318, alpha=np.pi / 2),
    DHJoint(alpha=-np.pi / 2),
    DHJoint(),
)


# -- elementary transforms ---------------------------------------------------------------


@settings(max_examples=100, deadline=None)
@given(axis=axes, theta=angles)
def test_rotations_are_orthonormal_with_det_one(axis, theta):
    r = rot(axis, theta)
    np.testing.assert_allclose(r[:3, :3] @ r[:3, :3].T, np.eye(3), atol=1e-12)
    assert np.linalg.det(r[:3, :3]) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_array_equal(r[3], [0, 0, 0, 1])
    np.testing.assert_array_equal(r[:3, 3], 0)
    # the rotation axis is fixed, and rot(axis, -θ) undoes it
    i = "xyz".index(axis)
    np.testing.assert_allclose(r[:3, i], np.eye(3)[i], atol=1e-15)
    np.testing.assert_allclose(r @ rot(axis, -theta), np.eye(4), atol=1e-12)
    # same as scipy's (active, right-handed) rotation
    np.testing.assert_allclose(r[:3, :3], Rotation.from_euler(axis, theta).as_matrix(), atol=1e-12)


def test_rotations_match_lecture_notes_matrices():
    th = 0.3
    c, s = np.cos(th), np.sin(th)
    np.testing.assert_allclose(
        rot("x", th), [[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1]]
    )
    np.testing.assert_allclose(
        rot("y", th), [[c, 0, s, 0], [0, 1, 0, 0], [-s, 0, c, 0], [0, 0, 0, 1]]
    )
    np.testing.assert_allclose(
        rot("z", th), [[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
    )


@settings(max_examples=50, deadline=None)
@given(axis=axes, a=st.floats(-100, 100), b=st.floats(-100, 100))
def test_translations_compose_additively(axis, a, b):
    t = trans(axis, a)
    np.testing.assert_allclose(t[:3, :3], np.eye(3))
    assert t[:3, 3]["xyz".index(axis)] == a
    np.testing.assert_allclose(t @ trans(axis, b), trans(axis, a + b), atol=1e-12)


def test_rot_and_trans_vectorise():
    th = np.linspace(-1, 1, 5)
    batch = rot("y", th)
    assert batch.shape == (5, 4, 4)
    for i, t in enumerate(th):
        np.testing.assert_array_equal(batch[i], rot("y", t))
    assert trans("z", np.zeros((2, 3))).shape == (2, 3, 4, 4)


@settings(max_examples=100, deadline=None)
@given(theta=angles, d=st.floats(-5, 5), a=st.floats(-5, 5), alpha=angles)
def test_dh_is_product_of_elementary_transforms(theta, d, a, alpha):
    expected = rot("z", theta) @ trans("z", d) @ trans("x", a) @ rot("x", alpha)
    np.testing.assert_allclose(dh(theta, d, a, alpha), expected, atol=1e-12)


# -- chains ------------------------------------------------------------------------------


@settings(max_examples=50, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 7))
def test_dh_chain_equals_product_of_its_transforms(seed, n):
    rng = np.random.default_rng(seed)
    chain = random_chain(rng, n)
    q = rng.uniform(-2, 2, n)
    expected = np.eye(4)
    for joint, qi in zip(chain, q, strict=True):
        if joint.kind == "revolute":
            a_i = dh(joint.theta + qi, joint.d, joint.a, joint.alpha)
        else:
            a_i = dh(joint.theta, joint.d + qi, joint.a, joint.alpha)
        np.testing.assert_allclose(joint.transform(qi), a_i, atol=1e-15)
        expected = expected @ a_i
    np.testing.assert_allclose(forward_kinematics(chain, q), expected, atol=1e-12)
    frames = forward_kinematics(chain, q, all_frames=True)
    assert frames.shape == (n + 1, 4, 4)
    np.testing.assert_array_equal(frames[0], np.eye(4))
    np.testing.assert_allclose(frames[1], chain[0].transform(q[0]), atol=1e-15)
    np.testing.assert_allclose(frames[-1], expected, atol=1e-12)


def planar_chain(lengths) -> tuple[DHJoint, ...]:
    return tuple(DHJoint(a=length) for length in lengths)


def test_planar_dh_chain_agrees_with_planar_arm():
    arm = PlanarArm([0.4, 0.3, 0.2], [1, 1, 1])
    q = np.array([0.3, -1.1, 0.7])
    pose = forward_kinematics(planar_chain(arm.lengths), q)
    # DH plane is x–y with z the joint axis; the arm's plane is x–z
    np.testing.assert_allclose(pose[:2, 3], arm.tip_position(q), atol=1e-12)
    np.testing.assert_allclose(
        geometric_jacobian(planar_chain(arm.lengths), q)[:2], arm.jacobian(q), atol=1e-12
    )


def fd_jacobian(chain, q, h=1e-6):
    n = len(q)
    jac = np.zeros((6, n))
    for i in range(n):
        dq = np.zeros(n)
        dq[i] = h
        tp, tm = forward_kinematics(chain, q + dq), forward_kinematics(chain, q - dq)
        jac[:3, i] = (tp[:3, 3] - tm[:3, 3]) / (2 * h)
        # angular velocity: ω^ = Ṙ Rᵀ
        w_hat = (tp[:3, :3] - tm[:3, :3]) / (2 * h) @ forward_kinematics(chain, q)[:3, :3].T
        jac[3:, i] = [w_hat[2, 1], w_hat[0, 2], w_hat[1, 0]]
    return jac


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 7))
def test_jacobian_equals_finite_differences(seed, n):
    rng = np.random.default_rng(seed)
    chain = random_chain(rng, n)
    q = rng.uniform(-2, 2, n)
    np.testing.assert_allclose(geometric_jacobian(chain, q), fd_jacobian(chain, q), atol=1e-7)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 6))
def test_static_torques_agree_with_virtual_work(seed, n):
    """τ·δq = f·δx + m·δθ for small δq (first order: error O(|δq|²))."""
    rng = np.random.default_rng(seed)
    chain = random_chain(rng, n)
    q = rng.uniform(-2, 2, n)
    wrench = rng.normal(size=6)
    tau = static_torques(geometric_jacobian(chain, q), wrench)
    for eps in (1e-4, 1e-5):
        dq = eps * rng.normal(size=n)
        t0, t1 = forward_kinematics(chain, q), forward_kinematics(chain, q + dq)
        dx = t1[:3, 3] - t0[:3, 3]
        dtheta = Rotation.from_matrix(t1[:3, :3] @ t0[:3, :3].T).as_rotvec()
        work = wrench[:3] @ dx + wrench[3:] @ dtheta
        assert tau @ dq == pytest.approx(work, abs=50 * eps**2 * (1 + np.abs(wrench).sum()))


def test_static_torques_match_lecture_cross_products():
    """Planar arm, force f at the tip: τ_j = (r_tip − r_j) × f (z component)."""
    arm = PlanarArm([0.5, 0.4, 0.3], [1, 1, 1])
    q = np.array([0.4, -0.8, 1.2])
    f = np.array([2.0, -5.0])
    tau = static_torques(arm.jacobian(q), f)
    pts = arm.joint_positions(q)
    for j in range(3):
        r = pts[-1] - pts[j]
        assert tau[j] == pytest.approx(r[0] * f[1] - r[1] * f[0])
    # a 3-vector force on a 6×n Jacobian uses the linear rows
    chain = random_chain(np.random.default_rng(0), 4)
    jac = geometric_jacobian(chain, np.zeros(4))
    np.testing.assert_allclose(
        static_torques(jac, [1.0, 2.0, 3.0]), static_torques(jac, [1.0, 2.0, 3.0, 0, 0, 0])
    )


# -- inverse kinematics ---------------------------------------------------------------------


@pytest.mark.parametrize("seed", range(3))
def test_two_link_ik_then_fk_gives_target_both_elbows(seed):
    rng = np.random.default_rng(seed)
    l1, l2 = rng.uniform(0.2, 1.0, 2)
    chain = planar_chain([l1, l2])
    for _ in range(100):
        r = rng.uniform(abs(l1 - l2) + 1e-3, l1 + l2 - 1e-3)
        a = rng.uniform(-np.pi, np.pi)
        target = r * np.array([np.cos(a), np.sin(a)])
        sols = planar_2link_ik(target, l1, l2)
        assert sols.shape == (2, 2)
        assert sols[0, 1] >= 0 >= sols[1, 1]
        assert not np.allclose(sols[0], sols[1])
        for q in sols:
            np.testing.assert_allclose(forward_kinematics(chain, q)[:2, 3], target, atol=1e-12)


def test_two_link_ik_at_the_boundary_and_unreachable():
    sols = planar_2link_ik([0.7, 0.0], 0.4, 0.3)  # fully stretched: both elbows coincide
    np.testing.assert_allclose(sols, 0.0, atol=1e-7)
    with pytest.raises(InvalidArgumentError, match=r"^target:.*unreachable"):
        planar_2link_ik([0.8, 0.0], 0.4, 0.3)
    with pytest.raises(InvalidArgumentError, match=r"^target:.*unreachable"):
        planar_2link_ik([0.05, 0.0], 0.4, 0.3)


@pytest.mark.parametrize("seed", range(5))
def test_dls_ik_reaches_random_full_poses(seed):
    rng = np.random.default_rng(seed)
    q_true = rng.uniform(-1.5, 1.5, 6)
    target = forward_kinematics(PUMA, q_true)
    res = inverse_kinematics_dls(PUMA, target, q_true + rng.normal(0, 0.3, 6))
    assert res.converged, res
    np.testing.assert_allclose(forward_kinematics(PUMA, res.q), target, atol=1e-8)


def test_dls_ik_position_only_on_c_arm_and_unreachable():
    chain = c_arm_dh()
    rng = np.random.default_rng(4)
    for _ in range(5):
        q_true = np.concatenate(
            [
                rng.uniform(0, 0.4, 1),
                rng.uniform(-1, 1, 1),
                rng.uniform(0, 0.4, 1),
                rng.uniform(-1, 1, 2),
            ]
        )
        target = forward_kinematics(chain, q_true)[:3, 3]
        res = inverse_kinematics_dls(chain, target, np.zeros(5))
        assert res.converged
        np.testing.assert_allclose(forward_kinematics(chain, res.q)[:3, 3], target, atol=1e-8)
    # an unreachable target for a planar 2-link chain: least-squares nearest, not converged
    res = inverse_kinematics_dls(planar_chain([0.4, 0.3]), [2.0, 0.0, 0.0], [0.1, 0.1])
    assert not res.converged
    tip = forward_kinematics(planar_chain([0.4, 0.3]), res.q)[:3, 3]
    # it ends stretched out towards the target (DLS creeps slowly into the singularity)
    assert np.linalg.norm(tip) > 0.69
    assert abs(np.arctan2(tip[1], tip[0])) < 0.05
    assert res.error == pytest.approx(np.linalg.norm(tip - [2.0, 0.0, 0.0]))


# -- the C-arm ------------------------------------------------------------------------------


def test_c_arm_has_two_prismatic_three_revolute_joints():
    chain = c_arm_dh()
    assert [j.kind for j in chain] == ["prismatic", "revolute", "prismatic", "revolute", "revolute"]
    assert [j.name for j in chain] == ["lift", "wig-wag", "arm", "angulation", "orbital"]


def test_c_arm_is_isocentric():
    """Angulation and orbital rotation move the source on a sphere about a fixed isocentre."""
    sid = 0.65
    chain = c_arm_dh(source_isocenter_m=sid)
    rng = np.random.default_rng(8)
    base = np.array([0.2, 0.3, 0.1, 0.0, 0.0])
    iso = forward_kinematics(chain, base, all_frames=True)[4, :3, 3]
    for _ in range(20):
        q = base.copy()
        q[3:] = rng.uniform(-np.pi, np.pi, 2)
        frames = forward_kinematics(chain, q, all_frames=True)
        np.testing.assert_allclose(frames[4, :3, 3], iso, atol=1e-12)
        assert np.linalg.norm(frames[-1, :3, 3] - iso) == pytest.approx(sid)


def test_c_arm_lift_moves_vertically_and_arm_horizontally():
    chain = c_arm_dh()
    p0 = forward_kinematics(chain, np.zeros(5))[:3, 3]
    p_lift = forward_kinematics(chain, [0.1, 0, 0, 0, 0])[:3, 3]
    np.testing.assert_allclose(p_lift - p0, [0, 0, 0.1], atol=1e-12)
    p_arm = forward_kinematics(chain, [0, 0.4, 0.1, 0, 0])[:3, 3]
    p_arm0 = forward_kinematics(chain, [0, 0.4, 0.0, 0, 0])[:3, 3]
    d = p_arm - p_arm0
    assert abs(d[2]) < 1e-12 and np.linalg.norm(d) == pytest.approx(0.1)


# -- bad input ------------------------------------------------------------------------------


def test_unknown_axis_and_nan_angle():
    with pytest.raises(InvalidArgumentError, match=r"^axis:"):
        rot("w", 0.1)
    with pytest.raises(InvalidArgumentError, match=r"^axis:"):
        trans("X", 0.1)
    with pytest.raises(InvalidArgumentError, match=r"^theta:"):
        rot("x", np.nan)
    with pytest.raises(InvalidArgumentError, match=r"^a:"):
        trans("x", np.inf)
    with pytest.raises(InvalidArgumentError, match=r"^alpha:"):
        dh(0, 0, 0, "a lot")


def test_bad_chain_arguments():
    chain = planar_chain([0.4, 0.3])
    with pytest.raises(InvalidArgumentError, match=r"^q:"):
        forward_kinematics(chain, [0.1, 0.2, 0.3])
    with pytest.raises(InvalidArgumentError, match=r"^q:"):
        geometric_jacobian(chain, [0.1, np.nan])
    with pytest.raises(InvalidArgumentError, match=r"^dh_table:"):
        forward_kinematics([], [])
    with pytest.raises(InvalidArgumentError, match=r"^dh_table:"):
        forward_kinematics([(0, 0, 1, 0)], [0.0])  # type: ignore[list-item]
    with pytest.raises(InvalidArgumentError, match=r"^kind:"):
        DHJoint(kind="spherical")  # type: ignore[arg-type]
    with pytest.raises(InvalidArgumentError, match=r"^alpha:"):
        DHJoint(alpha=np.nan)
    with pytest.raises(InvalidArgumentError, match=r"^wrench:"):
        static_torques(np.zeros((6, 2)), np.zeros(5))
    with pytest.raises(InvalidArgumentError, match=r"^target:"):
        inverse_kinematics_dls(chain, np.zeros(4))
    with pytest.raises(InvalidArgumentError, match=r"^q0:"):
        inverse_kinematics_dls(chain, np.zeros(3), q0=[0.0])
    with pytest.raises(InvalidArgumentError, match=r"^l2:"):
        planar_2link_ik([0.1, 0.1], 0.4, -0.3)
    with pytest.raises(InvalidArgumentError, match=r"^source_isocenter_m:"):
        c_arm_dh(source_isocenter_m=0.0)
