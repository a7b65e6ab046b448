"""``formation-dfd paper``: the paper reproduced end to end, in one folder and one report.

The subcommand only parses; :func:`formation_dfd.report.paper.reproduce_paper` does the work
and is what tests call::

    DIR/identification/   formation-dfd identify on the paper scenario
    DIR/design/           formation-dfd design (the detectors' observers, Prop. 1)
    DIR/first-order/      formation-dfd first-order (Fig. 3)
    DIR/experiment/       the paper run with that design: run/, figures/, checks.json
    DIR/figures/          the report's figures, PNG and SVG, with index.json
    DIR/table/            table.md and table.json: ours beside the paper's
    DIR/report/           report.html and its stamp
    DIR/report.html       the file to open (a copy of report/report.html)

Each stage folder has a ``stamp.json``; a second run reuses every stage whose inputs,
upstream stages and software are unchanged (seconds), ``--force`` redoes all.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from formation_dfd.errors import CommandFailed

PROG = "formation-dfd paper"

EPILOG = """\
examples:
  formation-dfd paper --out results/paper          # about a minute the first time
  formation-dfd paper --out results/paper          # again: every stage reused, seconds
  formation-dfd paper --out results/paper --force  # redo every stage

Then open results/paper/report.html in a browser (it needs no network).

exit status: 0 every stage done (or reused); 1 a stage failed or DIR could not be written (the
stages done before it are kept: the same command resumes); 2 bad option, or DIR holds files
this command did not write (one line, nothing written); 130 interrupted (each stage is whole
or as it was)"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Define the options of ``formation-dfd paper``."""
    parser.add_argument(
        "--out",
        type=Path,
        required=True,
        metavar="DIR",
        help="the report's folder (e.g. results/paper); an earlier one is reused",
    )
    parser.add_argument(
        "--force", action="store_true", help="redo every stage even if its folder is valid"
    )
    parser.add_argument(
        "--verbose", action="store_true", help="also print the stages' own progress lines"
    )
    parser.add_argument(
        "--rules",
        action="store_true",
        help="also compare the evaluation rules on the same runs (rms window, CUSUM, GLR: "
        "ROC and delays in the report; 620 runs, about 5 min on two cores)",
    )
    parser.epilog = EPILOG
    parser.set_defaults(handler=run_from_args)


def run_from_args(args: argparse.Namespace) -> int:
    """Handler: 0 on success; bad input (2) and failed stages (1) raise."""
    from formation_dfd.report.paper import reproduce_paper
    from formation_dfd.results.folder import OutputFolderError

    start = time.perf_counter()

    def progress(line: str) -> None:
        print(f"{PROG}: {line} ({time.perf_counter() - start:.1f} s)", file=sys.stderr, flush=True)

    try:
        outcomes = reproduce_paper(
            args.out, force=args.force, progress=progress, verbose=args.verbose, rules=args.rules
        )
    except OutputFolderError as exc:
        raise OutputFolderError(f"--out: {exc}") from None
    except OSError as exc:
        raise CommandFailed(f"could not write {args.out}: {exc.strerror or exc}") from None
    total = time.perf_counter() - start
    width = max(len(n) for n in outcomes)
    print(f"{'stage':<{width}}  status   this run   when built")
    for name, o in outcomes.items():
        print(f"{name:<{width}}  {o.status:<7}  {o.seconds:7.1f} s  {o.built_in_s:7.1f} s")
    report = Path(args.out) / "report.html"
    size = report.stat().st_size / 1e6
    print(f"total {total:.1f} s; open {report} ({size:.1f} MB, self-contained)")
    return 0
