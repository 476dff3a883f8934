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
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import medrob_gym

ENV_IDS = list(medrob_gym.ENV_IDS)

#: the physical metrics each env must report from episode_metrics() (the leaderboard's columns)
REQUIRED_METRICS: dict[str, set[str]] = {
    "MedRob/Tracking-v0": {"rmse_mm", "relative_rms"},
    "MedRob/Correlation-v0": {"rmse_mm", "relative_rms"},
    "MedRob/Teleop-v0": {"rmse_mm", "tremor_reduction_pct"},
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


def test_registry_lists_the_four_ids() -> None:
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


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_spaces_and_bounded_finite_rewards(env_id: str) -> None:
    env = gym.make(env_id)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    for _ in range(20):
        obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs)
        assert np.isfinite(reward)
        if terminated or truncated:
            env.reset()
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
    """TrackingVectorEnv repeats TrackingEnv's keyword list (explicit for users): keep them equal."""
    from medrob_gym.envs.tracking import TrackingEnv
    from medrob_gym.envs.tracking_vector import TrackingVectorEnv

    vector = _signature_defaults(TrackingVectorEnv)
    assert vector.pop("num_envs") == 1
    assert vector == _signature_defaults(TrackingEnv)
