"""The compiled fleet loop against its independent plain-NumPy reference (numpy_reference).

Both take the same packed inputs and seed and use the same random numbers, so they may differ
only by floating-point rounding: the reference evaluates sin/cos at every RK4 stage where the
kernel shifts them by a series, uses NumPy's ufuncs where the kernel uses libm through LLVM,
and its own vectorised path search and reference point.

Tolerance. Those differences are a few ulp per operation, ~1e-16 relative. The closed loop is
stable, so they do not grow exponentially: over the ≤ 2000 steps of these runs they add up to
at most ~2000 × 1e-16 × (state ≲ 100 m, forces ≲ 3.5 N, amplified by the PID gains ≲ 10) ≈
1e-11; the largest difference seen is 2.5e-13 (motor forces, hardover run). ATOL = 1e-9 (m,
rad, N, m/s) leaves a margin of 1e3 above that estimate, and stays far below what a real
discrepancy gives: one random number used at the wrong place, or one step of a different law,
moves the traces by the sensor noise (σ ≥ 0.01) or the control resolution (≳ 1e-4), which
``test_a_different_draw_is_seen`` checks is caught.
"""

from __future__ import annotations

import math
from dataclasses import fields

import numpy as np
import pytest

from formation_dfd.scenarios import load_scenario
from formation_dfd.scenarios.schema import Scenario
from formation_dfd.simulation.engine import prepare, simulate
from formation_dfd.simulation.kernel import STATUS_NAN
from formation_dfd.simulation.numpy_reference import (
    noise_slots,
    simulate_reference,
    simulate_scenario_reference,
    wrap_angle,
)

ATOL = 1e-9  # m, rad, N, m/s: floating-point differences only (module docstring)
SEED = 11


@pytest.fixture(scope="module")
def paper() -> Scenario:
    return load_scenario("paper")


def assert_same_run(scenario: Scenario, seed: int = SEED, user_fault=None) -> None:
    """Kernel and reference agree on the status and on every recorded array, to ATOL."""
    fast = simulate(scenario, seed=seed, user_fault=user_fault)
    ref = simulate_scenario_reference(scenario, seed=seed, user_fault=user_fault)
    assert (fast.status, fast.nan_vehicle, fast.nan_time) == (
        ref.status,
        ref.nan_vehicle,
        ref.nan_time,
    )
    np.testing.assert_array_equal(fast.time, ref.time)
    for f in fields(fast.traces):
        a, b = getattr(fast.traces, f.name), getattr(ref.traces, f.name)
        assert a.shape == b.shape, f.name
        if f.name == "links":
            np.testing.assert_array_equal(a, b)
        elif f.name == "heading":  # an angle: compare across the ±π cut
            np.testing.assert_allclose(wrap_angle(a - b), 0.0, rtol=0, atol=ATOL)
        else:
            np.testing.assert_allclose(a, b, rtol=0, atol=ATOL, err_msg=f.name)


def test_vector_draw_is_the_scalar_sequence():
    # The reference draws one vector per step where the kernel makes scalar calls.
    a, b = np.random.default_rng(5), np.random.default_rng(5)
    scalars = np.array([a.standard_normal() for _ in range(1000)])
    np.testing.assert_array_equal(scalars, b.standard_normal(1000))


def test_noise_slots_follow_the_kernel_order():
    due = np.array([True, True, False, True, True])  # gps, sonar, tilt, compass, relative
    links = np.array([[-1, -1], [0, -1], [0, 1]])
    slots = noise_slots(due, links)
    own = [True, True, True, False, False, True]
    assert slots.tolist() == [
        [*own, False, False, False, False],
        [*own, True, True, False, False],
        [*own, True, True, True, True],
    ]


def test_ideal_sensors_agree(paper):
    assert_same_run(paper.override(sensors={"ideal": True}, faults=[], duration=20.0))


def test_noisy_sensors_agree(paper):
    assert_same_run(paper.override(n_vehicles=4, faults=[], duration=20.0))


def test_hardover_agrees(paper):
    scenario = paper.override(
        n_vehicles=4,
        duration=15.0,
        faults=[{"vehicle": 2, "time": 5.0, "kind": "hardover", "motor": 1}],
    )
    assert_same_run(scenario)


def test_relink_agrees(paper):
    scenario = paper.override(
        n_vehicles=4,
        duration=10.0,
        faults=[],
        relinks=[{"time": 5.0, "vehicle": 3, "sense": [1]}],
    )
    assert_same_run(scenario)


def test_circle_agrees(paper):
    # 720 chords: the followers' path projection searches a window around its hint.
    scenario = paper.override(
        n_vehicles=4, faults=[], duration=15.0, trajectory={"kind": "circle", "radius": 30.0}
    )
    assert_same_run(scenario)


@pytest.mark.parametrize("window", [2.0, 0.0])
def test_corner_and_open_end_agree(paper, window):
    # A short open path: the followers' feed-forward ramps through a corner (the windowed plan
    # attitude, or its plain segment steps) and vanishes past the end, all within 25 s.
    scenario = paper.override(
        n_vehicles=4,
        faults=[],
        duration=25.0,
        trajectory={"kind": "waypoints", "points": [[0.0, 0.0], [8.0, 0.0], [8.0, 8.0]]},
        guidance={"feedforward_window": window},
    )
    assert_same_run(scenario)


def test_closed_path_seam_with_many_segments_agrees(paper):
    # A closed 20 m square of 40 segments (10 per side): the windowed path search can find the
    # seam vertex on the last segment; the kernel once read the plan there as if at the end of
    # that segment (0.5 rad off on seed 5 at t = 80.7 s). 100 s takes the string round the seam.
    side, per = 20.0, 10
    corners = [(0.0, 0.0), (side, 0.0), (side, side), (0.0, side)]
    steps = [(1, 0), (0, 1), (-1, 0), (0, -1)]
    points = [
        [cx + dx * side * i / per, cy + dy * side * i / per]
        for (cx, cy), (dx, dy) in zip(corners, steps, strict=True)
        for i in range(per)
    ]
    scenario = paper.override(
        n_vehicles=5,
        faults=[],
        duration=100.0,
        trajectory={"kind": "waypoints", "points": points, "closed": True},
    )
    assert_same_run(scenario, seed=5)


def sagging_motor(t: float, nominal: float, vehicle: int, motor: int) -> float:
    """A user fault: the motor gives between 10 % and 90 % of its nominal force, N."""
    return nominal * (0.5 + 0.4 * math.cos(t))


def test_user_fault_and_two_links_agree(paper):
    # The kernel runs the function as a compiled C callback, the reference as Python; vehicle
    # 4 senses vehicles 2 and 3 (k_ij = 1/2 each).
    scenario = paper.override(
        n_vehicles=4,
        duration=10.0,
        graph={"links": {"4": [2, 3]}},
        faults=[{"vehicle": 3, "time": 2.0, "kind": "user", "motor": 2}],
    )
    assert_same_run(scenario, user_fault=sagging_motor)


def not_a_number(t: float, nominal: float, vehicle: int, motor: int) -> float:
    """A user fault that breaks the run: NaN force."""
    return math.nan


def test_nan_status_agrees(paper):
    scenario = paper.override(
        n_vehicles=4, duration=3.0, faults=[{"vehicle": 2, "time": 1.0, "kind": "user"}]
    )
    ref = simulate_reference(prepare(scenario), SEED, user_fault=not_a_number)
    assert ref.status == STATUS_NAN and ref.nan_vehicle == 1 and ref.nan_step == 101
    assert_same_run(scenario, user_fault=not_a_number)


def test_a_different_draw_is_seen(paper):
    # The tolerance separates rounding from a real discrepancy: another seed (other random
    # numbers) moves the estimates by far more than ATOL within 2 s.
    scenario = paper.override(n_vehicles=2, faults=[], duration=2.0)
    fast = simulate(scenario, seed=SEED)
    ref = simulate_reference(prepare(scenario), SEED + 1)
    assert np.max(np.abs(fast.traces.estimate - ref.traces.estimate)) > 1e6 * ATOL
