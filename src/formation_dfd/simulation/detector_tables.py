"""The detectors' tables for the compiled loop, prepared from a scenario before the flight.

The onboard room (:mod:`formation_dfd.onboard`) holds what a vehicle runs; this module picks,
for ``scenario``, what each vehicle is given to run it with, in three steps that
:func:`build_detectors` chains:

* :func:`design_rows`: the designs of the scenario's design file, one row per design class
  (the leader's, the followers', any a watcher asks for), each discretised for the loop's step
  (:func:`formation_dfd.onboard.chain.discrete_chain`);
* :func:`slot_width`: the detector slots per vehicle, room for every link a recovery can create;
* :func:`resolve_thresholds`: J_th per watcher and class, and per listed pair, from the paper's
  numbers, the analytic J_th of Eqs. (24)-(27) (docs/detection.md, D3) or a calibrated file
  (:mod:`formation_dfd.designs.thresholds_file`), scaled, then per-watcher overrides.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from formation_dfd.designs.thresholds_file import (
    PACKAGED_FILES,
    check_calibrated_settings,
    load_threshold_file,
)
from formation_dfd.errors import DesignError, ScenarioError
from formation_dfd.onboard.chain import DiscreteChain, discrete_chain
from formation_dfd.onboard.evaluation import acceleration_signature
from formation_dfd.onboard.pair import PairDetector, PlanChannel
from formation_dfd.onboard.plan_check import corner_arcs
from formation_dfd.onboard.thresholds import CLASS_FOLLOWER, CLASS_LEADER, PAPER_THRESHOLDS

if TYPE_CHECKING:
    from formation_dfd.designs.design_file import LoadedDesign
    from formation_dfd.formation.graph import FormationGraph
    from formation_dfd.onboard.plan_template import PlanTemplate
    from formation_dfd.scenarios.schema import Scenario
    from formation_dfd.trajectories.path import PlanarPath

__all__ = [
    "DetectorTables",
    "build_detectors",
    "design_rows",
    "resolve_thresholds",
    "scenario_design",
    "slot_width",
    "watch_sets",
]


def watch_sets(scenario: Scenario, graph: FormationGraph) -> list[tuple[int, ...]]:
    """Per vehicle (1-based ids, index v − 1): the vehicles it watches at t = 0.

    By default a follower watches every vehicle it follows; ``detection.watch`` replaces that
    list for the vehicles it names (the leader watches nobody unless named).
    """
    out = []
    for v in range(1, scenario.n_vehicles + 1):
        given = scenario.detection.watch.get(str(v))
        out.append(tuple(given) if given is not None else graph.predecessors_of(v))
    return out


@dataclass(frozen=True, eq=False)
class PlanCheckTables:
    """The plan channel's settings for the kernel (onboard.plan_check; docs/detection.md D13)."""

    corner_arc: NDArray[np.float64]  # (n_corners,) m, arcs of the plan's corners
    alpha: float  # 1 − exp(−dt/τ_v)
    gain: float  # (1 − exp(−dt/τ_v))/dt, 1/s
    beta: float  # 1 − exp(−dt/τ_n)
    lookahead: float  # m, the guidance's feed-forward look-ahead
    window: float  # m, the arc over which the plan's velocity is averaged
    threshold: float  # m/s, J_v on the straight legs
    corner_threshold: float  # m/s, J_c at a corner (a follower watched)
    leader_corner_threshold: float  # m/s, J_c of the leader's watchers
    before: float  # m ahead of a corner from which J_c holds
    decay: float  # m: past a corner, J_c − J_v decays as exp(−arc/decay)
    armed_step: int  # first step of the mission at which it may alarm
    persist_steps: int  # steps |r| must stay at or above its threshold before an alarm
    min_speed: float  # m/s, below it the watched vehicle's course is held

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready, in the units of the scenario's keys."""
        return {
            "threshold_m_s": self.threshold,
            "corner_threshold_m_s": self.corner_threshold,
            "leader_corner_threshold_m_s": self.leader_corner_threshold,
            "corner_before_m": self.before,
            "corner_decay_m": self.decay,
            "persist_steps": self.persist_steps,
            "corners_m": [float(c) for c in self.corner_arc],
        }


def plan_check_tables(scenario: Scenario) -> PlanCheckTables | None:
    """The plan channel's settings of ``scenario`` (None if ``detection.plan_check`` is off)."""
    det, dt = scenario.detection, scenario.dt
    if not det.plan_check:
        return None
    alpha = -math.expm1(-dt / det.plan_filter)
    return PlanCheckTables(
        corner_arc=corner_arcs(scenario.path()),
        alpha=alpha,
        gain=alpha / dt,
        beta=-math.expm1(-dt / det.plan_lag),
        lookahead=scenario.guidance.feedforward_lookahead,
        window=scenario.guidance.feedforward_window,
        threshold=det.plan_threshold,
        corner_threshold=det.plan_corner_threshold,
        leader_corner_threshold=det.plan_leader_corner_threshold,
        before=det.plan_corner_before,
        decay=det.plan_corner_decay,
        armed_step=round(det.plan_armed / dt),
        persist_steps=max(round(det.plan_persist / dt), 1),
        min_speed=scenario.guidance.heading_min_speed,
    )


@dataclass(frozen=True, eq=False)
class DetectorTables:
    """The detectors' arrays for the kernel, and where each threshold came from."""

    sensed: list[tuple[int, ...]]  # per vehicle, 1-based: followed first, then watched only
    followed: list[tuple[int, ...]]  # per vehicle, 1-based
    watched: list[tuple[int, ...]]  # per vehicle, 1-based
    width: int  # slots per vehicle (room for the links a recovery can create)
    chains: tuple[DiscreteChain, ...]  # per design row
    design_names: tuple[str, ...]  # per design row
    design_labels: tuple[str, ...]  # per design row: "leader", "followers", ...
    vclass: NDArray[np.int64]  # (n,) class of each vehicle when watched
    design_of: NDArray[np.int64]  # (n, 2): the design row watcher v runs on class c
    thr_class: NDArray[np.float64]  # (n, 2) m, a watcher's J_th for an unlisted pair
    pairs: dict[tuple[int, int], float]  # (watcher, watched) -> m, the listed pairs
    source: dict[str, str]  # how the thresholds were set
    analytic: tuple[float, ...]  # m, the analytic J_th per design row
    window_steps: int
    warmup_steps: int
    plan: PlanCheckTables | None = None  # the plan channel, if on
    path: PlanarPath | None = None  # the mission plan (the plan channel's)
    evaluation: str = "rms"  # detection.evaluation: "rms" (Sec. III.C) or "glr"
    # Per design row, with "glr": the residue's response to a unit step in acceleration over
    # the onsets tested (onboard.evaluation.acceleration_signature), m per m/s².
    glr_signature: tuple[NDArray[np.float64], ...] = ()

    def threshold(self, watcher: int, watched: int) -> float:
        """J_th (m) of a pair, 1-based ids, as the kernel resolves it."""
        found = self.pairs.get((watcher, watched))
        if found is not None:
            return found
        return float(self.thr_class[watcher - 1, self.vclass[watched - 1]])

    def pair_detector(
        self,
        watcher: int,
        watched: int,
        plan_offset: tuple[float, float] = (0.0, 0.0),
        plan_template: PlanTemplate | None = None,
    ) -> PairDetector:
        """The loop's detector of one pair (1-based ids) as a plain Python object: the chain of
        the watcher's design for the watched vehicle's class, its J_th, window and warm-up.
        ``plan_offset`` (m) moves the plan the watched vehicle is held to (its plan channel):
        a vehicle whose slots are fixed in the world flies the plan translated by them.
        ``plan_template``: the pair's fault-free mean plan residue learnt from flights
        (:mod:`formation_dfd.onboard.plan_template`; the loop has none)."""
        row = int(self.design_of[watcher - 1, self.vclass[watched - 1]])
        plan = None
        if self.plan is not None and self.path is not None:
            leader = int(self.vclass[watched - 1]) == CLASS_LEADER
            path = self.path
            if plan_offset != (0.0, 0.0):
                from formation_dfd.trajectories.path import PlanarPath

                path = PlanarPath(
                    path.vertices + np.asarray(plan_offset), path.closed, path.speed, path.name
                )
            plan = PlanChannel(path, self.plan, leader, plan_template)
        return PairDetector(
            self.chains[row],
            self.threshold(watcher, watched),
            self.window_steps,
            self.warmup_steps,
            plan,
            self.glr_signature[row] if self.evaluation == "glr" else None,
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: every initial pair's J_th and how it was set."""
        return {
            "source": dict(self.source),
            "designs": list(self.design_names),
            "analytic_m": dict(zip(self.design_labels, self.analytic, strict=True)),
            "pairs": [
                {"watcher": v, "watched": j, "threshold_m": self.threshold(v, j)}
                for v, row in enumerate(self.watched, start=1)
                for j in row
            ],
        }


def scenario_design(scenario: Scenario) -> LoadedDesign:
    """The design file ``detection.design`` names (``"packaged"``: the one shipped)."""
    from formation_dfd.designs.design_file import PACKAGED_DESIGN, load_design

    d = scenario.detection.design
    return load_design(PACKAGED_DESIGN if d == "packaged" else d)


def design_rows(scenario: Scenario) -> tuple[LoadedDesign, list[str]]:
    """The scenario's design file and its design rows: the leader's, the followers' default,
    then any a watcher asks for instead (``detection.watcher_design``).

    Raises
    ------
    ScenarioError
        The design file cannot be read, or lacks a design a row needs.
    """
    det = scenario.detection
    try:
        design = scenario_design(scenario)
    except DesignError as exc:
        raise ScenarioError(f"detection.design: {exc}") from None
    labels = ["leader", det.followers_design]
    labels += sorted(set(det.watcher_design.values()) - set(labels))
    missing = [label for label in labels if label not in design.observers]
    if missing:
        raise ScenarioError(
            f"detection.design: {design.path} has no {' or '.join(missing)} design; run "
            "formation-dfd design --out DIR (it designs both) and name DIR"
        )
    return design, labels


def slot_width(followed: list[tuple[int, ...]], sensed: list[tuple[int, ...]]) -> int:
    """Detector slots per vehicle: its sensed vehicles plus room for a recovery's links.

    A recovery replaces a followed vehicle by its own predecessors; the alarmed vehicle's slot
    is freed first, so its predecessors need one fewer. 1-based ids, rows per vehicle.
    """
    width = 1
    for v in range(len(followed)):
        extra = max((len(followed[j - 1]) - 1 for j in followed[v]), default=0)
        width = max(width, len(sensed[v]) + extra)
    return width


# Relative tolerance within which a design's observer is the packaged one. The same LMIs solved
# again agree to the solver's rounding, which depends on the machine: on the AMD EPYC of
# 2026-12-21 the paper pipeline's design stage gave the packaged followers' and leader's
# A_F, B_F to 5e-10 and 8e-10 and the type-2 followers' to 1.6e-8 (the same with cvxpy 1.9.3 and
# 1.9.4), above the 1e-9 held before, which refused them. A design of another polytope or
# setting differs in the first digits (tests/simulation/test_detector_tables.py refuses 1 % in
# one entry). 1e-6: 60 times the spread measured, 1e4 times below that 1 %.
SAME_OBSERVER_RTOL = 1e-6


def _require_packaged_observers(scenario: Scenario) -> None:
    """``"calibrated"`` thresholds belong to the packaged design: a design file of the same
    observers (the paper pipeline designs its own, equal to the packaged one) may use them,
    another may not (its residues have other levels)."""
    from formation_dfd.designs.design_file import PACKAGED_DESIGN, load_design

    ours, packaged = scenario_design(scenario), load_design(PACKAGED_DESIGN)
    for label, ref in packaged.observers.items():
        obs = ours.observers.get(label)
        same = obs is not None and (obs.tau_f, obs.input_filter) == (ref.tau_f, ref.input_filter)
        same = same and all(
            np.allclose(getattr(obs, m), getattr(ref, m), rtol=SAME_OBSERVER_RTOL, atol=0.0)
            for m in ("a_f", "b_f", "c_f")
        )
        if not same:
            raise ScenarioError(
                f"detection.thresholds: 'calibrated' are the packaged design's thresholds and "
                f"{ours.path}'s {label} observer is another: calibrate for it (formation-dfd "
                "thresholds SCENARIO --out DIR) and name the file"
            )


def resolve_thresholds(
    scenario: Scenario, analytic: tuple[float, ...], design_of: NDArray[np.int64]
) -> tuple[NDArray[np.float64], dict[tuple[int, int], float], dict[str, str]]:
    """J_th (m) per watcher and watched class, the listed pairs' J_th, and how they were set.

    Parameters
    ----------
    scenario : Scenario
        Its ``detection.thresholds`` (``"paper"``, ``"analytic"`` or a file),
        ``threshold_scale`` and per-watcher ``threshold``.
    analytic : tuple of float
        m, the analytic J_th of each design row (Eqs. (24)-(27)).
    design_of : (n, 2) int array
        The design row watcher v runs on a watched vehicle of class c.

    Returns
    -------
    thr_class : (n, 2) float array
        m, a watcher's J_th for a pair not listed.
    pairs : dict
        (watcher, watched) 1-based -> m, from a calibrated file.
    source : dict
        How the thresholds were set, for the summary.

    Raises
    ------
    ScenarioError
        The file is not a thresholds file, or the design gives no analytic threshold.
    """
    det = scenario.detection
    n = scenario.n_vehicles
    scale = det.threshold_scale
    thr_class = np.empty((n, 2))
    pairs: dict[tuple[int, int], float] = {}
    source = {"rule": det.thresholds, "scale": f"{scale:g}"}
    if det.thresholds in PACKAGED_FILES and det.design != "packaged":
        _require_packaged_observers(scenario)
    every_watcher_set = all(str(v) in det.threshold for v in range(1, n + 1))
    if (
        det.evaluation == "glr"
        and det.thresholds in ("paper", "analytic")
        and not every_watcher_set
    ):
        raise ScenarioError(
            f"detection.thresholds = {det.thresholds!r}: the GLR evaluation has no analytic or "
            "paper threshold (those are levels of the rms window); use 'calibrated-glr' or a "
            "file of formation-dfd thresholds calibrated with detection.evaluation = 'glr'"
        )
    if det.thresholds not in ("paper", "analytic"):
        path = PACKAGED_FILES.get(det.thresholds, Path(det.thresholds))
        check_calibrated_settings(
            path, det.window, det.gps_release, det.evaluation, det.glr_horizon
        )
        pairs = {k: value * scale for k, value in load_threshold_file(path).items()}
        source["file"] = str(path.resolve())
    for v in range(1, n + 1):
        for c in (CLASS_LEADER, CLASS_FOLLOWER):
            value = analytic[design_of[v - 1, c]]
            if det.thresholds == "paper" and c == CLASS_FOLLOWER and v in PAPER_THRESHOLDS:
                value = PAPER_THRESHOLDS[v]
            thr_class[v - 1, c] = value * scale
        if str(v) in det.threshold:
            thr_class[v - 1, :] = det.threshold[str(v)]
            for j in range(1, n + 1):
                pairs.pop((v, j), None)
    if det.threshold:
        source["per_watcher"] = ", ".join(f"{k}: {x:g} m" for k, x in det.threshold.items())
    if not all(math.isfinite(x) for x in thr_class.ravel()):
        raise ScenarioError(
            "detection.thresholds: the design gives no analytic threshold (a design with a DC "
            "gain); give thresholds from a file or detection.threshold per watcher"
        )
    return thr_class, pairs, source


def build_detectors(scenario: Scenario, graph: FormationGraph) -> DetectorTables:
    """Everything the kernel's detectors need for ``scenario`` (detection enabled).

    Raises
    ------
    ScenarioError
        A design or thresholds file that cannot be used (see :func:`design_rows`,
        :func:`resolve_thresholds`).
    """
    det = scenario.detection
    design, labels = design_rows(scenario)
    chains = tuple(
        discrete_chain(design.observers[label], design.nominals[label], det.tau_d, scenario.dt)
        for label in labels
    )
    analytic = tuple(design.analytic_thresholds[label] for label in labels)
    n = scenario.n_vehicles
    design_of = np.zeros((n, 2), dtype=np.int64)
    design_of[:, CLASS_FOLLOWER] = 1
    for key, label in det.watcher_design.items():
        design_of[int(key) - 1, CLASS_FOLLOWER] = labels.index(label)
    followed = [graph.predecessors_of(v) for v in range(1, n + 1)]
    watched = watch_sets(scenario, graph)
    sensed = [f + tuple(j for j in w if j not in f) for f, w in zip(followed, watched, strict=True)]
    vclass = np.array([CLASS_LEADER if not f else CLASS_FOLLOWER for f in followed], np.int64)
    thr_class, pairs, source = resolve_thresholds(scenario, analytic, design_of)
    glr_signature: tuple[NDArray[np.float64], ...] = ()
    if det.evaluation == "glr":
        steps = round(det.glr_horizon / scenario.dt)
        glr_signature = tuple(acceleration_signature(ch, steps, scenario.dt) for ch in chains)
        _unlisted_glr(thr_class, pairs, vclass, det.threshold, source)
    window = round(det.window / scenario.dt)
    return DetectorTables(
        sensed=sensed,
        followed=followed,
        watched=watched,
        width=slot_width(followed, sensed),
        chains=chains,
        design_names=tuple(design.observers[label].name for label in labels),
        design_labels=tuple(labels),
        vclass=vclass,
        design_of=design_of,
        thr_class=thr_class,
        pairs=pairs,
        source=source,
        analytic=analytic,
        window_steps=window,
        warmup_steps=max(round(det.warmup / scenario.dt), window),
        plan=plan_check_tables(scenario),
        path=scenario.path(),
        evaluation=det.evaluation,
        glr_signature=glr_signature,
    )


def _unlisted_glr(
    thr_class: NDArray[np.float64],
    pairs: dict[tuple[int, int], float],
    vclass: NDArray[np.int64],
    per_watcher: dict[str, float],
    source: dict[str, str],
) -> None:
    """With the GLR, a pair the calibrated file does not list (a watcher beyond the file's
    formation, a link a recovery makes) takes the file's largest J_th of its watched class
    (there is no analytic level of G): the most conservative value the file supports."""
    by_class: dict[int, float] = {}
    for (_, j), value in pairs.items():
        c = int(vclass[j - 1]) if j - 1 < vclass.shape[0] else CLASS_FOLLOWER
        by_class[c] = max(by_class.get(c, 0.0), value)
    top = max(by_class.values(), default=math.nan)
    for c in (CLASS_LEADER, CLASS_FOLLOWER):
        value = by_class.get(c, top)
        for v in range(thr_class.shape[0]):
            if str(v + 1) not in per_watcher:
                thr_class[v, c] = value
    source["unlisted"] = "the file's largest J_th of the watched class (G has no analytic level)"
