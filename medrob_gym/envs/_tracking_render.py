"""``render_mode="rgb_array"`` of the plot-based environments (Tracking, Correlation,
PIDTuning): a time plot drawn with Agg.

No pyplot and no ``matplotlib.use`` (the user's backend and figures are left alone): a
:class:`matplotlib.figure.Figure` on a
:class:`~matplotlib.backends.backend_agg.FigureCanvasAgg`, returned as an ``(H, W, 3)`` uint8
array. Rendering is for looking at episodes, not for training loops (a few ms per frame).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["render_series"]


def render_series(
    t_s: NDArray[Any],
    series: dict[str, NDArray[Any]],
    *,
    title: str,
    ylabel: str = "position (mm)",
    size_px: tuple[int, int] = (640, 360),
    markers: dict[str, tuple[NDArray[Any], NDArray[Any]]] | None = None,
) -> NDArray[np.uint8]:
    """Plot ``series`` (label -> values over ``t_s``) and ``markers`` (label -> (t, y) dots)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    dpi = 80
    fig = Figure(figsize=(size_px[0] / dpi, size_px[1] / dpi), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    for label, y in series.items():
        ax.plot(t_s[: len(y)], y, label=label, lw=1.5)
    for label, (tm, ym) in (markers or {}).items():
        ax.plot(tm, ym, "o", label=label, ms=5)
    ax.set_xlabel("time (s)")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    canvas.draw()
    rgba = np.asarray(canvas.buffer_rgba())
    return np.ascontiguousarray(rgba[..., :3])
