"""Every environment refuses bad input the same way, and stays usable afterwards.

One test per rule, parametrised over every registered id and the native Tracking vector env
("vector"). Each bad call must raise :class:`InvalidArgumentError` (a one-line message that
starts with the argument's name and says what is expected), and the env must be exactly as
before: the next valid step equals the step of a twin env that never saw the bad call.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from short_episodes import SHORT as SHORT_EPISODES

import medrob_gym
from medrob_gym.errors import InvalidArgumentError
from medrob_gym.teleop import MasterParams

VECTOR = "vector"  # gym.make_vec("MedRob/Tracking-v0", vectorization_mode="vector_entry_point")
TARGETS = [*medrob_gym.ENV_IDS, VECTOR]
N_VEC = 3

#: short episodes, so that a few dozen steps cross an episode end (and a reset)
SHORT: dict[str, dict[str, Any]] = {**SHORT_EPISODES, VECTOR: {"episode_s": 1.0}}
#: valid steps that cross one episode end of SHORT (26 steps of 1 s at 26 Hz, ...)
PAST_END = {
    "MedRob/Tracking-v0": 28,
    "MedRob/Tracking-v1": 28,
    "MedRob/Correlation-v0": 28,
    "MedRob/Teleop-v0": 22,
    "MedRob/Teleop-v1": 22,
    "MedRob/PIDTuning-v0": 4,
    VECTOR: 28,
}


def make(target: str, **kwargs: Any) -> Any:
    if target == VECTOR:
        kwargs.setdefault("num_envs", N_VEC)
        return gym.make_vec("MedRob/Tracking-v0", vectorization_mode="vector_entry_point", **kwargs)
    return gym.make(target, **kwargs)


def same(x: Any, y: Any) -> bool:
    """Equal step results / infos: dicts, tuples, arrays, numbers (NaN equals NaN)."""
    if isinstance(x, dict):
        return isinstance(y, dict) and x.keys() == y.keys() and all(same(x[k], y[k]) for k in x)
    if isinstance(x, tuple | list):
        return len(x) == len(y) and all(same(a, b) for a, b in zip(x, y, strict=True))
    a, b = np.asarray(x), np.asarray(y)
    return a.shape == b.shape and np.array_equal(a, b, equal_nan=a.dtype.kind in "fc")


class Twins:
    """Two envs made and seeded alike; ``a`` gets the bad calls, ``b`` never does."""

    def __init__(self, target: str, **kwargs: Any) -> None:
        self.target = target
        self.a, self.b = make(target, **kwargs), make(target, **kwargs)
        self.rng = np.random.default_rng(0)
        self.reset(seed=5)

    @property
    def u(self) -> Any:
        return self.a.unwrapped

    def reset(self, seed: int | None = None) -> None:
        ra, rb = self.a.reset(seed=seed), self.b.reset(seed=seed)
        assert same(ra, rb)

    def action(self) -> np.ndarray:
        return self.rng.uniform(-0.7, 0.7, self.a.action_space.shape).astype(np.float32)

    def step(self, n: int = 1) -> None:
        """``n`` valid steps on both; their results must be equal (then both reset alike)."""
        for _ in range(n):
            act = self.action()
            ra, rb = self.a.step(act), self.b.step(act)
            assert same(ra, rb), f"{self.target}: the envs differ after a refused call"
            if self.target != VECTOR and (ra[2] or ra[3]):
                self.reset()
        if hasattr(self.u, "episode_metrics"):
            assert same(self.u.episode_metrics(), self.b.unwrapped.episode_metrics())


def refused(call: Callable[[], Any], name: str, *expected: str) -> str:
    """``call()`` raises InvalidArgumentError: one line, starting with ``name``."""
    with pytest.raises(InvalidArgumentError) as info:
        call()
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith(f"{name}:"), msg
    for text in expected:
        assert text in msg, (text, msg)
    return msg


def _shape_text(shape: tuple[int, ...]) -> str:
    return "(" + ", ".join(map(str, shape)) + (",)" if len(shape) == 1 else ")")


def _action_name(target: str) -> str:
    return "actions" if target == VECTOR else "action"


@pytest.mark.parametrize("target", TARGETS)
def test_non_finite_actions_are_refused_before_anything_changes(target: str) -> None:
    """NaN and ±inf anywhere in the action: an error, and the episode goes on unchanged.

    Bugs caught: a NaN kept in the beam and every later observation (Tracking), a NaN reward
    (vector env), NaN read as -1 (Teleop: max(-1, nan) = -1), inf clipped by the speed limit
    and so accepted (Tracking), a trial counted although it raised (PIDTuning), the check
    placed after the state update (the twin comparison fails).
    """
    twins = Twins(target, **SHORT[target])
    twins.step(2)
    shape = twins.a.action_space.shape
    name = _action_name(target)
    for value in (math.nan, math.inf, -math.inf):
        for where in (0, -1):
            bad = np.zeros(shape, np.float32)
            bad.flat[where] = value
            for form in (bad, bad.tolist(), bad.astype(np.float64)):
                refused(lambda f=form: twins.a.step(f), name, "finite")
            twins.step()
    twins.step(PAST_END[target])


@pytest.mark.parametrize("target", [t for t in TARGETS if "Tracking" in t or t == VECTOR])
def test_infinite_actions_are_refused_without_a_speed_limit(target: str) -> None:
    """With ``max_speed_mm_s=None`` an inf action made the observation inf, then NaN."""
    twins = Twins(target, max_speed_mm_s=None, **SHORT[target])
    bad = np.full(twins.a.action_space.shape, np.inf, np.float32)
    refused(lambda: twins.a.step(bad), _action_name(target), "finite")
    twins.step(PAST_END[target])


@pytest.mark.parametrize("target", TARGETS)
def test_wrong_shape_or_type_of_action_is_refused_and_the_env_stays_usable(target: str) -> None:
    """Strings, None, wrong lengths, 2-D arrays, non-numbers: one-line errors naming the
    expected shape; nothing changes.

    Bugs caught: a wrong-shaped action advancing the step counter and reshaping the beam by
    broadcasting (Tracking), a vector env that cannot reset afterwards, "01" read as the
    number 1, a list of the wrong length silently truncated or zipped.
    """
    twins = Twins(target, **SHORT[target])
    twins.step()
    shape = twins.a.action_space.shape
    want = _shape_text(shape)
    longer = (*shape[:-1], shape[-1] + 1)
    bad_actions: list[Any] = [
        "01",
        None,
        0.5,
        np.zeros(0, np.float32),
        np.zeros(longer, np.float32).tolist(),
        np.zeros((1, *shape), np.float32),
        np.zeros((*shape, 1), np.float32),
        np.zeros(shape, bool),
        np.zeros(shape, complex),
        np.full(shape, "0.1"),
        np.full(shape, None, dtype=object),
        [[0.0], [0.0, 0.0]],  # ragged
        {"a": 1},
    ]
    if target == VECTOR:
        bad_actions.append(np.zeros(shape[1:], np.float32))  # one sub-env's action
    for bad in bad_actions:
        refused(lambda b=bad: twins.a.step(b), _action_name(target), want)
        twins.step()
    if target == VECTOR:  # it could not even reset after a wrong-shaped action
        twins.reset(seed=9)
    twins.step(PAST_END[target])


def _helper_calls(twins: Twins) -> list[tuple[Callable[[], Any], str]]:
    """(bad call, argument it must name) for the env's conversion helpers."""
    u, target = twins.u, twins.target
    nan_act = np.full(twins.a.action_space.shape, np.nan, np.float32)
    if target == "MedRob/PIDTuning-v0":
        return [
            (lambda: u.gains_to_action(math.nan, 1.0, 1.0), "kp"),
            (lambda: u.gains_to_action(10.0, math.inf, 1.0), "ki"),
            (lambda: u.gains_to_action(10.0, 1.0, -math.inf), "kd"),
            (lambda: u.gains_to_action(10.0, 1.0, 1.0, math.nan), "feedforward_nm"),
            (lambda: u.gains_to_action("10", 1.0, 1.0), "kp"),
            (lambda: u.action_to_gains(nan_act), "action"),
            (lambda: u.action_to_gains(np.zeros(3)), "action"),
        ]
    teleop = target.startswith("MedRob/Teleop")
    pred = "setpoint_mm" if teleop else "pred_mm"
    shape = twins.a.action_space.shape if not teleop else (2,)
    act = _action_name(target)
    return [
        (lambda: u.prediction_to_action(np.full(shape, np.nan)), pred),
        (lambda: u.prediction_to_action(np.full(shape, -np.inf)), pred),
        (lambda: u.prediction_to_action(np.zeros((*shape, 2))), pred),
        (lambda: u.prediction_to_action("1.0"), pred),
        (lambda: u.action_to_prediction(np.full(shape, np.inf)), act),
        (lambda: u.action_to_prediction(np.zeros((*shape, 2))), act),
    ]


@pytest.mark.parametrize("target", TARGETS)
def test_conversion_helpers_refuse_bad_input(target: str) -> None:
    """prediction_to_action & co. follow the action rule (a NaN prediction gave a NaN
    action; a scalar or 2-D prediction was broadcast)."""
    twins = Twins(target, **SHORT[target])
    twins.step()
    for call, name in _helper_calls(twins):
        refused(call, name)
        twins.step()


@pytest.mark.parametrize("target", TARGETS)
def test_float32_and_float64_actions_give_identical_results(target: str) -> None:
    """The check hands float32 arrays on unconverted (no copy on the hot path), so the env must
    not compute in float32 with them: a float32 action and its exact float64 copy give the
    same steps and conversions, bit for bit. Bug caught: PIDTuning's gains computed in
    float32 (``a + 1.0`` stays float32), which moved the leaderboard's ITAE in the 7th digit.
    """
    twins = Twins(target, **SHORT[target])
    u, v = twins.a.unwrapped, twins.b.unwrapped
    for _ in range(PAST_END[target]):
        a32 = twins.action()
        if hasattr(u, "action_to_gains"):
            assert same(u.action_to_gains(a32), v.action_to_gains(a32.astype(np.float64)))
        elif not target.startswith("MedRob/Teleop") or u.control_mode == "setpoint":
            assert same(u.action_to_prediction(a32), v.action_to_prediction(a32.astype(float)))
        ra, rb = twins.a.step(a32), twins.b.step(a32.astype(np.float64))
        assert same(ra, rb)
        if target != VECTOR and (ra[2] or ra[3]):
            twins.reset()


# -- constructor arguments -----------------------------------------------------------------

#: (target, kwargs, the argument the error must name, text the message must hold: the limit)
BAD_ARGUMENTS: list[tuple[str, dict[str, Any], str, str]] = [
    # too large to serve: each hung or tried to allocate gigabytes
    ("MedRob/Tracking-v0", {"latency_ms": 1e9}, "latency_ms", "2000"),
    ("MedRob/Tracking-v0", {"history": 10**6}, "history", "1000"),
    ("MedRob/Tracking-v0", {"episode_s": 1e7}, "episode_s", "86400"),
    ("MedRob/Tracking-v0", {"sample_rate_hz": 1e6}, "sample_rate_hz", "1000"),
    ("MedRob/Tracking-v0", {"synthetic_patients": 10**6}, "synthetic_patients", "1024"),
    (
        "MedRob/Tracking-v0",
        {
            "episode_s": 3600.0,
            "sample_rate_hz": 1000.0,
            "history": 1000,
            "synthetic_patients": None,
        },
        "episode_s",
        "1,024 MiB",
    ),
    (
        "MedRob/Tracking-v0",
        {"episode_s": 20_000.0, "sample_rate_hz": 200.0, "axes": 3},
        "synthetic_patients",
        "1,024 MiB",
    ),
    ("MedRob/Correlation-v0", {"latency_ms": 1e9}, "latency_ms", "2000"),
    ("MedRob/Correlation-v0", {"history": 10**6}, "history", "1000"),
    ("MedRob/Correlation-v0", {"episode_s": 1e7}, "episode_s", "86400"),
    ("MedRob/Correlation-v0", {"sample_rate_hz": 1e6}, "sample_rate_hz", "1000"),
    ("MedRob/Correlation-v0", {"xray_interval_s": 1e6}, "xray_interval_s", "120"),
    ("MedRob/Correlation-v0", {"xray_delay_ms": 1e9}, "xray_delay_ms", "5000"),
    ("MedRob/Correlation-v0", {"initial_xrays": 10**6}, "initial_xrays", "1000"),
    (
        "MedRob/Correlation-v0",
        {"episode_s": 86_400.0, "sample_rate_hz": 1000.0},
        "episode_s",
        "1,024 MiB",
    ),
    ("MedRob/Teleop-v0", {"history": 10**6}, "history", "100"),
    ("MedRob/Teleop-v0", {"history_stride": 10**6}, "history_stride", "100"),
    ("MedRob/Teleop-v0", {"frame_skip": 10**6}, "frame_skip", "100"),
    ("MedRob/Teleop-v0", {"sample_rate_hz": 1e6}, "sample_rate_hz", "2000"),
    ("MedRob/Teleop-v0", {"width": 10**6}, "width", "4096"),
    ("MedRob/PIDTuning-v0", {"duration_s": 1e6}, "duration_s", "60"),
    ("MedRob/PIDTuning-v0", {"duration_s": 60.0, "dt_s": 1e-5}, "duration_s", "1,000,000"),
    (VECTOR, {"num_envs": 10**6}, "num_envs", "65536"),
    (VECTOR, {"num_envs": 60_000}, "num_envs", "1,024 MiB"),
    (VECTOR, {"history": 10**6}, "history", "1000"),
    (VECTOR, {"max_episode_steps": 0}, "max_episode_steps", ">= 1"),
    # values that make observations or rewards non-finite
    ("MedRob/Tracking-v0", {"noise_mm": 1e300}, "noise_mm", "100"),
    ("MedRob/Tracking-v0", {"action_scale_mm": 1e-300}, "action_scale_mm", "0.01"),
    ("MedRob/Correlation-v0", {"noise_mm": 1e300}, "noise_mm", "100"),
    ("MedRob/Correlation-v0", {"xray_noise_mm": math.inf}, "xray_noise_mm", "100"),
    ("MedRob/Teleop-v0", {"noise_um": 1e300}, "noise_um", "10000"),
    ("MedRob/Teleop-v0", {"tremor_um": math.nan}, "tremor_um", "10000"),
    ("MedRob/Teleop-v0", {"torque_limit": 1e300}, "torque_limit", "1000"),
    (
        "MedRob/Teleop-v0",
        {"master_params": MasterParams(noise_um=1e300)},
        "master_params.noise_um",
        "10000",
    ),
    ("MedRob/PIDTuning-v0", {"overshoot_weight": 1e300}, "overshoot_weight", "1e+06"),
    ("MedRob/PIDTuning-v0", {"kp_range": (0.5, 1e300)}, "kp_range", "1e+09"),
    # wrong types: InvalidArgumentError, not a raw TypeError or a silent conversion
    ("MedRob/Tracking-v0", {"dataset": 123}, "dataset", "'synthetic'"),
    ("MedRob/Tracking-v0", {"dataset": []}, "dataset", "'synthetic'"),
    ("MedRob/Tracking-v0", {"axes": True}, "axes", "integer"),
    ("MedRob/Tracking-v0", {"latency_ms": "115"}, "latency_ms", "number"),
    ("MedRob/Tracking-v0", {"breathing": "slow"}, "breathing", "'slow'"),
    ("MedRob/Tracking-v0", {"breathing": 4.0}, "breathing", "BreathingModel; got float"),
    (
        "MedRob/Tracking-v1",
        {"breathing": "extmarker", "dataset": "extmarker"},
        "breathing",
        "synthetic breathing only",
    ),
    ("MedRob/Tracking-v1", {"causal": "yes"}, "causal", "True or False"),
    ("MedRob/Correlation-v0", {"correlation": 1}, "correlation", "CorrelationModel"),
    ("MedRob/Correlation-v0", {"surrogate_axes": 1.0}, "surrogate_axes", "integer"),
    ("MedRob/Teleop-v0", {"links": 2.0}, "links", "integer"),
    ("MedRob/Teleop-v0", {"master_params": {}}, "master_params", "MasterParams"),
    ("MedRob/Teleop-v0", {"camera_name": "side"}, "camera_name", "MujocoEnv"),
    ("MedRob/PIDTuning-v0", {"kp_range": (1,)}, "kp_range", "pair"),
    ("MedRob/PIDTuning-v0", {"kp_range": "12"}, "kp_range", "pair"),
    ("MedRob/PIDTuning-v0", {"feedforward": "yes"}, "feedforward", "True or False"),
    ("MedRob/PIDTuning-v0", {"setpoint_rad": None}, "setpoint_rad", "number"),
    # a misspelt keyword: our error with the closest name, not gymnasium's re-raised TypeError
    ("MedRob/Tracking-v0", {"latency": 1}, "latency", "TrackingEnv (did you mean 'latency_ms'?)"),
    ("MedRob/Tracking-v1", {"splits": "test"}, "splits", "(did you mean 'split'?)"),
    ("MedRob/Correlation-v0", {"xray_delay": 1}, "xray_delay", "(did you mean 'xray_delay_ms'?)"),
    ("MedRob/Teleop-v1", {"delay": 50}, "delay", "(did you mean 'delay_ms'?)"),
    ("MedRob/PIDTuning-v0", {"iteration": 3}, "iteration", "(did you mean 'iterations'?)"),
    (VECTOR, {"latncy_ms": 1}, "latncy_ms", "TrackingVectorEnv (did you mean 'latency_ms'?)"),
    (VECTOR, {"dataset": 123}, "dataset", "'synthetic'"),
    (VECTOR, {"num_envs": 2.0}, "num_envs", "integer"),
]


@pytest.mark.parametrize(
    ("target", "kwargs", "name", "limit"),
    BAD_ARGUMENTS,
    ids=[f"{t.split('/')[-1]}-{n}-{i}" for i, (t, _, n, _) in enumerate(BAD_ARGUMENTS)],
)
def test_constructor_refuses_what_it_cannot_serve(
    target: str, kwargs: dict[str, Any], name: str, limit: str
) -> None:
    """Refused up front (well under a second, before any allocation), naming the argument
    and its documented limit; the process stays usable (twins made afterwards agree).

    Bugs caught: a missing or misplaced limit (the call hangs or allocates gigabytes), a
    limit the docstring does not state, a raw TypeError, a string read as a number, a
    limit check that corrupts shared state (the cached synthetic bank).
    """
    start = time.perf_counter()
    msg = refused(lambda: make(target, **kwargs), name, limit)
    assert time.perf_counter() - start < 5.0, msg
    if target != "MedRob/Teleop-v0":  # (a MuJoCo model per twin: the Teleop cases share one)
        Twins(target, **SHORT[target]).step(3)


def test_teleop_usable_after_refused_arguments() -> None:
    for kwargs in ({"history": 10**6}, {"camera_name": "side"}, {"links": 2.0}):
        with pytest.raises(InvalidArgumentError):
            make("MedRob/Teleop-v0", **kwargs)
    Twins("MedRob/Teleop-v0", **SHORT["MedRob/Teleop-v0"]).step(3)


#: the documented limits themselves are accepted (a limit one step too strict, or a wrong
#: constant, fails here)
AT_THE_LIMIT: list[tuple[str, dict[str, Any]]] = [
    ("MedRob/Tracking-v0", {"latency_ms": 2000.0, "noise_mm": 100.0, "history": 1000}),
    ("MedRob/Tracking-v0", {"sample_rate_hz": 1.0, "action_scale_mm": 0.01}),
    ("MedRob/Tracking-v0", {"dataset": "extmarker", "episode_s": 86_400.0}),
    ("MedRob/Correlation-v0", {"xray_interval_s": 120.0, "xray_delay_ms": 5000.0}),
    ("MedRob/Correlation-v0", {"initial_xrays": 1000, "xray_memory": 1000, "episode_s": 2.0}),
    ("MedRob/Teleop-v0", {"history": 100, "history_stride": 100, "frame_skip": 100}),
    ("MedRob/Teleop-v0", {"scale": 2.0, "tremor_um": 10_000.0, "noise_um": 10_000.0}),
    ("MedRob/PIDTuning-v0", {"duration_s": 60.0, "disturbance_time_s": 30.0, "iterations": 1}),
    ("MedRob/PIDTuning-v0", {"kp_range": (1e-3, 1e9), "overshoot_weight": 1e6}),
    (VECTOR, {"num_envs": 4, "history": 1000, "latency_ms": 2000.0}),
]


@pytest.mark.parametrize(("target", "kwargs"), AT_THE_LIMIT)
def test_arguments_at_the_documented_limits_are_served(target: str, kwargs: dict[str, Any]) -> None:
    """Bugs caught: a limit one step too strict (< for <=), a wrong constant (200 for 2000),
    a budget estimate that refuses a servable episode (real traces shorter than episode_s)."""
    env = make(target, **kwargs)
    space = env.single_observation_space if target == VECTOR else env.observation_space
    obs, _ = env.reset(seed=0)
    obs, reward, *_ = env.step(np.zeros(env.action_space.shape, np.float32))
    for o in obs if target == VECTOR else [obs]:
        assert space.contains(o)
    assert np.isfinite(reward).all()
