"""The metric columns of the leaderboard tables and how their numbers are printed."""

from __future__ import annotations

__all__ = ["METRICS", "fmt"]

#: metric key -> (column title, True if higher is better); the order of the columns
METRICS: dict[str, tuple[str, bool]] = {
    "rmse_mm": ("RMSE (mm)", False),
    "relative_rms": ("rel. RMS", False),
    "tremor_reduction_pct": ("tremor red. (%)", True),
    "itae": ("ITAE", False),
    "overshoot_pct": ("overshoot (%)", False),
    "unstable_fraction": ("unstable", False),
}


def fmt(x: float | None) -> str:
    """Three significant digits (one decimal from 100 up), ``–`` for a missing value."""
    if x is None:
        return "–"
    ax = abs(x)
    if ax == 0:
        return "0"
    if ax >= 1e5 or ax < 1e-4:
        return f"{x:.3g}"
    if ax >= 100:
        return f"{x:.1f}"
    return f"{x:#.3g}"
