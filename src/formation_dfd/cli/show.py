"""``formation-dfd show``: a scenario (with any overrides) as complete, commented TOML."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from formation_dfd.errors import FormationDFDError

EPILOG = """\
examples:
  formation-dfd show paper --vehicles 20 > my_scenario.toml
  formation-dfd show paper --no-fault --write healthy.toml

exit status: 0 printed or written; 2 bad scenario or option, or FILE exists or cannot be
written (one line naming the key or option, nothing written)"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``formation-dfd show``: those of ``run`` that choose the scenario, and --write."""
    from formation_dfd.cli.scenario_options import add_scenario_arguments

    add_scenario_arguments(parser)
    parser.add_argument(
        "--write",
        type=Path,
        metavar="FILE",
        help="write the TOML to FILE (a new file) instead of stdout",
    )
    parser.epilog = EPILOG
    parser.set_defaults(handler=show_from_args)


def show_from_args(args: argparse.Namespace) -> int:
    """Handler: 0 on success; a bad scenario, option or --write raises (exit 2, see cli.main)."""
    from formation_dfd.cli.scenario_options import scenario_from_args
    from formation_dfd.scenarios.annotated_toml import scenario_to_toml

    text = scenario_to_toml(scenario_from_args(args))
    if args.write is None:
        sys.stdout.write(text)
        return 0
    try:
        with open(args.write, "x", encoding="utf-8") as f:  # "x": never over an existing file
            f.write(text)
    except FileExistsError:
        raise FormationDFDError(f"--write: {args.write} exists; choose a new name") from None
    except OSError as exc:
        raise FormationDFDError(
            f"--write: cannot write {args.write}: {exc.strerror or exc}"
        ) from None
    print(f"wrote {args.write}", file=sys.stderr)
    return 0
