"""One Matplotlib figure on the Agg canvas, without pyplot state: what the plot modules draw on.

A figure whose labels are placed by measuring it (:func:`laid_out`, then
:func:`keep_layout`) is laid out once for them and keeps that layout: saving it renders it
without laying it out again, unless a label reached past the room the layout had made.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from matplotlib.artist import Artist
    from matplotlib.backend_bases import RendererBase
    from matplotlib.figure import Figure

__all__ = ["RESULTS_DPI", "VEHICLE_COLOURS", "keep_layout", "laid_out", "new_figure", "save_png"]

# The figures of a results folder are saved at this resolution (SimulationResult.plot); those
# measured to place their labels are drawn at it, so that they are measured as they are saved.
RESULTS_DPI = 110


# Tol's muted scheme, ordered so that neighbours in a string (the vehicles a watcher sees
# together) differ in hue and lightness, and the palest (cyan, sand) go to the tail of the
# paper's string, which only vehicle 9 watches (8) or nobody (9).
VEHICLE_COLOURS = (
    "#332288",  # indigo
    "#CC6677",  # rose
    "#117733",  # green
    "#44AA99",  # teal
    "#AA4499",  # purple
    "#882255",  # wine
    "#999933",  # olive
    "#88CCEE",  # cyan
    "#DDCC77",  # sand
)


def new_figure(width: float, height: float, dpi: float | None = None) -> Figure:
    """A constrained-layout figure of ``width`` x ``height`` inches on its own Agg canvas
    (``dpi``: Matplotlib's default, 100, if not given)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained", dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def laid_out(fig: Figure) -> RendererBase:
    """Lay ``fig`` out (its layout engine) without rendering it; the renderer that measures it.

    What placing labels needs (the axes where they will be, text sizes in pixels at the
    figure's dpi); rendering is left to ``savefig``.
    """
    fig.draw_without_rendering()
    return fig.canvas.get_renderer()


def keep_layout(fig: Figure, added: Iterable[Artist], renderer: RendererBase) -> None:
    """Fix the layout of ``fig``, laid out by :func:`laid_out` before ``added`` were drawn on it.

    If every added artist lies inside the frame of its axes, the layout has its room already
    (an axes' frame is inside what the layout keeps clear for it): it stays. Otherwise the
    figure is laid out again, around them, as ``savefig`` would have done. Either way the
    layout engine is then switched off, so that saving renders the figure as it is laid out
    now (the labels were placed for this layout; a resize would not move them either).
    """
    inside = True
    for artist in added:
        ax = artist.axes
        box = artist.get_window_extent(renderer)
        frame = ax.bbox if ax is not None else fig.bbox
        if not (
            frame.x0 <= box.x0 and box.x1 <= frame.x1 and frame.y0 <= box.y0 and box.y1 <= frame.y1
        ):
            inside = False
            break
    if not inside:
        fig.draw_without_rendering()
    fig.set_layout_engine("none")


def save_png(fig: Figure, path: Path | str, dpi: int = 120) -> Path:
    """Write the figure as PNG; returns the path."""
    out = Path(path)
    fig.savefig(out, dpi=dpi)
    return out
