"""Tremor estimators (WFLC, BMFLC, low-pass) and the master's tremor model."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import signal

from medrob_gym.errors import InvalidArgumentError
from medrob_gym.teleop.master import MasterParams, MasterSimulator, minimum_jerk
from medrob_gym.teleop.tremor import BMFLC, WFLC, ButterworthLowpass, _sos_response

FS = 200.0


def _sine(f_hz: float, amp_mm: float = 0.1, seconds: float = 20.0, phase: float = 0.3):
    t = np.arange(int(seconds * FS)) / FS
    return amp_mm * np.sin(2 * np.pi * f_hz * t + phase)[:, None]


@pytest.mark.parametrize("f0_hz", [7.0, 9.0, 13.0])
def test_wflc_locks_onto_10hz_tremor(f0_hz: float) -> None:
    # a synthetic 10 Hz tremor riding on a slow voluntary motion; start 1-3 Hz away
    t = np.arange(int(20 * FS)) / FS
    voluntary = 5.0 * minimum_jerk(t / 20.0)[:, None]
    y = voluntary + _sine(10.0)
    est = WFLC(FS, f0_hz=f0_hz)
    freqs = []
    for row in y:
        est.update(row)
        freqs.append(float(est.frequency_hz_[0]))
    assert abs(freqs[-1] - 10.0) < 0.5
    # and it stays locked over the last 5 s
    assert np.all(np.abs(np.array(freqs[-int(5 * FS) :]) - 10.0) < 0.5)


def test_wflc_with_harmonics_tracks_the_master_tremor() -> None:
    block = MasterSimulator(MasterParams(), seed=1).generate(int(25 * FS))
    y = block.measured_mm
    res = {}
    for m in (1, 2):
        est = WFLC(FS, n_harmonics=m, mu=0.05, mu0=0.005, prefilter_hz=(5.0, 45.0))
        tr = est.estimate_trace(y)
        res[m] = np.sqrt(np.mean((tr - block.tremor_mm)[int(5 * FS) :] ** 2))
        assert np.abs(est.frequency_hz_ - block.tremor_hz[-1]).max() < 0.5
    # the 2nd harmonic (20 % of the fundamental) is modelled too: smaller residual
    assert res[2] < 0.8 * res[1]
    assert res[2] < 0.15 * np.sqrt(np.mean(block.tremor_mm**2))


def test_wflc_cancels_stationary_tremor_in_phase() -> None:
    y = _sine(10.0)
    tr = WFLC(FS).estimate_trace(y)
    resid = y[-1000:] - tr[-1000:]
    # > 90 % amplitude reduction with no lag (a lagging estimate would leave ~ the signal)
    assert np.sqrt(np.mean(resid**2)) < 0.1 * np.sqrt(np.mean(y[-1000:] ** 2))


@pytest.mark.parametrize("f_hz", [8.0, 10.25, 11.9])
def test_bmflc_cancels_on_and_off_grid_frequencies(f_hz: float) -> None:
    y = _sine(f_hz)
    tr = BMFLC(FS).estimate_trace(y)
    resid = y[-1000:] - tr[-1000:]
    assert np.sqrt(np.mean(resid**2)) < 0.2 * np.sqrt(np.mean(y[-1000:] ** 2))


def test_bmflc_amplitude_spectrum_peaks_at_the_tremor_frequency() -> None:
    est = BMFLC(FS)
    est.estimate_trace(_sine(9.0))
    spec = est.amplitude_spectrum_[0]
    assert est.frequencies_hz[np.argmax(spec)] == pytest.approx(9.0, abs=0.15)


def test_lowpass_keeps_slow_motion_and_removes_tremor() -> None:
    t = np.arange(int(10 * FS)) / FS
    slow = 2.0 * np.sin(2 * np.pi * 0.2 * t)[:, None]
    y = slow + _sine(10.0, seconds=10.0)
    tr = ButterworthLowpass(FS, cutoff_hz=3.0, order=2).estimate_trace(y)
    # the 10 Hz part is (nearly) all in the estimated tremor; |H(10 Hz)| of a 3 Hz 2nd order LP
    _, h = signal.sosfreqz(signal.butter(2, 3.0, fs=FS, output="sos"), worN=[10.0], fs=FS)
    kept = np.abs(h[0])
    b, a = signal.butter(4, [8, 12], btype="bandpass", fs=FS)
    band = signal.filtfilt(b, a, (y - tr)[:, 0])
    assert np.sqrt(np.mean(band[200:-200] ** 2)) == pytest.approx(kept * 0.1 / np.sqrt(2), rel=0.15)


@pytest.mark.parametrize(
    "make",
    [lambda: WFLC(FS), lambda: BMFLC(FS), lambda: ButterworthLowpass(FS)],
    ids=["wflc", "bmflc", "lowpass"],
)
def test_online_update_equals_vectorised_trace(make) -> None:
    rng = np.random.default_rng(0)
    y = np.cumsum(rng.normal(0, 0.01, (500, 2)), axis=0) + _sine(10.0, seconds=2.5)
    est = make()
    online = np.array([est.update(row) for row in y])
    np.testing.assert_allclose(make().estimate_trace(y), online, rtol=0, atol=1e-12)
    # reset forgets everything: the same numbers again
    est.reset()
    np.testing.assert_allclose(np.array([est.update(row) for row in y]), online, atol=1e-12)


def test_sos_response_matches_scipy() -> None:
    sos = signal.butter(3, [5.0, 30.0], btype="bandpass", fs=FS, output="sos")
    f = np.array([6.0, 10.0, 20.0])
    _, h = signal.sosfreqz(sos, worN=f, fs=FS)
    np.testing.assert_allclose(_sos_response(sos, 2 * np.pi * f / FS), h, rtol=1e-10)


def test_bad_hyperparameters_raise() -> None:
    with pytest.raises(InvalidArgumentError, match="mu"):
        BMFLC(FS, mu=0.05, df_hz=0.1)  # 61 frequencies * 0.05 >= 1: unstable
    with pytest.raises(InvalidArgumentError, match="f0_hz"):
        WFLC(FS, f0_hz=20.0)
    with pytest.raises(InvalidArgumentError, match="prefilter_hz"):
        WFLC(FS, prefilter_hz=(5.0, 150.0))


# -- the master's tremor model ----------------------------------------------------------------


@settings(max_examples=10, deadline=None)
@given(tremor_um=st.floats(50.0, 150.0), seed=st.integers(0, 2**31))
def test_master_tremor_rms_band_and_frequency(tremor_um: float, seed: int) -> None:
    sim = MasterSimulator(MasterParams(tremor_um=tremor_um), seed=seed)
    block = sim.generate(int(60 * FS))
    rms_um = 1e3 * np.sqrt(np.mean(np.sum(block.tremor_mm**2, axis=1)))
    assert rms_um == pytest.approx(tremor_um, rel=0.2)
    assert block.tremor_hz.min() >= 8.0 and block.tremor_hz.max() <= 12.0
    # voluntary motion: power below 2 Hz
    f, p = signal.welch(block.intended_mm, fs=FS, nperseg=2048, axis=0)
    assert p[f < 2.0].sum() / p.sum() > 0.99


def test_master_stream_is_seeded_and_continuous() -> None:
    a = MasterSimulator(seed=3).generate(3000)
    sim = MasterSimulator(seed=3)
    parts = [sim.generate(n) for n in (1000, 1, 1999)]
    b = np.concatenate([p.measured_mm for p in parts])
    # the same stream however it is cut into blocks (up to the phase's float round-off)
    np.testing.assert_allclose(a.measured_mm, b, rtol=0, atol=1e-9)
    c = MasterSimulator(seed=4).generate(3000)
    assert not np.allclose(a.measured_mm, c.measured_mm)
    # minimum-jerk reaches stay inside the workspace and have continuous velocity
    assert np.abs(a.intended_mm).max() <= MasterParams().workspace_mm + 1e-9
    v = np.diff(a.intended_mm, axis=0) * FS
    assert np.abs(np.diff(v, axis=0)).max() * FS < 2000.0  # mm/s^2, no jumps in velocity


def test_minimum_jerk_profile() -> None:
    s = minimum_jerk(np.array([0.0, 0.5, 1.0, 2.0]))
    np.testing.assert_allclose(s, [0.0, 0.5, 1.0, 1.0])
