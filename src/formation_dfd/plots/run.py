"""The standard figures of one run: what ``formation-dfd run --out`` draws.

Paths, spacing errors, altitude, spacing along the string and snapshots
(:mod:`formation_dfd.plots.formation`); with detectors, the residue rms against the thresholds,
the paper's Fig. 6 and Fig. 7 (:mod:`formation_dfd.plots.detection`).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from formation_dfd.plots.canvas import RESULTS_DPI

if TYPE_CHECKING:
    from formation_dfd.plots.figure_worker import FigureWorker
    from formation_dfd.plots.two_processes import FigureJob
    from formation_dfd.results.result import SimulationResult

__all__ = ["figure_jobs", "plot_run"]


def plot_run(
    result: SimulationResult,
    out_dir: str | Path | None = None,
    *,
    worker: FigureWorker | None = None,
) -> dict[str, Any]:
    """Draw the standard figures of a run.

    Without ``out_dir``: returns the Matplotlib figures by name. With it: saves them as
    ``out_dir/NAME.png``, closes them and returns the paths by name.

    With detectors, also ``residue_rms`` (every watcher's residue rms, thresholds, faults
    and alarms), ``fig6`` (the paper's Fig. 6, when vehicles 3 and 7 both watch someone),
    ``plan_residue`` (the plan channel against its thresholds, when it runs),
    ``self_check`` (each vehicle's check of itself with its IMU, when it has one and the check
    is on) and ``recovery_paths`` (Fig. 7, when the run has a fault or a recovery).

    Parameters
    ----------
    result : SimulationResult
        A run of :func:`formation_dfd.simulate`.
    out_dir : path, optional
        Folder of the PNG files (created if missing).
    worker : FigureWorker, optional
        A process made ready beforehand (:mod:`formation_dfd.plots.figure_worker`) that draws
        them; the same files either way.

    Returns
    -------
    dict
        Name -> :class:`matplotlib.figure.Figure` (no ``out_dir``), or name -> path of its
        PNG file.

    Examples
    --------
    >>> import formation_dfd as fd
    >>> scenario = fd.load_scenario("paper").override(n_vehicles=2, duration=2.0, faults=[])
    >>> figures = fd.plot_run(fd.simulate(scenario, seed=1))
    >>> sorted(figures)[:4]
    ['altitude', 'paths', 'plan_residue', 'residue_rms']
    >>> import matplotlib.pyplot as plt
    >>> plt.close("all")
    """
    jobs = figure_jobs(result)
    if out_dir is None:
        return {name: draw() for name, draw, _ in jobs}
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    if worker is not None:
        return worker.save_figures(result, jobs, out_dir, dpi=RESULTS_DPI)
    from formation_dfd.plots.two_processes import save_figures

    return save_figures(jobs, out_dir, dpi=RESULTS_DPI)  # savefig's pixels, laid out in one pass


def figure_jobs(result: SimulationResult) -> list[FigureJob]:
    """The standard figures of ``result`` (:func:`plot_run`), each as a job of
    :func:`formation_dfd.plots.two_processes.save_figures`: its name, a function that draws
    it, and the time it usually takes to draw and save, by which two processes order them
    (heaviest first). The times are those of ``python benchmarks/run_out.py`` on the paper run
    (the README's machine, idle, draw plus save, warm); only their order matters.

    Only NumPy is needed to list them: the plot modules, and Matplotlib with them, are
    imported by the first figure a process draws.
    """
    jobs: list[FigureJob] = [
        ("paths", _figure("formation", "plot_paths", result), 0.19),
        ("spacing_error", _figure("formation", "plot_spacing_error", result), 0.32),
        ("altitude", _figure("formation", "plot_altitude", result), 0.24),
        ("spacing_along_string", _figure("formation", "plot_spacing_along_string", result), 0.18),
        ("snapshots", _figure("formation", "plot_snapshots", result), 0.65),
    ]
    if result.detection is not None and len(result.time):
        watchers = set(np.flatnonzero(np.any(result.traces.watched >= 0, axis=(0, 2))) + 1)
        if watchers:
            jobs.append(("residue_rms", _figure("detection", "plot_residue_rms", result), 0.96))
        if {3, 7} <= watchers:
            jobs.append(("fig6", _figure("detection", "plot_fig6", result), 0.32))
        if np.isfinite(result.traces.plan_residue).any():
            jobs.append(("plan_residue", _figure("detection", "plot_plan_residue", result), 1.2))
        sc = result.scenario
        if sc.sensors.imu.enabled and sc.detection.self_check_limit > 0 and not sc.sensors.ideal:
            jobs.append(("self_check", _figure("detection", "plot_self_check", result), 0.23))
        if result.detection.recoveries or any(
            f.time <= result.time[-1] for f in result.scenario.faults
        ):
            jobs.append(
                ("recovery_paths", _figure("detection", "plot_recovery_paths", result), 0.3)
            )
    return jobs


def _figure(module: str, function: str, result: SimulationResult) -> Callable[[], Any]:
    """A function that draws ``formation_dfd.plots.MODULE.FUNCTION(result)``, importing it then."""

    def draw() -> Any:
        return getattr(importlib.import_module(f"formation_dfd.plots.{module}"), function)(result)

    return draw
