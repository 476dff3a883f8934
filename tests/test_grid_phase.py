"""The grid phase that keeps the most recorded samples, with phases that wrap around the period."""

from __future__ import annotations

import numpy as np
import pytest

from medrob_gym.signals import Trace, grid_phase_s


def _trace(phases: list[float]) -> Trace:
    # one sample per 100 ms period, each at its given phase within the period
    t = np.arange(len(phases)) * 0.1 + np.asarray(phases)
    return Trace(name="x", t_s=t - t[0], position_mm=np.zeros((len(t), 1)), sample_rate_hz=10.0)


def test_phases_on_both_sides_of_the_period_boundary_are_one_cluster() -> None:
    # 6 samples at 97 ms and 7 at 0-3 ms are one cluster across the wrap (6 ms wide); 7 sit at
    # 60 ms. The circular choice is in the big cluster; a linear distance would take the median,
    # 60 ms, and blend two recorded samples into the grid points of 13 of the 20 periods
    phases = [0.0] + [0.003] * 6 + [0.097] * 6 + [0.06] * 7
    best = grid_phase_s(_trace(phases))
    assert best == pytest.approx(0.097, abs=1e-6)
    assert abs(float(np.median(phases)) - 0.06) < 1e-12  # what the linear choice would be


def test_the_majority_stretch_wins_over_the_first_sample() -> None:
    # the first sample defines phase 0; 15 later samples sit at 17 ms (a dropped frame): 17 ms
    assert grid_phase_s(_trace([0.0] * 5 + [0.017] * 15)) == pytest.approx(0.017, abs=1e-6)
