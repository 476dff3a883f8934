"""Run one cell: one seeded episode of one agent on one environment.

The loop is the one documented in :mod:`medrob_gym.baselines.agent`. Only the time spent inside
``agent.act`` is counted as the agent's time per step. The function runs in a worker process
(local backend) or a Ray task; it returns plain JSON-able data and never raises: a failing
cell comes back as ``{"error": <traceback>}`` (``{"error": <message>, "user_error": True}``
for a :class:`~medrob_gym.errors.MedRobError`, e.g. a broken ``--data`` file) so that one broken agent does not stop the run.
An action the env refuses (its ``step`` raises :class:`~medrob_gym.errors.InvalidArgumentError`:
a NaN, another shape) is the agent's fault, not the command's: it comes back as a failed cell
with a one-line :class:`~medrob_gym.errors.InvalidActionError` message naming the cell and
the step, like an exception raised by the agent.
"""

from __future__ import annotations

import math
import os
import sys
import time
import traceback
import warnings
from typing import Any

import gymnasium as gym

from medrob_gym.errors import (
    DataWarning,
    InvalidActionError,
    InvalidArgumentError,
    MedRobError,
)
from medrob_gym.leaderboard.grid import Cell, import_plugins

__all__ = ["init_worker", "run_cell", "run_cell_safe"]

#: an episode longer than this without termination/truncation is an env bug (no TimeLimit)
MAX_STEPS = 2_000_000


def init_worker() -> None:
    """Pin math libraries to one thread per worker (no oversubscription, same numbers)."""
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ.setdefault(var, "1")


def _finite_or_none(x: Any) -> float | None:
    v = float(x)
    return v if math.isfinite(v) else None


class _RefusedActions(gym.Wrapper[Any, Any, Any, Any]):
    """The env of ``cell``, its steps counted: an action its ``step`` refuses (an
    InvalidArgumentError, raised before the env changes anything) is an InvalidActionError
    naming the cell, the step, what was wrong and what the agent must return instead."""

    def __init__(self, env: gym.Env[Any, Any], cell: Cell) -> None:
        super().__init__(env)
        self._cell = cell
        self._steps = 0

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        self._steps = 0
        return self.env.reset(seed=seed, options=options)

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        self._steps += 1
        try:
            return self.env.step(action)
        except InvalidArgumentError as exc:
            space = self.env.action_space
            want = (
                f"a finite array of shape {space.shape} (task.action_space.shape)"
                if isinstance(space, gym.spaces.Box)
                else f"an element of task.action_space ({space})"
            )
            raise InvalidActionError(
                f"{self._cell.label()}, step {self._steps}: agent {self._cell.agent!r} returned "
                f"an action that {self._cell.env_id} refuses ({exc}); make the agent's act() "
                f"return {want}"
            ) from exc


def run_cell(cell: Cell) -> dict[str, Any]:
    """Play the cell's episode; return its return, metrics, steps and agent time."""
    import medrob_gym  # noqa: F401  (registers the envs)
    from medrob_gym.baselines.agent import play_episode
    from medrob_gym.baselines.registry import make_agent
    from medrob_gym.leaderboard.cache import code_fingerprint

    init_worker()
    import_plugins(cell.imports)
    if "torch" in sys.modules:  # same numbers in every worker: one intra-op thread
        sys.modules["torch"].set_num_threads(1)
    start = time.perf_counter()
    with warnings.catch_warnings():
        # the leaderboard scores Tracking-v0 too, on purpose: not gymnasium's "v1 exists" notice
        warnings.filterwarnings("ignore", ".*is out of date", DeprecationWarning)
        # a --data folder's repairs were told once when the grid was built (grid._user_datasets)
        warnings.filterwarnings("ignore", category=DataWarning)
        env = _RefusedActions(gym.make(cell.env_id, **cell.env_kwargs), cell)
    try:
        agent = make_agent(cell.env_id, cell.agent)
        if "torch" in sys.modules:
            sys.modules["torch"].set_num_threads(1)
        # the agent sees the task description and the measurements only (play_episode)
        rec = play_episode(env, agent, cell.seed, max_steps=MAX_STEPS, options=cell.options)
    finally:
        env.close()
    rewards, metrics, act_ns, total = rec.rewards, rec.metrics, rec.act_ns, rec.total
    return {
        "cell": cell.as_dict(),
        "return": total,
        "steps": len(rewards),
        "metrics": {str(k): _finite_or_none(v) for k, v in sorted(metrics.items())},
        "act_s": act_ns * 1e-9,
        "wall_s": time.perf_counter() - start,
        # the per-step rewards, for the example-episode plot (4 significant digits)
        "rewards": [float(f"{r:.4g}") for r in rewards],
        "code": code_fingerprint(),
    }


def run_cell_safe(cell: Cell) -> dict[str, Any]:
    """:func:`run_cell`, with an exception returned as ``{"cell", "error"}``."""
    try:
        return run_cell(cell)
    except InvalidActionError as exc:  # this agent's bug, not the command's: its cell fails
        return {"cell": cell.as_dict(), "error": str(exc)}
    except MedRobError as exc:  # a user's mistake (e.g. an unreadable --data file): one line
        return {"cell": cell.as_dict(), "error": str(exc), "user_error": True}
    except Exception:
        return {"cell": cell.as_dict(), "error": traceback.format_exc(limit=8)}
