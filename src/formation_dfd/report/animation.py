"""The formation animation's data: what report.html replays, as plain JSON-able lists.

A finished run (:class:`~formation_dfd.results.result.SimulationResult`) is sampled into
frames at ``rate_hz``; per frame every vehicle's true planar position and its state:

* ``nominal``;
* ``faulty``: the frame's time is at or after the vehicle's first fault time (Eqs. (2), (3));
* ``alarmed``: a watcher that is not itself faulty has raised an alarm about the vehicle at
  or before the frame's time (the windowed rms ‖r‖_τ of Eqs. (8), (24) at J_th; the alarm log of
  ``result.detection``). The alarms a faulty vehicle raises about its healthy predecessors
  (cause ``faulty_watcher``: it sees them move relative to itself) are kept in ``alarms`` but
  do not colour them: nobody in the team acts on them but the faulty vehicle. An alarm is an
  event, so the state stays once raised: the watcher re-links past the vehicle and stops
  watching it, it does not take the alarm back;
* ``detected``: both.

The sensing links (follower -> followed, Sec. II.A) and the watched-vehicle edges (watcher ->
watched) are stored only where they change (a recovery re-links, Sec. III.C), as
``[frame, edges]`` pairs; the residue rms of both axes of every detector slot (‖r‖_τ, Eq. (8)) and
its threshold J_th at ``residue_rate_hz``. Vehicle ids are 1-based throughout, as in the paper.

Positions are rounded to the mm, times to the ms, rms and thresholds to 0.1 mm: the paper's
detections cross J_th by about 1 mm (3 watching 2: rms 0.1712 m against 0.1697 m), which a
rounding to the mm would all but erase from the plot.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from formation_dfd.plots.animation_frames import EPS_S as _EPS_S
from formation_dfd.plots.animation_frames import changes as _changes
from formation_dfd.plots.animation_frames import round_list as _round_list
from formation_dfd.plots.animation_frames import sample_indices as _sample_indices
from formation_dfd.plots.canvas import VEHICLE_COLOURS

if TYPE_CHECKING:
    from formation_dfd.results.result import SimulationResult

__all__ = ["FRAME_STATES", "animation_data"]

FRAME_STATES = ("nominal", "faulty", "alarmed", "detected")
"""Frame states, by their code in ``animation_data(...)["state"]`` (bit 0 faulty, bit 1
alarmed about)."""

FORMAT_VERSION = 1


def _edge_sets(rows: np.ndarray) -> list[list[list[int]]]:
    """Per frame of ``rows`` (n_frames, n, k: 0-based targets, −1 padding), the 1-based edges
    ``[i, j]``, sorted, each once (a vehicle may hold one target in two slots)."""
    return [
        [
            list(e)
            for e in sorted({(i + 1, j + 1) for i, row in enumerate(f) for j in row if j >= 0})
        ]
        for f in rows.tolist()
    ]


def _residue_slots(result: SimulationResult, rows: np.ndarray) -> list[dict[str, Any]]:
    """Per detector slot that ever watches a vehicle: its rms (both axes), J_th and targets."""
    tr = result.traces
    slots = []
    for v in range(result.scenario.n_vehicles):
        for m in range(tr.rms.shape[2]):
            watched = tr.watched[rows, v, m]
            if not (watched >= 0).any():
                continue
            slots.append(
                {
                    "watcher": v + 1,
                    "slot": m,
                    # 1-based watched vehicle, None while the slot watches none
                    "watched": _changes([j + 1 if j >= 0 else None for j in watched.tolist()]),
                    "rms_x": _round_list(tr.rms[rows, v, m, 0], 4),
                    "rms_y": _round_list(tr.rms[rows, v, m, 1], 4),
                    "threshold": _changes(_round_list(tr.threshold[rows, v, m], 4)),
                }
            )
    return slots


def animation_data(
    result: SimulationResult, *, rate_hz: float = 2.0, residue_rate_hz: float = 10.0
) -> dict[str, Any]:
    """The data report.html's animation replays, from a finished run.

    Parameters
    ----------
    result : SimulationResult
        A finished run (one that went non-finite is animated up to where its traces stop).
    rate_hz : float
        Frames per second of simulated time, Hz (the paper's 300 s at 2 Hz: 601 frames). A
        frame shows the last recorded sample at or before its time.
    residue_rate_hz : float
        Samples per second of the residue rms series, Hz, at most the recorded rate (the
        paper's run records at 10 Hz); the rms plot is read at a finer step than the frames.

    Returns
    -------
    dict
        JSON-able (lists, floats, ints, strings and None only):

        * ``version``, ``scenario`` (name), ``rate_hz``, ``n_frames``, ``duration_s``;
        * ``time``: (n_frames,) frame times, s;
        * ``vehicles``: ids 1..n; ``colours``: their identity colours (plots.canvas);
        * ``x``, ``y``: (n_frames, n) true planar position, m (None where not finite);
        * ``state_names`` (:data:`FRAME_STATES`) and ``state``: (n_frames, n) codes into it;
        * ``links``: ``[[frame, [[follower, followed], ...]], ...]``, a new entry where the
          sensing graph changes; ``watched`` likewise for watcher -> watched vehicle;
        * ``faults``: ``{vehicle, time_s, frame, kind, motor}``; ``alarms``: ``{time_s, frame,
          watcher, watched, cause, axis}`` (cause from
          :func:`~formation_dfd.results.detection.classify_alarms`; ``frame`` the first
          frame at or after it); ``recoveries``: ``{time_s, frame, vehicle, dropped, outcome,
          follows}``;
        * ``residues``: ``{rate_hz, time, slots}``, ``slots`` a list of ``{watcher, slot,
          watched, rms_x, rms_y, threshold}``: the rms of r_x and r_y (Eq. (8)), m, per
          sample of ``time`` (None while the slot watches none or warms up), J_th (m) and the
          watched vehicle as ``[[index, value], ...]`` change lists.

    Raises
    ------
    ValueError
        If a rate is not positive or the run recorded no sample.
    """
    from formation_dfd.results.detection import classify_alarms

    if not (rate_hz > 0 and math.isfinite(rate_hz)):
        raise ValueError(f"rate_hz: {rate_hz!r} is not a positive frame rate")
    if not (residue_rate_hz > 0 and math.isfinite(residue_rate_hz)):
        raise ValueError(f"residue_rate_hz: {residue_rate_hz!r} is not a positive rate")
    time = np.asarray(result.time, dtype=float)
    if not len(time):
        raise ValueError("the run recorded no sample: nothing to animate")
    tr = result.traces
    n = result.scenario.n_vehicles
    end = float(time[-1])
    n_frames = math.floor(end * rate_hz + 1e-6) + 1
    frame_time = np.arange(n_frames) / rate_hz
    rows = _sample_indices(time, frame_time)

    onset = result.fault_onset()
    faulty = frame_time[:, None] >= onset[None, :] - _EPS_S
    first_alarm = np.full(n, np.inf)
    classified = classify_alarms(result)
    for alarm, cause in classified:
        if cause == "faulty_watcher":
            continue
        first_alarm[alarm.watched - 1] = min(first_alarm[alarm.watched - 1], alarm.time_s)
    alarmed = frame_time[:, None] >= first_alarm[None, :] - _EPS_S
    state = faulty.astype(np.int64) + 2 * alarmed.astype(np.int64)

    def frame_of(t: float) -> int:
        """The first frame at or after ``t`` (n_frames if none)."""
        return min(math.ceil(t * rate_hz - 1e-6), n_frames)

    record_dt = result.scenario.record_interval
    stride = max(1, round(1.0 / (residue_rate_hz * record_dt)))
    residue_rows = np.arange(0, len(time), stride)

    return {
        "version": FORMAT_VERSION,
        "scenario": result.scenario.name,
        "rate_hz": float(rate_hz),
        "n_frames": n_frames,
        "duration_s": round(end, 3),
        "time": _round_list(frame_time, 3),
        "vehicles": list(range(1, n + 1)),
        "colours": [VEHICLE_COLOURS[v % len(VEHICLE_COLOURS)] for v in range(n)],
        "x": _round_list(tr.state[rows, :, 0], 3),
        "y": _round_list(tr.state[rows, :, 1], 3),
        "state_names": list(FRAME_STATES),
        "state": state.tolist(),
        "links": _changes(_edge_sets(tr.links[rows])),
        "watched": _changes(_edge_sets(tr.watched[rows])),
        "faults": [
            {
                "vehicle": int(f.vehicle),
                "time_s": round(float(f.time), 3),
                "frame": frame_of(f.time),
                "kind": str(f.kind),
                "motor": int(f.motor),
            }
            for f in result.scenario.faults
            if f.time <= end + _EPS_S
        ],
        "alarms": [
            {
                "time_s": round(float(a.time_s), 3),
                "frame": frame_of(a.time_s),
                "watcher": int(a.watcher),
                "watched": int(a.watched),
                "cause": kind,
                "axis": str(a.axis),
            }
            for a, kind in classified
        ],
        "recoveries": [
            {
                "time_s": round(float(r.time_s), 3),
                "frame": frame_of(r.time_s),
                "vehicle": int(r.vehicle),
                "dropped": int(r.dropped),
                "outcome": str(r.outcome),
                "follows": [int(j) for j in r.follows],
            }
            for r in (result.detection.recoveries if result.detection is not None else ())
        ],
        "residues": {
            "rate_hz": round(1.0 / (stride * record_dt), 6),
            "time": _round_list(time[residue_rows], 3),
            "slots": _residue_slots(result, residue_rows),
        },
    }
