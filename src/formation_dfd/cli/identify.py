"""``formation-dfd identify``: fit the simplified model of Eq. (1) to fault-free runs.

The subcommand only parses; :func:`formation_dfd.workflows.identify.identify` does the
work and is what tests call. Without ``--out`` it prints the tables and writes nothing; with
``--out DIR``::

    DIR/identification.json   per setting and vehicle: ω, ξ, fit quality, the paper's values
    DIR/identification.png    ω and ξ per vehicle beside the paper's, polytope shaded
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
    parser.epilog = EPILOG
    parser.set_defaults(handler=run_from_args)


def run_from_args(args: argparse.Namespace) -> int:
    """Handler: 0 on success; a bad scenario or option (2), a failed run or write (1) raise."""
    from formation_dfd.compiled import compile_notice
    from formation_dfd.results.folder import OutputFolderError
    from formation_dfd.simulation import kernel
    from formation_dfd.workflows.identify import format_table, identify

    prog = "formation-dfd identify"
    if any(not 0 <= s < 2**64 for s in args.seeds):
        raise FormationDFDError("--seeds: each seed must be in 0..2**64-1")
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise FormationDFDError("--duration: must be a finite number of s > 0")
    try:
        with compile_notice(kernel.simulate_kernel):
            payload = identify(
                args.scenario,
                args.out,
                noisy_seeds=tuple(args.seeds),
                duration=args.duration,
                progress=lambda line: print(f"{prog}: {line}", file=sys.stderr, flush=True),
            )
    except OutputFolderError as exc:
        raise OutputFolderError(f"--out: {exc}") from None
    except FormationDFDError:
        raise
    except RuntimeError as exc:
        raise CommandFailed(str(exc)) from None
    except OSError as exc:
        raise CommandFailed(f"could not write {args.out}: {exc.strerror or exc}") from None
    print(format_table(payload))
    if args.out is not None:
        print(f"wrote {args.out}")
    return 0
