"""Rigid-body dynamics: the pendulum joint and the n-link planar arm.

Everything is SI: rad, m, kg, s, N·m. Functions broadcast over NumPy arrays, so one call
evaluates many states (or many plants with different parameters) at once.

**Pendulum joint** (Lagrange; Schweikard & Ernst, Medical Robotics, Springer 2015): a point mass ``m`` on a massless rod of length
``l``, angle ``θ`` from the downward vertical, viscous joint damping ``b``::

    L = ½ m l² θ̇² + m g l cos θ
    τ = m l² θ̈ + b θ̇ + m g l sin θ

**Planar arm**: see :class:`PlanarArm`. With absolute link angles ``φ_k = q_1 + … + q_k`` the
equations of motion are ``M(q) q̈ + h(q, q̇) + b ∘ q̇ = τ`` with

* ``M = Tᵀ (W ∘ cos(φ_k − φ_j) + diag(I)) T``,
* ``h = Tᵀ [(W ∘ sin(φ_k − φ_j)) φ̇² + g w ∘ cos φ]`` (Coriolis + centrifugal + gravity),

where ``T`` is the lower-triangular matrix of ones (``φ = T q``), ``W = Aᵀ diag(m) A`` and
``w = Aᵀ m`` are constant, and ``A[i, k]`` is the lever of link k in the position of link
i's centre of mass: ``l_k`` for ``k < i``, ``c_i l_i`` for ``k = i`` (``c_i`` the COM fraction).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Literal
from xml.sax.saxutils import quoteattr

import numpy as np
from numpy.typing import ArrayLike

from medrob_gym._validation import as_finite_array, brief, check_choice, check_positive
from medrob_gym.errors import InvalidArgumentError
from medrob_gym.models.kinematics import dls_solve, planar_2link_ik
from medrob_gym.typing import FloatArray

__all__ = [
    "GRAVITY",
    "PlanarArm",
    "pendulum_acceleration",
    "pendulum_energy",
    "pendulum_torque",
]


#: standard gravity (m/s²)
GRAVITY = 9.81


def _positive(x: ArrayLike, name: str, *, allow_zero: bool = False) -> FloatArray:
    arr = as_finite_array(x, name)
    bad = arr < 0 if allow_zero else arr <= 0
    if np.any(bad):
        bound = ">= 0" if allow_zero else "> 0"
        got = brief(arr.tolist() if arr.ndim else float(arr), 80)  # [0.3, -1.0], not array(...)
        raise InvalidArgumentError(f"{name}: must be {bound}, got {got}")
    return arr


def _pendulum_params(
    mass: ArrayLike, length: ArrayLike, damping: ArrayLike, g: ArrayLike
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    return (
        _positive(mass, "mass"),
        _positive(length, "length"),
        _positive(damping, "damping", allow_zero=True),
        _positive(g, "g", allow_zero=True),
    )


def pendulum_torque(
    theta: ArrayLike,
    theta_dot: ArrayLike,
    theta_ddot: ArrayLike,
    mass: ArrayLike,
    length: ArrayLike,
    damping: ArrayLike = 0.0,
    g: ArrayLike = GRAVITY,
) -> FloatArray:
    """Joint torque (N·m) of the pendulum: ``τ = m l² θ̈ + b θ̇ + m g l sin θ``.

    Args:
        theta: angle from the downward vertical (rad).
        theta_dot, theta_ddot: angular velocity (rad/s) and acceleration (rad/s²).
        mass: point mass m (kg), > 0.
        length: rod length l (m), > 0.
        damping: viscous joint damping b (N·m·s/rad), ≥ 0.
        g: gravitational acceleration (m/s²), ≥ 0.

    All arguments broadcast against each other.
    """
    th = as_finite_array(theta, "theta")
    thd = as_finite_array(theta_dot, "theta_dot")
    thdd = as_finite_array(theta_ddot, "theta_ddot")
    m, ln, b, gv = _pendulum_params(mass, length, damping, g)
    return m * ln * ln * thdd + b * thd + m * gv * ln * np.sin(th)


def pendulum_acceleration(
    theta: ArrayLike,
    theta_dot: ArrayLike,
    torque: ArrayLike,
    mass: ArrayLike,
    length: ArrayLike,
    damping: ArrayLike = 0.0,
    g: ArrayLike = GRAVITY,
) -> FloatArray:
    """Angular acceleration (rad/s²): ``θ̈ = (τ − b θ̇ − m g l sin θ) / (m l²)``.

    The inverse of :func:`pendulum_torque`; same arguments with ``torque`` (N·m) in place of
    ``theta_ddot``. Free swing (τ = b = 0) gives the notes' ``θ̈ = −(g/l) sin θ``.
    """
    th = as_finite_array(theta, "theta")
    thd = as_finite_array(theta_dot, "theta_dot")
    tau = as_finite_array(torque, "torque")
    m, ln, b, gv = _pendulum_params(mass, length, damping, g)
    return (tau - b * thd - m * gv * ln * np.sin(th)) / (m * ln * ln)


def pendulum_energy(
    theta: ArrayLike,
    theta_dot: ArrayLike,
    mass: ArrayLike,
    length: ArrayLike,
    g: ArrayLike = GRAVITY,
) -> FloatArray:
    """Total energy (J) ``½ m l² θ̇² − m g l cos θ`` (potential zero at the pivot height)."""
    th = as_finite_array(theta, "theta")
    thd = as_finite_array(theta_dot, "theta_dot")
    m, ln, _, gv = _pendulum_params(mass, length, 0.0, g)
    return 0.5 * m * ln * ln * thd * thd - m * gv * ln * np.cos(th)


def _as_tuple(value: ArrayLike | None, name: str, n: int, default: FloatArray) -> tuple[float, ...]:
    if value is None:
        arr = default
    else:
        arr = as_finite_array(value, name)
        if arr.ndim == 0:
            arr = np.full(n, float(arr))
        elif arr.shape != (n,):
            raise InvalidArgumentError(
                f"{name}: expected a number or {n} values (one per link), got shape {arr.shape}"
            )
    return tuple(float(v) for v in arr)


@dataclass(frozen=True)
class PlanarArm:
    """An n-link planar arm with revolute joints, moving in a vertical plane under gravity.

    **Geometry and axes.** The arm moves in the MuJoCo **x–z plane**; every hinge axis is
    ``(0, −1, 0)`` (along −y) so that a positive joint angle turns the arm counter-clockwise
    when viewed from −y (x to the right, z up); gravity is ``−g ẑ``. ``q_i`` is the angle of
    link i relative to link i−1 (link 1 relative to the +x axis), so ``q = 0`` is the arm
    stretched out horizontally along +x. Positions are **in metres** (the model is SI);
    planar vectors are ``(x, z)`` — :meth:`tip_position` equals MuJoCo's
    ``data.site("tip").xpos[[0, 2]]``. The base joint sits at the world origin.

    **Inertia model.** Link i is a rigid body of mass ``masses[i]`` whose centre of mass
    lies on the link at ``com_fractions[i] · lengths[i]`` from its joint (default 0.5), with
    rotational inertia ``inertias[i]`` (kg·m²) about its COM about the hinge axis — default
    the uniform thin rod ``m l² / 12``. A point mass at the link's end is
    ``com_fractions=1`` with a tiny inertia (e.g. 1e-9; MuJoCo rejects exactly 0).
    :meth:`to_mjcf` writes exactly these numbers as explicit ``<inertial>`` elements.

    **Joint friction.** Viscous damping ``damping`` (N·m·s/rad) per joint: ``τ_f = −b q̇``
    (MuJoCo's joint ``damping``, part of ``qfrc_passive``, not of ``qfrc_bias``).

    Arguments:
        lengths: link lengths (m), > 0.
        masses: link masses (kg), > 0.
        com_fractions: COM position along each link as a fraction of its length, in [0, 1].
        inertias: rotational inertia of each link about its COM (kg·m²), > 0.
        damping: joint damping, a number or one per joint (N·m·s/rad), ≥ 0.
        g: gravitational acceleration (m/s²), ≥ 0 (the method :meth:`gravity` gives the
            gravity torques).
        link_radius: capsule radius used only for drawing in :meth:`to_mjcf` (m), > 0.

    State arrays have the joints in the last axis: ``q`` (..., n) rad, ``qd`` (..., n)
    rad/s, ``tau`` (..., n) N·m; leading axes are a batch.

    >>> arm = PlanarArm(lengths=(0.3, 0.25), masses=(1.0, 0.8))
    >>> arm.tip_position([0.0, 0.0])
    array([0.55, 0.  ])
    """

    lengths: Sequence[float]
    masses: Sequence[float]
    com_fractions: Sequence[float] | None = None
    inertias: Sequence[float] | None = None
    damping: float | Sequence[float] = 0.0
    g: float = GRAVITY
    link_radius: float = 0.02

    def __post_init__(self) -> None:
        lengths = _positive(self.lengths, "lengths")
        if lengths.ndim != 1 or lengths.size < 1:
            raise InvalidArgumentError(
                f"lengths: expected a 1-D sequence of at least one link length, got shape "
                f"{lengths.shape}"
            )
        n = lengths.size
        masses = _positive(self.masses, "masses")
        if masses.shape != (n,):
            raise InvalidArgumentError(
                f"masses: expected {n} values (one per link, like lengths), got shape "
                f"{masses.shape}"
            )
        com = np.array(_as_tuple(self.com_fractions, "com_fractions", n, np.full(n, 0.5)))
        if np.any((com < 0) | (com > 1)):
            raise InvalidArgumentError(f"com_fractions: must be in [0, 1], got {com.tolist()}")
        inert = np.array(_as_tuple(self.inertias, "inertias", n, masses * lengths**2 / 12.0))
        _positive(inert, "inertias")
        damp = np.array(_as_tuple(self.damping, "damping", n, np.zeros(n)))
        _positive(damp, "damping", allow_zero=True)
        grav = check_positive(self.g, "g", allow_zero=True)
        radius = check_positive(self.link_radius, "link_radius")
        set_ = object.__setattr__
        set_(self, "lengths", tuple(lengths.tolist()))
        set_(self, "masses", tuple(masses.tolist()))
        set_(self, "com_fractions", tuple(com.tolist()))
        set_(self, "inertias", tuple(inert.tolist()))
        set_(self, "damping", tuple(damp.tolist()))
        set_(self, "g", grav)
        set_(self, "link_radius", radius)

    # -- constants ---------------------------------------------------------------------------

    @property
    def n(self) -> int:
        """Number of links (= joints)."""
        return len(self.lengths)

    @cached_property
    def _l(self) -> FloatArray:
        return np.array(self.lengths)

    @cached_property
    def _b(self) -> FloatArray:
        return np.array(self.damping)

    @cached_property
    def _inertia(self) -> FloatArray:
        return np.array(self.inertias)

    @cached_property
    def _diag_inertia(self) -> FloatArray:
        return np.diag(self._inertia)

    @cached_property
    def _lever(self) -> FloatArray:
        """``A[i, k]``: lever of link k in the COM position of link i (m)."""
        n = self.n
        a = np.tril(np.broadcast_to(self._l, (n, n)), k=-1).copy()
        a[np.arange(n), np.arange(n)] = np.array(self.com_fractions) * self._l
        return a

    @cached_property
    def _w_mat(self) -> FloatArray:
        """``W = Aᵀ diag(m) A`` (kg·m²)."""
        a = self._lever
        return a.T @ (np.array(self.masses)[:, None] * a)

    @cached_property
    def _w_vec(self) -> FloatArray:
        """``w = Aᵀ m`` (kg·m): gravity lever of each absolute angle."""
        w = self._lever.T @ np.array(self.masses)
        w.flags.writeable = False
        return w

    @property
    def gravity_levers(self) -> FloatArray:
        """``w = Aᵀ m`` (kg·m), so that ``g(q) = Tᵀ (g w ∘ cos φ)`` and ``V = g w · sin φ``.

        For hand-inlined fast paths (e.g. an env's per-step gravity compensation):
        ``gravity(q)[j] = g Σ_{k≥j} w_k cos φ_k``. Read-only.
        """
        return self._w_vec

    @property
    def reach(self) -> float:
        """Total length (m): the radius of the workspace."""
        return float(sum(self.lengths))

    # -- argument checks ----------------------------------------------------------------------

    def as_joint_array(self, x: ArrayLike, name: str) -> FloatArray:
        """``x`` as a finite float array of shape (..., n), else InvalidArgumentError naming it."""
        arr = as_finite_array(x, name)
        if arr.ndim < 1 or arr.shape[-1] != self.n:
            raise InvalidArgumentError(
                f"{name}: expected shape (..., {self.n}) for this {self.n}-link arm, "
                f"got {arr.shape}"
            )
        return arr

    # -- kinematics ---------------------------------------------------------------------------

    def joint_positions(self, q: ArrayLike) -> FloatArray:
        """Positions (x, z) in m of the base, every joint and the tip: shape (..., n+1, 2)."""
        phi = np.cumsum(self.as_joint_array(q, "q"), axis=-1)
        seg = self._l[:, None] * np.stack([np.cos(phi), np.sin(phi)], axis=-1)
        pts = np.zeros((*phi.shape[:-1], self.n + 1, 2))
        pts[..., 1:, :] = np.cumsum(seg, axis=-2)
        return pts

    def tip_position(self, q: ArrayLike) -> FloatArray:
        """Tip position ``(x, z)`` in m: ``Σ_k l_k (cos φ_k, sin φ_k)``; shape (..., 2)."""
        c, s = self._trig(self.as_joint_array(q, "q"))
        return np.stack([c @ self._l, s @ self._l], axis=-1)

    def jacobian(self, q: ArrayLike) -> FloatArray:
        """Tip Jacobian ``∂(x, z)/∂q`` (m/rad), shape (..., 2, n).

        Column j: ``Σ_{k≥j} l_k (−sin φ_k, cos φ_k)``.
        """
        c, s = self._trig(self.as_joint_array(q, "q"))
        cols = self._l * np.stack([-s, c], axis=-2)  # (..., 2, n): column k of link k alone
        return cols @ self._tri  # column j sums links k ≥ j

    def inverse_kinematics(
        self,
        target: ArrayLike,
        q0: ArrayLike | None = None,
        *,
        elbow: Literal["down", "up"] = "down",
        tol: float = 1e-10,
        strict: bool = True,
    ) -> FloatArray:
        """Joint angles (n,) that put the tip at ``target`` = (x, z) in m.

        Two links: the closed form (:func:`~medrob_gym.models.kinematics.planar_2link_ik`),
        ``elbow="down"`` the ``q2 ≥ 0`` solution, ``"up"`` the ``q2 ≤ 0`` one. More links:
        damped least squares from ``q0`` (default: a slightly bent arm, elbow as requested).

        Raises:
            InvalidArgumentError: unreachable target (2 links), or with ``strict`` the
                numerical solve did not reach ``tol`` (m).
        """
        tgt = as_finite_array(target, "target", shape=(2,))
        check_choice(elbow, "elbow", ("down", "up"))
        if self.n == 2:
            sols = planar_2link_ik(tgt, self.lengths[0], self.lengths[1])
            return sols[0 if elbow == "down" else 1]
        if q0 is None:
            start = np.full(self.n, 0.3 if elbow == "down" else -0.3)
            start[0] = np.arctan2(tgt[1], tgt[0])
        else:
            start = self.as_joint_array(q0, "q0")
            if start.shape != (self.n,):
                raise InvalidArgumentError(f"q0: expected shape ({self.n},), got {start.shape}")
        res = dls_solve(
            lambda q: tgt - self.tip_position(q),
            self.jacobian,
            start,
            tol=tol,
            max_iter=500,
        )
        if strict and not res.converged:
            raise InvalidArgumentError(
                f"target: {tgt.tolist()} not reached (error {res.error:.3g} m after "
                f"{res.iterations} iterations; reach is {self.reach:.6g} m)"
            )
        return res.q

    # -- dynamics ---------------------------------------------------------------------------

    @cached_property
    def _tri(self) -> FloatArray:
        """``T``: lower-triangular ones, ``φ = T q`` (and ``Tᵀ x = Σ_{k≥j} x_k``)."""
        return np.tril(np.ones((self.n, self.n)))

    def _trig(self, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``cos φ`` and ``sin φ`` of the absolute link angles ``φ = T q``."""
        phi = q @ self._tri.T
        return np.cos(phi), np.sin(phi)

    def _mass(self, c: FloatArray, s: FloatArray) -> FloatArray:
        # cos(φ_k − φ_j) = c_k c_j + s_k s_j
        cd = c[..., :, None] * c[..., None, :] + s[..., :, None] * s[..., None, :]
        h = self._w_mat * cd + self._diag_inertia
        return self._tri.T @ h @ self._tri

    def _bias(self, c: FloatArray, s: FloatArray, qd: FloatArray) -> FloatArray:
        phid = qd @ self._tri.T
        # sin(φ_k − φ_j) = s_k c_j − c_k s_j
        sd = s[..., :, None] * c[..., None, :] - c[..., :, None] * s[..., None, :]
        cor = ((self._w_mat * sd) @ (phid * phid)[..., None])[..., 0]
        return (cor + self.g * self._w_vec * c) @ self._tri

    def _forward(self, q: FloatArray, qd: FloatArray, tau: FloatArray) -> FloatArray:
        c, s = self._trig(q)
        rhs = tau - self._bias(c, s, qd) - self._b * qd
        qdd = np.linalg.solve(self._mass(c, s), rhs[..., None])[..., 0]
        return np.asarray(qdd, dtype=np.float64)

    def mass_matrix(self, q: ArrayLike) -> FloatArray:
        """Joint-space inertia matrix ``M(q)`` (kg·m²), shape (..., n, n); symmetric PD."""
        return self._mass(*self._trig(self.as_joint_array(q, "q")))

    def gravity(self, q: ArrayLike) -> FloatArray:
        """Gravity torques ``g(q) = ∂V/∂q`` (N·m), shape (..., n).

        The torque that holds the arm still at ``q`` (gravity compensation).
        """
        c, _ = self._trig(self.as_joint_array(q, "q"))
        return (self.g * self._w_vec * c) @ self._tri

    def bias(self, q: ArrayLike, qd: ArrayLike) -> FloatArray:
        """Coriolis + centrifugal + gravity torques ``h(q, q̇)`` (N·m) = MuJoCo ``qfrc_bias``.

        Damping is not included (MuJoCo counts it in ``qfrc_passive``).
        """
        c, s = self._trig(self.as_joint_array(q, "q"))
        return self._bias(c, s, self.as_joint_array(qd, "qd"))

    def inverse_dynamics(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike) -> FloatArray:
        """Joint torques ``τ = M(q) q̈ + h(q, q̇) + b ∘ q̇`` (N·m) that produce ``qdd``.

        Same as MuJoCo's ``mj_inverse`` ``qfrc_inverse`` (which also includes damping).
        """
        c, s = self._trig(self.as_joint_array(q, "q"))
        qd_a = self.as_joint_array(qd, "qd")
        qdd_a = self.as_joint_array(qdd, "qdd")
        mq = (self._mass(c, s) @ qdd_a[..., None])[..., 0]
        return mq + self._bias(c, s, qd_a) + self._b * qd_a

    def forward_dynamics(self, q: ArrayLike, qd: ArrayLike, tau: ArrayLike) -> FloatArray:
        """Joint accelerations ``q̈ = M⁻¹ (τ − h − b ∘ q̇)`` (rad/s²) = MuJoCo ``qacc``."""
        return self._forward(
            self.as_joint_array(q, "q"),
            self.as_joint_array(qd, "qd"),
            self.as_joint_array(tau, "tau"),
        )

    def kinetic_energy(self, q: ArrayLike, qd: ArrayLike) -> FloatArray:
        """``½ q̇ᵀ M(q) q̇`` (J)."""
        qd_a = self.as_joint_array(qd, "qd")
        ke = 0.5 * np.einsum("...i,...ij,...j->...", qd_a, self.mass_matrix(q), qd_a)
        return np.asarray(ke, dtype=np.float64)

    def potential_energy(self, q: ArrayLike) -> FloatArray:
        """``g Σ m_i z_ci = g w · sin φ`` (J), zero with every COM at the base height."""
        _, s = self._trig(self.as_joint_array(q, "q"))
        return self.g * (s @ self._w_vec)

    def energy(self, q: ArrayLike, qd: ArrayLike) -> FloatArray:
        """Total mechanical energy (J): kinetic + potential. Constant in a free, undamped swing."""
        return self.kinetic_energy(q, qd) + self.potential_energy(q)

    def rk4_step(
        self, q: ArrayLike, qd: ArrayLike, tau: ArrayLike, dt: float
    ) -> tuple[FloatArray, FloatArray]:
        """One classical Runge–Kutta-4 step of length ``dt`` (s) with ``tau`` held constant.

        Returns ``(q, qd)`` after the step (rad, rad/s). Batched states work too.
        """
        h = check_positive(dt, "dt")
        q0 = self.as_joint_array(q, "q")
        v0 = self.as_joint_array(qd, "qd")
        u = self.as_joint_array(tau, "tau")
        f = self._forward
        k1q, k1v = v0, f(q0, v0, u)
        k2q = v0 + 0.5 * h * k1v
        k2v = f(q0 + 0.5 * h * k1q, k2q, u)
        k3q = v0 + 0.5 * h * k2v
        k3v = f(q0 + 0.5 * h * k2q, k3q, u)
        k4q = v0 + h * k3v
        k4v = f(q0 + h * k3q, k4q, u)
        q1 = q0 + h / 6.0 * (k1q + 2.0 * k2q + 2.0 * k3q + k4q)
        v1 = v0 + h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
        return q1, v1

    # -- MuJoCo -------------------------------------------------------------------------------

    def to_mjcf(
        self,
        timestep: float = 0.002,
        *,
        integrator: Literal["Euler", "RK4", "implicit", "implicitfast"] = "RK4",
        torque_limits: float | Sequence[float] | None = None,
        model_name: str = "planar_arm",
        worldbody_extra: str = "",
    ) -> str:
        """MuJoCo MJCF (XML string) of exactly this arm.

        Same lengths, masses, COMs, inertias (explicit ``<inertial>``, ``inertiafromgeom``
        off), damping and gravity; no armature, no joint limits, no friction loss, contacts
        disabled, so MuJoCo's ``qM``, ``qfrc_bias`` and ``qacc`` equal :meth:`mass_matrix`,
        :meth:`bias` and :meth:`forward_dynamics`.

        Names: bodies ``link0 … link{n-1}``, hinge joints ``joint0 …``, torque motors
        ``motor0 …`` (gear 1, ctrl in N·m), a site ``tip`` at the end of the last link, a site
        ``base`` at the origin and a camera ``side`` looking along +y at the x–z plane.

        Args:
            timestep: simulation step (s), > 0.
            integrator: MuJoCo integrator. With damping, "implicitfast"/"implicit" integrate
                the damping implicitly (more stable); the accelerations ``qacc`` of
                ``mj_forward`` are the same for every integrator.
            torque_limits: |τ| bound per motor (N·m), a number or one per joint; ``None``
                for unlimited motors.
            model_name: the ``<mujoco model=…>`` name.
            worldbody_extra: MJCF elements inserted verbatim in ``<worldbody>`` (e.g. a target
                site or a mocap body for an env); they must not collide (contacts are off).
        """
        dt = check_positive(timestep, "timestep")
        check_choice(integrator, "integrator", ("Euler", "RK4", "implicit", "implicitfast"))
        limits = None
        if torque_limits is not None:
            limits = _positive(
                np.broadcast_to(as_finite_array(torque_limits, "torque_limits"), (self.n,)),
                "torque_limits",
            )
        g = self.g
        reach = self.reach
        r = self.link_radius
        lines = [
            f"<mujoco model={quoteattr(model_name)}>",
            '  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>',
            f'  <option timestep="{dt!r}" gravity="0 0 {-g!r}" integrator="{integrator}">',
            '    <flag contact="disable"/>',
            "  </option>",
            "  <visual>",
            '    <global offwidth="640" offheight="480"/>',
            "  </visual>",
            "  <worldbody>",
            f'    <light name="top" pos="0 {-2 * reach!r} {2 * reach!r}" dir="0 1 -1"/>',
            f'    <camera name="side" pos="0 {-3 * reach!r} 0" xyaxes="1 0 0 0 0 1"/>',
            f'    <site name="base" pos="0 0 0" size="{1.5 * r!r}" rgba="0.3 0.3 0.3 1"/>',
        ]
        indent = "    "
        for i in range(self.n):
            length = self.lengths[i]
            pos = "0 0 0" if i == 0 else f"{self.lengths[i - 1]!r} 0 0"
            inertia = float(self._inertia[i])
            # only the inertia about the hinge (y) axis matters in the plane; the axial one
            # (about the link, x) is set small but positive, as MuJoCo needs
            ixx = max(inertia * 1e-3, 1e-12)
            com = float(self._lever[i, i])
            lines += [
                f'{indent}<body name="link{i}" pos="{pos}">',
                f'{indent}  <joint name="joint{i}" type="hinge" axis="0 -1 0" '
                f'damping="{float(self._b[i])!r}" armature="0" limited="false"/>',
                f'{indent}  <inertial pos="{com!r} 0 0" mass="{self.masses[i]!r}" '
                f'diaginertia="{ixx!r} {inertia!r} {inertia!r}"/>',
                f'{indent}  <geom name="link{i}" type="capsule" fromto="0 0 0 {length!r} 0 0" '
                f'size="{r!r}" contype="0" conaffinity="0" rgba="0.2 0.5 0.8 1"/>',
            ]
            indent += "  "
        lines.append(
            f'{indent}<site name="tip" pos="{self.lengths[-1]!r} 0 0" size="{1.2 * r!r}" '
            'rgba="0.9 0.2 0.2 1"/>'
        )
        for _ in range(self.n):
            indent = indent[:-2]
            lines.append(f"{indent}</body>")
        if worldbody_extra:
            lines.append(worldbody_extra)
        lines += ["  </worldbody>", "  <actuator>"]
        for i in range(self.n):
            rng = (
                "" if limits is None else f' ctrlrange="{-float(limits[i])!r} {float(limits[i])!r}"'
            )
            lines.append(f'    <motor name="motor{i}" joint="joint{i}" gear="1"{rng}/>')
        lines += ["  </actuator>", "</mujoco>", ""]
        return "\n".join(lines)
