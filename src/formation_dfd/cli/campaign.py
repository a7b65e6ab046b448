"""``formation-dfd campaign``: run (or resume) a Monte Carlo campaign on Dask.

The subcommand only parses; :func:`formation_dfd.campaigns.runner.run_campaign` does the work.
DIR holds ``campaign.sqlite`` (every finished run and each of its faults, recorded at once) and
``runs.parquet`` and ``run_faults.parquet`` (written at the end); the same command started again
resumes.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from formation_dfd.errors import CommandFailed

__all__ = ["add_arguments", "run_from_args"]

PROG = "formation-dfd campaign"

EPILOG = """\
examples:
  formation-dfd campaign smoke --out results/smoke
  formation-dfd campaign paper-mc --seeds 20 --out results/paper-mc-20
  formation-dfd campaign my_campaign.toml --out results/mc --scheduler tcp://10.0.0.5:8786

SPEC is a campaign TOML file or a built-in name (paper-mc, smoke). Runs execute on a local Dask
cluster (--workers processes) or on the workers of a running scheduler (--scheduler; start one
with 'dask scheduler', then 'dask worker ADDRESS' on each machine). Every finished run is
recorded at once in DIR/campaign.sqlite: the same command started again skips them. A DIR of
another spec (or other --seeds) is refused.

exit status: 0 every run recorded (some may be recorded as failed); 1 runs were lost to workers
that kept dying (start again to retry them) or DIR could not be written; 2 bad spec or option
(one line naming it, nothing run); 130/143 interrupted (what was recorded stays)"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``formation-dfd campaign`` and set its handler."""
    parser.epilog = EPILOG
    parser.add_argument("spec", metavar="SPEC", help="a campaign TOML file or a built-in name")
    parser.add_argument(
        "--out", type=Path, default=None, metavar="DIR", help="the campaign's folder (required)"
    )
    parser.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="N",
        help="processes of the local cluster (default: one per core)",
    )
    parser.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="run on an existing Dask cluster (tcp://host:port) instead of a local one",
    )
    parser.add_argument(
        "--seeds", type=int, default=None, metavar="N", help="shrink every part to N seeds"
    )
    parser.add_argument(
        "--batch", type=int, default=None, metavar="K", help="runs per Dask task (default 8)"
    )
    parser.add_argument(
        "--no-analysis",
        action="store_true",
        help="do not run 'formation-dfd analyze DIR' at the end",
    )
    parser.set_defaults(handler=run_from_args)


class _Progress:
    """``done/total runs, failed, rate, ETA`` on stderr: in place on a terminal, else a line
    every 5 s and at the end."""

    def __init__(self) -> None:
        self.tty = sys.stderr.isatty()
        self.last = -math.inf
        self.base: tuple[int, float] | None = None  # (done, elapsed) of the first batch

    def __call__(self, done: int, failed: int, total: int, elapsed: float) -> None:
        if self.base is None and elapsed > 0:
            self.base = (done, elapsed)  # the rate from the first batch on: start-up excluded
        rate = None
        if self.base is not None and elapsed > self.base[1] and done > self.base[0]:
            rate = (done - self.base[0]) / (elapsed - self.base[1]) * 60.0
        if done == total:
            tail = f"done in {elapsed:.1f} s"
        elif rate:
            tail = f"ETA {(total - done) / rate * 60.0:.0f} s"
        else:
            tail = "ETA -"
        line = (
            f"{PROG}: {done}/{total} runs, {failed} failed, "
            + (f"{rate:.0f} runs/min" if rate else "- runs/min")
            + f", {tail}"
        )
        if self.tty:
            print(f"\r{line}\x1b[K", end="\n" if done == total else "", file=sys.stderr, flush=True)
        elif done == total or elapsed - self.last >= 5.0:
            print(line, file=sys.stderr, flush=True)
            self.last = elapsed


def run_from_args(args: argparse.Namespace) -> int:
    """Handler: 0 on success; raises the package's errors, which ``main`` prints as one line."""
    from formation_dfd.campaigns.runner import run_campaign
    from formation_dfd.campaigns.spec import (
        canonical_json,
        load_campaign,
        runs,
        shrink,
        spec_document,
    )
    from formation_dfd.campaigns.store import CampaignStore
    from formation_dfd.errors import FormationDFDError
    from formation_dfd.interrupts import Interrupted

    if args.out is None:
        raise FormationDFDError("--out DIR is required: the folder that keeps the campaign")
    for key in ("workers", "batch", "seeds"):
        value = getattr(args, key)
        if value is not None and value < 1:
            raise FormationDFDError(f"--{key}: {value}; give at least 1")
    spec = load_campaign(args.spec)
    if args.seeds is not None:
        spec = shrink(spec, args.seeds)
    total = len(runs(spec))
    # The folder checked (another campaign's is refused) before anything is said or run.
    CampaignStore.create_or_open(args.out, canonical_json(spec_document(spec))).close()
    where = f"on the Dask scheduler {args.scheduler}" if args.scheduler else "on a local cluster"
    print(
        f"{PROG}: {spec.name!r}, {total} runs, into {args.out} {where}",
        file=sys.stderr,
        flush=True,
    )
    progress = _Progress()
    try:
        outcome = run_campaign(
            spec,
            args.out,
            workers=args.workers,
            scheduler=args.scheduler,
            batch=args.batch,
            progress=progress,
        )
    except Interrupted as exc:
        print(
            f"{PROG}: interrupted by {exc.signal_name}; stopped, every finished run is recorded "
            f"in {args.out / 'campaign.sqlite'} (the same command resumes)",
            file=sys.stderr,
        )
        return exc.exit_status
    print(
        f"{PROG}: {outcome.recorded} runs recorded in {outcome.wall_s:.1f} s "
        f"({outcome.skipped} recorded before, {outcome.failed} failed"
        + (f", on {outcome.workers} workers" if outcome.workers else "")
        + ")"
        + ("" if outcome.parquet is None else "; " + ", ".join(map(str, outcome.parquet))),
        file=sys.stderr,
    )
    if outcome.lost:
        raise CommandFailed(
            f"{outcome.lost} runs were lost to workers that kept dying; run the same command "
            "again to retry them"
        )
    if not args.no_analysis:
        _analyze(args.out)
    return 0


def _analyze(folder: Path) -> None:
    """``formation-dfd analyze DIR`` at the end of a campaign (issue 8, item 4)."""
    from formation_dfd.workflows.analyze import analyze_campaign

    analyze_campaign(folder)
    print(f"{PROG}: analysis written to {folder / 'analysis'}", file=sys.stderr)
