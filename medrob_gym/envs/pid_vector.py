"""Native batched ``MedRob/PIDTuning-v0``: ``gym.make_vec(..., vectorization_mode="vector_entry_point")``.

One step runs the trials of all ``num_envs`` sub-envs in *one* call of the compiled
closed-loop simulator (:func:`~medrob_gym.pid.simulate.simulate_closed_loop` over a batch of
plants, each row's sensor noise from its own sub-env's generator) and of the compiled metrics,
instead of one call per sub-env. Everything else is the single env's own code: the checked
settings, spaces and gain map are those of a :class:`~medrob_gym.envs.pid_tuning.PIDTuningEnv`
built from the same arguments, and the plant draw, trials, reward
(:func:`~medrob_gym.envs.pid_tuning.tuning_reward`), observations and infos are its methods
called on the batch. So sub-env ``e`` reset with ``seed + e`` produces exactly the numbers of a
single env reset with ``seed + e``, and the vector env equals gymnasium's ``SyncVectorEnv`` of
single envs in ``SAME_STEP`` autoreset mode bit for bit (tested over episode boundaries, infos
included).

A reset (new joint, identification experiments: a 10 s step test with a model fit and a 4 s
relay test) costs about 15 trials and stays per sub-env; it happens once per ``iterations``
steps.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numpy.typing import ArrayLike

from medrob_gym.envs._checks import check_action, check_count
from medrob_gym.envs._vector import (
    SubEnvSeeds,
    check_autoreset_mode,
    check_vector_args,
    new_rngs,
    reseed,
)
from medrob_gym.envs.pid_tuning import PIDTuningEnv, tuning_reward
from medrob_gym.pid.experiments import Identification
from medrob_gym.pid.plant import JointParams
from medrob_gym.pid.simulate import PlantArrays
from medrob_gym.signals.splits import episode_rng
from medrob_gym.typing import BoolArray, Float32Array, FloatArray

__all__ = ["MAX_NUM_ENVS", "PIDTuningVectorEnv", "batch_infos"]

#: the most sub-envs one vector env runs (a trial batch holds two (num_envs, 3000) arrays)
MAX_NUM_ENVS = 65536


# np_random_seed is a tuple (SubEnvSeeds), as SyncVectorEnv's, not VectorEnv's int
class PIDTuningVectorEnv(SubEnvSeeds, VectorEnv[Float32Array, Float32Array, FloatArray]):  # type: ignore[misc]
    """``num_envs`` PIDTuning-v0 environments, their trials simulated as one batch
    (autoreset: same step, or next).

    Takes the keyword arguments of :class:`~medrob_gym.envs.pid_tuning.PIDTuningEnv` (except
    ``render_mode``; ``split`` included), checked by it, plus ``num_envs`` (1-65536) and
    ``max_episode_steps`` (None: episodes end only by termination, as the registered id; N:
    truncated after N trials, as ``gym.make(..., max_episode_steps=N)``'s TimeLimit does).

    Observations ``(num_envs, n)``, actions ``(num_envs, 4)`` (``(num_envs, 3)`` without
    feed-forward). ``info`` holds the single env's keys batched in gymnasium's vector-info
    layout (``_key`` masks, nested dicts for ``metrics`` and ``identification``); the reset
    keys (``identification_records``) appear for the sub-envs that reset. What happens to a
    sub-env whose episode ends follows ``autoreset_mode`` (gymnasium's
    :class:`~gymnasium.vector.AutoresetMode`, or its value), as ``SyncVectorEnv(...,
    autoreset_mode=...)`` does: ``SAME_STEP`` (the default; what the SB3 adapter expects)
    resets it in the same step, which returns its new first observation and reset info, and
    its last observation and step info in ``info["final_obs"]`` / ``info["final_info"]``;
    ``NEXT_STEP`` (gymnasium's default; its vector observation wrappers need it) returns the
    last observation, and the next ``step`` ignores that sub-env's action and resets it
    (reward 0, no end flags, its reset info) while the others run their trials.
    (``info["identification_records"]`` is an
    object array of :class:`~medrob_gym.envs.pid_tuning.IdentificationRecords`, one per
    sub-env, ``None`` where it did not reset: the records of joints whose step test ran longer
    are longer, so they are not stacked — in gymnasium's vector envs neither.)
    ``reset(seed=s)`` seeds sub-env ``e`` with ``s + e``; ``options`` go to every sub-env.

    ``step`` takes exactly ``(num_envs, k)`` finite numbers: another shape or type, or a NaN or
    ±inf anywhere, raises :class:`~medrob_gym.errors.InvalidArgumentError` before anything
    changes (no trial is run or counted).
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
        self.num_envs = n_env = check_vector_args("PIDTuning", num_envs, MAX_NUM_ENVS, render_mode)
        self.autoreset_mode = check_autoreset_mode(autoreset_mode)
        self.metadata = {**self.metadata, "autoreset_mode": self.autoreset_mode}
        #: the settings (checked by the single env's constructor), its spaces, gain map and the
        #: methods every step calls on the batch; never stepped itself
        self.template = t = PIDTuningEnv(**kwargs)
        self.max_episode_steps: int | None = None
        if max_episode_steps is not None:
            self.max_episode_steps = check_count(max_episode_steps, "max_episode_steps", 1, 2**62)
        self.iterations = t.iterations
        self.split = t.split
        self.observation_names = t.observation_names
        self.render_mode = None
        self.single_action_space = t.action_space
        self.single_observation_space = t.observation_space
        self.action_space = batch_space(self.single_action_space, n_env)
        self.observation_space = batch_space(self.single_observation_space, n_env)
        self._act_shape = (n_env, len(t.gain_low) + int(t.feedforward))
        self._rngs, self._seeds = new_rngs(n_env)
        # per sub-env: the episode's joint and identification, and the tuning state
        self._plants: list[JointParams] = [t.plant] * n_env
        self._batch = PlantArrays.from_params(self._plants)
        self._ident: list[Identification | None] = [None] * n_env
        self._features: list[dict[str, float]] = [{} for _ in range(n_env)]
        self._trials = np.zeros(n_env, dtype=np.int64)
        self._best = np.zeros(n_env)
        self._last_cost = np.zeros(n_env)
        self._last_action = np.zeros(self._act_shape)
        self._last_metrics: list[dict[str, float]] = [{} for _ in range(n_env)]
        self._ready = False
        #: NEXT_STEP: the sub-envs whose episode ended at the last step (the next one resets them)
        self._autoreset = np.zeros(n_env, dtype=bool)

    # -- episodes ---------------------------------------------------------------------------
    def _reset_envs(
        self, envs: Sequence[int], seeds: Sequence[int | None], options: dict[str, Any] | None
    ) -> list[dict[str, Any]]:
        """New episodes for ``envs`` (their initial trials as one batch); their reset infos."""
        t = self.template
        for e, seed in zip(envs, seeds, strict=True):
            draws = episode_rng(self.split, seed, self._rngs[e])
            self._plants[e], ident = t.draw_plant(draws, options)
            self._ident[e] = ident
            self._features[e] = ident.features
        self._batch = PlantArrays.from_params(self._plants)
        initial = t.initial_action().astype(np.float64)
        plants = [self._plants[e] for e in envs]
        metrics, _ = t.run_trials(
            plants, np.tile(initial, (len(envs), 1)), [self._rngs[e] for e in envs]
        )
        infos = []
        for e, m in zip(envs, metrics, strict=True):
            self._trials[e] = 0
            self._last_action[e] = initial
            self._last_metrics[e] = m
            self._last_cost[e] = self._best[e] = m["cost"]
            info = self._info(e)
            record = self._ident[e]
            assert record is not None
            info["identification_records"] = t.reset_records(record)
            infos.append(info)
        return infos

    def _info(self, e: int) -> dict[str, Any]:
        return self.template.info_of(
            self._last_action[e],
            self._last_metrics[e],
            float(self._last_cost[e]),
            float(self._best[e]),
            int(self._trials[e]),
            self._features[e],
        )

    def _observations(self, envs: Any = slice(None)) -> Float32Array:
        rows = np.arange(self.num_envs)[envs]
        return self.template.observations(
            self._last_action[envs],
            [self._last_metrics[e] for e in rows],
            self._last_cost[envs],
            self._best[envs],
            self._trials[envs],
            [self._features[e] for e in rows],
        )

    # -- gymnasium API ----------------------------------------------------------------------
    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[Float32Array, dict[str, Any]]:
        """Reset every sub-env (``seed``: an int, seeding sub-env e with ``seed + e``, or a list)."""
        seeds = reseed(self._rngs, seed, self._seeds)
        infos = self._reset_envs(range(self.num_envs), seeds, options)
        self._ready = True
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        return self._observations(), batch_infos(infos, self.num_envs)

    def step(  # type: ignore[override]
        self, actions: ArrayLike
    ) -> tuple[Float32Array, FloatArray, BoolArray, BoolArray, dict[str, Any]]:
        # before anything changes
        actions = np.asarray(check_action(actions, self._act_shape, "actions"), dtype=np.float64)
        if not self._ready:
            raise RuntimeError("PIDTuningVectorEnv.step() called before reset(); call reset()")
        t, n_env = self.template, self.num_envs
        # NEXT_STEP: the sub-envs that ended at the last step are reset now, without a trial
        pending, self._autoreset = self._autoreset, np.zeros(n_env, dtype=bool)
        live = np.flatnonzero(~pending)
        reward = np.zeros(n_env)
        unstable = np.zeros(n_env, dtype=bool)
        terminated = np.zeros(n_env, dtype=bool)
        truncated = np.zeros(n_env, dtype=bool)
        if live.size:
            everyone = live.size == n_env  # the usual case: the batch of every plant as it is
            plants = self._batch if everyone else [self._plants[e] for e in live]
            rngs = self._rngs if everyone else [self._rngs[e] for e in live]
            metrics, _ = t.run_trials(plants, actions[live], rngs)
            cost = np.array([m["cost"] for m in metrics])
            unstable[live] = [m["unstable"] > 0 for m in metrics]
            self._trials[live] += 1
            self._last_action[live] = np.clip(actions[live], -1.0, 1.0)
            for e, m in zip(live.tolist(), metrics, strict=True):
                self._last_metrics[e] = m
            self._last_cost[live] = cost
            reward[live], self._best[live] = tuning_reward(
                self._best[live], cost, unstable[live], t.unstable_penalty
            )
            terminated[live] = unstable[live] | (self._trials[live] >= self.iterations)
            if self.max_episode_steps is not None:
                truncated[live] = self._trials[live] >= self.max_episode_steps
        infos: list[dict[str, Any]] = [{} for _ in range(n_env)]
        for e in live.tolist():
            infos[e] = self._info(e)
            infos[e]["unstable"] = bool(unstable[e])
        if pending.any():  # their generators go on, as a single env's reset() without a seed
            starting = np.flatnonzero(pending).tolist()
            resets = self._reset_envs(starting, [None] * len(starting), None)
            for e, info in zip(starting, resets, strict=True):
                infos[e] = info
        obs = self._observations()
        done = np.flatnonzero(terminated | truncated)
        final: list[dict[str, Any] | None] = [None] * n_env
        if done.size and self.autoreset_mode == AutoresetMode.NEXT_STEP:
            self._autoreset = terminated | truncated
        elif done.size:  # SAME_STEP: reset them now, as SyncVectorEnv does
            ended = done.tolist()
            for e in ended:
                final[e] = {"final_obs": obs[e].copy(), "final_info": infos[e]}
            resets = self._reset_envs(ended, [None] * done.size, None)
            for e, info in zip(ended, resets, strict=True):
                infos[e] = info
            obs[done] = self._observations(done)
        return obs, reward, terminated, truncated, batch_infos(infos, n_env, final)


def batch_infos(
    infos: Sequence[dict[str, Any]],
    n_env: int,
    final: Sequence[dict[str, Any] | None] | None = None,
) -> dict[str, Any]:
    """Per-sub-env infos in gymnasium's vector-info layout, as ``SyncVectorEnv`` builds it
    (``VectorEnv._add_info``: for sub-env ``e``, first its ``final`` entries, if any, then
    its info), except that arrays of different shapes under one key become an object array
    of the arrays instead of failing.

    Hand-written on top of gymnasium's layout because ``_add_info`` raises on such arrays,
    which the identification records of joints with a longer step test are.
    """
    out: dict[str, Any] = {}
    for e in range(n_env):
        extra = None if final is None else final[e]
        if extra is not None:
            _add(out, extra, e, n_env)
        _add(out, infos[e], e, n_env)
    return out


def _add(out: dict[str, Any], info: dict[str, Any], e: int, n_env: int) -> None:
    """``VectorEnv._add_info`` for one sub-env, with the ragged-array fallback."""
    for key, value in info.items():
        scalar = type(value) in (int, float, bool) or issubclass(type(value), np.number)
        if key == "final_obs" or not (scalar or isinstance(value, dict | np.ndarray)):
            array = out.get(key)
            if array is None:
                array = np.full(n_env, None, dtype=object)
            array[e] = value
        elif isinstance(value, dict):
            array = out.get(key, {})
            _add(array, value, e, n_env)
        else:
            array = out.get(key)
            if array is None:
                if isinstance(value, np.ndarray):
                    array = np.zeros((n_env, *value.shape), dtype=value.dtype)
                else:
                    array = np.zeros(n_env, dtype=type(value))
            elif (
                isinstance(value, np.ndarray)
                and array.dtype != object
                and (array.shape[1:] != value.shape)
            ):
                ragged = np.full(n_env, None, dtype=object)
                for j in np.flatnonzero(out[f"_{key}"]):
                    ragged[j] = array[j]
                array = ragged
            array[e] = value
        mask = out.get(f"_{key}")
        if mask is None:
            mask = np.zeros(n_env, dtype=np.bool_)
        mask[e] = True
        out[key], out[f"_{key}"] = array, mask
