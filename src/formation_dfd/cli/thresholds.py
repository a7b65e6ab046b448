"""``formation-dfd thresholds``: calibrate the detectors' thresholds on fault-free runs.

The subcommand only parses; :func:`formation_dfd.workflows.thresholds.calibrate_thresholds`
does the work. Without ``--out`` it prints the table and writes nothing; with ``--out DIR``, a
folder written whole or not at all::

    DIR/thresholds.json   format "formation-dfd thresholds 1": per pair J_th, the peaks' max,
                          mean and std, D_min (Eq. (27)); a scenario names it in
                          detection.thresholds
    DIR/peaks.csv         every seed's peak per pair: seed, watcher, watched, peak_rms_m
    DIR/thresholds.png    the peaks against the calibrated, analytic and paper's J_th
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from formation_dfd.errors import FormationDFDError

if TYPE_CHECKING:
    pass

__all__ = ["add_arguments", "run_from_args"]

PROG = "formation-dfd thresholds"

EPILOG = """\
examples:
  formation-dfd thresholds paper --seeds 20 --out results/thresholds
  formation-dfd thresholds paper --seeds 3000 --rule quantile --false-alarm-rate 0.001
  formation-dfd thresholds my_scenario.toml --duration 120 --workers 1

Each seed is one fault-free run of the scenario (its faults and scheduled re-links dropped,
recovery off, alarms out of reach), every follower also watching its predecessors'
predecessors (the pairs a recovery creates). Seeds are FIRST + k (default 1000000 + k), apart
from the 0..999 that false-alarm checks fly. Then name the file in a scenario:
  [detection]
  thresholds = "results/thresholds/thresholds.json"

From flight logs (two to four fault-free flights of two minutes, say):
  formation-dfd thresholds --telemetry f1.csv f2.csv f3.csv --formation formation.toml \\
      --design results/design --false-alarm-rate 0.01 --out results/thresholds-logs
P is per flight (of the flights' mean length, or --flight-duration); each flight is cut into
blocks (--block, 15 s), taken as independent, and the Gumbel law is fitted to the blocks' peaks
and checked on the last third; it warns where the rate lies beyond what the blocks show.

exit status: 0 calibrated (and written); 1 DIR could not be written; 2 bad scenario or option
(one line naming it, nothing written); 3 a fault-free run's state stopped being finite; 130
interrupted"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``formation-dfd thresholds`` and set its handler."""
    parser.epilog = EPILOG
    parser.add_argument(
        "scenario",
        nargs="?",
        default=None,
        help=f"a scenario TOML file or a built-in name ({', '.join(_builtin_names())}); "
        "or none, with --telemetry",
    )
    parser.add_argument(
        "--telemetry",
        nargs="+",
        default=None,
        metavar="FILE",
        help="calibrate on fault-free flight logs instead (tables, traces.nc or run folders, "
        "or VEHICLE=PATH): the Gumbel rule on blocks of flight; needs --formation and "
        "--false-alarm-rate",
    )
    parser.add_argument(
        "--formation", default=None, metavar="F", help="the formation file of --telemetry"
    )
    parser.add_argument(
        "--design",
        default=None,
        metavar="D",
        help="with --telemetry: the observers' design folder (default: the formation file's, "
        "else the packaged one)",
    )
    parser.add_argument(
        "--block",
        type=float,
        default=None,
        metavar="S",
        help="with --telemetry: the blocks' length, s (default 15)",
    )
    parser.add_argument(
        "--flight-duration",
        type=float,
        default=None,
        metavar="S",
        help="with --telemetry: the flight length the rate is stated for, s (default: the "
        "flights' mean)",
    )
    parser.add_argument(
        "--mapping", default=None, metavar="M", help="read the logs through a mapping"
    )
    parser.add_argument(
        "--seeds", type=int, default=20, metavar="N", help="fault-free runs (default: 20)"
    )
    parser.add_argument(
        "--first-seed",
        type=int,
        default=None,
        metavar="S",
        help="seed of the first run; the others follow it (default: 1000000)",
    )
    parser.add_argument(
        "--rule",
        choices=("max-margin", "quantile", "run-gumbel"),
        default="max-margin",
        help="max-margin: the largest peak x (1 + margin) (default); quantile: the (1 - P) "
        "empirical quantile of each pair's per-run peaks (P per pair); run-gumbel: P per "
        "run, from a Gumbel fit of each run's largest peak relative to its pair's median, "
        "checked on the last third of the seeds",
    )
    parser.add_argument(
        "--margin",
        type=float,
        default=None,
        metavar="M",
        help="relative margin of max-margin (default: 0.2)",
    )
    parser.add_argument(
        "--false-alarm-rate",
        type=float,
        default=None,
        metavar="P",
        help="target false-alarm probability, 0 < P < 1: per pair for quantile (needs about "
        "3/P seeds), per run for run-gumbel (a few hundred seeds)",
    )
    parser.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="N",
        help="processes that run seeds (default: one per core; 1: this process only; "
        "a calibration of less than about 5 s of runs stays in this process)",
    )
    parser.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run the seeds on Dask, the campaigns' engine: 'local' for a local cluster of "
        "--workers processes, or a scheduler's address (see formation-dfd campaign)",
    )
    parser.add_argument("--duration", type=float, metavar="S", help="length of each run, s")
    parser.add_argument("--vehicles", type=int, metavar="N", help="number of vehicles")
    parser.add_argument("--trajectory", choices=("square", "circle"), help="leader's path")
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        metavar="DIR",
        help="write thresholds.json, peaks.csv and thresholds.png there (default: print only)",
    )
    parser.set_defaults(handler=run_from_args)


def _builtin_names() -> list[str]:
    """The built-in scenarios' names, read from their folder: ``--help`` imports no schema
    (pydantic, and through the detectors SciPy and python-control)."""
    import importlib.util

    spec = importlib.util.find_spec("formation_dfd.scenarios")
    assert spec is not None and spec.submodule_search_locations is not None
    folder = Path(next(iter(spec.submodule_search_locations))) / "builtin"
    return sorted(p.stem for p in folder.glob("*.toml"))


def _scenario(args: argparse.Namespace):
    """The scenario named on the command line, with its overrides (faults dropped)."""
    from formation_dfd.scenarios.schema import load_scenario

    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise FormationDFDError(f"--duration: {args.duration!r} must be a finite number of s > 0")
    scenario = load_scenario(args.scenario)
    changes: dict[str, Any] = {"faults": [], "relinks": []}
    if args.duration is not None:
        changes["duration"] = args.duration
    if args.vehicles is not None:
        changes["n_vehicles"] = args.vehicles
    if args.trajectory is not None:
        changes["trajectory"] = {"kind": args.trajectory}
    return scenario.override(source=args.scenario, **changes)


class _Progress:
    """``runs done / N, rate, ETA`` on stderr: redrawn in place on a terminal, else a line
    every 5 s and at the end."""

    def __init__(self) -> None:
        self.tty = sys.stderr.isatty()
        self.last = -math.inf
        self.first: float | None = None  # when the first run ended (it may have compiled)

    def __call__(self, done: int, total: int, elapsed: float) -> None:
        if self.first is None:
            self.first = elapsed
        # The rate from the runs after the first: the first loads (or compiles) the loop.
        rate = (done - 1) / (elapsed - self.first) if done > 1 and elapsed > self.first else None
        if done == total:
            tail = f"done in {elapsed:.1f} s"
        elif rate:
            tail = f"ETA {(total - done) / rate:.0f} s"
        else:
            tail = "ETA -"
        line = f"{PROG}: {done}/{total} runs, " + (
            f"{rate:.2f} runs/s, {tail}" if rate else f"- runs/s, {tail}"
        )
        if self.tty:
            print(f"\r{line}\x1b[K", end="\n" if done == total else "", file=sys.stderr, flush=True)
        elif done == total or elapsed - self.last >= 5.0:
            print(line, file=sys.stderr, flush=True)
            self.last = elapsed


def run_from_args(args: argparse.Namespace) -> int:
    """Handler: 0 on success; raises the package's errors, which ``main`` prints as one line."""
    if args.telemetry is not None or args.formation is not None:
        table = _from_telemetry(args)
    else:
        table = _from_scenario(args)
    print(table)
    if args.out is not None:
        print(f"wrote {args.out}", file=sys.stderr)
    return 0


def _from_scenario(args: argparse.Namespace) -> str:
    """``thresholds SCENARIO``: the scenario flown over the seeds; the table."""
    from formation_dfd.results.folder import OutputFolderError
    from formation_dfd.workflows.thresholds import calibrate_thresholds, format_table

    if args.scenario is None:
        raise FormationDFDError("give a scenario, or flight logs with --telemetry FILE...")
    for name in ("design", "block", "flight_duration", "mapping"):
        if getattr(args, name) is not None:
            raise FormationDFDError(f"--{name.replace('_', '-')}: only with --telemetry")
    scenario = _scenario(args)
    try:
        done = calibrate_thresholds(
            scenario,
            seeds=args.seeds,
            first_seed=args.first_seed,
            rule=args.rule,
            margin=args.margin,
            false_alarm_rate=args.false_alarm_rate,
            workers=args.workers,
            scheduler=args.scheduler,
            source=args.scenario,
            out=args.out,
            progress=_Progress(),
            log=lambda line: print(f"{PROG}: {line}", file=sys.stderr, flush=True),
        )
    except OutputFolderError as exc:
        raise OutputFolderError(f"--out: {exc}") from None
    return format_table(done.document)


def _from_telemetry(args: argparse.Namespace) -> str:
    """``thresholds --telemetry``: the logs streamed, blocked and fitted; the table."""
    from formation_dfd.results.folder import OutputFolderError
    from formation_dfd.workflows.telemetry_thresholds import (
        calibrate_from_telemetry,
        format_telemetry_thresholds,
    )

    if args.telemetry is None:
        raise FormationDFDError("--formation: only with --telemetry FILE... (flight logs)")
    if args.formation is None:
        raise FormationDFDError("--telemetry: give the formation file too, --formation F")
    if args.scenario is not None:
        raise FormationDFDError(
            f"--telemetry: calibrates on flight logs; drop the scenario {args.scenario!r}"
        )
    if args.false_alarm_rate is None:
        raise FormationDFDError("--telemetry: give --false-alarm-rate P (per flight), 0 < P < 1")
    simulated = {"rule": "max-margin", "margin": None, "seeds": 20, "first_seed": None}
    simulated |= {"workers": None, "scheduler": None, "duration": None, "vehicles": None}
    for name, default in {**simulated, "trajectory": None}.items():
        if getattr(args, name) != default:
            raise FormationDFDError(
                f"--{name.replace('_', '-')}: not with --telemetry (it flies no scenario)"
            )
    try:
        done = calibrate_from_telemetry(
            args.telemetry,
            args.formation,
            false_alarm_rate=args.false_alarm_rate,
            design=args.design,
            block_s=args.block,
            flight_s=args.flight_duration,
            mapping=args.mapping,
            out=args.out,
            log=lambda line: print(f"{PROG}: {line}", file=sys.stderr, flush=True),
        )
    except OutputFolderError as exc:
        raise OutputFolderError(f"--out: {exc}") from None
    return format_telemetry_thresholds(done.document)
