"""MedRob/Correlation-v0: checks, X-ray schedule and info contracts, oracle, a linear model."""

from __future__ import annotations

import pickle
import warnings
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import medrob_gym  # noqa: F401
from medrob_gym.envs.correlation import CorrelationEnv
from medrob_gym.errors import InvalidArgumentError


@pytest.mark.parametrize(
    "kwargs",
    [{}, {"axes": 3, "surrogate_axes": 3}, {"xray_interval_s": 1.0, "xray_delay_ms": 400.0}],
    ids=["default", "3d", "fast-xray"],
)
def test_check_env_on_correlation(kwargs: dict[str, Any]) -> None:
    env = gym.make("MedRob/Correlation-v0", **kwargs)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*infinity.*")
        check_env(env.unwrapped, skip_render_check=True)
        sb3_check_env(env.unwrapped, warn=False)


def _run(env: gym.Env[Any, Any], policy: Any, seed: int) -> list[dict[str, Any]]:
    _, info = env.reset(seed=seed)
    infos = [info]
    truncated = False
    while not truncated:
        _, _, _, truncated, info = env.step(policy(info))
        infos.append(info)
    return infos


def test_xray_schedule_and_info_contract() -> None:
    env = gym.make("MedRob/Correlation-v0", xray_interval_s=3.0, noise_mm=0.0)
    u = env.unwrapped
    assert u.latency_steps == 3 and u.xray_delay_steps == 3
    zero = np.zeros(1, np.float32)
    infos = _run(env, lambda info: zero, seed=0)
    first = infos[0]
    assert first["xray_history_mm"].shape == (6, 1)
    assert first["xray_history_surrogate_mm"].shape == (6, 1)
    np.testing.assert_allclose(first["reference_mm"], first["xray_history_mm"].mean(axis=0))
    assert not first["xray_new"]
    arrivals = [k for k, info in enumerate(infos) if info["xray_new"]]
    gaps = np.diff(arrivals) / u.sample_rate_hz
    assert 18 <= len(arrivals) <= 23  # ~60 s / 3 s
    assert gaps.min() >= 0.7 * 3.0 - 0.05 and gaps.max() <= 1.3 * 3.0 + 0.05
    # with equal delays, the surrogate at the X-ray's acquisition is the newest surrogate
    for k in arrivals:
        np.testing.assert_array_equal(infos[k]["xray_surrogate_mm"], infos[k]["surrogate_mm"])
    # between arrivals the newest X-ray is repeated (never NaN)
    for k in range(arrivals[0], arrivals[1]):
        np.testing.assert_array_equal(infos[k]["xray_mm"], infos[arrivals[0]]["xray_mm"])
    assert all(np.all(np.isfinite(i["xray_mm"])) for i in infos)
    # the X-ray shows the internal target at its acquisition (latency) time, +- noise 0.3 mm
    for k in arrivals[:5]:
        assert abs(infos[k]["xray_mm"][0] - infos[k - 3 + 1]["target_mm"][0]) < 1.5


def test_oracle_gets_reward_zero_and_hold_has_relative_rms_one() -> None:
    env = gym.make("MedRob/Correlation-v0", max_speed_mm_s=None)  # beam starts at the reference
    u = env.unwrapped

    def oracle(info: dict[str, Any]) -> np.ndarray:
        return (u._episode["target_mm"][u._i] - u.reference_mm) / u.scale_mm

    _run(env, oracle, seed=1)
    assert u.episode_metrics()["rmse_mm"] < 1e-9

    def hold(info: dict[str, Any]) -> np.ndarray:
        return u.prediction_to_action(info["xray_mm"])

    _run(env, hold, seed=1)
    assert u.episode_metrics()["relative_rms"] == pytest.approx(1.0, abs=1e-5)


def test_a_linear_correlation_model_beats_holding_the_xray() -> None:
    env = gym.make("MedRob/Correlation-v0")
    u = env.unwrapped
    for seed in range(3):
        _, info = env.reset(seed=seed)
        xs = list(info["xray_history_surrogate_mm"][:, 0])
        ys = list(info["xray_history_mm"][:, 0])
        truncated = False
        while not truncated:
            coef = np.polyfit(xs[-8:], ys[-8:], 1)
            pred = np.polyval(coef, info["surrogate_mm"][0])
            _, _, _, truncated, info = env.step(u.prediction_to_action([pred]))
            if info["xray_new"]:
                xs.append(info["xray_surrogate_mm"][0])
                ys.append(info["xray_mm"][0])
        assert u.episode_metrics()["relative_rms"] < 0.6


def test_same_seed_same_episode_and_pickling() -> None:
    a = _run(gym.make("MedRob/Correlation-v0"), lambda i: np.zeros(1, np.float32), seed=3)
    b = _run(gym.make("MedRob/Correlation-v0"), lambda i: np.zeros(1, np.float32), seed=3)
    c = _run(gym.make("MedRob/Correlation-v0"), lambda i: np.zeros(1, np.float32), seed=4)
    np.testing.assert_array_equal([i["surrogate_mm"] for i in a], [i["surrogate_mm"] for i in b])
    assert not np.allclose(a[0]["surrogate_mm"], c[0]["surrogate_mm"])
    env = gym.make("MedRob/Correlation-v0")
    env.reset(seed=5)
    env.step(np.zeros(1, np.float32))
    clone = pickle.loads(pickle.dumps(env))
    for _ in range(30):
        o1, r1, *_ = env.step(np.full(1, 0.1, np.float32))
        o2, r2, *_ = clone.step(np.full(1, 0.1, np.float32))
        np.testing.assert_array_equal(o1, o2)
        assert r1 == r2


def test_render_and_bad_arguments() -> None:
    env = gym.make("MedRob/Correlation-v0", render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(100):
        env.step(env.action_space.sample())
    frame = env.render()
    assert frame.shape[2] == 3 and frame.dtype == np.uint8
    with pytest.raises(InvalidArgumentError, match="xray_memory"):
        CorrelationEnv(xray_memory=10, initial_xrays=4)
    with pytest.raises(InvalidArgumentError, match="xray_interval_s"):
        CorrelationEnv(xray_interval_s=0.0)


@pytest.mark.parametrize(
    ("kwargs", "spread"),
    [
        # unlimited speed, 3 axes, actions within 2 units (40 mm) per axis of holding the
        # X-ray: the 50 mm clip is active on some steps, inactive on others
        ({"axes": 3, "max_speed_mm_s": None}, 2.0),
        # the default speed limit and a 5 mm clip
        ({"max_error_mm": 5.0}, 0.05),
    ],
    ids=["unlimited-3d", "speed-limit-small-clip"],
)
def test_reward_is_minus_the_clipped_beam_error_on_every_step(
    kwargs: dict[str, Any], spread: float
) -> None:
    """The documented reward ``-min(|y[k] - b[k]|, max_error_mm)`` and info on every step,
    against a beam simulated here from the actions (``command = reference + action *
    scale_mm``, unclipped; at most ``max_speed_mm_s / rate`` per axis and step)."""
    env = gym.make("MedRob/Correlation-v0", episode_s=10.0, **kwargs)
    u = env.unwrapped
    max_error = kwargs.get("max_error_mm", 50.0)
    speed = kwargs.get("max_speed_mm_s", 200.0)
    limit = np.inf if speed is None else speed / u.sample_rate_hz
    rng = np.random.default_rng(0)
    _, info = env.reset(seed=2)
    beam = u.reference_mm.copy()  # the beam starts at the reference
    distances: list[float] = []
    nopred: list[float] = []
    truncated = False
    while not truncated:
        newest_xray = info["xray_mm"].copy()
        # around the newest X-ray (a sensible estimate) plus noise, often outside the box
        noise = rng.uniform(-spread, spread, u.params.axes)
        action = (u.prediction_to_action(newest_xray) + noise).astype(np.float32)
        command = u.reference_mm + action.astype(np.float64) * u.scale_mm
        beam = np.clip(command, beam - limit, beam + limit)
        obs, reward, _, truncated, info = env.step(action)
        distance = float(np.linalg.norm(info["target_mm"] - beam))
        # bugs caught: a wrong error (not Euclidean, not in mm, the beam not the commanded /
        # speed-limited position, actions clipped to the box although documented as not)
        assert info["abs_error_mm"] == pytest.approx(distance, rel=1e-9, abs=1e-9)
        # bugs caught: a reward scaled (e.g. x scale_mm), clipped at another value (e.g.
        # 0.5 * max_error_mm) or of the wrong sign
        assert reward == pytest.approx(-min(info["abs_error_mm"], max_error), rel=1e-12)
        assert -max_error <= reward <= 0.0
        # the observation's beam entry is b[k] (action units) for the next decision
        np.testing.assert_allclose(
            u.reference_mm + obs[-u.params.axes :] * u.scale_mm, beam, rtol=1e-5, atol=1e-4
        )
        # bug caught: a no-prediction baseline other than holding the newest X-ray
        assert info["no_prediction_error_mm"] == pytest.approx(
            np.linalg.norm(info["target_mm"] - newest_xray), rel=1e-9, abs=1e-12
        )
        distances.append(info["abs_error_mm"])
        nopred.append(info["no_prediction_error_mm"])
    # every regime was exercised: below half the clip, between half and the clip (where a
    # clip at 0.5 * max_error_mm differs), clipped
    counts = np.histogram(np.array(distances) / max_error, [0.0, 0.5, 1.0, np.inf])[0]
    assert np.all(counts >= 10), counts
    # bugs caught: metrics not the RMS of the step errors / of the hold-the-X-ray errors
    m = u.episode_metrics()
    rmse = np.sqrt(np.mean(np.square(distances)))
    assert m["rmse_mm"] == pytest.approx(rmse, rel=1e-9)
    assert m["relative_rms"] == pytest.approx(rmse / np.sqrt(np.mean(np.square(nopred))), rel=1e-9)
