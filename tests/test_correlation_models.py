"""Correlation models: known relations, hysteresis, sparse fits, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from medrob_gym.errors import InvalidArgumentError
from medrob_gym.predictors.correlation import CORRELATION_MODELS, make_correlation_model


def hysteretic_pair(n: int, seed: int = 0) -> tuple[np.ndarray, ...]:
    """Surrogate s = sin(φ), velocity cos(φ); target = 8 s² + 3 cos(φ) (a loop: hysteresis)."""
    rng = np.random.default_rng(seed)
    phase = rng.uniform(0, 2 * np.pi, n)
    s = np.sin(phase)
    v = np.cos(phase)
    target = 8.0 * s**2 + 3.0 * v + 0.05 * rng.standard_normal(n)
    return s[:, None], v, np.column_stack([target, 0.5 * target])


def rms(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=1))))


def test_linear_recovers_a_linear_relation_exactly() -> None:
    rng = np.random.default_rng(1)
    s = rng.normal(size=(12, 3))
    A = rng.normal(size=(3, 2))
    t = s @ A + np.array([4.0, -2.0])
    m = make_correlation_model("linear").fit(s, t)
    s_new = rng.normal(size=(50, 3))
    np.testing.assert_allclose(m.predict(s_new), s_new @ A + [4.0, -2.0], atol=1e-9)


def test_svr_recovers_hysteresis_better_than_linear() -> None:
    s, v, t = hysteretic_pair(60)  # sparse: 60 X-ray samples
    s_test, v_test, t_test = hysteretic_pair(500, seed=9)
    errors = {}
    for name in CORRELATION_MODELS:
        m = make_correlation_model(name).fit(s, t, surrogate_velocity=v)
        errors[name] = rms(m.predict(s_test, surrogate_velocity=v_test), t_test)
    spread = rms(t_test, np.broadcast_to(t_test.mean(axis=0), t_test.shape))
    assert errors["svr"] < 0.5 * errors["linear"]
    assert errors["svr"] < 0.15 * spread
    # the dual (inhale/exhale) polynomial captures part of the loop too
    assert errors["polynomial"] < errors["linear"]


def test_polynomial_without_velocity_is_one_polynomial() -> None:
    s = np.linspace(-1, 1, 30)[:, None]
    t = 2.0 * s**2 - s + 1.0
    m = make_correlation_model("polynomial", degree=2).fit(s, t)
    np.testing.assert_allclose(m.predict(s), t, atol=1e-2)
    assert m.inhale_model_ is None


def test_vector_velocity_is_projected_on_the_main_axis() -> None:
    s1, v1, t = hysteretic_pair(80)
    s = s1 * np.array([[1.0, 0.3, 0.1]])
    v = v1[:, None] * np.array([[1.0, 0.3, 0.1]])
    m = make_correlation_model("svr").fit(s, t, surrogate_velocity=v)
    scalar = make_correlation_model("svr").fit(
        s, t, surrogate_velocity=v1 * np.linalg.norm([1, 0.3, 0.1])
    )
    np.testing.assert_allclose(
        m.predict(s, v), scalar.predict(s, v1 * np.linalg.norm([1, 0.3, 0.1])), atol=1e-6
    )


def test_bad_input() -> None:
    with pytest.raises(InvalidArgumentError, match="unknown correlation model"):
        make_correlation_model("spline")
    with pytest.raises(InvalidArgumentError, match="unknown hyperparameter"):
        make_correlation_model("polynomial", order=2)
    with pytest.raises(InvalidArgumentError, match="fit samples"):
        make_correlation_model("polynomial").fit(np.zeros((2, 1)), np.zeros((2, 1)))
    with pytest.raises(InvalidArgumentError, match="before predict"):
        make_correlation_model("linear").predict(np.zeros((2, 1)))
    with pytest.raises(InvalidArgumentError, match="target"):
        make_correlation_model("linear").fit(np.zeros((5, 1)), np.zeros((4, 1)))
    m = make_correlation_model("svr").fit(
        *hysteretic_pair(20)[:1], hysteretic_pair(20)[2], surrogate_velocity=hysteretic_pair(20)[1]
    )
    with pytest.raises(InvalidArgumentError, match="velocity"):
        m.predict(np.zeros((3, 1)))


# ------------------------------------------------------------------ misuse: clear errors
@pytest.mark.parametrize("name", ["svr", "polynomial"])
def test_a_vector_velocity_on_a_model_fitted_without_one_says_so(name: str) -> None:
    rng = np.random.default_rng(3)
    s = rng.normal(size=(20, 2))
    m = make_correlation_model(name).fit(s, s @ [[1.0], [2.0]])
    with pytest.raises(InvalidArgumentError, match=r"fitted without a velocity") as err:
        m.predict(s, np.column_stack([s[:, 0], s[:, 1]]))
    assert "scalar" not in str(err.value)
    # fitted with a scalar velocity: that message stays
    m = make_correlation_model(name).fit(s, s @ [[1.0], [2.0]], surrogate_velocity=s[:, 0])
    with pytest.raises(InvalidArgumentError, match=r"fitted with a scalar velocity"):
        m.predict(s, s)


@pytest.mark.parametrize("name", list(CORRELATION_MODELS))
def test_predict_on_no_samples_is_an_empty_result(name: str) -> None:
    s, v, t = hysteretic_pair(30)
    m = make_correlation_model(name).fit(s, t, surrogate_velocity=v)
    out = m.predict(np.zeros((0, 1)), surrogate_velocity=np.zeros(0))
    assert out.shape == (0, 2)
    assert make_correlation_model(name).fit(s, t).predict(np.zeros((0, 1))).shape == (0, 2)
    with pytest.raises(InvalidArgumentError, match=r"surrogate: has 0 axes"):
        m.predict(np.zeros((3, 0)))


@pytest.mark.parametrize(
    ("name", "params", "match"),
    [
        ("polynomial", {"degree": 0}, r"degree: must be >= 1"),
        ("polynomial", {"degree": 1.5}, r"degree: expected an integer"),
        ("polynomial", {"alpha": -1.0}, r"alpha: must be"),
        ("polynomial", {"alpha": "1"}, r"alpha: expected a number"),
        ("svr", {"gamma": "bad"}, r"gamma: must be 'scale', 'auto' or a number > 0"),
        ("svr", {"gamma": -1.0}, r"gamma: must be 'scale', 'auto' or a number > 0"),
        ("svr", {"gamma": None}, r"gamma: must be 'scale', 'auto' or a number > 0"),
        ("svr", {"C": 0.0}, r"C: must be"),
        ("svr", {"C": "10"}, r"C: expected a number"),
        ("svr", {"epsilon": -0.1}, r"epsilon: must be"),
    ],
)
def test_bad_hyperparameters_are_refused_at_construction(
    name: str, params: dict[str, object], match: str
) -> None:
    with pytest.raises(InvalidArgumentError, match=match):
        make_correlation_model(name, **params)
    # a model built directly (or changed by set_params) is checked at fit
    s, _v, t = hysteretic_pair(30)
    with pytest.raises(InvalidArgumentError, match=match):
        CORRELATION_MODELS[name](**params).fit(s, t)


def test_good_hyperparameters_are_accepted() -> None:
    s, v, t = hysteretic_pair(30)
    for gamma in ("scale", "auto", 0.5, 2):
        make_correlation_model("svr", gamma=gamma).fit(s, t, surrogate_velocity=v).predict(s, v)


@pytest.mark.parametrize("name", list(CORRELATION_MODELS))
def test_a_velocity_of_the_wrong_shape_is_refused_even_if_unused(name: str) -> None:
    s, v, t = hysteretic_pair(30)
    with pytest.raises(InvalidArgumentError, match=r"surrogate_velocity: 5 rows but surrogate"):
        make_correlation_model(name).fit(s, t, surrogate_velocity=v[:5])
    m = make_correlation_model(name).fit(s, t, surrogate_velocity=v)
    with pytest.raises(InvalidArgumentError, match=r"surrogate_velocity: 5 rows but surrogate"):
        m.predict(s, v[:5])
    with pytest.raises(InvalidArgumentError, match=r"surrogate_velocity: expected shape \(30,\)"):
        m.predict(s, 1.0)
    with pytest.raises(InvalidArgumentError, match=r"surrogate_velocity: expected shape \(30,\)"):
        m.predict(s, np.zeros((30, 2)))
