"""What the compiled loop's detectors run on: discrete chains, watch sets and thresholds.

For each design class (the leader, the followers; docs/design.md) the chain of Eqs. (13)-(15)
from the watcher's estimate y of the watched vehicle's position to the residue r is
:func:`formation_dfd.detection.residue.measurement_chain`, continuous-time
(``ṡ = A s + B y, r = C s + D y``). The loop holds y over each step of dt (the watcher's
estimate changes only at its steps), so the zero-order-hold discretisation
``Φ = e^{A dt}, Γ = ∫_0^dt e^{A t} dt B`` is exact for it (:func:`discrete_chain`).

A detector starts (at t = 0, or when a recovery gives it a new vehicle to watch) in the state
that a ramp y = y0 + v t through its present estimate of the watched vehicle's position y0 and
velocity v would have reached: ``s = M0 y0 + M1 v`` (:func:`ramp_start`), so that a vehicle
cruising when first watched gives no start-up transient beyond the cruise bias.

Thresholds (issue 7, item 3) per watcher and watched vehicle: the paper's numbers, the analytic
J_th of Eqs. (24)-(27) for the design (docs/detection.md, D3), or a calibrated file written
by ``formation-dfd thresholds``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from formation_dfd.detection.observer import chain_matrices
from formation_dfd.errors import ScenarioError

if TYPE_CHECKING:
    from formation_dfd.detection.observer import ObserverDesign
    from formation_dfd.formation.graph import FormationGraph
    from formation_dfd.scenarios.schema import Scenario
    from formation_dfd.synthesis.design_file import LoadedDesign

__all__ = [
    "CLASS_NAMES",
    "PAPER_THRESHOLDS",
    "THRESHOLDS_FORMAT",
    "DetectorTables",
    "DiscreteChain",
    "build_detectors",
    "discrete_chain",
    "load_threshold_file",
    "ramp_start",
    "watch_sets",
]

CLASS_LEADER = 0
CLASS_FOLLOWER = 1
CLASS_NAMES = ("leader", "followers")
"""Design classes, in the row order of the kernel's tables: a vehicle with no predecessor in
the mission graph is watched with the leader's design, every other with the followers'."""

THRESHOLDS_FORMAT = "formation-dfd thresholds 1"

PAPER_THRESHOLDS: dict[int, float] = {
    3: 0.12,
    4: 0.12,
    5: 0.12,
    6: 0.125,
    7: 0.125,
    8: 0.13,
    9: 0.13,
}
"""J_th of Sec. IV, m, keyed by the watching vehicle (notes, section 1, 'decision')."""


@dataclass(frozen=True)
class DiscreteChain:
    """One axis of the detector at step dt: ``s ← Φ s + Γ y``, ``r = C s + D y``."""

    phi: NDArray[np.float64]  # (S, S)
    gamma: NDArray[np.float64]  # (S,)
    c: NDArray[np.float64]  # (S,)
    d: float
    m0: NDArray[np.float64]  # (S,) steady state per metre of held y
    m1: NDArray[np.float64]  # (S,) ramp correction per m/s


def discrete_chain(
    design: ObserverDesign, nominal: tuple[float, float], tau_d: float, dt: float
) -> DiscreteChain:
    """The chain of Eqs. (13)-(15) for ``design``, exact at step ``dt`` with y held (ZOH).

    Parameters
    ----------
    design : ObserverDesign
    nominal : (float, float)
        (ω* rad/s, ξ*) of the model the watcher inverts (Eq. (14)).
    tau_d : float
        s, derivative filter of Eq. (15).
    dt : float
        s, the loop's step.
    """
    omega, xi = nominal
    a_star = np.array([[0.0, 1.0], [-(omega**2), -2.0 * xi * omega]])  # Eq. (1), Sec. IV
    a, b, c, d = chain_matrices(design, a_star, tau_d)
    n = a.shape[0]
    block = np.zeros((n + 1, n + 1))
    block[:n, :n], block[:n, n:] = a, b
    e = scipy.linalg.expm(block * dt)
    phi, gamma = e[:n, :n], e[:n, n]
    m0, m1 = ramp_start(phi, gamma, dt)
    return DiscreteChain(
        phi=phi,
        gamma=gamma,
        c=c[0].copy(),
        d=float(d[0, 0]),
        m0=m0,
        m1=m1,
    )


def ramp_start(
    phi: NDArray[np.float64], gamma: NDArray[np.float64], dt: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(M0, M1): the discrete chain's state on the ramp y_k = y0 + v k dt is M0 y0 + M1 v.

    With s_k = a + b k in ``s ← Φ s + Γ y``: b = (I − Φ)⁻¹ Γ v dt and a = (I − Φ)⁻¹ (Γ y0 − b),
    exact for the discrete system (not its continuous original, whose ramp state differs by
    the hold's half-step delay).
    """
    eye = np.eye(phi.shape[0])
    m0 = np.linalg.solve(eye - phi, gamma)
    m1 = -np.linalg.solve(eye - phi, m0) * dt
    return m0, m1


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


def load_threshold_file(path: str | Path) -> dict[tuple[int, int], float]:
    """The calibrated J_th of a thresholds file, keyed by (watcher, watched), 1-based, m."""
    p = Path(path)
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ScenarioError(
            f"detection.thresholds: {p} is not a readable JSON file ({exc})"
        ) from None
    if not isinstance(doc, dict) or doc.get("format") != THRESHOLDS_FORMAT:
        raise ScenarioError(
            f"detection.thresholds: {p} is not a thresholds file (no {THRESHOLDS_FORMAT!r} "
            "marker); write one with formation-dfd thresholds SCENARIO --out DIR"
        )
    out: dict[tuple[int, int], float] = {}
    for i, pair in enumerate(doc.get("pairs") or []):
        try:
            key = (int(pair["watcher"]), int(pair["watched"]))
            value = float(pair["threshold_m"])
        except (KeyError, TypeError, ValueError):
            raise ScenarioError(
                f"detection.thresholds: {p}: pairs[{i}] needs watcher, watched, threshold_m"
            ) from None
        if not (math.isfinite(value) and value > 0.0):
            raise ScenarioError(
                f"detection.thresholds: {p}: pairs[{i}].threshold_m = {value} is not > 0"
            )
        out[key] = value
    return out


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

    def threshold(self, watcher: int, watched: int) -> float:
        """J_th (m) of a pair, 1-based ids, as the kernel resolves it."""
        found = self.pairs.get((watcher, watched))
        if found is not None:
            return found
        return float(self.thr_class[watcher - 1, self.vclass[watched - 1]])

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


def _design_for(scenario: Scenario) -> LoadedDesign:
    from formation_dfd.synthesis.design_file import PACKAGED_DESIGN, load_design

    d = scenario.detection.design
    return load_design(PACKAGED_DESIGN if d == "packaged" else d)


def build_detectors(scenario: Scenario, graph: FormationGraph) -> DetectorTables:
    """Everything the kernel's detectors need for ``scenario`` (detection enabled)."""
    from formation_dfd.synthesis.lmi import DesignError

    det = scenario.detection
    try:
        design = _design_for(scenario)
    except DesignError as exc:
        raise ScenarioError(f"detection.design: {exc}") from None
    # Design rows: the leader's, the followers' default, then any a watcher asks for instead.
    labels = ["leader", det.followers_design]
    labels += sorted(set(det.watcher_design.values()) - set(labels))
    missing = [label for label in labels if label not in design.observers]
    if missing:
        raise ScenarioError(
            f"detection.design: {design.path} has no {' or '.join(missing)} design; run "
            "formation-dfd design --out DIR (it designs both) and name DIR"
        )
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
    # A recovery replaces a followed vehicle by its own predecessors: room for the widest.
    width = 1
    for v in range(n):
        # The alarmed vehicle's slot is freed first: its predecessors need one fewer.
        extra = max((len(followed[j - 1]) - 1 for j in followed[v]), default=0)
        width = max(width, len(sensed[v]) + extra)
    scale = det.threshold_scale
    thr_class = np.empty((n, 2))
    pairs: dict[tuple[int, int], float] = {}
    source = {"rule": det.thresholds, "scale": f"{scale:g}"}
    if det.thresholds not in ("paper", "analytic"):
        pairs = {k: value * scale for k, value in load_threshold_file(det.thresholds).items()}
        source["file"] = str(Path(det.thresholds).resolve())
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
    window = round(det.window / scenario.dt)
    return DetectorTables(
        sensed=sensed,
        followed=followed,
        watched=watched,
        width=width,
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
    )
