"""Run one cell: one seeded episode of one agent on one environment.

The loop is the one documented in :mod:`medrob_gym.baselines.agent`. Only the time spent inside
``agent.act`` is counted as the agent's time per step. The function runs in a worker process
(local backend) or a Ray task; it returns plain JSON-able data and never raises: a failing
cell comes back as ``{"error": <traceback>}`` (``{"error": <message>, "user_error": True}``
for a :class:`~medrob_gym.errors.MedRobError`, e.g. a broken ``--data`` file) so that one broken agent does not stop the run.
"""

from __future__ import annotations

import math
import os
import sys
import time
import traceback
import warnings
from typing import Any

from medrob_gym.errors import DataRepairWarning, MedRobError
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


def run_cell(cell: Cell) -> dict[str, Any]:
    """Play the cell's episode; return its return, metrics, steps and agent time."""
    import gymnasium as gym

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
        warnings.filterwarnings("ignore", category=DataRepairWarning)
        env = gym.make(cell.env_id, **cell.env_kwargs)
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
    except MedRobError as exc:  # a user's mistake (e.g. an unreadable --data file): one line
        return {"cell": cell.as_dict(), "error": str(exc), "user_error": True}
    except Exception:
        return {"cell": cell.as_dict(), "error": traceback.format_exc(limit=8)}
