"""The surgeon's hand on the master: voluntary motion + physiological tremor + sensor noise.

Three additive parts, generated block by block (a stream: ``generate(n)`` continues where the
previous call stopped, so an episode can run as long as it likes):

* **voluntary (intended) motion**: minimum-jerk reaches (Flash & Hogan 1985) between uniformly
  random targets in a square (2-D) or cube (3-D) workspace, each followed by a random dwell.
  With reach durations of 1-3 s almost all of its power lies below 2 Hz;
* **physiological tremor**: a quasi-sinusoid whose frequency drifts slowly (an
  Ornstein-Uhlenbeck process around ``tremor_hz`` clipped to ``tremor_band_hz``, time constant
  ``drift_time_s``), with a slowly varying amplitude, an elliptical direction per episode, and
  harmonics (relative amplitudes ``harmonics``). It is scaled so that its expected RMS
  magnitude, ``sqrt(E ||tremor||^2)``, equals ``tremor_um`` (Elble & Koller: 50-150 µm at the
  fingertip of a steady surgeon);
* **sensor noise**: white Gaussian noise of ``noise_um`` RMS per axis (the master's encoders).

Positions are in mm, relative to the centre of the master workspace.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal

from medrob_gym._validation import check_in_range, check_int, check_positive
from medrob_gym.errors import InvalidArgumentError
from medrob_gym.typing import FloatArray

__all__ = ["MasterBlock", "MasterParams", "MasterSimulator", "minimum_jerk"]


#: E[tanh(x)^2] for x ~ N(0, 1) (numerical integration), for the amplitude normalisation
_E_TANH2 = 0.3941


def minimum_jerk(tau: FloatArray | float) -> FloatArray:
    """Normalised minimum-jerk profile s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5, tau clipped to [0, 1]."""
    t = np.clip(np.asarray(tau, dtype=np.float64), 0.0, 1.0)
    return t * t * t * (10.0 + t * (-15.0 + 6.0 * t))


@dataclass(frozen=True)
class MasterParams:
    """Parameters of the simulated master hand (all lengths in mm, times in s)."""

    sample_rate_hz: float = 200.0
    #: 2 (planar) or 3
    dims: int = 2
    #: half-width of the square/cubic master workspace (mm)
    workspace_mm: float = 30.0
    #: range of reach durations (s)
    reach_s: tuple[float, float] = (1.0, 3.0)
    #: range of dwell times after each reach (s)
    dwell_s: tuple[float, float] = (0.2, 1.0)
    #: RMS magnitude of the tremor (µm); 0 switches tremor off
    tremor_um: float = 100.0
    #: mean tremor frequency (Hz)
    tremor_hz: float = 10.0
    #: the tremor frequency never leaves this band (Hz)
    tremor_band_hz: tuple[float, float] = (8.0, 12.0)
    #: standard deviation of the slow frequency drift (Hz)
    drift_hz: float = 0.6
    #: time constant of frequency and amplitude drift (s)
    drift_time_s: float = 2.0
    #: relative amplitude of the slow amplitude modulation (0: constant amplitude)
    amplitude_modulation: float = 0.3
    #: relative amplitudes of the 2nd, 3rd, ... harmonics
    harmonics: tuple[float, ...] = (0.2, 0.05)
    #: white sensor noise, RMS per axis (µm)
    noise_um: float = 5.0

    def __post_init__(self) -> None:
        check_positive(self.sample_rate_hz, "sample_rate_hz")
        if self.dims not in (2, 3):
            raise InvalidArgumentError(f"dims: must be 2 or 3, got {self.dims!r}")
        check_positive(self.workspace_mm, "workspace_mm")
        for name in ("reach_s", "dwell_s", "tremor_band_hz"):
            lo, hi = getattr(self, name)
            if not (0 <= lo <= hi):
                raise InvalidArgumentError(f"{name}: need 0 <= low <= high, got {(lo, hi)!r}")
        if self.reach_s[0] <= 0:
            raise InvalidArgumentError(f"reach_s: durations must be > 0, got {self.reach_s!r}")
        check_positive(self.tremor_um, "tremor_um", allow_zero=True)
        check_in_range(self.tremor_hz, "tremor_hz", *self.tremor_band_hz)
        if self.tremor_band_hz[1] * (len(self.harmonics) + 1) >= self.sample_rate_hz / 2:
            raise InvalidArgumentError(
                f"sample_rate_hz: {self.sample_rate_hz} Hz is too low for tremor harmonics up to "
                f"{self.tremor_band_hz[1] * (len(self.harmonics) + 1)} Hz (the band's top "
                f"{self.tremor_band_hz[1]} Hz times {len(self.harmonics) + 1}); raise it above "
                f"{2 * self.tremor_band_hz[1] * (len(self.harmonics) + 1)} Hz, or pass a "
                "MasterParams with fewer harmonics or a lower tremor_band_hz"
            )
        check_positive(self.drift_hz, "drift_hz", allow_zero=True)
        check_positive(self.drift_time_s, "drift_time_s")
        check_in_range(self.amplitude_modulation, "amplitude_modulation", 0.0, 0.9)
        check_positive(self.noise_um, "noise_um", allow_zero=True)


@dataclass(frozen=True)
class MasterBlock:
    """``n`` consecutive master samples (mm), split into their parts."""

    #: voluntary (intended) position, (n, dims)
    intended_mm: FloatArray
    #: tremor displacement, (n, dims)
    tremor_mm: FloatArray
    #: sensor noise, (n, dims)
    noise_mm: FloatArray
    #: instantaneous tremor frequency (Hz), (n,)
    tremor_hz: FloatArray

    @property
    def measured_mm(self) -> FloatArray:
        """What the master's sensors report: intended + tremor + noise."""
        return self.intended_mm + self.tremor_mm + self.noise_mm


class MasterSimulator:
    """A seeded stream of master samples; see the module docstring for the model.

    >>> sim = MasterSimulator(MasterParams(), seed=0)
    >>> block = sim.generate(400)            # 2 s at 200 Hz
    >>> block.measured_mm.shape
    (400, 2)
    """

    def __init__(self, params: MasterParams | None = None, *, seed: int | None = None) -> None:
        self.params = params if params is not None else MasterParams()
        self.reset(seed)

    def reset(self, seed: int | np.random.Generator | None = None) -> None:
        """Restart the stream at t = 0 (hand at rest at a random point of the workspace)."""
        p = self.params
        root = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        # one generator per random component, so that the stream does not depend on how it is
        # cut into blocks (each component consumes its own numbers in order)
        self.rng_, self._rng_noise, self._rng_freq, self._rng_amp = root.spawn(4)
        rng = self.rng_
        self.n_ = 0  # samples generated so far
        # voluntary motion: the current reach (start, goal, t_start, duration) and its dwell
        self._start = rng.uniform(-p.workspace_mm, p.workspace_mm, p.dims)
        self._goal = self._start.copy()
        self._t0 = 0.0
        self._dur = 1.0
        self._t_end = float(rng.uniform(*p.dwell_s))  # initial dwell
        # tremor: phase, OU states of frequency and log-amplitude, direction per harmonic
        self._phase = float(rng.uniform(0, 2 * np.pi))
        self._f_dev = float(rng.normal(0.0, p.drift_hz)) if p.drift_hz > 0 else 0.0
        self._a_dev = float(rng.normal(0.0, 1.0))
        n_h = 1 + len(p.harmonics)
        # elliptical tremor: a random amplitude and phase per axis and harmonic
        self._axis_amp = rng.uniform(0.5, 1.0, (n_h, p.dims))
        self._axis_phase = rng.uniform(0, 2 * np.pi, (n_h, p.dims))
        weights = np.array((1.0, *p.harmonics))
        # scale so that sqrt(E||tremor||^2) = tremor_um for a constant amplitude:
        # E||x||^2 = sum_h sum_axis (w_h a_h,axis)^2 / 2
        # and E[(1 + m tanh(x))^2] = 1 + m^2 E[tanh^2(x)], x ~ N(0, 1), E[tanh^2(x)] = 0.3941
        power = float(np.sum((weights[:, None] * self._axis_amp) ** 2) / 2.0)
        power *= 1.0 + p.amplitude_modulation**2 * _E_TANH2
        self._amp_scale = (p.tremor_um * 1e-3) / np.sqrt(power) if power > 0 else 0.0
        self._weights = weights

    # ------------------------------------------------------------------ voluntary motion
    def _voluntary(self, t: FloatArray) -> FloatArray:
        """Intended positions at the increasing times ``t`` (s), drawing new reaches as needed."""
        p = self.params
        out = np.empty((t.size, p.dims))
        i = 0
        while i < t.size:
            # samples in the current reach + dwell
            j = i + int(np.searchsorted(t[i:], self._t_end, side="left"))
            if j > i:
                s = minimum_jerk((t[i:j] - self._t0) / self._dur)
                out[i:j] = self._start + s[:, None] * (self._goal - self._start)
            if j >= t.size:
                break
            # next reach starts at the end of the current dwell
            self._start = self._goal.copy()
            self._goal = self.rng_.uniform(-p.workspace_mm, p.workspace_mm, p.dims)
            self._t0 = self._t_end
            self._dur = float(self.rng_.uniform(*p.reach_s))
            self._t_end = self._t0 + self._dur + float(self.rng_.uniform(*p.dwell_s))
            i = j
        return out

    # ------------------------------------------------------------------ tremor
    def _ou(self, x0: float, n: int, sigma: float, rng: np.random.Generator) -> FloatArray:
        """n steps of an exactly discretised OU process with stationary std ``sigma``."""
        a = float(np.exp(-1.0 / (self.params.sample_rate_hz * self.params.drift_time_s)))
        w = rng.normal(0.0, sigma * np.sqrt(1.0 - a * a), n)
        # x[k] = a x[k-1] + w[k]  (IIR filter with the previous state as initial condition)
        x, _ = signal.lfilter([1.0], [1.0, -a], w, zi=[a * x0])
        return np.asarray(x)

    def generate(self, n: int) -> MasterBlock:
        """The next ``n`` samples of the stream."""
        n = check_int(n, "n", minimum=0)
        p = self.params
        t = (self.n_ + np.arange(n)) / p.sample_rate_hz
        intended = self._voluntary(t)
        noise = self._rng_noise.normal(0.0, p.noise_um * 1e-3, (n, p.dims))
        lo, hi = p.tremor_band_hz
        if n and p.drift_hz > 0:
            f_dev = self._ou(self._f_dev, n, p.drift_hz, self._rng_freq)
            self._f_dev = float(f_dev[-1])
        else:
            f_dev = np.zeros(n)
        freq = np.clip(p.tremor_hz + f_dev, lo, hi)
        tremor = np.zeros((n, p.dims))
        if n and p.tremor_um > 0:
            a_dev = self._ou(self._a_dev, n, 1.0, self._rng_amp)
            self._a_dev = float(a_dev[-1])
            # amplitude modulation with mean 1: 1 + m * tanh(x) keeps it positive
            amp = self._amp_scale * (1.0 + p.amplitude_modulation * np.tanh(a_dev))
            phase = self._phase + 2 * np.pi * np.cumsum(freq) / p.sample_rate_hz
            self._phase = float(phase[-1] % (2 * np.pi))
            for h, w in enumerate(self._weights):
                tremor += (w * amp)[:, None] * (
                    self._axis_amp[h] * np.sin((h + 1) * phase[:, None] + self._axis_phase[h])
                )
        self.n_ += n
        return MasterBlock(intended, tremor, noise, freq)
