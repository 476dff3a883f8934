"""``--protocol pohl2022`` and the reference LMS / linear regression of Pohl et al. (2022)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from medrob_gym.predictors import pohl2022
from medrob_gym.predictors.pohl2022 import PohlSequence, evaluate_sequence, pohl_metrics
from medrob_gym.predictors.pohl_reference import linreg_predictions, lms_predictions, windows
from medrob_gym.typing import FloatArray

PERIOD = 23  # samples: divides no natural offset, so a misplaced split breaks the closed form


def sinusoid_sequence(n_periods: int = 20, extra: int = 0) -> PohlSequence:
    """3 markers on straight lines, ``a_p sin(2π t / PERIOD + φ_p)``, test part = whole periods."""
    n_t = pohl2022.VAL_END + n_periods * PERIOD + extra
    t = np.arange(n_t)
    amp = np.array([8.0, 3.0, 0.7])
    phase = np.array([0.0, 0.4, 2.0])
    direction = np.array([[0.0, 0.6, 0.8], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    offset = np.array([[-490.0, 20.0, 3.0], [10.0, 10.0, 10.0], [0.0, -5.0, 100.0]])
    s = amp * np.sin(2 * np.pi * t[:, None] / PERIOD + phase)  # (T, P)
    Y = s[:, :, None] * direction[None] + offset[None]
    return PohlSequence("sine", ("a", "b", "c"), Y)


def breathing(n_t: int, d: int, seed: int) -> FloatArray:
    rng = np.random.default_rng(seed)
    t = np.arange(n_t)[:, None]
    base = np.sin(2 * np.pi * t / 37.0 + rng.uniform(0, 6, d)) * rng.uniform(1, 3, d)
    return base + 0.3 * np.sin(4 * np.pi * t / 37.0) + 0.05 * rng.standard_normal((n_t, d))


@pytest.mark.parametrize("h", [1, 2, 5, 11])
def test_none_on_a_sinusoid_has_the_closed_form_nrmse(h: int) -> None:
    # none predicts y[t - h] for y[t]; over whole periods of a_p sin(ωt + φ) the error is
    # 2 a_p |sin(ωh/2)| |cos(...)|, so nRMSE = 2 |sin(π h / PERIOD)| for every amplitude, and
    # RMSE = |sin(π h / PERIOD)| sqrt(2 mean a_p²). Catches: the test part not starting at
    # sample 600 or not ending at the last sample (no longer whole periods: the mean and the
    # sums shift), a horizon off by one, normalising by the whole sequence or by all markers'
    # common mean instead of each marker's test mean (the offsets differ by ~500 mm).
    (r,) = evaluate_sequence(sinusoid_sequence(), ["none"], [h])
    assert r.n_test == 20 * PERIOD
    assert r.nrmse == pytest.approx(2 * abs(np.sin(np.pi * h / PERIOD)), rel=1e-9)
    amp2 = np.mean(np.array([8.0, 3.0, 0.7]) ** 2)
    assert r.rmse_mm == pytest.approx(abs(np.sin(np.pi * h / PERIOD)) * np.sqrt(2 * amp2), 1e-9)


def test_a_test_part_of_partial_periods_breaks_the_closed_form() -> None:
    # the converse of the test above: its tolerance is tight enough to see a 7-sample shift
    (r,) = evaluate_sequence(sinusoid_sequence(extra=7), ["none"], [5])
    assert abs(r.nrmse - 2 * abs(np.sin(np.pi * 5 / PERIOD))) > 1e-6


def test_metrics_by_hand() -> None:
    # 2 markers, 3 test samples. Errors: marker 0: (3,4,0)->5, 0, 0; marker 1: 1, 1, 1 (x).
    # Catches: per-axis instead of 3-D errors, the mean over all markers instead of per
    # marker in the nRMSE denominator, jitter of the truth instead of the prediction.
    truth = np.zeros((4, 2, 3))
    truth[1:, 0, 2] = [0.0, 1.0, 2.0]  # marker 0 moves along z: mean 1, spread² 1+0+1
    truth[1:, 1] = [[100.0, 0, 0], [100.0, 0, 0], [103.0, 0, 0]]  # mean 101: spread² 1+1+4
    pred = truth.copy()
    pred[1, 0] += [3.0, 4.0, 0.0]
    pred[1:, 1, 0] += 1.0
    m = pohl_metrics(truth, pred, 1)
    e = np.array([5.0, 0, 0, 1, 1, 1])
    assert m["mae_mm"] == pytest.approx(e.mean())
    assert m["rmse_mm"] == pytest.approx(np.sqrt(np.mean(e**2)))
    assert m["max_error_mm"] == 5.0
    assert m["nrmse"] == pytest.approx(np.sqrt(28.0) / np.sqrt(2.0 + 6.0))
    # prediction steps: marker 0: (-3,-4,1)->√26, (0,0,1)->1; marker 1: 0, 3
    assert m["jitter_mm"] == pytest.approx((np.sqrt(26.0) + 1.0 + 0.0 + 3.0) / 4)
    assert m["n_test"] == 3


def test_published_and_causal_lms_are_equal_at_h1_and_differ_beyond() -> None:
    # At h = 1 the published update (with the target of the prediction just made) is causal:
    # the same numbers. Beyond, the published form has used h - 1 samples of the future.
    # Catches: a causal form that updates with the wrong pair (off by one: then h = 1
    # differs), or the two forms being the same code (then h > 1 agrees).
    Z = breathing(400, 6, seed=0)
    grid: tuple[list[int], list[int], list[float]] = ([1, 2, 5], [3, 8], [0.02, 0.1])
    pub = lms_predictions(Z, *grid, form="published")
    cau = lms_predictions(Z, *grid, form="causal")
    lanes_per_h = 4
    np.testing.assert_array_equal(pub[:lanes_per_h], cau[:lanes_per_h])
    for k in (1, 2):
        rows = slice(k * lanes_per_h, (k + 1) * lanes_per_h)
        assert np.nanmax(np.abs(pub[rows] - cau[rows])) > 1e-2
    # and the leak helps: at h = 5 the published form has the smaller error
    err = np.sqrt(np.nanmean(np.sum((pub[8:, 300:] - Z[300:]) ** 2, -1), axis=1))
    err_c = np.sqrt(np.nanmean(np.sum((cau[8:, 300:] - Z[300:]) ** 2, -1), axis=1))
    assert np.all(err < err_c)


def test_causal_lms_uses_no_sample_after_the_prediction_time_and_published_does() -> None:
    # A prediction of Z[t] made at t - h may depend on Z[0..t-h] only. Changing Z[m:]
    # must leave every causal prediction with t - h < m unchanged; the published form changes
    # some of them (its W has seen Z up to t - 1). Catches a causal update that reads Z[n + h].
    Z = breathing(300, 3, seed=1)
    Z2 = Z.copy()
    m = 200
    Z2[m:] += 5.0
    h = 4
    for form, leaks in (("causal", False), ("published", True)):
        a = lms_predictions(Z, [h], [6], [0.05], form=form)[0]
        b = lms_predictions(Z2, [h], [6], [0.05], form=form)[0]
        before = slice(0, m + h)  # targets t with t - h < m
        changed = not np.allclose(a[before], b[before], equal_nan=True)
        assert changed is leaks, form
        assert not np.allclose(a[m + h :], b[m + h :])  # later predictions do see the change


def test_linreg_is_least_squares_on_the_pairs_before_train_end() -> None:
    # Compared with numpy's least squares on explicitly built pairs (bias + last k samples,
    # target h ahead, every target < train_end). Catches a training window one pair too long
    # (a target at train_end), the regressor order, a missing bias; the underdetermined case
    # (more regressors than pairs) must give the minimum-norm solution, as pinv does.
    Z = breathing(200, 3, seed=2)
    te, h = 120, 3
    for k in (4, 50):  # 13 regressors on 114 pairs; 151 regressors on 68 pairs
        (P,) = linreg_predictions(Z, [h], [k], train_end=te)
        X = np.array([np.concatenate([[1.0], Z[n - np.arange(k)].ravel()]) for n in range(200)])
        rows = np.arange(k - 1, te - h)
        A = np.linalg.lstsq(X[rows], Z[rows + h], rcond=None)[0]
        np.testing.assert_allclose(P[te:], X[te - h : 200 - h] @ A, rtol=1e-6, atol=1e-8)
        assert np.all(np.isnan(P[:te]))
    assert windows(Z, 2)[5, 1:7].tolist() == [*Z[5], *Z[4]]


SMALL_GRIDS: dict[str, Any] = {
    "nlms": [{"mu": 0.05, "taps": 4}, {"mu": 0.2, "taps": 8}],
    "pohl-lms": {"shl": (3, 8), "learn_rate": (0.01, 0.1)},
    "pohl-linreg": {"shl": (2, 10)},
}


def test_the_test_part_never_influences_the_chosen_grid_point() -> None:
    # The grid search sees the first 600 samples only. Replace the test part by something
    # else entirely: the chosen grid point and its validation RMSE stay the same (the test
    # figures change). Catches a selection on the full-run predictions or on the test score.
    rng = np.random.default_rng(3)
    Y = breathing(720, 9, seed=4).reshape(720, 3, 3) * 3.0
    Y2 = Y.copy()
    Y2[600:] = Y2[600:][::-1] * 1.7 + rng.standard_normal((120, 3, 3))
    methods = ["nlms", "pohl-lms", "pohl-linreg"]
    a = evaluate_sequence(
        PohlSequence("s", ("a", "b", "c"), Y), methods, [1, 4, 12], grids=SMALL_GRIDS
    )
    b = evaluate_sequence(
        PohlSequence("s", ("a", "b", "c"), Y2), methods, [1, 4, 12], grids=SMALL_GRIDS
    )
    assert [(r.label, r.horizon_samples) for r in a] == [(r.label, r.horizon_samples) for r in b]
    assert len(a) == 3 * 4  # nlms, pohl-lms published + causal, pohl-linreg
    for ra, rb in zip(a, b, strict=True):
        assert ra.params == rb.params
        assert ra.val_rmse_mm == rb.val_rmse_mm
        assert ra.rmse_mm != rb.rmse_mm
    # the grids were searched: not every choice is the first grid point
    first = {"nlms": {"mu": 0.05, "taps": 4}, "pohl-lms": {"shl": 3, "learn_rate": 0.01}}
    assert any(r.params != first.get(r.method, {"shl": 2}) for r in a)


def test_bundled_recordings_are_their_sequences() -> None:
    # The rows equal their data.mat (checked once by hand: to float32); here their lengths
    # (pred_par.xlsx tmax_pred of sequences 1-6). Catches keeping the last row of a file
    # without a sentinel, or dropping one more row of a file whose sentinel was removed.
    from medrob_gym.signals import load_dataset

    seqs = pohl2022.sequences(load_dataset("extmarker"))
    assert [s.position_mm.shape for s in seqs] == [
        (n, 3, 3) for n in (2220, 1383, 1297, 1422, 1307, 1171)
    ]
    assert seqs[0].markers == (
        "201205101519-LAC-1-T-222-6",
        "201205101519-UAC-1-T-222-6",
        "201205101519-UCC-1-T-222-6",
    )


def _head_and_other_tail() -> tuple[PohlSequence, PohlSequence]:
    rng = np.random.default_rng(5)
    Y = breathing(700, 9, seed=6).reshape(700, 3, 3) * 3.0
    Y2 = Y.copy()
    Y2[600:] = Y2[600:][::-1] * 1.4 + rng.standard_normal((100, 3, 3))
    return PohlSequence("s", ("a", "b", "c"), Y), PohlSequence("s", ("a", "b", "c"), Y2)


def test_knn_and_the_combination_choose_on_validation_only() -> None:
    # The grid points added after the first test figures (knn, ridge+knn) go through the same
    # selection: replacing the test part changes no choice and no validation RMSE. Catches a
    # combination weight chosen on the full-run predictions.
    seq, seq2 = _head_and_other_tail()
    grids = {"knn": [{"k": 10}, {"degree": 0, "k": 5}]}
    a = evaluate_sequence(seq, ["knn", "ridge+knn"], [1, 6, 15], grids=grids)
    b = evaluate_sequence(seq2, ["knn", "ridge+knn"], [1, 6, 15], grids=grids)
    assert len(a) == 2 * 3
    for ra, rb in zip(a, b, strict=True):
        assert (ra.params, ra.val_rmse_mm) == (rb.params, rb.val_rmse_mm)
        assert ra.rmse_mm != rb.rmse_mm
    assert {r.params["weight"] for r in a if r.method == "ridge+knn"} - {0.0, 1.0}, (
        "the combination never mixed: the test would not see a mixing bug"
    )


def test_combination_weight_0_is_ridge_and_1_is_knn_exactly() -> None:
    # Catches the weight applied to the wrong member (swapped), or a mix that is not the
    # plain convex combination (e.g. a renormalised or shifted mean).
    seq, _ = _head_and_other_tail()
    kw: dict[str, Any] = {"keep_predictions": True}
    (ridge,) = evaluate_sequence(seq, ["ridge"], [5], grids={"ridge": [{}]}, **kw)
    (knn,) = evaluate_sequence(seq, ["knn"], [5], grids={"knn": [{}]}, **kw)
    for w, ref in ((0.0, ridge), (1.0, knn)):
        (r,) = evaluate_sequence(
            seq, ["ridge+knn"], [5], grids={"ridge+knn": [{"weight": w}]}, **kw
        )
        assert r.predictions is not None and ref.predictions is not None
        np.testing.assert_array_equal(r.predictions, ref.predictions)
        assert r.nrmse == ref.nrmse
    assert ridge.predictions is not None and knn.predictions is not None
    (half,) = evaluate_sequence(
        seq, ["ridge+knn"], [5], grids={"ridge+knn": [{"weight": 0.25}]}, **kw
    )
    assert half.predictions is not None
    np.testing.assert_allclose(
        half.predictions[600:], 0.75 * ridge.predictions[600:] + 0.25 * knn.predictions[600:]
    )
    assert not np.allclose(ridge.predictions[600:], knn.predictions[600:])
