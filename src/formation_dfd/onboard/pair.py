"""One watcher's detector of one watched vehicle, as a plain Python object.

:class:`PairDetector` runs the loop's own compiled functions
(:func:`~formation_dfd.onboard.detector.chain_start`,
:func:`~formation_dfd.onboard.detector.chain_step`,
:func:`~formation_dfd.onboard.detector.window_push`,
:func:`~formation_dfd.onboard.detector.crossing`) on arrays it holds, one sample at a time:
the chain of Eqs. (13)-(15), the rms window of Sec. III.C, the plan channel where the scenario
flies it (:mod:`formation_dfd.onboard.plan_check`: the loop's own functions too) and the
latched alarm. Fed the
watcher's estimate of the watched vehicle's position at the loop's steps, it gives the loop's
residues and alarm, to rounding; it is what a detector outside our simulator (telemetry, a
peer simulator) runs, the same code rather than a third copy.

Like filterpy's ``KalmanFilter`` it keeps its state as attributes (``s``, ``ring``, ``rsum``,
``alarm_step``) and has no clock of its own: each sample names its step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from formation_dfd.errors import ModelError
from formation_dfd.onboard.chain import DiscreteChain
from formation_dfd.onboard.detector import (
    AXIS_PLAN,
    chain_start,
    chain_step,
    crossing,
    window_push,
)
from formation_dfd.onboard.evaluation import GlrTest
from formation_dfd.onboard.plan_check import (
    PLAN_LOOKUP_STEPS,
    corner_threshold,
    plan_lookup,
    plan_start,
    plan_step,
)

if TYPE_CHECKING:
    from formation_dfd.onboard.plan_template import PlanTemplate
    from formation_dfd.trajectories.path import PlanarPath


__all__ = ["PairDetector", "PairStep", "PlanChannel"]


@dataclass(frozen=True)
class PairStep:
    """What one sample gave: the residue and its windowed rms per planar axis (m), and whether
    the alarm was raised at this sample (``axis``: the axis that crossed, 2 for the plan
    channel, else None); with the plan channel, its ``|r|`` (m/s) and threshold (m/s)."""

    residue: NDArray[np.float64]  # (2,) m
    rms: NDArray[np.float64]  # (2,) m
    alarm: bool
    axis: int | None
    plan_residue: float = math.nan  # m/s
    plan_threshold: float = math.nan  # m/s
    plan_arc: float = math.nan  # m, the watched vehicle's arc on its plan (last look-up)
    plan_vector: tuple[float, float] = (math.nan, math.nan)  # m/s, r (less the template)

    @property
    def channel(self) -> str | None:
        """``"acceleration"`` or ``"plan"``: the channel of the alarm raised here, if any."""
        if self.axis is None:
            return None
        return "plan" if self.axis == AXIS_PLAN else "acceleration"


class PlanChannel:
    """The plan channel of one pair (:mod:`formation_dfd.onboard.plan_check`) as the loop runs
    it: its state per axis as attributes, the plan and its settings.

    Parameters
    ----------
    path : PlanarPath
        The mission plan.
    tables : PlanCheckTables
        Its settings for the step
        (:func:`formation_dfd.simulation.detector_tables.plan_check_tables`).
    watched_is_leader : bool
        The watched vehicle leads (its watchers hold ``|r|`` to the leader's corner threshold).
    template : PlanTemplate, optional
        The pair's fault-free mean residue along the plan, learnt from flights
        (:mod:`formation_dfd.onboard.plan_template`): the channel holds r − r̄(arc) to its
        threshold, r̄ read at each look-up. Our loop runs without one.

    Attributes
    ----------
    arc : float
        The watched vehicle's arc on the plan at the last look-up, m.
    vector : (2,) array
        The last step's residue, less the template, m/s.
    """

    def __init__(
        self,
        path: PlanarPath,
        tables,
        watched_is_leader: bool,
        template: PlanTemplate | None = None,
    ) -> None:
        from formation_dfd.guidance.laws import plan_velocity_table

        vertices, cumulative, closed, speed = path.as_arrays()
        self.vertices, self.cumulative, self.closed = vertices, cumulative, bool(closed)
        self.table = plan_velocity_table(vertices, closed, speed)
        self.tables = tables
        self.corner = (
            tables.leader_corner_threshold if watched_is_leader else tables.corner_threshold
        )
        self.w, self.n1, self.n2, self.d, self.plan = (np.zeros(2) for _ in range(5))
        self.course = np.array([1.0, 0.0])
        self.hint = 0
        self.template = template
        self.arc = math.nan
        self.mean = (0.0, 0.0)  # m/s, the template at ``arc``
        self.vector = np.zeros(2)
        self.size = 0.0
        self.threshold = math.inf
        self.count = 0

    def start(self, y: NDArray[np.float64], v: NDArray[np.float64]) -> None:
        """Start on the ramp through position ``y`` (m) at velocity ``v`` (m/s)."""
        for a in range(2):
            plan_start(self.w, self.n1, self.n2, a, float(y[a]), float(v[a]), self.tables.gain)
        self.d[:] = v
        self.plan[:] = v
        self.size = 0.0
        self.count = 0

    def step(self, k: int, y: NDArray[np.float64]) -> float:
        """One step at ``k`` on the watched vehicle's estimated position ``y`` (m); returns
        ``|r|`` (m/s)."""
        t = self.tables
        if k % PLAN_LOOKUP_STEPS == 0:
            here, self.hint = plan_lookup(
                self.vertices,
                self.cumulative,
                self.closed,
                self.table,
                float(y[0]),
                float(y[1]),
                self.d,
                self.course,
                self.hint,
                self.plan,
                t.lookahead,
                t.window,
                t.min_speed,
            )
            self.arc = here
            if self.template is not None:
                self.mean = self.template.at(here)
            length = float(self.cumulative[-1])
            self.threshold = corner_threshold(
                t.corner_arc,
                length,
                self.closed,
                here,
                t.threshold,
                self.corner,
                t.before,
                t.decay,
            )
        rx = plan_step(
            self.w, self.n1, self.n2, self.d, self.plan, 0, float(y[0]), t.alpha, t.gain, t.beta
        )
        ry = plan_step(
            self.w, self.n1, self.n2, self.d, self.plan, 1, float(y[1]), t.alpha, t.gain, t.beta
        )
        if self.template is not None:
            rx -= self.mean[0]
            ry -= self.mean[1]
        self.vector[0] = rx
        self.vector[1] = ry
        self.size = math.hypot(rx, ry)
        self.count = self.count + 1 if self.size >= self.threshold else 0
        return self.size

    def fired(self, k: int) -> bool:
        """``|r|`` has held at or above its threshold for the persistence, the channel armed."""
        return k >= self.tables.armed_step and self.count >= self.tables.persist_steps


class PairDetector:
    """The detector of one (watcher, watched) pair, both planar axes.

    Parameters
    ----------
    chain : DiscreteChain
        The design's chain discretised for the sample step
        (:func:`formation_dfd.onboard.chain.discrete_chain`).
    threshold : float
        J_th, m (> 0).
    window_steps : int
        N, samples in the rms window (τ / dt).
    warmup_steps : int
        Samples after :meth:`start` before an alarm may be raised.
    plan : PlanChannel, optional
        The pair's plan channel, where the scenario flies it (``detection.plan_check``).
    glr_signature : array, optional
        m per m/s²: with it the evaluation is the GLR's G (m) of a step in the watched
        vehicle's acceleration (``detection.evaluation = "glr"``,
        :mod:`formation_dfd.onboard.evaluation`), reported in both axes of ``rms``; the
        step's estimate at an alarm is ``size`` (m/s²).

    Attributes
    ----------
    s : (2, S) array
        The chain's state per axis.
    ring, rsum : (2, N) and (2,) arrays
        The window's r² samples and their running sums.
    ready : int
        First step at which an alarm may be raised.
    alarm_step : int or None
        The step of the (latched) alarm.

    Raises
    ------
    ModelError
        A threshold that is not a number > 0, or a window or warm-up out of range; at
        :meth:`step`, a detector not started.

    Examples
    --------
    The loop's detector of vehicle 2 watching vehicle 1 (the packaged design and
    thresholds), fed a watched vehicle at rest:

    >>> import formation_dfd as fd
    >>> from formation_dfd.simulation.detector_tables import build_detectors
    >>> scenario = fd.load_scenario("paper").override(n_vehicles=2, faults=[])
    >>> pair = build_detectors(scenario, scenario.formation_graph()).pair_detector(2, 1)
    >>> pair.start(0, position=[0.0, 0.0], velocity=[0.0, 0.0])
    >>> step = pair.step(1, [0.0, 0.0])
    >>> step.alarm, step.rms.shape
    (False, (2,))
    """

    def __init__(
        self,
        chain: DiscreteChain,
        threshold: float,
        window_steps: int,
        warmup_steps: int,
        plan: PlanChannel | None = None,
        glr_signature: ArrayLike | None = None,
    ) -> None:
        if not (np.isfinite(threshold) and threshold > 0.0):
            raise ModelError(f"threshold must be a number of m > 0 (got {threshold!r})")
        if window_steps < 1 or warmup_steps < 0:
            raise ModelError("window_steps must be >= 1 and warmup_steps >= 0")
        self.chain = chain
        self.threshold = float(threshold)
        self.warmup_steps = int(warmup_steps)
        n_state = chain.phi.shape[0]
        self._phi = np.ascontiguousarray(chain.phi, dtype=np.float64)
        self._gam = np.ascontiguousarray(chain.gamma, dtype=np.float64)
        self._cout = np.ascontiguousarray(chain.c, dtype=np.float64)
        self._m0 = np.ascontiguousarray(chain.m0, dtype=np.float64)
        self._m1 = np.ascontiguousarray(chain.m1, dtype=np.float64)
        self._work = np.zeros(n_state)
        self.s = np.zeros((2, n_state))
        self.ring = np.zeros((2, int(window_steps)))
        self.rsum = np.zeros(2)
        self.ready = 0
        self.alarm_step: int | None = None
        self.started = False
        self.plan = plan
        self.glr = None if glr_signature is None else GlrTest(np.asarray(glr_signature, float))
        self.size: float | None = None  # m/s², the GLR's step at the alarm

    def start(self, k: int, position: ArrayLike, velocity: ArrayLike) -> None:
        """Start at step ``k`` on the ramp through the watched vehicle's estimated position
        (m, (2,)) and velocity (m/s, (2,)), with an empty window, as the loop does.

        Examples
        --------
        >>> import formation_dfd as fd
        >>> from formation_dfd.simulation.detector_tables import build_detectors
        >>> scenario = fd.load_scenario("paper").override(n_vehicles=2, faults=[])
        >>> pair = build_detectors(scenario, scenario.formation_graph()).pair_detector(2, 1)
        >>> pair.start(100, position=[5.0, 0.0], velocity=[1.0, 0.0])  # step 100; m, m/s
        >>> pair.ready - 100 == pair.warmup_steps, pair.alarm_step  # no alarm before step ready
        (True, None)
        """
        y = np.asarray(position, dtype=np.float64)
        v = np.asarray(velocity, dtype=np.float64)
        for a in range(2):
            chain_start(self._m0, self._m1, self.s[a], float(y[a]), float(v[a]))
        self.ring[:] = 0.0
        self.rsum[:] = 0.0
        if self.glr is not None:
            self.glr.reset()
        if self.plan is not None:
            self.plan.start(y, v)
        self.ready = int(k) + self.warmup_steps
        self.alarm_step = None
        self.started = True

    def step(self, k: int, position: ArrayLike) -> PairStep:
        """One sample at step ``k``: the estimated position of the watched vehicle (m, (2,)).

        ``k`` sets the window's ring position (k mod N), as in the loop, so that the rms is
        the loop's to the last bit of its rounding.

        Examples
        --------
        A watched vehicle at rest where the chain started gives no residue:

        >>> import formation_dfd as fd
        >>> from formation_dfd.simulation.detector_tables import build_detectors
        >>> scenario = fd.load_scenario("paper").override(n_vehicles=2, faults=[])
        >>> pair = build_detectors(scenario, scenario.formation_graph()).pair_detector(2, 1)
        >>> pair.start(0, position=[0.0, 0.0], velocity=[0.0, 0.0])
        >>> step = pair.step(1, [0.0, 0.0])  # m
        >>> step.residue.tolist(), step.rms.tolist(), step.alarm  # m, m
        ([0.0, 0.0], [0.0, 0.0], False)
        """
        if not self.started:
            raise ModelError("start the detector (start(k, position, velocity)) first")
        y = np.asarray(position, dtype=np.float64)
        pos = int(k) % self.ring.shape[1]
        residue = np.empty(2)
        rms = np.empty(2)
        for a in range(2):
            r = chain_step(
                self._phi, self._gam, self._cout, self.chain.d, self.s[a], float(y[a]), self._work
            )
            residue[a] = r
            rms[a] = window_push(self.ring[a], self.rsum, a, pos, r)
        if self.glr is not None:
            rms[:] = self.glr.update(residue)
        plan = self.plan
        if plan is not None:
            plan.step(int(k), y)
        axis = None
        if self.alarm_step is None and k >= self.ready:
            crossed = crossing(rms[0], rms[1], self.threshold)
            if crossed >= 0 and self.glr is not None:
                sx, sy = self.glr.size
                crossed = 0 if abs(sx) >= abs(sy) else 1
                self.size = math.hypot(sx, sy)
            if crossed < 0 and plan is not None and plan.fired(int(k)):
                crossed = AXIS_PLAN
            if crossed >= 0:
                self.alarm_step = int(k)
                axis = int(crossed)
        return PairStep(
            residue=residue,
            rms=rms,
            alarm=axis is not None,
            axis=axis,
            plan_residue=plan.size if plan is not None else math.nan,
            plan_threshold=plan.threshold if plan is not None else math.nan,
            plan_arc=plan.arc if plan is not None else math.nan,
            plan_vector=(
                (float(plan.vector[0]), float(plan.vector[1]))
                if plan is not None
                else (math.nan, math.nan)
            ),
        )
