"""The native Teleop vector env equals gymnasium's SyncVectorEnv of single envs (issue 16).

Same seeds, same actions, over episode ends (short episodes, so SAME_STEP autoreset is
exercised, also for sub-envs that end at different steps): observations, rewards, flags and
infos (final_obs / final_info included). The physics is the analytic arm's (MuJoCo's to
~1e-13) and ``numpy.arctan2`` may differ from ``math.atan2`` in the last bit, so floats are
compared to 1e-9 (float32 observations to 1e-5); flags, masks and keys exactly.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import medrob_gym  # noqa: F401  (registers the envs)
from medrob_gym.errors import InvalidArgumentError
from medrob_gym.rl.vec import GymnasiumVecEnv

N = 3


def native(env_id: str, n: int = N, **kwargs: Any) -> Any:
    return gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)


def sync(
    env_id: str, n: int = N, mode: AutoresetMode = AutoresetMode.SAME_STEP, **kwargs: Any
) -> gym.vector.SyncVectorEnv:
    return gym.vector.SyncVectorEnv([lambda: gym.make(env_id, **kwargs)] * n, autoreset_mode=mode)


#: added to a truncated step's info by rl_zoo3's patch of gymnasium's TimeLimit, once any test
#: of the process imported rl_zoo3 (not a key of the env's own)
_PATCHED = {"TimeLimit.truncated", "_TimeLimit.truncated"}


def assert_close(a: Any, b: Any, where: str) -> None:
    """Equal results: dicts by keys, object arrays entry by entry, floats to 1e-9 (float32 1e-5)."""
    if isinstance(a, dict):
        b = {k: v for k, v in b.items() if k not in _PATCHED}
        assert isinstance(b, dict) and set(a) == set(b), (where, sorted(set(a) ^ set(b)))
        for key in a:
            assert_close(a[key], b[key], f"{where}[{key}]")
        return
    if isinstance(a, tuple):
        assert isinstance(b, tuple) and len(a) == len(b), where
        for i, (u, v) in enumerate(zip(a, b, strict=True)):
            assert_close(u, v, f"{where}[{i}]")
        return
    x, y = np.asarray(a), np.asarray(b)
    assert x.shape == y.shape, (where, x.shape, y.shape)
    if x.dtype == object:
        for i, (u, v) in enumerate(zip(x, y, strict=True)):
            assert (u is None) == (v is None), where
            if u is not None:
                assert_close(u, v, f"{where}[{i}]")
        return
    if x.dtype.kind in "biu" or y.dtype.kind in "biu":
        assert x.dtype == y.dtype and np.array_equal(x, y), where
        return
    tol = 1e-5 if np.float32 in (x.dtype, y.dtype) else 1e-9
    np.testing.assert_allclose(x, y, rtol=tol, atol=tol, err_msg=where)


def run_both(
    env_id: str, steps: int, seed: int, mode: AutoresetMode = AutoresetMode.SAME_STEP, **kwargs: Any
) -> int:
    """Step both with the same random actions; every result equal. The number of episode ends."""
    a, b = native(env_id, autoreset_mode=mode, **kwargs), sync(env_id, mode=mode, **kwargs)
    assert a.metadata["autoreset_mode"] == mode
    assert_close(a.reset(seed=seed), b.reset(seed=seed), "reset")
    rng = np.random.default_rng(seed)
    ends = 0
    for i in range(steps):
        act = rng.uniform(-1.5, 1.5, a.action_space.shape).astype(np.float32)
        ra, rb = a.step(act), b.step(act)
        assert_close(ra, rb, f"step {i}")
        ends += int(np.sum(ra[3]))
    return ends


@pytest.mark.parametrize("env_id", ["MedRob/Teleop-v0", "MedRob/Teleop-v1"])
def test_native_vector_env_equals_sync_vector_env_over_autoresets(env_id: str) -> None:
    """Bugs caught: an off-by-one in the sample index (reward against intended[k] instead of
    [k+1]), a wrong autoreset convention (NEXT_STEP, final_obs missing or the new episode's),
    seeds not ``s + e``, an unseeded autoreset drawing other episodes than the single env's
    generator, the tremor filter state not reset, a reward term with the wrong weight."""
    ends = run_both(env_id, 45, seed=3, max_episode_steps=20)
    assert ends == 2 * N  # all sub-envs ended twice (at steps 20 and 40)


@pytest.mark.parametrize("env_id", ["MedRob/Teleop-v0", "MedRob/Teleop-v1"])
def test_next_step_equals_sync_vector_env_over_autoresets(env_id: str) -> None:
    """NEXT_STEP (gymnasium's default): the step after an end resets every sub-env (reward 0,
    no flags, the reset info, the actions ignored). Bugs caught: the reset step also stepping
    the physics, a reward or flag left from the last step, the new episode drawn otherwise."""
    ends = run_both(env_id, 45, seed=3, mode=AutoresetMode.NEXT_STEP, max_episode_steps=20)
    assert ends == 2 * N  # ends at steps 20 and 41 (a reset step in between)


def test_sub_envs_that_end_at_different_steps_match_too() -> None:
    """After a partial reset (only some sub-envs), the others' episodes go on unchanged.

    Bug caught: a reset that rewrites every sub-env's buffers or filter state."""
    a, b = (
        native("MedRob/Teleop-v1", max_episode_steps=6),
        sync("MedRob/Teleop-v1", max_episode_steps=6),
    )
    a.reset(seed=0)
    b.reset(seed=0)
    # sub-env 1 is reset on its own (seeded) halfway: its episode restarts, the others go on
    rng = np.random.default_rng(1)
    for i in range(14):
        act = rng.uniform(-1, 1, (N, 2)).astype(np.float32)
        if i == 3:
            a.unwrapped._reset_env(1, 11)  # type: ignore[attr-defined]
            b.envs[1].reset(seed=11)
        assert_close(a.step(act), b.step(act), f"step {i}")


@pytest.mark.parametrize(
    "kwargs",
    [
        {"links": 3},
        {"control_mode": "torque"},
        {"split": "test", "loss_prob": 0.2, "ctrl_cost_weight": 0.5},
    ],
)
def test_native_vector_env_equals_sync_for_other_arguments(kwargs: dict[str, Any]) -> None:
    """Bugs caught: the 3-link IK (tool angle) or torque mode lost in the batched code, the
    split stream not used for the vector env's draws, ctrl cost summed over the wrong axis."""
    run_both("MedRob/Teleop-v0", 25, seed=5, max_episode_steps=12, **kwargs)


def test_bad_actions_are_refused_before_anything_changes() -> None:
    """NaN anywhere and a wrong shape raise InvalidArgumentError; the env goes on as a twin
    that never saw the call. Bug caught: the check after the physics (state half-stepped)."""
    a, b = native("MedRob/Teleop-v0"), native("MedRob/Teleop-v0")
    a.reset(seed=2)
    b.reset(seed=2)
    good = np.full((N, 2), 0.3, np.float32)
    bad = good.copy()
    bad[2, 1] = np.nan
    with pytest.raises(InvalidArgumentError, match=r"^actions: must be finite"):
        a.step(bad)
    with pytest.raises(InvalidArgumentError, match=r"^actions: expected shape \(3, 2\)"):
        a.step(np.zeros((N, 3)))
    with pytest.raises(InvalidArgumentError, match=r"^actions"):
        a.step("0.5")
    assert_close(a.step(good), b.step(good), "after refused calls")


def test_num_envs_and_arguments_are_checked_as_the_single_env() -> None:
    """Bugs caught: an unchecked num_envs (0 or 10**6 sub-envs allocating gigabytes), the
    single env's limits not applied to the vector env's arguments."""
    with pytest.raises(InvalidArgumentError, match=r"^num_envs: must be at most 4096"):
        native("MedRob/Teleop-v0", n=10**6)
    with pytest.raises(InvalidArgumentError, match=r"^num_envs"):
        native("MedRob/Teleop-v0", n=0)
    with pytest.raises(InvalidArgumentError, match=r"^delay_ms: must be in \[0, 500\]"):
        native("MedRob/Teleop-v0", delay_ms=1e4)
    with pytest.raises(InvalidArgumentError, match=r"^render_mode"):
        native("MedRob/Teleop-v0", render_mode="rgb_array")


def test_the_sb3_adapter_trains_on_it() -> None:
    """SAME_STEP autoreset: the adapter accepts it and reports the ended episode's last
    observation (not the new episode's first). Bug caught: NEXT_STEP semantics."""
    venv = GymnasiumVecEnv(native("MedRob/Teleop-v1", n=2, max_episode_steps=4))
    venv.seed(0)
    obs = venv.reset()
    assert obs.shape == (2, 31)
    for _ in range(3):
        *_, dones, _ = venv.step(np.zeros((2, 2), np.float32))
        assert not dones.any()
    obs, _, dones, infos = venv.step(np.zeros((2, 2), np.float32))
    assert dones.all()
    single = gym.make("MedRob/Teleop-v1", max_episode_steps=4)
    single.reset(seed=0)
    for _ in range(4):
        last, *_ = single.step(np.zeros(2, np.float32))
    np.testing.assert_allclose(infos[0]["terminal_observation"], last, atol=1e-5)
    first, _ = single.reset()  # unseeded: the next episode of the same generator
    np.testing.assert_allclose(obs[0], first, atol=1e-5)
    assert not np.allclose(infos[0]["terminal_observation"], obs[0])
    assert infos[0]["TimeLimit.truncated"]


def test_max_episode_steps_none_is_the_registered_length_as_for_gym_make() -> None:
    """Caught (a new-user test): ``max_episode_steps=None``, which ``gym.make`` and the sync
    vector env take (the registration's 2000), was refused by the native vector env."""
    vec = native("MedRob/Teleop-v1", n=1, max_episode_steps=None).unwrapped
    single = gym.make("MedRob/Teleop-v1", max_episode_steps=None)
    assert vec.max_episode_steps == 2000 == single.spec.max_episode_steps
    assert native("MedRob/Teleop-v1", n=1, max_episode_steps=7).unwrapped.max_episode_steps == 7
