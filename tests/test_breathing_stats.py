"""The cycle-statistics estimator of docs/scripts/breathing_stats.py (docs/tracking.md's table)
against breathing whose statistics are known by construction."""

from __future__ import annotations

import numpy as np
import pytest
from doc_scripts import doc_script

from medrob_gym.signals.breathing import BreathingModel


def test_regular_breathing_gives_its_period_amplitude_and_drift() -> None:
    """Catches periods in samples instead of seconds, an amplitude from peak to the next (not
    the preceding) trough with drift, a drift in mm/s, or a sign flip of the drift."""
    stats = doc_script("breathing_stats").cycle_stats
    model = BreathingModel(
        period_s=5.0,
        amplitude_mm=10.0,
        period_cv=0.0,
        amplitude_cv=0.0,
        irregular_prob=0.0,
        drift_mm_per_min=0.0,  # the drift is added below, known
    )
    t = np.arange(0.0, 300.0, 1.0 / 26.0)
    pattern = model.pattern(300.0, np.random.default_rng(0))
    y = model.positions(pattern, t, 1).ravel()
    for drift in (0.0, 3.0, -3.0):  # mm/min
        s = stats(t, y + drift * t / 60.0)
        assert s["period_s"] == pytest.approx(5.0, abs=0.05)
        assert s["period_cv"] < 0.02 and s["amplitude_cv"] < 0.02
        assert s["amplitude_mm"] == pytest.approx(10.0, rel=0.05)
        assert s["drift_mm_per_min"] == pytest.approx(drift, abs=0.1)
        assert s["irregular"] == 0.0


def test_variable_breathing_is_measured_as_variable() -> None:
    """Catches a CV computed on the wrong array (the cycle times rather than their gaps)."""
    stats = doc_script("breathing_stats").cycle_stats
    model = BreathingModel(period_s=5.0, amplitude_mm=10.0, period_cv=0.15, irregular_prob=0.0)
    t = np.arange(0.0, 600.0, 1.0 / 26.0)
    y = model.positions(model.pattern(600.0, np.random.default_rng(1)), t, 1).ravel()
    s = stats(t, y)
    assert 0.10 < s["period_cv"] < 0.25


def test_extmarker_prior_matches_the_train_recordings_where_the_default_does_not() -> None:
    """The calibration of docs/tracking.md's table, kept true: the ``"extmarker"`` prior's
    median period and amplitude are within 10 % / 15 % of the 12 train recordings', the
    literature prior's are not (catches a recalibration that drifts, or the table's column
    no longer being the shipped prior)."""
    from medrob_gym.signals.breathing import BREATHING_PRIORS

    script = doc_script("breathing_stats")
    rec = script.recorded()
    for key, tol in (("period_s", 0.10), ("amplitude_mm", 0.15)):
        target = float(np.median([r[key] for r in rec]))
        calibrated = float(
            np.median([r[key] for r in script.synthetic(BREATHING_PRIORS["extmarker"])])
        )
        literature = float(np.median([r[key] for r in script.synthetic()]))
        assert abs(calibrated / target - 1.0) < tol, (key, calibrated, target)
        assert abs(literature / target - 1.0) > 0.2, (key, literature, target)
