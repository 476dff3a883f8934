"""RL training throughput: env steps per second of stable-baselines3 training on our envs.

Anchor: PPO with the *same* hyperparameters on CartPole-v1, timed alternately in the same run,
so the ratio shows what our environments cost on top of the learner (their physics, and their
larger observations and continuous actions) on whatever machine runs it. One call is one PPO
iteration: a rollout of ``n_envs * n_steps`` steps plus the gradient epochs.

An off-policy figure is given too: TD3 (one gradient step per env step, as in
``configs/td3.yml``) on Tracking-v0 against TD3 on Pendulum-v1.

Vector training (``medrob train --n-envs N``): PPO as ``medrob train --algo ppo --env
MedRob/Tracking-v0 --n-envs 64`` runs it (configs/ppo.yml's Tracking hyperparameters, 64
envs, through its native vector env) against SB3's PPO on CartPole-v1 with its defaults and
one env (target: 5x the steps per second); Tracking-v0 and Correlation-v0 with 64 envs through
their native vector envs (the SB3 adapter :class:`~medrob_gym.rl.vec.GymnasiumVecEnv`) against
the same through DummyVecEnv; and the Correlation-v0 native vector env x256 against its
single env (env steps only).

``medrob bench --only rl [--quick]``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import torch

import medrob_gym
from medrob_gym.bench import Bench
from medrob_gym.rl.train import folderless_logger

#: the PPO settings of both subject and anchor (a small, fixed iteration)
PPO_KW: dict[str, Any] = {"n_steps": 128, "batch_size": 128, "n_epochs": 4}
N_ENVS = 4
OFF_KW: dict[str, Any] = {"learning_starts": 0, "batch_size": 256, "buffer_size": 20_000}
OFF_STEPS = 200
#: envs of the vector-training figures
N_VEC_TRAIN = 64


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
    model.set_logger(folderless_logger())
    steps = n_envs * kwargs["n_steps"] if algo == "ppo" else OFF_STEPS

    def learn() -> object:
        return model.learn(steps, reset_num_timesteps=False)

    return learn


def _medrob_train(
    env_id: str, n_envs: int, vec_env: str = "auto"
) -> tuple[Callable[[], object], int]:
    """One PPO iteration of the model ``medrob train --algo ppo --env <env_id> --n-envs
    <n_envs>`` trains (its config, its envs), and the env steps it takes."""
    from medrob_gym.rl.train import Args, build_model

    args = Args(algo="ppo", env_id=env_id, n_envs=n_envs, vec_env=vec_env)
    model = build_model(args)
    steps = n_envs * int(model.n_steps)  # type: ignore[attr-defined]

    def learn() -> object:
        return model.learn(steps, reset_num_timesteps=False)

    return learn, steps


def _sb3_default_ppo(env_id: str) -> tuple[Callable[[], object], int]:
    """One iteration of SB3's PPO with all its defaults on one env (``PPO("MlpPolicy", id)``)."""
    from stable_baselines3 import PPO

    model = PPO("MlpPolicy", env_id, seed=0, device="cpu")
    model.set_logger(folderless_logger())
    steps = int(model.n_steps)

    def learn() -> object:
        return model.learn(steps, reset_num_timesteps=False)

    return learn, steps


def vector_training(bench: Bench) -> None:
    """The ``medrob train --n-envs N`` figures (module docstring)."""
    from medrob_gym.bench.pid import vector_env_figure

    torch.set_num_threads(1)
    subject, steps = _medrob_train("MedRob/Tracking-v0", N_VEC_TRAIN)
    anchor, anchor_steps = _sb3_default_ppo("CartPole-v1")
    bench.compare(
        "rl",
        f"medrob train --algo ppo --env MedRob/Tracking-v0 --n-envs {N_VEC_TRAIN}",
        subject,
        "SB3 PPO defaults on CartPole-v1, 1 env",
        anchor,
        items_per_call=steps,
        anchor_items_per_call=anchor_steps,
        unit="steps",
        target_ratio=5.0,
        note="one PPO iteration each (rollout + epochs), configs/ppo.yml vs SB3 defaults, "
        "1 torch thread; Tracking trains on its native vector env (made SAME_STEP)",
    )
    dummy, _ = _medrob_train("MedRob/Tracking-v0", N_VEC_TRAIN, "dummy")
    bench.compare(
        "rl",
        f"PPO on Tracking-v0, {N_VEC_TRAIN} envs, native vector env (--vec-env native)",
        subject,
        "the same on DummyVecEnv (--vec-env dummy)",
        dummy,
        items_per_call=steps,
        unit="steps",
        note="configs/ppo.yml's Tracking hyperparameters; the same learned numbers (tested)",
    )
    native, steps = _medrob_train("MedRob/Correlation-v0", N_VEC_TRAIN, "native")
    dummy, _ = _medrob_train("MedRob/Correlation-v0", N_VEC_TRAIN, "dummy")
    bench.compare(
        "rl",
        f"PPO on Correlation-v0, {N_VEC_TRAIN} envs, native vector env (--vec-env native)",
        native,
        "the same on DummyVecEnv (--vec-env dummy)",
        dummy,
        items_per_call=steps,
        unit="steps",
        note="configs/ppo.yml's Correlation hyperparameters; the same learned numbers (tested)",
    )
    vector_env_figure(
        bench,
        "rl",
        "MedRob/Correlation-v0",
        256,
        "resets included (a new patient every 1560 steps)",
    )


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
    vector_training(bench)
