"""Speed of ``MedRob/Teleop-v0`` against gymnasium's ``Reacher-v5`` (also a 2-link MuJoCo arm).

Both are made with ``gym.make`` (same wrapper stack: TimeLimit, OrderEnforcing, the passive env
checker) and stepped with a constant action, resetting at the end of an episode. The
target: Teleop steps/s >= Reacher's (ratio >= 1).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

import medrob_gym  # noqa: F401  (registers the envs)
from medrob_gym.bench import Bench

STEPS_PER_CALL = 200


def _stepper(env: gym.Env[Any, Any]) -> Callable[[], None]:
    env.reset(seed=0)
    action = np.zeros_like(env.action_space.sample())

    def run() -> None:
        for _ in range(STEPS_PER_CALL):
            _, _, term, trunc, _ = env.step(action)
            if term or trunc:
                env.reset()

    return run


def run(bench: Bench) -> None:
    reacher = _stepper(gym.make("Reacher-v5"))
    variants: tuple[tuple[dict[str, Any], str], ...] = (({}, ""), ({"links": 3}, ", links=3"))
    for kwargs, label in variants:
        bench.compare(
            "teleop",
            f"gym.make('MedRob/Teleop-v0'{label}) step",
            _stepper(gym.make("MedRob/Teleop-v0", **kwargs)),
            "gym.make('Reacher-v5') step",
            reacher,
            items_per_call=STEPS_PER_CALL,
            unit="steps",
            target_ratio=1.0 if not kwargs else None,
            note="setpoint mode: IK + PD + gravity compensation per step, frame_skip 2",
        )
