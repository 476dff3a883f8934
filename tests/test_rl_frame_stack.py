"""Frame stacking (rl_zoo3's ``frame_stack``): training, agent files, and the leaderboard agent
rebuild exactly the observations the policy was trained on."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.wrappers import TimeLimit
from medrob_gym.baselines.sb3 import FrameStacker, load_agent
from stable_baselines3.common.vec_env import DummyVecEnv, VecFrameStack, VecNormalize
from tiny_training import assert_agent_replays_its_evaluation, train_tiny

from medrob_gym.errors import InvalidArgumentError
from medrob_gym.rl.evaluate import EVAL_SEED, evaluate_agent, make_eval_env


def test_frame_stacker_equals_vec_frame_stack_across_episode_ends() -> None:
    """Catches a roll in the wrong direction (newest first), no zero padding at an episode's
    start, or frames of the previous episode kept after a reset."""
    n_stack = 3
    venv = VecFrameStack(DummyVecEnv([lambda: TimeLimit(gym.make("Pendulum-v1"), 4)]), n_stack)
    venv.seed(7)
    stacked = venv.reset()
    d = stacked.shape[1] // n_stack
    mine = FrameStacker(n_stack)
    rng = np.random.default_rng(0)
    ends = 0
    for step in range(11):
        assert np.array_equal(mine(stacked[0, -d:]), stacked[0]), f"step {step}"
        if step == 0:
            assert not stacked[0, :-d].any(), "zeros before the first observation"
        stacked, _, dones, _ = venv.step(rng.uniform(-2, 2, (1, 1)).astype(np.float32))
        if dones[0]:  # the returned observation is the next episode's first
            mine.reset()
            ends += 1
    assert ends == 2


def _train(tmp_path: Path, env_id: str, **hyper: object) -> Path:
    tiny = {"n_steps": 32, "n_envs": 2, "batch_size": 32, "n_epochs": 1}
    return train_tiny(tmp_path, "ppo", env_id, {**tiny, **hyper})


def test_stored_score_is_sb3s_own_normalise_then_stack_pipeline(tmp_path: Path) -> None:
    """The agent file's evaluation equals SB3 driving the same model through VecNormalize
    (frozen at the stored statistics) and then VecFrameStack, episode by episode. Catches
    stacking before normalising (rl_zoo3 normalises first), or a stack carried over from the
    first evaluation episode into the second."""
    path = _train(
        tmp_path, "Pendulum-v1", frame_stack=3, normalize=True, env_kwargs={"max_episode_steps": 20}
    )
    model, meta = load_agent(path)
    assert meta["frame_stack"] == 3 and model.observation_space.shape == (9,)
    norm = meta["obs_normalization"]
    returns = []
    for i in range(2):
        inner = DummyVecEnv([lambda: make_eval_env("Pendulum-v1", meta["env_kwargs"])])
        vn = VecNormalize(inner, training=False, norm_reward=False)
        vn.obs_rms.mean, vn.obs_rms.var = np.array(norm["mean"]), np.array(norm["var"])
        vn.clip_obs, vn.epsilon = norm["clip_obs"], norm["epsilon"]
        venv = VecFrameStack(vn, 3)
        venv.seed(EVAL_SEED + i)
        obs, total, done = venv.reset(), 0.0, False
        while not done:
            obs, reward, dones, _ = venv.step(model.predict(obs, deterministic=True)[0])
            total, done = total + float(reward[0]), bool(dones[0])
        returns.append(total)
    np.testing.assert_allclose(meta["evaluation"]["returns"], returns, rtol=1e-6)
    result, _ = evaluate_agent(path)
    np.testing.assert_allclose(result.returns, returns, rtol=1e-6)


def test_leaderboard_agent_stacks_and_resets_per_episode(tmp_path: Path) -> None:
    """SB3Agent (the leaderboard's) plays a stacked agent as its own evaluation does, also for
    a second episode in a row (catches a stack not cleared at reset)."""
    path = _train(tmp_path, "MedRob/PIDTuning-v0", frame_stack=2)
    # every step's reward and metric (a wrong first stack changes the first trial's gains)
    assert_agent_replays_its_evaluation(path, "MedRob/PIDTuning-v0")


def test_frame_stack_on_a_non_flat_observation_is_a_clear_error(tmp_path: Path) -> None:
    class Square(gym.ObservationWrapper):  # type: ignore[type-arg]
        def __init__(self, env: gym.Env) -> None:  # type: ignore[type-arg]
            super().__init__(env)
            self.observation_space = gym.spaces.Box(-1.0, 1.0, (1, 3), np.float32)

        def observation(self, obs: np.ndarray) -> np.ndarray:
            return np.asarray(obs, np.float32).reshape(1, 3)

    gym.register("MedRobTest/SquareObs-v0", lambda: Square(gym.make("Pendulum-v1")))
    try:
        with pytest.raises(InvalidArgumentError, match="frame_stack needs a flat"):
            _train(tmp_path, "MedRobTest/SquareObs-v0", frame_stack=2)
    finally:
        del gym.registry["MedRobTest/SquareObs-v0"]
