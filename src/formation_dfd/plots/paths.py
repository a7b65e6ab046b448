"""Drawing of reference paths (the leader's trajectory of Fig. 4, or any other shape)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from formation_dfd.trajectories.path import PlanarPath

__all__ = ["plot_path"]


def plot_path(path: PlanarPath, ax: Axes | None = None, **line_kwargs: Any) -> Axes:
    """Draw ``path`` in the x–y plane: the polyline, its start and its direction of travel.

    Parameters
    ----------
    path : PlanarPath
        The path; a closed one is drawn with its closing segment.
    ax : matplotlib.axes.Axes, optional
        Axes to draw on. Default: a new figure from ``matplotlib.pyplot``.
    **line_kwargs
        Passed to ``Axes.plot`` for the polyline (default label: ``path.name``).

    Returns
    -------
    matplotlib.axes.Axes
        The axes, with equal scales and axis labels in m.
    """
    if ax is None:
        import matplotlib.pyplot as plt

        _, ax = plt.subplots()
    points = np.vstack((path.vertices, path.vertices[:1])) if path.closed else path.vertices
    line_kwargs.setdefault("label", path.name)
    (line,) = ax.plot(points[:, 0], points[:, 1], **line_kwargs)
    start = path.vertices[0]
    ax.plot(*start, marker="o", color=line.get_color(), linestyle="none")
    # An arrow from the start along the first segment, 8 % of the path's extent long, shows
    # the direction of travel (whatever the length of that segment).
    first = path.vertices[1] - start
    extent = float(np.ptp(path.vertices, axis=0).max())
    ax.annotate(
        "",
        xy=start + 0.08 * extent * first / np.hypot(*first),
        xytext=start,
        arrowprops={"arrowstyle": "->", "color": line.get_color()},
    )
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    return ax
