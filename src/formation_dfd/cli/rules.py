"""``formation-dfd rules``: the evaluation rules (rms window, CUSUM, GLR) on the same runs.

The subcommand only parses; :func:`formation_dfd.workflows.rules.compare_rules` flies the runs
(fault-free calibration and validation runs, faulty runs, all without recovery, residues kept at
the loop's step), sets each rule's thresholds at the target false-alarm rate per run and writes,
with ``--out DIR``, a folder whole or not at all::

    DIR/rules.json        per rule: thresholds, validation false alarms, delays, ROC
    DIR/summary.md        the same as tables
    DIR/rules_roc.png     median delay against false alarms per run, per fault kind
    DIR/rules_delays.png  every fault's delay at each rule's calibrated thresholds
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from formation_dfd.errors import CommandFailed, FormationDFDError
from formation_dfd.interrupts import Interrupted

__all__ = ["add_arguments", "run_from_args"]

EPILOG = """\
examples:
  formation-dfd rules paper --out results/rules
  formation-dfd rules paper --calibration-runs 40 --validation-runs 40 --faulty-runs 10 \\
      --kinds hardover

Calibration seeds are 1000000 + k, validation seeds k, faulty runs 10000 + k (one fault on a
watched vehicle, random motor and onset). Only the acceleration channel (the residue of
Eq. (13)) is compared; the plan channel and the vehicles' checks of themselves are the same
for every rule. Two workers on two cores fly about 3 runs a second.

exit status: 0 compared (and written); 1 DIR could not be written; 2 bad scenario or option
(one line naming it, nothing written); 130 interrupted"""

KINDS = ("hardover", "motor_off", "loss_of_effectiveness")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``formation-dfd rules`` and set its handler."""
    from formation_dfd.campaigns.rule_comparison import RuleComparisonSettings

    d = RuleComparisonSettings()
    parser.epilog = EPILOG
    parser.add_argument("scenario", help="a built-in scenario name or a TOML file")
    parser.add_argument(
        "--calibration-runs",
        type=int,
        default=d.calibration_runs,
        metavar="N",
        help=f"fault-free runs that set the thresholds (default {d.calibration_runs})",
    )
    parser.add_argument(
        "--validation-runs",
        type=int,
        default=d.validation_runs,
        metavar="N",
        help=f"fault-free runs that check them (default {d.validation_runs})",
    )
    parser.add_argument(
        "--faulty-runs",
        type=int,
        default=d.faulty_runs,
        metavar="N",
        help=f"runs per fault kind (default {d.faulty_runs})",
    )
    parser.add_argument(
        "--kinds",
        nargs="+",
        choices=KINDS,
        default=list(d.kinds),
        help="fault kinds (default: all three)",
    )
    parser.add_argument(
        "--effectiveness",
        type=float,
        default=d.effectiveness,
        help=f"what a loss of effectiveness keeps (default {d.effectiveness})",
    )
    parser.add_argument(
        "--false-alarm-rate",
        type=float,
        default=d.rate,
        metavar="P",
        help=f"target false alarms per run (default {d.rate:g})",
    )
    parser.add_argument(
        "--glr-horizon",
        type=float,
        default=d.glr_horizon_s,
        metavar="S",
        help=f"s the GLR looks back for the onset (default {d.glr_horizon_s:g})",
    )
    parser.add_argument(
        "--horizon",
        type=float,
        default=d.horizon_s,
        metavar="S",
        help=f"s after the onset within which a fault counts as found (default {d.horizon_s:g})",
    )
    parser.add_argument(
        "--cusum-allowance",
        type=float,
        default=d.cusum_allowance,
        metavar="NU",
        help=f"the CUSUM's allowance, > 1 (default {d.cusum_allowance:g})",
    )
    parser.add_argument("--workers", type=int, default=2, help="processes (default 2)")
    parser.add_argument(
        "--out",
        type=Path,
        metavar="DIR",
        help="write the folder here, whole or not at all (default: print only)",
    )
    parser.set_defaults(handler=run_from_args)


def run_from_args(args: argparse.Namespace) -> int:
    """Handler: 0 on success; raises the package's errors, which ``main`` prints as one line."""
    from formation_dfd.campaigns.rule_comparison import RuleComparisonSettings
    from formation_dfd.workflows.rules import compare_rules

    try:
        settings = RuleComparisonSettings(
            scenario=args.scenario,
            calibration_runs=args.calibration_runs,
            validation_runs=args.validation_runs,
            faulty_runs=args.faulty_runs,
            kinds=tuple(args.kinds),
            effectiveness=args.effectiveness,
            rate=args.false_alarm_rate,
            glr_horizon_s=args.glr_horizon,
            cusum_allowance=args.cusum_allowance,
            horizon_s=args.horizon,
        )
        if args.workers < 1:
            raise ValueError(f"--workers must be >= 1 (got {args.workers})")
    except ValueError as exc:
        raise FormationDFDError(str(exc)) from None
    try:
        doc = compare_rules(settings, args.out, workers=args.workers)
    except OSError as exc:
        raise CommandFailed(f"could not write {args.out}: {exc.strerror or exc}") from None
    except Interrupted as exc:
        if args.out is None:
            raise
        from formation_dfd.campaigns.rule_store import partial_path

        print(
            f"formation-dfd rules: interrupted by {exc.signal_name}; stopped, every finished "
            f"run is kept in {partial_path(args.out)} (the same command resumes; "
            f"{args.out} is as it was)",
            file=sys.stderr,
        )
        return exc.exit_status
    for rule, d in doc["rules"].items():
        fa = d["false_alarm"]
        parts = [f"{rule}: false alarms {fa['k']}/{fa['n']}"]
        for kind, x in d["delay"].items():
            med = "-" if x["median_s"] is None else f"{x['median_s']:.2f} s"
            parts.append(f"{kind} {x['found']}/{x['runs']} median {med}")
        print(", ".join(parts))
    print(f"fastest: {doc['fastest']['rule']}")
    if args.out is not None:
        print(f"wrote {args.out}", file=sys.stderr)
    return 0
