"""What the native vector envs share: their argument checks (``autoreset_mode`` too), the seeds
of a ``reset`` and the refusal of a ``step`` before the first ``reset``."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode

from medrob_gym.envs._checks import check_count
from medrob_gym.errors import InvalidArgumentError

__all__ = [
    "AUTORESET_MODES",
    "SubEnvSeeds",
    "check_autoreset_mode",
    "check_reset_first",
    "check_vector_args",
    "episode_limit",
    "new_rngs",
    "reseed",
    "sub_env_seeds",
]

#: the autoreset modes of gymnasium's vector envs that the native ones follow
AUTORESET_MODES = (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP)


def check_autoreset_mode(mode: Any) -> AutoresetMode:
    """``autoreset_mode`` as an AutoresetMode (NEXT_STEP or SAME_STEP; a string value too)."""
    values = [m.value for m in AUTORESET_MODES]
    if isinstance(mode, AutoresetMode) and mode in AUTORESET_MODES:
        return mode
    if isinstance(mode, str) and mode in values:
        return AutoresetMode(mode)
    raise InvalidArgumentError(
        f"autoreset_mode: must be AutoresetMode.NEXT_STEP or SAME_STEP (or {values}); got {mode!r}"
    )


def sub_env_seeds(seed: int | Sequence[int | None] | None, num_envs: int) -> list[int | None]:
    """The seed of every sub-env for ``reset(seed=...)``: None for all, ``seed + e`` for an
    int (as gymnasium's ``SyncVectorEnv``), or a list of exactly ``num_envs`` seeds."""
    if seed is None:
        return [None] * num_envs
    if isinstance(seed, int | np.integer):
        return [int(seed) + e for e in range(num_envs)]
    seeds = list(seed)
    if len(seeds) != num_envs:
        raise InvalidArgumentError(f"seed: expected {num_envs} seeds, got {len(seeds)}")
    return seeds


def new_rngs(num_envs: int) -> tuple[list[np.random.Generator], list[int]]:
    """A generator per sub-env, seeded from entropy (as a single env's before its first
    seeded reset), and their seeds (for :class:`SubEnvSeeds`)."""
    pairs = [seeding.np_random(None) for _ in range(num_envs)]
    return [rng for rng, _ in pairs], [int(s) for _, s in pairs]


def reseed(
    rngs: list[np.random.Generator],
    seed: int | Sequence[int | None] | None,
    generator_seeds: list[int],
) -> list[int | None]:
    """The per-sub-env seeds of ``reset(seed=...)`` (:func:`sub_env_seeds`), with each seeded
    sub-env's generator in ``rngs`` replaced as ``gym.Env.reset(seed=s)`` does (and its seed
    in ``generator_seeds``). An unseeded sub-env's generator goes on, as a single env's does."""
    seeds = sub_env_seeds(seed, len(rngs))
    for e, s in enumerate(seeds):
        if s is not None:
            rngs[e] = seeding.np_random(s)[0]
            generator_seeds[e] = int(s)
    return seeds


class SubEnvSeeds:
    """``np_random_seed`` as gymnasium's ``SyncVectorEnv`` of single envs reports it: per
    sub-env, the seed of its generator (its last seeded reset's; drawn from entropy before
    one). The env keeps them in ``_seeds`` (:func:`new_rngs`, :func:`reseed`)."""

    _seeds: list[int]

    @property
    def np_random_seed(self) -> tuple[int, ...]:
        """The seed of each sub-env's generator (``reset(seed=s)``: ``s + e``)."""
        return tuple(self._seeds)


def check_vector_args(env: str, num_envs: Any, limit: int, render_mode: str | None) -> int:
    """``num_envs`` checked against ``limit`` (1 .. limit); a native vector env renders nothing,
    so ``render_mode`` must be None. ``env`` names the env in the message."""
    if render_mode is not None:
        raise InvalidArgumentError(
            f"render_mode: the vector {env} env does not render, got {render_mode!r}"
        )
    return check_count(num_envs, "num_envs", 1, limit)


def episode_limit(max_episode_steps: Any, own_steps: int) -> int:
    """The steps after which a sub-env's episode is truncated: its own full length
    ``own_steps``, or fewer with ``max_episode_steps`` (as gymnasium's TimeLimit around it)."""
    if max_episode_steps is None:
        return own_steps
    return min(check_count(max_episode_steps, "max_episode_steps", 1, 2**62), own_steps)


def check_reset_first(ready: bool, env: object) -> None:
    """Refuse a ``step`` before the first ``reset`` (``ready`` False), as every single env
    does: ``RuntimeError("<Class>.step() called before reset(); call reset()")``, ``<Class>``
    being ``env``'s. Call it after the action check (an invalid action is the
    InvalidArgumentError it always is) and before anything changes."""
    if not ready:
        name = type(env).__name__
        raise RuntimeError(f"{name}.step() called before reset(); call reset()")
