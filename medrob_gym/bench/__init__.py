"""Benchmark harness behind ``medrob bench`` / ``make bench``.

Speed is never asserted in tests; it is measured here, always as a ratio against an *anchor*
measured in the same run on the same machine (e.g. our Tracking env against CartPole-v1), so
that the figure means the same on a slow and a fast machine.

A benchmark module ``medrob_gym.bench.<name>`` defines ``run(bench: Bench) -> None`` and
calls :meth:`Bench.compare` for each figure. Subject and anchor are timed alternately, several
rounds each, and the best round is kept (the least disturbed by the rest of the machine).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass

__all__ = ["Bench", "Figure", "time_per_call"]


def time_per_call(
    fn: Callable[[], object], *, min_time_s: float = 0.2, number: int | None = None
) -> float:
    """Seconds per call of ``fn`` over one round of at least ``min_time_s`` (or ``number`` calls)."""
    if number is None:
        number = 1
        while True:
            t0 = time.perf_counter()
            for _ in range(number):
                fn()
            dt = time.perf_counter() - t0
            if dt >= min_time_s:
                return dt / number
            number = max(number * 2, int(number * min_time_s / max(dt, 1e-9) * 1.2))
    t0 = time.perf_counter()
    for _ in range(number):
        fn()
    return (time.perf_counter() - t0) / number


@dataclass
class Figure:
    """One benchmark figure: a subject against its anchor."""

    group: str
    subject: str
    subject_s: float
    anchor: str
    anchor_s: float
    #: how many items (steps, samples, ...) one call processes
    items_per_call: int
    unit: str
    #: the target for ``ratio`` (subject speed / anchor speed), if the project sets one
    target_ratio: float | None = None
    note: str = ""

    @property
    def ratio(self) -> float:
        """Speed of the subject relative to the anchor (> 1: the subject is faster)."""
        return self.anchor_s / self.subject_s

    @property
    def ok(self) -> bool | None:
        return None if self.target_ratio is None else self.ratio >= self.target_ratio

    def as_dict(self) -> dict[str, object]:
        d = asdict(self)
        d["ratio"] = self.ratio
        d["ok"] = self.ok
        return d


class Bench:
    """Collects :class:`Figure` objects and prints them as they come."""

    def __init__(self, *, rounds: int = 5, min_time_s: float = 0.2, quick: bool = False) -> None:
        self.rounds = 2 if quick else rounds
        self.min_time_s = 0.05 if quick else min_time_s
        self.figures: list[Figure] = []

    def compare(
        self,
        group: str,
        subject: str,
        subject_fn: Callable[[], object],
        anchor: str,
        anchor_fn: Callable[[], object],
        *,
        items_per_call: int = 1,
        anchor_items_per_call: int | None = None,
        unit: str = "calls",
        target_ratio: float | None = None,
        note: str = "",
    ) -> Figure:
        """Time ``subject_fn`` and ``anchor_fn`` alternately; record and print the figure.

        Times are normalised per item (``items_per_call`` for the subject, and
        ``anchor_items_per_call``, default the same, for the anchor).
        """
        a_items = items_per_call if anchor_items_per_call is None else anchor_items_per_call
        subject_fn()
        anchor_fn()  # warm-up (imports, caches, JIT of BLAS threads)
        s_best = a_best = float("inf")
        for _ in range(self.rounds):
            s_best = min(
                s_best, time_per_call(subject_fn, min_time_s=self.min_time_s) / items_per_call
            )
            a_best = min(a_best, time_per_call(anchor_fn, min_time_s=self.min_time_s) / a_items)
        fig = Figure(
            group, subject, s_best, anchor, a_best, items_per_call, unit, target_ratio, note
        )
        self.figures.append(fig)
        print(self.format_figure(fig), flush=True)
        return fig

    @staticmethod
    def _speed(seconds_per_item: float, unit: str) -> str:
        per_s = 1.0 / seconds_per_item
        us = seconds_per_item * 1e6
        return f"{per_s:,.0f} {unit}/s ({us:,.2f} µs each)"

    def format_figure(self, f: Figure) -> str:
        verdict = "" if f.ok is None else ("  [meets target]" if f.ok else "  [BELOW TARGET]")
        target = "" if f.target_ratio is None else f" (target ≥ {f.target_ratio:g}×)"
        return (
            f"[{f.group}] {f.subject}: {self._speed(f.subject_s, f.unit)}\n"
            f"    anchor {f.anchor}: {self._speed(f.anchor_s, f.unit)}\n"
            f"    ratio subject/anchor speed = {f.ratio:.2f}×{target}{verdict}"
            + (f"\n    note: {f.note}" if f.note else "")
        )

    def markdown(self) -> str:
        """All figures as a Markdown table."""
        lines = [
            "| group | subject | µs/item | anchor | anchor µs/item | speed ratio | target |",
            "|---|---|---:|---|---:|---:|---|",
        ]
        for f in self.figures:
            tgt = (
                ""
                if f.target_ratio is None
                else f"≥ {f.target_ratio:g}× ({'ok' if f.ok else 'below'})"
            )
            lines.append(
                f"| {f.group} | {f.subject} | {f.subject_s * 1e6:.2f} | {f.anchor} | "
                f"{f.anchor_s * 1e6:.2f} | {f.ratio:.2f} | {tgt} |"
            )
        return "\n".join(lines) + "\n"
