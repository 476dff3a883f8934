"""Speed of the online predictors, each beside filterpy's plain KalmanFilter.

Subject: ``predict_trace`` of a 3-axis synthetic breathing trace at 10 Hz with a 400 ms horizon
(the causal per-sample recursion over the whole trace), in µs per sample. Anchor, in the same
run: one :class:`filterpy.kalman.KalmanFilter` (constant velocity, one axis)
``predict()`` + ``update(z)`` per sample. The targets are absolute: every predictor but
``svr`` and ``gru`` ≤ 38 µs per sample (1000× real time at 26 Hz), ``svr`` ≤ 1.3 ms; ``gru``'s
target is relative, at most 10× the anchor's time per sample (speed ratio ≥ 0.1); each
figure's note says whether it is met. The per-sample
:meth:`~medrob_gym.predictors.base.Predictor.update` path (what an env adapter calls) is
measured for ``nlms``, ``kalman`` and ``gru`` too.
"""

from __future__ import annotations

import numpy as np
from filterpy.common import Q_discrete_white_noise
from filterpy.kalman import KalmanFilter

from medrob_gym.bench import Bench, Figure
from medrob_gym.predictors import PREDICTORS, Predictor, make_predictor
from medrob_gym.signals import synthetic_trace

TARGET_US = {"svr": 1300.0}
DEFAULT_TARGET_US = 38.0
#: predictors whose target is relative to the anchor instead: speed ratio (subject / anchor) ≥
TARGET_RATIO = {"gru": 0.1}


def _anchor(Z: np.ndarray):  # type: ignore[no-untyped-def]
    kf = KalmanFilter(dim_x=2, dim_z=1)
    kf.F = np.array([[1.0, 0.1], [0.0, 1.0]])
    kf.H = np.array([[1.0, 0.0]])
    kf.Q = Q_discrete_white_noise(dim=2, dt=0.1, var=1.0)
    kf.R = np.array([[0.05]])
    zs = [np.array([z]) for z in Z]

    def run() -> None:
        for z in zs:
            kf.predict()
            kf.update(z)

    return run


def _note_target(fig: Figure, target_us: float) -> None:
    """Note (and print) whether ``fig``'s subject meets the absolute µs/sample target."""
    us = fig.subject_s * 1e6
    fig.note = (
        f"target ≤ {target_us:g} µs/sample: {'met' if us <= target_us else 'NOT met'} ({us:.1f})"
    )
    print(f"    note: {fig.note}", flush=True)


def _note_ratio(fig: Figure, target_ratio: float) -> None:
    """Note (and print) whether ``fig`` meets a target relative to its anchor."""
    times = 1.0 / target_ratio
    fig.note = (
        f"target ≤ {times:g}× the anchor per sample: {'met' if fig.ok else 'NOT met'} "
        f"({fig.subject_s / fig.anchor_s:.1f}×)"
    )
    print(f"    note: {fig.note}", flush=True)


def _note(fig: Figure, name: str) -> None:
    if name in TARGET_RATIO:
        _note_ratio(fig, TARGET_RATIO[name])
    else:
        _note_target(fig, TARGET_US.get(name, DEFAULT_TARGET_US))


def run(bench: Bench) -> None:
    quick = bench.rounds <= 2
    n = 400 if quick else 2000
    Y = synthetic_trace(n / 10.0 + 1, 10.0, axes=3, seed=0, noise_mm=0.1).position_mm[:n]
    anchor = _anchor(Y[:, 0])
    anchor_name = "filterpy KalmanFilter predict+update (CV, 1 axis)"
    for name in PREDICTORS:
        p = make_predictor(name, 4, 10.0)
        m = n if name != "svr" else min(n, 600)
        Ys = Y[:m]

        def whole_trace(p: Predictor = p, Ys: np.ndarray = Ys) -> None:
            p.predict_trace(Ys)

        fig = bench.compare(
            "predictors",
            f"{name}.predict_trace (3 axes, h=400 ms)",
            whole_trace,
            anchor_name,
            anchor,
            items_per_call=m,
            anchor_items_per_call=n,
            unit="samples",
            target_ratio=TARGET_RATIO.get(name),
        )
        _note(fig, name)
    for name in ("nlms", "kalman", "gru"):
        p = make_predictor(name, 4, 10.0)

        def per_sample(p: Predictor = p) -> None:
            p.reset()
            for y in Y:
                p.update(y)

        fig = bench.compare(
            "predictors",
            f"{name}.update per sample (3 axes)",
            per_sample,
            anchor_name,
            anchor,
            items_per_call=n,
            unit="samples",
            target_ratio=TARGET_RATIO.get(name),
        )
        _note(fig, name)
