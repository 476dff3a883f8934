"""The priors a synthetic patient's breathing is drawn from (``breathing=`` of the Tracking
envs): the default stays the literature draw every benchmark episode was made with, and
``"extmarker"`` reaches the envs."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import medrob_gym  # noqa: F401  (registers the envs)
from medrob_gym.errors import InvalidArgumentError
from medrob_gym.signals.breathing import BREATHING_PRIORS, BreathingModel, BreathingPrior


@pytest.mark.parametrize("seed", [0, 1, 7])
def test_literature_prior_is_the_original_draw(seed: int) -> None:
    """Catches the period and amplitude drawn in swapped order, a changed range or drift: any
    of them would silently change every synthetic episode of the benchmark."""
    expected = np.random.default_rng(seed)
    period, amplitude = expected.uniform(3.0, 6.0), expected.uniform(5.0, 25.0)
    model = BreathingModel.draw(np.random.default_rng(seed))
    assert model == BreathingModel(period_s=period, amplitude_mm=amplitude)
    assert BREATHING_PRIORS["literature"].draw(np.random.default_rng(seed)) == model


def test_extmarker_prior_draws_in_its_ranges() -> None:
    """Catches the period and amplitude ranges swapped (periods up to 14 s) or the literature
    drift kept."""
    rng = np.random.default_rng(3)
    models = [BREATHING_PRIORS["extmarker"].draw(rng) for _ in range(400)]
    periods = np.array([m.period_s for m in models])
    amplitudes = np.array([m.amplitude_mm for m in models])
    assert 5.0 <= periods.min() < 5.05 and 6.45 < periods.max() <= 6.5
    assert 2.5 <= amplitudes.min() < 2.6 and 13.9 < amplitudes.max() <= 14.0
    assert {m.drift_mm_per_min for m in models} == {0.5}


def _episode(**kwargs: object) -> np.ndarray:
    env = gym.make("MedRob/Tracking-v1", episode_s=20.0, split="train", **kwargs)
    env.reset(seed=5)
    targets = []
    for _ in range(200):
        _, _, _, _, info = env.step(np.zeros(1, np.float32))
        targets.append(info["target_mm"])
    env.close()
    return np.concatenate(targets)


def test_env_breathing_argument_selects_the_prior() -> None:
    """Catches the env ignoring ``breathing`` (the bank cached under the default), a prior
    name resolved to the wrong prior, or None not being the literature prior."""
    default = _episode()
    np.testing.assert_array_equal(_episode(breathing="literature"), default)
    calibrated = _episode(breathing="extmarker")
    np.testing.assert_array_equal(_episode(breathing=BREATHING_PRIORS["extmarker"]), calibrated)
    assert not np.array_equal(calibrated, default)


def test_a_fixed_model_is_every_patient() -> None:
    """Catches a fixed model replaced by draws: a regular model gives one amplitude."""
    fixed = BreathingModel(amplitude_mm=6.0, period_cv=0.0, amplitude_cv=0.0, irregular_prob=0.0)
    y = _episode(breathing=fixed, noise_mm=0.0)
    assert np.ptp(y) == pytest.approx(6.0, abs=0.3)


@pytest.mark.parametrize(
    ("kwargs", "text"),
    [
        ({"period_range_s": (6.0, 5.0)}, "period_range_s: (6, 5) is not a range"),
        ({"period_range_s": (0.0, 5.0)}, "period_range_s[0]"),
        ({"amplitude_range_mm": (1.0, np.nan)}, "amplitude_range_mm"),
        ({"drift_mm_per_min": -1.0}, "drift_mm_per_min"),
    ],
)
def test_prior_refuses_bad_ranges(kwargs: dict[str, object], text: str) -> None:
    """Catches a reversed range accepted (uniform(high, low) draws silently) or a non-finite
    bound."""
    base: dict[str, object] = {
        "name": "mine",
        "period_range_s": (4.0, 5.0),
        "amplitude_range_mm": (5.0, 9.0),
    }
    with pytest.raises(InvalidArgumentError, match=None) as info:
        BreathingPrior(**{**base, **kwargs})  # type: ignore[arg-type]
    assert text in str(info.value)
