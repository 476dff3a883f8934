"""RL training throughput: env steps per second of stable-baselines3 training on our envs.

Anchor: PPO with the *same* hyperparameters on CartPole-v1, timed alternately in the same run,
so the ratio shows what our environments cost on top of the learner (their physics, and their
larger observations and continuous actions) on whatever machine runs it. One call is one PPO
iteration: a rollout of ``n_envs * n_steps`` steps plus the gradient epochs.

An off-policy figure is given too: TD3 (one gradient step per env step, as in
``configs/td3.yml``) on Tracking-v0 against TD3 on Pendulum-v1.

``medrob bench --only rl [--quick]``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import torch

import medrob_gym
from medrob_gym.bench import Bench

#: the PPO settings of both subject and anchor (a small, fixed iteration)
PPO_KW: dict[str, Any] = {"n_steps": 128, "batch_size": 128, "n_epochs": 4}
N_ENVS = 4
OFF_KW: dict[str, Any] = {"learning_starts": 0, "batch_size": 256, "buffer_size": 20_000}
OFF_STEPS = 200


def _ready(env_id: str) -> bool:
    try:
        gym.make(env_id).close()
    except ModuleNotFoundError as exc:
        print(f"[rl] {env_id}: skipped, it needs the missing module {exc.name!r}")
        return False
    return True


def _learner(algo: str, env_id: str, n_envs: int, kwargs: dict[str, Any]) -> Callable[[], object]:
    """A function that trains one more chunk of ``items`` steps each call."""
    from stable_baselines3 import PPO, TD3
    from stable_baselines3.common.env_util import make_vec_env

    cls = {"ppo": PPO, "td3": TD3}[algo]
    model = cls(
        "MlpPolicy", make_vec_env(env_id, n_envs=n_envs, seed=0), seed=0, device="cpu", **kwargs
    )
    steps = n_envs * kwargs["n_steps"] if algo == "ppo" else OFF_STEPS

    def learn() -> object:
        return model.learn(steps, reset_num_timesteps=False)

    return learn


def run(bench: Bench) -> None:
    torch.set_num_threads(1)
    anchor = _learner("ppo", "CartPole-v1", N_ENVS, PPO_KW)
    items = N_ENVS * PPO_KW["n_steps"]
    for env_id in medrob_gym.ENV_IDS:
        if not _ready(env_id):
            continue
        bench.compare(
            "rl",
            f"PPO training on {env_id}",
            _learner("ppo", env_id, N_ENVS, PPO_KW),
            "PPO training on CartPole-v1",
            anchor,
            items_per_call=items,
            unit="steps",
            note=f"same PPO settings {PPO_KW}, {N_ENVS} envs, 1 torch thread",
        )
    if _ready("MedRob/Tracking-v0"):
        bench.compare(
            "rl",
            "TD3 training on MedRob/Tracking-v0",
            _learner("td3", "MedRob/Tracking-v0", 1, OFF_KW),
            "TD3 training on Pendulum-v1",
            _learner("td3", "Pendulum-v1", 1, OFF_KW),
            items_per_call=OFF_STEPS,
            unit="steps",
            note="one gradient step (batch 256) per env step, 1 torch thread",
        )
