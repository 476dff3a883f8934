"""The native vector Tracking env equals N single envs, step by step (autoreset included)."""

from __future__ import annotations

import pickle
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import VectorEnv

import medrob_gym  # noqa: F401
from medrob_gym.envs.tracking_vector import TrackingVectorEnv
from medrob_gym.errors import InvalidArgumentError


def _compare(
    kwargs: dict[str, Any],
    n_envs: int = 3,
    steps: int = 200,
    seed: int = 10,
    env_id: str = "MedRob/Tracking-v0",
) -> None:
    """Sub-env e of the vector env of ``env_id`` equals a single env of it seeded ``seed + e``."""
    venv = gym.make_vec(env_id, num_envs=n_envs, vectorization_mode="vector_entry_point", **kwargs)
    assert isinstance(venv.unwrapped, TrackingVectorEnv)
    singles = [gym.make(env_id, **kwargs) for _ in range(n_envs)]
    causal = env_id != "MedRob/Tracking-v0"
    obs_v, info_v = venv.reset(seed=seed)
    for e, env in enumerate(singles):
        obs, info = env.reset(seed=seed + e)
        np.testing.assert_array_equal(obs, obs_v[e])
        np.testing.assert_array_equal(info["measurement_mm"], info_v["measurement_mm"][e])
        assert ("measurement_age_ms" in info) == causal == ("measurement_age_ms" in info_v)
        if causal:
            assert info["measurement_age_ms"] == info_v["measurement_age_ms"][e]
    rng = np.random.default_rng(0)
    ended = [False] * n_envs
    resets = 0
    for t in range(steps):
        actions = rng.uniform(-1, 1, venv.action_space.shape).astype(np.float32)
        obs_v, rew_v, term_v, trunc_v, info_v = venv.step(actions)
        for e, env in enumerate(singles):
            if ended[e]:  # NEXT_STEP autoreset: this step resets, the action is ignored
                obs, info = env.reset()
                rew, term, trunc = 0.0, False, False
                resets += 1
            else:
                obs, rew, term, trunc, info = env.step(actions[e])
                assert info["target_mm"] == pytest.approx(info_v["target_mm"][e], abs=0)
                assert info["abs_error_mm"] == pytest.approx(info_v["abs_error_mm"][e], rel=1e-12)
            ended[e] = trunc
            np.testing.assert_array_equal(obs, obs_v[e], err_msg=f"step {t} env {e}")
            assert rew == pytest.approx(rew_v[e], rel=1e-12, abs=1e-12)
            assert (term, trunc) == (term_v[e], trunc_v[e])
            np.testing.assert_array_equal(info["measurement_mm"], info_v["measurement_mm"][e])
            if causal:  # the age of the next decision's measurement (a new episode's first)
                assert info["measurement_age_ms"] == pytest.approx(
                    info_v["measurement_age_ms"][e], rel=1e-12
                ), f"step {t} env {e}"
    assert resets > 0  # the comparison went through autoresets


@pytest.mark.parametrize(
    "kwargs",
    [
        {"episode_s": 3.0},
        {"episode_s": 2.0, "axes": 3, "latency_ms": 0.0},
        {"dataset": "extmarker", "episode_s": 4.0, "history": 5},
        {"episode_s": 2.5, "max_speed_mm_s": 20.0, "noise_mm": 0.0},
        {"episode_s": 2.0, "synthetic_patients": None},
        {"episode_s": 3.0, "max_episode_steps": 20},
        {"episode_s": 2.0, "split": "train"},
        {"dataset": "extmarker", "episode_s": 3.0, "split": "test"},
        {"episode_s": 2.0, "split": "train", "breathing": "extmarker"},
        {"episode_s": 2.0, "synthetic_patients": None, "breathing": "extmarker"},
    ],
    ids=[
        "synthetic",
        "3d-zero-latency",
        "extmarker",
        "slow-robot",
        "fresh-synthesis",
        "time-limit",
        "split-train",
        "extmarker-split-test",
        "prior-extmarker",
        "prior-extmarker-fresh",
    ],
)
def test_vector_env_equals_single_envs(kwargs: dict[str, Any]) -> None:
    _compare(kwargs)


def test_vector_env_equals_single_envs_out_of_step(tmp_path: Path) -> None:
    # traces of different lengths: episodes end at different steps, so the envs drift apart
    # and the vector env reads through index arrays instead of slices
    for name, seconds in (("short", 2.0), ("long", 3.3)):
        t = np.arange(0.0, seconds, 0.05)
        np.savetxt(tmp_path / f"{name}.csv", np.c_[t, 4 * np.sin(2 * t)], delimiter=",")
    _compare({"dataset": tmp_path, "history": 4, "episode_s": 100.0}, n_envs=4, steps=300)


def test_vector_env_spaces_and_seeds() -> None:
    venv = TrackingVectorEnv(num_envs=4, axes=3)
    assert isinstance(venv, VectorEnv)
    assert venv.observation_space.shape == (4, 17 * 3)
    assert venv.action_space.shape == (4, 3)
    a, _ = venv.reset(seed=[1, 2, 3, 4])
    b, _ = venv.reset(seed=1)
    np.testing.assert_array_equal(a, b)  # seed s seeds sub-env e with s + e
    assert not np.array_equal(b[0], b[1])
    with pytest.raises(InvalidArgumentError, match="seed"):
        venv.reset(seed=[1, 2])


def test_prediction_to_action_round_trip() -> None:
    venv = TrackingVectorEnv(num_envs=2)
    _, info = venv.reset(seed=0)
    pred = info["measurement_mm"] + np.array([[1.0], [-2.0]])
    np.testing.assert_allclose(
        venv.action_to_prediction(venv.prediction_to_action(pred)), pred, atol=1e-5
    )


def test_vector_env_pickles() -> None:
    venv = TrackingVectorEnv(num_envs=2, episode_s=2.0)
    venv.reset(seed=0)
    venv.step(np.zeros((2, 1), np.float32))
    clone = pickle.loads(pickle.dumps(venv))
    for _ in range(60):
        a = np.full((2, 1), 0.2, np.float32)
        o1, r1, *_ = venv.step(a)
        o2, r2, *_ = clone.step(a)
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(r1, r2)
