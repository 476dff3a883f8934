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

import numpy as np
from medrob_gym.baselines.agent import Agent
from medrob_gym.baselines.registry import register_agent
from scipy.optimize import minimize

from medrob_gym._validation import check_choice
from medrob_gym.envs.task import Task
from medrob_gym.errors import InvalidArgumentError
from medrob_gym.pid.greybox import GreyBoxModel, fit_grey_box
from medrob_gym.pid.metrics import response_cost, response_metrics
from medrob_gym.pid.rules import RULES, rule_gains
from medrob_gym.pid.simulate import simulate_closed_loop
from medrob_gym.typing import Float32Array, FloatArray

__all__ = ["FeatureRuleTuner", "ModelSearchTuner"]

ENV_ID = "MedRob/PIDTuning-v0"


def _pid_task(task: Task) -> Task:
    if "gain_map" not in task.params or "scenario" not in task.params:
        raise InvalidArgumentError(f"task: {task.env_id} is not a PIDTuning task")
    return task


class FeatureRuleTuner(Agent):
    """A classical rule applied to the identification features; same gains every trial.

    ``feedforward=True`` adds the gravity feed-forward gain Ĝ = τ₀ / sin θ_ss.
    """

    def __init__(self, rule: str = "ziegler-nichols", feedforward: bool = False) -> None:
        self.rule = check_choice(rule, "rule", RULES)
        self.feedforward = feedforward
        self._env: Any = None
        self._action: Float32Array | None = None

    def reset(self, task: Task, *, seed: int | None = None) -> None:
        self._env = _pid_task(task)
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

    def act(self, observation: Any, info: dict[str, Any]) -> Float32Array:
        if self._env is None:
            raise RuntimeError(f"{type(self).__name__}.act called before reset(task)")
        if self._action is None:
            g, ff = self.gains(info)
            self._action = self._env.gain_map.gains_to_action(*g, feedforward_nm=ff)
        return self._action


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

    def reset(self, task: Task, *, seed: int | None = None) -> None:
        self._env = _pid_task(task)
        if self.feedforward and not self._env.feedforward:
            raise InvalidArgumentError(
                "search+gravity-ff: the env was made with feedforward=False; "
                "make it with feedforward=True (the default)"
            )
        self.model_: GreyBoxModel | None = None
        self.best_action_: Float32Array | None = None
        self.best_cost_ = np.inf
        self._pending: Float32Array | None = None
        self._candidates: list[Float32Array] = []

    def _optimise(self, info: dict[str, Any]) -> Float32Array:
        env = self._env
        feats = info["identification"]
        ff = float(feats["gravity_torque_estimate_nm"]) if self.feedforward else 0.0
        try:
            model = fit_grey_box(info["identification_records"], feats, env.torque_limit_nm)
        except InvalidArgumentError:
            # the records do not support a model (e.g. no clean limit cycle): fall back to Z–N
            return env.gain_map.gains_to_action(
                *rule_gains("ziegler-nichols", feats), feedforward_nm=ff
            )  # type: ignore[no-any-return]
        self.model_ = model
        i_s, d_s = np.meshgrid(self.inertia_scales, self.extra_delays_s)
        plants = model.plants(
            env.torque_limit_nm, inertia_scale=i_s.ravel(), extra_delay_s=d_s.ravel()
        )
        sc = env.scenario
        weights = env.weights

        def cost(x: FloatArray) -> float:
            full = np.append(x, -1.0) if env.feedforward else x
            gains, _ = env.gain_map.action_to_gains(full)
            resp = simulate_closed_loop(plants, gains, sc, feedforward_nm=ff)
            return float(np.max(response_cost(response_metrics(resp, sc), sc, weights)))

        z = env.gain_map.gains_to_action(*rule_gains("ziegler-nichols", feats))[:3].astype(
            np.float64
        )
        res = minimize(
            cost,
            z,
            method="Nelder-Mead",
            bounds=[(-1.0, 1.0)] * 3,
            options={"maxfev": self.maxfev, "xatol": 1e-3, "fatol": 1e-4},
        )
        x = res.x if res.fun <= cost(z) else z
        return env.gain_map.gains_to_action(
            *env.gain_map.action_to_gains(np.append(x, -1.0) if env.feedforward else x)[0],
            feedforward_nm=ff,
        )

    def act(self, observation: Any, info: dict[str, Any]) -> Float32Array:
        if self._env is None:
            raise RuntimeError("ModelSearchTuner.act called before reset(task)")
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

    def _neighbours(self, a: Float32Array) -> list[Float32Array]:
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
