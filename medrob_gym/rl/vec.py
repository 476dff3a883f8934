"""Train stable-baselines3 on a native Gymnasium vector env, with no per-env Python loop.

SB3 drives a :class:`~stable_baselines3.common.vec_env.VecEnv`; its ``DummyVecEnv`` steps one
Python env after the other. :class:`GymnasiumVecEnv` instead forwards the whole batch to a
Gymnasium :class:`~gymnasium.vector.VectorEnv` (a native NumPy one from ``gym.make_vec(...,
vectorization_mode="vector_entry_point")``, or any other) in one call, and converts the results
to SB3's conventions:

- ``dones = terminated | truncated``; a finished sub-env is reset in the same step and its last
  observation is in ``infos[i]["terminal_observation"]``, with
  ``infos[i]["TimeLimit.truncated"] = truncated and not terminated`` (as ``DummyVecEnv``);
- ``reset()`` seeds sub-env ``i`` with ``seed + i`` when :meth:`seed` was called (as
  ``DummyVecEnv``), and keeps the reset infos in ``reset_infos``.

The vector env must reset finished sub-envs in the same step (``autoreset_mode`` SAME_STEP: the
final observation comes in ``info["final_obs"]``), or not at all (DISABLED: the adapter resets
them with ``reset(options={"reset_mask": dones})``). A NEXT_STEP vector env cannot be adapted
without an off-by-one transition (SB3 would pair the final observation with the next episode's
first step), so it is refused with a clear error.

Hand-written because neither library ships this bridge: SB3's ``VecEnv`` wrappers wrap lists of
single envs, and Gymnasium's vector wrappers do not speak SB3's API.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvObs, VecEnvStepReturn

from medrob_gym.errors import InvalidArgumentError

__all__ = ["GymnasiumVecEnv"]


class GymnasiumVecEnv(VecEnv):
    """An SB3 ``VecEnv`` over a Gymnasium ``VectorEnv`` (module docstring).

    Args:
        env: the vector env (SAME_STEP or DISABLED autoreset; its ``single_*_space`` are used).
    """

    def __init__(self, env: gym.vector.VectorEnv[Any, Any, Any]) -> None:
        mode = env.metadata.get("autoreset_mode", AutoresetMode.NEXT_STEP)
        mode = AutoresetMode(mode) if isinstance(mode, str) else mode
        if mode == AutoresetMode.NEXT_STEP:
            # gymnasium takes the mode in vector_kwargs for its own vector envs, but refuses
            # vector_kwargs for a vector_entry_point env, which takes it as a plain keyword
            wrapped = env.unwrapped if isinstance(env, gym.vector.VectorWrapper) else env
            if isinstance(wrapped, gym.vector.SyncVectorEnv | gym.vector.AsyncVectorEnv):
                how = "vector_kwargs={'autoreset_mode': AutoresetMode.SAME_STEP}"
            else:
                how = "autoreset_mode=AutoresetMode.SAME_STEP"
            raise InvalidArgumentError(
                "env: the vector env resets finished sub-envs on the NEXT step; SB3 needs them "
                f"reset in the same step: make it with gym.make_vec(..., {how}) (from "
                "gymnasium.vector import AutoresetMode)"
            )
        self.venv = env
        self._mode = mode
        super().__init__(env.num_envs, env.single_observation_space, env.single_action_space)
        self._actions: np.ndarray | None = None
        self.reset_infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]

    # ------------------------------------------------------------------ the VecEnv API
    def reset(self) -> VecEnvObs:
        seeds = self._seeds
        seed = None if all(s is None for s in seeds) else seeds[0]
        if seed is not None and any(s != seed + i for i, s in enumerate(seeds)):
            # VecEnv.seed(s) asks for seed + i in sub-env i, which is what Gymnasium does
            raise InvalidArgumentError("seed: per-sub-env seeds must be seed + i (VecEnv.seed)")
        options = self._options[0] if self._options and self._options[0] else None
        obs, info = self.venv.reset(seed=seed, options=options)
        self.reset_infos = self._split_infos(info, np.ones(self.num_envs, dtype=bool))
        self._reset_seeds()
        self._reset_options()
        return np.ascontiguousarray(obs)  # C order (see step_wait)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise RuntimeError("step_wait called before step_async")
        obs, rewards, terminated, truncated, info = self.venv.step(self._actions)
        self._actions = None
        dones = np.logical_or(terminated, truncated)
        infos = self._split_infos(info, np.ones(self.num_envs, dtype=bool))
        # C order, as SB3's own VecEnvs give it: NumPy reduces (e.g. VecNormalize's running
        # mean) in memory order, so a Fortran-ordered batch (Tracking's) differs in last bits
        obs = np.array(obs, copy=True, order="C")
        if dones.any():
            if self._mode == AutoresetMode.SAME_STEP:
                final = info["final_obs"]
                final_infos = self._split_infos(info.get("final_info", {}), dones)
                for i in np.flatnonzero(dones):
                    infos[i] = {**infos[i], **final_infos[i]}
                    infos[i]["terminal_observation"] = np.asarray(final[i])
            else:  # DISABLED: reset the finished ones now
                for i in np.flatnonzero(dones):
                    infos[i]["terminal_observation"] = np.array(obs[i], copy=True)
                new_obs, reset_info = self.venv.reset(options={"reset_mask": dones})
                obs[dones] = np.asarray(new_obs)[dones]
                resets = self._split_infos(reset_info, dones)
                for i in np.flatnonzero(dones):
                    self.reset_infos[i] = resets[i]
            for i in np.flatnonzero(dones):
                infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
        return obs, np.asarray(rewards, dtype=np.float32), dones, infos

    def close(self) -> None:
        self.venv.close()

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        value = getattr(self.venv, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        setattr(self.venv, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any
    ) -> list[Any]:
        result = getattr(self.venv, method_name)(*method_args, **method_kwargs)
        return [result for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: Any = None) -> list[bool]:
        # a native vector env has no per-env wrapper stack
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None] * self.num_envs

    # ------------------------------------------------------------------ helpers
    def _split_infos(self, info: dict[str, Any], mask: np.ndarray) -> list[dict[str, Any]]:
        """Gymnasium's dict of batched arrays (with ``_key`` masks) -> one dict per sub-env."""
        out: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for key, value in info.items():
            if key.startswith("_") or key in ("final_obs", "final_info"):
                continue
            present = info.get(f"_{key}", np.ones(self.num_envs, dtype=bool))
            if isinstance(value, dict):  # a nested info (e.g. "episode" statistics)
                inner = self._split_infos(value, np.logical_and(present, mask))
                for i in _indices(np.logical_and(present, mask)):
                    out[i][key] = inner[i]
                continue
            for i in _indices(np.logical_and(present, mask)):
                v = value[i]
                out[i][key] = v.copy() if isinstance(v, np.ndarray) else v
        return out


def _indices(mask: np.ndarray) -> Iterable[int]:
    return (int(i) for i in np.flatnonzero(mask))
