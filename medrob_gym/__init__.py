"""medrob_gym: Gymnasium environments for medical-robotics control problems.

Importing the package registers its environments::

    import gymnasium as gym
    import medrob_gym  # noqa: F401

    env = gym.make("MedRob/Tracking-v0")
"""

from __future__ import annotations

from medrob_gym.envs import ENV_IDS, register_envs

__version__ = "0.1.0"
__all__ = ["ENV_IDS", "__version__", "register_envs"]

register_envs()
