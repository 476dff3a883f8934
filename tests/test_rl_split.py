"""Training sees the train split only: ``medrob train`` injects it and refuses the test split."""

from __future__ import annotations

from pathlib import Path

import pytest

from medrob_gym.errors import ConfigError
from medrob_gym.rl.train import Args, resolve_config


def _cfg(tmp_path: Path, env_id: str, env_kwargs: str = "") -> dict:  # type: ignore[type-arg]
    block = f"{env_id}:\n  n_timesteps: 100\n  policy: MlpPolicy\n"
    if env_kwargs:
        block += f"  env_kwargs: {env_kwargs}\n"
    path = tmp_path / "ppo.yml"
    path.write_text(block + "default:\n  n_timesteps: 1\n  policy: MlpPolicy\n")
    return resolve_config(Args(algo="ppo", env_id=env_id, config=path)).env_kwargs


@pytest.mark.parametrize(
    "env_id",
    ["MedRob/Tracking-v1", "MedRob/Correlation-v0", "MedRob/Teleop-v1", "MedRob/PIDTuning-v0"],
)
def test_a_medrob_block_without_split_trains_on_the_train_split(
    tmp_path: Path, env_id: str
) -> None:
    assert _cfg(tmp_path, env_id) == {"split": "train"}


def test_the_test_split_is_refused_and_own_data_has_no_split(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="split 'test' is refused"):
        _cfg(tmp_path, "MedRob/Tracking-v1", "{split: test}")
    folder = tmp_path / "mine"
    assert _cfg(tmp_path, "MedRob/Tracking-v1", f"{{dataset: {folder}}}") == {
        "dataset": str(folder)
    }
    bundled = _cfg(tmp_path, "MedRob/Tracking-v1", "{dataset: extmarker}")
    assert bundled == {"dataset": "extmarker", "split": "train"}
    assert _cfg(tmp_path, "CartPole-v1") == {}  # not ours: left alone


def test_every_committed_config_block_of_a_scored_env_trains_on_train(tmp_path: Path) -> None:
    from medrob_gym.leaderboard.grid import PROFILE_ENVS

    for env_id in PROFILE_ENVS:
        for algo in ("ppo", "td3", "sac"):
            kwargs = resolve_config(Args(algo=algo, env_id=env_id)).env_kwargs
            assert kwargs.get("split") == "train", (algo, env_id, kwargs)


def test_every_committed_agent_of_a_scored_env_was_trained_on_the_train_split() -> None:
    # bug caught: an agent trained on unsplit (or test) draws scored on the test split
    from medrob_gym.baselines.rl import shipped_agents
    from medrob_gym.baselines.sb3 import read_metadata

    from medrob_gym.leaderboard.grid import PROFILE_ENVS

    scored = [p for p, _ in shipped_agents() if read_metadata(p)["env_id"] in PROFILE_ENVS]
    assert {read_metadata(p)["env_id"] for p in scored} == set(PROFILE_ENVS)
    for path in scored:
        assert read_metadata(path)["env_kwargs"].get("split") == "train", path.name
