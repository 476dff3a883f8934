"""What an agent may know about its environment: a read-only task description.

A controller on a real robot knows its configuration (sample rate, latency, units, gain
ranges) and sees measurements; it never sees the true target, the intended motion or the hidden
plant. :func:`task_of` builds that description from an env, and the leaderboard hands an agent
only the :class:`Task`, the observation and :meth:`Task.measurements` of each ``info``: never the
env object, its internal state or ground truth (``target_mm``, ``intended_mm``, the errors);
those reach only the scorer.

A :class:`Task` holds no reference to the env: numbers, copies of the spaces, frozen values.

=====================  ===========================================================  ==========
env                    ``params``                                                   measurements
=====================  ===========================================================  ==========
Tracking               sample_rate_hz, latency_steps, latency_ms, scale_mm,         measurement_mm,
                       history, axes                                                measurement_age_ms
                                                                                    (v1)
Correlation            sample_rate_hz, latency_steps, xray_delay_steps, scale_mm,   surrogate_mm,
                       axes                                                         xray_* ,
                                                                                    reference_mm
Teleop                 sample_rate_hz, latency_steps, action_scale_mm,              master_mm,
                       channel_max_delay_steps, control_mode                        master_age_ms,
                                                                                    tip_mm
PIDTuning              scenario, weights, torque_limit_nm, feedforward, gain_map    every key
=====================  ===========================================================  ==========
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import gymnasium as gym
import numpy as np

from medrob_gym.errors import InvalidArgumentError
from medrob_gym.typing import Float32Array

__all__ = ["ALL_KEYS", "MEASUREMENT_KEYS", "Task", "offset_action", "task_of"]

#: ``measurement_keys`` of a foreign env that declares none: every key of its info
ALL_KEYS: tuple[str, ...] = ("*",)

#: env name (id without version) -> the info keys that are measurements
MEASUREMENT_KEYS: dict[str, tuple[str, ...]] = {
    "MedRob/Tracking": ("measurement_mm", "measurement_age_ms"),
    "MedRob/Correlation": (
        "surrogate_mm",
        "xray_mm",
        "xray_new",
        "xray_surrogate_mm",
        "xray_age_s",
        "xray_history_mm",
        "xray_history_surrogate_mm",
        "reference_mm",
    ),
    "MedRob/Teleop": ("master_mm", "master_age_ms", "tip_mm"),
    "MedRob/PIDTuning": (
        "identification",
        "identification_records",
        "trial",
        "cost",
        "best_cost",
        "metrics",
        "gains",
        "feedforward_nm",
        "unstable",
    ),
}


def offset_action(
    pred_mm: Any, reference_mm: Any, scale_mm: float, shape: tuple[int, ...]
) -> Float32Array:
    """The action ``clip((pred - reference) / scale, -1, 1)`` commanding position ``pred_mm``.

    The one definition: the envs' own ``prediction_to_action`` and :meth:`Task.prediction_to_action`
    both call it.
    """
    rel = np.asarray(pred_mm, dtype=np.float64) - np.asarray(reference_mm, dtype=np.float64)
    return np.clip(rel / scale_mm, -1.0, 1.0).astype(np.float32).reshape(shape)


@dataclass(frozen=True)
class Task:
    """The read-only description of an env an agent receives (module docstring).

    ``task.sample_rate_hz`` reads ``params["sample_rate_hz"]``; an unknown name is an
    AttributeError, so an agent that asks for more than the task holds fails loudly.
    """

    env_id: str
    observation_space: gym.Space[Any]
    action_space: gym.Space[Any]
    measurement_keys: tuple[str, ...]
    params: Mapping[str, Any]

    def __getattr__(self, name: str) -> Any:
        params = object.__getattribute__(self, "params")
        if name in params:
            return params[name]
        raise AttributeError(f"the task of {self.env_id} has no {name!r}; it has {sorted(params)}")

    def measurements(self, info: Mapping[str, Any]) -> dict[str, Any]:
        """The measurement entries of an env's ``info`` (copies); everything else is dropped."""
        keys = info.keys() if self.measurement_keys == ALL_KEYS else self.measurement_keys
        return {k: copy.deepcopy(info[k]) for k in keys if k in info}

    def prediction_to_action(self, pred_mm: Any, reference_mm: Any) -> Float32Array:
        """The action commanding position ``pred_mm`` (mm), offset from ``reference_mm``.

        The reference is a measurement: Tracking the newest measurement
        (``info["measurement_mm"]``), Teleop the newest received master sample
        (``info["master_mm"]``), Correlation ``reference_mm`` of the reset ``info``.
        """
        scale = self.params.get("action_scale_mm", self.params.get("scale_mm"))
        if scale is None:
            raise InvalidArgumentError(
                f"prediction_to_action: {self.env_id} has no position action"
            )
        shape = self.action_space.shape
        assert shape is not None
        return offset_action(pred_mm, reference_mm, float(scale), shape)


#: class name -> env name, for an env constructed directly (no spec)
_CLASS_NAMES = {
    "TrackingEnv": "MedRob/Tracking",
    "CorrelationEnv": "MedRob/Correlation",
    "TeleopEnv": "MedRob/Teleop",
    "PIDTuningEnv": "MedRob/PIDTuning",
}


def _readonly(x: Any) -> Any:
    if isinstance(x, np.ndarray):
        y = np.array(x, copy=True)
        y.flags.writeable = False
        return y
    return x


def task_of(env: gym.Env[Any, Any]) -> Task:
    """The :class:`Task` of a (wrapped) medrob_gym env, built from its public configuration."""
    u: Any = env.unwrapped
    env_id = env.spec.id if env.spec is not None else type(u).__name__
    # a medrob_gym env is known by its class (also one made without gym.make, or a subclass)
    name = next(
        (_CLASS_NAMES[c.__name__] for c in type(u).__mro__ if c.__name__ in _CLASS_NAMES),
        env_id.rsplit("-v", 1)[0],
    )
    params: dict[str, Any]
    if name not in MEASUREMENT_KEYS:
        # another package's env: its own declared measurement keys (all of info if it declares
        # none: only the env's author knows which of its keys are ground truth)
        keys = getattr(u, "measurement_keys", None)
        return Task(
            env_id=env_id,
            observation_space=copy.deepcopy(env.observation_space),
            action_space=copy.deepcopy(env.action_space),
            measurement_keys=tuple(keys) if keys is not None else ALL_KEYS,
            params=MappingProxyType(dict(getattr(u, "task_params", {}) or {})),
        )
    if name == "MedRob/Tracking":
        params = {
            "sample_rate_hz": float(u.sample_rate_hz),
            "latency_steps": int(u.latency_steps),
            "latency_ms": float(u.params.latency_ms),
            "scale_mm": float(u.scale_mm),
            "history": int(u.params.history),
            "axes": int(u.params.axes),
        }
    elif name == "MedRob/Correlation":
        params = {
            "sample_rate_hz": float(u.sample_rate_hz),
            "latency_steps": int(u.latency_steps),
            "xray_delay_steps": int(u.xray_delay_steps),
            "scale_mm": float(u.scale_mm),
            "axes": int(u.params.axes),
        }
    elif name == "MedRob/Teleop":
        params = {
            "sample_rate_hz": float(u.sample_rate_hz),
            "latency_steps": int(u.latency_steps),
            "action_scale_mm": float(u.action_scale_mm),
            "channel_max_delay_steps": int(u.channel.max_delay_steps),
            "control_mode": str(u.control_mode),
        }
    else:  # PIDTuning
        gm = u.gain_map
        params = {
            "scenario": u.scenario,  # frozen dataclasses
            "weights": u.weights,
            "torque_limit_nm": float(u.torque_limit_nm),
            "feedforward": bool(u.feedforward),
            "gain_map": type(gm)(
                _readonly(gm.gain_low),
                _readonly(gm.gain_high),
                gm.feedforward,
                gm.feedforward_max_nm,
            ),
        }
    return Task(
        env_id=env_id,
        observation_space=copy.deepcopy(env.observation_space),
        action_space=copy.deepcopy(env.action_space),
        measurement_keys=MEASUREMENT_KEYS[name],
        params=MappingProxyType(params),
    )
