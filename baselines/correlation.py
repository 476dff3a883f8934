"""Correlation models (with a surrogate predictor) as policies for ``MedRob/Correlation-v0``.

What the agent sees (the env's documented measurements): the newest delayed surrogate sample
``info["surrogate_mm"]`` every step and, when an X-ray image arrives (``info["xray_new"]``),
the internal target ``info["xray_mm"]`` with the surrogate at its acquisition time
``info["xray_surrogate_mm"]``. Like CyberKnife Synchrony it

1. predicts the surrogate one latency ahead with an online predictor
   (:mod:`medrob_gym.predictors`, ``horizon = latency_steps``);
2. keeps the last ``max_pairs`` (surrogate, target) pairs and refits the correlation model
   (:mod:`medrob_gym.predictors.correlation`) whenever a new X-ray arrives;
3. commands ``model(predicted surrogate)`` through the task's ``prediction_to_action``.

The first model is fitted on the X-rays taken before the episode (reset info
``xray_history_mm`` / ``xray_history_surrogate_mm``). The surrogate velocity (for the
hysteresis-aware polynomial and SVR models) is a 0.2 s finite difference of the surrogate
stream: at an X-ray, at its acquisition sample (``xray_delay_steps - latency_steps`` samples
back in the delayed stream; else the stream sample nearest to ``xray_surrogate_mm``); for the
command, of the predicted surrogate. The initial X-rays have no known velocity, so the model
uses the velocity only once ``min_pairs`` pairs with a velocity exist. Without any model the
newest X-ray position is held (or the action 0 before the first X-ray).

Registered: ``linear``, ``polynomial`` (dual linear), ``svr`` (each with a ``nlms`` surrogate
predictor); see :data:`AGENTS`.
"""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np
from medrob_gym.baselines.agent import Agent
from medrob_gym.baselines.registry import register_agent

from medrob_gym.envs.task import Task
from medrob_gym.errors import InvalidArgumentError
from medrob_gym.predictors import Predictor, make_predictor
from medrob_gym.predictors.correlation import Correlator, make_correlation_model

__all__ = ["CorrelationAgent"]

ENV_ID = "MedRob/Correlation-v0"


class CorrelationAgent(Agent):
    """Surrogate predictor + correlation model refitted at every X-ray.

    Args:
        model: ``"linear"``, ``"polynomial"`` or ``"svr"``.
        predictor: The surrogate predictor's name (default ``nlms``).
        max_pairs: The model is fitted on the last this many X-ray pairs.
        min_pairs: Pairs needed before the model is used.
        match_window_s: How far back the X-ray's surrogate sample is searched in the stream (s).
        model_params, predictor_params: Hyperparameters of the two.
    """

    task_families = ("MedRob/Correlation",)
    required_measurements = (
        "surrogate_mm",
        "xray_new",
        "xray_mm",
        "xray_surrogate_mm",
        "reference_mm",
    )

    def __init__(
        self,
        model: str = "linear",
        predictor: str = "nlms",
        max_pairs: int = 30,
        min_pairs: int = 6,
        match_window_s: float = 3.0,
        model_params: dict[str, Any] | None = None,
        predictor_params: dict[str, Any] | None = None,
    ) -> None:
        self.model = model
        self.predictor = predictor
        self.max_pairs = max_pairs
        self.min_pairs = min_pairs
        self.match_window_s = match_window_s
        self.model_params = dict(model_params or {})
        self.predictor_params = dict(predictor_params or {})
        self._task: Task | None = None
        self._pred: Predictor | None = None
        self._corr: Correlator | None = None

    def reset(self, task: Task, *, seed: int | None = None) -> None:
        self._task = self.check_task(task)
        self._reference: np.ndarray | None = None  # reference_mm of the reset info
        self._fs = float(task.sample_rate_hz)
        self._latency = int(task.latency_steps)
        self._pred = make_predictor(
            self.predictor, max(1, self._latency), self._fs, **self.predictor_params
        )
        #: samples over which velocities are differenced (0.2 s: the noise of a one-sample
        #: difference would swamp the breathing velocity)
        self._lag = max(1, round(0.2 * self._fs))
        # where the X-ray's acquisition sample sits in our (latency-delayed) surrogate stream
        delay = task.params.get("xray_delay_steps")
        self._xray_offset = None if delay is None else int(delay) - self._latency
        n_keep = max(3, round(self.match_window_s * self._fs), (self._xray_offset or 0) + 2)
        self._stream: deque[np.ndarray] = deque(maxlen=n_keep + self._lag)
        self._preds: deque[np.ndarray] = deque(maxlen=self._lag + 1)
        self._pairs: deque[tuple[np.ndarray, np.ndarray, float]] = deque(maxlen=self.max_pairs)
        self._corr = None
        self._last_xray: np.ndarray | None = None
        self._axis: np.ndarray | None = None
        self._started = False

    def _main_axis(self) -> np.ndarray:
        """The surrogate's main breathing direction (sign: the larger component positive)."""
        s = np.array(self._stream)
        if s.shape[0] < 3 or not np.any(s.std(axis=0) > 0):
            return np.eye(s.shape[1])[0]
        axis = np.linalg.svd(s - s.mean(axis=0), full_matrices=False)[2][0]
        return np.asarray(axis if axis[np.argmax(np.abs(axis))] > 0 else -axis)

    def _stream_axis(self) -> np.ndarray:
        """:meth:`_main_axis` of the stream as it is this step (computed once, when needed)."""
        if self._axis is None:
            self._axis = self._main_axis()
        return self._axis

    def _velocity_at(self, surrogate: np.ndarray) -> float:
        """Velocity (mm/s along the main axis) of the stream at the X-ray's acquisition: its
        known position in the stream (``xray_delay_steps - latency_steps`` samples back), else
        the stream sample nearest to ``surrogate`` (NaN if the stream is too short)."""
        s = np.array(self._stream)
        off = self._xray_offset
        if off is not None and 0 <= off < s.shape[0] - self._lag:
            i = s.shape[0] - 1 - off
        elif s.shape[0] > self._lag:
            i = self._lag + int(np.argmin(np.linalg.norm(s[self._lag :] - surrogate, axis=1)))
        else:
            return float("nan")
        return float((s[i] - s[i - self._lag]) @ self._stream_axis() * self._fs / self._lag)

    def _refit(self) -> None:
        pairs = list(self._pairs)
        with_v = [p for p in pairs if np.isfinite(p[2])]
        use_v = len(with_v) >= self.min_pairs
        chosen = with_v if use_v else pairs
        if len(chosen) < min(self.min_pairs, 2 + len(chosen[0][0]) if chosen else 3):
            return
        S = np.array([p[0] for p in chosen])
        T = np.array([p[1] for p in chosen])
        V = np.array([p[2] for p in chosen]) if use_v else None
        try:
            self._corr = make_correlation_model(self.model, **self.model_params).fit(
                S, T, surrogate_velocity=V
            )
            self._uses_v = use_v
        except InvalidArgumentError:  # too few pairs for this model yet: keep the old one
            pass

    def act(self, observation: Any, info: dict[str, Any]) -> np.ndarray:
        if self._pred is None or self._task is None:
            raise RuntimeError("CorrelationAgent.act called before reset(task)")
        if self._reference is None and "reference_mm" in info:
            self._reference = np.asarray(info["reference_mm"], dtype=np.float64)
        s = np.asarray(info["surrogate_mm"], dtype=np.float64).ravel()
        self._stream.append(s)
        self._axis = None  # the stream changed: its main axis is recomputed on first use
        refit = False
        if not self._started:  # the X-rays taken before the episode (reset info)
            self._started = True
            hist = info.get("xray_history_mm")
            hist_s = info.get("xray_history_surrogate_mm")
            if hist is not None and hist_s is not None:
                for xr, xs in zip(np.atleast_2d(hist), np.atleast_2d(hist_s), strict=False):
                    self._pairs.append((np.asarray(xs, float), np.asarray(xr, float), np.nan))
                    self._last_xray = np.asarray(xr, float)
                refit = True
        if bool(info.get("xray_new", False)):
            xray = np.asarray(info["xray_mm"], dtype=np.float64).ravel()
            xs = np.asarray(info["xray_surrogate_mm"], dtype=np.float64).ravel()
            if np.all(np.isfinite(xray)) and np.all(np.isfinite(xs)):
                self._pairs.append((xs, xray, self._velocity_at(xs)))
                self._last_xray = xray
                refit = True
        if refit:
            self._refit()
        s_pred = self._pred.update(s) if self._latency >= 1 else s
        self._preds.append(s_pred)
        if self._corr is not None:
            v = None
            if self._uses_v:
                old = self._preds[0]
                lag = len(self._preds) - 1
                axis = self._stream_axis()
                v = [0.0 if lag == 0 else float((s_pred - old) @ axis) * self._fs / lag]
            target = self._corr.predict(s_pred[None], surrogate_velocity=v)[0]
        elif self._last_xray is not None:
            target = self._last_xray
        else:
            return np.zeros(self._task.action_space.shape or (1,), dtype=np.float32)
        assert self._reference is not None, "the reset info holds reference_mm"
        return self._task.prediction_to_action(target, self._reference)


#: name -> (correlation model, its hyperparameters, description). The polynomial agent uses
#: Synchrony's *dual linear* model (degree 1, one line for inhale, one for exhale): on
#: Correlation-v0 (seeds 100-103, not the leaderboard's) it beat the dual quadratic
#: (relative RMS 0.26 vs 0.53: the quadratic branches over-fit the ~10 X-rays each) and linear
#: (0.28).
AGENTS: dict[str, tuple[str, dict[str, Any], str]] = {
    "linear": ("linear", {}, "linear correlation (least squares) + nLMS surrogate prediction"),
    "polynomial": (
        "polynomial",
        {"degree": 1, "hysteresis": True},
        "dual (inhale/exhale) linear correlation, CyberKnife Synchrony + nLMS prediction",
    ),
    "svr": ("svr", {}, "SVR correlation on surrogate and velocity + nLMS prediction"),
}

for _name, (_model, _params, _desc) in AGENTS.items():
    register_agent(ENV_ID, _name, CorrelationAgent, _desc, model=_model, model_params=_params)
