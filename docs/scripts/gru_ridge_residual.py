"""A ``gru`` network that learns ``ridge``'s residual: the four-fold study of docs/predictors.md.

Not a shipped predictor: the experiment behind the rows "a network pre-trained on ``ridge``'s
residual" of docs/predictors.md ("All four train sessions"), kept so that they can be re-run.

Design (per axis, all causal; otherwise the shipped 10 Hz ``gru``, ``CONFIGS[10.0]``):

- ``ridge`` (its defaults) runs online beside the network. The GRU's inputs are ``gru``'s two
  normalised inputs, ``ridge``'s own prediction for the horizon ``(ŷ_ridge[n+h] - y[n]) / s[n]``
  (clipped to ±10) and ``h / 10``. With ``--feedback`` they also include the error of the
  ``ridge`` prediction made at ``n - h``, ``(y[n] - ŷ_ridge[n | n-h]) / s[n]``, which is known at
  ``n``.
- The head has one output: what ``ridge`` misses, ``(y[n+h] - y[n]) / s[n]`` minus that input.
  It starts at zero, so the network starts as ``ridge``.
- Pre-training uses the data, augmentation, loss weighting and steps of ``CONFIGS[10.0]``,
  with one random horizon ``h ∈ 1..10`` per window. ``ridge`` is run over every training
  signal first. It is odd (``-y`` gives ``-ŷ``), so each sign-flipped recording reuses it.
- The online stage is ``gru``'s, fitted to what the network's output still misses.

Protocol: leave one train session out (``VALIDATION_FOLDS``), ``medrob predict``'s scoring
(20 s warm-up, relative RMS, mean over the session's recordings), ratio to ``ridge``.
The test recordings are never read.

Run it with ``python docs/scripts/gru_ridge_residual.py [--feedback] [--jobs 2]``. On 2 cores
it takes about 25 min: 2 min for the ``ridge`` runs, then about 11 min of one core per fold.
Measured 24 Dec 2026, seed 0 (mean ratio at 200 / 400 / 1000 ms):

- without feedback: 0.955 / 0.938 / 0.941;
- with ``--feedback``: 0.944 / 0.930 / 0.932 (also re-measured on another CPU: 0.9435 /
  0.9300 / 0.9315); its mean with ``ridge`` (``ratio_mean``) 0.951 / 0.936 / 0.911, and
  ``ridge`` plus its shrunk correction (``ratio_shrunk``, :func:`shrunk`) 0.945 / 0.929 / 0.909;
- the shipped ``gru``, for comparison: 0.972 / 0.952 / 0.927.
"""

from __future__ import annotations

import argparse
import multiprocessing
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from typing import Any

import numpy as np

from medrob_gym.io import atomic_write_json
from medrob_gym.predictors.gru import (
    FEATURE_CLIP,
    GRUPredictor,
    GRUWeights,
    causal_features,
)
from medrob_gym.predictors.gru_pretrain import (
    CONFIGS,
    VALIDATION_FOLDS,
    PretrainConfig,
    _horizon_loss_weights,
    _sequences,
    _validation_folds,
    _window_draws,
    train_recordings,
    training_signals,
    weights_of,
)
from medrob_gym.predictors.metrics import score_prediction
from medrob_gym.predictors.protocol import (
    DEFAULT_HORIZONS_MS,
    DEFAULT_WARMUP_S,
    check_trace,
    horizon_samples,
)
from medrob_gym.predictors.ridge import RidgePredictor
from medrob_gym.signals import recording_of

CONFIG = CONFIGS[10.0]
K = CONFIG.max_horizon  # horizons 1..K samples
FS = CONFIG.sample_rate_hz


def ridge_ahead(Y: np.ndarray, fs: float = FS, n_k: int = K) -> np.ndarray:
    """``ridge``'s causal predictions of ``Y`` (``(T, 3)`` mm) ``1..n_k`` samples ahead:
    ``(n_k, T, 3)``."""
    return np.stack([RidgePredictor(k, fs).predict_trace(Y) for k in range(1, n_k + 1)])


def signals_with_ridge(
    config: PretrainConfig = CONFIG,
) -> list[tuple[str | None, np.ndarray, np.ndarray]]:
    """Every training signal of ``config`` as ``(session or None for synthetic, Y (T, 3) mm,
    R (K, T, 3))``, ``R[k-1]`` being ``ridge``'s causal prediction ``k`` samples ahead (``K``,
    the rate: ``config``'s; it must flip the recordings)."""
    real, synthetic = training_signals(config)
    fs, n_k = config.sample_rate_hz, config.max_horizon
    per_recording = len(config.time_warps) * 2  # each warp, then its sign flip
    sessions = [recording_of(tr) for tr in train_recordings(config)]
    out: list[tuple[str | None, np.ndarray, np.ndarray]] = []
    for i in range(0, len(real), 2):
        R = ridge_ahead(real[i], fs, n_k)
        session = sessions[i // per_recording]
        out += [(session, real[i], R), (session, real[i + 1], -R)]  # ridge is odd in y
    Ys = np.stack(synthetic)  # all of one length: one batched run per horizon
    RS = np.stack([RidgePredictor(k, fs).predict_streams(Ys) for k in range(1, n_k + 1)], axis=1)
    out += [(None, Y, R) for Y, R in zip(synthetic, RS, strict=True)]
    return out


def sequences(
    pairs: list[tuple[np.ndarray, np.ndarray]], feedback: bool
) -> list[tuple[np.ndarray, ...]]:
    """Per axis: inputs ``(T, 2)``, ridge inputs ``(T, K)``, targets ``(T, K)`` (NaN: none),
    loss weights ``(T,)`` and ridge errors ``(T, K)``; inputs, targets and weights are the
    shipped pre-training's (``_sequences``, ``loss_weighting="signal"``)."""
    base = _sequences([Y for Y, _ in pairs], CONFIG)
    seqs = []
    for i, (Y, R) in enumerate(pairs):
        # the running RMS again (45 ms a signal, about 2 % of a fold): _sequences keeps it
        _, S = causal_features(Y, FS, CONFIG.scale_tau_s, CONFIG.mean_tau_s)
        T, d = Y.shape
        rho = np.empty((T, d, K))
        err = np.zeros((T, d, K))
        for k in range(1, K + 1):
            rho[:, :, k - 1] = (R[k - 1] - Y) / S
            if feedback:  # the prediction made at n - k met its target at n
                err[k:, :, k - 1] = (Y[k:] - R[k - 1][: T - k]) / S[k:]
        np.clip(rho, -FEATURE_CLIP, FEATURE_CLIP, out=rho)
        np.clip(err, -FEATURE_CLIP, FEATURE_CLIP, out=err)
        for a, (x, target, weight) in enumerate(base[i * d : (i + 1) * d]):
            seqs.append(
                (x, rho[:, a].astype(np.float32), target, weight, err[:, a].astype(np.float32))
            )
    return seqs


def pretrain(
    signals: list[tuple[str | None, np.ndarray, np.ndarray]],
    held: str,
    seed: int,
    feedback: bool,
    steps: int = CONFIG.steps,
) -> GRUWeights:
    """The network without session ``held`` (``CONFIG``'s optimiser and windows)."""
    import torch

    cfg = replace(CONFIG, seed=seed, steps=steps)
    real = [(Y, R) for s, Y, R in signals if s is not None and s != held]
    seqs = sequences(real, feedback)
    n_real = len(seqs)
    seqs += sequences([(Y, R) for s, Y, R in signals if s is None], feedback)
    n_in = 5 if feedback else 4
    L, burn = round(cfg.window_s * FS), round(cfg.burn_in_s * FS)
    lens = np.array([s[0].shape[0] for s in seqs], dtype=np.float64)
    draw = _window_draws(lens, n_real, cfg.real_fraction)
    horizon_weight = _horizon_loss_weights([s[2] for s in seqs])

    torch.set_num_threads(1)
    torch.use_deterministic_algorithms(True)
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    gru = torch.nn.GRU(n_in, cfg.hidden, batch_first=True)
    head = torch.nn.Linear(cfg.hidden, 1)
    torch.nn.init.zeros_(head.weight)  # the network starts as ridge
    torch.nn.init.zeros_(head.bias)
    params = [*gru.parameters(), *head.parameters()]
    opt = torch.optim.Adam(params, lr=cfg.lr)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, cfg.steps)
    for _ in range(cfg.steps):
        idx = rng.choice(len(seqs), size=cfg.batch, p=draw)
        ks = rng.integers(1, K + 1, size=cfg.batch)
        n_win = int(min(L, lens[idx].min()))
        xb = np.empty((cfg.batch, n_win, n_in), dtype=np.float32)
        tb = np.empty((cfg.batch, n_win), dtype=np.float32)
        wb = np.empty((cfg.batch, n_win), dtype=np.float32)
        for j, (i, k) in enumerate(zip(idx, ks, strict=True)):
            start = int(rng.integers(0, int(lens[i]) - n_win + 1))
            x, rho, target, weight, err = (v[start : start + n_win] for v in seqs[i])
            xb[j, :, :2] = x
            xb[j, :, 2] = rho[:, k - 1]
            xb[j, :, 3] = k / K
            if feedback:
                xb[j, :, 4] = err[:, k - 1]
            # the horizon's loss weight, as a square root on the target and on the output
            tb[j] = (target[:, k - 1] - rho[:, k - 1]) * np.sqrt(horizon_weight[k - 1])
            wb[j] = weight
        mask = ~np.isnan(tb)
        mask[:, :burn] = False
        root_w = np.sqrt(horizon_weight[ks - 1]).astype(np.float32)[:, None]
        out, _ = gru(torch.from_numpy(xb))
        pred = head(out)[..., 0] * torch.from_numpy(root_w)
        m = torch.from_numpy(mask.astype(np.float32))
        sq_err = (pred - torch.from_numpy(np.where(mask, tb, 0.0))) ** 2
        loss = (sq_err * m * torch.from_numpy(wb)).sum() / m.sum().clamp(min=1)
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(params, 1.0)
        opt.step()
        sched.step()

    return weights_of(gru, head, cfg, {"feedback": feedback})


class ResidualGRU(GRUPredictor):
    """``gru``'s online stage (``GRUPredictor._adapt``) over the residual network ``net``, with
    ``ridge`` run inside."""

    def __init__(self, horizon: int, sample_rate_hz: float, net: GRUWeights) -> None:
        super().__init__(horizon=horizon, sample_rate_hz=sample_rate_hz)
        self.net = net

    def network(self) -> GRUWeights:
        return self.net

    def _start(self, n_streams: int, n_axes: int) -> None:
        super()._start(n_streams, n_axes)
        self.inner_ = RidgePredictor(self.horizon, self.sample_rate_hz)
        self.inner_._begin(n_streams, n_axes)
        self.ridge_past_ = np.zeros((self.horizon + 1, n_streams, n_axes))

    def _step(self, y: np.ndarray) -> np.ndarray:
        net, h, n = self.net_, self.horizon, self.n_seen_
        S, d = y.shape
        r = self.inner_._step(y)
        self.inner_.n_seen_ += 1
        x, s = self.features_.push(y)
        rho = np.clip((r - y) / s, -FEATURE_CLIP, FEATURE_CLIP)
        inputs = [x, rho[..., None], np.full((S, d, 1), h / K)]
        if net.meta["feedback"]:
            err = np.zeros_like(y)
            if n >= h:
                err = np.clip(
                    (y - self.ridge_past_[(n - h) % (h + 1)]) / s, -FEATURE_CLIP, FEATURE_CLIP
                )
            inputs.append(err[..., None])
        self.ridge_past_[n % (h + 1)] = r
        xin = np.concatenate(inputs, axis=-1)
        self.state_ = net.step(xin.reshape(S * d, -1), self.state_)
        o = rho + net.head(self.state_, 1).reshape(S, d)
        return self._adapt(y, x, s, o)


def shrunk(Y: np.ndarray, P: np.ndarray, R: np.ndarray, h: int, tau_s: float) -> np.ndarray:
    """``ridge`` plus a shrunk correction, causal: ``R[n] + β[n] (P[n] - R[n])``.

    ``β[n]`` is the least-squares fit of ``ridge``'s errors ``Y[m+h] - R[m]`` to the corrections
    ``P[m] - R[m]`` over the pairs whose target has arrived (``m + h <= n``), forgotten with time
    constant ``tau_s`` (s, at ``FS``); ``β = 1`` (``P`` itself) until there is one.
    """
    lam = float(np.exp(-1.0 / (tau_s * FS)))
    D = P - R
    out = np.empty_like(R)
    num = den = 0.0
    for n in range(len(Y)):
        m = n - h
        if m >= 0:  # the prediction made at m has met its target
            num = lam * num + float(D[m] @ (Y[n] - R[m]))
            den = lam * den + float(D[m] @ D[m])
        beta = num / den if den > 1e-12 else 1.0
        out[n] = R[n] + beta * D[n]
    return out


#: time constant (s) of :func:`shrunk`'s fit: the best of 10 / 30 / 100 s on the four folds
SHRINK_TAU_S = 100.0


def fold(
    signals: list[tuple[str | None, np.ndarray, np.ndarray]],
    held: str,
    seed: int,
    feedback: bool,
    steps: int = CONFIG.steps,
) -> list[dict[str, Any]]:
    """Pre-train without ``held`` and score on its recordings: one row per horizon, with the
    network (``residual``), ``ridge``, their mean (``mean``) and ``ridge`` plus the network's
    shrunk correction (``shrunk``, :func:`shrunk`); ``ratio*``: to ``ridge``."""
    net = pretrain(signals, held, seed, feedback, steps)
    _, traces = _validation_folds(CONFIG, (held,))
    rows = []
    for hms in DEFAULT_HORIZONS_MS:
        rel: dict[str, list[float]] = {"residual": [], "ridge": [], "mean": [], "shrunk": []}
        for tr in traces[held]:
            Y, fs = np.asarray(tr.position_mm), tr.sample_rate_hz
            h = horizon_samples(hms, fs)
            start = check_trace(tr, DEFAULT_WARMUP_S, h)
            P = ResidualGRU(h, fs, net).predict_trace(Y)
            R = RidgePredictor(h, fs).predict_trace(Y)
            preds = {"residual": P, "ridge": R, "mean": (P + R) / 2}
            preds["shrunk"] = shrunk(Y, P, R, h, SHRINK_TAU_S)
            for name, pred in preds.items():
                rel[name].append(score_prediction(Y, pred, h, start).relative_rms)
        mean = {k: float(np.mean(v)) for k, v in rel.items()}
        ratios = {
            f"ratio{'' if k == 'residual' else '_' + k}": mean[k] / mean["ridge"]
            for k in ("residual", "mean", "shrunk")
        }
        rows.append({"held_out": held, "horizon_ms": hms, **mean, **ratios})
        print(f"{held} {hms:g} ms: ratio {rows[-1]['ratio']:.4f}", flush=True)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--feedback", action="store_true", help="also input ridge's known error")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--steps", type=int, default=CONFIG.steps, help="optimiser steps")
    ap.add_argument("--folds", nargs="+", default=list(VALIDATION_FOLDS), metavar="SESSION")
    ap.add_argument("--jobs", type=int, default=2, help="folds at once (processes)")
    ap.add_argument("--json", help="write the rows here")
    args = ap.parse_args()
    signals = signals_with_ridge()
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=args.jobs, mp_context=ctx) as ex:
        futures = [
            ex.submit(fold, signals, f, args.seed, args.feedback, args.steps) for f in args.folds
        ]
        rows = [row for fut in futures for row in fut.result()]
    for hms in DEFAULT_HORIZONS_MS:
        at = [r for r in rows if r["horizon_ms"] == hms]
        means = "  ".join(
            f"{key}: {np.mean([r[key] for r in at]):.4f}"
            for key in ("ratio", "ratio_mean", "ratio_shrunk")
        )
        print(f"mean of {len(at)} folds, {hms:g} ms: {means}")
    if args.json:
        atomic_write_json(args.json, {"feedback": args.feedback, "seed": args.seed, "rows": rows})


if __name__ == "__main__":
    main()
