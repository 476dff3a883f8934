"""``MedRob/PIDTuning-v0``: tune a robot joint's PID controller in a few closed-loop trials."""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, fields
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from medrob_gym._validation import check_choice, check_int, checked_keywords
from medrob_gym.envs._checks import (
    brief,
    check_action,
    check_flag,
    check_limit,
    check_real,
    check_reset_options,
)
from medrob_gym.envs._tracking_render import SeriesFigure
from medrob_gym.errors import InvalidArgumentError
from medrob_gym.pid.experiments import IDENTIFICATION_FEATURES, Identification, identify
from medrob_gym.pid.metrics import (
    METRIC_NAMES,
    CostWeights,
    itae_cap,
    response_cost,
    response_metrics,
    unstable_cost,
)
from medrob_gym.pid.plant import GRAVITY_MPS2, JointParams, sample_joint_params
from medrob_gym.pid.simulate import (
    NoiseRng,
    PlantArrays,
    Response,
    StepScenario,
    simulate_closed_loop,
)
from medrob_gym.signals.splits import SPLITS, episode_rng
from medrob_gym.typing import Float32Array, FloatArray

__all__ = ["GainMap", "IdentificationRecords", "PIDTuningEnv", "tuning_reward"]


#: metric caps (upper observation bounds), as multiples of the scenario (see _metric_caps)
_OVERSHOOT_CAP_PCT = 1000.0
#: the most samples one closed-loop response may have (duration_s / dt_s)
MAX_RESPONSE_SAMPLES = 1_000_000
#: the smallest setpoint step (rad): below, the angle sensor's noise (std up to 5e-4 rad) hides it
MIN_SETPOINT_RAD = 1e-3
#: the largest gain of a gain range, and of the cost weights (the cost bounds the observation
#: space, which is float32: larger weights would make it infinite)
_MAX_GAIN = 1e9
_MAX_WEIGHT = 1e6


@dataclass(frozen=True, eq=False)
class IdentificationRecords(Mapping[str, Any]):
    """The raw records of the reset's identification experiments (reset ``info`` only).

    A read-only mapping (``records["step_y_rad"]``, ``dict(records)``), and on purpose not a
    ``dict``: the step test of a slow joint runs longer, so two sub-envs' ``step_y_rad`` can
    differ in length, and gymnasium's ``SyncVectorEnv`` / ``AsyncVectorEnv`` would try to stack
    a nested ``dict``'s arrays into one array and fail. An object they do not know they keep
    as it is: every vector env (theirs and ours) gives ``info["identification_records"]`` as an
    object array of these, one per sub-env (``None`` for a sub-env that did not reset).

    Attributes:
        dt_s: Sample period (s) of the records.
        step_torque_nm: The torque step (N·m) of the step test.
        step_y_rad: Measured angle (rad) after the torque step (t = 0 at the step).
        relay_y_rad: Measured angle (rad) of the relay experiment.
        relay_u_nm: The relay's torque (N·m), sample by sample with ``relay_y_rad``.
    """

    dt_s: float
    step_torque_nm: float
    step_y_rad: FloatArray
    relay_y_rad: FloatArray
    relay_u_nm: FloatArray

    def __getitem__(self, key: str) -> Any:
        if key not in _RECORD_KEYS:
            raise KeyError(key)
        return getattr(self, key)

    def __iter__(self) -> Iterator[str]:
        return iter(_RECORD_KEYS)

    def __len__(self) -> int:
        return len(_RECORD_KEYS)

    def __repr__(self) -> str:
        return (
            f"IdentificationRecords(dt_s={self.dt_s}, step: {len(self.step_y_rad)} samples, "
            f"relay: {len(self.relay_y_rad)} samples)"
        )


_RECORD_KEYS = tuple(f.name for f in fields(IdentificationRecords))


@dataclass(frozen=True)
class GainMap:
    """The action <-> PID gains map: log-uniform gains in their ranges, linear feed-forward.

    ``a_j = 2 log(K_j / K_low) / log(K_high / K_low) - 1`` for K_p, K_i, K_d, and (with
    ``feedforward``) ``a_3 = 2 G / G_max - 1``; every component clipped to [-1, 1].
    """

    gain_low: FloatArray
    gain_high: FloatArray
    feedforward: bool
    feedforward_max_nm: float

    def action_to_gains(self, action: Any) -> tuple[FloatArray, float]:
        """(gains (K_p, K_i, K_d), feed-forward gain G in N·m) of a checked action."""
        gains, ff = self.actions_to_gains(np.asarray(action).reshape(1, -1))
        return gains[0], float(ff[0])

    def actions_to_gains(self, actions: Any) -> tuple[FloatArray, FloatArray]:
        """A batch: (gains (N, 3), feed-forward gains G (N,) in N·m) of checked actions (N, k)."""
        # float64 before any arithmetic: a float32 action would compute the gains in float32
        a = np.clip(np.asarray(actions, np.float64), -1.0, 1.0)
        u = (a[:, :3] + 1.0) / 2.0
        gains = self.gain_low * (self.gain_high / self.gain_low) ** u
        if self.feedforward:
            ff = (a[:, 3] + 1.0) / 2.0 * self.feedforward_max_nm
        else:
            ff = np.zeros(len(a))
        return gains, ff

    def gains_to_action(
        self, kp: float, ki: float, kd: float, feedforward_nm: float = 0.0
    ) -> Float32Array:
        """The action for the gains (clipped to the ranges) and feed-forward gain G (N·m)."""
        gains = [check_real(v, n) for n, v in (("kp", kp), ("ki", ki), ("kd", kd))]
        ff_nm = check_real(feedforward_nm, "feedforward_nm")
        g = np.clip(np.array(gains), self.gain_low, self.gain_high)
        a = 2.0 * np.log(g / self.gain_low) / np.log(self.gain_high / self.gain_low) - 1.0
        if self.feedforward:
            ff = np.clip(ff_nm / self.feedforward_max_nm, 0.0, 1.0) * 2.0 - 1.0
            a = np.append(a, ff)
        return np.clip(a, -1.0, 1.0).astype(np.float32)


def tuning_reward(best_cost: Any, cost: Any, unstable: Any, penalty: float) -> tuple[Any, Any]:
    """(reward, new best cost) of trials with ``cost`` (scalars or arrays): the improvement of
    the best cost so far, or ``-penalty`` for an unstable trial (which leaves the best)."""
    best_cost, cost = np.asarray(best_cost, np.float64), np.asarray(cost, np.float64)
    improved = np.minimum(best_cost, cost)
    reward = np.where(unstable, -penalty, best_cost - improved)
    return reward, np.where(unstable, best_cost, improved)


class PIDTuningEnv(gym.Env[Float32Array, Float32Array]):
    """
    ## Description

    A robot joint — the pendulum of Schweikard & Ernst (Medical Robotics, 2015), (m l² + J) θ̈ + b θ̇ + m g l sin θ = τ,
    with a geared motor (reflected inertia J, viscous damping b), torque saturation, a motor
    (transport) delay and a noisy angle sensor — is controlled by a discrete PID at 1 kHz.
    Each episode is one randomised joint; the agent has ``iterations`` closed-loop trials to tune
    it. In each step it proposes gains (K_p, K_i, K_d) (and, by default, a gravity feed-forward
    gain); the env runs one closed-loop response — a setpoint step of ``setpoint_rad`` from the
    hanging rest position, then a load-torque step of ``disturbance_nm`` at
    ``disturbance_time_s`` — and returns its metrics. Before the first trial the env runs the
    identification experiments a commissioning engineer would (an open-loop torque step and a
    relay-feedback test, :func:`medrob_gym.pid.experiments.identify`); their features are in
    the observation and in ``info["identification"]``. The hidden plant parameters are never
    observed.

    The simulator (:mod:`medrob_gym.pid.simulate`): fixed-step RK4 at 1/``dt_s``, PID with
    derivative on the measurement (filter ``derivative_filter_s``) and clamping anti-windup,
    torque saturation, motor delay, sensor noise. Metrics and cost: :mod:`medrob_gym.pid.metrics`.

    ## Action Space

    ``Box(-1, 1, (4,), float32)`` (``(3,)`` with ``feedforward=False``). Finite out-of-range
    actions are clipped. Gains are log-scaled: ``gain = low · (high/low) ** ((a + 1) / 2)``.
    ``step`` takes an array (or list) of exactly that shape; another shape or type, and any
    NaN or ±inf entry, raise :class:`~medrob_gym.errors.InvalidArgumentError` before the env
    changes (no trial is run or counted). ``action_to_gains`` checks its action the same way,
    ``gains_to_action`` refuses gains that are not finite numbers.

    | Num | Action                       | Range (a = −1 … +1)          | Unit          |
    |-----|------------------------------|------------------------------|---------------|
    | 0   | proportional gain K_p        | ``kp_range`` = 0.5 … 2000    | N·m/rad       |
    | 1   | integral gain K_i            | ``ki_range`` = 0.5 … 20000   | N·m/(rad·s)   |
    | 2   | derivative gain K_d          | ``kd_range`` = 0.005 … 50    | N·m·s/rad     |
    | 3   | gravity feed-forward gain G  | 0 … ``feedforward_max_nm`` = 10, *linear* | N·m |

    The feed-forward adds the Lagrange holding torque at the setpoint, u_ff = G sin r, to the
    PID output (before saturation); G = m g l compensates gravity exactly. a₃ = −1 switches it
    off. ``env.unwrapped.gains_to_action(kp, ki, kd, feedforward_nm)`` and
    ``action_to_gains(action)`` convert between the two.

    ## Observation Space

    ``Box(float32)`` of 3 (+1) + 7 + 3 + 12 values; ``env.unwrapped.observation_names`` names
    them. Metrics are clipped to their bounds (``observation_space.high``).

    | Index     | Observation                                                | Unit      |
    |-----------|------------------------------------------------------------|-----------|
    | 0–2 (3)   | the last trial's action (normalised gains [, feed-forward]) | —        |
    | next 7    | last response: iae, itae, overshoot_pct, rise_time_s,       | rad·s, rad·s², %, s, s, rad, — |
    |           | settling_time_s, steady_state_error_rad, saturation_fraction |          |
    | next 3    | last cost, best cost so far, progress (trials done / iterations) | —    |
    | last 12   | identification: relay_height_nm, relay_amplitude_rad, ultimate_gain, | N·m, rad, N·m/rad, s, |
    |           | ultimate_period_s, step_torque_nm, fopdt_gain_rad_per_nm,   | N·m, rad/(N·m), |
    |           | fopdt_time_constant_s, fopdt_dead_time_s, tangent_dead_time_s, | s, s, s, |
    |           | tangent_time_constant_s, gravity_torque_estimate_nm, noise_std_rad | s, N·m, rad |

    After ``reset`` the metrics are those of the *initial* gains (the centre of the action box,
    feed-forward off), so the first observation already describes a response.

    ## Rewards

    cost = log10(max(ITAE, 1e-6) / 1e-3) + ``overshoot_weight`` · min(overshoot %, 100) / 100
    + ``saturation_weight`` · saturation fraction (ITAE in rad·s², each segment weighted from its
    own event); see :mod:`medrob_gym.pid.metrics`. The reward is the improvement of the **best
    cost so far**: r = best_before − min(best_before, cost) ∈ [0, cost_max − cost_min] (the
    initial gains' response starts "best"); so the episode return is the total improvement over
    the initial gains and exploring costs nothing. An unstable response (in the last 10 % of
    the response: the joint went over the top, an error above 50 % of the step remains, it
    limit-cycles, or the torque sits at its limit more than half of the time; the ``unstable``
    metric of :mod:`medrob_gym.pid.metrics`) gives r = −``unstable_penalty`` and ends the
    episode. Rewards are always finite.

    ## Starting State

    A joint drawn by :func:`medrob_gym.pid.plant.sample_joint_params` (mass 0.5–2 kg log-uniform,
    centre-of-mass distance 0.2–0.5 m, damping 1–4 N·m·s/rad, motor inertia 0.02–0.2 kg·m²,
    gravity of ``body`` (Earth 9.78–9.83 m/s²), delay 2–10 ms, noise 0.05–0.5 mrad), at rest at
    θ = 0; ``randomise=False`` uses the nominal :class:`~medrob_gym.pid.plant.JointParams`.
    ``reset(options={"plant": JointParams(...)})`` sets a specific joint (no other option is
    taken: another key, or options that are not a dict, raise InvalidArgumentError).

    ## Episode End

    Terminated after ``iterations`` trials (the tuning budget) or at the first unstable
    response. No truncation: the budget is part of the task (the observation shows the
    progress), so the id registers no TimeLimit (one at ``iterations`` would mark the last
    trial truncated as well, which RL code that bootstraps on ``truncated`` misreads);
    ``gym.make(..., max_episode_steps=N)`` still adds one. ``iterations=1`` is the one-shot
    (contextual bandit) variant.

    ## Metrics

    ``episode_metrics()`` describes the **best** (lowest-cost) response of the episode's trials
    (the gains a tuner would keep): ``itae``, ``iae``, ``overshoot_pct``, ``rise_time_s``,
    ``settling_time_s``, ``steady_state_error_rad``, ``saturation_fraction``,
    ``disturbance_peak_rad``, ``cost``; plus ``unstable_fraction`` (unstable trials / trials),
    ``final_cost`` and ``trials``.

    ## Arguments

    | Argument              | Default        | Meaning                                         |
    |-----------------------|----------------|-------------------------------------------------|
    | iterations            | 10             | trials per episode (1: contextual bandit), ≥ 1  |
    | feedforward           | True           | 4th action component: gravity feed-forward gain |
    | randomise             | True           | random joint per episode (False: nominal)       |
    | body                  | "earth"        | gravity range: earth, moon, mars                |
    | setpoint_rad          | 0.5            | setpoint step, rad, ±[1e-3, π/2]                |
    | duration_s            | 3.0            | response length, s, (0, 60]                     |
    | disturbance_time_s    | 1.5            | load step time, s, inside (0, duration_s)       |
    | disturbance_nm        | -1.0           | load torque step, N·m, −1000 … 1000             |
    | dt_s                  | 0.001          | RK4 and controller step, s, 1e-5 … 1e-3         |
    | derivative_filter_s   | 0.002          | derivative filter time constant, s, 0 … 1       |
    | torque_limit_nm       | 15.0           | torque saturation, N·m, (0, 1000]               |
    | kp_range              | (0.5, 2000.0)  | K_p range, N·m/rad                              |
    | ki_range              | (0.5, 20000.0) | K_i range, N·m/(rad·s)                          |
    | kd_range              | (0.005, 50.0)  | K_d range, N·m·s/rad                            |
    | feedforward_max_nm    | 10.0           | largest feed-forward gain G, N·m, (0, 1000]     |
    | overshoot_weight      | 1.0            | cost per 100 % overshoot, 0 … 1e6               |
    | saturation_weight     | 1.0            | cost per 100 % of samples saturated, 0 … 1e6    |
    | unstable_penalty      | 1.0            | reward of an unstable trial is −this, 0 … 1e6   |
    | split                 | None           | None, "train" or "test": disjoint plant draws   |
    | render_mode           | None           | None or "rgb_array" (plot of the last response) |

    Limits: each gain range is a pair (low, high) with 0 < low < high ≤ 1e9; a response has
    at most 1 000 000 samples (``duration_s / dt_s``). Beyond a limit, or with a wrong type
    (``kp_range=(1,)``, ``feedforward="yes"``), the constructor raises
    :class:`~medrob_gym.errors.InvalidArgumentError` naming the argument and its limit.

    ``split`` (:mod:`medrob_gym.signals.splits`): with ``"train"`` or ``"test"`` the plant and its
    identification experiments of the episode reset with seed ``s`` are drawn from that split's
    own seed stream (``split_rng(split, s)``; an unseeded reset draws ``s`` from the env's
    generator), so no train plant is ever a test plant. ``None`` keeps the original draws.
    Tune and train on ``"train"``; the leaderboard scores ``"test"``.

    ## Version History

    * v0: initial version (``split`` added later; its default keeps every v0 number).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}  # noqa: RUF012 (gymnasium API)

    @checked_keywords
    def __init__(
        self,
        iterations: int = 10,
        feedforward: bool = True,
        randomise: bool = True,
        body: str = "earth",
        setpoint_rad: float = 0.5,
        duration_s: float = 3.0,
        disturbance_time_s: float = 1.5,
        disturbance_nm: float = -1.0,
        dt_s: float = 0.001,
        derivative_filter_s: float = 0.002,
        torque_limit_nm: float = 15.0,
        kp_range: tuple[float, float] = (0.5, 2000.0),
        ki_range: tuple[float, float] = (0.5, 20000.0),
        kd_range: tuple[float, float] = (0.005, 50.0),
        feedforward_max_nm: float = 10.0,
        overshoot_weight: float = 1.0,
        saturation_weight: float = 1.0,
        unstable_penalty: float = 1.0,
        split: str | None = None,
        render_mode: str | None = None,
    ) -> None:
        # the documented limits (docstring, "Arguments"); StepScenario checks its own too
        self.iterations = check_int(iterations, "iterations", minimum=1)
        self.feedforward = check_flag(feedforward, "feedforward")
        self.randomise = check_flag(randomise, "randomise")
        self.split = None if split is None else check_choice(split, "split", SPLITS)
        self.body = check_choice(body, "body", tuple(GRAVITY_MPS2))
        duration_s = check_limit(duration_s, "duration_s", 0.0, 60.0, unit="s", open_low=True)
        dt_s = check_limit(dt_s, "dt_s", 1e-5, 1e-3, unit="s")
        if duration_s / dt_s > MAX_RESPONSE_SAMPLES:
            raise InvalidArgumentError(
                f"duration_s: {duration_s} s at dt_s={dt_s} s gives {duration_s / dt_s:,.0f} "
                f"samples per response, more than the limit of {MAX_RESPONSE_SAMPLES:,}; "
                "shorten duration_s or raise dt_s"
            )
        setpoint_rad = check_real(setpoint_rad, "setpoint_rad")
        if 0 < abs(setpoint_rad) < MIN_SETPOINT_RAD:  # 0 and beyond π/2: StepScenario's errors
            raise InvalidArgumentError(
                f"setpoint_rad: {setpoint_rad:g} rad is below the smallest step of "
                f"{MIN_SETPOINT_RAD:g} rad (1 mrad), which the angle sensor's noise (std up to "
                "5e-4 rad) would hide; use a step of at least 1 mrad"
            )
        self.scenario = StepScenario(
            setpoint_rad=setpoint_rad,
            duration_s=duration_s,
            disturbance_time_s=check_real(disturbance_time_s, "disturbance_time_s"),
            disturbance_nm=check_limit(disturbance_nm, "disturbance_nm", -1000.0, 1000.0),
            dt_s=dt_s,
            derivative_filter_s=check_limit(derivative_filter_s, "derivative_filter_s", 0.0, 1.0),
        )
        self.torque_limit_nm = check_limit(
            torque_limit_nm, "torque_limit_nm", 0.0, 1000.0, unit="N·m", open_low=True
        )
        ranges = []
        for name, rng_ in (("kp_range", kp_range), ("ki_range", ki_range), ("kd_range", kd_range)):
            if isinstance(rng_, str) or not isinstance(rng_, Sequence) or len(rng_) != 2:
                raise InvalidArgumentError(
                    f"{name}: expected a pair (low, high) of gains, got {brief(rng_)}"
                )
            lo, hi = (check_limit(x, name, 0.0, _MAX_GAIN, open_low=True) for x in rng_)
            if not lo < hi:
                raise InvalidArgumentError(f"{name}: need low < high, got {rng_!r}")
            ranges.append((lo, hi))
        self.gain_low = np.array([r[0] for r in ranges])
        self.gain_high = np.array([r[1] for r in ranges])
        self.feedforward_max_nm = check_limit(
            feedforward_max_nm, "feedforward_max_nm", 0.0, 1000.0, unit="N·m", open_low=True
        )
        self.weights = CostWeights(
            overshoot=check_limit(overshoot_weight, "overshoot_weight", 0.0, _MAX_WEIGHT),
            saturation=check_limit(saturation_weight, "saturation_weight", 0.0, _MAX_WEIGHT),
        )
        self.unstable_penalty = check_limit(unstable_penalty, "unstable_penalty", 0.0, _MAX_WEIGHT)
        if render_mode is not None:
            check_choice(render_mode, "render_mode", self.metadata["render_modes"])
        self.render_mode = render_mode
        self._figure: SeriesFigure | None = None  # render()'s figure, made at the first frame

        self.cost_min = float(np.log10(self.weights.itae_floor / self.weights.itae_ref))
        self.cost_max = unstable_cost(self.scenario, self.weights)
        n_act = 4 if self.feedforward else 3
        self._act_shape: tuple[int, ...] = (n_act,)
        self.action_space = spaces.Box(-1.0, 1.0, (n_act,), np.float32)
        act_names = ["kp", "ki", "kd"] + (["feedforward"] if self.feedforward else [])
        self.observation_names: tuple[str, ...] = (
            *(f"action_{n}" for n in act_names),
            *METRIC_NAMES,
            "last_cost",
            "best_cost",
            "progress",
            *IDENTIFICATION_FEATURES,
        )
        T = self.scenario.duration_s
        metric_hi = [
            np.pi * T,
            itae_cap(self.scenario) * 2 * np.pi,
            _OVERSHOOT_CAP_PCT,
            T,
            T,
            np.pi,
            1.0,
        ]
        ident_hi = [1e3, 10.0, 1e6, 1e3, 1e3, 1e3, 1e3, 1e3, 1e3, 1e3, 1e4, 1.0]
        low = np.concatenate(
            [-np.ones(n_act), np.zeros(7), [self.cost_min, self.cost_min, 0.0], np.zeros(12)]
        )
        high = np.concatenate(
            [np.ones(n_act), metric_hi, [self.cost_max, self.cost_max, 1.0], ident_hi]
        )
        self.observation_space = spaces.Box(
            low.astype(np.float32), high.astype(np.float32), dtype=np.float32
        )
        self._obs_low = low
        self._obs_high = high

        self.plant: JointParams = JointParams(torque_limit_nm=self.torque_limit_nm)
        self.identification: Identification | None = None
        self._reset_episode()

    # ------------------------------------------------------------------ conversions

    def action_to_gains(self, action: Any) -> tuple[FloatArray, float]:
        """(gains (K_p, K_i, K_d) in SI units, feed-forward gain G in N·m) of an action.

        ``action``: the action shape's finite numbers (InvalidArgumentError otherwise),
        clipped to [-1, 1].
        """
        return self.gain_map.action_to_gains(check_action(action, self._act_shape))

    def gains_to_action(
        self, kp: float, ki: float, kd: float, feedforward_nm: float = 0.0
    ) -> Float32Array:
        """The action for the gains (clipped to the ranges) and feed-forward gain G (N·m).

        Each argument must be a finite number (InvalidArgumentError otherwise).
        """
        return self.gain_map.gains_to_action(kp, ki, kd, feedforward_nm)

    @property
    def gain_map(self) -> GainMap:
        """The action <-> gains map of this env (a frozen value: safe to hand to an agent)."""
        return GainMap(self.gain_low, self.gain_high, self.feedforward, self.feedforward_max_nm)

    # ------------------------------------------------------------------ episode

    def _reset_episode(self) -> None:
        self._trials = 0
        self._responses: list[dict[str, float]] = []
        self._best_cost = self.cost_max
        self._last_action = np.zeros(len(self.gain_low) + int(self.feedforward))
        self._last_metrics: dict[str, float] = dict.fromkeys(METRIC_NAMES, 0.0)
        self._last_cost = self.cost_max
        self._last_response: Any = None

    def _run(self, action: Any) -> tuple[dict[str, float], float]:
        (metrics,), resp = self.run_trials(self.plant, np.asarray(action)[None], self.np_random)
        self._last_response = resp
        return metrics, metrics["cost"]

    def _get_obs(self) -> Float32Array:
        feats = self.identification.features if self.identification is not None else {}
        return self.observations(
            self._last_action[None],
            [self._last_metrics],
            [self._last_cost],
            [self._best_cost],
            [self._trials],
            [feats],
        )[0]

    def _get_info(self, metrics: dict[str, float] | None = None) -> dict[str, Any]:
        feats = self.identification.features if self.identification is not None else {}
        return self.info_of(
            self._last_action,
            self._last_metrics if metrics is None else metrics,
            self._last_cost,
            self._best_cost,
            self._trials,
            feats,
        )

    # ---------------------------------------------- the pieces the vector env shares
    # (:class:`~medrob_gym.envs.pid_vector.PIDTuningVectorEnv` calls them on batches of
    # sub-envs; they read only the settings, never the episode state)

    def draw_plant(
        self, draws: np.random.Generator, options: dict[str, Any] | None = None
    ) -> tuple[JointParams, Identification]:
        """An episode's joint (from ``draws``, or ``options["plant"]``) and its identification."""
        opts = check_reset_options(
            options, "PIDTuningEnv", {"plant": "a JointParams: the episode's joint"}
        )
        if "plant" in opts:
            plant = opts["plant"]
            if not isinstance(plant, JointParams):
                raise InvalidArgumentError("options['plant']: expected a JointParams")
        elif self.randomise:
            plant = sample_joint_params(draws, body=self.body, torque_limit_nm=self.torque_limit_nm)
        else:
            lo, hi = GRAVITY_MPS2[self.body]
            plant = JointParams(
                gravity_mps2=(lo + hi) / 2 if self.body != "earth" else 9.81,
                torque_limit_nm=self.torque_limit_nm,
            )
        # the step test's torque: 0.5 N·m on Earth, scaled with the body's gravity (so that it
        # stays well below the smallest joint's m g l and the joint settles)
        g_mid = float(np.mean(GRAVITY_MPS2[self.body]))
        ident = identify(
            plant, step_torque_nm=0.5 * g_mid / 9.81, dt_s=self.scenario.dt_s, rng=draws
        )
        return plant, ident

    def initial_action(self) -> Float32Array:
        """The gains of the first (reset) trial: the centre of the action box, no feed-forward."""
        return self.gains_to_action(*np.sqrt(self.gain_low * self.gain_high))

    def run_trials(
        self,
        plants: JointParams | Sequence[JointParams] | PlantArrays,
        actions: FloatArray,
        rng: NoiseRng,
    ) -> tuple[list[dict[str, float]], Response]:
        """One closed-loop trial per (plant, checked action) row: each trial's metrics (with
        ``cost``) and the responses. ``rng``: one generator, or one per plant."""
        gains, ff = self.gain_map.actions_to_gains(actions)
        resp = simulate_closed_loop(plants, gains, self.scenario, feedforward_nm=ff, rng=rng)
        m = response_metrics(resp, self.scenario)
        costs = response_cost(m, self.scenario, self.weights)
        out = []
        for e in range(len(costs)):
            metrics = {k: float(v[e]) for k, v in m.items()}
            metrics["cost"] = float(costs[e])
            out.append(metrics)
        return out, resp

    def observations(
        self,
        last_actions: FloatArray,
        metrics: Sequence[dict[str, float]],
        last_costs: Sequence[float],
        best_costs: Sequence[float],
        trials: Sequence[int],
        features: Sequence[dict[str, float]],
    ) -> Float32Array:
        """The observations (N, n) of N episodes' states (the table of the class docstring)."""
        obs = np.concatenate(
            [
                np.asarray(last_actions, dtype=np.float64),
                [[m[k] for k in METRIC_NAMES] for m in metrics],
                np.stack([last_costs, best_costs, np.asarray(trials) / self.iterations], axis=-1),
                [[f.get(k, 0.0) for k in IDENTIFICATION_FEATURES] for f in features],
            ],
            axis=-1,
        )
        obs = np.nan_to_num(obs, nan=0.0, posinf=0.0, neginf=0.0)
        return np.clip(obs, self._obs_low, self._obs_high).astype(np.float32)

    def info_of(
        self,
        last_action: FloatArray,
        metrics: dict[str, float],
        cost: float,
        best_cost: float,
        trial: int,
        features: dict[str, float],
    ) -> dict[str, Any]:
        """The step/reset ``info`` of one episode's state (before the reset-only keys)."""
        gains, ff = self.action_to_gains(last_action)
        return {
            "gains": gains,
            "feedforward_nm": ff,
            "metrics": dict(metrics),
            "cost": cost,
            "best_cost": best_cost,
            "trial": trial,
            "identification": dict(features),
        }

    def reset_records(self, identification: Identification) -> IdentificationRecords:
        """The raw identification records of the reset ``info`` (copies)."""
        # the raw records (measured angle, commanded torque; reset info only): what a grey-box
        # model fit may use. The step record starts at the torque step (t = 0).
        return IdentificationRecords(
            dt_s=self.scenario.dt_s,
            step_torque_nm=identification.step.step_torque_nm,
            step_y_rad=identification.step.y_rad.copy(),
            relay_y_rad=identification.relay.y_rad.copy(),
            relay_u_nm=identification.relay.u_nm.copy(),
        )

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Float32Array, dict[str, Any]]:
        super().reset(seed=seed)
        # the episode's draws: the split's own stream, or (split=None) the env's generator
        draws = episode_rng(self.split, seed, self.np_random)
        self.plant, self.identification = self.draw_plant(draws, options)
        self._reset_episode()
        initial = self.initial_action()
        metrics, cost = self._run(initial)
        self._last_action = initial.astype(np.float64)
        self._last_metrics = metrics
        self._last_cost = cost
        self._best_cost = cost
        info = self._get_info()
        info["identification_records"] = self.reset_records(self.identification)
        return self._get_obs(), info

    def step(self, action: Float32Array) -> tuple[Float32Array, float, bool, bool, dict[str, Any]]:
        if self.identification is None:
            raise RuntimeError("PIDTuningEnv.step called before reset()")
        if self._trials >= self.iterations or (
            self._responses and self._responses[-1]["unstable"] > 0
        ):
            raise RuntimeError("PIDTuningEnv.step called after the episode ended; call reset()")
        action = check_action(action, self._act_shape)  # before anything changes
        metrics, cost = self._run(action)
        self._trials += 1
        self._responses.append(metrics)
        self._last_action = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        self._last_metrics = metrics
        self._last_cost = cost
        unstable = metrics["unstable"] > 0
        reward, best = tuning_reward(self._best_cost, cost, unstable, self.unstable_penalty)
        self._best_cost = float(best)
        terminated = unstable or self._trials >= self.iterations
        info = self._get_info(metrics)
        info["unstable"] = unstable
        return self._get_obs(), float(reward), bool(terminated), False, info

    def episode_metrics(self) -> dict[str, float]:
        """Metrics of the best trial of the episode (see the class docstring)."""
        keys = (*METRIC_NAMES, "disturbance_peak_rad", "cost")
        if not self._responses:
            out = dict.fromkeys(keys, float("nan"))
            out.update(unstable_fraction=0.0, final_cost=float("nan"), trials=0.0)
            return out
        best = min(self._responses, key=lambda m: m["cost"])
        out = {k: best[k] for k in keys}
        out["unstable_fraction"] = float(np.mean([m["unstable"] for m in self._responses]))
        out["final_cost"] = self._responses[-1]["cost"]
        out["trials"] = float(len(self._responses))
        return out

    def close(self) -> None:
        self._figure = None  # frees render()'s figure (a later render() makes a new one)
        super().close()

    def render(self) -> NDArray[np.uint8] | None:  # type: ignore[override]
        if self.render_mode != "rgb_array":
            return None
        if self._last_response is None:  # not a blank frame: as a step before reset
            raise RuntimeError("PIDTuningEnv.render() called before reset(); call reset()")
        if self._figure is None:
            self._figure = SeriesFigure(ylabel="angle (rad)", size_px=(480, 300))
        resp = self._last_response
        gains, _ = self.action_to_gains(self._last_action)
        title = (
            f"MedRob/PIDTuning-v0  trial {self._trials}/{self.iterations}  "
            f"Kp={gains[0]:.3g} Ki={gains[1]:.3g} Kd={gains[2]:.3g}  cost={self._last_cost:.2f}"
        )
        return self._figure.draw(
            resp.t_s, {"setpoint": resp.reference_rad, "θ": resp.theta_rad[0]}, title=title
        )
