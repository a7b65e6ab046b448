"""The detectors on flight logs: each watcher's residue rms against its threshold, alarms marked."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from formation_dfd.plots.canvas import new_figure, save_png
from formation_dfd.plots.detection import vehicle_colour

if TYPE_CHECKING:
    from formation_dfd.workflows.detect import TelemetryDetection

__all__ = ["plot_residues"]


def plot_residues(result: TelemetryDetection, path: str | Path) -> Path:
    """One panel per (log, watcher): the rms of r_x (solid) and r_y (dashed) of each vehicle
    it watches (its colour), J_th dotted, each alarm a marker labelled with its time."""
    panels = sorted({(log, w) for log, w, _ in result.traces})
    fig = new_figure(8.0, 1.9 * max(len(panels), 1) + 0.6)
    axes = fig.subplots(max(len(panels), 1), 1, squeeze=False)[:, 0]
    for ax, (log, w) in zip(axes, panels, strict=False):
        for (lg, ww, j), (t, rms, threshold) in sorted(result.traces.items()):
            if (lg, ww) != (log, w):
                continue
            colour = vehicle_colour(j)
            ax.plot(t, rms[:, 0], color=colour, lw=0.9, label=f"{j}: rms r_x")
            ax.plot(t, rms[:, 1], color=colour, lw=0.9, ls="--", label=f"{j}: rms r_y")
            ax.axhline(threshold, color=colour, lw=0.8, ls=":", label=f"{j}: J_th")
        for a in result.alarms:
            if (a["log"], a["watcher"]) == (log, w):
                ax.plot(a["time_s"], a["size_m"], "v", color="k", ms=6)
                ax.annotate(
                    f"{a['time_s']:.2f} s",
                    (a["time_s"], a["size_m"]),
                    xytext=(4, 4),
                    textcoords="offset points",
                    fontsize=7,
                )
        ax.set_title(f"{Path(log).name}: watcher {w}", fontsize=9, loc="left")
        ax.set_ylabel("rms (m)", fontsize=8)
        ax.tick_params(labelsize=7.5)
        ax.grid(True, color="0.92", lw=0.6)
        ax.legend(fontsize=6.5, ncols=3, loc="upper left", framealpha=0.9)
        ax.set_ylim(bottom=0.0)
    axes[-1].set_xlabel("t (s)", fontsize=8)
    if not panels:
        axes[0].text(0.5, 0.5, "no watcher had samples", ha="center", transform=axes[0].transAxes)
    fig.suptitle("Residue rms on the logs, against J_th (▼ alarm)", fontsize=10)
    return save_png(fig, path, dpi=110)
