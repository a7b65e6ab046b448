"""Identification of every vehicle of a formation from its fault-free flights.

:func:`identify_fleet` fits each vehicle of one run; :func:`identify_scenario` flies a scenario
and fits it; :func:`identify_cases` runs the four settings of docs/identification.md (guidance
law printed or with the plan feed-forward, ideal or noisy sensors) and gathers the payload of
``identification.json``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from formation_dfd.errors import ScenarioError
from formation_dfd.identification.fit import FitResult, fit_second_order
from formation_dfd.identification.plan_law import (
    default_window,
    feedforward_gain,
    fit_plan_law,
    plan_feedforward,
)
from formation_dfd.identification.polytope import (
    PAPER_OMEGA_XI,
    POLYTOPE_NOMINAL,
    POLYTOPE_SPREAD,
    in_polytope,
)

if TYPE_CHECKING:
    from formation_dfd.results.result import SimulationResult
    from formation_dfd.scenarios.schema import Scenario


GUIDANCE_LAWS: dict[str, str] = {
    "none": "printed law (A4)",
    "plan": "A4 + plan feed-forward",
}
ModelInput = Literal["target", "plan-equivalent"]


# The input u of Eq. (1) a fit uses (docs/identification.md, decisions I3 and I4).
MODEL_INPUTS: dict[str, str] = {
    "target": "u = traces.target",
    "plan-equivalent": "u = traces.target + plan feed-forward / (kappa_i k_p)",
}


def identify_fleet(
    result: SimulationResult,
    t_start: float = 0.0,
    t_end: float | None = None,
    *,
    measured_velocity: bool = True,
    model_input: ModelInput = "target",
) -> list[FitResult]:
    """Fit (ω, ξ) for every vehicle of a run, ordered by id 1..n.

    Input u: ``traces.target`` (for a follower Σ_j k_ij (p_j − p*_ij) from true positions;
    for the leader its reference point), or with ``model_input="plan-equivalent"`` the
    target plus the plan feed-forward converted to metres (:func:`plan_equivalent_input`,
    decision I4). Output: the true planar position. Both planar axes are fitted jointly.

    Parameters
    ----------
    result : SimulationResult
    t_start : float
        Start of the window, s.
    t_end : float, optional
        End of the window, s. Default: the earliest fault time of the scenario (a fault
        changes the dynamics the model describes), else the end of the run.
    measured_velocity : bool
        Start the model from the recorded true velocity (default); otherwise fit it.
    model_input : {"target", "plan-equivalent"}
        The input u of Eq. (1) (:data:`MODEL_INPUTS`).

    Returns
    -------
    list of FitResult
        ``[fit of vehicle 1, ..., fit of vehicle n]``.

    Raises
    ------
    ValueError
        If the window holds fewer than 10 samples or the run stopped early (NaN) before it.
    """
    end = default_window(result, t_end)
    time = result.time
    mask = (time >= t_start - 1e-9) & (time <= end + 1e-9)
    if np.count_nonzero(mask) < 10:
        raise ValueError(
            f"window [{t_start}, {end}] s holds {np.count_nonzero(mask)} samples of the run "
            f"(need at least 10)"
        )
    if model_input not in MODEL_INPUTS:
        raise ValueError(
            f"model_input must be one of {', '.join(MODEL_INPUTS)}, got {model_input!r}"
        )
    t = time[mask]
    state = result.traces.state[mask]
    target = result.traces.target[mask]
    if model_input == "plan-equivalent":
        ff = plan_feedforward(result)[mask]
        gain = feedforward_gain(result)
    fits = []
    for v in range(result.scenario.n_vehicles):
        v0 = state[0, v, 6:8] if measured_velocity else None
        pos = state[:, v, :2]
        if model_input == "target":
            fit = fit_second_order(t, target[:, v, :], pos, v0, vehicle=v + 1)
            fit = replace(fit, r2_target=fit.r2_tracking)
        else:
            fit = fit_plan_law(
                t, target[:, v, :], ff[:, v, :], pos, float(gain[v]), v0, vehicle=v + 1
            )
        fits.append(fit)
    return fits


def identification_scenario(
    scenario: Scenario, feedforward: Literal["plan", "none"] | None = None, ideal: bool = True
) -> Scenario:
    """The fault-free variant of a scenario used for identification.

    Faults and scheduled relinks are removed, and so are the onboard detectors: Eq. (1) is the
    closed loop of a vehicle and its guidance, and a detector's alarm would re-link the string
    mid-run (the thresholds of ``paper`` are set for the plan law it flies: flown with the
    printed law, its noisy runs alarm and vehicles 7-9 then fit nothing). ``ideal`` selects
    ideal sensors (True) or the scenario's own noisy sensors (False); ``feedforward`` overrides
    the guidance law.
    """
    changes: dict[str, Any] = {
        "faults": [],
        "relinks": [],
        "sensors": {"ideal": bool(ideal)},
        "detection": {"enabled": False},
    }
    if feedforward is not None:
        changes["guidance"] = {"feedforward": feedforward}
    return scenario.override(**changes)


def identify_scenario(
    scenario: Scenario,
    seeds: Sequence[int] = (0,),
    *,
    feedforward: Literal["plan", "none"] | None = None,
    ideal: bool = True,
    t_start: float = 0.0,
    t_end: float | None = None,
    model_input: ModelInput = "target",
) -> list[FitResult]:
    """Simulate fault-free runs of a scenario and fit (ω, ξ) per vehicle.

    Parameters
    ----------
    scenario : Scenario
    seeds : sequence of int
        One run per seed. With several seeds each run is fitted on its own and the fits are
        averaged (ω, ξ and the quality figures are means over the runs, ``max_error`` the
        largest, ``omega_spread``/``xi_spread`` the sample standard deviations); with ideal
        sensors the runs are deterministic and one seed suffices.
    feedforward : {"plan", "none"}, optional
        Guidance law (default: the scenario's).
    ideal : bool
        Ideal sensors (default) or the scenario's sensor noise (Table 1).
    t_start, t_end : float
        Window, s (default: the whole run).
    model_input : {"target", "plan-equivalent"}
        The input u of Eq. (1) (:data:`MODEL_INPUTS`, decision I4).

    Returns
    -------
    list of FitResult
        Per vehicle 1..n.

    Raises
    ------
    RuntimeError
        If a run does not complete (its state became non-finite).
    """
    runs = fault_free_runs(scenario, seeds, feedforward, ideal)
    return _fit_runs(runs, (model_input,), t_start, t_end)[model_input]


def fault_free_runs(
    scenario: Scenario,
    seeds: Sequence[int],
    feedforward: Literal["plan", "none"] | None,
    ideal: bool,
) -> list[SimulationResult]:
    """One complete fault-free run per seed (:func:`identification_scenario`)."""
    from formation_dfd.simulation import simulate

    if not seeds:
        raise ValueError("seeds must hold at least one seed")
    sc = identification_scenario(scenario, feedforward=feedforward, ideal=ideal)
    runs = []
    for seed in seeds:
        result = simulate(sc, seed=int(seed))
        if result.status != "complete":
            raise RuntimeError(
                f"fault-free run of {scenario.name!r} (seed {seed}) ended with status "
                f"{result.status!r} at t = {result.nan_time} s, vehicle {result.nan_vehicle}"
            )
        runs.append(result)
    return runs


def _fit_runs(
    runs: Sequence[SimulationResult],
    model_inputs: Sequence[ModelInput],
    t_start: float = 0.0,
    t_end: float | None = None,
) -> dict[str, list[FitResult]]:
    """Per model input, the fits of each vehicle, averaged over the runs when there are several."""
    out: dict[str, list[FitResult]] = {}
    for model_input in model_inputs:
        per_run = [
            identify_fleet(r, t_start=t_start, t_end=t_end, model_input=model_input) for r in runs
        ]
        out[model_input] = averaged_fits(per_run)
    return out


def averaged_fits(per_run: Sequence[Sequence[FitResult]]) -> list[FitResult]:
    """Per vehicle, the fit of the one run or the mean over the runs (:func:`_mean_fit`)."""
    if len(per_run) == 1:
        return list(per_run[0])
    return [_mean_fit([fits[v] for fits in per_run]) for v in range(len(per_run[0]))]


def _mean_fit(fits: Sequence[FitResult]) -> FitResult:
    """Average of the fits of one vehicle over several runs."""
    first = fits[0]

    def mean(name: str) -> float:
        return float(np.mean([getattr(f, name) for f in fits]))

    return FitResult(
        omega=mean("omega"),
        xi=mean("xi"),
        rmse=mean("rmse"),
        max_error=float(max(f.max_error for f in fits)),
        r2=mean("r2"),
        r2_tracking=mean("r2_tracking"),
        velocity0=first.velocity0,
        n_samples=first.n_samples,
        n_axes=first.n_axes,
        t_start=first.t_start,
        t_end=first.t_end,
        vehicle=first.vehicle,
        success=all(f.success for f in fits),
        message=f"mean of {len(fits)} runs",
        at_bound=any(f.at_bound for f in fits),
        n_runs=len(fits),
        omega_spread=float(np.std([f.omega for f in fits], ddof=1)),
        xi_spread=float(np.std([f.xi for f in fits], ddof=1)),
        r2_target=mean("r2_target"),
        model_input=first.model_input,
    )


# ---------------------------------------------------------------------------- the report
CASES: tuple[tuple[str, Literal["plan", "none"], bool], ...] = (
    ("printed_ideal", "none", True),
    ("printed_noisy", "none", False),
    ("plan_ideal", "plan", True),
    ("plan_noisy", "plan", False),
)


# The plan runs are also fitted with the plan-equivalent input (decision I4), under these names.
EQUIVALENT_CASES: dict[str, str] = {
    "plan_ideal": "plan_equivalent_ideal",
    "plan_noisy": "plan_equivalent_noisy",
}


# Shortest run identified. The paper's string passes a change down one vehicle at a time: in a
# 2 s run vehicles 7-9 have not moved yet (R² = 0/0), at 5 s the tail's fits sit on the start
# grid; from 10 s every vehicle has moved and every fit is finite and off the search bounds.
MIN_DURATION_S = 10.0


def _require_finite(fits: Sequence[FitResult], case: str, duration: float) -> None:
    """Refuse a fit with a non-finite figure (a vehicle that did not move in the window)."""
    for f in fits:
        for key, value in f.as_dict().items():
            if isinstance(value, float) and not math.isfinite(value):
                raise ScenarioError(
                    f"duration: the {case} fit of vehicle {f.vehicle} has {key} = {value} over "
                    f"a run of {duration:g} s (the vehicle hardly moved); lengthen --duration"
                )


@dataclass(frozen=True, eq=False)
class FleetIdentification:
    """What :func:`identify_cases` found: the ``identification.json`` payload and, per
    setting of :data:`CASES`, the fits with the target as input (for the figure)."""

    payload: dict[str, Any]
    fits: dict[str, list[FitResult]]


def identify_cases(
    scenario: Scenario,
    *,
    noisy_seeds: Sequence[int] = (0, 1, 2),
    duration: float | None = None,
    progress: Callable[[str], None] | None = None,
    plan_equivalent: bool = True,
) -> FleetIdentification:
    """Identify (ω, ξ) per vehicle in four fault-free settings and compare with Sec. IV.

    Settings: guidance law printed (A4) or with the plan feed-forward, each with ideal sensors
    (one run) and with the scenario's sensor noise (one run per seed in ``noisy_seeds``,
    fits averaged). Each run is fitted over its whole duration, with the target as the input
    of Eq. (1); unless ``plan_equivalent`` is False the plan runs are fitted a second time with
    the plan-equivalent input (decision I4), reported as the cases of
    :data:`EQUIVALENT_CASES`.

    Parameters
    ----------
    scenario : Scenario
        Its faults and scheduled re-links are dropped if ``duration`` is given.
    noisy_seeds : sequence of int
        Seeds of the noisy runs.
    duration : float, optional
        Shorten (or lengthen) the runs, s (default: the scenario's duration).
    progress : callable, optional
        Called with one line of text as each setting starts and ends (the CLI prints them).
    plan_equivalent : bool
        Also fit the plan runs with the plan-equivalent input (default True; the same runs,
        nine more fits per plan setting).

    Returns
    -------
    FleetIdentification
        The JSON payload (per case, per vehicle, the fit and the paper's values) and the fits.
    """
    if duration is not None:
        scenario = scenario.override(duration=float(duration), faults=[], relinks=[])
    if scenario.duration < MIN_DURATION_S:
        raise ScenarioError(
            f"duration: {scenario.duration:g} s (--duration, else the scenario's) is too short "
            f"to identify (ω, ξ): give at least {MIN_DURATION_S:g} s, so that every vehicle "
            "of the string has moved"
        )
    cases: dict[str, Any] = {}
    equivalent: dict[str, Any] = {}
    fits_by_case: dict[str, list[FitResult]] = {}
    for k, (name, ff, ideal) in enumerate(CASES, start=1):
        seeds = (0,) if ideal else tuple(noisy_seeds)
        started = time.perf_counter()
        if progress is not None:
            progress(f"[{k}/{len(CASES)}] {name}: {len(seeds)} run(s) and fits ...")
        runs = fault_free_runs(scenario, seeds, ff, ideal)
        inputs: tuple[ModelInput, ...] = (
            ("target", "plan-equivalent") if ff == "plan" and plan_equivalent else ("target",)
        )
        fits = _fit_runs(runs, inputs)
        for fitted in fits.values():
            _require_finite(fitted, name, scenario.duration)
        if progress is not None:
            progress(f"[{k}/{len(CASES)}] {name}: done in {time.perf_counter() - started:.1f} s")
        fits_by_case[name] = fits["target"]
        cases[name] = _case_payload(ff, ideal, seeds, "target", fits["target"])
        if "plan-equivalent" in fits:
            equivalent[EQUIVALENT_CASES[name]] = _case_payload(
                ff, ideal, seeds, "plan-equivalent", fits["plan-equivalent"]
            )
    cases.update(equivalent)
    w0, z0 = POLYTOPE_NOMINAL
    payload: dict[str, Any] = {
        "scenario": scenario.name,
        "duration_s": scenario.duration,
        "model": "x(s) = w^2/(s^2 + 2 xi w s + w^2) u(s) per planar axis, unit DC gain; "
        "u = traces.target (follower: sum_j k_ij (p_j - p*_ij); leader: reference point)",
        "model_inputs": MODEL_INPUTS,
        "units": {"omega": "rad/s", "rmse": "m", "max_error": "m", "ramp_lag_s": "s"},
        "polytope": {
            "omega": [w0 * (1 - POLYTOPE_SPREAD), w0 * (1 + POLYTOPE_SPREAD)],
            "xi": [z0 * (1 - POLYTOPE_SPREAD), z0 * (1 + POLYTOPE_SPREAD)],
        },
        "paper": {str(k): {"omega": w, "xi": z} for k, (w, z) in PAPER_OMEGA_XI.items()},
        "cases": cases,
    }
    return FleetIdentification(payload=payload, fits=fits_by_case)


def _case_payload(
    ff: str, ideal: bool, seeds: Sequence[int], model_input: str, fits: Sequence[FitResult]
) -> dict[str, Any]:
    """One setting of the :func:`identify_cases` payload."""
    return {
        "guidance": GUIDANCE_LAWS[ff],
        "feedforward": ff,
        "ideal_sensors": ideal,
        "model_input": model_input,
        "seeds": list(seeds),
        "vehicles": [
            {
                **f.as_dict(),
                "paper_omega": PAPER_OMEGA_XI.get(f.vehicle or 0, (None, None))[0],
                "paper_xi": PAPER_OMEGA_XI.get(f.vehicle or 0, (None, None))[1],
                "in_polytope": in_polytope(f.omega, f.xi),
            }
            for f in fits
        ],
    }
