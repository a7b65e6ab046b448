"""``formation-dfd design``'s work: every design, study and figure of issue 6, as one document.

:func:`run_design` designs the detectors' observers (one per class of watched vehicle: the
followers, and the leader, whose closed loop differs, Sec. IV), runs Prop. 1 exactly as the paper
states it beside them, checks the printed matrices of Sec. IV on the same figures, and returns the
``design.json`` document (:mod:`.design_file` writes and reads it).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from formation_dfd.errors import DesignError
from formation_dfd.synthesis.design import (
    DesignSettings,
    ObserverSynthesis,
    SolvedDesign,
    select_fault_sensitive,
    synthesize_observer,
)
from formation_dfd.synthesis.polytope import (
    DesignPolytope,
    box_like,
    box_polytope,
    identified_polytope,
    load_polytope,
    paper_polytope,
)
from formation_dfd.synthesis.prop1 import axis_problem

__all__ = [
    "LOOP_STEP",
    "PAPER_GAMMA",
    "DesignRun",
    "discrete_hinf",
    "printed_matrices_checks",
    "run_design",
    "watched_polytopes",
]

PAPER_GAMMA = 0.8
"""γ reported in Sec. IV for μ = 1."""

LOOP_STEP = 0.01
"""s, the simulation loop's step (Sec. IV: RK4 at 10 ms), at which the observer runs."""

LEADER_PAPER = (0.65, 0.32)
"""(ω rad/s, ξ) of the leader's simplified model, Sec. IV."""

LEADER_DEVIATION = 0.20
"""The leader's box: ±20 % around its model, the paper's rule for the followers' box."""

FOLLOWERS = tuple(range(2, 10))


@dataclass(frozen=True, eq=False)
class DesignRun:
    """The document and the synthesis objects behind it (for the figures)."""

    document: dict[str, Any]
    designs: dict[str, ObserverSynthesis]
    studies: dict[str, ObserverSynthesis]


def _leader_box(omega: float, xi: float, source: str) -> DesignPolytope:
    d = LEADER_DEVIATION
    return box_polytope(
        "leader",
        source,
        (omega * (1 - d), omega * (1 + d)),
        (xi * (1 - d), xi * (1 + d)),
        (omega, xi),
    )


def watched_polytopes(source: str) -> dict[str, DesignPolytope]:
    """The design polytope of each class of watched vehicle, by source.

    ``paper``: Sec. IV's box for the followers, the leader's (0.65, 0.32) ± 20 %.
    ``identified``: the box of the followers 2-9 identified on the ``paper`` scenario as flown
    (plan-law fit, decision I4), widened by 5 %; the leader's identified model ± 20 %.
    Otherwise a TOML file (:func:`.polytope.load_polytope`), used for every watched vehicle.
    """
    if source == "paper":
        return {
            "followers": paper_polytope(),
            "leader": _leader_box(*LEADER_PAPER, "Sec. IV: leader (0.65 rad/s, 0.32) ± 20 %"),
        }
    if source == "identified":
        from formation_dfd.identification import load_identified

        fleet = load_identified("plan-law")
        followers = {v: fleet[v] for v in FOLLOWERS if v in fleet}
        return {
            "followers": identified_polytope(
                followers, "followers", "identified: vehicles 2-9, plan-law fit (decision I4)"
            ),
            "leader": _leader_box(*fleet[1], "identified: vehicle 1, plan-law fit, ± 20 %"),
        }
    poly = load_polytope(source)
    return {"followers": poly, "leader": poly}


def _membership(polytope: DesignPolytope, vehicles: tuple[int, ...]) -> dict[str, Any]:
    """Where each identified vehicle (both fits) lies relative to a polytope, and its miss."""
    from formation_dfd.identification import load_identified

    out: dict[str, Any] = {}
    for fit in ("printed-law", "plan-law"):
        fleet = load_identified(fit)
        rows = {str(v): polytope.membership(*fleet[v]).to_dict() for v in vehicles if v in fleet}
        out[fit] = {
            "vehicles": rows,
            "all_inside": all(r["inside"] for r in rows.values()),
        }
    return out


def discrete_hinf(synthesis: SolvedDesign, problem, dt: float = LOOP_STEP) -> dict[str, Any]:
    """The error system's H∞ norm with the loop discretised (zero-order hold) at ``dt``.

    The whole error system is sampled exactly (matrix exponential, ZOH inputs), as the compiled
    loop will run the observer; the norm is over the unit circle, SLICOT's ab13dd.
    """
    import control

    norms, poles = [], []
    for vertex in problem.vertices:
        a, b, c = problem.closed_loop(vertex, synthesis.solution.k, synthesis.solution.f)
        sysc = control.ss(a, b, c, np.zeros((c.shape[0], b.shape[1])))
        sysd = control.sample_system(sysc, dt, method="zoh")
        norms.append(float(control.norm(sysd, "inf", tol=1e-10, method="slycot")))
        poles.append(float(np.max(np.abs(np.linalg.eigvals(sysd.A)))))
    return {
        "dt_s": dt,
        "per_vertex": norms,
        "max": max(norms),
        "continuous_gamma": synthesis.solution.gamma,
        "continuous_vertex_max": max(synthesis.certificate.vertex_hinf),
        "max_pole_modulus": max(poles),
    }


def _residue(design, polytope: DesignPolytope) -> dict[str, Any]:
    """Residue figures of one per-axis observer (DC gain, cruise bias, G(s), Λ_G, D_min)."""
    from formation_dfd.detection.model import AxisModel
    from formation_dfd.detection.residue import residue_figures

    nominal = AxisModel(*polytope.nominal)
    return residue_figures(design, nominal=nominal, box=box_like(polytope)).to_dict()


def _synthesis_dict(s: ObserverSynthesis, vehicles: tuple[int, ...]) -> dict[str, Any]:
    out: dict[str, Any] = {
        "name": s.name,
        "polytope": s.polytope.to_dict(),
        "membership": _membership(s.polytope, vehicles),
        "settings": s.settings.to_dict(),
        "gamma_curve": [{"mu": m, "gamma": g} for m, g in s.gamma_curve],
        "quadratic_gamma": s.quadratic_gamma,
        "slack_best_gamma": s.optimal.solution.gamma,
        # the claim of section 2 holds for the μ search (μ → ∞ recovers the quadratic LMI); a
        # design at a fixed μ (the selection's) is deliberately off the γ optimum
        "slack_at_least_as_good": None
        if s.quadratic_gamma is None or s.settings.mu is not None
        else s.optimal.solution.gamma <= s.quadratic_gamma * (1.0 + 1e-4),
        "optimal": s.optimal.to_dict(),
        "conditioned": None if s.conditioned is None else s.conditioned.to_dict(),
        "chosen": "conditioned" if s.conditioned is not None else "optimal",
        "notes": list(s.notes),
    }
    out["discretised"] = discrete_hinf(s.chosen, s.problem)
    out["residue"] = _residue(s.observer("chosen"), s.polytope)
    return out


def printed_matrices_checks(polytope: DesignPolytope) -> dict[str, Any]:
    """The matrices printed in Sec. IV on the same checks as our designs (notes item 3).

    ||T_wz||∞ over the polytope in both formulations and both readings of the sign of c_F,
    against the paper's γ = 0.8, and the residue figures.
    """
    from formation_dfd.detection.team import paper_printed_design
    from formation_dfd.synthesis.certify import hinf_norm
    from formation_dfd.synthesis.prop1 import WatchedAxis

    printed = paper_printed_design()
    a_f, b_f, c_f = printed.a_f, printed.b_f, printed.c_f
    watched = WatchedAxis(*polytope.nominal_coefficients)
    out: dict[str, Any] = {"paper_gamma": PAPER_GAMMA, "readings": {}}
    for sign, reading in ((1.0, "r = x - c_F q̂"), (-1.0, "r = x + c_F q̂")):
        row: dict[str, Any] = {}
        for formulation in ("paper", "exact"):
            problem = axis_problem(watched, polytope.vertices, formulation, "free")
            k = np.hstack([b_f, a_f])
            per_input: list[float] = []
            totals = []
            for vertex in problem.vertices:
                a, b, c = problem.closed_loop(vertex, k, sign * c_f)
                totals.append(hinf_norm(a, b, c)[0])
            a, b, c = problem.closed_loop(problem.vertices[0], k, sign * c_f)
            for i in range(b.shape[1]):
                per_input.append(hinf_norm(a, b[:, i : i + 1], c)[0])
            row[formulation] = {
                "hinf_max_over_vertices": max(totals),
                "hinf_per_input_at_vertex_1": per_input,
            }
        out["readings"][reading] = row
    out["residue"] = _residue(printed, polytope)
    return out


def _versions() -> dict[str, str]:
    from formation_dfd.versions import library_versions

    return library_versions(
        ("formation-dfd", "numpy", "scipy", "cvxpy", "clarabel", "control", "slycot")
    )


def run_design(
    polytope: str = "paper",
    settings: DesignSettings | None = None,
    *,
    select: bool = True,
    studies: bool = True,
    progress: Callable[[str], None] | None = None,
) -> DesignRun:
    """Every design of ``formation-dfd design``, as the ``design.json`` document.

    Parameters
    ----------
    polytope
        ``paper``, ``identified`` or a TOML file (:func:`watched_polytopes`).
    settings
        The detectors' design settings (default :class:`DesignSettings`: structured, exact
        formulation, type-1 input filter, conditioned).
    select
        Choose σ_n and μ by fault sensitivity (:func:`select_fault_sensitive`, decision S6); if
        False, design at the settings' σ_n and μ (or μ search) as given.
    studies
        Also design with the type-2 input filter, run Prop. 1 exactly as printed (σ_n = 0, free
        A_F, B_F, C_F; μ = 1 and the μ search), the γ-optimal structured design and its
        conditioning (issue 6, item 5), and check the printed matrices.
    progress
        Called with a line per step (the CLI prints them on stderr).
    """
    say = progress or (lambda _line: None)
    s = settings or DesignSettings()
    polys = watched_polytopes(polytope)
    designs: dict[str, ObserverSynthesis] = {}
    doc_designs: dict[str, Any] = {}
    jobs = [(label, poly, s) for label, poly in polys.items()]
    if studies and s.input_filter == "type-1":
        jobs.append(("followers_type2", polys["followers"], replace(s, input_filter="type-2")))
    for label, poly, st in jobs:
        say(f"designing the observer of the {label} ({poly.source})")
        selection = None
        if select:
            selection = select_fault_sensitive(poly, st, name=label, progress=say)
            syn = selection.synthesis
        else:
            syn = synthesize_observer(poly, st, name=label)
        designs[label] = syn
        vehicles = (1,) if label == "leader" else FOLLOWERS
        doc_designs[label] = _synthesis_dict(syn, vehicles)
        if selection is not None:
            doc_designs[label]["selection"] = selection.to_dict()
    study_objs: dict[str, ObserverSynthesis] = {}
    doc_studies: dict[str, Any] = {}
    if studies:
        # Prop. 1's studies need neither conditioning nor lower bounds; the γ-optimal study
        # is issue 6 item 5's conditioning report
        printed = DesignSettings(
            formulation="paper",
            structure="free",
            noise=0.0,
            tau_f=s.tau_f,
            conditioning=None,
            lower_bounds=False,
        )
        noisy = replace(s, noise=0.05 if s.noise is None else s.noise, mu=None)
        for label, st in (
            ("prop1_as_printed_mu1", replace(printed, mu=1.0)),
            ("prop1_as_printed", printed),
            ("prop1_with_noise", replace(printed, noise=noisy.noise, formulation="paper")),
            ("gamma_optimal", noisy),
        ):
            say(f"study: {label.replace('_', ' ')}")
            try:
                syn = synthesize_observer(
                    polys["followers"], st, name=label, require_certificate=False
                )
            except DesignError as exc:
                doc_studies[label] = {"error": str(exc)}
                continue
            study_objs[label] = syn
            doc_studies[label] = _synthesis_dict(syn, FOLLOWERS)
        say("study: the printed matrices of Sec. IV")
        doc_studies["printed_matrices"] = printed_matrices_checks(polys["followers"])
    chosen = designs["followers"].chosen
    axis_filter = {
        "A_F": chosen.a_f.tolist(),
        "B_F": chosen.b_f.tolist(),
        "C_F": chosen.c_f.tolist(),
    }
    document = {
        "format": "formation-dfd design 1",
        "gamma": chosen.solution.gamma,
        "filter": {"x": axis_filter, "y": axis_filter},
        "tau_f_s": s.tau_f,
        "input_filter": s.input_filter,
        "polytope_source": polytope,
        "designs": doc_designs,
        "studies": doc_studies,
        "solver": {
            "name": chosen.solution.solver,
            "status": chosen.solution.status,
            "interface": "cvxpy",
        },
        "software": _versions(),
    }
    return DesignRun(document=document, designs=designs, studies=study_objs)


def run_plant_design(path: str, progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """``formation-dfd design --plant FILE``: the textbook robust filter, certified.

    The slack LMI with its μ search and the quadratic LMI; the better is kept (the slack one is
    not always at least as good where the quadratic LMI is exact, docs/design-plant.md), then
    conditioned at 1.05 γ and certified: rebuilt LMIs, H∞ norms at the vertices and at 200
    seeded random points of the polytope (barycentric, Dirichlet(1)), and the lower bound of
    each vertex from SLICOT's Riccati solution (SB10AD), independent of the LMIs.
    """
    from formation_dfd.synthesis import plant as plant_mod
    from formation_dfd.synthesis.certify import CertificationError, certify

    say = progress or (lambda _line: None)
    say(f"reading {path}")
    plant = plant_mod.load_plant(path)
    problem = plant_mod.plant_problem(plant)
    say("designing the robust filter (slack LMI, μ search; quadratic LMI)")
    slack = plant_mod.design_filter(plant, "slack")
    try:
        quadratic = plant_mod.design_filter(plant, "quadratic")
    except DesignError:
        quadratic = None
    best = slack if quadratic is None or slack.gamma <= quadratic.gamma else quadratic
    say("conditioning at 1.05 γ")
    conditioned = plant_mod.design_filter(plant, best.method, mu=best.mu, gamma=1.05 * best.gamma)
    rng = np.random.default_rng(20261215)
    weights = rng.dirichlet(np.ones(plant.n_vertices), size=200)
    grid = []
    for lam in weights:
        a, b, c, d, l = plant_mod.plant_at(plant, lam)  # noqa: E741
        one = plant_mod.PolytopicPlant(a=(a,), b=(b,), c=(c,), d=(d,), l=(l,), name="point")
        grid.append((tuple(float(x) for x in lam), plant_mod.plant_problem(one).vertices[0]))
    say("certifying")
    lower = tuple(plant_mod.nominal_optimum(plant, j) for j in range(plant.n_vertices))
    out: dict[str, Any] = {}
    for which, filt in (("optimal", best), ("conditioned", conditioned)):
        cert = certify(problem, filt.solution, grid, lower_bounds=False)
        cert = replace(cert, vertex_lower_bounds=lower)
        out[which] = {**filt.as_dict(), "certificate": cert.to_dict()}
        if which == "conditioned" and not cert.passed:
            raise CertificationError(f"the conditioned filter failed: {cert.failures[0]}")
    chosen = out["conditioned"]
    return {
        "format": "formation-dfd filter 1",
        "plant": {"file": str(path), "name": plant.name, "vertices": plant.n_vertices},
        "gamma": chosen["gamma"],
        "filter": chosen["filter"],
        "slack_gamma": slack.gamma,
        "quadratic_gamma": None if quadratic is None else quadratic.gamma,
        "designs": out,
        "software": _versions(),
    }
