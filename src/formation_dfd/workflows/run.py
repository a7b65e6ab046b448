"""A run's results folder as a job: data and figures, written whole or not at all."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from formation_dfd.plots.figure_worker import FigureWorker
    from formation_dfd.results.result import SimulationResult

__all__ = ["save_run"]


def save_run(
    result: SimulationResult,
    out_dir: str | Path,
    *,
    figures: bool = True,
    worker: FigureWorker | None = None,
) -> Path:
    """Write a run's folder: ``summary.json``, ``scenario.json``, ``traces.nc`` and the figures.

    Parameters
    ----------
    result : SimulationResult
        A run of :func:`formation_dfd.simulate`.
    out_dir : path
        Replaced only if it is empty or an earlier results folder; written whole or not at all.
    figures : bool
        Also draw the PNG figures of :func:`formation_dfd.plots.run.plot_run`.
    worker : FigureWorker, optional
        Draws them: a process made ready before the flight
        (:class:`formation_dfd.plots.figure_worker.FigureWorker`, what ``run --out`` does);
        the same files either way.

    Returns
    -------
    Path
        The folder, resolved.

    Raises
    ------
    OutputFolderError
        If ``out_dir`` is a file, holds other files, or cannot be created.

    Examples
    --------
    >>> import formation_dfd as fd
    >>> scenario = fd.load_scenario("paper").override(n_vehicles=2, duration=2.0, faults=[])
    >>> folder = fd.save_run(fd.simulate(scenario, seed=1), "run", figures=False)
    >>> sorted(p.name for p in folder.iterdir())
    [...'scenario.json', 'summary.json', 'traces.nc'...]
    """
    draw = None
    if figures and worker is not None:
        from formation_dfd.plots.canvas import RESULTS_DPI
        from formation_dfd.plots.run import figure_jobs

        def draw(run: SimulationResult, folder: Path) -> object:
            # Handed over now, waited for once the other files are written (result.save).
            return worker.hand(run, figure_jobs(run), folder, dpi=RESULTS_DPI)

    elif figures:
        from formation_dfd.plots.run import plot_run

        def draw(run: SimulationResult, folder: Path) -> object:
            return plot_run(run, folder)

    return result.save(out_dir, draw=draw)
