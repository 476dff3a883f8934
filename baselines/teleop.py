"""Tremor cancellers and delay compensators as policies for ``MedRob/Teleop-v0`` and ``-v1``.

Every agent is one pipeline on the newest received (delayed, scaled) master sample
``info["master_mm"]`` -- the only master measurement a real replicator has -- plus the packet's
timestamp age ``info["master_age_ms"]``::

    m  --[canceller]-->  m_f  --[compensator]-->  setpoint  --> task.prediction_to_action

Cancellers (:mod:`medrob_gym.teleop.tremor`): ``lowpass`` (causal Butterworth), ``wflc`` (Riviere et al.
1998), ``bmflc`` (Veluvolu et al.). Compensators predict the intended motion ``h`` steps ahead,
``h = env.unwrapped.latency_steps`` (mean channel delay + the control period):
``kalman``, ``mulin``, ``nlms`` (:mod:`medrob_gym.predictors`, fed every control step), and
``smith``, a Smith-predictor-style scheme: an internal constant-velocity model of the master
(filterpy Kalman filter) is updated only when a *new* packet arrives, and its output is moved
forward by the packet's *measured* age (timestamps), so jitter and packet loss are compensated
too: ``setpoint = x_model(t_sent) + v_model * (age + lead)``, i.e. the newest sample plus the
model's motion since it was sent (:mod:`medrob_gym.teleop.compensators`).

Registered names: ``passthrough``, ``lowpass``, ``wflc``, ``bmflc``, ``kalman``, ``mulin``,
``nlms``, ``smith``, and canceller+compensator combinations such as ``wflc+smith``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from medrob_gym.baselines.agent import Agent
from medrob_gym.baselines.registry import register_agent

from medrob_gym.envs.task import Task
from medrob_gym.errors import InvalidArgumentError
from medrob_gym.predictors import PREDICTORS, Predictor, make_predictor
from medrob_gym.teleop.compensators import JitterBuffer, MinJerkCompensator, SmithCompensator
from medrob_gym.teleop.tremor import BMFLC, WFLC, ButterworthLowpass, TremorEstimator

__all__ = ["CANCELLERS", "COMPENSATORS", "TeleopAgent"]

ENV_ID = "MedRob/Teleop-v0"
#: every id the agents are registered on (v1: the same env with a tremor term in the reward)
ENV_IDS = (ENV_ID, "MedRob/Teleop-v1")

#: canceller name -> (class, tuned hyperparameters)
CANCELLERS: dict[str, tuple[Callable[..., TremorEstimator], dict[str, Any]]] = {
    "lowpass": (ButterworthLowpass, {"cutoff_hz": 4.0, "order": 2}),
    "wflc": (WFLC, {"mu": 0.05, "mu0": 0.005}),
    "bmflc": (BMFLC, {"mu": 0.01, "df_hz": 0.1}),
}

#: compensator name -> tuned hyperparameters (predictors of medrob_gym.predictors, or smith)
COMPENSATORS: dict[str, dict[str, Any]] = {
    "kalman": {"model": "ca", "q": 0.1, "r": 1e-3},
    "mulin": {"order": 1, "mu": 0.05},
    "nlms": {"mu": 0.1, "taps": 8},
    "smith": {"q": 100.0, "r": 1e-3, "lead_steps": 1.0},
    "minjerk": {},
}

#: compensators implemented here (the others come from medrob_gym.predictors)
_OWN = ("smith", "minjerk")


class TeleopAgent(Agent):
    """Canceller and/or compensator on the newest received master sample.

    Args:
        canceller: ``None``, ``"lowpass"``, ``"wflc"`` or ``"bmflc"``.
        compensator: ``None``, ``"smith"`` or a predictor name (``"kalman"``, ``"mulin"``, ...).
        canceller_params, compensator_params: hyperparameters (default: the tuned ones of
            :data:`CANCELLERS` / :data:`COMPENSATORS`).
        extra_steps: added to the predictor horizon.
        dejitter: put a :class:`JitterBuffer` first (default: whenever a canceller or a
            compensator is used; never for passthrough). The stream after it is exactly
            ``channel.max_delay_steps`` old, and the predictor horizon is that + 1 + extra_steps.
    """

    task_families = ("MedRob/Teleop",)
    required_measurements = ("master_mm", "master_age_ms")

    def __init__(
        self,
        canceller: str | None = None,
        compensator: str | None = None,
        *,
        canceller_params: dict[str, Any] | None = None,
        compensator_params: dict[str, Any] | None = None,
        extra_steps: int = 0,
        dejitter: bool | None = None,
    ) -> None:
        if canceller is not None and canceller not in CANCELLERS:
            raise InvalidArgumentError(
                f"canceller: unknown {canceller!r}; available: {', '.join(CANCELLERS)}"
            )
        if compensator is not None and compensator not in (*_OWN, *PREDICTORS):
            raise InvalidArgumentError(
                f"compensator: unknown {compensator!r}; available: "
                f"{', '.join((*_OWN, *PREDICTORS))}"
            )
        self.canceller = canceller
        self.compensator = compensator
        self.canceller_params = canceller_params
        self.compensator_params = compensator_params
        self.extra_steps = int(extra_steps)
        self.dejitter = (canceller or compensator) is not None if dejitter is None else dejitter
        self._task: Task | None = None
        self._buffer: JitterBuffer | None = None
        self._cancel: TremorEstimator | None = None
        self._pred: Predictor | None = None
        self._smith: SmithCompensator | None = None
        self._minjerk: MinJerkCompensator | None = None
        self._origin: np.ndarray | None = None

    def reset(self, task: Task, *, seed: int | None = None) -> None:
        self.check_task(task)
        if task.params.get("control_mode", "setpoint") != "setpoint":
            raise InvalidArgumentError(
                f"{self.name or 'teleop agent'}: needs control_mode='setpoint' (the agents "
                "command tip setpoints)"
            )
        self._task = task
        rate = float(task.sample_rate_hz)
        self._rate = rate
        self._cancel = None
        if self.canceller is not None:
            cls, defaults = CANCELLERS[self.canceller]
            params = defaults if self.canceller_params is None else self.canceller_params
            self._cancel = cls(rate, **params)
        self._buffer = None
        latency = int(task.latency_steps)
        if self.dejitter:
            self._buffer = JitterBuffer(int(task.channel_max_delay_steps))
            latency = self._buffer.delay_steps + 1
        self._latency = latency
        self._lead = 1.0 + self.extra_steps  # the control period (+ extra), beyond the age
        self._pred = self._smith = self._minjerk = None
        if self.compensator is not None:
            defaults = COMPENSATORS.get(self.compensator, {})
            params = defaults if self.compensator_params is None else self.compensator_params
            if self.compensator == "smith":
                self._smith = SmithCompensator(rate, **params)
            elif self.compensator == "minjerk":
                self._minjerk = MinJerkCompensator(rate, **params)
            else:
                horizon = max(1, latency + self.extra_steps)
                self._pred = make_predictor(self.compensator, horizon, rate, **params)
        self._origin = None

    def setpoint(self, info: dict[str, Any]) -> np.ndarray:
        """The setpoint (mm) for this step from ``info["master_mm"]`` (and its age)."""
        m = np.asarray(info["master_mm"], dtype=np.float64)
        if self._origin is None:
            self._origin = m.copy()  # work relative to the first sample (well-conditioned)
        y = m - self._origin
        age_steps = float(info["master_age_ms"]) * self._rate / 1e3
        if self._buffer is not None:
            y = self._buffer.update(y, age_steps)
            age_steps = float(self._buffer.delay_steps)
        if self._cancel is not None:
            y = self._cancel.cancel(y)
        if self._smith is not None:
            y = self._smith.update(y, age_steps)
        elif self._minjerk is not None:
            y = self._minjerk.update(y, age_steps + self._lead)
        elif self._pred is not None:
            y = self._pred.update(y)
        return np.asarray(y + self._origin)

    def act(self, observation: Any, info: dict[str, Any]) -> np.ndarray:
        if self._task is None:
            raise RuntimeError("TeleopAgent.act called before reset(task)")
        return self._task.prediction_to_action(self.setpoint(info), info["master_mm"])


def _describe(canceller: str | None, compensator: str | None) -> str:
    parts = {
        None: "",
        "lowpass": "causal Butterworth low-pass (4 Hz, order 2)",
        "wflc": "WFLC tremor canceller (Riviere et al. 1998)",
        "bmflc": "BMFLC tremor canceller (Veluvolu et al.)",
        "kalman": "constant-acceleration Kalman predictor (filterpy)",
        "mulin": "MULIN predictor",
        "nlms": "nLMS predictor",
        "smith": "Smith-predictor-style compensation with packet timestamps",
        "minjerk": "minimum-jerk reach fitting (intention prediction)",
    }
    text = " + ".join(p for p in (parts[canceller], parts[compensator]) if p)
    return text or "the newest received master sample as setpoint (no filtering, no prediction)"


#: (name, canceller, compensator) of every registered agent
AGENTS: tuple[tuple[str, str | None, str | None], ...] = (
    ("passthrough", None, None),
    ("lowpass", "lowpass", None),
    ("wflc", "wflc", None),
    ("bmflc", "bmflc", None),
    ("kalman", None, "kalman"),
    ("mulin", None, "mulin"),
    ("nlms", None, "nlms"),
    ("smith", None, "smith"),
    ("wflc+kalman", "wflc", "kalman"),
    ("wflc+mulin", "wflc", "mulin"),
    ("wflc+smith", "wflc", "smith"),
    ("bmflc+smith", "bmflc", "smith"),
    ("minjerk", None, "minjerk"),
    ("wflc+minjerk", "wflc", "minjerk"),
)

for _env_id in ENV_IDS:
    for _name, _canc, _comp in AGENTS:
        register_agent(
            _env_id,
            _name,
            TeleopAgent,
            _describe(_canc, _comp),
            canceller=_canc,
            compensator=_comp,
        )
