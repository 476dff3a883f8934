"""The study script docs/scripts/gru_ridge_residual.py behind docs/predictors.md's rows "a
network pre-trained on ``ridge``'s residual": its online predictor sees exactly the inputs it
was trained on, starts as ``ridge``, is causal, and its pre-training never sees the held-out
session."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np
import pytest
from doc_scripts import doc_script

from medrob_gym.predictors.gru import causal_features
from medrob_gym.predictors.protocol import uniform
from medrob_gym.predictors.ridge import RidgePredictor
from medrob_gym.signals import recording_of, resample

FS = 10.0
K = 10


def _breathing(T: int, seed: int) -> np.ndarray:
    """``(T, 3)`` mm at 10 Hz: a 4 s breathing cycle with an irregular amplitude, drift, noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(T) / FS
    amp = 1.0 + 0.2 * np.cumsum(rng.standard_normal(T)) / np.sqrt(T)
    main = amp * np.sin(2 * np.pi * t / 4.0 + 0.3 * np.sin(2 * np.pi * t / 37.0))
    Y = np.stack([8.0 * main, -2.0 * main + 0.01 * t, 0.5 * main], axis=1)
    return Y + 0.1 * rng.standard_normal(Y.shape)


def _network(n_in: int, feedback: bool, seed: int, zero_head: bool) -> Any:
    import torch

    mod = doc_script("gru_ridge_residual")
    torch.manual_seed(seed)
    cfg = replace(mod.CONFIG, hidden=8)
    gru, head = torch.nn.GRU(n_in, 8, batch_first=True), torch.nn.Linear(8, 1)
    if zero_head:
        torch.nn.init.zeros_(head.weight)
        torch.nn.init.zeros_(head.bias)
    return mod.weights_of(gru, head, cfg, {"feedback": feedback})


class _Recording:
    """A network that records the inputs of every step (and otherwise is ``net``)."""

    def __init__(self, net: Any) -> None:
        self.net, self.meta = net, net.meta
        self.inputs: list[np.ndarray] = []

    def __getattr__(self, name: str) -> Any:
        return getattr(self.net, name)

    def step(self, x: np.ndarray, h: np.ndarray) -> np.ndarray:
        self.inputs.append(x.copy())
        return np.asarray(self.net.step(x, h))


@pytest.mark.parametrize("feedback", [False, True])
@pytest.mark.parametrize("h", [1, 4, 10])
def test_the_online_inputs_are_the_training_inputs(h: int, feedback: bool) -> None:
    """Catches a skew between pre-training and online use: the feedback error of the prediction
    made at n - h + 1 (an off-by-one), ``ridge``'s prediction at another horizon or sign, the
    horizon input as h instead of h / K, or a different clipping."""
    mod = doc_script("gru_ridge_residual")
    Y = _breathing(400, seed=1)
    seqs = mod.sequences([(Y, mod.ridge_ahead(Y))], feedback)
    net = _Recording(_network(5 if feedback else 4, feedback, seed=0, zero_head=False))
    p = mod.ResidualGRU(h, FS, net)
    p.predict_trace(Y)
    online = np.stack(net.inputs)  # (T, 3 axes, inputs)
    for a in range(3):
        X, rho, _, _, err = seqs[a]
        trained = [X, rho[:, h - 1 : h], np.full((len(Y), 1), h / K)]
        if feedback:
            trained.append(err[:, h - 1 : h])
        np.testing.assert_allclose(online[:, a], np.concatenate(trained, axis=1), atol=1e-6)
    if feedback:  # not all zero: the comparison above does test the feedback input
        assert np.abs(online[h + 1 :, :, 4]).min(axis=0).max() > 0


def test_the_feedback_input_at_n_plus_k_is_the_residual_target_of_n() -> None:
    """The error of ``ridge``'s prediction made at n is the network's target at n and, once its
    target has arrived, the feedback input at n + k, both in mm: catches an error read k - 1 or
    k + 1 samples late, a sign, or a target that is not ``ridge``'s residual."""
    mod = doc_script("gru_ridge_residual")
    Y = _breathing(300, seed=2)
    R = mod.ridge_ahead(Y)
    _, rho, target, _, err = mod.sequences([(Y, R)], feedback=True)[0]  # axis 0
    _, S = causal_features(Y, FS, mod.CONFIG.scale_tau_s, mod.CONFIG.mean_tau_s)
    s = S[:, 0]
    for k in (1, 3, 10):
        miss_mm = Y[k:, 0] - R[k - 1][:-k, 0]  # y[n+k] - ŷ_ridge[n+k | n]
        residual = target[:-k, k - 1] - rho[:-k, k - 1]
        # where no ±10 clip binds (it does at the start, while the running RMS is small, and
        # where ridge's 1 s prediction is more than 10 RMS increments away)
        free = (np.abs(target[:-k, k - 1]) < 9.99) & (np.abs(rho[:-k, k - 1]) < 9.99)
        free &= np.abs(err[k:, k - 1]) < 9.99
        assert free.mean() > 0.5
        np.testing.assert_allclose((residual * s[:-k])[free], miss_mm[free], rtol=1e-5, atol=1e-4)
        np.testing.assert_allclose(
            (err[k:, k - 1] * s[k:])[free], miss_mm[free], rtol=1e-5, atol=1e-4
        )
        assert np.all(err[:k, k - 1] == 0)  # no prediction has met its target yet
        assert np.all(np.isnan(target[-k:, k - 1]))  # targets beyond the signal: none


@pytest.mark.parametrize("feedback", [False, True])
def test_an_untrained_network_predicts_as_ridge_until_the_first_solve(feedback: bool) -> None:
    """The head starts at zero, so before the online stage's first solve (its first pair at
    n - h = 1 s, the solve 20 pairs later) the prediction is ``ridge``'s: catches a sign or
    a missing scale on ``ridge``'s input, or a ``ridge`` inside at another horizon."""
    mod = doc_script("gru_ridge_residual")
    Y, h = _breathing(400, seed=3), 4
    net = _network(5 if feedback else 4, feedback, seed=1, zero_head=True)
    got = mod.ResidualGRU(h, FS, net).predict_trace(Y)
    ridge = RidgePredictor(h, FS).predict_trace(Y)
    first_solve = h + int(FS) + 20 - 1  # the prediction made here uses the first correction
    np.testing.assert_allclose(got[:first_solve], ridge[:first_solve], rtol=1e-12, atol=1e-12)
    assert np.abs(got[first_solve:] - ridge[first_solve:]).max() > 1e-3


def test_the_residual_predictor_is_causal() -> None:
    """Changing the samples after t changes no prediction made at or before t."""
    mod = doc_script("gru_ridge_residual")
    Y = _breathing(300, seed=4)
    net = _network(5, True, seed=2, zero_head=False)
    base = mod.ResidualGRU(4, FS, net).predict_trace(Y)
    for t in (40, 150):
        Z = Y.copy()
        Z[t + 1 :] += 5.0 * np.random.default_rng(t).standard_normal(Z[t + 1 :].shape)
        other = mod.ResidualGRU(4, FS, net).predict_trace(Z)
        np.testing.assert_array_equal(other[: t + 1], base[: t + 1])
        assert np.abs(other[t + 1 :] - base[t + 1 :]).max() > 0.1


def test_ridge_is_odd_so_a_flipped_recording_reuses_its_predictions() -> None:
    """``signals_with_ridge`` gives a sign-flipped recording ``-R``: exact only while ``ridge``
    is odd in y (no bias term, no sign-dependent choice)."""
    Y = _breathing(300, seed=5)
    for k in (1, 10):
        p = RidgePredictor(k, FS)
        np.testing.assert_allclose(p.predict_trace(-Y), -p.predict_trace(Y), rtol=0, atol=1e-12)


def test_every_training_signal_is_labelled_with_its_session() -> None:
    """The held-out session is left out by these labels: catches a recording given its
    neighbour's session (a wrong stride over warps and flips) or a flip given ``+R``."""
    mod = doc_script("gru_ridge_residual")
    sessions = ("201205101519", "201205111055")
    warps = (1.0, 1.25)
    cfg = replace(mod.CONFIG, sessions=sessions, time_warps=warps, n_synthetic=2, synthetic_s=40.0)
    signals = mod.signals_with_ridge(cfg)
    recordings = mod.train_recordings(cfg)
    real = [s for s in signals if s[0] is not None]
    assert len(real) == 2 * len(warps) * len(recordings) and len(signals) == len(real) + 2
    i = 0
    for tr in recordings:
        for warp in warps:
            expected = np.asarray(
                (uniform(tr) if warp == 1 else resample(tr, FS * warp)).position_mm
            )
            for sign in (1.0, -1.0):
                session, Y, R = real[i]
                i += 1
                assert session == recording_of(tr)
                np.testing.assert_array_equal(Y, sign * expected)
                np.testing.assert_allclose(R[3], RidgePredictor(4, FS).predict_trace(Y), atol=1e-9)
    assert {s[0] for s in real} == set(sessions)


def test_pre_training_never_sees_the_held_out_session() -> None:
    """A held-out session whose signal is garbage leaves the network bit-identical to one
    trained without it at all; the same signal, not held out, changes it (catches an inverted
    or missing exclusion)."""
    mod = doc_script("gru_ridge_residual")
    Y1, Y2, bad = _breathing(300, 6), _breathing(300, 7), 50.0 * _breathing(300, 8)[::-1]
    signals = [
        ("a", Y1, mod.ridge_ahead(Y1)),
        (None, Y2, mod.ridge_ahead(Y2)),
    ]
    garbage = ("held", bad, mod.ridge_ahead(bad))

    def train(sigs: list[Any], held: str) -> Any:
        return mod.pretrain(sigs, held, seed=0, feedback=True, steps=2)

    without = train(signals, "held")
    held_out = train([*signals, garbage], "held")
    seen = train([*signals, garbage], "zzz")  # nothing held out: the garbage is trained on
    np.testing.assert_array_equal(held_out.W_ih, without.W_ih)
    np.testing.assert_array_equal(held_out.W_out, without.W_out)
    assert np.abs(seen.W_ih - without.W_ih).max() > 1e-4


def test_the_shrunk_correction_fits_the_share_of_the_correction_that_is_right() -> None:
    """Closed forms: a correction twice the one that is right is halved (β = 0.5) once its
    first target has arrived, an exact one is kept (β = 1), none gives ``ridge``. Catches
    a pair matched with the target of another sample (β then is not 0.5), or β applied to the
    wrong term."""
    shrunk = doc_script("gru_ridge_residual").shrunk
    Y, h = _breathing(300, seed=9), 4
    R = RidgePredictor(h, FS).predict_trace(Y)
    truth = np.vstack([Y[h:], Y[-1:].repeat(h, axis=0)])  # Y[n + h] (held at the end)
    np.testing.assert_array_equal(shrunk(Y, R, R, h, 100.0), R)
    twice = R + 2.0 * (truth - R)
    got = shrunk(Y, twice, R, h, 100.0)
    np.testing.assert_allclose(got[h:-h], truth[h:-h], rtol=1e-9, atol=1e-9)
    np.testing.assert_array_equal(got[:h], twice[:h])  # no target yet: β = 1
    np.testing.assert_allclose(shrunk(Y, truth, R, h, 100.0)[h:], truth[h:], atol=1e-9)


def test_the_shrunk_correction_is_causal() -> None:
    """β at n uses the targets that have arrived by n only: changing the samples after t
    changes nothing at or before t."""
    shrunk = doc_script("gru_ridge_residual").shrunk
    rng = np.random.default_rng(10)
    Y = _breathing(300, seed=10)
    P, R = Y + rng.standard_normal(Y.shape), Y + rng.standard_normal(Y.shape)
    base = shrunk(Y, P, R, 4, 30.0)
    Z = Y.copy()
    Z[151:] += 3.0
    other = shrunk(Z, P, R, 4, 30.0)
    np.testing.assert_array_equal(other[:151], base[:151])
    assert np.abs(other[151:] - base[151:]).max() > 1e-3
