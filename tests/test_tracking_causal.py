"""MedRob/Tracking-v1: causal measurements from recorded traces (held samples and their age).

Tracking-v0 interpolates a ~10 Hz recording onto the 26 Hz env grid and measures there, so a
measurement blends in a sample recorded after its own time. Tracking-v1 measures the newest
recorded sample at or before the measurement time and reports its age.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_tracking_vector import _compare

import medrob_gym  # noqa: F401  (registers the ids)

V0, V1 = "MedRob/Tracking-v0", "MedRob/Tracking-v1"
RATE_HZ = 26.0


def _recording(seed: int, n: int = 120) -> tuple[np.ndarray, np.ndarray]:
    """A ~10 Hz recording with jittered steps (90-117 ms, like ExtMarker's dropped frames)."""
    rng = np.random.default_rng(seed)
    t = np.cumsum(np.r_[0.0, rng.uniform(0.09, 0.117, n - 1)])
    x = 8.0 * np.sin(2 * np.pi * t / 4.0) + rng.normal(0.0, 0.3, n)
    return t, x


def _write(path: Path, t: np.ndarray, x: np.ndarray) -> Path:
    np.savetxt(path, np.c_[t, x], delimiter=",", header="time,x", comments="", fmt="%.17g")
    return path


def _episode(env_id: str, path: Path, **kwargs: Any) -> list[dict[str, Any]]:
    """One whole-trace episode (``episode_s`` covers it: start offset 0), fixed actions.

    Row ``i`` holds what the agent sees for decision ``i`` (obs, measurement, its age) and
    what step ``i`` returns (reward, target, errors)."""
    env = gym.make(env_id, dataset=path, episode_s=86400.0, **kwargs)
    obs, info = env.reset(seed=7)
    rng = np.random.default_rng(3)
    rows: list[dict[str, Any]] = []
    done = False
    while not done:
        row = {"obs": obs.copy(), "measurement_mm": info["measurement_mm"].copy()}
        row["measurement_age_ms"] = info.get("measurement_age_ms")
        action = rng.uniform(-0.5, 0.5, env.action_space.shape).astype(np.float32)
        obs, reward, terminated, truncated, info = env.step(action)
        row.update(
            reward=reward,
            target_mm=info["target_mm"].copy(),
            abs_error_mm=info["abs_error_mm"],
            no_prediction_error_mm=info["no_prediction_error_mm"],
        )
        rows.append(row)
        done = terminated or truncated
    return rows


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    tau_fraction=st.floats(0.25, 0.85),
    latency_ms=st.sampled_from([0.0, 115.0, 200.0, 400.0]),
    scale=st.floats(0.5, 20.0),
)
def test_v1_measurements_ignore_every_sample_recorded_after_their_time(
    seed: int, tau_fraction: float, latency_ms: float, scale: float
) -> None:
    """Perturb every recorded sample after τ (keeping the trace's mean, which centres it):
    no observation, measurement or measurement age at a decision whose measurement time is
    ≤ τ changes, nor the ground truth of a step whose target time is at or before the last
    sample ≤ τ.

    Bugs caught: interpolating the measurement (v0's rule: a grid point between the last
    sample ≤ τ and the first one after it blends in the later sample), holding the *next*
    sample (searchsorted side="left"), an observation window or age that reads one row
    ahead, noise or the start offset drawn from the perturbed values.
    """
    t, x = _recording(seed)
    tau = t[0] + tau_fraction * (t[-1] - t[0])
    later = t > tau
    bump = np.random.default_rng(seed + 1).normal(0.0, scale, int(later.sum()))
    y = x.copy()
    y[later] += bump - bump.mean()  # the env centres each trace on its mean: keep it
    with tempfile.TemporaryDirectory() as tmp:
        a = _episode(V1, _write(Path(tmp) / "a.csv", t, x), latency_ms=latency_ms)
        b = _episode(V1, _write(Path(tmp) / "b.csv", t, y), latency_ms=latency_ms)
    assert len(a) == len(b)
    history, lat = 16, round(latency_ms * 1e-3 * RATE_HZ)
    last_kept = t[~later][-1]
    checked = 0
    for i, (ra, rb) in enumerate(zip(a, b, strict=True)):
        t_meas = t[0] + (history + i) / RATE_HZ  # grid time of decision i's measurement
        if t_meas <= tau:
            checked += 1
            # the mean is kept up to rounding (1e-15 mm): compare to far below any bump
            np.testing.assert_allclose(ra["measurement_mm"], rb["measurement_mm"], atol=1e-9)
            np.testing.assert_allclose(ra["obs"], rb["obs"], atol=1e-6)  # float32
            assert ra["measurement_age_ms"] == pytest.approx(rb["measurement_age_ms"], abs=1e-9)
        if t_meas + lat / RATE_HZ <= last_kept - 1e-9:
            for key in ("target_mm", "abs_error_mm", "no_prediction_error_mm", "reward"):
                np.testing.assert_allclose(ra[key], rb[key], atol=1e-9, err_msg=key)
    assert checked > 0


def test_v0_interpolation_does_see_later_samples(tmp_path: Path) -> None:
    """The property above fails on v0 (so the test can fail): some decision whose
    measurement time is ≤ τ sees a perturbation of a sample recorded after τ.

    Bug caught: v1 silently behaving like v0 (the ``causal`` flag not reaching the episode).
    """
    t, x = _recording(0)
    tau = t[60] + 0.5 * (t[61] - t[60])
    bump = np.linspace(-3.0, 3.0, int((t > tau).sum()))
    y = x.copy()
    y[t > tau] += bump
    a = _episode(V0, _write(tmp_path / "a.csv", t, x))
    b = _episode(V0, _write(tmp_path / "b.csv", t, y))
    seen = [
        i
        for i, (ra, rb) in enumerate(zip(a, b, strict=True))
        if t[0] + (16 + i) / RATE_HZ <= tau
        and abs(ra["measurement_mm"][0] - rb["measurement_mm"][0]) > 1e-3
    ]
    assert seen, "v0 interpolation should blend in the sample after τ"


def _held_age_s(t: np.ndarray, t_query: float) -> float:
    """Time since the newest recorded sample at or before ``t_query`` (a plain loop, written
    independently of medrob_gym.signals.causal)."""
    newest = t[0]
    for ti in t:
        if ti <= t_query + 1e-12:
            newest = ti
    return float(t_query - newest)


@pytest.mark.parametrize("latency_ms", [0.0, 115.0, 400.0])
def test_no_prediction_error_on_a_ramp_is_slope_times_the_measurement_age(
    tmp_path: Path, latency_ms: float
) -> None:
    """On a recorded linear ramp, holding the newest measurement (no noise) misses by exactly
    ``slope * (latency + sample age)``, and the reported age is that latency + sample age.

    Bugs caught: an age without the latency (or with the unrounded ``latency_ms``), an age in
    the wrong unit (s vs ms, or periods of the recording instead of the env), the hold age of
    the wrong sample, interpolated measurements (error ``slope * latency`` only: v0).
    """
    slope = 12.5  # mm/s
    t, _ = _recording(5, n=80)
    path = _write(tmp_path / "ramp.csv", t, slope * t)
    lat = round(latency_ms * 1e-3 * RATE_HZ)
    ramp = {"dataset": path, "episode_s": 86400.0, "noise_mm": 0.0, "max_speed_mm_s": None}
    ramp.update(latency_ms=latency_ms, history=4)
    env = gym.make(V1, **ramp)
    obs, info = env.reset(seed=0)
    zero = np.zeros(1, np.float32)
    done, i = False, 0
    while not done:
        t_meas = t[0] + (4 + i) / RATE_HZ
        age_s = lat / RATE_HZ + _held_age_s(t, t_meas)
        assert info["measurement_age_ms"] == pytest.approx(1e3 * age_s, rel=1e-9, abs=1e-9)
        assert obs[-1] == pytest.approx(age_s * RATE_HZ, rel=1e-6)  # the observed age
        obs, _, _, done, info = env.step(zero)  # hold the newest measurement
        assert info["no_prediction_error_mm"] == pytest.approx(slope * age_s, rel=1e-9, abs=1e-9)
        assert info["abs_error_mm"] == pytest.approx(slope * age_s, rel=1e-9, abs=1e-9)
        i += 1
    assert i > 20
    v0 = gym.make(V0, **ramp)
    v0.reset(seed=0)
    *_, info0 = v0.step(zero)
    assert info0["abs_error_mm"] == pytest.approx(slope * lat / RATE_HZ, abs=1e-9)


def test_v1_synthetic_age_is_exactly_the_latency() -> None:
    """Synthetic breathing is sampled at the env rate: every measurement is a sample, aged
    exactly ``latency_steps`` periods, and the episode is v0's plus the age entry.

    Bugs caught: a hold age on synthetic traces (grid times off by the float round-off of
    ``k / rate``), the age entry in the wrong place, v1 drawing another episode than v0.
    """
    a, b = gym.make(V0, axes=3), gym.make(V1, axes=3)
    oa, ia = a.reset(seed=4)
    ob, ib = b.reset(seed=4)
    assert ob.shape == (oa.shape[0] + 1,) and b.observation_space.shape == ob.shape
    for step in range(40):
        np.testing.assert_array_equal(ob[:-1], oa)
        assert ob[-1] == 3.0  # 115 ms at 26 Hz: 3 periods
        assert ib["measurement_age_ms"] == pytest.approx(3e3 / 26.0, rel=1e-15)
        np.testing.assert_array_equal(ia["measurement_mm"], ib["measurement_mm"])
        action = np.full(3, 0.1 * (step % 5), np.float32)
        oa, ra, *_, ia = a.step(action)
        ob, rb, *_, ib = b.step(action)
        assert ra == rb
    assert "measurement_age_ms" not in ia


#: v0 episodes as 0.1 computed them (git 4d9a18a, before v1): sums of observations,
#: rewards, measurements, and the episode's rmse_mm / no_prediction_rmse_mm; seed 3, uniform
#: actions in ±0.2 from default_rng(1), 30 s episodes
V0_FIGURES = {
    "extmarker-3d": (
        {"dataset": "extmarker", "axes": 3},
        (
            -19.719487982947612,
            -1508.288375954803,
            -470.79784774144565,
            2.017637852752004,
            0.36818691438848755,
        ),
    ),
    "extmarker-1d": (
        {"dataset": "extmarker", "axes": 1},
        (
            -10.838073738646926,
            -785.3251539094715,
            -373.93070112076447,
            1.163554608853785,
            0.23126273028054242,
        ),
    ),
    "synthetic": (
        {},
        (
            -456.42887114500627,
            -1210.2878291846814,
            -9310.842238814828,
            1.9176717136664572,
            1.5222131345056835,
        ),
    ),
}


@pytest.mark.parametrize("case", list(V0_FIGURES))
def test_v0_episodes_are_unchanged(case: str) -> None:
    """Tracking-v0 gives 0.1's numbers to the last bit (the leaderboard scores it).

    Bugs caught: v0 measuring held samples, the age entry leaking into v0's observation,
    a changed rng draw order (noise before the start offset), centring the held values
    differently from the target.
    """
    kwargs, want = V0_FIGURES[case]
    env = gym.make(V0, episode_s=30.0, **kwargs)
    obs, info = env.reset(seed=3)
    s_obs, s_rew = float(np.sum(obs, dtype=np.float64)), 0.0
    s_meas = float(np.sum(info["measurement_mm"]))
    rng = np.random.default_rng(1)
    done = False
    while not done:
        action = rng.uniform(-0.2, 0.2, env.action_space.shape).astype(np.float32)
        obs, r, terminated, truncated, info = env.step(action)
        s_obs += float(np.sum(obs, dtype=np.float64))
        s_rew += r
        s_meas += float(np.sum(info["measurement_mm"]))
        done = terminated or truncated
    m = env.unwrapped.episode_metrics()
    assert (s_obs, s_rew, s_meas, m["rmse_mm"], m["no_prediction_rmse_mm"]) == want


@pytest.mark.parametrize(
    "kwargs",
    [
        {"dataset": "extmarker", "episode_s": 4.0, "history": 5},
        {"dataset": "extmarker", "episode_s": 3.0, "axes": 3, "latency_ms": 400.0},
        {"episode_s": 2.0},
        {"episode_s": 2.0, "split": "train", "synthetic_rate_hz": 10.0, "breathing": "extmarker"},
    ],
    ids=["extmarker", "extmarker-3d-400ms", "synthetic", "synthetic-recorded-10hz"],
)
def test_v1_vector_env_equals_single_envs(kwargs: dict[str, Any]) -> None:
    """Bugs caught: the vector env ignoring ``causal`` (interpolated measurements, no age
    entry), ages of another row than the decision's, a reset sub-env keeping its old ages."""
    _compare(kwargs, env_id=V1)


def test_v1_vector_env_out_of_step(tmp_path: Path) -> None:
    """Recordings of different lengths: sub-envs end at different steps, so ages are read
    through index arrays (bug caught: an age gather with the in-step slice's row)."""
    for name, n in (("short", 60), ("long", 95)):
        t, x = _recording(len(name), n=n)
        _write(tmp_path / f"{name}.csv", t, x)
    _compare(
        {"dataset": tmp_path, "history": 4, "episode_s": 100.0}, n_envs=4, steps=300, env_id=V1
    )


def test_v1_observation_space_and_registry() -> None:
    """Bugs caught: v1 registered without ``causal=True``; a v1 agent table missing the
    predictors or offering the v0-trained TD3 policy (its observation has one entry less):
    v1's TD3 and PPO are their own files, trained on v1's train split."""
    from medrob_gym.baselines.registry import agents_for

    env = gym.make(V1, history=8, axes=3)
    assert env.observation_space.shape == (9 * 3 + 1,)
    assert env.unwrapped.params.causal and not gym.make(V0).unwrapped.params.causal
    v0, v1 = agents_for(V0), agents_for(V1)
    assert {"none", "nlms", "rls", "ridge"} <= set(v1)
    assert {k for k, s in v1.items() if s.kind == "rl"} == {"td3", "ppo"}
    assert "td3-Tracking-v1.zip" in v1["td3"].description
    assert "ppo-Tracking-v1.zip" in v1["ppo"].description
    assert "td3-Tracking-v0.zip" in v0["td3"].description
    assert set(v0) == set(v1) - {"ppo"}  # v0 keeps its 0.1 agent only


def test_synthetic_rate_hz_measures_the_bank_as_a_recording() -> None:
    """``synthetic_rate_hz=10``: the patients of the bank sampled at 10 Hz, the truth
    interpolated onto the 26 Hz grid, each measurement the newest 10 Hz sample at or before
    its grid time, and its age the time since that sample.

    Bugs caught: the held sample taken at the *next* 10 Hz sample (a look into the future),
    an age of the wrong sample, the truth not interpolated (held too), another patient bank
    than the 10 Hz sampling of the default one.
    """
    from medrob_gym.envs._tracking_core import SYNTHETIC_PATIENT_S, synthetic_patients
    from medrob_gym.signals.breathing import BREATHING_PRIORS

    env = gym.make(V1, split="train", synthetic_rate_hz=10.0).unwrapped
    banks = env._traces
    source = synthetic_patients(
        64, 10.0, 1, SYNTHETIC_PATIENT_S, BREATHING_PRIORS["literature"], "train"
    )
    assert len(banks) == len(source) == 64
    for ep, rec in zip(banks[:3], source[:3], strict=True):
        t_grid = np.asarray(ep.target.t_s)
        t_rec, y_rec = np.asarray(rec.t_s), np.asarray(rec.position_mm)[:, 0]
        np.testing.assert_allclose(
            ep.target.position_mm[:, 0], np.interp(t_grid, t_rec, y_rec), rtol=0, atol=1e-12
        )
        k = np.searchsorted(t_rec, t_grid + 1e-9, side="right") - 1  # newest at or before
        np.testing.assert_array_equal(ep.held_mm[:, 0], y_rec[k])
        np.testing.assert_allclose(ep.hold_age_s, t_grid - t_rec[k], atol=1e-9)
        assert 0.09 < ep.hold_age_s.max() < 0.1  # up to one 10 Hz period
    # reaching the env: ages beyond the latency, measurements held for 2-3 steps
    env.reset(seed=2)
    ages = [env.step(np.zeros(1, np.float32))[4]["measurement_age_ms"] for _ in range(52)]
    assert min(ages) == pytest.approx(3e3 / 26.0, abs=1e-6) and max(ages) > 3e3 / 26.0 + 70.0


@pytest.mark.parametrize(
    ("kwargs", "text"),
    [
        ({"dataset": "extmarker"}, "dataset='synthetic'"),
        ({"synthetic_patients": None}, "synthetic_patients count"),
        ({"synthetic_rate_hz": 0.5}, "[1, 1000] Hz"),
    ],
)
def test_synthetic_rate_hz_is_refused_where_it_means_nothing(
    kwargs: dict[str, Any], text: str
) -> None:
    """Bugs caught: a rate silently ignored with recordings or a fresh synthesis."""
    from medrob_gym.errors import InvalidArgumentError

    with pytest.raises(InvalidArgumentError, match=r"^synthetic_rate_hz: ") as info:
        gym.make(V1, **{"synthetic_rate_hz": 10.0, **kwargs})
    assert text in str(info.value)


def test_the_before_after_script_of_the_docs_runs(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    # docs/scripts/causal_table.py called agent.reset(env) after the Agent API took a Task: it
    # crashed on its first agent. One recording, one latency, `none`: v1 (causal) is worse
    from doc_scripts import doc_script

    from medrob_gym.signals.datasets import dataset_path

    script = doc_script("causal_table")
    monkeypatch.setattr(script, "AGENTS", ("none",))
    monkeypatch.setattr(script, "LATENCIES_MS", (115.0,))
    path = str(dataset_path("extmarker") / "201205111055-LAC-1-N-117-6.csv")
    script.main([path])
    row = capsys.readouterr().out.splitlines()[-1]
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[:2] == ["115 ms", "none"]
    v0, v1, ratio = (float(c) for c in cells[2:])
    assert v1 > 1.1 * v0 and ratio == pytest.approx(v1 / v0, abs=0.01)
