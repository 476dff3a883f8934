"""Recurrent policies (``--algo ppo_lstm``, sb3-contrib's RecurrentPPO): the LSTM state is
carried from step to step and cleared at every episode start, in the agent file's own
evaluation and in the leaderboard agent, exactly as SB3's ``evaluate_policy`` does it."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from medrob_gym.baselines.sb3 import SB3Policy, load_agent
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize
from tiny_training import assert_agent_replays_its_evaluation, train_tiny

from medrob_gym.errors import ConfigError
from medrob_gym.rl.config import default_policy, load_config, parse_override
from medrob_gym.rl.evaluate import EVAL_SEED, evaluate_agent, make_eval_env

#: a small LSTM, trained for two rollouts: enough to make its state matter to the actions
TINY = {
    "n_steps": 32,
    "n_envs": 2,
    "batch_size": 32,
    "n_epochs": 1,
    "policy_kwargs": {"net_arch": [16], "lstm_hidden_size": 8},
}


def _train(tmp_path: Path, env_id: str, **hyper: object) -> Path:
    return train_tiny(tmp_path, "ppo_lstm", env_id, {**TINY, **hyper})


def _stateless_returns(model: object, meta: dict, env_id: str, episodes: int) -> list[float]:
    """The returns when the LSTM state is dropped at every step (the bug the tests catch)."""
    returns = []
    for i in range(episodes):
        env = make_eval_env(env_id, meta["env_kwargs"])
        policy = SB3Policy.from_metadata(model, meta)
        obs, _ = env.reset(seed=EVAL_SEED + i)
        total, done = 0.0, False
        while not done:
            policy.reset()  # every step a "new episode": the state never reaches the next step
            obs, reward, terminated, truncated, _ = env.step(policy(obs))
            total, done = total + float(reward), terminated or truncated
        returns.append(total)
        env.close()
    return returns


def test_stored_score_is_sb3s_own_recurrent_evaluation(tmp_path: Path) -> None:
    """The agent file's evaluation equals SB3's ``evaluate_policy`` (which threads the LSTM
    state and resets it on episode starts) through VecNormalize frozen at the stored
    statistics, episode by episode. Catches a state that is not passed on (each step would
    start from zeros: a different return, checked below) or not normalising first."""
    env_id = "Pendulum-v1"
    path = _train(tmp_path, env_id, normalize=True, env_kwargs={"max_episode_steps": 30})
    model, meta = load_agent(path)
    assert meta["algo"] == "ppo_lstm"
    norm = meta["obs_normalization"]
    returns = []
    for i in range(2):
        inner = DummyVecEnv([lambda: Monitor(make_eval_env(env_id, meta["env_kwargs"]))])
        vn = VecNormalize(inner, training=False, norm_reward=False)
        vn.obs_rms.mean, vn.obs_rms.var = np.array(norm["mean"]), np.array(norm["var"])
        vn.clip_obs, vn.epsilon = norm["clip_obs"], norm["epsilon"]
        vn.seed(EVAL_SEED + i)
        rewards, _ = evaluate_policy(
            model, vn, n_eval_episodes=1, deterministic=True, return_episode_rewards=True
        )
        returns.append(float(rewards[0]))  # type: ignore[index]
    np.testing.assert_allclose(meta["evaluation"]["returns"], returns, rtol=1e-6)
    again, _ = evaluate_agent(path)
    np.testing.assert_allclose(again.returns, returns, rtol=1e-6)
    # the comparison can fail: the same model without its state scores otherwise
    stateless = _stateless_returns(model, meta, env_id, 2)
    assert not np.allclose(stateless, returns, rtol=1e-6)


def test_leaderboard_agent_resets_the_lstm_state_per_episode(tmp_path: Path) -> None:
    """SB3Agent plays a recurrent agent as its evaluation does, also in a second episode
    in a row on the same agent (catches a state carried over from the previous episode)."""
    path = _train(tmp_path, "MedRob/PIDTuning-v0")
    assert_agent_replays_its_evaluation(path, "MedRob/PIDTuning-v0")
    # the test can fail: had the state not been cleared, episode 1 would have acted otherwise
    model, meta = load_agent(path)
    env = gym.make("MedRob/PIDTuning-v0", **meta["env_kwargs"])

    def actions(reset_each_episode: bool) -> list[np.ndarray]:
        """The actions of episodes 0 and 1, one array per episode."""
        policy, taken = SB3Policy.from_metadata(model, meta), []
        for i in range(2):
            obs, _ = env.reset(seed=EVAL_SEED + i)
            if reset_each_episode or i == 0:
                policy.reset()
            episode, done = [], False
            while not done:
                episode.append(policy(obs))
                obs, _, terminated, truncated, _ = env.step(episode[-1])
                done = terminated or truncated
            taken.append(np.array(episode))
        return taken

    fresh, carried = actions(True), actions(False)
    np.testing.assert_array_equal(fresh[0], carried[0])
    assert fresh[1].shape != carried[1].shape or not np.allclose(fresh[1], carried[1], rtol=1e-6)


def test_recurrent_policy_names_are_the_lstm_ones() -> None:
    """A ppo_lstm block takes RecurrentPPO's policies and LSTM arguments, and refuses PPO's
    MlpPolicy (which RecurrentPPO does not have) with the names it does have."""
    assert default_policy("ppo_lstm") == "MlpLstmPolicy"
    assert default_policy("ppo") == "MlpPolicy"
    cfg = load_config("ppo_lstm", "MedRob/Teleop-v1")
    assert cfg.policy == "MlpLstmPolicy"
    assert cfg.algo_kwargs["policy_kwargs"]["lstm_hidden_size"] == 64
    with pytest.raises(ConfigError, match=r"policy.*MlpLstmPolicy"):
        parse_override(cfg, {"policy": "MlpPolicy"})
    with pytest.raises(ConfigError, match="lstm_hidden_size"):
        parse_override(cfg, {"policy_kwargs": "{lstm_hidden_size: many}"})
    with pytest.raises(ConfigError, match="lstm_size"):
        parse_override(cfg, {"policy_kwargs": "{lstm_size: 8}"})
    # and PPO's own file does not take the LSTM's arguments
    with pytest.raises(ConfigError, match="lstm_hidden_size"):
        parse_override(
            load_config("ppo", "MedRob/Teleop-v1"), {"policy_kwargs": "{lstm_hidden_size: 8}"}
        )
