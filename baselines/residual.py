"""Residual policies: an RL agent that learns a correction on top of a classical baseline.

Residual policy learning (T. Silver et al., "Residual Policy Learning", 2018; T. Johannink et
al., "Residual Reinforcement Learning for Robot Control", ICRA 2019): the agent's action
``a`` in ``[-1, 1]^n`` is added, scaled, to the action of a fixed **base** agent, and the agent
observes the env's observation with the base action appended::

    observation' = [observation, base_action]
    action       = clip(base_action + scale * half_width * clip(a, -1, 1), action_space)

(``half_width`` is the action space's, 1 for the ``Box(-1, 1)`` of every medrob_gym id.)

With ``a = 0`` the residual agent *is* its base, so learning starts from the classical
method's score instead of from scratch, and a small ``scale`` keeps exploration near it. The
base is a classical agent registered on the env id (:func:`~medrob_gym.baselines.registry.
make_agent`, e.g. Teleop's ``wflc+kalman``). It is driven exactly as the leaderboard drives it:
it sees the observation and the env's measurements only (:meth:`~medrob_gym.envs.task.Task.
measurements`, never ground truth), so a residual agent is as causal as its base.

One computation, :class:`ResidualCore` (one episode stream), in three places:

- :class:`ResidualWrapper`: a ``gymnasium.Wrapper``, for a config's ``env_wrapper`` (rl_zoo3's
  format, so ``rl_zoo3.train --conf-file`` takes the same block)::

      env_wrapper:
        - medrob_gym.baselines.residual.ResidualWrapper: {base: wflc+kalman, scale: 0.1}

- :class:`ResidualVectorWrapper`: the same over a native vector env (what ``medrob train``
  uses on a native vector env; tested equal to a ``SyncVectorEnv`` of wrapped single envs).
  The base agents are single-stream Python objects, one per sub-env, so this loops over the
  sub-envs: no library batches a tremor canceller and a Kalman predictor across episodes;
- :class:`~medrob_gym.baselines.sb3.SB3Agent` replays a residual agent file on the leaderboard,
  where the agent sees no env, with a :class:`ResidualCore` of its own.

A trained residual agent is named ``<algo>-residual`` (:func:`agent_name`): its file is
``trained/ppo-residual-Teleop-v1.zip``, its leaderboard row ``ppo-residual``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from medrob_gym.baselines.agent import Agent
from medrob_gym.baselines.registry import agents_for, make_agent

from medrob_gym.envs.task import ALL_KEYS, Task, task_of
from medrob_gym.errors import InvalidArgumentError
from medrob_gym.typing import Float32Array

__all__ = [
    "RESIDUAL_WRAPPER",
    "ResidualCore",
    "ResidualVectorWrapper",
    "ResidualWrapper",
    "agent_name",
    "check_residual",
    "residual_spec",
]

#: the dotted name of :class:`ResidualWrapper`, as a config's ``env_wrapper`` writes it
RESIDUAL_WRAPPER = "medrob_gym.baselines.residual.ResidualWrapper"

#: the ``scale`` when a config gives none
DEFAULT_SCALE = 0.1

#: the largest ``scale``: the residual may move the action by at most the action space's
#: half-width (beyond that the base is no longer what the agent starts from)
MAX_SCALE = 1.0


def _check_scale(scale: Any) -> float:
    try:
        value = float(scale)
    except (TypeError, ValueError):
        value = math.nan
    if not (0.0 < value <= MAX_SCALE) or isinstance(scale, bool):
        raise InvalidArgumentError(
            f"scale: the residual's scale must be a number in (0, {MAX_SCALE:g}] (units of the "
            f"action space's half-width), got {scale!r}"
        )
    return value


def _check_base(env_id: str, base: Any) -> str:
    specs = agents_for(env_id)
    classical = sorted(name for name, spec in specs.items() if spec.kind == "classical")
    if not isinstance(base, str) or base not in classical:
        why = "an RL agent" if isinstance(base, str) and base in specs else "unknown"
        raise InvalidArgumentError(
            f"base: {base!r} is {why} on {env_id}; a residual's base is one of its classical "
            f"agents: {', '.join(classical)}"
        )
    return base


class ResidualCore:
    """The residual computation for one stream of episodes of ``task``.

    Call :meth:`reset` at every episode start, then per step :meth:`observe` (the env's
    observation and info -> the residual agent's observation; runs the base agent) and
    :meth:`action` (the residual agent's action -> the env's action).

    Args:
        task: the env's :class:`~medrob_gym.envs.task.Task` (a Box action space).
        base: a classical agent registered on ``task.env_id``.
        scale: the residual's reach, in units of the action space's half-width, in (0, 1].
    """

    def __init__(self, task: Task, base: str, scale: float = DEFAULT_SCALE) -> None:
        space = task.action_space
        if not isinstance(space, gym.spaces.Box) or not (
            np.all(np.isfinite(space.low)) and np.all(np.isfinite(space.high))
        ):
            raise InvalidArgumentError(
                f"env: a residual needs a bounded Box action space; {task.env_id} has {space}"
            )
        self.task = task
        self.base = _check_base(task.env_id, base)
        self.scale = _check_scale(scale)
        self._low = np.asarray(space.low, dtype=np.float64)
        self._high = np.asarray(space.high, dtype=np.float64)
        self._half = (self._high - self._low) / 2.0
        self._agent: Agent | None = None
        self.base_action_: np.ndarray | None = None

    @property
    def action_space(self) -> gym.spaces.Box:
        """The residual agent's actions: ``Box(-1, 1)`` of the env action's shape."""
        shape = self._low.shape
        return gym.spaces.Box(-1.0, 1.0, shape, dtype=np.float32)

    def observation_space(self, space: gym.spaces.Space[Any]) -> gym.spaces.Box:
        """The residual agent's observations: ``space`` (a flat Box) with the base action."""
        if not isinstance(space, gym.spaces.Box) or len(space.shape) != 1:
            raise InvalidArgumentError(
                f"env: a residual needs a flat (1-D Box) observation; {self.task.env_id} has "
                f"{space}"
            )
        low = np.concatenate([space.low, self._low.ravel()]).astype(np.float32)
        high = np.concatenate([space.high, self._high.ravel()]).astype(np.float32)
        return gym.spaces.Box(low, high, dtype=np.float32)

    def reset(self, *, seed: int | None = None) -> None:
        """A new episode: the base agent starts afresh."""
        if self._agent is None:
            self._agent = make_agent(self.task.env_id, self.base)
        self._agent.reset(self.task, seed=seed)
        self.base_action_ = None

    def base_action(self, observation: Any, info: Mapping[str, Any]) -> np.ndarray:
        """The base agent's action for this step (clipped to the action space)."""
        if self._agent is None:
            raise RuntimeError("ResidualCore used before reset()")
        act = self._agent.act(observation, self.task.measurements(info))
        return np.clip(
            np.asarray(act, dtype=np.float64).reshape(self._low.shape), self._low, self._high
        )

    def observe(self, observation: Any, info: Mapping[str, Any]) -> Float32Array:
        """The residual agent's observation: ``[observation, base action]`` (float32)."""
        self.base_action_ = self.base_action(observation, info)
        return augment(observation, self.base_action_)

    def action(self, residual: Any) -> Float32Array:
        """The env action: ``clip(base + scale * half_width * clip(residual, -1, 1))``."""
        if self.base_action_ is None:
            raise RuntimeError("ResidualCore.action called before observe()")
        a = np.clip(np.asarray(residual, dtype=np.float64).reshape(self._low.shape), -1.0, 1.0)
        out = self.base_action_ + self.scale * self._half * a
        return np.clip(out, self._low, self._high).astype(np.float32)


def augment(observation: Any, base_action: np.ndarray) -> Float32Array:
    """``[observation, base_action]`` as one flat float32 vector."""
    obs = np.asarray(observation, dtype=np.float32).ravel()
    return np.concatenate([obs, np.asarray(base_action, dtype=np.float32).ravel()])


class ResidualWrapper(gym.Wrapper[Float32Array, Float32Array, Any, Any]):
    """A medrob_gym env seen by a residual agent (module docstring).

    Args:
        env: a medrob_gym env with a flat Box observation and a bounded Box action.
        base: the classical agent corrected (registered on the env id), e.g. ``"wflc+kalman"``.
        scale: the residual's reach in units of the action space's half-width, in (0, 1]
            (Teleop: 0.1 = 0.44 mm of setpoint at the defaults).

    A zero correction plays the base agent; the last entries of the observation are its
    action:

    >>> import gymnasium as gym
    >>> env = ResidualWrapper(gym.make("MedRob/Teleop-v1"), base="wflc+kalman", scale=0.1)
    >>> env.observation_space.shape  # Teleop's 31 entries, then the base's 2-D action
    (33,)
    >>> obs, info = env.reset(seed=0)
    >>> obs, *_ = env.step(np.zeros(2, dtype=np.float32))
    >>> bool(np.array_equal(obs[-2:], env.core.base_action_.astype(np.float32)))
    True
    """

    def __init__(self, env: gym.Env[Any, Any], base: str, scale: float = DEFAULT_SCALE) -> None:
        super().__init__(env)
        self.core = ResidualCore(task_of(env), base, scale)
        # gymnasium types a Wrapper's spaces by the wrapped env's: these are float32 Boxes
        self.observation_space = self.core.observation_space(env.observation_space)  # type: ignore[assignment]
        self.action_space = self.core.action_space  # type: ignore[assignment]

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Float32Array, dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        self.core.reset(seed=seed)
        return self.core.observe(obs, info), info

    def step(self, action: Any) -> tuple[Float32Array, Any, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(self.core.action(action))
        return self.core.observe(obs, info), reward, terminated, truncated, info


def _single_env_of(env: gym.vector.VectorEnv[Any, Any, Any]) -> gym.Env[Any, Any]:
    """One single env configured as the sub-envs of ``env`` (made by ``gym.make_vec``)."""
    spec = getattr(env, "spec", None)
    if spec is None:
        raise InvalidArgumentError(
            "env: a vector env made without gym.make_vec has no spec to build the residual's "
            "task from; pass task=task_of(gym.make(env_id, **kwargs))"
        )
    # the spec holds the registration's kwargs and make_vec's: drop the vector env's own
    kwargs = {k: v for k, v in spec.kwargs.items() if k not in _VECTOR_ONLY}
    try:
        return gym.make(spec.id, **kwargs)
    except TypeError as exc:  # a vector-only argument this list does not know
        raise InvalidArgumentError(
            f"env: cannot build one {spec.id} env from the vector env's arguments ({exc}); pass "
            "task=task_of(gym.make(env_id, **single_env_kwargs))"
        ) from exc


#: arguments of ``gym.make_vec`` and of vector envs (gymnasium's ``autoreset_mode``, which
#: Tracking's native vector env takes too) stored in a vector env's spec, never a single env's
_VECTOR_ONLY = ("num_envs", "vectorization_mode", "vector_kwargs", "wrappers", "autoreset_mode")


class ResidualVectorWrapper(gym.vector.VectorWrapper):
    """:class:`ResidualWrapper` over a vector env that resets finished sub-envs in the same
    step (``autoreset_mode`` SAME_STEP): ``final_obs`` carries the base action of the final
    step, as a ``SyncVectorEnv`` of wrapped single envs gives it.

    Args:
        env: the vector env (e.g. ``gym.make_vec(id, n, vectorization_mode="vector_entry_point")``).
        base, scale: as :class:`ResidualWrapper`.
        task: the sub-envs' task; default: built from ``env.spec``.
    """

    def __init__(
        self,
        env: gym.vector.VectorEnv[Any, Any, Any],
        base: str,
        scale: float = DEFAULT_SCALE,
        *,
        task: Task | None = None,
    ) -> None:
        super().__init__(env)
        mode = env.metadata.get("autoreset_mode", AutoresetMode.NEXT_STEP)
        if AutoresetMode(mode) != AutoresetMode.SAME_STEP:
            raise InvalidArgumentError(
                f"env: ResidualVectorWrapper needs a vector env that resets in the same step "
                f"(autoreset_mode SAME_STEP), got {AutoresetMode(mode).value}"
            )
        if task is None:
            single = _single_env_of(env)
            try:
                task = task_of(single)
            finally:
                single.close()
        self.cores = [ResidualCore(task, base, scale) for _ in range(env.num_envs)]
        core = self.cores[0]
        self.single_observation_space = core.observation_space(env.single_observation_space)
        self.single_action_space = core.action_space
        self.observation_space = gym.vector.utils.batch_space(
            self.single_observation_space, env.num_envs
        )
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, env.num_envs)
        #: the info keys the base agents may see (None: all, for an env that declares none)
        self._keys = None if task.measurement_keys == ALL_KEYS else task.measurement_keys

    def _info_of(self, info: Mapping[str, Any], i: int) -> dict[str, Any]:
        """Sub-env ``i``'s measurements in a batched info (gymnasium's ``_key`` masks
        respected); only those are split out, since the base agent sees nothing else."""
        keys = self._keys if self._keys is not None else info.keys()
        out = {}
        for key in keys:
            value = info.get(key)
            if (
                value is None
                or key.startswith("_")
                or key == "final_obs"
                or isinstance(value, dict)
            ):
                continue
            mask = info.get(f"_{key}")
            if mask is None or mask[i]:
                out[key] = value[i]
        return out

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Float32Array, dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        rows = []
        for i, core in enumerate(self.cores):
            core.reset(seed=None if seed is None else seed + i)  # sub-env i has seed + i
            rows.append(core.observe(obs[i], self._info_of(info, i)))
        return np.stack(rows), info

    def step(self, actions: Any) -> tuple[Float32Array, Any, Any, Any, dict[str, Any]]:
        actions = np.asarray(actions)
        env_actions = np.stack([core.action(actions[i]) for i, core in enumerate(self.cores)])
        obs, reward, terminated, truncated, info = self.env.step(env_actions)
        ended = np.logical_or(terminated, truncated)
        if ended.any():
            final_obs = np.array(info["final_obs"], dtype=object, copy=True)
            final_info = info["final_info"]
        rows = []
        for i, core in enumerate(self.cores):
            if ended[i]:
                # the final step's base action, as the wrapped single env computes it
                base = core.base_action(final_obs[i], self._info_of(final_info, i))
                final_obs[i] = augment(final_obs[i], base)
                core.reset(seed=None)
            rows.append(core.observe(obs[i], self._info_of(info, i)))
        if ended.any():
            info = {**info, "final_obs": final_obs}
        return np.stack(rows), reward, terminated, truncated, info


#: the vector counterpart ``medrob train`` uses on a native vector env
ResidualWrapper.vector_wrapper = ResidualVectorWrapper  # type: ignore[attr-defined]


def residual_spec(env_wrapper: Any) -> dict[str, Any] | None:
    """The ``{base, scale}`` of the :class:`ResidualWrapper` in a config's ``env_wrapper``
    (None: there is none). A residual must be the only wrapper."""
    if not env_wrapper:
        return None
    items = env_wrapper if isinstance(env_wrapper, list) else [env_wrapper]
    found = None
    for item in items:
        name, kwargs = next(iter(item.items())) if isinstance(item, dict) else (item, None)
        if name == RESIDUAL_WRAPPER:
            found = dict(kwargs or {})
    if found is not None and len(items) > 1:
        raise InvalidArgumentError(
            "env_wrapper: a ResidualWrapper must be the only wrapper (the leaderboard replays "
            "it without the env; other wrappers would change what its base agent sees)"
        )
    if found is not None and "base" not in found:
        raise InvalidArgumentError("env_wrapper: ResidualWrapper needs its base agent (base: ...)")
    return found


def check_residual(env_id: str, env_wrapper: Any) -> None:
    """Check the base and scale of a config's residual on ``env_id`` (nothing without one):
    the one-line errors of :class:`ResidualCore`, before any env is built."""
    spec = residual_spec(env_wrapper)
    if spec is not None:
        _check_base(env_id, spec["base"])
        _check_scale(spec.get("scale", DEFAULT_SCALE))


def agent_name(algo: str, env_wrapper: Any = None) -> str:
    """The name of a trained agent: its algorithm, ``-residual`` when it is one."""
    return f"{algo}-residual" if residual_spec(env_wrapper) is not None else algo
