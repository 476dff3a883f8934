"""Synthetic respiratory motion: the Lujan model with the irregularities of real breathing.

The Lujan model (Lujan et al. 1999) gives the superior-inferior (SI) position of a target as

    z(t) = z0 - b * cos^(2n)(pi * t / tau - phi)

with the exhale rest position ``z0``, the peak-to-peak amplitude ``b`` (mm), the period
``tau`` (s) and the shape exponent ``n`` (flat exhale plateau for larger ``n``; Lujan fitted
``n = 3``, Seppenwoolde et al. 2002 found 1 to 3). Real breathing is not periodic, so
:class:`BreathingModel` draws every cycle's period and amplitude with a coefficient of
variation (~15 %, George et al. 2005; Murphy & Dieterich 2006), adds a slow baseline drift
(~1 mm/min, Seppenwoolde 2002), occasional irregular breaths (a deep breath, a breath hold at
end-inhale, a cough) and optional Gaussian measurement noise (0.1-0.3 mm for optical
trackers). Literature ranges used by :meth:`BreathingModel.draw`: period 3-6 s, SI amplitude
5-25 mm.

Cycles are joined at the exhale rest (``cos^(2n) = 0``) and the amplitude is interpolated
between end-inhale points, so the signal stays continuous. In 3-D the anterior-posterior (AP)
and left-right (LR) axes follow the same breathing with their own gains and time lags
(Seppenwoolde 2002: AP ~1/3 and LR ~1/6 of the SI excursion; lags of a few hundred ms give
the hysteresis loops seen in tumour trajectories). Axis order: SI, AP, LR.

Everything is seeded (``numpy.random.Generator``); the same seed gives the same trace.

References: A. E. Lujan et al., Med. Phys. 26 (1999) 715-720; Y. Seppenwoolde et al.,
Int. J. Radiat. Oncol. Biol. Phys. 53 (2002) 822-834; R. George et al., Med. Phys. 32 (2005)
2850-2861; M. J. Murphy, S. Dieterich, Phys. Med. Biol. 51 (2006) 5903-5914.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from medrob_gym._validation import (
    as_finite_array,
    check_choice,
    check_in_range,
    check_int,
    check_positive,
)
from medrob_gym.errors import InvalidArgumentError
from medrob_gym.signals.trace import Trace
from medrob_gym.typing import FloatArray

__all__ = [
    "BREATHING_PRIORS",
    "BreathingModel",
    "BreathingPattern",
    "BreathingPrior",
    "resolve_breathing",
    "synthetic_trace",
]

_HALF_PI = 0.5 * np.pi


@dataclass(frozen=True, eq=False)
class BreathingPattern:
    """One realisation of the breathing rhythm (cycle timing, amplitudes, coughs, drift).

    ``phase_t_s`` / ``phase_rad``: knots of the breathing phase theta(t) (piecewise linear;
    exhale rest at theta = -pi/2 + k*pi, end-inhale at theta = k*pi, a breath hold is a flat
    piece). ``amp_t_s`` / ``amp_scale``: relative amplitude of each cycle (linearly
    interpolated; two knots per cycle, at end-inhale and at the end of a breath hold).
    ``cough_t_s`` / ``cough_scale``: centre and relative size of coughs.
    """

    n: int
    phase_t_s: NDArray[Any]
    phase_rad: FloatArray
    amp_t_s: NDArray[Any]
    amp_scale: FloatArray
    cough_t_s: NDArray[Any]
    cough_scale: FloatArray
    cough_width_s: float
    drift_mm_per_s: float

    def phase(self, t_s: NDArray[Any]) -> FloatArray:
        """theta(t) in rad (any shape)."""
        return np.interp(t_s, self.phase_t_s, self.phase_rad)

    def shape(self, t_s: NDArray[Any]) -> FloatArray:
        """Relative inhale depth a(t) * cos^(2n)(theta(t)) plus coughs (0 at exhale rest)."""
        c = np.cos(self.phase(t_s))
        c *= c
        s = c.copy()
        for _ in range(self.n - 1):  # cos^(2n) by multiplication: much faster than float pow
            s *= c
        s *= np.interp(t_s, self.amp_t_s, self.amp_scale)
        # coughs are rare (a few per 10 min): add each where it is not negligible (±5 widths)
        for tc, sc in zip(self.cough_t_s.tolist(), self.cough_scale.tolist(), strict=True):
            near = np.abs(t_s - tc) < 5.0 * self.cough_width_s
            d = (t_s[near] - tc) / self.cough_width_s
            s[near] += sc * np.exp(-0.5 * d * d)
        return s

    def slope(self, t_s: NDArray[Any]) -> FloatArray:
        """-d shape / d theta normalised to [-1, 1] (for hysteresis): > 0 while exhaling (the
        shape falling), < 0 while inhaling; ±1 (times the depth a(t)) at the fastest breath."""
        th = self.phase(t_s)
        c, s = np.cos(th), np.sin(th)
        m = self.n
        raw = -2 * m * c ** (2 * m - 1) * s
        # max of |2m cos^(2m-1) sin| is at tan^2 = 1/(2m-1)
        c2 = (2 * m - 1) / (2 * m)
        peak = 2 * m * c2 ** ((2 * m - 1) / 2) * np.sqrt(1 - c2)
        return -raw / peak * np.interp(t_s, self.amp_t_s, self.amp_scale)


@dataclass(frozen=True)
class BreathingModel:
    """Parameters of the synthetic breathing generator (see the module docstring).

    Attributes:
        period_s: mean breathing period (s).
        amplitude_mm: mean SI peak-to-peak amplitude ``b`` (mm).
        n: Lujan shape exponent (``cos^(2n)``).
        baseline_mm: exhale rest position ``z0`` (mm).
        period_cv: cycle-to-cycle coefficient of variation of the period.
        amplitude_cv: cycle-to-cycle coefficient of variation of the amplitude.
        drift_mm_per_min: standard deviation of the linear baseline drift rate (mm/min).
        irregular_prob: probability that a cycle is irregular (deep breath, breath hold or
            cough, equally likely).
        axis_gains: amplitude of the SI, AP, LR axes relative to ``amplitude_mm``.
        axis_lags_s: time lag of each axis (s) relative to the SI breathing.
    """

    period_s: float = 4.0
    amplitude_mm: float = 10.0
    n: int = 3
    baseline_mm: float = 0.0
    period_cv: float = 0.15
    amplitude_cv: float = 0.15
    drift_mm_per_min: float = 1.0
    irregular_prob: float = 0.05
    axis_gains: tuple[float, float, float] = (1.0, 0.35, 0.15)
    axis_lags_s: tuple[float, float, float] = (0.0, 0.25, -0.15)

    def __post_init__(self) -> None:
        check_positive(self.period_s, "period_s")
        check_positive(self.amplitude_mm, "amplitude_mm", allow_zero=True)
        check_int(self.n, "n", minimum=1)
        check_in_range(self.period_cv, "period_cv", 0.0, 0.5)
        check_in_range(self.amplitude_cv, "amplitude_cv", 0.0, 0.5)
        check_positive(self.drift_mm_per_min, "drift_mm_per_min", allow_zero=True)
        check_in_range(self.irregular_prob, "irregular_prob", 0.0, 1.0)
        for name in ("axis_gains", "axis_lags_s"):  # (SI, AP, LR); a tuple keeps it hashable
            values = as_finite_array(getattr(self, name), name, shape=(3,))
            object.__setattr__(self, name, tuple(values.tolist()))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> BreathingModel:
        """A model with period ~ U(3, 6) s and SI amplitude ~ U(5, 25) mm (literature ranges;
        the ``"literature"`` prior of :data:`BREATHING_PRIORS`)."""
        return BREATHING_PRIORS["literature"].draw(rng)

    def pattern(
        self, duration_s: float, rng: np.random.Generator, *, margin_s: float = 1.0
    ) -> BreathingPattern:
        """Draw one breathing rhythm covering ``[-margin_s, duration_s + margin_s]``."""
        t_end = duration_s + margin_s
        # start at a random point of a cycle so that t = 0 is not always exhale rest
        t0 = -margin_s - float(rng.uniform(0.0, 1.0)) * self.period_s
        # The random numbers are drawn in blocks (two generator calls) and the cycles built in
        # a plain loop: ~20 cycles a minute, where small-array NumPy calls would cost more.
        # A block that does not reach t_end is followed by another one.
        block = int(np.ceil((t_end - t0) / (0.7 * self.period_s))) + 4
        p_s, p_cv, a_cv, p_irr = (
            self.period_s,
            self.period_cv,
            self.amplitude_cv,
            self.irregular_prob,
        )
        knot_t, knot_th, amp_t, amp_v, cough_t, cough_v = [t0], [-_HALF_PI], [], [], [], []
        t, k = t0, 0
        while t < t_end:
            z0, z1 = rng.standard_normal((2, block)).tolist()
            u0, u1, u2, u3 = rng.random((4, block)).tolist()
            for j in range(block):
                period = p_s * max(0.3, 1.0 + p_cv * z0[j])
                amp = max(0.1, 1.0 + a_cv * z1[j])
                hold = 0.0
                if u0[j] < p_irr:
                    kind = int(3.0 * u3[j])
                    if kind == 0:  # deep breath: larger and slower
                        amp *= 1.5 + 0.5 * u1[j]
                        period *= 1.3
                    elif kind == 1:  # breath hold at end-inhale
                        hold = 2.0 + 3.0 * u1[j]
                    else:  # cough: a short fast excursion within the cycle
                        cough_t.append(t + (0.2 + 0.6 * u1[j]) * period)
                        cough_v.append(0.3 + 0.2 * u2[j])
                peak = t + 0.5 * period
                th = k * np.pi
                # knots: end-inhale, end of the hold (same time if none), exhale rest; a
                # zero-length hold gives two knots at one time with one phase: harmless
                knot_t += [peak, peak + hold, peak + hold + 0.5 * period]
                knot_th += [th, th, th + _HALF_PI]
                amp_t += [peak, peak + hold]  # the amplitude is held over a breath hold
                amp_v += [amp, amp]
                t = peak + hold + 0.5 * period
                k += 1
                if t >= t_end:
                    break
        return BreathingPattern(
            n=self.n,
            phase_t_s=np.array(knot_t),
            phase_rad=np.array(knot_th),
            amp_t_s=np.array(amp_t),
            amp_scale=np.array(amp_v),
            cough_t_s=np.array(cough_t),
            cough_scale=np.array(cough_v),
            cough_width_s=0.15,
            drift_mm_per_s=float(rng.standard_normal()) * self.drift_mm_per_min / 60.0,
        )

    def positions(self, pattern: BreathingPattern, t_s: NDArray[Any], axes: int = 1) -> FloatArray:
        """Target positions (mm), shape ``(len(t_s), axes)``, of ``pattern`` at ``t_s``."""
        check_choice(axes, "axes", (1, 3))
        gains = np.asarray(self.axis_gains[:axes])
        lags = np.asarray(self.axis_lags_s[:axes])
        tt = t_s[:, None] - lags[None, :]
        return (
            self.baseline_mm
            + pattern.drift_mm_per_s * t_s[:, None]
            - self.amplitude_mm * gains * pattern.shape(tt)
        )

    def sample(
        self,
        duration_s: float,
        sample_rate_hz: float,
        rng: np.random.Generator,
        *,
        axes: int = 1,
        noise_mm: float = 0.0,
        name: str = "synthetic",
    ) -> Trace:
        """A uniformly sampled trace of ``duration_s`` seconds (``noise_mm``: Gaussian std)."""
        duration = check_positive(duration_s, "duration_s")
        rate = check_positive(sample_rate_hz, "sample_rate_hz")
        noise = check_positive(noise_mm, "noise_mm", allow_zero=True)
        n = int(np.floor(duration * rate + 1e-9)) + 1
        t = np.arange(n) / rate
        pos = self.positions(self.pattern(duration, rng), t, axes)
        if noise > 0:
            pos = pos + noise * rng.standard_normal(pos.shape)
        return Trace(name=name, t_s=t, position_mm=pos, sample_rate_hz=rate, source="synthetic")


@dataclass(frozen=True)
class BreathingPrior:
    """How a synthetic patient's :class:`BreathingModel` is drawn: mean period and amplitude
    uniform in ranges, the rest fixed.

    Attributes:
        name: a short label (shown in errors and docs).
        period_range_s: ``(low, high)`` of the uniform mean period (s).
        amplitude_range_mm: ``(low, high)`` of the uniform mean SI peak-to-peak amplitude (mm).
        drift_mm_per_min: the drawn model's baseline drift (std of its rate, mm/min).

    ``draw`` takes two numbers from ``rng`` (period, then amplitude), so two priors given one
    seed draw the same relative position in their ranges. :data:`BREATHING_PRIORS` holds the
    two shipped ones; build your own for your recordings (``docs/scripts/breathing_stats.py``
    measures the statistics).

    >>> rng = np.random.default_rng(0)
    >>> m = BREATHING_PRIORS["extmarker"].draw(rng)
    >>> 5.0 <= m.period_s <= 6.5 and 2.5 <= m.amplitude_mm <= 14.0, m.drift_mm_per_min
    (True, 0.5)
    """

    name: str
    period_range_s: tuple[float, float]
    amplitude_range_mm: tuple[float, float]
    drift_mm_per_min: float = 1.0

    def __post_init__(self) -> None:
        for field, positive in (("period_range_s", True), ("amplitude_range_mm", False)):
            lo, hi = as_finite_array(getattr(self, field), field, shape=(2,)).tolist()
            check_positive(lo, f"{field}[0]", allow_zero=not positive)
            if hi < lo:
                raise InvalidArgumentError(
                    f"{field}: ({lo:g}, {hi:g}) is not a range; give (low, high) with low <= high"
                )
            object.__setattr__(self, field, (float(lo), float(hi)))
        check_positive(self.drift_mm_per_min, "drift_mm_per_min", allow_zero=True)

    def draw(self, rng: np.random.Generator) -> BreathingModel:
        """One patient's model (two numbers from ``rng``: period, then amplitude)."""
        return BreathingModel(
            period_s=float(rng.uniform(*self.period_range_s)),
            amplitude_mm=float(rng.uniform(*self.amplitude_range_mm)),
            drift_mm_per_min=self.drift_mm_per_min,
        )


#: The shipped priors of a synthetic patient's breathing.
#:
#: * ``"literature"`` (the default everywhere): period U(3, 6) s, SI amplitude U(5, 25) mm,
#:   drift 1 mm/min -- internal-target (tumour) motion as the literature reports it.
#: * ``"extmarker"``: period U(5, 6.5) s, amplitude U(2.5, 14) mm, drift 0.5 mm/min --
#:   calibrated to the cycle statistics of the 12 ExtMarker *train* recordings (external
#:   chest/abdomen markers; the test recordings were not looked at). The table is in
#:   docs/tracking.md, measured by docs/scripts/breathing_stats.py.
BREATHING_PRIORS: dict[str, BreathingPrior] = {
    "literature": BreathingPrior("literature", (3.0, 6.0), (5.0, 25.0), 1.0),
    "extmarker": BreathingPrior("extmarker", (5.0, 6.5), (2.5, 14.0), 0.5),
}


def resolve_breathing(
    breathing: BreathingModel | BreathingPrior | str | None, name: str = "breathing"
) -> BreathingModel | BreathingPrior:
    """An env's ``breathing`` argument as a fixed model or a prior (None: ``"literature"``).

    >>> resolve_breathing("extmarker").name
    'extmarker'
    >>> resolve_breathing(None) is BREATHING_PRIORS["literature"]
    True
    """
    if breathing is None:
        return BREATHING_PRIORS["literature"]
    if isinstance(breathing, BreathingModel | BreathingPrior):
        return breathing
    if isinstance(breathing, str) and breathing in BREATHING_PRIORS:
        return BREATHING_PRIORS[breathing]
    got = repr(breathing) if isinstance(breathing, str) else type(breathing).__name__
    raise InvalidArgumentError(
        f"{name}: expected the name of a shipped prior ({', '.join(map(repr, BREATHING_PRIORS))}"
        f"), a BreathingPrior or one fixed BreathingModel; got {got}"
    )


def synthetic_trace(
    duration_s: float = 60.0,
    sample_rate_hz: float = 26.0,
    *,
    axes: int = 1,
    seed: int | None = None,
    noise_mm: float = 0.0,
    model: BreathingModel | None = None,
) -> Trace:
    """A synthetic breathing trace (default model: 4 s period, 10 mm SI amplitude)."""
    rng = np.random.default_rng(seed)
    return (model or BreathingModel()).sample(
        duration_s, sample_rate_hz, rng, axes=axes, noise_mm=noise_mm
    )
