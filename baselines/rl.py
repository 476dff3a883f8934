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

from medrob_gym._validation import did_you_mean
from medrob_gym.envs import ENV_IDS
from medrob_gym.errors import InvalidArgumentError

__all__ = ["AGENT_DIR", "resolve_agent_file", "shipped_agents"]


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


def resolve_agent_file(agent: str | Path) -> Path:
    """``agent`` as an agent file: a path as given, or the name of a shipped agent
    (``ppo-Tracking-v1``: :data:`AGENT_DIR` ``/ppo-Tracking-v1.zip``, wherever the package is
    installed).

    A bare name (no folder, no suffix) that is not a file in the current folder is looked up
    among the shipped agents; InvalidArgumentError lists them when it is not one of them.
    """
    path = Path(agent)
    if path.exists() or path.suffix or len(path.parts) != 1:
        return path
    shipped = AGENT_DIR / f"{path.name}.zip"
    if shipped.is_file() and shipped.with_suffix(".json").is_file():
        return shipped
    names = [p.stem for p, _ in shipped_agents()]
    raise InvalidArgumentError(
        f"agent: {agent} is neither a file nor a shipped agent{did_you_mean(path.name, names)}; "
        f"give an agent .zip path or one of the shipped agents: {', '.join(names)}"
    )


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
