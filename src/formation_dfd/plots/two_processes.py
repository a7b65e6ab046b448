"""Figures drawn and saved by two processes at once, where the machine has the cores for it.

A run's results folder holds about nine figures, and Matplotlib draws one at a time, on one
core, for about 4 s in all (text measured for the layout, then the Agg rendering): most of what
``formation-dfd run --out`` costs beyond the flight. On a machine with two or more free cores,
:func:`save_figures` forks once, and the two processes take the figures from one queue,
heaviest first, each the next as soon as it is free (longest processing time first, dynamic):
the figures take about half their sum, whatever the weights guessed wrong. A fixed split by
guessed weights left the two shares 1.7 and 2.6 s apart on the paper run (its weights predated
two of its figures); the queue needs the weights only to order the jobs.

The queue is a pipe that holds every job's index as one byte, written whole and closed before
the fork: a read of one byte from a pipe is atomic, so each index goes to exactly one process,
and an empty pipe with no writer reads as the end.

The fork is made only where :func:`formation_dfd.forking.can_fork` says it is safe and pays.
Otherwise, and if the child fails for any reason (an exception, a signal, a crash), this
process draws what the child did not report as saved, so the folder is the same either way:
the same pixels as drawn in turn.
"""

from __future__ import annotations

import gc
import os
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

from formation_dfd.forking import Child, can_fork

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["FigureJob", "heaviest_first", "save_figures"]

# A figure to save: its file name (no suffix), a function that draws it, and a weight (its
# usual drawing and saving time, s, on the README's machine) by which the work is shared out.
FigureJob = tuple[str, Callable[[], "Figure"], float]


def _draw_and_save(job: FigureJob, out_dir: Path, dpi: int) -> Path:
    from formation_dfd.plots.canvas import save_png

    name, draw, _ = job
    fig = draw()  # first: the plot modules choose Matplotlib's backend (Agg) as they load
    try:
        return save_png(fig, out_dir / f"{name}.png", dpi=dpi)
    finally:
        import matplotlib.pyplot as plt

        plt.close(fig)


@contextmanager
def _objects_kept_out_of_collections() -> Iterator[None]:
    """Every object alive now left out of the cyclic collector's passes while the figures are
    drawn (``gc.freeze``), and put back after (``gc.unfreeze``).

    A process that draws a run's figures holds the run, its scenario and Numba's, pydantic's
    and Matplotlib's modules: a few hundred thousand objects that the collector walks at every
    oldest-generation pass, which Matplotlib's many short-lived objects trigger several times a
    figure, and few of them become garbage while the figures are drawn. Left out, the paper
    run's ten figures take 11-19 % less time in one process, and the figures' step of
    ``run --out`` 2.21 -> 1.96 s (``benchmarks/run_out.py``, best of 6). Reference counting
    still frees what is dropped, and the figures' own cycles are collected as before.
    """
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()


def heaviest_first(jobs: Sequence[FigureJob]) -> list[int]:
    """The order in which the queue hands out ``jobs``: heaviest first, ties in list order
    (indices into ``jobs``).

    Examples
    --------
    >>> heaviest_first([("a", None, 0.2), ("b", None, 1.0), ("c", None, 0.2)])
    [1, 0, 2]
    """
    return sorted(range(len(jobs)), key=lambda k: (-jobs[k][2], k))


def _queue(order: Sequence[int]) -> int:
    """A pipe's reading end that holds ``order`` (one byte per index), its writing end closed."""
    read, write = os.pipe()
    try:
        os.write(write, bytes(order))  # at most 255 bytes: far below the pipe's buffer
    finally:
        os.close(write)
    return read


def _take(queue: int) -> int | None:
    """The next index of the queue, or None once it is empty."""
    got = os.read(queue, 1)
    return got[0] if got else None


def save_figures(
    jobs: Sequence[FigureJob], out_dir: str | Path, dpi: int, fork: bool | None = None
) -> dict[str, Path]:
    """Draw every job's figure and save it as ``out_dir/NAME.png`` at ``dpi``; the paths by name,
    in the order of ``jobs``.

    ``fork``: share the work with a forked child (default: :func:`formation_dfd.forking.can_fork`),
    both taking the next job from one queue, heaviest first (:func:`heaviest_first`). The result
    does not depend on it: the child reports each figure it saved, whole, and this process
    draws every figure it did not report.

    Examples
    --------
    >>> import tempfile
    >>> from formation_dfd.plots.canvas import new_figure
    >>> def empty():
    ...     fig = new_figure(2.0, 1.5)
    ...     fig.add_subplot().plot([0, 1], [1, 0])
    ...     return fig
    >>> with tempfile.TemporaryDirectory() as out:
    ...     paths = save_figures([("a", empty, 0.1), ("b", empty, 0.2)], out, dpi=40, fork=False)
    ...     sorted(p.name for p in paths.values())
    ['a.png', 'b.png']
    """
    out = Path(out_dir)
    if fork is None:
        fork = can_fork()
    if len(jobs) > 255:
        raise ValueError(f"{len(jobs)} figures: the queue holds at most 255")
    order = heaviest_first(jobs)
    with _objects_kept_out_of_collections():
        if not (fork and len(jobs) > 1):
            for k in order:
                _draw_and_save(jobs[k], out, dpi)
        else:
            _share(jobs, order, out, dpi)
    return {name: out / f"{name}.png" for name, _, _ in jobs}


def _share(jobs: Sequence[FigureJob], order: Sequence[int], out: Path, dpi: int) -> None:
    """:func:`save_figures` in two processes taking the jobs from one queue in ``order``."""
    queue = _queue(order)
    mine: list[int] = []
    try:

        def child_share(report: Callable[[int], None]) -> None:
            while (k := _take(queue)) is not None:
                _draw_and_save(jobs[k], out, dpi)
                report(k)

        with Child(child_share) as child:
            while (k := _take(queue)) is not None:
                _draw_and_save(jobs[k], out, dpi)
                mine.append(k)
    finally:
        os.close(queue)
    done = set(child.finished(order)) | set(mine)
    for k in order:  # what the child took and did not report saved (it failed): drawn here
        if k not in done:
            _draw_and_save(jobs[k], out, dpi)
