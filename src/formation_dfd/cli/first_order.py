"""``formation-dfd first-order``: the first-order example of Sec. III.A, computed and plotted.

Parses the options and calls :func:`formation_dfd.workflows.first_order.run_first_order`, which
computes the figures and, with ``--out DIR``, writes the folder.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from formation_dfd.errors import CommandFailed, FormationDFDError

__all__ = ["add_arguments", "run_from_args"]


EPILOG = """\
examples:
  formation-dfd first-order                          # the four figures of Eq. (11), nothing written
  formation-dfd first-order --Lo 5 --out results/first_order

exit status: 0 done; 1 DIR could not be written (nothing left behind); 2 bad option (one line
naming it, nothing written)"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``formation-dfd first-order`` and set its handler."""
    from formation_dfd.detection.first_order import FirstOrderParams

    d = FirstOrderParams()
    parser.add_argument(
        "--a", type=float, default=d.a, help=f"nominal pole a*, 1/s (default {d.a})"
    )
    parser.add_argument(
        "--a-tilde",
        type=float,
        default=d.a_tilde,
        help=f"deviation of the true pole, a = a* + a~, 1/s (default {d.a_tilde})",
    )
    parser.add_argument(
        "--Lo", type=float, default=d.lo, help=f"observer gain L_o, 1/s (default {d.lo})"
    )
    parser.add_argument(
        "--tau-f",
        type=float,
        default=d.tau_f,
        help=f"time constant of the inversion filter, Eq. (6), s (default {d.tau_f})",
    )
    parser.add_argument("--tau", type=float, default=d.tau, help=f"rms window, s (default {d.tau})")
    parser.add_argument(
        "--e-bar",
        type=float,
        default=d.e_bar,
        help=f"bound on the windowed rms of the disturbance (default {d.e_bar})",
    )
    parser.add_argument(
        "--out",
        type=Path,
        metavar="DIR",
        help="write the folder of figures and first_order.json here, whole or not at all "
        "(default: write nothing)",
    )
    parser.add_argument(
        "--no-team", action="store_true", help="with --out: skip the team-level figures (faster)"
    )
    parser.epilog = EPILOG
    parser.set_defaults(handler=run_from_args)


def run_from_args(args: argparse.Namespace) -> int:
    """Handler of the subcommand: 0 on success; bad options and writing failures raise."""
    from formation_dfd.detection import first_order
    from formation_dfd.detection.first_order import FirstOrderParams
    from formation_dfd.workflows.first_order import OPTIONS, OutputDirError, run_first_order

    values = {
        "a": args.a,
        "a_tilde": args.a_tilde,
        "lo": args.Lo,
        "tau_f": args.tau_f,
        "tau": args.tau,
        "e_bar": args.e_bar,
    }
    try:
        params = FirstOrderParams(**values)
    except first_order.ParameterError as exc:
        raise FormationDFDError(f"{OPTIONS[exc.name]}: {exc}") from None
    try:
        # Without --out only the four figures are shown: the team-level ones are not computed.
        with_team = args.out is not None and not args.no_team
        report = run_first_order(params, args.out, with_team=with_team)
    except OutputDirError as exc:
        raise OutputDirError(f"--out: {exc}") from None
    except OSError as exc:
        raise CommandFailed(f"could not write {args.out}: {exc.strerror or exc}") from None
    f = report.figures
    wrote = "" if report.out_dir is None else f"; wrote {report.out_dir}"
    print(
        f"||H||_inf = {f.hinf_norm:.6g}, J_th = {f.threshold:.6g}, Lambda_H = {f.lambda_h:.6g}, "
        f"D_min = {f.min_detectable_fault:.6g}{wrote}"
    )
    return 0
