"""Motion predictors as policies for ``MedRob/Tracking-v0`` and ``MedRob/Tracking-v1``.

The agent sees only what a real tracking system sees: the newest (delayed) measurement
``info["measurement_mm"]`` and, at the first decision of an episode, the older measurements in
the observation. It feeds them to an online predictor with ``horizon = latency_steps`` and
commands the prediction through the task's ``prediction_to_action``::

    agent = make_agent("MedRob/Tracking-v0", "fast-lane")

Registered: ``none`` (reference), ``mulin``, ``lms``, ``nlms``, ``rls``, ``kalman``, ``svr``,
``fast-lane`` — each with the default hyperparameters of :mod:`medrob_gym.predictors`, on
both ids (v1's observation has one more entry, the measurement age, after the ones the agent
reads; trained RL agents are registered only on the id they were trained on).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from medrob_gym.baselines.agent import Agent
from medrob_gym.baselines.registry import register_agent

from medrob_gym.envs.task import Task
from medrob_gym.predictors import PREDICTORS, Predictor, make_predictor

__all__ = ["PredictorAgent"]

ENV_ID = "MedRob/Tracking-v0"
#: every id the predictor agents are registered on
ENV_IDS = (ENV_ID, "MedRob/Tracking-v1")


class PredictorAgent(Agent):
    """Commands the prediction, one latency ahead, of an online predictor.

    Args:
        predictor: A name of :data:`medrob_gym.predictors.PREDICTORS`.
        warm_start: Feed the older measurements of the first observation to the predictor before the
            first decision (they are measurements, so a real system has them too).
    **params:
        Hyperparameters of the predictor.
    """

    task_families = ("MedRob/Tracking",)
    required_measurements = ("measurement_mm",)

    def __init__(self, predictor: str = "nlms", warm_start: bool = True, **params: Any) -> None:
        self.predictor = predictor
        self.warm_start = warm_start
        self.params = params
        self._task: Task | None = None
        self._pred: Predictor | None = None
        self._first = True

    def reset(self, task: Task, *, seed: int | None = None) -> None:
        self._task = self.check_task(task)
        self._latency = int(task.latency_steps)
        self._pred = make_predictor(
            self.predictor, max(1, self._latency), float(task.sample_rate_hz), **self.params
        )
        self._first = True

    def _history(self, observation: Any, newest: np.ndarray) -> np.ndarray:
        """The older measurements (mm, oldest first) encoded in the first observation."""
        task = self._task
        assert task is not None
        obs = np.asarray(observation, dtype=np.float64).ravel()
        d = newest.shape[0]
        n_hist = int(task.params.get("history", 0) or 0)
        if n_hist <= 0 or obs.size < (n_hist + 1) * d:
            return np.zeros((0, d))
        rel = obs[: n_hist * d].reshape(n_hist, d)  # relative to newest, scale_mm units
        return np.asarray(newest + rel * float(task.scale_mm))

    def act(self, observation: Any, info: dict[str, Any]) -> np.ndarray:
        if self._pred is None or self._task is None:
            raise RuntimeError("PredictorAgent.act called before reset(task)")
        y = np.asarray(info["measurement_mm"], dtype=np.float64)
        if self._first:
            self._first = False
            if self.warm_start:
                for old in self._history(observation, y):
                    self._pred.update(old)
        pred = self._pred.update(y)
        if self._latency < 1:  # no latency: the newest measurement is the target
            pred = y
        return self._task.prediction_to_action(pred, y)


_DESCRIPTIONS = {
    "none": "no prediction: hold the newest measurement (the reference)",
    "mulin": "MULIN (order 1, exponential smoothing), Ernst & Schweikard 2008",
    "lms": "scalar-weight LMS (Schweikard & Ernst 2015)",
    "nlms": "normalised LMS on the increments (15 taps)",
    "rls": "recursive least squares on the increments",
    "ridge": "online ridge regression on lagged increments, lag window and α chosen online",
    "kalman": "Kalman predictor (filterpy; constant velocity model)",
    "svr": "SVRpred: sklearn SVR on lagged increments, retrained online",
    "fast-lane": "fast lane over nLMS and MULIN lanes (Ernst et al. 2008)",
    "gru": "GRU pre-trained on the train split + causal online ridge readout",
}

for _env_id in ENV_IDS:
    for _name in PREDICTORS:
        register_agent(
            _env_id,
            _name,
            PredictorAgent,
            _DESCRIPTIONS.get(_name, _name),
            kind="reference" if _name == "none" else "classical",
            predictor=_name,
        )
