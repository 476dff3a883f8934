"""The Kalman predictors against their documented models written out by hand.

tests/test_predictors.py compares the predictor with filterpy run on the predictor's own
``build_filter()``, which cannot see a wrong matrix. Here ``F``, ``H``, ``Q``, ``R`` are written
literally from the module docstring (medrob_gym/predictors/kalman.py) and docs/predictors.md:

- ``cv``: ``x = (p, v)``, ``F = [[1, dt], [0, 1]]``, ``Q`` = filterpy's
  ``Q_discrete_white_noise(2, dt, q)`` = ``q Γ Γᵀ`` with ``Γ = (dt²/2, dt)``: a white
  acceleration held over each sample (the discrete white-noise acceleration model);
- ``ca``: ``x = (p, v, a)``, ``F = [[1, dt, dt²/2], [0, 1, dt], [0, 0, 1]]``,
  ``Q = q Γ Γᵀ`` with ``Γ = (dt²/2, dt, 1)`` (``Q_discrete_white_noise(3, dt, q)``);
- ``harmonic``: ``x = (b, s, c)``, ``p = b + s``; with ``s = A sin φ``, ``c = A cos φ`` a phase
  step of ``w = ω dt`` is ``s' = s cos w + c sin w``, ``c' = -s sin w + c cos w``;
  ``Q = q dt diag(0.1, 1, 1)``;
- ``H`` picks ``p``; ``R = r``; ``P₀ = p0 I``; the h-step prediction is ``H Fʰ x``.

plus closed-form checks that need no matrix at all (Kalata's α-β gains, exact polynomials).
"""

from __future__ import annotations

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter

import medrob_gym.predictors.kalman as kalman_module
from medrob_gym.errors import InvalidArgumentError
from medrob_gym.predictors import make_predictor
from medrob_gym.predictors.kalman import KalmanPredictor, gain_sequence
from medrob_gym.signals import synthetic_trace
from medrob_gym.typing import FloatArray

MODELS = ("cv", "ca", "harmonic")


def documented_model(
    model: str, dt: float, q: float, r: float, frequency_hz: float = 0.25
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """``(F, H, Q, R)`` of the module docstring, every entry written out."""
    if model == "cv":
        F = np.array([[1.0, dt], [0.0, 1.0]])
        H = np.array([[1.0, 0.0]])
        Q = q * np.array(
            [
                [dt**4 / 4, dt**3 / 2],
                [dt**3 / 2, dt**2],
            ]
        )
    elif model == "ca":
        F = np.array([[1.0, dt, dt**2 / 2], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
        H = np.array([[1.0, 0.0, 0.0]])
        Q = q * np.array(
            [
                [dt**4 / 4, dt**3 / 2, dt**2 / 2],
                [dt**3 / 2, dt**2, dt],
                [dt**2 / 2, dt, 1.0],
            ]
        )
    else:
        w = 2.0 * np.pi * frequency_hz * dt
        F = np.array(
            [
                [1.0, 0.0, 0.0],
                [0.0, np.cos(w), np.sin(w)],
                [0.0, -np.sin(w), np.cos(w)],
            ]
        )
        H = np.array([[1.0, 1.0, 0.0]])
        Q = q * dt * np.diag([0.1, 1.0, 1.0])
    return F, H, Q, np.array([[r]])


@pytest.mark.parametrize("rate", [10.0, 26.0])
@pytest.mark.parametrize("model", MODELS)
def test_build_filter_has_the_documented_matrices(model: str, rate: float) -> None:
    # Catches: the cv process noise computed with dt = 1 instead of dt, the ca transition's
    # F[1, 2] = dt set to 0 (or any other entry), the harmonic Q diag(0.1, 1, 1) -> diag(1, 1, 1),
    # a rotation by ω instead of ω dt, and R or P₀ not taken from r and p0.
    q, r, p0 = 7.0, 0.3, 50.0
    kf = KalmanPredictor(2, rate, model=model, q=q, r=r, frequency_hz=0.3, p0=p0).build_filter()
    F, H, Q, R = documented_model(model, 1.0 / rate, q, r, frequency_hz=0.3)
    np.testing.assert_allclose(kf.F, F, rtol=1e-12, atol=0)
    np.testing.assert_allclose(kf.H, H, rtol=1e-12, atol=0)
    np.testing.assert_allclose(kf.Q, Q, rtol=1e-12, atol=0)
    np.testing.assert_allclose(kf.R, R, rtol=1e-12, atol=0)
    np.testing.assert_allclose(kf.P, p0 * np.eye(F.shape[0]), rtol=1e-12, atol=0)


@pytest.mark.parametrize("model", MODELS)
def test_predictions_equal_a_hand_built_filterpy_filter(model: str) -> None:
    # The same three mutations as above, seen in the predictions: filterpy's KalmanFilter is
    # built from the literal matrices (not from build_filter()), started at x = (y[0], 0, ...),
    # P = p0 I, and run predict()/update(z) on each axis; the prediction is H Fʰ x. Also catches
    # a wrong prediction power Fʰ, a gain applied to the wrong state, or a frozen steady-state
    # gain that is not the converged one.
    rate, h, q, r, p0 = 10.0, 3, 300.0, 0.05, 100.0
    y = synthetic_trace(30.0, rate, axes=3, seed=4, noise_mm=0.1).position_mm
    p = KalmanPredictor(h, rate, model=model, q=q, r=r, p0=p0)
    out = p.predict_trace(y)
    F, H, Q, R = documented_model(model, 1.0 / rate, q, r)
    Fh = np.linalg.matrix_power(F, h)
    for axis in range(y.shape[1]):
        kf = KalmanFilter(dim_x=F.shape[0], dim_z=1)
        kf.F, kf.H, kf.Q, kf.R = F, H, Q, R
        kf.P = p0 * np.eye(F.shape[0])
        kf.x = np.zeros((F.shape[0], 1))
        kf.x[0, 0] = y[0, axis]
        ref = []
        for z in y[:, axis]:
            kf.predict()
            kf.update(np.array([z]))
            ref.append(float((H @ Fh @ kf.x).item()))
        np.testing.assert_allclose(out[:, axis], ref, rtol=0, atol=1e-9)
    assert p.gain_frozen_


def test_cv_steady_state_gain_is_kalatas_closed_form() -> None:
    # Catches: the cv process noise with dt = 1 instead of dt (then α ≈ 1), a Q of another
    # noise model (e.g. the continuous white-noise Q), R or q mis-scaled.
    #
    # Derivation (Kalata 1984; Bar-Shalom, Li & Kirubarajan 2001, §6.5.3): for the constant-
    # velocity model with Q = σ_w² Γ Γᵀ, Γ = (dt²/2, dt)ᵀ (σ_w² = q) and R = σ_v² (= r), the
    # steady-state gain of the update is K = (α, β/dt). Writing the steady-state Riccati
    # equation entry by entry (P⁺ = (I - K H) P⁻, P⁻ = F P⁺ Fᵀ + Q) leaves two relations,
    #     β² / (1 - α) = λ²   and   β = 2(2 - α) - 4√(1 - α),
    # with the tracking index λ = σ_w dt² / σ_v. Eliminating β gives a quadratic in √(1 - α):
    #     α = -(λ² + 8λ - (λ + 4)√(λ² + 8λ)) / 8,   β = (λ² + 4λ - λ√(λ² + 8λ)) / 4.
    # At q = 300 mm²/s⁴, r = 0.05 mm², 10 Hz: λ = √300 · 0.01 / √0.05 = √0.6 = 0.7745967,
    # α = 0.7063621, β = 0.4197412, β/dt = 4.197412 s⁻¹.
    q, r, rate = 300.0, 0.05, 10.0
    dt = 1.0 / rate
    lam = np.sqrt(q) * dt**2 / np.sqrt(r)
    root = np.sqrt(lam**2 + 8 * lam)
    alpha = -(lam**2 + 8 * lam - (lam + 4) * root) / 8
    beta = (lam**2 + 4 * lam - lam * root) / 4
    assert alpha == pytest.approx(0.7063621, abs=1e-7)
    assert beta / dt == pytest.approx(4.197412, abs=1e-6)
    # the two relations the closed form solves
    assert beta**2 / (1 - alpha) == pytest.approx(lam**2, rel=1e-12)
    assert beta == pytest.approx(2 * (2 - alpha) - 4 * np.sqrt(1 - alpha), rel=1e-12)
    # the predictor's frozen gain, after a run, and the last gain of its sequence
    p = KalmanPredictor(1, rate, model="cv", q=q, r=r)
    p.predict_trace(np.zeros((200, 1)))
    assert p.gain_frozen_
    np.testing.assert_allclose(p.K_, [alpha, beta / dt], rtol=1e-9)
    np.testing.assert_allclose(gain_sequence(p.build_filter())[-1], [alpha, beta / dt], rtol=1e-9)


@pytest.mark.parametrize("h", [1, 5])
def test_ca_predicts_a_noise_free_parabola_exactly(h: int) -> None:
    # Constant acceleration is the ca model with no noise: once the start-up transient has
    # decayed the h-step prediction is exact (errors < 1e-12 mm on a 1000 mm parabola measured).
    # Catches the ca transition's F[1, 2] = dt set to 0 (the velocity would not integrate the
    # acceleration: the filter lags and H Fʰ x misses (h² - h) dt² a / 2), or a prediction
    # with Fʰ⁻¹ or Fʰ⁺¹. (F[0, 2] = dt² instead of dt²/2 still spans the parabolas: that one is
    # caught by the literal matrices above.)
    t = np.arange(300) / 10.0
    y = (3.0 - 2.0 * t + 0.7 * t**2)[:, None]
    out = KalmanPredictor(h, 10.0, model="ca").predict_trace(y)
    np.testing.assert_allclose(out[100:-h], y[100 + h :], rtol=0, atol=1e-9)


def test_harmonic_predicts_its_noise_free_sinusoid_exactly() -> None:
    # A constant baseline plus a sinusoid at the model's frequency is the harmonic model with no
    # noise: exact once the (slow: the baseline and the sinusoid share one measurement)
    # transient has decayed. Catches a rotation by ω instead of ω dt, the frequency in rad/s
    # instead of Hz, or an observation without the baseline b.
    t = np.arange(600) / 10.0
    y = (5.0 + 4.0 * np.sin(2 * np.pi * 0.2 * t + 0.3))[:, None]
    p = KalmanPredictor(4, 10.0, model="harmonic", q=1.0, frequency_hz=0.2)
    out = p.predict_trace(y)
    np.testing.assert_allclose(out[450:-4], y[454:], rtol=0, atol=1e-9)


@pytest.mark.parametrize("model", MODELS)
def test_gain_sequence_computed_afresh_is_filterpys_gains_until_converged(
    model: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    # The gains are cached per model, so every other test may only see a cached sequence (all
    # of them under mutmut, whose runs fork from a process that has filled the cache): here
    # the cache starts empty. Reference: filterpy's KalmanFilter on the literal matrices, run
    # predict()/update(0) until the gain changes by < 1e-12 (the documented stop), each K
    # kept. Catches: the recursion fed no measurement (update(None) leaves K at 0) or a
    # 2-vector, the wrong column of K, the change measured as |K + K_prev| (it never stops),
    # the loop left with `return` (None), the cache test inverted, and the result not stored.
    monkeypatch.setattr(kalman_module, "_GAIN_CACHE", {})
    monkeypatch.setattr(kalman_module, "_MAX_GAIN_STEPS", 1000)  # a run-away loop ends fast
    rate, q, r, p0 = 10.0, 300.0, 0.05, 100.0
    F, H, Q, R = documented_model(model, 1.0 / rate, q, r)
    ref_kf = KalmanFilter(dim_x=F.shape[0], dim_z=1)
    ref_kf.F, ref_kf.H, ref_kf.Q, ref_kf.R = F, H, Q, R
    ref_kf.P = p0 * np.eye(F.shape[0])
    want = []
    while True:
        ref_kf.predict()
        ref_kf.update(np.array([0.0]))
        want.append(ref_kf.K[:, 0].copy())
        if len(want) > 1 and np.max(np.abs(want[-1] - want[-2])) < 1e-12:
            break
        assert len(want) < 1000
    kf = KalmanPredictor(1, rate, model=model, q=q, r=r, p0=p0).build_filter()
    gains = gain_sequence(kf)
    assert isinstance(gains, np.ndarray) and gains.dtype == np.float64
    assert gains.shape == (len(want), F.shape[0])
    np.testing.assert_allclose(gains, want, rtol=1e-12, atol=1e-15)
    # cached: a second filter of the same model gets the very same array
    again = KalmanPredictor(1, rate, model=model, q=q, r=r, p0=p0).build_filter()
    assert gain_sequence(again) is gains


def test_the_frozen_gain_is_the_last_of_the_sequence() -> None:
    # Once the gain has converged the filter runs on the steady-state gain, the sequence's last
    # row (documented). Catches gains[-2] (a gain one step before convergence, < 1e-12 away:
    # no prediction tolerance sees it, the gain itself does).
    p = KalmanPredictor(1, 10.0, model="cv")
    gains = gain_sequence(p.build_filter())
    y = np.zeros((len(gains) + 3, 1))
    for n, v in enumerate(y):
        p.update(v)
        np.testing.assert_array_equal(p.K_, gains[min(n, len(gains) - 1)])
    assert p.gain_frozen_
    assert not np.array_equal(gains[-1], gains[-2])  # the check can tell them apart


def test_defaults_are_the_documented_ones() -> None:
    # docs/predictors.md (model "cv", q 300, r 0.05 mm², frequency_hz 0.25) and the signature
    # (p0 100, one sample ahead at 26 Hz). Catches a changed default (q 301, r 1.05, p0 101,
    # ...), which would move every score recorded with the defaults.
    assert KalmanPredictor().get_params() == {
        "horizon": 1,
        "sample_rate_hz": 26.0,
        "model": "cv",
        "q": 300.0,
        "r": 0.05,
        "frequency_hz": 0.25,
        "p0": 100.0,
    }


@pytest.mark.parametrize(
    ("params", "message"),
    [
        ({"model": "ukf"}, "model: must be one of 'cv', 'ca', 'harmonic'; got 'ukf'"),
        ({"q": 0.0}, "q: must be finite and > 0, got 0.0"),
        ({"r": -1.0}, "r: must be finite and > 0, got -1.0"),
        ({"frequency_hz": 0.0}, "frequency_hz: must be finite and > 0, got 0.0"),
        ({"p0": 0.0}, "p0: must be finite and > 0, got 0.0"),
    ],
)
def test_bad_hyperparameters_are_refused_by_name(params: dict[str, object], message: str) -> None:
    # Every check names its own argument. Catches a check given another name (None, "Q",
    # "XXqXX", ...): the user would not see which argument to fix.
    with pytest.raises(InvalidArgumentError) as info:
        make_predictor("kalman", 2, 10.0, **params)
    assert str(info.value) == message
