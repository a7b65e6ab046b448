"""The detectors on flight logs: each watcher's residue rms against its threshold, alarms marked."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from formation_dfd.plots.canvas import new_figure, save_png
from formation_dfd.plots.detection import vehicle_colour

if TYPE_CHECKING:
    from formation_dfd.workflows.detect import TelemetryDetection
    from formation_dfd.workflows.telemetry_thresholds import TelemetryThresholds

__all__ = ["plot_block_peaks", "plot_residues", "plot_telemetry_identification"]


def plot_residues(result: TelemetryDetection, path: str | Path) -> Path:
    """One panel per (log, watcher): the rms of r_x (solid) and r_y (dashed) of each vehicle
    it watches (its colour), J_th dotted, each alarm a marker labelled with its time; where
    the plan channel ran (a formation file with a ``[plan]``), a panel below it of the plan
    channel's ``|r|`` (m/s; ``|r − r̄|`` with a fault-free template) against its threshold
    (dotted: J_v on the legs, J_c at the corners), its alarms marked."""
    panels = sorted({(log, w, "rms") for log, w, _ in result.traces})
    panels += sorted({(log, w, "plan") for log, w, _ in result.plan_traces})
    panels.sort(key=lambda p: (p[0], p[1], p[2] == "plan"))
    fig = new_figure(8.0, 1.9 * max(len(panels), 1) + 0.6)
    axes = fig.subplots(max(len(panels), 1), 1, squeeze=False)[:, 0]
    names = _log_names(sorted({log for log, _, _ in panels}))
    for ax, (log, w, channel) in zip(axes, panels, strict=False):
        if channel == "rms":
            _rms_panel(ax, result, log, w)
        else:
            _plan_panel(ax, result, log, w)
        for a in result.alarms:
            if (a["log"], a["watcher"]) == (log, w) and (a["channel"] == "plan") == (
                channel == "plan"
            ):
                ax.plot(a["time_s"], a["size_m"], "v", color="k", ms=6)
                ax.annotate(
                    f"{a['time_s']:.2f} s",
                    (a["time_s"], a["size_m"]),
                    xytext=(4, 4),
                    textcoords="offset points",
                    fontsize=7,
                )
        name = names[log]
        what = "plan channel" if channel == "plan" else "residue"
        ax.set_title(f"{name}: watcher {w}, {what}", fontsize=9, loc="left")
        ax.tick_params(labelsize=7.5)
        ax.grid(True, color="0.92", lw=0.6)
        ax.legend(fontsize=6.5, ncols=3, loc="upper left", framealpha=0.9)
        ax.set_ylim(bottom=0.0)
    axes[-1].set_xlabel("t (s)", fontsize=8)
    if not panels:
        axes[0].text(0.5, 0.5, "no watcher had samples", ha="center", transform=axes[0].transAxes)
    title = "Residue rms on the logs, against J_th (▼ alarm)"
    if result.plan_traces:
        size = "|r − r̄|" if result.plan_template else "|r|"
        title = f"Residue rms against J_th, plan channel {size} against its threshold (▼ alarm)"
    fig.suptitle(title, fontsize=10)
    return save_png(fig, path, dpi=110)


def _log_names(logs: list[str]) -> dict[str, str]:
    """Each log's label: its file name, with its folder where that alone does not tell it
    (a run's ``traces.nc``, or several logs of one name such as the peer flights'
    ``telemetry.csv``)."""
    bare = [Path(log).name for log in logs]
    return {
        log: f"{Path(log).parent.name}/{name}"
        if name == "traces.nc" or bare.count(name) > 1
        else name
        for log, name in zip(logs, bare, strict=True)
    }


def _rms_panel(ax, result: TelemetryDetection, log: str, w: int) -> None:
    for (lg, ww, j), (t, rms, threshold) in sorted(result.traces.items()):
        if (lg, ww) != (log, w):
            continue
        colour = vehicle_colour(j)
        ax.plot(t, rms[:, 0], color=colour, lw=0.9, label=f"{j}: rms r_x")
        ax.plot(t, rms[:, 1], color=colour, lw=0.9, ls="--", label=f"{j}: rms r_y")
        ax.axhline(threshold, color=colour, lw=0.8, ls=":", label=f"{j}: J_th")
    ax.set_ylabel("rms (m)", fontsize=8)


def _plan_panel(ax, result: TelemetryDetection, log: str, w: int) -> None:
    import numpy as np

    top = 0.0
    what = "|r − r̄|" if result.plan_template else "|r|"  # r̄: the fault-free template
    for (lg, ww, j), (t, size, threshold) in sorted(result.plan_traces.items()):
        if (lg, ww) != (log, w):
            continue
        colour = vehicle_colour(j)
        ax.plot(t, size, color=colour, lw=0.9, label=f"{j}: {what}")
        ax.plot(t, threshold, color=colour, lw=0.9, ls=":", label=f"{j}: threshold")
        finite = np.concatenate([size[np.isfinite(size)], threshold[np.isfinite(threshold)]])
        top = max(top, float(finite.max()) if finite.size else 0.0)
    ax.set_ylabel(f"{what} (m/s)", fontsize=8)
    if top > 0.0:  # headroom for the legend above the traces
        ax.set_ylim(top=1.35 * top)


def plot_telemetry_identification(payload: dict, path: str | Path) -> Path:
    """ω and ξ of each follower fitted to flight logs: every flight's fit (dots), their mean
    (a bar), the polytope (shaded); and the (ω, ξ) plane with the polytope's box."""
    from matplotlib.patches import Rectangle

    fig = new_figure(10.0, 3.6)
    ax_w, ax_z, ax_p = fig.subplots(1, 3)
    box = payload["polytope"]
    (w0, w1), (x0, x1) = box["omega"], box["xi"]
    vehicles = [f["vehicle"] for f in payload["vehicles"]]
    lo, hi = min(vehicles) - 0.5, max(vehicles) + 0.5
    shade = {"color": "#0072B2", "alpha": 0.12, "lw": 0}
    ax_w.fill_between([lo, hi], w0, w1, **shade, label="polytope")
    ax_z.fill_between([lo, hi], x0, x1, **shade)
    ax_p.add_patch(Rectangle((w0, x0), w1 - w0, x1 - x0, **shade))
    for f in payload["vehicles"]:
        v, colour = f["vehicle"], vehicle_colour(f["vehicle"])
        flights = [g for g in f["flights"] if not g["at_bound"] and g["success"]]
        for ax, key in ((ax_w, "omega"), (ax_z, "xi")):
            ax.plot([v] * len(flights), [g[key] for g in flights], "o", color=colour, ms=3.5)
            ax.plot([v - 0.25, v + 0.25], [f[key]] * 2, color=colour, lw=2.0)
        ax_p.plot([g["omega"] for g in flights], [g["xi"] for g in flights], "o", color=colour)
        ax_p.annotate(str(v), (f["omega"], f["xi"]), xytext=(4, 3), textcoords="offset points")
    ax_p.plot(*box["nominal"], "+", color="k", ms=9, label="nominal")
    for ax, label in ((ax_w, r"$\omega$ (rad/s)"), (ax_z, r"$\xi$")):
        ax.set_xticks(vehicles)
        ax.set_xlabel("follower", fontsize=8)
        ax.set_ylabel(label, fontsize=8)
    ax_w.legend(fontsize=7, loc="upper right")
    ax_p.legend(fontsize=7, loc="best")
    ax_p.set_xlabel(r"$\omega$ (rad/s)", fontsize=8)
    ax_p.set_ylabel(r"$\xi$", fontsize=8)
    ax_p.margins(0.15)
    for ax in (ax_w, ax_z, ax_p):
        ax.tick_params(labelsize=7.5)
        ax.grid(True, color="0.92", lw=0.6)
    n = len(payload["flights"])
    fig.suptitle(
        f"Eq. (1) fitted to {n} flight log{'s' if n > 1 else ''}: each flight (dots), their "
        "mean (bar), the polytope (shaded)",
        fontsize=9.5,
    )
    return save_png(fig, path, dpi=110)


def plot_block_peaks(result: TelemetryThresholds, path: str | Path) -> Path:
    """Each block's peak relative to its pair's scale (dots, a colour per watched vehicle),
    the block's largest (line), the Gumbel factor c (J_th = c x scale), and where the fit's
    blocks end and the held-out ones begin."""
    import numpy as np

    doc = result.document
    scales = {(q["watcher"], q["watched"]): q["scale_m"] for q in doc["pairs"]}
    fig = new_figure(8.0, 3.6)
    ax = fig.subplots(1, 1)
    blocks = np.arange(result.peaks.shape[0])
    largest = np.full(blocks.size, np.nan)
    for q, pair in enumerate(result.pairs):
        if pair not in scales:
            continue
        rel = result.peaks[:, q] / scales[pair]
        largest = np.fmax(largest, rel)
        ax.plot(blocks, rel, "o", ms=3, color=vehicle_colour(pair[1]), alpha=0.7)
    ax.plot([], [], "o", ms=3, color="0.5", label="a pair's peak (colour: the watched vehicle)")
    ax.plot(blocks, largest, color="0.3", lw=1.0, label="largest of the block (M_b)")
    factor = doc["run_level"]["factor"]
    ax.axhline(factor, color="#0072B2", lw=2.0, label=f"Gumbel factor c = {factor:.3f}")
    n_fit = doc["validation"]["fit_blocks"]
    ax.axvline(n_fit - 0.5, color="0.5", ls="--", lw=0.9)
    ax.text(  # at the top: the legend holds the lower right
        n_fit - 0.4,
        0.97,
        " the split's check →",
        fontsize=7.5,
        va="top",
        color="0.35",
        transform=ax.get_xaxis_transform(),
    )
    for b in np.flatnonzero(np.diff(result.block_flight)) + 1:
        ax.axvline(b - 0.5, color="0.85", lw=0.6)
    ax.set_xlabel(f"block of {doc['block_s']:g} s (flights in order, thin lines between)")
    ax.set_ylabel("peak rms / pair's scale", fontsize=8)
    ax.set_ylim(bottom=0.0, top=max(factor, float(np.nanmax(largest))) * 1.15)
    ax.grid(True, color="0.92", lw=0.6)
    ax.tick_params(labelsize=7.5)
    ax.legend(fontsize=7, loc="lower right")
    fig.suptitle(
        f"Fault-free block peaks: {doc['false_alarm_rate']:g} per {doc['false_alarm_rate_per']}"
        f" = {doc['rate_per_block']:.2g} per block",
        fontsize=9.5,
    )
    return save_png(fig, path, dpi=110)


def plot_plan_template(document: dict, path: str | Path) -> Path:
    """The plan channel's fault-free template of a ``thresholds --telemetry`` document
    (``plan.template``): per pair, the mean residue r̄ (m/s) along the watched vehicle's plan,
    x and y, ± the samples' spread about it (what is left to the threshold), the plan's
    corners, and where no calibration flight went (shaded: interpolated)."""
    import numpy as np

    template = document["plan"]["template"]
    pairs = template["pairs"]
    fig = new_figure(8.0, 1.2 + 1.6 * len(pairs))
    axes = np.atleast_1d(fig.subplots(len(pairs), 1, sharex=True, squeeze=False)[:, 0])
    # Two axes, two hues far apart (Okabe-Ito blue and vermilion), so the template's x and y
    # read apart; the pair is in the panel's title, not in a colour.
    hues = {"x": "#0072B2", "y": "#D55E00"}
    for ax, row in zip(axes, pairs, strict=True):
        mean = np.asarray(row["mean_m_s"])
        spread = np.asarray(row["spread_m_s"])
        samples = np.asarray(row["samples"])
        bin_m = row["bin_m"]
        arc = (np.arange(mean.shape[0]) + 0.5) * bin_m
        for a, name in enumerate("xy"):
            ax.fill_between(
                arc,
                mean[:, a] - spread[:, a],
                mean[:, a] + spread[:, a],
                color=hues[name],
                alpha=0.15,
                lw=0,
            )
            ax.plot(arc, mean[:, a], color=hues[name], lw=1.0, label=f"r̄_{name} ± spread")
        empty = samples == 0
        ax.fill_between(
            arc,
            0,
            1,
            where=empty,
            step="mid",
            color="0.88",
            lw=0,
            transform=ax.get_xaxis_transform(),
            label="not flown (interpolated)",
        )
        for c in template["corners_m"]:
            ax.axvline(c, color="0.45", ls=":", lw=0.9)
        ax.axhline(0.0, color="0.6", lw=0.6)
        ax.set_title(
            f"{row['watcher']} watching {row['watched']}: {int(samples.sum())} samples",
            fontsize=8.5,
            loc="left",
        )
        ax.set_ylabel("m/s", fontsize=8)
        ax.tick_params(labelsize=7.5)
        ax.grid(True, color="0.94", lw=0.6)
    axes[0].legend(fontsize=7, loc="upper left", ncols=3)
    axes[-1].set_xlabel(
        "watched vehicle's arc on its plan (m); dotted: the plan's corners", fontsize=8
    )
    fig.suptitle(
        f"The plan channel's fault-free template: mean residue along the plan in bins of "
        f"{template['bin_m']:g} m, from {len(document['flights'])} flights",
        fontsize=9.5,
    )
    return save_png(fig, path, dpi=110)
