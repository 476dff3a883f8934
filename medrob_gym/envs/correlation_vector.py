"""Native NumPy-batched ``MedRob/Correlation-v0``: ``gym.make_vec(..., vectorization_mode="vector_entry_point")``.

It runs ``num_envs`` Correlation episodes in lockstep with the single env's episode generator
(:func:`~medrob_gym.envs.correlation.draw_episode`, one call per sub-env and episode, from that
sub-env's own generator) and the single env's physics (the one pure
:func:`~medrob_gym.envs._tracking_core.transition` and :func:`~medrob_gym.envs._tracking_core.reward`),
so sub-env ``e`` reset with ``seed + e`` produces exactly the numbers of a single
``CorrelationEnv`` reset with ``seed + e``, and the vector env equals gymnasium's
``SyncVectorEnv`` of single envs in ``SAME_STEP`` autoreset mode (tested step by step over
episode boundaries, infos included). One exception: with ``axes=3`` the Euclidean error (the
reward, ``abs_error_mm``) is summed by NumPy here and by BLAS's dot in the single env, so the
two agree to about one ulp, not bit for bit.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numpy.typing import ArrayLike

from medrob_gym.envs._checks import check_action, check_buffer, check_reset_options
from medrob_gym.envs._tracking_core import reward, transition
from medrob_gym.envs._vector import (
    SubEnvSeeds,
    check_autoreset_mode,
    check_reset_first,
    check_vector_args,
    episode_limit,
    new_rngs,
    reseed,
)
from medrob_gym.envs.correlation import CorrelationEnv, draw_episode
from medrob_gym.envs.task import offset_action
from medrob_gym.signals.splits import episode_rng
from medrob_gym.typing import BoolArray, Float32Array, FloatArray

__all__ = ["MAX_NUM_ENVS", "CorrelationVectorEnv"]

#: the most sub-envs one vector env runs (and at most 1 GiB of episode tables)
MAX_NUM_ENVS = 4096

#: info keys of every decision (the newest surrogate and X-ray), of a step, of a reset
_XRAY_KEYS = ("surrogate_mm", "xray_new", "xray_mm", "xray_surrogate_mm", "xray_age_s")
_STEP_KEYS = ("target_mm", "abs_error_mm", "no_prediction_error_mm")
_RESET_KEYS = ("xray_history_mm", "xray_history_surrogate_mm", "reference_mm")


# np_random_seed is a tuple (SubEnvSeeds), as SyncVectorEnv's, not VectorEnv's int
class CorrelationVectorEnv(SubEnvSeeds, VectorEnv[Float32Array, Float32Array, FloatArray]):  # type: ignore[misc]
    """``num_envs`` Correlation-v0 environments batched with NumPy (autoreset: same step, or next).

    Takes the keyword arguments of :class:`~medrob_gym.envs.correlation.CorrelationEnv`
    (except ``render_mode``; ``split`` included), checked by it, plus ``num_envs``
    (1-4096, and at most 1 GiB of episode tables: about 250 kB per sub-env at the defaults)
    and ``max_episode_steps`` (None: the full episode; N: every episode is truncated after at
    most N steps, as ``gym.make``'s TimeLimit does for the single env).

    Observations ``(num_envs, n)`` and actions ``(num_envs, axes)``; ``info`` holds the single
    env's keys batched, with gymnasium's ``_key`` masks. ``reset(seed=s)`` seeds sub-env ``e``
    with ``s + e``. Every sub-env's episode has the same length, so all sub-envs end together.
    ``autoreset_mode`` (gymnasium's :class:`~gymnasium.vector.AutoresetMode`, or its value) says
    what happens then, as in ``SyncVectorEnv(..., autoreset_mode=...)`` of single envs:

    * ``SAME_STEP`` (the default; what the SB3 adapter expects): they are reset in that same
      step, which returns the new episodes' first observations and reset infos, and the ended
      episodes' last observations and step infos in ``info["final_obs"]`` /
      ``info["final_info"]``;
    * ``NEXT_STEP`` (gymnasium's default; its vector observation wrappers, such as
      ``NormalizeObservation``, need it): the step returns the last observations; the next
      ``step`` ignores its actions and resets them (reward 0, no end flags, the reset infos).

    ``step`` takes exactly ``(num_envs, axes)`` finite numbers: another shape or type, or a
    NaN or ±inf anywhere, raises :class:`~medrob_gym.errors.InvalidArgumentError` before
    anything changes; a ``step`` before the first ``reset`` raises ``RuntimeError``, as the
    single env does. ``reset`` takes no options (None or ``{}``; anything else raises
    InvalidArgumentError). Every array returned is the caller's own.
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}  # noqa: RUF012

    def __init__(
        self,
        num_envs: int = 1,
        *,
        render_mode: str | None = None,
        max_episode_steps: int | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.SAME_STEP,
        **kwargs: Any,
    ) -> None:
        self.num_envs = check_vector_args("Correlation", num_envs, MAX_NUM_ENVS, render_mode)
        self.autoreset_mode = check_autoreset_mode(autoreset_mode)
        # the single env's constructor checks the arguments (its limits, its messages); its
        # config is what episodes are drawn with
        single = CorrelationEnv(**kwargs)
        self.config = cfg = single.config
        self.params = p = cfg.params
        self.split = cfg.split
        self.breathing = single.breathing
        self.correlation = single.correlation
        #: episodes are truncated after this many steps (a full episode, or max_episode_steps)
        self.max_episode_steps: int = episode_limit(max_episode_steps, p.n_steps)
        n, d, ds, m = p.n_steps, p.axes, cfg.xray.surrogate_axes, cfg.xray.initial
        n_env = self.num_envs
        check_buffer(
            n_env * (n + 1) * (4.0 * cfg.obs_dim + 8.0 * (3 * d + 2 * ds + 2) + 1),
            "num_envs",
            f"{n_env} sub-envs with episodes of {n} steps and {cfg.obs_dim}-value observations",
            "lower num_envs, episode_s or sample_rate_hz",
        )
        self.sample_rate_hz = float(p.sample_rate_hz)
        self.latency_steps = p.latency_steps
        self.scale_mm = p.scale_mm
        self.xray_delay_steps = cfg.delay_steps
        self.render_mode = None
        self.metadata = {
            **self.metadata,
            "render_fps": max(1, round(self.sample_rate_hz)),
            "autoreset_mode": self.autoreset_mode,
        }
        self.single_action_space = spaces.Box(-1.0, 1.0, (d,), np.float32)
        self.single_observation_space = spaces.Box(-np.inf, np.inf, (cfg.obs_dim,), np.float32)
        self.action_space = batch_space(self.single_action_space, n_env)
        self.observation_space = batch_space(self.single_observation_space, n_env)
        # The episode tables of all sub-envs, decision-major: one decision of every sub-env
        # is one contiguous block (the step, the hot path, reads blocks; a reset writes each
        # sub-env's tables once per episode, strided). All sub-envs are always at the same
        # decision ``_k``: they start together and their episodes have one length.
        self._obs = np.zeros((n + 1, n_env, cfg.obs_dim), dtype=np.float32)
        self._xray = {
            "surrogate_mm": np.zeros((n + 1, n_env, ds)),
            "xray_new": np.zeros((n + 1, n_env), dtype=bool),
            "xray_mm": np.zeros((n + 1, n_env, d)),
            "xray_surrogate_mm": np.zeros((n + 1, n_env, ds)),
            "xray_age_s": np.zeros((n + 1, n_env)),
        }
        self._target_u = np.zeros((n, n_env, d))
        self._target_mm = np.zeros((n, n_env, d))
        self._nopred = np.zeros((n, n_env))
        self._reset_info = {
            "xray_history_mm": np.zeros((n_env, m, d)),
            "xray_history_surrogate_mm": np.zeros((n_env, m, ds)),
            "reference_mm": np.zeros((n_env, d)),
        }
        self._beam = np.zeros((n_env, d))  # action units relative to each reference
        self._zero = np.zeros((n_env, d))
        self._k = -1  # the decision of every sub-env; -1: not reset yet
        self._act_shape = (n_env, d)
        self._rngs, self._seeds = new_rngs(n_env)
        self._autoreset = False  # NEXT_STEP: the episodes ended, the next step resets them

    # -- episodes ---------------------------------------------------------------------------
    def _reset_all(self, seeds: Sequence[int | None]) -> dict[str, Any]:
        """Draw a new episode for every sub-env (from its own generator); its reset info."""
        for e, seed in enumerate(seeds):
            rng = episode_rng(self.split, seed, self._rngs[e])
            ep = draw_episode(self.config, rng, self.breathing, self.correlation)
            self._obs[:, e] = ep["obs"]
            for key in _XRAY_KEYS:
                self._xray[key][:, e] = ep["info_surrogate_mm" if key == "surrogate_mm" else key]
            self._target_u[:, e] = ep["target_u"]
            self._target_mm[:, e] = ep["info_target_mm"]
            self._nopred[:, e] = ep["nopred"]
            self._reset_info["xray_history_mm"][e] = ep["history_mm"]
            self._reset_info["xray_history_surrogate_mm"][e] = ep["history_surrogate_mm"]
            self._reset_info["reference_mm"][e] = ep["reference_mm"]
        self._k = 0
        self._beam = np.zeros_like(self._beam)
        info = self._decision_info(0)
        for key, value in self._reset_info.items():
            info[key] = value.copy()
        return _with_masks(info, self.num_envs)

    def _decision_info(self, k: int) -> dict[str, Any]:
        """The newest surrogate and X-ray of every sub-env at decision ``k`` (copies)."""
        return {key: table[k].copy() for key, table in self._xray.items()}

    # -- gymnasium API ----------------------------------------------------------------------
    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[Float32Array, dict[str, Any]]:
        """Reset every sub-env (``seed``: an int, seeding sub-env e with ``seed + e``, or a list)."""
        check_reset_options(options, "CorrelationVectorEnv")  # before anything changes
        seeds = reseed(self._rngs, seed, self._seeds)
        info = self._reset_all(seeds)
        self._autoreset = False
        return self._obs[0].copy(), info

    def step(  # type: ignore[override]
        self, actions: ArrayLike
    ) -> tuple[Float32Array, FloatArray, BoolArray, BoolArray, dict[str, Any]]:
        actions = check_action(actions, self._act_shape, "actions")  # before anything changes
        k = self._k
        check_reset_first(k >= 0, self)
        p, n_env = self.params, self.num_envs
        if self._autoreset:  # NEXT_STEP: the step after the episodes' end resets them all
            self._autoreset = False
            reset_info = self._reset_all([None] * n_env)
            flags = np.zeros(n_env, dtype=bool)
            return self._obs[0].copy(), np.zeros(n_env), flags, flags.copy(), reset_info
        # the command is relative to each fixed reference: "newest" = 0 in action units
        beam, gap, error = transition(
            self._beam, actions, self._zero, self._target_u[k], self._zero, p
        )
        distance, rew = reward(error, p)
        self._beam = beam
        k += 1
        self._k = k
        self._obs[k, :, -p.axes :] = gap
        obs = self._obs[k].copy()
        info = self._decision_info(k)
        info["target_mm"] = self._target_mm[k - 1].copy()
        info["abs_error_mm"] = distance
        info["no_prediction_error_mm"] = self._nopred[k - 1].copy()
        terminated = np.zeros(n_env, dtype=bool)
        done = k >= self.max_episode_steps
        truncated = np.full(n_env, done)
        if not done:
            return obs, rew, terminated, truncated, _with_masks(info, n_env)
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            self._autoreset = True
            return obs, rew, terminated, truncated, _with_masks(info, n_env)
        # every sub-env ended: reset them all now (SAME_STEP), as SyncVectorEnv does
        final_obs = np.full(n_env, None, dtype=object)
        for e in range(n_env):
            final_obs[e] = obs[e]
        reset_info = self._reset_all([None] * n_env)
        reset_info["final_obs"] = final_obs
        reset_info["_final_obs"] = np.ones(n_env, dtype=bool)
        reset_info["final_info"] = _with_masks(info, n_env)
        reset_info["_final_info"] = np.ones(n_env, dtype=bool)
        return self._obs[0].copy(), rew, terminated, truncated, reset_info

    # -- conversions ------------------------------------------------------------------------
    def prediction_to_action(self, pred_mm: ArrayLike) -> Float32Array:
        """Actions ``(num_envs, axes)`` that command the estimates ``pred_mm`` (mm,
        ``(num_envs, axes)`` finite numbers), clipped to the action box."""
        pred = check_action(pred_mm, self._act_shape, "pred_mm")
        return offset_action(pred, self._reset_info["reference_mm"], self.scale_mm, self._act_shape)

    def action_to_prediction(self, actions: ArrayLike) -> FloatArray:
        """The commanded positions (mm) that ``actions`` stand for."""
        a = check_action(actions, self._act_shape, "actions")
        return self._reset_info["reference_mm"] + np.asarray(a, dtype=np.float64) * self.scale_mm


def _with_masks(info: dict[str, Any], n_env: int) -> dict[str, Any]:
    """``info`` with gymnasium's vector-info mask ``_key`` (every sub-env has it) per key."""
    out: dict[str, Any] = {}
    for key, value in info.items():
        out[key] = value
        out[f"_{key}"] = np.ones(n_env, dtype=bool)
    return out
