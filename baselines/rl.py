"""The committed trained agents (``trained/<algo>-<env>.zip``) as leaderboard agents.

Importing this module registers, for each agent file with a metadata sidecar, an agent named by
its algorithm (``ppo``, ``td3``, ...; ``ppo-residual`` for a residual agent,
:mod:`medrob_gym.baselines.residual`) on its env id, ``kind="rl"``. Registration reads only the
JSON sidecars; the zip (a pickle: it can run code) is loaded on the agent's first ``reset``,
and only from :data:`AGENT_DIR`, this package's own folder, or a path the user passes to
:class:`~medrob_gym.baselines.sb3.SB3Agent` explicitly.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any

from medrob_gym.baselines.registry import register_agent
from medrob_gym.baselines.residual import agent_name, residual_spec
from medrob_gym.baselines.sb3 import ALGOS, SB3Agent, read_metadata

from medrob_gym.envs import ENV_IDS

__all__ = ["AGENT_DIR", "shipped_agents"]


#: the folder of the shipped agent files: the package data ``medrob_gym.baselines.trained``
AGENT_DIR: Path = Path(str(resources.files("medrob_gym.baselines.trained")))


def shipped_agents(folder: Path | None = None) -> list[tuple[Path, dict[str, Any]]]:
    """``(zip path, metadata)`` of every agent file in ``folder`` (default :data:`AGENT_DIR`)."""
    folder = AGENT_DIR if folder is None else Path(folder)
    found = []
    for zip_path in sorted(folder.glob("*.zip")):
        if zip_path.with_suffix(".json").is_file():
            found.append((zip_path, read_metadata(zip_path)))
    return found


#: the metrics quoted in an agent's description (the contracts' keys)
_HEADLINE = ("rmse_mm", "relative_rms", "tremor_reduction_pct", "itae", "overshoot_pct")


def _algo_title(algo: str, what: str = "") -> str:
    """``PPO (stable-baselines3)``, ``RecurrentPPO (sb3-contrib)``: the class, ``what`` (e.g.
    `` residual on wflc+kalman``), then its library."""
    module, name = ALGOS[algo].split(":")
    return f"{name}{what} ({module.replace('_', '-')})"


def _register() -> None:
    for zip_path, meta in shipped_agents():
        if meta["env_id"] not in ENV_IDS:
            continue
        score = meta["evaluation"]
        shown = [k for k in _HEADLINE if k in score["metrics"]]
        metrics = ", ".join(f"{k} {score['metrics'][k]:.3g}" for k in shown)
        residual = residual_spec(meta.get("env_wrapper"))
        what = "" if residual is None else f" residual on {residual['base']}"
        register_agent(
            meta["env_id"],
            agent_name(meta["algo"], meta.get("env_wrapper")),
            SB3Agent,
            f"{_algo_title(meta['algo'], what)}, {meta['timesteps']} steps, "
            f"seed {meta['seed']}: trained/{zip_path.name} ({metrics})",
            kind="rl",
            path=str(zip_path),
        )


_register()
