"""The tremor estimators' update() checks each sample (as the predictors' update does), before
the state changes: NaN, a change of the number of axes, scalars, non-numbers, no axes."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from medrob_gym.errors import InvalidArgumentError
from medrob_gym.teleop.tremor import BMFLC, WFLC, ButterworthLowpass, TremorEstimator

ESTIMATORS: list[Callable[[], TremorEstimator]] = [
    lambda: WFLC(200.0),
    lambda: BMFLC(200.0),
    lambda: ButterworthLowpass(200.0),
]
IDS = ["wflc", "bmflc", "lowpass"]


def signal(n: int = 120) -> np.ndarray:
    t = np.arange(n) / 200.0
    return np.column_stack([np.sin(2 * np.pi * 9 * t) + t, 0.4 * np.cos(2 * np.pi * 10 * t)])


@pytest.mark.parametrize("make", ESTIMATORS, ids=IDS)
def test_a_nan_sample_is_refused_and_leaves_the_state_as_it_was(make) -> None:
    Y = signal()
    ref = make()
    expected = np.array([ref.update(y) for y in Y])
    est = make()
    out = []
    for k, y in enumerate(Y):
        if k == 50:
            with pytest.raises(InvalidArgumentError, match=r"y: contains NaN or inf"):
                est.update(np.array([np.nan, 1.0]))
            with pytest.raises(InvalidArgumentError, match=r"y: contains NaN or inf"):
                est.cancel([1.0, np.inf])
        out.append(est.update(y))
    np.testing.assert_array_equal(np.array(out), expected)  # not poisoned
    assert np.all(np.isfinite(out))


@pytest.mark.parametrize("make", ESTIMATORS, ids=IDS)
def test_a_change_of_the_number_of_axes_mid_stream_is_refused(make) -> None:
    est = make()
    est.update([1.0, 2.0])
    with pytest.raises(InvalidArgumentError, match=r"y: expected 2 axes .*got shape \(1,\).*reset"):
        est.update([1.0])
    with pytest.raises(InvalidArgumentError, match=r"expected 2 axes"):
        est.update([1.0, 2.0, 3.0])
    est.reset()  # a new signal may have another number of axes
    assert est.update([1.0]).shape == (1,)


@pytest.mark.parametrize("make", ESTIMATORS, ids=IDS)
@pytest.mark.parametrize(
    ("bad", "match"),
    [
        (1.0, r"y: expected a 1-D array \(axes,\), got shape \(\)"),
        ([[1.0, 2.0]], r"y: expected a 1-D array \(axes,\), got shape \(1, 2\)"),
        (["a", "b"], r"y: expected numbers"),
        ([], r"y: has 0 axes"),
    ],
)
def test_samples_that_are_not_one_axis_vector_are_refused(make, bad, match: str) -> None:
    est = make()
    with pytest.raises(InvalidArgumentError, match=match):
        est.update(bad)
    with pytest.raises(InvalidArgumentError, match=match):
        est.cancel(bad)
    # nothing was started: a valid first sample of any size works
    assert est.update([0.5, 0.25, 0.0]).shape == (3,)


@pytest.mark.parametrize("make", ESTIMATORS, ids=IDS)
def test_estimate_trace_refuses_no_axes_and_update_continues_it(make) -> None:
    est = make()
    with pytest.raises(InvalidArgumentError, match=r"Y: has 0 axes"):
        est.estimate_trace(np.zeros((10, 0)))
    Y = signal()
    est.estimate_trace(Y[:60])
    with pytest.raises(InvalidArgumentError, match="expected 2 axes"):
        est.update([1.0])
    cont = np.array([est.update(y) for y in Y[60:]])
    np.testing.assert_array_equal(cont, make().estimate_trace(Y)[60:])
