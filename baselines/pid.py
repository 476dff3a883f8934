"""Classical PID tuners for ``MedRob/PIDTuning-v0``.

Every tuner computes its gains from what the env exposes as measurements — the identification
features (``info["identification"]``, also in the observation) and, for the model-based search,
the raw identification records of the reset ``info`` — plus the env's public configuration
(gain ranges, torque limit, scenario). None reads the hidden plant parameters.

==================  ==========================================================================
name                gains
==================  ==========================================================================
ziegler-nichols     Z–N ultimate-sensitivity rule on (K_u, P_u) of the relay experiment
zn-step             Z–N reaction-curve rule on the tangent fit of the open-loop step
cohen-coon          Cohen–Coon PID on the FOPDT least-squares fit
simc                Skogestad's SIMC PI (τ_c = L) on the FOPDT fit
pid+gravity-ff      Z–N relay gains plus the Lagrange gravity feed-forward u_ff = Ĝ sin r,
                    Ĝ = τ₀ / sin θ_ss from the step test (needs ``feedforward=True``, the default)
search              grey-box model from the identification records (inertia and damping fitted
                    to the step record, gravity torque from its final angle, delay from the relay
                    period), then Nelder–Mead on the documented cost of that model, worst case
                    over a few perturbed models (robustness); later trials refine on the env's
                    responses (a small pattern search that keeps the best)
search+gravity-ff   the same, with the feed-forward gain fixed to Ĝ
==================  ==========================================================================

The rule-based tuners propose the same gains in every trial.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares, minimize

from baselines.agent import Agent
from baselines.registry import register_agent
from medrob_gym._validation import check_choice
from medrob_gym.errors import InvalidArgumentError
from medrob_gym.pid.experiments import analyse_relay
from medrob_gym.pid.metrics import response_cost, response_metrics
from medrob_gym.pid.rules import cohen_coon, simc, ziegler_nichols_relay, ziegler_nichols_step
from medrob_gym.pid.simulate import (
    PlantArrays,
    simulate_closed_loop,
    simulate_open_loop,
    simulate_relay,
)

__all__ = [
    "FeatureRuleTuner",
    "GreyBoxModel",
    "ModelSearchTuner",
    "fit_grey_box",
]

ENV_ID = "MedRob/PIDTuning-v0"
FloatArray = NDArray[np.float64]

#: the smallest dead time handed to the FOPDT rules (one controller sample would be 1 ms)
_MIN_DEAD_TIME_S = 1e-3
#: the rules :func:`rule_gains` knows
_RULES = ("ziegler-nichols", "zn-step", "cohen-coon", "simc")


def _pid_env(env: gym.Env[Any, Any]) -> Any:
    u = env.unwrapped
    if not hasattr(u, "gains_to_action") or not hasattr(u, "scenario"):
        raise InvalidArgumentError(f"env: {type(u).__name__} is not a PIDTuningEnv")
    return u


def rule_gains(rule: str, f: dict[str, float]) -> FloatArray:
    """Gains (K_p, K_i, K_d) of a named classical rule from the identification features."""
    if rule == "ziegler-nichols":
        return ziegler_nichols_relay(f["ultimate_gain"], f["ultimate_period_s"])
    if rule == "zn-step":
        return ziegler_nichols_step(
            f["fopdt_gain_rad_per_nm"],
            f["tangent_time_constant_s"],
            max(f["tangent_dead_time_s"], _MIN_DEAD_TIME_S),
        )
    k, t, dead = (
        f["fopdt_gain_rad_per_nm"],
        f["fopdt_time_constant_s"],
        max(f["fopdt_dead_time_s"], _MIN_DEAD_TIME_S),
    )
    if rule == "cohen-coon":
        return cohen_coon(k, t, dead)
    if rule == "simc":
        return simc(k, t, dead)
    raise InvalidArgumentError(f"rule: unknown tuning rule {rule!r}")


class FeatureRuleTuner(Agent):
    """A classical rule applied to the identification features; same gains every trial.

    ``feedforward=True`` adds the gravity feed-forward gain Ĝ = τ₀ / sin θ_ss.
    """

    def __init__(self, rule: str = "ziegler-nichols", feedforward: bool = False) -> None:
        self.rule = check_choice(rule, "rule", _RULES)
        self.feedforward = feedforward
        self._env: Any = None
        self._action: NDArray[np.float32] | None = None

    def reset(self, env: gym.Env[Any, Any], *, seed: int | None = None) -> None:
        self._env = _pid_env(env)
        if self.feedforward and not self._env.feedforward:
            raise InvalidArgumentError(
                f"{self.rule}+gravity-ff: the env was made with feedforward=False; "
                "make it with feedforward=True (the default)"
            )
        self._action = None

    def gains(self, info: dict[str, Any]) -> tuple[FloatArray, float]:
        f = info["identification"]
        g = rule_gains(self.rule, f)
        ff = float(f["gravity_torque_estimate_nm"]) if self.feedforward else 0.0
        return g, ff

    def act(self, observation: Any, info: dict[str, Any]) -> NDArray[np.float32]:
        if self._env is None:
            raise RuntimeError(f"{type(self).__name__}.act called before reset(env)")
        if self._action is None:
            g, ff = self.gains(info)
            self._action = self._env.gains_to_action(*g, feedforward_nm=ff)
        return self._action


# ---------------------------------------------------------------------------------------------
# grey-box identification for the model-based search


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


class ModelSearchTuner(Agent):
    """Nelder–Mead on the cost of a grey-box model, then pattern-search refinement on the env.

    Arguments: ``feedforward`` (fix the feed-forward gain to Ĝ), ``maxfev`` (model evaluations
    of Nelder–Mead), ``refine`` (use trials 2… to try ±``refine_step`` (in action units) on one
    gain at a time around the best trial, keeping the best), robustness variants
    ``inertia_scales`` × ``extra_delays_s`` (the cost is the worst over them).
    """

    def __init__(
        self,
        feedforward: bool = False,
        maxfev: int = 150,
        refine: bool = True,
        refine_step: float = 0.04,
        inertia_scales: tuple[float, ...] = (0.8, 1.0, 1.25),
        extra_delays_s: tuple[float, ...] = (0.0, 0.002),
    ) -> None:
        self.feedforward = feedforward
        self.maxfev = maxfev
        self.refine = refine
        self.refine_step = refine_step
        self.inertia_scales = inertia_scales
        self.extra_delays_s = extra_delays_s
        self._env: Any = None

    def reset(self, env: gym.Env[Any, Any], *, seed: int | None = None) -> None:
        self._env = _pid_env(env)
        if self.feedforward and not self._env.feedforward:
            raise InvalidArgumentError(
                "search+gravity-ff: the env was made with feedforward=False; "
                "make it with feedforward=True (the default)"
            )
        self.model_: GreyBoxModel | None = None
        self.best_action_: NDArray[np.float32] | None = None
        self.best_cost_ = np.inf
        self._pending: NDArray[np.float32] | None = None
        self._candidates: list[NDArray[np.float32]] = []

    def _optimise(self, info: dict[str, Any]) -> NDArray[np.float32]:
        env = self._env
        feats = info["identification"]
        ff = float(feats["gravity_torque_estimate_nm"]) if self.feedforward else 0.0
        try:
            model = fit_grey_box(info["identification_records"], feats, env.torque_limit_nm)
        except InvalidArgumentError:
            # the records do not support a model (e.g. no clean limit cycle): fall back to Z–N
            return env.gains_to_action(*rule_gains("ziegler-nichols", feats), feedforward_nm=ff)  # type: ignore[no-any-return]
        self.model_ = model
        i_s, d_s = np.meshgrid(self.inertia_scales, self.extra_delays_s)
        plants = model.plants(
            env.torque_limit_nm, inertia_scale=i_s.ravel(), extra_delay_s=d_s.ravel()
        )
        sc = env.scenario
        weights = env.weights

        def cost(x: FloatArray) -> float:
            full = np.append(x, -1.0) if env.feedforward else x
            gains, _ = env.action_to_gains(full)
            resp = simulate_closed_loop(plants, gains, sc, feedforward_nm=ff)
            return float(np.max(response_cost(response_metrics(resp, sc), sc, weights)))

        z = env.gains_to_action(*rule_gains("ziegler-nichols", feats))[:3].astype(np.float64)
        res = minimize(
            cost,
            z,
            method="Nelder-Mead",
            bounds=[(-1.0, 1.0)] * 3,
            options={"maxfev": self.maxfev, "xatol": 1e-3, "fatol": 1e-4},
        )
        x = res.x if res.fun <= cost(z) else z
        return env.gains_to_action(
            *env.action_to_gains(np.append(x, -1.0) if env.feedforward else x)[0], feedforward_nm=ff
        )

    def act(self, observation: Any, info: dict[str, Any]) -> NDArray[np.float32]:
        if self._env is None:
            raise RuntimeError("ModelSearchTuner.act called before reset(env)")
        if self.best_action_ is None and self._pending is None:
            self._pending = self._optimise(info)
            return self._pending
        # the response to the pending action arrived in this info
        if self._pending is not None and not info.get("unstable", False):
            if info["cost"] < self.best_cost_:
                self.best_cost_ = float(info["cost"])
                self.best_action_ = self._pending
                self._candidates = self._neighbours(self._pending) if self.refine else []
        elif self.best_action_ is None and self._pending is not None:
            self.best_action_ = self._pending
        if not self._candidates or self.best_action_ is None:
            self._pending = self.best_action_
            return self.best_action_  # type: ignore[return-value]
        self._pending = self._candidates.pop(0)
        return self._pending

    def _neighbours(self, a: NDArray[np.float32]) -> list[NDArray[np.float32]]:
        out = []
        for i in (0, 2, 1):
            for s in (+1.0, -1.0):
                b = a.copy()
                b[i] = np.clip(b[i] + s * self.refine_step, -1.0, 1.0)
                out.append(b)
        return out


register_agent(
    ENV_ID,
    "ziegler-nichols",
    FeatureRuleTuner,
    "Ziegler–Nichols PID from a relay experiment (Ku ≈ 4h/(πa), Pu of the limit cycle)",
    rule="ziegler-nichols",
)
register_agent(
    ENV_ID,
    "zn-step",
    FeatureRuleTuner,
    "Ziegler–Nichols reaction-curve PID from the open-loop step's tangent",
    rule="zn-step",
)
register_agent(
    ENV_ID, "cohen-coon", FeatureRuleTuner, "Cohen–Coon PID from an FOPDT fit", rule="cohen-coon"
)
register_agent(
    ENV_ID, "simc", FeatureRuleTuner, "Skogestad SIMC PI (τc = L) from an FOPDT fit", rule="simc"
)
register_agent(
    ENV_ID,
    "pid+gravity-ff",
    FeatureRuleTuner,
    "Ziegler–Nichols PID plus Lagrange gravity feed-forward Ĝ sin r (Ĝ from the step test)",
    rule="ziegler-nichols",
    feedforward=True,
)
register_agent(
    ENV_ID,
    "search",
    ModelSearchTuner,
    "Nelder–Mead on the cost of a grey-box model fitted to the identification records, "
    "then pattern search on the env's responses",
)
register_agent(
    ENV_ID,
    "search+gravity-ff",
    ModelSearchTuner,
    "model-based Nelder–Mead search with the gravity feed-forward fixed to Ĝ",
    feedforward=True,
)
