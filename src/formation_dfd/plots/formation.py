"""Figures of a simulation run: paths, spacing errors, altitude, spacing along the string."""

from __future__ import annotations

from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from formation_dfd.results.result import SimulationResult


def _faulty(result: SimulationResult) -> set[int]:
    return {f.vehicle for f in result.scenario.faults}


def plot_paths(result: SimulationResult) -> Figure:
    """Planar paths of all vehicles (Fig. 4 / Fig. 7 of the paper), with the reference."""
    from formation_dfd.trajectories.path import reference

    fig, ax = plt.subplots(figsize=(7, 7), layout="constrained")
    ref, _ = reference(result.scenario.path(), result.time)
    ax.plot(ref[:, 0], ref[:, 1], color="0.6", lw=3, alpha=0.5, label="reference")
    faulty = _faulty(result)
    cmap = plt.get_cmap("viridis")
    n = result.scenario.n_vehicles
    for v in range(n):
        xy = result.traces.state[:, v, :2]
        style = "--" if v + 1 in faulty else "-"
        ax.plot(xy[:, 0], xy[:, 1], style, color=cmap(v / max(n - 1, 1)), lw=1, label=f"{v + 1}")
        ax.plot(xy[-1, 0], xy[-1, 1], "o", color=cmap(v / max(n - 1, 1)), ms=3)
    # Frame the reference and the healthy vehicles; a faulty vehicle that flies away is
    # clipped, and where it went is written at the edge.
    healthy = [v for v in range(n) if v + 1 not in faulty] or list(range(n))
    pts = np.vstack([ref, *(result.traces.state[:, v, :2] for v in healthy)])
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    pad = 0.08 * max(hi - lo) + 2.0
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    # Equal axes: size the figure to the frame's shape rather than leaving blank bands.
    width, height = hi - lo + 2 * pad
    fig.set_size_inches(8.0, float(np.clip(8.0 * height / width + 0.8, 3.5, 9.0)))
    for v in sorted(faulty):
        end = result.traces.state[-1, v - 1, :2]
        if np.all(np.isfinite(end)) and (np.any(end < lo - pad) or np.any(end > hi + pad)):
            ax.annotate(
                f"{v} ends at ({end[0]:.0f}, {end[1]:.0f}) m",
                xy=(0.02, 0.02 + 0.05 * sorted(faulty).index(v)),
                xycoords="axes fraction",
                fontsize=8,
                color="r",
            )
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal")
    ax.set_title(f"Planar paths, scenario {result.scenario.name} (dashed: faulty)")
    if n <= 12:
        ax.legend(fontsize=7, ncol=2, title="vehicle")
    return fig


def plot_spacing_error(result: SimulationResult) -> Figure:
    """Spacing error of every follower over time; faults marked."""
    fig, ax = plt.subplots(figsize=(9, 4))
    err = result.spacing_error()
    cmap = plt.get_cmap("viridis")
    n = result.scenario.n_vehicles
    leaders = result.traces.links[0, :, 0] < 0
    for v in range(n):
        if leaders[v]:
            continue
        ax.plot(result.time, err[:, v], color=cmap(v / max(n - 1, 1)), lw=0.8, label=f"{v + 1}")
    for f in result.scenario.faults:
        ax.axvline(f.time, color="r", ls=":", lw=1)
    ax.set_yscale("log")
    ax.set_ylim(1e-3, None)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("spacing error (m)")
    ax.set_title("Distance to where Eq. (A4) puts each follower (dotted: faults)")
    if n <= 12:
        ax.legend(fontsize=7, ncol=4)
    fig.tight_layout()
    return fig


def plot_altitude(result: SimulationResult) -> Figure:
    """Altitude −z of every vehicle over time."""
    fig, ax = plt.subplots(figsize=(9, 3.5))
    cmap = plt.get_cmap("viridis")
    n = result.scenario.n_vehicles
    for v in range(n):
        ax.plot(result.time, -result.traces.state[:, v, 2], color=cmap(v / max(n - 1, 1)), lw=0.8)
    ax.axhline(-result.scenario.guidance.altitude, color="k", ls=":", lw=1, label="z_t")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("altitude −z (m)")
    ax.set_title("Altitude")
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def plot_spacing_along_string(result: SimulationResult) -> Figure:
    """Mean and max spacing error against position in the string (healthy samples)."""
    stats = result.spacing_statistics()
    ids = [int(k) for k in stats if stats[k]["mean"] is not None]
    means = [stats[str(i)]["mean"] for i in ids]
    maxes = [stats[str(i)]["max"] for i in ids]
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.bar(np.array(ids) - 0.2, means, width=0.4, label="mean")
    ax.bar(np.array(ids) + 0.2, maxes, width=0.4, label="max")
    ax.set_xlabel("vehicle (position in the string)")
    ax.set_ylabel("spacing error (m)")
    ax.set_title("Spacing error along the string (after 60 s, healthy links)")
    ax.set_xticks(ids)
    ax.legend()
    fig.tight_layout()
    return fig


PAPER_SNAPSHOT_TIMES = (120.0, 160.0, 175.0, 260.0)  # s, the instants of the paper's Fig. 8


def plot_snapshots(
    result: SimulationResult, times: tuple[float, ...] = PAPER_SNAPSHOT_TIMES
) -> Figure:
    """Formation snapshots (the paper's Fig. 8): positions, sensing links and course arrows.

    Times beyond the run are skipped. Each panel frames every vehicle not yet faulty (square,
    at least 6 m wide); a faulty vehicle outside the frame is drawn as an arrow on the frame's
    edge pointing to it, labelled with its distance.
    """
    times = tuple(t for t in times if t <= result.time[-1]) or (float(result.time[-1]),)
    fig, axes = plt.subplots(
        1, len(times), figsize=(3.6 * len(times), 4.0), squeeze=False, layout="constrained"
    )
    onset = result.fault_onset()
    for ax, t in zip(axes[0], times, strict=True):
        i = min(int(np.searchsorted(result.time, t)), len(result.time) - 1)
        xy = result.traces.state[i, :, :2]
        links = result.traces.links[i]
        course = result.traces.heading[i]
        bad = result.time[i] >= onset
        good = np.flatnonzero(~bad & np.all(np.isfinite(xy), axis=1))
        if good.size == 0:
            good = np.flatnonzero(np.all(np.isfinite(xy), axis=1))
        lo, hi = xy[good].min(axis=0), xy[good].max(axis=0)
        centre = 0.5 * (lo + hi)
        half = max(0.5 * float(np.max(hi - lo)) + 1.5, 3.0)
        for v in good:
            for j in links[v]:
                if j >= 0 and np.all(np.isfinite(xy[j])):
                    ax.plot(*zip(xy[v], xy[j], strict=True), color="0.7", lw=0.8, zorder=1)
        arrow = 0.35 * half / 3.0
        n_away = 0
        for v in range(xy.shape[0]):
            if not np.all(np.isfinite(xy[v])):
                continue
            offset = xy[v] - centre
            outside = np.max(np.abs(offset)) > half
            if bad[v] and outside:
                # Where the frame's edge meets the line from the centre to the vehicle.
                edge = centre + offset * (0.95 * half / np.max(np.abs(offset)))
                inward = -offset / np.hypot(*offset)
                # Labels stacked one line apart, so that vehicles gone the same way stay legible.
                ax.annotate(
                    f"{v + 1}: {np.hypot(*offset):.0f} m away",
                    xy=edge,
                    xytext=(45 * inward[0], 25 * inward[1] - 11 * n_away),
                    textcoords="offset points",
                    ha="center",
                    va="center",
                    color="r",
                    fontsize=7,
                    arrowprops={"arrowstyle": "->", "color": "r", "lw": 0.8},
                    bbox={"fc": "white", "ec": "none", "alpha": 0.8, "pad": 0.5},
                    zorder=3,
                )
                n_away += 1
                continue
            ax.plot(*xy[v], "x" if bad[v] else "o", color="r" if bad[v] else "C0", ms=5, zorder=2)
            if np.isfinite(course[v]) and not bad[v]:
                ax.arrow(
                    *xy[v],
                    arrow * np.cos(course[v]),
                    arrow * np.sin(course[v]),
                    head_width=0.3 * arrow,
                    length_includes_head=True,
                    color="C0",
                    lw=0.6,
                    zorder=2,
                )
            ax.annotate(str(v + 1), xy[v], textcoords="offset points", xytext=(3, 3), fontsize=7)
        ax.set_xlim(centre[0] - half, centre[0] + half)
        ax.set_ylim(centre[1] - half, centre[1] + half)
        ax.set_aspect("equal")
        ax.set_title(f"t = {result.time[i]:.0f} s", fontsize=9)
        ax.set_xlabel("x (m)")
    axes[0, 0].set_ylabel("y (m)")
    fig.suptitle(
        "Formation snapshots (blue: vehicles and courses; red: faulty vehicles, x or arrow to "
        "where they are; grey: sensing links)",
        fontsize=10,
    )
    return fig
