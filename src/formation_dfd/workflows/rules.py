"""The evaluation rules compared as a job: runs flown, rules evaluated, folder written.

:func:`compare_rules` is what ``formation-dfd rules`` calls;
:mod:`formation_dfd.campaigns.rule_comparison` flies the runs and computes the figures, and
:mod:`formation_dfd.plots.rules` draws them. The folder, written whole or not at all::

    DIR/rules.json        format "formation-dfd rules 1": settings, σ per class, per rule the
                          thresholds, false alarms, delays per fault kind and the ROC
    DIR/rules_runs.sqlite every run's parameters and per-rule peaks and curves
                          (:mod:`formation_dfd.campaigns.rule_store`)
    DIR/summary.md        the same as tables
    DIR/rules_roc.png     median delay against false alarms per run, per fault kind
    DIR/rules_delays.png  every fault's delay at each rule's calibrated thresholds

:func:`analyze_rules` (what ``formation-dfd analyze DIR`` does with such a folder) reads the
stored runs back and recomputes the document at another target rate or horizon, into
``DIR/analysis/``, flying nothing.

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
from formation_dfd.campaigns.rule_store import (
    STORE_NAME,
    PartialRuns,
    partial_path,
    read_rule_runs,
    write_rule_runs,
)
from formation_dfd.campaigns.worker import json_ready
from formation_dfd.results.folder import check_replaceable, staged_folder

__all__ = ["FORMAT", "analyze_rules", "compare_rules", "is_rules_folder", "rules_markdown"]

FORMAT = "formation-dfd rules 1"
JSON_NAME = "rules.json"
SUMMARY_NAME = "summary.md"
WRITTEN_BY = "formation-dfd rules"
WRITTEN_BY_ANALYSIS = "formation-dfd analyze"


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
        The folder to write (``rules.json``, ``summary.md``, ``rules_runs.sqlite``, two
        figures), whole or not at all. Each run is kept as it comes back beside it
        (``.DIR.rules-partial.sqlite``), so that the same call, stopped, resumes there; the
        file is removed once the folder is whole.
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

    partial = None
    if out is not None:
        partial_path(out).parent.mkdir(parents=True, exist_ok=True)
        partial = PartialRuns(partial_path(out), settings.to_dict())
        kept = len(partial.rows()) if partial.sigma() is not None else 0
        if kept and progress:
            print(f"resuming: {kept} runs recorded by an earlier start", file=sys.stderr)
    try:
        runs, rows, sigma = run_all(settings, workers, report, partial)
        doc = {"format": FORMAT, **compare_rule_runs(settings, runs, rows, sigma)}
        if out is not None:
            with staged_folder(out, SUMMARY_NAME, WRITTEN_BY) as tmp:
                write_rule_runs(tmp / STORE_NAME, settings.to_dict(), runs, rows, sigma)
                _write_document(doc, tmp, figures=True)
    except BaseException:
        if partial is not None:
            partial.close()  # kept: the same command resumes from it
        raise
    if partial is not None:
        partial.remove()
    return doc


def _write_document(doc: Mapping[str, Any], folder: Path, figures: bool) -> None:
    """``rules.json``, ``summary.md`` and (``figures``) the two figures of ``doc`` in ``folder``."""
    (folder / JSON_NAME).write_text(
        json.dumps(json_ready(doc), indent=1, allow_nan=False) + "\n", encoding="utf-8"
    )
    (folder / SUMMARY_NAME).write_text(rules_markdown(doc), encoding="utf-8")
    if figures:
        from formation_dfd.plots.rules import plot_rule_delays, plot_rule_roc

        plot_rule_roc(doc, folder / "rules_roc.png")
        plot_rule_delays(doc, folder / "rules_delays.png")


def is_rules_folder(folder: str | Path) -> bool:
    """Whether ``folder`` was written by ``formation-dfd rules`` (it holds ``rules.json``).

    Examples
    --------
    >>> is_rules_folder("no-such-folder")
    False
    """
    return (Path(folder) / JSON_NAME).is_file()


def analyze_rules(
    folder: str | Path,
    target_rate: float | None = None,
    horizon_s: float | None = None,
    write: bool = True,
    figures: bool = True,
) -> dict[str, Any]:
    """The comparison of a ``formation-dfd rules`` folder recomputed from its stored runs.

    Each rule's thresholds (the run-level Gumbel fit on the calibration runs' peaks), false
    alarms on the validation runs, delays per fault kind and ROC, at ``target_rate`` per run
    and a fault counted as found within ``horizon_s`` of its onset. With both left out the
    folder's own settings give back its ``rules.json`` exactly. Nothing is flown.

    Parameters
    ----------
    folder : path
        A folder of ``formation-dfd rules SCENARIO --out DIR`` (holding ``rules_runs.sqlite``).
    target_rate : float, optional
        False-alarm probability per run, 0 < P < 1 (default: the folder's).
    horizon_s : float, optional
        s, at most the horizon the runs were flown with (their curves stop there; default
        that horizon).
    write : bool
        Write ``folder/analysis/`` (``rules.json``, ``summary.md``, the figures), whole or not
        at all; else only return.
    figures : bool
        Draw ``rules_roc.png`` and ``rules_delays.png`` there.

    Returns
    -------
    dict
        The comparison's document (the shape of ``rules.json``), with ``analysis``: the rate
        and horizon it was computed at and the folder's own.

    Raises
    ------
    formation_dfd.campaigns.rule_store.RuleStoreError
        The folder holds no stored runs this version reads.
    formation_dfd.campaigns.analysis.CampaignError
        ``target_rate`` or ``horizon_s`` out of range (a ``ValueError``).

    Examples
    --------
    >>> import formation_dfd as fd
    >>> doc = fd.analyze_rules("results/rules", target_rate=1e-2)  # doctest: +SKIP
    >>> fd.analyze_rules("no-such-folder")
    Traceback (most recent call last):
    ...
    formation_dfd.campaigns.rule_store.RuleStoreError: no-such-folder/rules_runs.sqlite: ...
    """
    from formation_dfd.campaigns.analysis import ANALYSIS_DIR, CampaignError, check_options

    stored, runs, rows, sigma = read_rule_runs(Path(folder) / STORE_NAME)
    flown_horizon = float(stored["horizon_s"])
    rate = float(stored["rate"]) if target_rate is None else target_rate
    horizon = flown_horizon if horizon_s is None else horizon_s
    check_options(rate, horizon)
    if horizon > flown_horizon:
        raise CampaignError(
            f"--horizon: at most {flown_horizon:g} s, as the runs of {folder} keep each "
            f"statistic for {flown_horizon:g} s after the onset (got {horizon!r}); fly them "
            "again with a longer 'formation-dfd rules --horizon'"
        )
    fields = {
        k: tuple(v) if isinstance(v, list) else v
        for k, v in stored.items()
        if k in RuleComparisonSettings.__dataclass_fields__
    }
    settings = RuleComparisonSettings(**{**fields, "rate": rate, "horizon_s": horizon})
    doc = {"format": FORMAT, **compare_rule_runs(settings, runs, rows, sigma)}
    doc["analysis"] = {
        "target_rate": rate,
        "horizon_s": horizon,
        "flown_with": {"rate": float(stored["rate"]), "horizon_s": flown_horizon},
        "runs_read": len(runs),
    }
    if write:
        out = Path(folder) / ANALYSIS_DIR
        check_replaceable(out, SUMMARY_NAME, WRITTEN_BY_ANALYSIS)
        with staged_folder(out, SUMMARY_NAME, WRITTEN_BY_ANALYSIS) as tmp:
            _write_document(doc, tmp, figures=figures)
    return doc


def _s(x: float | None) -> str:
    return "–" if x is None else f"{x:.2f}"


def _median_interval(x: Mapping[str, Any]) -> str:
    """ " [low, high]": the median's 95 % interval, where the runs give one (and the document
    has it: a rules.json of an earlier version does not)."""
    low, high = x.get("median_low_s"), x.get("median_high_s")
    return "" if low is None or high is None else f" [{low:.2f}, {high:.2f}]"


def _rate(fa: Mapping[str, Any]) -> str:
    lo, hi = fa["interval"]
    # Three significant digits, as the campaign analysis's: 100, not 1e+02.
    return f"{fa['k']} of {fa['n']} [{100 * lo:.3g}, {100 * hi:.3g}] %"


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
        f"its threshold within {st['horizon_s']:g} s. "
        "Delays: median [its 95 % interval] / p90 / worst.",
        "",
    ]
    if "analysis" in doc:
        a = doc["analysis"]
        out += [
            f"Recomputed by `formation-dfd analyze` from the {a['runs_read']} stored runs at "
            f"{a['target_rate']:g} false alarms per run and a horizon of {a['horizon_s']:g} s "
            f"(flown with {a['flown_with']['rate']:g} and {a['flown_with']['horizon_s']:g} s); "
            "nothing was flown again.",
            "",
        ]
    out += [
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
                else f"{x['found']}/{x['runs']}: {_s(x['median_s'])}{_median_interval(x)} / "
                f"{_s(x['p90_s'])} / {_s(x['worst_s'])} s"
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
