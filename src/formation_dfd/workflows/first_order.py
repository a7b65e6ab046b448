"""The first-order example of Sec. III.A as a job: its figures computed, drawn and written.

:func:`run_first_order` is what ``formation-dfd first-order`` calls. Without an output folder
it computes the figures and writes nothing; with one, a folder written whole or not at all::

    DIR/first_order.json          figures (hinf_norm, threshold, lambda_h, min_detectable_fault),
                                  the parameters, and the team-level figures
    DIR/fig3_first_order.png      Fig. 3
    DIR/min_detectable_fault.png  D_min and the noise gain against tau_f and L_o
    DIR/team_fault_bound.png      Eq. (27)'s bound on D_i against the distance to the leader
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from formation_dfd.detection import first_order, team
from formation_dfd.detection.first_order import FirstOrderFigures, FirstOrderParams
from formation_dfd.results.folder import OutputFolderError, check_replaceable, staged_folder

__all__ = ["OPTIONS", "FirstOrderReport", "OutputDirError", "run_first_order"]
JSON_NAME = "first_order.json"
FIG3_NAME = "fig3_first_order.png"
TRADEOFF_NAME = "min_detectable_fault.png"
TEAM_NAME = "team_fault_bound.png"
OPTIONS = {  # FirstOrderParams field -> command-line option
    "a": "--a",
    "a_tilde": "--a-tilde",
    "lo": "--Lo",
    "tau_f": "--tau-f",
    "tau": "--tau",
    "e_bar": "--e-bar",
}
_TAU_F_GRID = np.geomspace(0.2, 50.0, 25)  # s
_LO_GRID = (0.0, 1.0, 2.0, 5.0, 10.0)  # 1/s


# The folder error of every command's output (kept under its first name for callers).
OutputDirError = OutputFolderError


@dataclass(frozen=True)
class FirstOrderReport:
    """What :func:`run_first_order` computed and where it wrote it."""

    figures: FirstOrderFigures
    out_dir: Path | None
    files: tuple[Path, ...]
    team: tuple[team.TeamFigures, ...]
    string: tuple[team.StringFigures, ...]


def run_first_order(
    params: FirstOrderParams, out_dir: Path | str | None = None, *, with_team: bool = True
) -> FirstOrderReport:
    """Compute the first-order (and team-level) figures and write the output folder.

    The scalar example of Sec. III.A, Eqs. (4)-(11): the observer's H∞ norm, the threshold,
    λ_H and the smallest detectable fault.

    Parameters
    ----------
    params : FirstOrderParams
        Poles and gain in 1/s, τ_f and τ in s, ē in the unit of x
        (:class:`formation_dfd.detection.first_order.FirstOrderParams`).
    out_dir : path, optional
        Created or replaced whole; an existing folder is replaced only if it is empty or holds
        a previous run (a ``first_order.json``). None: compute only, write nothing.
    with_team : bool
        Also compute the team-level figures (printed design and a Luenberger design).

    Returns
    -------
    FirstOrderReport
        The figures (norm, threshold in the unit of x, λ_H, smallest detectable fault in the
        unit of x per s), the folder and its files (none without ``out_dir``).

    Raises
    ------
    OutputDirError
        If out_dir exists and holds something else (an
        :class:`~formation_dfd.results.folder.OutputFolderError`).

    Examples
    --------
    >>> from formation_dfd.detection.first_order import FirstOrderParams
    >>> from formation_dfd.workflows.first_order import run_first_order
    >>> report = run_first_order(FirstOrderParams(a=1.0, lo=2.0), with_team=False)
    >>> round(report.figures.hinf_norm, 4), round(report.figures.threshold, 4)
    (0.3125, 0.0625)
    """
    out = None if out_dir is None else Path(out_dir)
    if out is not None:
        check_replaceable(out, JSON_NAME, "formation-dfd first-order")
    figs = first_order.figures(params)
    designs = (
        (team.paper_printed_design(), team.luenberger_design(), team.luenberger_design((10, 20)))
        if with_team
        else ()
    )
    team_figs = tuple(team.team_figures(d) for d in designs)
    string_figs = tuple(team.string_figures(d) for d in designs)
    if out is None:
        return FirstOrderReport(figs, None, (), team_figs, string_figs)
    fig3 = first_order.fig3_data(params)
    grid = first_order.tradeoff_grid(params, _TAU_F_GRID, _LO_GRID)

    from formation_dfd.plots import first_order as plots

    with staged_folder(out, JSON_NAME, "formation-dfd first-order") as tmp:
        plots.plot_fig3(fig3, tmp / FIG3_NAME)
        plots.plot_tradeoff(grid, tmp / TRADEOFF_NAME, chosen=(params.tau_f, params.lo))
        names = [JSON_NAME, FIG3_NAME, TRADEOFF_NAME]
        if string_figs:
            plots.plot_team_bounds(string_figs, tmp / TEAM_NAME)
            names.append(TEAM_NAME)
        payload = _payload(figs, fig3.scenario, team_figs, string_figs)
        (tmp / JSON_NAME).write_text(json.dumps(payload, indent=2, allow_nan=False) + "\n")
    return FirstOrderReport(
        figures=figs,
        out_dir=out,
        files=tuple(out / n for n in names),
        team=team_figs,
        string=string_figs,
    )


def _json_number(x: float) -> float | str:
    return float(x) if math.isfinite(x) else ("inf" if x > 0 else ("-inf" if x < 0 else "nan"))


def _payload(
    figs: FirstOrderFigures,
    scenario: first_order.Fig3Scenario,
    team_figs: tuple[team.TeamFigures, ...],
    string_figs: tuple[team.StringFigures, ...],
) -> dict[str, Any]:
    p = figs.params
    return {
        "hinf_norm": figs.hinf_norm,
        "threshold": figs.threshold,
        "lambda_h": figs.lambda_h,
        "min_detectable_fault": figs.min_detectable_fault,
        "lambda_h_method": figs.lambda_h_method,
        "parameters": {
            opt.lstrip("-").replace("-", "_"): getattr(p, f) for f, opt in OPTIONS.items()
        },
        "units": {
            "a": "1/s",
            "a_tilde": "1/s",
            "Lo": "1/s",
            "tau_f": "s",
            "tau": "s",
            "e_bar": "unit of x",
            "threshold": "unit of x",
            "min_detectable_fault": "unit of delta",
        },
        "definitions": {
            "threshold": "J_th = 2 e_bar ||H||_inf (Eq. 11)",
            "lambda_h": "rms of the unit-step response of H over [t_f, t_f + tau] (Eq. 12)",
            "min_detectable_fault": "2 e_bar ||H||_inf / Lambda_H (Eq. 11)",
        },
        "fig3_scenario": dataclasses.asdict(scenario),
        "team": [
            {
                **{
                    k: _json_number(v) if isinstance(v, float) else v
                    for k, v in dataclasses.asdict(t).items()
                },
                "string": {
                    "watched": list(s.watched),
                    "distance_m": s.distance.tolist(),
                    "tracking_rms_m": s.tracking_rms.tolist(),
                    "required_threshold_m": s.required_threshold.tolist(),
                    "fault_bound_exact_threshold": s.fault_bound.tolist(),
                    "bound_threshold_m": s.bound_threshold.tolist(),
                    "fault_bound_eq27": s.bound_fault.tolist(),
                    "fault_bound_paper_threshold": s.paper_fault_bound.tolist(),
                },
            }
            for t, s in zip(team_figs, string_figs, strict=True)
        ],
    }
