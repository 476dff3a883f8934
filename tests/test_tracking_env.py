"""MedRob/Tracking-v0: API checks, timing semantics, determinism, metrics, docs."""

from __future__ import annotations

import pickle
import warnings
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import medrob_gym  # noqa: F401
from medrob_gym.envs.tracking import TrackingEnv
from medrob_gym.errors import InvalidArgumentError

SHORT = {"episode_s": 5.0}


def _quiet_check(env: gym.Env[Any, Any]) -> None:
    with warnings.catch_warnings():
        # unbounded observation boxes are intended (see the docstring)
        warnings.filterwarnings("ignore", message=".*infinity.*")
        check_env(env.unwrapped, skip_render_check=True)
        sb3_check_env(env.unwrapped, warn=False)


@pytest.mark.parametrize(
    "kwargs",
    [
        {},
        {"axes": 3},
        {"dataset": "extmarker"},
        {"dataset": "extmarker", "axes": 3, "latency_ms": 0.0, "history": 4},
        {"sample_rate_hz": 10.0, "latency_ms": 300.0, "max_speed_mm_s": None},
    ],
    ids=["default", "3d", "extmarker", "extmarker-3d", "10hz"],
)
def test_check_env_on_tracking(kwargs: dict[str, Any]) -> None:
    _quiet_check(gym.make("MedRob/Tracking-v0", **kwargs))


def test_check_env_on_a_folder_of_user_traces(tmp_path: Path) -> None:
    t = np.arange(0, 30, 0.05)
    np.savetxt(tmp_path / "mine.csv", np.c_[t, 5 * np.sin(t)], delimiter=",", header="time,x")
    env = gym.make("MedRob/Tracking-v0", dataset=tmp_path)
    _quiet_check(env)
    with pytest.raises(InvalidArgumentError, match="3-D traces"):
        gym.make("MedRob/Tracking-v0", dataset=tmp_path, axes=3)


def test_defaults_and_contract_attributes() -> None:
    env = gym.make("MedRob/Tracking-v0")
    u = env.unwrapped
    assert u.sample_rate_hz == 26.0
    assert u.latency_steps == 3  # 115 ms at 26 Hz
    assert env.observation_space.shape == (17,)
    assert env.action_space.shape == (1,)
    _, info = env.reset(seed=0)
    assert info["measurement_mm"].shape == (1,)
    steps = 0
    truncated = False
    while not truncated:
        _, _, terminated, truncated, info = env.step(env.action_space.sample())
        assert not terminated
        steps += 1
    assert steps == 60 * 26
    assert set(info) >= {"measurement_mm", "target_mm", "abs_error_mm", "no_prediction_error_mm"}


def _oracle_action(u: TrackingEnv) -> np.ndarray:
    # the true target one latency ahead of the newest measurement, as an exact float64 action
    return (u._target_mm[u._i] - u._newest_mm[u._i]) / u.scale_mm


@pytest.mark.parametrize("kwargs", [{}, {"axes": 3}, {"dataset": "extmarker", "latency_ms": 500}])
def test_oracle_gets_reward_zero(kwargs: dict[str, Any]) -> None:
    env = gym.make("MedRob/Tracking-v0", **kwargs)
    u = env.unwrapped
    env.reset(seed=1)
    rewards = []
    truncated = False
    while not truncated:
        _, r, _, truncated, _ = env.step(_oracle_action(u))
        rewards.append(r)
    assert max(abs(r) for r in rewards) < 1e-9
    m = u.episode_metrics()
    assert m["rmse_mm"] < 1e-9 and m["relative_rms"] < 1e-9


def test_oracle_through_prediction_to_action_is_float32_exact() -> None:
    env = gym.make("MedRob/Tracking-v0")
    u = env.unwrapped
    env.reset(seed=2)
    for _ in range(200):
        action = u.prediction_to_action(u._target_mm[u._i])
        assert action.dtype == np.float32 and env.action_space.contains(action)
        _, r, _, _, _ = env.step(action)
        assert abs(r) < 1e-5  # float32 rounding of the action only


def test_no_prediction_at_zero_latency_is_exact() -> None:
    env = gym.make("MedRob/Tracking-v0", latency_ms=0.0, noise_mm=0.0)
    env.reset(seed=3)
    for _ in range(500):
        _, r, _, _, info = env.step(np.zeros(1, np.float32))
        assert r == 0.0 and info["abs_error_mm"] == 0.0


def test_no_prediction_policy_has_relative_rms_one() -> None:
    env = gym.make("MedRob/Tracking-v0")
    u = env.unwrapped
    env.reset(seed=4)
    for _ in range(600):
        _, _, _, _, info = env.step(np.zeros(1, np.float32))
        assert info["abs_error_mm"] == pytest.approx(info["no_prediction_error_mm"], abs=1e-12)
    m = u.episode_metrics()
    assert m["relative_rms"] == pytest.approx(1.0)
    assert m["rmse_mm"] > 0.3  # the latency costs millimetres
    assert m["steps"] == 600.0


def test_measurements_are_the_target_one_latency_late() -> None:
    env = gym.make("MedRob/Tracking-v0", noise_mm=0.0, latency_ms=200.0)
    u = env.unwrapped
    lat = u.latency_steps
    assert lat == 5
    _, info = env.reset(seed=5)
    measured, targets = [info["measurement_mm"].copy()], []
    for _ in range(50):
        _, _, _, _, info = env.step(np.zeros(1, np.float32))
        targets.append(info["target_mm"].copy())
        measured.append(info["measurement_mm"].copy())
    # the measurement of decision k is the target of decision k - lat
    np.testing.assert_array_equal(np.array(measured[lat:50]), np.array(targets[: 50 - lat]))


def test_observation_layout_and_scaling() -> None:
    env = gym.make("MedRob/Tracking-v0", noise_mm=0.0, latency_ms=0.0, history=4)
    u = env.unwrapped
    obs, info = env.reset(seed=6)
    newest = info["measurement_mm"]
    np.testing.assert_allclose(obs[-1], 0.0)  # the beam starts at the newest measurement
    action = np.array([0.3], np.float32)
    obs, _, _, _, info2 = env.step(action)
    beam = newest + 0.3 * u.scale_mm  # well below the speed limit
    np.testing.assert_allclose(obs[-1], (beam - info2["measurement_mm"]) / u.scale_mm, atol=1e-6)
    np.testing.assert_allclose(u.beam_mm, beam, atol=1e-9)
    # entry history-1 (the newest of the older samples) is decision 0's newest measurement
    np.testing.assert_allclose(obs[3], (newest - info2["measurement_mm"]) / u.scale_mm, atol=1e-6)


def test_speed_limit_bounds_the_beam_motion() -> None:
    env = gym.make("MedRob/Tracking-v0", max_speed_mm_s=26.0, noise_mm=0.0)  # 1 mm per step
    u = env.unwrapped
    env.reset(seed=7)
    before = u.beam_mm.copy()
    env.step(np.ones(1, np.float32) * 5.0)  # commands 50 mm ahead
    np.testing.assert_allclose(u.beam_mm - before, 1.0, atol=1e-9)


def test_reward_is_clipped_at_max_error() -> None:
    env = gym.make("MedRob/Tracking-v0", max_error_mm=2.0, max_speed_mm_s=None)
    env.reset(seed=8)
    _, r, _, _, info = env.step(np.full(1, 100.0, np.float32))  # 1000 mm off
    assert r == -2.0 and info["abs_error_mm"] > 900.0


def test_same_seed_same_episode_different_seed_differs() -> None:
    def run(seed: int, **kw: Any) -> tuple[np.ndarray, np.ndarray]:
        env = gym.make("MedRob/Tracking-v0", **kw, **SHORT)
        obs, _ = env.reset(seed=seed)
        rng = np.random.default_rng(0)
        out, rew = [obs], []
        for _ in range(100):
            obs, r, _, trunc, _ = env.step(rng.uniform(-1, 1, env.action_space.shape))
            out.append(obs)
            rew.append(r)
            if trunc:
                out.append(env.reset()[0])
        return np.array(out), np.array(rew)

    for kw in ({}, {"dataset": "extmarker"}):
        a, b, c = run(11, **kw), run(11, **kw), run(12, **kw)
        np.testing.assert_array_equal(a[0], b[0])
        np.testing.assert_array_equal(a[1], b[1])
        assert not np.allclose(a[0], c[0])


def test_synthetic_patients_are_shared_and_episodes_vary() -> None:
    a = TrackingEnv()
    b = TrackingEnv()
    assert a._traces is b._traces and len(a._traces) == 64  # one cached bank per process
    assert all(t.target.duration_s >= 600.0 for t in a._traces)
    periods = {round(float(np.ptp(t.target.position_mm)), 3) for t in a._traces}
    assert len(periods) == 64  # every patient breathes differently
    a.reset(seed=0)
    b.reset(seed=1)
    assert not np.allclose(a._target_mm[:100], b._target_mm[:100])
    fresh = TrackingEnv(synthetic_patients=None)
    assert fresh._traces is None
    fresh.reset(seed=0)
    assert fresh._n == 1560


def test_extmarker_episodes_end_with_their_trace() -> None:
    env = gym.make("MedRob/Tracking-v0", dataset="extmarker", episode_s=10_000.0)
    u = env.unwrapped
    lengths = set()
    for seed in range(4):
        env.reset(seed=seed)
        lengths.add(u._n)
    longest = max(len(t.target.t_s) for t in u._traces)
    assert max(lengths) < longest and len(lengths) > 1


def test_pickling_mid_episode_continues_identically() -> None:
    env = gym.make("MedRob/Tracking-v0", dataset="extmarker", axes=3)
    env.reset(seed=9)
    for _ in range(10):
        env.step(env.action_space.sample())
    clone = pickle.loads(pickle.dumps(env))
    a = np.full(3, 0.1, np.float32)
    for _ in range(20):
        o1, r1, *_ = env.step(a)
        o2, r2, *_ = clone.step(a)
        np.testing.assert_array_equal(o1, o2)
        assert r1 == r2


def test_render_rgb_array() -> None:
    env = gym.make("MedRob/Tracking-v0", render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(30):
        env.step(env.action_space.sample())
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.std() > 10  # something is drawn
    with pytest.raises(InvalidArgumentError, match="render_mode"):
        TrackingEnv(render_mode="human")


def test_invalid_arguments_raise_clear_errors() -> None:
    with pytest.raises(InvalidArgumentError, match="axes"):
        TrackingEnv(axes=2)
    with pytest.raises(InvalidArgumentError, match="latency_ms"):
        TrackingEnv(latency_ms=-5.0)
    with pytest.raises(InvalidArgumentError, match="history"):
        TrackingEnv(history=0)
    with pytest.raises(InvalidArgumentError, match="dataset: 'nope' is neither"):
        TrackingEnv(dataset="nope")


def test_step_after_the_end_raises() -> None:
    env = TrackingEnv(episode_s=0.5)
    env.reset(seed=0)
    for _ in range(13):
        env.step(np.zeros(1, np.float32))
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(1, np.float32))
