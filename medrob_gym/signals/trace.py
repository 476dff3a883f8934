"""The :class:`Trace` container and the operations every trace supports.

A trace is one motion signal: the position of one point (a skin marker, a tumour, a fiducial)
over time, in millimetres, on one to three axes. Real recordings come with slightly irregular
timestamps; :func:`resample` puts them on a uniform grid (what the environments and the
predictors need). :func:`principal_axis` / :func:`project_1d` reduce a 3-D trace to its main
breathing direction, which differs between recordings (see ``docs/tracking.md``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from medrob_gym._validation import as_finite_array, check_choice, check_positive
from medrob_gym.errors import InvalidArgumentError
from medrob_gym.typing import FloatArray

__all__ = ["Trace", "principal_axis", "project_1d", "resample"]


def _readonly(a: FloatArray) -> FloatArray:
    a = np.array(a, dtype=np.float64, copy=True)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class Trace:
    """One motion signal: positions in mm of one point at increasing times in s.

    Attributes:
        name: short identifier (for files: the file name without extension).
        t_s: sample times in seconds, shape ``(T,)``, strictly increasing (not necessarily
            uniform: real recordings are slightly irregular; see :func:`resample`).
        position_mm: positions in millimetres, shape ``(T, d)`` with ``d`` in 1..3.
        sample_rate_hz: the nominal sample rate: ``1 / median(diff(t_s))`` for a loaded
            file, exactly the grid rate after :func:`resample` or for synthetic traces.
        source: where the trace came from (a file path, ``"synthetic"``, ...).
        repairs: human-readable descriptions of what a loader repaired (empty if nothing).

    The arrays are read-only copies, so a trace can be shared safely.
    """

    name: str
    t_s: FloatArray
    position_mm: FloatArray
    sample_rate_hz: float
    source: str = ""
    repairs: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        t = as_finite_array(self.t_s, "t_s", ndim=1)
        p = as_finite_array(self.position_mm, "position_mm")
        if p.ndim == 1:
            p = p[:, None]
        if p.ndim != 2 or not 1 <= p.shape[1] <= 3:
            raise InvalidArgumentError(f"position_mm: expected shape (T, 1..3), got {p.shape}")
        if p.shape[0] != t.shape[0]:
            raise InvalidArgumentError(
                f"position_mm: {p.shape[0]} samples but t_s has {t.shape[0]} times"
            )
        if t.shape[0] < 2:
            raise InvalidArgumentError(f"t_s: a trace needs >= 2 samples, got {t.shape[0]}")
        if np.any(np.diff(t) <= 0):
            i = int(np.argmax(np.diff(t) <= 0))
            raise InvalidArgumentError(
                f"t_s: must be strictly increasing; t_s[{i + 1}]={t[i + 1]} <= t_s[{i}]={t[i]}"
            )
        object.__setattr__(self, "t_s", _readonly(t))
        object.__setattr__(self, "position_mm", _readonly(p))
        object.__setattr__(
            self, "sample_rate_hz", check_positive(self.sample_rate_hz, "sample_rate_hz")
        )
        object.__setattr__(self, "repairs", tuple(self.repairs))

    @property
    def n_samples(self) -> int:
        return int(self.t_s.shape[0])

    @property
    def n_axes(self) -> int:
        return int(self.position_mm.shape[1])

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1] - self.t_s[0])

    @property
    def is_uniform(self) -> bool:
        """True if the samples lie on a uniform grid at ``sample_rate_hz`` (within 1e-6 s)."""
        dt = np.diff(self.t_s)
        return bool(np.all(np.abs(dt - 1.0 / self.sample_rate_hz) < 1e-6))

    def __repr__(self) -> str:
        return (
            f"Trace(name={self.name!r}, n_samples={self.n_samples}, n_axes={self.n_axes}, "
            f"duration_s={self.duration_s:.1f}, sample_rate_hz={self.sample_rate_hz:.3g}, "
            f"source={self.source!r})"
        )


def grid_phase_s(trace: Trace, rate_hz: float | None = None) -> float:
    """The offset in s (in ``[0, 1/rate_hz)``) of the uniform grid that hits the most recorded samples.

    Real recordings are uniform in stretches whose phase jumps when the camera drops a frame
    (ExtMarker: a 117 ms step among 100 ms ones shifts every later timestamp by 17 ms). The
    phase minimises the summed circular distance of the timestamps' phases to it, so the
    majority stretch keeps its recorded samples unchanged instead of having two neighbours
    blended into every grid point (a hidden low-pass filter). ``rate_hz`` defaults to the
    trace's nominal rate.
    """
    rate = float(trace.sample_rate_hz) if rate_hz is None else check_positive(rate_hz, "rate_hz")
    dt = 1.0 / rate
    phase = np.mod(trace.t_s - trace.t_s[0], dt)
    candidates = np.unique(np.round(phase, 6))
    # cost of each candidate, in blocks of rows: a jittery recording can have as many
    # candidates as samples, and the whole (candidates, T) matrix would take GBs
    cost = np.empty(candidates.size)
    rows = max(1, 2**20 // phase.size)
    for k in range(0, candidates.size, rows):
        dist = np.abs(phase[None, :] - candidates[k : k + rows, None])
        cost[k : k + rows] = np.minimum(dist, dt - dist).sum(axis=1)
    best = float(candidates[int(np.argmin(cost))])
    return 0.0 if best > dt - 1e-9 else best


def resample(
    trace: Trace, rate_hz: float, *, method: str = "linear", phase_s: float = 0.0
) -> Trace:
    """Resample ``trace`` onto the uniform grid ``t_s[0] + phase_s + k / rate_hz`` within its span.

    ``phase_s`` (s, ``>= 0``) shifts the grid; :func:`grid_phase_s` gives the phase that keeps
    the most recorded samples as they are (use it when evaluating on real recordings).

    ``method="linear"`` interpolates linearly between neighbouring samples (never overshoots);
    ``"cubic"`` uses a cubic spline (:class:`scipy.interpolate.CubicSpline`, smoother
    velocities). No sample outside the recorded span is invented: the grid stops at the last
    recorded time. Downsampling by interpolation does not low-pass filter; breathing has
    almost no energy above 1 Hz, so this matters only for rates below ~3 Hz.
    """
    rate = check_positive(rate_hz, "rate_hz")
    check_choice(method, "method", ("linear", "cubic"))
    phase = check_positive(phase_s, "phase_s", allow_zero=True)
    n = int(np.floor((trace.duration_s - phase) * rate + 1e-9)) + 1
    if n < 2:
        raise InvalidArgumentError(
            f"rate_hz: {rate} Hz gives fewer than 2 samples over {trace.duration_s:.3g} s"
        )
    t_new = trace.t_s[0] + phase + np.arange(n) / rate
    if method == "linear":
        # np.interp is 1-D only; the axes (at most 3) are stacked in one comprehension.
        p_new = np.stack(
            [np.interp(t_new, trace.t_s, trace.position_mm[:, j]) for j in range(trace.n_axes)],
            axis=1,
        )
    else:
        from scipy.interpolate import CubicSpline

        p_new = CubicSpline(trace.t_s, trace.position_mm, axis=0)(t_new)
    return Trace(
        name=trace.name,
        t_s=t_new,
        position_mm=p_new,
        sample_rate_hz=rate,
        source=trace.source,
        repairs=trace.repairs,
    )


def principal_axis(trace: Trace) -> FloatArray:
    """Unit vector (``(d,)``) of the direction of largest motion (first principal component).

    The sign is fixed so that the largest component is positive (deterministic). For the
    ExtMarker recordings this is mostly, but not always, the ``z`` column: measure it.
    """
    centred = trace.position_mm - trace.position_mm.mean(axis=0)
    _, _, vt = np.linalg.svd(centred, full_matrices=False)
    axis = vt[0]
    if axis[np.argmax(np.abs(axis))] < 0:
        axis = -axis
    return np.asarray(axis, dtype=np.float64)


def project_1d(trace: Trace, axis: FloatArray | None = None) -> Trace:
    """The 1-D trace of ``trace`` along ``axis`` (default :func:`principal_axis`), mean removed.

    Use it to feed a 3-D recording to a 1-D environment or predictor (``axes=1``).
    """
    a = principal_axis(trace) if axis is None else as_finite_array(axis, "axis", ndim=1)
    if a.shape[0] != trace.n_axes:
        raise InvalidArgumentError(f"axis: expected {trace.n_axes} components, got {a.shape[0]}")
    norm = float(np.linalg.norm(a))
    if norm == 0.0:
        raise InvalidArgumentError("axis: must not be the zero vector")
    centred = trace.position_mm - trace.position_mm.mean(axis=0)
    return Trace(
        name=trace.name,
        t_s=trace.t_s,
        position_mm=(centred @ (a / norm))[:, None],
        sample_rate_hz=trace.sample_rate_hz,
        source=trace.source,
        repairs=trace.repairs,
    )
