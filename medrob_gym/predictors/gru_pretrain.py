"""Pre-training of the ``gru`` predictor's network (PyTorch, CPU, deterministic).

Reproduce the shipped weights (about 4 minutes of one CPU core for both files)::

    python -m medrob_gym.predictors.gru_pretrain --out medrob_gym/predictors/weights

which writes ``gru-10hz.npz`` and ``gru-26hz.npz`` from :data:`CONFIGS` (or
``--rate-hz 10`` for one of them; ``--rate-hz 30 --out gru-30hz.npz`` for a new rate, with
the 26 Hz settings scaled to that rate). From Python: ``pretrain(CONFIGS[10.0]).save(path)``.

**Validation** (how the 10 Hz config was chosen; docs/predictors.md)::

    python -m medrob_gym.predictors.gru_pretrain --validate [--jobs 2] [--json FILE [--resume]]

pre-trains one network per held-out train session (:data:`VALIDATION_FOLDS`: each of the four
train sessions in turn) on the other train sessions, and scores it against ``ridge`` on the
held-out session's recordings with ``medrob predict``'s protocol (:func:`cross_validate`).
About 8 minutes of one CPU core per fold; ``--jobs N`` runs N folds at once (the four folds
took 16 min with ``--jobs 2`` on a 2-core machine, measured). The JSON is written after every
fold, and ``--resume`` continues a stopped run from it (the folds it holds are not run again).

**Data: the train split only.** Each axis of each signal is one training sequence (the network
is shared by the axes):

- synthetic patients: :meth:`BreathingModel.draw` and :meth:`BreathingModel.sample` with
  ``split_rng("train", k)``, ``k = 0..n_synthetic-1`` (3 axes, ``synthetic_s`` seconds,
  Gaussian noise ~ U(0.05, 0.3) mm, each axis's sign flipped at random);
- the 12 train recordings ``split_traces(load_dataset("extmarker"), "train")`` on the
  ``medrob predict`` grid at 10 Hz (:func:`~medrob_gym.predictors.protocol.uniform`), or
  resampled linearly to other rates as ``Tracking-v0`` does, plus ``recording_noise_mm`` of
  Gaussian noise (the env's measurement noise). ``sessions`` restricts them to some train
  sessions (cross-validation); the test sessions are refused.

**Objective.** Windows of ``window_s`` seconds start at random samples; the network (state 0 at
the window's start) sees the causal inputs of :func:`~medrob_gym.predictors.gru.causal_features`
(computed over the whole signal, as online) and predicts the normalised increments
``(y[n+k] - y[n]) / s[n]`` for ``k = 1..max_horizon``. The loss is their mean squared error
after the first ``burn_in_s`` seconds of the window, each horizon weighted by 1 / (its target
variance), so long and short horizons count alike; with ``loss_weighting="signal"`` (the 10 Hz
config) each sample also by its axis's ``s[n]²`` over the signal's mean ``Σ_a s_a²``, so the
loss is the squared 3-D error in mm relative to the signal's scale (what the relative RMS of
``medrob predict`` scores), not every axis's normalised error alike. Adam with a cosine
learning-rate decay, gradients clipped at norm 1.

**Determinism.** ``torch.set_num_threads(1)``, ``torch.use_deterministic_algorithms(True)``,
``torch.manual_seed(seed)`` and a NumPy generator seeded with ``seed`` for the data: the same
config gives the same weights with the same PyTorch build and CPU (tested on a tiny config;
the shipped files record the torch version in their ``meta``).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import sys
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from medrob_gym._validation import check_int, check_positive
from medrob_gym.errors import InvalidArgumentError, MedRobError
from medrob_gym.io import atomic_write_json, check_output_paths, closed_stdout
from medrob_gym.predictors.gru import (
    RATE_TOLERANCE,
    SHIPPED_WEIGHTS,
    TARGET_CLIP,
    GRUWeights,
    causal_features,
)
from medrob_gym.predictors.protocol import (
    DEFAULT_HORIZONS_MS,
    DEFAULT_WARMUP_S,
    evaluate,
    uniform,
)
from medrob_gym.signals import BreathingModel, Trace, load_dataset, recording_of, resample
from medrob_gym.signals.splits import EXTMARKER_SESSIONS, split_rng, split_traces
from medrob_gym.typing import Float32Array, FloatArray

__all__ = [
    "CONFIGS",
    "VALIDATION_FOLDS",
    "PretrainConfig",
    "config_for",
    "cross_validate",
    "format_validation",
    "main",
    "pretrain",
    "train_recordings",
    "training_signals",
    "weights_of",
]


@dataclass(frozen=True)
class PretrainConfig:
    """Everything that determines a pre-trained network (see the module docstring).

    Attributes:
        sample_rate_hz: Sample rate (Hz) of the training signals and of the network.
        max_horizon: Longest horizon (samples) of the multi-horizon head.
        hidden: GRU units.
        n_synthetic: Synthetic train patients.
        synthetic_s: Length (s) of each synthetic patient's signal.
        real_fraction: Share of the training windows cut from the train recordings.
        recording_noise_mm: Gaussian noise (mm) added to the resampled recordings.
        time_warps: Each recording is also used resampled at ``f_s · w`` for each ``w`` and
            read at ``f_s`` (breathing ``w`` times slower): more breathing rates.
        flip_recordings: Also use each recording axis with its sign flipped.
        sessions: Train sessions whose recordings are used (``None``: all four).
        window_s: Length (s) of a training window.
        burn_in_s: Leading seconds of a window left out of the loss.
        batch: Windows per optimiser step.
        steps: Optimiser steps.
        lr: Initial learning rate of Adam.
        scale_tau_s: Time constant (s) of the inputs' running RMS values.
        mean_tau_s: Time constant (s) of the running mean of the position input.
        loss_weighting: ``"axis"``: every axis's normalised error counts alike; ``"signal"``:
            each sample's squared error is weighted by its axis's ``s[n]²`` over the signal's
            mean ``Σ_a s_a²``, i.e. the loss is the squared 3-D error in mm relative to the
            signal's scale (what the relative RMS scores).
        seed: Seed of the network initialisation and of the data.
    """

    sample_rate_hz: float = 10.0
    max_horizon: int = 10
    hidden: int = 64
    n_synthetic: int = 200
    synthetic_s: float = 120.0
    real_fraction: float = 0.5
    recording_noise_mm: float = 0.0
    time_warps: tuple[float, ...] = (0.8, 1.0, 1.25)
    flip_recordings: bool = True
    sessions: tuple[str, ...] | None = None
    window_s: float = 30.0
    burn_in_s: float = 5.0
    batch: int = 128
    steps: int = 1000
    lr: float = 3e-3
    scale_tau_s: float = 30.0
    mean_tau_s: float = 10.0
    loss_weighting: str = "axis"
    seed: int = 0

    def __post_init__(self) -> None:
        check_positive(self.sample_rate_hz, "sample_rate_hz")
        for name in ("max_horizon", "hidden", "batch", "steps"):
            check_int(getattr(self, name), name, minimum=1)
        check_int(self.n_synthetic, "n_synthetic", minimum=0)
        for name in ("synthetic_s", "window_s", "lr", "scale_tau_s", "mean_tau_s"):
            check_positive(getattr(self, name), name)
        if not self.time_warps:
            raise InvalidArgumentError("time_warps: needs at least one factor, e.g. (1.0,)")
        for w in self.time_warps:
            check_positive(w, "time_warps")
        check_positive(self.recording_noise_mm, "recording_noise_mm", allow_zero=True)
        check_positive(self.burn_in_s, "burn_in_s", allow_zero=True)
        if not 0.0 <= self.real_fraction <= 1.0:
            raise InvalidArgumentError(
                f"real_fraction: must be in [0, 1], got {self.real_fraction!r}"
            )
        if self.sessions is not None:
            bad = sorted(set(self.sessions) - set(EXTMARKER_SESSIONS["train"]))
            if bad:
                raise InvalidArgumentError(
                    f"sessions: {', '.join(bad)} not train sessions (never pre-train on test "
                    f"recordings); choose from {', '.join(EXTMARKER_SESSIONS['train'])}"
                )
        if self.loss_weighting not in ("axis", "signal"):
            raise InvalidArgumentError(
                f"loss_weighting: 'axis' or 'signal', got {self.loss_weighting!r}"
            )
        if self.n_synthetic == 0 and self.real_fraction < 1.0:
            raise InvalidArgumentError(
                "real_fraction: must be 1 without synthetic patients (n_synthetic=0)"
            )


#: the configs of the shipped weights, by sample rate (Hz)
CONFIGS: dict[float, PretrainConfig] = {
    # medrob predict's rate: chosen by leave-one-session-out on two of the train sessions (see
    # docs/predictors.md): the mm-weighted loss and 80 % recording windows gave 0.905 x ridge at
    # 400 ms (3 seeds) against 0.919 (2 seeds) with the axes weighted alike and 50 %; on all
    # four train sessions it is 0.95 x ridge (2 seeds)
    10.0: PretrainConfig(loss_weighting="signal", real_fraction=0.8),
    # Tracking-v0's rate: a smaller network and shorter windows (its horizon is ~3 samples)
    26.0: PretrainConfig(
        sample_rate_hz=26.0,
        max_horizon=26,
        hidden=32,
        recording_noise_mm=0.2,
        window_s=20.0,
        steps=800,
    ),
}


def train_recordings(config: PretrainConfig) -> tuple[Trace, ...]:
    """The ExtMarker recordings of the train split (of ``config.sessions``) that are used."""
    return tuple(
        tr
        for tr in split_traces(load_dataset("extmarker"), "train")
        if config.sessions is None or recording_of(tr) in config.sessions
    )


def training_signals(config: PretrainConfig) -> tuple[list[FloatArray], list[FloatArray]]:
    """The train recordings and the synthetic patients, as ``(T, 3)`` arrays (mm)."""
    fs = float(config.sample_rate_hz)
    noise_rng = np.random.default_rng([config.seed, 1])
    real = []
    for tr in train_recordings(config):
        for warp in config.time_warps:
            rate = fs * float(warp)
            same = abs(tr.sample_rate_hz - rate) < 1e-6
            Y = np.asarray((uniform(tr) if same else resample(tr, rate)).position_mm)
            if config.recording_noise_mm > 0:
                Y = Y + config.recording_noise_mm * noise_rng.standard_normal(Y.shape)
            real.append(Y)
            if config.flip_recordings:
                real.append(-Y)
    synthetic = []
    for k in range(config.n_synthetic):
        rng = split_rng("train", k)
        model = BreathingModel.draw(rng)
        noise = float(rng.uniform(0.05, 0.3))
        trace = model.sample(config.synthetic_s, fs, rng, axes=3, noise_mm=noise)
        sign = rng.choice(np.array([-1.0, 1.0]), size=3)
        synthetic.append(np.asarray(trace.position_mm) * sign)
    return real, synthetic


def _sequences(
    signals: Sequence[FloatArray], config: PretrainConfig
) -> list[tuple[Float32Array, Float32Array, Float32Array]]:
    """Per axis: the inputs ``(T, 2)``, the clipped normalised targets ``(T, K)`` (NaN: none)
    and the loss weight of each sample ``(T,)`` (``config.loss_weighting``).

    float32, what the network is trained in (a quarter of the memory of float64).
    """
    K = config.max_horizon
    by_length: dict[int, list[int]] = {}
    for i, Y in enumerate(signals):  # signals of one length share one causal_features pass
        by_length.setdefault(Y.shape[0], []).append(i)
    out: dict[int, list[tuple[Float32Array, Float32Array, Float32Array]]] = {}
    for T, members in by_length.items():
        stack = np.stack([signals[i] for i in members], axis=1)  # (T, n, d)
        X, S = causal_features(stack, config.sample_rate_hz, config.scale_tau_s, config.mean_tau_s)
        for j, i in enumerate(members):
            tgt = np.full((T, stack.shape[2], K), np.nan)
            for k in range(1, min(K, T - 1) + 1):
                tgt[: T - k, :, k - 1] = (stack[k:, j] - stack[: T - k, j]) / S[: T - k, j]
            np.clip(tgt, -TARGET_CLIP, TARGET_CLIP, out=tgt)
            if config.loss_weighting == "signal":  # s_a[n]² / mean over n of Σ_a s_a[n]²
                sq = np.square(S[:, j])
                wt = sq / max(float(sq.sum(axis=1).mean()), 1e-300) * stack.shape[2]
            else:
                wt = np.ones((T, stack.shape[2]))
            out[i] = [
                (
                    X[:, j, a].astype(np.float32),
                    tgt[:, a].astype(np.float32),
                    wt[:, a].astype(np.float32),
                )
                for a in range(stack.shape[2])
            ]
    return [seq for i in range(len(signals)) for seq in out[i]]


def _window_draws(lens: FloatArray, n_real: int, real_fraction: float) -> FloatArray:
    """The probability of drawing a window from each sequence (lengths ``lens``, the first
    ``n_real`` from recordings): in proportion to the length within each group,
    ``real_fraction`` for the recordings' group."""
    weight = lens.copy()
    if 0 < n_real < len(lens):
        weight[:n_real] *= real_fraction / lens[:n_real].sum()
        weight[n_real:] *= (1.0 - real_fraction) / lens[n_real:].sum()
    elif n_real == len(lens):
        weight /= weight.sum()
    else:
        weight[:] = lens / lens.sum()
    return np.asarray(weight / weight.sum())


def _horizon_loss_weights(targets: Sequence[Float32Array]) -> FloatArray:
    """``1 /`` the mean square of each horizon's targets (``(T, K)`` each, NaN: no target)
    over all sequences: the loss weight of each horizon."""
    sum_sq = sum(np.nansum(np.square(t, dtype=np.float64), axis=0) for t in targets)
    count = sum(np.sum(~np.isnan(t), axis=0) for t in targets)
    var = np.asarray(sum_sq) / np.maximum(np.asarray(count), 1)
    return np.asarray(1.0 / np.maximum(var, 1e-12))


def pretrain(config: PretrainConfig, *, verbose: bool = False) -> GRUWeights:
    """Train the network of ``config`` (module docstring) and return its weights."""
    import torch  # the library never imports torch at import time; pre-training needs it

    t_start = time.perf_counter()
    real, synthetic = training_signals(config)
    seqs = _sequences(real, config) + _sequences(synthetic, config)
    n_real = sum(Y.shape[1] for Y in real)
    if not seqs or (n_real == 0 and config.real_fraction > 0):
        raise InvalidArgumentError("sessions: no training recordings selected")
    fs = float(config.sample_rate_hz)
    L = max(2, round(config.window_s * fs))
    burn = min(round(config.burn_in_s * fs), L - 1)
    lens = np.array([x.shape[0] for x, _, _ in seqs], dtype=np.float64)
    weight = _window_draws(lens, n_real, config.real_fraction)
    loss_weight = _horizon_loss_weights([t for _, t, _ in seqs])

    torch.set_num_threads(1)
    torch.use_deterministic_algorithms(True)
    torch.manual_seed(config.seed)
    rng = np.random.default_rng(config.seed)
    gru = torch.nn.GRU(2, config.hidden, batch_first=True)
    head = torch.nn.Linear(config.hidden, config.max_horizon)
    params = [*gru.parameters(), *head.parameters()]
    opt = torch.optim.Adam(params, lr=config.lr)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, config.steps)
    w_k = torch.tensor(loss_weight, dtype=torch.float32)
    loss_value = float("nan")
    for step in range(config.steps):
        idx = rng.choice(len(seqs), size=config.batch, p=weight)
        n_win = int(min(L, lens[idx].min()))
        xb = np.empty((config.batch, n_win, 2), dtype=np.float32)
        tb = np.empty((config.batch, n_win, config.max_horizon), dtype=np.float32)
        wb = np.empty((config.batch, n_win, 1), dtype=np.float32)
        for j, i in enumerate(idx):
            start = int(rng.integers(0, int(lens[i]) - n_win + 1))
            x, t, wt = seqs[i]
            xb[j] = x[start : start + n_win]
            tb[j] = t[start : start + n_win]
            wb[j, :, 0] = wt[start : start + n_win]
        mask = ~np.isnan(tb)
        mask[:, :burn] = False
        tb = np.where(mask, tb, 0.0)
        out, _ = gru(torch.from_numpy(xb))
        pred = head(out)
        m = torch.from_numpy(mask.astype(np.float32))
        # "axis" weights are exactly 1.0: the same bits as a loss without them
        sq_err = (pred - torch.from_numpy(tb)) ** 2 * m * w_k * torch.from_numpy(wb)
        loss = sq_err.sum() / m.sum().clamp(min=1.0)
        opt.zero_grad()
        loss.backward()  # type: ignore[no-untyped-call]
        torch.nn.utils.clip_grad_norm_(params, 1.0)
        opt.step()
        sched.step()
        loss_value = float(loss.detach())
        if verbose and (step % 100 == 0 or step == config.steps - 1):
            print(
                f"  {fs:g} Hz step {step:5d}  loss {loss_value:.4f}  "
                f"{time.perf_counter() - t_start:6.1f} s",
                flush=True,
            )

    meta = {
        "config": asdict(config),
        "final_loss": loss_value,
        "train_seconds": round(time.perf_counter() - t_start, 1),
        "torch": torch.__version__,
        "numpy": np.__version__,
        "data": {
            "recordings": [tr.name for tr in train_recordings(config)],
            "recording_signals": len(real),
            "synthetic_patients": len(synthetic),
            "split": "train",
        },
    }
    return weights_of(gru, head, config, meta).check("pretrain")


def weights_of(gru: Any, head: Any, config: PretrainConfig, meta: dict[str, Any]) -> GRUWeights:
    """The :class:`GRUWeights` of a trained ``torch.nn.GRU`` (one layer) and ``torch.nn.Linear``
    head, for ``config``'s rate and input time constants (not checked: the input and output
    sizes may differ from :func:`pretrain`'s, e.g. in docs/scripts/gru_ridge_residual.py)."""

    def arr(t: Any) -> FloatArray:
        return np.asarray(t.detach().numpy(), dtype=np.float64)

    return GRUWeights(
        W_ih=arr(gru.weight_ih_l0),
        W_hh=arr(gru.weight_hh_l0),
        b_ih=arr(gru.bias_ih_l0),
        b_hh=arr(gru.bias_hh_l0),
        W_out=arr(head.weight),
        b_out=arr(head.bias),
        sample_rate_hz=float(config.sample_rate_hz),
        scale_tau_s=config.scale_tau_s,
        mean_tau_s=config.mean_tau_s,
        meta=meta,
    )


#: the train sessions held out in turn by :func:`cross_validate`: all four. (Until 24 Dec 2026
#: only 201205101541 "N" and 201205101519 "T", the two on which ``gru`` does best; on the other
#: two it is level with ``ridge`` or behind it at 200 and 400 ms, docs/predictors.md.)
VALIDATION_FOLDS: tuple[str, ...] = EXTMARKER_SESSIONS["train"]


def _validation_folds(
    config: PretrainConfig, folds: Sequence[str]
) -> tuple[tuple[str, ...], dict[str, list[Trace]]]:
    """The config's train sessions and, per fold, its recordings on the protocol's grid.

    Raises InvalidArgumentError (before anything long runs) for a fold that cannot be held out
    or a config whose rate is not the recordings' rate.
    """
    pool = config.sessions if config.sessions is not None else EXTMARKER_SESSIONS["train"]
    if not folds:
        raise InvalidArgumentError("folds: needs at least one train session to hold out")
    if len(set(folds)) != len(folds):
        raise InvalidArgumentError(f"folds: a session is listed twice ({' '.join(folds)})")
    for held in folds:
        if held not in pool:
            raise InvalidArgumentError(
                f"folds: {held} is not one of the config's train sessions "
                f"({', '.join(pool)}); only these can be held out"
            )
    if len(pool) < 2:
        raise InvalidArgumentError("folds: holding out the only session leaves nothing to train on")
    recordings = split_traces(load_dataset("extmarker"), "train")
    held_traces = {
        held: [uniform(tr) for tr in recordings if recording_of(tr) == held] for held in folds
    }
    for traces in held_traces.values():
        for tr in traces:
            if abs(tr.sample_rate_hz - config.sample_rate_hz) > RATE_TOLERANCE * tr.sample_rate_hz:
                raise InvalidArgumentError(
                    f"config.sample_rate_hz: {config.sample_rate_hz:g} Hz, but the recordings "
                    f"are scored at their own {tr.sample_rate_hz:g} Hz; validate a "
                    f"{tr.sample_rate_hz:g} Hz config (--rate-hz 10)"
                )
    return pool, held_traces


def cross_validate(
    config: PretrainConfig,
    folds: Sequence[str] = VALIDATION_FOLDS,
    horizons_ms: Sequence[float] = DEFAULT_HORIZONS_MS,
    warmup_s: float = DEFAULT_WARMUP_S,
    *,
    progress: Any = None,
    jobs: int = 1,
    done: Mapping[str, Sequence[dict[str, Any]]] | None = None,
    on_fold: Callable[[list[dict[str, Any]]], None] | None = None,
) -> list[dict[str, Any]]:
    """Leave-one-session-out on the train split: how well ``config`` pre-trains ``gru``.

    For each session in ``folds``: pre-train a network on ``config``'s recordings minus that
    session's, then score ``gru`` (with that network and its default online stage) and ``ridge``
    on the held-out session's recordings with ``medrob predict``'s protocol (the traces' own
    rate, ``warmup_s`` seconds of warm-up, :mod:`~medrob_gym.predictors.protocol`). Returns one
    row per fold and horizon, in the order of ``folds``: ``held_out``, ``horizon_ms``,
    ``recordings``, the mean relative RMS ``gru`` and ``ridge`` over the session's recordings,
    and ``ratio`` (``gru / ridge``). ``jobs``: folds run at once, each in its own process (one
    CPU core each; the rows are the same as with 1). ``progress``: a tqdm-like object,
    ``update(1)`` after each pre-training and each score (with ``jobs > 1``: when a fold ends).
    ``done``: rows of folds already run (by held-out session, e.g. from an interrupted run's
    JSON), used as they are instead of running those folds again; ``on_fold(rows)`` is called
    as each fold ends, with the rows of every fold finished so far in the order of ``folds``
    (the command saves its JSON there, so a stopped run resumes).
    Only train sessions are ever used; ``config.sample_rate_hz`` must be the recordings' rate.
    """
    for hms in horizons_ms:
        check_positive(hms, "horizons_ms")
    check_int(jobs, "jobs", minimum=1)
    pool, held_traces = _validation_folds(config, folds)
    by_fold = {held: list(rows) for held, rows in (done or {}).items() if held in held_traces}

    def ordered() -> list[dict[str, Any]]:
        return [row for held in held_traces if held in by_fold for row in by_fold[held]]

    def finished(held: str, rows: list[dict[str, Any]]) -> None:
        by_fold[held] = rows
        if on_fold is not None:
            on_fold(ordered())

    with tempfile.TemporaryDirectory(prefix="medrob-gru-cv-") as tmp:
        tasks = [
            (config, pool, held, traces, tuple(horizons_ms), warmup_s, tmp)
            for held, traces in held_traces.items()
            if held not in by_fold
        ]
        if jobs == 1 or len(tasks) <= 1:
            for task in tasks:
                finished(task[2], _validate_fold(*task, progress=progress))
        else:
            # spawn, not fork: a fresh interpreter per worker (torch's threads and seeds start
            # clean), so a fold gives the same network in a worker as in this process
            ctx = multiprocessing.get_context("spawn")
            with ProcessPoolExecutor(max_workers=min(jobs, len(tasks)), mp_context=ctx) as ex:
                futures = {ex.submit(_validate_fold, *task): task[2] for task in tasks}
                for fut in as_completed(futures):
                    finished(futures[fut], fut.result())
                    if progress is not None:
                        progress.update(1 + len(horizons_ms))
    return ordered()


def _validate_fold(
    config: PretrainConfig,
    pool: Sequence[str],
    held: str,
    traces: Sequence[Trace],
    horizons_ms: Sequence[float],
    warmup_s: float,
    tmp: str,
    *,
    progress: Any = None,
) -> list[dict[str, Any]]:
    """One fold of :func:`cross_validate`: pre-train without ``held``, score on its traces."""
    fold_cfg = replace(config, sessions=tuple(s for s in pool if s != held))
    path = str(Path(tmp) / f"gru-without-{held}.npz")
    pretrain(fold_cfg).save(path)
    if progress is not None:
        progress.update(1)
    results = evaluate(
        traces, ("gru", "ridge"), horizons_ms, warmup_s, params={"gru": {"weights": path}}
    )
    by_run: dict[tuple[str, float], list[float]] = {}
    for res in results:
        by_run.setdefault((res.predictor, res.requested_ms), []).append(res.relative_rms)
    rows = []
    for hms in horizons_ms:
        mean = {name: float(np.mean(by_run[name, float(hms)])) for name in ("gru", "ridge")}
        rows.append(
            {
                "held_out": held,
                "horizon_ms": float(hms),
                "recordings": [tr.name for tr in traces],
                "gru": mean["gru"],
                "ridge": mean["ridge"],
                "ratio": mean["gru"] / mean["ridge"],
            }
        )
        if progress is not None:
            progress.update(1)
    return rows


def format_validation(rows: Sequence[dict[str, Any]]) -> str:
    """:func:`cross_validate`'s rows as a Markdown table, with the mean ratio per horizon."""
    lines = [
        "| held-out session | horizon ms | gru | ridge | gru / ridge |",
        "|---|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(
            f"| {r['held_out']} | {r['horizon_ms']:g} | {r['gru']:.4f} | {r['ridge']:.4f} | "
            f"{r['ratio']:.4f} |"
        )
    for hms in dict.fromkeys(r["horizon_ms"] for r in rows):
        ratios = [r["ratio"] for r in rows if r["horizon_ms"] == hms]
        lines.append(f"| mean of {len(ratios)} | {hms:g} | | | **{np.mean(ratios):.4f}** |")
    return "\n".join(lines)


def config_for(rate_hz: float) -> PretrainConfig:
    """The shipped config of ``rate_hz``, or the 26 Hz one with its horizons scaled to 1 s."""
    rate = float(check_positive(rate_hz, "rate_hz"))
    if rate in CONFIGS:
        return CONFIGS[rate]
    return replace(CONFIGS[26.0], sample_rate_hz=rate, max_horizon=max(1, round(rate)))


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m medrob_gym.predictors.gru_pretrain",
        description="pre-train the gru predictor's network on the train split (CPU, seeded)",
    )
    parser.add_argument(
        "--rate-hz",
        type=float,
        nargs="+",
        help="sample rates to train (default: the shipped ones, 10 26; with --validate: 10)",
    )
    parser.add_argument(
        "--out",
        help="folder (files named gru-<rate>hz.npz) or, with one rate, a .npz file",
    )
    parser.add_argument(
        "--validate",
        action="store_true",
        help="instead of writing weights: leave-one-session-out on the train sessions, gru vs "
        "ridge on each held-out session (10 Hz; about 8 min of one CPU core per fold)",
    )
    parser.add_argument(
        "--folds",
        nargs="+",
        default=list(VALIDATION_FOLDS),
        help=f"with --validate: train sessions to hold out (default: {' '.join(VALIDATION_FOLDS)})",
    )
    parser.add_argument(
        "--jobs",
        type=int,
        default=1,
        help="with --validate: folds run at once, one CPU core each (default 1; 2 on a 2-core "
        "machine halves the time; the rows do not change)",
    )
    parser.add_argument(
        "--json",
        help="with --validate: also write the rows as JSON (after each fold, so --resume can "
        "continue a stopped run)",
    )
    parser.add_argument(
        "--resume",
        action="store_true",
        help="with --validate --json FILE: keep the folds FILE already holds (same config and "
        "horizons) and run only the others",
    )
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    parser.add_argument("--steps", type=int, help="optimiser steps (default: the config's)")
    parser.add_argument("--seed", type=int, help="seed (default: the config's)")
    args = parser.parse_args(argv)
    try:
        changes: dict[str, Any] = {
            k: v for k, v in (("steps", args.steps), ("seed", args.seed)) if v is not None
        }
        if args.validate:
            return _validate_command(args, changes)
        if args.out is None:
            raise InvalidArgumentError("--out: required (a folder or a .npz file), or --validate")
        if args.json is not None:
            raise InvalidArgumentError("--json: only with --validate")
        if args.jobs != 1:
            raise InvalidArgumentError("--jobs: only with --validate (it runs folds at once)")
        if args.resume:
            raise InvalidArgumentError("--resume: only with --validate --json FILE")
        out = Path(args.out)
        rates = sorted(SHIPPED_WEIGHTS) if args.rate_hz is None else args.rate_hz
        if out.suffix == ".npz" and len(rates) != 1:
            raise InvalidArgumentError("--out: a .npz file needs exactly one --rate-hz")
        paths = [out if out.suffix == ".npz" else out / f"gru-{rate:g}hz.npz" for rate in rates]
        # before minutes of training: a path under a file, a folder in the way, no permission
        check_output_paths(
            {f"--out ({rate:g} Hz)": p for rate, p in zip(rates, paths, strict=True)}
        )
        for rate, path in zip(rates, paths, strict=True):
            config = replace(config_for(rate), **changes)
            print(f"pre-training gru at {rate:g} Hz -> {path}", flush=True)
            weights = pretrain(config, verbose=True)
            path.parent.mkdir(parents=True, exist_ok=True)
            weights.save(path)
    except BrokenPipeError:
        return closed_stdout()
    except MedRobError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


def _validate_command(args: argparse.Namespace, changes: dict[str, Any]) -> int:
    if args.out is not None:
        raise InvalidArgumentError("--out: not with --validate (it writes no weights)")
    if args.resume and args.json is None:
        raise InvalidArgumentError("--resume: needs --json FILE (the file of the run to continue)")
    rates = [10.0] if args.rate_hz is None else args.rate_hz
    if len(rates) != 1:
        raise InvalidArgumentError(
            "--validate: needs exactly one --rate-hz (10: the recordings' rate)"
        )
    check_output_paths({"--json": args.json})
    check_int(args.jobs, "--jobs", minimum=1)
    config = replace(config_for(rates[0]), **changes)
    _validation_folds(config, args.folds)  # a bad fold fails here, before the progress bar
    head = {"config": asdict(config), "horizons_ms": [float(h) for h in DEFAULT_HORIZONS_MS]}
    done = _resumed_folds(args, head) if args.resume else {}
    if done:
        print(f"resuming {args.json}: {len(done)} fold(s) done ({' '.join(done)})", flush=True)

    def save(rows: list[dict[str, Any]]) -> None:  # after every fold: a stop loses one at most
        atomic_write_json(args.json, {**head, "rows": rows, "complete": False})

    total = sum(held not in done for held in args.folds) * (1 + len(DEFAULT_HORIZONS_MS))
    with tqdm(total=total, desc="validate", unit="step", disable=args.no_progress) as bar:
        rows = cross_validate(
            config,
            args.folds,
            progress=bar,
            jobs=args.jobs,
            done=done,
            on_fold=None if args.json is None else save,
        )
    print(format_validation(rows))
    if args.json is not None:
        atomic_write_json(args.json, {**head, "rows": rows, "complete": True})
        print(f"wrote {args.json}")
    return 0


def _resumed_folds(args: argparse.Namespace, head: dict[str, Any]) -> dict[str, list[Any]]:
    """The rows by fold of the ``--json`` file a ``--resume`` continues (checked to match)."""
    path = Path(args.json)
    if not path.is_file():
        raise InvalidArgumentError(
            f"--resume: {path} does not exist; start without --resume (it is written as folds end)"
        )
    by_fold: dict[str, list[Any]] = {}
    now = json.loads(json.dumps(head))  # tuples as lists, as in the file
    try:
        saved = json.loads(path.read_text(encoding="utf-8"))
        # the settings that differ, as "config.steps: 5 -> 1000" (file -> this run)
        settings = {f"config.{k}": v for k, v in now["config"].items()}
        settings["horizons_ms"] = now["horizons_ms"]
        was = {f"config.{k}": v for k, v in saved["config"].items()}
        was["horizons_ms"] = saved.get("horizons_ms")
        diff = [f"{k}: {was.get(k)!r} -> {v!r}" for k, v in settings.items() if was.get(k) != v]
        for row in saved["rows"]:
            by_fold.setdefault(str(row["held_out"]), []).append(row)
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
        raise InvalidArgumentError(f"--resume: {path} is not a validation JSON ({exc})") from exc
    if diff:
        raise InvalidArgumentError(
            f"--resume: {path} holds a validation with other settings ({', '.join(diff)}); "
            "resume it with the same --seed/--steps, or start a new --json file"
        )
    return {held: by_fold[held] for held in args.folds if held in by_fold}


if __name__ == "__main__":
    sys.exit(main())
