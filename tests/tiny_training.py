"""A tiny ``medrob train`` run (a few rollouts, two evaluation episodes) whose agent file the
agent-file tests replay. Shared by the test files of frame stacking and recurrent policies."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import pytest
from medrob_gym.baselines.agent import play_episode
from medrob_gym.baselines.sb3 import SB3Agent

from medrob_gym.rl.evaluate import EVAL_SEED, evaluate_agent, read_metadata
from medrob_gym.rl.train import Args, train


def train_tiny(tmp_path: Path, algo: str, env_id: str, hyperparams: dict[str, Any]) -> Path:
    """Train ``algo`` on ``env_id`` for 128 steps with ``hyperparams``; the agent file."""
    args = Args(
        algo=algo,
        env_id=env_id,
        timesteps=128,
        out=tmp_path,
        eval_freq=10_000,
        eval_episodes=2,
        progress_bar=False,
        hyperparams=hyperparams,
    )
    return train(args).agent_path


def assert_agent_replays_its_evaluation(path: Path, env_id: str, episodes: int = 2) -> None:
    """The leaderboard's SB3Agent plays ``episodes`` episodes in a row on one agent object, each
    as ``medrob evaluate`` scores it alone (a state, a frame stack, left over from the previous
    episode would change the next one's return and metrics)."""
    env = gym.make(env_id, **read_metadata(path)["env_kwargs"])
    agent = SB3Agent(path)
    for i in range(episodes):
        played = play_episode(env, agent, EVAL_SEED + i)
        stored, _ = evaluate_agent(path, episodes=1, seed=EVAL_SEED + i)
        assert sum(played.rewards) == pytest.approx(stored.returns[0], rel=1e-6)
        for key, value in stored.metrics.items():
            assert played.metrics[key] == pytest.approx(value, rel=1e-6), key
    env.close()
