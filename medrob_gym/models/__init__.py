"""Analytic robot models: kinematics, dynamics and joint control (pure NumPy, SI units).

* :mod:`~medrob_gym.models.kinematics` — ``rot``, ``trans``, ``dh``, DH chains
  (:class:`DHJoint`), forward kinematics, geometric Jacobian, ``τ = Jᵀ f``, IK, the C-arm.
* :mod:`~medrob_gym.models.dynamics` — the pendulum joint and :class:`PlanarArm`
  (mass matrix, bias forces, forward/inverse dynamics, energy, MuJoCo MJCF export).
* :mod:`~medrob_gym.models.control` — :class:`PID`, gravity compensation, computed torque.
"""

from __future__ import annotations

from medrob_gym.models.control import (
    PID,
    computed_torque,
    gravity_compensation,
    pd_gravity_compensation,
)
from medrob_gym.models.dynamics import (
    GRAVITY,
    PlanarArm,
    pendulum_acceleration,
    pendulum_energy,
    pendulum_torque,
)
from medrob_gym.models.kinematics import (
    DHJoint,
    IKResult,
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

__all__ = [
    "GRAVITY",
    "PID",
    "DHJoint",
    "IKResult",
    "PlanarArm",
    "c_arm_dh",
    "computed_torque",
    "dh",
    "forward_kinematics",
    "geometric_jacobian",
    "gravity_compensation",
    "inverse_kinematics_dls",
    "pd_gravity_compensation",
    "pendulum_acceleration",
    "pendulum_energy",
    "pendulum_torque",
    "planar_2link_ik",
    "rot",
    "static_torques",
    "trans",
]
