"""Native NumPy-batched ``MedRob/Tracking-v0``: ``gym.make_vec(..., vectorization_mode="vector_entry_point")``.

It runs ``num_envs`` tracking episodes in lockstep with the same physics as
:class:`~medrob_gym.envs.tracking.TrackingEnv` (the one pure
:func:`~medrob_gym.envs._tracking_core.transition`), the same episode generator and the same
observation function, so sub-env ``e`` reset with ``seed + e`` produces exactly the numbers of a
single ``TrackingEnv`` reset with ``seed + e`` (tested step by step, autoreset included).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numpy.typing import ArrayLike

from medrob_gym._validation import checked_keywords
from medrob_gym.envs._checks import check_action, check_buffer, check_reset_options
from medrob_gym.envs._tracking_core import (
    TrackingParams,
    load_episode_traces,
    longest_episode,
    make_episode,
    measurement_age_steps,
    observation,
    reward,
    transition,
)
from medrob_gym.envs._vector import (
    SubEnvSeeds,
    check_autoreset_mode,
    check_reset_first,
    check_vector_args,
    episode_limit,
    new_rngs,
    reseed,
)
from medrob_gym.signals.breathing import BreathingModel, BreathingPrior
from medrob_gym.signals.splits import episode_rng
from medrob_gym.typing import BoolArray, Float32Array, FloatArray

__all__ = ["MAX_NUM_ENVS", "TrackingVectorEnv"]

#: the most sub-envs one vector env runs
MAX_NUM_ENVS = 65536


# np_random_seed is a tuple (SubEnvSeeds), as SyncVectorEnv's, not VectorEnv's int
class TrackingVectorEnv(SubEnvSeeds, VectorEnv[Float32Array, Float32Array, FloatArray]):  # type: ignore[misc]
    """``num_envs`` Tracking-v0 (or, ``causal=True``, Tracking-v1) environments batched with
    NumPy (autoreset: next step).

    Takes the keyword arguments of :class:`~medrob_gym.envs.tracking.TrackingEnv` (except
    ``render_mode``), with the same limits, plus ``num_envs`` (1-65536, and at most 1 GiB of
    episode buffers: about 36 bytes per sample, sub-env and axis, 56 kB per sub-env at the
    defaults) and ``max_episode_steps`` (None: the sub-envs' own episode length; N: every
    episode is truncated after at most N steps, as ``gym.make``'s TimeLimit does for the
    single env; ``gym.make_vec(..., max_episode_steps=N)`` passes it).
    Observations ``(num_envs, (history + 1) * axes)``, actions ``(num_envs, axes)``;
    ``info`` holds ``measurement_mm`` ``(num_envs, axes)``, ``target_mm``, ``abs_error_mm``
    and ``no_prediction_error_mm`` ``(num_envs,)``, with ``causal=True`` also
    ``measurement_age_ms`` ``(num_envs,)`` and the observation's age entry (with the ``_key`` masks of gymnasium's
    vector info convention); every array returned (info, masks, rewards, flags) is the
    caller's own. ``reset(seed=s)`` seeds sub-env ``e`` with ``s + e``.

    ``step`` takes exactly ``(num_envs, axes)`` finite numbers: another shape or type, or a
    NaN or ±inf anywhere (also in the action of a sub-env that autoresets), raises
    :class:`~medrob_gym.errors.InvalidArgumentError` before anything changes; a ``step``
    before the first ``reset`` raises ``RuntimeError``, as the single env does. ``reset``
    takes no options (None or {}; anything else raises InvalidArgumentError).

    ``autoreset_mode`` (gymnasium's :class:`~gymnasium.vector.AutoresetMode`, or its value as
    a string): ``NEXT_STEP`` (the default) resets a sub-env in the step after its episode
    ended (that step's action is ignored, its reward is 0); ``SAME_STEP`` (what SB3 and
    ``medrob train`` need) resets it in the step that ended it, which returns the new
    episode's first observation and puts the last one and its step info in
    ``info["final_obs"]`` / ``info["final_info"]`` -- in both modes exactly as gymnasium's
    ``SyncVectorEnv`` of single envs in that mode (tested).

    The observation array is normally Fortran-ordered (a transposed view of one
    sample-major block, like the arrays CartPole's vector env returns): same values and
    shape; use ``np.ascontiguousarray`` if you need C order. Memory: about 56 kB per sub-env
    at the defaults (each episode is stored env-major for resets, sample-major for steps and
    as float32 for the observations).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}  # noqa: RUF012

    @checked_keywords
    def __init__(
        self,
        num_envs: int = 1,
        dataset: str | Path | Sequence[str | Path] = "synthetic",
        axes: int = 1,
        latency_ms: float = 115.0,
        sample_rate_hz: float = 26.0,
        noise_mm: float = 0.2,
        history: int = 16,
        max_speed_mm_s: float | None = 200.0,
        action_scale_mm: float | None = None,
        max_error_mm: float = 50.0,
        episode_s: float = 60.0,
        breathing: BreathingModel | BreathingPrior | str | None = None,
        synthetic_patients: int | None = 64,
        synthetic_rate_hz: float | None = None,
        render_mode: str | None = None,
        max_episode_steps: int | None = None,
        causal: bool = False,
        split: str | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
    ) -> None:
        self.num_envs = check_vector_args("Tracking", num_envs, MAX_NUM_ENVS, render_mode)
        self.autoreset_mode = check_autoreset_mode(autoreset_mode)
        self.params = p = TrackingParams.pick(locals())
        #: episodes are truncated after this many steps (a full episode, or max_episode_steps)
        self.max_episode_steps: int = episode_limit(max_episode_steps, p.n_steps)
        self.breathing = breathing
        self._traces = load_episode_traces(
            dataset,
            p,
            synthetic_patients_n=synthetic_patients,
            breathing=breathing,
            split=split,
            synthetic_rate_hz=synthetic_rate_hz,
        )
        self.split = split
        t_max = p.warmup + longest_episode(p, self._traces) + 2
        check_buffer(
            36.0 * self.num_envs * t_max * p.axes,
            "num_envs",
            f"{self.num_envs} sub-envs with episodes of {t_max} samples",
            "lower num_envs, episode_s or sample_rate_hz",
        )
        self.sample_rate_hz = float(p.sample_rate_hz)
        self.latency_steps = p.latency_steps
        self.scale_mm = p.scale_mm
        self.render_mode = None
        self.metadata = {
            **self.metadata,
            "render_fps": max(1, round(self.sample_rate_hz)),
            "autoreset_mode": self.autoreset_mode,
        }
        self.single_action_space = spaces.Box(-1.0, 1.0, (p.axes,), np.float32)
        self.single_observation_space = spaces.Box(-np.inf, np.inf, (p.obs_dim,), np.float32)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        n_env, d = self.num_envs, p.axes
        # Storage is laid out for the step, the hot path (resets are ~1/1560 of the steps):
        # sample-major, so that one decision of all envs is a contiguous block (a reset then
        # costs one transposing copy; per step, strided reads across 1024 env rows would
        # each miss the cache).
        # * ``_tm`` (sample, 2, env, axes): ``[k, 0, e]`` is measurement ``k`` of env ``e``
        #   (mm), ``[k, 1, e]`` the target ``latency_steps`` samples later, so decision ``i``
        #   finds its newest measurement, its target and the next decision's newest
        #   measurement in the rows ``history + i`` and ``+ 1``;
        # * ``_m32`` (sample, axes, env): the measurements in action units as float32 (the
        #   observation's precision, as in the single env): the windows of all envs are the
        #   block ``_m32[i : i + history + 1]``. The observation handed out is a transposed
        #   view of one subtraction on it (shape (num_envs, obs_dim), Fortran-ordered, as
        #   CartPole's vector env returns);
        # * ``_ep`` (env, sample, 2, axes): ``_tm`` env-major, where a reset writes each new
        #   episode contiguously before the transposing copy into ``_tm``.
        # Sub-env e uses ``warmup + n + 1`` samples (``make_episode``); one more row lets a
        # finished env be read once more (that step is discarded by the autoreset).
        self._ep = np.zeros((n_env, t_max, 2, d))
        self._tm = np.zeros((t_max, 2, n_env, d))
        self._m32 = np.zeros((t_max, d, n_env), dtype=np.float32)
        # causal: the age (env sample periods) of measurement k of env e, sample-major as _tm
        # (``_age``) and env-major for resets (``_age_ep``)
        self._age_ep = np.zeros((n_env, t_max))
        self._age = np.zeros((t_max, n_env))
        self._n = np.zeros(n_env, dtype=np.intp)
        self._i = np.zeros(n_env, dtype=np.intp)
        self._beam = np.zeros((n_env, d))
        self._gap = np.zeros((n_env, d))
        self._autoreset = np.zeros(n_env, dtype=bool)
        self._rows = np.arange(n_env)
        self._act_shape = (n_env, d)
        self._in_step = True  # all envs at the same step (see _decision_rows)
        self._pair = np.arange(2)[:, None]  # a decision's rows (now, next), out of step
        self._win = np.arange(p.history + 1)[:, None]  # window rows, out of step
        self._rngs, self._seeds = new_rngs(n_env)
        # the seed of each sub-env's next episode (a seeded reset), else None (drawn; see
        # medrob_gym.signals.splits.episode_rng), as the single env's reset(seed=...)
        self._pending_seeds: list[int | None] = [None] * n_env
        self._ready = False  # reset() was called (step() refuses to run before it)

    def _reset_envs(self, envs: Sequence[int]) -> None:
        """Draw new episodes for ``envs``, each from its own rng, and store them.

        Only the measurements and the targets are stored (per env); the sample-major
        copies, the float32 observation copy and the start state are derived for all
        ``envs`` at once, with the arithmetic of
        :func:`~medrob_gym.envs._tracking_core.prepare_episode` (so the numbers are the
        single env's, bit for bit).
        """
        p = self.params
        lat, h, ep = p.latency_steps, p.history, self._ep
        for e in envs:
            draws = episode_rng(self.split, self._pending_seeds[e], self._rngs[e])
            self._pending_seeds[e] = None
            target, measured, n, hold_age = make_episode(p, self._traces, draws, self.breathing)
            t = measured.shape[0]
            ep[e, :t, 0] = measured
            ep[e, : t - lat, 1] = target[lat:]
            if p.causal:
                self._age_ep[e, :t] = measurement_age_steps(hold_age, p)
            self._n[e] = min(n, self.max_episode_steps)
        tm, inv = self._tm, p.inv_scale
        if len(envs) == self.num_envs:  # all of them (the usual case): no index arrays
            np.copyto(tm, ep.transpose(1, 2, 0, 3))
            if p.causal:
                np.copyto(self._age, self._age_ep.T)
            np.multiply(tm[:, 0].transpose(0, 2, 1), inv, out=self._m32)
            self._i[:] = 0
            np.multiply(tm[h, 0], inv, out=self._beam)
            self._gap[:] = 0.0
            return
        idx = np.asarray(envs, dtype=np.intp)
        tm[:, :, idx] = ep[idx].transpose(1, 2, 0, 3)
        if p.causal:
            self._age[:, idx] = self._age_ep[idx].T
        self._m32[:, :, idx] = (tm[:, 0, idx] * inv).transpose(0, 2, 1)
        self._i[idx] = 0
        self._beam[idx] = tm[h, 0, idx] * inv
        self._gap[idx] = 0.0

    def _decision_rows(self) -> FloatArray:
        """``(2, 2, num_envs, axes)``: the rows ``history + i`` and ``+ 1`` of ``_tm`` at every
        env's decision ``i``: a view while all envs are at the same step, else a gather
        (whether they are in step changes only on resets)."""
        row = self.params.history + self._i
        if self._in_step:
            k = int(row[0])
            return self._tm[k : k + 2]
        return self._tm[row + self._pair, :, self._rows].transpose(0, 2, 1, 3)

    def _observation(self) -> Float32Array:
        """The observations ``(num_envs, obs_dim)`` by :func:`observation` (the single env's).

        It is handed the windows as an ``(env, history + 1, axes)`` *view* of the
        sample-major block; NumPy lays its result out like its input (env fastest), so the
        reshape to ``(num_envs, obs_dim)`` is free and the result Fortran-ordered.
        """
        p = self.params
        if self._in_step:
            k = int(self._i[0])
            win = self._m32[k : k + p.history + 1].transpose(2, 0, 1)  # a contiguous block
        else:  # gather (history + 1, env, axes)
            win = self._m32[self._i + self._win, :, self._rows].transpose(1, 0, 2)
        return observation(win, self._gap, p, self._age_now() if p.causal else None)

    def _age_now(self) -> FloatArray:
        """The age (env sample periods) of every env's newest measurement, ``(num_envs,)``."""
        return self._age[self.params.history + self._i, self._rows]

    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[Float32Array, dict[str, Any]]:
        """Reset every sub-env (``seed``: an int, seeding sub-env e with ``seed + e``, or a list).

        ``options`` (but None) are refused: the ``trace`` option of the single env picks one
        trace for one episode, which has no meaning for a batch of autoresetting sub-envs.
        """
        check_reset_options(
            options,
            "TrackingVectorEnv",
            hint="use the single env's reset(options={'trace': k}) to play one chosen trace",
        )
        # a seeded sub-env restarts its generator; an unseeded one goes on (as a single env)
        seeds = reseed(self._rngs, seed, self._seeds)
        self._pending_seeds = list(seeds)
        self._reset_envs(range(self.num_envs))
        self._in_step = True
        self._autoreset[:] = False
        self._ready = True
        info = {
            "measurement_mm": self._tm[self.params.history, 0].copy(),
            "_measurement_mm": np.ones(self.num_envs, dtype=bool),
        }
        if self.params.causal:
            info["measurement_age_ms"] = self._age_now() * (1e3 * self.params.dt_s)
            info["_measurement_age_ms"] = np.ones(self.num_envs, dtype=bool)
        return self._observation(), info

    def step(  # type: ignore[override]
        self, actions: ArrayLike
    ) -> tuple[
        Float32Array,
        FloatArray,
        BoolArray,
        BoolArray,
        dict[str, Any],
    ]:
        actions = check_action(actions, self._act_shape, "actions")  # before anything changes
        check_reset_first(self._ready, self)
        p = self.params
        # [0]: this decision, [1]: the next one; [:, 0]: newest measurement, [:, 1]: target
        mm = self._decision_rows()
        u = mm * p.inv_scale  # the same in action units (as prepare_episode)
        beam, gap, error = transition(self._beam, actions, u[0, 0], u[0, 1], u[1, 0], p)
        distance, rew = reward(error, p)
        err = mm[0, 1] - mm[0, 0]  # the error of holding the newest measurement
        nopred = np.sqrt(np.add.reduce(np.multiply(err, err, out=err), axis=-1))
        # copies: rows of _tm are rewritten by resets
        target_mm = mm[0, 1].copy()
        newest_mm = mm[1, 0].copy()  # the next decision's newest measurement
        self._beam = beam
        self._gap = gap
        self._i += 1
        reset_now = self._autoreset  # (NEXT_STEP; always False in SAME_STEP)
        if reset_now.any():
            envs = np.flatnonzero(reset_now)
            self._reset_envs(envs.tolist())
            self._in_step = bool((self._i == self._i[0]).all())
            rew[reset_now] = 0.0
            distance[reset_now] = 0.0
            nopred[reset_now] = 0.0
            newest_mm[envs] = self._tm[p.history, 0, envs]  # the new episodes' first
        truncated = self._i >= self._n
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            self._autoreset = truncated.copy()  # the caller owns the returned flags
        # every array the caller's own; one mask per key (as gymnasium's vector info): the
        # rows of one new block, so writing into one changes no other
        mask = np.ones((4, self.num_envs), dtype=bool)
        info = {
            "measurement_mm": newest_mm,
            "_measurement_mm": mask[0],
            "target_mm": target_mm,
            "_target_mm": mask[1],
            "abs_error_mm": distance,
            "_abs_error_mm": mask[2],
            "no_prediction_error_mm": nopred,
            "_no_prediction_error_mm": mask[3],
        }
        if p.causal:  # after the resets: the next decision's newest measurement
            info["measurement_age_ms"] = self._age_now() * (1e3 * p.dt_s)
            info["_measurement_age_ms"] = np.ones(self.num_envs, dtype=bool)
        terminated = np.zeros(self.num_envs, dtype=bool)
        obs = self._observation()
        if self.autoreset_mode == AutoresetMode.SAME_STEP and truncated.any():
            obs = self._reset_same_step(truncated, obs, info)
        return obs, rew, terminated, truncated, info

    def _reset_same_step(
        self, ended: BoolArray, obs: Float32Array, info: dict[str, Any]
    ) -> Float32Array:
        """SAME_STEP: reset the ``ended`` sub-envs now; ``info`` gets their last observation
        and step info (``final_obs`` / ``final_info``) and their reset info in place of the
        step's, as gymnasium's ``SyncVectorEnv`` builds it; returns the observations."""
        envs = np.flatnonzero(ended)
        final_obs = np.full(self.num_envs, None, dtype=object)
        for e in envs.tolist():
            final_obs[e] = obs[e].copy()
        final_info: dict[str, Any] = {}
        for key in [k for k in info if not k.startswith("_")]:
            final_info[key] = np.zeros_like(info[key])
            final_info[key][envs] = info[key][envs]
            final_info[f"_{key}"] = ended.copy()
        self._reset_envs(envs.tolist())
        self._in_step = bool((self._i == self._i[0]).all())
        p = self.params
        info["measurement_mm"][envs] = self._tm[p.history, 0, envs]  # the reset info's keys
        if p.causal:
            info["measurement_age_ms"][envs] = self._age_now()[envs] * (1e3 * p.dt_s)
        for key in ("target_mm", "abs_error_mm", "no_prediction_error_mm"):  # step keys only
            info[key][envs] = 0.0  # (SyncVectorEnv leaves a 0 where a sub-env has no key)
            info[f"_{key}"][envs] = False
            if not info[f"_{key}"].any():
                del info[key], info[f"_{key}"]
        info.update(final_obs=final_obs, _final_obs=ended.copy(), final_info=final_info)
        info["_final_info"] = ended.copy()
        return self._observation()

    def __getstate__(self) -> dict[str, Any]:
        # _ep is scratch space of _reset_envs (rewritten before it is read): not pickled
        state = self.__dict__.copy()
        state["_ep"] = None
        state["_age_ep"] = None
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._ep = np.zeros((self.num_envs, *self._tm.shape[:2], self.params.axes))
        self._age_ep = np.zeros((self.num_envs, self._tm.shape[0]))

    def prediction_to_action(self, pred_mm: ArrayLike) -> Float32Array:
        """Actions ``(num_envs, axes)`` that command the predictions ``pred_mm`` (mm,
        ``(num_envs, axes)`` finite numbers), clipped to the action box."""
        pred = check_action(pred_mm, self._act_shape, "pred_mm")
        rel = (pred - self._newest()) / self.scale_mm
        return np.clip(rel, -1.0, 1.0).astype(np.float32)

    def action_to_prediction(self, actions: ArrayLike) -> FloatArray:
        """The commanded positions (mm) that ``actions`` stand for at the current decisions."""
        a = check_action(actions, self._act_shape, "actions")
        return self._newest() + np.asarray(a, dtype=np.float64) * self.scale_mm

    def _newest(self) -> FloatArray:
        """The newest measurement (mm) of every env's current decision, ``(num_envs, axes)``."""
        return self._tm[self.params.history + self._i, 0, self._rows]
