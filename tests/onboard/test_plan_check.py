"""The plan channel (onboard/plan_check.py; docs/detection.md, D13): its recurrences against
closed forms and SciPy's filters, its corners and thresholds by hand, and in the loop."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.signal

import formation_dfd as fd
from formation_dfd.onboard.plan_check import (
    corner_arcs,
    corner_threshold,
    plan_start,
    plan_step,
)
from formation_dfd.trajectories.path import PlanarPath

DT = 0.01
TAU_V, TAU_N = 1.0, 1.5
ALPHA = -math.expm1(-DT / TAU_V)
GAIN = ALPHA / DT
BETA = -math.expm1(-DT / TAU_N)


def _run(y: np.ndarray, plan: np.ndarray, vel0: float) -> tuple[np.ndarray, np.ndarray]:
    """Residue and measured velocity of one axis over samples y (m) and plan velocities (m/s)."""
    w, n1, n2, d, p = (np.zeros(2) for _ in range(5))
    plan_start(w, n1, n2, 0, y[0], vel0, GAIN)
    r = np.empty(len(y))
    vel = np.empty(len(y))
    for k in range(len(y)):
        p[0] = plan[k]
        r[k] = plan_step(w, n1, n2, d, p, 0, y[k], ALPHA, GAIN, BETA)
        vel[k] = d[0]
    return r, vel


def test_a_ramp_at_the_plans_velocity_leaves_no_residue():
    # Started on the ramp and flying the plan's velocity: the measured velocity is the ramp's
    # (the gain (1 − e)/dt makes the discrete derivative exact for a ramp) and the nominal is
    # the plan's, so r = 0 to rounding (1e-12 m/s: sums of 1000 terms of order 1 m).
    t = np.arange(1000) * DT
    r, vel = _run(3.0 + 0.8 * t, np.full(1000, 0.8), 0.8)
    assert np.max(np.abs(vel - 0.8)) < 1e-12
    assert np.max(np.abs(r)) < 1e-12


def test_the_residue_is_the_two_filters_of_the_design():
    # Independent: SciPy's lfilter of the backward difference through L(z) minus L(z) of the
    # plan's velocity through the lag, z-transforms written from the docstring's definitions.
    rng = np.random.default_rng(4)
    n = 800
    y = np.cumsum(rng.normal(0.0, 0.01, n)) + np.arange(n) * DT
    plan = np.where(np.arange(n) < 300, 1.0, 0.4)
    r, _ = _run(y, plan, 0.0)
    e_v, e_n = 1.0 - ALPHA, 1.0 - BETA
    # Measured: d = L(z) (1 − z⁻¹)/dt y, L = (1 − e)/(1 − e z⁻¹); the start puts the low-pass
    # state at y0 − v0/gain = y0 (v0 = 0), i.e. the filters start at rest on y[0].
    diff = np.diff(y, prepend=y[0]) / DT
    meas = scipy.signal.lfilter([1.0 - e_v], [1.0, -e_v], diff)
    # Nominal: n1 = lag(plan) delayed one step (it moves after it is used), n2 = L n1.
    n1 = scipy.signal.lfilter([0.0, 1.0 - e_n], [1.0, -e_n], plan)
    nominal = scipy.signal.lfilter([1.0 - e_v], [1.0, -e_v], n1)
    # 1e-12 m/s: the same sums in another order.
    np.testing.assert_allclose(r, meas - nominal, atol=1e-12)


def test_corners_of_a_square_a_circle_and_an_open_plan():
    square = fd.load_scenario("paper").path()
    assert corner_arcs(square).tolist() == [0.0, 100.0, 200.0, 300.0]
    # The 100-gon circle turns 3.6° per vertex: no corner.
    assert corner_arcs(PlanarPath.circle(50.0, 1.0)).size == 0
    # Open: its two ends, and the 84° turn at (20, 1); the 5.7° kink at (10, 0) is none.
    open_plan = PlanarPath.waypoints([[0, 0], [10, 0], [20, 1], [20, 20]], 1.0, closed=False)
    first = 10.0 + math.hypot(10.0, 1.0)
    np.testing.assert_allclose(corner_arcs(open_plan), [0.0, first, first + 19.0], atol=1e-12)


@pytest.mark.parametrize(
    ("s", "expected"),
    [
        (98.0, 0.45),  # 2 m ahead of the corner at 100 (within 3 m): J_c
        (96.0, 0.15 + 0.30 * math.exp(-96.0 / 5.0)),  # 4 m ahead: past 0 by 96 m
        (100.0, 0.45),
        (105.0, 0.15 + 0.30 * math.exp(-1.0)),
        (150.0, 0.15 + 0.30 * math.exp(-10.0)),
        (399.0, 0.45),  # closed: the corner at 0 (= 400) is 1 m ahead
        (2.0, 0.15 + 0.30 * math.exp(-2.0 / 5.0)),  # 2 m past the corner at 0
    ],
)
def test_the_corner_allowance_by_hand(s, expected):
    arcs = np.array([0.0, 100.0, 200.0, 300.0])
    got = corner_threshold(arcs, 400.0, True, s, 0.15, 0.45, 3.0, 5.0)
    assert got == pytest.approx(expected, abs=1e-15)


def test_an_open_plan_has_no_corner_behind_its_start():
    arcs = np.array([0.0, 50.0])
    # Before the start of an open plan nothing is past; 10 m ahead of its first corner: J_v.
    assert corner_threshold(arcs, 50.0, False, -10.0, 0.15, 0.45, 3.0, 5.0) == 0.15


def _short_string(**detection) -> fd.Scenario:
    """Four vehicles, 130 s of the paper's square (one corner at 100 s), recovery off."""
    return fd.load_scenario("paper").override(
        n_vehicles=4, duration=130.0, faults=[], detection={"recovery": False, **detection}
    )


def test_in_the_loop_a_stopped_motor_is_found_by_the_plan_channel():
    # Vehicle 3's motor 1 stops at 70 s, mid-leg: its watcher 4 sees it drift back within
    # about 1.6 s by the plan channel (measured 1.6 s on seed 1: docs/detection.md D13), where
    # the paper's residue waits for the tumble. 2.5 s: the motor-off target.
    fault = fd.Fault(vehicle=3, time=70.0, kind="motor_off", motor=1)
    run = fd.simulate(_short_string().override(faults=[fault]), seed=1)
    found = [a for a in run.detection.alarms if (a.watcher, a.watched) == (4, 3)]
    assert found and found[0].channel == "plan"
    assert 0.0 < found[0].time_s - 70.0 < 2.5
    # The recorded |r| crosses the recorded threshold where the alarm says.
    tr, k = run.traces, int(np.searchsorted(run.time, found[0].time_s))
    slot = int(np.flatnonzero(tr.watched[k, 3] == 2)[0])
    assert tr.plan_residue[k + 1, 3, slot] >= tr.plan_threshold[k + 1, 3, slot]
    without = fd.simulate(
        _short_string(plan_check=False).override(faults=[fault]), seed=1
    ).detection.alarms
    late = [a.time_s for a in without if (a.watcher, a.watched) == (4, 3)]
    assert not late or late[0] > found[0].time_s


def test_in_the_loop_no_plan_alarm_without_a_fault_and_none_before_it_is_armed():
    run = fd.simulate(_short_string(), seed=2)
    assert run.detection.alarms == ()
    tr = run.traces
    # |r| is recorded where the channel runs (every watched slot), NaN elsewhere.
    live = tr.watched >= 0
    assert np.isfinite(tr.plan_residue[live][10:]).all()
    assert np.isnan(tr.plan_residue[~live]).all()
    off = fd.simulate(_short_string(plan_check=False), seed=2)
    assert np.isnan(off.traces.plan_residue).all()
    # The channel is beside Eq. (13)'s residue, not in it: the same residues either way.
    np.testing.assert_array_equal(off.traces.residue, tr.residue)
