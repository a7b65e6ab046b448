"""One watcher's detectors fed samples as they arrive: the detector outside our simulator.

:class:`StreamingDetector` is what a vehicle (or a ground station replaying its log) runs: it
is given the watcher's own position and, per watched vehicle, the relative position, at
whatever times they come, and runs the loop's detector
(:class:`~formation_dfd.onboard.pair.PairDetector`, the loop's own compiled functions) on the
loop's fixed step ``dt``, each step seeing the latest sample at or before it, held (the
loop's sample-and-hold of its sensors). Fed the samples of one of our runs it gives that
run's residues and alarms.

Like filterpy's ``KalmanFilter`` its state is in attributes, samples go in and results come
out, and it has no clock of its own: time advances only with the samples' times.

The rules, for samples that are not a clean stream:

* **Order.** A step is processed once a sample later than it has arrived for its streams, or
  ``max_delay_s`` after it (a reorder horizon: samples up to that late are sorted in). A
  sample for a time already processed is refused (:class:`StaleSample`), named with its time
  and the time processed; nothing changes.
* **Gaps.** A pair whose own or relative position is older than ``gap_s`` at a step holds its
  evaluation: no chain step, no window sample, no alarm (``holding`` in its result). When
  samples come again its chain restarts on them, its window empties and its warm-up runs again,
  so a dropout alone never raises an alarm.
* **A target that disappears** is a gap that does not end: its pair holds for good.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from formation_dfd.errors import FormationDFDError
from formation_dfd.onboard.pair import PairDetector

__all__ = ["FleetDetector", "StaleSample", "StreamAlarm", "StreamStep", "StreamingDetector"]

# Samples within this fraction of a step of a step's time belong to that step (times read
# from logs carry rounding: 1.0000000001 s is step 100 at dt = 0.01 s, not step 101).
_ON_STEP = 1e-6


class StaleSample(FormationDFDError, ValueError):
    """A sample for a time the detector has already processed."""


@dataclass(frozen=True)
class StreamStep:
    """One step of one pair: time (s), residue and its windowed rms per planar axis (m),
    whether the evaluation held (a gap), the alarm raised at this step, if any, and the plan
    channel's ``|r|`` and threshold (m/s), the watched vehicle's arc on the plan (m) and the
    residue r (m/s, less any template) where the pair runs it."""

    time_s: float
    target: int
    residue: NDArray[np.float64]
    rms: NDArray[np.float64]
    holding: bool
    alarm: bool
    axis: int | None
    plan_residue: float = math.nan  # m/s, the plan channel's |r| (NaN without it)
    plan_threshold: float = math.nan  # m/s, its threshold at this step (NaN without it)
    plan_arc: float = math.nan  # m, the watched vehicle's arc on its plan (NaN without it)
    plan_vector: tuple[float, float] = (math.nan, math.nan)  # m/s, r less any template


@dataclass(frozen=True)
class StreamAlarm:
    """An alarm: the watched vehicle, the time (s), the axis (0: x, 1: y; 2: the plan
    channel) and its size: the windowed rms that crossed J_th (m), or for the plan channel
    its ``|r|`` and threshold (m/s)."""

    target: int
    time_s: float
    axis: int
    rms_m: float
    threshold_m: float
    channel: str = "acceleration"  # or "plan" (onboard.plan_check)


@dataclass
class _Samples:
    """One stream's samples not yet consumed, sorted by time, and the value held now."""

    times: list[float] = field(default_factory=list)
    values: list[NDArray[np.float64]] = field(default_factory=list)
    held: NDArray[np.float64] | None = None
    held_time: float = -math.inf
    latest: float = -math.inf

    def add(self, t: float, value: NDArray[np.float64]) -> None:
        k = bisect.bisect_right(self.times, t)
        self.times.insert(k, t)
        self.values.insert(k, value)
        self.latest = max(self.latest, t)

    def take_until(self, t: float) -> None:
        """Hold the latest sample at or before ``t``."""
        k = bisect.bisect_right(self.times, t)
        if k:
            self.held, self.held_time = self.values[k - 1], self.times[k - 1]
            del self.times[:k], self.values[:k]


class StreamingDetector:
    """The detectors of one watcher, fed samples as they arrive.

    Parameters
    ----------
    detectors : mapping of int to PairDetector
        Per watched vehicle (its id), its detector (chain discretised for ``dt``, J_th,
        window and warm-up in steps).
    dt : float
        The detectors' step, s (the step their chains were discretised for).
    gap_s : float
        A pair whose own or relative position is older than this (s) holds (default 0.5 s:
        five GPS periods' worth of a 10 Hz relative sensor, half a 1 Hz GPS's period beyond
        its own).
    max_delay_s : float
        Reorder horizon, s: a step waits this long past its time for late samples (0: a step
        is processed as soon as a later sample arrives).
    start_time : float
        Time of step 0, s.

    Attributes
    ----------
    time_s : float
        Time of the last step processed (start_time − dt before the first).
    alarms : list of StreamAlarm
        Every alarm raised, in order.

    Examples
    --------
    Vehicle 2's detector of vehicle 1, fed one second of samples of a vehicle at rest 1 m
    away:

    >>> import formation_dfd as fd
    >>> from formation_dfd.simulation.detector_tables import build_detectors
    >>> scenario = fd.load_scenario("paper").override(n_vehicles=2, faults=[])
    >>> tables = build_detectors(scenario, scenario.formation_graph())
    >>> watcher = fd.StreamingDetector({1: tables.pair_detector(2, 1)}, dt=0.01)
    >>> for k in range(101):
    ...     _ = watcher.update(0.01 * k, [0.0, 0.0])
    ...     _ = watcher.update_relative(0.01 * k, 1, [1.0, 0.0])
    >>> _ = watcher.advance(1.0)
    >>> round(watcher.time_s, 6), watcher.alarms
    (1.0, [])
    """

    def __init__(
        self,
        detectors: Mapping[int, PairDetector],
        dt: float,
        *,
        gap_s: float = 0.5,
        max_delay_s: float = 0.0,
        start_time: float = 0.0,
    ) -> None:
        if not (math.isfinite(dt) and dt > 0.0):
            raise FormationDFDError(f"dt must be a number of s > 0 (got {dt!r})")
        if not (math.isfinite(gap_s) and gap_s > 0.0):
            raise FormationDFDError(f"gap_s must be a number of s > 0 (got {gap_s!r})")
        if not (math.isfinite(max_delay_s) and max_delay_s >= 0.0):
            raise FormationDFDError(f"max_delay_s must be a number of s >= 0 (got {max_delay_s!r})")
        self.detectors = dict(detectors)
        self.dt = float(dt)
        self.gap_s = float(gap_s)
        self.max_delay_s = float(max_delay_s)
        self.start_time = float(start_time)
        self.step_index = -1  # last step processed
        self.alarms: list[StreamAlarm] = []
        self._own = _Samples()
        self._own_velocity = _Samples()
        self._relative = {j: _Samples() for j in self.detectors}
        self._relative_velocity = {j: _Samples() for j in self.detectors}
        self._target = {j: _Samples() for j in self.detectors}  # absolute, when no relative
        self._target_velocity = {j: _Samples() for j in self.detectors}
        self._holding = dict.fromkeys(self.detectors, True)  # not started yet: holding

    @property
    def time_s(self) -> float:
        return self.start_time + self.step_index * self.dt

    # ------------------------------------------------------------------ samples in
    def update(
        self, t: float, own_position: ArrayLike, own_velocity: ArrayLike | None = None
    ) -> list[StreamStep]:
        """The watcher's own position (m, world frame, (2,) east-north or more: the first two
        are used) at time ``t`` (s), and optionally its velocity (m/s), used when a chain
        (re)starts; the steps this sample let the detector process.

        Examples
        --------
        >>> import formation_dfd as fd
        >>> from formation_dfd.simulation.detector_tables import build_detectors
        >>> scenario = fd.load_scenario("paper").override(n_vehicles=2, faults=[])
        >>> tables = build_detectors(scenario, scenario.formation_graph())
        >>> watcher = fd.StreamingDetector({1: tables.pair_detector(2, 1)}, dt=0.01)
        >>> _ = watcher.update_relative(0.0, 1, [1.0, 0.0])  # m, vehicle 1 1 m east
        >>> watcher.update(0.0, [0.0, 0.0])  # own position, m: step 0 waits for a later sample
        []
        >>> steps = watcher.update(0.01, [0.0, 0.0])  # it came: step 0 (t = 0 s) is processed
        >>> [(s.time_s, s.target, s.holding) for s in steps]
        [(0.0, 1, False)]
        """
        t = self._check_time(t, "own position")
        self._own.add(t, _planar(own_position, "own_position"))
        if own_velocity is not None:
            self._own_velocity.add(t, _planar(own_velocity, "own_velocity"))
        return self._advance_to(t)

    def update_relative(
        self,
        t: float,
        target: int,
        relative_position: ArrayLike,
        relative_velocity: ArrayLike | None = None,
    ) -> list[StreamStep]:
        """The position of ``target`` relative to the watcher (m, world frame, target minus
        self) at time ``t`` (s), and optionally its rate (m/s); the steps processed.

        Examples
        --------
        >>> import formation_dfd as fd
        >>> from formation_dfd.simulation.detector_tables import build_detectors
        >>> scenario = fd.load_scenario("paper").override(n_vehicles=2, faults=[])
        >>> tables = build_detectors(scenario, scenario.formation_graph())
        >>> watcher = fd.StreamingDetector({1: tables.pair_detector(2, 1)}, dt=0.01)
        >>> _ = watcher.update(0.0, [0.0, 0.0])  # own position, m
        >>> _ = watcher.update_relative(0.0, 1, [1.0, 0.0])  # vehicle 1, 1 m east, at t = 0 s
        >>> steps = watcher.update_relative(0.01, 1, [1.0, 0.0])  # t = 0.01 s: step 0 is processed
        >>> steps[0].time_s, steps[0].residue.shape  # s; residue per axis, m
        (0.0, (2,))
        """
        self._known(target)
        t = self._check_time(t, f"relative position of {target}")
        self._relative[target].add(t, _planar(relative_position, "relative_position"))
        if relative_velocity is not None:
            vel = _planar(relative_velocity, "relative_velocity")
            self._relative_velocity[target].add(t, vel)
        return self._advance_to(t)

    def update_target(
        self,
        t: float,
        target: int,
        position: ArrayLike,
        velocity: ArrayLike | None = None,
    ) -> list[StreamStep]:
        """The position of ``target`` itself (m, world frame: its own GPS, say) at time ``t``
        (s), for a pair with no relative sensor: the watcher's estimate of it is then this
        position, time-aligned on the step (held like any sample). A pair given relative
        positions uses those and ignores these.

        Examples
        --------
        Vehicle 1's own GPS position, for a watcher with no relative sensor:

        >>> import formation_dfd as fd
        >>> from formation_dfd.simulation.detector_tables import build_detectors
        >>> scenario = fd.load_scenario("paper").override(n_vehicles=2, faults=[])
        >>> tables = build_detectors(scenario, scenario.formation_graph())
        >>> watcher = fd.StreamingDetector({1: tables.pair_detector(2, 1)}, dt=0.01)
        >>> _ = watcher.update_target(0.0, 1, [1.0, 0.0])  # m
        >>> steps = watcher.advance(0.0)  # the end of the log: process step 0
        >>> steps[0].holding, steps[0].alarm
        (False, False)
        """
        self._known(target)
        t = self._check_time(t, f"position of {target}")
        self._target[target].add(t, _planar(position, "position"))
        if velocity is not None:
            self._target_velocity[target].add(t, _planar(velocity, "velocity"))
        return self._advance_to(t)

    def advance(self, t: float) -> list[StreamStep]:
        """Process every step up to time ``t`` (s) with the samples held (the end of a log).

        Examples
        --------
        No sample came: every step of the first 0.5 s holds (a gap), without an alarm:

        >>> import formation_dfd as fd
        >>> from formation_dfd.simulation.detector_tables import build_detectors
        >>> scenario = fd.load_scenario("paper").override(n_vehicles=2, faults=[])
        >>> tables = build_detectors(scenario, scenario.formation_graph())
        >>> watcher = fd.StreamingDetector({1: tables.pair_detector(2, 1)}, dt=0.01)
        >>> steps = watcher.advance(0.5)  # s
        >>> len(steps), all(s.holding for s in steps), watcher.alarms
        (51, True, [])
        """
        return self._process_until(self._step_at_or_before(float(t)))

    # ------------------------------------------------------------------ the steps
    def _known(self, target: int) -> None:
        if target not in self.detectors:
            known = ", ".join(map(str, sorted(self.detectors))) or "none"
            raise FormationDFDError(f"vehicle {target} is not watched here (watched: {known})")

    def _check_time(self, t: float, what: str) -> float:
        t = float(t)
        if not math.isfinite(t):
            raise FormationDFDError(f"{what}: time {t!r} is not a number of s")
        if self.step_index >= 0 and t <= self.time_s + _ON_STEP * self.dt:
            raise StaleSample(
                f"{what} at t = {t:.6g} s: the detector has processed up to {self.time_s:.6g} s "
                f"(samples may arrive up to max_delay_s = {self.max_delay_s:g} s late)"
            )
        return t

    def _step_at_or_before(self, t: float) -> int:
        return math.floor((t - self.start_time) / self.dt + _ON_STEP)

    def _advance_to(self, t: float) -> list[StreamStep]:
        # Steps strictly before this sample, and before the reorder horizon, are final.
        k = math.ceil((t - self.max_delay_s - self.start_time) / self.dt - _ON_STEP) - 1
        return self._process_until(k)

    def _process_until(self, k_last: int) -> list[StreamStep]:
        out: list[StreamStep] = []
        for k in range(self.step_index + 1, k_last + 1):
            t_k = self.start_time + k * self.dt
            edge = t_k + _ON_STEP * self.dt
            self._own.take_until(edge)
            self._own_velocity.take_until(edge)
            for j, detector in self.detectors.items():
                for stream in (
                    self._relative[j],
                    self._relative_velocity[j],
                    self._target[j],
                    self._target_velocity[j],
                ):
                    stream.take_until(edge)
                out.append(self._step_pair(k, t_k, j, detector))
            self.step_index = k
        return out

    def _step_pair(self, k: int, t_k: float, j: int, detector: PairDetector) -> StreamStep:
        late = self.gap_s + _ON_STEP * self.dt
        if self._relative[j].held is not None:  # own + relative, as the loop
            own, rel = self._own, self._relative[j]
            fresh = own.held is not None and t_k - own.held_time <= late
            fresh = fresh and t_k - rel.held_time <= late
            rates = (self._own_velocity.held, self._relative_velocity[j].held)
            y = own.held + rel.held if fresh else None
        else:  # the target's own position, where no relative sensor reports
            target = self._target[j]
            fresh = target.held is not None and t_k - target.held_time <= late
            rates = (self._target_velocity[j].held,)
            y = target.held if fresh else None
        if y is None:
            self._holding[j] = True
            nan = np.full(2, np.nan)
            return StreamStep(t_k, j, nan, nan.copy(), True, False, None)
        if self._holding[j]:  # first samples, or back after a gap: restart on them
            velocity = np.zeros(2)  # unknown rates: a ramp start at rest
            for rate in rates:
                if rate is not None:
                    velocity = velocity + rate
            detector.start(k, y, velocity)
            self._holding[j] = False
        step = detector.step(k, y)
        if step.alarm:
            axis = int(step.axis)
            if step.channel == "plan":
                size, threshold = step.plan_residue, step.plan_threshold
            else:
                size, threshold = float(step.rms[axis]), detector.threshold
            self.alarms.append(StreamAlarm(j, t_k, axis, size, threshold, step.channel))
        return StreamStep(
            t_k,
            j,
            step.residue,
            step.rms,
            False,
            step.alarm,
            step.axis,
            step.plan_residue,
            step.plan_threshold,
            step.plan_arc,
            step.plan_vector,
        )


def _planar(value: ArrayLike, name: str) -> NDArray[np.float64]:
    x = np.asarray(value, dtype=np.float64).ravel()
    if x.size < 2 or not np.all(np.isfinite(x[:2])):
        raise FormationDFDError(f"{name}: {value!r} is not a finite position of two or more axes")
    return x[:2].copy()


class FleetDetector:
    """Every watcher's :class:`StreamingDetector` of a fleet, fed the fleet's samples.

    ``update(t, vehicle, position)`` gives a vehicle's own position to its own detectors and,
    as the watched vehicle's position, to every watcher that watches it without a relative
    sensor; ``update_relative`` gives a watcher's relative measurement of a target. Results
    come as (watcher, :class:`StreamStep`) pairs; :attr:`alarms` as (watcher,
    :class:`StreamAlarm`).

    Examples
    --------
    >>> import formation_dfd as fd
    >>> from formation_dfd.simulation.detector_tables import build_detectors
    >>> scenario = fd.load_scenario("paper").override(n_vehicles=2, faults=[])
    >>> tables = build_detectors(scenario, scenario.formation_graph())
    >>> watcher = fd.StreamingDetector({1: tables.pair_detector(2, 1)}, dt=0.01)
    >>> fleet = fd.FleetDetector({2: watcher})
    >>> steps = fleet.update(0.0, 2, [0.0, 0.0]) + fleet.update_relative(0.0, 2, 1, [1.0, 0.0])
    >>> _ = fleet.advance(0.5)
    >>> fleet.alarms
    []
    """

    def __init__(self, watchers: Mapping[int, StreamingDetector]) -> None:
        self.watchers = dict(watchers)
        self._watched_by: dict[int, list[int]] = {}
        for w, detector in self.watchers.items():
            for j in detector.detectors:
                self._watched_by.setdefault(j, []).append(w)

    @property
    def alarms(self) -> list[tuple[int, StreamAlarm]]:
        out = [(w, a) for w, d in self.watchers.items() for a in d.alarms]
        return sorted(out, key=lambda wa: (wa[1].time_s, wa[0], wa[1].target))

    def update(
        self, t: float, vehicle: int, position: ArrayLike, velocity: ArrayLike | None = None
    ) -> list[tuple[int, StreamStep]]:
        """Vehicle ``vehicle``'s own position (m, world) at ``t`` (s), and optionally its
        velocity (m/s); the steps it let the detectors process.

        Examples
        --------
        Vehicle 1's position goes to vehicle 2's detector of it (no relative sensor here):

        >>> import formation_dfd as fd
        >>> from formation_dfd.simulation.detector_tables import build_detectors
        >>> scenario = fd.load_scenario("paper").override(n_vehicles=2, faults=[])
        >>> tables = build_detectors(scenario, scenario.formation_graph())
        >>> watcher = fd.StreamingDetector({1: tables.pair_detector(2, 1)}, dt=0.01)
        >>> fleet = fd.FleetDetector({2: watcher})
        >>> _ = fleet.update(0.0, 1, [1.0, 0.0])  # vehicle 1 at t = 0 s, m
        >>> [(w, s.time_s, s.holding) for w, s in fleet.update(0.01, 1, [1.0, 0.0])]
        [(2, 0.0, False)]
        """
        out: list[tuple[int, StreamStep]] = []
        if vehicle in self.watchers:
            out += [(vehicle, s) for s in self.watchers[vehicle].update(t, position, velocity)]
        for w in self._watched_by.get(vehicle, ()):
            steps = self.watchers[w].update_target(t, vehicle, position, velocity)
            out += [(w, s) for s in steps]
        return out

    def update_relative(
        self,
        t: float,
        watcher: int,
        target: int,
        relative_position: ArrayLike,
        relative_velocity: ArrayLike | None = None,
    ) -> list[tuple[int, StreamStep]]:
        """Watcher ``watcher``'s measurement of ``target`` (m, world frame, target minus self).

        Examples
        --------
        >>> import formation_dfd as fd
        >>> from formation_dfd.simulation.detector_tables import build_detectors
        >>> scenario = fd.load_scenario("paper").override(n_vehicles=2, faults=[])
        >>> tables = build_detectors(scenario, scenario.formation_graph())
        >>> watcher = fd.StreamingDetector({1: tables.pair_detector(2, 1)}, dt=0.01)
        >>> fleet = fd.FleetDetector({2: watcher})
        >>> _ = fleet.update(0.0, 2, [0.0, 0.0])  # vehicle 2's own position, m
        >>> _ = fleet.update_relative(0.0, 2, 1, [1.0, 0.0])  # 2 sees 1, 1 m east, at t = 0 s
        >>> [(w, s.target) for w, s in fleet.update_relative(0.01, 2, 1, [1.0, 0.0])]
        [(2, 1)]
        """
        if watcher not in self.watchers:
            known = ", ".join(map(str, sorted(self.watchers))) or "none"
            raise FormationDFDError(f"vehicle {watcher} watches nobody here (watchers: {known})")
        steps = self.watchers[watcher].update_relative(
            t, target, relative_position, relative_velocity
        )
        return [(watcher, s) for s in steps]

    def advance(self, t: float) -> list[tuple[int, StreamStep]]:
        """Process every watcher's steps up to ``t`` (s): the end of a log.

        Examples
        --------
        >>> import formation_dfd as fd
        >>> from formation_dfd.simulation.detector_tables import build_detectors
        >>> scenario = fd.load_scenario("paper").override(n_vehicles=2, faults=[])
        >>> tables = build_detectors(scenario, scenario.formation_graph())
        >>> watcher = fd.StreamingDetector({1: tables.pair_detector(2, 1)}, dt=0.01)
        >>> fleet = fd.FleetDetector({2: watcher})
        >>> _ = fleet.update(0.0, 2, [0.0, 0.0])  # m
        >>> _ = fleet.update_relative(0.0, 2, 1, [1.0, 0.0])
        >>> steps = fleet.advance(1.0)  # the end of the log, s: steps 0..100 of watcher 2
        >>> len(steps), fleet.alarms
        (101, [])
        """
        return [(w, s) for w, d in self.watchers.items() for s in d.advance(t)]
