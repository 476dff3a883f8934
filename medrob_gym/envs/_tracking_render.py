"""``render_mode="rgb_array"`` of the plot-based environments (Tracking, Correlation,
PIDTuning): a time plot drawn with Agg.

No pyplot and no ``matplotlib.use`` (the user's backend and figures are left alone): a
:class:`matplotlib.figure.Figure` on a
:class:`~matplotlib.backends.backend_agg.FigureCanvasAgg`, returned as an ``(H, W, 3)`` uint8
array.

Each env keeps one :class:`SeriesFigure` and redraws it: the figure, its axes, lines and legend
are made once, and a frame only moves the lines' data, the limits and the title. Making a new
figure per frame (with ``tight_layout``) cost ~110 ms a frame, redrawing one ~53 ms (measured
on the 2-core machine; most of the rest is text: tick labels, legend, title). Matplotlib's own
animation classes need pyplot's figure manager, which we must not touch, so the artist reuse
is written out here (the pattern of matplotlib's "Faster rendering
by using blitting" tutorial, without the blit: the limits change every frame).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["SeriesFigure"]

#: dots per inch of the frames (the sizes are given in pixels)
DPI = 80


class SeriesFigure:
    """A time plot of named series (lines) and marker sets (dots), redrawn frame by frame.

    Args:
        ylabel: The y-axis label, with its unit.
        size_px: ``(width, height)`` of the frames in pixels.

    A frame depends only on :meth:`draw`'s arguments, not on the frames drawn before (the
    limits are recomputed from the data every frame); when the labels change, the artists are
    made anew. Pickling drops the figure (it is rebuilt at the next frame), so an env that
    rendered can still be copied or sent to a subprocess.
    """

    def __init__(self, *, ylabel: str = "position (mm)", size_px: tuple[int, int] = (640, 360)):
        self.ylabel = ylabel
        self.size_px = size_px
        self._reset_artists()

    def _reset_artists(self) -> None:
        self._canvas: Any = None
        self._ax: Any = None
        self._lines: dict[str, Any] = {}

    def __getstate__(self) -> dict[str, Any]:
        return {"ylabel": self.ylabel, "size_px": self.size_px}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._reset_artists()

    def _build(self, labels: tuple[str, ...], n_series: int) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        w, h = self.size_px
        fig = Figure(figsize=(w / DPI, h / DPI), dpi=DPI)
        self._canvas = FigureCanvasAgg(fig)
        # fixed margins in pixels (tight_layout per frame was a third of the cost): room for
        # 6-character tick labels and the axis labels at 80 dpi
        fig.subplots_adjust(left=78 / w, right=1 - 12 / w, bottom=44 / h, top=1 - 28 / h)
        ax = self._ax = fig.add_subplot(1, 1, 1)
        empty = np.zeros(0)
        self._lines = {
            label: (
                ax.plot(empty, empty, label=label, lw=1.5)[0]
                if k < n_series
                else ax.plot(empty, empty, "o", label=label, ms=5)[0]
            )
            for k, label in enumerate(labels)
        }
        ax.set_xlabel("time (s)")
        ax.set_ylabel(self.ylabel)
        ax.set_title("", fontsize=10)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)

    def draw(
        self,
        t_s: NDArray[Any],
        series: dict[str, NDArray[Any]],
        *,
        title: str,
        markers: dict[str, tuple[NDArray[Any], NDArray[Any]]] | None = None,
    ) -> NDArray[np.uint8]:
        """The frame of ``series`` (label -> values over ``t_s``; a shorter series is drawn
        over the first ``len`` times) and ``markers`` (label -> (t, y) dots), as ``(H, W, 3)``
        uint8."""
        markers = markers or {}
        labels = (*series, *markers)
        if self._canvas is None or tuple(self._lines) != labels:
            self._build(labels, len(series))
        data = [(t_s[: len(y)], y) for y in series.values()] + list(markers.values())
        for line, (x, y) in zip(self._lines.values(), data, strict=True):
            line.set_data(x, y)
        ax = self._ax
        ax.relim()
        ax.autoscale_view()
        ax.title.set_text(title)
        self._canvas.draw()
        rgba = np.asarray(self._canvas.buffer_rgba())
        return np.ascontiguousarray(rgba[..., :3])
