"""Results as data: the traces of a run, its xarray Dataset, its summary and its folder."""

from __future__ import annotations

import itertools
import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from formation_dfd.formation.graph import marked_upstream
from formation_dfd.interrupts import deferred
from formation_dfd.results.folder import staged_folder
from formation_dfd.sensors.suite import CONSISTENCY_SENSORS, MEASURED_NAMES, MEASURED_UNITS
from formation_dfd.vehicle.dynamics import STATE_NAMES, STATE_UNITS

if TYPE_CHECKING:
    import xarray as xr

    from formation_dfd.results.detection import DetectionEvents
    from formation_dfd.scenarios.schema import Scenario

SETTLE_TIME_S = 60.0  # spacing statistics start after the start-up transient (issue #2)
FLY_AWAY_M = 10.0  # a vehicle this far from where its law puts it is said to have left
NON_FINITE_LISTED = 20  # the summary names at most this many of the figures it gives as null


def _finite_or_null(value: Any, where: str = "") -> tuple[Any, list[str]]:
    """``value`` with every NaN or infinite number replaced by None, and where they were.

    Dicts and lists are walked; ``where`` is a dotted path (``formation.spacing_error_m.3.max``).
    """
    if isinstance(value, dict):
        out, nulled = {}, []
        for key, item in value.items():
            out[key], inner = _finite_or_null(item, f"{where}.{key}" if where else str(key))
            nulled += inner
        return out, nulled
    if isinstance(value, list | tuple):
        items = [_finite_or_null(item, f"{where}[{k}]") for k, item in enumerate(value)]
        return [v for v, _ in items], [w for _, inner in items for w in inner]
    if isinstance(value, float | np.floating) and not math.isfinite(value):
        return None, [where]
    return value, []


def upstream_fault_onset(
    links: np.ndarray, onset: np.ndarray
) -> tuple[np.ndarray, list[frozenset[int]]]:
    """Per vehicle: the earliest fault time upstream of it, and which faulty vehicles are there.

    Parameters
    ----------
    links : ndarray of int, shape (n, n_links)
        0-based sensed vehicles of each vehicle, −1 padding (one sample of ``Traces.links``);
        the graph is acyclic (``FormationGraph`` validates it).
    onset : ndarray, shape (n,)
        Earliest fault time per vehicle, s; +inf for a healthy one.

    Returns
    -------
    chain_onset : ndarray, shape (n,)
        Minimum of ``onset`` over every vehicle reached from it by links, s (+inf if none).
    sources : list of frozenset of int
        The 0-based vehicles with a finite onset among those reached.

    Notes
    -----
    The faulty vehicles upstream are :func:`~formation_dfd.formation.graph.marked_upstream`'s
    (one topological pass); the chain's onset is the earliest of theirs.
    """
    rows = tuple(tuple(j + 1 for j in row if j >= 0) for row in links.tolist())
    faulty = [v + 1 for v, t in enumerate(onset.tolist()) if math.isfinite(t)]
    sources = [frozenset(j - 1 for j in ids) for ids in marked_upstream(rows, faulty)]
    chain = np.array([min((onset[j] for j in found), default=math.inf) for found in sources])
    return chain, sources


def _sample_statistics(values: np.ndarray, times: np.ndarray) -> dict[str, Any]:
    """Mean and max of ``values`` (m), their count, and the first and last of ``times`` (s)."""
    if values.size == 0:
        return {"mean": None, "max": None, "samples": 0, "from_s": None, "to_s": None}
    return {
        "mean": float(np.mean(values)),
        "max": float(np.max(values)),
        "samples": int(values.size),
        "from_s": float(times[0]),
        "to_s": float(times[-1]),
    }


def _constant_link_spans(links: np.ndarray) -> list[tuple[int, int]]:
    """``[start, stop)`` sample ranges over which ``links`` (n_samples, n, n_links) is constant."""
    if not len(links):
        return []
    change = np.flatnonzero(np.any(links[1:] != links[:-1], axis=(1, 2))) + 1
    edges = [0, *change.tolist(), len(links)]
    return list(itertools.pairwise(edges))


DETECTOR_POSITION_NAME = "own position the detectors read (GPS corrections released)"
CONSISTENCY_NAME = "own-consistency: mean normalised innovation squared"
PLAN_RESIDUE_NAME = "plan channel: |velocity - plan velocity| of the watched vehicle"
PLAN_THRESHOLD_NAME = "plan channel: threshold (J_v, or J_c near a corner)"


@dataclass(frozen=True)
class Traces:
    """Recorded signals, each shaped (n_samples, n_vehicles, ...)."""

    state: np.ndarray  # (.., 12) true state
    estimate: np.ndarray  # (.., 12) onboard navigation estimate
    # (.., 2) m: the own position (x, y) the detectors read: the estimate with each GPS
    # correction released over detection.gps_release (equal to estimate[..., :2] when 0)
    detector_position: np.ndarray
    # (.., 5) own-consistency: exponential mean of the normalised innovation squared of the
    # GPS, sonar, tilt and compass, and of the IMU's measured-against-commanded acceleration
    # (each 1 while the vehicle's model of itself holds)
    consistency: np.ndarray
    measured: np.ndarray  # (.., 6) held sensor outputs
    relative: np.ndarray  # (.., 2) held range (m) and bearing (rad) to the first sensed vehicle
    forces: np.ndarray  # (.., 4) motor forces produced, N
    command: np.ndarray  # (.., 2) pitch and roll commands, rad
    target: np.ndarray  # (.., 2) where the law puts the vehicle (leader: reference), m
    heading: np.ndarray  # (..,) course ψ_i used in the offsets, rad
    links: np.ndarray  # (.., n_links) 0-based followed vehicles, −1 padding
    # Detectors, per slot of the sensing row (Ld slots with detection, 0 without):
    residue: np.ndarray  # (.., Ld, 2) m, r_x and r_y of Eq. (13); NaN if the slot watches none
    rms: np.ndarray  # (.., Ld, 2) m, windowed rms of r_x and r_y
    threshold: np.ndarray  # (.., Ld) m, J_th of the slot
    watched: np.ndarray  # (.., Ld) 0-based watched vehicle, −1 for none
    alarmed: np.ndarray  # (.., Ld) bool, the slot has raised its alarm
    role: np.ndarray  # (..,) 0 leader, 1 follower, 2 hovering (onboard/detector.py)
    # The plan channel (onboard/plan_check.py), per slot; NaN where it does not run:
    plan_residue: np.ndarray  # (.., Ld) m/s, |r|, the velocity against the plan's
    plan_threshold: np.ndarray  # (.., Ld) m/s, the threshold it is held against there

    @classmethod
    def empty(cls, n_samples: int, n_vehicles: int, n_links: int, n_slots: int = 0) -> Traces:
        """Preallocated (NaN-filled) traces for the kernel to write into."""
        shape = (n_samples, n_vehicles)
        return cls(
            residue=np.full((*shape, n_slots, 2), np.nan),
            rms=np.full((*shape, n_slots, 2), np.nan),
            threshold=np.full((*shape, n_slots), np.nan),
            watched=np.full((*shape, n_slots), -1, dtype=np.int64),
            alarmed=np.zeros((*shape, n_slots), dtype=np.bool_),
            role=np.zeros(shape, dtype=np.int64),
            plan_residue=np.full((*shape, n_slots), np.nan),
            plan_threshold=np.full((*shape, n_slots), np.nan),
            state=np.full((*shape, 12), np.nan),
            estimate=np.full((*shape, 12), np.nan),
            detector_position=np.full((*shape, 2), np.nan),
            consistency=np.full((*shape, 5), np.nan),
            measured=np.full((*shape, 6), np.nan),
            relative=np.full((*shape, 2), np.nan),
            forces=np.full((*shape, 4), np.nan),
            command=np.full((*shape, 2), np.nan),
            target=np.full((*shape, 2), np.nan),
            heading=np.full(shape, np.nan),
            links=np.full((*shape, n_links), -1, dtype=np.int64),
        )

    @classmethod
    def nbytes_for(cls, n_samples: int, n_vehicles: int, n_links: int, n_slots: int = 0) -> int:
        """Bytes that :meth:`empty` allocates, from one sample of it (without allocating all)."""
        one = cls.empty(1, n_vehicles, n_links, n_slots)
        return n_samples * sum(getattr(one, f.name).nbytes for f in fields(one))

    def truncated(self, n_samples: int) -> Traces:
        """The first ``n_samples`` samples (a run stopped by a NaN records fewer)."""
        return Traces(**{f.name: getattr(self, f.name)[:n_samples] for f in fields(self)})


@dataclass(frozen=True)
class SimulationResult:
    """One run: its scenario, seed, traces and how it ended.

    ``status`` is ``"complete"`` or ``"nan_value"``; for the latter ``nan_vehicle`` (1-based)
    and ``nan_time`` (s) say where the state stopped being finite, and the traces stop there.
    ``time`` is in s; :attr:`dataset` gives every trace with its unit.

    Examples
    --------
    >>> import formation_dfd as fd
    >>> scenario = fd.load_scenario("paper").override(n_vehicles=2, duration=2.0, faults=[])
    >>> result = fd.simulate(scenario, seed=1)
    >>> result.summary()["status"], result.summary()["n_vehicles"]
    ('complete', 2)
    >>> dict(result.dataset.sizes)["vehicle"]
    2
    """

    scenario: Scenario
    seed: int
    time: np.ndarray  # (n_samples,) s
    traces: Traces
    status: str
    nan_vehicle: int | None = None
    nan_time: float | None = None
    wall_time_s: float = math.nan
    detection: DetectionEvents | None = None  # the detectors' alarms and recoveries
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    # ------------------------------------------------------------------ derived signals
    @property
    def vehicles(self) -> np.ndarray:
        """Vehicle ids 1..n."""
        return np.arange(1, self.scenario.n_vehicles + 1)

    def spacing_error(self) -> np.ndarray:
        """Distance between each vehicle and where its law puts it, m, shape (n_samples, n).

        For a follower: ``|Σ_j k_ij (p_j − p*_ij) − p_i|`` with true positions and the course ψ_i
        it flies on (Eq. A4 at equilibrium). For the leader: the distance to the reference.

        Examples
        --------
        Two vehicles for 2 s, the leader's motor 1 off from t = 1 s (the flight of every example
        of this class's methods):

        >>> import formation_dfd as fd
        >>> fault = fd.Fault(vehicle=1, time=1.0, kind="motor_off")  # motor 1, t = 1 s
        >>> sc = fd.load_scenario("paper").override(n_vehicles=2, duration=2.0, faults=[fault])
        >>> result = fd.simulate(sc, seed=1)
        >>> err = result.spacing_error()  # m, at the 10 Hz of the traces
        >>> err.shape, err[0].tolist()
        ((21, 2), [0.0, 0.0])
        >>> round(float(err[-1, 0]), 1)  # m: the leader, 1 s after its fault
        1.6
        """
        return np.hypot(
            self.traces.target[..., 0] - self.traces.state[..., 0],
            self.traces.target[..., 1] - self.traces.state[..., 1],
        )

    def fault_onset(self) -> np.ndarray:
        """Earliest fault time per vehicle, s, shape (n,); +inf for a healthy vehicle.

        Examples
        --------
        The leader's motor 1 stops at t = 1 s; vehicle 2 stays healthy:

        >>> import formation_dfd as fd
        >>> fault = fd.Fault(vehicle=1, time=1.0, kind="motor_off")  # motor 1, t = 1 s
        >>> sc = fd.load_scenario("paper").override(n_vehicles=2, duration=2.0, faults=[fault])
        >>> result = fd.simulate(sc, seed=1)
        >>> result.fault_onset()  # s
        array([ 1., inf])
        """
        onset = np.full(self.scenario.n_vehicles, np.inf)
        for f in self.scenario.faults:
            onset[f.vehicle - 1] = min(onset[f.vehicle - 1], f.time)
        return onset

    def upstream_fault_mask(self) -> np.ndarray:
        """(n_samples, n): a vehicle it senses, directly or through a chain, has faulted.

        The chain is read in the sensing graph of each sample, so a re-link that leaves the
        faulty vehicle behind ends it. A healthy follower whose mask is set *chases*: its
        spacing error measures the runaway ahead, not how well it keeps formation.

        Examples
        --------
        Vehicle 2 senses the leader, whose motor 1 stops at t = 1 s:

        >>> import formation_dfd as fd
        >>> fault = fd.Fault(vehicle=1, time=1.0, kind="motor_off")  # motor 1, t = 1 s
        >>> sc = fd.load_scenario("paper").override(n_vehicles=2, duration=2.0, faults=[fault])
        >>> result = fd.simulate(sc, seed=1)
        >>> mask = result.upstream_fault_mask()
        >>> bool(mask[result.time >= 1.0, 1].all()), bool(mask[:, 0].any())
        (True, False)
        """
        onset = self.fault_onset()
        links = self.traces.links
        out = np.zeros((len(self.time), self.scenario.n_vehicles), dtype=bool)
        for start, stop in _constant_link_spans(links):
            chain_onset, _ = upstream_fault_onset(links[start], onset)
            out[start:stop] = self.time[start:stop, None] >= chain_onset[None, :]
        return out

    def healthy_mask(self) -> np.ndarray:
        """(n_samples, n): after the settling time, the vehicle and all upstream of it healthy.

        "Upstream" is :meth:`upstream_fault_mask`'s: what the vehicle senses, directly or
        through a chain of links.

        Examples
        --------
        Samples count only from the settling time, 60 s (``SETTLE_TIME_S``): a 2 s flight has
        none.

        >>> import formation_dfd as fd
        >>> fault = fd.Fault(vehicle=1, time=1.0, kind="motor_off")  # motor 1, t = 1 s
        >>> sc = fd.load_scenario("paper").override(n_vehicles=2, duration=2.0, faults=[fault])
        >>> result = fd.simulate(sc, seed=1)
        >>> healthy = result.healthy_mask()
        >>> healthy.shape, bool(healthy.any())
        ((21, 2), False)
        """
        t = self.time[:, None]
        healthy = t < self.fault_onset()[None, :]
        return healthy & ~self.upstream_fault_mask() & (t >= SETTLE_TIME_S)

    def chasing_mask(self) -> np.ndarray:
        """(n_samples, n): after the settling time, healthy but behind a faulty vehicle.

        Examples
        --------
        Vehicle 2 is behind the faulty leader from t = 1 s (:meth:`upstream_fault_mask`), but
        samples count only from the settling time, 60 s (``SETTLE_TIME_S``):

        >>> import formation_dfd as fd
        >>> fault = fd.Fault(vehicle=1, time=1.0, kind="motor_off")  # motor 1, t = 1 s
        >>> sc = fd.load_scenario("paper").override(n_vehicles=2, duration=2.0, faults=[fault])
        >>> result = fd.simulate(sc, seed=1)
        >>> bool(result.chasing_mask().any()), bool(result.upstream_fault_mask()[-1, 1])
        (False, True)
        """
        t = self.time[:, None]
        healthy = t < self.fault_onset()[None, :]
        return healthy & self.upstream_fault_mask() & (t >= SETTLE_TIME_S)

    def chased_faults(self) -> dict[int, list[int]]:
        """Per vehicle (1-based): the faulty vehicles upstream of it at some chasing sample.

        Unlike :meth:`chasing_mask`, this reads every sample, the settling time's too.

        Examples
        --------
        Vehicle 2 flies behind the leader, whose motor 1 stops at t = 1 s:

        >>> import formation_dfd as fd
        >>> fault = fd.Fault(vehicle=1, time=1.0, kind="motor_off")  # motor 1, t = 1 s
        >>> sc = fd.load_scenario("paper").override(n_vehicles=2, duration=2.0, faults=[fault])
        >>> result = fd.simulate(sc, seed=1)
        >>> result.chased_faults()
        {1: [], 2: [1]}
        """
        onset = self.fault_onset()
        links = self.traces.links
        chased: dict[int, set[int]] = {v: set() for v in range(1, self.scenario.n_vehicles + 1)}
        for start, stop in _constant_link_spans(links):
            _, sources = upstream_fault_onset(links[start], onset)
            last = self.time[stop - 1]
            for v, faulty in enumerate(sources):
                if last < onset[v]:
                    chased[v + 1].update(j + 1 for j in faulty if onset[j] <= last)
        return {v: sorted(s) for v, s in chased.items()}

    # ------------------------------------------------------------------ summary
    def ground_contact_times(self) -> dict[int, float]:
        """First recorded time (s) at which each vehicle that did so reached the ground (z ≥ 0).

        Eq. (A1) has no ground: a vehicle that sinks (a motor off, say) goes on through z = 0.
        The traces after this time are not physical; the summary gives it so nobody reads them
        as if they were.

        Examples
        --------
        In the 1 s since its motor 1 stopped, the leader has sunk less than 0.2 m from 10 m up:

        >>> import formation_dfd as fd
        >>> fault = fd.Fault(vehicle=1, time=1.0, kind="motor_off")  # motor 1, t = 1 s
        >>> sc = fd.load_scenario("paper").override(n_vehicles=2, duration=2.0, faults=[fault])
        >>> result = fd.simulate(sc, seed=1)
        >>> result.ground_contact_times()
        {}
        >>> round(float(result.traces.state[-1, 0, 2]), 1)  # z, m, positive down
        -9.8
        """
        if not len(self.time):
            return {}
        z = self.traces.state[:, :, 2]
        below = z >= 0.0
        return {
            v + 1: float(self.time[np.argmax(below[:, v])])
            for v in range(z.shape[1])
            if below[:, v].any()
        }

    def upstream_faulty(self) -> dict[int, list[int]]:
        """Per vehicle (1-based): the faulty vehicles upstream of it in the final sensing graph.

        A follower whose own predecessor is healthy but follows, further up, a faulty vehicle
        (in the paper's run without recovery, vehicle 4 behind 3 behind the faulty 2) is counted
        in the spacing statistics, yet it chases a runaway: this says so. One topological pass
        over the graph (:func:`~formation_dfd.formation.graph.marked_upstream`), O(n log n) for
        a few faults.

        Examples
        --------
        At the end of the flight vehicle 2 still senses the faulty leader:

        >>> import formation_dfd as fd
        >>> fault = fd.Fault(vehicle=1, time=1.0, kind="motor_off")  # motor 1, t = 1 s
        >>> sc = fd.load_scenario("paper").override(n_vehicles=2, duration=2.0, faults=[fault])
        >>> result = fd.simulate(sc, seed=1)
        >>> result.upstream_faulty()[2], result.upstream_faulty()[1]  # ids; none ahead of 1
        ([1], [])
        """
        end = self.time[-1] if len(self.time) else -math.inf
        faulty = {f.vehicle for f in self.scenario.faults if f.time <= end}
        links = self.traces.links[-1] if len(self.time) else self.traces.links[0]
        rows = tuple(tuple(j + 1 for j in row if j >= 0) for row in links.tolist())
        return {v: list(ids) for v, ids in enumerate(marked_upstream(rows, faulty), start=1)}

    def spacing_statistics(self) -> dict[str, dict[str, Any]]:
        """Per follower (keyed by id): mean and max spacing error over the healthy samples.

        Also ``samples`` (how many), ``from_s`` and ``to_s`` (the first and last of them, s;
        they need not be contiguous: a re-link can end a chase) and ``upstream_faulty``
        (:meth:`upstream_faulty`). Samples while the follower chases are in
        :meth:`chaser_statistics` instead.

        Examples
        --------
        Samples count only from the settling time, 60 s: a 2 s flight gives none (the figures
        are then None), and says that vehicle 2 flies behind the faulty leader:

        >>> import formation_dfd as fd
        >>> fault = fd.Fault(vehicle=1, time=1.0, kind="motor_off")  # motor 1, t = 1 s
        >>> sc = fd.load_scenario("paper").override(n_vehicles=2, duration=2.0, faults=[fault])
        >>> result = fd.simulate(sc, seed=1)
        >>> result.spacing_statistics()["2"]
        {'mean': None, 'max': None, 'samples': 0, 'from_s': None, 'to_s': None,
         'upstream_faulty': [1]}
        """
        err = self.spacing_error()
        mask = self.healthy_mask()
        out: dict[str, dict[str, Any]] = {}
        leaders = self.traces.links[0, :, 0] < 0
        upstream = self.upstream_faulty()
        for v in range(self.scenario.n_vehicles):
            if leaders[v]:
                continue
            out[str(v + 1)] = _sample_statistics(err[mask[:, v], v], self.time[mask[:, v]])
            out[str(v + 1)]["upstream_faulty"] = upstream[v + 1]
        return out

    def chaser_statistics(self) -> dict[str, dict[str, Any]]:
        """Per healthy follower behind a faulty vehicle: its spacing error while it chases.

        Over the samples of :meth:`chasing_mask`; the same keys as :meth:`spacing_statistics`
        but ``chasing`` (the faulty vehicles upstream then) for ``upstream_faulty``. Followers
        that never chase are left out.

        Examples
        --------
        Vehicle 2 chases the faulty leader from t = 1 s, before the settling time (60 s) at
        which samples begin to count, so it is left out:

        >>> import formation_dfd as fd
        >>> fault = fd.Fault(vehicle=1, time=1.0, kind="motor_off")  # motor 1, t = 1 s
        >>> sc = fd.load_scenario("paper").override(n_vehicles=2, duration=2.0, faults=[fault])
        >>> result = fd.simulate(sc, seed=1)
        >>> result.chaser_statistics()
        {}
        """
        err = self.spacing_error()
        mask = self.chasing_mask()
        chased = self.chased_faults()
        out: dict[str, dict[str, Any]] = {}
        for v in np.flatnonzero(mask.any(axis=0)):
            out[str(v + 1)] = _sample_statistics(err[mask[:, v], v], self.time[mask[:, v]])
            out[str(v + 1)]["chasing"] = chased[v + 1]
        return out

    def summary(self) -> dict[str, Any]:
        """The headline numbers written to ``summary.json``, valid JSON always.

        A number that came out NaN or infinite (a run that went non-finite, a statistic over no
        sample) is given as ``None`` (JSON null), and ``non_finite`` then says which and why.

        Examples
        --------
        The headline numbers of the flight, the leader's motor 1 off from t = 1 s:

        >>> import formation_dfd as fd
        >>> fault = fd.Fault(vehicle=1, time=1.0, kind="motor_off")  # motor 1, t = 1 s
        >>> sc = fd.load_scenario("paper").override(n_vehicles=2, duration=2.0, faults=[fault])
        >>> result = fd.simulate(sc, seed=1)
        >>> summary = result.summary()
        >>> summary["faults"]  # time_s in s
        [{'vehicle': 1, 'motor': 1, 'kind': 'motor_off', 'time_s': 1.0}]
        >>> leader = summary["faulty_vehicles"]["1"]
        >>> round(leader["distance_from_law_m"], 1), leader["left_formation"]  # m
        (1.6, False)
        """
        summary, nulled = _finite_or_null(self._raw_summary())
        if nulled:
            if self.status == "complete":
                reason = "these figures came out NaN or infinite"
            else:
                reason = (
                    f"the state of vehicle {self.nan_vehicle} stopped being finite at "
                    f"t = {self.nan_time:g} s; these figures came out NaN or infinite"
                )
            summary["non_finite"] = {
                "reason": f"{reason} and are given as null",
                "count": len(nulled),
                "fields": nulled[:NON_FINITE_LISTED],
            }
        return summary

    def _raw_summary(self) -> dict[str, Any]:
        from formation_dfd.results.detection import (
            HOVERING,
            attitude_excursions,
            detection_summary,
            min_distance,
        )

        sc = self.scenario
        err = self.spacing_error()
        final = self.traces.state[-1] if len(self.time) else np.full((sc.n_vehicles, 12), np.nan)
        faulty = sorted({f.vehicle for f in sc.faults})
        departures = {}
        ground = self.ground_contact_times()
        roles = self.traces.role[-1] if len(self.time) else self.traces.role[0]
        for v in faulty:
            e_end = float(err[-1, v - 1]) if len(self.time) else math.nan
            others = np.delete(final[:, :3], v - 1, axis=0)
            nearest = (
                float(np.min(np.linalg.norm(others - final[v - 1, :3], axis=1)))
                if len(others)
                else math.nan
            )
            hovering = bool(roles[v - 1] == HOVERING)
            departures[str(v)] = {
                "final_position_m": [float(x) for x in final[v - 1, :3]],
                # A vehicle in the safe hover has no formation law: its target is where it is.
                "distance_from_law_m": None if hovering else e_end,
                "nearest_vehicle_m": nearest,
                "hovering": hovering,
                "left_formation": bool(e_end > FLY_AWAY_M or (hovering and nearest > FLY_AWAY_M)),
                "ground_contact_s": ground.get(v),
            }
        leader_err = err[self.time >= SETTLE_TIME_S, 0] if len(self.time) else np.array([])
        closest = min_distance(self.traces.state[:, :, :3], self.time)
        safety = sc.detection.safety_distance
        closest["safety_distance_m"] = safety
        closest["below_safety"] = closest["min_m"] is not None and closest["min_m"] < safety
        return {
            "scenario": sc.name,
            "seed": self.seed,
            "duration_s": sc.duration,
            "dt_s": sc.dt,
            "n_vehicles": sc.n_vehicles,
            "status": self.status,
            "nan": None
            if self.status == "complete"
            else {"vehicle": self.nan_vehicle, "time_s": self.nan_time},
            "guidance_law": "printed (A4)"
            if sc.guidance.feedforward == "none"
            else "A4 + plan feed-forward",
            "ideal_sensors": sc.sensors.ideal,
            "faults": [f.as_dict() for f in sc.faults],
            "formation": {
                "spacing_error_m": self.spacing_statistics(),
                "chasing_spacing_error_m": self.chaser_statistics(),
                "settle_time_s": SETTLE_TIME_S,
                "samples": {
                    "spacing_error_m": "after settle_time_s, while the follower and every "
                    "vehicle upstream of it (sensed directly or through a chain) are healthy",
                    "chasing_spacing_error_m": "after settle_time_s, while the follower is "
                    "healthy but a vehicle upstream of it is faulty",
                },
                "leader_tracking_error_m": {
                    "mean": float(np.mean(leader_err)) if leader_err.size else None,
                    "max": float(np.max(leader_err)) if leader_err.size else None,
                },
            },
            "detection": detection_summary(self),
            "faulty_vehicles": departures,
            "ground_contact_s": {str(v): s for v, s in ground.items()},
            "closest_approach": closest,
            "attitude_beyond_90deg": attitude_excursions(self),
            "wall_time_s": self.wall_time_s,
        }

    # ------------------------------------------------------------------ xarray
    @property
    def dataset(self) -> xr.Dataset:
        """All traces as an xarray Dataset (time × vehicle × channel), units in attributes."""
        if "dataset" not in self._cache:
            self._cache["dataset"] = self._build_dataset()
        return self._cache["dataset"]

    def _build_dataset(self) -> xr.Dataset:
        import xarray as xr

        from formation_dfd.results.traces_file import RMS_DESCRIPTION

        tr = self.traces
        tv = ("time", "vehicle")

        def var(data, dims, units, long_name):
            return xr.Variable(dims, data, {"units": units, "long_name": long_name})

        ds = xr.Dataset(
            {
                "state": var(tr.state, (*tv, "state_channel"), "see state_units", "true state"),
                "estimate": var(
                    tr.estimate, (*tv, "state_channel"), "see state_units", "onboard estimate"
                ),
                "detector_position": var(
                    tr.detector_position, (*tv, "axis_xy"), "m", DETECTOR_POSITION_NAME
                ),
                "consistency": var(
                    tr.consistency, (*tv, "consistency_sensor"), "1", CONSISTENCY_NAME
                ),
                "measured": var(
                    tr.measured, (*tv, "sensor_channel"), "see sensor_units", "held sensor output"
                ),
                "relative_range": var(
                    tr.relative[..., 0], tv, "m", "measured range to first sensed vehicle"
                ),
                "relative_bearing": var(
                    tr.relative[..., 1], tv, "rad", "measured body-frame bearing to it"
                ),
                "motor_force": var(tr.forces, (*tv, "motor"), "N", "motor force produced"),
                "attitude_command": var(
                    tr.command, (*tv, "axis_pr"), "rad", "pitch and roll commands (A3/A4)"
                ),
                "target": var(tr.target, (*tv, "axis_xy"), "m", "where the law puts the vehicle"),
                "spacing_error": var(
                    self.spacing_error(), tv, "m", "distance to where the law puts the vehicle"
                ),
                "heading": var(tr.heading, tv, "rad", "course psi_i used in the offsets"),
                "links": var(tr.links + 1, (*tv, "link"), "1", "followed vehicle ids (0: none)"),
                "role": var(tr.role, tv, "1", "0 leader, 1 follower, 2 hovering (safe action)"),
                "residue": var(
                    tr.residue, (*tv, "slot", "axis_xy"), "m", "residue r of Eq. (13) per slot"
                ),
                "residue_rms": var(tr.rms, (*tv, "slot", "axis_xy"), "m", RMS_DESCRIPTION),
                "threshold": var(tr.threshold, (*tv, "slot"), "m", "J_th of the slot"),
                "watched": var(
                    tr.watched + 1, (*tv, "slot"), "1", "vehicle the slot watches (0: none)"
                ),
                "alarm": var(
                    tr.alarmed.astype(np.int8), (*tv, "slot"), "1", "the slot has alarmed"
                ),
                "plan_residue": var(tr.plan_residue, (*tv, "slot"), "m/s", PLAN_RESIDUE_NAME),
                "plan_threshold": var(tr.plan_threshold, (*tv, "slot"), "m/s", PLAN_THRESHOLD_NAME),
            },
            coords={
                "time": ("time", self.time, {"units": "s"}),
                "vehicle": ("vehicle", self.vehicles),
                "state_channel": ("state_channel", list(STATE_NAMES)),
                "state_units": ("state_channel", list(STATE_UNITS)),
                "sensor_channel": ("sensor_channel", list(MEASURED_NAMES)),
                "sensor_units": ("sensor_channel", list(MEASURED_UNITS)),
                "motor": ("motor", [1, 2, 3, 4]),
                "axis_pr": ("axis_pr", ["pitch", "roll"]),
                "axis_xy": ("axis_xy", ["x", "y"]),
                "consistency_sensor": ("consistency_sensor", list(CONSISTENCY_SENSORS)),
                "link": ("link", np.arange(tr.links.shape[2])),
                "slot": ("slot", np.arange(tr.residue.shape[2])),
            },
            attrs={
                "title": f"formation-dfd run of scenario {self.scenario.name}",
                "scenario": self.scenario.name,
                "seed": self.seed,
                "status": self.status,
                "dt_s": self.scenario.dt,
                "z_axis": "positive down",
                "scenario_json": self.scenario.model_dump_json(),
            },
        )
        return ds

    # ------------------------------------------------------------------ folder
    def save(
        self,
        out_dir: str | Path,
        draw: Callable[[SimulationResult, Path], object] | None = None,
    ) -> Path:
        """Write ``summary.json``, ``traces.nc``, ``scenario.json`` and, with ``draw``, figures.

        ``draw(result, folder)`` draws into the folder before it is swapped in
        (:func:`formation_dfd.plots.run.plot_run` draws the standard figures;
        :func:`formation_dfd.workflows.run.save_run` passes it), so that a folder with figures is
        written whole too. It is called first; if it returns a function, the figures are being
        drawn by another process, and that function, called once this one has written its own
        files, waits for them.

        The folder is written whole or not at all: everything goes to a temporary sibling that
        replaces ``out_dir`` only once complete. An existing ``out_dir`` is replaced only if it is
        empty or an earlier results folder (``results.folder.check_replaceable``).

        Raises
        ------
        OutputFolderError
            If ``out_dir`` is a file, holds other files, or cannot be created.

        Examples
        --------
        The folder of the flight, written into ``./run``:

        >>> import formation_dfd as fd
        >>> fault = fd.Fault(vehicle=1, time=1.0, kind="motor_off")  # motor 1, t = 1 s
        >>> sc = fd.load_scenario("paper").override(n_vehicles=2, duration=2.0, faults=[fault])
        >>> result = fd.simulate(sc, seed=1)
        >>> folder = result.save("run")  # ./run; .formation-dfd.json says who wrote it
        >>> sorted(p.name for p in folder.iterdir())
        ['.formation-dfd.json', 'scenario.json', 'summary.json', 'traces.nc']
        """
        with staged_folder(out_dir, "summary.json", "formation-dfd run") as tmp:
            # Another process may draw the figures (figure_worker) while this one writes.
            pending = draw(self, tmp) if draw is not None else None
            summary = json.dumps(self.summary(), indent=2, allow_nan=False)
            (tmp / "summary.json").write_text(summary + "\n")
            (tmp / "scenario.json").write_text(self.scenario.model_dump_json(indent=2) + "\n")
            from formation_dfd.results.traces_file import write_traces

            # The file self.dataset.to_netcdf(engine="netcdf4") writes, without xarray's
            # imports (results/traces_file.py); a signal here waits for the whole file.
            with deferred():
                write_traces(self, tmp / "traces.nc")
            if callable(pending):
                pending()
        out = Path(out_dir).expanduser().resolve()
        return out
