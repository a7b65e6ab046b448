"""What the detectors did in a run: alarms, their causes, detections, misses and recoveries.

An alarm by watcher w about vehicle j at time t is one of (docs/detection.md, D6):

* ``detection``: j was faulty at t (its fault time <= t);
* else ``faulty_watcher``: w itself was faulty at t (its own navigation, predicted from the
  forces it commanded rather than those produced, has gone wrong);
* else ``secondary``: j was healthy but chased a faulty vehicle upstream of it, hovered, or had
  re-linked within ``RELINK_SETTLE_S`` before t (its motion answers a fault, not a fault), or
  the watcher itself chased a faulty vehicle or had re-linked within that time (it is dragged
  by the fault or closing a gap: its own navigation estimate, which y is built on, is at its
  worst while it manoeuvres; a vehicle that watches two, its predecessor and the one before,
  and keeps following the faulty predecessor with recovery off, alarms about the healthy one
  before it so);
* else ``fault_free``: a false alarm in fault-free flight.

Every alarm that is not a detection is a false alarm (``false_alarms``), with its cause.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from formation_dfd.results.result import SimulationResult
    from formation_dfd.simulation.detector_tables import DetectorTables

RELINK_SETTLE_S = 15.0
"""s after a re-link during which a vehicle's motion is the re-link's transient: 4/(ξω) of the
nominal follower (ω = 0.35 rad/s, ξ = 0.85) is 13.4 s, the time to settle within 2 %."""

RECOVERY_OUTCOMES = (
    "recovered",
    "orphan_none_left",
    "orphan_out_of_range",
    "orphan_cycle",
    "slots_full",
    "self_suspect",  # its own-consistency check failed: dropped is the vehicle itself
)
ROLE_NAMES = ("leader", "follower", "hovering")
HOVERING = ROLE_NAMES.index("hovering")  # the code in traces.role (onboard.detector)


@dataclass(frozen=True)
class Alarm:
    """One alarm of the loop (1-based ids)."""

    watcher: int
    watched: int
    time_s: float
    axis: str  # "x" or "y": the axis whose rms was the larger at the crossing; "xy": plan
    rms_m: float  # the evaluation at the crossing: m (acceleration), m/s (plan: |r|)
    threshold_m: float  # what it crossed, in the same unit
    # "acceleration": the rms of Eq. (13)'s residue (Sec. III.C); "plan": the plan channel's
    # |r| (onboard.plan_check, docs/detection.md D13)
    channel: str = "acceleration"
    # With the GLR evaluation (detection.evaluation = "glr"): the size of the step in the
    # watched vehicle's acceleration it estimated at the alarm, m/s² (onboard/evaluation.py).
    size_m_s2: float | None = None

    def as_dict(self) -> dict[str, Any]:
        out = {
            "watcher": self.watcher,
            "watched": self.watched,
            "time_s": self.time_s,
            "axis": self.axis,
            "rms": self.rms_m,
            "threshold": self.threshold_m,
            "channel": self.channel,
        }
        if self.size_m_s2 is not None:
            out["size_m_s2"] = self.size_m_s2
        return out


@dataclass(frozen=True)
class Recovery:
    """One re-link triggered by an alarm (1-based ids)."""

    vehicle: int
    time_s: float
    dropped: int
    outcome: str  # RECOVERY_OUTCOMES
    follows: tuple[int, ...]

    def as_dict(self) -> dict[str, Any]:
        return {
            "vehicle": self.vehicle,
            "time_s": self.time_s,
            "dropped": self.dropped,
            "outcome": self.outcome,
            "follows": list(self.follows),
        }


@dataclass(frozen=True, eq=False)
class DetectionEvents:
    """The detectors' logs of one run and the tables they ran with."""

    alarms: tuple[Alarm, ...]
    recoveries: tuple[Recovery, ...]
    alarms_lost: int  # alarms beyond the log's capacity (never in practice; reported if so)
    recoveries_lost: int  # recoveries beyond the log's capacity (likewise)
    tables: DetectorTables


def classify_alarms(result: SimulationResult) -> list[tuple[Alarm, str]]:
    """Each alarm with its kind (module docstring)."""
    events = result.detection
    if events is None:
        return []
    onset = result.fault_onset()
    chasing = result.upstream_fault_mask()
    roles = result.traces.role
    relinked: dict[int, list[float]] = {}
    for r in events.recoveries:
        relinked.setdefault(r.vehicle, []).append(r.time_s)
    for r in result.scenario.relinks:
        relinked.setdefault(r.vehicle, []).append(r.time)
    out = []
    for alarm in events.alarms:
        w, j, t = alarm.watcher, alarm.watched, alarm.time_s
        sample = _sample_at(result.time, t)
        if onset[j - 1] <= t:
            kind = "detection"
        elif onset[w - 1] <= t:
            kind = "faulty_watcher"
        elif _answers_a_fault(sample, j, w, t, chasing, roles, relinked):
            kind = "secondary"
        else:
            kind = "fault_free"
        out.append((alarm, kind))
    return out


def _answers_a_fault(sample, j, w, t, chasing, roles, relinked) -> bool:
    """Whether the alarm of w about j at t answers a fault: j or w chases one, j hovers, or j
    or w re-linked within RELINK_SETTLE_S."""
    if sample is not None and (
        chasing[sample, j - 1] or chasing[sample, w - 1] or roles[sample, j - 1] == HOVERING
    ):
        return True
    times = relinked.get(j, []) + relinked.get(w, [])
    # Strictly before: the alarm's own recovery happens at its time.
    return any(0.0 < t - s <= RELINK_SETTLE_S for s in times)


def _sample_at(times: np.ndarray, t: float) -> int | None:
    """The last recorded sample at or before t (None before the first)."""
    if not len(times):
        return None
    i = int(np.searchsorted(times, t + 1e-9, side="right")) - 1
    return i if i >= 0 else None


def min_distance(positions: np.ndarray, times: np.ndarray) -> dict[str, Any]:
    """Smallest distance between two vehicles over the recorded samples, m, and when.

    ``positions`` (n_samples, n, 3). Brute force per sample for small fleets, a k-d tree
    (SciPy) beyond 64 vehicles, so that a 10,000-vehicle run stays O(n log n) per sample.
    """
    n = positions.shape[1]
    if n < 2 or not len(times):
        return {"min_m": None, "time_s": None, "vehicles": None}
    best = (math.inf, 0, 0, 0)
    if n <= 64:
        iu, ju = np.triu_indices(n, 1)
        d = np.linalg.norm(positions[:, iu] - positions[:, ju], axis=2)
        d = np.where(np.isfinite(d), d, np.inf)
        flat = int(np.argmin(d))
        k, p = divmod(flat, d.shape[1])
        best = (float(d[k, p]), k, int(iu[p]), int(ju[p]))
    else:
        from scipy.spatial import cKDTree

        for k in range(len(times)):
            pts = positions[k]
            if not np.all(np.isfinite(pts)):
                continue
            dist, idx = cKDTree(pts).query(pts, k=2)
            i = int(np.argmin(dist[:, 1]))
            if dist[i, 1] < best[0]:
                best = (float(dist[i, 1]), k, i, int(idx[i, 1]))
    if not math.isfinite(best[0]):
        return {"min_m": None, "time_s": None, "vehicles": None}
    a, b = sorted((best[2] + 1, best[3] + 1))
    return {"min_m": best[0], "time_s": float(times[best[1]]), "vehicles": [a, b]}


def attitude_excursions(result: SimulationResult) -> dict[str, dict[str, Any]]:
    """Vehicles whose pitch or roll passed 90°, where Eq. (A1)'s Euler angles stop meaning
    anything (the model's attitude is no longer a small rotation of hover: a flipped vehicle).

    Per such vehicle: the first recorded time and the fraction of the samples after it spent
    beyond 90°.
    """
    att = result.traces.state[:, :, 4:6]
    beyond = np.any(np.abs(att) > math.pi / 2, axis=2)
    out = {}
    for v in np.flatnonzero(beyond.any(axis=0)):
        first = int(np.argmax(beyond[:, v]))
        out[str(v + 1)] = {
            "first_s": float(result.time[first]),
            "fraction_after": float(np.mean(beyond[first:, v])),
        }
    return out


def watch_segments(result: SimulationResult):
    """Where each detector slot watched each vehicle, from the moment it may alarm.

    Yields ``(watcher, slot, watched, usable, live, rms)`` (0-based ids): ``live`` the recorded
    samples at which the slot watched ``watched`` with a finite rms, ``usable`` those at least
    ``max(detection.warmup, detection.window)`` after the slot started watching it (the
    kernel's warm-up), ``rms`` the slot's larger axis rms (m) over all samples. What the
    calibration's peaks and the campaigns' envelopes read.
    """
    det = result.scenario.detection
    warmup = max(det.warmup, det.window)
    tr, t = result.traces, result.time
    if tr.rms.shape[2] == 0 or not len(t):
        return
    with np.errstate(invalid="ignore"):
        rms = np.fmax(tr.rms[..., 0], tr.rms[..., 1])  # (samples, n, slots); NaN where not live
    _, n, slots = tr.watched.shape
    for v in range(n):
        for m in range(slots):
            w = tr.watched[:, v, m]
            live = (w >= 0) & np.isfinite(rms[:, v, m])
            if not live.any():
                continue
            # A segment starts where the slot starts watching a vehicle (or watches another).
            start = live & np.concatenate(([True], (w[1:] != w[:-1]) | ~live[:-1]))
            seg_start = np.maximum.accumulate(np.where(start, t, -np.inf))
            usable = live & (t >= seg_start + warmup - 1e-9)
            for j in np.unique(w[live]):
                yield v, m, int(j), usable & (w == j), live & (w == j), rms[:, v, m]


def detection_summary(result: SimulationResult) -> dict[str, Any]:
    """The ``summary.json`` keys of issue 7, item 6 (empty lists without detectors)."""
    events = result.detection
    sc = result.scenario
    onset = result.fault_onset()
    classified = classify_alarms(result)
    detections: dict[str, Any] = {}
    for alarm, kind in classified:
        key = str(alarm.watched)
        if kind == "detection" and key not in detections:
            detections[key] = {
                "detected_by": alarm.watcher,
                "time_s": alarm.time_s,
                "delay_s": alarm.time_s - float(onset[alarm.watched - 1]),
            }
    end = float(result.time[-1]) if len(result.time) else 0.0
    watched_ever = set()
    if events is not None:
        watched_ever = {j for row in events.tables.watched for j in row}
        watched_ever |= {j for r in events.recoveries for j in r.follows}
    missed = [
        {"vehicle": v, "fault_time_s": float(onset[v - 1]), "watched": v in watched_ever}
        for v in sorted({f.vehicle for f in sc.faults})
        if onset[v - 1] <= end and str(v) not in detections
    ]
    false_alarms = [{**a.as_dict(), "cause": kind} for a, kind in classified if kind != "detection"]
    counts = {k: 0 for k in ("detection", "fault_free", "secondary", "faulty_watcher")}
    for _, kind in classified:
        counts[kind] += 1
    final_links = result.traces.links[-1] if len(result.time) else result.traces.links[0]
    roles = result.traces.role[-1] if len(result.time) else result.traces.role[0]
    out: dict[str, Any] = {
        "enabled": events is not None,
        "alarms": [a.as_dict() for a, _ in classified],
        "detections": detections,
        "false_alarms": false_alarms,
        "alarm_counts": counts,
        "missed": missed,
        "recoveries": [r.as_dict() for r in events.recoveries] if events else [],
        "links_at_end": {
            str(v + 1): [int(j) + 1 for j in row if j >= 0]
            for v, row in enumerate(final_links.tolist())
        },
        "roles_at_end": {str(v + 1): ROLE_NAMES[int(r)] for v, r in enumerate(roles)},
    }
    if events is not None:
        out["thresholds"] = events.tables.to_dict()
        out["alarms_lost"] = events.alarms_lost
        out["recoveries_lost"] = events.recoveries_lost
    return out
