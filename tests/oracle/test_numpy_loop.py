"""The compiled fleet loop against its independent plain-NumPy reference (oracle/numpy_loop.py).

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

from formation_dfd.onboard.detector import ROLE_HOVER, ROLE_LEADER
from formation_dfd.oracle.numpy_loop import (
    links_in_range,
    noise_slots,
    onboard_beliefs,
    simulate_reference,
    simulate_scenario_reference,
    wrap_angle,
)
from formation_dfd.results.result import SimulationResult
from formation_dfd.scenarios import load_scenario
from formation_dfd.scenarios.schema import Scenario
from formation_dfd.simulation.engine import prepare, simulate
from formation_dfd.simulation.kernel import STATUS_NAN
from formation_dfd.trajectories.path import reference
from formation_dfd.vehicle.dynamics import P_CX, P_CY, P_CZ, P_MASS

ATOL = 1e-9  # m, rad, N, m/s: floating-point differences only (module docstring)
SEED = 11


@pytest.fixture(scope="module")
def paper() -> Scenario:
    return load_scenario("paper")


def assert_same_traces(fast: SimulationResult, ref: SimulationResult, stop: int | None = None):
    """Every recorded array (its first ``stop`` samples) equal: integers and flags exactly,
    the rest to ATOL (NaN where the other has NaN)."""
    for f in fields(fast.traces):
        a, b = getattr(fast.traces, f.name)[:stop], getattr(ref.traces, f.name)[:stop]
        assert a.shape == b.shape, f.name
        if a.dtype.kind in "biu":  # links, watched, alarmed, role
            np.testing.assert_array_equal(a, b, err_msg=f.name)
        elif f.name == "heading":  # an angle: compare across the ±π cut
            np.testing.assert_allclose(wrap_angle(a - b), 0.0, rtol=0, atol=ATOL)
        else:
            np.testing.assert_allclose(a, b, rtol=0, atol=ATOL, err_msg=f.name)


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
    assert_same_traces(fast, ref)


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


def test_noise_slots_skip_links_out_of_range():
    # A sensed vehicle beyond the sensing range returns nothing: no range or bearing drawn.
    due = np.array([False, False, False, False, True])
    links = np.array([[-1, -1], [0, -1], [0, 1]])
    state = np.zeros((3, 12))
    state[:, 0] = [0.0, 1.0, 3.0]  # vehicle 2 is 3 m from 0 and 2 m from 1
    in_range = links_in_range(state, links, 2.0)  # exactly at the range: in range
    assert in_range.tolist() == [[False, False], [True, False], [False, True]]
    slots = noise_slots(due, links, in_range)
    assert slots[:, 6:].tolist() == [
        [False, False, False, False],
        [True, True, False, False],
        [False, False, True, True],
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


@pytest.mark.slow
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


# --------------------------------------------------------------------------- detectors
#
# With detection on, the runs also take discrete decisions: an alarm is the first step at
# which an rms reaches J_th, and its recovery rewrites the graph. Rounding (at most 1.1e-13 m
# in the rms and 1.9e-13 m in the residues of these runs, well inside ATOL) can only move a
# crossing by a step if the rms passes within that of J_th, so
# each test checks, besides the events, that every alarm's rms exceeds its J_th by
# CROSSING_MARGIN: the exact comparison of the events (and of the traces after them) is then
# sound, and a scenario that would make it fragile is named as such instead of flaking.

CROSSING_MARGIN = 1e3 * ATOL  # m; the smallest excess in these runs is 1.6e-4 m (seed 11)
DETECTING = {"enabled": True, "thresholds": "analytic", "evaluation": "rms"}


def assert_same_detection(scenario: Scenario, seed: int = SEED):
    """Kernel and reference agree on every trace up to the first alarm, on the alarms (ids,
    step, axis exactly; rms and J_th to ATOL) and recoveries (exactly), and then on the whole
    run. Returns both results."""
    fast = simulate(scenario, seed=seed)
    ref = simulate_scenario_reference(scenario, seed=seed)
    assert (fast.status, ref.status) == ("complete", "complete")
    assert fast.detection is not None and ref.detection is not None
    fa, ra = fast.detection.alarms, ref.detection.alarms
    first = min((a.time_s for a in fa + ra), default=math.inf)
    # Up to the first alarm the runs are the same arithmetic: residues, rms, everything.
    stop = int(np.searchsorted(fast.time, first - 1e-9))
    assert_same_traces(fast, ref, stop=stop)
    for a in fa:
        assert a.rms_m - a.threshold_m > CROSSING_MARGIN, (
            f"alarm {a} passes J_th by less than {CROSSING_MARGIN:g} m: choose another seed"
        )
    key = [(a.watcher, a.watched, a.time_s, a.axis) for a in fa]
    assert key == [(a.watcher, a.watched, a.time_s, a.axis) for a in ra]
    for a, b in zip(fa, ra, strict=True):
        assert a.channel == b.channel and abs(a.rms_m - b.rms_m) <= ATOL
        # J_th is a table entry, the same number; the plan channel's is computed where the
        # watched vehicle is (exp of its arc past a corner: libm and NumPy differ by an ulp).
        assert a.threshold_m == b.threshold_m or (
            a.channel == "plan" and abs(a.threshold_m - b.threshold_m) <= ATOL
        )
    assert fast.detection.recoveries == ref.detection.recoveries
    assert fast.detection.alarms_lost == 0
    # The same decisions at the same steps: the rest of the run is the same arithmetic again.
    assert_same_traces(fast, ref)
    return fast, ref


@pytest.mark.slow
def test_paper_detection_agrees(paper):
    # The paper's experiment to 10 s after t_f = 150 s: the watchers of the faulty vehicles 2
    # and 6 raise their alarms and re-link past them (3 follows 1, 7 follows 5), and the faulty
    # vehicles' own detectors, on their wrong navigation, raise theirs about healthy ones.
    fast, _ = assert_same_detection(paper.override(duration=160.0, detection=DETECTING))
    pairs = {(a.watcher, a.watched) for a in fast.detection.alarms}
    assert {(3, 2), (7, 6)} <= pairs
    follows = {(r.vehicle, r.dropped): r.follows for r in fast.detection.recoveries}
    assert follows[(3, 2)] == (1,) and follows[(7, 6)] == (5,)


def string_with_fault(paper: Scenario, vehicle: int, **detection) -> Scenario:
    """Five vehicles for 30 s, a hardover of motor 1 on ``vehicle`` at 20 s."""
    return paper.override(
        n_vehicles=5,
        duration=30.0,
        faults=[{"vehicle": vehicle, "time": 20.0, "kind": "hardover", "motor": 1}],
        detection={**DETECTING, **detection},
    )


@pytest.mark.parametrize("faulty", [2, 3])
def test_watched_only_slot_agrees(paper, faulty):
    # Vehicle 4 follows 3 and also watches 2 (gain 0: sensed, watched, not followed). A fault
    # on 2: 4's alarm about it re-links nothing (2 becomes a suspect). A fault on 3: 4 drops 3
    # and follows 2 in the slot that already watched it, its detector running on.
    fast, _ = assert_same_detection(string_with_fault(paper, faulty, watch={"4": [3, 2]}))
    tr = fast.traces
    # 0-based: 4 watches 3 and 2, and follows only 3. No spare slot: a recovery frees the
    # alarmed vehicle's slot first, and in a string its predecessors are one vehicle.
    assert tr.watched[0, 3].tolist() == [2, 1]
    assert tr.links[0, 3].tolist() == [2, -1]
    by_4 = [a.watched for a in fast.detection.alarms if a.watcher == 4]
    recoveries_4 = [r for r in fast.detection.recoveries if r.vehicle == 4]
    if faulty == 2:
        assert 2 in by_4 and not recoveries_4
    else:
        assert by_4[0] == 3 and recoveries_4[0].follows == (2,)
        after = fast.time >= recoveries_4[0].time_s
        assert (tr.links[after, 3, 1] == 1).all()  # now followed, in the same slot
        assert np.isfinite(tr.residue[after, 3, 1]).all()  # no restart: no NaN gap


@pytest.mark.parametrize("orphan", ["hover", "lead"])
def test_sensing_range_and_safe_action_agree(paper, orphan):
    # A sensing range of 1.8 m (the string flies 1 m apart, 1.55 m at most in the start-up):
    # when 3 drops the faulty 2, its candidate 1 is 2 m away, out of range, and 3 flies the
    # safe action. The runaway 2 also leaves its sensors' range: out of range, no relative
    # sample and no random number drawn, in both implementations.
    sensing = 1.8
    # Without the own-consistency check: with it, 2 would stop 1 s after its fault instead of
    # running away (test_safe_action_after_the_hold_agrees covers that).
    fast, _ = assert_same_detection(
        string_with_fault(paper, 2, sensing_range=sensing, orphan=orphan, self_check_limit=0.0)
    )
    by_3 = next(r for r in fast.detection.recoveries if r.vehicle == 3)
    assert (by_3.dropped, by_3.outcome, by_3.follows) == (2, "orphan_out_of_range", ())
    after = fast.time > by_3.time_s
    role = fast.traces.role[after, 2]
    assert (role == (ROLE_HOVER if orphan == "hover" else ROLE_LEADER)).all()
    if orphan == "lead":
        # 3 takes the lead at its own slot of the plan: the reference 2 s late (depth 2 × ρ*
        # 1 m at 1 m/s), which is also its recorded target.
        lag = prepare(string_with_fault(paper, 2)).ref_lag
        assert lag.tolist() == [0.0, 1.0, 2.0, 3.0, 4.0]
        late, _ = reference(paper.path(), fast.time[after] - lag[2])
        np.testing.assert_allclose(fast.traces.target[after, 2], late, rtol=0, atol=ATOL)
    # With "hover", the healthy 4 and 5 fly on through the hovering 3 (0.034 m at 23.3 s,
    # 0.019 m at 24.5 s) and 5 through 4 (0.013 m at 26.6 s): their plan feed-forward
    # (0.48 rad of pitch at 1 m/s) outweighs κ_i h_i until the spacing error is ≈ 4 m. The
    # summary flags it (below_safety); the two implementations agree on it.
    # Some sensed vehicle was beyond the range at a recorded sample (the draws were skipped).
    tr = fast.traces
    j = np.where(tr.links >= 0, tr.links, 0)
    rows = np.arange(len(fast.time))[:, None, None]
    gap = tr.state[rows, j, :2] - tr.state[:, :, None, :2]
    assert ((tr.links >= 0) & (np.hypot(gap[..., 0], gap[..., 1]) > sensing)).any()


ONBOARD_ERRORS = {
    "mass_error": 0.1,
    "drag_error": -0.2,
    "motor_gain_error": 0.05,
    "vehicles": {"3": {"mass_error": -0.1}},
}


def test_onboard_beliefs_follow_the_scenario(paper):
    # What the reference reads back from the packed inputs, against [onboard_model] itself:
    # the uniform errors on every vehicle but 3, whose override replaces all three (its drag
    # and motor gain are exact). Without errors, exactly the plant and a gain of exactly 1.
    plant = paper.vehicle.as_array()
    params, gain = onboard_beliefs(prepare(paper.override(onboard_model=ONBOARD_ERRORS)))
    expected = np.tile(plant, (paper.n_vehicles, 1))
    expected[:, P_MASS] *= 1.0 + 0.1
    expected[:, [P_CX, P_CY, P_CZ]] *= 1.0 - 0.2
    expected[2] = plant
    expected[2, P_MASS] *= 1.0 - 0.1
    # rtol: a few ulp (the gain is read back as a ratio of two rounded coefficients).
    np.testing.assert_allclose(params, expected, rtol=1e-15, atol=0)
    np.testing.assert_allclose(gain, np.where(np.arange(9) == 2, 1.0, 1.05), rtol=1e-15, atol=0)
    params, gain = onboard_beliefs(prepare(paper))
    np.testing.assert_array_equal(params, np.tile(plant, (paper.n_vehicles, 1)))
    np.testing.assert_array_equal(gain, 1.0)


@pytest.mark.slow
def test_onboard_model_errors_agree(paper):
    # The paper's experiment (9 vehicles, hardovers on 2 and 6) with onboard models that differ
    # from the plant: believed mass, drag and motor gain reach guidance (plan feed-forward),
    # autopilot (hover trim) and the navigation prediction. Faults at 30 s, not 150 s, to keep
    # the reference short (40 s of flight). The errors are large for this buoyant vehicle
    # (F_B = 82 % of M g): ±10 % of mass is ±55 % of the net weight the feed-forward and the
    # trim divide by, so vehicle 3 flies about 1 m low and overtakes 2; both still agree.
    hardovers = [{"vehicle": v, "time": 30.0, "kind": "hardover", "motor": 1} for v in (2, 6)]
    # The own-consistency check off: a 10 % error in the believed mass is a model that does not
    # hold, which the IMU's check sees at once (every vehicle would suspect itself).
    exact_model = paper.override(
        duration=40.0, faults=hardovers, detection={"self_check_limit": 0.0}
    )
    fast, _ = assert_same_detection(exact_model.override(onboard_model=ONBOARD_ERRORS))
    follows = {(r.vehicle, r.dropped): r.follows for r in fast.detection.recoveries}
    assert follows[(3, 2)] == (1,) and follows[(7, 6)] == (5,)
    # The agreement means something: the errors move the flight far beyond ATOL (measured:
    # 8.5 m in the estimates before the faults), so a reference that ignored them would fail.
    exact = simulate(exact_model, seed=SEED)
    before = fast.time < 30.0
    gap = np.max(np.abs(fast.traces.estimate[before] - exact.traces.estimate[before]))
    assert gap > 1e6 * ATOL


def test_scheduled_relink_with_detection_agrees(paper):
    # A scheduled re-link (recovery off) moves 3's slot from 2 (a follower) to 1 (the leader):
    # the slot's detector restarts with the leader class's J_th. The kernel once kept the old
    # pair's J_th in the slot (0.1697 m instead of 0.1847 m).
    scenario = paper.override(
        n_vehicles=4,
        duration=30.0,
        faults=[{"vehicle": 2, "time": 20.0, "kind": "hardover", "motor": 1}],
        relinks=[{"time": 20.5, "vehicle": 3, "sense": [1]}],
        detection={**DETECTING, "recovery": False},
    )
    fast, _ = assert_same_detection(scenario)
    tables = fast.detection.tables
    after = fast.time >= 20.5
    assert (fast.traces.watched[after, 2, 0] == 0).all()
    assert (fast.traces.threshold[after, 2, 0] == tables.threshold(3, 1)).all()
    assert tables.threshold(3, 1) != tables.threshold(3, 2)


def test_recovery_in_a_dag_agrees(paper):
    # Vehicle 4 follows 2 and 3 (k = 1/2 each); a fault on 2: 4 drops it and takes 2's own
    # predecessor 1 in the freed slot, following 1 and 3 with k = 1/2.
    scenario = string_with_fault(paper, 2).override(graph={"links": {"4": [2, 3]}})
    fast, _ = assert_same_detection(scenario)
    by_4 = next(r for r in fast.detection.recoveries if r.vehicle == 4)
    assert (by_4.dropped, by_4.outcome, by_4.follows) == (2, "recovered", (1, 3))


def test_recovery_refusing_a_cycle_agrees(paper):
    # Scheduled re-links make 4 follow 1 and then 2 follow 4 (3 still follows 2). When 4
    # fails, 2's only candidate is 4's mission predecessor 3, which follows 2: the link would
    # close a cycle, is refused in the loop, and 2 flies its slot ("orphan_cycle").
    scenario = string_with_fault(paper, 4).override(
        relinks=[
            {"time": 5.0, "vehicle": 4, "sense": [1]},
            {"time": 6.0, "vehicle": 2, "sense": [4]},
        ]
    )
    fast, _ = assert_same_detection(scenario)
    by_2 = next(r for r in fast.detection.recoveries if r.vehicle == 2)
    assert (by_2.dropped, by_2.outcome, by_2.follows) == (4, "orphan_cycle", ())
    assert fast.traces.role[-1, 1] == ROLE_LEADER  # the default safe action: its own slot


def test_a_watcher_with_its_own_design_agrees(paper):
    # Vehicle 3 runs the type-2 followers' design (its own chain and analytic J_th), the others
    # the default: after 2's fault, 3 re-links to the leader and runs the leader's design there.
    scenario = string_with_fault(paper, 2, watcher_design={"3": "followers_type2"})
    fast, _ = assert_same_detection(scenario)
    tables = fast.detection.tables
    assert tables.design_labels == ("leader", "followers", "followers_type2")
    assert tables.design_of[2].tolist() == [0, 2] and tables.design_of[3].tolist() == [0, 1]
    assert tables.threshold(3, 2) == tables.analytic[2] != tables.threshold(4, 3)
    by_3 = next(r for r in fast.detection.recoveries if r.vehicle == 3)
    assert by_3.follows == (1,)


def test_self_check_agrees(paper):
    # Without an IMU, the faulty 2 of a five-vehicle string suspects itself ~5 s after its
    # hardover (its GPS innovations grow): it stops following and flies the plan at once (no
    # hold); both loops log it at one step.
    scenario = string_with_fault(
        paper, 2, self_check_limit=4.0, suspect_hold=0.0, suspect_action="lead"
    ).override(duration=30.0, sensors={"imu": {"enabled": False}})
    fast, _ = assert_same_detection(scenario)
    assert [r.vehicle for r in fast.detection.recoveries if r.outcome == "self_suspect"] == [2]


def test_safe_action_after_the_hold_agrees(paper):
    # With the IMU of `paper`, the faulty 2 suspects itself one step after its hardover at
    # 20 s (its measured acceleration against its commanded one: the IMU measures the step of
    # 20.00 s at its end, the check reads it at the next), keeps flying its law for
    # the 1 s hold (its alarms re-link nobody), then hovers and navigates from its IMU: both
    # loops agree on every trace (the estimates included) and on the log.
    fast, _ = assert_same_detection(string_with_fault(paper, 2))
    suspect = [r for r in fast.detection.recoveries if r.outcome == "self_suspect"]
    assert [(r.vehicle, r.time_s) for r in suspect] == [(2, pytest.approx(20.01))]
    role = fast.traces.role[:, 1]
    hovering = fast.time[role == ROLE_HOVER]
    assert hovering.min() == pytest.approx(21.1)  # the first sample after 21.01 s
    assert not any(r.vehicle == 2 and r.outcome == "recovered" for r in fast.detection.recoveries)


@pytest.mark.slow
def test_plan_channel_agrees(paper):
    # The plan channel (onboard/plan_check.py) in both loops: four vehicles past the corner at
    # 100 s (its threshold allowance), vehicle 3's motor 1 stopped at 70 s; its watcher 4 finds
    # it by the plan channel and re-links past it, and both loops record the same |r|.
    scenario = paper.override(
        n_vehicles=4,
        duration=110.0,
        faults=[{"vehicle": 3, "time": 70.0, "kind": "motor_off", "motor": 1}],
        detection={"plan_check": True},
    )
    fast, _ = assert_same_detection(scenario)
    by_plan = [a for a in fast.detection.alarms if a.channel == "plan"]
    assert [(a.watcher, a.watched) for a in by_plan][:1] == [(4, 3)]
    assert np.isfinite(fast.traces.plan_residue).any()


def test_glr_evaluation_agrees(paper):
    # The GLR's G (the loop's recursion against the reference's product with the Toeplitz
    # matrix of the signature) on every sample and every alarm, its axis and step estimate.
    scenario = string_with_fault(
        paper, 2, evaluation="glr", threshold={str(v): 0.9 for v in range(1, 6)}
    )
    fast, ref = assert_same_detection(scenario)
    assert fast.detection.alarms
    for a, b in zip(fast.detection.alarms, ref.detection.alarms, strict=True):
        assert (a.size_m_s2 is None) == (b.size_m_s2 is None)
        if a.size_m_s2 is not None:
            assert abs(a.size_m_s2 - b.size_m_s2) <= ATOL
