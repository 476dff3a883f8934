"""Bootstrap intervals, the paired tie test and the ranking of leaderboard rows."""

from __future__ import annotations

import warnings
from statistics import NormalDist

import numpy as np
import pytest

from medrob_gym.leaderboard.stats import (
    ALPHA,
    MIN_SEPARABLE_EPISODES,
    bootstrap_ci,
    few_episodes_note,
    paired_p_value,
    rank_rows,
    smallest_p_value,
)


@pytest.mark.parametrize("confidence, low, high", [(0.95, 0.91, 0.985), (0.80, 0.72, 0.88)])
def test_bootstrap_interval_covers_a_known_mean_at_the_stated_rate(
    confidence: float, low: float, high: float
) -> None:
    # 300 simulated tables of 30 episodes from N(5, 2): the interval must contain 5 in about
    # `confidence` of them (a wrong level, an interval of the wrong statistic or one that is
    # too narrow, e.g. mean ± std / n, falls out of the band)
    rng = np.random.default_rng(12345)
    hits = 0
    for i in range(300):
        x = rng.normal(5.0, 2.0, size=30)
        lo, hi = bootstrap_ci(x, seed=i, confidence=confidence)
        hits += lo <= 5.0 <= hi
    assert low <= hits / 300 <= high


def test_bootstrap_interval_is_deterministic_and_contains_the_mean() -> None:
    x = np.array([0.41, 0.38, 0.52, 0.47, 0.33, 0.61, 0.45])
    a, b = bootstrap_ci(x, seed=3), bootstrap_ci(x, seed=3)
    assert a == b
    assert a[0] < x.mean() < a[1]
    assert a[1] - a[0] < np.ptp(x)  # an interval of the mean, not of the values


def test_bootstrap_interval_of_one_value_or_constant_values_is_the_point() -> None:
    assert bootstrap_ci([2.5]) == (2.5, 2.5)
    assert bootstrap_ci([1.0, 1.0, 1.0, 1.0]) == (1.0, 1.0)


def test_paired_p_value_is_the_exact_two_sided_wilcoxon_value() -> None:
    a = np.arange(10.0)
    # all ten differences have the same sign: exact two-sided p = 2 / 2**10 (one-sided: half)
    assert paired_p_value(a + 1.0, a) == pytest.approx(2 / 1024)
    assert paired_p_value(a, a + 1.0) == pytest.approx(2 / 1024)
    assert paired_p_value(a, a) == 1.0


def _rows(means: dict[str, float]) -> list[dict[str, object]]:
    return [{"agent": k, "primary_mean": v} for k, v in means.items()]


def test_ranking_is_by_primary_metric_lower_first_with_shared_ranks() -> None:
    rows = _rows({"c": 3.0, "a": 1.0, "b": 1.0, "d": 4.0})
    per_ep = [[3.0] * 8, [1.0] * 8, [1.0] * 8, [4.0] * 8]
    ranked = rank_rows(rows, per_ep)
    assert [(r["agent"], r["rank"]) for r in ranked] == [("a", 1), ("b", 1), ("c", 3), ("d", 4)]


def test_rank_last_rows_rank_after_every_other_row() -> None:
    rows = _rows({"unstable": 0.001, "slow": 0.5, "ok": 0.1})
    per_ep = [[0.001] * 6, [0.5] * 6, [0.1] * 6]
    ranked = rank_rows(rows, per_ep, rank_last=[True, False, False])
    assert [r["agent"] for r in ranked] == ["ok", "slow", "unstable"]
    assert ranked[-1]["rank"] == 3 and not ranked[-1]["tied_with_best"]


def test_tie_marks_follow_the_paired_test_on_the_same_episodes() -> None:
    rng = np.random.default_rng(0)
    base = rng.uniform(0.3, 0.6, size=12)  # per-episode RMSE of the best row
    worse = base + 0.05  # worse on every episode: significant
    noisy = base + rng.normal(0.0, 0.05, size=12) + 0.002  # no consistent difference
    rows = _rows({"best": base.mean(), "worse": worse.mean(), "noisy": noisy.mean()})
    ranked = {r["agent"]: r for r in rank_rows(rows, [base, worse, noisy])}
    assert ranked["best"]["tied_with_best"] is True
    assert ranked["worse"]["tied_with_best"] is False
    assert ranked["noisy"]["tied_with_best"] is True
    assert paired_p_value(noisy, base) >= ALPHA > paired_p_value(worse, base)


def test_five_episodes_cannot_separate_rows() -> None:
    base = np.array([1.0, 2.0, 3.0, 4.0, 5.0])
    rows = _rows({"best": 3.0, "worse": 4.0})
    ranked = rank_rows(rows, [base, base + 1.0])
    assert ranked[1]["tied_with_best"] is True  # p = 0.0625 ≥ 0.05 with 5 pairs


@pytest.mark.parametrize("n", range(1, 9))
def test_smallest_p_value_is_what_the_test_gives_when_every_pair_has_one_sign(n: int) -> None:
    """Catches an off-by-one in the exponent (2⁻ⁿ, one-sided) and a wrong constant: the bound
    is checked against the test itself, and no other sign pattern goes below it."""
    a = np.arange(1.0, n + 1.0)
    assert smallest_p_value(n) == pytest.approx(paired_p_value(a + a, a))
    rng = np.random.default_rng(n)
    for _ in range(20):
        d = a * rng.choice([-1.0, 1.0], size=n)
        assert paired_p_value(a + d, a) >= smallest_p_value(n) - 1e-12


def test_the_fewest_separable_episodes_is_six_at_alpha_005() -> None:
    assert MIN_SEPARABLE_EPISODES == 6
    base = np.arange(1.0, 7.0)
    ranked = rank_rows(_rows({"best": 3.5, "worse": 4.5}), [base, base + 1.0])
    assert ranked[1]["tied_with_best"] is False  # 6 pairs of one sign: p = 1/32 < 0.05


def test_a_table_with_too_few_episodes_says_that_its_ties_mean_nothing() -> None:
    """The Markdown line above a table and the HTML caption carry the note below 6 episodes,
    never from 6 on (catches a note that is always or never shown, or an off-by-one)."""
    from medrob_gym.leaderboard.html import render_html
    from medrob_gym.leaderboard.report import render_markdown

    def row(n: int, dataset: str) -> dict[str, object]:
        return {
            "env": "MedRob/Tracking-v1",
            "agent": "rls",
            "dataset": dataset,
            "split": "test",
            "seeds": list(range(n)),
            "episodes": n,
            "rank": 1,
            "tied_with_best": True,
            "primary_metric": "rmse_mm",
            "metrics": {"rmse_mm": 0.5},
            "metrics_ci95": {"rmse_mm": [0.5, 0.5]},
            "return_mean": -1.0,
            "return_std": 0.0,
            "us_per_step": 1.0,
        }

    for n, dataset in [(1, "mine"), (5, "synthetic"), (6, "mine"), (10, "synthetic")]:
        md = render_markdown("quick", [row(n, dataset)], {}, [])
        (line,) = [x for x in md.splitlines() if x.startswith("dataset")]
        page = render_html({"profile": "quick", "rows": [row(n, dataset)]})
        assert ("too few episodes" in line) is (n < 6), line
        assert ("too few episodes" in page) is (n < 6)
        assert ("one episode has no interval" in line) is (n == 1)
        assert (few_episodes_note(n) is None) is (n >= 6)
    one = render_markdown("quick", [row(1, "mine")], {}, [])
    assert "1 recording, whole, once (episode 0)" in one
    assert "1 episode (seed 0)" in render_markdown("quick", [row(1, "synthetic")], {}, [])


# --- closed forms and independent references (mutation audit of stats.py) -------------------


def _hand_bootstrap_means(x: np.ndarray, seed: int, n_resamples: int = 2000) -> np.ndarray:
    """The means of ``n_resamples`` resamples of ``x`` drawn as scipy draws them: one
    ``integers(0, n, (n_resamples, n))`` call of a generator seeded with ``seed``."""
    rng = np.random.default_rng(seed)
    return x[rng.integers(0, x.size, (n_resamples, x.size))].mean(axis=-1)


def _hand_bca(x: np.ndarray, seed: int, confidence: float) -> tuple[float, float]:
    """BCa interval of the mean written out (Efron & Tibshirani 14.3, 15.4): the bias z0 from
    the share of resample means below the mean, the acceleration from the jackknife, the
    normal quantiles from the standard library (not scipy)."""
    norm = NormalDist()
    theta_b = _hand_bootstrap_means(x, seed)
    theta = float(x.mean())
    z0 = norm.inv_cdf((np.sum(theta_b < theta) + np.sum(theta_b <= theta)) / (2 * theta_b.size))
    jack = np.array([np.delete(x, i).mean() for i in range(x.size)])
    u = (x.size - 1) * (jack.mean() - jack)
    a = np.sum(u**3) / (6.0 * np.sum(u**2) ** 1.5)
    z = norm.inv_cdf((1.0 - confidence) / 2.0)
    lo_q = norm.cdf(z0 + (z0 + z) / (1.0 - a * (z0 + z)))
    hi_q = norm.cdf(z0 + (z0 - z) / (1.0 - a * (z0 - z)))
    lo, hi = np.quantile(theta_b, [lo_q, hi_q])
    return min(float(lo), theta), max(float(hi), theta)


@pytest.mark.parametrize("confidence", [0.95, 0.80])
def test_bootstrap_interval_is_the_bca_interval_of_2000_resamples_seeded_with_0(
    confidence: float,
) -> None:
    # a skewed sample, where BCa and the percentile interval differ: catches another default
    # seed (the docs: "seed 0"), scipy's default 9999 resamples instead of 2000, and the
    # percentile interval used although BCa is finite
    x = np.random.default_rng(1).lognormal(size=15)
    low, high = bootstrap_ci(x, confidence=confidence)
    assert (low, high) == pytest.approx(_hand_bca(x, 0, confidence), rel=1e-12)
    theta_b = _hand_bootstrap_means(x, 0)
    alpha = (1.0 - confidence) / 2.0
    assert high != pytest.approx(float(np.quantile(theta_b, 1.0 - alpha)), rel=1e-6)


def test_bootstrap_interval_of_two_values_is_their_range() -> None:
    # resample means of [1, 2] are 1, 1.5 or 2 with P(1) = P(2) = 1/4, so the 2.5 % and
    # 97.5 % quantiles are 1 and 2: catches two values (or a range of exactly 1) taken for
    # degenerate data and given the point (1.5, 1.5)
    assert bootstrap_ci([1.0, 2.0]) == (1.0, 2.0)
    assert bootstrap_ci([1.0, 2.0, 1.0, 2.0, 1.5, 1.5]) != (1.5, 1.5)


def test_bootstrap_falls_back_to_the_percentile_interval_without_warnings() -> None:
    # values one ulp apart: the jackknife means are all equal, BCa's acceleration is 0/0 and
    # scipy returns NaN. The interval must be the percentile interval of the same resamples,
    # finite, and no warning may reach the caller: catches a missing or broken fallback
    # (NaN bounds, a wrong method name, the warning filters raising or letting warnings out)
    x = np.array([1.0, 1.0, np.nextafter(1.0, 2.0)])
    theta_b = _hand_bootstrap_means(x, 0)
    lo, hi = np.quantile(theta_b, [0.025, 0.975])
    mean = float(x.mean())
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        low, high = bootstrap_ci(x)
    assert (low, high) == (min(float(lo), mean), max(float(hi), mean))
    assert np.isfinite(low) and np.isfinite(high) and low < high


def test_bootstrap_interval_of_float32_values_is_computed_in_float64() -> None:
    # metrics from a float32 agent: the interval is that of the same values in float64
    # (catches a missing cast: scipy's resample means in float32 give another interval)
    x32 = np.array([0.41, 0.38, 0.52, 0.47, 0.33, 0.61, 0.45], dtype=np.float32)
    assert bootstrap_ci(x32) == bootstrap_ci(x32.astype(np.float64))


@pytest.mark.parametrize("values", [[], [[1.0, 2.0], [3.0, 4.0]]])
def test_bootstrap_rejects_empty_or_2d_values(values: list[object]) -> None:
    # catches `or` turned into `and` (an empty list would give (nan, nan)) and a lost message
    with pytest.raises(ValueError, match=r"^values: expected a non-empty 1-D sequence"):
        bootstrap_ci(values)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "a, b", [([1.0, 2.0, 3.0], [1.0]), ([[1.0, 2.0], [3.0, 5.0]], [[0.0, 1.0], [2.0, 3.0]])]
)
def test_paired_p_value_rejects_unpaired_or_2d_sequences(a: object, b: object) -> None:
    # catches `or` turned into `and`: [1, 2, 3] against [1] would broadcast into 3 "pairs"
    with pytest.raises(ValueError, match=r"^a, b: expected paired 1-D sequences"):
        paired_p_value(a, b)  # type: ignore[arg-type]


def test_smallest_p_value_of_no_pairs_is_one() -> None:
    # the docstring's "1 for no pairs": catches a cap other than 1 (2 · 2⁰ = 2 is no p-value)
    assert smallest_p_value(0) == 1.0


@pytest.mark.parametrize(
    "n, text",
    [
        (1, "on 1 pair is 1 (≥ 0.05)"),
        (2, "on 2 pairs is 0.5 (≥ 0.05)"),
        (3, "on 3 pairs is 0.25 (≥ 0.05)"),
        (5, "on 5 pairs is 0.0625 (≥ 0.05)"),
    ],
)
def test_few_episodes_note_is_the_documented_sentence(n: int, text: str) -> None:
    # the whole sentence, written out: catches a changed word, "pair"/"pairs" for the wrong n
    # and the one-episode clause on other tables (or missing on one)
    expected = (
        "too few episodes to separate any row from the top: the paired test's smallest "
        f"p-value {text}, so every row is marked ≈; it needs at least 6 episodes"
    )
    if n == 1:
        expected += "; one episode has no interval and no spread (shown as the value itself, ± 0)"
    assert few_episodes_note(n) == expected


def test_rank_rows_rejects_one_sequence_too_few() -> None:
    # catches a lost or changed error message
    with pytest.raises(ValueError, match=r"^per_episode: one sequence per row$"):
        rank_rows(_rows({"a": 1.0, "b": 2.0}), [[1.0]])


def test_rank_rows_of_an_empty_table_is_empty() -> None:
    # catches the top row taken from an empty order (IndexError)
    assert rank_rows([], []) == []


def test_equal_means_are_ordered_by_agent_name_and_the_top_row_is_the_first_name() -> None:
    # hand-ranked: "mid" 1; "alpha" and "zeta" share rank 2 in name order, whatever their
    # input order (catches the name tie-breaker lost: the input order would be kept)
    rows = _rows({"zeta": 1.0, "alpha": 1.0, "mid": 0.5})
    ranked = rank_rows(rows, [[1.0] * 8, [1.0] * 8, [0.5] * 8])
    assert [(r["agent"], r["rank"]) for r in ranked] == [("mid", 1), ("alpha", 2), ("zeta", 2)]
    # two rows with the same mean: the top row is the first name
    ranked = rank_rows(_rows({"b": 1.0, "a": 1.0}), [[2.0, 0.0] * 4, [0.0, 2.0] * 4])
    assert [(r["agent"], r["rank"], r["tied_with_best"]) for r in ranked] == [
        ("a", 1, True),
        ("b", 1, True),
    ]


def test_a_p_value_of_exactly_alpha_is_a_tie(monkeypatch: pytest.MonkeyPatch) -> None:
    # the docs: "tied when p ≥ 0.05"; exact Wilcoxon p-values are dyadic and never hit 0.05,
    # so the boundary is pinned with a stubbed test (catches `>` for `≥`)
    import medrob_gym.leaderboard.stats as stats_module

    monkeypatch.setattr(stats_module, "paired_p_value", lambda a, b: ALPHA)
    ranked = rank_rows(_rows({"a": 1.0, "b": 2.0}), [[1.0] * 8, [2.0] * 8])
    assert ranked[1]["tied_with_best"] is True
    monkeypatch.setattr(stats_module, "paired_p_value", lambda a, b: np.nextafter(ALPHA, 0.0))
    ranked = rank_rows(_rows({"a": 1.0, "b": 2.0}), [[1.0] * 8, [2.0] * 8])
    assert ranked[1]["tied_with_best"] is False
