"""Uncertainty and ranking of leaderboard rows: bootstrap intervals, paired tie tests, ranks.

Every row of an (env, dataset) table is scored on the *same* test episodes (the same seeds,
the same recordings), so two rows can be compared episode by episode:

- ``metrics_ci95``: a 95 % bootstrap confidence interval of each metric's mean over the test
  episodes (:func:`scipy.stats.bootstrap`, BCa, 2000 resamples, a fixed seed, so the interval is
  deterministic). A row with one episode, or with identical values, has the point as interval.
- ``tied_with_best``: a two-sided Wilcoxon signed-rank test (:func:`scipy.stats.wilcoxon`) of
  the row's per-episode primary metric against the top row's, on the same episodes; the row is
  tied with the best when p ≥ 0.05 (no significant difference). The top row is tied with itself.
  With fewer than 6 episodes the test cannot reach p < 0.05 (the smallest two-sided exact p-value
  of 5 pairs is 0.0625), so every row ties: few episodes cannot separate rows, and the table says
  so instead of ranking noise.
- ``rank``: competition ranking ("1224") by the primary metric's mean, lower is better; a row
  whose ``rank_last`` flag is set (e.g. an unstable PID loop) ranks after every row without it.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from scipy import stats

__all__ = [
    "ALPHA",
    "CONFIDENCE",
    "MIN_SEPARABLE_EPISODES",
    "bootstrap_ci",
    "few_episodes_note",
    "paired_p_value",
    "rank_rows",
    "smallest_p_value",
]

#: the confidence level of ``metrics_ci95``
CONFIDENCE = 0.95
#: the significance level of the paired test behind ``tied_with_best``
ALPHA = 0.05
#: bootstrap resamples (the interval's Monte-Carlo error is well below its width at this size)
N_RESAMPLES = 2000


def smallest_p_value(n_pairs: int) -> float:
    """The smallest two-sided p-value the exact Wilcoxon signed-rank test can give on
    ``n_pairs`` non-zero paired differences: ``2 · 2⁻ⁿ`` (every difference of one sign; under
    the null each of the ``2ⁿ`` sign patterns is equally likely), 1 for no pairs.

    >>> [smallest_p_value(n) for n in (1, 5, 6)]
    [1.0, 0.0625, 0.03125]
    """
    return min(1.0, 2.0 ** (1 - int(n_pairs)))


#: the fewest episodes on which :func:`paired_p_value` can reach p < :data:`ALPHA` (6 at 0.05)
MIN_SEPARABLE_EPISODES = next(n for n in range(1, 64) if smallest_p_value(n) < ALPHA)


def few_episodes_note(n_episodes: int) -> str | None:
    """The sentence a leaderboard table gets when its ``n_episodes`` are too few for the
    paired test to separate any row from the top (every row is then marked tied); ``None``
    from :data:`MIN_SEPARABLE_EPISODES` on.

    >>> few_episodes_note(6) is None
    True
    >>> print(few_episodes_note(3))
    too few episodes to separate any row from the top: the paired test's smallest p-value on 3 pairs is 0.25 (≥ 0.05), so every row is marked ≈; it needs at least 6 episodes
    """
    n = int(n_episodes)
    if n >= MIN_SEPARABLE_EPISODES:
        return None
    note = (
        "too few episodes to separate any row from the top: the paired test's smallest "
        f"p-value on {n} pair{'s' if n != 1 else ''} is {smallest_p_value(n):.3g} "
        f"(≥ {ALPHA:g}), so every row is marked ≈; it needs at least {MIN_SEPARABLE_EPISODES} "
        "episodes"
    )
    if n == 1:
        note += "; one episode has no interval and no spread (shown as the value itself, ± 0)"
    return note


def bootstrap_ci(
    values: Sequence[float] | np.ndarray, *, seed: int = 0, confidence: float = CONFIDENCE
) -> tuple[float, float]:
    """The bootstrap confidence interval ``(low, high)`` of the mean of ``values``.

    BCa interval of :func:`scipy.stats.bootstrap` with :data:`N_RESAMPLES` resamples drawn from
    a generator seeded with ``seed`` (the same values give the same interval). Fewer than two
    values, or values that are all equal, give the degenerate interval ``(mean, mean)``.

    >>> bootstrap_ci([1.0, 1.0, 1.0])
    (1.0, 1.0)
    >>> low, high = bootstrap_ci([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    >>> bool(low < 3.5 < high)
    True
    """
    x = np.asarray(values, dtype=np.float64)
    if x.ndim != 1 or x.size == 0:
        raise ValueError(f"values: expected a non-empty 1-D sequence, got shape {x.shape}")
    mean = float(np.mean(x))
    if x.size < 2 or np.ptp(x) == 0.0:
        return mean, mean

    def interval(method: str) -> tuple[float, float]:
        with warnings.catch_warnings():
            # BCa's acceleration is 0/0 on near-degenerate data (e.g. two distinct values):
            # scipy warns and returns NaN, and the percentile interval is used instead
            warnings.simplefilter("ignore", RuntimeWarning)
            warnings.simplefilter("ignore", stats.DegenerateDataWarning)
            ci = stats.bootstrap(
                (x,),
                np.mean,
                confidence_level=confidence,
                n_resamples=N_RESAMPLES,
                method=method,
                rng=np.random.default_rng(seed),
            ).confidence_interval
        return float(ci.low), float(ci.high)

    low, high = interval("BCa")
    if not (np.isfinite(low) and np.isfinite(high)):
        low, high = interval("percentile")
    return min(low, mean), max(high, mean)


def paired_p_value(a: Sequence[float] | np.ndarray, b: Sequence[float] | np.ndarray) -> float:
    """Two-sided p-value of the Wilcoxon signed-rank test of ``a - b`` (paired episodes).

    1.0 when every difference is zero (the rows are the same on every episode).

    >>> paired_p_value([1.0, 2.0, 3.0], [1.0, 2.0, 3.0])
    1.0
    >>> round(paired_p_value(np.arange(10.0), np.arange(10.0) + 1.0), 4)
    0.002
    """
    x = np.asarray(a, dtype=np.float64)
    y = np.asarray(b, dtype=np.float64)
    if x.shape != y.shape or x.ndim != 1:
        raise ValueError(f"a, b: expected paired 1-D sequences, got shapes {x.shape}, {y.shape}")
    d = x - y
    if not np.any(d != 0.0):
        return 1.0
    return float(stats.wilcoxon(d, zero_method="wilcox", alternative="two-sided").pvalue)


def rank_rows(
    rows: Sequence[Mapping[str, Any]],
    per_episode: Sequence[Sequence[float]],
    *,
    rank_last: Sequence[bool] | None = None,
) -> list[dict[str, Any]]:
    """``rank`` and ``tied_with_best`` of each row of one table, best first.

    Args:
        rows: the rows of one (env, dataset) table, each with ``primary_mean`` (lower is
            better) and ``agent`` (the tie-breaker: name order).
        per_episode: for each row, its primary metric on each test episode, in the same episode
            order for every row (the pairing of the test).
        rank_last: for each row, whether it ranks after every row without the flag.

    Returns:
        Copies of the rows, sorted best first, with ``rank`` (competition ranking: equal means
        share a rank) and ``tied_with_best`` (p ≥ :data:`ALPHA` against the top row) added.

    >>> rows = [{"agent": "a", "primary_mean": 2.0}, {"agent": "b", "primary_mean": 1.0}]
    >>> [(r["agent"], r["rank"]) for r in rank_rows(rows, [[2.0, 2.1], [1.0, 1.1]])]
    [('b', 1), ('a', 2)]
    """
    if len(rows) != len(per_episode):
        raise ValueError("per_episode: one sequence per row")
    last = list(rank_last) if rank_last is not None else [False] * len(rows)
    order = sorted(
        range(len(rows)),
        key=lambda i: (last[i], float(rows[i]["primary_mean"]), str(rows[i]["agent"])),
    )
    out: list[dict[str, Any]] = []
    best = order[0] if order else None
    prev_key: tuple[bool, float] | None = None
    rank = 0
    for pos, i in enumerate(order):
        key = (last[i], float(rows[i]["primary_mean"]))
        if key != prev_key:
            rank = pos + 1
            prev_key = key
        row = dict(rows[i])
        row["rank"] = rank
        if i == best:
            row["tied_with_best"] = True
        else:
            assert best is not None
            p = paired_p_value(per_episode[i], per_episode[best])
            row["tied_with_best"] = bool(p >= ALPHA) and last[i] == last[best]
        out.append(row)
    return out
