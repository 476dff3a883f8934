"""The agent interface every baseline implements.

An agent is a policy plus whatever state it needs (a predictor's weights, a tremor canceller's
oscillator, a tuner's experiment). The leaderboard drives every agent the same way::

    agent = make_agent(env_id, name)            # from medrob_gym.baselines.registry
    obs, info = env.reset(seed=seed)
    agent.reset(env, seed=seed)                 # once per episode, after env.reset
    while True:
        action = agent.act(obs, info)
        obs, reward, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    metrics = env.unwrapped.episode_metrics()   # the env's physical metrics of the episode

``agent.reset`` receives the (wrapped) env so that the agent can read the env's public
configuration from ``env.unwrapped`` (sample rate, latency, scaling, ...). Agents must not read
hidden state that a real controller could not measure (the true target, the plant parameters):
only the observation, ``info`` keys that the env documents as measurements, and configuration.
"""

from __future__ import annotations

import abc
from typing import Any

import gymnasium as gym
import numpy as np


class Agent(abc.ABC):
    """A policy for a medrob_gym environment."""

    #: the name under which the agent is registered (set by the registry)
    name: str = ""

    def reset(self, env: gym.Env[Any, Any], *, seed: int | None = None) -> None:  # noqa: B027
        """Start a new episode on ``env`` (called after ``env.reset``). Default: nothing."""

    @abc.abstractmethod
    def act(self, observation: Any, info: dict[str, Any]) -> np.ndarray:
        """Return the action for ``observation`` (and the step's ``info``)."""


class RandomAgent(Agent):
    """Uniformly random actions from the env's action space (seeded by :meth:`reset`)."""

    def __init__(self) -> None:
        self._space: gym.spaces.Space[Any] | None = None

    def reset(self, env: gym.Env[Any, Any], *, seed: int | None = None) -> None:
        self._space = env.action_space
        self._space.seed(seed)

    def act(self, observation: Any, info: dict[str, Any]) -> np.ndarray:
        if self._space is None:
            raise RuntimeError("RandomAgent.act called before reset(env)")
        return np.asarray(self._space.sample())
