"""Online predictors: exactness, convergence, equal code paths, API behaviour."""

from __future__ import annotations

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter

from medrob_gym.errors import InvalidArgumentError
from medrob_gym.predictors import ALL_PREDICTORS, make_predictor
from medrob_gym.predictors.fast_lane import FastLanePredictor
from medrob_gym.predictors.kalman import KalmanPredictor
from medrob_gym.predictors.lms import LMSPredictor, NLMSPredictor, RLSPredictor
from medrob_gym.predictors.simple import MulinPredictor, mulin_coefficients
from medrob_gym.signals import synthetic_trace


def breathing(n: int = 600, rate: float = 10.0, seed: int = 0, noise: float = 0.05) -> np.ndarray:
    return synthetic_trace(n / rate, rate, axes=3, seed=seed, noise_mm=noise).position_mm[:n]


def ar2_increments(n: int, a1: float, a2: float, seed: int = 1) -> np.ndarray:
    """A signal whose increments follow the AR(2) process d[n] = a1 d[n-1] + a2 d[n-2] + w[n]."""
    rng = np.random.default_rng(seed)
    d = np.zeros(n)
    w = rng.standard_normal(n) * 0.1
    for i in range(2, n):
        d[i] = a1 * d[i - 1] + a2 * d[i - 2] + w[i]
    return np.cumsum(d)[:, None]


# ------------------------------------------------------------------------------ MULIN
@pytest.mark.parametrize("order", [0, 1, 2, 3])
@pytest.mark.parametrize("horizon", [1, 3])
def test_mulin_exact_on_polynomials_of_degree_order_plus_one(order: int, horizon: int) -> None:
    n = np.arange(80, dtype=float)
    rng = np.random.default_rng(order)
    coef = rng.normal(size=order + 2)
    y = np.polyval(coef, n / 10.0)[:, None]
    p = MulinPredictor(horizon=horizon, order=order, mu=1.0)
    pred = p.predict_trace(y)
    start = (order + 1) * horizon  # the full history is known from here on
    np.testing.assert_allclose(pred[start:-horizon], y[start + horizon :], atol=1e-8)


@pytest.mark.parametrize("order", [0, 1, 2])
def test_mulin_not_exact_one_degree_higher(order: int) -> None:
    n = np.arange(60, dtype=float)
    y = ((n / 10.0) ** (order + 2))[:, None]
    pred = MulinPredictor(horizon=2, order=order, mu=1.0).predict_trace(y)
    start = (order + 1) * 2
    assert np.max(np.abs(pred[start:-2] - y[start + 2 :])) > 1e-3


def test_mulin_coefficients_match_the_notes() -> None:
    # order 0: p(n+1) = 2 p(n) - p(n-1); order 1: 3 p(n) - 3 p(n-1) + p(n-2)
    np.testing.assert_array_equal(mulin_coefficients(0), [2.0, -1.0])
    np.testing.assert_array_equal(mulin_coefficients(1), [3.0, -3.0, 1.0])
    for k in range(4):
        assert mulin_coefficients(k).sum() == pytest.approx(1.0)


def test_mulin_smoothing_converges_on_a_ramp() -> None:
    y = (0.5 * np.arange(300, dtype=float))[:, None]
    pred = MulinPredictor(horizon=4, order=1, mu=0.2).predict_trace(y)
    np.testing.assert_allclose(pred[200:-4], y[204:], atol=1e-6)


# ------------------------------------------------------------------------------ LMS family
def test_lms_scalar_weight_converges_on_ar1() -> None:
    a = 0.9
    rng = np.random.default_rng(3)
    y = np.zeros(20000)
    for i in range(1, y.size):
        y[i] = a * y[i - 1] + rng.standard_normal()
    p = LMSPredictor(horizon=1, mu=0.002, normalized=False)
    ws = []
    for v in y:
        p.update([v])
        ws.append(float(p.w_[0, 0]))
    assert np.mean(ws[-5000:]) == pytest.approx(a, abs=0.03)
    # the notes' start: w_0 = 1, first prediction = y_0
    q = LMSPredictor(horizon=1)
    assert q.update([2.5])[0] == 2.5


@pytest.mark.parametrize("cls", [NLMSPredictor, RLSPredictor])
def test_nlms_and_rls_converge_on_known_ar2_increments(cls: type) -> None:
    a1, a2 = 1.2, -0.5
    y = ar2_increments(12000, a1, a2)
    params = {"mu": 0.05} if cls is NLMSPredictor else {"forgetting": 0.999}
    p = cls(horizon=1, taps=4, **params)
    pred = p.predict_trace(y)
    w = p.w_[0, 0]
    tol = 0.1 if cls is NLMSPredictor else 0.05
    np.testing.assert_allclose(w, [a1, a2, 0.0, 0.0], atol=tol)
    # the one-step error approaches the innovation noise (std 0.1)
    err = y[1:] - pred[:-1]
    assert np.sqrt(np.mean(err[-3000:] ** 2)) < 0.11


# ------------------------------------------------------------------------------ Kalman
@pytest.mark.parametrize("model", ["cv", "ca", "harmonic"])
def test_kalman_state_matches_filterpy_reference(model: str) -> None:
    y = breathing(300)
    p = KalmanPredictor(horizon=3, sample_rate_hz=10.0, model=model)
    pred = p.predict_trace(y)
    ref = p.build_filter()
    for axis in range(3):
        kf: KalmanFilter = p.build_filter()
        kf.x = np.zeros((kf.dim_x, 1))
        kf.x[0, 0] = y[0, axis]
        Fh = np.linalg.matrix_power(kf.F, 3)
        out = []
        for v in y[:, axis]:
            kf.predict()
            kf.update(np.array([v]))
            out.append(float((kf.H @ Fh @ kf.x).item()))
        np.testing.assert_allclose(pred[:, axis], out, atol=1e-9)
    assert p.gain_frozen_  # the steady state was reached and the gain frozen
    assert ref.dim_x == (2 if model == "cv" else 3)


def test_kalman_cv_tracks_a_ramp_and_harmonic_a_sinusoid() -> None:
    t = np.arange(600) / 10.0
    ramp = (3.0 * t)[:, None]
    pred = KalmanPredictor(horizon=5, sample_rate_hz=10.0, model="cv").predict_trace(ramp)
    np.testing.assert_allclose(pred[300:-5], ramp[305:], atol=1e-3)
    sine = (5.0 + 4.0 * np.sin(2 * np.pi * 0.25 * t))[:, None]
    kh = KalmanPredictor(horizon=5, sample_rate_hz=10.0, model="harmonic", q=0.01)
    pred = kh.predict_trace(sine)
    assert np.max(np.abs(pred[400:-5] - sine[405:])) < 0.05


# ------------------------------------------------------------------------------ fast lane
def test_fast_lane_between_its_worst_and_best_lane() -> None:
    y = breathing(900, seed=4)
    h, start = 4, 200
    p = FastLanePredictor(horizon=h, sample_rate_hz=10.0)
    out, lanes = [], []
    for v in y:
        out.append(p.update(v))
        lanes.append(p.lane_predictions_[0].copy())  # (d, lanes)
    fl = np.array(out)
    lane_pred = np.array(lanes)  # (T, d, L)

    def rms(pred: np.ndarray) -> float:
        e = np.linalg.norm(pred[start:-h] - y[start + h :], axis=-1)
        return float(np.sqrt(np.mean(e**2)))

    lane_rms = np.array([rms(lane_pred[:, :, i]) for i in range(lane_pred.shape[-1])])
    assert rms(fl) <= lane_rms.max()
    assert rms(fl) <= 1.25 * lane_rms.min()
    # lanes are the standalone predictors (batched filter == separate objects)
    params = p.lane_params()
    for i in (0, 5, len(params) - 1):
        spec = dict(params[i])
        name = spec.pop("predictor")
        single = make_predictor(name, h, 10.0, **spec).predict_trace(y)
        np.testing.assert_allclose(lane_pred[:, :, i], single, atol=1e-9)


def test_fast_lane_selects_per_stream() -> None:
    y = breathing(300)
    p = FastLanePredictor(horizon=2, sample_rate_hz=10.0)
    p.predict_streams(np.stack([y, np.zeros_like(y)]))
    assert len(p.current_lane) == 2
    assert p.current_lane[1] == {"predictor": "none"}  # a constant stream: none is never beaten


# ------------------------------------------------------------------------------ equal paths
@pytest.mark.parametrize("name", list(ALL_PREDICTORS))
def test_per_sample_trace_and_streams_paths_agree(name: str) -> None:
    n = 160 if name == "svr" else 400
    a, b = breathing(n, seed=1), breathing(n, seed=2) * 0.5 + 3.0
    params = {"window_s": 8.0, "retrain_every": 15} if name == "svr" else {}
    p = make_predictor(name, 3, 10.0, **params)
    per_sample = np.array([p.update(v) for v in a])
    trace = make_predictor(name, 3, 10.0, **params).predict_trace(a)
    streams = make_predictor(name, 3, 10.0, **params).predict_streams(np.stack([a, b]))
    single_b = make_predictor(name, 3, 10.0, **params).predict_trace(b)
    np.testing.assert_allclose(per_sample, trace, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(streams[0], trace, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(streams[1], single_b, rtol=1e-12, atol=1e-9)
    # predict_trace leaves the online state at the end of the trace: update() continues it
    q = make_predictor(name, 3, 10.0, **params)
    q.predict_trace(a[:-1])
    np.testing.assert_allclose(q.update(a[-1]), trace[-1], rtol=1e-12, atol=1e-9)


def test_none_holds_the_newest_sample() -> None:
    y = breathing(50)
    np.testing.assert_array_equal(make_predictor("none", 7).predict_trace(y), y)


# ------------------------------------------------------------------------------ API
def test_make_predictor_rejects_bad_input() -> None:
    with pytest.raises(InvalidArgumentError, match="unknown predictor"):
        make_predictor("nope", 2)
    with pytest.raises(InvalidArgumentError, match="unknown hyperparameter"):
        make_predictor("nlms", 2, taps_count=3)
    with pytest.raises(InvalidArgumentError, match="horizon"):
        make_predictor("none", 0)
    with pytest.raises(InvalidArgumentError, match="mu"):
        make_predictor("mulin", 2, mu=0.0)
    with pytest.raises(InvalidArgumentError, match="order"):
        make_predictor("mulin", 2, order=4)
    with pytest.raises(InvalidArgumentError, match="model"):
        make_predictor("kalman", 2, model="ukf")
    p = make_predictor("nlms", 2)
    p.update([1.0, 2.0, 3.0])
    with pytest.raises(InvalidArgumentError, match="axes"):
        p.update([1.0, 2.0])
    with pytest.raises(InvalidArgumentError, match="NaN"):
        p.update([1.0, np.nan, 3.0])


def test_trace_input_errors_name_the_layout_the_fix_and_the_first_gap() -> None:
    # bugs caught: a 1-D trace rejected without saying how to pass one axis; a NaN reported
    # without where it is (a user's recording with a gap), or at a wrong index
    p = make_predictor("nlms", 2)
    with pytest.raises(
        InvalidArgumentError,
        match=r"^Y: expected a 2-D array \(samples, axes\), got shape \(4,\); one series "
        r"needs a last dimension of length 1: x\[\.\.\., None\]$",
    ):
        p.predict_trace([1.0, 2.0, 3.0, 4.0])
    np.testing.assert_array_equal(  # the fix the message gives works
        p.predict_trace(np.array([1.0, 2.0, 3.0, 4.0])[..., None]).shape, (4, 1)
    )
    with pytest.raises(
        InvalidArgumentError,
        match=r"^Y: expected a 2-D array \(samples, axes\), "
        r"got shape \(2, 2, 2\)$",
    ):  # no 1-D hint for too many dimensions
        p.predict_trace(np.zeros((2, 2, 2)))
    with pytest.raises(InvalidArgumentError, match=r"expected a 3-D array \(streams, samples, "):
        p.predict_streams(np.zeros((5, 2)))
    with pytest.raises(
        InvalidArgumentError, match=r"expected a 1-D array \(axes,\), got shape \(\)"
    ):
        make_predictor("nlms", 2).update(1.0)
    y = np.ones((6, 2))
    y[3, 1] = np.nan
    y[5, 0] = np.inf
    with pytest.raises(
        InvalidArgumentError, match=r"2 of 12 values; the first at index \(3, 1\): nan\)"
    ):
        p.predict_trace(y)


def test_params_and_reset_follow_the_sklearn_idiom() -> None:
    p = make_predictor("nlms", 4, 10.0, mu=0.2, taps=5)
    assert p.get_params() == {
        "horizon": 4,
        "sample_rate_hz": 10.0,
        "mu": 0.2,
        "taps": 5,
        "eps": p.eps,
    }
    p.set_params(mu=0.05)
    assert p.mu == 0.05
    p.update([1.0])
    assert p.is_started and hasattr(p, "w_")
    p.reset()
    assert not p.is_started and not hasattr(p, "w_")
    learned = [k for k in vars(make_predictor("fast-lane", 2).reset()) if k.endswith("_")]
    assert learned == []


@pytest.mark.parametrize("name", ["nlms", "ridge", "kalman"])
def test_set_params_on_a_started_predictor_is_refused_until_reset(name: str) -> None:
    # a started predictor's rings and filters are sized for the old horizon: carrying on after
    # set_params(horizon=...) predicted with a mix of both (silently)
    p = make_predictor(name, 2, 10.0)
    p.set_params(horizon=3)  # not started: fine
    for y in np.linspace(0.0, 1.0, 30):
        p.update([y])
    p.set_params(horizon=3)  # the value it has: fine
    with pytest.raises(InvalidArgumentError, match=r"seen 30 samples with horizon=3.*reset\(\)"):
        p.set_params(horizon=5)
    assert p.horizon == 3 and p.n_seen_ == 30  # nothing changed
    p.reset().set_params(horizon=5)
    fresh = make_predictor(name, 5, 10.0)
    Y = np.sin(np.linspace(0.0, 6.0, 40))[:, None]
    np.testing.assert_array_equal(p.predict_trace(Y), fresh.predict_trace(Y))


def test_cross_axis_rls_uses_the_other_axes() -> None:
    # axis 1 repeats axis 0 three samples later: a 2-step prediction of axis 1 is in axis 0
    rng = np.random.default_rng(5)
    x = np.cumsum(rng.standard_normal(3000) * 0.2)
    y = np.column_stack([x, np.r_[np.zeros(3), x[:-3]]])
    errs = {}
    for cross in (False, True):
        pred = RLSPredictor(horizon=2, taps=6, cross_axis=cross).predict_trace(y)
        errs[cross] = float(np.sqrt(np.mean((pred[1000:-2, 1] - y[1002:, 1]) ** 2)))
    assert errs[True] < 0.05 * errs[False]


# ------------------------------------------------------------------ misuse: shared checks
@pytest.mark.parametrize("name", [n for n in ALL_PREDICTORS if n != "gru"])
def test_a_signal_without_axes_is_refused(name: str) -> None:
    with pytest.raises(InvalidArgumentError, match=r"Y: has 0 axes \(shape \(10, 0\)\)"):
        make_predictor(name, 2, 10.0).predict_trace(np.zeros((10, 0)))
    with pytest.raises(InvalidArgumentError, match=r"Y: has 0 axes"):
        make_predictor(name, 2, 10.0).predict_streams(np.zeros((2, 10, 0)))
    with pytest.raises(InvalidArgumentError, match=r"y: has 0 axes"):
        make_predictor(name, 2, 10.0).update(np.zeros(0))


@pytest.mark.parametrize("rate", ["10", None, True, [10.0]])
def test_a_sample_rate_that_is_not_a_number_is_refused(rate: object) -> None:
    with pytest.raises(InvalidArgumentError, match=r"sample_rate_hz: expected a number, got"):
        make_predictor("nlms", 4, rate)  # type: ignore[arg-type]
    p = NLMSPredictor(horizon=4, sample_rate_hz=rate)  # type: ignore[arg-type]
    with pytest.raises(InvalidArgumentError, match=r"sample_rate_hz: expected a number"):
        p.update([1.0])


def test_update_after_predict_streams_names_the_streams_and_the_fix() -> None:
    p = make_predictor("nlms", 2, 10.0)
    p.predict_streams(np.zeros((2, 10, 3)))
    with pytest.raises(InvalidArgumentError) as err:
        p.update(np.zeros(3))
    msg = str(err.value)
    assert "state of 2 streams" in msg and "predict_streams" in msg
    assert "reset()" in msg and "new predictor" in msg
    p.reset()
    assert p.update(np.zeros(3)).shape == (3,)
    # one stream left by predict_streams continues (the documented path)
    p.predict_streams(np.zeros((1, 10, 3)))
    assert p.update(np.zeros(3)).shape == (3,)


@pytest.mark.parametrize(
    ("name", "params", "needle"),
    [
        # a string flag was taken as True ("no" ran with the axes crossed)
        ("rls", {"cross_axis": "no"}, "cross_axis: expected True or False, got 'no'"),
        ("svr", {"cross_axis": 0}, "cross_axis: expected True or False, got 0"),
        ("lms", {"normalized": "false"}, "normalized: expected True or False, got 'false'"),
        # True was taken as the number 1 (gru blended with a 1 s memory)
        ("gru", {"blend_memory_s": True}, "blend_memory_s: expected a number, got True"),
        ("nlms", {"eps": np.True_}, "eps: expected a number, got"),
        # both ends of a half-open interval read the same: a value above it said "[0.0, 1.0]"
        ("ridge", {"forgetting": 1.5}, r"forgetting: must be in \(0.0, 1.0\], got 1.5"),
        ("ridge", {"forgetting": 0}, r"forgetting: must be in \(0.0, 1.0\], got 0"),
    ],
)
def test_hyperparameters_of_the_wrong_kind_are_refused(
    name: str, params: dict[str, object], needle: str
) -> None:
    with pytest.raises(InvalidArgumentError, match=needle):
        make_predictor(name, 2, 10.0, **params)
