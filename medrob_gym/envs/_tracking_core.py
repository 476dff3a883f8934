"""The physics of the tracking environments, written once (gymnax / phys2d style).

:class:`TrackingParams` (frozen) holds every setting; :func:`transition` is the one pure
transition function (robot motion under a speed limit, beam error; :func:`reward` the task's
reward), used unchanged by
:class:`~medrob_gym.envs.tracking.TrackingEnv` (arrays of shape ``(d,)``) and
:class:`~medrob_gym.envs.tracking_vector.TrackingVectorEnv` (shape ``(num_envs, d)``);
:func:`make_episode` draws an episode's whole target and measurement trace at reset (so a
step only indexes precomputed arrays) and :func:`observation` builds observations, for both.

Timing (one step = one sample period ``dt = 1 / sample_rate_hz``; ``L = latency_steps``):
the whole system latency is lumped into the measurement. The decision of step ``k`` sees the
measurements up to ``m[k - L] = y[k - L] + noise`` (the newest one is ``info["measurement_mm"]``)
and the command moves the beam to ``b[k]``, compared with the true target ``y[k]``. The command
therefore acts ``L`` samples after its newest measurement, which is what a real system with
measurement delay plus actuation delay does (only the sum matters for the error sequence),
and each reward belongs to the action that caused it (no delayed credit). An oracle commanding
``y[k]`` (the target one latency ahead of the newest measurement) gets reward 0; holding the
newest measurement at ``L = 0`` without noise is exact.

Recorded traces (``causal``, Tracking-v1): the target ``y`` is the recording interpolated onto
the env grid (ground truth for scoring only), but the measurement base at grid time ``t`` is
the newest *recorded* sample at or before ``t`` (:func:`medrob_gym.signals.causal.hold`), so a
measurement never blends in a sample recorded after its own time. Its age at the decision is
``L * dt`` plus the hold age ``t - t_sample``. Without ``causal`` (Tracking-v0) the
measurement base is the interpolated target itself (hold age 0), as in version 0.1.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from functools import lru_cache
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from numpy.typing import ArrayLike, NDArray

from medrob_gym._validation import check_choice, check_int
from medrob_gym.envs._checks import (
    brief,
    check_buffer,
    check_count,
    check_flag,
    check_limit,
    check_render_mode,
    check_reset_options,
)
from medrob_gym.errors import InvalidArgumentError
from medrob_gym.signals.breathing import BreathingModel, BreathingPrior, resolve_breathing
from medrob_gym.signals.causal import hold
from medrob_gym.signals.datasets import DATASETS, load_dataset
from medrob_gym.signals.loaders import load_traces
from medrob_gym.signals.splits import SPLITS, split_seed_sequence, split_traces
from medrob_gym.signals.trace import Trace, project_1d, resample
from medrob_gym.typing import Float32Array, FloatArray

__all__ = [
    "Episode",
    "EpisodeTrace",
    "TrackingParams",
    "check_render_mode",
    "check_trace_option",
    "episode_metrics_from",
    "load_episode_traces",
    "longest_episode",
    "make_episode",
    "measurement_age_steps",
    "observation",
    "prepare_episode",
    "reward",
    "synthetic_patients",
    "trace_names",
    "transition",
]

#: default action scale: max(10 mm, latency * this speed), enough for breathing velocities
_SCALE_SPEED_MM_S = 80.0

# limits of the constructor arguments (documented in the env docstrings)
MAX_SAMPLE_RATE_HZ = 1000.0
MAX_LATENCY_MS = 2000.0
MAX_HISTORY = 1000
MAX_NOISE_MM = 100.0
MAX_EPISODE_S = 86400.0
MAX_SYNTHETIC_PATIENTS = 1024


@dataclass(frozen=True)
class TrackingParams:
    """Every setting of a tracking environment (see the env docstring for meanings)."""

    sample_rate_hz: float = 26.0
    latency_ms: float = 115.0
    axes: int = 1
    history: int = 16
    noise_mm: float = 0.2
    max_speed_mm_s: float | None = 200.0
    action_scale_mm: float | None = None
    max_error_mm: float = 50.0
    episode_s: float = 60.0
    #: causal measurements from recordings and the measurement age in the observation (v1)
    causal: bool = False

    def __post_init__(self) -> None:
        # the documented limits (env docstrings, "Arguments"): beyond them an episode cannot
        # be served (memory, time) or its observations would not be finite
        check_limit(self.sample_rate_hz, "sample_rate_hz", 1.0, MAX_SAMPLE_RATE_HZ, unit="Hz")
        check_limit(self.latency_ms, "latency_ms", 0.0, MAX_LATENCY_MS, unit="ms")
        check_choice(check_int(self.axes, "axes"), "axes", (1, 3))
        check_count(self.history, "history", 1, MAX_HISTORY)
        check_limit(self.noise_mm, "noise_mm", 0.0, MAX_NOISE_MM, unit="mm")
        if self.max_speed_mm_s is not None:
            check_limit(self.max_speed_mm_s, "max_speed_mm_s", 0.0, 1e6, unit="mm/s", open_low=True)
        if self.action_scale_mm is not None:
            check_limit(self.action_scale_mm, "action_scale_mm", 0.01, 1e4, unit="mm")
        check_limit(self.max_error_mm, "max_error_mm", 0.0, 1e6, unit="mm", open_low=True)
        check_limit(self.episode_s, "episode_s", 0.0, MAX_EPISODE_S, unit="s", open_low=True)
        object.__setattr__(self, "causal", check_flag(self.causal, "causal"))
        self._derive()
        if self.n_steps < 1:
            raise InvalidArgumentError(
                f"episode_s: {self.episode_s} s at {self.sample_rate_hz} Hz gives no step"
            )

    def episode_bytes(self, steps: int) -> int:
        """About the memory (bytes) of the precomputed arrays of an episode of ``steps`` steps
        in the single env: the float32 observation table plus ~8 float64 copies of the trace."""
        samples = self.warmup + steps + 2
        return 4 * (steps + 1) * self.obs_dim + 64 * samples * self.axes

    # derived values, computed once (the step function reads them as plain attributes)
    dt_s: float = field(init=False, repr=False)
    latency_steps: int = field(init=False, repr=False)
    scale_mm: float = field(init=False, repr=False)
    inv_scale: float = field(init=False, repr=False)
    max_step_mm: float = field(init=False, repr=False)
    n_steps: int = field(init=False, repr=False)
    warmup: int = field(init=False, repr=False)
    obs_dim: int = field(init=False, repr=False)
    # the clip bounds as (axes,) arrays: ufuncs take arrays much faster than Python floats
    step_lo: FloatArray = field(init=False, repr=False, compare=False)
    step_hi: FloatArray = field(init=False, repr=False, compare=False)
    max_error_mm_neg: float = field(init=False, repr=False)

    @classmethod
    def pick(cls, kwargs: dict[str, Any]) -> TrackingParams:
        """The params from an env constructor's ``locals()`` (the arguments named like fields)."""
        names = [f.name for f in fields(cls) if f.init]
        return cls(**{k: kwargs[k] for k in names if k in kwargs})

    def _derive(self) -> None:
        rate = float(self.sample_rate_hz)
        dt = 1.0 / rate
        lat = round(self.latency_ms * 1e-3 * rate)
        if self.action_scale_mm is not None:
            scale = float(self.action_scale_mm)
        else:
            scale = max(10.0, lat * dt * _SCALE_SPEED_MM_S)
        derived: dict[str, Any] = {
            # dt_s: sample period (s)
            "dt_s": dt,
            # latency in samples (rounded): 115 ms at 26 Hz -> 3
            "latency_steps": lat,
            # mm per unit of action and observation
            "scale_mm": scale,
            "inv_scale": 1.0 / scale,
            # largest beam move per sample and axis (mm; inf without a speed limit)
            "max_step_mm": math.inf
            if self.max_speed_mm_s is None
            else float(self.max_speed_mm_s) * dt,
            # steps of a full-length episode
            "n_steps": round(self.episode_s * rate),
            # samples before the first decision (history + latency)
            "warmup": self.history + lat,
            # v1 (causal) appends the newest measurement's age (sample periods)
            "obs_dim": (self.history + 1) * self.axes + (1 if self.causal else 0),
        }
        step_units = derived["max_step_mm"] / scale  # the speed limit in action units
        derived["step_lo"] = np.full(self.axes, -step_units)
        derived["step_hi"] = np.full(self.axes, step_units)
        derived["max_error_mm_neg"] = -float(self.max_error_mm)

        for k, v in derived.items():
            object.__setattr__(self, k, v)


def transition(
    beam: FloatArray,
    action: ArrayLike,
    newest: FloatArray,
    target: FloatArray,
    next_newest: FloatArray,
    params: TrackingParams,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """One step of the robot: returns ``(beam, gap, error)``; pure and shape-generic.

    All positions are in *action units* (mm / ``scale_mm``), arrays of shape ``(..., d)``:
    ``beam`` the beam position, ``newest`` the newest measurement the action was chosen on,
    ``target`` the true target this step, ``next_newest`` the newest measurement of the next
    decision. The command is ``newest + action``; the beam goes there, but moves at most
    ``max_step_mm`` per axis (speed limit). Returns the new beam, ``gap = beam -
    next_newest`` (the observation's beam entry) and ``error = target - beam``. The task's
    reward is ``-min(|error| * scale_mm, max_error_mm)`` (:func:`reward`).
    """
    command: FloatArray = newest + action  # type: ignore[operator, assignment]
    # clip(command, beam - lim, beam + lim), not beam + clip(command - beam): a reachable
    # command is then hit exactly (no rounding), so holding an exact measurement is exact.
    # The ufuncs maximum/minimum, not np.clip: its Python wrapper costs ~1 µs more, a
    # Tracking step ~5 µs in all; the numbers are the same (clip is min(max(x, lo), hi)). On
    # a few elements a ufunc call with out= costs more than allocating its result, on many
    # the reverse.
    lo, hi = beam + params.step_lo, beam + params.step_hi
    if command.size <= 16:
        command = np.minimum(np.maximum(command, lo), hi)
    else:
        np.maximum(command, lo, out=command)
        np.minimum(command, hi, out=command)
    return command, command - next_newest, target - command


def reward(error: FloatArray, params: TrackingParams) -> tuple[FloatArray, FloatArray]:
    """``(distance_mm, reward)`` for a batch of errors ``(n, d)`` in action units.

    ``distance_mm`` is the Euclidean error in mm, ``reward = -min(distance_mm, max_error_mm)``
    in ``[-max_error_mm, 0]``. The single env computes the same two numbers with ``math``.
    """
    distance = np.sqrt(np.einsum("ij,ij->i", error, error)) * params.scale_mm
    return distance, -np.minimum(distance, params.max_error_mm)


def observation(
    window: Float32Array,
    gap: FloatArray,
    params: TrackingParams,
    age_steps: FloatArray | None = None,
) -> Float32Array:
    """Observation from the last ``history + 1`` measurements (oldest first) and the gap.

    ``window``: ``(..., history + 1, d)`` float32 measurements in action units
    (mm / ``scale_mm``); ``gap``: ``(..., d)`` = beam - newest measurement (action units).
    Returns float32 ``(..., (history + 1) * d)``: the ``history`` older measurements minus the
    newest, then the gap (row-major: entry ``i * d + j`` is sample ``i``, axis ``j``). With
    ``params.causal`` one more entry: ``age_steps`` ``(...,)``, the newest measurement's age in
    env sample periods (``latency_steps`` plus its hold age times ``sample_rate_hz``).
    """
    rel = window - window[..., -1:, :]
    rel[..., -1, :] = gap
    flat = rel.reshape((*rel.shape[:-2], (params.history + 1) * params.axes))
    if not params.causal:
        return flat
    if age_steps is None:
        raise InvalidArgumentError("age_steps: a causal observation needs the measurement age")
    age = np.asarray(age_steps, dtype=np.float32)[..., None]
    return np.concatenate([flat, age], axis=-1)


#: length of each synthetic patient's breathing recording (s), if episodes are shorter
SYNTHETIC_PATIENT_S = 600.0


def _model(
    breathing: BreathingModel | BreathingPrior | str | None, rng: np.random.Generator
) -> BreathingModel:
    """The fixed model ``breathing``, or one drawn from the prior (a name; None: literature)."""
    resolved = resolve_breathing(breathing)
    return resolved if isinstance(resolved, BreathingModel) else resolved.draw(rng)


@lru_cache(maxsize=16)
def synthetic_patients(
    n_patients: int,
    sample_rate_hz: float,
    axes: int,
    duration_s: float,
    breathing: BreathingModel | BreathingPrior | None,
    split: str | None = None,
) -> tuple[Trace, ...]:
    """``n_patients`` noise-free synthetic breathing traces, shared and cached.

    Each patient has its own model drawn from the prior ``breathing`` (None: the
    ``"literature"`` one, :data:`~medrob_gym.signals.breathing.BREATHING_PRIORS`), or all
    share the fixed :class:`BreathingModel` ``breathing``; each
    breathes for ``duration_s``; episodes are windows of these traces, like real recordings.
    Drawing the bank once keeps a reset cheap (a 60 s breathing synthesis costs more than
    the 1560 steps of the episode in a vector env). ``split=None``: the original bank (seed
    0); ``"train"``/``"test"``: drawn from that split's own seed stream
    (:func:`~medrob_gym.signals.splits.split_seed_sequence`), so no patient is in both.
    """
    if split is None:
        rng = np.random.default_rng(0)
        prefix = ""
    else:
        rng = np.random.default_rng(split_seed_sequence(split))
        prefix = f"{split}-"
    bank = []
    for k in range(n_patients):
        model = _model(breathing, rng)
        name = f"{prefix}patient{k}"
        bank.append(model.sample(duration_s, sample_rate_hz, rng, axes=axes, name=name))
    return tuple(bank)


class EpisodeTrace(NamedTuple):
    """A trace episodes are cut from, on the env grid (``T`` samples at ``sample_rate_hz``)."""

    #: the ground truth that scores the beam: the recording interpolated onto the grid
    target: Trace
    #: the measurement base ``(T, d)`` mm: causal, the newest recorded sample at or before each
    #: grid time (sample-and-hold); otherwise (v0, synthetic) ``target.position_mm`` itself
    held_mm: FloatArray
    #: ``(T,)`` s: grid time minus the recorded time of ``held_mm`` (0 when not held)
    hold_age_s: FloatArray

    @property
    def n_samples(self) -> int:
        return self.target.n_samples

    @classmethod
    def on_grid(cls, tr: Trace) -> EpisodeTrace:
        """A trace sampled at the env rate itself (synthetic): measurements are its samples."""
        return cls(tr, tr.position_mm, np.zeros(tr.n_samples))


@lru_cache(maxsize=16)
def _synthetic_bank(
    n_patients: int,
    sample_rate_hz: float,
    axes: int,
    duration_s: float,
    breathing: BreathingModel | BreathingPrior | None,
    split: str | None,
    record_hz: float | None = None,
    causal: bool = False,
) -> tuple[EpisodeTrace, ...]:
    """:func:`synthetic_patients` as episode traces (cached too: envs share one bank).

    ``record_hz``: the patients sampled at that rate instead and measured on the env grid as
    recordings are (:func:`_on_env_grid`, ``causal``: held samples)."""
    if record_hz is None:
        bank = synthetic_patients(n_patients, sample_rate_hz, axes, duration_s, breathing, split)
        return tuple(EpisodeTrace.on_grid(tr) for tr in bank)
    recorded = synthetic_patients(n_patients, record_hz, axes, duration_s, breathing, split)
    return tuple(_on_env_grid(tr, sample_rate_hz, causal) for tr in recorded)


def load_episode_traces(
    dataset: str | Path | Sequence[str | Path],
    params: TrackingParams,
    *,
    synthetic_patients_n: int | None = None,
    breathing: BreathingModel | BreathingPrior | str | None = None,
    split: str | None = None,
    synthetic_rate_hz: float | None = None,
) -> tuple[EpisodeTrace, ...] | None:
    """The traces episodes are cut from, resampled to the env rate.

    ``split`` (:mod:`medrob_gym.signals.splits`): ``"train"``/``"test"`` takes the synthetic
    bank of that split, or the bundled recordings of that split's sessions; user traces have
    no split (InvalidArgumentError unless ``split=None``).

    ``"synthetic"``: None (a fresh breathing pattern per episode) or, with
    ``synthetic_patients_n``, that many cached :func:`synthetic_patients`; with
    ``synthetic_rate_hz`` these are sampled at that rate and then measured as recordings are
    (resampled onto the grid; ``causal``: held). Real traces:
    ``axes=1`` projects each trace on its principal axis; ``axes=3`` needs 3-D traces and
    removes each trace's mean. Traces too short for one step raise InvalidArgumentError.
    ``params.causal``: each grid time also gets the newest recorded sample at or before it and
    its age (:class:`EpisodeTrace`); synthetic traces are sampled at the env rate, so there the
    held value is the sample itself (age 0).
    """
    resolved = resolve_breathing(breathing)
    if split is not None:
        check_choice(split, "split", SPLITS)
    if synthetic_patients_n is not None:
        n = check_count(synthetic_patients_n, "synthetic_patients", 1, MAX_SYNTHETIC_PATIENTS)
    record_hz = None
    if synthetic_rate_hz is not None:
        record_hz = check_limit(synthetic_rate_hz, "synthetic_rate_hz", 1.0, 1000.0, unit="Hz")
        if not (dataset == "synthetic" and synthetic_patients_n is not None):
            raise InvalidArgumentError(
                "synthetic_rate_hz: records the synthetic patient bank, so it needs "
                f"dataset='synthetic' and a synthetic_patients count (got dataset "
                f"{brief(dataset)}, synthetic_patients={synthetic_patients_n!r}); pass "
                "synthetic_rate_hz=None otherwise"
            )
    _check_dataset_type(dataset)
    if isinstance(dataset, str) and dataset == "synthetic":
        if synthetic_patients_n is None:
            if split is not None:
                raise InvalidArgumentError(
                    "split: a split needs the synthetic patient bank, but synthetic_patients="
                    "None draws a fresh pattern each episode; give synthetic_patients a count "
                    "(e.g. 64) or pass split=None"
                )
            return None
        duration = max(SYNTHETIC_PATIENT_S, (params.n_steps + params.warmup + 2) * params.dt_s)
        rate = max(params.sample_rate_hz, record_hz or 0.0)  # the bank, or its recording
        samples = round(duration * rate)
        check_buffer(
            8.0 * n * samples * (params.axes + 1),
            "synthetic_patients",
            f"a bank of {n} synthetic patients of {duration:.0f} s at {rate:g} Hz",
            "lower synthetic_patients, sample_rate_hz or episode_s",
        )
        # the bank outlasts an episode's samples, so it needs no length check
        return _synthetic_bank(
            n,
            params.sample_rate_hz,
            params.axes,
            duration,
            resolved,
            split,
            record_hz,
            params.causal,
        )
    if breathing is not None:
        raise InvalidArgumentError(
            f"breathing: shapes synthetic breathing only, but dataset is {brief(dataset)}; "
            "pass breathing=None with recorded traces, or dataset='synthetic'"
        )
    if isinstance(dataset, str) and dataset in DATASETS:
        raw: Sequence[Trace] = load_dataset(dataset)
        if split is not None:
            raw = split_traces(raw, split)
    elif split is not None:
        raise InvalidArgumentError(
            f"split: your traces ({brief(dataset)}) have no split; pass split=None, or put "
            "train and test traces in separate folders and give each as the dataset"
        )
    elif isinstance(dataset, str | Path) and not Path(dataset).exists():
        raise InvalidArgumentError(
            f"dataset: {str(dataset)!r} is neither 'synthetic', a bundled dataset "
            f"({', '.join(DATASETS)}) nor an existing trace file or folder"
        )
    else:
        raw = load_traces(dataset)
    out = []
    for tr in raw:
        if params.axes == 1:
            tr = project_1d(tr)
        elif tr.n_axes != 3:
            raise InvalidArgumentError(
                f"axes: 3 needs 3-D traces, but {tr.source or tr.name} has {tr.n_axes} axis; "
                "use axes=1"
            )
        else:
            tr = Trace(
                tr.name,
                tr.t_s,
                tr.position_mm - tr.position_mm.mean(axis=0),
                tr.sample_rate_hz,
                tr.source,
                tr.repairs,
            )
        ep = _on_env_grid(tr, params.sample_rate_hz, params.causal)
        if ep.n_samples < params.warmup + 2:
            grid = ep.target
            raise InvalidArgumentError(
                f"dataset: trace {grid.source or grid.name} lasts {grid.duration_s:.2f} s, too "
                f"short for history={params.history} and latency {params.latency_ms} ms"
            )
        out.append(ep)
    return tuple(out)


def _on_env_grid(tr: Trace, sample_rate_hz: float, causal: bool) -> EpisodeTrace:
    """A trace recorded at its own rate, measured on the env grid: the ground truth is the
    trace interpolated onto the grid; the measurements are that too (v0) or, ``causal``, the
    newest recorded sample at or before each grid time, held."""
    grid = resample(tr, sample_rate_hz)
    if causal:
        held, age = hold(tr.t_s, tr.position_mm, grid.t_s)
        return EpisodeTrace(grid, held, age)
    return EpisodeTrace.on_grid(grid)


def _check_dataset_type(dataset: Any) -> None:
    """InvalidArgumentError unless ``dataset`` is a str, a path or a non-empty list of them."""
    if isinstance(dataset, str | os.PathLike):
        return
    if (
        isinstance(dataset, Sequence)
        and dataset
        and all(isinstance(d, str | os.PathLike) for d in dataset)
    ):
        return
    raise InvalidArgumentError(
        f"dataset: expected 'synthetic', a bundled dataset ({', '.join(DATASETS)}), or a trace "
        f"file/folder path or a list of them; got {type(dataset).__name__} {brief(dataset)}"
    )


def trace_names(traces: tuple[EpisodeTrace, ...] | None) -> tuple[str, ...]:
    """The names of ``traces`` in order; () for None."""
    if traces is None:
        return ()
    return tuple(tr.target.name for tr in traces)


#: the reset options of the single tracking envs, and what they mean
_TRACKING_OPTIONS = {"trace": "the index of a trace in env.unwrapped.trace_names"}


def check_trace_option(options: Any, traces: tuple[EpisodeTrace, ...] | None) -> int | None:
    """The trace index of ``reset(options={"trace": k})`` (None: drawn), checked.

    ``k`` indexes the env's traces (``env.unwrapped.trace_names``); with an ``episode_s`` at
    least the trace's length the episode is that whole trace (how the leaderboard scores every
    test recording once). ``options`` must be None or a dict with no key but ``"trace"``
    (:func:`~medrob_gym.envs._checks.check_reset_options`), ``k`` an int in
    ``0 .. len(traces) - 1``; InvalidArgumentError otherwise.
    """
    options = check_reset_options(options, "TrackingEnv", _TRACKING_OPTIONS)
    if "trace" not in options:
        return None
    if traces is None:
        raise InvalidArgumentError(
            "options: 'trace' needs traces to choose from; synthetic_patients=None draws a "
            "fresh pattern each episode"
        )
    return check_count(options["trace"], "options['trace']", 0, len(traces) - 1)


def longest_episode(params: TrackingParams, traces: tuple[EpisodeTrace, ...] | None) -> int:
    """The most steps an episode can have: ``n_steps``, or fewer if every trace is shorter."""
    if traces is None:
        return params.n_steps
    return min(params.n_steps, max(tr.n_samples for tr in traces) - params.warmup - 1)


def make_episode(
    params: TrackingParams,
    traces: tuple[EpisodeTrace, ...] | None,
    rng: np.random.Generator,
    breathing: BreathingModel | BreathingPrior | str | None = None,
    trace: int | None = None,
) -> tuple[FloatArray, FloatArray, int, FloatArray]:
    """Draw one episode: ``(target_mm, measured_mm, n_steps, hold_age_s)``, arrays
    ``(warmup + n_steps + 1, ...)``.

    Decision ``i`` (0-based) targets sample ``warmup + i``; the extra last sample serves only
    the final observation. Synthetic: a breathing model (``breathing``, or one drawn from
    the prior ``breathing``; None: the literature ranges) sampled with time 0 at the first
    decision. Traces: one trace and a start offset drawn by ``rng`` (``trace``: that trace,
    see :func:`check_trace_option`);
    the episode is shorter if the trace is, and a whole trace (start 0) if it fits in
    ``episode_s``. ``measured_mm`` is
    the trace's measurement base (:attr:`EpisodeTrace.held_mm`) plus noise, ``hold_age_s`` its
    hold age per sample (0 unless causal).
    """
    w = params.warmup
    if traces is None:
        model = _model(breathing, rng)
        total = w + params.n_steps + 1
        t = (np.arange(total) - w) * params.dt_s
        pattern = model.pattern(params.episode_s, rng, margin_s=w * params.dt_s + 1.0)
        target = model.positions(pattern, t, params.axes)
        base = target
        n = params.n_steps
        age = np.zeros(total)
    else:
        src = traces[int(rng.integers(len(traces))) if trace is None else trace]
        n = min(params.n_steps, src.n_samples - w - 1)
        start = int(rng.integers(src.n_samples - (w + n + 1) + 1))
        cut = slice(start, start + w + n + 1)
        target = np.array(src.target.position_mm[cut])
        base = src.held_mm[cut]
        age = np.array(src.hold_age_s[cut])
    measured = base + params.noise_mm * rng.standard_normal(target.shape)
    return target, measured, n, age


def windows(measured: NDArray[Any], params: TrackingParams) -> NDArray[Any]:
    """View ``(..., T - history, history + 1, d)`` of ``measured`` ``(..., T, d)``: row ``i`` is
    the measurement window of decision ``i``, ``measured[..., i : i + history + 1, :]``."""
    # sliding_window_view puts the window axis last: (..., n, d, k+1) -> (..., n, k+1, d)
    return np.swapaxes(sliding_window_view(measured, params.history + 1, axis=-2), -1, -2)


class Episode(NamedTuple):
    """An episode's arrays, as both envs index them (decision ``i`` in ``0 .. n-1``)."""

    n: int
    #: true target of decision i, mm and action units, ``(n, d)``
    target_mm: FloatArray
    target_u: FloatArray
    #: newest measurement at decision i (row n: after the last step), ``(n + 1, d)``
    newest_mm: FloatArray
    newest_u: FloatArray
    #: all measurements in action units as float32 (the observation's precision), ``(T, d)``
    measured_f32: Float32Array
    #: error of holding the newest measurement at decision i (mm), ``(n,)``
    no_prediction_mm: FloatArray
    #: age of the newest measurement at decision i (row n: after the last step), in env
    #: sample periods: ``latency_steps`` + hold age * ``sample_rate_hz``, ``(n + 1,)``
    age_steps: FloatArray


def measurement_age_steps(hold_age_s: FloatArray, params: TrackingParams) -> FloatArray:
    """The age (env sample periods) of measurements with these hold ages (s) at their decision:
    the latency ``latency_steps`` plus the hold age (0 for synthetic or v0 measurements)."""
    return params.latency_steps + hold_age_s * params.sample_rate_hz


def prepare_episode(
    target: FloatArray,
    measured: FloatArray,
    n: int,
    hold_age_s: FloatArray,
    params: TrackingParams,
) -> Episode:
    """Cut the arrays of :func:`make_episode` into what a step reads (computed once at reset)."""
    w, h = params.warmup, params.history
    measured_u = measured * params.inv_scale
    target_mm = target[w : w + n]
    newest_mm = measured[h : h + n + 1]
    err = target_mm - newest_mm[:n]
    return Episode(
        n=n,
        target_mm=target_mm,
        target_u=target_mm * params.inv_scale,
        newest_mm=newest_mm,
        newest_u=measured_u[h : h + n + 1],
        measured_f32=measured_u.astype(np.float32),
        no_prediction_mm=np.sqrt(np.add.reduce(err * err, axis=-1)),
        age_steps=measurement_age_steps(hold_age_s[h : h + n + 1], params),
    )


def episode_metrics_from(
    abs_error_mm: FloatArray, no_prediction_error_mm: FloatArray
) -> dict[str, float]:
    """Metrics of the steps taken so far (arrays of the per-step Euclidean errors, mm).

    ``relative_rms`` = RMS error / RMS error of holding the newest measurement on the same
    steps (NaN if that is 0, e.g. zero latency without noise, or before the first step).
    """
    n = int(abs_error_mm.shape[0])
    if n == 0:
        nan = math.nan
        return {
            "rmse_mm": nan,
            "relative_rms": nan,
            "no_prediction_rmse_mm": nan,
            "mean_abs_error_mm": nan,
            "max_abs_error_mm": nan,
            "p95_abs_error_mm": nan,
            "steps": 0.0,
        }
    rmse = float(np.sqrt(np.mean(abs_error_mm**2)))
    base = float(np.sqrt(np.mean(no_prediction_error_mm**2)))
    return {
        "rmse_mm": rmse,
        "relative_rms": rmse / base if base > 0 else math.nan,
        "no_prediction_rmse_mm": base,
        "mean_abs_error_mm": float(np.mean(abs_error_mm)),
        "max_abs_error_mm": float(np.max(abs_error_mm)),
        "p95_abs_error_mm": float(np.percentile(abs_error_mm, 95)),
        "steps": float(n),
    }
