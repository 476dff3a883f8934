"""Benchmarks of the analytic models, each beside MuJoCo's ``mj_forward`` on the same arm.

MuJoCo's ``mj_forward`` computes kinematics, the mass matrix, bias forces and the forward
dynamics of the whole model in compiled C; our functions are NumPy, where a call is dominated
by per-array overhead, so single calls are slower and the batched call (one call for many
states) is where NumPy catches up.
"""

from __future__ import annotations

import mujoco
import numpy as np

from medrob_gym.bench import Bench
from medrob_gym.models.dynamics import PlanarArm
from medrob_gym.models.kinematics import DHJoint, forward_kinematics

#: the benchmark arm: 3 links (m, kg), damped joints
ARM = PlanarArm(lengths=(0.4, 0.3, 0.2), masses=(1.2, 0.8, 0.4), damping=0.05)
BATCH = 1000


def _mujoco(arm: PlanarArm, q: np.ndarray, qd: np.ndarray, tau: np.ndarray):
    model = mujoco.MjModel.from_xml_string(arm.to_mjcf())
    data = mujoco.MjData(model)
    data.qpos[:] = q
    data.qvel[:] = qd
    data.ctrl[:] = tau
    return model, data


def run(bench: Bench) -> None:
    rng = np.random.default_rng(0)
    n = ARM.n
    q, qd, tau = rng.uniform(-1.0, 1.0, (3, n))
    model, data = _mujoco(ARM, q, qd, tau)
    mujoco.mj_forward(model, data)
    # the same numbers, or the benchmark compares different things
    assert np.allclose(ARM.forward_dynamics(q, qd, tau), data.qacc, rtol=1e-9, atol=1e-9)

    def mj_forward() -> None:
        mujoco.mj_forward(model, data)

    chain = tuple(DHJoint(a=length) for length in ARM.lengths)
    bench.compare(
        "models",
        f"forward_kinematics (DH chain, {n} joints, 4x4 pose)",
        lambda: forward_kinematics(chain, q),
        f"mujoco.mj_forward ({n}-link arm)",
        mj_forward,
        unit="calls",
        note="mj_forward does kinematics + dynamics in C; ours is one NumPy DH chain",
    )
    bench.compare(
        "models",
        f"PlanarArm.tip_position ({n} links)",
        lambda: ARM.tip_position(q),
        f"mujoco.mj_forward ({n}-link arm)",
        mj_forward,
        unit="calls",
    )
    bench.compare(
        "models",
        f"PlanarArm.forward_dynamics ({n} links, 1 state)",
        lambda: ARM.forward_dynamics(q, qd, tau),
        f"mujoco.mj_forward ({n}-link arm)",
        mj_forward,
        unit="states",
    )
    qb, qdb, taub = rng.uniform(-1.0, 1.0, (3, BATCH, n))
    bench.compare(
        "models",
        f"PlanarArm.forward_dynamics ({n} links, batch of {BATCH} states per call)",
        lambda: ARM.forward_dynamics(qb, qdb, taub),
        f"mujoco.mj_forward ({n}-link arm, 1 state per call)",
        mj_forward,
        items_per_call=BATCH,
        anchor_items_per_call=1,
        unit="states",
        note="vectorised NumPy over a batch vs one C call per state",
    )
