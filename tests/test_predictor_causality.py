"""Causality of every predictor: changing the samples after ``t`` changes no prediction made at
or before ``t``, through ``update``, ``predict_trace`` and ``predict_streams``.

Plausible bugs these catch: a vectorised ``_run`` that reads ``Y[n + h]`` (or any later row)
while computing the prediction of sample ``n``; a learning rule that pairs a regressor with a
target that has not arrived yet (``y[n + h]`` at sample ``n``); a normalisation or a "warm-up"
fitted on the whole trace (its mean, RMS or length); a stream of ``predict_streams`` leaking
into another. The comparison is exact: the same past must give bit-identical predictions.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from medrob_gym.predictors import ALL_PREDICTORS, Predictor, make_predictor
from medrob_gym.signals import synthetic_trace

RATE_HZ = 10.0
#: (horizon in samples, the times t after which the samples are perturbed)
CASES = ((1, (0, 57, 150)), (4, (3, 120, 196)))


def _params(name: str) -> dict[str, Any]:
    # svr retrains often enough on a short trace to make its learning rule part of the test
    return {"window_s": 8.0, "retrain_every": 15} if name == "svr" else {}


def _make(name: str, horizon: int) -> Predictor:
    return make_predictor(name, horizon, RATE_HZ, **_params(name))


def _signal(name: str, seed: int) -> np.ndarray:
    n = 200 if name == "svr" else 320  # every t of CASES is < n - 2
    return synthetic_trace(n / RATE_HZ, RATE_HZ, axes=3, seed=seed, noise_mm=0.1).position_mm[:n]


def _perturbed(Y: np.ndarray, t: int, rng: np.random.Generator) -> np.ndarray:
    """``Y`` with every sample after ``t`` changed (a jump, a drift and noise, mm)."""
    Z = Y.copy()
    m = Z.shape[0] - t - 1
    Z[t + 1 :] += 5.0 * rng.standard_normal(3) + np.linspace(0.0, 8.0, m)[:, None]
    Z[t + 1 :] += rng.standard_normal((m, 3))
    return Z


def _per_sample(name: str, horizon: int, Y: np.ndarray) -> np.ndarray:
    p = _make(name, horizon)
    return np.array([p.update(y) for y in Y])


@pytest.mark.parametrize("name", list(ALL_PREDICTORS))
def test_future_samples_change_no_earlier_prediction(name: str) -> None:
    rng = np.random.default_rng(2024)
    Y = _signal(name, seed=11)
    other = _signal(name, seed=12) * 0.7 - 4.0
    for horizon, times in CASES:
        # each path is compared with itself on the unperturbed signal (bit for bit)
        ref_trace = _make(name, horizon).predict_trace(Y)
        ref_update = _per_sample(name, horizon, Y)
        ref_streams = _make(name, horizon).predict_streams(np.stack([Y, other]))
        for t in times:
            Z = _perturbed(Y, t, rng)
            out = _make(name, horizon).predict_trace(Z)
            np.testing.assert_array_equal(out[: t + 1], ref_trace[: t + 1], err_msg=f"t={t}")
            # the perturbation is seen (the test is not vacuous): the next prediction moves
            assert not np.allclose(out[t + 1], ref_trace[t + 1])
            upd = _per_sample(name, horizon, Z)
            np.testing.assert_array_equal(upd[: t + 1], ref_update[: t + 1], err_msg=f"t={t}")
            # stream 0 perturbed after t, stream 1 untouched
            streams = _make(name, horizon).predict_streams(np.stack([Z, other]))
            np.testing.assert_array_equal(streams[0, : t + 1], ref_streams[0, : t + 1])
            np.testing.assert_array_equal(streams[1], ref_streams[1], err_msg="streams leak")
