"""rl-baselines3-zoo trains our env ids unchanged, from our hyperparameter files."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml
from medrob_gym.baselines.sb3 import algo_class

import medrob_gym  # noqa: F401
from medrob_gym.rl.config import CONFIG_DIR

pytest.importorskip("rl_zoo3")

ENV_ID = "MedRob/Tracking-v0"

#: a tiny budget: rl_zoo3's `-params` overrides (it evaluates them; our files need no eval)
TINY = {
    "ppo": ["n_envs:1", "n_steps:64", "batch_size:64", "n_epochs:1"],
    "ppo_lstm": ["n_envs:1", "n_steps:64", "batch_size:64", "n_epochs:1"],
    "a2c": ["n_envs:1", "n_steps:8"],
    "sac": ["learning_starts:64", "buffer_size:1000", "batch_size:32"],
    "td3": ["learning_starts:64", "buffer_size:1000", "batch_size:32"],
}


class _ZooLoader(yaml.SafeLoader):
    """Safe YAML plus the tags rl_zoo3 writes: an OrderedDict (list of pairs), class names."""


_ZooLoader.add_constructor(
    "tag:yaml.org,2002:python/object/apply:collections.OrderedDict",
    lambda loader, node: dict(loader.construct_sequence(node.value[0], deep=True)),  # type: ignore[arg-type, attr-defined]
)

_ZooLoader.add_multi_constructor(
    "tag:yaml.org,2002:python/name:",
    lambda loader, suffix, node: f"<class {suffix}>",  # a name only, nothing is imported
)


@pytest.mark.parametrize(
    "algo",
    [
        "ppo",
        "td3",
        pytest.param("sac", marks=pytest.mark.slow),
        pytest.param("a2c", marks=pytest.mark.slow),
        pytest.param("ppo_lstm", marks=pytest.mark.slow),
    ],
)
def test_rl_zoo3_trains_our_id_from_our_config(tmp_path: Path, algo: str) -> None:
    cmd = [
        sys.executable, "-m", "rl_zoo3.train",
        "--algo", algo,
        "--env", ENV_ID,
        "--gym-packages", "medrob_gym",
        "--conf-file", str(CONFIG_DIR / f"{algo}.yml"),
        "-n", "256",
        "--eval-freq", "-1",
        "--num-threads", "1",
        "--seed", "0",
        "-f", str(tmp_path),
        "-params", *TINY[algo],
    ]  # fmt: skip
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600, check=False)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    run = tmp_path / algo / "MedRob-Tracking-v0_1"
    saved = yaml.load((run / "MedRob-Tracking-v0" / "config.yml").read_text(), Loader=_ZooLoader)
    ours = yaml.safe_load((CONFIG_DIR / f"{algo}.yml").read_text())
    block = ours.get(ENV_ID, ours["default"])
    # rl_zoo3 used our block (the one for the id, or `default`), with the -params on top
    for key in ("policy", "gamma", "learning_rate", "normalize"):
        if key in block:
            assert saved[key] == block[key], key
    if isinstance(block.get("policy_kwargs"), dict):  # SB3 adds e.g. A2C's optimizer_class
        assert block["policy_kwargs"].items() <= saved["policy_kwargs"].items()
    model = algo_class(algo).load(run / "MedRob-Tracking-v0.zip", device="cpu")
    assert model.num_timesteps >= 256
    env = gym.make(ENV_ID)
    obs, _ = env.reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)
    assert env.action_space.contains(np.asarray(action, dtype=np.float32))


def test_the_config_path_command_prints_the_shipped_files(tmp_path: Path) -> None:
    """``python -m medrob_gym.configs ppo`` prints the installed ppo.yml for ``--conf-file``
    (bugs caught: a path relative to the current folder, a suffix doubled, an unknown name
    that prints nothing and exits 0)."""
    run = [sys.executable, "-m", "medrob_gym.configs"]
    one = subprocess.run([*run, "ppo"], capture_output=True, text=True, cwd=tmp_path, check=True)
    path = Path(one.stdout.strip())
    assert path.is_absolute() and path == (CONFIG_DIR / "ppo.yml").resolve()
    assert path.read_text() == (CONFIG_DIR / "ppo.yml").read_text()
    listed = subprocess.run(run, capture_output=True, text=True, cwd=tmp_path, check=True)
    names = sorted(Path(line).name for line in listed.stdout.split())
    assert names == sorted(p.name for p in CONFIG_DIR.glob("*.yml")) and "ppo_lstm.yml" in names
    bad = subprocess.run([*run, "pp"], capture_output=True, text=True, cwd=tmp_path, check=False)
    assert bad.returncode == 2 and bad.stdout == ""
    assert "pp is not one shipped config; give one of: a2c, ppo," in bad.stderr
