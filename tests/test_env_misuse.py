"""Misuse of the Tracking, Teleop and Correlation envs (single and native vector): a clear error,
raised before anything changes, never silent garbage.

(PIDTuning's misuse is tested in test_pid_env.py.)
"""

from __future__ import annotations

import re
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from short_episodes import SHORT

from medrob_gym.envs._checks import check_reset_options
from medrob_gym.envs.correlation import CorrelationEnv
from medrob_gym.envs.teleop import TeleopEnv
from medrob_gym.envs.tracking import TrackingEnv
from medrob_gym.errors import InvalidArgumentError

TRACKING = ("MedRob/Tracking-v0", "MedRob/Tracking-v1")
TELEOP = ("MedRob/Teleop-v0", "MedRob/Teleop-v1")
IDS = (*TRACKING, *TELEOP, "MedRob/Correlation-v0")

#: reset options that no env here takes (Tracking's single env takes only "trace")
NOT_A_DICT: tuple[Any, ...] = ("notadict", "", ["trace"], 3)
UNKNOWN_KEYS: tuple[dict[Any, Any], ...] = ({"bogus": 1}, {"seed": 0}, {1: 2})


def _vec(env_id: str, num_envs: int = 2) -> Any:
    return gym.make_vec(
        env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", **SHORT[env_id]
    )


def _rollout(env: Any, steps: int) -> list[Any]:
    """Observations and rewards of ``steps`` steps with fixed actions (after a reset)."""
    shape = env.action_space.shape
    out = []
    for k in range(steps):
        action = np.full(shape, 0.1 * (k % 3) - 0.1, dtype=np.float32)
        obs, rew, term, trunc, _ = env.step(action)
        out.append((np.asarray(obs).copy(), np.asarray(rew).copy(), term, trunc))
    return out


def _same(a: list[Any], b: list[Any]) -> bool:
    return all(
        all(np.array_equal(x, y) for x, y in zip(sa, sb, strict=True))
        for sa, sb in zip(a, b, strict=True)
    )


# -- 1. step() before reset() --------------------------------------------------------------
@pytest.mark.parametrize("env_id", IDS)
def test_native_vector_env_refuses_step_before_reset(env_id: str) -> None:
    venv = _vec(env_id)
    shape = venv.action_space.shape
    name = type(venv.unwrapped).__name__
    with pytest.raises(RuntimeError, match=rf"^{name}\.step\(\) called before reset\(\); call"):
        venv.step(np.zeros(shape, dtype=np.float32))
    with pytest.raises(RuntimeError, match=r"called before reset"):  # still refused
        venv.step(np.zeros(shape, dtype=np.float32))
    # an invalid action is still the InvalidArgumentError it always is
    with pytest.raises(InvalidArgumentError, match=r"^actions"):
        venv.step(np.full(shape, np.nan))
    # the refused steps changed nothing: the env then runs as a fresh one
    venv.reset(seed=3)
    fresh = _vec(env_id)
    fresh.reset(seed=3)
    assert _same(_rollout(venv, 25), _rollout(fresh, 25))


@pytest.mark.parametrize("cls", [TeleopEnv, TrackingEnv, CorrelationEnv])
def test_unwrapped_single_env_refuses_step_before_reset(cls: type) -> None:
    env = cls()  # not through gym.make: no OrderEnforcing wrapper
    with pytest.raises(RuntimeError, match=rf"^{cls.__name__}\.step\(\) called before reset\(\)"):
        env.step(np.zeros(env.action_space.shape, dtype=np.float32))
    env.reset(seed=0)
    env.step(np.zeros(env.action_space.shape, dtype=np.float32))  # then it runs


# -- 2. reset options -----------------------------------------------------------------------
def _single_and_vector(env_id: str) -> list[tuple[Any, bool]]:
    """The single env (True) and the native vector env (False) of ``env_id``."""
    return [(gym.make(env_id, **SHORT[env_id]), True), (_vec(env_id), False)]


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("options", NOT_A_DICT)
def test_reset_refuses_options_that_are_not_a_dict(env_id: str, options: Any) -> None:
    for env, _ in _single_and_vector(env_id):
        name = type(env.unwrapped).__name__
        want = rf"^options: expected a dict of reset options or None, got {type(options).__name__}"
        with pytest.raises(InvalidArgumentError, match=want) as err:
            env.reset(seed=0, options=options)
        assert f"{name} takes " in str(err.value)  # says what the env takes
        assert "'n', 'o'" not in str(err.value)  # not a string's characters


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("options", UNKNOWN_KEYS)
def test_reset_refuses_unknown_options_naming_the_ones_it_takes(
    env_id: str, options: dict[Any, Any]
) -> None:
    for env, single in _single_and_vector(env_id):
        name = type(env.unwrapped).__name__
        key = re.escape(repr(next(iter(options))))
        with pytest.raises(
            InvalidArgumentError, match=rf"^options: unknown reset option\(s\) {key}"
        ):
            env.reset(seed=0, options=options)
        if single and env_id in TRACKING:
            with pytest.raises(InvalidArgumentError, match=rf"{name} takes only 'trace' \("):
                env.reset(seed=0, options=options)
        else:
            with pytest.raises(InvalidArgumentError, match=rf"{name} takes no reset options"):
                env.reset(seed=0, options=options)


@pytest.mark.parametrize("env_id", [*TELEOP, "MedRob/Correlation-v0"])
def test_trace_option_is_refused_where_there_are_no_traces(env_id: str) -> None:
    for env, _ in _single_and_vector(env_id):
        with pytest.raises(InvalidArgumentError, match=r"unknown reset option\(s\) 'trace'"):
            env.reset(seed=0, options={"trace": -1})


@pytest.mark.parametrize("env_id", TRACKING)
def test_tracking_checks_the_trace_value(env_id: str) -> None:
    env = gym.make(env_id, **SHORT[env_id])
    n = len(env.unwrapped.trace_names)
    for bad, match in [
        (-1, r"^options\['trace'\]: must be >= 0"),
        (n, rf"^options\['trace'\]: must be at most {n - 1}"),
        (True, r"^options\['trace'\]: expected an integer"),
        ("0", r"^options\['trace'\]: expected an integer"),
    ]:
        with pytest.raises(InvalidArgumentError, match=match):
            env.reset(seed=0, options={"trace": bad})
    env.reset(seed=0, options={"trace": n - 1})  # the last one is fine


@pytest.mark.parametrize("env_id", IDS)
def test_a_refused_reset_changes_nothing_and_empty_options_are_none(env_id: str) -> None:
    shape = _vec(env_id).action_space.shape
    a, b = _vec(env_id), _vec(env_id)
    with pytest.raises(InvalidArgumentError):
        a.reset(seed=1, options={"bogus": 1})
    with pytest.raises(RuntimeError, match=r"called before reset"):  # still not reset
        a.step(np.zeros(shape, dtype=np.float32))
    a.reset(seed=5, options={})
    b.reset(seed=5)
    assert _same(_rollout(a, 25), _rollout(b, 25))
    # the single env (reset once first: gymnasium 1.4's PassiveEnvChecker fails on the first
    # step when the first reset raised, whatever the env)
    a, b = gym.make(env_id, **SHORT[env_id]), gym.make(env_id, **SHORT[env_id])
    a.reset(seed=0)
    _rollout(a, 3)
    with pytest.raises(InvalidArgumentError):
        a.reset(seed=1, options={"bogus": 1})
    a.reset(seed=5, options={})
    b.reset(seed=5)
    assert _same(_rollout(a, 25), _rollout(b, 25))


@pytest.mark.parametrize("env_id", [*IDS, "MedRob/PIDTuning-v0"])
def test_a_refused_first_reset_leaves_the_env_usable(env_id: str) -> None:
    """The README's gymnasium 1.4 note: after a refused *first* reset, the env itself (without
    gymnasium's PassiveEnvChecker) runs exactly as a fresh one; with the checker, the only
    failure is the checker's own ``TypeError`` inside gymnasium (no error of the env's)."""
    kwargs = SHORT.get(env_id, {})
    steps = 1 if env_id.startswith("MedRob/PIDTuning") else 6  # PIDTuning: one-step episodes
    a = gym.make(env_id, disable_env_checker=True, **kwargs)
    b = gym.make(env_id, disable_env_checker=True, **kwargs)
    with pytest.raises(InvalidArgumentError, match=r"unknown reset option"):
        a.reset(seed=1, options={"bogus": 1})
    a.reset(seed=5)
    b.reset(seed=5)
    assert _same(_rollout(a, steps), _rollout(b, steps))
    checked = gym.make(env_id, **kwargs)
    with pytest.raises(InvalidArgumentError):
        checked.reset(seed=1, options={"bogus": 1})
    checked.reset(seed=5)
    try:
        _rollout(checked, 1)
    except TypeError as exc:  # gymnasium 1.4: its data-reuse check unpacks its missing first obs
        tb = exc.__traceback__
        while tb is not None and tb.tb_next is not None:
            tb = tb.tb_next
        assert tb is not None and tb.tb_frame.f_code.co_filename.endswith(
            "passive_env_checker.py"
        ), exc


def test_check_reset_options_helper() -> None:
    assert check_reset_options(None, "X") == {}
    assert check_reset_options({}, "X") == {}
    assert check_reset_options({"a": 1}, "X", {"a": "an a"}) == {"a": 1}
    with pytest.raises(InvalidArgumentError, match=r"X takes only 'a' \(an a\), 'b' \(a b\)$"):
        check_reset_options({"c": 1}, "X", {"a": "an a", "b": "a b"})
    with pytest.raises(InvalidArgumentError, match=r"takes no reset options .*; try this$"):
        check_reset_options({"c": 1}, "X", hint="try this")


# -- 3. render modes -------------------------------------------------------------------------
@pytest.mark.filterwarnings("ignore:.*is not in the possible render_modes:UserWarning")
@pytest.mark.parametrize("env_id", TELEOP)
@pytest.mark.parametrize("mode", ["ansi", "rgb", "RGB_ARRAY"])
def test_teleop_refuses_an_unknown_render_mode_up_front(env_id: str, mode: str) -> None:
    want = (
        r"^render_mode: must be one of None, 'human', 'rgb_array', 'depth_array'; "
        rf"got '{mode}'"
    )
    with pytest.raises(InvalidArgumentError, match=want):
        gym.make(env_id, render_mode=mode)
    with pytest.raises(InvalidArgumentError, match=want):
        TeleopEnv(render_mode=mode)


def test_teleop_takes_every_render_mode_of_its_metadata() -> None:
    for mode in (None, *TeleopEnv.metadata["render_modes"]):
        if mode == "human":
            continue  # needs a display; the check itself is the same
        env = TeleopEnv(render_mode=mode, width=32, height=24)
        assert env.render_mode == mode
        env.close()


# -- 4. Correlation's X-ray counts -------------------------------------------------------------
def test_correlation_xray_memory_message_says_how_to_fix_it() -> None:
    with pytest.raises(
        InvalidArgumentError,
        match=r"^xray_memory: must be at most initial_xrays \(2\), got 4; lower xray_memory "
        r"to at most 2 or raise initial_xrays to at least 4$",
    ):
        gym.make("MedRob/Correlation-v0", initial_xrays=2)
    # both fixes the message offers work
    gym.make("MedRob/Correlation-v0", initial_xrays=2, xray_memory=2)
    gym.make("MedRob/Correlation-v0", initial_xrays=4)


def test_correlation_initial_xrays_message_gives_the_real_minimum() -> None:
    with pytest.raises(InvalidArgumentError, match=r"^initial_xrays: must be in \[4, 1000\]"):
        gym.make("MedRob/Correlation-v0", initial_xrays=1)  # default xray_memory=4
    with pytest.raises(InvalidArgumentError, match=r"^initial_xrays: must be in \[4, 1000\]"):
        gym.make("MedRob/Correlation-v0", initial_xrays=1001)
    with pytest.raises(InvalidArgumentError, match=r"^initial_xrays: must be in \[2, 1000\], got"):
        gym.make("MedRob/Correlation-v0", initial_xrays=1, xray_memory=1)
    with pytest.raises(InvalidArgumentError, match=r"^initial_xrays: expected an integer"):
        gym.make("MedRob/Correlation-v0", initial_xrays=2.0)
    with pytest.raises(InvalidArgumentError, match=r"^xray_memory: must be >= 1"):
        gym.make("MedRob/Correlation-v0", xray_memory=0)
    with pytest.raises(InvalidArgumentError, match=r"lower xray_memory to at most 1000$"):
        gym.make("MedRob/Correlation-v0", initial_xrays=1000, xray_memory=1001)
