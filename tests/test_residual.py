"""Residual policies (medrob_gym.baselines.residual): the wrapper, its vector version, training
through ``medrob train`` and the leaderboard replay all compute the same actions."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from medrob_gym.baselines.agent import play_episode
from medrob_gym.baselines.registry import agents_for, make_agent
from medrob_gym.baselines.residual import (
    RESIDUAL_WRAPPER,
    ResidualCore,
    ResidualVectorWrapper,
    ResidualWrapper,
    agent_name,
    residual_spec,
)
from medrob_gym.baselines.sb3 import SB3Agent

from medrob_gym.envs.task import task_of
from medrob_gym.errors import ConfigError, InvalidArgumentError
from medrob_gym.rl.config import load_config
from medrob_gym.rl.evaluate import EVAL_SEED, evaluate_agent, read_metadata
from medrob_gym.rl.train import Args, TrainResult, native_vector_env, train

ENV = "MedRob/Teleop-v1"
BASE = "wflc+kalman"
#: short episodes: the tests cross episode ends cheaply
STEPS = 30


def _env() -> gym.Env[Any, Any]:
    return gym.make(ENV, max_episode_steps=STEPS)


def _env_of(env_id: str) -> gym.Env[Any, Any]:
    return gym.make(env_id, max_episode_steps=STEPS)


def _train(
    tmp_path: Path, env_id: str, timesteps: int, *, export: Path | None = None, **hyper: Any
) -> TrainResult:
    """A tiny ``medrob train`` run (one PPO update) on short episodes."""
    hyperparams = {
        "n_steps": 16,
        "batch_size": 16,
        "n_epochs": 1,
        "env_kwargs": {"max_episode_steps": STEPS},
        "policy_kwargs": {"log_std_init": 0.0},
        **hyper,
    }
    args = Args(
        algo="ppo",
        env_id=env_id,
        timesteps=timesteps,
        out=tmp_path,
        eval_freq=10_000,
        eval_episodes=2,
        progress_bar=False,
        hyperparams=hyperparams,
        export=export,
    )
    return train(args)


def test_zero_residual_is_the_base_agent() -> None:
    """With a zero correction the wrapped env plays exactly the base agent's episode (its
    return and metrics, bit for bit), and the appended entries are the base's actions.
    Catches the base fed the augmented observation or an unfiltered info, or a base agent
    not reset between episodes (the second episode would differ)."""
    for seed in (3, 4):
        direct = play_episode(_env(), make_agent(ENV, BASE), seed)
        env = ResidualWrapper(_env(), BASE, 0.1)
        obs, _ = env.reset(seed=seed)
        base, task = make_agent(ENV, BASE), task_of(_env())
        bare = _env()
        bare_obs, info = bare.reset(seed=seed)
        base.reset(task, seed=seed)
        total, done = 0.0, False
        while not done:
            want = base.act(bare_obs, task.measurements(info))
            np.testing.assert_array_equal(obs[-2:], np.clip(want, -1, 1).astype(np.float32))
            np.testing.assert_array_equal(obs[:-2], bare_obs)
            obs, reward, terminated, truncated, _ = env.step(np.zeros(2, np.float32))
            bare_obs, _, _, _, info = bare.step(want)
            total += float(reward)
            done = terminated or truncated
        assert total == pytest.approx(direct.total, abs=0, rel=0)
        assert env.unwrapped.episode_metrics() == direct.metrics


def test_the_correction_is_scaled_by_the_half_width_and_clipped() -> None:
    """action = clip(base + scale * a): catches a missing scale, a sign error, or a residual
    not clipped to [-1, 1] before scaling."""
    task = task_of(_env())
    core = ResidualCore(task, BASE, 0.25)
    env = _env()
    obs, info = env.reset(seed=1)
    core.reset(seed=1)
    core.observe(obs, info)
    base = core.base_action_
    assert base is not None
    np.testing.assert_allclose(
        core.action([0.4, -0.8]), base + 0.25 * np.array([0.4, -0.8]), atol=1e-7
    )
    np.testing.assert_allclose(
        core.action([5.0, -5.0]), np.clip(base + np.array([0.25, -0.25]), -1, 1), atol=1e-7
    )
    assert core.observation_space(env.observation_space).shape == (33,)
    assert core.action_space.shape == (2,)


@pytest.mark.parametrize(
    ("env_id", "base", "vector_kwargs"),
    [
        (ENV, BASE, {}),
        # Tracking's vector env takes an argument its single env does not (autoreset_mode)
        ("MedRob/Tracking-v1", "rls", {"autoreset_mode": AutoresetMode.SAME_STEP}),
    ],
    ids=["teleop", "tracking"],
)
def test_vector_wrapper_equals_sync_vector_env_of_wrapped_envs(
    env_id: str, base: str, vector_kwargs: dict[str, Any]
) -> None:
    """A native vector env under ResidualVectorWrapper equals gymnasium's SyncVectorEnv (same
    step autoreset) of ResidualWrapper single envs, through two episode ends: observations,
    rewards, flags and final observations. Catches the final observation without its base
    action (or with the new episode's), a base agent not reset at an autoreset, and the task
    built from a single env given the vector env's own arguments."""
    n = 3
    sync = SyncVectorEnv(
        [
            lambda: ResidualWrapper(gym.make(env_id, max_episode_steps=STEPS), base, 0.1)
            for _ in range(n)
        ],
        autoreset_mode=AutoresetMode.SAME_STEP,
    )
    vector = gym.make_vec(
        env_id,
        num_envs=n,
        vectorization_mode="vector_entry_point",
        max_episode_steps=STEPS,
        **vector_kwargs,
    )
    native = ResidualVectorWrapper(vector, base, 0.1)
    assert native.single_observation_space == sync.single_observation_space
    a_obs, _ = sync.reset(seed=11)
    b_obs, _ = native.reset(seed=11)
    np.testing.assert_allclose(b_obs, a_obs, atol=1e-6)
    rng = np.random.default_rng(0)
    dims = sync.single_action_space.shape
    assert dims is not None
    ends = 0
    for step in range(2 * STEPS + 5):
        act = rng.uniform(-1, 1, (n, *dims)).astype(np.float32)
        a = sync.step(act)
        b = native.step(act)
        np.testing.assert_allclose(b[0], a[0], atol=1e-6, err_msg=f"obs, step {step}")
        np.testing.assert_allclose(b[1], a[1], atol=1e-6, err_msg=f"reward, step {step}")
        np.testing.assert_array_equal(b[2], a[2])
        np.testing.assert_array_equal(b[3], a[3])
        if a[3].any():
            ends += 1
            for i in np.flatnonzero(a[3]):
                np.testing.assert_allclose(b[4]["final_obs"][i], a[4]["final_obs"][i], atol=1e-6)
    assert ends == 2


def test_residual_agent_trains_natively_and_replays_its_score_on_the_leaderboard(
    tmp_path: Path,
) -> None:
    """``medrob train`` with the residual wrapper runs on the native vector env, names the
    agent ``ppo-residual``, and the leaderboard agent (which sees no env) replays the stored
    evaluation exactly. Catches the replay without the base action, with the base stepped
    on the wrong info, or a residual applied twice."""
    wrapper = [{RESIDUAL_WRAPPER: {"base": BASE, "scale": 0.5}}]
    result = _train(tmp_path, ENV, 64, n_envs=2, env_wrapper=wrapper, export=tmp_path / "x")
    assert result.metadata["vec_env"] == "native" and result.metadata["name"] == "ppo-residual"
    assert result.run_dir.name == "ppo-residual-Teleop-v1-s0"
    path = tmp_path / "x" / "ppo-residual-Teleop-v1.zip"
    assert path.is_file()
    meta = read_metadata(path)
    env = gym.make(ENV, **meta["env_kwargs"])
    agent = SB3Agent(path)
    for i in range(2):
        record = play_episode(env, agent, EVAL_SEED + i)
        assert record.total == pytest.approx(meta["evaluation"]["returns"][i], rel=1e-6)
    # the policy matters: the same agent without its correction scores differently
    base = play_episode(env, make_agent(ENV, BASE), EVAL_SEED)
    assert base.total != pytest.approx(meta["evaluation"]["returns"][0], rel=1e-6)
    again, _ = evaluate_agent(path)
    assert again.returns == pytest.approx(meta["evaluation"]["returns"], rel=1e-6)


def test_shipped_residual_config_is_found_by_its_bare_name_and_trains_natively() -> None:
    cfg = load_config("ppo", ENV, "ppo-residual.yml")
    spec = residual_spec(cfg.env_wrapper)
    assert spec is not None and spec["base"] == BASE
    assert agents_for(ENV)[spec["base"]].kind == "classical"
    assert native_vector_env(cfg)
    assert agent_name("ppo", cfg.env_wrapper) == "ppo-residual" and agent_name("ppo") == "ppo"


@pytest.mark.parametrize(
    ("base", "scale", "message"),
    [
        ("wflc+nothing", 0.1, "is unknown on MedRob/Teleop-v1"),
        ("random", 0.1, "classical agents"),
        (BASE, 0.0, "(0, 1]"),
        (BASE, 1.5, "(0, 1]"),
        (BASE, "0.1", None),
        (BASE, True, "(0, 1]"),
    ],
)
def test_bad_base_or_scale_is_a_one_line_error(base: Any, scale: Any, message: str | None) -> None:
    if message is None:  # a numeric string is a number (YAML may give one)
        assert ResidualWrapper(_env(), base, scale).core.scale == 0.1
        return
    with pytest.raises(InvalidArgumentError, match=message.replace("(", r"\(").replace("]", r"\]")):
        ResidualWrapper(_env(), base, scale)


def test_residual_must_be_alone_and_needs_a_same_step_vector_env() -> None:
    with pytest.raises(InvalidArgumentError, match="only wrapper"):
        residual_spec(
            [{RESIDUAL_WRAPPER: {"base": BASE}}, "gymnasium.wrappers.NormalizeObservation"]
        )
    with pytest.raises(InvalidArgumentError, match="needs its base"):
        residual_spec([{RESIDUAL_WRAPPER: {"scale": 0.1}}])
    tracking = gym.make_vec(
        "MedRob/Tracking-v1", num_envs=2, vectorization_mode="vector_entry_point"
    )
    with pytest.raises(InvalidArgumentError, match="SAME_STEP"):
        ResidualVectorWrapper(tracking, "rls")


def test_an_agent_trained_through_another_wrapper_is_refused_by_the_leaderboard(
    tmp_path: Path,
) -> None:
    """Its policy expects what the wrapper made of the observation; the leaderboard plays the
    bare env, so replaying it would be silent garbage."""
    wrapper = ["gymnasium.wrappers.NormalizeObservation"]
    result = _train(tmp_path, "MedRob/Tracking-v1", 16, n_envs=1, env_wrapper=wrapper)
    with pytest.raises(InvalidArgumentError, match="cannot be replayed"):
        play_episode(_env_of("MedRob/Tracking-v1"), SB3Agent(result.agent_path), 0)


def test_a_bad_wrapper_in_a_config_is_a_config_error(tmp_path: Path) -> None:
    path = tmp_path / "ppo.yml"
    path.write_text(
        "MedRob/Teleop-v1:\n  env_wrapper:\n    - medrob_gym.baselines.residual.ResidualWrapper:"
        "\n        base_agent: wflc\n",
        encoding="utf-8",
    )
    with pytest.raises(ConfigError, match="does not take these arguments"):
        load_config("ppo", ENV, path)


def test_a_bad_residual_in_medrob_train_fails_before_the_run_folder(tmp_path: Path) -> None:
    """Catches the check moved after the folder is made (an empty run folder left behind)."""
    wrapper = [{RESIDUAL_WRAPPER: {"base": "kalmn", "scale": 0.1}}]
    with pytest.raises(InvalidArgumentError, match="'kalmn' is unknown"):
        _train(tmp_path / "runs", ENV, 16, n_envs=1, env_wrapper=wrapper)
    assert not (tmp_path / "runs").exists()
