"""Online tremor estimators: WFLC, BMFLC and a causal Butterworth low-pass.

All follow the scikit-learn/river estimator style: hyperparameters only in ``__init__``, learned
state in attributes ending in ``_``, :meth:`reset`, an online :meth:`update` (one sample in,
the tremor estimate for that sample out) and a vectorised :meth:`estimate_trace` that gives the
same numbers for a whole trace. The tremor-free signal is ``y - update(y)`` (:meth:`cancel`).

* :class:`WFLC` -- weighted-frequency Fourier linear combiner (Riviere, Rader & Thakor 1998,
  "Adaptive canceling of physiological tremor for improved precision in microsurgery", IEEE
  TBME 45(7)). It adapts a frequency and the Fourier weights of ``n_harmonics`` harmonics by LMS;
  the estimate is *in phase* with the tremor (no filter lag), which is why it beats a low-pass.
* :class:`BMFLC` -- band-limited multiple Fourier linear combiner (Veluvolu, Tan, Ang 2007/2008):
  fixed frequencies spanning the tremor band, weights adapted by LMS; copes with multi-component
  and fast-drifting tremor without a frequency loop.
* :class:`ButterworthLowpass` -- the classical comparison: a causal low-pass keeps the
  voluntary motion and removes tremor, at the price of phase lag.

Both FLCs must not see the (mm-sized, slow) voluntary motion, so the input first goes through a
causal Butterworth band-pass (``prefilter_hz``, order ``prefilter_order``), as in Riviere's
system. The band-pass shifts the phase of the tremor; the weights therefore model the
*band-passed* tremor and are mapped back through the inverse of the band-pass's frequency
response ``H(e^{jw})`` at each modelled frequency, which gives the tremor in the raw signal
with zero lag for a stationary sinusoid. (That correction is hand-written: no library offers an
FLC; the filters themselves are scipy.signal's.)

Notation per axis: reference ``x_k = [sin(r theta_k), cos(r theta_k)]_r``, weights ``w_k``,
prefiltered input ``s_k``, error ``eps_k = s_k - w_k . x_k``;
LMS ``w_{k+1} = w_k + 2 mu eps_k x_k``; WFLC frequency
``omega_{k+1} = omega_k + 2 mu0 eps_k sum_r r (w_r x_{M+r} - w_{M+r} x_r)``, here with the
fundamental's term only (r = 1; the harmonics follow it) and normalised by the running power of
``s``, as in NLMS, so that ``mu0`` does not depend on the tremor's amplitude in mm.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy import signal

from medrob_gym._validation import (
    as_finite_array,
    check_axes,
    check_in_range,
    check_int,
    check_positive,
    check_sample,
)
from medrob_gym.errors import InvalidArgumentError
from medrob_gym.typing import FloatArray

__all__ = ["BMFLC", "WFLC", "ButterworthLowpass", "TremorEstimator"]


def _check_band(band_hz: tuple[float, float], name: str, sample_rate_hz: float) -> None:
    lo, hi = band_hz
    nyq = sample_rate_hz / 2.0
    if not (0 < lo < hi < nyq):
        raise InvalidArgumentError(
            f"{name}: need 0 < low < high < Nyquist ({nyq:g} Hz), got {band_hz!r}"
        )


def _bandpass(band_hz: tuple[float, float], order: int, sample_rate_hz: float) -> FloatArray:
    _check_band(band_hz, "prefilter_hz", sample_rate_hz)
    lo, hi = band_hz
    return np.asarray(
        signal.butter(order, [lo, hi], btype="bandpass", fs=sample_rate_hz, output="sos")
    )


def _sos_response(sos: FloatArray, omega: FloatArray) -> NDArray[np.complex128]:
    """Frequency response of an SOS filter at normalised frequencies ``omega`` (rad/sample).

    ``signal.sosfreqz`` does the same but costs ~50 µs a call; this is a few µs per sample.
    """
    z1 = np.exp(-1j * omega)
    z2 = z1 * z1
    h = np.ones_like(z1)
    for b0, b1, b2, _a0, a1, a2 in sos:
        h = h * (b0 + b1 * z1 + b2 * z2) / (1.0 + a1 * z1 + a2 * z2)
    return h


def _sosfilt_sample(sos: FloatArray, zi: FloatArray, x: FloatArray) -> FloatArray:
    """One sample (d,) through ``sos``, updating the state ``zi`` (n_sections, 2, d) in place.

    The same transposed direct form II as ``scipy.signal.sosfilt`` (so the numbers match its
    block output), hand-written because sosfilt costs ~30 µs per single-sample call.
    """
    for i in range(sos.shape[0]):
        b0, b1, b2, _a0, a1, a2 = sos[i]
        z = zi[i]
        y = b0 * x + z[0]
        z[0] = b1 * x - a1 * y + z[1]
        z[1] = b2 * x - a2 * y
        x = y
    return x


def _steady_state(sos: FloatArray, y0: FloatArray) -> FloatArray:
    """``sos`` state (n_sections, 2, d) of steady state for the constant input ``y0`` (d,):
    starting there gives no start-up transient."""
    return np.asarray(signal.sosfilt_zi(sos)[:, :, None] * y0[None, None, :])


class TremorEstimator:
    """Common interface: ``update(y) -> tremor estimate``; ``cancel(y) = y - update(y)``.

    :meth:`update` checks each sample as the predictors' ``update`` does (a 1-D array of
    finite numbers, as many axes as the first sample since :meth:`reset`) *before* the state
    changes, so a refused sample leaves the estimator as it was; subclasses implement
    :meth:`_update` (the step on a checked sample) and :meth:`reset` (which must call
    :meth:`_reset_axes`).
    """

    sample_rate_hz: float
    #: the number of axes of the signal since :meth:`reset` (None: no sample seen yet)
    n_axes_: int | None = None

    def reset(self) -> None:
        raise NotImplementedError

    def _reset_axes(self) -> None:
        self.n_axes_ = None

    def update(self, y: FloatArray) -> FloatArray:
        """Feed one sample ``y`` (d,) (mm); return the estimated tremor in it (d,) (mm)."""
        return self._update(self._checked(y))

    def _checked(self, y: FloatArray) -> FloatArray:
        """``y`` as a checked float64 sample; the first one since :meth:`reset` sets ``n_axes_``."""
        arr = check_sample(y, "y", self.n_axes_)
        if self.n_axes_ is None:
            self.n_axes_ = arr.shape[0]
        return arr

    def _update(self, y: FloatArray) -> FloatArray:
        """:meth:`update` on a checked sample ``y`` (d,) float64."""
        raise NotImplementedError

    def cancel(self, y: FloatArray) -> FloatArray:
        """Feed one sample; return it with the estimated tremor removed (d,)."""
        arr = self._checked(y)
        return arr - self._update(arr)

    def estimate_trace(self, Y: FloatArray) -> FloatArray:
        """Tremor estimates for a whole trace (T, d), from a fresh state (same numbers as update)."""
        Y = check_axes(as_finite_array(Y, "Y", ndim=2, layout="(samples, axes)"), "Y")
        self.reset()
        self.n_axes_ = Y.shape[1]
        out = np.empty_like(Y)
        for k in range(Y.shape[0]):
            out[k] = self._update(Y[k])  # checked above, as a whole
        return out


class _Prefiltered(TremorEstimator):
    """Band-pass prefilter state (per axis), shared by the FLCs."""

    def __init__(
        self, sample_rate_hz: float, prefilter_hz: tuple[float, float], prefilter_order: int
    ) -> None:
        self.sample_rate_hz = check_positive(sample_rate_hz, "sample_rate_hz")
        self.prefilter_hz = prefilter_hz
        self.prefilter_order = check_int(prefilter_order, "prefilter_order", minimum=1)
        self._sos = _bandpass(prefilter_hz, prefilter_order, self.sample_rate_hz)

    def _prefilter_reset(self) -> None:
        self.zi_: FloatArray | None = None

    def _prefilter(self, y: FloatArray) -> FloatArray:
        if self.zi_ is None:
            self.zi_ = _steady_state(self._sos, y)
        return _sosfilt_sample(self._sos, self.zi_, y)


class WFLC(_Prefiltered):
    """Weighted-frequency Fourier linear combiner (Riviere et al. 1998), one per axis.

    Args:
        sample_rate_hz: sample rate of the input (Hz).
        n_harmonics: harmonics in the model (M).
        mu: LMS step of the Fourier weights (time constant ~ 1/mu samples).
        mu0: step of the (normalised) frequency adaptation.
        f0_hz: initial frequency estimate (Hz).
        f_range_hz: the frequency estimate is clipped to this band (Hz).
        shared_frequency: one frequency for all axes (tremor is one oscillator), its gradient
            summed over axes; otherwise one per axis.
        prefilter_hz, prefilter_order: the Butterworth band-pass that removes voluntary motion.
    """

    def __init__(
        self,
        sample_rate_hz: float = 200.0,
        *,
        n_harmonics: int = 1,
        mu: float = 0.02,
        mu0: float = 2e-4,
        f0_hz: float = 9.0,
        f_range_hz: tuple[float, float] = (6.0, 16.0),
        shared_frequency: bool = True,
        prefilter_hz: tuple[float, float] = (5.0, 30.0),
        prefilter_order: int = 3,
    ) -> None:
        super().__init__(sample_rate_hz, prefilter_hz, prefilter_order)
        self.n_harmonics = check_int(n_harmonics, "n_harmonics", minimum=1)
        self.mu = check_in_range(mu, "mu", 0.0, 1.0, inclusive=False)
        self.mu0 = check_positive(mu0, "mu0", allow_zero=True)
        _check_band(f_range_hz, "f_range_hz", self.sample_rate_hz)
        lo, hi = f_range_hz
        self.f_range_hz = f_range_hz
        self.f0_hz = check_in_range(f0_hz, "f0_hz", lo, hi)
        self.shared_frequency = bool(shared_frequency)
        self._r = np.arange(1, self.n_harmonics + 1, dtype=np.float64)
        self.reset()

    def reset(self) -> None:
        self._reset_axes()
        self._prefilter_reset()
        self.omega_: FloatArray | None = None  # rad/sample, (d,)
        self.theta_: FloatArray | None = None  # reference phase, (d,)
        self.a_: FloatArray | None = None  # sine weights (d, M)
        self.b_: FloatArray | None = None  # cosine weights (d, M)
        self.power_ = np.zeros(0)  # running mean of the prefiltered input's square, (d,)

    @property
    def frequency_hz_(self) -> FloatArray:
        """Current frequency estimate per axis (Hz)."""
        if self.omega_ is None:
            raise RuntimeError("WFLC.frequency_hz_: no sample seen yet")
        return self.omega_ * self.sample_rate_hz / (2 * np.pi)

    def _update(self, y: FloatArray) -> FloatArray:
        d = y.shape[0]
        if self.omega_ is None:
            w0 = 2 * np.pi * self.f0_hz / self.sample_rate_hz
            self.omega_ = np.full(d, w0)
            self.theta_ = np.zeros(d)
            self.a_ = np.zeros((d, self.n_harmonics))
            self.b_ = np.zeros((d, self.n_harmonics))
            self.power_ = np.zeros(d)
        assert self.theta_ is not None and self.a_ is not None and self.b_ is not None
        s = self._prefilter(y)
        # theta_k = theta_{k-1} + omega_k;  x = [sin(r theta), cos(r theta)]
        self.theta_ = (self.theta_ + self.omega_) % (2 * np.pi)
        rt = self.theta_[:, None] * self._r
        sn, cs = np.sin(rt), np.cos(rt)
        # eps = s - w . x
        eps = s - np.sum(self.a_ * sn + self.b_ * cs, axis=1)
        # frequency gradient of the fundamental, a_1 cos(theta) - b_1 sin(theta) (Riviere's sum
        # over r also uses the harmonics; with drifting tremor their terms pull the frequency
        # off -- tested -- so the harmonics only follow the fundamental), normalised by the
        # running power of the prefiltered input (NLMS-style) so that mu0 is independent of the
        # amplitude in mm and the first steps (weights still ~0) stay small
        grad = eps * (self.a_[:, 0] * cs[:, 0] - self.b_[:, 0] * sn[:, 0])
        self.power_ = self.power_ + self.mu * (s * s - self.power_)
        if self.shared_frequency:
            self.omega_ = self.omega_ + 2 * self.mu0 * np.sum(grad) / (np.sum(self.power_) + 1e-18)
        else:
            self.omega_ = self.omega_ + 2 * self.mu0 * grad / (self.power_ + 1e-18)
        lo, hi = self.f_range_hz
        k = 2 * np.pi / self.sample_rate_hz
        self.omega_ = np.clip(self.omega_, k * lo, k * hi)
        # w_{k+1} = w_k + 2 mu eps x
        self.a_ = self.a_ + 2 * self.mu * eps[:, None] * sn
        self.b_ = self.b_ + 2 * self.mu * eps[:, None] * cs
        # tremor in the raw signal: each harmonic's phasor (b - j a) divided by H(r omega)
        h = _sos_response(self._sos, self.omega_[:, None] * self._r)
        z = (self.b_ - 1j * self.a_) / h
        return np.asarray(np.sum((z * np.exp(1j * rt)).real, axis=1))


class BMFLC(_Prefiltered):
    """Band-limited multiple Fourier linear combiner (Veluvolu et al.), one per axis.

    Args:
        sample_rate_hz: sample rate of the input (Hz).
        band_hz: the band the fixed frequencies span (Hz).
        df_hz: spacing of the frequencies (Hz).
        mu: LMS step (stability needs ``mu * n_frequencies < 1``).
        prefilter_hz, prefilter_order: the Butterworth band-pass that removes voluntary motion.
    """

    def __init__(
        self,
        sample_rate_hz: float = 200.0,
        *,
        band_hz: tuple[float, float] = (7.0, 13.0),
        df_hz: float = 0.2,
        mu: float = 0.01,
        prefilter_hz: tuple[float, float] = (5.0, 30.0),
        prefilter_order: int = 3,
    ) -> None:
        super().__init__(sample_rate_hz, prefilter_hz, prefilter_order)
        _check_band(band_hz, "band_hz", self.sample_rate_hz)
        lo, hi = band_hz
        self.band_hz = band_hz
        self.df_hz = check_positive(df_hz, "df_hz")
        self.mu = check_in_range(mu, "mu", 0.0, 1.0, inclusive=False)
        self._freqs_hz = np.arange(lo, hi + 1e-9, self.df_hz)
        if self.mu * self._freqs_hz.size >= 1.0:
            raise InvalidArgumentError(
                f"mu: {mu} * {self._freqs_hz.size} frequencies >= 1 makes the LMS unstable; "
                "lower mu or widen df_hz"
            )
        self._omega = 2 * np.pi * self._freqs_hz / self.sample_rate_hz
        self._inv_h = 1.0 / _sos_response(self._sos, self._omega)  # for amplitude_spectrum_
        self.reset()

    @property
    def frequencies_hz(self) -> FloatArray:
        """The fixed frequencies of the model (Hz)."""
        return self._freqs_hz.copy()

    def reset(self) -> None:
        self._reset_axes()
        self._prefilter_reset()
        self.k_ = 0
        self.a_: FloatArray | None = None  # (d, n_f)
        self.b_: FloatArray | None = None

    def _update(self, y: FloatArray) -> FloatArray:
        if self.a_ is None:
            self.a_ = np.zeros((y.shape[0], self._omega.size))
            self.b_ = np.zeros((y.shape[0], self._omega.size))
        assert self.b_ is not None
        s = self._prefilter(y)
        self.k_ += 1
        # wrap the phase so it stays accurate over long runs
        ph = (self.k_ * self._omega) % (2 * np.pi)
        sn, cs = np.sin(ph), np.cos(ph)
        eps = s - (self.a_ @ sn + self.b_ @ cs)
        self.a_ = self.a_ + 2 * self.mu * eps[:, None] * sn
        self.b_ = self.b_ + 2 * self.mu * eps[:, None] * cs
        # analytic signal of the band-passed estimate, then the inverse band-pass response at
        # its power-weighted mean frequency (per-frequency 1/H would amplify the large,
        # mutually cancelling weights that neighbouring frequencies take on off-grid tremor)
        z = self.b_ - 1j * self.a_
        analytic = (z * np.exp(1j * ph)).sum(axis=1)
        power = (z * z.conj()).real
        total = power.sum(axis=1)
        w_mean = np.where(
            total > 0, (power @ self._omega) / np.where(total > 0, total, 1.0), self._omega.mean()
        )
        return np.asarray((analytic / _sos_response(self._sos, w_mean)).real)

    @property
    def amplitude_spectrum_(self) -> FloatArray:
        """Estimated raw tremor amplitude (mm) per axis and frequency (d, n_f)."""
        if self.a_ is None or self.b_ is None:
            raise RuntimeError("BMFLC.amplitude_spectrum_: no sample seen yet")
        return np.asarray(np.abs((self.b_ - 1j * self.a_) * self._inv_h))


class ButterworthLowpass(TremorEstimator):
    """Causal Butterworth low-pass (scipy.signal); the 'tremor' is what it removes.

    Args:
        sample_rate_hz: sample rate (Hz).
        cutoff_hz: -3 dB frequency (Hz).
        order: filter order.
    """

    def __init__(self, sample_rate_hz: float = 200.0, *, cutoff_hz: float = 4.0, order: int = 2):
        self.sample_rate_hz = check_positive(sample_rate_hz, "sample_rate_hz")
        self.cutoff_hz = check_in_range(
            cutoff_hz, "cutoff_hz", 0.0, self.sample_rate_hz / 2, inclusive=False
        )
        self.order = check_int(order, "order", minimum=1)
        self._sos = signal.butter(order, cutoff_hz, fs=self.sample_rate_hz, output="sos")
        self.reset()

    def reset(self) -> None:
        self._reset_axes()
        self.zi_: FloatArray | None = None

    def _update(self, y: FloatArray) -> FloatArray:
        if self.zi_ is None:
            self.zi_ = _steady_state(self._sos, y)
        # per sample: the hand-written step (sosfilt costs ~30 µs a call), same numbers
        return np.asarray(y - _sosfilt_sample(self._sos, self.zi_, y))

    def estimate_trace(self, Y: FloatArray) -> FloatArray:
        Y = check_axes(as_finite_array(Y, "Y", ndim=2, layout="(samples, axes)"), "Y")
        self.reset()
        if Y.shape[0] == 0:
            return np.empty_like(Y)
        zi = _steady_state(self._sos, Y[0])
        low, self.zi_ = signal.sosfilt(self._sos, Y, axis=0, zi=zi)
        self.n_axes_ = Y.shape[1]  # update() can continue the trace
        return np.asarray(Y - low)
