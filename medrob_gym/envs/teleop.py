"""``MedRob/Teleop-v0`` and ``-v1``: master-replicator teleoperation with tremor, motion scaling and lag."""

from __future__ import annotations

import copy
import inspect
import os
import sys
from typing import Any

import mujoco
import numpy as np
from gymnasium import spaces, utils
from gymnasium.envs.mujoco.mujoco_env import MujocoEnv
from scipy import signal

from medrob_gym._validation import check_choice, check_int, did_you_mean, unknown_argument_error
from medrob_gym.envs._checks import (
    check_action,
    check_count,
    check_instance,
    check_limit,
    check_render_mode,
    check_reset_options,
)
from medrob_gym.envs.task import offset_action
from medrob_gym.errors import InvalidArgumentError
from medrob_gym.models.dynamics import PlanarArm
from medrob_gym.signals.splits import SPLITS, episode_rng
from medrob_gym.teleop.channel import TeleopChannel
from medrob_gym.teleop.controller import SCALAR, ReplicatorController
from medrob_gym.teleop.master import MasterParams, MasterSimulator
from medrob_gym.teleop.transition import (
    OBS_CLIP,
    TREMOR_BAND_HZ,
    TeleopParams,
    band_sos,
    clip_action,
    command,
    live_observation,
    outcome,
)
from medrob_gym.typing import Float32Array, FloatArray

__all__ = ["OBS_CLIP", "TREMOR_BAND_HZ", "MasterFeed", "TeleopEnv", "band_rms", "replicator_arm"]

#: home tip position of the replicator in the arm's (x, z) plane (mm); the workspace centre
HOME_MM = (300.0, -150.0)
_BLOCK = 1024  # master samples generated at a time
#: keyword arguments passed on to gymnasium's MujocoEnv (rendering only)
_MUJOCO_KWARGS = ("default_camera_config", "max_geom", "visual_options")
#: the ``default_camera_config`` keys (attributes of ``mujoco.MjvCamera``) that take an integer
_CAMERA_INT_KEYS = ("type", "fixedcamid", "trackbodyid", "orthographic")
#: the scene around the generated arm (assets and world elements): a checker floor under the
#: arm, a sky gradient, a light from the camera's side, and a mocap marker (a green cross, a
#: little in front of the arm so that the red tip cannot hide it) at the intended (scaled,
#: tremor-free) master position; the camera "task" frames the workspace
_SCENE_ASSETS = """  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.55 0.65 0.8" rgb2="0.1 0.12 0.16"
      width="64" height="64"/>
    <texture name="floor" type="2d" builtin="checker" rgb1="0.32 0.34 0.38" rgb2="0.22 0.24 0.27"
      width="256" height="256"/>
    <material name="floor" texture="floor" texrepeat="8 8" reflectance="0.1"/>
  </asset>
"""
_SCENE_BODIES = """    <light name="key" pos="0.3 -1.2 0.6" dir="0 1 -0.5" diffuse="0.7 0.7 0.7"/>
    <geom name="floor" type="plane" pos="0.2 0.4 -0.5" size="1.5 1.5 0.05" material="floor"
      contype="0" conaffinity="0"/>
    <camera name="task" pos="0.16 -0.8 -0.1" xyaxes="1 0 0 0 0 1" fovy="45"/>
    <body name="intended" mocap="true" pos="0.3 0 -0.15">
      <site name="intended" pos="0 -0.03 0" size="0.008" rgba="0.1 0.9 0.3 1"/>
      <site name="intended_h" type="box" pos="0 -0.03 0" size="0.035 0.001 0.002"
        rgba="0.1 0.9 0.3 1"/>
      <site name="intended_v" type="box" pos="0 -0.03 0" size="0.002 0.001 0.035"
        rgba="0.1 0.9 0.3 1"/>
    </body>"""


def replicator_arm(links: int = 2) -> PlanarArm:
    """The replicator's analytic model: a light 2- or 3-link arm (SI units)."""
    check_choice(links, "links", (2, 3))
    if links == 2:
        return PlanarArm(lengths=(0.25, 0.20), masses=(0.6, 0.4), damping=0.05)
    return PlanarArm(lengths=(0.20, 0.15, 0.10), masses=(0.5, 0.35, 0.2), damping=0.05)


def band_rms(x: FloatArray, sample_rate_hz: float, band_hz: tuple[float, float]) -> float:
    """RMS (same unit as ``x``) of the (T, d) signal ``x`` in ``band_hz``, summed over axes.

    From the Welch PSD (``scipy.signal.welch``, Hann windows of ``min(256, T)`` samples, 50 %
    overlap, linear detrend): ``sqrt(sum_axes sum_{f in band} PSD(f) * df)``. Below 256
    samples the windows shrink to T (coarser bins); 0 below 8 samples.
    """
    if x.shape[0] < 8:
        return 0.0
    f, p = signal.welch(
        x, fs=sample_rate_hz, nperseg=min(256, x.shape[0]), axis=0, detrend="linear"
    )
    m = (f >= band_hz[0]) & (f <= band_hz[1])
    return float(np.sqrt(np.sum(p[m]) * (f[1] - f[0])))


class MasterFeed:
    """The master side of a Teleop episode: the simulated master through the channel, and
    everything per step that depends only on them, precomputed block by block.

    :class:`TeleopEnv` is one; :class:`~medrob_gym.envs.teleop_vector.TeleopVectorEnv` holds
    one per sub-env (:meth:`like`), so both draw the same episodes from the same seeds.
    """

    master: MasterSimulator
    channel: TeleopChannel
    scale: float
    workspace_mm: float
    action_scale_mm: float
    history: int
    sample_rate_hz: float
    _home: FloatArray
    _hist_idx: Any
    #: keep the error split as a list of lists (the single env) or as array blocks
    _split_as_list = True

    @classmethod
    def like(cls, env: TeleopEnv) -> MasterFeed:
        """A feed of its own (a copy of the env's master and channel) with ``env``'s constants."""
        feed = cls()
        feed._split_as_list = False
        feed.master = copy.deepcopy(env.master)
        feed.channel = copy.deepcopy(env.channel)
        for name in ("scale", "workspace_mm", "action_scale_mm", "history", "sample_rate_hz"):
            setattr(feed, name, getattr(env, name))
        feed._home = env._home
        feed._hist_idx = env._hist_idx
        return feed

    def start(self, draws: np.random.Generator, samples: int) -> None:
        """A new episode from ``draws`` (two seeds: master, channel), ``samples`` long at least."""
        seeds = draws.integers(0, 2**63 - 1, size=2)
        self.master.reset(int(seeds[0]))
        self.channel.reset(int(seeds[1]))
        self._reset_buffers()
        while self._intended.shape[0] < samples:
            self._extend()

    def _reset_buffers(self) -> None:
        self._intended = np.zeros((0, 2))  # scaled intended, replicator frame (mm)
        self._measured = np.zeros((0, 2))  # scaled measured (undelayed) master (mm)
        self._received = np.zeros((0, 2))  # newest received packet at each step (mm)
        self._recv_idx = np.zeros(0, dtype=np.int64)
        self._tip_log = np.zeros((0, 2))
        self._feat = np.zeros((0, 2 * self.history + 1), dtype=np.float32)
        self._split: list[list[float]] = []  # per step: master age (ms), lag, tremor error (mm)
        self._split_blocks: list[FloatArray] = []  # the same as arrays (vector env feeds)
        self._n = 0  # decisions taken in this episode
        self._k = 0  # master sample index of "now"

    def _extend(self) -> None:
        """Simulate the next block of the master, push it through the channel, and precompute
        everything per step that depends only on the master and the channel (the master part
        of the observation, the error split), so that step() only indexes."""
        block = self.master.generate(_BLOCK)
        idx, recv = self.channel.transmit(block.measured_mm)
        s = self.scale
        k0 = self._intended.shape[0]
        self._intended = np.concatenate([self._intended, self._home + s * block.intended_mm])
        self._measured = np.concatenate([self._measured, self._home + s * block.measured_mm])
        self._received = np.concatenate([self._received, self._home + recv])
        self._recv_idx = np.concatenate([self._recv_idx, idx])
        self._tip_log = np.concatenate([self._tip_log, np.zeros((_BLOCK, 2))])
        ks = np.arange(k0, k0 + _BLOCK)
        m = self._received[ks]
        hist = self._received[np.maximum(ks[:, None] - self._hist_idx, 0)]  # (B, h-1, 2)
        feat = np.empty((_BLOCK, 2 * self.history + 1))
        feat[:, 0:2] = (m - self._home) / self.workspace_mm
        feat[:, 2 : 2 * self.history] = ((hist - m[:, None, :]) / self.action_scale_mm).reshape(
            _BLOCK, -1
        )
        age = ks - idx
        feat[:, -1] = age / (0.5 * self.sample_rate_hz)
        np.clip(feat, -OBS_CLIP, OBS_CLIP, out=feat)
        i_sent = self._intended[idx]
        split = np.stack(
            [
                age * 1e3 / self.sample_rate_hz,
                np.linalg.norm(i_sent - self._intended[ks], axis=1),
                np.linalg.norm(m - i_sent, axis=1),
            ],
            axis=1,
        )
        self._feat = np.concatenate([self._feat, feat.astype(np.float32)])
        if self._split_as_list:  # the single env indexes one step at a time: plain floats
            self._split = self._split + split.tolist()
        else:
            self._split_blocks.append(split)


class TeleopEnv(MujocoEnv, utils.EzPickle, MasterFeed):
    """
    ## Description

    A surgeon moves the master; a MuJoCo replicator arm must reproduce the *intended* motion,
    scaled down (``scale``, 0.2 = 5:1 as the dVRK default), although the master signal reaches
    it ``delay_ms`` (+ jitter) late and carries physiological tremor. The master
    (:mod:`medrob_gym.teleop.master`) produces minimum-jerk reaches between random targets in a
    ±30 mm square (power < 2 Hz) plus 8-12 Hz tremor of ``tremor_um`` RMS with slowly drifting
    frequency, amplitude and harmonics, plus ``noise_um`` sensor noise. The channel
    (:mod:`medrob_gym.teleop.channel`) scales, delays (fixed + U(0, jitter) per packet), loses
    packets with probability ``loss_prob`` and holds the newest packet. The replicator is the
    MuJoCo model of :func:`replicator_arm` (``PlanarArm.to_mjcf()``, 2 or 3 links moving in a
    vertical plane under gravity) driven by joint torques from
    :class:`~medrob_gym.teleop.controller.ReplicatorController` (setpoint -> closed-form IK ->
    PD + gravity compensation, 8 Hz bandwidth) or, with ``control_mode="torque"``, by the
    action directly.

    One step is one control period ``dt = 1 / sample_rate_hz`` (5 ms; ``frame_skip`` MuJoCo
    steps of ``dt / frame_skip``). Positions are in mm in the arm's (x, z) plane; the
    workspace centre (the replicator's home tip position) is ``HOME_MM`` = (300, -150) mm.

    Timing: the decision of step ``k`` sees the newest packet received by step ``k``
    (``info["master_mm"]``, sent ``info["master_age_ms"]`` ago); the torque is held for one
    period and the reward compares the tip at ``k + 1`` with the scaled intended master position
    at ``k + 1``. Passthrough therefore lags by ``delay + 1`` period plus the replicator's own
    response; compensators predict that far ahead (``env.unwrapped.latency_steps``).

    ## Action Space

    ``control_mode="setpoint"`` (default): ``Box(-1, 1, (2,), float32)``, the replicator's
    task-space setpoint relative to the newest master sample, in units of ``action_scale_mm``:
    ``setpoint_mm = master_mm + clip(action, -1, 1) * action_scale_mm``
    (:meth:`prediction_to_action` / :meth:`action_to_prediction` convert).

    | Num | Action                                  | Min | Max | Unit            |
    |-----|-----------------------------------------|-----|-----|-----------------|
    | 0   | setpoint x - newest master sample x     | -1  | 1   | action_scale_mm |
    | 1   | setpoint z - newest master sample z     | -1  | 1   | action_scale_mm |

    ``control_mode="torque"``: ``Box(-1, 1, (links,), float32)``, joint torques in units of
    ``torque_limit`` (N·m), no gravity compensation.

    Finite actions outside the box are clipped to it. ``step`` takes an array (or list) of
    exactly the action shape; another shape or type, and any NaN or ±inf entry, raise
    :class:`~medrob_gym.errors.InvalidArgumentError` before the env changes (the episode goes
    on as if the call had not been made). :meth:`prediction_to_action` and
    :meth:`action_to_prediction` check their inputs the same way.

    ## Observation Space

    ``Box(-10, 10, (2 * history + 5 + 3 * links,), float32)`` (31 values for 2 links), every
    entry O(1) and clipped to ±10 (``m`` = the newest master sample, ``S`` =
    ``history_stride``, ``a`` = ``action_scale_mm``, ``w`` = ``scale * 30 mm``, the
    replicator's workspace half-width):

    | Num                | Observation                                             | Unit      |
    |--------------------|---------------------------------------------------------|-----------|
    | 0, 1               | ``m - HOME_MM`` (x, z)                                  | w         |
    | 2 .. 2h-1          | received master ``S i`` steps ago minus ``m``, i = 1..h-1 (x, z) | a |
    | 2h, 2h+1           | tip position minus ``m``                                | a         |
    | 2h+2, 2h+3         | tip velocity                                            | 50 mm/s   |
    | 2h+4 ..            | ``cos q_j``, then ``sin q_j``                           | -         |
    | ..                 | joint velocities ``q̇_j``                                | 10 rad/s  |
    | last               | age of ``m`` (time since it was sent)                   | 500 ms    |

    ## Rewards

    ``reward = -tracking_weight * min(|e|, max_error_mm) - ctrl_cost_weight * |action|^2
    - tremor_weight * min(|B(e)|, max_error_mm)`` with ``e = tip - s * intended`` the error
    (mm) between the tip and the scaled, tremor-free intended master position *now*, ``|.|``
    the Euclidean norm and ``B`` a causal order-2 Butterworth band-pass of the tremor band
    6-16 Hz applied to ``e`` per axis since the reset (zero state;
    :mod:`medrob_gym.teleop.transition`): ``|B(e)|`` is the tremor that reaches the replicator
    tip (mm), ground truth the env knows and an agent does not. v0 has ``tremor_weight = 0``
    (tracking only; at the defaults the reward lies in ``[-20, 0]``); v1 has
    ``tremor_weight = 10`` (1 mm of tremor at the tip costs as much as 10 mm of tracking
    error: with the default tremor, passing the raw master on costs about as much tremor
    reward as tracking reward, a tremor canceller (``wflc``) a tenth of that).

    | term              | formula                                    | weight (argument)  | unit of the term |
    |-------------------|--------------------------------------------|--------------------|------------------|
    | `reward_tracking` | ``-w * min(norm(e), max_error_mm)``        | `tracking_weight`  | mm               |
    | `reward_ctrl`     | ``-w * sum(action**2)``                    | `ctrl_cost_weight` | action units²    |
    | `reward_tremor`   | ``-w * min(norm(B(e)), max_error_mm)``     | `tremor_weight`    | mm               |

    ``info``: ``master_mm`` (newest delayed scaled master sample, a measurement),
    ``master_age_ms``, ``tip_mm``, ``intended_mm`` (ground truth, not a measurement),
    ``error_mm`` (tip - intended, (2,)), ``tracking_error_mm`` (its norm), and its split:
    ``lag_error_mm`` = ``|s * intended(sent) - s * intended(now)|`` (what a perfect
    tremor-free passthrough of the newest packet would miss because of the delay) and
    ``tremor_error_mm`` = ``|m - s * intended(sent)|`` (tremor + noise in the newest packet),
    plus ``tremor_tip_mm`` (``|B(e)|``), ``reward_tracking``, ``reward_ctrl`` and
    ``reward_tremor`` (the three terms, summing to the reward). Every array in ``info`` is the caller's own
    copy.

    :meth:`episode_metrics`: ``rmse_mm``, ``relative_rms`` (RMSE / RMSE of holding the newest
    master sample, on the same steps), ``tremor_reduction_pct`` = ``100 (1 - B(tip - s I) /
    B(s M - s I))`` where ``B`` is the RMS in the 6-16 Hz band (:func:`band_rms`: Welch PSD),
    ``I`` the intended and ``M`` the measured (raw, undelayed) master; it is the tremor
    amplitude left on the replicator relative to the tremor the surgeon produced (> 0: less
    tremor; 100 %: none). Also ``tip_band_rms_mm``, ``master_band_rms_mm``,
    ``lag_rmse_mm``, ``max_error_mm``, ``steps``.

    ## Starting State

    The master is simulated from ``warmup`` samples before the first decision, so the channel
    is full. The arm starts at rest with its tip on the newest received master sample.

    ## Episode End

    No termination. Truncation after 2000 steps by the TimeLimit of the registration: 10 s at
    the default 200 Hz, 2 s at ``sample_rate_hz=1000`` (``gym.make(..., max_episode_steps=N)``
    for another length).

    ## Arguments

    ```python
    gym.make("MedRob/Teleop-v0", delay_ms=200.0, tremor_um=150.0, links=3)
    gym.make("MedRob/Teleop-v1")  # the same with tremor_weight=10.0
    ```

    | argument           | default      | meaning                                              |
    |--------------------|--------------|------------------------------------------------------|
    | `delay_ms`         | `100.0`      | fixed one-way delay (ms), 0-500                      |
    | `jitter_ms`        | `10.0`       | extra delay U(0, jitter_ms) per packet (ms), 0-500   |
    | `loss_prob`        | `0.0`        | packet loss probability (hold-last), 0-0.9           |
    | `tremor_um`        | `100.0`      | RMS tremor magnitude at the master (µm), 0-10000     |
    | `noise_um`         | `5.0`        | master sensor noise, RMS per axis (µm), 0-10000      |
    | `scale`            | `0.2`        | motion scaling replicator / master, (0, 2]           |
    | `links`            | `2`          | 2 or 3 (3: tool link held vertical by the IK)        |
    | `control_mode`     | `"setpoint"` | `"setpoint"` or `"torque"`                           |
    | `sample_rate_hz`   | `200.0`      | control (= master sample = packet) rate (Hz), ≤ 2000 and > 2 × the highest tremor harmonic (72 Hz by default) |
    | `frame_skip`       | `2`          | MuJoCo steps per control step, 1-100                 |
    | `history`          | `10`         | received master samples in the observation, 1-100    |
    | `history_stride`   | `2`          | steps between them, 1-100                            |
    | `action_scale_mm`  | `None`       | mm per action unit, (0, 1000]; None: max(2, 40 mm/s * (delay + jitter)) |
    | `torque_limit`     | `20.0`       | motor limit (N·m), also the torque action unit, (0, 1000] |
    | `tracking_weight`  | `1.0`        | weight of the tracking term of the reward, 0-1e6     |
    | `ctrl_cost_weight` | `0.0`        | weight of ``|action|^2``, 0-1e6                       |
    | `tremor_weight`    | `0.0`        | weight of the tremor term (per mm), 0-1e6; v1 registers 10.0 |
    | `max_error_mm`     | `20.0`       | the error at which the tracking term is clipped (mm), (0, 1e6] |
    | `master_params`    | `None`       | a full MasterParams (overrides tremor_um, noise_um; the same limits) |
    | `split`            | `None`       | None, `"train"` or `"test"`: disjoint master, tremor and channel draws |
    | `render_mode`      | `None`       | None, `"rgb_array"` (headless with MUJOCO_GL=egl), `"human"`, `"depth_array"` |
    | `width`            | `480`        | rendered image width (pixels), 1-4096                |
    | `height`           | `480`        | rendered image height (pixels), 1-4096               |

    Limits: beyond a range above, or with a wrong type (e.g. ``links=2.0``,
    ``master_params={}``), the constructor raises
    :class:`~medrob_gym.errors.InvalidArgumentError` naming the argument and its limit; so
    does an unknown keyword argument (the only extra ones, passed on to gymnasium's
    ``MujocoEnv``, are ``default_camera_config``, ``max_geom`` and ``visual_options``), and
    a ``render_mode`` not in the table (e.g. ``"ansi"``), before any rendering is tried.
    ``reset`` takes no options: ``options`` other than None or ``{}`` raise
    InvalidArgumentError; a ``step`` before the first ``reset`` raises ``RuntimeError`` (through
    ``gym.make``, Gymnasium's ``OrderEnforcing`` wrapper raises its ``ResetNeeded`` first).

    Rendering (camera ``task``): the arm over a checker floor, lit from the camera's side, the
    tip in red and a green cross at the intended (scaled, tremor-free) master position.

    Also on the unwrapped env: ``sample_rate_hz``, ``latency_steps`` (mean channel delay + 1
    step, rounded), ``action_scale_mm``, ``arm``, ``controller``, ``channel``, ``master``.

    ``split`` (:mod:`medrob_gym.signals.splits`): with ``"train"`` or ``"test"`` the master motion,
    tremor and channel of the episode reset with seed ``s`` are drawn from that split's own seed
    stream (``split_rng(split, s)``; an unseeded reset draws ``s`` from the env's generator), so
    no train draw is ever a test draw. ``None`` keeps the original draws.

    ## Version History

    * v0: initial version (``split`` added later; its default keeps every v0 number).
    * v1: ``tremor_weight=10``: the reward also penalises the tremor-band part of the tip
      error, so RL learns to cancel tremor (v0 rewards tracking only, where a canceller's
      phase lag can cost more than the tremor it removes). Everything else as v0.
    """

    metadata = {  # noqa: RUF012 (the gymnasium convention: a class attribute)
        "render_modes": ["human", "rgb_array", "depth_array"],
        "render_fps": 200,
    }

    def __init__(
        self,
        delay_ms: float = 100.0,
        jitter_ms: float = 10.0,
        loss_prob: float = 0.0,
        tremor_um: float = 100.0,
        noise_um: float = 5.0,
        scale: float = 0.2,
        links: int = 2,
        control_mode: str = "setpoint",
        sample_rate_hz: float = 200.0,
        frame_skip: int = 2,
        history: int = 10,
        history_stride: int = 2,
        action_scale_mm: float | None = None,
        torque_limit: float = 20.0,
        tracking_weight: float = 1.0,
        ctrl_cost_weight: float = 0.0,
        max_error_mm: float = 20.0,
        master_params: MasterParams | None = None,
        split: str | None = None,
        render_mode: str | None = None,
        width: int = 480,
        height: int = 480,
        tremor_weight: float = 0.0,
        **kwargs: Any,
    ) -> None:
        utils.EzPickle.__init__(
            self,
            delay_ms,
            jitter_ms,
            loss_prob,
            tremor_um,
            noise_um,
            scale,
            links,
            control_mode,
            sample_rate_hz,
            frame_skip,
            history,
            history_stride,
            action_scale_mm,
            torque_limit,
            tracking_weight,
            ctrl_cost_weight,
            max_error_mm,
            master_params,
            split,
            render_mode,
            width,
            height,
            tremor_weight,
            **kwargs,
        )
        # up front, as the other envs (MujocoEnv would accept any mode until render())
        check_render_mode(render_mode, self.metadata["render_modes"])
        if render_mode == "human":
            _check_display()
        self.split = None if split is None else check_choice(split, "split", SPLITS)
        self._reset_seed: int | None = None
        # the documented limits (docstring, "Arguments"); the channel and the master check
        # their own arguments again
        self.control_mode = check_choice(control_mode, "control_mode", ("setpoint", "torque"))
        self.links = check_choice(check_int(links, "links"), "links", (2, 3))
        check_limit(delay_ms, "delay_ms", 0.0, 500.0, unit="ms")
        check_limit(jitter_ms, "jitter_ms", 0.0, 500.0, unit="ms")
        check_limit(loss_prob, "loss_prob", 0.0, 0.9)
        check_limit(scale, "scale", 0.0, 2.0, open_low=True)
        rate = check_limit(sample_rate_hz, "sample_rate_hz", 50.0, 2000.0, unit="Hz")
        self.sample_rate_hz = rate
        frame_skip = check_count(frame_skip, "frame_skip", 1, 100)
        self.history = check_count(history, "history", 1, 100)
        self.history_stride = check_count(history_stride, "history_stride", 1, 100)
        self.torque_limit = check_limit(
            torque_limit, "torque_limit", 0.0, 1000.0, unit="N·m", open_low=True
        )
        self.tracking_weight = check_limit(tracking_weight, "tracking_weight", 0.0, 1e6)
        self.ctrl_cost_weight = check_limit(ctrl_cost_weight, "ctrl_cost_weight", 0.0, 1e6)
        self.tremor_weight = check_limit(tremor_weight, "tremor_weight", 0.0, 1e6)
        self.max_error_mm = check_limit(
            max_error_mm, "max_error_mm", 0.0, 1e6, unit="mm", open_low=True
        )
        check_count(width, "width", 1, 4096)
        check_count(height, "height", 1, 4096)
        unknown = sorted(set(kwargs) - set(_MUJOCO_KWARGS))
        if unknown:  # its own arguments and the ones it passes on to MujocoEnv
            own = inspect.signature(TeleopEnv.__init__).parameters
            known = [k for k, p in own.items() if k != "self" and p.kind != p.VAR_KEYWORD]
            raise unknown_argument_error(
                "TeleopEnv or its MujocoEnv", unknown[0], [*known, *_MUJOCO_KWARGS]
            )
        _check_mujoco_options(kwargs)
        check_instance(master_params, "master_params", MasterParams)
        if master_params is None:
            master_params = MasterParams(
                sample_rate_hz=rate,
                tremor_um=check_limit(tremor_um, "tremor_um", 0.0, 10_000.0, unit="µm"),
                noise_um=check_limit(noise_um, "noise_um", 0.0, 10_000.0, unit="µm"),
            )
        elif master_params.sample_rate_hz != rate or master_params.dims != 2:
            raise InvalidArgumentError(
                "master_params: needs dims=2 and sample_rate_hz equal to the env's "
                f"({rate} Hz), got dims={master_params.dims}, {master_params.sample_rate_hz} Hz"
            )
        else:
            check_limit(master_params.tremor_um, "master_params.tremor_um", 0.0, 10_000.0)
            check_limit(master_params.noise_um, "master_params.noise_um", 0.0, 10_000.0)
        self.master = MasterSimulator(master_params, seed=0)
        self.channel = TeleopChannel(
            scale=scale,
            delay_ms=delay_ms,
            jitter_ms=jitter_ms,
            loss_prob=loss_prob,
            sample_rate_hz=rate,
        )
        self.scale = self.channel.scale
        if action_scale_mm is None:
            action_scale_mm = max(
                2.0, 40.0 * (self.channel.delay_ms + self.channel.jitter_ms) / 1e3
            )
        self.action_scale_mm = check_limit(
            action_scale_mm, "action_scale_mm", 0.0, 1000.0, unit="mm", open_low=True
        )
        #: steps a compensator must predict: mean channel delay + the one control period
        self.latency_steps = round(self.channel.mean_delay_steps) + 1
        self.workspace_mm = self.scale * master_params.workspace_mm
        self.arm = replicator_arm(self.links)
        self._xml = self.arm.to_mjcf(
            timestep=1.0 / (rate * frame_skip),
            integrator="implicitfast",
            torque_limits=self.torque_limit,
            model_name="teleop_replicator",
            worldbody_extra=_SCENE_BODIES,
        ).replace("  <worldbody>", _SCENE_ASSETS + "  <worldbody>", 1)
        self.metadata = {**type(self).metadata, "render_fps": round(rate)}
        obs_size = 2 * self.history + 5 + 3 * self.links
        observation_space = spaces.Box(-OBS_CLIP, OBS_CLIP, (obs_size,), np.float32)
        # a MujocoEnv loads its model from a file; ours is generated, see _initialize_simulation
        MujocoEnv.__init__(
            self,
            __file__,
            frame_skip,
            observation_space=observation_space,
            render_mode=render_mode,
            width=width,
            height=height,
            camera_name="task",
            **kwargs,
        )
        self._tip_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, "tip")
        self._mocap = 0
        self._home = np.array(HOME_MM)
        self._q_home = self._ik_home()
        self.controller = ReplicatorController(
            self.arm,
            dt_s=self.dt,
            q_home=self._q_home,
            torque_limit=self.torque_limit,
        )
        #: every constant of one step (:mod:`medrob_gym.teleop.transition`, shared with the
        #: vector env)
        self.params = TeleopParams(
            law=self.controller.law,
            setpoint=self.control_mode == "setpoint",
            action_scale_mm=self.action_scale_mm,
            torque_limit=self.torque_limit,
            tracking_weight=self.tracking_weight,
            ctrl_cost_weight=self.ctrl_cost_weight,
            tremor_weight=self.tremor_weight,
            max_error_mm=self.max_error_mm,
            sos=band_sos(rate),
        )
        self._obs = np.zeros(obs_size, dtype=np.float32)
        self._hist_idx = np.arange(1, self.history) * self.history_stride
        self._warmup = self.channel.max_delay_steps + self.history * self.history_stride + 1
        self._reset_buffers()
        self._band = [0.0] * self.params.band_state_size

    # -- MujocoEnv plumbing -------------------------------------------------------------------
    def _initialize_simulation(self) -> tuple[mujoco.MjModel, mujoco.MjData]:
        model = mujoco.MjModel.from_xml_string(self._xml)
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, self.width)
        model.vis.global_.offheight = max(model.vis.global_.offheight, self.height)
        return model, mujoco.MjData(model)

    def _set_action_space(self) -> spaces.Box:
        n = 2 if self.control_mode == "setpoint" else self.links
        self._act_shape = (n,)
        self.action_space = spaces.Box(-1.0, 1.0, (n,), np.float32)
        return self.action_space

    def _ik_home(self) -> FloatArray:
        ctrl = ReplicatorController(self.arm, dt_s=self.dt, q_home=np.zeros(self.links))
        return ctrl.inverse_kinematics(self._home * 1e-3)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Float32Array, dict[str, Any]]:
        check_reset_options(options, "TeleopEnv")  # before anything changes
        self._reset_seed = seed  # reset_model draws the episode from the split's stream of it
        return super().reset(seed=seed, options=options)  # type: ignore[no-any-return]

    def reset_model(self) -> Float32Array:  # type: ignore[override]
        draws = episode_rng(self.split, self._reset_seed, self.np_random)
        self.start(draws, self._warmup + 2)
        self._band = [0.0] * self.params.band_state_size  # the tremor band-pass state
        self._k = self._warmup
        q0 = self.controller.inverse_kinematics(self._received[self._k] * 1e-3)
        self.set_state(q0, np.zeros(self.links))
        self.controller.reset(q0)
        return self._get_obs()

    # -- measurements ---------------------------------------------------------------------------
    @property
    def master_mm(self) -> FloatArray:
        """The newest received (delayed, scaled) master sample (mm), a copy."""
        return self._received[self._k].copy()

    def tip_mm(self) -> FloatArray:
        """Replicator tip position (x, z) (mm)."""
        p = self.data.site_xpos[self._tip_id]
        return np.array((p[0] * 1e3, p[2] * 1e3))

    def _get_obs(self) -> Float32Array:
        k = self._k
        px, _, pz = self.data.site_xpos[self._tip_id].tolist()  # plain floats (fast)
        live = live_observation(
            self.params,
            SCALAR,
            self.data.qpos.tolist(),
            self.data.qvel.tolist(),
            (px * 1e3, pz * 1e3),
            self._received[k].tolist(),
        )
        o = self._obs
        f = self._feat[k]
        h2 = 2 * self.history
        o[:h2] = f[:h2]
        o[h2:-1] = live
        o[-1] = f[-1]
        return o.copy()

    # -- action conversion -----------------------------------------------------------------------
    def prediction_to_action(self, setpoint_mm: FloatArray) -> Float32Array:
        """Action that commands the replicator's tip to ``setpoint_mm`` (x, z) (mm), clipped."""
        if self.control_mode != "setpoint":
            raise InvalidArgumentError("prediction_to_action: only with control_mode='setpoint'")
        sp = check_action(setpoint_mm, (2,), "setpoint_mm")
        return offset_action(sp, self._received[self._k], self.action_scale_mm, (2,))

    def action_to_prediction(self, action: FloatArray) -> FloatArray:
        """Setpoint (mm) that ``action`` commands at the current step (inverse of the above)."""
        if self.control_mode != "setpoint":
            raise InvalidArgumentError("action_to_prediction: only with control_mode='setpoint'")
        a = np.clip(np.asarray(check_action(action, (2,)), np.float64), -1.0, 1.0)
        return np.asarray(self._received[self._k] + a * self.action_scale_mm)

    # -- step -------------------------------------------------------------------------------------
    def step(  # type: ignore[override]
        self, action: Float32Array
    ) -> tuple[Float32Array, float, bool, bool, dict[str, Any]]:
        # checked before anything changes; then plain floats: numpy's per-call overhead
        # dominates for 2-3 numbers
        act = clip_action(SCALAR, check_action(action, self._act_shape).tolist())
        if not self._has_episode:
            raise RuntimeError("TeleopEnv.step() called before reset(); call reset()")
        ctrl = self.controller
        tau, ctrl.q_d_ = command(
            self.params,
            SCALAR,
            ctrl.q_d_,
            act,
            self._received[self._k].tolist(),
            self.data.qpos.tolist(),
            self.data.qvel.tolist(),
        )
        self.data.ctrl[:] = tau
        mujoco.mj_step(self.model, self.data, nstep=self.frame_skip)
        self._k += 1
        self._n += 1
        if self._k + 1 >= self._intended.shape[0]:
            self._extend()
        reward, info = self._get_rew(act)
        obs = self._get_obs()
        if self.render_mode == "human":
            self.render()
        return obs, reward, False, False, info

    def _get_rew(self, action: list[float]) -> tuple[float, dict[str, Any]]:
        k = self._k
        px, _, pz = self.data.site_xpos[self._tip_id].tolist()
        tip = self._tip_log[self._n - 1]
        tx, tz = px * 1e3, pz * 1e3
        tip[0] = tx
        tip[1] = tz
        intended = self._intended[k]
        # plain floats (NumPy scalars cost several times more per operation)
        reward, t = outcome(self.params, SCALAR, action, (tx, tz), intended.tolist(), self._band)
        age_ms, lag, tremor = self._split[k]
        info = {  # copies: the caller may write into them
            "master_mm": self._received[k].copy(),
            "master_age_ms": age_ms,
            "tip_mm": tip.copy(),
            "intended_mm": intended.copy(),
            "error_mm": np.array((t["ex"], t["ez"])),
            "tracking_error_mm": t["tracking_error_mm"],
            "lag_error_mm": lag,
            "tremor_error_mm": tremor,
            "tremor_tip_mm": t["tremor_tip_mm"],
            "reward_tracking": t["reward_tracking"],
            "reward_ctrl": t["reward_ctrl"],
            "reward_tremor": t["reward_tremor"],
        }
        return reward, info

    def _get_reset_info(self) -> dict[str, Any]:
        k = self._k
        return {
            "master_mm": self._received[k].copy(),
            "master_age_ms": self._split[k][0],
            "tip_mm": self.tip_mm(),
            "intended_mm": self._intended[k].copy(),
        }

    @property
    def _has_episode(self) -> bool:
        """reset() has drawn an episode (before it the buffers are empty)."""
        return bool(self._k < self._received.shape[0])

    def render(self) -> Any:
        if not self._has_episode:
            raise RuntimeError("TeleopEnv.render() called before reset(); call reset()")
        # the marker at the intended position now; mj_kinematics moves the mocap body (and
        # the arm to its current joint angles) for the frame only: the next mj_step
        # recomputes all positions from qpos first, so rendering never changes the numbers
        self.data.mocap_pos[self._mocap] = (
            self._intended[self._k][0] * 1e-3,
            0.0,
            self._intended[self._k][1] * 1e-3,
        )
        mujoco.mj_kinematics(self.model, self.data)
        return super().render()

    # -- pickling (the full state, so that a clone continues the same episode) ---------------
    def __getstate__(self) -> dict[str, Any]:
        state = {
            k: v for k, v in self.__dict__.items() if k not in ("model", "data", "mujoco_renderer")
        }
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        mj = np.empty(mujoco.mj_stateSize(self.model, spec))
        mujoco.mj_getState(self.model, self.data, mj, spec)
        state["_mj_state"] = mj
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        state = dict(state)
        mj = state.pop("_mj_state")
        TeleopEnv.__init__(self, *state["_ezpickle_args"], **state["_ezpickle_kwargs"])
        self.__dict__.update(state)
        mujoco.mj_setState(self.model, self.data, mj, mujoco.mjtState.mjSTATE_INTEGRATION)
        mujoco.mj_forward(self.model, self.data)

    # -- metrics ------------------------------------------------------------------------------------
    def episode_metrics(self) -> dict[str, float]:
        """Physical metrics of the episode so far (see the class docstring)."""
        n = self._n
        nan, inf = float("nan"), float("inf")
        if n == 0:
            keys = (
                "rmse_mm",
                "relative_rms",
                "tremor_reduction_pct",
                "tip_band_rms_mm",
                "master_band_rms_mm",
                "lag_rmse_mm",
                "max_error_mm",
            )
            return {**dict.fromkeys(keys, nan), "steps": 0.0}
        ks = np.arange(self._warmup + 1, self._warmup + 1 + n)
        tip = self._tip_log[:n]
        intended = self._intended[ks]
        err = tip - intended
        e = np.hypot(err[:, 0], err[:, 1])
        hold = self._received[ks] - intended
        lag = self._intended[self._recv_idx[ks]] - intended
        rmse = float(np.sqrt(np.mean(e**2)))
        hold_rmse = float(np.sqrt(np.mean(np.sum(hold**2, axis=1))))
        b_tip = band_rms(err, self.sample_rate_hz, TREMOR_BAND_HZ)
        b_master = band_rms(self._measured[ks] - intended, self.sample_rate_hz, TREMOR_BAND_HZ)
        # no tremor at the master (tremor_um = noise_um = 0): nothing to reduce, 0 %
        reduction = 100.0 * (1.0 - b_tip / b_master) if b_master > 0 else 0.0
        return {
            "rmse_mm": rmse,
            "relative_rms": rmse / hold_rmse if hold_rmse > 0 else (0.0 if rmse == 0 else inf),
            "tremor_reduction_pct": reduction,
            "tip_band_rms_mm": b_tip,
            "master_band_rms_mm": b_master,
            "lag_rmse_mm": float(np.sqrt(np.mean(np.sum(lag**2, axis=1)))),
            "max_error_mm": float(e.max()),
            "steps": float(n),
        }


def _check_display() -> None:
    """``render_mode="human"`` opens a GLFW window; without a display GLFW fails an assertion
    in C and the whole process aborts (no Python exception to catch), so refuse it here."""
    if sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    ):
        raise InvalidArgumentError(
            "render_mode: 'human' opens a window, but there is no display (DISPLAY and "
            "WAYLAND_DISPLAY are unset); use render_mode='rgb_array' (headless with "
            "MUJOCO_GL=egl) and keep the frames, e.g. with gymnasium.wrappers.RecordVideo"
        )


def _check_mujoco_options(kwargs: dict[str, Any]) -> None:
    """The options passed on to gymnasium's ``MujocoEnv``, checked here: it takes them as they
    come and fails only when it renders, deep in its renderer (``'str' object has no attribute
    'items'``, a NumPy IndexError, a pybind TypeError), or draws an empty scene (``max_geom``
    0)."""
    if kwargs.get("max_geom") is not None:
        check_count(kwargs["max_geom"], "max_geom", 1, 10**7)
    camera = kwargs.get("default_camera_config")
    if camera is not None:
        if not isinstance(camera, dict):
            raise InvalidArgumentError(
                f"default_camera_config: a dict of mujoco.MjvCamera attributes, e.g. "
                f"{{'distance': 1.5, 'elevation': -20.0}}; got {camera!r}"
            )
        names = [a for a in dir(mujoco.MjvCamera()) if not a.startswith("_")]
        for key, value in camera.items():
            where = f"default_camera_config[{key!r}]"
            if key not in names:
                raise InvalidArgumentError(
                    f"{where}: not an attribute of mujoco.MjvCamera"
                    f"{did_you_mean(str(key), names)}; its attributes: {', '.join(names)}"
                )
            if key == "lookat":
                arr = np.asarray(value, dtype=object)
                if arr.shape != (3,) or not all(_is_real(v) for v in arr):
                    raise InvalidArgumentError(f"{where}: 3 finite numbers (m); got {value!r}")
            elif key in _CAMERA_INT_KEYS:
                check_int(value, where)
            elif not _is_real(value):
                raise InvalidArgumentError(f"{where}: a finite number; got {value!r}")
    flags = kwargs.get("visual_options")
    if flags is not None:
        n = int(mujoco.mjtVisFlag.mjNVISFLAG)
        if not isinstance(flags, dict):
            raise InvalidArgumentError(
                "visual_options: a dict {mujoco.mjtVisFlag: bool}, e.g. "
                f"{{mujoco.mjtVisFlag.mjVIS_CONTACTPOINT: True}}; got {flags!r}"
            )
        for flag, value in flags.items():
            # an int or a mujoco.mjtVisFlag (a pybind enum: it has __index__, it is no int)
            index = -1 if isinstance(flag, bool) else getattr(flag, "__index__", lambda: -1)()
            if not 0 <= index < n:
                raise InvalidArgumentError(
                    f"visual_options: key {flag!r} is not a mujoco.mjtVisFlag (0-{n - 1}, e.g. "
                    "mujoco.mjtVisFlag.mjVIS_CONTACTPOINT)"
                )
            if not isinstance(value, bool | np.bool_):
                raise InvalidArgumentError(
                    f"visual_options[{flag!r}]: True or False; got {value!r}"
                )


def _is_real(value: Any) -> bool:
    """A finite real number (not a bool, not a string)."""
    return (
        isinstance(value, int | float | np.integer | np.floating)
        and not isinstance(value, bool | np.bool_)
        and bool(np.isfinite(value))
    )
