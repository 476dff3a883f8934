"""Environment registration.

Every environment id is registered here with a *string* entry point, so importing
``medrob_gym`` stays cheap (MuJoCo is imported only when a MuJoCo env is made). Importing
``medrob_gym`` runs :func:`register_envs`; it is idempotent.

The ids (contracts; never rename):

==========================  ==================================================
``MedRob/Tracking-v0``      respiratory target tracking under latency
``MedRob/Tracking-v1``      the same with causal measurements from recordings (their age observed)
``MedRob/Correlation-v0``   surrogate -> internal target correlation
``MedRob/Teleop-v0``        master-replicator teleoperation with tremor and lag
``MedRob/Teleop-v1``        the same with a tremor term in the reward (tremor reaching the tip)
``MedRob/PIDTuning-v0``     PID tuning of a robot joint
==========================  ==================================================
"""

from __future__ import annotations

import gymnasium as gym

#: id -> keyword arguments of gymnasium.register.
#:
#: Episodes that end by a time limit have one on their spec (``gym.make(id).spec
#: .max_episode_steps``). Teleop-v0/v1's length is fixed (2000 steps), so it is registered.
#: Tracking-v0/v1 and Correlation-v0 truncate themselves after a number of steps that follows
#: their arguments (``episode_s * sample_rate_hz``): a registered number would silently cut a
#: longer episode, so their entry point (``make_env``, :mod:`medrob_gym.envs._time_limit`)
#: wraps each env in a TimeLimit of exactly its own length instead. PIDTuning-v0 has none:
#: its episodes *terminate* (tuning budget or an unstable trial), they are never truncated.
ENV_SPECS: dict[str, dict[str, object]] = {
    "MedRob/Tracking-v0": {
        "entry_point": "medrob_gym.envs.tracking:make_env",
        "vector_entry_point": "medrob_gym.envs.tracking_vector:TrackingVectorEnv",
    },
    # v1: causal measurements (held recorded samples, no interpolation into the future) and
    # their age as one more observation entry; the same classes with ``causal=True``
    "MedRob/Tracking-v1": {
        "entry_point": "medrob_gym.envs.tracking:make_env",
        "vector_entry_point": "medrob_gym.envs.tracking_vector:TrackingVectorEnv",
        "kwargs": {"causal": True},
    },
    "MedRob/Correlation-v0": {
        "entry_point": "medrob_gym.envs.correlation:make_env",
        "vector_entry_point": "medrob_gym.envs.correlation_vector:CorrelationVectorEnv",
    },
    "MedRob/Teleop-v0": {
        "entry_point": "medrob_gym.envs.teleop:TeleopEnv",
        "vector_entry_point": "medrob_gym.envs.teleop_vector:TeleopVectorEnv",
        "max_episode_steps": 2000,
    },
    # v1: the reward also penalises the tremor that reaches the replicator tip; the same
    # classes with ``tremor_weight=10.0``
    "MedRob/Teleop-v1": {
        "entry_point": "medrob_gym.envs.teleop:TeleopEnv",
        "vector_entry_point": "medrob_gym.envs.teleop_vector:TeleopVectorEnv",
        "max_episode_steps": 2000,
        "kwargs": {"tremor_weight": 10.0},
    },
    "MedRob/PIDTuning-v0": {
        "entry_point": "medrob_gym.envs.pid_tuning:PIDTuningEnv",
        "vector_entry_point": "medrob_gym.envs.pid_vector:PIDTuningVectorEnv",
    },
}

ENV_IDS: tuple[str, ...] = tuple(ENV_SPECS)


def register_envs() -> None:
    """Register every medrob_gym environment with gymnasium (idempotent)."""
    for env_id, kwargs in ENV_SPECS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, **kwargs)  # type: ignore[arg-type]


def registered_id(name: str) -> str | None:
    """The registered gymnasium id ``name`` stands for: ``name`` itself, or the one registered
    id whose name without its namespace is ``name`` (``Tracking-v0``: ``MedRob/Tracking-v0``);
    None when there is none, or several."""
    if name in gym.registry:
        return name
    matches = [k for k in gym.registry if k.split("/", 1)[-1] == name]
    return matches[0] if len(matches) == 1 else None
