"""The classical tuners of ``medrob_gym.baselines.pid`` and the tuning rules behind them."""

from __future__ import annotations

import numpy as np
import pytest
from medrob_gym.baselines.pid import fit_grey_box
from medrob_gym.baselines.registry import agents_for, make_agent

from medrob_gym.envs.pid_tuning import PIDTuningEnv
from medrob_gym.envs.task import task_of
from medrob_gym.errors import InvalidArgumentError
from medrob_gym.pid import (
    JointParams,
    cohen_coon,
    simc,
    ziegler_nichols_relay,
    ziegler_nichols_step,
)

ENV_ID = "MedRob/PIDTuning-v0"
TUNERS = (
    "ziegler-nichols",
    "zn-step",
    "cohen-coon",
    "simc",
    "pid+gravity-ff",
    "search",
    "search+gravity-ff",
)


def test_textbook_rules() -> None:
    # Z–N ultimate: Kc = 0.6 Ku, Ti = Pu/2, Td = Pu/8
    np.testing.assert_allclose(ziegler_nichols_relay(10.0, 2.0), [6.0, 6.0, 1.5])
    # Z–N reaction curve (K=2, T=4, L=1): a = 0.5, Kc = 2.4, Ti = 2, Td = 0.5
    np.testing.assert_allclose(ziegler_nichols_step(2.0, 4.0, 1.0), [2.4, 1.2, 1.2])
    # Cohen–Coon (K=1, T=10, L=1)
    kc = 10.0 * (4 / 3 + 0.1 / 4)
    ti = (32 + 0.6) / (13 + 0.8)
    td = 4 / (11 + 0.2)
    np.testing.assert_allclose(cohen_coon(1.0, 10.0, 1.0), [kc, kc / ti, kc * td])
    # SIMC (K=1, T=10, L=1, τc = L): Kc = 10/2, Ti = min(10, 8)
    np.testing.assert_allclose(simc(1.0, 10.0, 1.0), [5.0, 5.0 / 8.0, 0.0])
    with pytest.raises(InvalidArgumentError, match="dead_time_s"):
        cohen_coon(1.0, 1.0, 0.0)


def test_every_tuner_is_registered() -> None:
    specs = agents_for(ENV_ID)
    assert set(TUNERS) <= set(specs)


def _episode(env: PIDTuningEnv, name: str, seed: int, **reset_kw: object) -> dict[str, float]:
    agent = make_agent(ENV_ID, name)
    obs, info = env.reset(seed=seed, **reset_kw)  # type: ignore[arg-type]
    task = task_of(env)
    agent.reset(task, seed=seed)
    # the first action comes from observation/info only: hide the plant while it is computed
    plant, env.plant = env.plant, None  # type: ignore[assignment]
    action = agent.act(obs, task.measurements(info))
    env.plant = plant
    while True:
        assert env.action_space.contains(action), name
        obs, _, term, trunc, info = env.step(action)
        if term or trunc:
            break
        action = agent.act(obs, task.measurements(info))
    return env.episode_metrics()


@pytest.mark.parametrize("name", TUNERS)
def test_every_tuner_gives_stable_gains_on_the_nominal_plant(name: str) -> None:
    env = PIDTuningEnv(randomise=False, iterations=8)
    m = _episode(env, name, seed=0)
    assert m["unstable_fraction"] == 0.0, m
    assert m["trials"] == 8.0
    assert np.isfinite(m["itae"]) and m["itae"] < 0.2


def test_search_beats_ziegler_nichols_on_random_joints() -> None:
    env = PIDTuningEnv()
    zn = [_episode(env, "ziegler-nichols", seed)["itae"] for seed in range(4)]
    found = [_episode(env, "search", seed) for seed in range(4)]
    assert all(m["unstable_fraction"] == 0.0 for m in found)
    assert np.mean([m["itae"] for m in found]) < 0.7 * np.mean(zn)


def test_grey_box_fit_recovers_the_nominal_joint() -> None:
    plant = JointParams(sensor_noise_rad=0.0)
    env = PIDTuningEnv(randomise=False)
    _, info = env.reset(seed=0, options={"plant": plant})
    model = fit_grey_box(info["identification_records"], info["identification"], 15.0)
    assert model.inertia == pytest.approx(plant.inertia_kgm2, rel=0.1)
    assert model.damping == pytest.approx(plant.damping_nms, rel=0.1)
    assert model.mgl == pytest.approx(plant.gravity_torque_nm, rel=0.01)
    assert model.delay_s == pytest.approx(plant.motor_delay_s, abs=2e-3)


def test_feedforward_tuners_need_a_feedforward_env() -> None:
    env = PIDTuningEnv(feedforward=False)
    env.reset(seed=0)
    for name in ("pid+gravity-ff", "search+gravity-ff"):
        with pytest.raises(InvalidArgumentError, match="feedforward"):
            make_agent(ENV_ID, name).reset(task_of(env))
    # the others work on the 3-gain env
    m = _episode(env, "ziegler-nichols", seed=0)
    assert m["unstable_fraction"] == 0.0
