"""``formation-dfd design``: design, certify and report the detectors' observers (Prop. 1).

The subcommand parses; :func:`formation_dfd.workflows.design.design` (or, for a user's plant
file, :func:`formation_dfd.workflows.design.design_plant`) does the work. Output folder::

    DIR/design.json          γ, the filter per axis, every design, certificate and residue figure
    DIR/design.mat           the matrices for MATLAB (scipy.io.savemat)
    DIR/singular_values.png  σ_max of the error system over the polytope against γ
    DIR/gamma_mu.png         γ(μ) of the slack LMI, the quadratic LMI's γ, the paper's 0.8
    DIR/fault_step.png       the residue's response to a unit acceleration fault, G(s) of Eq. (19)
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

__all__ = ["add_arguments", "run_from_args"]

PROG = "formation-dfd design"
EPILOG = """\
examples:
  formation-dfd design --out results/design              # paper's box: the detectors' design
  formation-dfd design --polytope identified --out results/design-fleet
  formation-dfd design --polytope my_box.toml --noise 0.1 --mu 1
  formation-dfd design --polytope results/identify-logs --out results/design-logs
  formation-dfd design --plant my_plant.toml --out results/filter   # any polytopic LTI plant

Without --noise and --mu, σ_n and μ are chosen for the largest fault-to-disturbance gap.

exit status: 0 designed (and written); 1 DIR could not be written; 2 bad option or file, an
infeasible LMI, a solver failure or a failed certificate (one line, nothing written); 130
interrupted"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``formation-dfd design`` and set its handler."""
    parser.epilog = EPILOG
    parser.add_argument(
        "--polytope",
        default="paper",
        metavar="SOURCE",
        help="paper (Sec. IV box), identified (our fleet's box, plan-law fit), a TOML file "
        "with omega = [min, max], xi = [min, max] or vertices = [[w2, 2xw], ...], or a folder "
        "of formation-dfd identify --telemetry (default: paper)",
    )
    parser.add_argument(
        "--plant",
        type=Path,
        default=None,
        metavar="FILE",
        help="design a robust filter for any polytopic LTI plant given as [[vertex]] tables "
        "(A, B, C, D, L) instead of the detectors' observers",
    )
    parser.add_argument(
        "--noise",
        type=float,
        default=None,
        metavar="M",
        help="σ_n of the measured position in the disturbance w, m (default: chosen with μ "
        "for the largest fault-to-disturbance gap; 0 is Prop. 1 as printed)",
    )
    parser.add_argument(
        "--mu",
        type=float,
        default=None,
        metavar="MU",
        help="fixed μ of the slack LMI (default: chosen with σ_n; with --noise alone, the μ "
        "of least γ in 0.1 ... 1e4; the paper used 1)",
    )
    parser.add_argument(
        "--structure",
        choices=("luenberger", "free"),
        default="luenberger",
        help="luenberger: A_F = A* - L C, C_F = C (no steady-state bias, default); "
        "free: A_F, B_F, C_F all free as in Prop. 1",
    )
    parser.add_argument(
        "--formulation",
        choices=("exact", "paper"),
        default="exact",
        help="exact: the input estimate as a state (default); paper: Eq. (18) with α_i2 "
        "an independent input",
    )
    parser.add_argument(
        "--input-filter",
        choices=("type-1", "type-2"),
        default="type-1",
        help="the input estimate's filter: type-1 is Eq. (14)'s 1/(τ_f s + 1) (default); "
        "type-2, (2 τ_f s + 1)/(τ_f s + 1)², follows a cruising neighbour without bias",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        metavar="DIR",
        help="write design.json, design.mat and the figures there (default: print only)",
    )
    parser.set_defaults(handler=run_from_args)


def run_from_args(args: argparse.Namespace) -> int:
    """Handler: 0 on success; raises the package's errors (exit 2 for bad input or a failed
    design, 1 if the folder could not be written), which ``main`` prints as one line."""
    from formation_dfd.results.folder import OutputFolderError
    from formation_dfd.workflows.design import design, design_plant, format_summary, plant_summary

    start = time.perf_counter()

    def progress(line: str) -> None:
        print(f"{PROG}: {line} ({time.perf_counter() - start:.1f} s)", file=sys.stderr, flush=True)

    try:
        if args.plant is not None:
            doc = design_plant(args.plant, out=args.out, progress=progress)
            print(plant_summary(doc))
            return 0
        run = design(
            args.polytope,
            noise=args.noise,
            mu=args.mu,
            structure=args.structure,
            formulation=args.formulation,
            input_filter=args.input_filter,
            out=args.out,
            progress=progress,
        )
    except OutputFolderError as exc:
        raise OutputFolderError(f"--out: {exc}") from None
    print(format_summary(run.document))
    if args.out is not None:
        print(f"wrote {args.out}", file=sys.stderr)
    return 0
