"""The chain of ``formation-dfd paper``, stage by stage (issue 9).

==============  ================================================================  =========
stage           what it writes under DIR                                          reads
==============  ================================================================  =========
identification  ``identify`` on the paper scenario: (ω, ξ) per vehicle, 6 cases   —
design          ``design`` with its defaults: the detectors' observers (Prop. 1)  —
first-order     ``first-order``: the example of Sec. III.A (Fig. 3)               —
experiment      the paper run (Sec. IV) flown with *this* design: ``run/``        design
                (summary, traces), ``figures/``, ``checks.json``, animation data
figures         the set the report shows, PNG and SVG, named after the paper      all above
table           our figures beside the paper's (Markdown and JSON)                all above
report          ``DIR/report.html``, one self-contained file                      all above
==============  ================================================================  =========

The experiment flies the design of the design stage (``detection.design`` = that folder), not
the packaged copy: the chain is one computation from the LMIs to the alarms. With the
defaults the two are the same design (``scripts/packaged_design.py --check``).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np

from formation_dfd.errors import CommandFailed
from formation_dfd.report.pipeline import Pipeline, Stage, staged, write_atomically

__all__ = [
    "EXPERIMENT_SCENARIO",
    "FIGURES",
    "IDENTIFY_SEEDS",
    "REPORT_NAME",
    "SPACING_TIMES_S",
    "paper_checks",
    "paper_stages",
]

EXPERIMENT_SCENARIO = "paper"
PAPER_CHAIN_SCENARIO = "paper-original"  # the same flight with the paper's chain and rule
IDENTIFY_SEEDS = (0, 1, 2)  # the packaged identification's seeds (scripts/identified_fleet.py)
SPACING_TIMES_S = (175.0, 260.0)  # the paper's Fig. 8 instants after the recovery
CORNER_WINDOW_S = (95.0, 110.0)  # the first corner of the square is at t = 100 s (Fig. 6)
QUIET_WATCHERS = (4, 5, 8, 9)  # Sec. IV item 3: no alarm by these over [t_f, t_f + τ)

# The report's figures: (id, source stage, file stem in that stage, title, caption).
FIGURES: tuple[tuple[str, str, str, str, str], ...] = (
    (
        "fig3",
        "first-order",
        "fig3_first_order",
        "Fig. 3: first-order example",
        "Fault and disturbance profiles and the two estimation errors of the observer with "
        "compensation of disturbances (Sec. III.A, Eqs. (4)–(7)); the parameters are ours, "
        "the paper gives none (docs/detectability.md D6).",
    ),
    (
        "fig4",
        "experiment",
        "figures/fig4_leader_path",
        "Fig. 4: the leader's square path, 0–250 s",
        "The plan's reference point and the path the leader flies (Sec. IV: 100 m square at "
        "1 m/s).",
    ),
    (
        "fig6",
        "experiment",
        "figures/fig6",
        "Fig. 6: x-axis residue rms of vehicles 3 and 7",
        "rms over τ = 1 s of r_x (Eq. (13)) computed on board vehicles 3 and 7 about the "
        "vehicle each watches, with its threshold J_th (dashed), the fault time and the alarm.",
    ),
    (
        "fig6y",
        "experiment",
        "figures/fig6_y",
        "Fig. 6, y axis (not in the paper)",
        "The same watchers' rms of r_y. An alarm is raised by either axis.",
    ),
    (
        "fig7",
        "experiment",
        "figures/recovery_paths",
        "Fig. 7: planar paths of the faulty vehicles and their neighbours",
        "The faulty vehicles 2 and 6 (dashed, a cross at the fault), where the healthy "
        "watchers detected them and where their followers re-linked.",
    ),
    (
        "fig8",
        "experiment",
        "figures/snapshots",
        "Fig. 8: formation snapshots at 120, 160, 175 and 260 s",
        "Positions, sensing links and courses before the faults, just after, during the "
        "recovery and once the string has closed up.",
    ),
    (
        "residues",
        "experiment",
        "figures/residue_rms",
        "Every watcher's residue rms (not in the paper)",
        "Both axes of the residue rms of each watcher about the vehicle it watches, with its "
        "threshold, the faults and every alarm, including those of the faulty vehicles "
        "about their healthy predecessors.",
    ),
    (
        "plan_channel",
        "experiment",
        "figures/plan_residue",
        "Every watcher's plan channel (not in the paper)",
        "The watched vehicle's estimated velocity against the mission plan's where it will be "
        "(|r|, m/s), with its threshold: J_v on the straight legs, the corner's allowance "
        "decaying along the next leg (docs/detection.md, D13); shaded, the start of the "
        "mission before the channel is armed.",
    ),
    (
        "self_check",
        "experiment",
        "figures/self_check",
        "Each vehicle's check of itself with its IMU (not in the paper)",
        "Measured against commanded acceleration, as a mean normalised square, against the "
        "limit above which a vehicle suspects itself (docs/detection.md, D11): the faulty 2 and "
        "6 suspect themselves within a step of their hardovers, keep their alarms to themselves "
        "and stop 1 s later.",
    ),
    (
        "singular_values",
        "design",
        "singular_values",
        "Singular values of the design across the polytope (not in the paper)",
        "σ_max of the error system of the detectors' design at the polytope's vertices and "
        "over a grid inside it, against the attenuation level γ it is certified for.",
    ),
    (
        "gamma_mu",
        "design",
        "gamma_mu",
        "γ(μ) of the slack-variable LMI (not in the paper)",
        "The attenuation level over the scalar μ of Eq. (22), for Prop. 1 as printed and for "
        "the detectors' design (the paper used μ = 1, γ = 0.8).",
    ),
    (
        "spacing",
        "experiment",
        "figures/spacing_error",
        "Spacing errors (not in the paper)",
        "Distance of each vehicle to the point its guidance law puts it at, through the "
        "faults and the recovery.",
    ),
    (
        "identification",
        "identification",
        "identification",
        "Identified (ω, ξ) per vehicle (Sec. IV)",
        "The simplified model of Eq. (1) fitted per vehicle on fault-free flights, beside the "
        "paper's values and the design box.",
    ),
)

# With ``paper --rules``: the comparison of the evaluation rules on the same runs.
RULES_FIGURES: tuple[tuple[str, str, str, str, str], ...] = (
    (
        "rules_roc",
        "rules",
        "rules_roc",
        "Evaluation rules: median delay against false alarms per run",
        "Each rule (the paper's rms window, a CUSUM, a GLR) on the same residues: fault-free "
        "calibration runs set its thresholds at the target rate, validation runs count its "
        "false alarms, faulty runs (one fault each, random vehicle, motor and time, recovery "
        "off) give its delays; the curve runs over the threshold factor (docs/detection.md, "
        "D14).",
    ),
    (
        "rules_delays",
        "rules",
        "rules_delays",
        "Evaluation rules: every fault's delay at the calibrated thresholds",
        "Each faulty run's delay per rule and fault kind, at the thresholds that meet the "
        "target false-alarm rate per run.",
    ),
)


# ------------------------------------------------------------------ identification
def _identification_inputs(p: Pipeline) -> dict[str, Any]:
    from formation_dfd.scenarios import load_scenario

    return {
        "scenario": load_scenario(EXPERIMENT_SCENARIO).model_dump(mode="json"),
        "seeds": list(IDENTIFY_SEEDS),
    }


def _identification_build(p: Pipeline, folder: Path) -> dict[str, Any]:
    from formation_dfd.workflows.identify import identify

    payload = identify(EXPERIMENT_SCENARIO, folder, noisy_seeds=IDENTIFY_SEEDS, progress=_detail(p))
    return {"cases": sorted(payload["cases"])}


# ------------------------------------------------------------------ design
def _design_inputs(p: Pipeline) -> dict[str, Any]:
    from formation_dfd.synthesis.design import DesignSettings

    return {"polytope": "paper", "settings": DesignSettings().to_dict(), "select": True}


def _design_build(p: Pipeline, folder: Path) -> dict[str, Any]:
    from formation_dfd.synthesis.design import DesignSettings
    from formation_dfd.synthesis.report import run_design
    from formation_dfd.workflows.design import write_design

    run = run_design("paper", DesignSettings(), select=True, progress=_detail(p))
    with staged(folder) as tmp:
        write_design(run, tmp, svg=True)
    return {
        label: {
            "gamma": d[d["chosen"]]["gamma"],
            "mu": d[d["chosen"]]["mu"],
        }
        for label, d in run.document["designs"].items()
    }


# ------------------------------------------------------------------ first-order
def _first_order_inputs(p: Pipeline) -> dict[str, Any]:
    from dataclasses import asdict

    from formation_dfd.detection.first_order import FirstOrderParams

    return {"params": asdict(FirstOrderParams())}


def _first_order_build(p: Pipeline, folder: Path) -> dict[str, Any]:
    from formation_dfd.detection import first_order
    from formation_dfd.detection.first_order import FirstOrderParams
    from formation_dfd.plots.first_order import plot_fig3
    from formation_dfd.workflows.first_order import run_first_order

    params = FirstOrderParams()
    report = run_first_order(params, folder)
    # the command writes PNG; the SVG of Fig. 3 goes beside it, atomically
    svg = folder / "fig3_first_order.svg"
    tmp = svg.with_name(".fig3_first_order.tmp.svg")
    plot_fig3(first_order.fig3_data(params), tmp)
    tmp.replace(svg)
    f = report.figures
    return {"threshold": f.threshold, "min_detectable_fault": f.min_detectable_fault}


# ------------------------------------------------------------------ experiment
def _experiment_inputs(p: Pipeline) -> dict[str, Any]:
    from formation_dfd.scenarios import load_scenario

    return {
        "scenario": load_scenario(EXPERIMENT_SCENARIO).model_dump(mode="json"),
        "paper_chain": load_scenario(PAPER_CHAIN_SCENARIO).model_dump(mode="json"),
        "design": "the design stage's design.json",
    }


def _experiment_build(p: Pipeline, folder: Path) -> dict[str, Any]:
    from formation_dfd.compiled import compile_notice
    from formation_dfd.plots.detection import plot_fig6
    from formation_dfd.plots.paper import plot_fig4, save_png_svg
    from formation_dfd.plots.run import plot_run
    from formation_dfd.report.animation import animation_data
    from formation_dfd.scenarios import load_scenario
    from formation_dfd.simulation import kernel
    from formation_dfd.simulation.engine import simulate

    base = load_scenario(EXPERIMENT_SCENARIO)
    scenario = base.override(detection={"design": str(p.folder("design"))})
    with compile_notice(kernel.simulate_kernel):
        result = simulate(scenario)
    if result.status != "complete":
        raise CommandFailed(
            f"stage experiment: the state of vehicle {result.nan_vehicle} stopped being finite "
            f"at t = {result.nan_time:g} s; nothing of this stage was written"
        )
    checks = paper_checks(result)
    # The paper's own chain and rule on the same flight and seed: the table's second column.
    original = simulate(
        load_scenario(PAPER_CHAIN_SCENARIO).override(detection={"design": str(p.folder("design"))})
    )
    if original.status == "complete":
        flown = paper_checks(original)
        checks["paper_chain"] = {
            "scenario": PAPER_CHAIN_SCENARIO,
            **{k: flown[k] for k in ("detections", "missed", "alarm_counts", "thresholds_m")},
        }
    with staged(folder) as tmp:
        result.save(tmp / "run")
        figs = tmp / "figures"
        figs.mkdir()
        drawn = plot_run(result)
        drawn["fig4_leader_path"] = plot_fig4(result)
        drawn["fig6_y"] = plot_fig6(result, axis="y")
        for name, fig in drawn.items():
            save_png_svg(fig, figs / name, dpi=110)
        (tmp / "checks.json").write_text(
            json.dumps(checks, indent=1, allow_nan=False) + "\n", encoding="utf-8"
        )
        (tmp / "animation.json").write_text(
            json.dumps(animation_data(result), separators=(",", ":"), allow_nan=False),
            encoding="utf-8",
        )
    return {
        "status": result.status,
        "loop_wall_time_s": result.wall_time_s,
        "detections": checks["detections"],
    }


def paper_checks(result) -> dict[str, Any]:
    """The paper's claims about its run, measured on ``result`` (Sec. IV, Figs. 6–8).

    Returns detections (delay per faulty vehicle, by whom), alarms by healthy watchers around
    the first corner (``CORNER_WINDOW_S``), alarms by vehicles 4, 5, 8, 9 over
    [t_f, t_f + τ) and over the whole run, the spacing error of every healthy vehicle at
    175 s and 260 s (m, to the point its law puts it at, after the re-links), thresholds per
    watcher, and the alarms' causes. All times in s.
    """
    summary = result.summary()
    d = summary["detection"]
    faulty = {f.vehicle for f in result.scenario.faults}
    t_f = min((f.time for f in result.scenario.faults), default=float("inf"))
    tau = result.scenario.detection.window
    healthy_alarms = [a for a in d["alarms"] if a["watcher"] not in faulty]
    lo, hi = CORNER_WINDOW_S
    err = result.spacing_error()
    spacing = {}
    for t_s in SPACING_TIMES_S:
        k = int(np.argmin(np.abs(result.time - t_s)))
        spacing[f"{t_s:g}"] = {
            str(v): float(err[k, v - 1])
            for v in range(2, result.scenario.n_vehicles + 1)
            if v not in faulty
        }
    thresholds: dict[str, float] = {}
    th = result.traces.threshold
    watched = result.traces.watched
    for v in range(1, result.scenario.n_vehicles + 1):
        slots = [m for m in range(th.shape[2]) if np.any(watched[:, v - 1, m] >= 0)]
        if slots:
            thresholds[str(v)] = float(th[0, v - 1, slots[0]])
    return {
        "fault_time_s": t_f,
        "window_s": tau,
        "faulty": sorted(faulty),
        "detections": d["detections"],
        "missed": d["missed"],
        "alarm_counts": d["alarm_counts"],
        "corner_window_s": list(CORNER_WINDOW_S),
        "corner_alarms_by_healthy": [a for a in healthy_alarms if lo <= a["time_s"] <= hi],
        "quiet_watchers": list(QUIET_WATCHERS),
        "quiet_alarms_in_window": [
            a
            for a in d["alarms"]
            if a["watcher"] in QUIET_WATCHERS and t_f <= a["time_s"] < t_f + tau
        ],
        "quiet_alarms_whole_run": [a for a in d["alarms"] if a["watcher"] in QUIET_WATCHERS],
        "spacing_error_m": spacing,
        "thresholds_m": thresholds,
        "recoveries": d["recoveries"],
        "links_at_end": d["links_at_end"],
        "closest_approach": summary["closest_approach"],
    }


# ------------------------------------------------------------------ figures
def _has_rules(p: Pipeline) -> bool:
    return any(stage.name == "rules" for stage in p.stages)


def _report_figures(p: Pipeline) -> tuple[tuple[str, str, str, str, str], ...]:
    """The figures the report shows: the paper's, and the rules' when that stage runs."""
    return FIGURES + (RULES_FIGURES if _has_rules(p) else ())


def _figures_inputs(p: Pipeline) -> dict[str, Any]:
    return {"figures": [list(f) for f in _report_figures(p)]}


def _figures_build(p: Pipeline, folder: Path) -> dict[str, Any]:
    index = []
    with staged(folder) as tmp:
        for fid, stage, stem, title, caption in _report_figures(p):
            src = p.folder(stage) / stem
            entry: dict[str, Any] = {"id": fid, "title": title, "caption": caption}
            for ext in ("png", "svg"):
                f = src.with_suffix(f".{ext}")
                if f.is_file():
                    shutil.copyfile(f, tmp / f"{fid}.{ext}")
                    entry[ext] = f"{fid}.{ext}"
            if "png" not in entry:
                raise CommandFailed(
                    f"stage figures: {stage}/{stem}.png is missing (the {stage} stage did not "
                    "draw it); run again with --force"
                )
            index.append(entry)
        (tmp / "index.json").write_text(json.dumps(index, indent=1) + "\n", encoding="utf-8")
    return {"figures": [e["id"] for e in index]}


# ------------------------------------------------------------------ table
def _table_inputs(p: Pipeline) -> dict[str, Any]:
    from formation_dfd.report.table import MATCH_TOLERANCE, PAPER_VALUES

    return {"paper": PAPER_VALUES, "match_tolerance": MATCH_TOLERANCE}


def _table_build(p: Pipeline, folder: Path) -> dict[str, Any]:
    from formation_dfd.report.table import build_table, table_markdown
    from formation_dfd.scenarios import load_scenario

    rows = build_table(
        spacing_m=load_scenario(EXPERIMENT_SCENARIO).guidance.spacing,
        design=_json(p.folder("design") / "design.json"),
        identification=_json(p.folder("identification") / "identification.json"),
        checks=_json(p.folder("experiment") / "checks.json"),
        first_order=_json(p.folder("first-order") / "first_order.json"),
        rules=_json(p.folder("rules") / "rules.json") if _has_rules(p) else None,
    )
    with staged(folder) as tmp:
        (tmp / "table.json").write_text(
            json.dumps(rows, indent=1, ensure_ascii=False, allow_nan=False) + "\n",
            encoding="utf-8",
        )
        (tmp / "table.md").write_text(table_markdown(rows), encoding="utf-8")
    verdicts: dict[str, int] = {}
    for r in rows:
        verdicts[r["verdict"]] = verdicts.get(r["verdict"], 0) + 1
    return {"rows": len(rows), "verdicts": verdicts}


# ------------------------------------------------------------------ report
REPORT_NAME = "report.html"


def _report_inputs(p: Pipeline) -> dict[str, Any]:
    from formation_dfd.report.decisions import decision_sources

    return {"docs": decision_sources()}


def _report_build(p: Pipeline, folder: Path) -> dict[str, Any]:
    from formation_dfd.report.document import write_report

    with staged(folder) as tmp:
        write_report(p, tmp / REPORT_NAME)
    text = (folder / REPORT_NAME).read_text("utf-8")
    # DIR/report.html is the file a person opens; the stage folder keeps its stamp
    write_atomically(p.out / REPORT_NAME, text)
    return {"bytes": len(text.encode())}


# ------------------------------------------------------------------ rules
def _rules_settings():
    from formation_dfd.campaigns.rule_comparison import RuleComparisonSettings

    return RuleComparisonSettings(scenario=EXPERIMENT_SCENARIO)


def _rules_inputs(p: Pipeline) -> dict[str, Any]:
    from formation_dfd.scenarios import load_scenario

    return {
        "settings": _rules_settings().to_dict(),
        "scenario": load_scenario(EXPERIMENT_SCENARIO).model_dump(mode="json"),
    }


def _rules_build(p: Pipeline, folder: Path) -> dict[str, Any]:
    from formation_dfd.workflows.rules import compare_rules

    # Its runs' count on stderr whether verbose or not: the stage takes minutes.
    doc = compare_rules(_rules_settings(), folder, progress=True)
    return {
        "fastest": doc["fastest"]["rule"],
        "median_s": {
            rule: d["delay"].get("hardover", {}).get("median_s") for rule, d in doc["rules"].items()
        },
    }


# ------------------------------------------------------------------ the chain
def paper_stages(rules: bool = False) -> tuple[Stage, ...]:
    """The stages of ``formation-dfd paper``, in order; with ``rules``, the evaluation rules
    compared on the same runs too (``formation-dfd rules paper``, 620 runs, about 5 min on two
    cores), whose ROC and delays the figures, the table and the report then show."""
    upstream: tuple[str, ...] = ("identification", "design", "first-order", "experiment")
    extra: tuple[Stage, ...] = ()
    if rules:
        upstream = (*upstream, "rules")
        extra = (
            Stage(
                "rules",
                "evaluation rules on the same runs: rms window, CUSUM, GLR (ROC, delays)",
                (),
                _rules_inputs,
                _rules_build,
            ),
        )
    return (
        Stage(
            "identification",
            "identify (ω, ξ) per vehicle (Eq. (1)), 6 cases",
            (),
            _identification_inputs,
            _identification_build,
        ),
        Stage(
            "design",
            "design and certify the robust observers (Prop. 1, Eq. (22))",
            (),
            _design_inputs,
            _design_build,
        ),
        Stage(
            "first-order",
            "first-order example (Sec. III.A, Fig. 3)",
            (),
            _first_order_inputs,
            _first_order_build,
        ),
        Stage(
            "experiment",
            "paper experiment: faults on 2 and 6 at 150 s, detection, recovery (Sec. IV)",
            ("design",),
            _experiment_inputs,
            _experiment_build,
        ),
        *extra,
        Stage(
            "figures",
            "figures (PNG and SVG)",
            upstream,
            _figures_inputs,
            _figures_build,
            layout=True,
        ),
        Stage(
            "table",
            "side-by-side table (ours against the paper's)",
            upstream,
            _table_inputs,
            _table_build,
            layout=True,
        ),
        Stage(
            "report",
            "report.html (self-contained)",
            (*upstream, "figures", "table"),
            _report_inputs,
            _report_build,
            layout=True,
        ),
    )


# ------------------------------------------------------------------ small pieces
def _json(path: Path) -> Any:
    return json.loads(Path(path).read_text("utf-8"))


def _detail(p: Pipeline):
    """The sub-steps' progress lines, indented, when the pipeline is verbose."""
    if p.progress is None or not p.settings.get("verbose"):
        return None

    def say(line: str) -> None:
        p.progress(f"    {line}")

    return say
