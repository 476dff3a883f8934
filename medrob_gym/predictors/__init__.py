"""Online, causal motion predictors (respiratory motion, tremor, teleoperation delay).

Every predictor follows one small API (see :mod:`medrob_gym.predictors.base`)::

    from medrob_gym.predictors import make_predictor

    p = make_predictor("nlms", horizon=4, sample_rate_hz=10.0, mu=0.1, taps=8)
    y_hat = p.update(y)            # prediction of y[n + 4] after seeing y[n] (mm)
    Y_hat = p.predict_trace(Y)     # (T, d) -> (T, d), same numbers as update() in a loop
    Z_hat = p.predict_streams(Z)   # (S, T, d) -> (S, T, d), many streams at once

:data:`PREDICTORS` maps each name to its class (each is also a Tracking leaderboard agent);
:data:`EXTRA_PREDICTORS` holds the predictors not on the leaderboard; :data:`ALL_PREDICTORS`
is both, and :func:`make_predictor` builds any of them.
"""

from __future__ import annotations

from typing import Any

from medrob_gym._validation import check_int, check_positive
from medrob_gym.errors import InvalidArgumentError
from medrob_gym.predictors.base import Predictor
from medrob_gym.predictors.fast_lane import FastLanePredictor
from medrob_gym.predictors.gru import GRUPredictor
from medrob_gym.predictors.kalman import KalmanPredictor
from medrob_gym.predictors.knn import KNNPredictor
from medrob_gym.predictors.lms import LMSPredictor, NLMSPredictor, RLSPredictor
from medrob_gym.predictors.ridge import RidgePredictor
from medrob_gym.predictors.simple import MulinPredictor, NonePredictor
from medrob_gym.predictors.svr import SVRPredictor

__all__ = [
    "ALL_PREDICTORS",
    "EXTRA_PREDICTORS",
    "PREDICTORS",
    "FastLanePredictor",
    "GRUPredictor",
    "KNNPredictor",
    "KalmanPredictor",
    "LMSPredictor",
    "MulinPredictor",
    "NLMSPredictor",
    "NonePredictor",
    "Predictor",
    "RLSPredictor",
    "RidgePredictor",
    "SVRPredictor",
    "make_predictor",
]

#: predictor name -> class; every entry is a Tracking leaderboard agent (baselines/tracking.py)
PREDICTORS: dict[str, type[Predictor]] = {
    "none": NonePredictor,
    "mulin": MulinPredictor,
    "lms": LMSPredictor,
    "nlms": NLMSPredictor,
    "rls": RLSPredictor,
    "ridge": RidgePredictor,
    "kalman": KalmanPredictor,
    "svr": SVRPredictor,
    "fast-lane": FastLanePredictor,
    "gru": GRUPredictor,
}

#: predictors that are not leaderboard agents (yet): a new agent adds rows to and re-ranks the
#: Tracking leaderboard, which the leaderboard's owner decides. They follow the same API and
#: are covered by the same API and causality tests as :data:`PREDICTORS`. ``knn`` was added
#: for the ``--protocol pohl2022`` evaluation (:mod:`medrob_gym.predictors.pohl2022`).
EXTRA_PREDICTORS: dict[str, type[Predictor]] = {
    "knn": KNNPredictor,
}

#: every predictor :func:`make_predictor` builds: :data:`PREDICTORS` and :data:`EXTRA_PREDICTORS`
ALL_PREDICTORS: dict[str, type[Predictor]] = {**PREDICTORS, **EXTRA_PREDICTORS}


def make_predictor(
    name: str, horizon: int, sample_rate_hz: float = 26.0, **params: Any
) -> Predictor:
    """Build predictor ``name`` for a horizon of ``horizon`` samples at ``sample_rate_hz``.

    ``params`` are the predictor's hyperparameters (see its class); unknown names and bad
    values raise :class:`~medrob_gym.errors.InvalidArgumentError` at once.
    """
    if name not in ALL_PREDICTORS:
        raise InvalidArgumentError(
            f"predictor: unknown predictor {name!r}; available: {', '.join(ALL_PREDICTORS)}"
        )
    check_int(horizon, "horizon", minimum=1)
    check_positive(sample_rate_hz, "sample_rate_hz")
    cls = ALL_PREDICTORS[name]
    valid = set(cls._get_param_names()) - {"horizon", "sample_rate_hz"}
    unknown = sorted(set(params) - valid)
    if unknown:
        raise InvalidArgumentError(
            f"{name}: unknown hyperparameter(s) {', '.join(unknown)}; "
            f"valid: {', '.join(sorted(valid)) or '(none)'}"
        )
    predictor = cls(horizon=horizon, sample_rate_hz=sample_rate_hz, **params)
    predictor._check_params()
    return predictor
