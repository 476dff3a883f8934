"""Every registered environment against the Gymnasium 1.x API, parametrised over the registry.

Env-specific behaviour (physics, rewards, oracles) is tested in each env's own test file; this
file holds what every env must satisfy alike.
"""

from __future__ import annotations

import ast
import inspect
import pickle
import re
import warnings
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from short_episodes import SHORT
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import medrob_gym

ENV_IDS = list(medrob_gym.ENV_IDS)

#: the physical metrics each env must report from episode_metrics() (the leaderboard's columns)
REQUIRED_METRICS: dict[str, set[str]] = {
    "MedRob/Tracking-v0": {"rmse_mm", "relative_rms"},
    "MedRob/Tracking-v1": {"rmse_mm", "relative_rms"},
    "MedRob/Correlation-v0": {"rmse_mm", "relative_rms"},
    "MedRob/Teleop-v0": {"rmse_mm", "tremor_reduction_pct"},
    "MedRob/Teleop-v1": {"rmse_mm", "tremor_reduction_pct"},
    "MedRob/PIDTuning-v0": {"itae", "overshoot_pct", "unstable_fraction"},
}

DOCSTRING_SECTIONS = (
    "Description",
    "Action Space",
    "Observation Space",
    "Reward",
    "Starting State",
    "Episode End",
    "Arguments",
    "Version History",
)


def _rollout(env: gym.Env[Any, Any], seed: int, steps: int) -> list[tuple[Any, ...]]:
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    out: list[tuple[Any, ...]] = [(np.asarray(obs).copy(),)]
    for _ in range(steps):
        obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
        out.append((np.asarray(obs).copy(), float(reward), terminated, truncated))
        if terminated or truncated:
            obs, _ = env.reset()
    return out


def _same(a: list[tuple[Any, ...]], b: list[tuple[Any, ...]]) -> bool:
    return len(a) == len(b) and all(
        all(np.array_equal(x, y) for x, y in zip(ra, rb, strict=True))
        for ra, rb in zip(a, b, strict=True)
    )


def test_registry_lists_the_five_ids() -> None:
    assert set(ENV_IDS) == set(REQUIRED_METRICS)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_gymnasium_check_env(env_id: str) -> None:
    env = gym.make(env_id)
    with warnings.catch_warnings():
        warnings.simplefilter("error", category=UserWarning)
        # unbounded observation boxes are legitimate (as in gymnasium's MuJoCo envs)
        warnings.filterwarnings("ignore", message=r".*(infinity|-inf|inf).*", category=UserWarning)
        gym_check_env(env.unwrapped, skip_render_check=True)
    env.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_sb3_check_env(env_id: str) -> None:
    env = gym.make(env_id)
    sb3_check_env(env, warn=True)
    env.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_same_seed_same_episode_different_seed_differs(env_id: str) -> None:
    a = _rollout(gym.make(env_id), seed=3, steps=25)
    b = _rollout(gym.make(env_id), seed=3, steps=25)
    c = _rollout(gym.make(env_id), seed=4, steps=25)
    assert _same(a, b)
    assert not _same(a, c)


def _reward_bounds(env_id: str, u: Any, before: dict[str, Any]) -> tuple[float, float]:
    """The reward range each env's docstring ("Rewards") states, for its current arguments;
    ``before`` is the info of the previous reset or step."""
    if env_id.startswith(("MedRob/Tracking", "MedRob/Correlation")):
        # -min(|y - b|, max_error_mm): [-max_error_mm, 0]
        return -u.params.max_error_mm, 0.0
    if env_id.startswith("MedRob/Teleop"):
        # three terms, each in [-weight * bound, 0]: the errors clipped at max_error_mm, the
        # clipped action's |a|^2 at most its size
        low = (u.tracking_weight + u.tremor_weight) * u.max_error_mm
        low += u.ctrl_cost_weight * u.action_space.shape[0]
        return -low, 0.0
    assert env_id == "MedRob/PIDTuning-v0", env_id
    # the improvement of the best cost so far, in [0, best_before - cost_min] within
    # [0, cost_max - cost_min] (an unstable trial: -unstable_penalty, checked by the caller)
    assert u.cost_min <= before["best_cost"] <= u.cost_max
    return 0.0, before["best_cost"] - u.cost_min


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_spaces_and_bounded_finite_rewards(env_id: str) -> None:
    """Observations in their space; rewards finite and within each env's documented range.

    Bugs caught: a reward scaled (e.g. Tracking's or Correlation's error x ``scale_mm``, out of
    ``[-max_error_mm, 0]`` beyond 2.5 mm of error), of the wrong sign, or clipped at another
    bound than ``max_error_mm`` from below (Teleop's terms), a PID reward that is not an
    improvement of the best cost.
    """
    env = gym.make(env_id)
    u = env.unwrapped
    obs, info = env.reset(seed=0)
    env.action_space.seed(0)
    assert env.observation_space.contains(obs)
    rewards = []
    for _ in range(20):
        before = info
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs)
        assert np.isfinite(reward)
        if env_id == "MedRob/PIDTuning-v0" and info["unstable"]:
            assert reward == -u.unstable_penalty and terminated
        else:
            low, high = _reward_bounds(env_id, u, before)
            assert low <= reward <= high, (reward, low, high)
        rewards.append(reward)
        if terminated or truncated:
            obs, info = env.reset()
    assert len(set(rewards)) > 1  # not one constant reward (a random policy differs)
    env.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_episode_metrics_has_the_leaderboard_keys(env_id: str) -> None:
    env = gym.make(env_id)
    env.reset(seed=1)
    env.action_space.seed(1)
    for _ in range(30):
        *_, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            break
    metrics = env.unwrapped.episode_metrics()  # type: ignore[attr-defined]
    assert REQUIRED_METRICS[env_id] <= set(metrics), metrics
    assert all(np.isfinite(v) for v in metrics.values()), metrics
    env.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_env_pickles(env_id: str) -> None:
    env = gym.make(env_id)
    env.reset(seed=0)
    clone = pickle.loads(pickle.dumps(env))
    action = env.action_space.sample()
    o1, r1, *_ = env.step(action)
    o2, r2, *_ = clone.step(action)
    assert np.array_equal(o1, o2)
    assert r1 == r2


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_class_docstring_follows_the_template(env_id: str) -> None:
    cls = type(gym.make(env_id).unwrapped)
    doc = cls.__doc__ or ""
    missing = [s for s in DOCSTRING_SECTIONS if s not in doc]
    assert not missing, f"{cls.__name__} docstring lacks sections {missing}"


def _documented_defaults(cls: type) -> dict[str, str]:
    """The ``| argument | default |`` rows of the docstring's Arguments section (backticks optional)."""
    doc = inspect.getdoc(cls) or ""
    section = doc.split("## Arguments", 1)[1].split("## Version History", 1)[0]
    rows = re.findall(r"^\|\s*`?(\w+)`?\s*\|\s*`?([^`|]*?)`?\s*\|", section, flags=re.M)
    return {name: value for name, value in rows if name.lower() != "argument"}


def _signature_defaults(cls: type) -> dict[str, Any]:
    params = inspect.signature(cls.__init__).parameters.values()  # type: ignore[misc]
    return {
        p.name: p.default
        for p in params
        if p.name != "self" and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)
    }


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_documented_defaults_match_the_signature(env_id: str) -> None:
    cls = type(gym.make(env_id).unwrapped)
    documented = _documented_defaults(cls)
    params = _signature_defaults(cls)
    assert set(documented) == set(params)
    for name, text in documented.items():
        assert ast.literal_eval(text) == params[name], name  # the table holds Python literals


def test_vector_tracking_env_takes_the_single_envs_arguments() -> None:
    """TrackingVectorEnv repeats TrackingEnv's keyword list (explicit for users): keep them equal.

    It adds ``num_envs``, ``max_episode_steps`` (which ``gym.make_vec`` passes to a vector
    entry point; the single env gets a TimeLimit instead) and ``autoreset_mode`` (gymnasium's
    default, NEXT_STEP, as its SyncVectorEnv).
    """
    from gymnasium.vector import AutoresetMode

    from medrob_gym.envs.tracking import TrackingEnv
    from medrob_gym.envs.tracking_vector import TrackingVectorEnv

    vector = _signature_defaults(TrackingVectorEnv)
    assert vector.pop("num_envs") == 1
    assert vector.pop("max_episode_steps") is None
    assert vector.pop("autoreset_mode") == AutoresetMode.NEXT_STEP
    assert vector == _signature_defaults(TrackingEnv)


# -- conventions: info arrays are the caller's, episode lengths, render_fps, public NumPy --------


def _scribble(tree: dict[str, Any]) -> int:
    """Overwrite every array in ``tree`` (nested dicts too) in place; the number of arrays."""
    n = 0
    for value in tree.values():
        if isinstance(value, dict):
            n += _scribble(value)
        elif isinstance(value, np.ndarray):
            if value.dtype == bool:
                np.logical_not(value, out=value)
            else:
                value *= -1000
                value += 7
            n += 1
    return n


def _probe(env: Any) -> Any:
    """What the env reports besides a step: its metrics and the action for a fixed command."""
    u = env.unwrapped
    out: list[Any] = [u.episode_metrics()] if hasattr(u, "episode_metrics") else []
    if hasattr(u, "prediction_to_action"):
        shape = (2,) if type(u).__name__ == "TeleopEnv" else u.action_space.shape
        out.append(u.prediction_to_action(np.full(shape, 1.5)))
    return out


def _equal(x: Any, y: Any) -> bool:
    if isinstance(x, dict):
        return x.keys() == y.keys() and all(_equal(x[k], y[k]) for k in x)
    if isinstance(x, list | tuple):
        return len(x) == len(y) and all(_equal(a, b) for a, b in zip(x, y, strict=True))
    a, b = np.asarray(x), np.asarray(y)
    return a.shape == b.shape and np.array_equal(a, b, equal_nan=a.dtype.kind == "f")


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_writing_into_info_changes_nothing_the_env_does_later(env_id: str) -> None:
    """Scribble over every array of every info (and the observation): the env's later
    steps, metrics and conversions equal those of an untouched twin.

    Bugs caught: info arrays that are views of the env's buffers — Teleop's ``tip_mm`` (a row
    of the tip log: ``info["tip_mm"] *= 1e-3`` turned an RMSE of 0.24 mm into 330 mm) and
    ``master_mm`` (the next setpoint), Tracking's ``measurement_mm`` (prediction_to_action's
    reference), Correlation's ``xray_mm``; an observation that the env reads back.
    """
    kwargs = {**SHORT[env_id], "render_mode": "rgb_array"}
    a, b = gym.make(env_id, **kwargs), gym.make(env_id, **kwargs)
    rng = np.random.default_rng(0)
    scribbled = 0
    obs_a, info_a = a.reset(seed=2)
    obs_b, info_b = b.reset(seed=2)
    for _ in range(40):
        assert _equal((obs_a, info_a), (obs_b, info_b))
        scribbled += _scribble(info_a)
        obs_a[...] = 99.0
        assert _equal(_probe(a), _probe(b))
        action = rng.uniform(-0.8, 0.8, a.action_space.shape).astype(np.float32)
        obs_a, r_a, term_a, trunc_a, info_a = a.step(action)
        obs_b, r_b, term_b, trunc_b, info_b = b.step(action)
        assert (r_a, term_a, trunc_a) == (r_b, term_b, trunc_b)
        if term_a or trunc_a:
            _scribble(info_a)
            assert _equal(_probe(a), _probe(b))
            obs_a, info_a = a.reset()
            obs_b, info_b = b.reset()
    # the frame draws the episode so far (targets, measurements, tip), from the env's arrays
    assert np.array_equal(a.render(), b.render())
    assert scribbled >= 40  # the test wrote into arrays


def test_writing_into_vector_env_outputs_changes_nothing_later() -> None:
    """The vector env's info arrays, ``_key`` masks, rewards and flags are the caller's.

    Bugs caught: one mask array shared by every key and every step (clearing
    ``info["_target_mm"]`` cleared every later mask), ``truncated`` being the env's own
    autoreset flags (clearing it skipped the autoreset).
    """
    kwargs = {"num_envs": 3, "vectorization_mode": "vector_entry_point", "episode_s": 1.0}
    a = gym.make_vec("MedRob/Tracking-v0", **kwargs)
    b = gym.make_vec("MedRob/Tracking-v0", **kwargs)
    rng = np.random.default_rng(0)
    out_a, out_b = a.reset(seed=4), b.reset(seed=4)
    for _ in range(60):
        assert _equal(out_a, out_b)
        obs, info = out_a[0], out_a[-1]
        _scribble(info)
        obs[...] = 99.0
        for flags_or_reward in out_a[1:-1]:
            _scribble({"x": flags_or_reward})
        assert _equal(_probe(a), _probe(b))
        actions = rng.uniform(-0.8, 0.8, a.action_space.shape).astype(np.float32)
        out_a, out_b = a.step(actions), b.step(actions)


#: (kwargs, steps an episode takes) of the ids whose episodes end by a time limit: also
#: longer than the defaults, where a registered fixed TimeLimit would cut the episode short
_LENGTHS: dict[str, list[tuple[dict[str, Any], int]]] = {
    "MedRob/Tracking-v0": [
        ({}, 1560),
        ({"episode_s": 90.0}, 2340),
        ({"sample_rate_hz": 52.0}, 3120),
    ],
    "MedRob/Tracking-v1": [({}, 1560), ({"episode_s": 90.0}, 2340)],
    "MedRob/Correlation-v0": [({}, 1560), ({"episode_s": 90.0}, 2340)],
    "MedRob/Teleop-v0": [({}, 2000), ({"sample_rate_hz": 400.0}, 2000)],
    "MedRob/Teleop-v1": [({}, 2000)],
}


@pytest.mark.parametrize("env_id", list(_LENGTHS))
def test_max_episode_steps_is_the_episode_length_for_every_argument(env_id: str) -> None:
    """``env.spec.max_episode_steps`` is the number of steps an episode takes, also when an
    argument makes the episode longer; ``gym.make(max_episode_steps=N)`` shortens it.

    Bugs caught: a fixed registered limit (``episode_s=90`` still ending after 1560 steps), no
    limit on the spec, a TimeLimit off by one, an env truncating at another step than its
    spec says.
    """
    for kwargs, steps in [*_LENGTHS[env_id], ({"max_episode_steps": 7}, 7)]:
        env = gym.make(env_id, **kwargs)
        assert env.spec is not None and env.spec.max_episode_steps == steps, kwargs
        env.reset(seed=0)
        zero = np.zeros(env.action_space.shape, np.float32)
        n, done = 0, False
        while not done:
            *_, terminated, truncated, _ = env.step(zero)
            n += 1
            done = terminated or truncated
        assert n == steps, kwargs


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_render_fps_is_an_int(env_id: str) -> None:
    """Video writers want an integer frame rate (Tracking reported 26.0, a float)."""
    rate = {
        "MedRob/Tracking-v0": 25.4,
        "MedRob/Tracking-v1": 25.4,
        "MedRob/Correlation-v0": 25.4,
        "MedRob/Teleop-v0": 250.0,
        "MedRob/Teleop-v1": 250.0,
    }
    for kwargs in ({}, {"sample_rate_hz": rate[env_id]} if env_id in rate else {}):
        env = gym.make(env_id, **kwargs)
        fps = env.unwrapped.metadata["render_fps"]
        assert type(fps) is int
        if env_id in rate:  # one frame per step
            assert fps == round(kwargs.get("sample_rate_hz", env.unwrapped.sample_rate_hz))
    venv = gym.make_vec("MedRob/Tracking-v0", num_envs=2, vectorization_mode="vector_entry_point")
    assert type(venv.metadata["render_fps"]) is int and venv.metadata["render_fps"] == 26


def test_envs_use_no_private_numpy() -> None:
    """numpy._core is private (NumPy moved it once already, from numpy.core): public API only."""
    from pathlib import Path

    import medrob_gym.envs

    pattern = re.compile(r"numpy\s*\.\s*_?core|np\s*\.\s*_?core|\b_core\s*\.\s*umath")
    folder = Path(medrob_gym.envs.__file__).parent
    offenders = [p.name for p in folder.glob("*.py") if pattern.search(p.read_text())]
    assert not offenders


def test_pid_tuning_terminates_and_is_never_truncated() -> None:
    """PIDTuning's episodes end by termination (budget used up), with no TimeLimit that would
    also flag the last trial truncated (RL code bootstrapping on ``truncated`` misreads it)."""
    env = gym.make("MedRob/PIDTuning-v0", iterations=4)
    assert env.spec is not None and env.spec.max_episode_steps is None
    env.reset(seed=0)
    flags = [env.step(np.zeros(4, np.float32))[2:4] for _ in range(4)]
    assert flags == [(False, False)] * 3 + [(True, False)]


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_render_before_reset_is_the_step_error(env_id: str) -> None:
    """Caught (a new-user test): ``env.unwrapped.render()`` before ``reset()`` raised a bare
    IndexError (Teleop), returned None in rgb_array mode (Correlation, PIDTuning) or drew an
    empty frame (Tracking); now each says what a step before reset says."""
    env = gym.make(env_id, render_mode="rgb_array", **SHORT.get(env_id, {})).unwrapped
    name = type(env).__name__
    with pytest.raises(
        RuntimeError, match=rf"^{name}\.render\(\) called before reset\(\); call reset\(\)$"
    ):
        env.render()
    env.reset(seed=0)
    frame = env.render()
    assert isinstance(frame, np.ndarray) and frame.dtype == np.uint8 and frame.ndim == 3
    env.close()
