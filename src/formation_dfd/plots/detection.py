"""Figures of the onboard detectors: the residue rms of every watcher (the paper's Fig. 6,
generalised), Fig. 6 itself, and the paths around a fault and its recovery (Fig. 7).

Colours are Paul Tol's *muted* scheme (https://personal.sron.nl/~pault/), chosen to stay
distinct under the common colour-vision deficiencies: one per vehicle, the same in every
figure of this module, so that the residue "about 2" is vehicle 2's colour in every watcher's
panel and in the paths. What matters most is also told by shape, not by hue alone: r_x solid,
r_y dotted, a threshold dashed, a fault a dash-dot vertical line (in time) or a cross (in the
plane), a detection a filled circle, a false alarm a hollow square.

Every artist a test needs to find carries a ``gid``: ``rms/W/J/SLOT/START/AXIS``,
``threshold/W/J/SLOT/START``, ``alarm/W/J/KIND`` (W watcher, J watched, 1-based; START the
first sample of the segment), ``fault/T``, ``relink/V/T``.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from formation_dfd.plots.canvas import (
    RESULTS_DPI,
    VEHICLE_COLOURS,
    few_ticks,
    keep_layout,
    laid_out,
    lay_out_panels,
    legend_inside,
    new_figure,
    time_labels_on_bottom_row,
)

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.backend_bases import RendererBase
    from matplotlib.figure import Figure

    from formation_dfd.results.detection import Alarm
    from formation_dfd.results.result import SimulationResult

__all__ = [
    "VEHICLE_COLOURS",
    "WatchSegment",
    "alarm_rms",
    "plot_fig6",
    "plot_plan_residue",
    "plot_recovery_paths",
    "plot_residue_rms",
    "plot_self_check",
    "watch_segments",
]

FAULT_COLOUR = "#d62728"  # the red of plots.formation, for faults only
AXIS_STYLE = {"x": "-", "y": (0, (1.2, 1.2))}  # r_x solid, r_y dotted
THRESHOLD_STYLE = (0, (5, 2.5))  # dashed
FAULT_LINE = {"color": FAULT_COLOUR, "ls": "-.", "lw": 1.1, "zorder": 1}
CAUSE_TEXT = {
    "fault_free": "fault-free flight",
    "secondary": "secondary",
    "faulty_watcher": "faulty watcher",
}
MAX_PANELS = 16  # watchers drawn by plot_residue_rms at most (a 1000-vehicle run draws 16)
ZOOM_BEFORE_S = 4.0  # s shown before the first event in the zoomed panels
ZOOM_AFTER_S = 5.0  # s after the last event near it
ZOOM_SPAN_S = 40.0  # events this long after the first share its zoom
ZOOM_MIN_S = 15.0  # s, the narrowest zoom
LABEL_FONT = 7.5
FIG6_ALARM_LINES = 3  # alarms listed in a Fig. 6 panel's title, at most


def vehicle_colour(vehicle: int) -> str:
    """The colour of a vehicle (1-based id); fleets above nine cycle, neighbours differ."""
    return VEHICLE_COLOURS[(vehicle - 1) % len(VEHICLE_COLOURS)]


class WatchSegment(NamedTuple):
    """Samples ``[start, stop)`` over which slot ``slot`` of a watcher watches ``watched``."""

    slot: int
    watched: int  # 1-based
    start: int
    stop: int


def watch_segments(result: SimulationResult, watcher: int) -> list[WatchSegment]:
    """Every stretch over which one slot of ``watcher`` (1-based) watches one vehicle.

    A recovery gives a slot a new vehicle to watch (its detector restarts): the line of the
    rms breaks there, and the new stretch is labelled by its own vehicle.
    """
    watched = result.traces.watched[:, watcher - 1, :]
    out = []
    for slot in range(watched.shape[1]):
        column = watched[:, slot]
        edges = [0, *(np.flatnonzero(np.diff(column)) + 1).tolist(), len(column)]
        for start, stop in itertools.pairwise(edges):
            if column[start] >= 0:
                out.append(WatchSegment(slot, int(column[start]) + 1, start, stop))
    return sorted(out, key=lambda s: (s.start, s.slot))


def _watchers(result: SimulationResult) -> list[int]:
    """1-based vehicles that watch someone at some sample."""
    return (np.flatnonzero(np.any(result.traces.watched >= 0, axis=(0, 2))) + 1).tolist()


def _kinds(result: SimulationResult) -> list[tuple[Alarm, str]]:
    from formation_dfd.results.detection import classify_alarms

    return classify_alarms(result)


def _fault_times(result: SimulationResult) -> dict[float, list[int]]:
    """Fault times within the run (s) and the vehicles faulty from each."""
    end = float(result.time[-1]) if len(result.time) else -math.inf
    out: dict[float, list[int]] = {}
    for f in sorted(result.scenario.faults, key=lambda f: (f.time, f.vehicle)):
        if f.time <= end and f.vehicle not in out.get(f.time, []):
            out.setdefault(f.time, []).append(f.vehicle)
    return out


def _zoom_window(result: SimulationResult, events: list[float]) -> tuple[float, float] | None:
    """The span around the first fault or alarm and the events within ZOOM_SPAN_S of it
    (None if there is no event, or if the span would cover half the run or more)."""
    if not events or not len(result.time):
        return None
    first = min(events)
    last = max(t for t in events if t - first <= ZOOM_SPAN_S)
    t_min, t_max = float(result.time[0]), float(result.time[-1])
    lo = max(first - ZOOM_BEFORE_S, t_min)
    hi = min(max(last + ZOOM_AFTER_S, lo + ZOOM_MIN_S), t_max)
    # Half the run or more: the whole run shows it as well.
    return (lo, hi) if 0.0 < hi - lo < 0.5 * (t_max - t_min) else None


def _spread_labels(
    ax: Axes,
    renderer: RendererBase,
    items: list[tuple[tuple[float, float], str, str]],
    offsets: Sequence[tuple[float, float]],
    avoid: Sequence = (),
    avoid_points: Sequence[tuple[float, float]] = (),
    plain: bool = False,
) -> list:
    """Callouts for points, each at the offset whose box overlaps least what is placed.

    ``items`` are (data point, text, colour); ``offsets`` the candidate offsets in points, in
    order of preference. Greedy in the order given: each label takes the first candidate whose
    box (in pixels, measured by the renderer) stays inside the axes and clear of the earlier
    labels, of the boxes ``avoid`` (pixels) and of every point (the items' and
    ``avoid_points``, data); failing that, the one that overlaps least. ``plain``: text alone,
    no box nor leader line. Returns the annotations.
    """
    placed: list = list(avoid)
    frame = ax.get_window_extent(renderer)
    marks = [p for p, _, _ in items] + list(avoid_points)
    points = np.array([ax.transData.transform(p) for p in marks]).reshape(-1, 2)
    marker = 5.0  # px, half-size of a marker
    out = []
    for point, text, colour in items:
        style = (
            {}
            if plain
            else {
                "bbox": {"fc": "white", "ec": colour, "lw": 0.8, "alpha": 0.9, "pad": 1.5},
                "arrowprops": {"arrowstyle": "-", "color": "0.35", "lw": 0.6, "shrinkB": 4},
            }
        )
        note = ax.annotate(
            text,
            point,
            textcoords="offset points",
            xytext=offsets[0],
            ha="center",
            va="center",
            fontsize=LABEL_FONT,
            color="0.1",
            zorder=6,
            annotation_clip=False,
            **style,
        )
        own = ax.transData.transform(point)
        best, best_cost = offsets[0], math.inf
        for off in offsets:
            note.set_position(off)
            box = note.get_window_extent(renderer)
            cost = 0.0
            # Outside the axes: as bad as covering a label (and the figure is laid out again
            # around it when saved, which moves what was placed).
            beyond = max(0.0, frame.x0 - box.x0) + max(0.0, box.x1 - frame.x1)
            beyond += max(0.0, frame.y0 - box.y0) + max(0.0, box.y1 - frame.y1)
            cost += 100.0 + beyond if beyond > 0.0 else 0.0
            for other in placed:
                w = min(box.x1, other.x1) - max(box.x0, other.x0)
                h = min(box.y1, other.y1) - max(box.y0, other.y0)
                if w > -2.0 and h > -2.0:
                    # Worse than covering two markers: a label must stay readable.
                    cost += 100.0 + (w + 2.0) * (h + 2.0)
            inside = (
                (points[:, 0] > box.x0 - marker)
                & (points[:, 0] < box.x1 + marker)
                & (points[:, 1] > box.y0 - marker)
                & (points[:, 1] < box.y1 + marker)
            )
            # Its own point counts for a plain label (which sits beside it, not on a line).
            if not plain:
                inside &= np.any(points != own, axis=1)
            cost += 50.0 * int(inside.sum())
            if cost < best_cost - 1e-9:
                best, best_cost = off, cost
            if cost == 0.0:
                break
        note.set_position(best)
        placed.append(note.get_window_extent(renderer))
        out.append(note)
    return out


# ---------------------------------------------------------------------------- residue rms
def _watcher_title(result: SimulationResult, watcher: int, kinds: list[tuple[Alarm, str]]) -> str:
    """``vehicle 3: detects 2 after 1.43 s`` and what else its alarms were."""
    onset = result.fault_onset()
    head = f"vehicle {watcher}"
    if math.isfinite(onset[watcher - 1]):
        head += f" (faulty from {onset[watcher - 1]:g} s)"
    mine = [(a, k) for a, k in kinds if a.watcher == watcher]
    parts = [
        f"detects {a.watched} after {a.time_s - onset[a.watched - 1]:.2f} s"
        for a, k in mine
        if k == "detection"
    ]
    false = [k for _, k in mine if k != "detection"]
    if false:
        causes = ", ".join(
            f"{false.count(c)} {CAUSE_TEXT[c]}" for c in CAUSE_TEXT if false.count(c)
        )
        parts.append(f"false alarms: {causes}")
    if not mine:
        parts.append("no alarm")
    return f"{head}: " + "; ".join(parts)


def _watched_key(
    ax: Axes, result: SimulationResult, segments: Sequence[WatchSegment], **legend: object
) -> None:
    """Which line is about which vehicle, at the top left of ``ax``: a legend, or, when the
    watcher watches one vehicle the whole run, its label alone (``about 2``, in its colour,
    on the legend's white). A legend of one entry costs about 5 ms a panel: the paper run's
    residue grids took 0.37 and 0.39 s of CPU with their eight, 0.34 and 0.35 s without.
    """
    if len(segments) == 1 and segments[0].start == 0 and segments[0].stop == len(result.time):
        watched = segments[0].watched
        size = float(legend.get("fontsize", 7))
        pad = float(legend.get("borderaxespad", 0.5)) * size  # points, as the legend's
        key = ax.annotate(
            _segment_label(result, segments[0]),
            (0.0, 1.0),
            xycoords="axes fraction",
            xytext=(pad + 2.0, -pad - 2.0),
            textcoords="offset points",
            ha="left",
            va="top",
            fontsize=size,
            color=vehicle_colour(watched),
            bbox={"boxstyle": "round,pad=0.3", "fc": "white", "ec": "0.8", "lw": 0.8,
                  "alpha": float(legend.get("framealpha", 0.8))},
            zorder=6,
        )  # fmt: skip
        key.set_in_layout(False)  # inside the frame: nothing for the layout to measure
        return
    legend_inside(ax, loc="upper left", **legend)


def _segment_label(result: SimulationResult, seg: WatchSegment) -> str:
    """``about 2, to 151.5 s`` (the span in the label only when it is not the whole run)."""
    t = result.time
    whole_from = seg.start == 0
    whole_to = seg.stop == len(t)
    if whole_from and whole_to:
        return f"about {seg.watched}"
    if whole_from:
        return f"about {seg.watched}, to {t[seg.stop - 1]:g} s"
    if whole_to:
        return f"about {seg.watched}, from {t[seg.start]:g} s"
    return f"about {seg.watched}, {t[seg.start]:g}-{t[seg.stop - 1]:g} s"


def _draw_rms(
    ax: Axes,
    result: SimulationResult,
    watcher: int,
    segments: list[WatchSegment],
    axes: tuple[str, ...],
    label: bool,
) -> None:
    """rms lines and thresholds of ``watcher``'s segments on ``ax`` (labels on the first)."""
    tr = result.traces
    w = watcher - 1
    for seg in segments:
        t = result.time[seg.start : seg.stop]
        colour = vehicle_colour(seg.watched)
        key = f"{watcher}/{seg.watched}/{seg.slot}/{seg.start}"
        for axis in axes:
            k = "xy".index(axis)
            ax.plot(
                t,
                tr.rms[seg.start : seg.stop, w, seg.slot, k],
                color=colour,
                ls=AXIS_STYLE[axis],
                lw=1.3 if axis == "x" else 1.1,
                label=_segment_label(result, seg) if label and axis == axes[0] else None,
                gid=f"rms/{key}/{axis}",
                zorder=3,
            )
        ax.plot(
            t,
            tr.threshold[seg.start : seg.stop, w, seg.slot],
            color=colour,
            ls=THRESHOLD_STYLE,
            lw=1.2,
            gid=f"threshold/{key}",
            zorder=2,
        )


def _draw_faults(ax: Axes, faults: dict[float, list[int]]) -> None:
    for t_f in faults:
        ax.axvline(t_f, gid=f"fault/{t_f:g}", **FAULT_LINE)


def _alarm_style(watched: int, kind: str) -> dict:
    colour = vehicle_colour(watched)
    if kind == "detection":
        return {"marker": "o", "ms": 7, "mfc": colour, "mec": "black", "mew": 0.9}
    return {"marker": "s", "ms": 6.5, "mfc": "white", "mec": colour, "mew": 1.8}


def alarm_rms(result: SimulationResult, alarm: Alarm) -> float:
    """Where an alarm sits on the residue-rms axes, m: its crossing rms; for an alarm of the
    plan channel (whose size is ``|r|`` in m/s), the larger axis's residue rms of its slot at the
    first recorded sample from its time on (inf if none is recorded: drawn on the top edge)."""
    if alarm.channel != "plan":
        return alarm.rms_m
    tr = result.traces
    k = min(int(np.searchsorted(result.time, alarm.time_s - 1e-9)), len(result.time) - 1)
    for slot in range(tr.watched.shape[2]):
        if tr.watched[k, alarm.watcher - 1, slot] == alarm.watched - 1:
            values = tr.rms[k, alarm.watcher - 1, slot]
            return float(np.nanmax(values)) if np.isfinite(values).any() else math.inf
    return math.inf


def _draw_alarms(
    ax: Axes, kinds: list[tuple[Alarm, str]], watcher: int, top: float, result: SimulationResult
) -> None:
    """A marker per alarm of ``watcher`` at its time and crossing rms (:func:`alarm_rms`); one
    whose rms is above the axis's ``top`` (m) sits on the top edge as a triangle pointing up."""
    for alarm, kind in kinds:
        if alarm.watcher == watcher:
            style = _alarm_style(alarm.watched, kind)
            height = alarm_rms(result, alarm)
            if height > top:
                style["marker"] = "^"
            ax.plot(
                alarm.time_s,
                min(height, top),
                ls="none",
                gid=f"alarm/{watcher}/{alarm.watched}/{kind}",
                zorder=5,
                clip_on=False,
                **style,
            )


def _alarm_text(result: SimulationResult, alarm: Alarm, kind: str) -> str:
    by = " (plan)" if alarm.channel == "plan" else ""
    if kind == "detection":
        delay = alarm.time_s - result.fault_onset()[alarm.watched - 1]
        return f"{alarm.watched}: +{delay:.2f} s{by}"
    return f"{alarm.watched}: false{by}"


def _y_top(values: list[np.ndarray], thresholds: list[np.ndarray]) -> tuple[float, bool]:
    """Top of a panel's y axis, m, and whether data were cut: the data, at least 1.6 J_th (room
    above the threshold for the labels), at most 2.2 J_th (a runaway's rms, or a faulty
    watcher's, would flatten the fault-free stretch that the threshold is judged against)."""
    thr = max((float(np.nanmax(a)) for a in thresholds if np.any(np.isfinite(a))), default=0.0)
    peak = max((float(np.nanmax(a)) for a in values if np.any(np.isfinite(a))), default=0.0)
    if thr <= 0.0:
        return max(peak * 1.1, 1e-3), False
    top = min(max(1.1 * peak, 1.6 * thr), 2.2 * thr)
    return top, peak > top


def _style_legend_handles(with_zoom: bool, glr: bool = False) -> list:
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    evaluation = (
        [Line2D([], [], color="0.2", ls=AXIS_STYLE["x"], lw=1.3, label="GLR's G (both axes)")]
        if glr
        else [
            Line2D([], [], color="0.2", ls=AXIS_STYLE["x"], lw=1.3, label="rms of $r_x$"),
            Line2D([], [], color="0.2", ls=AXIS_STYLE["y"], lw=1.1, label="rms of $r_y$"),
        ]
    )
    handles = [
        *evaluation,
        Line2D([], [], color="0.2", ls=THRESHOLD_STYLE, lw=1.2, label="threshold $J_{th}$"),
        Line2D([], [], label="fault time $t_f$", **FAULT_LINE),
        Line2D(
            [],
            [],
            ls="none",
            label="alarm: detection (label: delay after $t_f$)",
            **_alarm_style(1, "detection") | {"mfc": "0.6"},
        ),
        Line2D(
            [],
            [],
            ls="none",
            label="false alarm (cause in the title)",
            **_alarm_style(1, "false") | {"mec": "0.3"},
        ),
    ]
    if with_zoom:
        handles.append(Patch(fc="0.92", ec="0.75", label="span enlarged on the right"))
    return handles


def _chosen_watchers(
    result: SimulationResult, watchers: Sequence[int] | None, kinds: list[tuple[Alarm, str]]
) -> tuple[list[int], int]:
    """The watchers to draw and how many there are: all up to MAX_PANELS, else those
    involved (an alarm, a faulty watched vehicle, faulty themselves) first."""
    every = _watchers(result)
    if watchers is not None:
        missing = sorted(set(watchers) - set(every))
        if missing:
            raise ValueError(
                f"watchers {missing} watch nobody in this run; watchers: {every or 'none'}"
            )
        return list(watchers), len(every)
    if len(every) <= MAX_PANELS:
        return every, len(every)
    faulty = set((np.flatnonzero(np.isfinite(result.fault_onset())) + 1).tolist())
    involved = {a.watcher for a, _ in kinds} | (faulty & set(every))
    for w in every:
        if {s.watched for s in watch_segments(result, w)} & faulty:
            involved.add(w)
    first = sorted(involved)[:MAX_PANELS]
    rest = [w for w in every if w not in involved][: MAX_PANELS - len(first)]
    return sorted(first + rest), len(every)


def plot_residue_rms(
    result: SimulationResult,
    watchers: Sequence[int] | None = None,
    zoom: tuple[float, float] | bool = True,
) -> Figure:
    """The rms of every watcher's residues (the paper's Fig. 6 for every follower, both axes).

    One cell per watcher, in a grid of two columns: its windowed rms of r_x (solid) and r_y
    (dotted) about each vehicle it watches (Eq. (15) and Sec. III.C; one colour per watched
    vehicle, the line broken where a recovery gives the slot another vehicle), the slot's
    threshold J_th (dashed, as recorded in the traces), the fault times (dash-dot verticals)
    and the alarms (a filled circle for a detection, a hollow square for a false alarm, at
    the alarm's time and crossing rms from the loop's log). The left axes span the run; the
    right ones enlarge the span around the first fault or alarm (:data:`ZOOM_SPAN_S`), where
    each alarm is labelled with the watched vehicle and its delay after the fault.

    Parameters
    ----------
    result : SimulationResult
        A run with detection (``result.detection`` not None).
    watchers : sequence of int, optional
        1-based watchers to draw; default all (at most :data:`MAX_PANELS`, those involved in
        an alarm or a fault first).
    zoom : (float, float), True or False
        The enlarged span, s; True (default) chooses it, False draws the whole run only.

    Returns
    -------
    matplotlib.figure.Figure
        At :data:`~formation_dfd.plots.canvas.RESULTS_DPI`, its panels placed from the size of
        their texts (:func:`~formation_dfd.plots.canvas.lay_out_panels`), the alarms' labels
        then placed on that layout.

    Raises
    ------
    ValueError
        If the run has no detectors, or a watcher given watches nobody.
    """
    import matplotlib

    if result.detection is None:
        raise ValueError("the run has no detectors (scenario detection.enabled = false)")
    kinds = _kinds(result)
    chosen, total = _chosen_watchers(result, watchers, kinds)
    if not chosen:
        raise ValueError("no vehicle watches another in this run")
    faults = _fault_times(result)
    # With the GLR evaluation the traces' rms holds its G in both axes (onboard/detector.py).
    glr = result.scenario.detection.evaluation == "glr"
    if zoom is True:
        window = _zoom_window(result, [*faults, *(a.time_s for a, _ in kinds)])
    elif zoom is False:
        window = None
    else:
        window = (float(zoom[0]), float(zoom[1]))
    ncols = 1 if len(chosen) <= 3 else 2
    nrows = -(-len(chosen) // ncols)
    fig = new_figure(6.9 * ncols, 2.45 * nrows + 1.0, dpi=RESULTS_DPI)
    # One grid for every cell's panels (the run, and the enlarged span beside it), so that it
    # is placed from its texts (lay_out_panels) rather than by a layout engine.
    per_cell = 1 if window is None else 2
    grid = fig.add_gridspec(
        nrows, ncols * per_cell, width_ratios=([1.0] if window is None else [2.0, 1.15]) * ncols
    )
    cell_axes: list[tuple[int, list[Axes]]] = []
    for k, w in enumerate(chosen):
        segments = watch_segments(result, w)
        row, col = divmod(k, ncols)
        axs = [fig.add_subplot(grid[row, col * per_cell])]
        if window is not None:
            axs.append(fig.add_subplot(grid[row, col * per_cell + 1], sharey=axs[0]))
        tr = result.traces
        values = [tr.rms[s.start : s.stop, w - 1, s.slot] for s in segments]
        thresholds = [tr.threshold[s.start : s.stop, w - 1, s.slot] for s in segments]
        top, cut = _y_top(values, thresholds)
        for k, ax in enumerate(axs):
            _draw_rms(ax, result, w, segments, ("x",) if glr else ("x", "y"), label=k == 0)
            _draw_faults(ax, faults)
            _draw_alarms(ax, kinds, w, top, result)
            ax.set_ylim(0.0, top)
            ax.set_xlabel("t (s)", fontsize=8)
            ax.set_ylabel("G (m)" if glr else "rms (m)", fontsize=8)
            ax.tick_params(labelsize=7.5)
            ax.grid(True, color="0.92", lw=0.6, zorder=0)
        axs[0].set_xlim(result.time[0], result.time[-1])
        if cut:
            # Above the axes, where no line runs.
            axs[0].text(
                1.0,
                1.01,
                f"{'G' if glr else 'rms'} cut at {top:.2f} m",
                transform=axs[0].transAxes,
                ha="right",
                va="bottom",
                fontsize=7,
                color="0.3",
            )
        if window is not None:
            axs[0].axvspan(*window, fc="0.92", ec="0.75", lw=0.6, zorder=0)
            axs[1].set_xlim(*window)
            axs[1].tick_params(labelleft=True)
        _watched_key(
            axs[0],
            result,
            segments,
            fontsize=7 if len(segments) <= 2 else 6.5,
            ncols=min(len(segments), 2),
            handlelength=1.6,
            borderaxespad=0.3,
            columnspacing=0.8,
            labelspacing=0.25,
            framealpha=0.9,
        )
        fault_axes = axs[-1]
        for t_f, ids in faults.items():
            lo, hi = fault_axes.get_xlim() if window is None else window
            if lo <= t_f <= hi:
                fault_axes.annotate(
                    f"$t_f$: {', '.join(map(str, ids))}",
                    (t_f, 1.0),
                    xycoords=("data", "axes fraction"),
                    xytext=(0, 1.5),
                    textcoords="offset points",
                    ha="center",
                    va="bottom",
                    fontsize=7,
                    color=FAULT_COLOUR,
                )
        # Above what the run's panel shows over its frame (the cut, the fault times' labels
        # when there is no enlarged span to carry them): its texts so far.
        axs[0].set_title(
            _watcher_title(result, w, kinds),
            fontsize=8.5,
            loc="left",
            pad=matplotlib.rcParams["axes.titlepad"] + (10.0 if axs[0].texts else 0.0),
        )
        cell_axes.append((w, axs))
    shown = (
        ""
        if len(chosen) == total
        else f" ({len(chosen)} of {total} watchers: those in an alarm or a fault first)"
    )
    fig.suptitle(
        (
            "GLR of a step in acceleration, every watcher about the vehicles it watches"
            if glr
            else "Residue rms of every watcher about the vehicles it watches (Fig. 6, both axes)"
        )
        + shown,
        fontsize=10,
    )
    time_labels_on_bottom_row([ax for _, axs in cell_axes for ax in axs])
    few_ticks(fig)
    below = fig.legend(
        handles=_style_legend_handles(window is not None, glr),
        loc="lower center",
        ncols=4 if window is not None else 3,
        fontsize=7.5,
        frameon=False,
    )
    # Labels (in the enlarged span, else over the run) are placed on the laid-out figure,
    # measured by the renderer.
    to_label = []
    lay_out_panels(fig, [ax for _, axs in cell_axes for ax in axs], below=below)
    for w, axs in cell_axes:
        lo, hi = axs[-1].get_xlim()
        top = axs[-1].get_ylim()[1]
        items = [
            (
                (a.time_s, min(alarm_rms(result, a), top)),
                _alarm_text(result, a, k),
                vehicle_colour(a.watched),
            )
            for a, k in kinds
            if a.watcher == w and lo <= a.time_s <= hi
        ]
        if items:
            to_label.append((axs[-1], items))
    if not to_label:
        return fig
    renderer = laid_out(fig)
    up = [(dx, dy) for dy in (16, 30, 44, 58) for dx in (0, -0.6 * dy - 8, 0.6 * dy + 8)]
    # Wider for a crowded cell (a faulty watcher's alarms, seconds apart): sideways, below.
    up += [(-45, -16), (45, -16), (-70, 8), (70, 8), (-60, -32), (60, -32), (0, -30)]
    labels = []
    for ax, items in to_label:
        legend = ax.get_legend()
        avoid = [legend.get_window_extent(renderer)] if legend is not None else []
        labels += _spread_labels(ax, renderer, items, up, avoid)
    # The labels were placed on this layout, clear of each other: keep it. A label that had to
    # reach past its axes (a crowded cell) overhangs the margin rather than have the layout
    # made again around it, which would move the axes under the labels placed.
    for note in labels:
        note.set_in_layout(False)
    keep_layout(fig, [], renderer)
    return fig


# ------------------------------------------------------------------- the plan channel
def plot_plan_residue(result: SimulationResult, watchers: Sequence[int] | None = None) -> Figure:
    """The plan channel of every watcher (docs/detection.md, D13): ``|r|``, the watched vehicle's
    estimated velocity against the plan's where it will be (m/s), and the threshold it is
    held against (dashed: J_v on the straight legs, J_c at a corner decaying along the next
    leg), one colour per watched vehicle; fault times (dash-dot), the alarms of this channel
    (a filled circle for a detection, a hollow square for a false alarm) and, shaded, the
    start of the mission before the channel is armed (``detection.plan_armed``).

    Parameters
    ----------
    result : SimulationResult
        A run with the plan channel on (``detection.plan_check``).
    watchers : sequence of int, optional
        1-based watchers to draw; default all (at most :data:`MAX_PANELS`, those involved in
        an alarm or a fault first).

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    ValueError
        If the run has no plan channel.

    Examples
    --------
    >>> import formation_dfd as fd
    >>> scenario = fd.load_scenario("paper").override(n_vehicles=2, duration=3.0, faults=[])
    >>> fig = plot_plan_residue(fd.simulate(scenario, seed=1))
    >>> fig.axes[0].get_ylabel()
    '|r| (m/s)'
    >>> import matplotlib.pyplot as plt
    >>> plt.close("all")
    """
    tr = result.traces
    if result.detection is None or not np.isfinite(tr.plan_residue).any():
        raise ValueError("the run has no plan channel (scenario detection.plan_check = false)")
    kinds = [(a, k) for a, k in _kinds(result) if a.channel == "plan"]
    chosen, total = _chosen_watchers(result, watchers, kinds)
    faults = _fault_times(result)
    armed = min(result.scenario.detection.plan_armed, float(result.time[-1]))
    ncols = 1 if len(chosen) <= 3 else 2
    nrows = -(-len(chosen) // ncols)
    fig = new_figure(6.4 * ncols, 2.2 * nrows + 0.9, dpi=RESULTS_DPI)
    axes = fig.subplots(nrows, ncols, squeeze=False)
    for ax in axes.flat[len(chosen) :]:
        ax.set_visible(False)
    for ax, w in zip(axes.flat, chosen, strict=False):
        segments = watch_segments(result, w)
        thresholds = [tr.plan_threshold[s.start : s.stop, w - 1, s.slot] for s in segments]
        straight = min(
            (float(np.nanmin(t)) for t in thresholds if np.isfinite(t).any()), default=0.1
        )
        # Up to 3 J_v: the corners' allowance (up to J_c) is cut rather than flattening the
        # straight legs, where the channel does most of its work.
        top = 3.0 * straight
        for seg, thr in zip(segments, thresholds, strict=True):
            t = result.time[seg.start : seg.stop]
            colour = vehicle_colour(seg.watched)
            size = tr.plan_residue[seg.start : seg.stop, w - 1, seg.slot]
            ax.plot(t, size, color=colour, lw=1.1, label=_segment_label(result, seg), zorder=3)
            ax.plot(t, thr, color=colour, ls=THRESHOLD_STYLE, lw=1.0, zorder=2)
        _draw_faults(ax, faults)
        ax.axvspan(result.time[0], armed, fc="0.9", ec="none", zorder=0)
        for alarm, kind in kinds:
            if alarm.watcher == w:
                style = _alarm_style(alarm.watched, kind)
                if alarm.rms_m > top:
                    style["marker"] = "^"
                ax.plot(
                    alarm.time_s, min(alarm.rms_m, top), ls="none", zorder=5, clip_on=False, **style
                )
        ax.set_ylim(0.0, top)
        ax.set_xlim(result.time[0], result.time[-1])
        ax.set_xlabel("t (s)", fontsize=8)
        ax.set_ylabel("|r| (m/s)", fontsize=8)
        ax.tick_params(labelsize=7.5)
        ax.grid(True, color="0.92", lw=0.6, zorder=0)
        ax.set_title(_watcher_title(result, w, kinds), fontsize=8.5, loc="left")
        _watched_key(
            ax,
            result,
            segments,
            fontsize=6.5,
            ncols=min(len(segments), 3),
            framealpha=0.9,
            handlelength=1.4,
            borderaxespad=0.3,
            columnspacing=0.8,
            labelspacing=0.25,
        )
    shown = "" if len(chosen) == total else f" ({len(chosen)} of {total} watchers)"
    fig.suptitle(
        "Plan channel: the watched vehicle's velocity against the plan's (D13); thresholds "
        f"dashed, grey: not yet armed (the first {armed:g} s); titles and markers: this "
        "channel's alarms" + shown,
        fontsize=10,
    )
    time_labels_on_bottom_row(axes.flat)
    lay_out_panels(few_ticks(fig), list(axes.flat))
    return fig


def plot_self_check(result: SimulationResult) -> Figure:
    """Each vehicle's check of itself with its IMU (docs/detection.md, D11): the mean
    normalised square of its measured acceleration against the one its commanded forces
    predict, against the limit (dashed), on a log scale. The healthy vehicles' statistics as
    one grey band (their smallest and largest at each instant), each faulty or suspect vehicle
    in its colour up to its suspicion (the statistic is not kept after it), marked (a filled
    circle) and labelled with its delay after its fault; fault times dash-dot.

    Parameters
    ----------
    result : SimulationResult
        A run with an IMU and the check on (``sensors.imu.enabled``,
        ``detection.self_check_limit`` > 0).

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    ValueError
        If the run has no IMU check.

    Examples
    --------
    >>> import formation_dfd as fd
    >>> scenario = fd.load_scenario("paper").override(n_vehicles=2, duration=3.0, faults=[])
    >>> fig = plot_self_check(fd.simulate(scenario, seed=1))
    >>> fig.axes[0].get_yscale()
    'log'
    >>> import matplotlib.pyplot as plt
    >>> plt.close("all")
    """
    from matplotlib.ticker import LogLocator, NullFormatter

    scenario = result.scenario
    limit = scenario.detection.self_check_limit
    if not (scenario.sensors.imu.enabled and limit > 0.0) or scenario.sensors.ideal:
        raise ValueError(
            "the run has no IMU check (scenario sensors.imu.enabled = false or "
            "detection.self_check_limit = 0)"
        )
    stat = result.traces.consistency[..., 4]  # (time, vehicle)
    t = result.time
    suspects = {}
    if result.detection is not None:
        suspects = {
            r.vehicle: r.time_s for r in result.detection.recoveries if r.outcome == "self_suspect"
        }
    fault_of = {}
    for f in sorted(scenario.faults, key=lambda f: f.time):
        fault_of.setdefault(f.vehicle, f.time)
    marked = sorted(set(suspects) | {v for v, tf in fault_of.items() if tf <= t[-1]})
    healthy = [v for v in range(1, stat.shape[1] + 1) if v not in marked]
    floor = 0.05
    fig = new_figure(7.2, 3.6, dpi=RESULTS_DPI)
    ax = fig.subplots()
    if healthy:
        band = np.clip(stat[:, [v - 1 for v in healthy]], floor, None)
        ax.fill_between(
            t, band.min(axis=1), band.max(axis=1), color="0.75", lw=0, zorder=1,
            label=f"healthy vehicles ({len(healthy)}): smallest to largest",
        )  # fmt: skip
    labelled: list[float] = []  # suspicion times already labelled: stack the next ones
    for v in marked:
        what = "suspects itself" if v in suspects else "never suspects itself"
        line = np.clip(stat[:, v - 1], floor, None)
        if v in suspects:  # the statistic is no longer kept once the vehicle suspects itself
            line = np.where(t <= suspects[v] + 1e-9, line, np.nan)
        ax.plot(
            t, line, color=vehicle_colour(v), lw=1.3, zorder=3,
            label=f"vehicle {v} ({'faulty, ' if v in fault_of else ''}{what})",
        )  # fmt: skip
        if v in suspects:
            ts = suspects[v]
            k = min(int(np.searchsorted(t, ts)), len(t) - 1)
            y = max(float(np.nanmax(stat[: k + 1, v - 1], initial=limit)), limit)
            marker = {"ms": 7, "mfc": vehicle_colour(v), "mec": "black"}
            ax.plot(ts, y, ls="none", marker="o", zorder=5, **marker)
            delay = f", {ts - fault_of[v]:.2f} s after its fault" if v in fault_of else ""
            near = sum(abs(ts - other) < 0.15 * (t[-1] - t[0]) for other in labelled)
            labelled.append(ts)
            ax.annotate(
                f"{v} suspects itself at {ts:.2f} s{delay}", (ts, y), xytext=(8, 6 + 12 * near),
                textcoords="offset points", fontsize=7.5, zorder=6, color=vehicle_colour(v),
            )  # fmt: skip
    ax.axhline(limit, color="black", ls=THRESHOLD_STYLE, lw=1.0, zorder=2, label=f"limit {limit:g}")
    _draw_faults(ax, _fault_times(result))
    top = max(10.0 * limit, float(np.nanmax(stat, initial=limit)) * 2.0)
    ax.set_yscale("log")
    # Every decade up to twelve, and no labels between them, whatever the panel's size: the
    # tick labels are final before the layout measures them (lay_out_panels).
    ax.yaxis.set_major_locator(LogLocator(numticks=12))
    ax.yaxis.set_minor_formatter(NullFormatter())
    ax.set_ylim(floor, top)
    ax.set_xlim(t[0], t[-1])
    ax.set_xlabel("t (s)", fontsize=8.5)
    ax.set_ylabel("measured vs commanded acceleration\n(mean normalised square)", fontsize=8.5)
    ax.tick_params(labelsize=7.5)
    ax.grid(True, color="0.92", lw=0.6, zorder=0)
    legend_inside(ax, fontsize=7, loc="upper left", framealpha=0.9, labelspacing=0.3)
    fig.suptitle(
        "Each vehicle's check of itself with its IMU (D11): above the limit it suspects itself",
        fontsize=10,
    )
    lay_out_panels(few_ticks(fig), [ax])
    return fig


# ---------------------------------------------------------------------------- Fig. 6
def plot_fig6(
    result: SimulationResult,
    watchers: tuple[int, ...] = (3, 7),
    axis: str = "x",
    time_range: tuple[float, float] | None = None,
) -> Figure:
    """The paper's Fig. 6: the rms of one axis of the residue computed by vehicles 3 and 7.

    One panel per watcher, side by side (the paper: 3 left, 7 right): the windowed rms of
    r_x (Eq. (15), Sec. III.C, τ = 1 s) about the vehicle it watches, its threshold J_th
    (dashed), the fault time (dash-dot) and the alarm (dotted vertical, with its time and its
    delay after the fault). After a recovery the slot watches another vehicle: drawn in that
    vehicle's colour, labelled so.

    Parameters
    ----------
    result : SimulationResult
        A run with detection.
    watchers : tuple of int
        1-based watchers, one panel each.
    axis : {"x", "y"}
        The residue's axis (the paper shows x).
    time_range : (float, float), optional
        s; default the whole run (the paper's figure shows the corner at 100 s and the
        faults at 150 s).

    Raises
    ------
    ValueError
        Without detectors, for an unknown axis, or a watcher that watches nobody.
    """
    from matplotlib.lines import Line2D

    if result.detection is None:
        raise ValueError("the run has no detectors (scenario detection.enabled = false)")
    if axis not in ("x", "y"):
        raise ValueError(f"axis: {axis!r} is not 'x' or 'y'")
    every = _watchers(result)
    missing = [w for w in watchers if w not in every]
    if missing:
        raise ValueError(f"watchers {missing} watch nobody in this run; watchers: {every}")
    kinds = _kinds(result)
    faults = _fault_times(result)
    onset = result.fault_onset()
    t0, t1 = time_range or (float(result.time[0]), float(result.time[-1]))
    fig = new_figure(5.0 * len(watchers), 3.9)
    axs = fig.subplots(1, len(watchers), squeeze=False)[0]
    k = "xy".index(axis)
    for ax, w in zip(axs, watchers, strict=True):
        segments = watch_segments(result, w)
        _draw_rms(ax, result, w, segments, (axis,), label=True)
        _draw_faults(ax, faults)
        tr = result.traces
        inside = (result.time >= t0) & (result.time <= t1)
        values = [
            tr.rms[s.start : s.stop, w - 1, s.slot, k][inside[s.start : s.stop]] for s in segments
        ]
        thresholds = [tr.threshold[s.start : s.stop, w - 1, s.slot] for s in segments]
        top, _ = _y_top(values, thresholds)
        lines = []
        for alarm, kind in kinds:
            if alarm.watcher != w:
                continue
            ax.axvline(
                alarm.time_s,
                color="0.25",
                ls=":",
                lw=1.0,
                zorder=1,
                gid=f"alarm/{w}/{alarm.watched}/{kind}",
            )
            if kind == "detection":
                delay = alarm.time_s - onset[alarm.watched - 1]
                what = f"detects {alarm.watched}, {delay:.2f} s after $t_f$"
            else:
                what = f"false alarm about {alarm.watched} ({CAUSE_TEXT[kind]})"
            lines.append(f"alarm at {alarm.time_s:.2f} s on $r_{alarm.axis}$: {what}")
        if len(lines) > FIG6_ALARM_LINES:
            lines[FIG6_ALARM_LINES - 1 :] = [f"and {len(lines) - FIG6_ALARM_LINES + 1} more alarms"]
        # The legend takes the top left: the threshold sits at half the height at most.
        top = max(top, 2.0 * max(float(np.nanmax(a)) for a in thresholds))
        ax.set_ylim(0.0, top)
        ax.set_xlim(t0, t1)
        # Faults and a cut scale in the title: over the axes they would sit on the lines.
        heading = [f"computed by vehicle {w}"]
        shown = [(t_f, ids) for t_f, ids in faults.items() if t0 <= t_f <= t1]
        context = [f"fault at $t_f$ = {t_f:g} s ({', '.join(map(str, ids))})" for t_f, ids in shown]
        peak = max((float(np.nanmax(a)) for a in values if np.any(np.isfinite(a))), default=0.0)
        glr = result.scenario.detection.evaluation == "glr"
        if peak > top:
            context.append(f"{'G' if glr else 'rms'} cut at {top:.2f} m")
        if context:
            heading.append("; ".join(context))
        ax.set_title("\n".join([*heading, *(lines or ["no alarm"])]), fontsize=8.5)
        ax.set_xlabel("t (s)")
        # With the GLR evaluation the traces hold its G (both axes), not an rms (D14).
        ax.set_ylabel("GLR's G (m)" if glr else f"rms of $r_{axis}$ (m)")
        ax.grid(True, color="0.92", lw=0.6, zorder=0)
        handles, _ = ax.get_legend_handles_labels()
        handles += [
            Line2D([], [], color="0.2", ls=THRESHOLD_STYLE, lw=1.2, label="threshold $J_{th}$"),
            Line2D([], [], label="fault time $t_f$", **FAULT_LINE),
            Line2D([], [], color="0.25", ls=":", lw=1.0, label="alarm"),
        ]
        legend_inside(ax, handles=handles, fontsize=7.5, loc="upper left", framealpha=0.9)
    what = (
        "The GLR's G (both axes)"
        if result.scenario.detection.evaluation == "glr"
        else f"Residues in the {axis} axis"
    )
    fig.suptitle(
        f"{what} about the faulty vehicles, computed by vehicles "
        f"{' and '.join(map(str, watchers))} (Fig. 6)",
        fontsize=10,
    )
    lay_out_panels(few_ticks(fig), list(axs))
    return fig


# ---------------------------------------------------------------------------- Fig. 7
def _recovery_window(result: SimulationResult) -> tuple[float, float]:
    """From 5 s before the first fault (or alarm) to 12 s after the last recovery by a healthy
    vehicle within ZOOM_SPAN_S of it (a faulty vehicle's own re-links follow it off)."""
    onset = result.fault_onset()
    events = [t for t in _fault_times(result)]
    events += [r.time_s for r in result.detection.recoveries] if result.detection else []
    first = min(events)
    healthy = [
        r.time_s
        for r in (result.detection.recoveries if result.detection else ())
        if r.time_s < onset[r.vehicle - 1] and r.time_s - first <= ZOOM_SPAN_S
    ]
    last = max([first, *healthy])
    return (
        max(first - 5.0, float(result.time[0])),
        min(last + 12.0, float(result.time[-1])),
    )


def _involved(result: SimulationResult, t0: float, t1: float) -> list[int]:
    """1-based: the faulty vehicles, what they follow and what follows them at their fault,
    and every vehicle a recovery in [t0, t1] moved or linked to."""
    links = result.traces.links
    out: set[int] = set()
    for t_f, ids in _fault_times(result).items():
        i = min(int(np.searchsorted(result.time, t_f)), len(result.time) - 1)
        for v in ids:
            out.add(v)
            out.update(int(j) + 1 for j in links[i, v - 1] if j >= 0)
            out.update(int(u) + 1 for u in np.flatnonzero(np.any(links[i] == v - 1, axis=1)))
    for r in result.detection.recoveries if result.detection else ():
        if t0 <= r.time_s <= t1:
            out.update((r.vehicle, r.dropped, *r.follows))
    return sorted(out)


def _position(result: SimulationResult, vehicle: int, t: float) -> np.ndarray:
    """Planar position (m) of a vehicle at t, interpolated between recorded samples."""
    xy = result.traces.state[:, vehicle - 1, :2]
    return np.array([np.interp(t, result.time, xy[:, 0]), np.interp(t, result.time, xy[:, 1])])


def plot_recovery_paths(
    result: SimulationResult, window: tuple[float, float] | None = None
) -> Figure:
    """The paper's Fig. 7: planar paths of the faulty vehicles and their neighbours.

    Over ``window`` (default: 5 s before the first fault to 12 s after the last recovery by a
    healthy vehicle): the faulty vehicles (dashed, a cross at the fault), what each followed
    and what followed it at its fault, and every vehicle a recovery moved or linked to, each
    named at the start of the window. A filled circle on the watched vehicle's path marks
    where it was when a healthy watcher detected it (hollow square: a false alarm), a diamond
    on a follower's path where it re-linked, with an arrow to the vehicle it follows from
    then on. What a faulty vehicle's own detectors did (alarms about its healthy predecessors,
    re-links as it flies off) is counted in a note, not drawn: it is no part of the recovery.
    The frame holds the healthy vehicles and the faulty ones up to 2 s after their detection;
    a faulty vehicle beyond it is listed with where it is at the end of the window. As in
    :func:`plot_residue_rms`, the labels are placed on the figure laid out once, whose layout
    is kept if they stay inside the axes.

    Raises
    ------
    ValueError
        If the run has neither a fault nor a recovery to show.
    """
    from matplotlib.lines import Line2D

    from formation_dfd.plots.formation import FAULT_MARK

    if not _fault_times(result) and not (result.detection and result.detection.recoveries):
        raise ValueError("the run has no fault and no recovery: no recovery path to draw")
    t0, t1 = window or _recovery_window(result)
    inside = (result.time >= t0) & (result.time <= t1)
    onset = result.fault_onset()
    kinds = _kinds(result)
    vehicles = _involved(result, t0, t1)
    xy = result.traces.state[:, :, :2]
    # Frame: healthy vehicles over the window, faulty ones until 2 s after their detection.
    detected = {a.watched: a.time_s for a, k in reversed(kinds) if k == "detection"}
    framed = []
    for v in vehicles:
        until = t1
        if math.isfinite(onset[v - 1]):
            until = min(t1, detected.get(v, onset[v - 1]) + 2.0)
        pts = xy[inside & (result.time <= until), v - 1]
        framed.append(pts[np.all(np.isfinite(pts), axis=1)])
    pts = np.vstack(framed)
    if not len(pts):  # a run that went non-finite at once: frame the reference's start
        pts = np.zeros((1, 2))
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    pad = 0.06 * float(np.max(hi - lo)) + 0.6
    lo, hi = lo - pad, hi + pad
    width, height = hi - lo
    equal = max(width, height) / min(width, height) <= 4.0
    # The axes get 5.4 in of width, the legend beside them 2.9 in.
    panel = float(np.clip(5.4 * height / width, 3.5, 8.5)) if equal else 5.5
    fig = new_figure(8.3, panel + 0.9, dpi=RESULTS_DPI)
    ax = fig.subplots()

    def in_frame(p: np.ndarray) -> bool:
        return bool(lo[0] <= p[0] <= hi[0] and lo[1] <= p[1] <= hi[1])

    starts = []
    fault_marks: list[tuple[float, float]] = []
    for v in vehicles:
        faulty = math.isfinite(onset[v - 1]) and onset[v - 1] <= t1
        path = xy[inside, v - 1]
        style = {"ls": (0, (4, 1.5)), "lw": 1.6} if faulty else {"ls": "-", "lw": 1.5}
        ax.plot(
            path[:, 0],
            path[:, 1],
            color=vehicle_colour(v),
            zorder=2,
            label=f"{v} (faulty)" if faulty else f"{v}",
            **style,
        )
        ax.plot(*path[0], "o", color=vehicle_colour(v), ms=4, mec="black", mew=0.4, zorder=3)
        starts.append((v, path[0]))
        if faulty and onset[v - 1] >= t0:
            at = _position(result, v, onset[v - 1])
            ax.plot(*at, **FAULT_MARK)
            fault_marks.append((float(at[0]), float(at[1])))
    events: list[tuple[tuple[float, float], str, str]] = []
    by_faulty = 0  # events of a faulty vehicle's own detectors, not drawn
    for alarm, kind in kinds:
        if not t0 <= alarm.time_s <= t1:
            continue
        if kind == "faulty_watcher" or onset[alarm.watcher - 1] <= alarm.time_s:
            by_faulty += 1
            continue
        p = _position(result, alarm.watched, alarm.time_s)
        if alarm.watched not in vehicles or not in_frame(p):
            continue
        ax.plot(
            *p,
            ls="none",
            zorder=5,
            gid=f"alarm/{alarm.watcher}/{alarm.watched}/{kind}",
            **_alarm_style(alarm.watched, kind),
        )
        if kind == "detection":
            delay = alarm.time_s - onset[alarm.watched - 1]
            text = f"{alarm.watcher} detects {alarm.watched}, +{delay:.2f} s"
        else:
            text = f"{alarm.watcher}: false alarm about {alarm.watched}"
        events.append(((float(p[0]), float(p[1])), text, vehicle_colour(alarm.watched)))
    for r in result.detection.recoveries if result.detection else ():
        if not t0 <= r.time_s <= t1:
            continue
        if onset[r.vehicle - 1] <= r.time_s:
            by_faulty += 1
            continue
        p = _position(result, r.vehicle, r.time_s)
        if r.vehicle not in vehicles or not in_frame(p):
            continue
        ax.plot(
            *p,
            "D",
            ms=6.5,
            mfc=vehicle_colour(r.vehicle),
            mec="black",
            mew=0.9,
            zorder=5,
            gid=f"relink/{r.vehicle}/{r.time_s:g}",
        )
        for j in r.follows:
            q = _position(result, j, r.time_s)
            ax.annotate(
                "",
                q,
                p,
                zorder=4,
                arrowprops={
                    "arrowstyle": "-|>",
                    "color": "0.3",
                    "lw": 0.9,
                    "ls": "--",
                    "shrinkA": 4,
                    "shrinkB": 4,
                },
            )
        new = ", ".join(map(str, r.follows)) if r.follows else "nobody"
        what = {"recovered": f"follows {new}"}.get(r.outcome, r.outcome.replace("_", " "))
        events.append(
            (
                (float(p[0]), float(p[1])),
                f"{r.vehicle} drops {r.dropped}, {what}",
                vehicle_colour(r.vehicle),
            )
        )
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    if equal:
        ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(True, color="0.92", lw=0.6, zorder=0)
    notes = []
    for v in vehicles:
        if math.isfinite(onset[v - 1]):
            end = _position(result, v, t1)
            if not in_frame(end):
                notes.append(f"{v} is at ({end[0]:.0f}, {end[1]:.0f}) m at {t1:.1f} s")
    if by_faulty:
        notes.append(f"not drawn: {by_faulty} alarms and re-links by faulty vehicles")
    if notes:
        fig.text(
            0.99,
            0.01,
            "\n".join(notes),
            ha="right",
            va="bottom",
            fontsize=7.5,
            color="0.25",
        )
    handles, _ = ax.get_legend_handles_labels()
    handles += [
        Line2D([], [], label="fault", **FAULT_MARK),
        Line2D(
            [],
            [],
            ls="none",
            label="watched vehicle at a detection",
            **_alarm_style(1, "detection") | {"mfc": "0.6"},
        ),
        Line2D(
            [],
            [],
            ls="none",
            label="... at a false alarm",
            **_alarm_style(1, "false") | {"mec": "0.3"},
        ),
        Line2D(
            [],
            [],
            ls="none",
            marker="D",
            ms=6.5,
            mfc="0.6",
            mec="black",
            label="re-link (arrow: to the\nnew predecessor)",
        ),
        Line2D(
            [],
            [],
            ls="none",
            marker="o",
            ms=4,
            color="0.6",
            mec="black",
            mew=0.4,
            label=f"at t = {t0:.1f} s",
        ),
    ]
    fig.legend(
        handles=handles,
        loc="outside right upper",
        fontsize=7.5,
        title="vehicle",
        title_fontsize=8,
        frameon=False,
    )
    scales = "" if equal else " (x and y scales differ)"
    ax.set_title(
        f"Faulty vehicles and their neighbours, {t0:.1f}-{t1:.1f} s (Fig. 7){scales}",
        fontsize=9.5,
    )
    few_ticks(fig)  # before it is measured: the ids are placed on this layout
    renderer = laid_out(fig)
    # Ids beside the start of each path, clear of the marks; the callouts clear of them.
    marks = [(float(p[0]), float(p[1])) for p, _, _ in events] + fault_marks
    ids = _spread_labels(
        ax,
        renderer,
        [((float(p[0]), float(p[1])), str(v), "") for v, p in starts if in_frame(p)],
        [(-8, 0), (8, 0), (-8, 7), (-8, -7), (8, 7), (8, -7), (-14, 0), (14, 0)],
        avoid_points=marks,
        plain=True,
    )
    around = [
        (0, 18),
        (0, -18),
        (-62, 0),
        (62, 0),
        (-55, 18),
        (55, 18),
        (-55, -18),
        (55, -18),
        (0, 32),
        (0, -32),
        (-70, 32),
        (70, 32),
        (-70, -32),
        (70, -32),
        (0, 46),
        (0, -46),
        (-80, 46),
        (80, 46),
    ]
    callouts = _spread_labels(
        ax, renderer, events, around, [i.get_window_extent(renderer) for i in ids]
    )
    keep_layout(fig, [*ids, *callouts], renderer)
    return fig
