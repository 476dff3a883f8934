"""The committed trained agents (``agents/<algo>-<env>.zip``) as leaderboard agents.

Importing this module registers, for each agent file with a metadata sidecar, an agent named by
its algorithm (``ppo``, ``td3``, ...) on its env id, ``kind="rl"``. Registration reads only the
JSON sidecars; the zip (a pickle: it can run code) is loaded on the agent's first ``reset``,
and only from :data:`AGENT_DIR`, this package's own folder, or a path the user passes to
:class:`SB3Agent` explicitly.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from baselines.agent import Agent
from baselines.registry import register_agent
from baselines.rl.config import shipped_dir
from medrob_gym.envs import ENV_IDS
from medrob_gym.errors import InvalidArgumentError

__all__ = ["AGENT_DIR", "SB3Agent", "shipped_agents"]


#: the folder of the shipped agent files
AGENT_DIR: Path = shipped_dir("agents")


class SB3Agent(Agent):
    """A trained stable-baselines3 agent file, driven deterministically.

    ``path`` is loaded (unpickled) on the first :meth:`reset`: pass only files you trust.
    Observations are normalised with the statistics stored in the file, exactly as in
    :func:`baselines.rl.evaluate.evaluate_agent`.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._policy: Any = None
        self.metadata_: dict[str, Any] | None = None

    def reset(self, env: gym.Env[Any, Any], *, seed: int | None = None) -> None:
        from baselines.rl.evaluate import ObsNormalizer, load_agent, sb3_policy

        if self._policy is None:
            model, meta = load_agent(self.path)
            norm = meta.get("obs_normalization")
            self._policy = sb3_policy(model, ObsNormalizer.from_dict(norm) if norm else None)
            self.metadata_ = meta
        assert self.metadata_ is not None
        env_id = env.spec.id if env.spec is not None else None
        if env_id is not None and env_id != self.metadata_["env_id"]:
            raise InvalidArgumentError(
                f"agent: {self.path.name} was trained on {self.metadata_['env_id']}, not {env_id}"
            )

    def act(self, observation: Any, info: dict[str, Any]) -> np.ndarray:
        if self._policy is None:
            raise RuntimeError("SB3Agent.act called before reset(env)")
        return np.asarray(self._policy(observation))


def shipped_agents(folder: Path | None = None) -> list[tuple[Path, dict[str, Any]]]:
    """``(zip path, metadata)`` of every agent file in ``folder`` (default :data:`AGENT_DIR`)."""
    from baselines.rl.evaluate import read_metadata

    folder = AGENT_DIR if folder is None else Path(folder)
    found = []
    for zip_path in sorted(folder.glob("*.zip")):
        if zip_path.with_suffix(".json").is_file():
            found.append((zip_path, read_metadata(zip_path)))
    return found


#: the metrics quoted in an agent's description (the contracts' keys)
_HEADLINE = ("rmse_mm", "relative_rms", "tremor_reduction_pct", "itae", "overshoot_pct")


def _register() -> None:
    for zip_path, meta in shipped_agents():
        if meta["env_id"] not in ENV_IDS:
            continue
        score = meta["evaluation"]
        shown = [k for k in _HEADLINE if k in score["metrics"]]
        metrics = ", ".join(f"{k} {score['metrics'][k]:.3g}" for k in shown)
        register_agent(
            meta["env_id"],
            meta["algo"],
            SB3Agent,
            f"{meta['algo'].upper()} (stable-baselines3), {meta['timesteps']} steps, seed "
            f"{meta['seed']}: agents/{zip_path.name} ({metrics})",
            kind="rl",
            path=str(zip_path),
        )


_register()
