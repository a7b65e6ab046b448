"""What ``DIR/report.html`` holds, gathered from the stages' folders for the renderer.

:func:`write_report` reads the table, the figure index, the experiment's animation data and
the stages' stamps, quotes the docs' decisions (:mod:`formation_dfd.report.decisions`) and
hands them to :func:`formation_dfd.report.html.render_report`, which writes the one
self-contained file.
"""

from __future__ import annotations

import json
from html import escape
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from formation_dfd.report.pipeline import Pipeline

__all__ = ["EQUATIONS", "write_report"]

# The paper's equations and where this package implements them (the report's index, the
# target of every "Eq. (N)" link in the decisions).
EQUATIONS: tuple[tuple[str, str, str, str], ...] = (
    (
        "1",
        "simplified closed-loop model of a neighbour, per axis",
        "formation_dfd.detection.model, formation_dfd.identification",
        "docs/identification.md",
    ),
    ("2", "actuator faults: the faulty force", "formation_dfd.faults.kinds", "docs/model.md §7"),
    ("3", "fault time profile", "formation_dfd.faults.kinds", "docs/model.md §7"),
    (
        "4",
        "first-order example: the plant",
        "formation_dfd.detection.first_order",
        "docs/detectability.md §1",
    ),
    (
        "5",
        "first-order example: the observer",
        "formation_dfd.detection.first_order",
        "docs/detectability.md §1",
    ),
    (
        "6",
        "filtered inversion of the disturbance",
        "formation_dfd.detection.first_order",
        "docs/detectability.md §1",
    ),
    (
        "7",
        "estimation-error transfer H(s)",
        "formation_dfd.detection.first_order",
        "docs/detectability.md D1",
    ),
    (
        "8",
        "windowed rms ‖x‖_τ",
        "formation_dfd.detection.detectability",
        "docs/detectability.md §2",
    ),
    (
        "9",
        "residue of a fault and of a disturbance",
        "formation_dfd.detection.detectability",
        "docs/detectability.md §2",
    ),
    (
        "10",
        "detection condition",
        "formation_dfd.detection.detectability",
        "docs/detectability.md D4",
    ),
    (
        "11",
        "threshold and smallest detectable fault",
        "formation_dfd.detection.detectability",
        "docs/detectability.md §2",
    ),
    (
        "12",
        "Λ_H, the step response's rms",
        "formation_dfd.detection.detectability",
        "docs/detectability.md D2",
    ),
    (
        "13",
        "residue r = y − C_F q̂",
        "formation_dfd.onboard.observer, formation_dfd.onboard.detector",
        "docs/detection.md §1",
    ),
    (
        "14",
        "filtered inversion of the neighbour's input",
        "formation_dfd.onboard.observer, formation_dfd.synthesis.prop1",
        "docs/detection.md §1",
    ),
    (
        "15",
        "low-passed derivative of the measurement",
        "formation_dfd.onboard.observer",
        "docs/detection.md §1",
    ),
    (
        "16",
        "the watcher's model of its neighbour (polytope)",
        "formation_dfd.synthesis.polytope",
        "docs/design.md §1",
    ),
    ("17", "the observer's form", "formation_dfd.synthesis.prop1", "docs/design.md §1"),
    ("18", "augmented estimation system", "formation_dfd.synthesis.prop1", "docs/design.md S1"),
    (
        "19",
        "fault-to-residue transfer G(s)",
        "formation_dfd.detection.team, formation_dfd.detection.residue",
        "docs/detectability.md R3",
    ),
    (
        "20",
        "L2-gain problem, T_wz",
        "formation_dfd.synthesis.prop1, formation_dfd.synthesis.lmi",
        "docs/design.md S2",
    ),
    ("21", "bounded-real lemma (quadratic)", "formation_dfd.synthesis.lmi", "docs/design.md §2"),
    ("22", "slack-variable LMI (Prop. 1)", "formation_dfd.synthesis.lmi", "docs/design.md S0"),
    (
        "23",
        "the observer matrices from the LMI's variables",
        "formation_dfd.synthesis.lmi",
        "docs/design.md §2",
    ),
    (
        "24",
        "threshold of a watcher",
        "formation_dfd.simulation.detector_tables, formation_dfd.detection.residue",
        "docs/detection.md D3",
    ),
    ("25", "disturbance bound", "formation_dfd.detection.residue", "docs/detectability.md R6"),
    ("26", "fault bound", "formation_dfd.detection.residue", "docs/detectability.md §6"),
    (
        "27",
        "team-level fault bound with the distance to the leader",
        "formation_dfd.detection.team, formation_dfd.campaigns.calibration",
        "docs/detectability.md T4",
    ),
    ("28", "polynomial fault", "formation_dfd.faults.kinds", "docs/model.md §7"),
    ("A1", "6-DOF rigid body of the ALTAV", "formation_dfd.vehicle", "docs/model.md §1"),
    ("A2", "PID autopilot and motor mixing", "formation_dfd.autopilot", "docs/model.md §2"),
    ("A3", "leader guidance", "formation_dfd.guidance", "docs/model.md §3"),
    ("A4", "follower guidance", "formation_dfd.guidance", "docs/model.md §3"),
)


def _json(path: Path) -> Any:
    return json.loads(Path(path).read_text("utf-8"))


def _intro(checks: dict[str, Any]) -> str:
    det = checks["detections"]
    parts = []
    for v in sorted(det, key=int):
        d = det[v]
        parts.append(
            f"vehicle {escape(str(d['detected_by']))} detects vehicle {escape(v)} "
            f"{d['delay_s']:.2f} s after its fault"
        )
    found = "; ".join(parts) if parts else "no fault was detected"
    return (
        "<p>N. Léchevin and C. A. Rabbath, <em>Robust Decentralized Fault Detection in "
        "Leader-to-Follower Formations of Uncertain Linearly Parameterized Systems</em>, "
        "JGCD 30(5), 2007 (DOI 10.2514/1.27938), reproduced end to end by "
        "<code>formation-dfd paper</code>: the identification of the simplified model, the "
        "robust observers designed by the LMIs of Prop. 1, the first-order example, and the "
        "experiment of Sec. IV (nine ALTAVs in a string, a hardover of one motor on vehicles 2 "
        f"and 6 at t = {checks['fault_time_s']:g} s) flown with those observers on board. "
        f"In this run {escape(found)}, and the string re-links past them.</p>"
        "<p>The table sets our figures beside the paper's; the decisions below say what we "
        "chose where the paper's text is damaged or silent, each from the doc that argues "
        "it.</p>"
    )


def write_report(p: Pipeline, path: Path) -> Path:
    """Gather the stages' outputs and write the self-contained report at ``path``."""
    from formation_dfd.report.decisions import DocsMissing, read_decisions
    from formation_dfd.report.html import render_report
    from formation_dfd.versions import package_version

    table = _json(p.folder("table") / "table.json")
    index = _json(p.folder("figures") / "index.json")
    figures = []
    for entry in index:
        fig = {k: entry[k] for k in ("id", "title", "caption")}
        fig["png"] = p.folder("figures") / entry["png"]
        if "svg" in entry:
            fig["svg"] = p.folder("figures") / entry["svg"]
        figures.append(fig)
    try:
        decisions = read_decisions()
    except DocsMissing as exc:
        decisions = [
            {
                "id": "docs",
                "title": "the docs are not installed",
                "body_markdown": str(exc),
                "source": "docs/",
            }
        ]
    equations = [
        {"number": n, "title": title, "where": where, "doc": doc}
        for n, title, where, doc in EQUATIONS
    ]
    checks = _json(p.folder("experiment") / "checks.json")
    animation = _json(p.folder("experiment") / "animation.json")
    meta = {
        "formation-dfd": package_version(),
        "sources (SHA-256)": p.software(p.stages[-1])["sources"][:12],
        "command": f"formation-dfd paper --out {p.out}",
    }
    for name, outcome in p.outcomes.items():
        meta[f"stage {name}"] = f"{outcome.built_in_s:.1f} s"
    return render_report(
        path,
        title="Robust decentralized fault detection in a leader-to-follower formation: "
        "the paper reproduced",
        intro_html=_intro(checks),
        table=table,
        figures=figures,
        decisions=decisions,
        equations=equations,
        animation=animation,
        meta=meta,
    )
