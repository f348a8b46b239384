"""What every report's figures share: a headless matplotlib figure at the reports' resolution.

matplotlib is imported by :func:`new_figure`, not here: a report whose figures are up to date
(`scooplab.report.figure_cache`) or that writes no files never pays its ~0.6 s import.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from matplotlib.figure import Figure

DPI = 150


def new_figure(width: float, height: float) -> Figure:
    """A figure of `width` x `height` inches on its own Agg canvas (no pyplot state, no display)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=DPI)
    FigureCanvasAgg(fig)
    return fig
