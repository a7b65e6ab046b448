"""One Matplotlib figure on the Agg canvas, without pyplot state: what the plot modules draw on."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["VEHICLE_COLOURS", "new_figure", "save_png"]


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


def new_figure(width: float, height: float) -> Figure:
    """A constrained-layout figure of ``width`` x ``height`` inches on its own Agg canvas."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def save_png(fig: Figure, path: Path | str, dpi: int = 120) -> Path:
    """Write the figure as PNG; returns the path."""
    out = Path(path)
    fig.savefig(out, dpi=dpi)
    return out
