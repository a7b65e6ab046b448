"""``formation-dfd detect``: run the detectors on flight logs (tidy telemetry tables).

The subcommand only parses; :func:`formation_dfd.workflows.detect.detect_telemetry` does the
work. Without ``--out`` it prints the alarms; with ``--out DIR``, a folder written whole or not
at all: ``alarms.json``, ``residues.png`` and ``report.html``. A log that takes more than a few
seconds to play shows its progress on stderr (samples played of all, rate, time left), as
``formation-dfd run`` does: redrawn in place on a terminal, else a line every 5 s.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from formation_dfd.cli.run import ProgressLine

__all__ = ["add_arguments", "run_from_args"]

PROG = "formation-dfd detect"

EPILOG = """\
examples:
  formation-dfd detect flight1.csv flight2.parquet --formation formation.toml --out results/d
  formation-dfd detect results/run/traces.nc --formation formation.toml \\
      --design results/design --thresholds results/thresholds/thresholds.json
  formation-dfd detect 1=uav1_local_position.csv 2=uav2_local_position.csv \\
      --mapping px4-local-position --formation formation.toml

A telemetry table has one row per sample: t (s), vehicle, kind = gps (x, y, z: m, east-north-
up) or relative (target, dx, dy, dz: m, target minus self); other columns are ignored. The
formation file (TOML) says who follows whom, follows = { "2" = 1, "3" = 2 }, optionally
watch = { "3" = [1] } and a [detection] table (thresholds = "analytic" or a thresholds.json).

exit status: 0 detected (and written); 1 DIR could not be written; 2 bad log, formation file or
option (one line naming the row or key, nothing written); 130 interrupted"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``formation-dfd detect`` and set its handler."""
    parser.epilog = EPILOG
    parser.add_argument(
        "telemetry",
        nargs="+",
        help="telemetry tables, CSV or Parquet, a flight each; VEHICLE=PATH: one vehicle's "
        "log, all such one flight",
    )
    parser.add_argument("--formation", required=True, metavar="F", help="the formation file (TOML)")
    parser.add_argument(
        "--dt", type=float, default=0.01, metavar="S", help="the detectors' step (default 0.01 s)"
    )
    parser.add_argument(
        "--gap",
        type=float,
        default=0.5,
        metavar="S",
        help="samples older than this hold a pair, which restarts after (default 0.5 s)",
    )
    parser.add_argument(
        "--max-delay",
        type=float,
        default=0.0,
        metavar="S",
        help="reorder horizon: samples up to this late are sorted in (default 0)",
    )
    parser.add_argument(
        "--mapping",
        default=None,
        metavar="M",
        help="read the logs through a mapping: px4-local-position (PX4 ulog2csv's "
        "vehicle_local_position, a file per vehicle given as VEHICLE=PATH) or a mapping TOML",
    )
    parser.add_argument(
        "--design",
        default=None,
        metavar="D",
        help="the observers' design: a folder of formation-dfd design --out (default: the "
        "formation file's [detection] design, else the packaged one)",
    )
    parser.add_argument(
        "--thresholds",
        default=None,
        metavar="T",
        help="a thresholds.json (formation-dfd thresholds --out) (default: the formation "
        "file's [detection] thresholds, else analytic)",
    )
    parser.add_argument(
        "--out", default=None, metavar="DIR", help="write alarms.json, residues.png, report.html"
    )
    parser.set_defaults(handler=run_from_args)


class SampleProgress(ProgressLine):
    """The logs' rows played into the detectors, of all, their rate and the time left
    (:class:`~formation_dfd.cli.run.ProgressLine`'s timing: nothing within its first seconds)."""

    def __init__(self, stream: Any = None, **kwargs: Any) -> None:
        super().__init__(0.0, stream, **kwargs)
        self.first = 0  # the rows done at the first call, when the clock starts

    def __call__(self, steps: int, total: int) -> None:
        if self.start is None:
            self.first = steps
        super().__call__(steps, total)

    def describe(self, steps: int, total: int, elapsed: float) -> str:
        rate = (steps - self.first) / elapsed if elapsed > 0 else 0.0
        left = f", about {(total - steps) / rate:.0f} s left" if rate > 0 else ""
        return (
            f"{PROG}: {steps}/{total} samples ({100.0 * steps / total:.1f} %), "
            f"{rate:.0f} samples/s{left}"
        )


def run_from_args(args: argparse.Namespace) -> int:
    """Handler: 0 on success; the package's errors are printed by ``main`` as one line."""
    from formation_dfd.errors import FormationDFDError
    from formation_dfd.results.folder import OutputFolderError
    from formation_dfd.workflows.detect import detect_telemetry

    for name in ("dt", "gap"):
        value = getattr(args, name)
        if not (value > 0.0 and value < float("inf")):
            raise FormationDFDError(f"--{name}: {value!r} must be a number of s > 0")
    try:
        with SampleProgress() as progress:
            done = detect_telemetry(
                args.telemetry,
                args.formation,
                dt=args.dt,
                gap_s=args.gap,
                max_delay_s=args.max_delay,
                mapping=args.mapping,
                design=args.design,
                thresholds=args.thresholds,
                out=args.out,
                progress=progress,
            )
    except OutputFolderError as exc:
        raise OutputFolderError(f"--out: {exc}") from None
    for a in done.alarms:
        what = "plan |r|" if a["channel"] == "plan" else f"rms r_{a['axis']}"
        unit = a.get("unit", "m")
        print(
            f"{a['log']}: {a['watcher']} alarms about {a['watched']} at {a['time_s']:.2f} s "
            f"({what} {a['size_m']:.3f} {unit} > {a['threshold_m']:.3f} {unit})"
        )
    if not done.alarms:
        print("no alarm")
    if args.out is not None:
        print(f"wrote {args.out}", file=sys.stderr)
    return 0
