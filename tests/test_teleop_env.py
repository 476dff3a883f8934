"""MedRob/Teleop-v0: API checks, determinism, physics, channel, controller, metrics."""

from __future__ import annotations

import sys
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import medrob_gym  # noqa: F401
from medrob_gym.envs.teleop import TeleopEnv, band_rms, replicator_arm
from medrob_gym.errors import InvalidArgumentError
from medrob_gym.teleop import ReplicatorController, TeleopChannel

ENV_ID = "MedRob/Teleop-v0"


def _rollout(env: gym.Env, seed: int, steps: int, action=None):
    obs, info = env.reset(seed=seed)
    env.action_space.seed(seed)
    out = [obs]
    rewards = []
    for _ in range(steps):
        a = env.action_space.sample() if action is None else action
        obs, r, term, _trunc, info = env.step(a)
        out.append(obs)
        rewards.append(r)
        assert not term
    return np.array(out), np.array(rewards), info


@pytest.mark.parametrize(
    "kwargs",
    [{}, {"links": 3}, {"control_mode": "torque"}, {"delay_ms": 0.0, "jitter_ms": 0.0}],
    ids=["default", "3-links", "torque", "no-delay"],
)
def test_check_env_gymnasium_and_sb3(kwargs) -> None:
    env = gym.make(ENV_ID, **kwargs)
    gym_check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(env.unwrapped, warn=True)
    env.close()


def test_registration_time_limit_and_spaces() -> None:
    env = gym.make(ENV_ID)
    assert env.spec is not None and env.spec.max_episode_steps == 2000
    u = env.unwrapped
    assert isinstance(u, TeleopEnv)
    assert u.metadata["render_fps"] == round(1.0 / u.dt) == 200
    assert env.action_space.shape == (2,)
    assert env.observation_space.shape == (2 * u.history + 5 + 3 * u.links,)
    obs, _ = env.reset(seed=0)
    steps = 0
    while True:
        obs, _, term, trunc, _ = env.step(np.zeros(2, np.float32))
        steps += 1
        assert env.observation_space.contains(obs)
        if term or trunc:
            break
    assert steps == 2000 and trunc


def test_same_seed_same_episode_other_seed_other_episode() -> None:
    a = _rollout(gym.make(ENV_ID, jitter_ms=20.0, loss_prob=0.1), 7, 300)
    b = _rollout(gym.make(ENV_ID, jitter_ms=20.0, loss_prob=0.1), 7, 300)
    c = _rollout(gym.make(ENV_ID, jitter_ms=20.0, loss_prob=0.1), 8, 300)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    np.testing.assert_array_equal(a[2]["master_mm"], b[2]["master_mm"])
    assert not np.allclose(a[0], c[0])


@pytest.mark.parametrize(("links", "tol_mm"), [(2, 0.05), (3, 0.15)])
def test_zero_delay_zero_tremor_passthrough_is_near_exact(links: int, tol_mm: float) -> None:
    # passthrough = the newest master sample as setpoint (action 0). With no delay, tremor
    # or noise the only error left is the replicator's own response over one 5 ms period:
    # RMSE below tol_mm (0.05 mm for 2 links, 0.15 mm for 3) against motions of ~±6 mm.
    env = gym.make(ENV_ID, delay_ms=0.0, jitter_ms=0.0, tremor_um=0.0, noise_um=0.0, links=links)
    env.reset(seed=3)
    motion = []
    for _ in range(2000):
        _, _, _, _, info = env.step(np.zeros(2, np.float32))
        motion.append(info["intended_mm"])
        assert info["lag_error_mm"] == 0.0 and info["tremor_error_mm"] == 0.0
    m = env.unwrapped.episode_metrics()
    assert m["rmse_mm"] < tol_mm
    assert np.ptp(np.array(motion), axis=0).max() > 2.0  # the arm really moved


def test_error_split_and_master_sample_timing() -> None:
    env = gym.make(ENV_ID, delay_ms=100.0, jitter_ms=0.0)
    u = env.unwrapped
    _, info = env.reset(seed=1)
    assert info["master_age_ms"] == pytest.approx(100.0)
    for _ in range(50):
        _, r, _, _, info = env.step(np.zeros(2, np.float32))
        k = u._k
        # the newest sample is the scaled measured master exactly 20 steps (100 ms) ago
        np.testing.assert_allclose(info["master_mm"], u._measured[k - 20])
        i_sent = u._intended[k - 20]
        assert info["lag_error_mm"] == pytest.approx(np.linalg.norm(i_sent - info["intended_mm"]))
        assert info["tremor_error_mm"] == pytest.approx(np.linalg.norm(info["master_mm"] - i_sent))
        assert info["tracking_error_mm"] == pytest.approx(
            np.linalg.norm(info["tip_mm"] - info["intended_mm"])
        )
        assert r == pytest.approx(-min(info["tracking_error_mm"], 20.0))
    assert u.latency_steps == 21


def test_prediction_to_action_roundtrip() -> None:
    env = gym.make(ENV_ID)
    _, info = env.reset(seed=0)
    u = env.unwrapped
    target = info["master_mm"] + np.array([1.0, -2.0])
    a = u.prediction_to_action(target)
    np.testing.assert_allclose(u.action_to_prediction(a), target, atol=1e-5)
    far = u.prediction_to_action(info["master_mm"] + 1e3)
    np.testing.assert_array_equal(far, [1.0, 1.0])  # clipped to the box


def test_gravity_compensation_holds_the_mujoco_arm_still() -> None:
    for links in (2, 3):
        env = TeleopEnv(links=links)
        env.reset(seed=0)
        model, data = env.model, env.data
        ctrl = env.controller
        for q0 in ([0.3, 0.8, -0.5][:links], [-1.0, 1.5, 0.2][:links]):
            mujoco.mj_resetData(model, data)
            data.qpos[:] = q0
            mujoco.mj_forward(model, data)
            # the fast path equals the analytic model and MuJoCo's bias at rest
            np.testing.assert_allclose(ctrl.gravity(data.qpos), env.arm.gravity(q0), rtol=1e-12)
            np.testing.assert_allclose(ctrl.gravity(data.qpos), data.qfrc_bias, rtol=1e-9)
            for _ in range(200):  # 1 s
                data.ctrl[:] = ctrl.gravity(data.qpos)
                mujoco.mj_step(model, data, nstep=env.frame_skip)
            assert np.abs(data.qpos - q0).max() < 1e-4
            # and without it, the arm falls
            mujoco.mj_resetData(model, data)
            data.qpos[:] = q0
            mujoco.mj_step(model, data, nstep=200 * env.frame_skip)
            assert np.abs(data.qpos - q0).max() > 0.1


@pytest.mark.parametrize("links", [2, 3])
def test_fast_inverse_kinematics_matches_the_analytic_arm(links: int) -> None:
    arm = replicator_arm(links)
    ctrl = ReplicatorController(arm, dt_s=0.005, q_home=np.zeros(links))
    rng = np.random.default_rng(0)
    for _ in range(50):
        target = np.array([0.30, -0.15]) + rng.uniform(-0.02, 0.02, 2)
        q = ctrl.inverse_kinematics(target)
        np.testing.assert_allclose(arm.tip_position(q), target, atol=1e-12)
        if links == 2:
            np.testing.assert_allclose(q, arm.inverse_kinematics(target), atol=1e-12)
        else:  # the tool link stays vertical
            assert np.sum(q) == pytest.approx(-np.pi / 2)


def test_tip_velocity_in_observation_matches_mujoco() -> None:
    env = TeleopEnv()
    env.reset(seed=0)
    for _ in range(100):
        obs, *_ = env.step(np.array([0.5, -0.5], np.float32))
    jac = np.zeros((3, env.model.nv))
    mujoco.mj_jacSite(env.model, env.data, jac, None, env._tip_id)
    v = jac @ env.data.qvel * 1e3  # mm/s
    h = env.history
    np.testing.assert_allclose(obs[2 * h + 2 : 2 * h + 4] * 50.0, v[[0, 2]], rtol=1e-4, atol=1e-3)


def test_episode_metrics_definition() -> None:
    env = gym.make(ENV_ID)
    env.reset(seed=0)
    u = env.unwrapped
    assert np.isnan(u.episode_metrics()["rmse_mm"])
    errors, hold, lag, tip_error = [], [], [], []
    for _ in range(1000):
        _, _, _, _, info = env.step(np.zeros(2, np.float32))
        errors.append(info["tracking_error_mm"])
        hold.append(np.linalg.norm(info["master_mm"] - info["intended_mm"]))
        lag.append(info["lag_error_mm"])
        tip_error.append(info["tip_mm"] - info["intended_mm"])
    m = u.episode_metrics()
    rmse = np.sqrt(np.mean(np.square(errors)))
    assert m["rmse_mm"] == pytest.approx(rmse)
    assert m["steps"] == 1000
    # each leaderboard metric is its documented definition over the episode's info records
    # (docstring and docs/teleop.md). Bug caught: relative_rms against another reference
    # than holding the newest master sample |m - s I| (e.g. the undelayed measured master,
    # 1.04 -> 15.2), or over other steps
    assert m["relative_rms"] == pytest.approx(rmse / np.sqrt(np.mean(np.square(hold))))
    # passthrough is the hold one period late, through the replicator's response: about 1
    assert 0.9 < m["relative_rms"] < 1.3
    # bug caught: max_error_mm not the largest step error (e.g. the RMSE, or one axis)
    assert m["max_error_mm"] == pytest.approx(max(errors))
    # bug caught: lag_rmse_mm not the RMS of info["lag_error_mm"] (the delay part)
    assert m["lag_rmse_mm"] == pytest.approx(np.sqrt(np.mean(np.square(lag))))
    assert m["lag_rmse_mm"] > 0.1  # 100 ms of delay: a real lag error
    # bug caught: the tip's band RMS of another error than tip - s I on the same steps
    assert m["tip_band_rms_mm"] == pytest.approx(band_rms(np.array(tip_error), 200.0, (6.0, 16.0)))
    ks = np.arange(u._warmup + 1, u._warmup + 1001)
    raw = band_rms(u._measured[ks] - u._intended[ks], 200.0, (6.0, 16.0))
    assert m["master_band_rms_mm"] == pytest.approx(raw)
    # 100 µm RMS tremor at the master, scaled by 0.2: ~ 20 µm in the band
    assert 0.01 < raw < 0.03
    assert m["tremor_reduction_pct"] == pytest.approx(
        100 * (1 - m["tip_band_rms_mm"] / m["master_band_rms_mm"])
    )
    # passthrough passes the tremor on: no reduction to speak of
    assert abs(m["tremor_reduction_pct"]) < 30
    env.reset(seed=1)
    assert u.episode_metrics()["steps"] == 0


def test_pickled_clone_continues_the_same_episode() -> None:
    import pickle

    env = gym.make(ENV_ID, jitter_ms=30.0, loss_prob=0.1)
    env.reset(seed=4)
    for _ in range(1100):  # past the first master block
        env.step(np.array([0.3, -0.2], np.float32))
    clone = pickle.loads(pickle.dumps(env))
    for _ in range(50):
        a = np.array([-0.1, 0.4], np.float32)
        o1, r1, *_, i1 = env.step(a)
        o2, r2, *_, i2 = clone.step(a)
        np.testing.assert_array_equal(o1, o2)
        assert r1 == r2 and np.array_equal(i1["master_mm"], i2["master_mm"])
    assert env.unwrapped.episode_metrics() == clone.unwrapped.episode_metrics()


def test_band_rms_of_a_sinusoid() -> None:
    t = np.arange(4000) / 200.0
    x = np.stack([0.3 * np.sin(2 * np.pi * 10 * t), 0.4 * np.sin(2 * np.pi * 1 * t)], axis=1)
    assert band_rms(x, 200.0, (6.0, 16.0)) == pytest.approx(0.3 / np.sqrt(2), rel=0.02)


def test_render_rgb_array() -> None:
    env = gym.make(ENV_ID, render_mode="rgb_array", width=160, height=120)
    env.reset(seed=0)
    env.step(np.zeros(2, np.float32))
    frame = env.render()  # headless: MUJOCO_GL=egl (tests/conftest.py)
    assert isinstance(frame, np.ndarray)
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8
    assert frame.std() > 0  # not a blank image
    env.close()


def test_bad_arguments_raise_named_errors() -> None:
    with pytest.raises(InvalidArgumentError, match="delay_ms"):
        TeleopEnv(delay_ms=600.0)
    with pytest.raises(InvalidArgumentError, match="links"):
        TeleopEnv(links=4)
    with pytest.raises(InvalidArgumentError, match="control_mode"):
        TeleopEnv(control_mode="velocity")
    with pytest.raises(InvalidArgumentError, match="prediction_to_action"):
        TeleopEnv(control_mode="torque").prediction_to_action(np.zeros(2))


# -- channel --------------------------------------------------------------------------------------


def test_channel_fixed_delay_and_scaling() -> None:
    ch = TeleopChannel(scale=0.2, delay_ms=100.0, jitter_ms=0.0, sample_rate_hz=200.0)
    x = np.arange(100.0)[:, None] * np.ones((1, 2))
    idx, recv = ch.transmit(x)
    np.testing.assert_array_equal(idx, np.maximum(np.arange(100) - 20, 0))
    np.testing.assert_allclose(recv, 0.2 * x[idx])


def test_channel_jitter_loss_hold_last_and_blocks() -> None:
    kw = {"delay_ms": 50.0, "jitter_ms": 40.0, "loss_prob": 0.3, "sample_rate_hz": 200.0}
    x = np.random.default_rng(0).normal(size=(600, 2))
    one = TeleopChannel(**kw)
    one.reset(5)
    idx, _ = one.transmit(x)
    blocks = TeleopChannel(**kw)
    blocks.reset(5)
    idx2 = np.concatenate([blocks.transmit(x[i : i + 100])[0] for i in range(0, 600, 100)])
    # block-wise arrival bookkeeping: the same as one block (random draws are per packet)
    np.testing.assert_array_equal(idx, idx2)
    age = np.arange(600) - idx
    assert np.all(np.diff(idx) >= 0)  # hold-last: never goes back to an older packet
    assert age[30:].min() >= 10  # never younger than the fixed delay (10 steps)
    assert np.any(np.diff(idx) == 0) and np.any(np.diff(idx) > 1)  # holds and skips


def test_human_rendering_without_a_display_is_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    """Caught: with no display, ``render_mode="human"`` aborted the whole Python process at
    reset (GLFW's C assertion ``monitor != NULL``), with no exception to catch."""
    # the check is Linux's (DISPLAY / WAYLAND_DISPLAY): run as on Linux wherever the test runs
    monkeypatch.setattr(sys, "platform", "linux")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(InvalidArgumentError) as exc:
        TeleopEnv(render_mode="human")
    assert str(exc.value) == (
        "render_mode: 'human' opens a window, but there is no display (DISPLAY and "
        "WAYLAND_DISPLAY are unset); use render_mode='rgb_array' (headless with MUJOCO_GL=egl) "
        "and keep the frames, e.g. with gymnasium.wrappers.RecordVideo"
    )
    monkeypatch.setenv("DISPLAY", ":99")  # a display is named: the window is GLFW's to open
    TeleopEnv(render_mode="human").close()
    monkeypatch.delenv("DISPLAY")
    monkeypatch.setattr(sys, "platform", "darwin")  # no DISPLAY to look for elsewhere
    TeleopEnv(render_mode="human").close()


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"default_camera_config": "x"}, "default_camera_config: a dict of mujoco.MjvCamera"),
        ({"default_camera_config": {"distanse": 1.0}},
         "default_camera_config['distanse']: not an attribute of mujoco.MjvCamera (did you mean "
         "'distance'?)"),
        ({"default_camera_config": {"distance": "far"}},
         "default_camera_config['distance']: a finite number; got 'far'"),
        ({"default_camera_config": {"elevation": float("nan")}},
         "default_camera_config['elevation']: a finite number; got nan"),
        ({"default_camera_config": {"lookat": [0.0, 0.1]}},
         "default_camera_config['lookat']: 3 finite numbers (m); got [0.0, 0.1]"),
        ({"default_camera_config": {"type": 1.5}}, "default_camera_config['type']"),
        ({"visual_options": {99: True}}, "visual_options: key 99 is not a mujoco.mjtVisFlag (0-30"),
        ({"visual_options": {"bogus": True}}, "visual_options: key 'bogus' is not a"),
        ({"visual_options": {3: 1}}, "visual_options[3]: True or False; got 1"),
        ({"visual_options": [3]}, "visual_options: a dict {mujoco.mjtVisFlag: bool}"),
        ({"max_geom": 0}, "max_geom: must be >= 1, got 0"),
    ],
)  # fmt: skip
def test_mujoco_options_are_checked_up_front(kwargs: dict[str, Any], message: str) -> None:
    """Caught: MujocoEnv took them as given and failed only at render(), deep in its renderer
    ('str' object has no attribute 'items', a NumPy IndexError, a pybind TypeError), or drew
    an empty scene (``max_geom=0``); with ``render_mode=None`` they were silently kept."""
    with pytest.raises(InvalidArgumentError) as exc:
        TeleopEnv(**kwargs)
    assert str(exc.value).startswith(message), str(exc.value)


def test_valid_mujoco_options_reach_the_renderer() -> None:
    env = TeleopEnv(
        render_mode="rgb_array",
        width=64,
        height=48,
        default_camera_config={"distance": 5.0, "lookat": [0.0, 0.0, 0.3], "type": 0},
        visual_options={mujoco.mjtVisFlag.mjVIS_CONTACTPOINT: True, 3: False},
        max_geom=500,
    )
    env.reset(seed=0)
    assert env.render().shape == (48, 64, 3)
    viewer = env.mujoco_renderer.viewer
    assert viewer.cam.distance == 5.0 and list(viewer.cam.lookat) == [0.0, 0.0, 0.3]
    assert viewer.vopt.flags[mujoco.mjtVisFlag.mjVIS_CONTACTPOINT] == 1
    env.close()


def test_a_too_low_sample_rate_says_what_would_do() -> None:
    """Caught: "raise it or drop harmonics" named no argument that drops them (and the docs
    said 50 Hz was allowed; the default tremor needs more than 72 Hz)."""
    with pytest.raises(InvalidArgumentError) as exc:
        TeleopEnv(sample_rate_hz=60.0)
    assert str(exc.value) == (
        "sample_rate_hz: 60.0 Hz is too low for tremor harmonics up to 36.0 Hz (the band's top "
        "12.0 Hz times 3); raise it above 72.0 Hz, or pass a MasterParams with fewer harmonics "
        "or a lower tremor_band_hz"
    )
    TeleopEnv(sample_rate_hz=80.0).close()
