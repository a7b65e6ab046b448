"""``formation-dfd analyze DIR``: what a campaign measured, from its database alone.

The subcommand only parses; :func:`formation_dfd.workflows.analyze.analyze_campaign` does the
work and writes ``DIR/analysis/`` whole or not at all::

    DIR/analysis/summary.md             Markdown tables: runs, false alarms, detection, ROC
    DIR/analysis/analysis.json          the same numbers (format "formation-dfd campaign
                                        analysis 1")
    DIR/analysis/peak_ratios.png        fault-free peak / J_th per watcher class
    DIR/analysis/delays.png             detection delays per fault kind
    DIR/analysis/roc.png                ROC per fault kind over the threshold scale
    DIR/analysis/detection_vs_size.png  detection probability against fault size

A folder of ``formation-dfd rules`` is analysed from its stored runs
(:func:`formation_dfd.workflows.rules.analyze_rules`): each rule's thresholds, false alarms,
delays and ROC into ``DIR/analysis/`` (``rules.json``, ``summary.md``, ``rules_roc.png``,
``rules_delays.png``), at its own rate and horizon unless given.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

__all__ = ["add_arguments", "run_from_args"]

PROG = "formation-dfd analyze"

EPILOG = """\
examples:
  formation-dfd analyze results/paper-mc
  formation-dfd analyze results/roc --target-rate 0.001 --horizon 10
  formation-dfd analyze results/rules --target-rate 0.01   (a folder of 'formation-dfd rules')

Reads DIR/campaign.sqlite (made by 'formation-dfd campaign SPEC --out DIR'; a campaign still
running may be analysed, its finished runs only) and re-runs nothing. Every rate has an exact
Clopper-Pearson 95 % interval. The ROC uses the runs flown with recovery off. A folder of
'formation-dfd rules' is read from its rules_runs.sqlite: each rule's thresholds, false
alarms, delays and ROC, recomputed (default: the folder's own rate and horizon).

exit status: 0 analysed and written; 1 DIR/analysis could not be written (an earlier one is
left as it was); 2 bad DIR or option (one line naming it, nothing written); 130 interrupted"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``formation-dfd analyze`` and set its handler."""
    parser.epilog = EPILOG
    parser.add_argument(
        "dir", type=Path, metavar="DIR", help="a campaign folder, or a folder of 'rules'"
    )
    parser.add_argument(
        "--target-rate",
        type=float,
        default=None,
        metavar="P",
        help="false-alarm probability per run the chosen threshold scale meets (default: "
        "0.01; a rules folder's own)",
    )
    parser.add_argument(
        "--horizon",
        type=float,
        default=None,
        metavar="S",
        help="ROC: a fault counts as detected within S seconds of its onset (default: 5; a "
        "rules folder's own)",
    )
    parser.set_defaults(handler=run_from_args)


def run_from_args(args: argparse.Namespace) -> int:
    """Handler: 0 on success; raises the package's errors, which ``main`` prints as one line."""
    from formation_dfd.campaigns.analysis import ANALYSIS_DIR, SUMMARY_NAME
    from formation_dfd.errors import CommandFailed
    from formation_dfd.workflows.analyze import analyze_campaign

    try:
        doc = analyze_campaign(args.dir, target_rate=args.target_rate, horizon_s=args.horizon)
    except OSError as exc:  # a disk full or a read-only folder (OutputFolderError says why)
        raise CommandFailed(f"could not write {args.dir / ANALYSIS_DIR}: {exc}") from None
    print(rules_headline(doc) if "rules" in doc else headline(doc))
    print(f"wrote {args.dir / ANALYSIS_DIR / SUMMARY_NAME}", file=sys.stderr)
    return 0


def rules_headline(doc: dict) -> str:
    """A line per rule of a rules folder's analysis: its validation false alarms and its delay
    per fault kind (median / p90 / worst) at its thresholds, then the fastest."""
    a = doc["analysis"]
    lines = [
        f"{a['runs_read']} stored runs; thresholds at {a['target_rate']:g} false alarms per run, "
        f"found within {a['horizon_s']:g} s"
    ]
    for rule, d in doc["rules"].items():
        fa = d["false_alarm"]
        parts = [f"  {rule}: false alarms {fa['k']}/{fa['n']}"]
        for kind, x in d["delay"].items():
            if x["median_s"] is None:
                parts.append(f"{kind} {x['found']}/{x['runs']}")
            else:
                parts.append(
                    f"{kind} {x['found']}/{x['runs']} in {x['median_s']:.2f} / {x['p90_s']:.2f} "
                    f"/ {x['worst_s']:.2f} s"
                )
        lines.append(", ".join(parts))
    lines.append(f"  fastest: {doc['fastest']['rule']} ({doc['fastest']['by']})")
    return "\n".join(lines)


def headline(doc: dict) -> str:
    """A few lines for the terminal: runs, the per-run false-alarm rate, the detection of each
    fault flown with others (simultaneous: the paper's 2 and 6), the chosen scale."""
    from formation_dfd.campaigns.analysis import POPULATIONS, _num, _pct

    labels = {c["id"]: c["label"] for c in doc["conditions"]}
    runs = doc["runs"]
    lines = [
        f"{runs['total']} runs, {runs['analysed']} analysed"
        + "".join(f", {n} {s}" for s, n in runs["by_status"].items() if s != "complete")
    ]
    for f in doc["false_alarms"]:
        lines.append(
            f"  {labels[f['condition']]}, {POPULATIONS[f['population']]}: "
            f"false alarm per run {_pct(f['per_run'])}"
        )
    for d in doc["detection"]:
        if d["vehicle"] is not None and d.get("together"):
            with_ = ", ".join(str(v) for v in d["together"])
            lines.append(
                f"  {labels[d['condition']]}: {d['kind']} on {d['vehicle']} (with {with_}, "
                f"simultaneous): detected {_pct(d['detected'])}, delay median "
                f"{_num(d['delay_s']['median'])} s, worst {_num(d['delay_s']['worst'])} s"
            )
    for roc in doc["roc"]:
        ch = roc["chosen"]
        scale = "none on the grid" if ch["scale"] is None else f"s = {ch['scale']:g}"
        lines.append(
            f"  {labels[roc['condition']]}: threshold for {100 * ch['target_rate']:g} % "
            f"false alarms: {scale}"
        )
    return "\n".join(lines)
