"""The SB3 adapter over Gymnasium vector envs trains exactly as DummyVecEnv does."""

from __future__ import annotations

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
