"""Robot kinematics: homogeneous transforms, Denavit–Hartenberg chains, Jacobians and IK.

Conventions (SI units throughout):

* angles in radians, lengths in metres, forces in N, torques in N·m;
* a pose is a 4×4 homogeneous matrix ``[[R, p], [0, 0, 0, 1]]`` (``R`` 3×3 rotation, ``p`` in m);
* the geometric Jacobian is 6×n, rows ``[v_x, v_y, v_z, ω_x, ω_y, ω_z]`` in the base frame
  (linear velocity of the end-effector origin first, then angular velocity);
* a wrench is ``[f_x, f_y, f_z, m_x, m_y, m_z]`` (N, N·m) acting at the end-effector origin,
  expressed in the base frame.

The elementary matrices are ``R(axis, θ)`` and ``T(axis, a)`` as in Schweikard & Ernst (Medical Robotics, Springer 2015); a standard
Denavit–Hartenberg (DH) row is ``A_i = R(z, θ_i) · T(z, d_i) · T(x, a_i) · R(x, α_i)`` and the
chain's pose is ``ᴮM_G = A_1 · A_2 ⋯ A_n``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial.transform import Rotation

from medrob_gym._validation import as_finite_array, check_choice, check_int, check_positive
from medrob_gym.errors import InvalidArgumentError
from medrob_gym.typing import BoolArray, FloatArray

__all__ = [
    "DHJoint",
    "IKResult",
    "c_arm_dh",
    "dh",
    "dls_solve",
    "forward_kinematics",
    "geometric_jacobian",
    "inverse_kinematics_dls",
    "planar_2link_ik",
    "rot",
    "static_torques",
    "trans",
]

_AXES = ("x", "y", "z")
JointKind = Literal["revolute", "prismatic"]


def _angle(theta: ArrayLike, name: str) -> FloatArray:
    return as_finite_array(theta, name)


def rot(axis: str, theta: ArrayLike) -> FloatArray:
    """Homogeneous rotation ``R(axis, θ)`` by ``theta`` (rad) about ``axis`` ("x", "y" or "z").

    ``theta`` may be an array; the result then has shape ``theta.shape + (4, 4)``.

    >>> np.round(rot("z", np.pi / 2)[:3, :3] @ [1, 0, 0], 12)
    array([0., 1., 0.])
    """
    check_choice(axis, "axis", _AXES)
    th = _angle(theta, "theta")
    c, s = np.cos(th), np.sin(th)
    out = np.zeros((*th.shape, 4, 4))
    i = _AXES.index(axis)
    j, k = (i + 1) % 3, (i + 2) % 3  # the rotated plane (y, z), (z, x) or (x, y)
    out[..., i, i] = 1.0
    out[..., j, j] = c
    out[..., j, k] = -s
    out[..., k, j] = s
    out[..., k, k] = c
    out[..., 3, 3] = 1.0
    return out


def trans(axis: str, a: ArrayLike) -> FloatArray:
    """Homogeneous translation ``T(axis, a)`` by ``a`` (m) along ``axis`` ("x", "y" or "z")."""
    check_choice(axis, "axis", _AXES)
    d = as_finite_array(a, "a")
    out = np.zeros((*d.shape, 4, 4))
    out[..., [0, 1, 2, 3], [0, 1, 2, 3]] = 1.0
    out[..., _AXES.index(axis), 3] = d
    return out


def _dh_unchecked(theta: ArrayLike, d: ArrayLike, a: ArrayLike, alpha: ArrayLike) -> FloatArray:
    """``R(z,θ) T(z,d) T(x,a) R(x,α)`` in closed form, broadcast over its arguments."""
    theta, d, a, alpha = np.broadcast_arrays(theta, d, a, alpha)
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    out = np.zeros((*theta.shape, 4, 4))
    out[..., 0, 0] = ct
    out[..., 0, 1] = -st * ca
    out[..., 0, 2] = st * sa
    out[..., 0, 3] = a * ct
    out[..., 1, 0] = st
    out[..., 1, 1] = ct * ca
    out[..., 1, 2] = -ct * sa
    out[..., 1, 3] = a * st
    out[..., 2, 1] = sa
    out[..., 2, 2] = ca
    out[..., 2, 3] = d
    out[..., 3, 3] = 1.0
    return out


def dh(theta: ArrayLike, d: ArrayLike, a: ArrayLike, alpha: ArrayLike) -> FloatArray:
    """Standard Denavit–Hartenberg transform ``R(z, θ) · T(z, d) · T(x, a) · R(x, α)``.

    ``theta``, ``alpha`` in rad; ``d``, ``a`` in m. Arguments broadcast (result ``(..., 4, 4)``).
    """
    return _dh_unchecked(
        _angle(theta, "theta"),
        as_finite_array(d, "d"),
        as_finite_array(a, "a"),
        _angle(alpha, "alpha"),
    )


@dataclass(frozen=True)
class DHJoint:
    """One row of a standard DH table: a revolute or prismatic joint.

    The joint variable ``q`` is added to ``theta`` (rad) for a revolute joint and to ``d`` (m)
    for a prismatic one; the other three parameters are constant.

    Attributes:
        kind: ``"revolute"`` or ``"prismatic"``.
        theta: joint angle offset θ (rad).
        d: offset along the previous z axis (m).
        a: link length along the new x axis (m).
        alpha: link twist about the new x axis (rad).
        name: optional label (e.g. "orbital").
    """

    kind: JointKind = "revolute"
    theta: float = 0.0
    d: float = 0.0
    a: float = 0.0
    alpha: float = 0.0
    name: str = ""

    def __post_init__(self) -> None:
        check_choice(self.kind, "kind", ("revolute", "prismatic"))
        for field in ("theta", "d", "a", "alpha"):
            val = as_finite_array(getattr(self, field), field, shape=())
            object.__setattr__(self, field, float(val))

    @property
    def is_revolute(self) -> bool:
        return self.kind == "revolute"

    def transform(self, q: float) -> FloatArray:
        """The 4×4 transform ``A_i(q)`` of this joint at joint value ``q`` (rad or m)."""
        qv = as_finite_array(q, "q", shape=())
        return _joint_transforms((self,), qv[None])[0]


def _check_table(dh_table: Sequence[DHJoint]) -> tuple[DHJoint, ...]:
    table = tuple(dh_table)
    if not table:
        raise InvalidArgumentError("dh_table: must contain at least one DHJoint, got none")
    for i, row in enumerate(table):
        if not isinstance(row, DHJoint):
            raise InvalidArgumentError(
                f"dh_table: row {i} must be a DHJoint, got {type(row).__name__}"
            )
    return table


@lru_cache(maxsize=128)
def _table_arrays(
    table: tuple[DHJoint, ...],
) -> tuple[BoolArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """The DH parameters of a chain as arrays (cached: DHJoint is frozen and hashable)."""
    rev = np.array([j.is_revolute for j in table])
    params = np.array([(j.theta, j.d, j.a, j.alpha) for j in table]).T
    return rev, params[0], params[1], params[2], params[3]


def _joint_transforms(table: tuple[DHJoint, ...], q: FloatArray) -> FloatArray:
    """All joint transforms ``A_1 … A_n`` at once, shape (n, 4, 4)."""
    rev, theta, d, a, alpha = _table_arrays(table)
    return _dh_unchecked(np.where(rev, theta + q, theta), np.where(rev, d, d + q), a, alpha)


def _check_q(q: ArrayLike, n: int, name: str = "q") -> FloatArray:
    return as_finite_array(q, name, shape=(n,))


def forward_kinematics(
    dh_table: Sequence[DHJoint], q: ArrayLike, *, all_frames: bool = False
) -> FloatArray:
    """Pose of the end-effector, ``ᴮM_G = A_1(q_1) · A_2(q_2) ⋯ A_n(q_n)``.

    Args:
        dh_table: the chain's DH rows (base to tip).
        q: joint values, shape (n,) — rad for revolute, m for prismatic joints.
        all_frames: return every frame ``[I, A_1, A_1 A_2, …]`` (shape (n+1, 4, 4)) instead
            of only the last one (4, 4).
    """
    table = _check_table(dh_table)
    qv = _check_q(q, len(table))
    a = _joint_transforms(table, qv)
    if not all_frames:
        pose = a[0]
        for i in range(1, len(table)):
            pose = pose @ a[i]
        return pose
    frames = np.empty((len(table) + 1, 4, 4))
    frames[0] = np.eye(4)
    for i in range(len(table)):
        frames[i + 1] = frames[i] @ a[i]
    return frames


def geometric_jacobian(dh_table: Sequence[DHJoint], q: ArrayLike) -> FloatArray:
    """Geometric Jacobian (6×n) of the end-effector origin, in the base frame.

    Column i (joint i acting about / along ``z_{i-1}``, the z axis of frame i-1):

    * revolute: ``[z_{i-1} × (p_n − p_{i-1}); z_{i-1}]``
    * prismatic: ``[z_{i-1}; 0]``

    so that ``[v; ω] = J(q) · q̇``.
    """
    table = _check_table(dh_table)
    frames = forward_kinematics(table, q, all_frames=True)
    z = frames[:-1, :3, 2]  # z_{i-1}, shape (n, 3)
    p = frames[:-1, :3, 3]
    p_end = frames[-1, :3, 3]
    rev = _table_arrays(table)[0]
    jac = np.zeros((6, len(table)))
    jac[:3] = np.where(rev[:, None], np.cross(z, p_end - p), z).T
    jac[3:] = np.where(rev[:, None], z, 0.0).T
    return jac


def static_torques(jacobian: ArrayLike, wrench: ArrayLike) -> FloatArray:
    """Joint torques / forces that balance a wrench at the end-effector: ``τ = Jᵀ f``.

    Args:
        jacobian: the geometric Jacobian, shape (m, n) — 6×n (spatial), or 3×n / 2×n for a
            pure force on a position Jacobian (e.g. :meth:`PlanarArm.jacobian`).
        wrench: shape (m,) — ``[f; moment]`` (N, N·m), or a force (N) of length 3 (with a 6×n
            Jacobian only its linear rows are used) or matching a 2×n planar Jacobian.

    Returns:
        ``τ`` (n,), N·m for revolute and N for prismatic joints. By virtual work,
        ``τ · δq = f · δx`` for every small joint displacement ``δq`` with ``δx = J δq``.
    """
    jac = as_finite_array(jacobian, "jacobian", ndim=2)
    f = as_finite_array(wrench, "wrench", ndim=1)
    if jac.shape[0] == 6 and f.shape[0] == 3:
        jac = jac[:3]
    if f.shape[0] != jac.shape[0]:
        raise InvalidArgumentError(
            f"wrench: expected length {jac.shape[0]} to match the jacobian's {jac.shape[0]} rows "
            f"(or 3 for a force on a 6-row jacobian), got {f.shape[0]}"
        )
    return jac.T @ f


def planar_2link_ik(target: ArrayLike, l1: float, l2: float, *, tol: float = 1e-9) -> FloatArray:
    """Closed-form inverse kinematics of the planar 2-link arm, both elbow solutions.

    Tip position ``x = l1 cos q1 + l2 cos(q1+q2)``, ``y = l1 sin q1 + l2 sin(q1+q2)``.
    With ``c2 = (x² + y² − l1² − l2²) / (2 l1 l2)`` and ``s2 = ±√(1 − c2²)``:
    ``q2 = atan2(s2, c2)``, ``q1 = atan2(y, x) − atan2(l2 s2, l1 + l2 c2)``.

    Args:
        target: tip position (x, y) in m, in the arm's plane.
        l1, l2: link lengths (m).
        tol: slack accepted on ``|c2| ≤ 1`` (dimensionless) at the workspace boundary;
            beyond it the target is unreachable.

    Returns:
        array (2, 2): row 0 is the ``q2 ≥ 0`` solution ("elbow down" when y points up),
        row 1 the ``q2 ≤ 0`` solution ("elbow up"), each ``(q1, q2)`` in rad in (−π, π].

    Raises:
        InvalidArgumentError: the target is farther than ``l1 + l2`` or closer than
            ``|l1 − l2|`` to the base.
    """
    p = as_finite_array(target, "target", shape=(2,))
    l1 = check_positive(l1, "l1")
    l2 = check_positive(l2, "l2")
    x, y = float(p[0]), float(p[1])
    c2 = (x * x + y * y - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    if abs(c2) > 1.0 + tol:
        r = float(np.hypot(x, y))
        raise InvalidArgumentError(
            f"target: {p.tolist()} is unreachable (distance {r:.6g} m outside "
            f"[{abs(l1 - l2):.6g}, {l1 + l2:.6g}] m)"
        )
    c2 = float(np.clip(c2, -1.0, 1.0))
    s2 = np.sqrt(1.0 - c2 * c2)
    out = np.empty((2, 2))
    for row, s in enumerate((s2, -s2)):
        q2 = np.arctan2(s, c2)
        q1 = np.arctan2(y, x) - np.arctan2(l2 * s, l1 + l2 * c2)
        out[row] = (np.arctan2(np.sin(q1), np.cos(q1)), q2)  # wrap q1 into (-π, π]
    return out


@dataclass(frozen=True)
class IKResult:
    """Outcome of a numerical IK solve.

    Attributes:
        q: joint values reached (n,).
        converged: whether ``error <= tol``.
        iterations: Newton steps taken.
        error: final task-space error norm (m, or mixed m/rad for a full pose).
    """

    q: FloatArray
    converged: bool
    iterations: int
    error: float


def dls_solve(
    residual: Callable[[FloatArray], FloatArray],
    jacobian: Callable[[FloatArray], FloatArray],
    q0: FloatArray,
    *,
    damping: float = 1e-2,
    tol: float = 1e-9,
    max_iter: int = 200,
    max_step: float = 0.5,
) -> IKResult:
    """Damped-least-squares (Levenberg–Marquardt style) iteration for ``residual(q) = 0``.

    Each step ``Δq = Jᵀ (J Jᵀ + λ² min(1, ‖e‖) I)⁻¹ e`` with ``e = residual(q)`` (target
    minus current): the damping fades as the error shrinks so the final steps converge like
    Gauss–Newton, while far from the target or near a singularity it bounds the step. Steps are
    scaled down so that ``‖Δq‖∞ ≤ max_step``. It is hand-written because it must take the
    *geometric* Jacobian of the chain (scipy's least_squares would finite-difference or
    re-derive it) and must behave near singularities, where λ keeps the step bounded.
    """
    lam2 = check_positive(damping, "damping", allow_zero=True) ** 2
    tol = check_positive(tol, "tol")
    max_iter = check_int(max_iter, "max_iter", minimum=1)
    max_step = check_positive(max_step, "max_step")
    q = np.array(q0, dtype=np.float64)
    e = residual(q)
    err = float(np.linalg.norm(e))
    it = 0
    while err > tol and it < max_iter:
        jac = jacobian(q)
        # damping fades as the error shrinks (Sugihara-style), so the last steps are
        # Gauss–Newton and converge quadratically; far away or near a singularity it holds
        jjt = jac @ jac.T + lam2 * min(1.0, err) * np.eye(jac.shape[0])
        dq = jac.T @ np.linalg.solve(jjt, e)
        biggest = float(np.max(np.abs(dq)))
        if biggest > max_step:
            dq *= max_step / biggest
        q = q + dq
        e = residual(q)
        err = float(np.linalg.norm(e))
        it += 1
    return IKResult(q=q, converged=err <= tol, iterations=it, error=err)


def _pose_error(current: FloatArray, target: FloatArray) -> FloatArray:
    """6-vector ``[p_target − p; rotvec(R_target Rᵀ)]`` in the base frame."""
    e = np.empty(6)
    e[:3] = target[:3, 3] - current[:3, 3]
    e[3:] = Rotation.from_matrix(target[:3, :3] @ current[:3, :3].T).as_rotvec()
    return e


def inverse_kinematics_dls(
    dh_table: Sequence[DHJoint],
    target: ArrayLike,
    q0: ArrayLike | None = None,
    **options: Any,
) -> IKResult:
    """Numerical IK of any DH chain by damped least squares on the geometric Jacobian.

    Args:
        dh_table: the chain.
        target: a 4×4 pose (position and orientation are matched: 6 equations) or a
            position (3,) in m (only the end-effector origin is matched: 3 equations).
        q0: start configuration (n,), default zeros.
        **options: ``damping`` (λ, default 0.01), ``tol`` (default 1e-9), ``max_iter``
            (default 200), ``max_step`` (default 0.5 rad or m per iteration); see
            :func:`dls_solve`.

    Returns:
        :class:`IKResult` (check ``converged``: an unreachable target gives the
        least-squares nearest configuration with ``converged=False``).
    """
    table = _check_table(dh_table)
    n = len(table)
    tgt = as_finite_array(target, "target")
    start = np.zeros(n) if q0 is None else _check_q(q0, n, "q0")
    if tgt.shape == (4, 4):

        def residual(q: FloatArray) -> FloatArray:
            return _pose_error(forward_kinematics(table, q), tgt)

        def jac(q: FloatArray) -> FloatArray:
            return geometric_jacobian(table, q)

    elif tgt.shape == (3,):

        def residual(q: FloatArray) -> FloatArray:
            return tgt - forward_kinematics(table, q)[:3, 3]

        def jac(q: FloatArray) -> FloatArray:
            return geometric_jacobian(table, q)[:3]

    else:
        raise InvalidArgumentError(
            f"target: expected a 4x4 pose or a position of shape (3,), got shape {tgt.shape}"
        )
    return dls_solve(residual, jac, start, **options)


def c_arm_dh(
    *,
    column_offset_m: float = 0.0,
    arm_offset_m: float = 0.5,
    source_isocenter_m: float = 0.6,
) -> tuple[DHJoint, ...]:
    """DH table of the C-arm of Schweikard & Ernst (2015): 2 prismatic + 3 revolute joints.

    Joint order (base = the mobile cart, z₀ vertical up):

    ===  ==========  =========================================  ============================
    i    kind        motion                                     DH row (θ, d, a, α)
    ===  ==========  =========================================  ============================
    1    prismatic   lift: column height along z₀               (0, **d₁**, 0, 0)
    2    revolute    wig-wag: swivel about the vertical column  (**θ₂**, column_offset, 0, −π/2)
    3    prismatic   arm in/out: horizontal extension           (0, **d₃**, 0, π/2)
    4    revolute    angulation ("propeller") about the arm     (**θ₄**, arm_offset, 0, π/2)
    5    revolute    orbital: the C slides in its rail          (**θ₅**, 0, source_isocenter, 0)
    ===  ==========  =========================================  ============================

    After joint 3 the z axis points along the horizontal arm; joint 4 rotates the C about
    that axis and joint 5 about the axis through the isocentre normal to the C's plane, so
    both rotations keep the isocentre (the origin of frame 4) fixed — the C-arm is
    isocentric. The end-effector frame sits at the X-ray source, ``source_isocenter_m`` from
    the isocentre, with x₅ pointing from the isocentre to the source. This is one consistent
    assignment after Schweikard & Ernst, *Medical Robotics* (2015), not a vendor's geometry.

    Args:
        column_offset_m: height of the arm above the lift's zero (m).
        arm_offset_m: distance from the arm's zero to the isocentre along the arm (m).
        source_isocenter_m: X-ray source to isocentre distance (m), > 0.
    """
    col = float(as_finite_array(column_offset_m, "column_offset_m", shape=()))
    arm = float(as_finite_array(arm_offset_m, "arm_offset_m", shape=()))
    sid = check_positive(source_isocenter_m, "source_isocenter_m")
    half = np.pi / 2
    return (
        DHJoint("prismatic", name="lift"),
        DHJoint("revolute", d=col, alpha=-half, name="wig-wag"),
        DHJoint("prismatic", alpha=half, name="arm"),
        DHJoint("revolute", d=arm, alpha=half, name="angulation"),
        DHJoint("revolute", a=sid, name="orbital"),
    )
