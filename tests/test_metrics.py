"""Prediction metrics: closed forms, the reference, alignment."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from medrob_gym.errors import InvalidArgumentError
from medrob_gym.predictors import make_predictor
from medrob_gym.predictors.metrics import (
    error_norms,
    jitter,
    max_error,
    p95_error,
    prediction_errors,
    relative_rms,
    rmse,
    score_prediction,
)
from medrob_gym.signals import synthetic_trace


def test_closed_forms_on_a_3_4_5_error() -> None:
    truth = np.zeros((4, 3))
    pred = np.array([[3.0, 4.0, 0.0]] * 2 + [[0.0, 0.0, 0.0]] * 2)
    np.testing.assert_allclose(error_norms(truth, pred), [5.0, 5.0, 0.0, 0.0])
    assert rmse(truth, pred) == pytest.approx(np.sqrt(12.5))
    assert max_error(truth, pred) == 5.0
    assert p95_error(truth, pred) == pytest.approx(5.0)
    assert relative_rms(truth, pred, 2 * pred) == pytest.approx(0.5)


def test_jitter_is_the_mean_step_of_the_prediction() -> None:
    pred = np.cumsum(np.tile([[0.0, 3.0, 4.0]], (11, 1)), axis=0)
    assert jitter(pred) == pytest.approx(5.0)
    assert jitter(pred[:1]) == 0.0


@settings(max_examples=30, deadline=None)
@given(
    horizon=st.integers(1, 12),
    seed=st.integers(0, 10_000),
    start=st.integers(0, 50),
)
def test_relative_rms_of_none_is_exactly_one(horizon: int, seed: int, start: int) -> None:
    Y = synthetic_trace(20.0, 10.0, axes=3, seed=seed, noise_mm=0.1).position_mm
    pred = make_predictor("none", horizon, 10.0).predict_trace(Y)
    score = score_prediction(Y, pred, horizon, start)
    assert score.relative_rms == 1.0
    assert score.n_samples == Y.shape[0] - horizon - start


def test_alignment_pairs_prediction_n_with_target_n_plus_h() -> None:
    Y = np.arange(10.0)[:, None]
    truth, pred, ref = prediction_errors(Y, Y + 3.0, horizon=3, start=2)
    np.testing.assert_array_equal(truth[:, 0], np.arange(5.0, 10.0))
    np.testing.assert_array_equal(pred[:, 0], np.arange(2.0, 7.0) + 3.0)
    np.testing.assert_array_equal(ref[:, 0], np.arange(2.0, 7.0))
    # a perfect predictor of a ramp scores 0
    assert score_prediction(Y, Y + 3.0, 3, 2).rmse_mm == 0.0


def test_bad_input() -> None:
    with pytest.raises(InvalidArgumentError, match="start"):
        prediction_errors(np.zeros((10, 1)), np.zeros((10, 1)), horizon=3, start=7)
    with pytest.raises(InvalidArgumentError, match="y_pred"):
        rmse(np.zeros((3, 2)), np.zeros((3, 3)))
    with pytest.raises(InvalidArgumentError, match="reference"):
        relative_rms(np.zeros((3, 1)), np.ones((3, 1)), np.zeros((3, 1)))
