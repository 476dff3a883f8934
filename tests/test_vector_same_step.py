"""The native SAME_STEP vector envs (Correlation-v0, PIDTuning-v0, Tracking with
``autoreset_mode=SAME_STEP``) equal gymnasium's
SyncVectorEnv of single envs on the same seeds and actions: observations, rewards, flags and
infos (masks, final_obs, final_info), over episode boundaries; and they check their input."""

from __future__ import annotations

import pickle
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import medrob_gym  # noqa: F401
from medrob_gym.envs.correlation_vector import CorrelationVectorEnv
from medrob_gym.envs.pid_vector import PIDTuningVectorEnv
from medrob_gym.errors import InvalidArgumentError

_ZOO_KEYS = ("TimeLimit.truncated", "_TimeLimit.truncated")


def assert_same_info(ours: Any, theirs: Any, where: str = "info", rtol: float = 0.0) -> None:
    """Equal nested vector infos: the same keys, masks, dtypes and values (bit for bit, or
    floats within ``rtol``)."""
    if isinstance(theirs, dict):
        # rl_zoo3, once imported (by another test in this process), replaces gymnasium's
        # TimeLimit by a subclass that adds this key to the single envs' infos
        theirs = {k: v for k, v in theirs.items() if k not in _ZOO_KEYS}
        assert isinstance(ours, dict), where
        assert sorted(ours) == sorted(theirs), f"{where}: keys {sorted(ours)} != {sorted(theirs)}"
        for key in theirs:
            assert_same_info(ours[key], theirs[key], f"{where}[{key!r}]", rtol)
        return
    if isinstance(theirs, Mapping):  # PIDTuning's IdentificationRecords
        assert type(ours) is type(theirs), where
        assert_same_info(dict(ours), dict(theirs), where, rtol)
        return
    if isinstance(theirs, np.ndarray) and theirs.dtype == object:  # final_obs, records
        assert ours.dtype == object and ours.shape == theirs.shape, where
        for e, (a, b) in enumerate(zip(ours, theirs, strict=True)):
            assert (a is None) == (b is None), where
            if isinstance(b, Mapping):
                assert_same_info(a, b, f"{where}[{e}]", rtol)
            elif b is not None:
                np.testing.assert_array_equal(a, b, err_msg=where)
        return
    assert np.asarray(ours).dtype == np.asarray(theirs).dtype, where
    if rtol and np.asarray(theirs).dtype.kind == "f":
        np.testing.assert_allclose(ours, theirs, rtol=rtol, atol=0, err_msg=where)
    else:
        np.testing.assert_array_equal(ours, theirs, err_msg=where)


def _compare(
    env_id: str,
    kwargs: dict[str, Any],
    n_envs: int,
    steps: int,
    seed: int,
    rtol: float = 0.0,
    vector_only: dict[str, Any] | None = None,
    mode: AutoresetMode = AutoresetMode.SAME_STEP,
) -> int:
    """Step both vector envs with the same random actions; return how many episodes ended.

    Everything is compared bit for bit, unless ``rtol``: then floats (rewards and the error
    infos, the only floats computed in another order) within ``rtol``. ``vector_only``: more
    keyword arguments for our vector env only. ``mode``: the autoreset mode of gymnasium's
    SyncVectorEnv (ours is given it in ``vector_only``, or has it by default)."""
    ours = gym.make_vec(
        env_id,
        num_envs=n_envs,
        vectorization_mode="vector_entry_point",
        **kwargs,
        **(vector_only or {}),
    )
    theirs = gym.make_vec(
        env_id,
        num_envs=n_envs,
        vectorization_mode="sync",
        vector_kwargs={"autoreset_mode": mode},
        **kwargs,
    )
    assert ours.unwrapped.metadata["autoreset_mode"] == mode
    o1, i1 = ours.reset(seed=seed)
    o2, i2 = theirs.reset(seed=seed)
    np.testing.assert_array_equal(o1, o2)
    assert_same_info(i1, i2, "reset info")
    rng = np.random.default_rng(seed)
    ended = 0
    for t in range(steps):
        actions = rng.uniform(-1, 1, ours.action_space.shape).astype(np.float32)
        r1 = ours.step(actions)
        r2 = theirs.step(actions)
        for name, a, b in zip(("obs", "reward", "terminated", "truncated"), r1, r2, strict=False):
            assert_same_info(a, b, f"step {t} {name}", rtol if name == "reward" else 0.0)
        assert_same_info(r1[4], r2[4], f"step {t} info", rtol)
        ended += int(np.logical_or(r1[2], r1[3]).sum())
    # an unseeded reset goes on with each sub-env's generator (catches reseeding from entropy)
    o1, i1 = ours.reset()
    o2, i2 = theirs.reset()
    np.testing.assert_array_equal(o1, o2)
    assert_same_info(i1, i2, "unseeded reset info")
    return ended


@pytest.mark.parametrize(
    "kwargs",
    [
        {"episode_s": 1.0},
        {"episode_s": 0.8, "axes": 3, "surrogate_axes": 3, "xray_interval_s": 0.3},
        {"episode_s": 1.5, "max_episode_steps": 7, "split": "test", "max_speed_mm_s": None},
    ],
    ids=["default", "3d", "split-limit"],
)
def test_correlation_vector_equals_sync_vector_env(kwargs: dict[str, Any]) -> None:
    # catches: a sub-env seeded with the wrong seed (seed instead of seed + e), the beam of
    # one env leaking into another, an off-by-one decision row, the autoreset info
    # (final_obs / final_info / reset keys) differing from gymnasium's
    # axes=3: the Euclidean error is summed by NumPy's einsum here, by BLAS's dot in the
    # single env (which may fuse multiply-adds): equal to ~1 ulp, not bit for bit
    rtol = 1e-14 if kwargs.get("axes") == 3 else 0.0
    assert _compare("MedRob/Correlation-v0", kwargs, n_envs=3, steps=70, seed=11, rtol=rtol) >= 6


_SAME_STEP = {"autoreset_mode": AutoresetMode.SAME_STEP}


@pytest.mark.parametrize(
    ("env_id", "kwargs"),
    [
        ("MedRob/Tracking-v0", {"episode_s": 1.0}),
        ("MedRob/Tracking-v0", {"episode_s": 0.8, "axes": 3, "latency_ms": 0.0}),
        ("MedRob/Tracking-v1", {"episode_s": 1.5, "split": "train", "max_episode_steps": 11}),
        ("MedRob/Tracking-v1", {"dataset": "extmarker", "episode_s": 1.0, "split": "test"}),
    ],
    ids=["v0", "v0-3d", "v1-split-limit", "v1-extmarker"],
)
def test_tracking_same_step_equals_sync_vector_env(env_id: str, kwargs: dict[str, Any]) -> None:
    # catches: the reset of a finished sub-env left to the next step (its reward zeroed), the
    # final observation taken after the reset, a step-only info key (target_mm) kept for a
    # reset sub-env, the new episode's measurement missing from the info, or v1's age
    # (axes=3: the Euclidean norm sums in another order than the single env's, ~1 ulp)
    rtol = 1e-14 if kwargs.get("axes") == 3 else 0.0
    ended = _compare(env_id, kwargs, n_envs=3, steps=90, seed=4, rtol=rtol, vector_only=_SAME_STEP)
    assert ended >= 6


def test_tracking_same_step_out_of_step(tmp_path: Any) -> None:
    # traces of different lengths: sub-envs end at different steps, so one resets while the
    # others go on (the index-array paths), and steps with and without a reset alternate
    for name, seconds in (("short", 2.0), ("long", 3.3)):
        t = np.arange(0.0, seconds, 0.05)
        np.savetxt(tmp_path / f"{name}.csv", np.c_[t, 4 * np.sin(2 * t)], delimiter=",")
    kwargs = {"dataset": tmp_path, "history": 4, "episode_s": 100.0}
    ended = _compare(
        "MedRob/Tracking-v1", kwargs, n_envs=4, steps=300, seed=2, vector_only=_SAME_STEP
    )
    assert ended >= 8


@pytest.mark.parametrize("bad", ["SameStep ", AutoresetMode.DISABLED, 1])
def test_tracking_autoreset_mode_is_checked(bad: Any) -> None:
    with pytest.raises(InvalidArgumentError, match=r"^autoreset_mode: .*NEXT_STEP"):
        gym.make_vec(
            "MedRob/Tracking-v0", num_envs=2, vectorization_mode="vector_entry_point",
            autoreset_mode=bad,
        )  # fmt: skip


@pytest.mark.parametrize(
    ("kwargs", "seed"),
    [
        ({"iterations": 3}, 5),
        ({"iterations": 2, "feedforward": False, "split": "train", "duration_s": 1.0,
          "disturbance_time_s": 0.5}, 13),
        ({"iterations": 4, "randomise": False, "duration_s": 1.0, "disturbance_time_s": 0.5}, 5),
    ],
    ids=["default", "no-ff-split", "nominal"],
)  # fmt: skip
def test_pid_vector_equals_sync_vector_env(kwargs: dict[str, Any], seed: int) -> None:
    # catches: the noise of one sub-env drawn from another's generator, the best cost of one
    # env used for another, terminations (budget / unstable) or the reward sign mixed up.
    assert _compare("MedRob/PIDTuning-v0", kwargs, n_envs=3, steps=9, seed=seed) >= 3


#: seed 5 of the train split: a joint whose step test ran 20 s next to 10 s ones
RAGGED = {"split": "train", "iterations": 2, "duration_s": 1.0, "disturbance_time_s": 0.5}


def test_pid_vector_equals_sync_with_records_of_different_lengths() -> None:
    # gymnasium's SyncVectorEnv used to fail here (ValueError: could not broadcast (20000,)
    # into (10000,)) while stacking the reset infos' records; they are not stacked now
    assert _compare("MedRob/PIDTuning-v0", RAGGED, n_envs=3, steps=6, seed=5) >= 3


@pytest.mark.parametrize("mode", ["vector_entry_point", "sync", "async"])
def test_pid_vector_envs_keep_one_record_per_sub_env(mode: str) -> None:
    venv = gym.make_vec("MedRob/PIDTuning-v0", num_envs=3, vectorization_mode=mode, **RAGGED)
    singles = [gym.make("MedRob/PIDTuning-v0", **RAGGED) for _ in range(3)]
    lengths = set()
    for _ in range(6):
        _, info = venv.reset(seed=5) if not lengths else venv.reset()
        records = info["identification_records"]
        assert records.dtype == object and info["_identification_records"].all()
        for e, env in enumerate(singles):
            _, single = env.reset(seed=5 + e) if not lengths else env.reset()
            assert sorted(records[e]) == sorted(single["identification_records"])
            for key, value in single["identification_records"].items():
                np.testing.assert_array_equal(records[e][key], value, err_msg=key)
        lengths |= {len(r["step_y_rad"]) for r in records}
    venv.close()
    assert len(lengths) > 1  # the case did occur


@pytest.mark.parametrize(
    ("env_id", "cls"),
    [("MedRob/Correlation-v0", CorrelationVectorEnv), ("MedRob/PIDTuning-v0", PIDTuningVectorEnv)],
)
def test_bad_actions_are_refused_before_anything_changes(env_id: str, cls: type) -> None:
    kwargs = {"episode_s": 1.0} if "Correlation" in env_id else {"iterations": 3}
    venv = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point", **kwargs)
    assert isinstance(venv.unwrapped, cls)
    twin = pickle.loads(pickle.dumps(venv))
    venv.reset(seed=1)
    twin.reset(seed=1)
    shape = venv.action_space.shape
    bad_value = np.zeros(shape, np.float32)
    bad_value[1, 0] = np.nan
    for bad, match in (
        (bad_value, r"^actions.*(NaN|finite)"),
        (np.zeros((shape[0] + 1, shape[1]), np.float32), r"^actions.*shape"),
        (np.zeros(shape[1], np.float32), r"^actions.*shape"),
        ("left", r"^actions"),
    ):
        with pytest.raises(InvalidArgumentError, match=match) as err:
            venv.step(bad)
        assert "\n" not in str(err.value)  # one line
    # the refused calls changed nothing: the env goes on exactly like its twin
    good = np.full(shape, 0.25, np.float32)
    for _ in range(2):
        r1, r2 = venv.step(good), twin.step(good)
        np.testing.assert_array_equal(r1[0], r2[0])
        np.testing.assert_array_equal(r1[1], r2[1])


@pytest.mark.parametrize("env_id", ["MedRob/Correlation-v0", "MedRob/PIDTuning-v0"])
def test_num_envs_limit_and_bad_split(env_id: str) -> None:
    limit = 4096 if "Correlation" in env_id else 65536
    for bad in (0, limit + 1, 2.5):
        with pytest.raises(InvalidArgumentError, match=r"^num_envs"):
            gym.make_vec(env_id, num_envs=bad, vectorization_mode="vector_entry_point")
    with pytest.raises(InvalidArgumentError, match=r"^split"):
        gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point", split="dev")
    venv = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point")
    with pytest.raises(RuntimeError, match="reset"):
        venv.step(np.zeros(venv.action_space.shape, np.float32))


def test_correlation_vector_memory_limit_names_num_envs() -> None:
    # 4096 sub-envs of 10-minute episodes need far more than 1 GiB of tables
    with pytest.raises(InvalidArgumentError, match=r"^num_envs: .*MiB"):
        CorrelationVectorEnv(num_envs=4096, episode_s=600.0)


def test_correlation_vector_split_patients_differ_from_the_unsplit_ones() -> None:
    # catches: the vector env ignoring `split` (the single env is tested against it above)
    obs = {}
    for split in (None, "train", "test"):
        venv = CorrelationVectorEnv(num_envs=2, episode_s=1.0, split=split)
        obs[split] = venv.reset(seed=0)[1]["xray_history_mm"]
    assert not np.isin(obs["train"], obs["test"]).any()
    assert not np.isin(obs["train"], obs[None]).any()


_NEXT_STEP = {"autoreset_mode": AutoresetMode.NEXT_STEP}
#: with seed 5 and _compare's actions, some sub-envs end early (unstable trials) while others go on
PID_MIXED = {"iterations": 4, "duration_s": 1.0, "disturbance_time_s": 0.5}


@pytest.mark.parametrize(
    ("env_id", "kwargs", "steps"),
    [
        ("MedRob/Correlation-v0", {"episode_s": 1.0}, 70),
        ("MedRob/Correlation-v0", {"episode_s": 1.5, "max_episode_steps": 7}, 40),
        ("MedRob/PIDTuning-v0", {"iterations": 3}, 12),
        ("MedRob/PIDTuning-v0", PID_MIXED, 12),
        # unstable trials end some sub-envs early: resets and trials in one step
        ("MedRob/PIDTuning-v0", {"iterations": 4, "duration_s": 1.0,
                                 "disturbance_time_s": 0.5, "max_episode_steps": 3}, 12),
    ],
    ids=["correlation", "correlation-limit", "pid", "pid-mixed", "pid-limit"],
)  # fmt: skip
def test_next_step_equals_sync_vector_env(env_id: str, kwargs: dict[str, Any], steps: int) -> None:
    """Caught: Correlation, Teleop and PIDTuning's native vector envs reset in the same step
    only, so gymnasium's vector observation wrappers (NormalizeObservation, ...) refused them,
    and ``autoreset_mode=`` was "not an argument of CorrelationEnv". In NEXT_STEP the step
    after an end resets (reward 0, no flags, the reset info) and runs nothing else for that
    sub-env; a PID sub-env that ended early is reset while the others run their trials."""
    ended = _compare(
        env_id, kwargs, n_envs=3, steps=steps, seed=5, vector_only=_NEXT_STEP,
        mode=AutoresetMode.NEXT_STEP,
    )  # fmt: skip
    assert ended >= 6


def test_pid_next_step_resets_and_steps_in_one_step() -> None:
    """The comparison "pid-mixed" above must include steps that reset one sub-env while
    another runs a trial (else the index paths of a partial reset were never compared)."""
    venv = gym.make_vec(
        "MedRob/PIDTuning-v0", num_envs=3, vectorization_mode="vector_entry_point",
        autoreset_mode="NextStep", **PID_MIXED,
    )  # fmt: skip
    venv.reset(seed=5)
    rng = np.random.default_rng(5)  # _compare's actions
    mixed = 0
    ended = np.zeros(3, dtype=bool)
    for _ in range(12):
        act = rng.uniform(-1, 1, venv.action_space.shape).astype(np.float32)
        _, reward, term, trunc, _ = venv.step(act)
        if ended.any() and not ended.all():
            mixed += 1
            assert np.all(reward[ended] == 0.0) and not np.any(term[ended] | trunc[ended])
        ended = term | trunc
    assert mixed >= 1


#: one short-episode id per native vector env
ONE_PER_VECTOR_ENV = {
    "correlation": ("MedRob/Correlation-v0", {"episode_s": 1.0}),
    "pid": ("MedRob/PIDTuning-v0", {"iterations": 2, "duration_s": 1.0, "disturbance_time_s": 0.5}),
    "teleop": ("MedRob/Teleop-v0", {"max_episode_steps": 8}),
    "tracking": ("MedRob/Tracking-v1", {"episode_s": 1.0}),
}


@pytest.mark.parametrize(
    ("env_id", "kwargs"), ONE_PER_VECTOR_ENV.values(), ids=ONE_PER_VECTOR_ENV.keys()
)
def test_gymnasiums_vector_observation_wrappers_take_the_native_envs(
    env_id: str, kwargs: dict[str, Any]
) -> None:
    """``NormalizeObservation`` (and gymnasium's other vector observation wrappers) need
    NEXT_STEP; over the native env it gives what it gives over SyncVectorEnv."""
    from gymnasium.wrappers.vector import NormalizeObservation

    ours = NormalizeObservation(
        gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point",
                     autoreset_mode=AutoresetMode.NEXT_STEP, **kwargs)
    )  # fmt: skip
    theirs = NormalizeObservation(
        gym.make_vec(env_id, num_envs=2, vectorization_mode="sync",
                     vector_kwargs={"autoreset_mode": AutoresetMode.NEXT_STEP}, **kwargs)
    )  # fmt: skip
    # (Teleop: the analytic arm equals MuJoCo to ~1e-12 mm, so floats near 0 differ: atol)
    np.testing.assert_allclose(ours.reset(seed=1)[0], theirs.reset(seed=1)[0], rtol=1e-6, atol=1e-6)
    rng = np.random.default_rng(1)
    for _ in range(12):
        act = rng.uniform(-1, 1, ours.action_space.shape).astype(np.float32)
        np.testing.assert_allclose(ours.step(act)[0], theirs.step(act)[0], rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("env_id", ["MedRob/Correlation-v0", "MedRob/PIDTuning-v0"])
@pytest.mark.parametrize("bad", ["SameStep ", AutoresetMode.DISABLED, 1])
def test_autoreset_mode_is_checked(env_id: str, bad: Any) -> None:
    with pytest.raises(InvalidArgumentError, match=r"^autoreset_mode: .*NEXT_STEP"):
        gym.make_vec(
            env_id, num_envs=2, vectorization_mode="vector_entry_point", autoreset_mode=bad
        )


@pytest.mark.parametrize(
    ("env_id", "kwargs"), ONE_PER_VECTOR_ENV.values(), ids=ONE_PER_VECTOR_ENV.keys()
)
def test_np_random_seed_is_the_sub_envs_as_in_sync(env_id: str, kwargs: dict[str, Any]) -> None:
    """Caught (a new-user test): the native vector envs' ``np_random_seed`` was VectorEnv's
    own, a random 128-bit number after ``reset(seed=3)``; SyncVectorEnv reports each sub-env's."""
    ours = gym.make_vec(env_id, num_envs=3, vectorization_mode="vector_entry_point", **kwargs)
    theirs = gym.make_vec(env_id, num_envs=3, vectorization_mode="sync", **kwargs)
    fresh = ours.unwrapped.np_random_seed  # drawn from entropy, one per sub-env
    assert len(fresh) == 3 and len(set(fresh)) == 3
    for reset in ({"seed": 3}, {}, {"seed": [7, None, 9]}):
        ours.reset(**reset)
        theirs.reset(**reset)
        assert ours.unwrapped.np_random_seed == theirs.np_random_seed  # {}: (3, 4, 5) kept
    assert ours.unwrapped.np_random_seed == (7, 4, 9) == theirs.np_random_seed
