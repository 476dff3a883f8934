"""Teleop observation entries against MuJoCo's own state: the scalings of the docstring table."""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np

import medrob_gym  # noqa: F401


def test_velocity_entries_are_mujocos_velocities_in_the_documented_units() -> None:
    env = gym.make("MedRob/Teleop-v0")
    obs, _ = env.reset(seed=4)
    u = env.unwrapped
    rng = np.random.default_rng(0)
    for _ in range(40):  # move the arm so that the velocities are not zero
        obs, *_ = env.step(rng.uniform(-1, 1, size=2).astype(np.float32))
    h, n = u.history, len(u.arm.lengths)
    qd = np.array(u.data.qvel)
    # joint velocities: q̇ / (10 rad/s), after the cos/sin block
    start = 2 * h + 4 + 2 * n
    np.testing.assert_allclose(obs[start : start + n], np.clip(qd / 10.0, -10, 10), rtol=1e-6)
    # tip velocity (x, z): MuJoCo's site Jacobian times q̇, in mm/s, over 50 mm/s
    data = mujoco.MjData(u.model)  # a copy of the state with its kinematics at that state
    data.qpos[:], data.qvel[:] = u.data.qpos, u.data.qvel
    mujoco.mj_forward(u.model, data)
    jacp = np.zeros((3, u.model.nv))
    mujoco.mj_jacSite(u.model, data, jacp, None, u._tip_id)
    v_mm_s = (jacp @ qd)[[0, 2]] * 1e3
    assert np.linalg.norm(v_mm_s) > 1.0  # the arm is moving
    np.testing.assert_allclose(obs[2 * h + 2 : 2 * h + 4], v_mm_s / 50.0, rtol=1e-5, atol=1e-7)
