"""Observer design for the detectors: Prop. 1 with a μ search, certification and conditioning.

One call, :func:`synthesize_observer`, turns a design polytope and settings into a certified
per-axis observer of Eq. (13) (A_F, B_F, C_F; the planar observer is diag(axis, axis), notes item
6), with everything the report needs: the γ(μ) curve of the slack-variable LMI, the quadratic
LMI's γ, the vertex lower bounds, and two solutions:

* ``optimal``: the smallest γ found (best μ). The optimum of Eq. (20) sits on the boundary of
  the feasible set, with a near-singular Lyapunov matrix and large gains (docs/design.md,
  section 3);
* ``conditioned``: re-solved at γ = CONDITIONING x the optimum, at each μ of the search,
  maximising the LMI margin t (every vertex LMI ⪯ -t I, X_j ⪰ t I), which keeps the Lyapunov
  matrices away from singular; of these, the one with the smallest gains ||[B_F, A_F]|| is kept
  (docs/design.md, S5). The detectors use the conditioned design.

Both are certified (:mod:`.certify`) before they are returned; a design that fails is refused
with the failing check named.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from formation_dfd.synthesis.certify import Certificate, CertificationError, certify
from formation_dfd.synthesis.lmi import (
    DesignError,
    FilterProblem,
    FilterSolution,
    solve,
    sweep_mu,
)
from formation_dfd.synthesis.polytope import DesignPolytope
from formation_dfd.synthesis.prop1 import (
    Formulation,
    Structure,
    WatchedAxis,
    axis_problem,
    axis_vertex,
    filter_from_gains,
)

__all__ = [
    "CONDITIONING",
    "MU_GRID",
    "DesignSettings",
    "ObserverSynthesis",
    "SolvedDesign",
    "synthesize_observer",
]

MU_GRID: tuple[float, ...] = (0.1, 0.3, 1.0, 3.0, 10.0, 30.0, 100.0, 300.0, 1e3, 3e3, 1e4)
"""μ values of the slack LMI's search: μ → ∞ recovers the quadratic condition (V = P/μ), so the
grid reaches 1e4, where the two agree to 1e-5 relative (followers) and 4e-5 (leader); below 0.1
Clarabel fails on these problems."""

CONDITIONING = 1.05
"""γ of the conditioned design relative to the optimum: 5 % of attenuation bought back as LMI
margin (issue 6, item 5: 'a few percent above the optimum')."""


@dataclass(frozen=True)
class DesignSettings:
    """How to pose and solve one observer design (defaults: the detectors' design, S4)."""

    formulation: Formulation = "exact"  # "paper": Eq. (18) as printed; "exact": ζ as a state
    structure: Structure = "luenberger"  # "free": Prop. 1's A_F, B_F, C_F; "luenberger"
    noise: float = 0.05  # m, σ_n of the measured position in w (0: Prop. 1 as printed)
    tau_f: float = 5.0  # s, Eq. (14)
    input_filter: str = "type-1"  # Eq. (14)'s low-pass, or "type-2" (tracks ramps)
    mus: tuple[float, ...] = MU_GRID
    mu: float | None = None  # a fixed μ (the paper's μ = 1) instead of the search
    conditioning: float | None = CONDITIONING  # None: no conditioned re-solve
    grid: int = 20  # the certificate's grid is grid x grid over the polytope
    lower_bounds: bool = True  # compute the vertex lower bounds (one LMI per vertex)
    quadratic: bool = True  # also solve the quadratic LMI (for the report)

    def to_dict(self) -> dict:
        return {
            "formulation": self.formulation,
            "structure": self.structure,
            "noise_m": self.noise,
            "tau_f_s": self.tau_f,
            "input_filter": self.input_filter,
            "mu_grid": list(self.mus),
            "mu_fixed": self.mu,
            "conditioning": self.conditioning,
            "grid": self.grid,
        }


@dataclass(frozen=True, eq=False)
class SolvedDesign:
    """One certified solution and its per-axis observer matrices."""

    solution: FilterSolution
    certificate: Certificate
    a_f: NDArray[np.float64]  # (2, 2), 1/s
    b_f: NDArray[np.float64]  # (2, 1)
    c_f: NDArray[np.float64]  # (1, 2)

    @property
    def gain_norm(self) -> float:
        """Spectral norm of [B_F, A_F] (how hard the observer leans on the measurement)."""
        return float(np.linalg.norm(np.hstack([self.b_f, self.a_f]), 2))

    @property
    def poles(self) -> NDArray[np.complex128]:
        """Eigenvalues of A_F, 1/s (the observer's own dynamics, the same at every vertex)."""
        return np.linalg.eigvals(self.a_f)

    @property
    def lmi_margin(self) -> float:
        """The smallest distance of the rebuilt vertex LMIs from semidefiniteness, -max λ_max."""
        return float(-max(self.certificate.lmi_max_eigenvalues))

    @property
    def lyapunov_condition(self) -> float:
        """Largest condition number of the Lyapunov matrices (X_j, or P)."""
        var = self.solution.variables
        mats = [var["P"]] if self.solution.method == "quadratic" else var["X"]
        return float(max(np.linalg.cond(np.asarray(m)) for m in mats))

    def to_dict(self) -> dict:
        poles = self.poles
        return {
            "gamma": self.solution.gamma,
            "method": self.solution.method,
            "mu": self.solution.mu,
            "margin": self.lmi_margin,
            "solver": self.solution.solver,
            "status": self.solution.status,
            "solve_time_s": self.solution.solve_time_s,
            "filter": {
                "A_F": self.a_f.tolist(),
                "B_F": self.b_f.tolist(),
                "C_F": self.c_f.tolist(),
            },
            "gain_norm": self.gain_norm,
            "lyapunov_condition": self.lyapunov_condition,
            "observer_poles": [[float(p.real), float(p.imag)] for p in poles],
            "observer_decay_rate_per_s": float(-np.max(poles.real)),
            "certificate": self.certificate.to_dict(),
        }


@dataclass(frozen=True, eq=False)
class ObserverSynthesis:
    """Everything one design produced (see the module docstring)."""

    name: str
    polytope: DesignPolytope
    settings: DesignSettings
    watched: WatchedAxis
    problem: FilterProblem
    gamma_curve: tuple[tuple[float, float | None], ...]  # (μ, γ) of the slack LMI
    quadratic_gamma: float | None
    optimal: SolvedDesign
    conditioned: SolvedDesign | None
    notes: tuple[str, ...] = field(default=())

    @property
    def chosen(self) -> SolvedDesign:
        """The design the detectors use: the conditioned one when there is one."""
        return self.conditioned or self.optimal

    def observer(self, which: str = "chosen"):
        """The per-axis observer as :class:`formation_dfd.detection.team.ObserverDesign`."""
        from formation_dfd.detection.team import ObserverDesign

        d = {"chosen": self.chosen, "optimal": self.optimal, "conditioned": self.conditioned}[which]
        if d is None:
            raise DesignError(f"design {self.name!r} has no {which} solution")
        return ObserverDesign(
            name=f"{self.name} ({which})",
            a_f=d.a_f,
            b_f=d.b_f,
            c_f=d.c_f,
            tau_f=self.settings.tau_f,
            input_filter=self.settings.input_filter,
        )


_PROBLEMS: dict[tuple, FilterProblem] = {}


def _problem(watched: WatchedAxis, polytope: DesignPolytope, s: DesignSettings) -> FilterProblem:
    """One FilterProblem per (model, polytope, formulation, structure): lmi.solve compiles a
    problem once and re-solves it for every μ and γ, so the selection's trials share it."""
    key = (
        watched,
        tuple(map(tuple, polytope.vertices.tolist())),
        s.formulation,
        s.structure,
    )
    if key not in _PROBLEMS:
        if len(_PROBLEMS) > 32:
            _PROBLEMS.clear()
        _PROBLEMS[key] = axis_problem(watched, polytope.vertices, s.formulation, s.structure)
    return _PROBLEMS[key]


def _grid(watched: WatchedAxis, polytope: DesignPolytope, settings: DesignSettings) -> list:
    return [
        ((k, c), axis_vertex(watched, k, c, settings.formulation, settings.structure))
        for k, c in polytope.grid(settings.grid)
    ]


def _solved(
    watched: WatchedAxis,
    settings: DesignSettings,
    problem: FilterProblem,
    solution: FilterSolution,
    grid: Sequence,
    lower_bounds: bool,
) -> SolvedDesign:
    cert = certify(problem, solution, grid, lower_bounds=lower_bounds)
    a_f, b_f, c_f = filter_from_gains(watched, settings.structure, solution.k, solution.f)
    return SolvedDesign(solution=solution, certificate=cert, a_f=a_f, b_f=b_f, c_f=c_f)


def synthesize_observer(
    polytope: DesignPolytope,
    settings: DesignSettings | None = None,
    name: str = "observer",
    *,
    require_certificate: bool = True,
) -> ObserverSynthesis:
    """Design, certify and condition one per-axis observer over a polytope.

    Parameters
    ----------
    polytope
        The watched vehicles' models; its nominal α* is the model the watcher inverts.
    settings
        Formulation, structure, noise scale, μ search; default the detectors' design.
    name
        A label for reports.
    require_certificate
        If True (default), raise :class:`CertificationError` when the chosen design fails a
        check; if False, return it with the failures recorded (for studies such as Prop. 1
        as printed, whose optimum is not attained).

    Raises
    ------
    DesignError
        An infeasible LMI or a solver failure at every μ.
    CertificationError
        The chosen design failed a certificate (with require_certificate).
    """
    s = settings or DesignSettings()
    watched = WatchedAxis(
        *polytope.nominal_coefficients, tau_f=s.tau_f, noise=s.noise, input_filter=s.input_filter
    )
    problem = _problem(watched, polytope, s)
    quadratic: float | None = None
    if s.quadratic:
        try:
            quadratic = solve(problem, method="quadratic").gamma
        except DesignError:
            quadratic = None
    mus = (s.mu,) if s.mu is not None else s.mus
    trials = sweep_mu(problem, mus)
    solved = [t.solution for t in trials if t.solution is not None]
    if not solved:
        raise DesignError(
            f"design {name!r}: the slack LMI is infeasible or fails at every mu in "
            f"{', '.join(f'{m:g}' for m in mus)}; widen the mu grid or shrink the polytope"
        )
    best = min(solved, key=lambda sol: sol.gamma)
    grid = _grid(watched, polytope, s)
    optimal = _solved(watched, s, problem, best, grid, lower_bounds=s.lower_bounds)
    conditioned = None
    notes: list[str] = []
    if s.conditioning is not None:
        # at γ_c = 1.05 γ* every μ of the search may be feasible; the margin (or gain bound)
        # is not comparable across μ, the filter's gains are: keep the μ whose conditioned
        # solution leans least on the measurement
        conditioned_trials = sweep_mu(
            problem, mus, gamma=s.conditioning * best.gamma, objective="margin"
        )
        notes += [
            f"conditioned re-solve at mu = {t.mu:g} failed: {t.error}"
            for t in conditioned_trials
            if t.solution is None
        ]
        candidates = [t.solution for t in conditioned_trials if t.solution is not None]
        if candidates:
            sol = min(candidates, key=lambda c: float(np.linalg.norm(c.k, 2)))
            conditioned = _solved(watched, s, problem, sol, grid, lower_bounds=False)
            conditioned = replace(
                conditioned,
                certificate=replace(
                    conditioned.certificate,
                    vertex_lower_bounds=optimal.certificate.vertex_lower_bounds,
                ),
            )
    result = ObserverSynthesis(
        name=name,
        polytope=polytope,
        settings=s,
        watched=watched,
        problem=problem,
        gamma_curve=tuple((t.mu, t.gamma) for t in trials),
        quadratic_gamma=quadratic,
        optimal=optimal,
        conditioned=conditioned,
        notes=tuple(notes),
    )
    if require_certificate and not result.chosen.certificate.passed:
        raise CertificationError(
            f"design {name!r} failed its certificate: {result.chosen.certificate.failures[0]}"
        )
    return result


NOISE_WEIGHTS: tuple[float, ...] = (0.05, 0.1, 0.2)
"""σ_n (m) of the fault-sensitive selection: about the relative sensor's 0.022 m and the residue's
noise quantile (0.04-0.07 m) up to the size of the own-position error (0.2 m); measured on the
paper's box, 0.02 and 0.5-1 m were never chosen (D_min 2-20 times larger)."""

SELECTION_MUS: tuple[float, ...] = (0.3, 1.0, 3.0)
"""μ of the fault-sensitive selection: the slack LMI's optimum at a small μ is a certified
H∞ design of larger γ and moderate gains; μ ≥ 10 approaches the γ-optimal, fast observer that
follows its measurement and hides the fault (D_min 3.4-4.7 m/s² against 1.8-2.5); μ = 0.1 was
never chosen on the paper's box (2.41 against 2.23 m/s² at 0.3)."""


@dataclass(frozen=True, eq=False)
class FaultSensitiveSelection:
    """The fault-sensitive design (decision S6) and the candidates it was chosen from."""

    synthesis: ObserverSynthesis
    candidates: tuple[dict, ...]  # per (σ_n, μ): γ, gains, poles, Λ_G, corner, noise, D_min
    chosen_noise: float
    chosen_mu: float

    def to_dict(self) -> dict:
        return {
            "criterion": "smallest fault guaranteed detectable with the threshold set at the "
            "fault-free residue's worst windowed rms (corner transient + noise quantile): "
            "required_fault_bound = required_threshold / sigma_min(Lambda_G), m/s^2",
            "chosen_noise_m": self.chosen_noise,
            "chosen_mu": self.chosen_mu,
            "candidates": list(self.candidates),
        }


def select_fault_sensitive(
    polytope: DesignPolytope,
    settings: DesignSettings | None = None,
    name: str = "observer",
    weights: Sequence[float] = NOISE_WEIGHTS,
    mus: Sequence[float] = SELECTION_MUS,
    progress: Callable[[str], None] | None = None,
) -> FaultSensitiveSelection:
    """Among certified H∞ designs, the one with the largest fault-to-disturbance gap (S6).

    Minimising ||T_wr||∞ alone also suppresses the fault, which enters the residue the way the
    guidance input does (both are accelerations of the watched vehicle): the optimum follows its
    measurement ever faster. The noise weight σ_n and the slack scalar μ (whose optimum at a
    small μ is a certified design of larger γ) set how fast. For each (σ_n, μ) the conditioned
    structured design at that μ is computed (with a 3 x 3 certificate, for speed) and scored by what
    detection needs: the smallest fault guaranteed detectable when the threshold sits at the
    fault-free residue's worst windowed rms, corner transient plus noise quantile
    (:func:`formation_dfd.detection.residue.residue_figures`, ``required_fault_bound``). The
    best is designed again, conditioned at its μ, with the full 20 x 20 certificate. A
    scalarised H-/H∞ design: the fault sensitivity σ_min(Λ_G) against the disturbance the
    detector will actually meet.
    """
    from formation_dfd.detection.model import AxisModel
    from formation_dfd.detection.residue import residue_figures
    from formation_dfd.synthesis.polytope import box_like

    s = settings or DesignSettings()
    say = progress or (lambda _line: None)
    rows = []
    for sigma in weights:
        for mu in mus:
            trial = replace(
                s,
                noise=sigma,
                mu=mu,
                grid=3,
                lower_bounds=False,
                quadratic=False,
                conditioning=None,
            )
            try:
                syn = synthesize_observer(polytope, trial, name=name)
            except DesignError as exc:
                rows.append({"noise_m": sigma, "mu": mu, "error": str(exc)})
                continue
            figs = residue_figures(
                syn.observer(), nominal=AxisModel(*polytope.nominal), box=box_like(polytope)
            )
            d = syn.chosen
            rows.append(
                {
                    "noise_m": sigma,
                    "mu": mu,
                    "gamma": d.solution.gamma,
                    "gain_norm": d.gain_norm,
                    "observer_poles": [[float(p.real), float(p.imag)] for p in d.poles],
                    "lambda_g": figs.lambda_g,
                    "cruise_bias_m": figs.cruise_bias_max,
                    "corner_rms_m": figs.corner_rms,
                    "noise_window_rms_quantile_m": figs.noise.window_rms_quantile,
                    "required_threshold_m": figs.required_threshold,
                    "required_fault_bound_m_s2": figs.required_fault_bound,
                }
            )
            say(f"  σ_n = {sigma:g} m, μ = {mu:g}: D_min = {figs.required_fault_bound:.3g} m/s²")
    scored = [r for r in rows if "required_fault_bound_m_s2" in r]
    if not scored:
        raise DesignError(
            f"design {name!r}: no (noise, mu) of the selection gave a certified design; "
            "widen the polytope's margins or give --noise and --mu"
        )
    best = min(scored, key=lambda r: r["required_fault_bound_m_s2"])
    final = synthesize_observer(
        polytope, replace(s, noise=best["noise_m"], mu=best["mu"]), name=name
    )
    return FaultSensitiveSelection(
        synthesis=final,
        candidates=tuple(rows),
        chosen_noise=float(best["noise_m"]),
        chosen_mu=float(best["mu"]),
    )
