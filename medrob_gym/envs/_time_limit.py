"""``gym.make`` entry points that give an env a TimeLimit of exactly its own episode length.

Tracking-v0 and Correlation-v0 truncate their episodes themselves, after a number of steps
that follows their arguments (``round(episode_s * sample_rate_hz)``). A fixed ``max_episode_steps`` in the registration would be wrong as soon as
an argument changes the length: gymnasium's TimeLimit would silently cut a longer episode
(``episode_s=120`` would still end after 1560 steps), and the env cannot notice, because
gymnasium (1.x) hides the TimeLimit from it (``env.unwrapped.spec.max_episode_steps`` is
None). So these ids register no ``max_episode_steps``; their entry point builds the env and
wraps it in ``TimeLimit(env, env.max_episode_steps)``:

* ``gym.make(id, **kwargs).spec.max_episode_steps`` is the env's own length, whatever the
  arguments (1560 for Tracking-v0 at the defaults), as on an id with a registered limit;
* ``gym.make(id, max_episode_steps=N)`` still adds gymnasium's own TimeLimit outside it, so
  an episode ends after ``min(N, own length)`` steps (shorter episodes for RL smoke runs);
* the env alone (``TrackingEnv(...)``, ``env.unwrapped``) is unchanged.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym

__all__ = ["own_time_limit"]


def own_time_limit(env_cls: type[gym.Env[Any, Any]]) -> Callable[..., gym.Env[Any, Any]]:
    """An entry point for ``gym.register``: ``env_cls(**kwargs)`` in a TimeLimit of
    ``env.max_episode_steps`` (the length of a full episode of that env, an int)."""

    def make_env(**kwargs: Any) -> gym.Env[Any, Any]:
        env = env_cls(**kwargs)
        # looked up at call time, as gym.make does: rl_zoo3 replaces gym.wrappers.TimeLimit
        # by a subclass (and a stale class object would not pickle)
        return gym.wrappers.TimeLimit(env, int(env.max_episode_steps))  # type: ignore[attr-defined]

    # gym.make reads the creator's metadata (render modes) before it calls it
    make_env.metadata = env_cls.metadata  # type: ignore[attr-defined]
    make_env.__doc__ = f"``{env_cls.__name__}(**kwargs)`` in a TimeLimit of its own length."
    return make_env
