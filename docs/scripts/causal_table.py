"""The before/after table of docs/tracking.md: Tracking-v0 (interpolated) vs -v1 (causal).

Protocol: each of the 18 bundled ExtMarker recordings is its own dataset (one file), 3-D,
26 Hz, noise 0.2 mm, ``episode_s=86400`` so that one episode covers the whole recording (the
start offset is then 0), seed 0; the agents are medrob_gym.baselines' registered predictor
agents with their default hyperparameters; the figure is the mean over the recordings of
each episode's RMSE (mm). Run: ``python docs/scripts/causal_table.py`` (~10 min on 2 cores).
"""

from __future__ import annotations

import sys
import warnings

import gymnasium as gym
import numpy as np
from medrob_gym.baselines.agent import play_episode
from medrob_gym.baselines.registry import make_agent

import medrob_gym  # noqa: F401  (registers the ids)
from medrob_gym.errors import DataRepairWarning
from medrob_gym.signals.datasets import dataset_path

AGENTS = ("none", "nlms", "rls", "ridge")
LATENCIES_MS = (115.0, 200.0, 400.0)
IDS = ("MedRob/Tracking-v0", "MedRob/Tracking-v1")


def rmse(env_id: str, agent_name: str, path: str, latency_ms: float) -> float:
    env = gym.make(env_id, dataset=[path], axes=3, latency_ms=latency_ms, episode_s=86400.0)
    # the package's episode loop: the agent sees the task and the measurements only
    rec = play_episode(env, make_agent(env_id, agent_name), 0)
    env.close()
    return float(rec.metrics["rmse_mm"])


def main(files: list[str] | None = None) -> None:
    warnings.simplefilter("ignore", DataRepairWarning)  # the bundled files' documented repairs
    warnings.simplefilter("ignore", DeprecationWarning)  # gymnasium: "Tracking-v0 is out of date"
    if files is None:
        files = sorted(str(p) for p in dataset_path("extmarker").glob("*.csv"))
    print("| latency | agent | v0 RMSE (mm) | v1 RMSE (mm) | v1 / v0 |")
    print("|---:|---|---:|---:|---:|")
    for lat in LATENCIES_MS:
        for name in AGENTS:
            v0, v1 = (np.mean([rmse(i, name, f, lat) for f in files]) for i in IDS)
            print(f"| {lat:.0f} ms | {name} | {v0:.3f} | {v1:.3f} | {v1 / v0:.2f} |", flush=True)
    print(f"({len(files)} recordings)", file=sys.stderr)


if __name__ == "__main__":
    main()
