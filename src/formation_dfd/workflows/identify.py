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
        The JSON payload: per case, per vehicle, the fit (ω rad/s, ξ) and the paper's values.

    Raises
    ------
    ScenarioError
        A bad scenario, or a run too short to identify.
    OutputFolderError
        ``out`` holds something this command did not write.

    Examples
    --------
    The whole identification flies the string in four settings (about a minute); a run too
    short to identify is refused before any flight:

    >>> import formation_dfd as fd
    >>> payload = fd.identify("paper", out="identification")  # doctest: +SKIP
    >>> fd.identify("paper", duration=1.0)
    Traceback (most recent call last):
    ...
    formation_dfd.errors.ScenarioError: duration: 1 s ... is too short to identify (ω, ξ): ...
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


POLYTOPE_NAME = "polytope.toml"
TELEMETRY_PNG_NAME = "identification.png"
MIN_R2_TRACKING = 0.9  # below this Eq. (1) explains too little of a follower's tracking error
MAX_FLIGHT_SPREAD = 0.1  # relative spread of ω or ξ over the flights past which they disagree


def identify_telemetry(
    telemetry: Sequence[str | Path],
    formation: str | Path,
    out: str | Path | None = None,
    *,
    step: float | None = None,
    mapping: str | Path | None = None,
    margin: float | None = None,
) -> dict[str, Any]:
    """(ω, ξ) of Eq. (1) per follower from fault-free flight logs, the fits' quality, and the
    polytope the observers are designed on.

    Each follower's input is the slot its predecessor's measured position gives, its output
    its own position (:mod:`formation_dfd.identification.telemetry_fit`); each flight is fitted
    on its own and the fits averaged. The polytope is the (ω, ξ) box of every flight's fit of
    every follower (the spread over the flights included), widened by ``margin`` on each side
    (default 5 %, :data:`formation_dfd.synthesis.polytope.IDENTIFIED_MARGIN`), its centre the
    nominal model; a fit on a search bound or not converged is left out of it, with a warning.

    Parameters
    ----------
    telemetry : sequence of paths
        Fault-free flights: tidy tables, our runs' ``traces.nc`` or folders, or
        ``VEHICLE=PATH`` entries (:func:`formation_dfd.telemetry.mapping.read_flights`).
    formation : path
        The formation file (``follows``, and ``[slot]``: ρ*, λ* of Eq. (A4)).
    out : path, optional
        Write ``identification.json``, ``polytope.toml`` (``formation-dfd design --polytope
        DIR`` reads it) and ``identification.png`` there, whole or not at all.
    step : float, optional
        The fit's grid, s (default 0.05 s).
    mapping : str or path, optional
        How the logs' columns become the table's (:mod:`formation_dfd.telemetry.mapping`).
    margin : float, optional
        Relative widening of the polytope on each side (default 0.05).

    Returns
    -------
    dict
        The ``identification.json`` payload.

    Raises
    ------
    TelemetryError
        A log or the formation file that cannot be used, or a flight too short (one line).
    DesignError
        No follower's fit can bound a polytope.
    OutputFolderError
        ``out`` holds something this command did not write.

    Examples
    --------
    Fitting needs minutes of manoeuvring flight (docs/telemetry.md); options are checked
    before any log is read:

    >>> import formation_dfd as fd
    >>> fd.identify_telemetry(["flight1.csv"], "formation.toml", margin=0.05)  # doctest: +SKIP
    >>> fd.identify_telemetry(["flight1.csv"], "formation.toml", margin=1.5)
    Traceback (most recent call last):
    ...
    formation_dfd.telemetry.table.TelemetryError: --margin: 1.5; give a fraction in [0, 1)
    """
    import math

    from formation_dfd.errors import DesignError
    from formation_dfd.identification.telemetry_fit import DEFAULT_STEP_S, identify_followers
    from formation_dfd.results.folder import check_replaceable, staged_folder
    from formation_dfd.synthesis.polytope import IDENTIFIED_MARGIN, identified_polytope
    from formation_dfd.telemetry.formation_file import read_formation
    from formation_dfd.telemetry.mapping import read_flights
    from formation_dfd.telemetry.table import TelemetryError

    margin = IDENTIFIED_MARGIN if margin is None else float(margin)
    if not (math.isfinite(margin) and 0.0 <= margin < 1.0):
        raise TelemetryError(f"--margin: {margin!r}; give a fraction in [0, 1)")
    plan = read_formation(formation)
    if out is not None:
        check_replaceable(out, JSON_NAME, IDENTIFY_WRITER)
    flights = read_flights(telemetry, mapping, plan.vehicles)
    grid = DEFAULT_STEP_S if step is None else float(step)
    fits, per_flight = identify_followers(flights, plan.follows, plan.slot, step=grid)
    warnings: list[str] = []
    usable: dict[int, tuple[float, float]] = {}  # every usable flight's fit, numbered
    used: list[str] = []  # which: "vehicle/flight"
    for v, fit in fits.items():
        bad = [f for f in per_flight[v] if f.at_bound or not f.success]
        if bad:
            warnings.append(
                f"vehicle {v}: {len(bad)} of {len(per_flight[v])} fits on a search bound or "
                "not converged (the data do not determine (ω, ξ): a follower flying a "
                "feed-forward the log lacks, or one that hardly moved); left out of the polytope"
            )
        for k, f in enumerate(per_flight[v]):
            if not (f.at_bound or not f.success):
                usable[len(usable)] = (f.omega, f.xi)
                used.append(f"{v}/{k}")
        if fit.r2_tracking < MIN_R2_TRACKING:
            warnings.append(
                f"vehicle {v}: Eq. (1) explains {fit.r2_tracking:.2f} of its tracking error "
                f"(R²_track < {MIN_R2_TRACKING}): check the formation file's follows and [slot]"
            )
        if (
            fit.n_runs > 1
            and max(fit.omega_spread / fit.omega, fit.xi_spread / fit.xi) > MAX_FLIGHT_SPREAD
        ):
            warnings.append(
                f"vehicle {v}: the flights disagree (ω ± {fit.omega_spread:.3g} rad/s, "
                f"ξ ± {fit.xi_spread:.3g} over {fit.n_runs} flights)"
            )
    if not usable:
        raise DesignError(
            "no follower's fit determines (ω, ξ): no polytope to design on (see the warnings: "
            + "; ".join(warnings)
            + ")"
        )
    source = f"identified from {len(flights)} flight(s): followers {', '.join(map(str, fits))}"
    poly = identified_polytope(usable, "identified", source, margin=margin)
    payload: dict[str, Any] = {
        "source": "telemetry",
        "flights": [log.source for log in flights],
        "formation": plan.source,
        "slot": {"spacing_m": plan.slot.spacing, "angle_rad": plan.slot.angle},
        "step_s": grid,
        "model": "x(s) = w^2/(s^2 + 2 xi w s + w^2) u(s) per planar axis, unit DC gain; "
        "u = mean over the predecessors j of (p_j - p*), p* = spacing [cos(angle + course), "
        "sin(angle + course)]; output: the follower's own position",
        "units": {"omega": "rad/s", "rmse": "m", "max_error": "m", "ramp_lag_s": "s"},
        "leader": "not identified: its input, its mission's reference point, is not in a log",
        "vehicles": [
            {
                **fit.as_dict(),
                "flights": [f.as_dict() for f in per_flight[v]],
                "in_polytope": poly.membership(fit.omega, fit.xi).inside,
            }
            for v, fit in fits.items()
        ],
        "polytope": {
            "file": POLYTOPE_NAME,
            "omega": list(poly.omega_range or ()),
            "xi": list(poly.xi_range or ()),
            "nominal": list(poly.nominal),
            "margin": margin,
            "fits": used,
        },
        "warnings": warnings,
    }
    if out is not None:
        from formation_dfd.plots.telemetry import plot_telemetry_identification

        text = json.dumps(payload, indent=2, allow_nan=False) + "\n"  # fails before writing
        box = (
            f'name = "identified"\n# {source}, widened {100 * margin:g} % on each side\n'
            f"omega = [{poly.omega_range[0]!r}, {poly.omega_range[1]!r}]  # rad/s\n"
            f"xi = [{poly.xi_range[0]!r}, {poly.xi_range[1]!r}]\n"
            f"nominal = [{poly.nominal[0]!r}, {poly.nominal[1]!r}]  # (rad/s, 1)\n"
        )
        with staged_folder(out, JSON_NAME, IDENTIFY_WRITER) as tmp:
            (tmp / JSON_NAME).write_text(text)
            (tmp / POLYTOPE_NAME).write_text(box)
            plot_telemetry_identification(payload, tmp / TELEMETRY_PNG_NAME)
    return payload


def format_telemetry_table(payload: dict[str, Any]) -> str:
    """An :func:`identify_telemetry` payload for a reader: per follower ω, ξ, their spread over
    the flights, the ramp lag and the fit's quality; the polytope; the warnings."""
    lines = [
        f"(ω, ξ) of Eq. (1) from {len(payload['flights'])} flight(s), slot "
        f"{payload['slot']['spacing_m']:g} m at {payload['slot']['angle_rad']:g} rad:",
        "  vehicle  ω (rad/s)  ± flights      ξ  ± flights  2ξ/ω (s)  rmse (cm)  R²_track",
    ]
    for f in payload["vehicles"]:
        mark = "" if f["in_polytope"] else "  (outside the polytope)"
        lines.append(
            f"  {f['vehicle']:>7}  {f['omega']:9.4f}  {f['omega_spread']:9.4f}  {f['xi']:6.4f}"
            f"  {f['xi_spread']:9.4f}  {f['ramp_lag_s']:8.3f}  {100 * f['rmse']:9.2f}"
            f"  {f['r2_tracking']:8.4f}{mark}"
        )
    box = payload["polytope"]
    lines.append(
        f"polytope: ω {box['omega'][0]:.4f}-{box['omega'][1]:.4f} rad/s, ξ {box['xi'][0]:.4f}-"
        f"{box['xi'][1]:.4f}, nominal ({box['nominal'][0]:.4f}, {box['nominal'][1]:.4f}) "
        f"(every flight's fit, widened {100 * box['margin']:g} %)"
    )
    lines += [f"warning: {w}" for w in payload["warnings"]]
    return "\n".join(lines)
