"""Master-replicator teleoperation: the surgeon's hand, the channel and the replicator's controller.

* :mod:`~medrob_gym.teleop.master` -- voluntary minimum-jerk motion + physiological tremor +
  sensor noise (:class:`MasterSimulator`);
* :mod:`~medrob_gym.teleop.channel` -- motion scaling, delay with jitter, packet loss
  (:class:`TeleopChannel`);
* :mod:`~medrob_gym.teleop.controller` -- task-space setpoint -> IK -> PD + gravity
  compensation on the analytic :class:`~medrob_gym.models.dynamics.PlanarArm`
  (:class:`ReplicatorController`).

The environment that puts them together is :class:`medrob_gym.envs.teleop.TeleopEnv`
(``MedRob/Teleop-v0``).
"""

from __future__ import annotations

from medrob_gym.teleop.channel import TeleopChannel
from medrob_gym.teleop.controller import ReplicatorController
from medrob_gym.teleop.master import MasterBlock, MasterParams, MasterSimulator, minimum_jerk

__all__ = [
    "MasterBlock",
    "MasterParams",
    "MasterSimulator",
    "ReplicatorController",
    "TeleopChannel",
    "minimum_jerk",
]
