"""Tracking-v0 speed against CartPole-v1, single env and native vector env (1024 envs).

Both sides take pre-drawn random actions (so action sampling is not timed) and reset when an
episode ends, so the figures include the cost of resets: for Tracking-v0 a reset cuts a 60 s
window of a synthetic patient and draws its measurement noise, for CartPole four numbers. ``gym.make`` wraps both in the same
checker wrappers (CartPole also gets a TimeLimit; Tracking-v0 truncates itself).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

import medrob_gym  # noqa: F401  (registers the envs)
from medrob_gym.bench import Bench

N_VEC = 1024


def _single_stepper(env: gym.Env[Any, Any], actions: list[Any]) -> Callable[[], None]:
    env.reset(seed=0)
    state = {"k": 0}

    def step() -> None:
        k = state["k"]
        _, _, terminated, truncated, _ = env.step(actions[k])
        state["k"] = (k + 1) % len(actions)
        if terminated or truncated:
            env.reset()

    return step


def _vector_stepper(env: gym.vector.VectorEnv[Any, Any, Any], actions: Any) -> Callable[[], None]:
    env.reset(seed=0)  # both vector envs autoreset by themselves
    state = {"k": 0}

    def step() -> None:
        k = state["k"]
        env.step(actions[k])
        state["k"] = (k + 1) % len(actions)

    return step


def run(bench: Bench) -> None:
    rng = np.random.default_rng(0)
    tracking = gym.make("MedRob/Tracking-v0")
    cartpole = gym.make("CartPole-v1")
    t_actions = list(rng.uniform(-1, 1, (4096, 1)).astype(np.float32))
    c_actions = [int(a) for a in rng.integers(0, 2, 4096)]
    bench.compare(
        "tracking",
        "gym.make('MedRob/Tracking-v0').step",
        _single_stepper(tracking, t_actions),
        "gym.make('CartPole-v1').step",
        _single_stepper(cartpole, c_actions),
        unit="steps",
        target_ratio=1.0,
    )
    vt = gym.make_vec("MedRob/Tracking-v0", num_envs=N_VEC, vectorization_mode="vector_entry_point")
    vc = gym.make_vec("CartPole-v1", num_envs=N_VEC, vectorization_mode="vector_entry_point")
    bench.compare(
        "tracking",
        f"Tracking-v0 vector env x{N_VEC} (NumPy)",
        _vector_stepper(vt, rng.uniform(-1, 1, (64, N_VEC, 1)).astype(np.float32)),
        f"CartPole-v1 vector env x{N_VEC}",
        _vector_stepper(vc, rng.integers(0, 2, (64, N_VEC))),
        items_per_call=N_VEC,
        unit="env-steps",
        target_ratio=1.0,
        note="resets included (a Tracking reset cuts a 60 s episode and draws its noise)",
    )
