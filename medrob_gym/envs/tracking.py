"""``MedRob/Tracking-v0`` / ``-v1``: keep a radiotherapy beam on a breathing target despite latency."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import ArrayLike, NDArray

from medrob_gym._validation import checked_keywords
from medrob_gym.envs._checks import check_action, check_buffer, check_render_mode
from medrob_gym.envs._time_limit import own_time_limit
from medrob_gym.envs._tracking_core import (
    TrackingParams,
    check_trace_option,
    episode_metrics_from,
    load_episode_traces,
    longest_episode,
    make_episode,
    observation,
    prepare_episode,
    trace_names,
    transition,
    windows,
)
from medrob_gym.envs._tracking_render import SeriesFigure
from medrob_gym.envs.task import offset_action
from medrob_gym.signals.breathing import BreathingModel, BreathingPrior
from medrob_gym.signals.splits import episode_rng
from medrob_gym.typing import Float32Array, FloatArray

__all__ = ["TrackingEnv", "make_env"]

_AXIS_NAMES = ("SI", "AP", "LR")


class TrackingEnv(gym.Env[Float32Array, Float32Array]):
    """
    ## Description

    A CyberKnife-style robot carries the treatment beam and must keep it on a tumour that
    moves with breathing. It sees the target only through measurements that are ``latency_ms``
    old by the time its command is executed (CyberKnife Synchrony: about 115 ms), so it has to
    *predict* the target one latency ahead. Each step is one sample period. The action reads
    as that prediction, so any motion predictor can act as a policy
    (:meth:`prediction_to_action`), and RL agents learn the same thing.

    The target is synthetic breathing (the Lujan model with cycle-to-cycle variability, drift
    and irregular breaths, :mod:`medrob_gym.signals.breathing`) or real recordings
    (``dataset="extmarker"`` or your own files, resampled to ``sample_rate_hz``). Each episode
    is a window of one trace: a trace and a start offset are drawn per episode. Synthetic
    traces are ``synthetic_patients`` (64) ten-minute recordings of patients with period ~
    U(3, 6) s and SI amplitude ~ U(5, 25) mm, synthesised once (seed 0) and cached, so that a
    reset costs little; ``synthetic_patients=None`` synthesises a fresh pattern each episode
    instead. Measurements add Gaussian noise ``noise_mm``.

    Causal measurements (``causal=True``, the default of ``MedRob/Tracking-v1``): what the
    robot sees at time ``t`` is the newest *recorded* sample whose timestamp is at or before
    ``t - latency`` (sample-and-hold at the recording's own rate, ~10 Hz for ExtMarker;
    :func:`medrob_gym.signals.causal.hold`), never a value interpolated towards a later
    sample. Its true age, ``latency_steps / sample_rate_hz`` plus the time since that sample,
    is the observation's last entry and ``info["measurement_age_ms"]``. The ground truth that
    scores the beam stays the recording interpolated onto the env grid. Synthetic breathing
    is sampled at the env rate, so there the held value is the sample itself and the age is
    exactly the (rounded) latency -- unless ``synthetic_rate_hz`` records the patients at a
    tracker's rate (e.g. 10 Hz), which measures them exactly as recordings are measured.
    With ``causal=False`` (``MedRob/Tracking-v0``) a recording is interpolated onto the grid
    and measured there: an interpolated point uses the later recorded sample (up to one
    recording period after its time), so the effective latency is shorter than nominal and
    scores on recordings are optimistic.

    Timing (``L = latency_steps``; ``y`` target, ``m = y + noise`` measurements, ``b`` beam):
    the decision of step ``k`` sees ``m[k-L-history .. k-L]`` (newest: ``m[k-L]``,
    ``info["measurement_mm"]``), its command moves the beam to ``b[k]`` and the reward compares
    ``b[k]`` with ``y[k]``: the command acts one latency after its newest measurement. An
    oracle commanding ``y[k]`` gets reward 0; at ``latency_ms=0`` and ``noise_mm=0`` holding the
    newest measurement is exact.

    ## Action Space

    ``Box(-1, 1, (axes,), float32)``: the predicted target position one latency ahead, as an
    offset from the newest measurement in units of ``scale_mm``:
    ``command_mm = measurement_mm + action * scale_mm``. ``scale_mm`` = ``action_scale_mm``
    or, by default, ``max(10 mm, latency * 80 mm/s)`` (10 mm at the defaults). Finite actions
    are not clipped by ``step``; :meth:`prediction_to_action` clips to the box. The beam moves
    towards the command by at most ``max_speed_mm_s / sample_rate_hz`` per axis and step.

    ``step`` takes an array (or list) of exactly ``(axes,)`` numbers; any other shape or type,
    and any NaN or ±inf entry, raises :class:`~medrob_gym.errors.InvalidArgumentError` before
    the env changes (the episode goes on as if the call had not been made). The same holds
    for :meth:`prediction_to_action` and :meth:`action_to_prediction`.

    | Num | Action                                   | Min | Max | Unit         |
    |-----|------------------------------------------|-----|-----|--------------|
    | j   | predicted target - newest measurement, axis j (SI, AP, LR) | -1 | 1 | scale_mm |

    ## Observation Space

    ``Box(-inf, inf, ((history + 1) * axes,), float32)`` (not clipped), all in units of
    ``scale_mm``, relative to the newest measurement ``m[k-L]`` (so the observation is
    translation invariant and well scaled for RL):

    | Num                  | Observation                                  | Unit     |
    |----------------------|----------------------------------------------|----------|
    | (i, j), i < history  | ``m[k-L-history+i] - m[k-L]`` on axis j (oldest first) | scale_mm |
    | (history, j)         | robot (beam) position ``b[k-1] - m[k-L]`` on axis j   | scale_mm |
    | last (causal only)   | age of ``m[k-L]`` at the decision                      | sample periods (``1 / sample_rate_hz``) |

    Flattened row-major: index ``i * axes + j``; with ``causal=True`` one more entry at the
    end (index ``(history + 1) * axes``): the newest measurement's age in env sample periods,
    ``latency_steps`` + (time since its recorded sample) ``* sample_rate_hz`` (3.0 for
    synthetic breathing at the defaults; 3 to 6 for ExtMarker at 26 Hz).

    ## Rewards

    ``reward = -min(|y[k] - b[k]|, max_error_mm)`` (Euclidean error in mm), so it lies in
    ``[-max_error_mm, 0]`` = ``[-50, 0]`` at the defaults; 0 means the beam is on the target.
    ``info`` holds ``target_mm`` (``(axes,)``), ``abs_error_mm`` (the Euclidean error),
    ``no_prediction_error_mm`` (the error of holding the newest measurement on this step) and
    ``measurement_mm`` (the newest measurement for the *next* decision; at reset: for the
    first) and, with ``causal=True``, ``measurement_age_ms`` (that measurement's age, ms). Its arrays are the caller's: rows of per-episode copies made for info alone, so
    writing into one changes nothing the env does or reports. The beam is
    ``env.unwrapped.beam_mm``. :meth:`episode_metrics` gives ``rmse_mm``,
    ``relative_rms`` (RMS error / RMS error of no prediction on the same steps), ...

    ## Starting State

    The beam starts at the newest measurement; the first decision already has ``history``
    older measurements. Synthetic breathing starts at a random point of a cycle.

    ## Episode End

    No termination. Truncation after ``episode_s`` seconds (``round(episode_s *
    sample_rate_hz)`` steps, 1560 at the defaults, ``env.unwrapped.max_episode_steps``), or
    earlier when a real trace ends: the env truncates itself. ``gym.make`` wraps it in a
    TimeLimit of exactly that length, so ``env.spec.max_episode_steps`` is right for every
    ``episode_s`` and ``sample_rate_hz`` (the id registers no fixed number, which would cut
    longer episodes short; see :mod:`medrob_gym.envs._time_limit`);
    ``gym.make(..., max_episode_steps=N)`` ends episodes after at most ``N`` steps.

    ## Arguments

    ```python
    gym.make("MedRob/Tracking-v0", dataset="extmarker", axes=3, latency_ms=200.0)
    ```

    | argument         | default       | meaning                                                    |
    |------------------|---------------|------------------------------------------------------------|
    | `dataset`        | `"synthetic"` | `"synthetic"`, `"extmarker"`, or path(s) to trace files/folders |
    | `axes`           | `1`           | 1: SI (traces: projected on their principal axis); 3: SI, AP, LR (traces: x, y, z minus mean) |
    | `latency_ms`     | `115.0`       | system latency (ms), rounded to whole samples; 0-2000      |
    | `sample_rate_hz` | `26.0`        | measurement and control rate (Hz), one step per sample; 1-1000 |
    | `noise_mm`       | `0.2`         | std of the Gaussian measurement noise (mm); 0-100          |
    | `history`        | `16`          | number of older measurements in the observation; 1-1000    |
    | `max_speed_mm_s` | `200.0`       | robot speed limit per axis (mm/s), up to 1e6; None: unlimited |
    | `action_scale_mm`| `None`        | mm per action unit, 0.01-1e4; None: max(10, latency_s * 80) |
    | `max_error_mm`   | `50.0`        | the error at which the reward is clipped (mm); up to 1e6   |
    | `episode_s`      | `60.0`        | episode length (s); at least one sample, at most 86400     |
    | `breathing`      | `None`        | synthetic: a prior each patient's model is drawn from, `"literature"` (None) or `"extmarker"` (calibrated to the train recordings), or one fixed BreathingModel |
    | `synthetic_patients` | `64`      | synthetic: episodes are windows of this many (1-1024) 10-min patients; None: a fresh pattern each episode |
    | `synthetic_rate_hz` | `None`     | synthetic: the bank is recorded at this rate (1-1000 Hz) and measured as recordings are (v1: held samples, e.g. 10 as ExtMarker); None: every grid sample |
    | `causal`         | `False`       | v1 (registered with `True`): measurements are held recorded samples; their age is observed |
    | `split`          | `None`        | None, `"train"` or `"test"`: disjoint synthetic patients / bundled recording sessions |
    | `render_mode`    | `None`        | None or `"rgb_array"` (target, measurements, beam over time) |

    Limits: each range above is inclusive; beyond it (or with a wrong type, e.g.
    ``dataset=123``) the constructor raises :class:`~medrob_gym.errors.InvalidArgumentError`
    naming the argument and its limit. So does a combination whose precomputed arrays would
    exceed 1 GiB (an episode's observation table, ``(steps + 1) * (history + 1) * axes``
    float32 values, or the synthetic bank, ``synthetic_patients * max(600 s, episode) *
    sample_rate_hz * axes`` samples), e.g. ``episode_s=3600, sample_rate_hz=1000,
    history=1000``. With real traces an episode ends with its trace, so ``episode_s`` may
    exceed them (``episode_s=86400``: whole traces).

    ``split`` (:mod:`medrob_gym.signals.splits`): ``"train"`` and ``"test"`` draw the synthetic
    bank from two disjoint seed streams (no patient in both) and take the bundled recordings by
    recording session (``"test"``: sessions 201205101522 and 201205101536, 6 files); the
    episode of ``reset(seed=s)`` is drawn from ``split_rng(split, s)``. User traces have no
    split (``split`` must be None). ``reset(options={"trace": k})`` plays trace ``k`` of
    ``trace_names`` (start drawn; the whole trace when it fits in ``episode_s``), which is how
    the leaderboard scores every test recording once. ``trace`` is the only reset option:
    ``options`` other than None or a dict, an unknown key, or a ``k`` that is not an int in
    ``0 .. len(trace_names) - 1`` raise :class:`~medrob_gym.errors.InvalidArgumentError`.

    Also available on the unwrapped env: ``sample_rate_hz``, ``latency_steps``, ``scale_mm``,
    ``max_episode_steps``, ``params`` (:class:`~medrob_gym.envs._tracking_core.TrackingParams`).

    ## Version History

    * v1: causal measurements from recorded traces (sample-and-hold of the newest recorded
      sample at or before the measurement time instead of interpolation, which looked up to
      one recording period into the future); the observation gains the measurement age (one
      entry, sample periods) and ``info`` gains ``measurement_age_ms`` (``causal=True``).
      Synthetic episodes are the same as v0 apart from the extra observation entry.
    * v0: initial version (``split``, the ``trace`` reset option, the ``breathing`` priors
      and ``synthetic_rate_hz`` added later; their defaults keep every v0 and v1 number).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 26}  # noqa: RUF012 (gymnasium convention)

    @checked_keywords
    def __init__(
        self,
        dataset: str | Path | Sequence[str | Path] = "synthetic",
        axes: int = 1,
        latency_ms: float = 115.0,
        sample_rate_hz: float = 26.0,
        noise_mm: float = 0.2,
        history: int = 16,
        max_speed_mm_s: float | None = 200.0,
        action_scale_mm: float | None = None,
        max_error_mm: float = 50.0,
        episode_s: float = 60.0,
        breathing: BreathingModel | BreathingPrior | str | None = None,
        synthetic_patients: int | None = 64,
        synthetic_rate_hz: float | None = None,
        render_mode: str | None = None,
        causal: bool = False,
        split: str | None = None,
    ) -> None:
        self.params = TrackingParams.pick(locals())
        self.render_mode = check_render_mode(render_mode, self.metadata["render_modes"])
        self._figure: SeriesFigure | None = None  # render()'s figure, made at the first frame
        self.dataset = dataset
        self.breathing = breathing
        self._traces = load_episode_traces(
            dataset,
            self.params,
            synthetic_patients_n=synthetic_patients,
            breathing=breathing,
            split=split,
            synthetic_rate_hz=synthetic_rate_hz,
        )
        self.split = split
        p = self.params
        longest = longest_episode(p, self._traces)
        check_buffer(
            p.episode_bytes(longest),
            "episode_s",
            f"an episode of {longest} steps with {p.obs_dim}-value observations",
            "shorten episode_s or lower sample_rate_hz or history",
        )
        self.sample_rate_hz = float(p.sample_rate_hz)
        self.latency_steps = p.latency_steps
        self.scale_mm = p.scale_mm
        #: steps of a full-length episode (a real trace may end earlier)
        self.max_episode_steps: int = p.n_steps
        self.metadata = {**self.metadata, "render_fps": max(1, round(self.sample_rate_hz))}
        self._act_shape: tuple[int, ...] = (p.axes,)
        self.action_space = spaces.Box(-1.0, 1.0, (p.axes,), np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, (p.obs_dim,), np.float32)
        self._n = 0
        self._i = 0
        self._kd = p.history * p.axes
        self._causal = p.causal
        #: the id this env's behaviour is registered under
        self.version_id = "MedRob/Tracking-v1" if p.causal else "MedRob/Tracking-v0"
        self._record = render_mode == "rgb_array"  # keep the beam history only for rendering
        self._empty()

    def _empty(self) -> None:
        d = self.params.axes
        self._target_mm = self._info_target = np.zeros((1, d))
        self._newest_mm = self._info_newest = np.zeros((2, d))
        self._target_u = np.zeros((1, d))
        self._newest_u = np.zeros((2, d))
        self._nopred = np.zeros(1)
        self._nopred_list: list[float] = [0.0]
        self._abs_err = np.zeros(1)
        self._beam_hist = np.zeros((1, d))
        self._beam = np.zeros(d)
        self._age_ms: list[float] = [0.0, 0.0]
        self._obs = np.zeros((2, self.params.obs_dim), np.float32)
        self._obs_gap = self._obs[:, self._kd : self._kd + d]

    # -- gymnasium API ---------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Float32Array, dict[str, Any]]:
        super().reset(seed=seed)
        p = self.params
        trace = check_trace_option(options, self._traces)
        draws = episode_rng(self.split, seed, self.np_random)
        ep = prepare_episode(*make_episode(p, self._traces, draws, self.breathing, trace), p)
        # the whole episode is precomputed: a step only indexes these arrays
        self._n = n = ep.n
        self._i = 0
        self._target_mm, self._target_u = ep.target_mm, ep.target_u
        self._newest_mm, self._newest_u = ep.newest_mm, ep.newest_u
        # info hands out rows of these copies, made once per episode (a copy per step costs
        # ~0.4 µs of a ~5 µs step): each row is handed out once, and nothing in the env reads
        # them, so writing into an info array changes nothing the env does or reports
        self._info_target = ep.target_mm.copy()
        self._info_newest = ep.newest_mm.copy()
        self._nopred = ep.no_prediction_mm
        self._nopred_list = self._nopred.tolist()
        win = windows(ep.measured_f32, p)[: n + 1]
        # gaps: written per step
        self._obs = observation(win, np.zeros((n + 1, p.axes)), p, ep.age_steps)
        self._obs_gap = self._obs[:, self._kd : self._kd + p.axes]
        self._age_ms = (ep.age_steps * (1e3 * p.dt_s)).tolist()
        self._abs_err = np.zeros(n)
        self._beam_hist = np.zeros((n, p.axes))
        self._beam = self._newest_u[0].copy()
        info: dict[str, Any] = {"measurement_mm": self._info_newest[0]}
        if self._causal:
            info["measurement_age_ms"] = self._age_ms[0]
        return self._obs[0], info

    def step(self, action: ArrayLike) -> tuple[Float32Array, float, bool, bool, dict[str, Any]]:
        action = check_action(action, self._act_shape)  # before anything changes
        i = self._i
        if i >= self._n:
            raise RuntimeError(
                "TrackingEnv.step() called before reset() or after the episode ended; call reset()"
            )
        p = self.params
        beam, gap, error = transition(
            self._beam, action, self._newest_u[i], self._target_u[i], self._newest_u[i + 1], p
        )
        self._beam = beam
        # the task (as _tracking_core.reward): reward = -min(|error| in mm, max_error_mm)
        distance = math.sqrt(error.dot(error)) * p.scale_mm
        self._abs_err[i] = distance
        if self._record:
            self._beam_hist[i] = beam
        i += 1
        self._i = i
        self._obs_gap[i] = gap
        info = {  # rows of the per-episode info copies (see reset)
            "measurement_mm": self._info_newest[i],
            "target_mm": self._info_target[i - 1],
            "abs_error_mm": distance,
            "no_prediction_error_mm": self._nopred_list[i - 1],
        }
        if self._causal:
            info["measurement_age_ms"] = self._age_ms[i]
        rew = -distance if distance < p.max_error_mm else p.max_error_mm_neg
        return self._obs[i], rew, False, i >= self._n, info

    @property
    def trace_names(self) -> tuple[str, ...]:
        """The names of the traces episodes are cut from, in the order ``reset(options=
        {"trace": k})`` indexes them (empty for ``synthetic_patients=None``)."""
        return trace_names(self._traces)

    @property
    def beam_mm(self) -> FloatArray:
        """The beam (robot) position now, mm ``(axes,)``."""
        return self._beam * self.params.scale_mm

    def render(self) -> NDArray[np.uint8] | None:  # type: ignore[override]
        if self.render_mode != "rgb_array":
            return None
        if self._n == 0:  # no episode yet: not a blank frame, the same error as a step's
            raise RuntimeError("TrackingEnv.render() called before reset(); call reset()")
        if self._figure is None:
            self._figure = SeriesFigure()
        i, dt = self._i, 1.0 / self.sample_rate_hz
        lo = max(0, i - int(10 * self.sample_rate_hz))  # the last 10 s
        t = np.arange(lo, max(i, lo + 1)) * dt
        ax = _AXIS_NAMES[0]
        series = {
            f"target {ax}": self._target_mm[lo:i, 0],
            f"measured {ax} (delayed {self.latency_steps * dt * 1e3:.0f} ms)": self._newest_mm[
                lo:i, 0
            ],
            f"beam {ax}": self._beam_hist[lo:i, 0] * self.scale_mm,
        }
        m = self.episode_metrics()
        title = f"{self.version_id}  t={i * dt:.1f} s  RMSE={m['rmse_mm']:.2f} mm"
        return self._figure.draw(t, series, title=title)

    def close(self) -> None:
        self._figure = None  # frees render()'s figure (a later render() makes a new one)
        super().close()

    def __setstate__(self, state: dict[str, Any]) -> None:
        # pickling copies numpy views as separate arrays: rebuild the views into the tables
        self.__dict__.update(state)
        self._obs_gap = self._obs[:, self._kd : self._kd + self.params.axes]

    # -- contracts ---------------------------------------------------------------------
    def prediction_to_action(self, pred_mm: ArrayLike) -> Float32Array:
        """The action that commands ``pred_mm`` (predicted target one latency ahead, mm).

        Uses the newest measurement of the current decision; clipped to the action box.
        ``pred_mm`` must be ``(axes,)`` finite numbers (InvalidArgumentError otherwise).
        """
        pred = check_action(pred_mm, self._act_shape, "pred_mm")
        return offset_action(pred, self._newest_mm[self._i], self.scale_mm, self._act_shape)

    def action_to_prediction(self, action: ArrayLike) -> FloatArray:
        """The commanded position (mm) that ``action`` stands for at the current decision."""
        a = check_action(action, self._act_shape)
        return self._newest_mm[self._i] + np.asarray(a, dtype=np.float64) * self.scale_mm

    def episode_metrics(self) -> dict[str, float]:
        """``rmse_mm``, ``relative_rms``, ``no_prediction_rmse_mm``, ``mean/max/p95_abs_error_mm``,
        ``steps`` of the episode so far (reset clears them)."""
        return episode_metrics_from(self._abs_err[: self._i], self._nopred[: self._i])


#: ``gym.make``'s entry point: the env in a TimeLimit of its own episode length
make_env = own_time_limit(TrackingEnv)
