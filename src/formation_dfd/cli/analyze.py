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

Reads DIR/campaign.sqlite (made by 'formation-dfd campaign SPEC --out DIR'; a campaign still
running may be analysed, its finished runs only) and re-runs nothing. Every rate has an exact
Clopper-Pearson 95 % interval. The ROC uses the runs flown with recovery off.

exit status: 0 analysed and written; 1 DIR/analysis could not be written (an earlier one is
left as it was); 2 bad DIR or option (one line naming it, nothing written); 130 interrupted"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``formation-dfd analyze`` and set its handler."""
    parser.epilog = EPILOG
    parser.add_argument("dir", type=Path, metavar="DIR", help="a campaign folder")
    parser.add_argument(
        "--target-rate",
        type=float,
        default=0.01,
        metavar="P",
        help="false-alarm probability per run the chosen threshold scale meets (default: 0.01)",
    )
    parser.add_argument(
        "--horizon",
        type=float,
        default=5.0,
        metavar="S",
        help="ROC: a fault counts as detected within S seconds of its onset (default: 5)",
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
    print(headline(doc))
    print(f"wrote {args.dir / ANALYSIS_DIR / SUMMARY_NAME}", file=sys.stderr)
    return 0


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
