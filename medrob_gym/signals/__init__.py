"""Respiratory motion signals: synthetic breathing, internal/external pairs, real recordings.

* :class:`Trace`: one motion signal (times in s, positions in mm, 1 to 3 axes).
* :func:`load_trace` / :func:`load_traces`: ExtMarker files and plain ``time,x[,y,z]`` CSV.
* :func:`load_dataset`: the bundled datasets (``"extmarker"``: 18 real traces).
* :func:`resample`: onto a uniform grid; :func:`principal_axis` / :func:`project_1d`: 3-D -> 1-D.
* :class:`BreathingModel` / :func:`synthetic_trace`: the Lujan model with variability;
  :data:`BREATHING_PRIORS` / :class:`BreathingPrior`: how a synthetic patient's model is drawn.
* :class:`CorrelationModel` / :func:`internal_external_pair`: a surrogate and an internal
  target with phase shift, hysteresis and drift of their relation.
"""

from __future__ import annotations

from medrob_gym.signals.breathing import (
    BREATHING_PRIORS,
    BreathingModel,
    BreathingPattern,
    BreathingPrior,
    synthetic_trace,
)
from medrob_gym.signals.datasets import DATASETS, dataset_path, load_dataset, recording_of
from medrob_gym.signals.loaders import load_trace, load_traces
from medrob_gym.signals.pairs import CorrelationModel, internal_external_pair
from medrob_gym.signals.trace import Trace, grid_phase_s, principal_axis, project_1d, resample

__all__ = [
    "BREATHING_PRIORS",
    "DATASETS",
    "BreathingModel",
    "BreathingPattern",
    "BreathingPrior",
    "CorrelationModel",
    "Trace",
    "dataset_path",
    "grid_phase_s",
    "internal_external_pair",
    "load_dataset",
    "load_trace",
    "load_traces",
    "principal_axis",
    "project_1d",
    "recording_of",
    "resample",
    "synthetic_trace",
]
