"""scripts/glr_bias_study.py (docs/detection.md, D14): its tests are the ones it says they are.

The study's ``plain`` test must be the GLR that ``paper`` flies, or its table compares the
alternatives with something else: it calls the loop's own update (``glr_push``), so the first
test checks what the script adds around it (the restart after a gap). Its ``projected`` test
must remove a constant, which is the whole point of it: held to the closed form of a constant's
G, computed apart from either.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from formation_dfd.onboard.evaluation import acceleration_signature, glr_series
from formation_dfd.scenarios import load_scenario
from formation_dfd.simulation.detector_tables import build_detectors

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "glr_bias_study.py"


@pytest.fixture(scope="module")
def study(load_script):
    return load_script(SCRIPT)


@pytest.fixture(scope="module")
def signature():
    """The followers' watchers' signature of ``paper`` (1 s at 10 ms)."""
    sc = load_scenario("paper")
    tables = build_detectors(sc, sc.formation_graph())
    row = int(tables.design_of[2, tables.vclass[1]])  # vehicle 3 watching vehicle 2
    return acceleration_signature(tables.chains[row], 100, sc.dt)


def test_the_plain_test_is_the_glr_paper_flies(study, signature):
    rng = np.random.default_rng(7)
    r = 0.01 * rng.standard_normal((1500, 2)) + np.array([0.096, 0.0])
    r[600:640] = np.nan  # a pair not watched for 0.4 s: both tests restart
    ours = study.glr(r, signature, 0)
    theirs, _ = glr_series(r, signature)
    # The same sums in the same order: equal to rounding.
    np.testing.assert_allclose(ours, theirs, rtol=1e-12, atol=1e-15, equal_nan=True)


def test_a_constant_sets_the_plain_level_and_the_projection_removes_it(study, signature):
    b = 0.096  # m, the followers' cruise bias along the direction of travel (D14)
    r = np.tile([b, 0.0], (400, 1))
    plain = study.glr(r, signature, 0)
    projected = study.glr(r, signature, study.BIAS_WINDOW)
    closed_form = b * signature.sum() / np.sqrt(np.sum(signature**2))  # b C_M / √E_M
    # Past the horizon every onset is tested; C_q/√E_q grows with q for this positive,
    # increasing signature, so the maximum is the full horizon's: the closed form to rounding.
    assert plain[-1] == pytest.approx(closed_form, rel=1e-12)
    assert closed_form == pytest.approx(0.79, abs=0.01)  # the plateau D14 reads off the runs
    # Projected: a constant is in the null hypothesis, its G is rounding (sums of ~1e2 terms
    # of ~1e-2 m: 1e-12 m is far below the 1e-3 m any threshold is).
    assert np.max(np.abs(projected[150:])) < 1e-12
    # A step of 2 m/s² at sample 300 on top of it stands out of the projected test.
    step = r.copy()
    step[300:] += 2.0 * np.column_stack([signature[:100], np.zeros(100)])[:100]
    assert study.glr(step, signature, study.BIAS_WINDOW)[399] > 0.5


def test_the_components_split_the_residue_along_and_across_the_plan(study):
    rng = np.random.default_rng(3)
    r = rng.standard_normal((50, 2))
    heading = rng.uniform(-np.pi, np.pi, 50)
    n = 0.7 * np.column_stack([np.cos(heading), np.sin(heading)])  # any speed: only its direction
    along, cross = study.components(r, n)
    # Independent: the rotation by −heading, done with complex numbers.
    turned = (r[:, 0] + 1j * r[:, 1]) * np.exp(-1j * heading)
    np.testing.assert_allclose(along[:, 0], turned.real, atol=1e-12)
    np.testing.assert_allclose(cross[:, 0], turned.imag, atol=1e-12)
    assert not along[:, 1].any() and not cross[:, 1].any()  # one-axis tests


def test_the_plan_nominal_is_the_plan_velocity_once_the_lags_settle(study):
    sc = load_scenario("paper")
    path = sc.path()
    cumulative = np.asarray(path.cumulative, float)
    dt = sc.dt
    # A vehicle flying the first leg of the square at the plan's speed, from 10 m to 60 m.
    t = np.arange(0.0, 50.0, dt)
    a, b = np.asarray(path.vertices[0], float), np.asarray(path.vertices[1], float)
    u = (b - a) / np.hypot(*(b - a))
    xy = a + (10.0 + sc.trajectory.speed * t)[:, None] * u
    nominal = study.plan_nominal(xy, sc, path, cumulative, float(cumulative[-1]), dt)
    # Two first-order lags (τ_n = 1.5 s, τ_v = 1 s) from zero: after 20 s both are within
    # e^(−20/1.5) ≈ 2e-6 of the input, so 1e-4 m/s is loose.
    np.testing.assert_allclose(nominal[-1], sc.trajectory.speed * u, atol=1e-4)
