"""``formation-dfd identify``: fit the simplified model of Eq. (1) to fault-free runs.

The subcommand only parses; :func:`formation_dfd.workflows.identify.identify` does the
work and is what tests call. Without ``--out`` it prints the tables and writes nothing; with
``--out DIR``::

    DIR/identification.json   per setting and vehicle: ω, ξ, fit quality, the paper's values
    DIR/identification.png    ω and ξ per vehicle beside the paper's, polytope shaded

With ``--telemetry FILE... --formation F`` it fits flight logs instead of flying our simulator
(:func:`formation_dfd.workflows.identify.identify_telemetry`) and adds ``DIR/polytope.toml``,
the box ``formation-dfd design --polytope DIR`` designs on.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from formation_dfd.errors import CommandFailed, FormationDFDError

__all__ = ["add_arguments", "run_from_args"]

EPILOG = """\
examples:
  formation-dfd identify --duration 120              # the tables only, nothing written
  formation-dfd identify --out results/identification
  formation-dfd identify --telemetry flight1.csv flight2.csv --formation formation.toml \\
      --out results/identify-logs   # then: design --polytope results/identify-logs

With --telemetry, each follower's (ω, ξ) is fitted to fault-free flight logs: its input the
slot its predecessor's measured position gives (the formation file's [slot]: spacing, m, and
angle, rad, behind along its course; default 1 m, 0 rad), its output its own position.

exit status: 0 done; 1 a run or writing failed; 2 bad scenario or option (one line naming it,
nothing written)"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``formation-dfd identify`` and set its handler."""
    parser.add_argument(
        "scenario",
        nargs="?",
        default="paper",
        help="built-in scenario name or TOML file (default: paper)",
    )
    parser.add_argument(
        "--out",
        type=Path,
        metavar="DIR",
        help="write identification.json and identification.png here (default: write nothing)",
    )
    parser.add_argument(
        "--seeds",
        type=int,
        nargs="+",
        default=[0, 1, 2],
        metavar="N",
        help="seeds of the noisy (Table 1) runs, fits averaged (default: 0 1 2)",
    )
    parser.add_argument(
        "--duration",
        type=float,
        default=None,
        metavar="S",
        help="length of each run, s (default: the scenario's)",
    )
    parser.add_argument(
        "--telemetry",
        nargs="+",
        default=None,
        metavar="FILE",
        help="fit fault-free flight logs instead (tables, traces.nc or run folders, or "
        "VEHICLE=PATH); needs --formation",
    )
    parser.add_argument(
        "--formation", default=None, metavar="F", help="the formation file of --telemetry (TOML)"
    )
    parser.add_argument(
        "--mapping", default=None, metavar="M", help="read the logs through a mapping (as detect)"
    )
    parser.add_argument(
        "--step",
        type=float,
        default=None,
        metavar="S",
        help="the fit's grid for --telemetry, s (default 0.05)",
    )
    parser.epilog = EPILOG
    parser.set_defaults(handler=run_from_args)


def run_from_args(args: argparse.Namespace) -> int:
    """Handler: 0 on success; a bad scenario or option (2), a failed run or write (1) raise."""
    from formation_dfd.results.folder import OutputFolderError

    try:
        if args.telemetry is not None or args.formation is not None:
            table = _from_telemetry(args)
        else:
            table = _from_scenario(args)
    except OutputFolderError as exc:
        raise OutputFolderError(f"--out: {exc}") from None
    except FormationDFDError:
        raise
    except RuntimeError as exc:
        raise CommandFailed(str(exc)) from None
    except OSError as exc:
        raise CommandFailed(f"could not write {args.out}: {exc.strerror or exc}") from None
    print(table)
    if args.out is not None:
        print(f"wrote {args.out}")
    return 0


def _from_scenario(args: argparse.Namespace) -> str:
    """``identify SCENARIO``: our simulator flown in four settings and fitted; the tables."""
    from formation_dfd.compiled import compile_notice
    from formation_dfd.simulation import kernel
    from formation_dfd.workflows.identify import format_table, identify

    if any(not 0 <= s < 2**64 for s in args.seeds):
        raise FormationDFDError("--seeds: each seed must be in 0..2**64-1")
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise FormationDFDError("--duration: must be a finite number of s > 0")
    prog = "formation-dfd identify"
    with compile_notice(kernel.simulate_kernel):
        payload = identify(
            args.scenario,
            args.out,
            noisy_seeds=tuple(args.seeds),
            duration=args.duration,
            progress=lambda line: print(f"{prog}: {line}", file=sys.stderr, flush=True),
        )
    return format_table(payload)


def _from_telemetry(args: argparse.Namespace) -> str:
    """``identify --telemetry``: the logs fitted; the table."""
    from formation_dfd.workflows.identify import format_telemetry_table, identify_telemetry

    if args.telemetry is None:
        raise FormationDFDError("--formation: only with --telemetry FILE... (flight logs)")
    if args.formation is None:
        raise FormationDFDError("--telemetry: give the formation file too, --formation F")
    if args.scenario != "paper" or args.duration is not None or args.seeds != [0, 1, 2]:
        raise FormationDFDError(
            "--telemetry: fits flight logs, so a scenario, --seeds and --duration do not apply"
        )
    if args.step is not None and not (math.isfinite(args.step) and 0.0 < args.step <= 1.0):
        raise FormationDFDError(f"--step: {args.step!r}; give the fit's grid, 0 < S <= 1 s")
    payload = identify_telemetry(
        args.telemetry, args.formation, args.out, step=args.step, mapping=args.mapping
    )
    return format_telemetry_table(payload)
