"""Closed-form tests of ``medrob_gym.predictors.protocol`` (the ``medrob predict`` protocol).

Written against the surviving mutants of ``make mutation MODULE=predictors.protocol``. The traces
are hand-made: a quadratic ``x[n] = c n²`` on which ``none`` (``ŷ[n] = y[n]``) has the error
``c ((n + h)² - n²) = c (2 n h + h²)`` at sample ``n``, so every metric over the scored samples
``n`` in ``[⌈warmup_s · f_s⌉, T - h)`` is known by hand.
"""

from __future__ import annotations

import json
import math
import types

import numpy as np
import pytest

from medrob_gym.errors import DataError, InvalidArgumentError
from medrob_gym.predictors import protocol
from medrob_gym.predictors.protocol import (
    EvalResult,
    check_trace,
    evaluate,
    horizon_samples,
    protocol_dict,
    uniform,
)
from medrob_gym.signals import Trace

C = 0.01  # mm per sample², the quadratic's coefficient
DIRECTION = np.array([0.6, 0.8, 0.0])  # unit vector: the 3-D error is the 1-D one


def quadratic(name: str, n: int, fs: float, source: str = "") -> Trace:
    k = np.arange(n, dtype=float)
    pos = C * k[:, None] ** 2 * DIRECTION[None, :]
    return Trace(name, k / fs, pos, fs, source)


def none_errors(n: int, h: int, start: int) -> np.ndarray:
    k = np.arange(start, n - h, dtype=float)
    return C * (2.0 * k * h + h * h)


class FakeClock:
    """``perf_counter`` that advances by exactly 1 s per call."""

    def __init__(self) -> None:
        self.now = 0.0

    def perf_counter(self) -> float:
        self.now += 1.0
        return self.now


class Count:
    def __init__(self) -> None:
        self.n = 0

    def update(self, k: int) -> None:
        self.n += k


# ---------------------------------------------------------------- horizon_samples


@pytest.mark.parametrize(
    ("ms", "fs", "h"),
    [
        (200.0, 10.0, 2),
        (250.0, 10.0, 3),  # 2.5 -> 3: half up (Python's round would give 2)
        (249.0, 10.0, 2),
        (251.0, 10.0, 3),
        (350.0, 10.0, 4),
        (1000.0, 10.0, 10),
        (1000.0, 26.0, 26),
        (400.0, 26.0, 10),  # 10.4
        (500.0, 25.0, 13),  # 12.5 -> 13
        (40.0, 10.0, 1),  # 0.4 -> 0 -> at least 1
        (10.0, 10.0, 1),
        (50.0, 10.0, 1),  # 0.5 -> 1
        (150.0, 10.0, 2),  # 1.5 -> 2
        (2.5, 1000.0, 3),
        (300.0, 10.0, 3),  # 0.3 * 10 is 2.9999999999999996 in floating point
    ],
)
def test_horizon_in_samples_is_rounded_half_up_and_at_least_one(
    ms: float, fs: float, h: int
) -> None:
    assert horizon_samples(ms, fs) == h
    assert type(horizon_samples(ms, fs)) is int


@pytest.mark.parametrize("ms", [0.0, -200.0, float("nan")])
def test_a_horizon_that_is_not_positive_is_refused_by_name(ms: float) -> None:
    with pytest.raises(InvalidArgumentError, match=r"^horizon_ms: must be finite and > 0"):
        horizon_samples(ms, 10.0)


# ---------------------------------------------------------------- check_trace


def test_the_first_scored_sample_is_the_warm_up_in_samples() -> None:
    tr = quadratic("q", 100, 10.0)
    assert check_trace(tr, 2.0, 1) == 20
    assert check_trace(tr, 0.0, 1) == 0
    assert check_trace(tr, 9.7, 1) == 97  # 2 predictions left: n = 97, 98 (targets 98, 99)
    assert check_trace(tr, 9.6, 2) == 96
    tr5 = quadratic("q5", 100, 5.0)
    assert check_trace(tr5, 2.0, 1) == 10  # per trace: its own rate


def test_a_trace_too_short_for_warm_up_and_horizon_is_one_line_naming_it() -> None:
    tr = quadratic("q", 100, 10.0)  # 9.9 s; start 98 and h = 2: no target left (n + 2 <= 99)
    with pytest.raises(DataError) as exc:
        check_trace(tr, 9.8, 2)
    assert str(exc.value) == (
        "q: trace is 9.9 s long, too short for a 9.8 s warm-up and a 2-sample horizon; "
        "use a smaller --warmup-s"
    )
    with pytest.raises(DataError, match=r"^rec/q\.csv: trace is 9\.9 s long.* 1-sample horizon"):
        check_trace(quadratic("q", 100, 10.0, source="rec/q.csv"), 9.9, 1)
    with pytest.raises(DataError, match="a 20 s warm-up"):
        check_trace(tr, 20.0, 1)


def test_the_warm_up_ends_at_the_first_sample_at_or_after_it() -> None:
    """Caught (a mutation run): the first scored sample was ``round(warmup_s · f_s)``, so
    0.25 s at 10 Hz scored sample 2 (0.2 s, inside the warm-up; round(2.5) = 2) and 0.04 s
    scored sample 0; the docs say ``n ≥ warmup_s · f_s``."""
    tr = quadratic("q", 100, 10.0)
    assert [check_trace(tr, w, 1) for w in (0.25, 0.45, 0.04, 0.3, 0.7)] == [3, 5, 1, 3, 7]
    # a rate a hair above 10 Hz (ExtMarker's read as 10.000000000000568): 20 s is 200 samples
    odd = quadratic("odd", 400, 10.000000000000568)
    assert check_trace(odd, 20.0, 1) == 200


def test_a_single_scored_prediction_is_refused_as_too_short() -> None:
    # at least 2 scored predictions (``start >= T - h - 1`` is refused): one has no jitter;
    # here one would be left (n = 97, target 99)
    with pytest.raises(DataError, match=r"9\.7 s warm-up and a 2-sample horizon"):
        check_trace(quadratic("q", 100, 10.0), 9.7, 2)


# ---------------------------------------------------------------- evaluate


def test_none_on_a_quadratic_scores_exactly_the_samples_after_the_warm_up(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(
        protocol, "time", types.SimpleNamespace(perf_counter=FakeClock().perf_counter)
    )
    n, fs = 300, 10.0
    tr = quadratic("quad", n, fs)
    (r,) = evaluate([tr], ["none"], [200.0], 20.0)
    h, start = 2, 200
    e = none_errors(n, h, start)  # n = 200 .. 297
    assert r.trace == "quad" and r.predictor == "none"
    assert r.horizon_ms == 200.0 and r.requested_ms == 200.0
    assert r.n_samples == 98
    assert r.rmse_mm == pytest.approx(math.sqrt(np.mean(e**2)), rel=1e-12)
    assert r.relative_rms == pytest.approx(1.0, rel=1e-12)
    assert r.max_error_mm == pytest.approx(C * (2 * 297 * 2 + 4), rel=1e-12)  # 11.92
    assert r.p95_error_mm == pytest.approx(C * 4 * (201 + 0.95 * 97), rel=1e-12)
    # consecutive predictions y[n + 1] - y[n] = c (2n + 1), n = 200 .. 296
    assert r.jitter_mm == pytest.approx(C * (2 * 248 + 1), rel=1e-12)
    assert r.us_per_sample == pytest.approx(1e6 / n, rel=1e-12)  # 1 s for 300 samples
    assert r.params == {"horizon": 2, "sample_rate_hz": 10.0}
    assert r.prediction is None


def test_warm_up_zero_scores_from_the_first_sample() -> None:
    n = 50
    (r,) = evaluate([quadratic("q", n, 10.0)], ["none"], [100.0], 0.0)
    e = none_errors(n, 1, 0)
    assert r.n_samples == 49
    assert r.rmse_mm == pytest.approx(math.sqrt(np.mean(e**2)), rel=1e-12)
    assert r.max_error_mm == pytest.approx(C * (2 * 48 + 1), rel=1e-12)


def test_a_rounded_horizon_reports_the_one_used_and_the_one_asked_for() -> None:
    n = 300
    r200, r250 = evaluate([quadratic("q", n, 10.0)], ["none"], [200, 250.0], 20.0)
    assert (r250.horizon_ms, r250.requested_ms, r250.params["horizon"]) == (300.0, 250.0, 3)
    assert type(r200.requested_ms) is float and r200.requested_ms == 200.0
    assert r250.n_samples == n - 3 - 200
    assert r250.max_error_mm == pytest.approx(C * (2 * 296 * 3 + 9), rel=1e-12)
    e = none_errors(n, 3, 200)
    assert r250.rmse_mm == pytest.approx(math.sqrt(np.mean(e**2)), rel=1e-12)


def test_rows_are_trace_then_horizon_then_predictor_each_at_its_own_rate(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(
        protocol, "time", types.SimpleNamespace(perf_counter=FakeClock().perf_counter)
    )
    a = quadratic("a", 300, 10.0)  # 30 s at 10 Hz
    b = quadratic("b", 150, 5.0)  # 30 s at 5 Hz
    bar = Count()
    rows = evaluate(
        [a, b], ["none", "mulin"], [200.0, 250.0], 20.0, progress=bar, keep_predictions=True
    )
    assert bar.n == 8
    got = [(r.trace, r.requested_ms, r.predictor) for r in rows]
    assert got == [
        (t, hms, p) for t in ("a", "b") for hms in (200.0, 250.0) for p in ("none", "mulin")
    ]
    # at 5 Hz both 200 ms and 250 ms are one sample (200 ms); at 10 Hz 2 and 3 samples
    assert [r.horizon_ms for r in rows] == [200.0, 200.0, 300.0, 300.0] + [200.0] * 4
    assert [r.params["horizon"] for r in rows] == [2, 2, 3, 3, 1, 1, 1, 1]
    assert [r.params["sample_rate_hz"] for r in rows] == [10.0] * 4 + [5.0] * 4
    assert [r.n_samples for r in rows] == [98, 98, 97, 97, 49, 49, 49, 49]
    assert [r.us_per_sample for r in rows] == pytest.approx([1e6 / 300] * 4 + [1e6 / 150] * 4)
    assert "order" in rows[1].params and "order" not in rows[0].params
    # none's predictions are the trace itself; mulin extrapolates (different numbers)
    np.testing.assert_array_equal(rows[4].prediction, b.position_mm)
    np.testing.assert_array_equal(rows[0].prediction, a.position_mm)
    assert rows[1].prediction is not None and not np.array_equal(rows[1].prediction, a.position_mm)
    for r in rows:
        if r.predictor == "none":
            assert r.relative_rms == pytest.approx(1.0, rel=1e-12)
        else:  # mulin on a quadratic beats holding the last sample
            assert r.relative_rms < 0.9
    # b at 5 Hz, h = 1, scored n = 100 .. 148
    assert rows[4].max_error_mm == pytest.approx(C * (2 * 148 + 1), rel=1e-12)


def test_params_replace_the_defaults_of_that_predictor_only() -> None:
    tr = quadratic("q", 300, 10.0)
    rows = evaluate([tr], ["mulin", "none"], [200.0], 20.0, params={"mulin": {"order": 2}})
    assert rows[0].params["order"] == 2 and rows[0].params["mu"] == 0.3
    assert rows[1].params == {"horizon": 2, "sample_rate_hz": 10.0}


def test_an_unknown_predictor_is_refused_before_any_run() -> None:
    bar = Count()
    with pytest.raises(
        InvalidArgumentError,
        match=r"^--predictor: unknown predictor 'nope'; available: none, mulin",
    ):
        evaluate([quadratic("q", 300, 10.0)], ["none", "nope"], [200.0], progress=bar)
    assert bar.n == 0


@pytest.mark.parametrize("warmup", [-1.0, float("inf")])
def test_a_negative_warm_up_is_refused_by_name(warmup: float) -> None:
    with pytest.raises(InvalidArgumentError, match=r"^warmup_s: must be finite and >= 0"):
        evaluate([quadratic("q", 300, 10.0)], ["none"], [200.0], warmup)


def test_the_default_warm_up_is_20_s_and_horizons_200_400_1000_ms() -> None:
    tr = quadratic("q", 300, 10.0)
    rows = evaluate([tr], ["none"])
    assert [(r.horizon_ms, r.n_samples) for r in rows] == [(200.0, 98), (400.0, 96), (1000.0, 90)]
    with pytest.raises(DataError, match="20 s warm-up"):
        evaluate([quadratic("short", 210, 10.0)], ["none"])


def test_a_trace_too_short_fails_before_any_run() -> None:
    bar = Count()
    with pytest.raises(DataError, match=r"^short: trace is"):
        evaluate(
            [quadratic("q", 300, 10.0), quadratic("short", 100, 10.0)],
            ["none"],
            [200.0],
            progress=bar,
        )
    assert bar.n == 0


def test_a_predictor_refusing_its_parameters_names_itself_the_trace_and_horizon() -> None:
    tr = quadratic("q", 300, 10.0, source="rec/q.csv")
    bar = Count()
    with pytest.raises(
        InvalidArgumentError, match=r"^mulin on rec/q\.csv \(250 ms\): order"
    ) as exc:
        evaluate([tr], ["none", "mulin"], [250.0], progress=bar, params={"mulin": {"order": 9}})
    assert exc.value.__cause__ is None and exc.value.__suppress_context__
    assert bar.n == 0
    with pytest.raises(InvalidArgumentError, match=r"^mulin on q \(200 ms\): "):
        evaluate([quadratic("q", 300, 10.0)], ["mulin"], [200.0], params={"mulin": {"order": 9}})


def test_skip_unsupported_skips_that_run_notes_why_and_counts_it() -> None:
    a = quadratic("a", 300, 10.0, source="rec/a.csv")
    b = quadratic("b", 300, 10.0)
    notes: list[str] = []
    bar = Count()
    rows = evaluate(
        [a, b],
        ["mulin", "none"],
        [200.0, 400.0],
        skip_unsupported=True,
        on_skip=notes.append,
        progress=bar,
        params={"mulin": {"order": 9}},
    )
    assert [(r.trace, r.predictor, r.requested_ms) for r in rows] == [
        ("a", "none", 200.0),
        ("a", "none", 400.0),
        ("b", "none", 200.0),
        ("b", "none", 400.0),
    ]
    assert bar.n == 8  # 4 runs and 4 skips
    assert len(notes) == 4
    assert notes[0].startswith("mulin skipped on a (200 ms): order")
    assert notes[3].startswith("mulin skipped on b (400 ms): order")
    # without on_skip nor progress: skipped quietly
    rows = evaluate(
        [b], ["mulin", "none"], [200.0], skip_unsupported=True, params={"mulin": {"order": 9}}
    )
    assert [r.predictor for r in rows] == ["none"]


# ---------------------------------------------------------------- EvalResult, params


def test_as_dict_is_the_json_row_schema() -> None:
    r = EvalResult("t", "none", 200.0, 1.0, 1.0, 2.0, 1.5, 0.5, 3.0, 10, {"horizon": 2}, 250.0)
    assert r.as_dict() == {
        "trace": "t",
        "predictor": "none",
        "horizon_ms": 200.0,
        "rmse_mm": 1.0,
        "relative_rms": 1.0,
        "max_error_mm": 2.0,
        "p95_error_mm": 1.5,
        "jitter_mm": 0.5,
        "us_per_sample": 3.0,
        "n_samples": 10,
        "params": {"horizon": 2},
    }


def test_numpy_scalars_in_params_become_python_numbers() -> None:
    out = protocol._json_params(
        {
            "a": (np.float64(1.5), 2),
            "b": np.int64(3),
            "c": "x",
            "d": [np.float32(0.5), "y"],
            "e": None,
        }
    )
    assert out == {"a": [1.5, 2], "b": 3, "c": "x", "d": [0.5, "y"], "e": None}
    assert type(out["b"]) is int and type(out["a"][0]) is float and type(out["d"][0]) is float
    assert isinstance(out["a"], list)
    json.dumps(out)


# ---------------------------------------------------------------- uniform


def test_a_uniform_trace_is_used_as_is_also_at_its_own_rate_within_1e_9() -> None:
    tr = quadratic("q", 100, 25.0)
    assert uniform(tr) is tr
    assert uniform(tr, 25.0) is tr
    assert uniform(tr, 25.0 * (1 + 1e-10)) is tr  # within 1e-9 relative
    other = uniform(tr, 25.0 * (1 + 1e-8))  # beyond: a new grid at that rate
    assert other is not tr and other.sample_rate_hz == 25.0 * (1 + 1e-8)


@pytest.mark.parametrize("rate", [0.0, -10.0])
def test_a_rate_that_is_not_positive_is_refused_by_name(rate: float) -> None:
    with pytest.raises(InvalidArgumentError, match=r"^rate_hz: must be finite and > 0"):
        uniform(quadratic("q", 100, 25.0), rate)


def test_uniform_keeps_name_source_and_repairs_on_both_grids() -> None:
    k = np.arange(60, dtype=float)
    t = k / 10.0 + np.where(k > 5, 0.017, 0.0)  # one 117 ms step after sample 5
    pos = np.column_stack([k, 2 * k, 3 * k])
    tr = Trace("n", t, pos, 10.0, "rec/n.csv", ("a repair",))
    for u, rate in ((uniform(tr), 10.0), (uniform(tr, 10.0), 10.0), (uniform(tr, 5.0), 5.0)):
        assert (u.name, u.source, u.repairs, u.sample_rate_hz) == (
            "n",
            "rec/n.csv",
            ("a repair",),
            rate,
        )
        assert u.is_uniform
    # native rate: the grid of the majority phase, 0.017 + 0.1 j, each point holding the newest
    # sample at or before it: sample j (the first 6 recorded 17 ms before their grid point, the
    # others on it). A grid from the first sample would hold sample 5 twice.
    u = uniform(tr)
    assert u.t_s[0] == pytest.approx(0.017) and u.n_samples == 60
    np.testing.assert_array_equal(u.position_mm[:, 0], np.arange(60.0))
    np.testing.assert_array_equal(u.position_mm[:, 2], 3 * np.arange(60.0))
    # 5 Hz from the first sample: grid point 0.2 j holds sample 2 j for j <= 2, then the newest
    # k with 0.1 k + 0.017 <= 0.2 j: k = 2 j - 1
    d = uniform(tr, 5.0)
    assert d.t_s[0] == 0.0 and d.n_samples == 30
    np.testing.assert_array_equal(
        d.position_mm[:, 0], [0, 2, 4, *(2 * j - 1 for j in range(3, 30))]
    )
    # the nominal rate given explicitly is the native-rate (phase-matched) grid
    np.testing.assert_array_equal(uniform(tr, 10.0).t_s, u.t_s)


# ---------------------------------------------------------------- protocol_dict


def test_protocol_block_lists_the_rounded_horizons_only() -> None:
    a = quadratic("a", 300, 10.0)
    b = quadratic("b", 150, 4.0)
    d = protocol_dict([a, b], [200, 250.0], 20, ["none", "mulin"])
    assert d["horizon_rounding"] == [
        {"trace": "a", "requested_ms": 250.0, "used_ms": 300.0, "samples": 3},
        {"trace": "b", "requested_ms": 200.0, "used_ms": 250.0, "samples": 1},
    ]  # b: 250 ms at 4 Hz is exactly 1 sample, not listed
    assert d["warmup_s"] == 20.0 and type(d["warmup_s"]) is float
    assert d["horizons_ms"] == [200.0, 250.0] and all(type(h) is float for h in d["horizons_ms"])
    assert d["predictors"] == ["none", "mulin"]
    assert d["rate_hz"] is None
    assert d["sample_rates_hz"] == {"a": 10.0, "b": 4.0}
    assert d["description"] == protocol.PROTOCOL_TEXT
    assert d["error"] == "3-D Euclidean distance, mm"
    assert d["reference"] == "none (hold the newest sample)"
    assert (
        d["hyperparameters"] == "defaults of medrob_gym.predictors, never tuned on the scored part"
    )
    assert d["resampling"] == (
        "causal sample-and-hold onto a uniform grid at each trace's native rate (each grid "
        "point holds the newest recorded sample at or before it), its phase chosen to hit "
        "the most recorded samples"
    )
    json.dumps(d)


def test_protocol_block_at_another_rate_says_so() -> None:
    a = quadratic("a", 300, 26.0)
    d = protocol_dict([a], [400.0], 0, ["none"], rate_hz=26)
    assert d["rate_hz"] == 26.0 and type(d["rate_hz"]) is float
    assert d["warmup_s"] == 0.0
    # 400 ms at 26 Hz: 10.4 -> 10 samples = 384.615385 ms
    assert d["horizon_rounding"] == [
        {"trace": "a", "requested_ms": 400.0, "used_ms": 384.615385, "samples": 10}
    ]
    assert d["resampling"] == (
        "causal sample-and-hold onto a uniform grid at 26 Hz from each "
        "trace's first sample (--rate-hz; each grid point holds the newest recorded sample "
        "at or before it)"
    )


def test_a_horizon_exact_to_the_microsecond_is_not_listed_as_rounded() -> None:
    # 1000 ms at 3 Hz: 3 samples, used 1000.0 ms; 1 ms at 3 Hz: 1 sample = 333.333333 ms
    a = quadratic("a", 100, 3.0)
    d = protocol_dict([a], [1000.0, 1.0], 20.0, ["none"])
    assert d["horizon_rounding"] == [
        {"trace": "a", "requested_ms": 1.0, "used_ms": 333.333333, "samples": 1}
    ]


def test_a_horizon_off_by_more_than_a_microsecond_is_listed() -> None:
    a = quadratic("a", 100, 3.0)  # 1 sample = 333.333333 ms (to the microsecond)
    d = protocol_dict([a], [333.3333, 333.333333], 20.0, ["none"])
    assert d["horizon_rounding"] == [
        {"trace": "a", "requested_ms": 333.3333, "used_ms": 333.333333, "samples": 1}
    ]


def test_the_horizon_used_is_reported_to_the_microsecond() -> None:
    n = 26 * 30  # 30 s at 26 Hz; 400 ms is 10.4 -> 10 samples = 384.615385 ms
    (r,) = evaluate([quadratic("q26", n, 26.0)], ["none"], [400.0], 20.0)
    assert (r.horizon_ms, r.requested_ms, r.params["horizon"]) == (384.615385, 400.0, 10)
    assert r.n_samples == n - 10 - 520
    assert r.max_error_mm == pytest.approx(C * (2 * (n - 11) * 10 + 100), rel=1e-12)
