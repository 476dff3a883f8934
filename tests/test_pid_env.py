"""``MedRob/PIDTuning-v0``: API checks, determinism, rewards, termination, documentation."""

from __future__ import annotations

import re
import warnings
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from hypothesis import given, settings
from hypothesis import strategies as st
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import medrob_gym  # noqa: F401
from medrob_gym.envs.pid_tuning import PIDTuningEnv
from medrob_gym.envs.pid_vector import PIDTuningVectorEnv
from medrob_gym.errors import InvalidArgumentError
from medrob_gym.pid import IDENTIFICATION_FEATURES, JointParams

ENV_ID = "MedRob/PIDTuning-v0"


@pytest.mark.parametrize(
    "kwargs", [{}, {"feedforward": False}, {"iterations": 1}, {"body": "mars"}]
)
def test_gymnasium_and_sb3_check_env(kwargs: dict[str, object]) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the checkers' warnings are failures too
        check_env(gym.make(ENV_ID, **kwargs).unwrapped)
    sb3_check_env(PIDTuningEnv(**kwargs), warn=True)  # type: ignore[arg-type]


def _rollout(env: gym.Env, seed: int, actions: np.ndarray) -> list[tuple]:  # type: ignore[type-arg]
    obs, info = env.reset(seed=seed)
    out: list[tuple] = [(obs.copy(), info["cost"])]  # type: ignore[type-arg]
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out.append((obs.copy(), r, term, trunc, info["cost"]))
        if term or trunc:
            break
    return out


def test_same_seed_gives_identical_episodes() -> None:
    actions = np.random.default_rng(0).uniform(-0.6, 0.6, size=(10, 4)).astype(np.float32)
    a = _rollout(gym.make(ENV_ID), 7, actions)
    b = _rollout(gym.make(ENV_ID), 7, actions)
    c = _rollout(gym.make(ENV_ID), 8, actions)
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        for u, v in zip(x, y, strict=True):
            np.testing.assert_array_equal(u, v)
    assert not np.array_equal(a[0][0], c[0][0])  # another seed, another joint


def test_observation_layout_and_no_hidden_parameters() -> None:
    env = PIDTuningEnv()
    obs, info = env.reset(seed=0)
    names = env.observation_names
    assert len(names) == obs.shape[0] == env.observation_space.shape[0]
    assert env.observation_space.contains(obs)
    assert set(IDENTIFICATION_FEATURES) <= set(names)
    hidden = {"mass", "length", "damping", "inertia", "gravity_mps2", "delay"}
    assert not [n for n in names if any(h in n for h in hidden)]
    assert not [k for k in info["identification"] if any(h in k for h in hidden)]
    # identification features equal in obs and info
    for k in IDENTIFICATION_FEATURES:
        assert obs[names.index(k)] == pytest.approx(info["identification"][k], rel=1e-6, abs=1e-9)
    rec = info["identification_records"]
    assert rec["step_y_rad"].ndim == 1 and rec["relay_u_nm"].shape == rec["relay_y_rad"].shape


def test_rewards_are_the_improvement_of_the_best_cost() -> None:
    env = PIDTuningEnv(iterations=6)
    _, info = env.reset(seed=3)
    best = initial = info["cost"]
    total = 0.0
    trial_costs = []
    rng = np.random.default_rng(1)
    for _ in range(6):
        _, r, term, trunc, info = env.step(rng.uniform(-0.3, 0.3, 4).astype(np.float32))
        assert np.isfinite(r) and not trunc
        if info["unstable"]:
            assert r == -env.unstable_penalty and term
            break
        assert r == pytest.approx(max(0.0, best - info["cost"]))
        best = min(best, info["cost"])
        total += r
        trial_costs.append(info["cost"])
        assert info["best_cost"] == pytest.approx(best)
    assert term
    # the return telescopes to the improvement over the initial gains' response
    assert total == pytest.approx(initial - best)
    # episode metrics describe the best trial (not the initial gains' response)
    assert env.episode_metrics()["cost"] == pytest.approx(min(trial_costs))


def test_unstable_trial_ends_the_episode_with_a_bounded_penalty() -> None:
    env = PIDTuningEnv(unstable_penalty=2.5)
    env.reset(seed=0, options={"plant": JointParams(motor_delay_s=0.01)})
    obs, r, term, trunc, info = env.step(np.array([1.0, 1.0, -1.0, -1.0], dtype=np.float32))
    assert info["unstable"] and term and not trunc
    assert r == -2.5
    assert np.isfinite(obs).all() and env.observation_space.contains(obs)
    m = env.episode_metrics()
    assert m["unstable_fraction"] == 1.0 and np.isfinite(m["itae"])
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(4, dtype=np.float32))


def test_one_shot_variant_and_episode_metrics() -> None:
    env = PIDTuningEnv(iterations=1)
    env.reset(seed=1)
    assert np.isnan(env.episode_metrics()["itae"])
    a = env.gains_to_action(150.0, 600.0, 4.0)
    _, _, term, _, info = env.step(a)
    assert term
    m = env.episode_metrics()
    for key in ("itae", "overshoot_pct", "unstable_fraction", "iae", "settling_time_s", "cost"):
        assert np.isfinite(m[key]), key
    assert m["itae"] == pytest.approx(info["metrics"]["itae"])
    assert m["trials"] == 1.0
    env.reset(seed=1)
    assert env.episode_metrics()["trials"] == 0.0  # reset clears them


@settings(max_examples=30, deadline=None)
@given(
    kp=st.floats(0.5, 2000.0),
    ki=st.floats(0.5, 20000.0),
    kd=st.floats(0.005, 50.0),
    ff=st.floats(0, 10),
)
def test_gains_action_round_trip(kp: float, ki: float, kd: float, ff: float) -> None:
    env = PIDTuningEnv()
    a = env.gains_to_action(kp, ki, kd, ff)
    assert env.action_space.contains(a)
    gains, ff2 = env.action_to_gains(a)
    np.testing.assert_allclose(gains, [kp, ki, kd], rtol=1e-5)
    assert ff2 == pytest.approx(ff, abs=1e-5)


def test_gravity_feedforward_removes_the_static_offset_of_a_pd_loop() -> None:
    plant = JointParams(sensor_noise_rad=0.0)
    env = PIDTuningEnv(iterations=2, disturbance_nm=0.0)
    env.reset(seed=0, options={"plant": plant})
    pd = env.gains_to_action(100.0, 0.5, 5.0, 0.0)  # Ki at its minimum: ~PD
    _, _, _, _, info = env.step(pd)
    pd_ff = env.gains_to_action(100.0, 0.5, 5.0, plant.gravity_torque_nm)
    _, _, _, _, info_ff = env.step(pd_ff)
    offset = plant.holding_torque_nm(0.5) / (
        100.0 + plant.gravity_torque_nm
    )  # ≈ k sin r / (Kp + k)
    assert info["metrics"]["steady_state_error_rad"] > 0.5 * offset
    assert info_ff["metrics"]["steady_state_error_rad"] < 0.05 * offset


def test_render_and_argument_errors() -> None:
    env = PIDTuningEnv(render_mode="rgb_array")
    env.reset(seed=0)
    img = env.render()
    assert img is not None and img.ndim == 3 and img.shape[2] == 3
    with pytest.raises(InvalidArgumentError, match="iterations"):
        PIDTuningEnv(iterations=0)
    with pytest.raises(InvalidArgumentError, match="kp_range"):
        PIDTuningEnv(kp_range=(10.0, 1.0))
    with pytest.raises(InvalidArgumentError, match="body"):
        PIDTuningEnv(body="venus")
    with pytest.raises(InvalidArgumentError, match="action"):
        env.step(np.zeros(3, dtype=np.float32))
    with pytest.raises(InvalidArgumentError, match="plant"):
        env.reset(options={"plant": "heavy"})


@pytest.mark.parametrize("body", ["moon", "mars"])
def test_other_bodies_identify_the_gravity_torque(body: str) -> None:
    env = PIDTuningEnv(body=body)
    for seed in range(3):
        _, info = env.reset(seed=seed)
        assert 3.8 > env.plant.gravity_mps2 > 1.5
        est = info["identification"]["gravity_torque_estimate_nm"]
        assert est == pytest.approx(env.plant.gravity_torque_nm, rel=0.05)


@pytest.mark.parametrize("damping_nms", [0.0, 0.05])
def test_a_lightly_damped_joint_is_identified(damping_nms: float) -> None:
    # caught: its relay cycle (~0.7 s) left < 3 periods in the analysed 2 s, and reset raised
    # "increase duration_s or the relay height" (neither is an env argument)
    plant = JointParams(damping_nms=damping_nms)
    env = PIDTuningEnv(iterations=2)
    _, info = env.reset(seed=0, options={"plant": plant})
    records = info["identification_records"]
    analysed_s = len(records["relay_y_rad"]) * records["dt_s"] / 2  # analyse_relay's half
    assert analysed_s >= 3 * info["identification"]["ultimate_period_s"]
    assert len(info["identification_records"]["relay_y_rad"]) > 4000  # it ran longer


def test_a_joint_identified_at_the_first_try_keeps_its_4_s_relay_record() -> None:
    # the retry must not touch the joints that succeed (their scores are in the CI gate)
    _, info = PIDTuningEnv(iterations=2).reset(seed=0)
    assert len(info["identification_records"]["relay_y_rad"]) == 4000


def test_a_joint_lighter_than_the_step_test_is_a_clear_error() -> None:
    # caught: SciPy's "Residuals are not finite in the initial point" from the FOPDT fit
    tiny = JointParams(mass_kg=0.01, length_m=0.01, motor_inertia_kgm2=1e-4)
    with pytest.raises(InvalidArgumentError, match=r"swings over.*heavier or longer link"):
        PIDTuningEnv().reset(seed=0, options={"plant": tiny})


@pytest.mark.parametrize("value", ["1", True, None, [1.0]])
def test_joint_params_take_numbers_only(value: Any) -> None:
    with pytest.raises(
        InvalidArgumentError,
        match=rf"JointParams.mass_kg: expected a number, got {re.escape(repr(value))}",
    ):
        JointParams(mass_kg=value)


@pytest.mark.parametrize(
    ("options", "match"),
    [
        (
            {"plnt": JointParams()},
            r"unknown reset option\(s\) 'plnt'; PIDTuningEnv takes only 'plant'",
        ),
        ({"bogus": 1, "plant": JointParams()}, r"unknown reset option\(s\) 'bogus'"),
        ("notadict", r"options: expected a dict of reset options or None, got str 'notadict'"),
        ({"plant": "nominal"}, r"options\['plant'\]: expected a JointParams"),
    ],
)
def test_bad_reset_options_are_refused(options: Any, match: str) -> None:
    with pytest.raises(InvalidArgumentError, match=match):
        PIDTuningEnv().reset(seed=0, options=options)
    venv = PIDTuningVectorEnv(num_envs=2, iterations=2)
    with pytest.raises(InvalidArgumentError, match=match):
        venv.reset(seed=0, options=options)


def test_a_setpoint_below_one_mrad_is_refused_with_the_reason() -> None:
    """Caught: ``setpoint_rad=1e-9`` (the docs said "non-zero") failed in gymnasium's Box with
    "all low values must be less than or equal to high": the cost's log bound fell below the
    observation's."""
    with pytest.raises(InvalidArgumentError) as exc:
        gym.make("MedRob/PIDTuning-v0", setpoint_rad=-1e-9)
    assert str(exc.value) == (
        "setpoint_rad: -1e-09 rad is below the smallest step of 0.001 rad (1 mrad), which the "
        "angle sensor's noise (std up to 5e-4 rad) would hide; use a step of at least 1 mrad"
    )
    for ok in (1e-3, -1e-3):  # the limit itself is a valid step
        obs, _ = gym.make("MedRob/PIDTuning-v0", setpoint_rad=ok, iterations=1).reset(seed=0)
        assert gym.make("MedRob/PIDTuning-v0").observation_space.contains(obs)
    with pytest.raises(InvalidArgumentError, match=r"^setpoint_rad: must be finite and non-zero"):
        gym.make("MedRob/PIDTuning-v0", setpoint_rad=0.0)
