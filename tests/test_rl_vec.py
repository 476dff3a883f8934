"""The SB3 adapter over Gymnasium vector envs trains exactly as DummyVecEnv does."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env

from medrob_gym.errors import InvalidArgumentError
from medrob_gym.rl.vec import GymnasiumVecEnv


def _vector(mode: AutoresetMode, n: int = 3) -> SyncVectorEnv:
    return SyncVectorEnv([lambda: gym.make("CartPole-v1") for _ in range(n)], autoreset_mode=mode)


@pytest.mark.parametrize("mode", [AutoresetMode.SAME_STEP, AutoresetMode.DISABLED])
def test_rollouts_equal_dummy_vec_env_step_by_step(mode: AutoresetMode) -> None:
    ours, theirs = GymnasiumVecEnv(_vector(mode)), make_vec_env("CartPole-v1", n_envs=3)
    ours.seed(5)
    theirs.seed(5)
    np.testing.assert_array_equal(ours.reset(), theirs.reset())
    rng = np.random.default_rng(0)
    dones_seen = 0
    for _ in range(200):  # several episodes end (CartPole with random actions: ~20 steps)
        a = rng.integers(0, 2, size=3)
        o1, r1, d1, i1 = ours.step(a)
        o2, r2, d2, i2 = theirs.step(a)
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(r1, r2)
        np.testing.assert_array_equal(d1, d2)
        for k in np.flatnonzero(d1):
            np.testing.assert_array_equal(
                i1[k]["terminal_observation"], i2[k]["terminal_observation"]
            )
            assert i1[k]["TimeLimit.truncated"] == i2[k]["TimeLimit.truncated"]
        dones_seen += int(d1.sum())
    assert dones_seen > 10


def test_ppo_through_the_adapter_equals_ppo_through_dummy_vec_env() -> None:
    def train(env):  # type: ignore[no-untyped-def]
        model = PPO("MlpPolicy", env, n_steps=64, batch_size=64, n_epochs=2, seed=3, device="cpu")
        model.learn(384)
        return np.concatenate([p.detach().numpy().ravel() for p in model.policy.parameters()])

    a = train(GymnasiumVecEnv(_vector(AutoresetMode.SAME_STEP)))
    b = train(make_vec_env("CartPole-v1", n_envs=3))
    np.testing.assert_array_equal(a, b)


def test_a_next_step_vector_env_is_refused() -> None:
    with pytest.raises(InvalidArgumentError, match="SAME_STEP"):
        GymnasiumVecEnv(_vector(AutoresetMode.NEXT_STEP))


@pytest.mark.parametrize(
    ("mode", "how"),
    [
        ("vector_entry_point", {"autoreset_mode": AutoresetMode.SAME_STEP}),
        ("sync", {"vector_kwargs": {"autoreset_mode": AutoresetMode.SAME_STEP}}),
    ],
)
def test_the_refusal_gives_the_make_vec_call_that_works(mode: str, how: dict[str, Any]) -> None:
    # bug caught: the message told a native vector env to use vector_kwargs, which gymnasium
    # refuses for a vector_entry_point env ("can be passed arguments only through kwargs")
    kw = {"num_envs": 2, "vectorization_mode": mode}
    with pytest.raises(InvalidArgumentError) as exc:
        GymnasiumVecEnv(gym.make_vec("MedRob/Tracking-v1", **kw))
    key = next(iter(how))
    shown = (
        "{'autoreset_mode': AutoresetMode.SAME_STEP}"
        if key == "vector_kwargs"
        else ("AutoresetMode.SAME_STEP")
    )
    assert f"gym.make_vec(..., {key}={shown})" in str(exc.value)
    assert GymnasiumVecEnv(gym.make_vec("MedRob/Tracking-v1", **kw, **how)).num_envs == 2


# -- medrob train on the native vector envs ---------------------------------------------------


def _trained(env_id: str, vec_env: str, hyperparams: dict[str, object]) -> tuple[np.ndarray, ...]:
    from stable_baselines3.common.vec_env import VecNormalize

    from medrob_gym.rl.config import load_config
    from medrob_gym.rl.train import Args, build_model

    args = Args(algo="ppo", env_id=env_id, seed=4, vec_env=vec_env, hyperparams=hyperparams)
    model = build_model(args)
    model.learn(256)
    venv = model.get_env()
    assert isinstance(venv, VecNormalize) == (load_config("ppo", env_id).normalize is not None)
    inner = venv.venv if isinstance(venv, VecNormalize) else venv
    adapted = isinstance(getattr(inner, "venv", None), GymnasiumVecEnv)  # in a VecMonitor
    assert adapted == (vec_env == "native")
    params = np.concatenate([p.detach().numpy().ravel() for p in model.policy.parameters()])
    buffer = model.rollout_buffer  # type: ignore[attr-defined]
    return params, buffer.observations.copy(), buffer.rewards.copy(), buffer.episode_starts.copy()


@pytest.mark.parametrize(
    ("env_id", "hyperparams"),
    [
        # 2 s episodes (52 steps): several truncations, whose terminal observation PPO bootstraps
        ("MedRob/Correlation-v0", {"env_kwargs": {"episode_s": 2.0}}),
        # 3 trials per episode; VecNormalize (the config's normalize: true) on top
        ("MedRob/PIDTuning-v0", {"env_kwargs": {"iterations": 3, "duration_s": 1.0,
                                                "disturbance_time_s": 0.5}}),
        # its vector env made with autoreset_mode=SAME_STEP; 1.5 s episodes (39 steps)
        ("MedRob/Tracking-v1", {"env_kwargs": {"episode_s": 1.5, "split": "train"}}),
    ],
    ids=["correlation", "pid", "tracking"],
)  # fmt: skip
def test_ppo_on_the_native_vector_env_equals_ppo_on_dummy_vec_env(
    env_id: str, hyperparams: dict[str, object]
) -> None:
    # catches: the native path seeding sub-env i differently from make_vec_env (seed + i),
    # a lost terminal observation or TimeLimit.truncated flag (the bootstrapped values and so
    # the learned weights would differ), VecNormalize missing on the native path
    hyper = {**hyperparams, "n_envs": 4, "n_steps": 32, "batch_size": 64, "n_epochs": 2}
    native = _trained(env_id, "native", hyper)
    dummy = _trained(env_id, "dummy", hyper)
    for a, b in zip(native, dummy, strict=True):
        np.testing.assert_array_equal(a, b)
    assert dummy[3][1:].any()  # episodes did end inside the rollouts


def test_vec_env_choice_auto_native_dummy() -> None:
    import medrob_gym  # noqa: F401
    from medrob_gym.rl.config import load_config
    from medrob_gym.rl.train import native_vector_env

    corr, track = (
        load_config("ppo", "MedRob/Correlation-v0"),
        load_config("ppo", "MedRob/Tracking-v0"),
    )
    assert native_vector_env(corr) and native_vector_env(corr, "native")
    assert not native_vector_env(corr, "dummy")
    # Tracking's vector env resets on the next step by default, and is made SAME_STEP
    assert native_vector_env(track) and native_vector_env(track, "native")
    with pytest.raises(InvalidArgumentError, match=r"^vec_env"):
        native_vector_env(corr, "subproc")
    # CartPole's own vector env is NEXT_STEP only: auto falls back to DummyVecEnv, and native
    # is refused with the reason (catches training SB3 on an off-by-one transition)
    cart = load_config("ppo", "CartPole-v1")
    assert not native_vector_env(cart)
    with pytest.raises(InvalidArgumentError, match=r"^vec_env: .*next step"):
        native_vector_env(cart, "native")
