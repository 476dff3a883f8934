"""Predictors as policies in MedRob/Tracking-v0 (and correlation models in Correlation-v0)."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from medrob_gym.baselines.agent import play_episode
from medrob_gym.baselines.registry import agents_for, make_agent

import medrob_gym  # noqa: F401
from medrob_gym.envs.task import task_of
from medrob_gym.predictors import PREDICTORS

TRACKING = "MedRob/Tracking-v0"


def run_episode(env: gym.Env[Any, Any], agent: Any, seed: int) -> dict[str, float]:
    return play_episode(env, agent, seed).metrics


def test_every_predictor_is_registered_on_tracking() -> None:
    specs = agents_for(TRACKING)
    assert set(PREDICTORS) <= set(specs)
    assert specs["none"].kind == "reference"


#: relative RMS of each predictor agent on test_predictor_agents_run_and_none_is_the_reference's
#: episode (Tracking, 20 s, 200 ms latency, seed 3), measured 25 Dec 2026
MEASURED_RELATIVE_RMS = {
    "none": 1.0,
    "mulin": 0.2603,
    "lms": 1.0479,
    "nlms": 0.4194,
    "rls": 0.3839,
    "ridge": 0.6428,
    "kalman": 0.4687,
    "fast-lane": 0.2839,
    "gru": 0.4627,
}


@pytest.mark.parametrize("name", [n for n in PREDICTORS if n != "svr"])
def test_predictor_agents_run_and_none_is_the_reference(name: str) -> None:
    env = gym.make(TRACKING, episode_s=20.0, latency_ms=200.0, max_speed_mm_s=None)
    m = run_episode(env, make_agent(TRACKING, name), seed=3)
    # each predictor's own bound, ~15 % above its relative RMS on this episode (measured 25 Dec
    # 2026); a predictor with a 1 mm bias or a sign error is 1.5-3x worse than none on this
    # 2.5 mm-RMSE episode, a wrong Q or a lag off by one sample costs more than 15 % here
    assert m["relative_rms"] < MEASURED_RELATIVE_RMS[name] * 1.15
    if name == "none":
        assert m["relative_rms"] == pytest.approx(1.0, abs=1e-12)
    again = run_episode(env, make_agent(TRACKING, name), seed=3)
    assert again == m  # same seed, same episode, same agent: same numbers


@pytest.mark.parametrize("name", ["nlms", "fast-lane", "rls"])
def test_adaptive_predictors_beat_no_prediction(name: str) -> None:
    env = gym.make(TRACKING, episode_s=40.0, latency_ms=200.0, max_speed_mm_s=None)
    m = run_episode(env, make_agent(TRACKING, name), seed=1)
    assert m["relative_rms"] < 0.8


def test_agent_commands_the_predictor_output() -> None:
    from medrob_gym.baselines.tracking import PredictorAgent

    from medrob_gym.predictors import make_predictor

    env = gym.make(TRACKING, episode_s=8.0, latency_ms=150.0, max_speed_mm_s=None, axes=3)
    obs, info = env.reset(seed=0)
    agent = PredictorAgent("nlms", warm_start=False, mu=0.2)
    agent.reset(task_of(env), seed=0)
    u = env.unwrapped
    ref = make_predictor("nlms", u.latency_steps, u.sample_rate_hz, mu=0.2)
    checked = 0
    for _ in range(150):
        action = agent.act(obs, {"measurement_mm": info["measurement_mm"]})
        expected = ref.update(info["measurement_mm"])  # only the measurement is used
        if np.all(np.abs(action) < 1.0):  # not clipped to the action box
            np.testing.assert_allclose(u.action_to_prediction(action), expected, atol=1e-4)
            checked += 1
        obs, _, _, _, info = env.step(action)
    assert checked > 100


# ------------------------------------------------------------------------------ Correlation-v0
CORRELATION = "MedRob/Correlation-v0"


class ContractCorrelationEnv(gym.Env[np.ndarray, np.ndarray]):
    """A minimal env with exactly the Correlation-v0 agent contract (measurements surrogate_mm,
    xray_new, xray_mm, xray_surrogate_mm, reference_mm; task sample_rate_hz, latency_steps,
    scale_mm): the agent logic is tested against the contract, independently of the real env's
    physics."""

    measurement_keys = ("surrogate_mm", "xray_new", "xray_mm", "xray_surrogate_mm", "reference_mm")
    task_params = {"sample_rate_hz": 10.0, "latency_steps": 2, "scale_mm": 20.0}  # noqa: RUF012

    def __init__(self, hysteresis_mm: float = 3.0) -> None:
        self.sample_rate_hz = 10.0
        self.latency_steps = 2
        self.hysteresis_mm = hysteresis_mm
        self.action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (1,), np.float32)

    def _signals(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        phase = 2 * np.pi * 0.25 * k / self.sample_rate_hz
        s = np.array([10.0 * np.sin(phase)])
        target = np.array([0.08 * s[0] ** 2 + 0.5 * s[0] + self.hysteresis_mm * np.cos(phase)])
        return s, target

    def _info(self) -> dict[str, Any]:
        k = self._k
        new = k >= self.latency_steps and k % 5 == 0
        s_acq, t_acq = self._signals(k - self.latency_steps)
        return {
            "surrogate_mm": self._signals(k - self.latency_steps)[0],
            "xray_new": new,
            "xray_mm": t_acq if new else np.full(1, np.nan),
            "xray_surrogate_mm": s_acq if new else np.full(1, np.nan),
        }

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):  # type: ignore[override]
        super().reset(seed=seed)
        self._k, self._err, self._ref = 0, [], []
        return np.zeros(1, np.float32), {**self._info(), "reference_mm": np.zeros(1)}

    def prediction_to_action(self, pred_mm: Any) -> np.ndarray:
        return np.clip(np.asarray(pred_mm, dtype=np.float64) / 20.0, -1, 1).astype(np.float32)

    def step(self, action: Any):  # type: ignore[override]
        commanded = np.asarray(action, dtype=np.float64) * 20.0
        target = self._signals(self._k)[1]
        self._err.append(float(np.abs(commanded - target)[0]))
        self._k += 1
        return np.zeros(1, np.float32), 0.0, False, self._k >= 350, self._info()

    def episode_metrics(self) -> dict[str, float]:
        return {"rmse_mm": float(np.sqrt(np.mean(np.square(self._err[100:]))))}


def test_correlation_agents_are_registered() -> None:
    assert {"linear", "polynomial", "svr"} <= set(agents_for(CORRELATION))


def test_correlation_agents_follow_the_target_and_svr_handles_hysteresis() -> None:
    env = ContractCorrelationEnv()
    rmse = {
        name: run_episode(env, make_agent(CORRELATION, name), seed=0)["rmse_mm"]
        for name in ("linear", "polynomial", "svr")
    }
    amplitude = 0.5 * 10.0 + 3.0  # rough size of the target's excursion
    assert all(v < amplitude for v in rmse.values())
    assert rmse["svr"] < rmse["linear"]
    assert rmse["polynomial"] < rmse["linear"]


@pytest.mark.parametrize("name", ["linear", "polynomial", "svr"])
def test_correlation_agents_on_the_real_env_beat_holding_the_xray(name: str) -> None:
    env = gym.make(CORRELATION, episode_s=40.0)
    m = run_episode(env, make_agent(CORRELATION, name), seed=0)
    assert m["relative_rms"] < 0.8  # vs holding the newest X-ray position
