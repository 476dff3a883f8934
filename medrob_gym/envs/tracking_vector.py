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
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numpy.typing import ArrayLike, NDArray

from medrob_gym._validation import check_int
from medrob_gym.envs._tracking_core import (
    TrackingParams,
    load_episode_traces,
    make_episode,
    observation,
    reward,
    transition,
    windows,
)
from medrob_gym.errors import InvalidArgumentError
from medrob_gym.signals.breathing import BreathingModel

__all__ = ["TrackingVectorEnv"]


class TrackingVectorEnv(VectorEnv[NDArray[np.float32], NDArray[np.float32], NDArray[np.float64]]):
    """``num_envs`` Tracking-v0 environments batched with NumPy (autoreset: next step).

    Takes the keyword arguments of :class:`~medrob_gym.envs.tracking.TrackingEnv` (except
    ``render_mode``) plus ``num_envs``. Observations ``(num_envs, (history + 1) * axes)``,
    actions ``(num_envs, axes)``; ``info`` holds ``measurement_mm`` ``(num_envs, axes)``,
    ``target_mm``, ``abs_error_mm`` and ``no_prediction_error_mm`` ``(num_envs,)`` (with the
    ``_key`` masks of gymnasium's vector info convention). ``reset(seed=s)`` seeds sub-env
    ``e`` with ``s + e``.

    Autoreset follows gymnasium's ``NEXT_STEP`` mode: the step after an episode ended resets
    that sub-env (its action is ignored, its reward is 0).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}  # noqa: RUF012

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
        breathing: BreathingModel | None = None,
        synthetic_patients: int | None = 64,
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None:
            raise InvalidArgumentError(
                f"render_mode: the vector Tracking env does not render, got {render_mode!r}"
            )
        self.num_envs = check_int(num_envs, "num_envs", minimum=1)
        self.params = p = TrackingParams.pick(locals())
        self.breathing = breathing
        self._traces = load_episode_traces(
            dataset, p, synthetic_patients_n=synthetic_patients, breathing=breathing
        )
        self.sample_rate_hz = float(p.sample_rate_hz)
        self.latency_steps = p.latency_steps
        self.scale_mm = p.scale_mm
        self.render_mode = None
        self.single_action_space = spaces.Box(-1.0, 1.0, (p.axes,), np.float32)
        self.single_observation_space = spaces.Box(-np.inf, np.inf, (p.obs_dim,), np.float32)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        n_env, d = self.num_envs, p.axes
        # per-env episode arrays, padded to a full episode, env-major (env, step, axis): a
        # reset writes contiguous rows; a step reads one column (a strided slice while the
        # envs are in step, which they are unless episodes have different lengths)
        n_max = p.n_steps
        self._target_mm = np.zeros((n_env, n_max + 1, d))  # +1: a finished env is read once more
        self._newest_mm = np.zeros((n_env, n_max + 2, d))
        self._measured_f32 = np.zeros((n_env, p.warmup + n_max + 2, d), dtype=np.float32)
        self._windows = windows(self._measured_f32, p)  # (n_env, ., history + 1, d) view
        self._n = np.zeros(n_env, dtype=np.intp)
        self._i = np.zeros(n_env, dtype=np.intp)
        self._beam = np.zeros((n_env, d))
        self._gap = np.zeros((n_env, d))
        self._autoreset = np.zeros(n_env, dtype=bool)
        self._rows = np.arange(n_env)
        self._mask = np.ones(n_env, dtype=bool)
        self._terminated = np.zeros(n_env, dtype=bool)
        self._in_step = True  # all envs at the same step (see _at)
        self._rngs = [seeding.np_random(None)[0] for _ in range(n_env)]

    def _reset_envs(self, envs: Sequence[int]) -> None:
        """Draw new episodes for ``envs``, each from its own rng, and store them.

        Only the target, the newest measurements and the float32 measurements (for the
        windows) are stored; a step derives the rest with the arithmetic of
        :func:`~medrob_gym.envs._tracking_core.prepare_episode` (so the numbers are the
        single env's, bit for bit).
        """
        p = self.params
        w, h = p.warmup, p.history
        for e in envs:
            target, measured, n = make_episode(p, self._traces, self._rngs[e], self.breathing)
            self._target_mm[e, :n] = target[w : w + n]
            self._newest_mm[e, : n + 1] = measured[h : h + n + 1]
            self._measured_f32[e, : measured.shape[0]] = measured * p.inv_scale
            self._n[e] = n
            self._i[e] = 0
            self._beam[e] = measured[h] * p.inv_scale
            self._gap[e] = 0.0

    def _at(self) -> Any:
        """Index of the current decisions into the ``(env, step, ...)`` buffers: a basic
        ``(slice, step)`` while all envs are at the same step (no gather), else the
        ``(env, step)`` index arrays. Whether they are in step changes only on resets."""
        if self._in_step:
            return slice(None), int(self._i[0])
        return self._rows, self._i

    def _check_in_step(self) -> None:
        i = self._i
        self._in_step = bool((i == i[0]).all())

    def _observe(self) -> tuple[NDArray[np.float32], dict[str, Any]]:
        at = self._at()
        obs = observation(self._windows[at], self._gap, self.params)
        newest = self._newest_mm[at].copy()  # a copy: the buffer is rewritten on resets
        return obs, {"measurement_mm": newest, "_measurement_mm": self._mask}

    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Reset every sub-env (``seed``: an int, seeding sub-env e with ``seed + e``, or a list)."""
        if seed is None:
            seeds: list[int | None] = [None] * self.num_envs
        elif isinstance(seed, int | np.integer):
            seeds = [int(seed) + e for e in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise InvalidArgumentError(
                    f"seed: expected {self.num_envs} seeds, got {len(seeds)}"
                )
        for e, s in enumerate(seeds):
            if s is not None or seed is None:
                self._rngs[e] = seeding.np_random(s)[0]
        self._reset_envs(range(self.num_envs))
        self._in_step = True
        self._autoreset[:] = False
        return self._observe()

    def step(  # type: ignore[override]
        self, actions: ArrayLike
    ) -> tuple[
        NDArray[np.float32],
        NDArray[np.float64],
        NDArray[np.bool_],
        NDArray[np.bool_],
        dict[str, Any],
    ]:
        p = self.params
        i = self._i
        at = self._at()
        nxt = (at[0], at[1] + 1)
        target_mm = self._target_mm[at].copy()
        newest_mm = self._newest_mm[at]
        # the same arithmetic as prepare_episode (bit-identical to the single env)
        beam, gap, error = transition(
            self._beam,
            np.asarray(actions),
            newest_mm * p.inv_scale,
            target_mm * p.inv_scale,
            self._newest_mm[nxt] * p.inv_scale,
            p,
        )
        distance, rew = reward(error, p)
        err = target_mm - newest_mm
        nopred = np.sqrt(np.add.reduce(err * err, axis=-1))
        self._beam = beam
        self._gap = gap
        i += 1
        reset_now = self._autoreset
        if reset_now.any():
            self._reset_envs(np.flatnonzero(reset_now).tolist())
            self._check_in_step()
            rew[reset_now] = 0.0
            distance[reset_now] = 0.0
            nopred[reset_now] = 0.0
        truncated = i >= self._n
        self._autoreset = truncated
        obs, info = self._observe()
        info["target_mm"] = target_mm
        info["_target_mm"] = self._mask
        info["abs_error_mm"] = distance
        info["_abs_error_mm"] = self._mask
        info["no_prediction_error_mm"] = nopred
        info["_no_prediction_error_mm"] = self._mask
        return obs, rew, self._terminated.copy(), truncated, info

    def __setstate__(self, state: dict[str, Any]) -> None:
        # pickling copies numpy views as separate arrays: rebuild the views into the tables
        self.__dict__.update(state)
        self._windows = windows(self._measured_f32, self.params)

    def prediction_to_action(self, pred_mm: ArrayLike) -> NDArray[np.float32]:
        """Actions ``(num_envs, axes)`` that command the predictions ``pred_mm`` (mm)."""
        newest = self._newest_mm[self._rows, self._i]
        rel = (np.asarray(pred_mm, dtype=np.float64) - newest) / self.scale_mm
        return np.clip(rel, -1.0, 1.0).astype(np.float32)

    def action_to_prediction(self, actions: ArrayLike) -> NDArray[np.float64]:
        """The commanded positions (mm) that ``actions`` stand for at the current decisions."""
        newest = self._newest_mm[self._rows, self._i]
        return newest + np.asarray(actions, dtype=np.float64) * self.scale_mm
