"""The evaluation rules compared as a job: runs flown, rules evaluated, folder written.

:func:`compare_rules` is what ``formation-dfd rules`` calls;
:mod:`formation_dfd.campaigns.rule_comparison` flies the runs and computes the figures, and
:mod:`formation_dfd.plots.rules` draws them. The folder, written whole or not at all::

    DIR/rules.json        format "formation-dfd rules 1": settings, σ per class, per rule the
                          thresholds, false alarms, delays per fault kind and the ROC
    DIR/summary.md        the same as tables
    DIR/rules_roc.png     median delay against false alarms per run, per fault kind
    DIR/rules_delays.png  every fault's delay at each rule's calibrated thresholds

>>> from formation_dfd.workflows.rules import FORMAT
>>> FORMAT
'formation-dfd rules 1'
"""

from __future__ import annotations

import json
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from formation_dfd.campaigns.rule_comparison import (
    RuleComparisonSettings,
    compare_rule_runs,
    run_all,
)
from formation_dfd.campaigns.worker import json_ready
from formation_dfd.results.folder import check_replaceable, staged_folder

__all__ = ["FORMAT", "compare_rules", "rules_markdown"]

FORMAT = "formation-dfd rules 1"
JSON_NAME = "rules.json"
SUMMARY_NAME = "summary.md"
WRITTEN_BY = "formation-dfd rules"


def compare_rules(
    settings: RuleComparisonSettings,
    out: str | Path | None = None,
    workers: int = 2,
    progress: bool = True,
) -> dict[str, Any]:
    """Fly the comparison of ``settings`` and write ``out`` (if given).

    Parameters
    ----------
    settings : RuleComparisonSettings
        Scenario, numbers of runs, fault kinds, target rate per run, the rules' settings.
    out : path, optional
        The folder to write (``rules.json``, ``summary.md``, two figures), whole or not at all.
    workers : int
        Processes that fly the runs.
    progress : bool
        Print the runs' progress on stderr.

    Returns
    -------
    dict
        The comparison's document (what ``rules.json`` holds).

    Raises
    ------
    formation_dfd.scenarios.schema.ScenarioError
        The scenario cannot be loaded.
    formation_dfd.results.folder.OutputFolderError
        ``out`` cannot be written (an earlier one is left as it was).

    Examples
    --------
    >>> import formation_dfd as fd
    >>> doc = fd.compare_rules(fd.RuleComparisonSettings(), "results/rules")  # doctest: +SKIP
    >>> fd.compare_rules(fd.RuleComparisonSettings(scenario="no-such"), progress=False)
    Traceback (most recent call last):
    ...
    formation_dfd.errors.ScenarioError: ...
    """
    from formation_dfd.scenarios.schema import load_scenario

    load_scenario(settings.scenario)  # a bad scenario fails before any run
    if workers < 1:
        raise ValueError(f"workers must be >= 1 (got {workers})")
    if out is not None:
        check_replaceable(out, SUMMARY_NAME, WRITTEN_BY)

    def report(stage: str, done: int, total: int) -> None:
        if progress and (done == total or done % 25 == 0):
            what = "σ runs" if stage == "sigma" else "runs"
            print(f"\r{what}: {done}/{total}", end="\n" if done == total else "", file=sys.stderr)

    runs, rows, sigma = run_all(settings, workers, report)
    doc = {"format": FORMAT, **compare_rule_runs(settings, runs, rows, sigma)}
    if out is not None:
        with staged_folder(out, SUMMARY_NAME, WRITTEN_BY) as tmp:
            (tmp / JSON_NAME).write_text(
                json.dumps(json_ready(doc), indent=1, allow_nan=False) + "\n", encoding="utf-8"
            )
            (tmp / SUMMARY_NAME).write_text(rules_markdown(doc), encoding="utf-8")
            from formation_dfd.plots.rules import plot_rule_delays, plot_rule_roc

            plot_rule_roc(doc, tmp / "rules_roc.png")
            plot_rule_delays(doc, tmp / "rules_delays.png")
    return doc


def _s(x: float | None) -> str:
    return "–" if x is None else f"{x:.2f}"


def _rate(fa: Mapping[str, Any]) -> str:
    lo, hi = fa["interval"]
    return f"{fa['k']} of {fa['n']} [{100 * lo:.2g}, {100 * hi:.2g}] %"


def rules_markdown(doc: Mapping[str, Any]) -> str:
    """The comparison as Markdown tables: each rule at its calibrated thresholds, then its ROC."""
    st = doc["settings"]
    runs = doc["runs"]
    out = [
        f"# Evaluation rules on `{st['scenario']}`",
        "",
        f"The same residues for every rule: {runs['calibration']} fault-free calibration runs "
        f"(seeds from 1,000,000), {runs['validation']} fault-free validation runs (seeds from "
        f"0), {runs['faulty']} faulty runs (one fault on a watched vehicle, random motor, onset "
        f"in {st['fault_window_s'][0]:g}-{st['fault_window_s'][1]:g} s), all without recovery. "
        f"Thresholds per pair at {st['rate']:g} false alarms per run (run-level Gumbel fit on "
        "the calibration runs); counted from "
        f"{st['armed_s']:g} s; a fault is found when a watcher of the faulty vehicle reaches "
        f"its threshold within {st['horizon_s']:g} s. Delays: median / p90 / worst.",
        "",
        "σ (fault-free rms of one axis of the residue): "
        + ", ".join(f"{k} {1000 * v:.1f} mm" for k, v in doc["sigma_m"].items())
        + f"; GLR horizon {st['glr_horizon_s']:g} s, CUSUM allowance {st['cusum_allowance']:g}.",
        "",
    ]
    kinds = list(st["kinds"])
    header = ["rule", "factor c", "validation false alarms"] + [k.replace("_", " ") for k in kinds]
    out += ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for rule, d in doc["rules"].items():
        cells = [rule, f"{d['factor']:.3g}", _rate(d["false_alarm"])]
        for k in kinds:
            x = d["delay"].get(k)
            cells.append(
                "–"
                if not x
                else f"{x['found']}/{x['runs']}: {_s(x['median_s'])} / {_s(x['p90_s'])} / "
                f"{_s(x['worst_s'])} s"
                + (
                    f" (size {x['size_median_m_s2']:.2g} m/s²)"
                    if x.get("size_median_m_s2") is not None
                    else ""
                )
            )
        out.append("| " + " | ".join(cells) + " |")
    fastest = doc["fastest"]
    out += ["", f"Fastest: **{fastest['rule']}** ({fastest['by']}).", ""]
    for rule, d in doc["rules"].items():
        if d["warnings"]:
            out += [f"Warnings ({rule}): " + "; ".join(d["warnings"]), ""]
    out += ["## ROC over the threshold factor", ""]
    for rule, d in doc["rules"].items():
        out += [f"### {rule}", ""]
        head = ["factor / c", "false alarms"] + [k.replace("_", " ") for k in kinds]
        out += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for p in d["roc"]:
            cells = [f"{p['relative']:g}", _rate(p["false_alarm"])]
            for k in kinds:
                x = p["delay"].get(k)
                cells.append("–" if not x else f"{x['found']}/{x['runs']}, {_s(x['median_s'])} s")
            out.append("| " + " | ".join(cells) + " |")
        out.append("")
    if doc["failed_runs"]:
        out += [f"Runs that did not complete (seeds): {doc['failed_runs']}", ""]
    return "\n".join(out)
