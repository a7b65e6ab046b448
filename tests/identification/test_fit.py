"""Identification of the simplified model of Eq. (1): the fit, its refusals, and a paper run.

The reference data are produced independently of the module: the second-order ODE is
integrated with DOP853 at tight tolerances, segment by segment between the kinks of a
piecewise-linear ramp-and-turn input, so the data are exact to ~1e-11 m.
"""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest
from scipy import signal
from scipy.integrate import solve_ivp

from formation_dfd.identification import (
    PAPER_OMEGA_XI,
    FitResult,
    fit_second_order,
    identify_fleet,
    identify_scenario,
    in_polytope,
    second_order_response,
)
from formation_dfd.scenarios import load_scenario
from formation_dfd.workflows.identify import identify

OMEGA, XI = 0.4, 0.9  # rad/s, 1: the known system
DT = 0.1  # s, the sampling of the simulator's traces
BREAKS = (0.0, 5.0, 60.0, 120.0, 150.0)  # s, kinks of the input
T = np.arange(round(BREAKS[-1] / DT)) * DT


def ramp_and_turn(t: np.ndarray) -> np.ndarray:
    """(n, 2) input, m: at rest, then east at 1 m/s from 5 s, a 90° turn north at 60 s, stop."""
    t = np.asarray(t, dtype=float)
    return np.stack((np.clip(t - 5.0, 0.0, 55.0), np.clip(t - 60.0, 0.0, 60.0)), axis=-1)


def exact_response(
    omega: float, xi: float, q0: tuple[tuple[float, float], ...] = ((0.0, 0.0), (0.0, 0.0))
) -> np.ndarray:
    """Position (n, 2), m, of ẍ = ω²(u − x) − 2ξω ẋ from the states q0 (per axis: x, ẋ)."""
    out = np.empty((T.size, 2))
    for axis in range(2):

        def rhs(s: float, q: np.ndarray, axis: int = axis) -> list[float]:
            u = ramp_and_turn(np.array([s]))[0, axis]
            return [q[1], -(omega**2) * q[0] - 2 * xi * omega * q[1] + omega**2 * u]

        q = np.array(q0[axis], dtype=float)
        for a, b in itertools.pairwise(BREAKS):
            sel = (T >= a - 1e-9) & (T < b - 1e-9) if b < BREAKS[-1] else (T >= a - 1e-9)
            kw = {"method": "DOP853", "rtol": 1e-12, "atol": 1e-12}
            out[sel, axis] = solve_ivp(rhs, (a, b), q, t_eval=T[sel], **kw).y[0]
            q = solve_ivp(rhs, (a, b), q, **kw).y[:, -1]
    return out


@pytest.fixture(scope="module")
def clean() -> tuple[np.ndarray, np.ndarray]:
    return ramp_and_turn(T), exact_response(OMEGA, XI)


# ---------------------------------------------------------------------------- the model
def test_response_matches_lsim() -> None:
    """The first-order-hold simulation equals scipy's lsim (same discretisation)."""
    u = ramp_and_turn(T)
    lti = signal.lti([OMEGA**2], [1.0, 2 * XI * OMEGA, OMEGA**2])
    ref = np.column_stack([signal.lsim(lti, u[:, k], T)[1] for k in (0, 1)])
    ours = second_order_response(T, u, OMEGA, XI, y0=[0.0, 0.0])
    assert np.max(np.abs(ours - ref)) < 1e-9


def test_response_matches_ode_with_initial_state() -> None:
    q0 = ((1.5, -0.2), (-0.7, 0.4))
    ref = exact_response(OMEGA, XI, q0)
    ours = second_order_response(T, ramp_and_turn(T), OMEGA, XI, y0=[1.5, -0.7], v0=[-0.2, 0.4])
    # FOH is exact for an input linear between samples: only the ODE tolerance remains.
    assert np.max(np.abs(ours - ref)) < 1e-8


def test_single_axis_shape() -> None:
    u = ramp_and_turn(T)[:, 0]
    assert second_order_response(T, u, OMEGA, XI).shape == u.shape


# ---------------------------------------------------------------------------- the fit
def test_recovers_known_system_noise_free(clean: tuple[np.ndarray, np.ndarray]) -> None:
    u, y = clean
    fit = fit_second_order(T, u, y, v0=[0.0, 0.0])
    assert isinstance(fit, FitResult)
    assert fit.omega == pytest.approx(OMEGA, rel=1e-6)
    assert fit.xi == pytest.approx(XI, rel=1e-6)
    assert fit.rmse < 1e-8
    assert fit.r2 == pytest.approx(1.0, abs=1e-12)
    assert fit.r2_tracking == pytest.approx(1.0, abs=1e-12)
    assert fit.success and not fit.at_bound
    assert fit.ramp_lag == pytest.approx(2 * XI / OMEGA, rel=1e-6)
    assert (fit.n_samples, fit.n_axes) == (T.size, 2)


def test_recovers_known_system_with_fitted_velocity() -> None:
    """Initial velocity unknown: fitted by variable projection along with (ω, ξ)."""
    q0 = ((0.0, 0.6), (0.0, -0.3))
    y = exact_response(OMEGA, XI, q0)
    fit = fit_second_order(T, ramp_and_turn(T), y)
    assert fit.omega == pytest.approx(OMEGA, rel=1e-6)
    assert fit.xi == pytest.approx(XI, rel=1e-6)
    assert fit.velocity0 == pytest.approx((0.6, -0.3), abs=1e-6)


def test_recovers_from_a_far_start(clean: tuple[np.ndarray, np.ndarray]) -> None:
    u, y = clean
    fit = fit_second_order(T, u, y, v0=[0.0, 0.0], initial=(3.0, 0.1))
    assert fit.omega == pytest.approx(OMEGA, rel=1e-6)
    assert fit.xi == pytest.approx(XI, rel=1e-6)


def test_recovers_with_noise(clean: tuple[np.ndarray, np.ndarray]) -> None:
    """σ = 5 cm white noise on the positions.

    Over 20 seeds the relative error of ω and ξ had a standard deviation of 0.23 %; 2 % is
    about nine of those, so the test fails only if the estimator is biased.
    """
    u, y = clean
    sigma = 0.05  # m
    rng = np.random.default_rng(12345)
    noisy = y + rng.normal(0.0, sigma, y.shape)
    fit = fit_second_order(T, u, noisy, v0=[0.0, 0.0])
    assert fit.omega == pytest.approx(OMEGA, rel=0.02)
    assert fit.xi == pytest.approx(XI, rel=0.02)
    assert fit.rmse == pytest.approx(sigma, rel=0.1)  # the residual is the noise


@pytest.mark.parametrize(
    ("t", "u", "y", "match"),
    [
        (T[:-1], ramp_and_turn(T), ramp_and_turn(T), "samples but t has"),
        (T, ramp_and_turn(T), ramp_and_turn(T)[:-1], "y has shape"),
        (T, ramp_and_turn(T), ramp_and_turn(T)[:, :1], "y has shape"),
        (T[:5], ramp_and_turn(T[:5]), ramp_and_turn(T[:5]), "at least 10 samples"),
        (T**1.01, ramp_and_turn(T), ramp_and_turn(T), "uniform step"),
        (T[::-1], ramp_and_turn(T), ramp_and_turn(T), "uniform step"),
        (T.reshape(-1, 1), ramp_and_turn(T), ramp_and_turn(T), "one-dimensional"),
        (T, np.zeros((T.size, 2, 1)), np.zeros((T.size, 2, 1)), "n_axes"),
    ],
)
def test_refuses_bad_shapes(t: np.ndarray, u: np.ndarray, y: np.ndarray, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        fit_second_order(t, u, y)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("which", ["t", "u", "y"])
def test_refuses_non_finite(bad: float, which: str, clean: tuple[np.ndarray, np.ndarray]) -> None:
    signals = {"t": T.copy(), "u": clean[0].copy(), "y": clean[1].copy()}
    signals[which][37] = bad
    with pytest.raises(ValueError, match=rf"{which} is not finite \(first at sample 37\)"):
        fit_second_order(signals["t"], signals["u"], signals["y"])


def test_refuses_bad_velocity_and_guess(clean: tuple[np.ndarray, np.ndarray]) -> None:
    u, y = clean
    with pytest.raises(ValueError, match="one value per axis"):
        fit_second_order(T, u, y, v0=[0.0])
    with pytest.raises(ValueError, match="v0 must be finite"):
        fit_second_order(T, u, y, v0=[0.0, math.nan])
    with pytest.raises(ValueError, match="omega must be a finite number > 0"):
        fit_second_order(T, u, y, initial=(-1.0, 0.5))
    with pytest.raises(ValueError, match="xi must be a finite number > 0"):
        second_order_response(T, u, 0.4, math.nan)


def test_polytope_membership() -> None:
    assert in_polytope(0.35, 0.85)
    assert in_polytope(0.28, 0.68) and in_polytope(0.42, 1.02)
    assert not in_polytope(0.43, 0.85)
    assert not in_polytope(0.35, 0.67)
    assert not in_polytope(*PAPER_OMEGA_XI[1])  # the leader lies outside (ξ = 0.32)


# ---------------------------------------------------------------------------- a paper run
@pytest.fixture(scope="module")
def paper_fits() -> list[FitResult]:
    """Printed law (A4), ideal sensors, 120 s: the start and the first leg of the square."""
    scenario = load_scenario("paper").override(duration=120.0, faults=[])
    return identify_scenario(scenario, feedforward="none", ideal=True)


def test_paper_run_sanity(paper_fits: list[FitResult]) -> None:
    assert [f.vehicle for f in paper_fits] == list(range(1, 10))
    for f in paper_fits:
        assert 0.1 < f.omega < 2.0, f
        assert 0.2 < f.xi < 3.0, f
        assert f.success and not f.at_bound, f
        # The model explains nearly all of the tracking error of the printed law.
        assert f.r2_tracking > 0.99, f
        assert f.rmse < 0.1, f  # m
    # The lag behind a ramp grows down the string as κ_i decreases (Appendix A).
    lags = [f.ramp_lag for f in paper_fits[1:]]
    assert lags[-1] > lags[0]


def test_fault_ends_the_default_window() -> None:
    scenario = load_scenario("paper").override(
        duration=40.0, faults=[{"vehicle": 2, "time": 30.0, "kind": "hardover", "motor": 1}]
    )
    from formation_dfd.simulation import simulate

    result = simulate(scenario.override(sensors={"ideal": True}), seed=0)
    fits = identify_fleet(result)
    assert all(f.t_end <= 30.0 + 1e-9 for f in fits)
    with pytest.raises(ValueError, match="holds 0 samples"):
        identify_fleet(result, t_start=35.0)


@pytest.mark.slow
def test_identification_flies_without_detectors() -> None:
    # Eq. (1) is the closed loop of a vehicle; an alarm would re-link the string mid-run. The
    # paper's own detection chain (paper-original: the own GPS corrections unreleased) is
    # tuned for the plan law: flown with the printed law and Table 1's noise, it alarms (seed
    # 2: vehicle 8 about 7 at 39 s, then about each vehicle up the string as it re-links) and
    # the fits of 7 and 8 end on their bounds.
    from formation_dfd.identification import identification_scenario
    from formation_dfd.simulation import simulate

    paper = load_scenario("paper")
    assert paper.detection.enabled
    flown = identification_scenario(paper, feedforward="none", ideal=False)
    assert not flown.detection.enabled
    chain = {
        "enabled": True,
        "gps_release": 0.0,
        "thresholds": "analytic",
        "plan_check": False,
        "evaluation": "rms",
    }
    paper_step = {"relink_blend": 0.0}  # and the paper's re-links, as paper-original
    with_detectors = simulate(flown.override(detection=chain, guidance=paper_step), seed=2)
    assert with_detectors.detection.alarms  # what the identification must not fly
    assert [f.vehicle for f in identify_fleet(with_detectors) if f.at_bound] == [7, 8]
    fits = identify_fleet(simulate(flown, seed=2))
    assert not any(f.at_bound for f in fits)


@pytest.mark.slow
def test_run_identification_writes_its_files(tmp_path) -> None:
    pytest.importorskip("matplotlib")
    lines: list[str] = []
    payload = identify(
        "paper",
        tmp_path,
        noisy_seeds=(0,),
        duration=20.0,
        progress=lines.append,
        plan_equivalent=False,  # tested in test_identification_plan_law.py, on two vehicles
    )
    # Progress: a line as each of the four settings starts and ends.
    assert len(lines) == 8 and lines[0].startswith("[1/4]") and "done in" in lines[-1]
    written = json.loads((tmp_path / "identification.json").read_text())
    assert written == json.loads(json.dumps(payload))
    assert set(written["cases"]) == {"printed_ideal", "printed_noisy", "plan_ideal", "plan_noisy"}
    first = written["cases"]["printed_ideal"]["vehicles"][0]
    assert first["vehicle"] == 1 and first["paper_omega"] == 0.65
    assert (tmp_path / "identification.png").stat().st_size > 10_000


def test_cli_handler(tmp_path, capsys) -> None:
    from formation_dfd.cli import main

    assert main(["identify", "no-such-scenario", "--out", str(tmp_path / "x")]) == 2
    assert "formation-dfd identify: error: no scenario" in capsys.readouterr().err
    assert main(["identify", "paper", "--duration", "-1"]) == 2
