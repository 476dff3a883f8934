"""Bootstrap intervals, the paired tie test and the ranking of leaderboard rows."""

from __future__ import annotations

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
