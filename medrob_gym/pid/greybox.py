"""Grey-box identification of the PID joint from its identification records.

The pendulum joint model (inertia I, damping b, gravity torque m g l, actuator delay) is fitted to
the measurements the env hands out at reset (the open-loop step record and the relay limit
cycle), never to the hidden plant parameters. The model-based PID search
(:mod:`medrob_gym.baselines.pid`) tunes its gains on the fitted model.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.optimize import least_squares

from medrob_gym.errors import InvalidArgumentError
from medrob_gym.pid.experiments import analyse_relay
from medrob_gym.pid.simulate import PlantArrays, simulate_open_loop, simulate_relay
from medrob_gym.typing import FloatArray

__all__ = ["GreyBoxModel", "fit_grey_box"]


class GreyBoxModel:
    """The joint model fitted from the identification records: I, b, m g l, delay, noise."""

    def __init__(
        self, inertia: float, damping: float, mgl: float, delay_s: float, noise_std: float
    ) -> None:
        self.inertia = inertia
        self.damping = damping
        self.mgl = mgl
        self.delay_s = delay_s
        self.noise_std = noise_std

    def plants(
        self,
        torque_limit_nm: float,
        *,
        inertia_scale: FloatArray | None = None,
        extra_delay_s: FloatArray | None = None,
    ) -> PlantArrays:
        """A batch of model variants (inertia scaled, delay added) as kernel arrays."""
        i_s = np.ones(1) if inertia_scale is None else np.asarray(inertia_scale, dtype=float)
        d_s = np.zeros(1) if extra_delay_s is None else np.asarray(extra_delay_s, dtype=float)
        return PlantArrays.of(
            self.inertia * i_s,
            self.damping,
            self.mgl,
            torque_limit_nm,
            np.maximum(self.delay_s + d_s, 0.0),
        )


def fit_grey_box(
    records: dict[str, Any], features: dict[str, float], torque_limit_nm: float
) -> GreyBoxModel:
    """Fit the pendulum model to the identification records (measurements only).

    m g l from the step test's final angle; I and b by least squares of the simulated step
    response (``scipy.optimize.least_squares`` in log parameters); the delay as the candidate
    (0–20 samples) whose simulated relay limit cycle best matches the measured period and
    amplitude.
    """
    dt = float(records["dt_s"])
    tau0 = float(records["step_torque_nm"])
    y = np.asarray(records["step_y_rad"], dtype=float)
    mgl = float(features["gravity_torque_estimate_nm"])
    dec = 5
    y_dec = y[::dec]
    torque = np.full(len(y), tau0)

    def sim_step(p: FloatArray, delay_s: float) -> FloatArray:
        plant = PlantArrays.of(np.exp(p[0]), np.exp(p[1]), mgl, torque_limit_nm, delay_s)
        th, _, _ = simulate_open_loop(plant, torque, dt_s=dt)
        return th[0, ::dec]

    # initial guess from the FOPDT fit: T ≈ b / (m g l) for an overdamped joint
    b0 = max(features["fopdt_time_constant_s"] * mgl, 1e-3)
    i0 = max(b0 * features["fopdt_dead_time_s"], 1e-3)
    sol = least_squares(
        lambda p: sim_step(p, 0.005) - y_dec, x0=np.log([i0, b0]), x_scale=1.0, max_nfev=60
    )
    inertia, damping = (float(v) for v in np.exp(sol.x))
    # delay from the relay limit cycle: candidates simulated in one batch
    relay_u = np.asarray(records["relay_u_nm"], dtype=float)
    relay_y = np.asarray(records["relay_y_rad"], dtype=float)
    a_meas, p_meas = analyse_relay(relay_y, relay_u, dt)
    h = float(features["relay_height_nm"])
    eps = 3.0 * float(features["noise_std_rad"])
    cands = np.arange(0, 21, dtype=np.float64) * dt
    n = len(cands)
    plant = PlantArrays.of(inertia, damping, mgl, torque_limit_nm, cands)
    _, ys, us = simulate_relay(plant, h, len(relay_y) * dt, hysteresis_rad=eps, dt_s=dt)
    err = np.full(n, np.inf)
    for j in range(n):
        try:
            a, p = analyse_relay(ys[j], us[j], dt)
        except InvalidArgumentError:
            continue
        err[j] = abs(np.log(p / p_meas)) + abs(np.log(a / a_meas))
    delay = float(cands[int(np.argmin(err))])
    return GreyBoxModel(inertia, damping, mgl, delay, float(features["noise_std_rad"]))
