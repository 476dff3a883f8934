"""The robot joint plant: a pendulum from the Lagrangian, with motor, saturation, noise, delay.

Equation of motion (Schweikard & Ernst, Medical Robotics, Springer 2015; the Lagrange equation applied to one rotational joint, plus the
motor's reflected inertia ``J`` and viscous damping ``b``)::

    (m l² + J) θ̈ + b θ̇ + m g l sin θ = τ

θ is measured from the hanging-down vertical (θ = 0 is the stable equilibrium), τ is the motor
torque after saturation (|τ| ≤ ``torque_limit_nm``) and a pure transport delay
(``motor_delay_s``); the controller sees θ plus white Gaussian sensor noise
(std ``sensor_noise_rad``).

:class:`JointParams` is a frozen dataclass (gymnax/phys2d style: params apart from state), and
:func:`sample_joint_params` draws a randomised joint from documented ranges
(:data:`DEFAULT_RANGES`). Gravity varies over the Earth (9.78–9.83 m/s²); other bodies are in
:data:`GRAVITY_MPS2`.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

from medrob_gym._validation import check_choice, check_in_range, check_number, check_positive
from medrob_gym.errors import InvalidArgumentError

__all__ = [
    "DEFAULT_RANGES",
    "GRAVITY_MPS2",
    "JointParams",
    "joint_from_planar_arm",
    "sample_joint_params",
]

#: gravity ranges (low, high) in m/s² per body. Earth: equator (9.78) to poles (9.83).
GRAVITY_MPS2: dict[str, tuple[float, float]] = {
    "earth": (9.78, 9.83),
    "moon": (1.62, 1.62),
    "mars": (3.71, 3.73),
}

#: randomisation ranges (low, high) of :func:`sample_joint_params`; gravity comes from
#: :data:`GRAVITY_MPS2`. Mass and length are the link + instrument mass and its centre-of-mass
#: distance from the joint axis; the motor inertia and the viscous damping (back-EMF and gear
#: friction) are reflected through the gearbox, which makes most joints (over)damped:
#: damping ratios 0.2–9.2 (median 1.36; 99.8 % of the draws in 0.26–6.3), nominal 1.14.
DEFAULT_RANGES: dict[str, tuple[float, float]] = {
    "mass_kg": (0.5, 2.0),
    "length_m": (0.2, 0.5),
    "damping_nms": (1.0, 4.0),
    "motor_inertia_kgm2": (0.02, 0.2),
    "motor_delay_s": (0.002, 0.010),
    "sensor_noise_rad": (5e-5, 5e-4),
}


@dataclass(frozen=True)
class JointParams:
    """Parameters of one robot joint (SI units). The defaults are the *nominal* joint."""

    #: link (+ instrument) mass m, kg
    mass_kg: float = 1.0
    #: distance l of the centre of mass from the joint axis, m
    length_m: float = 0.35
    #: viscous damping b, N·m·s/rad
    damping_nms: float = 2.0
    #: reflected motor inertia J, kg·m²
    motor_inertia_kgm2: float = 0.1
    #: gravitational acceleration g, m/s²
    gravity_mps2: float = 9.81
    #: torque saturation |τ| ≤ torque_limit_nm, N·m
    torque_limit_nm: float = 15.0
    #: transport delay between the torque command and the joint, s
    motor_delay_s: float = 0.005
    #: standard deviation of the white Gaussian angle-sensor noise, rad
    sensor_noise_rad: float = 2e-4

    def __post_init__(self) -> None:
        for f in fields(self):
            check_number(getattr(self, f.name), f"JointParams.{f.name}")
            allow_zero = f.name in ("damping_nms", "motor_inertia_kgm2", "motor_delay_s")
            allow_zero = allow_zero or f.name in ("sensor_noise_rad", "gravity_mps2")
            check_positive(getattr(self, f.name), f"JointParams.{f.name}", allow_zero=allow_zero)
        if self.inertia_kgm2 <= 0:
            raise InvalidArgumentError("JointParams: total inertia m l² + J must be > 0")

    @property
    def inertia_kgm2(self) -> float:
        """Total inertia about the joint axis, m l² + J (kg·m²)."""
        return self.mass_kg * self.length_m**2 + self.motor_inertia_kgm2

    @property
    def gravity_torque_nm(self) -> float:
        """Peak gravity torque m g l (N·m): the holding torque at θ = 90°."""
        return self.mass_kg * self.gravity_mps2 * self.length_m

    def holding_torque_nm(self, theta_rad: float | np.ndarray) -> float | np.ndarray:
        """Static holding torque m g l sin θ (θ̈ = 0 in the Lagrange equation)."""
        return self.gravity_torque_nm * np.sin(theta_rad)

    @property
    def natural_frequency_rads(self) -> float:
        """Small-angle natural frequency sqrt(m g l / (m l² + J)), rad/s."""
        return float(np.sqrt(self.gravity_torque_nm / self.inertia_kgm2))

    @property
    def damping_ratio(self) -> float:
        """Small-angle damping ratio b / (2 sqrt((m l² + J) m g l))."""
        return float(self.damping_nms / (2.0 * np.sqrt(self.inertia_kgm2 * self.gravity_torque_nm)))

    def linearised(self) -> tuple[float, float, float]:
        """(I, b, k) of the small-angle plant I θ̈ + b θ̇ + k θ = τ, with k = m g l."""
        return self.inertia_kgm2, self.damping_nms, self.gravity_torque_nm

    def replace(self, **changes: Any) -> JointParams:
        """A copy with some fields changed (``dataclasses.replace``)."""
        return replace(self, **changes)


def sample_joint_params(
    rng: np.random.Generator,
    *,
    body: str = "earth",
    ranges: dict[str, tuple[float, float]] | None = None,
    torque_limit_nm: float = 15.0,
) -> JointParams:
    """Draw a randomised joint: each parameter uniform in its range (mass log-uniform).

    ``body`` picks the gravity range (:data:`GRAVITY_MPS2`: earth, moon, mars). ``ranges``
    overrides entries of :data:`DEFAULT_RANGES` (a range with low == high fixes the value).
    """
    check_choice(body, "body", tuple(GRAVITY_MPS2))
    check_positive(torque_limit_nm, "torque_limit_nm")
    r = dict(DEFAULT_RANGES)
    if ranges:
        unknown = set(ranges) - set(DEFAULT_RANGES)
        if unknown:
            raise InvalidArgumentError(
                f"ranges: unknown parameter(s) {sorted(unknown)}; known: {sorted(DEFAULT_RANGES)}"
            )
        r.update(ranges)
    for name, (lo, hi) in r.items():
        if not (np.isfinite(lo) and np.isfinite(hi) and 0 <= lo <= hi):
            raise InvalidArgumentError(f"ranges[{name!r}]: need 0 <= low <= high, got {(lo, hi)}")
    g_lo, g_hi = GRAVITY_MPS2[body]
    m_lo, m_hi = r["mass_kg"]
    # one draw per parameter, in a fixed order (so a seed always gives the same joint)
    u = rng.random(7)
    mass = m_lo * (m_hi / m_lo) ** u[0] if m_lo > 0 else m_lo + (m_hi - m_lo) * u[0]

    def lin(name: str, x: float) -> float:
        lo, hi = r[name]
        return float(lo + (hi - lo) * x)

    return JointParams(
        mass_kg=float(mass),
        length_m=lin("length_m", u[1]),
        damping_nms=lin("damping_nms", u[2]),
        motor_inertia_kgm2=lin("motor_inertia_kgm2", u[3]),
        gravity_mps2=float(g_lo + (g_hi - g_lo) * u[4]),
        torque_limit_nm=torque_limit_nm,
        motor_delay_s=lin("motor_delay_s", u[5]),
        sensor_noise_rad=lin("sensor_noise_rad", u[6]),
    )


def joint_from_planar_arm(
    arm: Any,
    joint: int = 0,
    *,
    locked_rad: float = 0.0,
    motor_inertia_kgm2: float = 0.1,
    motor_damping_nms: float = 2.0,
    **kwargs: Any,
) -> JointParams:
    """One joint of a 2-link :class:`~medrob_gym.models.dynamics.PlanarArm`, the other locked.

    With the other joint held at ``locked_rad`` the arm is one rigid body about ``joint``:
    its inertia is the mass-matrix entry M_jj (constant, as it depends only on the locked
    angle), and its gravity torque is A cos(q_j + δ), a pendulum of peak torque
    A = |(g_j(q_j = 0), g_j(q_j = π/2))| (``arm.gravity``). The equivalent
    :class:`JointParams` has the moving links' mass m, the distance l = A / (m g), and
    J = motor inertia + M_jj − m l²; damping = the arm's joint damping + ``motor_damping_nms``.
    θ of the joint plant is measured from the arm's hanging equilibrium (q_j = −π/2 − δ).
    """
    n = int(getattr(arm, "n", len(arm.lengths)))
    if n != 2:
        raise InvalidArgumentError(f"arm: expected a 2-link PlanarArm, got {n} links")
    check_choice(joint, "joint", (0, 1))
    check_in_range(locked_rad, "locked_rad", -np.pi, np.pi)
    g = float(arm.g)
    check_positive(g, "arm.g")
    q = np.zeros(2)
    q[1 - joint] = locked_rad
    m_jj = float(arm.mass_matrix(q)[joint, joint])
    q90 = q.copy()
    q90[joint] = np.pi / 2
    amp = float(np.hypot(arm.gravity(q)[joint], arm.gravity(q90)[joint]))
    mass = float(np.sum(np.asarray(arm.masses, dtype=float)[joint:]))
    length = amp / (mass * g)
    damping = np.broadcast_to(np.asarray(arm.damping, dtype=float), (2,))[joint]
    return JointParams(
        mass_kg=mass,
        length_m=length,
        motor_inertia_kgm2=motor_inertia_kgm2 + max(m_jj - mass * length**2, 0.0),
        damping_nms=float(damping) + motor_damping_nms,
        gravity_mps2=g,
        **kwargs,
    )
