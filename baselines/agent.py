"""The agent interface every baseline implements, and the one loop that drives an agent.

An agent is a policy plus whatever state it needs (a predictor's weights, a tremor canceller's
oscillator, a tuner's experiment). It is **isolated** from the env: it receives the read-only
task description (:class:`medrob_gym.envs.task.Task`: sample rate, latency, units, gain
ranges, the spaces), the observation, and an ``info`` that holds only the env's measurements
(:meth:`~medrob_gym.envs.task.Task.measurements`) — never the env object, its internal state or
ground truth (the true target, the intended motion, the plant). The leaderboard, the tests and
the benchmarks all drive agents through :func:`play_episode`::

    obs, info = env.reset(seed=seed)
    task = task_of(env)
    agent.reset(task, seed=seed)                # once per episode, after env.reset
    while True:
        action = agent.act(obs, task.measurements(info))
        obs, reward, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    metrics = env.unwrapped.episode_metrics()   # the scorer's side: ground truth

A plugin agent (``medrob leaderboard --import my_agents``) implements the same two methods.
"""

from __future__ import annotations

import abc
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from medrob_gym._validation import check_int
from medrob_gym.envs import ENV_IDS
from medrob_gym.envs.task import ALL_KEYS, MEASUREMENT_KEYS, Task, task_of
from medrob_gym.errors import InvalidArgumentError

__all__ = ["Agent", "EpisodeRecord", "RandomAgent", "play_episode", "task_family"]


def task_family(task: Task) -> str | None:
    """The medrob_gym env family of ``task`` (its id without the version, e.g.
    ``"MedRob/Tracking"``), or None for another package's env.

    Known by the task's measurement keys, one set per family, so an env made without
    ``gym.make`` (whose ``task.env_id`` is its class name) is recognised too.
    """
    for family, keys in MEASUREMENT_KEYS.items():
        if task.measurement_keys == keys:
            return family
    return None


class Agent(abc.ABC):
    """A policy for a medrob_gym environment.

    A subclass that plays only some env families names them in :attr:`task_families` (and
    the measurements it reads in :attr:`required_measurements`) and calls :meth:`check_task`
    first in its :meth:`reset`: the task of another medrob_gym env family, or of another
    package's env that lacks those measurements, is then refused with one clear message,
    before the agent reads a measurement the env does not have. (Another package's env that
    declares them, i.e. implements the agent's contract, is played.)
    """

    #: the name under which the agent is registered (set by the registry)
    name: str = ""
    #: the env families (ids without the version, e.g. ``"MedRob/Tracking"``) the agent plays;
    #: empty: any env
    task_families: ClassVar[tuple[str, ...]] = ()
    #: the measurements (info keys) the agent reads, which another package's env must declare
    required_measurements: ClassVar[tuple[str, ...]] = ()

    def check_task(self, task: Task) -> Task:
        """``task`` if this agent plays it (module docstring of :class:`Agent`);
        InvalidArgumentError naming the env, the family and the ids the agent plays otherwise."""
        if not self.task_families:
            return task
        family = task_family(task)
        if family in self.task_families:
            return task
        keys = task.measurement_keys
        missing = [k for k in self.required_measurements if k not in keys]
        if family is None and (keys == ALL_KEYS or not missing):
            return task  # another package's env with the agent's measurements
        kinds = " or ".join(f.split("/")[-1] for f in self.task_families)
        ids = [i for i in ENV_IDS if i.rsplit("-v", 1)[0] in self.task_families]
        who = f"agent {self.name!r}" if self.name else f"a {type(self).__name__}"
        why = "" if family is not None else f" (it has no measurement {', '.join(missing)})"
        raise InvalidArgumentError(
            f"task: {task.env_id} is not a {kinds} task{why}; {who} plays {', '.join(ids)}; "
            f"use one of the agents of {task.env_id} (agents_for({task.env_id!r}))"
        )

    def reset(self, task: Task, *, seed: int | None = None) -> None:  # noqa: B027
        """Start a new episode of ``task`` (called after ``env.reset``). Default: nothing."""

    @abc.abstractmethod
    def act(self, observation: Any, info: dict[str, Any]) -> np.ndarray:
        """Return the action for ``observation`` (and the step's measurements ``info``)."""


class RandomAgent(Agent):
    """Uniformly random actions from the task's action space (seeded by :meth:`reset`)."""

    def __init__(self) -> None:
        self._space: gym.spaces.Space[Any] | None = None

    def reset(self, task: Task, *, seed: int | None = None) -> None:
        self._space = task.action_space
        self._space.seed(seed)

    def act(self, observation: Any, info: dict[str, Any]) -> np.ndarray:
        if self._space is None:
            raise RuntimeError("RandomAgent.act called before reset(task)")
        return np.asarray(self._space.sample())


@dataclass
class EpisodeRecord:
    """One played episode: its rewards, the agent's time and the env's metrics."""

    rewards: list[float] = field(default_factory=list)
    #: time spent inside ``agent.act`` (ns)
    act_ns: int = 0
    metrics: dict[str, float] = field(default_factory=dict)

    @property
    def total(self) -> float:
        return float(sum(self.rewards))


def play_episode(
    env: gym.Env[Any, Any],
    agent: Agent,
    seed: int | None,
    *,
    max_steps: int = 2_000_000,
    steps: int | None = None,
    options: dict[str, Any] | None = None,
    after_step: Callable[[int], None] | None = None,
) -> EpisodeRecord:
    """Play one episode of ``agent`` on ``env`` reset with ``seed`` (the module's loop).

    ``steps`` (``>= 1``, or None: the whole episode) stops after that many steps (a partial
    episode); ``env`` is one env (a ``gymnasium.vector.VectorEnv`` is refused). An episode longer than
    ``max_steps`` without termination or truncation is an env bug and raises RuntimeError.
    ``options`` go to ``env.reset`` (e.g. ``{"trace": k}``: one whole recording of Tracking).
    The agent never sees them. ``after_step(n)`` is called after the ``n``-th step (1-based),
    e.g. to render a frame of the env for a replay.
    """
    if isinstance(env, gym.vector.VectorEnv) or isinstance(
        getattr(env, "unwrapped", None), gym.vector.VectorEnv
    ):
        raise InvalidArgumentError(
            f"env: play_episode plays one env, got a vector env ({type(env).__name__} of "
            f"{getattr(env, 'num_envs', '?')} envs); pass gym.make(env_id, ...) instead of "
            "gym.make_vec, or step the vector env yourself"
        )
    if steps is not None:
        if isinstance(steps, bool) or not isinstance(steps, int | np.integer) or steps < 1:
            raise InvalidArgumentError(
                f"steps: must be an integer >= 1 (the steps to play), or None for the whole "
                f"episode; got {steps!r}"
            )
    check_int(max_steps, "max_steps", minimum=1)
    obs, info = env.reset(seed=seed, options=options)
    task = task_of(env)
    agent.reset(task, seed=seed)
    rec = EpisodeRecord()
    while True:
        measured = task.measurements(info)
        t0 = time.perf_counter_ns()
        action = agent.act(obs, measured)
        rec.act_ns += time.perf_counter_ns() - t0
        obs, reward, terminated, truncated, info = env.step(action)
        rec.rewards.append(float(reward))
        if after_step is not None:
            after_step(len(rec.rewards))
        if terminated or truncated or (steps is not None and len(rec.rewards) >= steps):
            break
        if len(rec.rewards) >= max_steps:
            raise RuntimeError(f"{task.env_id}: no episode end after {max_steps} steps")
    rec.metrics = dict(env.unwrapped.episode_metrics())  # type: ignore[attr-defined]
    return rec
