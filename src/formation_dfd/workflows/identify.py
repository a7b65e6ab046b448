"""The identification of Eq. (1) as a job: the fleet flown, fitted, drawn and written.

:func:`identify` is what ``formation-dfd identify`` calls. Without an output folder it returns
the payload and writes nothing; with one::

    DIR/identification.json   per setting and vehicle: ω, ξ, fit quality, the paper's values
    DIR/identification.png    ω and ξ per vehicle beside the paper's, polytope shaded
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from formation_dfd.scenarios.schema import Scenario


JSON_NAME = "identification.json"
IDENTIFY_WRITER = "formation-dfd identify"  # recorded in (and required of) its folder's marker
PNG_NAME = "identification.png"


def identify(
    scenario: str | Scenario = "paper",
    out: str | Path | None = None,
    *,
    noisy_seeds: Sequence[int] = (0, 1, 2),
    duration: float | None = None,
    progress: Callable[[str], None] | None = None,
    plan_equivalent: bool = True,
) -> dict[str, Any]:
    """Identify (ω, ξ) of Eq. (1) per vehicle in four fault-free settings (Sec. IV).

    Parameters
    ----------
    scenario : str or Scenario
        Built-in scenario name, TOML path or a scenario.
    out : path, optional
        If given, ``identification.json`` and ``identification.png`` are written there, whole
        or not at all, under the rules of ``formation-dfd run --out``
        (:func:`formation_dfd.results.folder.staged_folder`): checked before the runs, a folder
        holding other files is refused, an earlier identification folder is replaced.
    noisy_seeds, duration, progress, plan_equivalent
        As :func:`formation_dfd.identification.fleet.identify_cases`.

    Returns
    -------
    dict
        The JSON payload: per case, per vehicle, the fit and the paper's values.

    Raises
    ------
    ScenarioError
        A bad scenario, or a run too short to identify.
    OutputFolderError
        ``out`` holds something this command did not write.
    """
    from formation_dfd.identification.fleet import CASES, GUIDANCE_LAWS, identify_cases
    from formation_dfd.plots.identification import plot_identification
    from formation_dfd.results.folder import check_replaceable, staged_folder
    from formation_dfd.scenarios import load_scenario

    if isinstance(scenario, str | Path):
        scenario = load_scenario(scenario)
    if out is not None:
        check_replaceable(out, JSON_NAME, IDENTIFY_WRITER)
    found = identify_cases(
        scenario,
        noisy_seeds=noisy_seeds,
        duration=duration,
        progress=progress,
        plan_equivalent=plan_equivalent,
    )
    if out is not None:
        text = json.dumps(found.payload, indent=2, allow_nan=False) + "\n"  # fails before writing
        fig = plot_identification(
            {
                GUIDANCE_LAWS[ff] + (", ideal" if ideal else ", noisy"): found.fits[name]
                for name, ff, ideal in CASES
            }
        )
        with staged_folder(out, JSON_NAME, IDENTIFY_WRITER) as tmp:
            fig.savefig(tmp / PNG_NAME, dpi=120)
            (tmp / JSON_NAME).write_text(text)
    return found.payload


def format_table(payload: dict[str, Any]) -> str:
    """Markdown tables of docs/identification.md from an :func:`identify` payload.

    The first table gives ω (rad/s) / ξ per vehicle and setting beside the paper's, a star
    marking a value outside the polytope of Sec. IV and a dagger a fit on a search bound (both
    explained in a line under it); the second the fit quality, rmse (cm) / R²_track, and the
    ramp lag 2ξ/ω (s), plus R²_target for a fit whose input is not the target (decision I4).
    """
    names = list(payload["cases"])
    cases = payload["cases"]
    other_input = [cases[n].get("model_input", "target") != "target" for n in names]
    labels = [
        f"{cases[n]['guidance']}"
        f"{', u_eq input' if cases[n].get('model_input', 'target') != 'target' else ''}"
        f", {'ideal' if cases[n]['ideal_sensors'] else 'noisy'}"
        for n in names
    ]
    n_vehicles = len(payload["cases"][names[0]]["vehicles"])

    def row(cells: list[str]) -> str:
        return "| " + " | ".join(cells) + " |"

    params = [row(["vehicle", "paper ω / ξ", *labels]), row(["---"] * (2 + len(names)))]
    quality = [
        row(
            [
                "vehicle",
                "paper 2ξ/ω (s)",
                *(
                    f"{lab}: rmse cm / R²_track / 2ξ/ω s" + (" / R²_target" if other else "")
                    for lab, other in zip(labels, other_input, strict=True)
                ),
            ]
        ),
        row(["---"] * (2 + len(names))),
    ]
    for v in range(n_vehicles):
        first = payload["cases"][names[0]]["vehicles"][v]
        pw, pz = first["paper_omega"], first["paper_xi"]
        p_cell = "–" if pw is None else f"{pw:.2f} / {pz:.2f}"
        lag_cell = "–" if pw is None else f"{2 * pz / pw:.2f}"
        p_cells, q_cells = [str(first["vehicle"]), p_cell], [str(first["vehicle"]), lag_cell]
        for name, other in zip(names, other_input, strict=True):
            f = payload["cases"][name]["vehicles"][v]
            mark = ("" if f["in_polytope"] else "*") + ("†" if f["at_bound"] else "")
            p_cells.append(f"{f['omega']:.3f} / {f['xi']:.3f}{mark}")
            q_cells.append(
                f"{100 * f['rmse']:.1f} / {f['r2_tracking']:.4f} / {f['ramp_lag_s']:.2f}"
                + (f" / {f['r2_target']:.3f}" if other else "")
            )
        params.append(row(p_cells))
        quality.append(row(q_cells))
    box = payload["polytope"]
    key = (
        f"*: outside the polytope of Sec. IV (ω {box['omega'][0]:.2f}–{box['omega'][1]:.2f} rad/s,"
        f" ξ {box['xi'][0]:.2f}–{box['xi'][1]:.2f}); †: fit failed, on a search bound (the data "
        "do not determine ω, ξ): not a result"
    )
    return "\n".join(params) + "\n\n" + key + "\n\n" + "\n".join(quality)
