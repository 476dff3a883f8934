"""Correlation models: infer the internal target from an external surrogate.

Fitted on the sparse target samples (X-ray positions of the tumour, ``(N, d_t)`` mm) and the
surrogate at their acquisition times (``(N, d_s)`` mm), then applied to the continuously measured
surrogate (Schweikard & Ernst 2015, "Motion correlation and tracking"; CyberKnife Synchrony):

- ``linear``: least squares ``target ≈ A s + b`` (the notes' Gaussian least squares), sklearn
  :class:`~sklearn.linear_model.LinearRegression`;
- ``polynomial``: a polynomial of ``degree`` (Synchrony uses 2) in the surrogate, and with
  ``hysteresis=True`` and the surrogate velocity given, one polynomial for inhale
  (velocity ≥ 0) and one for exhale (velocity < 0), as Synchrony's dual polynomial model;
  sklearn ``PolynomialFeatures`` + ``Ridge``;
- ``svr``: an RBF support vector regression (the notes' machine-learning answer to noise and
  hysteresis) on the surrogate and, if given, its velocity; sklearn ``SVR`` per target axis.

The velocity (``surrogate_velocity``, mm/s, ``(N,)`` or ``(N, d_s)``) is optional everywhere; a
vector velocity is projected onto the surrogate's principal direction (found at ``fit``), which
gives the inhale/exhale sign. A model that does not use it (``linear``) still checks its shape.

Hyperparameters are checked when the model is built by :func:`make_correlation_model` (and
again at ``fit``); ``predict`` on no samples returns an empty ``(0, d_t)`` result, as the
predictors do on an empty trace.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from sklearn.base import BaseEstimator
from sklearn.linear_model import LinearRegression, Ridge
from sklearn.multioutput import MultiOutputRegressor
from sklearn.pipeline import Pipeline, make_pipeline
from sklearn.preprocessing import PolynomialFeatures, StandardScaler
from sklearn.svm import SVR

from medrob_gym._validation import as_finite_array, check_int, check_number, check_positive
from medrob_gym.errors import InvalidArgumentError
from medrob_gym.typing import FloatArray

__all__ = [
    "CORRELATION_MODELS",
    "Correlator",
    "LinearCorrelation",
    "PolynomialCorrelation",
    "SVRCorrelation",
    "make_correlation_model",
]


def _as_2d(x: Any, name: str) -> FloatArray:
    arr = as_finite_array(x, name)
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2:
        raise InvalidArgumentError(f"{name}: expected shape (N,) or (N, d), got {arr.shape}")
    if arr.shape[1] == 0:
        raise InvalidArgumentError(
            f"{name}: has 0 axes (shape {arr.shape}); it needs at least one, its last dimension"
        )
    return arr


class Correlator(BaseEstimator):  # type: ignore[misc]
    """Base class: ``fit(surrogate, target, surrogate_velocity=None)``, ``predict(...)``."""

    name: str = ""
    #: whether the model uses the surrogate velocity when given
    uses_velocity: bool = False
    #: how the velocity was given to fit: "scalar", "vector", None (not given, or not used)
    velocity_fitted_: str | None

    def _min_samples(self, n_features: int) -> int:
        return n_features + 1

    def _check_params(self) -> None:
        """Raise :class:`InvalidArgumentError` for a bad hyperparameter. Subclasses extend it."""

    def _velocity(
        self, surrogate: FloatArray, velocity: Any, *, fitting: bool
    ) -> FloatArray | None:
        if velocity is None:
            return None
        v = as_finite_array(velocity, "surrogate_velocity")
        n = surrogate.shape[0]
        if v.ndim not in (1, 2) or (v.ndim == 2 and v.shape[1] != surrogate.shape[1]):
            raise InvalidArgumentError(
                f"surrogate_velocity: expected shape ({n},) or {surrogate.shape} (one row per "
                f"surrogate sample), got {v.shape}"
            )
        if v.shape[0] != n:
            raise InvalidArgumentError(
                f"surrogate_velocity: {v.shape[0]} rows but surrogate has {n}; give one "
                "velocity per surrogate sample"
            )
        if not self.uses_velocity:
            return None  # checked, not used
        if fitting:
            self.velocity_fitted_ = "scalar" if v.ndim == 1 else "vector"
        if v.ndim == 1:
            return v
        if not fitting and not hasattr(self, "axis_"):
            if getattr(self, "velocity_fitted_", None) is None:
                raise InvalidArgumentError(
                    f"surrogate_velocity: the {self.name} model was fitted without a velocity, "
                    "so it has no main axis to project a vector velocity on (and does not use "
                    "one); predict without surrogate_velocity, or fit with one"
                )
            raise InvalidArgumentError(
                "surrogate_velocity: fitted with a scalar velocity; pass a scalar (N,) one"
            )
        if fitting:
            centred = surrogate - surrogate.mean(axis=0)
            axis = np.linalg.svd(centred, full_matrices=False)[2][0]
            self.axis_ = axis if axis[np.argmax(np.abs(axis))] > 0 else -axis
        return np.asarray(v @ self.axis_)

    def fit(self, surrogate: Any, target: Any, surrogate_velocity: Any = None) -> Correlator:
        """Fit on ``N`` pairs: surrogate ``(N, d_s)`` and target ``(N, d_t)`` (mm)."""
        self._check_params()
        s = _as_2d(surrogate, "surrogate")
        t = _as_2d(target, "target")
        if s.shape[0] != t.shape[0]:
            raise InvalidArgumentError(
                f"target: {t.shape[0]} samples but surrogate has {s.shape[0]}"
            )
        need = self._min_samples(s.shape[1])
        if s.shape[0] < need:
            raise InvalidArgumentError(
                f"surrogate: {self.name} needs >= {need} fit samples, got {s.shape[0]}"
            )
        self.n_target_axes_ = t.shape[1]
        self.n_surrogate_axes_ = s.shape[1]
        self.velocity_fitted_ = None
        if hasattr(self, "axis_"):  # a refit: no main axis of an earlier fit's velocity
            del self.axis_
        v = self._velocity(s, surrogate_velocity, fitting=True)
        self._fit(s, t, v)
        return self

    def predict(self, surrogate: Any, surrogate_velocity: Any = None) -> FloatArray:
        """Target estimate ``(M, d_t)`` (mm) for surrogate samples ``(M, d_s)``."""
        if not hasattr(self, "n_target_axes_"):
            raise InvalidArgumentError(f"{self.name}: call fit() before predict()")
        s = _as_2d(surrogate, "surrogate")
        if s.shape[1] != self.n_surrogate_axes_:
            raise InvalidArgumentError(
                f"surrogate: fitted on {self.n_surrogate_axes_} axes, got {s.shape[1]}"
            )
        v = self._velocity(s, surrogate_velocity, fitting=False)
        if s.shape[0] == 0:  # no samples: no estimates (sklearn refuses an empty input)
            return np.zeros((0, self.n_target_axes_))
        return np.asarray(self._predict(s, v), dtype=float).reshape(s.shape[0], -1)

    def _fit(self, s: FloatArray, t: FloatArray, v: FloatArray | None) -> None:  # pragma: no cover
        raise NotImplementedError

    def _predict(self, s: FloatArray, v: FloatArray | None) -> FloatArray:  # pragma: no cover
        raise NotImplementedError


class LinearCorrelation(Correlator):
    """Least-squares linear model ``target ≈ A·surrogate + b`` (the notes' regression line)."""

    name = "linear"

    def _fit(self, s: FloatArray, t: FloatArray, v: FloatArray | None) -> None:
        self.model_ = LinearRegression().fit(s, t)

    def _predict(self, s: FloatArray, v: FloatArray | None) -> FloatArray:
        return np.asarray(self.model_.predict(s))


class PolynomialCorrelation(Correlator):
    """Polynomial model (CyberKnife Synchrony), optionally one per breathing direction.

    Args:
        degree: Polynomial degree (Synchrony: 2).
        hysteresis: With a velocity given: separate inhale (v ≥ 0) and exhale (v < 0) polynomials
            (each branch needs enough samples, else one polynomial is used for both).
        alpha: Ridge regularisation on the standardised features (keeps sparse fits stable).
    """

    name = "polynomial"
    uses_velocity = True

    def __init__(self, degree: int = 2, hysteresis: bool = True, alpha: float = 1e-3) -> None:
        self.degree = degree
        self.hysteresis = hysteresis
        self.alpha = alpha

    def _check_params(self) -> None:
        check_int(self.degree, "degree", minimum=1)
        check_positive(check_number(self.alpha, "alpha"), "alpha", allow_zero=True)

    def _pipeline(self) -> Pipeline:
        self._check_params()
        return make_pipeline(
            StandardScaler(), PolynomialFeatures(self.degree), Ridge(alpha=self.alpha)
        )

    def _n_features(self, d_s: int) -> int:
        return int(PolynomialFeatures(self.degree).fit(np.zeros((1, d_s))).n_output_features_)

    def _min_samples(self, n_features: int) -> int:
        self._check_params()
        return self._n_features(n_features) + 1

    def _fit(self, s: FloatArray, t: FloatArray, v: FloatArray | None) -> None:
        self.model_ = self._pipeline().fit(s, t)
        self.inhale_model_: Pipeline | None = None
        self.exhale_model_: Pipeline | None = None
        if v is not None and self.hysteresis:
            need = self._min_samples(s.shape[1])
            up = v >= 0
            if up.sum() >= need and (~up).sum() >= need:
                self.inhale_model_ = self._pipeline().fit(s[up], t[up])
                self.exhale_model_ = self._pipeline().fit(s[~up], t[~up])

    def _predict(self, s: FloatArray, v: FloatArray | None) -> FloatArray:
        out = np.asarray(self.model_.predict(s), dtype=float).reshape(s.shape[0], -1)
        if v is not None and self.inhale_model_ is not None and self.exhale_model_ is not None:
            up = v >= 0
            if up.any():
                out[up] = np.asarray(self.inhale_model_.predict(s[up])).reshape(up.sum(), -1)
            if (~up).any():
                out[~up] = np.asarray(self.exhale_model_.predict(s[~up])).reshape((~up).sum(), -1)
        return out


class SVRCorrelation(Correlator):
    """RBF support vector regression from (surrogate[, velocity]) to each target axis.

    Inputs are standardised; ``C`` and ``epsilon`` refer to the target in mm.
    """

    name = "svr"
    uses_velocity = True

    def __init__(self, C: float = 10.0, epsilon: float = 0.1, gamma: float | str = "scale") -> None:
        self.C = C
        self.epsilon = epsilon
        self.gamma = gamma

    def _min_samples(self, n_features: int) -> int:
        return 5

    def _check_params(self) -> None:
        check_positive(check_number(self.C, "C"), "C")
        check_positive(check_number(self.epsilon, "epsilon"), "epsilon", allow_zero=True)
        gamma = self.gamma
        if isinstance(gamma, str):
            if gamma not in ("scale", "auto"):
                raise InvalidArgumentError(
                    f"gamma: must be 'scale', 'auto' or a number > 0 (the RBF kernel's "
                    f"coefficient), got {gamma!r}"
                )
        else:
            try:
                check_positive(check_number(gamma, "gamma"), "gamma")
            except InvalidArgumentError as exc:
                raise InvalidArgumentError(
                    f"gamma: must be 'scale', 'auto' or a number > 0 (the RBF kernel's "
                    f"coefficient), got {gamma!r}"
                ) from exc

    def _features(self, s: FloatArray, v: FloatArray | None) -> FloatArray:
        return s if v is None else np.column_stack([s, v])

    def _fit(self, s: FloatArray, t: FloatArray, v: FloatArray | None) -> None:
        self._check_params()
        self.with_velocity_ = v is not None
        svr = SVR(kernel="rbf", C=self.C, epsilon=self.epsilon, gamma=self.gamma)
        self.model_ = make_pipeline(StandardScaler(), MultiOutputRegressor(svr)).fit(
            self._features(s, v), t
        )

    def _predict(self, s: FloatArray, v: FloatArray | None) -> FloatArray:
        if self.with_velocity_ and v is None:
            raise InvalidArgumentError(
                "surrogate_velocity: the model was fitted with a velocity; pass it to predict()"
            )
        return np.asarray(
            self.model_.predict(self._features(s, v if self.with_velocity_ else None))
        )


#: correlation model name -> class
CORRELATION_MODELS: dict[str, type[Correlator]] = {
    "linear": LinearCorrelation,
    "polynomial": PolynomialCorrelation,
    "svr": SVRCorrelation,
}


def make_correlation_model(name: str, **params: Any) -> Correlator:
    """Build correlation model ``name`` (``linear``, ``polynomial``, ``svr``) with ``params``."""
    if name not in CORRELATION_MODELS:
        raise InvalidArgumentError(
            f"model: unknown correlation model {name!r}; available: {', '.join(CORRELATION_MODELS)}"
        )
    cls = CORRELATION_MODELS[name]
    unknown = sorted(set(params) - set(cls._get_param_names()))
    if unknown:
        raise InvalidArgumentError(f"{name}: unknown hyperparameter(s) {', '.join(unknown)}")
    model = cls(**params)
    model._check_params()
    return model
