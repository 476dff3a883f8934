"""Accuracy and smoothness metrics of motion prediction (all distances in mm).

Alignment: a predictor's output ``Y_hat[n]`` is its prediction of ``Y[n + h]`` (made after seeing
``Y[0..n]``). :func:`prediction_errors` pairs them; the reference ``none`` predicts ``Y[n]``.
The relative RMS (Ernst et al. 2013) is ``RMS(error) / RMS(error of none)`` on the same samples,
so 1 means "no better than holding the newest sample", 0 is perfect.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from medrob_gym._validation import as_finite_array, check_int
from medrob_gym.errors import InvalidArgumentError
from medrob_gym.typing import FloatArray

__all__ = [
    "PredictionScore",
    "error_norms",
    "jitter",
    "max_error",
    "p95_error",
    "prediction_errors",
    "relative_rms",
    "rmse",
    "score_prediction",
]


def _pair(y_true: FloatArray, y_pred: FloatArray) -> tuple[FloatArray, FloatArray]:
    a = as_finite_array(y_true, "y_true")
    b = as_finite_array(y_pred, "y_pred")
    if a.ndim == 1:
        a, b = a[:, None], b[:, None] if b.ndim == 1 else b
    if a.shape != b.shape:
        raise InvalidArgumentError(f"y_pred: shape {b.shape} differs from y_true {a.shape}")
    return a, b


def error_norms(y_true: FloatArray, y_pred: FloatArray) -> FloatArray:
    """Euclidean error per sample, ``‖y_true[n] - y_pred[n]‖`` (``(T,)``, mm)."""
    a, b = _pair(y_true, y_pred)
    return np.asarray(np.linalg.norm(a - b, axis=-1))


def rmse(y_true: FloatArray, y_pred: FloatArray) -> float:
    """Root mean square of the 3D Euclidean error, mm."""
    e = error_norms(y_true, y_pred)
    return float(np.sqrt(np.mean(e * e)))


def relative_rms(y_true: FloatArray, y_pred: FloatArray, y_ref: FloatArray) -> float:
    """``RMS(y_true - y_pred) / RMS(y_true - y_ref)`` on the same samples (``y_ref``: ``none``)."""
    ref = rmse(y_true, y_ref)
    if ref == 0.0:
        raise InvalidArgumentError("y_ref: the reference error is 0 (constant signal?)")
    return rmse(y_true, y_pred) / ref


def max_error(y_true: FloatArray, y_pred: FloatArray) -> float:
    """Largest Euclidean error, mm."""
    return float(np.max(error_norms(y_true, y_pred)))


def p95_error(y_true: FloatArray, y_pred: FloatArray) -> float:
    """95th percentile of the Euclidean error, mm."""
    return float(np.percentile(error_norms(y_true, y_pred), 95.0))


def jitter(y_pred: FloatArray) -> float:
    """Mean distance between consecutive predictions, ``mean ‖ŷ[n+1] - ŷ[n]‖`` (mm)."""
    p = as_finite_array(y_pred, "y_pred")
    if p.ndim == 1:
        p = p[:, None]
    if p.shape[0] < 2:
        return 0.0
    return float(np.mean(np.linalg.norm(np.diff(p, axis=0), axis=-1)))


def prediction_errors(
    Y: FloatArray, Y_hat: FloatArray, horizon: int, start: int = 0
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``(truth, prediction, reference)`` aligned: ``Y[n+h]``, ``Y_hat[n]``, ``Y[n]``.

    Over ``n`` in ``[start, T - h)``: the predictions whose target exists and that were made
    at or after sample ``start`` (the end of the warm-up).
    """
    h = check_int(horizon, "horizon", minimum=1)
    s = check_int(start, "start", minimum=0)
    Y = as_finite_array(Y, "Y", ndim=2)
    Y_hat = as_finite_array(Y_hat, "Y_hat", shape=Y.shape)
    n_t = Y.shape[0]
    if s >= n_t - h:
        raise InvalidArgumentError(
            f"start: {s} leaves no sample to score (trace of {n_t} samples, horizon {h})"
        )
    return Y[s + h :], Y_hat[s : n_t - h], Y[s : n_t - h]


@dataclass(frozen=True)
class PredictionScore:
    """The metrics of one prediction run (mm; ``relative_rms`` is dimensionless)."""

    rmse_mm: float
    relative_rms: float
    max_error_mm: float
    p95_error_mm: float
    jitter_mm: float
    n_samples: int

    def as_dict(self) -> dict[str, float | int]:
        return asdict(self)


def score_prediction(
    Y: FloatArray, Y_hat: FloatArray, horizon: int, start: int = 0
) -> PredictionScore:
    """Every metric of ``Y_hat`` (predictions ``horizon`` samples ahead) from sample ``start``."""
    truth, pred, ref = prediction_errors(Y, Y_hat, horizon, start)
    return PredictionScore(
        rmse_mm=rmse(truth, pred),
        relative_rms=relative_rms(truth, pred, ref),
        max_error_mm=max_error(truth, pred),
        p95_error_mm=p95_error(truth, pred),
        jitter_mm=jitter(pred),
        n_samples=int(truth.shape[0]),
    )
