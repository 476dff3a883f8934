"""The ``gru`` predictor: its network, its online adaptation, its weights and their pre-training."""

from __future__ import annotations

import json
from dataclasses import asdict, replace
from importlib import resources
from pathlib import Path

import numpy as np
import pytest
import torch
from test_predictors import ar2_increments  # increments d[n] = a1 d[n-1] + a2 d[n-2] + w[n]

from medrob_gym.errors import DataError, InvalidArgumentError
from medrob_gym.predictors import make_predictor
from medrob_gym.predictors.gru import (
    SHIPPED_WEIGHTS,
    GRUPredictor,
    GRUWeights,
    causal_features,
    load_weights,
)
from medrob_gym.predictors.gru_pretrain import (
    CONFIGS,
    VALIDATION_FOLDS,
    PretrainConfig,
    _sequences,
    cross_validate,
    format_validation,
    main,
    pretrain,
    train_recordings,
    training_signals,
)
from medrob_gym.predictors.metrics import score_prediction
from medrob_gym.predictors.protocol import (
    DEFAULT_WARMUP_S,
    check_trace,
    evaluate,
    horizon_samples,
    uniform,
)
from medrob_gym.signals import load_dataset, resample, synthetic_trace
from medrob_gym.signals.splits import EXTMARKER_SESSIONS, split_traces

MARKERS = ("LAC", "LAR", "UAR")
TINY = PretrainConfig(
    max_horizon=3,
    hidden=4,
    n_synthetic=2,
    synthetic_s=30.0,
    sessions=("201205111055",),
    window_s=8.0,
    burn_in_s=1.0,
    batch=4,
    steps=3,
)


# ------------------------------------------------------------------------------ the network
def test_numpy_cell_equals_torch_gru() -> None:
    # catches a swapped gate order (r, z, n), (1 - z) and z exchanged, r applied outside W_hn h
    torch.manual_seed(3)
    gru = torch.nn.GRU(2, 8, batch_first=True).double()
    x = torch.randn(5, 40, 2, dtype=torch.float64)
    ref, _ = gru(x)
    p = {k: v.detach().numpy() for k, v in gru.named_parameters()}
    net = GRUWeights(
        W_ih=p["weight_ih_l0"],
        W_hh=p["weight_hh_l0"],
        b_ih=p["bias_ih_l0"],
        b_hh=p["bias_hh_l0"],
        W_out=np.zeros((2, 8)),
        b_out=np.zeros(2),
        sample_rate_hz=10.0,
        scale_tau_s=30.0,
        mean_tau_s=10.0,
    )
    h = np.zeros((5, 8))
    xs = x.numpy()
    for t in range(40):
        h = net.step(xs[:, t], h)
        np.testing.assert_allclose(h, ref[:, t].detach().numpy(), rtol=0, atol=1e-12)


def test_inputs_are_scale_and_offset_free() -> None:
    # catches a normalisation by the wrong running value (e.g. the position's RMS for the
    # increments) or an offset that leaks through: the inputs of a·y + c equal those of y
    Y = synthetic_trace(60.0, 10.0, axes=3, seed=2, noise_mm=0.1).position_mm
    X, S = causal_features(Y, 10.0, 30.0, 10.0)
    X2, S2 = causal_features(7.5 * Y + 300.0, 10.0, 30.0, 10.0)
    np.testing.assert_allclose(X2, X, atol=1e-8)
    np.testing.assert_allclose(S2[1:], 7.5 * S[1:], rtol=1e-10)  # S[0]: the floor (no increment)
    # the first increment is 0 (the signal "held" its first value), so is the first deviation
    np.testing.assert_array_equal(X[0], 0.0)
    # a 1 m tracking glitch is clipped to 10 (in RMS units), not fed to the network as is
    jump = Y.copy()
    jump[300:] += 1000.0
    Xj, _ = causal_features(jump, 10.0, 30.0, 10.0)
    assert Xj[300, 0, 0] == 10.0 and np.abs(Xj).max() == 10.0


# ------------------------------------------------------------------------------ adaptation
def test_beats_none_on_a_known_ar2_process_after_adaptation() -> None:
    # increments AR(2): the best one-step predictor's error is the innovation (std 0.1), the
    # increments' std is 0.192 (γ0 = σ²(1 - a2) / ((1 + a2)((1 - a2)² - a1²))), so the best
    # relative RMS at h = 1 is 0.52. The pre-trained network alone has never seen such a
    # signal (it scores 0.78, far from the optimum); the online ridge must learn the rest. A
    # pair misaligned by a sample, a flipped residual sign or a target scaled by the wrong RMS
    # leaves it at or above the network alone.
    a1, a2 = 1.2, -0.5
    y = ar2_increments(4000, a1, a2)
    best = 0.1 / np.sqrt(0.01 * (1 - a2) / ((1 + a2) * ((1 - a2) ** 2 - a1**2)))
    assert best == pytest.approx(0.52, abs=0.01)
    start = 2000

    def rel(**params: object) -> float:
        pred = make_predictor("gru", 1, 10.0, **params).predict_trace(y)
        return score_prediction(y, pred, 1, start).relative_rms

    # stages 1-3 (no blend with ridge)
    frozen = rel(alphas=(1e12,), blend_memory_s=None)  # ~ the network alone (measured 0.78)
    default = rel(blend_memory_s=None)  # regularised towards the network: measured 0.58
    weak = rel(alphas=(0.01,), blend_memory_s=None)  # nearly unregularised: the optimum (0.53)
    assert frozen > best + 0.2
    assert default < min(0.65, frozen - 0.15)
    assert weak < best + 0.03
    # the blend (stage 4, the default at 10 Hz) leans on ridge, which fits this linear process:
    # even the frozen network ends near the optimum (measured 0.527), and the default no worse
    # than its own stages 1-3 (measured 0.530)
    assert rel(alphas=(1e12,)) < best + 0.015
    assert rel() < min(default, best + 0.015)


def _blend_reference(
    Y: np.ndarray, net: np.ndarray, lin: np.ndarray, h: int, memory_s: float, fs: float
) -> tuple[np.ndarray, np.ndarray]:
    """Stage 4 written out sample by sample: ``lin + β (net - lin)``, ``β`` the clipped
    least-squares fit of lin's errors on ``net - lin`` over the pairs whose target arrived."""
    lam = np.exp(-1.0 / (memory_s * fs))
    num = den = 0.0
    out, betas = np.empty_like(Y), np.empty(len(Y))
    for n in range(len(Y)):
        if n >= h:  # the prediction made at n - h is of Y[n]
            diff = net[n - h] - lin[n - h]
            num = lam * num + float(diff @ (Y[n] - lin[n - h]))
            den = lam * den + float(diff @ diff)
        betas[n] = min(max(num / den, 0.0), 1.0) if den > 1e-12 else 1.0
        out[n] = lin[n] + betas[n] * (net[n] - lin[n])
    return out, betas


@pytest.mark.parametrize("h", [1, 4, 10])
def test_blend_is_ridge_plus_the_fitted_share_of_the_network(h: int) -> None:
    # the default at 10 Hz: stages 1-3 and ridge side by side, mixed by the β fitted on the
    # targets that have arrived; a pair shifted by a sample, β fitted on the wrong error or a
    # forgetting per step of the wrong time constant changes the predictions
    Y = synthetic_trace(90.0, 10.0, axes=3, seed=7, noise_mm=0.2).position_mm
    net = make_predictor("gru", h, 10.0, blend_memory_s=None).predict_trace(Y)
    lin = make_predictor("ridge", h, 10.0).predict_trace(Y)
    p = make_predictor("gru", h, 10.0)
    got = p.predict_trace(Y)
    want, betas = _blend_reference(Y, net, lin, h, 100.0, 10.0)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)
    assert p.beta_ == pytest.approx([betas[-1]], abs=1e-12)
    assert 0.05 < betas[-1] < 0.95  # a real mixture here, not one of the two
    short, _ = _blend_reference(Y, net, lin, h, 30.0, 10.0)
    np.testing.assert_allclose(
        make_predictor("gru", h, 10.0, blend_memory_s=30.0).predict_trace(Y), short, atol=1e-9
    )
    assert np.abs(short - want).max() > 1e-3  # the time constant matters


def test_blend_leans_on_ridge_when_the_network_is_wrong(tmp_path: Path) -> None:
    # a network whose head points the wrong way: β must go to 0 (the output becomes ridge's),
    # where a sign error in the fit would push it to 1 (the wrong network)
    good = load_weights(
        resources.files("medrob_gym.predictors").joinpath("weights", "gru-10hz.npz")
    )
    path = replace(good, W_out=-3.0 * good.W_out, b_out=-3.0 * good.b_out).save(tmp_path / "w.npz")
    Y = synthetic_trace(120.0, 10.0, axes=3, seed=2, noise_mm=0.1).position_mm
    p = make_predictor("gru", 4, 10.0, weights=str(path), alphas=(1e12,))
    out = p.predict_trace(Y)
    lin = make_predictor("ridge", 4, 10.0).predict_trace(Y)
    assert p.beta_[0] < 0.02
    assert np.abs(out[-300:] - lin[-300:]).max() < 0.05 * np.abs(np.diff(Y, axis=0)).max()


def test_blend_memory_auto_blends_at_10_hz_only() -> None:
    Y = synthetic_trace(40.0, 26.0, axes=3, seed=3, noise_mm=0.1).position_mm
    assert make_predictor("gru", 3, 10.0).blend_memory() == 100.0
    p26 = make_predictor("gru", 3, 26.0)
    assert p26.blend_memory() is None  # not validated at 26 Hz: the network and stage 3 alone
    np.testing.assert_array_equal(
        p26.predict_trace(Y), make_predictor("gru", 3, 26.0, blend_memory_s=None).predict_trace(Y)
    )
    assert not hasattr(p26, "linear_")
    blended = make_predictor("gru", 3, 26.0, blend_memory_s=100.0).predict_trace(Y)
    assert np.abs(blended - p26.predict_trace(Y)).max() > 1e-3
    for bad, match in [("always", "a time in s, None or 'auto'"), (0.0, "> 0"), (-5, "> 0")]:
        with pytest.raises(InvalidArgumentError, match=rf"^blend_memory_s: .*{match}"):
            make_predictor("gru", 3, 10.0, blend_memory_s=bad)


def test_same_input_gives_identical_output() -> None:
    # no hidden randomness and no state surviving reset() (e.g. shared weight arrays changed
    # in place by a run)
    Y = synthetic_trace(40.0, 10.0, axes=3, seed=4, noise_mm=0.1).position_mm
    p = make_predictor("gru", 4, 10.0)
    a = p.predict_trace(Y)
    b = make_predictor("gru", 4, 10.0).predict_trace(Y)
    p.reset()
    c = np.array([p.update(y) for y in Y])
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, c)
    assert not p.network().W_hh.flags.writeable


# ------------------------------------------------------------------------------ weights
@pytest.mark.parametrize("rate", sorted(SHIPPED_WEIGHTS))
def test_shipped_weights_load_from_package_data(rate: float) -> None:
    ref = resources.files("medrob_gym.predictors").joinpath("weights", SHIPPED_WEIGHTS[rate])
    assert ref.is_file()
    net = load_weights(ref)
    assert net.sample_rate_hz == rate
    assert net.max_horizon >= round(rate)  # 1 s: the longest horizon medrob predict uses
    # made by the documented config, on the train split
    cfg = json_like(asdict(CONFIGS[rate]))
    assert net.meta["config"] == cfg
    assert net.meta["data"]["split"] == "train"
    # the predictor built for the rate uses exactly this file
    used = GRUPredictor(horizon=1, sample_rate_hz=rate).network()
    np.testing.assert_array_equal(used.W_hh, net.W_hh)


def json_like(d: dict[str, object]) -> dict[str, object]:
    return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}


def test_horizons_and_rates_without_weights_are_refused() -> None:
    make_predictor("gru", 10, 10.0)  # 1000 ms at ExtMarker's rate
    make_predictor("gru", 3, 26.0)  # Tracking-v0: 115 ms at 26 Hz
    make_predictor("gru", 3, 10.1)  # within 2 % of 10 Hz
    with pytest.raises(InvalidArgumentError, match=r"^horizon: .* up to 10 samples"):
        make_predictor("gru", 11, 10.0)
    with pytest.raises(InvalidArgumentError, match=r"^sample_rate_hz: .*10 Hz, 26 Hz.*30"):
        make_predictor("gru", 3, 30.0)
    with pytest.raises(InvalidArgumentError, match="alphas"):
        make_predictor("gru", 3, 10.0, alphas=(0.0,))


def test_weights_file_round_trip_and_bad_files(tmp_path: Path) -> None:
    net = load_weights(resources.files("medrob_gym.predictors").joinpath("weights", "gru-10hz.npz"))
    path = net.save(tmp_path / "w.npz")
    again = load_weights(str(path))
    np.testing.assert_array_equal(again.W_out, net.W_out)
    assert again.meta == net.meta
    Y = synthetic_trace(30.0, 10.0, seed=1).position_mm
    np.testing.assert_array_equal(
        make_predictor("gru", 2, 10.0, weights=str(path)).predict_trace(Y),
        make_predictor("gru", 2, 10.0).predict_trace(Y),
    )
    # a file re-written at the same path is read again (not served from the cache)
    replace(net, W_out=2.0 * net.W_out).save(path)
    np.testing.assert_array_equal(load_weights(str(path)).W_out, 2.0 * net.W_out)
    with pytest.raises(InvalidArgumentError, match="trained at 10 Hz"):
        make_predictor("gru", 2, 26.0, weights=str(path))
    (tmp_path / "bad.npz").write_bytes(b"not a zip file")
    # NumPy's own text suggested loading the junk with allow_pickle=True
    with pytest.raises(
        DataError, match=r"not a gru weights file \(not a NumPy .npz archive\)"
    ) as e:
        make_predictor("gru", 2, 10.0, weights=str(tmp_path / "bad.npz"))
    assert "pickle" not in str(e.value) and "gru_pretrain --out FILE" in str(e.value)
    with pytest.raises(DataError, match="no such"):
        make_predictor("gru", 2, 10.0, weights=str(tmp_path / "missing.npz"))


# ------------------------------------------------------------------------------ pre-training
def test_pretraining_is_deterministic_and_seeded() -> None:
    a, b = pretrain(TINY), pretrain(TINY)
    for name in ("W_ih", "W_hh", "b_ih", "b_hh", "W_out", "b_out"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    c = pretrain(replace(TINY, seed=1))
    assert not np.array_equal(a.W_hh, c.W_hh)  # the seed is used
    assert a.max_horizon == 3 and a.hidden == 4
    # session 201205111055: three markers, each at 3 time warps and with both signs
    assert a.meta["data"]["recordings"] == [f"201205111055-{m}-1-N-117-6" for m in MARKERS]
    assert a.meta["data"]["recording_signals"] == 3 * 3 * 2


def test_signal_loss_weighting_is_the_squared_error_in_mm() -> None:
    # one breathing waveform on three axes scaled 10 : 1 : 0.1 (mm): the running RMS s scales
    # with the amplitude, so "signal" weights the axes 100 : 1 : 0.01 and "axis" alike
    base = np.asarray(synthetic_trace(60.0, 10.0, seed=3).position_mm)[:, :1]
    Y = base * np.array([10.0, 1.0, 0.1])
    axis = _sequences([Y], replace(TINY, loss_weighting="axis"))
    signal = _sequences([Y], replace(TINY, loss_weighting="signal"))
    assert len(axis) == len(signal) == 3  # one sequence per axis
    for (x_a, t_a, w_a), (x_s, t_s, _) in zip(axis, signal, strict=True):
        np.testing.assert_array_equal(x_a, x_s)  # inputs and targets do not change
        np.testing.assert_array_equal(t_a, t_s)
        np.testing.assert_array_equal(w_a, 1.0)
    # (T, 3); sample 0 has no increment yet (s at its floor on every axis: weight ~0)
    w = np.stack([w for _, _, w in signal], axis=1).astype(np.float64)
    assert w[0].max() < 1e-12
    # normalised per signal: the mean over samples of the axes' sum is the number of axes
    np.testing.assert_allclose(w.sum(axis=1).mean(), 3.0, rtol=1e-5)
    w = w[1:]
    np.testing.assert_allclose(w[:, 1] / w[:, 0], 0.01, rtol=1e-5)
    np.testing.assert_allclose(w[:, 2] / w[:, 1], 0.01, rtol=1e-5)
    # the same signal 1000x larger: the same weights (scale-free, like the relative RMS)
    big = _sequences([1e3 * Y], replace(TINY, loss_weighting="signal"))
    np.testing.assert_allclose(np.stack([w for _, _, w in big], axis=1)[1:], w, rtol=1e-4)
    # and the loss uses them: other weights than the "axis" run's, from the same seed
    a, b = pretrain(TINY), pretrain(replace(TINY, loss_weighting="signal"))
    assert not np.array_equal(a.W_out, b.W_out)
    with pytest.raises(InvalidArgumentError, match=r"^loss_weighting: 'axis' or 'signal'"):
        PretrainConfig(loss_weighting="mm")


def test_pretraining_uses_the_train_split_only() -> None:
    # all four train sessions (12 recordings), never a test session
    cfg = replace(CONFIGS[10.0], n_synthetic=0, real_fraction=1.0)
    names = {tr.name for tr in train_recordings(cfg)}
    test_names = {tr.name for tr in split_traces(load_dataset("extmarker"), "test")}
    assert len(names) == 12 and not names & test_names
    real, synthetic = training_signals(cfg)
    per_recording = len(cfg.time_warps) * (2 if cfg.flip_recordings else 1)
    assert len(real) == 12 * per_recording and synthetic == []
    with pytest.raises(InvalidArgumentError, match=r"^sessions: 201205101522 not train"):
        PretrainConfig(sessions=("201205101522",))


def test_pretrain_command_reports_bad_arguments(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--rate-hz", "10", "26", "--out", "one.npz"]) == 2
    assert "--out: a .npz file needs exactly one --rate-hz" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("out", "needle"),
    [
        ("a.csv/x.npz", "--out (10 Hz): cannot write {tmp}/a.csv/x.npz: {tmp}/a.csv is a file"),
        ("taken.npz", "--out (10 Hz): {tmp}/taken.npz is a folder; give a file name"),
        ("weights", "--out (26 Hz): {tmp}/weights/gru-26hz.npz is a folder"),
    ],
)
def test_pretrain_checks_its_output_before_training(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    out: str,
    needle: str,
) -> None:
    # the error used to come after the ~3 min of training, as a FileExistsError traceback
    import medrob_gym.predictors.gru_pretrain as gp

    (tmp_path / "a.csv").write_text("x")
    (tmp_path / "taken.npz").mkdir()
    (tmp_path / "weights" / "gru-26hz.npz").mkdir(parents=True)
    monkeypatch.setattr(gp, "pretrain", lambda *a, **k: pytest.fail("trained before the check"))
    rates = ["10"] if out.endswith(".npz") else ["10", "26"]
    assert main(["--rate-hz", *rates, "--out", str(tmp_path / out), "--steps", "1"]) == 2
    assert needle.format(tmp=tmp_path) in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.parametrize("rate", sorted(SHIPPED_WEIGHTS))
def test_shipped_weights_are_reproduced_by_their_config(rate: float, tmp_path: Path) -> None:
    """Catches a config or pre-training change that was not followed by new weights files.

    Bit-identical only with the same torch build on the same kind of CPU: another CPU's kernels
    round differently (AVX-512 or AVX2 in torch, MKL, NumPy) and a thousand Adam steps carry
    that. Measured 24 Dec 2026 on an AMD EPYC with AVX-512 (the files were made on another
    machine): ``|ΔW|`` up to 9e-6 at 10 Hz and 7e-3 at 26 Hz, the final loss within 7e-5
    relative, the test recordings' mean relative RMS within 4e-5. Another seed, config default
    or data order moves the weights by O(0.1) or more.
    """
    source = resources.files("medrob_gym.predictors").joinpath("weights", SHIPPED_WEIGHTS[rate])
    shipped = load_weights(source)
    again = pretrain(CONFIGS[rate])
    assert json.loads(json.dumps(again.meta["config"])) == shipped.meta["config"]
    assert again.meta["final_loss"] == pytest.approx(shipped.meta["final_loss"], rel=5e-4)
    np.testing.assert_allclose(again.W_hh, shipped.W_hh, atol=0.05)
    np.testing.assert_allclose(again.W_out, shipped.W_out, atol=0.05)
    # the same predictor: its score on a train recording at the longest horizon
    trace = train_recordings(CONFIGS[rate])[0]
    u = uniform(trace) if abs(trace.sample_rate_hz - rate) < 1e-6 else resample(trace, rate)
    Y, h = np.asarray(u.position_mm), CONFIGS[rate].max_horizon
    start = round(DEFAULT_WARMUP_S * rate)
    path = again.save(tmp_path / "again.npz")
    scores = [
        score_prediction(Y, GRUPredictor(h, rate, weights=str(w)).predict_trace(Y), h, start)
        for w in (source, path)
    ]
    assert scores[1].relative_rms == pytest.approx(scores[0].relative_rms, rel=1e-3)


# ------------------------------------------------------------------------------ validation
CV = replace(TINY, max_horizon=10, sessions=("201205111055", "201205101541"))


def test_cross_validation_holds_the_session_out_and_scores_it_as_medrob_predict(
    tmp_path: Path,
) -> None:
    held = "201205101541"
    rows = cross_validate(CV, (held,), (400.0,), 20.0)
    assert len(rows) == 1
    row = rows[0]
    traces = [tr for tr in split_traces(load_dataset("extmarker"), "train") if held in tr.name]
    assert row["held_out"] == held and row["recordings"] == [tr.name for tr in traces]
    # ridge: exactly medrob predict's protocol (warm-up, horizon rounding, relative RMS)
    ridge = evaluate(traces, ["ridge"], [400.0], 20.0)
    assert row["ridge"] == pytest.approx(np.mean([r.relative_rms for r in ridge]), rel=1e-12)
    # gru: a network pre-trained on the other session only (the held-out one never seen)
    path = pretrain(replace(CV, sessions=("201205111055",))).save(tmp_path / "w.npz")
    direct = []
    for tr in traces:
        u = uniform(tr)
        Y = np.asarray(u.position_mm)
        h = horizon_samples(400.0, u.sample_rate_hz)
        pred = GRUPredictor(h, u.sample_rate_hz, weights=str(path)).predict_trace(Y)
        direct.append(score_prediction(Y, pred, h, check_trace(u, 20.0, h)).relative_rms)
    assert row["gru"] == pytest.approx(np.mean(direct), rel=1e-12)
    assert row["ratio"] == pytest.approx(row["gru"] / row["ridge"], rel=1e-12)
    table = format_validation(rows)
    assert f"| {held} | 400 | {row['gru']:.4f} | {row['ridge']:.4f} |" in table
    assert f"| mean of 1 | 400 | | | **{row['ratio']:.4f}** |" in table


def test_cross_validation_holds_out_every_train_session_by_default() -> None:
    # the default folds once were two of the four train sessions, the two where gru does best
    assert VALIDATION_FOLDS == EXTMARKER_SESSIONS["train"] and len(VALIDATION_FOLDS) == 4


def test_cross_validation_in_parallel_gives_the_same_rows() -> None:
    # folds in worker processes: the same networks and scores as one after the other, in the
    # order of the folds (not of their completion); catches a worker that trains with another
    # seed or thread count, or rows put together in completion order
    folds = ("201205101541", "201205111055")
    serial = cross_validate(CV, folds, (400.0,), 20.0)
    parallel = cross_validate(CV, folds, (400.0,), 20.0, jobs=2)
    assert [r["held_out"] for r in parallel] == list(folds)
    assert parallel == serial
    with pytest.raises(InvalidArgumentError, match=r"^jobs"):
        cross_validate(CV, folds, jobs=0)


def test_validate_command_resumes_a_stopped_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import medrob_gym.predictors.gru_pretrain as gp

    monkeypatch.setattr(gp, "config_for", lambda rate: CV)
    folds = ["201205101541", "201205111055"]
    full = tmp_path / "full.json"
    assert main(["--validate", "--folds", *folds, "--json", str(full), "--no-progress"]) == 0
    saved = json.loads(full.read_text())
    assert saved["complete"] is True and len(saved["rows"]) == 2 * 3
    # a run stopped after its first fold: the file holds that fold's rows, marked incomplete
    part = tmp_path / "part.json"
    part.write_text(json.dumps({**saved, "rows": saved["rows"][:3], "complete": False}))
    trained: list[object] = []
    real = gp._validate_fold

    def counted(*a: object, **k: object) -> object:
        trained.append(a[2])
        return real(*a, **k)  # type: ignore[arg-type]

    monkeypatch.setattr(gp, "_validate_fold", counted)
    argv = ["--validate", "--folds", *folds, "--json", str(part), "--no-progress"]
    assert main([*argv, "--resume"]) == 0
    assert trained == ["201205111055"]  # only the missing fold ran
    assert "resuming" in capsys.readouterr().out
    assert json.loads(part.read_text()) == saved  # the same rows as the uninterrupted run
    # another config (here another seed) is not mixed into the file; the message names it
    part.write_text(json.dumps({**saved, "rows": saved["rows"][:3], "complete": False}))
    assert main([*argv, "--resume", "--seed", "3"]) == 2
    err = capsys.readouterr().err
    assert f"other settings (config.seed: {CV.seed} -> 3);" in err
    # other horizons (a file of another version's default horizons)
    part.write_text(json.dumps({**saved, "horizons_ms": [400.0], "complete": False}))
    assert main([*argv, "--resume"]) == 2
    assert "(horizons_ms: [400.0] -> [200.0, 400.0, 1000.0]);" in capsys.readouterr().err
    part.write_text('{"rows": 3}')
    assert main([*argv, "--resume"]) == 2
    assert "is not a validation JSON" in capsys.readouterr().err
    for bad, message in (
        (["--validate", "--resume"], "--resume: needs --json FILE"),
        (
            ["--validate", "--folds", *folds, "--json", str(tmp_path / "no.json"), "--resume"],
            "does not exist",
        ),
        (["--out", "w.npz", "--resume"], "--resume: only with --validate"),
    ):
        assert main(bad) == 2, bad
        assert message in capsys.readouterr().err


def test_cross_validation_refuses_what_it_cannot_hold_out() -> None:
    with pytest.raises(InvalidArgumentError, match=r"^folds: 201205101522 is not one of"):
        cross_validate(CV, ("201205101522",))  # a test session
    with pytest.raises(InvalidArgumentError, match=r"^folds: a session is listed twice"):
        cross_validate(CV, ("201205101541", "201205101541"))
    with pytest.raises(InvalidArgumentError, match=r"leaves nothing to train on"):
        cross_validate(replace(TINY, sessions=("201205111055",)), ("201205111055",))
    with pytest.raises(InvalidArgumentError, match=r"^config.sample_rate_hz: 26 Hz.*own 10 Hz"):
        cross_validate(replace(CV, sample_rate_hz=26.0), ("201205101541",))


def test_validate_command(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import medrob_gym.predictors.gru_pretrain as gp

    monkeypatch.setattr(gp, "config_for", lambda rate: CV)  # the tiny config, not 5 min/fold
    out = tmp_path / "cv.json"
    argv = ["--validate", "--rate-hz", "10", "--folds", "201205101541", "--json", str(out)]
    assert main([*argv, "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "| 201205101541 | 1000 |" in text and "| mean of 1 | 200 |" in text
    saved = json.loads(out.read_text())
    assert [r["horizon_ms"] for r in saved["rows"]] == [200.0, 400.0, 1000.0]
    assert saved["config"]["hidden"] == CV.hidden
    for bad, message in (
        (["--validate", "--rate-hz", "10", "26"], "--validate: needs exactly one --rate-hz"),
        (["--validate", "--out", "w.npz"], "--out: not with --validate"),
        (["--rate-hz", "10"], "--out: required"),
        (["--out", "w.npz", "--json", "x.json"], "--json: only with --validate"),
        (["--out", "w.npz", "--jobs", "2"], "--jobs: only with --validate"),
        (["--validate", "--jobs", "0"], "--jobs: "),
        (["--validate", "--folds", "201205101536"], "folds: 201205101536 is not one of"),
    ):
        assert main(bad) == 2, bad
        err = capsys.readouterr().err
        assert message in err and "step/s" not in err  # refused before the progress bar
