"""Internal target / external surrogate pairs for correlation-based tracking.

CyberKnife Synchrony and similar systems see the tumour (internal) only on sparse X-ray
images and infer it in between from an external chest marker (surrogate) measured
continuously. The relation between the two is imperfect, which is what correlation models
have to cope with (Hoisak et al. 2004; Ionascu et al. 2007; Seppenwoolde et al. 2007):

* a **phase shift**: the internal target lags (or leads) the chest by up to ~0.5 s;
* **hysteresis**: inhale and exhale follow different paths in the surrogate-target plane; it
  is modelled as a term proportional to the breathing velocity, ``hysteresis_mm`` at most;
* a **drift of the relation** over minutes: the surrogate's offset and gain change slowly.

Both signals share one :class:`~medrob_gym.signals.breathing.BreathingPattern`, so their
cycles match. The internal target is the SI-first 1-D/3-D breathing of
:class:`~medrob_gym.signals.breathing.BreathingModel`; the surrogate moves anteriorly (positive)
on inhale by ``external_gain`` times the internal SI amplitude.

References: J. D. P. Hoisak et al., Int. J. Radiat. Oncol. Biol. Phys. 60 (2004) 1298-1306;
D. Ionascu et al., Med. Phys. 34 (2007) 3893-3903; Y. Seppenwoolde et al., Med. Phys. 34
(2007) 2774-2784.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from medrob_gym._validation import as_finite_array, check_choice, check_positive
from medrob_gym.signals.breathing import BreathingModel, BreathingPattern
from medrob_gym.signals.trace import Trace
from medrob_gym.typing import FloatArray

__all__ = ["CorrelationModel", "internal_external_pair"]


@dataclass(frozen=True)
class CorrelationModel:
    """How an external surrogate relates to the internal target.

    Attributes:
        phase_shift_s: time by which the internal target lags the surrogate (s; < 0: leads).
        hysteresis_mm: the surrogate's shift (mm) at the fastest exhale (+) and inhale (-)
            (``hysteresis_mm * pattern.slope``): at a mid position its inhale and exhale
            paths differ by up to twice this.
        external_gain: surrogate amplitude / internal SI amplitude at the start.
        gain_drift_per_min: relative change of that gain per minute.
        offset_drift_mm_per_min: drift of the surrogate's offset relative to the target.
        external_axis_gains: relative amplitude of the surrogate's axes (AP, SI, LR).
    """

    phase_shift_s: float = 0.3
    hysteresis_mm: float = 1.0
    external_gain: float = 0.5
    gain_drift_per_min: float = 0.03
    offset_drift_mm_per_min: float = 0.5
    external_axis_gains: tuple[float, float, float] = (1.0, 0.3, 0.1)

    def __post_init__(self) -> None:
        check_positive(self.hysteresis_mm, "hysteresis_mm", allow_zero=True)
        check_positive(self.external_gain, "external_gain")
        # (AP, SI, LR), as BreathingModel's axis_gains; a tuple keeps the model hashable
        gains = as_finite_array(self.external_axis_gains, "external_axis_gains", shape=(3,))
        object.__setattr__(self, "external_axis_gains", tuple(gains.tolist()))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> CorrelationModel:
        """A relation with phase shift ~ U(0, 0.5) s, hysteresis ~ U(0, 2) mm, gain ~ U(0.3,
        0.8), gain drift ~ N(0, 0.05)/min and offset drift ~ N(0, 0.5) mm/min."""
        u = rng.random(3)
        z = rng.standard_normal(2)
        return cls(
            phase_shift_s=0.5 * float(u[0]),
            hysteresis_mm=2.0 * float(u[1]),
            external_gain=0.3 + 0.5 * float(u[2]),
            gain_drift_per_min=0.05 * float(z[0]),
            offset_drift_mm_per_min=0.5 * float(z[1]),
        )

    def surrogate(
        self,
        breathing: BreathingModel,
        pattern: BreathingPattern,
        t_s: NDArray[Any],
        axes: int = 1,
    ) -> FloatArray:
        """Surrogate positions (mm), shape ``(len(t_s), axes)``, for the internal target of
        ``breathing.positions(pattern, t_s)``."""
        check_choice(axes, "axes", (1, 3))
        ts = t_s + self.phase_shift_s  # the surrogate is ahead of the internal target
        gain = self.external_gain * (1.0 + self.gain_drift_per_min * t_s / 60.0)
        main = breathing.amplitude_mm * gain * pattern.shape(ts)
        main = main + self.hysteresis_mm * pattern.slope(ts)
        main = main + self.offset_drift_mm_per_min * t_s / 60.0
        return main[:, None] * np.asarray(self.external_axis_gains[:axes])[None, :]


def internal_external_pair(
    duration_s: float = 60.0,
    sample_rate_hz: float = 26.0,
    *,
    seed: int | None = None,
    breathing: BreathingModel | None = None,
    correlation: CorrelationModel | None = None,
    internal_axes: int = 1,
    external_axes: int = 1,
) -> tuple[Trace, Trace]:
    """A noise-free ``(internal, external)`` pair of uniformly sampled traces."""
    rng = np.random.default_rng(seed)
    bm = breathing or BreathingModel()
    cm = correlation or CorrelationModel()
    rate = check_positive(sample_rate_hz, "sample_rate_hz")
    duration = check_positive(duration_s, "duration_s")
    check_choice(internal_axes, "internal_axes", (1, 3))
    check_choice(external_axes, "external_axes", (1, 3))
    t = np.arange(int(np.floor(duration * rate + 1e-9)) + 1) / rate
    pat = bm.pattern(duration, rng, margin_s=1.0 + abs(cm.phase_shift_s))
    internal = Trace("internal", t, bm.positions(pat, t, internal_axes), rate, "synthetic")
    external = Trace("external", t, cm.surrogate(bm, pat, t, external_axes), rate, "synthetic")
    return internal, external
