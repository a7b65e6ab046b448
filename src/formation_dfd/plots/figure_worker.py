"""The figures of ``run --out``, drawn by a process made ready while the run flies.

A results folder's figures cost more than their drawing: the plot modules and Matplotlib take
about 0.5 s to import, and the first figure a process draws pays about 0.3 s more (fonts, the
mathtext parser, the PNG writer). Drawn by the command itself after the flight, all of it
waits for the flight to end, and two processes drawing in turn pay it twice
(``benchmarks/run_out.py``).

A :class:`FigureWorker` is forked as the flight starts, once the command has imported what a
run is made of (it inherits those modules: 0.5 s), so on a second core it imports Matplotlib
and the plot modules and draws two small figures meanwhile (0.75 s), then waits. Nothing it
imports may pull in what only the flight needs: Numba's compiler and SciPy's linear algebra
are imported by the flight's first call, not by any module of a run
(``tests/plots/test_figure_worker.py``), or the worker would be ready after the flight.
When the run is over, :meth:`FigureWorker.hand` gives it the run (pickled, 12 MB for the
paper's, 0.03 s with the transfer) and the folder, before the command writes the folder's
other files; it draws the figures in two processes
(:func:`formation_dfd.plots.two_processes.save_figures`: it forks once more, warm) and says
which it saved. What it did not save (it failed, was killed, or was never made: one core,
``FORMATION_DFD_FORK=0``) this process draws, so the folder is the same either way: the same
PNG bytes.
"""

from __future__ import annotations

import os
import pickle
import signal
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from formation_dfd.forking import Child, can_fork

if TYPE_CHECKING:
    from formation_dfd.plots.two_processes import FigureJob
    from formation_dfd.results.result import SimulationResult

__all__ = ["FigureWorker"]


class FigureWorker:
    """A forked process, made ready now, that draws a run's figures once it is handed the run.

    Use it as a context manager around the flight: on leaving, a worker that was not used (or
    is still drawing after an exception) is killed with the process it forked.

    Parameters
    ----------
    fork : bool, optional
        Fork the worker (default: :func:`formation_dfd.forking.can_fork`). Without one,
        :meth:`save_figures` draws in this process.
    """

    def __init__(self, fork: bool | None = None) -> None:
        if fork is None:
            fork = can_fork()
        self._child: Child | None = Child(_serve, inbox=True) if fork else None
        self._handed: Child | None = None  # handed a run (hand), not yet waited for
        if self._child is not None:
            try:  # its own process group (it makes it too): killed with what it forks
                os.setpgid(self._child.pid, self._child.pid)
            except OSError:
                pass

    @property
    def forked(self) -> bool:
        """Whether a worker process was made (and not yet used or killed)."""
        return self._child is not None

    def save_figures(
        self,
        result: SimulationResult,
        jobs: Sequence[FigureJob],
        out_dir: str | Path,
        dpi: int,
    ) -> dict[str, Path]:
        """Save ``jobs`` (:func:`formation_dfd.plots.run.figure_jobs` of ``result``) as
        ``out_dir/NAME.png`` at ``dpi``; the paths by name, in the order of ``jobs``.

        The worker draws them (it computes the same jobs from the run it is handed); those it
        does not report saved are drawn here. Once only: the worker exits after.
        """
        return self.hand(result, jobs, out_dir, dpi)()

    def hand(
        self,
        result: SimulationResult,
        jobs: Sequence[FigureJob],
        out_dir: str | Path,
        dpi: int,
    ) -> Callable[[], dict[str, Path]]:
        """:meth:`save_figures` in two halves: hand the worker the run now, and return the
        function that waits for it (and draws here what it did not save), so that this process
        can write the rest of the folder meanwhile (``SimulationResult.save``)."""
        out = Path(out_dir)
        child, self._child = self._child, None
        if child is not None:
            try:
                payload = pickle.dumps((result, str(out), dpi), protocol=pickle.HIGHEST_PROTOCOL)
            except Exception:  # a run that does not pickle: drawn here
                _kill(child)
                child = None
            else:
                try:
                    if not child.send(payload):
                        _kill(child)
                        child = None
                except BaseException:
                    _kill(child)
                    raise
        if child is not None:
            self._handed = child  # killed by close() if never waited for

        def finish() -> dict[str, Path]:
            from formation_dfd.plots.two_processes import save_figures

            missing = list(range(len(jobs)))
            if child is not None:
                try:
                    done = set(child.finished(missing))  # nothing, if close() killed it
                except BaseException:
                    _kill(child)
                    raise
                finally:
                    if self._handed is child:
                        self._handed = None
                missing = [k for k in missing if k not in done]
            if missing:
                save_figures([jobs[k] for k in missing], out, dpi)
            return {name: out / f"{name}.png" for name, _, _ in jobs}

        return finish

    def close(self) -> None:
        """Kill the worker if it is still there (not used, handed a run not waited for, or
        interrupted)."""
        for child in (self._child, self._handed):
            if child is not None:
                _kill(child)
        self._child = self._handed = None

    def __enter__(self) -> FigureWorker:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _kill(child: Child) -> None:
    """Kill the worker and the process it forked (its process group), and reap the worker."""
    try:
        os.killpg(child.pid, signal.SIGKILL)
    except OSError:  # not yet its own group, or gone
        pass
    child.kill()


def _serve(report: Callable[[int], None], receive: Callable[[], bytes]) -> None:
    """The worker: get ready, wait for the run, save its figures, report them all."""
    try:
        os.setpgid(0, 0)
    except OSError:
        pass
    _warm_up()
    payload = receive()
    if not payload:
        return
    from formation_dfd.plots.run import figure_jobs
    from formation_dfd.plots.two_processes import save_figures

    result, out_dir, dpi = pickle.loads(payload)
    jobs = figure_jobs(result)
    save_figures(jobs, out_dir, dpi)
    for k in range(len(jobs)):
        report(k)


def _warm_up() -> None:
    """Import what unpickling a run needs and the plot modules, and draw, lay out and save (to
    memory) one small figure: what the first figure of a process pays once (fonts, text
    layout, mathtext, the PNG writer)."""
    import importlib
    import io

    # The modules a run's objects come from (its scenario, detector tables, results), which
    # unpickling it imports otherwise: those of the engine that made it.
    importlib.import_module("formation_dfd.simulation.engine")
    import formation_dfd.plots.detection  # noqa: F401
    from formation_dfd.plots import formation  # chooses Agg, then imports pyplot
    from formation_dfd.plots.canvas import RESULTS_DPI, new_figure

    plt = formation.plt

    fig = new_figure(3.0, 2.0, dpi=RESULTS_DPI)
    ax = fig.subplots()
    ax.plot([0.0, 1.0], [0.0, 1.0], ls="--", label=r"rms of $r_x$, $J_{th}$")
    ax.set_title("t", fontsize=8.5, loc="left")
    ax.set_xlabel("t (s)")
    ax.legend(fontsize=7)
    fig.suptitle("warm-up", fontsize=10)
    fig.savefig(io.BytesIO(), format="png", dpi=RESULTS_DPI)
    fig, ax = plt.subplots(figsize=(3.0, 2.0), layout="constrained")
    ax.plot([0.0, 1.0], [1.0, 0.0], marker="o")
    fig.savefig(io.BytesIO(), format="png", dpi=RESULTS_DPI)
    plt.close(fig)
