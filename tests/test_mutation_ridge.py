"""The online ridge predictor against independent references built from its module docstring.

The references: a plain per-sample Python loop (every pair kept, the forgotten Gram matrix
rebuilt from scratch at each fit, solved with ``numpy.linalg.solve``) and scikit-learn's
``Ridge`` with ``sample_weight = λ^(n-i)``. They pin the forgetting exponent, the pair of each
sample, the fit times, the scale-free regularisation, the lane errors and the lane choice.
"""

from __future__ import annotations

import inspect
import itertools
import math

import numpy as np
import pytest
import threadpoolctl
from sklearn.linear_model import Ridge

from medrob_gym.errors import InvalidArgumentError
from medrob_gym.predictors import make_predictor, ridge
from medrob_gym.predictors.base import Predictor
from medrob_gym.predictors.fast_lane import FastLanePredictor
from medrob_gym.predictors.ridge import RidgePredictor


def _signal(n: int, seed: int, d: int = 3) -> np.ndarray:
    """A random walk with a slow sine: a few mm, every axis different."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 10.0
    walk = np.cumsum(rng.standard_normal((n, d)) * 0.3, axis=0)
    return walk + 2.0 * np.sin(2 * np.pi * 0.25 * t)[:, None] * (1.0 + np.arange(d))


def _regressor(y: np.ndarray, n: int, m: int) -> np.ndarray:
    """u[n]: the last ``m`` one-sample increments of all axes, newest first (0 before y[0])."""
    d = y.shape[1]
    parts = [y[n - j] - y[n - j - 1] if n - j >= 1 else np.zeros(d) for j in range(m)]
    return np.concatenate(parts)


def _reference(
    y: np.ndarray,
    h: int,
    taps: tuple[int, ...],
    alphas: tuple[float, ...],
    lam: float,
    every: int,
    window_s: float,
    fs: float,
) -> tuple[np.ndarray, list[int], list[np.ndarray]]:
    """Per-sample reference from the docstring: (outputs, chosen lane per sample, weights)."""
    n_t, d = y.shape
    lanes = [(m, a) for m in taps for a in alphas]
    weights = [np.zeros((m * d, d)) for m, _ in lanes]
    beta = math.exp(-1.0 / (window_s * fs))
    errors = [0.0] * len(lanes)
    pairs: list[int] = []  # the samples i whose pair (u[i-h], y[i] - y[i-h]) is known
    made: dict[int, list[np.ndarray]] = {}
    out, chosen = [], []
    lane = 0
    for n in range(n_t):
        if n >= h:
            pairs.append(n)
            for li in range(len(lanes)):
                e = y[n] - made[n - h][li]
                errors[li] = beta * errors[li] + float(e @ e)
            lane = min(range(len(lanes)), key=lambda li: (errors[li], li))
            if len(pairs) % every == 0:
                for li, (m, a) in enumerate(lanes):
                    k = m * d
                    G = np.zeros((k, k))
                    b = np.zeros((k, d))
                    for i in pairs:
                        u = _regressor(y, i - h, m)
                        w = lam ** (n - i)
                        G += w * np.outer(u, u)
                        b += w * np.outer(u, y[i] - y[i - h])
                    if not np.any(G):  # only u = 0 so far (the first sample): b = 0 too
                        weights[li] = np.zeros((k, d))
                        continue
                    A = G + a * np.trace(G) / k * np.eye(k)
                    weights[li] = np.linalg.solve(A, b)
        made[n] = [y[n] + weights[li].T @ _regressor(y, n, m) for li, (m, _) in enumerate(lanes)]
        out.append(made[n][lane])
        chosen.append(lane)
    return np.array(out), chosen, weights


def _lane_weights(p: RidgePredictor, stream: int, lane: int) -> np.ndarray:
    """Lane ``lane``'s weights (all ``max(taps)·d`` rows) of stream ``stream``."""
    d = p.n_axes_
    return p.W_[stream, :, lane * d : (lane + 1) * d]


def test_trace_equals_the_per_sample_reference_with_lane_switches() -> None:
    y = _signal(150, seed=11)
    h, taps, alphas, lam, every, window_s, fs = 2, (1, 3), (0.05, 2.0), 0.97, 9, 0.8, 10.0
    p = RidgePredictor(
        h, fs, taps=taps, alphas=alphas, forgetting=lam, refit_every=every, window_s=window_s
    )
    out = p.predict_trace(y)
    ref, chosen, weights = _reference(y, h, taps, alphas, lam, every, window_s, fs)
    assert len(set(chosen)) >= 3  # the data exercise the lane choice
    np.testing.assert_allclose(out, ref, rtol=1e-9, atol=1e-10)
    assert p.lane_[0] == chosen[-1]
    for li, (m, _) in enumerate(p.lanes):
        w = _lane_weights(p, 0, li)
        np.testing.assert_allclose(w[: m * 3], weights[li], rtol=1e-9, atol=1e-12)
        np.testing.assert_array_equal(w[m * 3 :], 0.0)  # rows beyond the lane's taps


def test_per_sample_path_horizon_one_and_refit_every_sample() -> None:
    y = _signal(60, seed=0, d=2)
    h, taps, alphas, lam, every, window_s, fs = 1, (2,), (3.0, 0.001), 0.9, 1, 0.5, 20.0
    p = RidgePredictor(
        h, fs, taps=taps, alphas=alphas, forgetting=lam, refit_every=every, window_s=window_s
    )
    out = np.array([p.update(v) for v in y])
    ref, chosen, _ = _reference(y, h, taps, alphas, lam, every, window_s, fs)
    assert sum(a != b for a, b in itertools.pairwise(chosen)) >= 3  # the lane switches
    np.testing.assert_allclose(out, ref, rtol=1e-9, atol=1e-10)


def test_streams_choose_lanes_and_fit_independently() -> None:
    a, b = _signal(120, seed=1), 0.2 * _signal(120, seed=2)[::-1].copy()
    h, taps, alphas, lam, every, window_s, fs = 3, (2, 4), (0.1,), 0.95, 10, 1.0, 10.0
    p = RidgePredictor(
        h, fs, taps=taps, alphas=alphas, forgetting=lam, refit_every=every, window_s=window_s
    )
    out = p.predict_streams(np.stack([a, b]))
    for s, y in enumerate((a, b)):
        ref, chosen, weights = _reference(y, h, taps, alphas, lam, every, window_s, fs)
        np.testing.assert_allclose(out[s], ref, rtol=1e-9, atol=1e-10)
        assert p.lane_[s] == chosen[-1]
        for li, (m, _) in enumerate(p.lanes):
            np.testing.assert_allclose(
                _lane_weights(p, s, li)[: m * 3], weights[li], rtol=1e-9, atol=1e-12
            )


def test_forgotten_weights_equal_sklearn_ridge_with_sample_weights() -> None:
    # G = Σ λ^(n-i) u_i u_iᵀ: sklearn's Ridge with sample_weight λ^(n-i) solves the same system
    y = _signal(200, seed=7)
    h, m, alpha, lam, every = 4, 3, 0.2, 0.98, 13
    p = RidgePredictor(h, 10.0, taps=(m,), alphas=(alpha,), forgetting=lam, refit_every=every)
    n_pairs = 5 * every + 6  # the 5th fit came at pair 5·every, 6 pairs ago
    p.predict_trace(y[: h + n_pairs])
    n_fit = h + 5 * every - 1  # the sample of the last fit
    idx = np.arange(h, n_fit + 1)  # the samples whose pairs were known then
    X = np.stack([_regressor(y, i - h, m) for i in idx])
    T = y[idx] - y[idx - h]
    sw = lam ** (n_fit - idx).astype(float)
    scale = np.sum(sw[:, None] * X * X) / X.shape[1]
    ref = Ridge(alpha=alpha * scale, fit_intercept=False).fit(X, T, sample_weight=sw).coef_.T
    np.testing.assert_allclose(p.W_[0], ref, rtol=1e-9, atol=1e-12)


def test_no_fit_before_refit_every_pairs_then_weights_change_only_at_fits() -> None:
    y = _signal(80, seed=3)
    h, every = 3, 10
    p = RidgePredictor(h, 10.0, taps=(2,), alphas=(0.1,), forgetting=0.99, refit_every=every)
    out = [p.update(v) for v in y[: h + every - 1]]  # every - 1 pairs: still `none`
    np.testing.assert_array_equal(np.array(out), y[: h + every - 1])
    np.testing.assert_array_equal(p.W_, 0.0)
    p.update(y[h + every - 1])  # pair number `every`: the first fit
    first = p.W_.copy()
    assert np.all(np.abs(first) > 0)
    for v in y[h + every : h + 2 * every - 1]:
        p.update(v)
        np.testing.assert_array_equal(p.W_, first)
    p.update(y[h + 2 * every - 1])
    assert not np.array_equal(p.W_, first)


def test_lane_ties_and_the_start_follow_the_first_lane() -> None:
    # two identical lanes tie at every sample: the first one is followed
    y = _signal(60, seed=4)
    p = RidgePredictor(2, 10.0, taps=(2, 2), alphas=(0.1,), refit_every=5, window_s=0.5)
    p.predict_trace(y)
    np.testing.assert_array_equal(p.lane_error_[0, 0], p.lane_error_[0, 1])
    assert p.lane_[0] == 0


def test_a_failed_cholesky_keeps_the_lane_and_solves_the_next_alpha() -> None:
    # axes 1, 2 constant: their rows of G are exactly 0, and α = 5e-324 adds α·tr/(dM) = 0
    # (underflow), so the first lane's Cholesky fails; the second α still gets its weights
    rng = np.random.default_rng(0)
    y = np.zeros((40, 3))
    y[:, 0] = np.cumsum(rng.standard_normal(40) * 0.05)
    alphas = (5e-324, 0.5)
    p = RidgePredictor(1, 10.0, taps=(2,), alphas=alphas, forgetting=1.0, refit_every=8)
    p.predict_trace(y)
    np.testing.assert_array_equal(_lane_weights(p, 0, 0), 0.0)
    _, _, weights = _reference(y, 1, (2,), (0.5,), 1.0, 8, 10.0, 10.0)
    np.testing.assert_allclose(_lane_weights(p, 0, 1), weights[0], rtol=1e-9, atol=1e-15)


def test_a_fully_forgotten_gram_matrix_gives_zero_weights() -> None:
    # λ = 1e-70: after a block of constant samples λ^B·G underflows to exactly 0 and the new
    # pairs have u = 0, so G = 0 and b = 0: the ridge solution is W = 0 (the old weights go)
    y = np.zeros((30, 1))
    y[:10, 0] = np.cumsum(np.random.default_rng(2).standard_normal(10))
    y[10:20, 0] = y[9, 0]  # constant: the pairs of samples 11-15 have u = 0 and t = 0
    y[20:, 0] = y[9, 0] + np.arange(1, 11) * 0.5  # moves again: u ≠ 0 shows the weights
    p = RidgePredictor(1, 10.0, taps=(1,), alphas=(0.1,), forgetting=1e-70, refit_every=5)
    out = [p.update(v) for v in y[:20]]
    assert np.any(np.asarray(out[:10]) != y[:10])  # the fits at samples 5, 10 had weights
    np.testing.assert_array_equal(p.G_, 0.0)  # the fit at sample 15: λ^5 = 0 in floats
    np.testing.assert_array_equal(p.W_, 0.0)  # ... forgot them
    np.testing.assert_array_equal(p.update(y[20]), y[20])  # and predicts `none`


def test_parameter_errors_start_with_the_parameter_name() -> None:
    for bad, name in (
        ({"taps": "10"}, "taps"),
        ({"taps": (0,)}, "taps"),
        ({"taps": (2.5,)}, "taps"),
        ({"alphas": 0.1}, "alphas"),
        ({"alphas": (0.1, 0.0)}, "alphas"),
        ({"refit_every": 0}, "refit_every"),
        ({"window_s": -1.0}, "window_s"),
    ):
        with pytest.raises(InvalidArgumentError, match=f"^{name}: "):
            make_predictor("ridge", 2, 10.0, **bad)
    for bad in ({"taps": ()}, {"alphas": ()}):
        with pytest.raises(InvalidArgumentError, match=r"^taps, alphas: .*at least one value"):
            make_predictor("ridge", 2, 10.0, **bad)
    make_predictor("ridge", 2, 10.0, refit_every=1, taps=(1,)).predict_trace(np.zeros((3, 1)))


def test_defaults() -> None:
    # the base predictor's horizon and rate, the fast-lane window, taps 1-4 s at 10 Hz
    base = inspect.signature(Predictor.__init__).parameters
    p = RidgePredictor()
    assert (
        p.horizon == base["horizon"].default and p.sample_rate_hz == base["sample_rate_hz"].default
    )
    assert p.window_s == FastLanePredictor().window_s
    assert (p.taps, p.alphas, p.forgetting, p.refit_every) == (
        (10, 20, 40),
        (0.01, 0.1, 1.0),
        0.999,
        100,
    )
    q = RidgePredictor(3, 12.5)
    assert (q.horizon, q.sample_rate_hz) == (3, 12.5)


def test_the_solves_run_with_one_blas_thread(monkeypatch: pytest.MonkeyPatch) -> None:
    seen: list[int] = []
    solve = ridge.cho_solve

    def spy(*args: object, **kwargs: object) -> np.ndarray:
        info = threadpoolctl.threadpool_info()
        seen.extend(pool["num_threads"] for pool in info if pool["user_api"] == "blas")
        return solve(*args, **kwargs)

    monkeypatch.setattr(ridge, "cho_solve", spy)
    monkeypatch.setattr(ridge, "_CONTROLLER", None)  # the first use creates the controller
    y = _signal(12, seed=0)
    with threadpoolctl.threadpool_limits(limits=2, user_api="blas"):
        RidgePredictor(1, 10.0, taps=(2,), alphas=(0.1,), refit_every=5).predict_trace(y)
    assert seen and set(seen) == {1}
    assert isinstance(ridge._CONTROLLER, threadpoolctl.ThreadpoolController)


# ------------------------------------------------------------------------------ fast lane
def _fast_lane_reference(
    y: np.ndarray,
    h: int,
    fs: float,
    window_s: float,
    mus: tuple[float, ...],
    taps: tuple[int, ...],
    orders: tuple[int, ...],
    mulin_mus: tuple[float, ...],
    eps: float,
) -> tuple[np.ndarray, np.ndarray, list[int], np.ndarray]:
    """Per-sample fast lane from the docstrings: outputs, lane predictions ``(T, d, L)``, the
    lane followed and the lane errors ``E_l[n]`` ``(T, L)``."""
    n_t, d = y.shape

    def inc(i: int) -> np.ndarray:  # y[i] - y[i-1], 0 at and before the first sample
        return y[i] - y[i - 1] if i >= 1 else np.zeros(d)

    def u(n: int, m: int) -> np.ndarray:  # (d, m): u[n]_j = y[n-j] - y[n-j-1]
        return np.stack([inc(n - j) for j in range(m)], axis=-1)

    lanes = np.zeros((n_t, d, 1 + len(mus) * len(taps) + len(orders) * len(mulin_mus)))
    lanes[:, :, 0] = y  # none
    col = 1
    for mu in mus:
        for m in taps:
            w = np.zeros((d, m))
            for n in range(n_t):
                if n >= h:
                    uo = u(n - h, m)
                    e = (y[n] - y[n - h]) - np.sum(w * uo, axis=-1)
                    w = w + mu * e[:, None] * uo / (eps + np.sum(uo * uo, axis=-1))[:, None]
                lanes[n, :, col] = y[n] + np.sum(w * u(n, m), axis=-1)
            col += 1
    for o in orders:
        # c(n) = Σ_j a_j y(n - jh) - y(n) = Σ_j a_j (y(n - jh) - y(n)) as Σ_j a_j = 1: exactly 0
        # while the missing past repeats y[0] (all lanes tie at the start)
        a = [(-1) ** j * math.comb(o + 2, j + 1) for j in range(o + 2)]
        c = np.array(
            [sum(a[j] * (y[max(n - j * h, 0)] - y[n]) for j in range(o + 2)) for n in range(n_t)]
        )
        for mu in mulin_mus:
            smooth = c[0].copy()
            for n in range(n_t):
                smooth = c[0] if n == 0 else mu * c[n] + (1 - mu) * smooth
                lanes[n, :, col] = y[n] + smooth
            col += 1
    lam = math.exp(-1.0 / (window_s * fs))
    err = np.zeros(lanes.shape[-1])
    out, chosen, errors = [], [], []
    lane = 0
    for n in range(n_t):
        if n >= h:
            sq = np.sum((y[n][:, None] - lanes[n - h]) ** 2, axis=0)
            err = lam * err + (1 - lam) * sq
            lane = int(np.flatnonzero(err == err.min())[0])
        out.append(lanes[n, :, lane])
        chosen.append(lane)
        errors.append(err)
    return np.array(out), lanes, chosen, np.array(errors)


FL = {"mus": (0.05, 0.4), "taps": (1, 3), "mulin_orders": (0, 2), "mulin_mus": (0.5, 1.0)}


def test_fast_lane_equals_the_per_sample_reference_on_both_paths() -> None:
    y = _signal(160, seed=8)
    h, fs, window_s, eps = 3, 10.0, 0.7, 1e-3
    ref, ref_lanes, chosen, errors = _fast_lane_reference(
        y, h, fs, window_s, FL["mus"], FL["taps"], FL["mulin_orders"], FL["mulin_mus"], eps
    )
    assert len(set(chosen)) >= 3  # the data exercise the choice
    p = FastLanePredictor(h, fs, window_s=window_s, eps=eps, **FL)
    out, lanes = p.predict_lanes(y)
    np.testing.assert_allclose(lanes, ref_lanes, rtol=1e-9, atol=1e-10)
    np.testing.assert_allclose(out, ref, rtol=1e-9, atol=1e-10)
    assert p.lane_[0] == chosen[-1]
    q = FastLanePredictor(h, fs, window_s=window_s, eps=eps, **FL)
    per_sample = []
    for n, v in enumerate(y):
        per_sample.append(q.update(v))
        assert q.lane_[0] == chosen[n]
    np.testing.assert_allclose(np.array(per_sample), ref, rtol=1e-9, atol=1e-10)
    # predict_trace leaves the state after its last sample: update() continues it, also after
    # traces shorter than the MULIN history ((2 + 1)·h + 1 = 10) and the h + 1 predictions kept
    switches = [k for k in range(2, 100) if chosen[k - 1] != chosen[k - 2]]
    for k in (1, 2, 3, 4, 5, 7, 11, switches[0], switches[-1]):
        r = FastLanePredictor(h, fs, window_s=window_s, eps=eps, **FL)
        r.predict_trace(y[:k])
        assert r.lane_[0] == chosen[k - 1]
        np.testing.assert_allclose(r.lane_error_[0], errors[k - 1], rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(r.lane_predictions_[0], ref_lanes[k - 1], rtol=1e-9, atol=1e-10)
        cont = np.array([r.update(v) for v in y[k : k + 30]])
        np.testing.assert_allclose(cont, ref[k : k + 30], rtol=1e-9, atol=1e-10)


def test_fast_lane_params_order_and_current_lane() -> None:
    p = FastLanePredictor(2, 10.0, eps=1e-3, **FL)
    lanes = p.lane_params()
    expected = [{"predictor": "none"}]
    expected += [
        {"predictor": "nlms", "mu": mu, "taps": m, "eps": 1e-3}
        for mu in FL["mus"]
        for m in FL["taps"]
    ]
    expected += [
        {"predictor": "mulin", "order": o, "mu": mu}
        for o in FL["mulin_orders"]
        for mu in FL["mulin_mus"]
    ]
    assert lanes == expected
    y = _signal(80, seed=9)
    p.predict_streams(np.stack([y, np.zeros_like(y), 0.5 * y]))
    assert p.current_lane == [lanes[int(i)] for i in p.lane_]
    assert p.current_lane[1] == {"predictor": "none"}


def test_fast_lane_without_mulin_lanes_and_with_one_lane_per_family() -> None:
    y = _signal(70, seed=10)
    kw = {"mus": (0.3,), "taps": (2,), "mulin_orders": (), "mulin_mus": ()}
    ref, ref_lanes, _, _ = _fast_lane_reference(y, 1, 10.0, 0.5, (0.3,), (2,), (), (), 1e-4)
    out, lanes = FastLanePredictor(1, 10.0, window_s=0.5, **kw).predict_lanes(y)
    np.testing.assert_allclose(lanes, ref_lanes, rtol=1e-9, atol=1e-10)
    np.testing.assert_allclose(out, ref, rtol=1e-9, atol=1e-10)
    p = FastLanePredictor(1, 10.0, window_s=0.5, **kw)
    np.testing.assert_allclose([p.update(v) for v in y], ref, rtol=1e-9, atol=1e-10)


def test_fast_lane_rejects_bad_parameters_with_their_name() -> None:
    for bad, name in (
        ({"mus": (0.1, 2.0)}, "mus"),
        ({"mus": (0.0,)}, "mus"),
        ({"mus": ()}, "mus"),
        ({"mus": ("a",)}, "mus"),
        ({"mus": 0.1}, "mus"),
        ({"taps": 4}, "taps"),
        ({"mulin_orders": 1}, "mulin_orders"),
        ({"mulin_mus": 0.5}, "mulin_mus"),
        ({"taps": (0,)}, "taps"),
        ({"taps": ()}, "taps"),
        ({"mulin_orders": (4,)}, "mulin_orders"),
        ({"mulin_orders": (-1,)}, "mulin_orders"),
        ({"mulin_mus": (0.0,)}, "mulin_mus"),
        ({"mulin_mus": (1.5,)}, "mulin_mus"),
        ({"window_s": 0.0}, "window_s"),
        ({"eps": 0.0}, "eps"),
    ):
        with pytest.raises(InvalidArgumentError, match=f"^{name}: "):
            make_predictor("fast-lane", 2, 10.0, **bad)
    # the bounds themselves
    ok = {"mus": (1.99,), "taps": (1,), "mulin_orders": (0, 3), "mulin_mus": (1.0,)}
    make_predictor("fast-lane", 2, 10.0, **ok).predict_trace(np.zeros((3, 1)))
    base = inspect.signature(Predictor.__init__).parameters
    p = FastLanePredictor()
    assert (p.horizon, p.sample_rate_hz) == (
        base["horizon"].default,
        base["sample_rate_hz"].default,
    )
