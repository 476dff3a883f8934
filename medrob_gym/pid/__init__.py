"""PID tuning of a robot joint: the plant, a vectorised closed-loop simulator, identification
experiments, response metrics and classical tuning rules.

The building blocks of ``MedRob/PIDTuning-v0`` (:mod:`medrob_gym.envs.pid_tuning`) and of the
tuners in :mod:`medrob_gym.baselines.pid`; usable on their own::

    from medrob_gym.pid import JointParams, simulate_closed_loop, response_metrics, StepScenario
    sc = StepScenario()
    resp = simulate_closed_loop(JointParams(), [[100, 500, 3], [50, 100, 2]], sc)
    response_metrics(resp, sc)["itae"]          # one ITAE per gain set
"""

from __future__ import annotations

from medrob_gym.pid.experiments import (
    IDENTIFICATION_FEATURES,
    Identification,
    RelayResult,
    StepResult,
    fit_fopdt,
    identify,
    joint_frequency_response,
    relay_experiment,
    relay_feedback_linear,
    step_experiment,
    ultimate_point,
)
from medrob_gym.pid.metrics import (
    METRIC_NAMES,
    CostWeights,
    response_cost,
    response_metrics,
    unstable_cost,
)
from medrob_gym.pid.plant import (
    DEFAULT_RANGES,
    GRAVITY_MPS2,
    JointParams,
    joint_from_planar_arm,
    sample_joint_params,
)
from medrob_gym.pid.rules import (
    cohen_coon,
    simc,
    ziegler_nichols_relay,
    ziegler_nichols_step,
)
from medrob_gym.pid.simulate import (
    PlantArrays,
    Response,
    StepScenario,
    simulate_closed_loop,
    simulate_open_loop,
    simulate_relay,
)

__all__ = [
    "DEFAULT_RANGES",
    "GRAVITY_MPS2",
    "IDENTIFICATION_FEATURES",
    "METRIC_NAMES",
    "CostWeights",
    "Identification",
    "JointParams",
    "PlantArrays",
    "RelayResult",
    "Response",
    "StepResult",
    "StepScenario",
    "cohen_coon",
    "fit_fopdt",
    "identify",
    "joint_frequency_response",
    "joint_from_planar_arm",
    "relay_experiment",
    "relay_feedback_linear",
    "response_cost",
    "response_metrics",
    "sample_joint_params",
    "simc",
    "simulate_closed_loop",
    "simulate_open_loop",
    "simulate_relay",
    "step_experiment",
    "ultimate_point",
    "unstable_cost",
    "ziegler_nichols_relay",
    "ziegler_nichols_step",
]
