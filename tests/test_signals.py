"""Synthetic breathing, internal/external pairs, resampling and projections."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from medrob_gym.errors import InvalidArgumentError
from medrob_gym.signals import (
    BreathingModel,
    CorrelationModel,
    Trace,
    internal_external_pair,
    principal_axis,
    project_1d,
    resample,
    synthetic_trace,
)

REGULAR = BreathingModel(period_cv=0.0, amplitude_cv=0.0, drift_mm_per_min=0.0, irregular_prob=0.0)


def test_regular_breathing_is_the_lujan_closed_form() -> None:
    rng = np.random.default_rng(3)
    pattern = REGULAR.pattern(30.0, rng)
    t = np.linspace(0.0, 30.0, 2001)
    z = REGULAR.positions(pattern, t)[:, 0]
    # theta(t) = -pi/2 + pi (t - t0) / tau  =>  z = z0 - b cos^2n(pi t / tau - phi)
    tau, b, n = REGULAR.period_s, REGULAR.amplitude_mm, REGULAR.n
    phi = np.pi * pattern.phase_t_s[0] / tau + np.pi / 2
    expected = REGULAR.baseline_mm - b * np.cos(np.pi * t / tau - phi) ** (2 * n)
    np.testing.assert_allclose(z, expected, atol=1e-9)
    assert z.max() == pytest.approx(0.0, abs=1e-6)  # exhale rest z0
    assert z.min() == pytest.approx(-b, abs=0.05)  # end-inhale z0 - b


def test_same_seed_same_trace_different_seed_differs() -> None:
    a = synthetic_trace(60.0, 26.0, seed=5, noise_mm=0.2, axes=3)
    b = synthetic_trace(60.0, 26.0, seed=5, noise_mm=0.2, axes=3)
    c = synthetic_trace(60.0, 26.0, seed=6, noise_mm=0.2, axes=3)
    np.testing.assert_array_equal(a.position_mm, b.position_mm)
    assert not np.allclose(a.position_mm, c.position_mm)


def test_variability_changes_cycle_lengths() -> None:
    model = dataclasses.replace(REGULAR, period_cv=0.15)
    pattern = model.pattern(300.0, np.random.default_rng(0))
    ends = pattern.phase_t_s[3::3]  # exhale-rest knots: one per cycle
    periods = np.diff(ends)
    cv = periods.std() / periods.mean()
    assert 0.08 < cv < 0.25
    assert periods.mean() == pytest.approx(model.period_s, rel=0.1)


def test_irregular_breaths_appear_with_the_given_probability() -> None:
    model = dataclasses.replace(REGULAR, irregular_prob=1.0)
    pattern = model.pattern(600.0, np.random.default_rng(1))
    n_cycles = pattern.amp_scale.size // 2
    deep = np.sum(pattern.amp_scale[::2] >= 1.5)
    holds = np.sum(np.diff(pattern.phase_t_s[1:].reshape(-1, 3)[:, :2], axis=1) > 1.9)
    coughs = pattern.cough_t_s.size
    assert deep + holds + coughs == n_cycles
    for count in (deep, holds, coughs):
        assert count > n_cycles / 6


def test_breath_hold_keeps_the_position() -> None:
    model = dataclasses.replace(REGULAR, irregular_prob=1.0)
    pattern = model.pattern(300.0, np.random.default_rng(1))
    knots = pattern.phase_t_s[1:].reshape(-1, 3)
    k = int(np.argmax(knots[:, 1] - knots[:, 0] > 1.9))
    t = np.linspace(knots[k, 0], knots[k, 1], 50)
    z = model.positions(pattern, t)[:, 0]
    assert np.ptp(z) < 1e-9


def test_signal_is_continuous_and_slow() -> None:
    model = dataclasses.replace(BreathingModel(), irregular_prob=0.3, amplitude_mm=25.0)
    tr = model.sample(300.0, 100.0, np.random.default_rng(2), axes=3)
    speed = np.abs(np.diff(tr.position_mm, axis=0)).max() * 100.0
    assert speed < 150.0  # mm/s: below the default robot speed limit of 200 mm/s


def test_noise_has_the_requested_std() -> None:
    rng = np.random.default_rng(4)
    clean = REGULAR.sample(200.0, 26.0, np.random.default_rng(4))
    noisy = REGULAR.sample(200.0, 26.0, rng, noise_mm=0.3)
    assert np.std(noisy.position_mm - clean.position_mm) == pytest.approx(0.3, rel=0.1)


def test_three_axes_have_their_gains_and_lags() -> None:
    tr = REGULAR.sample(120.0, 50.0, np.random.default_rng(0), axes=3)
    ptp = np.ptp(tr.position_mm, axis=0)
    np.testing.assert_allclose(ptp / ptp[0], REGULAR.axis_gains, rtol=0.05)
    # the AP axis lags SI by axis_lags_s[1]: cross-correlation peak
    si, ap = (tr.position_mm[:, j] - tr.position_mm[:, j].mean() for j in (0, 1))
    lags = np.arange(-50, 51)
    cc = [np.dot(si[50:-50], np.roll(ap, -k)[50:-50]) for k in lags]
    assert lags[int(np.argmax(cc))] / 50.0 == pytest.approx(REGULAR.axis_lags_s[1], abs=0.03)


def test_draw_stays_in_the_literature_ranges() -> None:
    rng = np.random.default_rng(0)
    models = [BreathingModel.draw(rng) for _ in range(200)]
    assert all(3.0 <= m.period_s <= 6.0 for m in models)
    assert all(5.0 <= m.amplitude_mm <= 25.0 for m in models)


def test_invalid_model_parameters_raise() -> None:
    with pytest.raises(InvalidArgumentError, match="period_s"):
        BreathingModel(period_s=-1.0)
    with pytest.raises(InvalidArgumentError, match="axes"):
        synthetic_trace(axes=2)


def test_pair_phase_shift_is_recovered() -> None:
    cm = CorrelationModel(phase_shift_s=0.4, hysteresis_mm=0.0, gain_drift_per_min=0.0)
    internal, external = internal_external_pair(
        120.0, 50.0, seed=1, breathing=REGULAR, correlation=cm
    )
    y = -(internal.position_mm[:, 0] - internal.position_mm[:, 0].mean())
    s = external.position_mm[:, 0] - external.position_mm[:, 0].mean()
    lags = np.arange(0, 60)
    cc = [np.dot(y[60:-60], np.roll(s, k)[60:-60]) for k in lags]
    assert lags[int(np.argmax(cc))] / 50.0 == pytest.approx(0.4, abs=0.03)


def test_pair_hysteresis_separates_inhale_and_exhale() -> None:
    def loop_gap(h: float) -> float:
        cm = CorrelationModel(phase_shift_s=0.0, hysteresis_mm=h, gain_drift_per_min=0.0)
        cm = dataclasses.replace(cm, offset_drift_mm_per_min=0.0)
        internal, external = internal_external_pair(
            40.0, 50.0, seed=2, breathing=REGULAR, correlation=cm
        )
        y, s = internal.position_mm[:, 0], external.position_mm[:, 0]
        inhale = np.gradient(y) < 0  # the internal target moves to -b on inhale
        mid = np.abs(y + REGULAR.amplitude_mm / 2) < 1.0
        return float(abs(s[mid & inhale].mean() - s[mid & ~inhale].mean()))

    assert loop_gap(0.0) < 0.05
    assert loop_gap(2.0) > 1.0


@pytest.mark.parametrize("h", [1.0, 2.0])
def test_pair_hysteresis_sign_and_size(h: float) -> None:
    # bugs caught: the loop's direction (a sign of slope or of the hysteresis term) and its
    # size (a factor 2 or the normalisation of slope): the surrogate minus its hysteresis-free
    # value is hysteresis_mm * slope, +h at the fastest exhale (y rising: the target moves to
    # -b on inhale) and -h at the fastest inhale
    cm = CorrelationModel(
        phase_shift_s=0.0, hysteresis_mm=h, gain_drift_per_min=0.0, offset_drift_mm_per_min=0.0
    )
    internal, external = internal_external_pair(
        40.0, 50.0, seed=2, breathing=REGULAR, correlation=cm
    )
    y, s = internal.position_mm[:, 0], external.position_mm[:, 0]
    extra = s - cm.external_gain * (REGULAR.baseline_mm - y) / REGULAR.axis_gains[0]
    exhale = np.gradient(y) > 0
    fast = np.abs(np.gradient(y)) > 0.5 * np.abs(np.gradient(y)).max()
    assert np.all(extra[fast & exhale] > 0) and np.all(extra[fast & ~exhale] < 0)
    assert extra.max() == pytest.approx(h, rel=1e-3) and extra.min() == pytest.approx(-h, rel=1e-3)


def test_pair_relation_drifts() -> None:
    cm = CorrelationModel(gain_drift_per_min=0.2, hysteresis_mm=0.0, phase_shift_s=0.0)
    internal, external = internal_external_pair(
        600.0, 10.0, seed=0, breathing=REGULAR, correlation=cm
    )
    y, s = internal.position_mm[:, 0], external.position_mm[:, 0]
    first, last = slice(0, 600), slice(-600, None)
    gain_first = np.polyfit(y[first], s[first], 1)[0]
    gain_last = np.polyfit(y[last], s[last], 1)[0]
    assert abs(gain_last) > 1.5 * abs(gain_first)


@pytest.mark.parametrize(("gain_drift", "offset_drift"), [(0.2, 2.0), (-0.05, -0.5), (0.0, 0.0)])
def test_pair_relation_is_the_documented_drifting_gain_and_offset(
    gain_drift: float, offset_drift: float
) -> None:
    # bugs caught: the drifts' per-minute scale (t/30 or t/6 for t/60), a sign, the offset drift
    # dropped or applied to the target; without hysteresis and phase shift the surrogate is
    # exactly s(t) = g0 (1 + gain_drift t/60) (baseline - y(t)) / axis_gain + offset_drift t/60
    cm = CorrelationModel(
        gain_drift_per_min=gain_drift,
        offset_drift_mm_per_min=offset_drift,
        hysteresis_mm=0.0,
        phase_shift_s=0.0,
    )
    internal, external = internal_external_pair(
        600.0, 10.0, seed=0, breathing=REGULAR, correlation=cm
    )
    t, y, s = internal.t_s, internal.position_mm[:, 0], external.position_mm[:, 0]
    assert REGULAR.axis_lags_s[0] == 0.0 and REGULAR.drift_mm_per_min == 0.0
    gain = cm.external_gain * (1.0 + gain_drift * t / 60.0)
    expected = gain * (REGULAR.baseline_mm - y) / REGULAR.axis_gains[0] + offset_drift * t / 60.0
    np.testing.assert_allclose(s, expected, rtol=0, atol=1e-12)


def _trace(t: np.ndarray, p: np.ndarray) -> Trace:
    return Trace("t", t, p, 1.0 / float(np.median(np.diff(t))), "test")


@settings(max_examples=30, deadline=None)
@given(
    rate=st.floats(1.0, 100.0),
    slope=st.floats(-50.0, 50.0),
    jitter=st.floats(0.0, 0.4),
)
def test_resample_linear_is_exact_on_lines(rate: float, slope: float, jitter: float) -> None:
    rng = np.random.default_rng(0)
    t = np.cumsum(0.1 * (1.0 + jitter * rng.uniform(-1, 1, 80)))
    tr = _trace(t, (2.0 + slope * t)[:, None])
    r = resample(tr, rate)
    assert r.is_uniform and r.sample_rate_hz == rate
    assert r.t_s[0] == t[0] and r.t_s[-1] <= t[-1] + 1e-12
    np.testing.assert_allclose(r.position_mm[:, 0], 2.0 + slope * r.t_s, atol=1e-9)


def test_resample_cubic_follows_a_sine() -> None:
    t = np.cumsum(np.full(200, 0.1))
    tr = _trace(t, np.sin(t)[:, None])
    r = resample(tr, 26.0, method="cubic")
    np.testing.assert_allclose(r.position_mm[:, 0], np.sin(r.t_s), atol=1e-4)


def test_principal_axis_and_projection() -> None:
    t = np.arange(500) * 0.1
    direction = np.array([0.6, 0.0, 0.8])
    p = np.outer(5 * np.sin(t), direction) + 0.01 * np.random.default_rng(0).normal(size=(500, 3))
    tr = _trace(t, p + np.array([-490.0, 4.0, 64.0]))
    np.testing.assert_allclose(principal_axis(tr), direction, atol=1e-3)
    one = project_1d(tr)
    assert one.n_axes == 1
    np.testing.assert_allclose(
        one.position_mm[:, 0], 5 * np.sin(t) - 5 * np.sin(t).mean(), atol=0.05
    )


def test_trace_validates_its_arrays() -> None:
    with pytest.raises(InvalidArgumentError, match="increasing"):
        Trace("x", np.array([0.0, 1.0, 1.0]), np.zeros((3, 1)), 1.0)
    with pytest.raises(InvalidArgumentError, match="samples"):
        Trace("x", np.array([0.0, 1.0]), np.zeros((3, 1)), 1.0)
    tr = Trace("x", np.array([0.0, 1.0]), np.zeros(2), 1.0)
    assert tr.position_mm.shape == (2, 1)
    with pytest.raises(ValueError):
        tr.position_mm[0, 0] = 1.0  # read-only


# --- signals.pairs: CorrelationModel.draw, argument checks, grid, axes, phase shift ------------


def _plain(shift: float) -> CorrelationModel:
    """No hysteresis, no drift: the surrogate is exactly -external_gain * (SI target) at t + shift."""
    return CorrelationModel(
        phase_shift_s=shift, hysteresis_mm=0.0, gain_drift_per_min=0.0, offset_drift_mm_per_min=0.0
    )


def test_correlation_draw_is_the_documented_transform_of_its_random_numbers() -> None:
    # bugs caught: a wrong scale or offset of a range (0.5 u, 2 u, 0.3 + 0.5 u, 0.05 z, 0.5 z),
    # a swapped or repeated random number, a draw of more numbers than documented, a field
    # not passed (left at its class default)
    for seed in (0, 1, 2):
        ref = np.random.default_rng(seed)
        u0, u1, u2 = ref.random(3).tolist()
        z0, z1 = ref.standard_normal(2).tolist()
        after = ref.random()  # the stream after one draw: 3 uniforms and 2 normals taken
        rng = np.random.default_rng(seed)
        cm = CorrelationModel.draw(rng)
        assert cm.phase_shift_s == 0.5 * u0
        assert cm.hysteresis_mm == 2.0 * u1
        assert cm.external_gain == 0.3 + 0.5 * u2
        assert cm.gain_drift_per_min == 0.05 * z0
        assert cm.offset_drift_mm_per_min == 0.5 * z1
        assert cm.external_axis_gains == (1.0, 0.3, 0.1)
        assert rng.random() == after


def test_correlation_draw_follows_the_documented_distributions() -> None:
    # bugs caught: a range off (shift U(0, 0.5) s, hysteresis U(0, 2) mm, gain U(0.3, 0.8)) or
    # a std off (gain drift N(0, 0.05)/min, offset drift N(0, 0.5) mm/min), seen on 4000 draws
    rng = np.random.default_rng(11)
    models = [CorrelationModel.draw(rng) for _ in range(4000)]
    for field, low, high in (
        ("phase_shift_s", 0.0, 0.5),
        ("hysteresis_mm", 0.0, 2.0),
        ("external_gain", 0.3, 0.8),
    ):
        x = np.array([getattr(m, field) for m in models])
        assert low <= x.min() < low + 0.01 * (high - low), field
        assert high - 0.01 * (high - low) < x.max() < high, field
        assert x.mean() == pytest.approx((low + high) / 2, abs=0.02 * (high - low)), field
    for field, std in (("gain_drift_per_min", 0.05), ("offset_drift_mm_per_min", 0.5)):
        x = np.array([getattr(m, field) for m in models])
        assert x.mean() == pytest.approx(0.0, abs=0.1 * std), field
        assert x.std() == pytest.approx(std, rel=0.05), field


def test_correlation_model_checks_name_the_argument() -> None:
    # bugs caught: a check reporting the wrong (or no) argument name; zero hysteresis refused
    with pytest.raises(InvalidArgumentError, match=r"^hysteresis_mm: must be finite and >= 0, "):
        CorrelationModel(hysteresis_mm=-0.1)
    with pytest.raises(InvalidArgumentError, match=r"^external_gain: must be finite and > 0, "):
        CorrelationModel(external_gain=0.0)
    assert CorrelationModel(hysteresis_mm=0.0).hysteresis_mm == 0.0


def test_pair_argument_checks_name_the_argument() -> None:
    # bugs caught: a check reporting the wrong (or no) argument name, an axes check missing
    with pytest.raises(InvalidArgumentError, match=r"^duration_s: must be finite and > 0, got 0"):
        internal_external_pair(0.0, 10.0)
    with pytest.raises(InvalidArgumentError, match=r"^sample_rate_hz: must be finite and > 0, "):
        internal_external_pair(10.0, -1.0)
    with pytest.raises(InvalidArgumentError, match=r"must be one of 1, 3; got 2$"):
        internal_external_pair(10.0, 10.0, seed=0, internal_axes=2)
    with pytest.raises(InvalidArgumentError, match=r"must be one of 1, 3; got 2$"):
        internal_external_pair(10.0, 10.0, seed=0, external_axes=2)
    bm, cm = BreathingModel(), CorrelationModel()
    pattern, t = bm.pattern(5.0, np.random.default_rng(0)), np.arange(51) / 10.0
    with pytest.raises(InvalidArgumentError, match=r"^axes: must be one of 1, 3; got 2$"):
        cm.surrogate(bm, pattern, t, axes=2)
    assert cm.surrogate(bm, pattern, t).shape == (51, 1)  # the default: one axis


def test_pair_defaults_and_trace_metadata() -> None:
    # bugs caught: a default duration (60 s) or rate (26 Hz) off, the traces' names or source
    # wrong, the rate not passed on
    internal, external = internal_external_pair(seed=0)
    for tr, name in ((internal, "internal"), (external, "external")):
        assert tr.name == name and tr.source == "synthetic"
        assert tr.sample_rate_hz == 26.0 and tr.position_mm.shape == (1561, 1)
        assert tr.t_s[0] == 0.0 and tr.t_s[-1] == pytest.approx(60.0, abs=1e-12)
        np.testing.assert_allclose(np.diff(tr.t_s), 1.0 / 26.0, rtol=1e-9)


@pytest.mark.parametrize(
    ("duration", "rate", "n"), [(0.29, 100.0, 30), (10.0, 3.0, 31), (2.5, 2.0, 6), (1.1, 2.0, 3)]
)
def test_pair_grid_holds_every_sample_up_to_the_duration(
    duration: float, rate: float, n: int
) -> None:
    # bugs caught: a sample too many or too few (`+ 2`, `- 1`, the 1e-9 tolerance dropped or
    # made 1: 0.29 s * 100 Hz is 28.999999999999996 in floats, 30 samples from 0 to 0.29 s)
    internal, external = internal_external_pair(duration, rate, seed=0)
    np.testing.assert_array_equal(internal.t_s, np.arange(n) / rate)
    np.testing.assert_array_equal(external.t_s, internal.t_s)
    assert internal.t_s[-1] <= duration + 1e-9 < internal.t_s[-1] + 1.0 / rate


def test_pair_is_seeded_and_its_internal_target_is_the_seeds_synthetic_trace() -> None:
    # bugs caught: the seed ignored, the pattern's margin or rng changed (without a phase shift
    # the internal target is exactly synthetic_trace with the same seed and model: one pattern)
    cm = CorrelationModel(phase_shift_s=0.0)
    a, sa = internal_external_pair(30.0, 10.0, seed=7, breathing=REGULAR, correlation=cm)
    b, sb = internal_external_pair(30.0, 10.0, seed=7, breathing=REGULAR, correlation=cm)
    c, _ = internal_external_pair(30.0, 10.0, seed=8, breathing=REGULAR, correlation=cm)
    np.testing.assert_array_equal(a.position_mm, b.position_mm)
    np.testing.assert_array_equal(sa.position_mm, sb.position_mm)
    assert not np.allclose(a.position_mm, c.position_mm)
    ref = synthetic_trace(30.0, 10.0, seed=7, model=REGULAR)
    np.testing.assert_array_equal(a.position_mm, ref.position_mm)
    # the margin grows with |shift|: a lead and a lag of the same size give the same target
    lead, _ = internal_external_pair(
        30.0, 10.0, seed=7, breathing=REGULAR, correlation=CorrelationModel(phase_shift_s=-0.4)
    )
    lag, _ = internal_external_pair(
        30.0, 10.0, seed=7, breathing=REGULAR, correlation=CorrelationModel(phase_shift_s=0.4)
    )
    np.testing.assert_array_equal(lead.position_mm, lag.position_mm)


@pytest.mark.parametrize("shift", [0.4, -0.4, 3.9, -3.9])
def test_pair_surrogate_is_the_target_shifted_by_phase_shift_s(shift: float) -> None:
    # bugs caught: the sign of the shift (the surrogate must be ahead by phase_shift_s: s(t) =
    # -g y(t + shift)), and a pattern too short for the shift (margin not growing with |shift|:
    # the surrogate then freezes at exhale rest near an end). REGULAR breathing is periodic
    # (4 s = 200 samples at 50 Hz), so y(t + shift) is known on the whole grid; seed 3's pattern
    # would not cover +-3.9 s with the default 1 s margin at either end
    rate, period = 50.0, 200
    cm = _plain(shift)
    internal, external = internal_external_pair(
        20.0, rate, seed=3, breathing=REGULAR, correlation=cm
    )
    y, s = internal.position_mm[:, 0], external.position_mm[:, 0]
    n, k = y.size, round(shift * rate)
    idx = np.arange(n) + k
    idx = np.where(idx >= n, idx - period * ((idx - n) // period + 1), idx)
    idx = np.where(idx < 0, idx + period * ((-idx - 1) // period + 1), idx)
    assert np.ptp(y) > 9.0  # the target breathes over the whole trace
    np.testing.assert_allclose(s, -cm.external_gain * y[idx], rtol=0, atol=1e-9)


def test_pair_three_axes_have_the_documented_gains_and_lags() -> None:
    # bugs caught: internal_axes / external_axes ignored or swapped, the surrogate's axis gains
    # (AP, SI, LR) = (1, 0.3, 0.1) divided instead of multiplied, the target's gains (SI, AP,
    # LR) = (1, 0.35, 0.15) or lags (0, +0.25, -0.15 s: 25 and -15 samples at 100 Hz) off
    def pair(internal_axes: int, external_axes: int) -> tuple[Trace, Trace]:
        return internal_external_pair(
            12.0,
            100.0,
            seed=4,
            breathing=REGULAR,
            correlation=_plain(0.2),
            internal_axes=internal_axes,
            external_axes=external_axes,
        )

    (i1, e1), (i3, e1b), (i1b, e3) = pair(1, 1), pair(3, 1), pair(1, 3)
    assert [tr.position_mm.shape[1] for tr in (i1, e1, i3, e1b, i1b, e3)] == [1, 1, 3, 1, 1, 3]
    assert {tr.position_mm.shape[0] for tr in (i1, e1, i3, e1b, i1b, e3)} == {1201}
    np.testing.assert_array_equal(i3.position_mm[:, 0], i1.position_mm[:, 0])
    np.testing.assert_array_equal(e1b.position_mm, e1.position_mm)
    np.testing.assert_array_equal(i1b.position_mm, i1.position_mm)
    si = i1.position_mm[:, 0]
    np.testing.assert_allclose(i3.position_mm[25:, 1], 0.35 * si[:-25], rtol=0, atol=1e-9)
    np.testing.assert_allclose(i3.position_mm[:-15, 2], 0.15 * si[15:], rtol=0, atol=1e-9)
    for j, gain in enumerate((1.0, 0.3, 0.1)):
        np.testing.assert_allclose(e3.position_mm[:, j], gain * e1.position_mm[:, 0], atol=1e-12)


def test_external_axis_gains_and_axis_counts_are_checked_by_name() -> None:
    # bugs caught: external_axis_gains=(1.0,) gave a (n, 1) surrogate for external_axes=3 (the
    # documented shape is (n, axes)), a NaN gain failed later blaming position_mm, a list made
    # the model unhashable; internal_axes=2 and external_axes=2 both said "axes: ..."
    with pytest.raises(InvalidArgumentError, match=r"^external_axis_gains: "):
        CorrelationModel(external_axis_gains=(1.0,))  # type: ignore[arg-type]
    with pytest.raises(InvalidArgumentError, match=r"^external_axis_gains: "):
        CorrelationModel(external_axis_gains=(1.0, float("nan"), 0.1))
    cm = CorrelationModel(external_axis_gains=[1.0, 0.5, 0.2])  # type: ignore[arg-type]
    assert cm.external_axis_gains == (1.0, 0.5, 0.2) and hash(cm) == hash(cm)
    for name in ("internal_axes", "external_axes"):
        with pytest.raises(InvalidArgumentError, match=rf"^{name}: must be one of 1, 3; got 2"):
            internal_external_pair(5.0, 10.0, seed=0, **{name: 2})  # type: ignore[arg-type]
