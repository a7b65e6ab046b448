"""Figures drawn and saved by two processes at once, where the machine has the cores for it.

A run's results folder holds about seven figures, and Matplotlib draws one at a time, on one
core, for 2-3 s in all (text measured for the layout, then the Agg rendering): most of what
``formation-dfd run --out`` costs beyond the flight. On a machine with two or more free cores,
:func:`save_figures` forks once: the child draws and saves one share of the figures while this
process draws the other, so the figures take about the time of the larger share.

The fork is made only where :func:`formation_dfd.forking.can_fork` says it is safe and pays.
Otherwise, and if the child fails for any reason (an exception, a signal, a crash), this
process draws what the child did not report as saved, so the folder is the same either way:
the same pixels as drawn in turn.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from formation_dfd.forking import Child, can_fork

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["FigureJob", "save_figures", "shares"]

# A figure to save: its file name (no suffix), a function that draws it, and a weight (its
# usual drawing and saving time, s, on the README's machine) by which the work is shared out.
FigureJob = tuple[str, Callable[[], "Figure"], float]


def shares(jobs: Sequence[FigureJob]) -> tuple[list[int], list[int]]:
    """Split ``jobs`` into two shares of about equal weight (heaviest first, each to the lighter
    share); indices into ``jobs``, the second share for the child."""
    mine: list[int] = []
    theirs: list[int] = []
    load = [0.0, 0.0]
    for k in sorted(range(len(jobs)), key=lambda k: -jobs[k][2]):
        side = 0 if load[0] <= load[1] else 1
        (mine if side == 0 else theirs).append(k)
        load[side] += jobs[k][2]
    return sorted(mine), sorted(theirs)


def _draw_and_save(job: FigureJob, out_dir: Path, dpi: int) -> Path:
    from formation_dfd.plots.canvas import save_png

    name, draw, _ = job
    fig = draw()  # first: the plot modules choose Matplotlib's backend (Agg) as they load
    try:
        return save_png(fig, out_dir / f"{name}.png", dpi=dpi)
    finally:
        import matplotlib.pyplot as plt

        plt.close(fig)


def save_figures(
    jobs: Sequence[FigureJob], out_dir: str | Path, dpi: int, fork: bool | None = None
) -> dict[str, Path]:
    """Draw every job's figure and save it as ``out_dir/NAME.png`` at ``dpi``; the paths by name,
    in the order of ``jobs``.

    ``fork``: share the work with a forked child (default: :func:`formation_dfd.forking.can_fork`).
    The result does not depend on it: the child reports each figure it saved, whole, and this
    process draws every figure it did not report.
    """
    out = Path(out_dir)
    if fork is None:
        fork = can_fork()
    mine, theirs = shares(jobs) if fork and len(jobs) > 1 else (list(range(len(jobs))), [])
    missing = list(theirs)
    if theirs:

        def child_share(report: Callable[[int], None]) -> None:
            for k in theirs:
                _draw_and_save(jobs[k], out, dpi)
                report(k)

        with Child(child_share) as child:
            for k in mine:
                _draw_and_save(jobs[k], out, dpi)
        done = set(child.finished(theirs))
        missing = [k for k in theirs if k not in done]
    else:
        for k in mine:
            _draw_and_save(jobs[k], out, dpi)
    for k in missing:  # the child's share where it did not finish: drawn here
        _draw_and_save(jobs[k], out, dpi)
    return {jobs[k][0]: out / f"{jobs[k][0]}.png" for k in range(len(jobs))}
