"""The tracking physics (envs/_tracking_core.py) as pure functions, on hand-computed numbers.

The env tests drive these through whole episodes; here each function gets a case small enough
to compute by hand, so a wrong slice, sign, clip bound, rounding or constant shows directly.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

import medrob_gym.envs._tracking_core as tracking_core
from medrob_gym.envs._tracking_core import (
    EpisodeTrace,
    TrackingParams,
    check_render_mode,
    check_trace_option,
    episode_metrics_from,
    load_episode_traces,
    longest_episode,
    make_episode,
    measurement_age_steps,
    observation,
    prepare_episode,
    reward,
    trace_names,
    transition,
    windows,
)
from medrob_gym.errors import InvalidArgumentError
from medrob_gym.signals.breathing import BREATHING_PRIORS, BreathingModel
from medrob_gym.signals.datasets import load_dataset
from medrob_gym.signals.splits import EXTMARKER_SESSIONS
from medrob_gym.signals.trace import Trace


def test_derived_values_of_the_defaults() -> None:
    p = TrackingParams()  # 26 Hz, 115 ms, 1 axis, history 16, 200 mm/s, 60 s
    assert p.dt_s == 1 / 26 and p.latency_steps == 3  # round(2.99)
    assert p.scale_mm == 10.0  # max(10 mm, 3 / 26 s · 80 mm/s = 9.2 mm)
    assert p.inv_scale == 0.1
    assert p.max_step_mm == pytest.approx(200 / 26)
    assert p.n_steps == 1560 and p.warmup == 19 and p.obs_dim == 17
    np.testing.assert_array_equal(p.step_hi, [200 / 26 / 10.0])
    np.testing.assert_array_equal(p.step_lo, [-200 / 26 / 10.0])
    assert p.max_error_mm_neg == -50.0


def test_derived_values_of_other_settings() -> None:
    p = TrackingParams(sample_rate_hz=20.0, latency_ms=330.0, axes=3, history=4, causal=True)
    assert p.latency_steps == 7  # round(6.6)
    assert p.scale_mm == pytest.approx(7 / 20 * 80.0)  # 28 mm > 10 mm
    assert p.warmup == 11 and p.obs_dim == 5 * 3 + 1  # the causal age entry
    assert p.step_hi.shape == (3,)
    q = TrackingParams(action_scale_mm=4.0, max_speed_mm_s=None, episode_s=0.5)
    assert q.scale_mm == 4.0 and q.inv_scale == 0.25
    assert q.max_step_mm == math.inf and q.n_steps == 13  # round(0.5 · 26)
    assert np.all(np.isposinf(q.step_hi)) and np.all(np.isneginf(q.step_lo))


def test_an_episode_without_a_step_is_refused() -> None:
    with pytest.raises(
        InvalidArgumentError, match=r"^episode_s: 0\.01 s at 26\.0 Hz gives no step$"
    ):
        TrackingParams(episode_s=0.01)


def test_pick_takes_only_the_constructor_fields() -> None:
    p = TrackingParams.pick({"latency_ms": 200.0, "render_mode": "rgb_array", "dt_s": 5.0})
    assert p.latency_ms == 200.0 and p.dt_s == 1 / 26  # dt_s is derived, not taken


def test_render_mode_check() -> None:
    assert check_render_mode(None, ("human",)) is None
    assert check_render_mode("human", ("human",)) == "human"
    with pytest.raises(
        InvalidArgumentError, match=r"^render_mode: must be one of None, 'human'; got 'rgb'$"
    ):
        check_render_mode("rgb", ("human",))


# -- one step -----------------------------------------------------------------------------------


@pytest.mark.parametrize("n", [1, 20])  # the small- and large-array code paths
def test_transition_moves_to_the_command_within_the_speed_limit(n: int) -> None:
    p = TrackingParams(axes=3, action_scale_mm=10.0, max_speed_mm_s=26.0)  # 0.1 unit/step
    beam = np.zeros((n, 3))
    newest = np.full((n, 3), 0.5)
    action = np.tile([-0.45, -0.6, -0.3], (n, 1))  # command 0.05, -0.1, 0.2
    target = np.full((n, 3), 0.3)
    nxt = np.full((n, 3), 0.25)
    b, gap, err = transition(beam, action, newest, target, nxt, p)
    np.testing.assert_allclose(b, np.tile([0.05, -0.1, 0.1], (n, 1)), atol=1e-15)  # z clipped
    np.testing.assert_allclose(gap, b - 0.25, atol=1e-15)
    np.testing.assert_allclose(err, 0.3 - b, atol=1e-15)


def test_transition_hits_a_reachable_command_exactly() -> None:
    p = TrackingParams()
    newest = np.array([0.123456789])
    b, _, err = transition(np.array([0.1]), np.zeros(1), newest, newest, newest, p)
    assert b[0] == newest[0] and err[0] == 0.0  # no rounding through beam + clip(...)


def test_reward_is_the_capped_euclidean_distance_in_mm() -> None:
    p = TrackingParams(axes=3, action_scale_mm=10.0, max_error_mm=40.0)
    err = np.array([[0.3, 0.4, 0.0], [3.0, 4.0, 0.0], [0.0, 0.0, 0.0]])  # 5 mm, 50 mm, 0
    distance, r = reward(err, p)
    np.testing.assert_allclose(distance, [5.0, 50.0, 0.0])
    np.testing.assert_allclose(r, [-5.0, -40.0, 0.0])


def test_observation_is_the_window_minus_the_newest_then_the_gap() -> None:
    p = TrackingParams(axes=3, history=2)
    window = np.array([[1.0, 2.0, 3.0], [2.0, 2.0, 2.0], [4.0, 1.0, 0.0]], np.float32)
    gap = np.array([0.5, -0.5, 0.25])
    obs = observation(window.copy(), gap, p)
    # rows oldest first, row-major: (1-4, 2-1, 3-0), (2-4, 2-1, 2-0), then the gap
    np.testing.assert_array_equal(obs, [-3, 1, 3, -2, 1, 2, 0.5, -0.5, 0.25])
    assert obs.dtype == np.float32


def test_a_causal_observation_appends_the_age_and_needs_it() -> None:
    p = TrackingParams(history=1, causal=True)
    window = np.array([[[1.0], [3.0]], [[0.0], [0.0]]], np.float32)  # two envs
    obs = observation(window, np.array([[0.5], [1.0]]), p, np.array([3.0, 4.5]))
    np.testing.assert_array_equal(obs, [[-2.0, 0.5, 3.0], [0.0, 1.0, 4.5]])
    with pytest.raises(InvalidArgumentError, match=r"^age_steps: a causal observation needs"):
        observation(window, np.zeros((2, 1)), p)


def test_windows_are_the_history_plus_newest_per_decision() -> None:
    p = TrackingParams(axes=1, history=2)
    m = np.arange(6.0)[:, None]
    w = windows(m, p)
    assert w.shape == (4, 3, 1)
    np.testing.assert_array_equal(w[:, :, 0], [[0, 1, 2], [1, 2, 3], [2, 3, 4], [3, 4, 5]])


def test_measurement_age_is_latency_plus_hold_age() -> None:
    p = TrackingParams(sample_rate_hz=20.0, latency_ms=100.0)  # 2 steps
    np.testing.assert_allclose(measurement_age_steps(np.array([0.0, 0.025]), p), [2.0, 2.5])


def test_prepare_episode_slices() -> None:
    # history 2, latency 1 step at 10 Hz: warm-up 3 samples; 3 decisions
    p = TrackingParams(sample_rate_hz=10.0, latency_ms=100.0, history=2, action_scale_mm=2.0)
    target = np.arange(10.0)[:, None] * 10.0
    measured = np.arange(10.0)[:, None]
    ep = prepare_episode(target, measured, 3, np.full(10, 0.05), p)
    np.testing.assert_array_equal(ep.target_mm[:, 0], [30.0, 40.0, 50.0])  # target[3:6]
    np.testing.assert_array_equal(ep.target_u[:, 0], [15.0, 20.0, 25.0])
    np.testing.assert_array_equal(ep.newest_mm[:, 0], [2.0, 3.0, 4.0, 5.0])  # measured[2:6]
    np.testing.assert_array_equal(ep.newest_u[:, 0], [1.0, 1.5, 2.0, 2.5])
    np.testing.assert_array_equal(ep.no_prediction_mm, [28.0, 37.0, 46.0])
    np.testing.assert_allclose(ep.age_steps, [1.5] * 4)  # 1 step + 0.05 s · 10 Hz
    assert ep.measured_f32.dtype == np.float32 and ep.measured_f32[4, 0] == 2.0
    assert ep.n == 3


def test_episode_metrics_closed_forms() -> None:
    m = episode_metrics_from(np.array([3.0, 4.0, 0.0, 5.0]), np.array([2.0, 2.0, 2.0, 2.0]))
    assert m["rmse_mm"] == pytest.approx(math.sqrt(50 / 4))
    assert m["no_prediction_rmse_mm"] == 2.0
    assert m["relative_rms"] == pytest.approx(math.sqrt(50 / 4) / 2.0)
    assert m["mean_abs_error_mm"] == 3.0 and m["max_abs_error_mm"] == 5.0
    assert m["p95_abs_error_mm"] == pytest.approx(4.85)  # 4 + 0.85 · (5 - 4)
    assert m["steps"] == 4.0
    zero_base = episode_metrics_from(np.array([1.0]), np.array([0.0]))
    assert math.isnan(zero_base["relative_rms"]) and zero_base["rmse_mm"] == 1.0


def test_episode_metrics_before_the_first_step_are_nan() -> None:
    m = episode_metrics_from(np.zeros(0), np.zeros(0))
    assert m["steps"] == 0.0
    keys = ("rmse_mm", "relative_rms", "no_prediction_rmse_mm", "mean_abs_error_mm")
    assert all(math.isnan(m[k]) for k in (*keys, "max_abs_error_mm", "p95_abs_error_mm"))
    assert set(m) == set(episode_metrics_from(np.ones(1), np.ones(1)))


# -- survivors of the mutation run (one test per missed bug) -------------------------------------


@pytest.mark.parametrize("n", [1, 20])  # both code paths clip from below too
def test_transition_clips_a_command_below_the_beam_to_the_lower_bound(n: int) -> None:
    p = TrackingParams(axes=3, action_scale_mm=10.0, max_speed_mm_s=26.0)  # 0.1 unit/step
    beam = np.tile([1.0, -1.0, 0.0], (n, 1))
    newest = np.zeros((n, 3))
    action = np.tile([-2.0, 0.5, -0.05], (n, 1))  # command -2, 0.5, -0.05
    b, gap, err = transition(beam, action, newest, np.zeros((n, 3)), np.full((n, 3), 0.5), p)
    # x: 1 - 0.1 (clipped below), y: -1 + 0.1 (clipped above), z: reached
    np.testing.assert_allclose(b, np.tile([0.9, -0.9, -0.05], (n, 1)), atol=1e-15)
    np.testing.assert_allclose(gap, np.tile([0.4, -1.4, -0.55], (n, 1)), atol=1e-15)
    np.testing.assert_allclose(err, np.tile([-0.9, 0.9, 0.05], (n, 1)), atol=1e-15)


def test_a_causal_observation_of_one_window_without_a_batch_axis() -> None:
    p = TrackingParams(history=2, causal=True)
    window = np.array([[1.0], [2.0], [4.0]], np.float32)  # (history + 1, d): a single env
    obs = observation(window, np.array([-0.5]), p, np.float64(3.25))
    np.testing.assert_array_equal(obs, [-3.0, -2.0, -0.5, 3.25])


def test_relative_rms_with_a_baseline_below_one_mm() -> None:
    # a small but nonzero no-prediction RMS (0.5 mm) is a ratio, not NaN
    m = episode_metrics_from(np.array([0.3, 0.4]), np.array([0.5, 0.5]))
    assert m["no_prediction_rmse_mm"] == 0.5
    assert m["relative_rms"] == pytest.approx(math.sqrt(0.125) / 0.5, rel=1e-15)


def _regular_breathing(period_s: float, amplitude_mm: float) -> BreathingModel:
    """cos² breathing (n = 1) without variability, drift or irregular cycles."""
    return BreathingModel(
        period_s=period_s,
        amplitude_mm=amplitude_mm,
        n=1,
        period_cv=0.0,
        amplitude_cv=0.0,
        drift_mm_per_min=0.0,
        irregular_prob=0.0,
    )


def test_a_synthetic_episode_is_the_given_model_sampled_on_the_env_grid() -> None:
    # z = -b cos²(π t / τ - φ), so c = -2 z / b - 1 = cos(2π t / τ - 2φ): uniformly sampled,
    # c[k - 1] + c[k + 1] = 2 cos(2π dt / τ) c[k] on every sample, warm-up included (a 3 s
    # warm-up: the rhythm must cover it, not only the default 1 s margin)
    p = TrackingParams(sample_rate_hz=10.0, latency_ms=0.0, history=30, noise_mm=0.0, episode_s=2.0)
    model = _regular_breathing(0.7, 6.0)
    for seed in range(3):
        target, measured, n, age = make_episode(p, None, np.random.default_rng(seed), model)
        assert n == 20 and target.shape == (30 + 20 + 1, 1)  # warmup + n_steps + 1 samples
        np.testing.assert_array_equal(measured, target)  # noise 0: the target itself
        np.testing.assert_array_equal(age, np.zeros(51))
        c = -2.0 * target[:, 0] / 6.0 - 1.0
        np.testing.assert_allclose(
            c[:-2] + c[2:], 2.0 * math.cos(2 * math.pi * 0.1 / 0.7) * c[1:-1], atol=1e-9
        )


def test_a_synthetic_episode_has_every_axis_with_its_gain() -> None:
    p = TrackingParams(sample_rate_hz=10.0, axes=3, noise_mm=0.0, episode_s=3.0)
    target, measured, n, _ = make_episode(
        p, None, np.random.default_rng(0), _regular_breathing(0.7, 6.0)
    )
    assert n == 30 and target.shape == (p.warmup + 30 + 1, 3) and measured.shape == target.shape
    # gains 1, 0.35, 0.15 of the 6 mm (SI, AP, LR); θ steps by π/7, so every axis gets within
    # π/14 of its deepest point: cos²(π/14) > 0.95
    for j, gain in enumerate((1.0, 0.35, 0.15)):
        assert -6.0 * gain - 1e-12 <= target[:, j].min() <= -0.95 * 6.0 * gain
        assert target[:, j].max() <= 1e-12


def _episode_trace(name: str, values: np.ndarray, rate_hz: float = 10.0) -> EpisodeTrace:
    tr = Trace(name, np.arange(len(values)) / rate_hz, np.asarray(values, float)[:, None], rate_hz)
    return EpisodeTrace.on_grid(tr)


# history 2, latency 1 step at 10 Hz: warm-up 3 samples; 0.5 s = 5 steps
_SHORT = {"sample_rate_hz": 10.0, "latency_ms": 100.0, "history": 2, "episode_s": 0.5}


def test_make_episode_takes_the_trace_it_is_given() -> None:
    p = TrackingParams(**_SHORT, noise_mm=0.0)
    traces = (
        _episode_trace("a", 100.0 + np.arange(20)),
        _episode_trace("b", 200.0 + np.arange(7)),
        _episode_trace("c", 300.0 + np.arange(9)),
    )
    for seed in range(4):
        target, measured, n, age = make_episode(p, traces, np.random.default_rng(seed), trace=1)
        # 7 samples give 7 - 3 - 1 = 3 steps: the whole trace, from its start
        assert n == 3
        np.testing.assert_array_equal(target[:, 0], 200.0 + np.arange(7))
        np.testing.assert_array_equal(measured, target)
        np.testing.assert_array_equal(age, np.zeros(7))
        target, _, n, _ = make_episode(p, traces, np.random.default_rng(seed), trace=0)
        # a longer trace: the full 5 steps, warmup + 5 + 1 = 9 consecutive samples
        assert n == 5 and target.shape == (9, 1)
        start = target[0, 0] - 100.0
        assert 0 <= start <= 20 - 9
        np.testing.assert_array_equal(target[:, 0], 100.0 + start + np.arange(9))


def test_longest_episode_is_the_longest_trace_minus_the_warmup() -> None:
    p = TrackingParams(**_SHORT)
    assert longest_episode(p, None) == 5  # n_steps
    short = (_episode_trace("a", np.arange(7.0)), _episode_trace("b", np.arange(8.0)))
    assert longest_episode(p, short) == 8 - 3 - 1
    long = (_episode_trace("a", np.arange(7.0)), _episode_trace("b", np.arange(30.0)))
    assert longest_episode(p, long) == 5


def test_check_trace_option() -> None:
    traces = tuple(_episode_trace(k, np.arange(8.0)) for k in "abc")
    assert check_trace_option(None, traces) is None
    assert check_trace_option({}, traces) is None
    assert check_trace_option({}, None) is None
    assert [check_trace_option({"trace": k}, traces) for k in range(3)] == [0, 1, 2]
    with pytest.raises(
        InvalidArgumentError, match=r"^options\['trace'\]: must be at most 2, got 3$"
    ):
        check_trace_option({"trace": 3}, traces)
    with pytest.raises(InvalidArgumentError, match=r"^options\['trace'\]: must be >= 0, got -1$"):
        check_trace_option({"trace": -1}, traces)
    with pytest.raises(
        InvalidArgumentError,
        match=r"^options: 'trace' needs traces to choose from; synthetic_patients=None draws a "
        r"fresh pattern each episode$",
    ):
        check_trace_option({"trace": 0}, None)
    with pytest.raises(
        InvalidArgumentError,
        match=r"^options: unknown reset option\(s\) 'seed'; TrackingEnv takes only 'trace' "
        r"\(the index of a trace in env\.unwrapped\.trace_names\)$",
    ):
        check_trace_option({"seed": 1}, traces)


def test_episode_bytes_closed_form() -> None:
    # history 4, 3 axes, 115 ms at 26 Hz: warm-up 7, observation 15; 10 steps:
    # 4 B · 11 rows · 15 + 64 B · (7 + 10 + 2) samples · 3 axes
    p = TrackingParams(axes=3, history=4)
    assert p.episode_bytes(10) == 4 * 11 * 15 + 64 * 19 * 3 == 4308
    q = TrackingParams()  # warm-up 19, observation 17, 1 axis
    assert q.episode_bytes(1560) == 4 * 1561 * 17 + 64 * 1581 == 207332


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"sample_rate_hz": 0.5}, "sample_rate_hz: must be in [1, 1000] Hz, got 0.5"),
        ({"sample_rate_hz": 1000.5}, "sample_rate_hz: must be in [1, 1000] Hz, got 1000.5"),
        ({"latency_ms": -1.0}, "latency_ms: must be in [0, 2000] ms, got -1.0"),
        ({"latency_ms": 2000.5}, "latency_ms: must be in [0, 2000] ms, got 2000.5"),
        ({"axes": 2}, "axes: must be one of 1, 3; got 2"),
        ({"axes": 1.0}, "axes: expected an integer, got 1.0"),
        ({"history": 0}, "history: must be >= 1, got 0"),
        ({"history": 1001}, "history: must be at most 1000, got 1001"),
        ({"noise_mm": -0.1}, "noise_mm: must be in [0, 100] mm, got -0.1"),
        ({"noise_mm": 100.5}, "noise_mm: must be in [0, 100] mm, got 100.5"),
        ({"max_speed_mm_s": 0.0}, "max_speed_mm_s: must be in (0, 1e+06] mm/s, got 0.0"),
        (
            {"max_speed_mm_s": 1000000.5},
            "max_speed_mm_s: must be in (0, 1e+06] mm/s, got 1000000.5",
        ),
        ({"action_scale_mm": 0.005}, "action_scale_mm: must be in [0.01, 10000] mm, got 0.005"),
        (
            {"action_scale_mm": 10000.5},
            "action_scale_mm: must be in [0.01, 10000] mm, got 10000.5",
        ),
        ({"max_error_mm": 0.0}, "max_error_mm: must be in (0, 1e+06] mm, got 0.0"),
        ({"max_error_mm": 1000000.5}, "max_error_mm: must be in (0, 1e+06] mm, got 1000000.5"),
        ({"episode_s": 0.0}, "episode_s: must be in (0, 86400] s, got 0.0"),
        ({"episode_s": 86400.5}, "episode_s: must be in (0, 86400] s, got 86400.5"),
        ({"causal": 1}, "causal: expected True or False, got 1"),
    ],
)
def test_params_outside_the_documented_limits_are_refused(
    kwargs: dict[str, object], message: str
) -> None:
    with pytest.raises(InvalidArgumentError, match=f"^{re.escape(message)}$"):
        TrackingParams(**kwargs)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "kwargs",
    [
        {"sample_rate_hz": 1.0},
        {"sample_rate_hz": 1000.0},
        {"latency_ms": 0.0},
        {"latency_ms": 2000.0},
        {"history": 1},
        {"history": 1000},
        {"noise_mm": 0.0},
        {"noise_mm": 100.0},
        {"max_speed_mm_s": 1e-6},
        {"max_speed_mm_s": 1e6},
        {"action_scale_mm": 0.01},
        {"action_scale_mm": 1e4},
        {"max_error_mm": 1e-6},
        {"max_error_mm": 1e6},
        {"episode_s": 86400.0},
    ],
)
def test_params_on_the_documented_limits_are_taken(kwargs: dict[str, float]) -> None:
    p = TrackingParams(**kwargs)  # type: ignore[arg-type]
    assert all(getattr(p, k) == v for k, v in kwargs.items())


def test_an_episode_of_exactly_one_step_is_taken() -> None:
    assert TrackingParams(sample_rate_hz=1.0, episode_s=1.0).n_steps == 1
    assert TrackingParams(episode_s=0.025).n_steps == 1  # round(0.65)


def test_causal_is_stored_as_a_python_bool() -> None:
    p = TrackingParams(causal=np.True_)
    assert p.causal is True and p.obs_dim == 17 + 1
    assert TrackingParams(causal=np.False_).causal is False


# -- the traces episodes are cut from --------------------------------------------------------------


def _csv(path: Path, rows: list[tuple[float, ...]]) -> Path:
    path.write_text("".join(",".join(f"{v:g}" for v in row) + "\n" for row in rows))
    return path


def test_a_trace_of_warmup_plus_two_samples_is_long_enough(tmp_path: Path) -> None:
    p = TrackingParams(**_SHORT)  # warm-up 3: one step needs 3 + 2 = 5 grid samples
    ok = _csv(tmp_path / "ok.csv", [(k / 10, (-1.0) ** k) for k in range(5)])
    (ep,) = load_episode_traces(str(ok), p) or ()
    assert ep.n_samples == 5 and longest_episode(p, (ep,)) == 1
    short = _csv(tmp_path / "short.csv", [(k / 10, (-1.0) ** k) for k in range(4)])
    with pytest.raises(
        InvalidArgumentError,
        match=f"^dataset: trace {re.escape(str(short))} lasts 0.30 s, too short for history=2 "
        r"and latency 100\.0 ms$",
    ):
        load_episode_traces(str(short), p)


def test_three_axes_need_three_dimensional_traces(tmp_path: Path) -> None:
    flat = _csv(tmp_path / "flat.csv", [(k / 10, (-1.0) ** k) for k in range(30)])
    with pytest.raises(
        InvalidArgumentError,
        match=f"^axes: 3 needs 3-D traces, but {re.escape(str(flat))} has 1 axis; use axes=1$",
    ):
        load_episode_traces(str(flat), TrackingParams(axes=3))


def test_three_axis_recordings_keep_their_name_source_and_repairs() -> None:
    raw = load_dataset("extmarker")
    traces = load_episode_traces("extmarker", TrackingParams(axes=3)) or ()
    assert len(traces) == 18 and trace_names(traces) == tuple(tr.name for tr in raw)
    for ep, tr in zip(traces, raw, strict=True):
        assert ep.target.source == tr.source and ep.target.repairs == tr.repairs
        assert tr.repairs  # every bundled file has a repair (docs/tracking.md)
        np.testing.assert_allclose(ep.target.position_mm.mean(axis=0), 0.0, atol=0.05)


def test_a_split_of_the_bundled_recordings_takes_its_sessions_only() -> None:
    p = TrackingParams()
    for split, count in (("train", 12), ("test", 6)):
        names = trace_names(load_episode_traces("extmarker", p, split=split))
        assert len(names) == count
        assert all(name[:12] in EXTMARKER_SESSIONS[split] for name in names)


def test_trace_names_of_no_traces() -> None:
    assert trace_names(None) == ()


def _bank_call(monkeypatch: pytest.MonkeyPatch) -> list[tuple[object, ...]]:
    """Record the arguments of _synthetic_bank instead of building a (large) bank."""
    calls: list[tuple[object, ...]] = []
    monkeypatch.setattr(
        tracking_core, "_synthetic_bank", lambda *args: calls.append(args) or ("bank",)
    )
    return calls


def test_the_synthetic_bank_gets_the_breathing_prior_or_model(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    calls = _bank_call(monkeypatch)
    p = TrackingParams()
    model = _regular_breathing(4.0, 10.0)
    assert load_episode_traces("synthetic", p, synthetic_patients_n=1) == ("bank",)
    assert load_episode_traces("synthetic", p, synthetic_patients_n=3, breathing=model)
    load_episode_traces("synthetic", p, synthetic_patients_n=2, breathing="extmarker")
    literature, extmarker = BREATHING_PRIORS["literature"], BREATHING_PRIORS["extmarker"]
    assert calls[0] == (1, 26.0, 1, 600.0, literature, None, None, False)
    assert calls[1][0] == 3 and calls[1][4] is model
    assert calls[2][0] == 2 and calls[2][4] == extmarker


def test_the_synthetic_bank_outlasts_a_long_episode(monkeypatch: pytest.MonkeyPatch) -> None:
    calls = _bank_call(monkeypatch)
    p = TrackingParams(episode_s=700.0)  # 18200 steps + 19 warm-up: longer than 600 s
    load_episode_traces("synthetic", p, synthetic_patients_n=1)
    duration = calls[0][3]
    assert isinstance(duration, float) and 700.0 < duration < 701.0
    # a bank sampled for `duration` has floor(duration · rate) + 1 samples, an episode needs
    # warmup + n_steps + 1 of them
    assert math.floor(duration * 26.0 + 1e-9) + 1 >= 19 + 18200 + 1


def test_the_synthetic_bank_is_refused_above_the_memory_limit(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # 8 B · 120 000 samples (600 s at 200 Hz) · (1 axis + time): 1.92 MB per patient, so the
    # 1 GiB limit lies between 559 and 560 patients
    calls = _bank_call(monkeypatch)
    p = TrackingParams(sample_rate_hz=200.0)
    assert load_episode_traces("synthetic", p, synthetic_patients_n=559) == ("bank",)
    message = (
        "synthetic_patients: a bank of 560 synthetic patients of 600 s at 200 Hz needs 1,025 "
        "MiB of precomputed arrays, more than the limit of 1,024 MiB; lower synthetic_patients, "
        "sample_rate_hz or episode_s"
    )
    with pytest.raises(InvalidArgumentError, match=f"^{re.escape(message)}$"):
        load_episode_traces("synthetic", p, synthetic_patients_n=560)
    # 3 axes: 8 B · 120 000 · 4 = 3.84 MB per patient, the limit between 279 and 280
    p3 = TrackingParams(sample_rate_hz=200.0, axes=3)
    assert load_episode_traces("synthetic", p3, synthetic_patients_n=279) == ("bank",)
    with pytest.raises(InvalidArgumentError, match=r"^synthetic_patients: a bank of 280 "):
        load_episode_traces("synthetic", p3, synthetic_patients_n=280)
    assert len(calls) == 2


@pytest.mark.parametrize(
    ("dataset", "kwargs", "message"),
    [
        ("synthetic", {"synthetic_patients_n": 0}, "synthetic_patients: must be >= 1, got 0"),
        (
            "synthetic",
            {"synthetic_patients_n": 1025},
            "synthetic_patients: must be at most 1024, got 1025",
        ),
        (
            "synthetic",
            {"synthetic_patients_n": 2, "split": "val"},
            "split: must be one of 'train', 'test'; got 'val'",
        ),
        (
            "extmarker",
            {"synthetic_rate_hz": 10.0},
            "synthetic_rate_hz: records the synthetic patient bank, so it needs "
            "dataset='synthetic' and a synthetic_patients count (got dataset 'extmarker', "
            "synthetic_patients=None); pass synthetic_rate_hz=None otherwise",
        ),
        (
            "synthetic",
            {"split": "train"},
            "split: a split needs the synthetic patient bank, but synthetic_patients=None draws "
            "a fresh pattern each episode; give synthetic_patients a count (e.g. 64) or pass "
            "split=None",
        ),
        (
            "extmarker",
            {"breathing": "extmarker"},
            "breathing: shapes synthetic breathing only, but dataset is 'extmarker'; pass "
            "breathing=None with recorded traces, or dataset='synthetic'",
        ),
        (
            "/nonexistent",
            {"split": "train"},
            "split: your traces ('/nonexistent') have no split; pass split=None, or put train "
            "and test traces in separate folders and give each as the dataset",
        ),
        (
            "/nonexistent",
            {},
            "dataset: '/nonexistent' is neither 'synthetic', a bundled dataset (extmarker) nor "
            "an existing trace file or folder",
        ),
        (
            42,
            {},
            "dataset: expected 'synthetic', a bundled dataset (extmarker), or a trace "
            "file/folder path or a list of them; got int 42",
        ),
        (
            [],
            {},
            "dataset: expected 'synthetic', a bundled dataset (extmarker), or a trace "
            "file/folder path or a list of them; got list []",
        ),
        (
            [1],
            {},
            "dataset: expected 'synthetic', a bundled dataset (extmarker), or a trace "
            "file/folder path or a list of them; got list [1]",
        ),
    ],
)
def test_load_episode_traces_refusals(
    dataset: object, kwargs: dict[str, object], message: str
) -> None:
    with pytest.raises(InvalidArgumentError, match=f"^{re.escape(message)}$"):
        load_episode_traces(dataset, TrackingParams(), **kwargs)  # type: ignore[arg-type]


def test_one_synthetic_patient_is_a_bank() -> None:
    p = TrackingParams(episode_s=1.0)
    (ep,) = load_episode_traces("synthetic", p, synthetic_patients_n=1) or ()
    assert ep.target.name == "patient0" and ep.n_samples == 600 * 26 + 1
