"""``formation-dfd show``: a scenario (with any overrides) as complete, commented TOML."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from formation_dfd.errors import FormationDFDError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``formation-dfd show``: those of ``run`` that choose the scenario, and --out."""
    from formation_dfd.simulation.run_cli import add_scenario_arguments

    add_scenario_arguments(parser)
    parser.add_argument(
        "--out",
        type=Path,
        metavar="FILE",
        help="write the TOML here (a new file) instead of stdout",
    )
    parser.set_defaults(handler=show_from_args)


def show_from_args(args: argparse.Namespace) -> int:
    """Handler: 0 on success, 2 for a bad scenario, option or --out."""
    from formation_dfd.scenarios.annotated_toml import scenario_to_toml
    from formation_dfd.simulation.run_cli import scenario_from_args

    try:
        text = scenario_to_toml(scenario_from_args(args))
    except FormationDFDError as exc:
        print(f"formation-dfd: error: {exc}", file=sys.stderr)
        return 2
    if args.out is None:
        sys.stdout.write(text)
        return 0
    try:
        with open(args.out, "x", encoding="utf-8") as f:  # "x": never over an existing file
            f.write(text)
    except FileExistsError:
        print(f"formation-dfd: error: --out: {args.out} exists; choose a new name", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"formation-dfd: error: --out: cannot write {args.out}: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {args.out}", file=sys.stderr)
    return 0
