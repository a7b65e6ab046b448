"""A flight's report.html: the paper report's animation and residue panel on a log's positions.

``formation-dfd detect --out DIR`` writes one page per log (:func:`report_name`), one file
that opens offline (:func:`~formation_dfd.plots.animation_page.external_references` finds
nothing in it): a header (the logs, the formation file, the design, the thresholds, the
detectors' step, the software version), the alarms table, and the animation of the paper's
report (:func:`~formation_dfd.plots.animation_page.animation_section`) fed
:func:`flight_animation_data`:

* frames at ``rate_hz`` of the log's time, counted from its first sample (t0); each vehicle at
  its last ``gps`` row at or before the frame (none before its first row, so a vehicle seen
  only through relative rows is not drawn);
* the formation file's links (follower -> predecessor) and the detectors' watched pairs, fixed
  over the flight (no recovery runs on a log);
* a vehicle ``alarmed`` from the first alarm about it; never ``faulty``: a log does not say
  which vehicle failed;
* each pair's windowed rms (both axes, Eq. (8)) held at ``residue_rate_hz`` against its J_th.

Rounded as the paper's animation is (positions to the mm, times to the ms, rms to 0.1 mm),
a 5-minute log of 9 vehicles makes a page of a few hundred kB.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from formation_dfd.plots.animation_frames import EPS_S, changes, round_list, sample_indices
from formation_dfd.plots.animation_page import (
    SCRIPT,
    animation_section,
    escape,
    page,
    script_json,
)
from formation_dfd.plots.canvas import VEHICLE_COLOURS

if TYPE_CHECKING:
    from formation_dfd.telemetry.table import Telemetry

__all__ = ["flight_animation_data", "flight_report_html", "report_name"]

ALARM_CAUSE = "alarm"  # a log's alarm: whether it is a detection or a false alarm is unknown


# The paper's close-up follows the mean of the vehicles not known faulty and is sized by the
# 95th percentile of their spread; a log knows no fault, so a vehicle that flies away would
# drag the view off the formation and shrink it to a dot. The flight's page gives the script
# its own view: the median position of the vehicles, sized by those near it (:func:`_close_up`);
# and its state line does not call a vehicle alarmed about "healthy", which a log cannot say.
_FLIGHT_LINES = (
    (
        "var c = healthyCentre(k2), s = 0;",
        "var c = D.centres ? D.centres[k2] : healthyCentre(k2), s = 0;",
    ),
    (
        "var halfView = Math.max(",
        "var halfView = D.half_view_m || Math.max(",
    ),
    ("centred on the healthy vehicles;", "centred on the formation's median position;"),
    ('"alarmed about (healthy): "', '"alarmed about: "'),
)
NEAR_FACTOR = 3.0  # a vehicle within 3 x the median distance (+ NEAR_MARGIN_M) is in view
NEAR_MARGIN_M = 5.0  # m


def flight_script() -> str:
    """:data:`~formation_dfd.plots.animation_page.SCRIPT` with the close-up read from the
    data's ``centres`` and ``half_view_m`` (:func:`_close_up`) where the data has them, its
    state line worded for a log."""
    text = SCRIPT
    for old, new in _FLIGHT_LINES:
        if text.count(old) != 1:
            raise RuntimeError(f"animation script: {old!r} is not in it once; update flight_report")
        text = text.replace(old, new)
    return text


def _close_up(xy: np.ndarray) -> tuple[np.ndarray, float]:
    """Per frame the median position of the vehicles ((n_frames, 2) m, 0 where none is known)
    and the close-up's half width (m): as the paper's (1.15 x the 95th percentile of the
    spread + 1.5 m, at least 3 m), the spread taken over the vehicles within NEAR_FACTOR x
    the median distance (+ NEAR_MARGIN_M) of that position, so a vehicle that flies away
    leaves the view (drawn at its edge) rather than the view following it."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # frames before any gps row: all NaN
        centre = np.nan_to_num(np.nanmedian(xy, axis=1))
        d = np.nanmax(np.abs(xy - centre[:, None, :]), axis=2)
        typical = np.nanmedian(d, axis=1)
        near = d <= NEAR_FACTOR * typical[:, None] + NEAR_MARGIN_M
        spread = np.nanmax(np.where(near, d, 0.0), axis=1)
        half = 1.15 * float(np.nanpercentile(spread, 95)) + 1.5
    return centre, max(3.0, half) if math.isfinite(half) else 3.0


def report_name(index: int) -> str:
    """The page of the ``index``-th log (0-based): ``report.html``, then ``report-2.html``..."""
    return "report.html" if index == 0 else f"report-{index + 1}.html"


def flight_animation_data(
    log: Telemetry,
    n_vehicles: int,
    links: Sequence[tuple[int, int]],
    watched: Sequence[tuple[int, int]],
    traces: Mapping[tuple[int, int], tuple[np.ndarray, np.ndarray, float]],
    alarms: Sequence[Mapping[str, Any]],
    *,
    rate_hz: float = 2.0,
    residue_rate_hz: float = 10.0,
) -> dict[str, Any]:
    """The animation's data (as :func:`formation_dfd.report.animation.animation_data`) of a log.

    Parameters
    ----------
    log : Telemetry
        The flight's samples; its ``gps`` rows give the positions.
    n_vehicles : int
        Vehicles 1..n of the formation.
    links, watched : sequence of (int, int)
        Follower -> followed and watcher -> watched pairs, 1-based ids.
    traces : mapping
        Per (watcher, watched): step times (s, the log's clock), rms (n, 2) m, J_th m.
    alarms : sequence of dict
        As in ``alarms.json`` (``watcher``, ``watched``, ``time_s`` on the log's clock,
        ``axis``).
    rate_hz, residue_rate_hz : float
        Frames and residue samples per second of the log's time, Hz.

    Returns
    -------
    dict
        JSON-able; times in s from the log's first sample (``t0_s``).
    """
    for name, rate in (("rate_hz", rate_hz), ("residue_rate_hz", residue_rate_hz)):
        if not (rate > 0 and math.isfinite(rate)):
            raise ValueError(f"{name}: {rate!r} is not a positive rate")
    t0 = float(log.t.min()) if len(log) else 0.0
    end = float(log.t.max()) - t0 if len(log) else 0.0
    n_frames = math.floor(end * rate_hz + 1e-6) + 1
    frame_time = np.arange(n_frames) / rate_hz
    xy = np.full((n_frames, n_vehicles, 2), np.nan)
    gps = log.kind == 0
    for v in range(1, n_vehicles + 1):
        rows = np.flatnonzero(gps & (log.vehicle == v))
        if not rows.size:
            continue
        rows = rows[np.argsort(log.t[rows], kind="stable")]
        tv = log.t[rows] - t0
        idx = sample_indices(tv, frame_time)
        xy[:, v - 1] = log.position[rows[idx], :2]
        xy[frame_time < tv[0] - EPS_S, v - 1] = np.nan

    first_alarm = np.full(n_vehicles, np.inf)
    for a in alarms:
        j = int(a["watched"]) - 1
        first_alarm[j] = min(first_alarm[j], float(a["time_s"]) - t0)
    state = 2 * (frame_time[:, None] >= first_alarm[None, :] - EPS_S).astype(np.int64)

    n_res = math.floor(end * residue_rate_hz + 1e-6) + 1
    res_time = np.arange(n_res) / residue_rate_hz
    slots = []
    for w in range(1, n_vehicles + 1):
        mine = sorted(j for ww, j in traces if ww == w)
        for m, j in enumerate(mine):
            t, rms, threshold = traces[(w, j)]
            values = np.full((n_res, 2), np.nan)
            if len(t):
                tt = np.asarray(t, dtype=float) - t0
                values = np.asarray(rms, dtype=float)[sample_indices(tt, res_time)]
                values[res_time < tt[0] - EPS_S] = np.nan
            slots.append(
                {
                    "watcher": w,
                    "slot": m,
                    "watched": [[0, j]],
                    "rms_x": round_list(values[:, 0], 4),
                    "rms_y": round_list(values[:, 1], 4),
                    "threshold": changes(round_list(np.full(n_res, threshold), 4)),
                }
            )

    def frame_of(t: float) -> int:
        return min(math.ceil(t * rate_hz - 1e-6), n_frames)

    centres, half_view = _close_up(xy)

    return {
        "version": 1,
        "scenario": log.source,
        "t0_s": t0,
        "rate_hz": float(rate_hz),
        "n_frames": n_frames,
        "duration_s": round(end, 3),
        "time": round_list(frame_time, 3),
        "vehicles": list(range(1, n_vehicles + 1)),
        "colours": [VEHICLE_COLOURS[v % len(VEHICLE_COLOURS)] for v in range(n_vehicles)],
        "x": round_list(xy[:, :, 0], 3),
        "y": round_list(xy[:, :, 1], 3),
        "state_names": ["nominal", "faulty", "alarmed", "detected"],
        "state": state.tolist(),
        "links": [[0, sorted([int(a), int(b)] for a, b in set(links))]],
        "watched": [[0, sorted([int(a), int(b)] for a, b in set(watched))]],
        "faults": [],
        "alarms": [
            {
                "time_s": round(float(a["time_s"]) - t0, 3),
                "frame": frame_of(float(a["time_s"]) - t0),
                "watcher": int(a["watcher"]),
                "watched": int(a["watched"]),
                "cause": ALARM_CAUSE,
                "axis": str(a["axis"]),
            }
            for a in alarms
        ],
        "recoveries": [],
        "centres": round_list(centres, 3),
        "half_view_m": round(half_view, 3),
        "residues": {
            "rate_hz": float(residue_rate_hz),
            "time": round_list(res_time, 3),
            "slots": slots,
        },
    }


_MAP_CAPTION = "Whole flight (x east, y north, m)"
_STATES = {"nominal": "nominal", "alarmed about": "alarmed about by a healthy watcher"}
_EXTRA_CSS = """
dl.flight { display: grid; grid-template-columns: max-content 1fr; gap: .15rem 1rem; }
dl.flight dt { font-weight: 600; }
dl.flight dd { margin: 0; overflow-wrap: anywhere; }
table.alarms { width: auto; }
"""


def flight_report_html(
    *,
    title: str,
    header: Mapping[str, str],
    alarms: Sequence[Mapping[str, Any]],
    animation: dict[str, Any],
    meta: Mapping[str, str],
) -> str:
    """The page: ``header`` (label -> value, escaped) under the title, every log's alarms as a
    table (this page's log first), the animation of ``animation`` (:func:`flight_animation_data`),
    ``meta`` in the footer. The residue panel opens on the watcher of this log's first alarm."""
    items = "".join(f"<dt>{escape(k)}</dt><dd>{escape(v)}</dd>" for k, v in header.items())
    this = str(animation.get("scenario", ""))
    ordered = sorted(alarms, key=lambda a: (str(a["log"]) != this, str(a["log"]), a["time_s"]))
    rows = "".join(
        f"<tr><td>{escape(a['log'])}</td><td class='num'>{float(a['time_s']):.3f} s</td>"
        f"<td class='num'>{int(a['watcher'])}</td><td class='num'>{int(a['watched'])}</td>"
        f"<td>{escape(a['channel'])} r<sub>{escape(a['axis'])}</sub></td>"
        f"<td class='num'>{float(a['size_m']):.4f} {escape(a.get('unit', 'm'))}</td>"
        f"<td class='num'>{float(a['threshold_m']):.4f} {escape(a.get('unit', 'm'))}</td></tr>"
        for a in ordered
    )
    table = (
        '<div class="table-wrap"><table class="alarms"><thead><tr><th scope="col">log</th>'
        '<th scope="col">time (log clock)</th><th scope="col">watcher</th>'
        '<th scope="col">watched</th><th scope="col">channel</th><th scope="col">size</th>'
        f'<th scope="col">J<sub>th</sub></th></tr></thead><tbody>{rows}</tbody></table></div>'
        if ordered
        else "<p>No alarm on any log.</p>"
    )
    n, rate, t0 = int(animation["n_frames"]), animation["rate_hz"], float(animation["t0_s"])
    description = (
        f"<p>Log <code>{escape(this)}</code>, {n} frames at {escape(rate)} Hz of the log's time, "
        f"counted from its first sample (t0 = {t0:.3f} s on the log's clock). Left: the whole "
        "flight from the logged gps positions, paths faint and the part flown so far darker. "
        "Right: a close-up that follows the formation, with the links of the formation file; "
        "a vehicle out of view is drawn at the edge with its distance. A vehicle is marked "
        "once an alarm is raised about it; a log does not say which vehicle failed, so none "
        "is drawn faulty. Space plays and pauses while the animation is on screen.</p>"
    )
    main = (
        f'<main><section id="alarms"><h2>Alarms ({len(ordered)})</h2>{table}</section>'
        f"{animation_section(animation, description, _MAP_CAPTION, _STATES)}"
        "</main>"
    )
    first = next((a for a in animation["alarms"]), None)
    slots = animation["residues"]["slots"]
    pick = next((k for k, s in enumerate(slots) if first and s["watcher"] == first["watcher"]), 0)
    select = (
        '(function () { var s = document.getElementById("anim-watcher"); '
        f"if (s && !s.disabled && s.options.length > {pick}) {{ s.value = {script_json(str(pick))};"
        ' s.dispatchEvent(new Event("change")); } })();'
    )
    return page(
        title,
        f'<dl class="flight">{items}</dl>',
        main,
        dict(meta),
        extra_css=_EXTRA_CSS,
        script=flight_script(),
        extra_script=select,
    )
