"""Teleop agents: every registered one runs; cancellers cancel; compensators compensate."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from medrob_gym.baselines.registry import agents_for, make_agent
from medrob_gym.baselines.teleop import (
    AGENTS,
    JitterBuffer,
    MinJerkCompensator,
    SmithCompensator,
    TeleopAgent,
)

import medrob_gym  # noqa: F401
from medrob_gym.envs.task import task_of
from medrob_gym.errors import InvalidArgumentError

ENV_ID = "MedRob/Teleop-v0"


def _episode(agent, seed: int = 0, steps: int | None = None, **kwargs) -> dict[str, float]:
    env = gym.make(ENV_ID, **kwargs)
    obs, info = env.reset(seed=seed)
    task = task_of(env)
    agent.reset(task, seed=seed)
    n = 0
    while True:
        action = agent.act(obs, task.measurements(info))
        assert env.action_space.contains(action)
        obs, _, term, trunc, info = env.step(action)
        n += 1
        if term or trunc or (steps is not None and n >= steps):
            break
    return env.unwrapped.episode_metrics()


def test_every_agent_is_registered_and_runs() -> None:
    specs = agents_for(ENV_ID)
    for name, _, _ in AGENTS:
        assert name in specs
        m = _episode(make_agent(ENV_ID, name), steps=300)
        # 0.06-0.35 mm on these 300 steps (passthrough 0.24); a 0.5 mm setpoint bias, a sign
        # error or a swapped axis is an error of the size of the motion, several mm
        assert m["rmse_mm"] < 0.5, name


@pytest.fixture(scope="module")
def default_runs() -> dict[str, dict[str, float]]:
    # one full default episode (100 ms delay, 10 ms jitter, 100 µm tremor) per agent
    names = ("passthrough", "lowpass", "wflc", "bmflc", "wflc+smith")
    return {n: _episode(make_agent(ENV_ID, n), seed=11) for n in names}


def test_wflc_reduces_tremor_by_more_than_67_percent(default_runs) -> None:
    assert default_runs["passthrough"]["tremor_reduction_pct"] < 20
    assert default_runs["wflc"]["tremor_reduction_pct"] > 67  # Riviere's bench figure
    # in-phase cancellation adds no lag: tracking no worse than passthrough (+10 %)
    assert default_runs["wflc"]["rmse_mm"] < 1.1 * default_runs["passthrough"]["rmse_mm"]


def test_lowpass_cancels_tremor_but_adds_lag(default_runs) -> None:
    assert default_runs["lowpass"]["tremor_reduction_pct"] > 60
    assert default_runs["lowpass"]["rmse_mm"] > 1.2 * default_runs["passthrough"]["rmse_mm"]


def test_bmflc_reduces_tremor(default_runs) -> None:
    assert default_runs["bmflc"]["tremor_reduction_pct"] > 40


def test_best_combination_halves_the_tracking_error(default_runs) -> None:
    best = default_runs["wflc+smith"]
    assert best["rmse_mm"] <= 0.5 * default_runs["passthrough"]["rmse_mm"]
    assert best["tremor_reduction_pct"] > 67


def test_jitter_buffer_regular_stream_is_a_pure_delay() -> None:
    buf = JitterBuffer(delay_steps=3)
    out = [float(buf.update(np.array([float(k - 2)]), age_steps=2.0)[0]) for k in range(10)]
    # packets are 2 steps old; played out 3 steps after sending: value k - 3 (first held)
    assert out[3:] == [float(k - 3) for k in range(3, 10)]


def test_jitter_buffer_interpolates_skipped_packets() -> None:
    buf = JitterBuffer(delay_steps=4)
    # a ramp y = sent time; packets seen with ages 1, 2, 1, 3, 1, ... (some never seen)
    ages = [1, 2, 1, 3, 1, 2, 1, 3, 1, 2, 1, 3, 1, 2, 1]
    out = []
    for k, age in enumerate(ages):
        out.append(float(buf.update(np.array([float(k - age)]), age_steps=float(age))[0]))
    np.testing.assert_allclose(out[6:], [float(k - 4) for k in range(6, len(ages))])


def test_smith_compensator_is_exact_on_a_ramp() -> None:
    rate = 200.0
    smith = SmithCompensator(rate, q=100.0, r=1e-6, lead_steps=1.0)
    v = 10.0  # mm/s
    for k in range(400):
        age = 20
        y = np.array([v * (k - age) / rate, 0.0])
        pred = smith.update(y, float(age))
    # prediction of the position one step after now: v (k + 1) / rate
    np.testing.assert_allclose(pred, [v * (399 + 1) / rate, 0.0], atol=1e-4)


def test_unknown_components_raise() -> None:
    with pytest.raises(InvalidArgumentError, match="canceller"):
        TeleopAgent("median")
    with pytest.raises(InvalidArgumentError, match="compensator"):
        TeleopAgent(None, "oracle")


def test_act_before_reset_raises() -> None:
    with pytest.raises(RuntimeError):
        TeleopAgent().act(None, {})


def test_minjerk_compensator_predicts_a_clean_reach() -> None:
    from medrob_gym.teleop.master import minimum_jerk

    rate, lead = 200.0, 100  # predict 0.5 s ahead
    t = np.arange(int(4.0 * rate)) / rate
    d = np.array([8.0, -4.0])  # mm
    x = minimum_jerk((t - 1.0) / 2.0)[:, None] * d  # 1 s rest, then a 2 s reach
    k = np.arange(int(1.8 * rate), int(2.8 * rate))  # the reach's 2nd half
    hold = np.sqrt(np.mean((x[k] - x[k + lead]) ** 2))
    for smooth_hz, tol in ((40.0, 0.05), (1.5, 0.35)):  # ~unsmoothed; the default smoothing
        comp = MinJerkCompensator(rate, smooth_hz=smooth_hz)
        pred = np.array([comp.update(row, float(lead)) for row in x])
        assert comp.fit_ is not None
        t0, dur, disp = comp.fit_
        assert t0 == pytest.approx(1.0 * rate, abs=2) and dur == pytest.approx(2.0 * rate, abs=4)
        np.testing.assert_allclose(disp, d, rtol=0.01)
        assert np.sqrt(np.mean((pred[k] - x[k + lead]) ** 2)) < tol * hold
        # at rest it holds the sample: no prediction noise
        np.testing.assert_allclose(pred[: int(0.9 * rate)], x[: int(0.9 * rate)], atol=1e-12)
