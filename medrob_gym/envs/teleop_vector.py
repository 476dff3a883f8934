"""Native NumPy-batched ``MedRob/Teleop-v0``/``-v1``: ``gym.make_vec(..., vectorization_mode="vector_entry_point")``.

``num_envs`` Teleop episodes run in lockstep with the per-step logic of
:class:`~medrob_gym.envs.teleop.TeleopEnv` (the pure functions of
:mod:`medrob_gym.teleop.transition`: clip, IK + PD + gravity compensation, reward with its
tremor term, observation), the same master, channel and episode buffers
(:class:`~medrob_gym.envs.teleop.MasterFeed`), and the physics of the analytic
:class:`~medrob_gym.models.dynamics.PlanarArm` batched over the sub-envs
(:func:`~medrob_gym.teleop.transition.implicitfast_step`, MuJoCo's ``implicitfast``
integrator). Sub-env ``e`` reset with seed ``s + e`` equals a single env reset with ``s + e``
to ~1e-9 (the physics is MuJoCo's to ~1e-13, ``numpy.arctan2`` and ``math.atan2`` may differ
in the last bit; tested step by step, autoreset included, against gymnasium's
``SyncVectorEnv`` of single envs).
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numpy.typing import ArrayLike

from medrob_gym.envs._checks import check_action, check_buffer, check_count, check_reset_options
from medrob_gym.envs._vector import (
    SubEnvSeeds,
    check_autoreset_mode,
    check_reset_first,
    check_vector_args,
    new_rngs,
    sub_env_seeds,
)
from medrob_gym.envs.teleop import MasterFeed, TeleopEnv
from medrob_gym.signals.splits import episode_rng
from medrob_gym.teleop.controller import VECTOR
from medrob_gym.teleop.transition import (
    clip_action,
    command,
    implicitfast_step,
    live_observation,
    outcome,
    tip_position_mm,
)
from medrob_gym.typing import BoolArray, Float32Array, FloatArray

__all__ = ["MAX_NUM_ENVS", "TeleopVectorEnv"]

#: the most sub-envs one vector env runs (and at most 1 GiB of episode buffers)
MAX_NUM_ENVS = 4096

#: the keys of a reset info (a sub-env that autoresets reports these, of its new episode)
_RESET_KEYS = ("master_mm", "master_age_ms", "tip_mm", "intended_mm")


# np_random_seed is a tuple (SubEnvSeeds), as SyncVectorEnv's, not VectorEnv's int
class TeleopVectorEnv(SubEnvSeeds, VectorEnv[Float32Array, Float32Array, FloatArray]):  # type: ignore[misc]
    """``num_envs`` Teleop environments batched with NumPy (autoreset: same step).

    Takes the keyword arguments of :class:`~medrob_gym.envs.teleop.TeleopEnv` (except
    ``render_mode``, ``width``, ``height`` and MujocoEnv's), with the same limits and checks,
    plus ``num_envs`` (1-4096, and at most 1 GiB of episode buffers: about 300 kB per sub-env
    at the defaults, the whole episode of master, channel and observation features is drawn
    at its reset) and ``max_episode_steps`` (the episode length: 2000 by the registration,
    as the single env's TimeLimit, also for None; ``gym.make_vec(..., max_episode_steps=N)``
    passes it).
    Observations ``(num_envs, obs_dim)``, actions ``(num_envs, action_dim)``, ``info`` the
    single env's keys as ``(num_envs, ...)`` arrays with gymnasium's ``_key`` masks; every
    array returned is the caller's own. ``reset(seed=s)`` seeds sub-env e with ``s + e``.

    ``step`` takes exactly ``(num_envs, action_dim)`` finite numbers: another shape or type,
    or a NaN or ±inf anywhere, raises :class:`~medrob_gym.errors.InvalidArgumentError`
    before anything changes; a ``step`` before the first ``reset`` raises ``RuntimeError``,
    as the single env does. ``reset`` takes no options (None or ``{}``; anything else raises
    InvalidArgumentError).

    Autoreset follows ``autoreset_mode`` (gymnasium's :class:`~gymnasium.vector.AutoresetMode`,
    or its value), as ``SyncVectorEnv(..., autoreset_mode=...)`` of single envs does. The
    sub-envs start together and their episodes have one length, so they end together.

    * ``SAME_STEP`` (the default; what the SB3 adapter expects): a sub-env whose episode ended
      is reset in the same step; the returned observation is its new episode's first,
      ``info["final_obs"]`` / ``info["final_info"]`` hold the last observation and step info
      of the ended episode, and its entries of the other info keys are those of the reset
      (keys only a step reports are masked out for it).
    * ``NEXT_STEP`` (gymnasium's default; its vector observation wrappers, such as
      ``NormalizeObservation``, need it): the step returns the last observations; the next
      ``step`` ignores its actions and resets the sub-envs (reward 0, no end flags, the reset
      infos).

    No ``episode_metrics`` (use the single env for physical metrics).
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}  # noqa: RUF012

    def __init__(
        self,
        num_envs: int = 1,
        max_episode_steps: int | None = 2000,
        render_mode: str | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.SAME_STEP,
        **kwargs: Any,
    ) -> None:
        self.num_envs = check_vector_args("Teleop", num_envs, MAX_NUM_ENVS, render_mode)
        self.autoreset_mode = check_autoreset_mode(autoreset_mode)
        # None: the registration's 2000, as gym.make(..., max_episode_steps=None) of the single env
        limit = 2000 if max_episode_steps is None else max_episode_steps
        self.max_episode_steps = check_count(limit, "max_episode_steps", 1, 10**6)
        # the single env checks every argument and derives every constant (one template)
        self._template = env = TeleopEnv(**kwargs)
        self.params = env.params
        self.arm = env.arm
        self.sample_rate_hz = env.sample_rate_hz
        self.latency_steps = env.latency_steps
        self.action_scale_mm = env.action_scale_mm
        self.split = env.split
        self._dt_sub = float(env.model.opt.timestep)
        self._frame_skip = int(env.frame_skip)
        self._warmup = env._warmup
        t = env._warmup + self.max_episode_steps + 2  # samples an episode reads
        self._t = t
        h2 = 2 * env.history
        self._h2 = h2
        check_buffer(
            (4 * 8 + 3 * 8 + 4 * (h2 + 1)) * float(t) * self.num_envs,
            "num_envs",
            f"{self.num_envs} sub-envs with episodes of {t} samples",
            "lower num_envs or max_episode_steps",
        )
        self.render_mode = None
        self.metadata = {
            **self.metadata,
            "render_fps": env.metadata["render_fps"],
            "autoreset_mode": self.autoreset_mode,
        }
        self.single_action_space = copy.deepcopy(env.action_space)
        self.single_observation_space = copy.deepcopy(env.observation_space)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        n = self.num_envs
        self._act_shape = (n, *self._act_dims(env))
        links = env.links
        # the episodes, env-major: received and intended (mm), features of the observation,
        # and the error split (age ms, lag mm, tremor mm) of every sample
        self._recv = np.zeros((n, t, 2))
        self._intended = np.zeros((n, t, 2))
        self._feat = np.zeros((n, t, h2 + 1), dtype=np.float32)
        self._split = np.zeros((n, t, 3))
        self._q = np.zeros((n, links))
        self._qd = np.zeros((n, links))
        #: the joint angles MuJoCo's positions belong to (see implicitfast_step)
        self._q_kin = np.zeros((n, links))
        self._q_d = np.zeros((links, n))  # the controllers' previous joint setpoints
        self._band = np.zeros((self.params.band_state_size, n))
        self._k = np.zeros(n, dtype=np.intp)
        self._steps = np.zeros(n, dtype=np.intp)
        self._rows = np.arange(n)
        self._in_step = True  # every sub-env at the same sample (see _at)
        self._feeds = [MasterFeed.like(env) for _ in range(n)]
        self._rngs, self._seeds = new_rngs(n)
        self._ready = False  # reset() was called (step() refuses to run before it)
        self._autoreset = False  # NEXT_STEP: the episodes ended, the next step resets them

    @staticmethod
    def _act_dims(env: TeleopEnv) -> tuple[int, ...]:
        shape = env.action_space.shape
        assert shape is not None
        return tuple(shape)

    # -- resets -------------------------------------------------------------------------------
    def _reset_env(self, e: int, seed: int | None) -> None:
        """A new episode for sub-env ``e`` (the draws of ``TeleopEnv.reset_model``)."""
        if seed is not None:
            self._rngs[e] = seeding.np_random(seed)[0]
            self._seeds[e] = int(seed)
        draws = episode_rng(self.split, seed, self._rngs[e])
        feed = self._feeds[e]
        feed.start(draws, self._t)
        t = self._t
        self._recv[e] = feed._received[:t]
        self._intended[e] = feed._intended[:t]
        self._feat[e] = feed._feat[:t]
        self._split[e] = np.concatenate(feed._split_blocks)[:t]
        q0 = self._template.controller.inverse_kinematics(feed._received[self._warmup] * 1e-3)
        feed._reset_buffers()  # copied: the feed's own arrays are freed (half the memory)
        self._q[e] = q0
        self._q_kin[e] = q0
        self._qd[e] = 0.0
        self._q_d[:, e] = q0
        self._band[:, e] = 0.0
        self._k[e] = self._warmup
        self._steps[e] = 0
        self._in_step = False  # (the callers that reset every sub-env set it again)

    def _reset_info(self, envs: Any) -> dict[str, Any]:
        k = self._k[envs]
        tx, tz = tip_position_mm(self.arm, list(self._q_kin[envs].T))
        return {
            "master_mm": self._recv[envs, k],
            "master_age_ms": self._split[envs, k, 0],
            "tip_mm": np.stack((tx, tz), axis=-1),
            "intended_mm": self._intended[envs, k],
        }

    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[Float32Array, dict[str, Any]]:
        """Reset every sub-env (``seed``: an int, seeding sub-env e with ``seed + e``, or a list)."""
        check_reset_options(options, "TeleopVectorEnv")  # before anything changes
        self._ready = True
        return self._new_episodes(sub_env_seeds(seed, self.num_envs))

    def _new_episodes(self, seeds: Sequence[int | None]) -> tuple[Float32Array, dict[str, Any]]:
        """Reset every sub-env (``seeds[e]``, None: its generator goes on); the first
        observations and the reset info."""
        for e, s in enumerate(seeds):
            self._reset_env(e, s)
        self._in_step = True
        self._autoreset = False
        info = self._reset_info(self._rows)
        for key in _RESET_KEYS:
            info[f"_{key}"] = np.ones(self.num_envs, dtype=bool)
        return self._observation(self._rows), info

    # -- step -----------------------------------------------------------------------------------
    def _at(self, buffer: Any, envs: Any, k: Any) -> Any:
        """``buffer[envs, k]``: a view while every sub-env is at the same sample (the usual
        case; it changes only on resets), else a gather."""
        if self._in_step and envs is self._rows:
            return buffer[:, int(k[0])]
        return buffer[envs, k]

    def _observation(self, envs: Any) -> Float32Array:
        k = self._k[envs]
        m = self._at(self._recv, envs, k)
        q, qd = self._q[envs], self._qd[envs]
        tx, tz = tip_position_mm(self.arm, list(self._q_kin[envs].T))
        live = live_observation(
            self.params, VECTOR, list(q.T), list(qd.T), (tx, tz), (m[:, 0], m[:, 1])
        )
        f = self._at(self._feat, envs, k)
        obs = np.empty((len(k), f.shape[1] + len(live)), dtype=np.float32)
        h2 = self._h2
        obs[:, :h2] = f[:, :h2]
        obs[:, h2:-1] = np.stack(live, axis=1)
        obs[:, -1] = f[:, -1]
        return obs

    def step(  # type: ignore[override]
        self, actions: ArrayLike
    ) -> tuple[Float32Array, FloatArray, BoolArray, BoolArray, dict[str, Any]]:
        actions = check_action(actions, self._act_shape, "actions")  # before anything changes
        check_reset_first(self._ready, self)
        if self._autoreset:  # NEXT_STEP: the step after the episodes' end resets them all
            obs, reset_info = self._new_episodes([None] * self.num_envs)
            flags = np.zeros(self.num_envs, dtype=bool)
            return obs, np.zeros(self.num_envs), flags, flags.copy(), reset_info
        p = self.params
        rows, k = self._rows, self._k
        act = clip_action(VECTOR, list(np.asarray(actions, dtype=np.float64).T))
        m = self._at(self._recv, rows, k)
        tau, q_d = command(
            p, VECTOR, list(self._q_d), act, (m[:, 0], m[:, 1]), list(self._q.T), list(self._qd.T)
        )
        self._q_d = np.array(q_d, dtype=np.float64).reshape(self._q_d.shape)
        self._q, self._qd, q_kin = implicitfast_step(
            self.arm, self._q, self._qd, np.stack(tau, axis=1), self._dt_sub, self._frame_skip
        )
        self._q_kin = q_kin
        self._k = k = k + 1
        self._steps += 1
        tx, tz = tip_position_mm(self.arm, list(q_kin.T))
        intended = self._at(self._intended, rows, k).copy()
        band = list(self._band)
        reward, t = outcome(p, VECTOR, act, (tx, tz), (intended[:, 0], intended[:, 1]), band)
        self._band = np.array(band)
        split = self._at(self._split, rows, k)
        n = self.num_envs
        info: dict[str, Any] = {
            "master_mm": self._at(self._recv, rows, k).copy(),
            "master_age_ms": split[:, 0].copy(),
            "tip_mm": np.stack((tx, tz), axis=-1),
            "intended_mm": intended,
            "error_mm": np.stack((t["ex"], t["ez"]), axis=-1),
            "tracking_error_mm": np.asarray(t["tracking_error_mm"], dtype=np.float64),
            "lag_error_mm": split[:, 1].copy(),
            "tremor_error_mm": split[:, 2].copy(),
            "tremor_tip_mm": np.asarray(t["tremor_tip_mm"], dtype=np.float64),
            "reward_tracking": np.broadcast_to(t["reward_tracking"], (n,)).astype(np.float64),
            "reward_ctrl": np.broadcast_to(t["reward_ctrl"], (n,)).astype(np.float64),
            "reward_tremor": np.broadcast_to(t["reward_tremor"], (n,)).astype(np.float64),
        }
        obs = self._observation(rows)
        reward = np.broadcast_to(reward, (n,)).astype(np.float64)
        terminated = np.zeros(n, dtype=bool)
        truncated = self._steps >= self.max_episode_steps
        masks = {f"_{key}": np.ones(n, dtype=bool) for key in info}
        if truncated.any() and self.autoreset_mode == AutoresetMode.NEXT_STEP:
            # the sub-envs end together (one start, one length; only the private _reset_env
            # restarts one alone, which NEXT_STEP does not support)
            if not truncated.all():
                raise RuntimeError("TeleopVectorEnv: NEXT_STEP needs the sub-envs in step")
            self._autoreset = True
        elif truncated.any():
            ended = np.flatnonzero(truncated)
            final_obs = np.full(n, None, dtype=object)
            final_info: dict[str, Any] = {}
            for key, value in info.items():
                final_info[key] = np.zeros_like(value)
                final_info[key][ended] = value[ended]
                final_info[f"_{key}"] = truncated.copy()
            for e in ended.tolist():
                final_obs[e] = obs[e].copy()
                self._reset_env(e, None)
            self._in_step = bool((self._k == self._k[0]).all())
            obs[ended] = self._observation(ended)
            fresh = self._reset_info(ended)
            for key, value in info.items():
                if key in fresh:
                    value[ended] = fresh[key]
                else:  # a step's key: not in a reset info (SyncVectorEnv leaves a 0 there)
                    value[ended] = 0
                    masks[f"_{key}"][ended] = False
            for key in [k for k in info if not masks[f"_{k}"].any()]:
                del info[key], masks[f"_{key}"]
            info.update(final_obs=final_obs, _final_obs=truncated.copy(), final_info=final_info)
            info["_final_info"] = truncated.copy()
        info.update(masks)
        return obs, reward, terminated, truncated, info
