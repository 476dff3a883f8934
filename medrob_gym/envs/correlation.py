"""``MedRob/Correlation-v0``: infer a breathing target seen only on sparse X-rays from a surrogate."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import ArrayLike, NDArray

from medrob_gym._validation import check_choice, check_int, checked_keywords
from medrob_gym.envs._checks import (
    check_action,
    check_buffer,
    check_instance,
    check_limit,
    check_render_mode,
    check_reset_options,
)
from medrob_gym.envs._time_limit import own_time_limit
from medrob_gym.envs._tracking_core import (
    TrackingParams,
    episode_metrics_from,
    transition,
)
from medrob_gym.envs._tracking_render import SeriesFigure
from medrob_gym.envs.task import offset_action
from medrob_gym.errors import InvalidArgumentError
from medrob_gym.signals.breathing import BreathingModel
from medrob_gym.signals.pairs import CorrelationModel
from medrob_gym.signals.splits import SPLITS, episode_rng
from medrob_gym.typing import Float32Array, FloatArray

__all__ = [
    "CorrelationConfig",
    "CorrelationEnv",
    "XRayParams",
    "draw_episode",
    "make_env",
]


@dataclass(frozen=True)
class XRayParams:
    """The X-ray schedule of :class:`CorrelationEnv` (see its docstring)."""

    interval_s: float = 3.0
    delay_ms: float | None = None
    noise_mm: float = 0.3
    initial: int = 6
    memory: int = 4
    surrogate_axes: int = 1

    def __post_init__(self) -> None:
        # the documented limits (CorrelationEnv docstring, "Arguments")
        check_limit(self.interval_s, "xray_interval_s", 0.0, 120.0, unit="s", open_low=True)
        if self.delay_ms is not None:
            check_limit(self.delay_ms, "xray_delay_ms", 0.0, 5000.0, unit="ms")
        check_limit(self.noise_mm, "xray_noise_mm", 0.0, 100.0, unit="mm")
        _check_xray_counts(self.initial, self.memory)
        check_choice(check_int(self.surrogate_axes, "surrogate_axes"), "surrogate_axes", (1, 3))


#: the most X-rays taken before an episode (``initial_xrays``)
_MAX_INITIAL_XRAYS = 1000


def _check_xray_counts(initial: Any, memory: Any) -> None:
    """``initial_xrays`` in 2-1000 and ``xray_memory`` in 1 to ``initial_xrays``, each message
    naming the minimum the other argument implies and how to fix it."""
    initial = check_int(initial, "initial_xrays")
    memory = check_int(memory, "xray_memory", minimum=1)
    low = max(2, memory)
    if not 2 <= initial <= _MAX_INITIAL_XRAYS:
        why = f" (at least 2 and at least xray_memory={memory})" if memory > 2 else ""
        raise InvalidArgumentError(
            f"initial_xrays: must be in [{low}, {_MAX_INITIAL_XRAYS}]{why}, got {initial}"
        )
    if memory > initial:
        fix = f"lower xray_memory to at most {initial}"
        if memory <= _MAX_INITIAL_XRAYS:
            fix += f" or raise initial_xrays to at least {memory}"
        raise InvalidArgumentError(
            f"xray_memory: must be at most initial_xrays ({initial}), got {memory}; {fix}"
        )


#: mm per observation unit of the surrogate
SURROGATE_SCALE_MM = 10.0


@dataclass(frozen=True)
class CorrelationConfig:
    """Every setting of a Correlation env, checked, with the derived step counts: what the
    single env (:class:`CorrelationEnv`) and the vector env
    (:class:`~medrob_gym.envs.correlation_vector.CorrelationVectorEnv`) draw episodes with."""

    params: TrackingParams
    xray: XRayParams
    #: mean steps between X-rays, and from an X-ray's acquisition to its availability
    interval_steps: int
    delay_steps: int
    #: samples before decision 0: the initial X-rays (gaps <= 1.3 intervals), the delays
    lead_in: int
    obs_dim: int
    #: None, "train" or "test" (the episode draws' seed stream, :func:`episode_rng`)
    split: str | None

    @classmethod
    def from_kwargs(cls, kwargs: dict[str, Any]) -> CorrelationConfig:
        """The config of a constructor's ``locals()`` (the documented limits checked)."""
        p = TrackingParams.pick(kwargs)
        x = XRayParams(
            interval_s=kwargs["xray_interval_s"],
            delay_ms=kwargs["xray_delay_ms"],
            noise_mm=kwargs["xray_noise_mm"],
            initial=kwargs["initial_xrays"],
            memory=kwargs["xray_memory"],
            surrogate_axes=kwargs["surrogate_axes"],
        )
        split = kwargs["split"]
        if split is not None:
            check_choice(split, "split", SPLITS)
        delay = p.latency_ms if x.delay_ms is None else x.delay_ms
        iv = max(1, round(x.interval_s * p.sample_rate_hz))
        dl = round(delay * 1e-3 * p.sample_rate_hz)
        lead_in = math.ceil((x.initial + 1) * 1.3 * iv) + p.history + p.latency_steps + dl + 2
        ds = x.surrogate_axes
        obs_dim = (p.history + 1) * ds + x.memory * (p.axes + ds) + 1 + p.axes
        total = lead_in + p.n_steps + 1
        check_buffer(
            12.0 * (p.n_steps + 1) * (obs_dim + (p.history + 1) * ds)
            + 32.0 * total * (p.axes + ds + 1),
            "episode_s",
            f"an episode of {p.n_steps} steps after a lead-in of {total - p.n_steps - 1} "
            f"samples, with {obs_dim}-value observations",
            "shorten episode_s or xray_interval_s, or lower initial_xrays, sample_rate_hz "
            "or history",
        )
        return cls(p, x, iv, dl, lead_in, obs_dim, split)


def draw_episode(
    cfg: CorrelationConfig,
    rng: np.random.Generator,
    breathing: BreathingModel | None = None,
    correlation: CorrelationModel | None = None,
) -> dict[str, Any]:
    """Draw one episode's tables (everything a step only indexes), from ``rng``.

    A new breathing pattern and surrogate relation (unless ``breathing`` / ``correlation``
    fix them), the surrogate trace with its noise, and the jittered X-ray schedule. The
    beam entries of the observation table (``obs[:, -axes:]``) are zero: the env writes them
    per step. ``reference_mm`` / ``surrogate_reference_mm``: the means of the initial X-rays.
    """
    p, x = cfg.params, cfg.xray
    d, ds, iv, dl = p.axes, x.surrogate_axes, cfg.interval_steps, cfg.delay_steps
    n = p.n_steps
    pre = cfg.lead_in
    total = pre + n + 1
    t = (np.arange(total) - pre) * p.dt_s
    bm = breathing if breathing is not None else BreathingModel.draw(rng)
    cm = correlation if correlation is not None else CorrelationModel.draw(rng)
    pattern = bm.pattern(p.episode_s, rng, margin_s=pre * p.dt_s + 1.0 + abs(cm.phase_shift_s))
    y = bm.positions(pattern, t, d)
    s = cm.surrogate(bm, pattern, t, ds) + p.noise_mm * rng.standard_normal((total, ds))
    # X-ray acquisitions: jittered gaps; the `initial` first ones arrive by decision 0
    gaps = np.maximum(1, np.round(iv * rng.uniform(0.7, 1.3, x.initial + n // iv + 2)))
    last_initial = pre - dl - int(rng.integers(iv))
    before = last_initial - np.concatenate([[0], np.cumsum(gaps[: x.initial - 1])])[::-1]
    after = last_initial + np.cumsum(gaps[x.initial - 1 :])
    acq = np.concatenate([before, after]).astype(np.intp)
    acq = acq[acq + dl <= pre + n]
    xr = y[acq] + x.noise_mm * rng.standard_normal((acq.size, d))
    xs = s[acq]
    arrival = acq + dl - pre  # the decision at which each X-ray is available
    m = x.initial
    reference_mm = xr[:m].mean(axis=0)
    surrogate_reference_mm = xs[:m].mean(axis=0)
    scale, s_scale = p.scale_mm, SURROGATE_SCALE_MM
    dec = np.arange(n + 1)
    newest_idx = np.searchsorted(arrival, dec, side="right") - 1  # newest X-ray per decision
    # observation table (the beam entries are written per step)
    lat, h = p.latency_steps, p.history
    win = np.lib.stride_tricks.sliding_window_view(s, h + 1, axis=0)  # (., ds, h+1)
    sur = win[pre - lat - h + dec].transpose(0, 2, 1)  # (n+1, h+1, ds)
    mem = newest_idx[:, None] - np.arange(x.memory)[None, :]  # (n+1, memory)
    obs = np.concatenate(
        [
            ((sur - surrogate_reference_mm) / s_scale).reshape(n + 1, -1),
            ((xr[mem] - reference_mm) / scale).reshape(n + 1, -1),
            ((xs[mem] - surrogate_reference_mm) / s_scale).reshape(n + 1, -1),
            ((dec - arrival[newest_idx]) / iv)[:, None],
            np.zeros((n + 1, d)),
        ],
        axis=1,
    ).astype(np.float32)
    new = np.zeros(n + 1, dtype=bool)
    new[arrival[arrival >= 1]] = True
    # xray_mm / xray_surrogate_mm always hold the newest X-ray (never NaN: gymnasium's
    # check_env compares infos with allclose, and NaN != NaN); xray_new marks arrivals
    x_new = xr[newest_idx]
    s_new = xs[newest_idx]
    target = y[pre : pre + n]
    hold = xr[newest_idx[:n]]  # no prediction: hold the newest X-ray position
    err = target - hold
    return {
        "reference_mm": reference_mm,
        "surrogate_reference_mm": surrogate_reference_mm,
        "t_s": t[pre : pre + n + 1],
        "target_mm": target,
        "target_u": (target - reference_mm) / scale,
        "surrogate_mm": s[pre - lat : pre - lat + n + 1],
        "obs": obs,
        "xray_new": new,
        "xray_mm": x_new,
        "xray_surrogate_mm": s_new,
        "xray_age_s": ((dec - arrival[newest_idx]) * p.dt_s).tolist(),
        "history_mm": xr[:m],
        "history_surrogate_mm": xs[:m],
        "nopred": np.sqrt(np.add.reduce(err * err, axis=-1)),
        # info hands out rows of the tables below, each row once per episode, and nothing
        # in the env reads them (a copy per step would cost ~0.8 µs of a ~6 µs step):
        # writing into an info array changes nothing the env does or reports
        "info_surrogate_mm": s[pre - lat : pre - lat + n + 1].copy(),
        "info_target_mm": target.copy(),
        "xray_t_s": (acq - pre) * p.dt_s,
        "xray_all_mm": xr,
    }


class CorrelationEnv(gym.Env[Float32Array, Float32Array]):
    """
    ## Description

    Correlation-based tracking (CyberKnife Synchrony): the tumour (internal target) is seen
    only on X-ray images taken every ``xray_interval_s`` seconds (±30 % jitter), each
    available ``xray_delay_ms`` after its acquisition; an external chest marker (surrogate) is
    measured every step, ``latency_ms`` late. The agent must estimate the internal target one
    latency ahead from the surrogate, i.e. learn and apply the surrogate -> target relation,
    which has a phase shift, hysteresis and drifts over minutes
    (:mod:`medrob_gym.signals.pairs`; a new relation and breathing pattern each episode).
    Before the episode ``initial_xrays`` X-rays were taken to build a first model; they come
    in the reset ``info``. Correlation models (linear, polynomial, SVR) and RL agents compete
    here; the physics (beam motion under a speed limit) is Tracking-v0's
    :func:`~medrob_gym.envs._tracking_core.transition`.

    Timing (``L = latency_steps``; ``y`` internal target, ``s`` measured surrogate, ``b``
    beam): the decision of step ``k`` sees ``s[k-L-history .. k-L]`` and the X-rays that
    arrived by then; its command moves the beam to ``b[k]``, compared with ``y[k]``.

    ## Action Space

    ``Box(-1, 1, (axes,), float32)``: the estimated internal target position one latency
    ahead as an offset from the reference ``reference_mm`` (the mean of the initial X-rays),
    in units of ``scale_mm`` (``action_scale_mm``, default 20 mm):
    ``command_mm = reference_mm + action * scale_mm``. :meth:`prediction_to_action` converts
    (and clips). The beam moves at most ``max_speed_mm_s / sample_rate_hz`` per axis and step.
    Finite actions outside the box are not clipped by ``step``.

    ``step`` takes an array (or list) of exactly ``(axes,)`` numbers; any other shape or type,
    and any NaN or ±inf entry, raises :class:`~medrob_gym.errors.InvalidArgumentError` before
    the env changes (the episode goes on as if the call had not been made). The same holds
    for :meth:`prediction_to_action` and :meth:`action_to_prediction`.

    ## Observation Space

    ``Box(-inf, inf, (n,), float32)``; internal positions relative to ``reference_mm`` in units
    of ``scale_mm``, surrogate positions relative to ``surrogate_reference_mm`` (the mean
    surrogate at the initial X-rays) in units of ``surrogate_scale_mm`` (10 mm):

    | Part | Observation                                                        | Size               |
    |------|--------------------------------------------------------------------|--------------------|
    | 1    | surrogate ``s[k-L-history .. k-L]`` (oldest first)                 | (history+1) * surrogate_axes |
    | 2    | the last ``xray_memory`` X-rays: internal position (newest first)  | xray_memory * axes |
    | 3    | the surrogate at those X-rays' acquisitions (newest first)         | xray_memory * surrogate_axes |
    | 4    | age of the newest X-ray, in units of ``xray_interval_s``           | 1                  |
    | 5    | the beam ``b[k-1]`` (action units)                                 | axes               |

    ## Rewards

    ``reward = -min(|y[k] - b[k]|, max_error_mm)`` (Euclidean, mm), in ``[-max_error_mm, 0]``
    = ``[-50, 0]`` at the defaults. :meth:`episode_metrics`: ``rmse_mm``, ``relative_rms`` (RMS
    error / RMS error of holding the newest X-ray position, on the same steps), ...

    ## Info (contracts; the correlation agents read these)

    * ``surrogate_mm`` ``(surrogate_axes,)``: the newest (delayed) surrogate measurement;
    * ``xray_new`` (bool): an X-ray arrived for this decision (never at reset: the initial
      X-rays come in ``xray_history_mm``);
    * ``xray_mm`` ``(axes,)``: the newest X-ray's internal target position (new iff
      ``xray_new``; it is never NaN, so ``check_env``'s info comparison works);
    * ``xray_surrogate_mm`` ``(surrogate_axes,)``: the measured surrogate at that X-ray's
      acquisition time;
    * ``xray_age_s``: age of the newest X-ray (s) at this decision;
    * after a step also ``target_mm``, ``abs_error_mm``, ``no_prediction_error_mm``;
    * at reset also ``xray_history_mm`` ``(initial_xrays, axes)`` and
      ``xray_history_surrogate_mm`` ``(initial_xrays, surrogate_axes)``: the initial X-rays,
      oldest first (fit your first model on them), and ``reference_mm``.

    The arrays in ``info`` are the caller's: rows of per-episode copies made for info alone,
    so writing into one changes nothing the env does or reports.

    On the unwrapped env: ``sample_rate_hz``, ``latency_steps``, ``xray_delay_steps``,
    ``reference_mm``, ``scale_mm``, :meth:`prediction_to_action`, :meth:`action_to_prediction`.

    ## Starting State

    The beam starts at ``reference_mm``; the breathing starts at a random point of a cycle.

    ## Episode End

    No termination; truncation after ``episode_s`` seconds (``round(episode_s *
    sample_rate_hz)`` steps, 1560 at the defaults, ``env.unwrapped.max_episode_steps``): the
    env truncates itself. ``gym.make`` wraps it in a TimeLimit of exactly that length, so
    ``env.spec.max_episode_steps`` is right for every ``episode_s`` and ``sample_rate_hz``
    (see :mod:`medrob_gym.envs._time_limit`); ``gym.make(..., max_episode_steps=N)`` ends
    episodes after at most ``N`` steps.

    ## Arguments

    | argument          | default | meaning                                                      |
    |-------------------|---------|--------------------------------------------------------------|
    | `axes`            | `1`     | internal target axes: 1 (SI) or 3 (SI, AP, LR)                |
    | `surrogate_axes`  | `1`     | surrogate axes: 1 (AP chest motion) or 3                      |
    | `latency_ms`      | `115.0` | system latency (ms); 0-2000                                  |
    | `sample_rate_hz`  | `26.0`  | surrogate and control rate (Hz); 1-1000                      |
    | `noise_mm`        | `0.2`   | std of the surrogate measurement noise (mm); 0-100           |
    | `history`         | `16`    | older surrogate samples in the observation; 1-1000           |
    | `xray_interval_s` | `3.0`   | mean time between X-rays (s); up to 120                      |
    | `xray_delay_ms`   | `None`  | acquisition -> availability delay (ms), 0-5000; None: ``latency_ms`` |
    | `xray_noise_mm`   | `0.3`   | std of the X-ray target localisation noise (mm); 0-100       |
    | `initial_xrays`   | `6`     | X-rays taken before the episode (reset info); 2-1000, at least ``xray_memory`` |
    | `xray_memory`     | `4`     | X-rays in the observation; 1 to ``initial_xrays``            |
    | `max_speed_mm_s`  | `200.0` | robot speed limit per axis (mm/s), up to 1e6; None: unlimited |
    | `action_scale_mm` | `20.0`  | mm per action unit; 0.01-1e4                                 |
    | `max_error_mm`    | `50.0`  | the error at which the reward is clipped (mm); up to 1e6     |
    | `episode_s`       | `60.0`  | episode length (s); at least one sample, at most 86400       |
    | `breathing`       | `None`  | a fixed BreathingModel; None: one drawn per episode           |
    | `correlation`     | `None`  | a fixed CorrelationModel; None: one drawn per episode         |
    | `split`           | `None`  | None, `"train"` or `"test"`: disjoint synthetic patients      |
    | `render_mode`     | `None`  | None or `"rgb_array"`                                        |

    Limits: each range above is inclusive; beyond it (or with a wrong type) the constructor
    raises :class:`~medrob_gym.errors.InvalidArgumentError` naming the argument and its
    limit. So does a combination whose precomputed episode (the initial X-rays' lead-in plus
    the episode, and the observation table) would exceed 1 GiB.

    ``reset`` takes no options: ``options`` other than None or ``{}`` raise
    :class:`~medrob_gym.errors.InvalidArgumentError`.

    ``split`` (:mod:`medrob_gym.signals.splits`): every episode is a new synthetic patient
    (breathing pattern, surrogate relation, noise, X-ray schedule). With ``"train"`` or
    ``"test"`` the patient of the episode reset with seed ``s`` is drawn from that split's own
    seed stream (``split_rng(split, s)``, a child of ``split_seed_sequence(split)``; an
    unseeded reset draws ``s`` from the env's generator), so no train patient is ever a test
    patient. ``None`` keeps the original draws (the env's generator). Fit and train on
    ``"train"``; the leaderboard scores ``"test"``.

    ## Version History

    * v0: initial version (``split`` added later; its default keeps every v0 number).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 26}  # noqa: RUF012 (gymnasium convention)

    #: mm per observation unit of the surrogate
    surrogate_scale_mm = SURROGATE_SCALE_MM

    @checked_keywords
    def __init__(
        self,
        axes: int = 1,
        surrogate_axes: int = 1,
        latency_ms: float = 115.0,
        sample_rate_hz: float = 26.0,
        noise_mm: float = 0.2,
        history: int = 16,
        xray_interval_s: float = 3.0,
        xray_delay_ms: float | None = None,
        xray_noise_mm: float = 0.3,
        initial_xrays: int = 6,
        xray_memory: int = 4,
        max_speed_mm_s: float | None = 200.0,
        action_scale_mm: float = 20.0,
        max_error_mm: float = 50.0,
        episode_s: float = 60.0,
        breathing: BreathingModel | None = None,
        correlation: CorrelationModel | None = None,
        split: str | None = None,
        render_mode: str | None = None,
    ) -> None:
        self.config = cfg = CorrelationConfig.from_kwargs(locals())
        self.params = p = cfg.params
        self.xray = cfg.xray
        self.split = cfg.split
        self.render_mode = check_render_mode(render_mode, self.metadata["render_modes"])
        self._figure: SeriesFigure | None = None  # render()'s figure, made at the first frame
        self.breathing = check_instance(breathing, "breathing", BreathingModel)
        self.correlation = check_instance(correlation, "correlation", CorrelationModel)
        self.sample_rate_hz = float(p.sample_rate_hz)
        self.latency_steps = p.latency_steps
        self.scale_mm = p.scale_mm
        self.xray_delay_steps = cfg.delay_steps
        self._interval = cfg.interval_steps
        self.metadata = {**self.metadata, "render_fps": max(1, round(self.sample_rate_hz))}
        #: steps of an episode
        self.max_episode_steps: int = p.n_steps
        self._obs_dim = cfg.obs_dim
        self._act_shape: tuple[int, ...] = (p.axes,)
        self.action_space = spaces.Box(-1.0, 1.0, (p.axes,), np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, (self._obs_dim,), np.float32)
        self.reference_mm = np.zeros(p.axes)
        self.surrogate_reference_mm = np.zeros(cfg.xray.surrogate_axes)
        self._n = 0
        self._i = 0
        self._episode: dict[str, Any] = {}

    # -- episode generation -------------------------------------------------------------
    def _draw_episode(self, rng: np.random.Generator) -> None:
        ep = draw_episode(self.config, rng, self.breathing, self.correlation)
        self.reference_mm = ep["reference_mm"]
        self.surrogate_reference_mm = ep["surrogate_reference_mm"]
        n = self.params.n_steps
        ep["abs_err"] = np.zeros(n)
        ep["beam_hist"] = np.zeros((n, self.params.axes))
        self._n = n
        self._episode = ep

    # -- gymnasium API ---------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Float32Array, dict[str, Any]]:
        check_reset_options(options, "CorrelationEnv")  # before anything changes
        super().reset(seed=seed)
        self._draw_episode(episode_rng(self.split, seed, self.np_random))
        self._i = 0
        d = self.params.axes
        self._beam = np.zeros(d)  # action units relative to the reference
        self._zero = np.zeros(d)
        ep = self._episode
        self._obs_gap = ep["obs"][:, -d:]
        self._nopred_list = ep["nopred"].tolist()
        info = self._xray_info(0)
        info["xray_history_mm"] = ep["history_mm"].copy()
        info["xray_history_surrogate_mm"] = ep["history_surrogate_mm"].copy()
        info["reference_mm"] = self.reference_mm.copy()
        return ep["obs"][0], info

    def _xray_info(self, i: int) -> dict[str, Any]:
        ep = self._episode
        return {  # rows of info-only tables (see _draw_episode)
            "surrogate_mm": ep["info_surrogate_mm"][i],
            "xray_new": bool(ep["xray_new"][i]),
            "xray_mm": ep["xray_mm"][i],
            "xray_surrogate_mm": ep["xray_surrogate_mm"][i],
            "xray_age_s": ep["xray_age_s"][i],
        }

    def step(self, action: ArrayLike) -> tuple[Float32Array, float, bool, bool, dict[str, Any]]:
        action = check_action(action, self._act_shape)  # before anything changes
        i = self._i
        if i >= self._n:
            raise RuntimeError(
                "CorrelationEnv.step() called before reset() or after the episode ended; "
                "call reset()"
            )
        p, ep = self.params, self._episode
        # the command is relative to the fixed reference: "newest" = 0 in action units
        beam, gap, error = transition(
            self._beam, action, self._zero, ep["target_u"][i], self._zero, p
        )
        self._beam = beam
        distance = math.sqrt(error.dot(error)) * p.scale_mm
        ep["abs_err"][i] = distance
        ep["beam_hist"][i] = beam
        i += 1
        self._i = i
        self._obs_gap[i] = gap
        info = self._xray_info(i)
        info["target_mm"] = ep["info_target_mm"][i - 1]
        info["abs_error_mm"] = distance
        info["no_prediction_error_mm"] = self._nopred_list[i - 1]
        rew = -distance if distance < p.max_error_mm else p.max_error_mm_neg
        return ep["obs"][i], rew, False, i >= self._n, info

    def render(self) -> NDArray[np.uint8] | None:  # type: ignore[override]
        if self.render_mode != "rgb_array":
            return None
        if not self._episode:  # not a blank frame: the same error as a step before reset
            raise RuntimeError("CorrelationEnv.render() called before reset(); call reset()")
        if self._figure is None:
            self._figure = SeriesFigure()
        ep, i = self._episode, self._i
        lo = max(0, i - int(15 * self.sample_rate_hz))
        t = ep["t_s"][lo : max(i, lo + 1)]
        xt = ep["xray_t_s"]
        sel = (xt >= t[0]) & (xt <= t[-1])
        series = {
            "internal target": ep["target_mm"][lo:i, 0],
            "surrogate (delayed)": ep["surrogate_mm"][lo:i, 0],
            "beam": self.reference_mm[0] + ep["beam_hist"][lo:i, 0] * self.scale_mm,
        }
        m = self.episode_metrics()
        return self._figure.draw(
            t,
            series,
            title=f"MedRob/Correlation-v0  RMSE={m['rmse_mm']:.2f} mm",
            markers={"X-ray": (xt[sel], ep["xray_all_mm"][sel, 0])},
        )

    def close(self) -> None:
        self._figure = None  # frees render()'s figure (a later render() makes a new one)
        super().close()

    def __setstate__(self, state: dict[str, Any]) -> None:
        # pickling copies numpy views as separate arrays: rebuild the views into the tables
        self.__dict__.update(state)
        if self._episode:
            self._obs_gap = self._episode["obs"][:, -self.params.axes :]

    # -- contracts ---------------------------------------------------------------------
    def prediction_to_action(self, pred_mm: ArrayLike) -> Float32Array:
        """The action that commands ``pred_mm`` (estimated internal target, mm, ``(axes,)``
        finite numbers); clipped to the action box."""
        pred = check_action(pred_mm, self._act_shape, "pred_mm")
        return offset_action(pred, self.reference_mm, self.scale_mm, self._act_shape)

    def action_to_prediction(self, action: ArrayLike) -> FloatArray:
        """The commanded position (mm) that ``action`` stands for."""
        a = check_action(action, self._act_shape)
        return self.reference_mm + np.asarray(a, dtype=np.float64) * self.scale_mm

    def episode_metrics(self) -> dict[str, float]:
        """``rmse_mm``, ``relative_rms`` (vs holding the newest X-ray), ... of the episode so far."""
        if not self._episode:
            return episode_metrics_from(np.zeros(0), np.zeros(0))
        i = self._i
        return episode_metrics_from(self._episode["abs_err"][:i], self._episode["nopred"][:i])


#: ``gym.make``'s entry point: the env in a TimeLimit of its own episode length
make_env = own_time_limit(CorrelationEnv)
