"""Agents and play_episode used the wrong way fail with one clear InvalidArgumentError: an agent
on another env family, a trained agent on an env made with other env_kwargs (another
observation shape), a vector env or a step count < 1 given to play_episode."""

from __future__ import annotations

import warnings
from pathlib import Path
from types import MappingProxyType
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from medrob_gym.baselines.agent import Agent, play_episode, task_family
from medrob_gym.baselines.registry import agents_for, make_agent

import medrob_gym  # noqa: F401  (registers the envs)
from medrob_gym.envs import ENV_IDS
from medrob_gym.envs.task import ALL_KEYS, Task, task_of
from medrob_gym.errors import InvalidArgumentError


def make_env(env_id: str, **kwargs: Any) -> gym.Env[Any, Any]:
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", ".*is out of date", DeprecationWarning)
        return gym.make(env_id, **kwargs)


# ------------------------------------------------------------------ item 2: observation shapes
@pytest.mark.parametrize(
    ("env_id", "agent", "kwargs", "trained", "got"),
    [
        ("MedRob/Tracking-v1", "ppo", {"axes": 3}, "(18,)", "(52,)"),
        ("MedRob/Tracking-v1", "ppo", {"history": 8}, "(18,)", "(10,)"),
        ("MedRob/Teleop-v1", "ppo-residual", {"links": 3}, "(31,)", "(34,)"),
    ],
)
def test_a_trained_agent_refuses_an_env_with_another_observation_shape(
    env_id: str, agent: str, kwargs: dict[str, Any], trained: str, got: str
) -> None:
    with pytest.raises(InvalidArgumentError) as err:
        play_episode(make_env(env_id, **kwargs), make_agent(env_id, agent), 0, steps=5)
    msg = str(err.value)
    assert f"observations of shape {trained}" in msg
    assert f"this env's are of shape {got}" in msg
    assert "'split': 'train'" in msg  # the training env_kwargs, from the agent's metadata
    assert f"gym.make({env_id!r}" in msg


def test_a_trained_agent_still_plays_the_env_it_was_trained_on() -> None:
    env_id = "MedRob/Tracking-v1"
    rec = play_episode(make_env(env_id), make_agent(env_id, "ppo"), 0, steps=3)
    assert len(rec.rewards) == 3


# ------------------------------------------------------------------ item 3: the task's family
@pytest.mark.parametrize(
    ("agent_env", "agent", "env_id", "kind"),
    [
        ("MedRob/Tracking-v1", "nlms", "MedRob/Teleop-v1", "Tracking"),
        ("MedRob/Correlation-v0", "linear", "MedRob/Tracking-v1", "Correlation"),
        ("MedRob/Teleop-v1", "wflc+kalman", "MedRob/Tracking-v1", "Teleop"),
    ],
)
def test_a_classical_agent_on_another_env_names_the_env_and_its_own(
    agent_env: str, agent: str, env_id: str, kind: str
) -> None:
    with pytest.raises(InvalidArgumentError) as err:
        play_episode(make_env(env_id), make_agent(agent_env, agent), 0, steps=3)
    msg = str(err.value)
    assert msg.startswith(f"task: {env_id} is not a {kind} task; agent {agent!r} plays ")
    assert agent_env in msg
    assert f"agents_for({env_id!r})" in msg


FAMILY_ENVS = (
    "MedRob/Tracking-v1",
    "MedRob/Correlation-v0",
    "MedRob/Teleop-v1",
    "MedRob/PIDTuning-v0",
)
TASKS = {env_id: task_of(make_env(env_id)) for env_id in ENV_IDS}


@pytest.mark.parametrize("agent_env", FAMILY_ENVS)
def test_every_classical_agent_refuses_the_task_of_every_other_family(agent_env: str) -> None:
    family = agent_env.rsplit("-v", 1)[0]
    for name, spec in agents_for(agent_env).items():
        # the built-in agents only: a test's own agent (test_isolation's "cheat") may be
        # registered in this process too
        builtin = getattr(spec.factory, "__module__", "").startswith("medrob_gym.baselines")
        if spec.kind == "rl" or name == "random" or not builtin:
            continue
        for env_id, task in TASKS.items():
            if env_id.startswith(family + "-v"):
                continue
            with pytest.raises(InvalidArgumentError, match=rf"^task: {env_id} is not a"):
                spec.make().reset(task, seed=0)


def test_task_family_knows_an_env_made_without_gym_make() -> None:
    from medrob_gym.envs.tracking import TrackingEnv

    task = task_of(TrackingEnv())
    assert task_family(task) == "MedRob/Tracking"
    assert task_family(TASKS["MedRob/PIDTuning-v0"]) == "MedRob/PIDTuning"
    make_agent("MedRob/Tracking-v1", "nlms").reset(task, seed=0)  # accepted


def foreign_task(keys: tuple[str, ...]) -> Task:
    """The task of another package's env declaring the measurement keys ``keys``."""
    box = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    params = {"sample_rate_hz": 10.0, "latency_steps": 2, "scale_mm": 20.0, "history": 0}
    return Task("Other/Env-v0", box, box, keys, MappingProxyType(params))


def test_another_packages_env_is_played_if_it_has_the_agents_measurements() -> None:
    agent = make_agent("MedRob/Tracking-v1", "nlms")
    agent.reset(foreign_task(("measurement_mm",)), seed=0)  # the Tracking agents' contract
    agent.reset(foreign_task(ALL_KEYS), seed=0)  # declares none: every key of its info
    with pytest.raises(
        InvalidArgumentError,
        match=r"^task: Other/Env-v0 is not a Tracking task \(it has no measurement "
        r"measurement_mm\); agent 'nlms' plays",
    ):
        agent.reset(foreign_task(("master_mm",)), seed=0)


# ------------------------------------------------------------------ item 4: play_episode
@pytest.mark.parametrize("steps", [0, -1, True, 2.0])
def test_play_episode_refuses_a_step_count_below_one(steps: Any) -> None:
    env = make_env("MedRob/Tracking-v1")
    with pytest.raises(InvalidArgumentError, match=r"steps: must be an integer >= 1.*or None"):
        play_episode(env, make_agent("MedRob/Tracking-v1", "nlms"), 0, steps=steps)


def test_play_episode_plays_the_steps_asked_for() -> None:
    env = make_env("MedRob/Tracking-v1")
    assert len(play_episode(env, make_agent("MedRob/Tracking-v1", "nlms"), 0, steps=1).rewards) == 1
    assert len(play_episode(env, make_agent("MedRob/Tracking-v1", "nlms"), 0, steps=4).rewards) == 4


@pytest.mark.parametrize("mode", ["vector_entry_point", "sync"])
def test_play_episode_refuses_a_vector_env(mode: str) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = gym.make_vec("MedRob/Tracking-v1", num_envs=2, vectorization_mode=mode)
    with pytest.raises(
        InvalidArgumentError, match=r"env: play_episode plays one env, got a vector"
    ):
        play_episode(env, make_agent("MedRob/Tracking-v1", "nlms"), 0, steps=3)
    env.close()


class _Mine(Agent):
    def act(self, observation: Any, info: dict[str, Any]) -> np.ndarray:
        return np.zeros(1, np.float32)


@pytest.mark.parametrize("name", ["", "x|y", "a/b", "with space", "`z`", "-lead", 3])
def test_an_agent_name_that_would_break_a_table_or_a_file_name_is_refused(name: Any) -> None:
    from medrob_gym.baselines.registry import register_agent

    with pytest.raises(InvalidArgumentError, match=r"^name: .* is not an agent name"):
        register_agent("MedRob/PIDTuning-v0", name, _Mine, "mine")


def test_a_plugin_cannot_take_a_built_in_agents_name() -> None:
    # caught: registered before the built-ins loaded, the plugin was silently overwritten by
    # the baseline; registered after, its row was labelled 'ziegler-nichols'
    from medrob_gym.baselines import registry

    with pytest.raises(InvalidArgumentError, match=r"'ziegler-nichols' is already registered"):
        registry.register_agent("MedRob/PIDTuning-v0", "ziegler-nichols", _Mine, "mine")
    assert registry.agents_for("MedRob/PIDTuning-v0")["ziegler-nichols"].factory is not _Mine
    # the same code registering its own name again (a re-import of its module) is fine
    try:
        registry.register_agent("MedRob/PIDTuning-v0", "mine-twice", _Mine, "mine")
        registry.register_agent("MedRob/PIDTuning-v0", "mine-twice", _Mine, "mine, again")
        assert registry.agents_for("MedRob/PIDTuning-v0")["mine-twice"].description == "mine, again"
    finally:  # other tests in this process list the env's agents
        registry._REGISTRY["MedRob/PIDTuning-v0"].pop("mine-twice", None)


def test_the_cache_key_sees_every_file_of_a_plugin_package(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # caught: only the package's __init__.py was hashed, so an edit to the module holding the
    # agent (or an agent file shipped in the package) reused the old results
    from medrob_gym.leaderboard import cache

    def _module_hash(module: str) -> str:  # the fingerprint is computed once per process
        cache._module_hash.cache_clear()
        return cache._module_hash(module)

    pkg = tmp_path / "mypkg_hash_probe"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("from .core import FRACTION\n")
    (pkg / "core.py").write_text("FRACTION = 0.5\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    before = _module_hash("mypkg_hash_probe")
    (pkg / "core.py").write_text("FRACTION = 0.3\n")
    edited = _module_hash("mypkg_hash_probe")
    (pkg / "agent.zip").write_bytes(b"weights")
    shipped = _module_hash("mypkg_hash_probe")
    assert len({before, edited, shipped}) == 3
    (pkg / "__pycache__").mkdir()  # Python's own cache is not the plugin
    (pkg / "__pycache__" / "core.cpython-311.pyc").write_bytes(b"compiled")
    assert _module_hash("mypkg_hash_probe") == shipped
    single = tmp_path / "single_probe.py"
    single.write_text("X = 1\n")
    one = _module_hash("single_probe")
    single.write_text("X = 2\n")
    assert _module_hash("single_probe") != one


def test_make_agent_of_another_env_says_where_it_is_registered() -> None:
    # "no agent 'ziegler-nichols' for MedRob/Tracking-v1" left the user guessing which env has it
    with pytest.raises(
        InvalidArgumentError,
        match=r"no agent 'ziegler-nichols' for MedRob/Tracking-v1 \(it is registered for "
        r"MedRob/PIDTuning-v0 only\); available: .*nlms",
    ):
        make_agent("MedRob/Tracking-v1", "ziegler-nichols")
    with pytest.raises(InvalidArgumentError, match=r"no agent 'nope' for MedRob/Tracking-v1; "):
        make_agent("MedRob/Tracking-v1", "nope")


def test_a_plugin_cannot_take_a_built_in_name_with_a_built_in_class() -> None:
    # the registry judged by the factory's module: a plugin registering the baseline's own
    # class under its name silently replaced the baseline (same "origin")
    from medrob_gym.baselines import registry

    builtin = registry.agents_for("MedRob/Tracking-v1")["mulin"]
    with pytest.raises(
        InvalidArgumentError,
        match=r"'mulin' is already registered on MedRob/Tracking-v1 \('.*', by "
        r"medrob_gym\.baselines\.tracking, ",
    ):
        registry.register_agent(
            "MedRob/Tracking-v1", "mulin", builtin.factory, "mine", **builtin.kwargs
        )
    assert registry.agents_for("MedRob/Tracking-v1")["mulin"] is builtin


def test_a_plugin_registering_a_built_in_class_first_is_refused_not_the_baseline() -> None:
    # registered before the built-ins loaded, RandomAgent (a medrob_gym.baselines class) made
    # the plugin look built-in: the baselines were not loaded first, the plugin's entry won
    # and the error blamed the baseline's own registration
    import subprocess
    import sys

    code = (
        "from medrob_gym.baselines.registry import register_agent, agents_for\n"
        "from medrob_gym.baselines.agent import RandomAgent\n"
        "from medrob_gym.errors import InvalidArgumentError\n"
        "try:\n"
        "    register_agent('MedRob/Tracking-v1', 'mulin', RandomAgent, 'dup')\n"
        "except InvalidArgumentError as exc:\n"
        "    print('refused:', exc)\n"
        "print(agents_for('MedRob/Tracking-v1')['mulin'].factory.__name__)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120
    ).stdout
    assert "refused: name: agent 'mulin' is already registered on MedRob/Tracking-v1" in out
    assert "by medrob_gym.baselines.tracking" in out
    assert out.strip().splitlines()[-1] != "RandomAgent"
