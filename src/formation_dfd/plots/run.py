"""The standard figures of one run: what ``formation-dfd run --out`` draws.

Paths, spacing errors, altitude, spacing along the string and snapshots
(:mod:`formation_dfd.plots.formation`); with detectors, the residue rms against the thresholds,
the paper's Fig. 6 and Fig. 7 (:mod:`formation_dfd.plots.detection`).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from formation_dfd.results.result import SimulationResult

__all__ = ["plot_run"]


def plot_run(result: SimulationResult, out_dir: str | Path | None = None) -> dict[str, Any]:
    """Draw the standard figures of a run.

    Without ``out_dir``: returns the Matplotlib figures by name. With it: saves them as
    ``out_dir/NAME.png``, closes them and returns the paths by name.

    With detectors, also ``residue_rms`` (every watcher's residue rms, thresholds, faults
    and alarms), ``fig6`` (the paper's Fig. 6, when vehicles 3 and 7 both watch someone)
    and ``recovery_paths`` (Fig. 7, when the run has a fault or a recovery).
    """
    import matplotlib.pyplot as plt

    from formation_dfd.plots import formation as fplots
    from formation_dfd.plots.canvas import save_png

    figs = {
        "paths": fplots.plot_paths(result),
        "spacing_error": fplots.plot_spacing_error(result),
        "altitude": fplots.plot_altitude(result),
        "spacing_along_string": fplots.plot_spacing_along_string(result),
        "snapshots": fplots.plot_snapshots(result),
    }
    if result.detection is not None and len(result.time):
        from formation_dfd.plots import detection as dplots

        watchers = set(np.flatnonzero(np.any(result.traces.watched >= 0, axis=(0, 2))) + 1)
        if watchers:
            figs["residue_rms"] = dplots.plot_residue_rms(result)
        if {3, 7} <= watchers:
            figs["fig6"] = dplots.plot_fig6(result)
        if result.detection.recoveries or any(
            f.time <= result.time[-1] for f in result.scenario.faults
        ):
            figs["recovery_paths"] = dplots.plot_recovery_paths(result)
    if out_dir is None:
        return figs
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    paths = {}
    for name, fig in figs.items():
        paths[name] = Path(out_dir) / f"{name}.png"
        save_png(fig, paths[name], dpi=110)  # savefig's pixels, laid out in one pass
        plt.close(fig)
    return paths
