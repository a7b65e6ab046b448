"""Figures of a simulation run: paths, spacing errors, altitude, spacing along the string.

Every figure draws a vehicle in the same colour (:func:`vehicle_colours`) and marks a faulty
vehicle the same way (:data:`FAULTY_LINE`, :data:`FAULT_MARK`): a dashed line, and a red cross
where and when its fault starts.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.lines import Line2D

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from formation_dfd.results.result import SimulationResult

from formation_dfd.plots.canvas import VEHICLE_COLOURS, few_ticks, lay_out_panels
from formation_dfd.results.result import SETTLE_TIME_S

# Nine vehicles (the paper's fleet) get nine colours a reader tells apart, the same in every
# figure of the package (plots.canvas.VEHICLE_COLOURS: colour-blind safe); the fault's red is
# not among them. Larger fleets are coloured by position.
_QUALITATIVE = VEHICLE_COLOURS
FAULT_COLOUR = "#d62728"
FAULTY_LINE: dict[str, Any] = {"ls": (0, (4, 1.5)), "lw": 1.4}
FAULT_MARK: dict[str, Any] = {
    "marker": "X",
    "color": FAULT_COLOUR,
    "ms": 8,
    "mec": "white",
    "mew": 0.6,
    "ls": "none",
    "zorder": 4,
}
_LEGEND_MAX = 12  # more vehicles than this: a colour bar instead of one legend row each


def vehicle_colours(n: int) -> list:
    """One colour per vehicle (index 0 = vehicle 1): qualitative up to nine, else viridis."""
    if n <= len(_QUALITATIVE):
        return list(_QUALITATIVE[:n])
    cmap = plt.get_cmap("viridis")
    return [cmap(v / (n - 1)) for v in range(n)]


def _faulty(result: SimulationResult) -> set[int]:
    return {f.vehicle for f in result.scenario.faults}


def _fault_handle() -> Line2D:
    """Legend entry explaining the faulty style."""
    mark = {k: v for k, v in FAULT_MARK.items() if k not in ("color", "ls", "zorder")}
    return Line2D(
        [],
        [],
        color="0.35",
        **FAULTY_LINE,
        **mark,
        mfc=FAULT_COLOUR,
        label="faulty (× at its fault)",
    )


def _vehicle_legend(fig: Figure, ax: Axes, n: int, title: str, faults: bool) -> None:
    """Per-vehicle legend outside the axes, or a colour bar for a large fleet.

    With ``faults``, an entry explains the faulty style.
    """
    handles, labels = ax.get_legend_handles_labels()
    if n > _LEGEND_MAX:
        sm = plt.cm.ScalarMappable(cmap="viridis", norm=plt.Normalize(1, n))
        fig.colorbar(sm, ax=ax, label="vehicle (position in the string)", pad=0.01)
        kept = [(h, lab) for h, lab in zip(handles, labels, strict=True) if not lab[:1].isdigit()]
        handles, labels = [h for h, _ in kept], [lab for _, lab in kept]
        title = None
    if faults:
        handles, labels = [*handles, _fault_handle()], [*labels, _fault_handle().get_label()]
    if handles:
        ax.legend(
            handles,
            labels,
            title=title,
            fontsize=8,
            title_fontsize=9,
            loc="upper left",
            # Beside the axes; with a colour bar there, inside them.
            bbox_to_anchor=(1.01, 1.0) if n <= _LEGEND_MAX else None,
            borderaxespad=0.0 if n <= _LEGEND_MAX else 0.5,
        )


def _curves(
    ax: Axes,
    result: SimulationResult,
    x: np.ndarray,
    y: np.ndarray,
    members: np.ndarray,
    colours: list,
) -> None:
    """One curve per vehicle in ``members`` (columns of x, y: (n_samples, n)), faulty style
    for a faulty vehicle (dashed, a cross at its fault). Beyond ``_LEGEND_MAX`` vehicles the
    curves are two collections (healthy, faulty) so that a large fleet draws in a second.
    """
    from matplotlib.collections import LineCollection

    onset = result.fault_onset()
    faulty = np.isfinite(onset)
    few = len(members) <= _LEGEND_MAX
    if few:
        for v in members:
            style = FAULTY_LINE if faulty[v] else {"ls": "-", "lw": 0.9}
            label = f"{v + 1} (faulty)" if faulty[v] else f"{v + 1}"
            ax.plot(x[:, v], y[:, v], color=colours[v], label=label, **style)
    else:
        for group, style in (
            (members[~faulty[members]], {"linestyles": "solid", "linewidths": 0.6}),
            (members[faulty[members]], {"linestyles": FAULTY_LINE["ls"], "linewidths": 1.2}),
        ):
            if group.size:
                lines = np.stack([x[:, group].T, y[:, group].T], axis=-1)
                ax.add_collection(
                    LineCollection(lines, colors=[colours[v] for v in group], **style)
                )
        ax.autoscale_view()
    marks = [v for v in members if faulty[v] and onset[v] <= result.time[-1]]
    at = np.searchsorted(result.time, onset[marks]) if marks else np.array([], dtype=int)
    if few:
        for v, i in zip(marks, at, strict=True):
            ax.plot(x[i, v], y[i, v], **FAULT_MARK)
    elif marks:
        ax.plot(x[at, marks], y[at, marks], **FAULT_MARK)


def plot_paths(result: SimulationResult) -> Figure:
    """Planar paths of all vehicles (Fig. 4 / Fig. 7 of the paper), with the reference."""
    from formation_dfd.trajectories.path import reference

    fig, ax = plt.subplots(figsize=(7, 7), layout="constrained")
    ref, _ = reference(result.scenario.path(), result.time)
    ax.plot(ref[:, 0], ref[:, 1], color="0.6", lw=3, alpha=0.5, label="reference")
    faulty = _faulty(result)
    n = result.scenario.n_vehicles
    colours = vehicle_colours(n)
    state = result.traces.state
    _curves(ax, result, state[:, :, 0], state[:, :, 1], np.arange(n), colours)
    ax.scatter(state[-1, :, 0], state[-1, :, 1], s=9, c=colours, zorder=3)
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
    fig.set_size_inches(7.5, float(np.clip(6.0 * height / width + 0.8, 3.5, 9.0)))
    gone = []
    for v in sorted(faulty):
        end = result.traces.state[-1, v - 1, :2]
        if np.all(np.isfinite(end)) and (np.any(end < lo - pad) or np.any(end > hi + pad)):
            gone.append(f"{v} ends at ({end[0]:.0f}, {end[1]:.0f}) m")
    if gone:
        ax.text(
            0.02,
            0.03,
            "off the frame (faulty):\n" + "\n".join(gone),
            transform=ax.transAxes,
            fontsize=8,
            color=FAULT_COLOUR,
            va="bottom",
            bbox={"fc": "white", "ec": "0.8", "alpha": 0.9},
        )
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal")
    ax.set_title(f"Planar paths, scenario {result.scenario.name}")
    _vehicle_legend(fig, ax, n, "vehicle", bool(_faulty(result)))
    lay_out_panels(few_ticks(fig), [ax])
    return fig


def plot_spacing_error(result: SimulationResult) -> Figure:
    """Spacing error of every follower over time; faulty vehicles in the faulty style."""
    fig, ax = plt.subplots(figsize=(7.5, 3.8), layout="constrained")
    err = result.spacing_error()
    n = result.scenario.n_vehicles
    colours = vehicle_colours(n)
    leaders = result.traces.links[0, :, 0] < 0
    times = np.broadcast_to(result.time[:, None], err.shape)
    _curves(ax, result, times, err, np.flatnonzero(~leaders), colours)
    for k, t in enumerate(sorted({f.time for f in result.scenario.faults})):
        ax.axvline(t, color=FAULT_COLOUR, ls=":", lw=1, label=None if k else "fault time")
    ax.set_yscale("log")
    ax.set_ylim(1e-3, None)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("spacing error (m)")
    ax.set_title("Distance of each follower to where Eq. (A4) puts it")
    _vehicle_legend(fig, ax, n, "follower", bool(_faulty(result)))
    lay_out_panels(few_ticks(fig), [ax])
    return fig


def plot_altitude(result: SimulationResult) -> Figure:
    """Altitude −z of every vehicle over time, with the commanded altitude."""
    fig, ax = plt.subplots(figsize=(7.5, 3.8), layout="constrained")
    n = result.scenario.n_vehicles
    colours = vehicle_colours(n)
    altitude = -result.traces.state[:, :, 2]
    times = np.broadcast_to(result.time[:, None], altitude.shape)
    _curves(ax, result, times, altitude, np.arange(n), colours)
    ax.axhline(
        -result.scenario.guidance.altitude, color="k", ls=":", lw=1, label=r"commanded $-z_t$"
    )
    ax.set_xlabel("time (s)")
    ax.set_ylabel("altitude −z (m)")
    ax.set_title("Altitude")
    _vehicle_legend(fig, ax, n, "vehicle", bool(_faulty(result)))
    lay_out_panels(few_ticks(fig), [ax])
    return fig


def plot_spacing_along_string(result: SimulationResult) -> Figure:
    """Mean and max spacing error per follower over its in-formation samples."""
    stats = result.spacing_statistics()
    ids = [int(k) for k in stats if stats[k]["mean"] is not None]
    means = [stats[str(i)]["mean"] for i in ids]
    maxes = [stats[str(i)]["max"] for i in ids]
    fig, ax = plt.subplots(figsize=(6.5, 3.6), layout="constrained")
    if len(ids) <= _LEGEND_MAX:
        ax.bar(np.array(ids) - 0.2, means, width=0.4, color="#1f77b4", label="mean")
        ax.bar(np.array(ids) + 0.2, maxes, width=0.4, color="#ff7f0e", label="max")
    else:  # thousands of bars take seconds to draw and cannot be told apart anyway
        ax.plot(ids, means, color="#1f77b4", lw=0.8, label="mean")
        ax.plot(ids, maxes, color="#ff7f0e", lw=0.8, label="max")
    ax.set_xlabel("vehicle (position in the string)")
    ax.set_ylabel("spacing error (m)")
    faulty = _faulty(result) & set(ids)
    few = len(ids) <= _LEGEND_MAX
    note = ""
    if faulty:
        note = "; red ids: faulty, bars before the fault" if few else "; ×: faulty vehicles"
    ax.set_title(
        f"Spacing error in formation: after {SETTLE_TIME_S:g} s, while the follower\n"
        f"and all upstream of it are healthy{note}",
        fontsize=9,
    )
    if few:
        ax.set_xticks(ids)
        for label in ax.get_xticklabels():
            if int(label.get_text()) in faulty:
                label.set_color(FAULT_COLOUR)
                label.set_fontweight("bold")
    elif faulty:
        marked = sorted(faulty)
        ax.plot(marked, [maxes[ids.index(v)] for v in marked], **FAULT_MARK)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    lay_out_panels(few_ticks(fig), [ax])
    return fig


PAPER_SNAPSHOT_TIMES = (120.0, 160.0, 175.0, 260.0)  # s, the instants of the paper's Fig. 8
_TIGHT = 0.05  # vehicles closer than this fraction of a frame share one label
_GROUP = 0.15  # ... than this, they are drawn again, enlarged, in an inset
_INSET = 0.46  # inset side, fraction of the panel
_ONE_BY_ONE = 60  # vehicles drawn with their own artists up to this many in a panel
_COMPASS = (
    "east",
    "north-east",
    "north",
    "north-west",
    "west",
    "south-west",
    "south",
    "south-east",
)


def _clusters(xy: np.ndarray, members: np.ndarray, distance: float) -> list[list[int]]:
    """Single-linkage groups of ``members`` (indices into ``xy``) closer than ``distance``."""
    parent = {int(v): int(v) for v in members}

    def root(v: int) -> int:
        while parent[v] != v:
            parent[v] = parent[parent[v]]
            v = parent[v]
        return v

    pts = xy[members]
    close = np.hypot(*(pts[:, None, :] - pts[None, :, :]).transpose(2, 0, 1)) < distance
    for a, b in zip(*np.nonzero(np.triu(close, 1)), strict=True):
        parent[root(int(members[a]))] = root(int(members[b]))
    groups: dict[int, list[int]] = {}
    for v in members:
        groups.setdefault(root(int(v)), []).append(int(v))
    return sorted(groups.values(), key=lambda g: g[0])


def _free_corner(points: np.ndarray, size: float, taken: set[int]) -> int:
    """Corner (0 lower-left, 1 lower-right, 2 upper-left, 3 upper-right) holding fewest points.

    ``points`` are in axes fractions; a box of side ``size`` is tried in each free corner.
    """
    counts = []
    for k in range(4):
        x0 = 1.0 - size if k % 2 else 0.0
        y0 = 1.0 - size if k >= 2 else 0.0
        inside = (
            (points[:, 0] > x0 - 0.03)
            & (points[:, 0] < x0 + size + 0.03)
            & (points[:, 1] > y0 - 0.03)
            & (points[:, 1] < y0 + size + 0.03)
        )
        counts.append(np.inf if k in taken else int(inside.sum()))
    return int(np.argmin(counts))


def _corner_box(k: int, size: float) -> list[float]:
    margin = 0.02
    x0 = 1.0 - size - margin if k % 2 else margin
    y0 = 1.0 - size - margin if k >= 2 else margin
    return [x0, y0, size, size]


_PAIRWISE = 500  # up to this many points, nearest neighbours from all pairs (no k-d tree)


def median_nearest(points: np.ndarray) -> float:
    """Median over ``points`` (n, 2), n >= 2, of the distance to the nearest other point.

    All pairs up to :data:`_PAIRWISE` points (the paper's fleet: no SciPy import, 0.1 s), a
    k-d tree beyond (O(n log n): fleets of thousands are drawn too); the same distances either
    way, the root of the summed squared differences.
    """
    if len(points) <= _PAIRWISE:
        diff = points[:, None, :] - points[None, :, :]
        dist = np.sqrt(diff[..., 0] ** 2 + diff[..., 1] ** 2)
        np.fill_diagonal(dist, np.inf)
        return float(np.median(dist.min(axis=1)))
    from scipy.spatial import cKDTree

    return float(np.median(cKDTree(points).query(points, k=2)[0][:, 1]))


def _draw_vehicles(
    ax: Axes,
    xy: np.ndarray,
    links: np.ndarray,
    course: np.ndarray,
    bad: np.ndarray,
    shown: np.ndarray,
    colours: list,
    half: float,
    width_pt: float,
    labelled: np.ndarray | None,
) -> None:
    """Links, markers and course arrows of ``shown``; grouped labels of ``labelled``.

    Beyond ``_ONE_BY_ONE`` vehicles, each kind of mark is one collection (a fleet of thousands
    draws in a second); below, each vehicle has its own artists.
    """
    from matplotlib.collections import LineCollection

    segments = [
        (xy[v], xy[j]) for v in shown for j in links[v] if j >= 0 and np.all(np.isfinite(xy[j]))
    ]
    if segments:
        ax.add_collection(LineCollection(segments, colors="0.75", linewidths=0.8, zorder=1))
    # Arrows shorter than the gaps between vehicles, so that none runs into the next one.
    nearest = median_nearest(xy[shown]) if len(shown) > 1 else np.inf
    arrow = float(np.clip(0.55 * nearest, 0.05 * half, 0.12 * half))
    tips = [xy[shown]]
    if len(shown) > _ONE_BY_ONE:
        healthy = shown[~bad[shown]]
        faulty = shown[bad[shown]]
        ax.plot(xy[faulty, 0], xy[faulty, 1], **FAULT_MARK)
        ax.scatter(
            xy[healthy, 0],
            xy[healthy, 1],
            s=12,
            c=[colours[v] for v in healthy],
            edgecolors="k",
            linewidths=0.2,
            zorder=2,
        )
        ok = healthy[np.isfinite(course[healthy])]
        ax.quiver(
            xy[ok, 0],
            xy[ok, 1],
            np.cos(course[ok]),
            np.sin(course[ok]),
            color=[colours[v] for v in ok],
            angles="xy",
            scale_units="xy",
            scale=1.0 / arrow,
            width=0.004,
            zorder=3,
        )
        return
    for v in shown:
        if bad[v]:
            ax.plot(*xy[v], **FAULT_MARK)
            continue
        ax.plot(*xy[v], "o", color=colours[v], ms=5, mec="k", mew=0.3, zorder=2)
        if np.isfinite(course[v]):
            step = arrow * np.array([np.cos(course[v]), np.sin(course[v])])
            tips.append((xy[v] + step)[None, :])
            ax.arrow(
                *xy[v],
                *step,
                head_width=0.4 * arrow,
                length_includes_head=True,
                color=colours[v],
                lw=0.6,
                zorder=3,
            )
    if labelled is not None:
        _place_labels(ax, xy, labelled, np.vstack(tips), half, width_pt)


def plot_snapshots(
    result: SimulationResult, times: tuple[float, ...] = PAPER_SNAPSHOT_TIMES
) -> Figure:
    """Formation snapshots (the paper's Fig. 8): positions, sensing links and course arrows.

    Times beyond the run are skipped. Each panel frames every vehicle not yet faulty (square,
    at least 6 m wide). Vehicles too close to label one by one share a label ("4, 8"); a tight
    group in a large frame is drawn again, enlarged, in an inset. A faulty vehicle outside the
    frame is an arrow on the frame's edge pointing to it, listed in a corner with its distance.
    """
    times = tuple(t for t in times if t <= result.time[-1]) or (float(result.time[-1]),)
    # Two columns: at a page's width (7 in) the panels print at their drawn size.
    ncols = min(len(times), 2)
    nrows = -(-len(times) // ncols)
    fig, axes = plt.subplots(
        nrows,
        ncols,
        figsize=(3.6 * ncols, 3.5 * nrows + 0.6),
        squeeze=False,
        layout="constrained",
    )
    for ax in axes.flat[len(times) :]:
        ax.set_visible(False)
    onset = result.fault_onset()
    n = result.scenario.n_vehicles
    colours = vehicle_colours(n)
    labelled = n <= 30
    panel_pt = 72.0 * 0.8 * 3.6  # axes width in points (3.6 in per panel, ~80 % of it axes)
    for ax, t in zip(axes.flat, times, strict=False):
        i = min(int(np.searchsorted(result.time, t)), len(result.time) - 1)
        xy = result.traces.state[i, :, :2]
        links = result.traces.links[i]
        course = result.traces.heading[i]
        bad = result.time[i] >= onset
        finite = np.all(np.isfinite(xy), axis=1)
        good = np.flatnonzero(~bad & finite)
        if good.size == 0:
            good = np.flatnonzero(finite)
        lo, hi = xy[good].min(axis=0), xy[good].max(axis=0)
        centre = 0.5 * (lo + hi)
        half = max(0.5 * float(np.max(hi - lo)) + 0.1 * float(np.max(hi - lo)) + 1.5, 3.0)
        offset = xy - centre
        outside = finite & (np.max(np.abs(offset), axis=1) > half)
        shown = np.flatnonzero(finite & ~outside)
        away = np.flatnonzero(outside)
        # A tight group of three or more in a frame much larger than it: enlarged in an inset.
        groups = _clusters(xy, shown, _GROUP * 2 * half) if labelled else []
        group = max(groups, key=len, default=[])
        extent = float(np.max(np.ptp(xy[group], axis=0))) if group else 0.0
        inset_group = np.array(group) if len(group) >= 3 and extent < 0.3 * half else None
        main = shown if inset_group is None else np.setdiff1d(shown, inset_group)
        _draw_vehicles(
            ax, xy, links, course, bad, shown, colours, half, panel_pt, main if labelled else None
        )
        ax.set_xlim(centre[0] - half, centre[0] + half)
        ax.set_ylim(centre[1] - half, centre[1] + half)
        ax.set_aspect("equal")
        frac = (xy[shown] - (centre - half)) / (2 * half)
        taken: set[int] = set()
        if inset_group is not None:
            k = _free_corner(frac, _INSET, taken)
            taken.add(k)
            sub = ax.inset_axes(_corner_box(k, _INSET))
            g_lo, g_hi = xy[inset_group].min(axis=0), xy[inset_group].max(axis=0)
            g_centre = 0.5 * (g_lo + g_hi)
            g_half = 0.5 * float(np.max(g_hi - g_lo)) * 1.35 + 1.0
            in_window = np.flatnonzero(finite & (np.max(np.abs(xy - g_centre), axis=1) < g_half))
            _draw_vehicles(
                sub,
                xy,
                links,
                course,
                bad,
                in_window,
                colours,
                g_half,
                _INSET * panel_pt,
                in_window,
            )
            sub.set_xlim(g_centre[0] - g_half, g_centre[0] + g_half)
            sub.set_ylim(g_centre[1] - g_half, g_centre[1] + g_half)
            sub.set_aspect("equal")
            # No ticks: they would sit on the panel's own; the caption gives the scale.
            sub.set_xticks([])
            sub.set_yticks([])
            sub.text(
                0.03,
                0.03,
                f"{2 * g_half:.0f} m wide",
                transform=sub.transAxes,
                fontsize=6,
                color="0.3",
            )
            ax.indicate_inset_zoom(sub, edgecolor="0.3", lw=0.8)
        if away.size:
            lines = []
            for v in away:
                d = offset[v]
                edge = centre + d * (0.97 * half / np.max(np.abs(d)))
                inward = -0.12 * half * d / np.hypot(*d)
                ax.annotate(
                    "",
                    xy=edge,
                    xytext=edge + inward,
                    arrowprops={"arrowstyle": "-|>", "color": FAULT_COLOUR, "lw": 1.2},
                    zorder=4,
                )
                heading = _COMPASS[int(np.round(np.arctan2(d[1], d[0]) / (np.pi / 4))) % 8]
                lines.append(f"{v + 1}: {np.hypot(*d):.0f} m {heading}")
            k = _free_corner(frac, 0.3, taken)
            x = 0.03 if k % 2 == 0 else 0.97
            y = 0.03 if k < 2 else 0.97
            ax.text(
                x,
                y,
                "faulty, off the frame:\n" + "\n".join(lines),
                transform=ax.transAxes,
                ha="left" if k % 2 == 0 else "right",
                va="bottom" if k < 2 else "top",
                fontsize=7,
                color=FAULT_COLOUR,
                zorder=6,
                bbox={"fc": "white", "ec": "0.8", "alpha": 0.9, "pad": 2},
            )
        ax.set_title(f"t = {result.time[i]:.0f} s", fontsize=9)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
    legend = [
        Line2D(
            [],
            [],
            marker="o",
            color="0.5",
            mec="k",
            mew=0.3,
            ls="none",
            label="vehicle (its colour as in the other figures), arrow: course",
        ),
        Line2D([], [], **FAULT_MARK, label="faulty vehicle"),
        Line2D(
            [],
            [],
            color=FAULT_COLOUR,
            marker=">",
            ls="-",
            label="toward a faulty vehicle off the frame",
        ),
        Line2D([], [], color="0.75", lw=0.8, label="sensing link"),
    ]
    below = fig.legend(handles=legend, loc="lower center", ncols=2, fontsize=8, frameon=False)
    fig.suptitle("Formation snapshots (Fig. 8)", fontsize=10)
    lay_out_panels(few_ticks(fig), list(axes.flat), below=below)
    return fig


def _place_labels(
    ax: Axes,
    xy: np.ndarray,
    members: np.ndarray,
    obstacles: np.ndarray,
    half: float,
    width_pt: float,
) -> None:
    """Grouped labels of ``members``, each put where it is farthest from marks and labels.

    Vehicles closer than ``_TIGHT`` of the frame share one label ("4, 8"). Greedy: each label
    tries eight directions around its group and takes the one whose box stays farthest from
    ``obstacles`` (markers and arrow tips, data coordinates) and the labels already placed.
    ``width_pt`` is the axes' width in points, which turns metres into points.
    """
    if members.size == 0:
        return
    scale = width_pt / (2.0 * half)
    marks = obstacles * scale
    placed: list[tuple[np.ndarray, float]] = []
    angles = np.deg2rad([0, 180, 90, 270, 45, 135, 315, 225])
    for g in _clusters(xy, members, _TIGHT * 2 * half):
        text = ", ".join(str(v + 1) for v in sorted(g))
        size = np.array([2.1 * len(text) + 2.5, 5.0])  # half-width and half-height, pt
        anchor = xy[g].mean(axis=0) * scale
        best, best_score = None, -np.inf
        for angle in angles:
            offset = np.array([np.cos(angle), np.sin(angle)]) * (size + 3.5)
            centre = anchor + offset
            score = np.min(np.max(np.abs(marks - centre) / size, axis=1), initial=np.inf)
            for other, other_size in placed:
                gap = np.max(np.abs(other - centre) / (size + other_size - 1.0))
                score = min(score, 2.0 * gap)
            if score > best_score + 1e-9:
                best, best_score = offset, score
        placed.append((anchor + best, size))
        ax.annotate(
            text,
            xy[g].mean(axis=0),
            textcoords="offset points",
            xytext=tuple(best),
            ha="center",
            va="center",
            fontsize=7,
            bbox={"fc": "white", "ec": "none", "alpha": 0.75, "pad": 0.2},
            zorder=5,
        )
