"""Integration: the paper's scenario flown by the compiled loop."""

import json
import math

import numpy as np
import pytest

from formation_dfd.scenarios import load_scenario
from formation_dfd.simulation import simulate
from formation_dfd.workflows.run import save_run


@pytest.fixture(scope="module")
def paper():
    return load_scenario("paper")


@pytest.fixture(scope="module")
def fault_free(paper):
    return simulate(paper.override(faults=[]), seed=0)


def test_fault_free_run_holds_spacing_on_straight_legs(fault_free):
    # Second leg, well after the corner at ~100 s and before the one at ~200 s: the feed-forward
    # law holds ρ* = 1 m to a few centimetres on a straight leg (with Table 1's noise). Seed 0
    # measures a worst follower mean of 0.063 m and a mean distance 0.009 m off 1 m; the
    # bounds add margins of about 0.03 m and 0.02 m.
    err = fault_free.spacing_error()
    t = fault_free.time
    leg = (t > 160) & (t < 195)
    straight = err[leg, 1:].mean(axis=0)
    assert np.all(straight < 0.09), straight
    distance = np.hypot(
        *(fault_free.traces.state[leg, :-1, :2] - fault_free.traces.state[leg, 1:, :2]).T
    )
    assert abs(np.mean(distance) - 1.0) < 0.03


def test_fault_free_summary_meets_the_aim(fault_free):
    stats = fault_free.summary()["formation"]["spacing_error_m"]
    assert set(stats) == {str(i) for i in range(2, 10)}
    # Issue #2 aims at a mean below 0.25 m (60–300 s, three corners). Averaged over 8 seeds the
    # followers' means are 0.10–0.11 m (docs/model.md, section 9); seed 0's worst is 0.115 m
    # (seeds 1–3: 0.108–0.117 m). The bound is that plus 0.025 m, so a regression that would
    # still meet the aim is caught.
    means = [stats[k]["mean"] for k in stats]
    assert max(means) < 0.14, means


def string_growth(scenario, seeds=range(8)):
    """Tail (vehicles 7–9) over head (vehicles 2–4): of the seed-averaged mean errors, and of
    the largest errors over all seeds."""
    stats = [simulate(scenario, seed=s).spacing_statistics() for s in seeds]
    means = np.mean([[v["mean"] for v in st.values()] for st in stats], axis=0)
    maxes = np.max([[v["max"] for v in st.values()] for st in stats], axis=0)
    return means[5:].mean() / means[:3].mean(), maxes[5:].max() / maxes[:3].max()


@pytest.mark.slow
def test_fault_free_errors_do_not_grow_down_the_string(paper):
    # Issue #2: no growth down the string, with Table 1's noise, over 8 seeds (1 s of compute).
    # Measured: mean ratio 1.05, max ratio 0.66 (the corner errors fall down the string). The
    # plan read at a point 2 m ahead (feedforward_window = 0) grows: 1.23 and 1.03. Bounds of
    # 1.15 and 0.9 sit between the two (the seeds are fixed: the runs are deterministic).
    healthy = paper.override(faults=[])
    mean_ratio, max_ratio = string_growth(healthy)
    assert mean_ratio < 1.15, mean_ratio
    assert max_ratio < 0.9, max_ratio
    # ... and the bounds do see the growth of the point read-out (decision M6).
    point_mean, point_max = string_growth(healthy.override(guidance={"feedforward_window": 0.0}))
    assert point_mean > 1.15 and point_max > 0.9, (point_mean, point_max)


def test_string_starts_straight_along_the_first_leg(paper):
    # The string starts in a line behind the plan's start, on the first leg's extension. Until
    # a follower's look-ahead point is on the first leg, the plan feed-forward is that leg's
    # (the lead-in): read from the closed square as it stands, the rear vehicles' look-ahead
    # points fell nearest to its last leg (−y) and they swung up to 4.4 m off the line. With
    # ideal sensors nothing else pushes them sideways: 5 cm is a margin on zero.
    r = simulate(paper.override(faults=[], duration=90.0, sensors={"ideal": True}))
    first_leg = r.time < 90.0
    assert np.max(np.abs(r.traces.state[first_leg, :, 1])) < 0.05


def test_leader_holds_altitude_and_speed(fault_free):
    t = fault_free.time
    leg = (t > 160) & (t < 195)
    state = fault_free.traces.state
    speed = np.hypot(state[leg, 0, 6], state[leg, 0, 7])
    # Measured on seed 0: the leader's speed 0.0007 m/s off 1 m/s, altitudes within 0.019 m
    # of z_t (seeds 1–3: 0.017–0.021 m); bounds of 0.005 m/s and 0.04 m.
    assert abs(np.mean(speed) - 1.0) < 0.005
    assert np.max(np.abs(state[t > 30, :, 2] - (-10.0))) < 0.04


def test_hardover_vehicle_diverges_and_run_goes_on(paper):
    # Without the detectors: nobody re-links and the faulty vehicles fly off.
    r = simulate(paper.override(duration=200.0, detection={"enabled": False}), seed=0)
    assert r.status == "complete"
    err = r.spacing_error()
    t = r.time
    # Before its fault vehicle 2 flies in formation: seed 0's largest error is 0.54 m, at the
    # corner (seeds 1–3 reach 0.96–1.05 m there); 0.75 m catches a doubling.
    assert np.all(err[(t > 60) & (t < 150), 1] < 0.75)
    assert err[-1, 1] > 10.0 and err[-1, 5] > 10.0
    # The stuck motor reads 3.5 N from t_f on.
    np.testing.assert_array_equal(r.traces.forces[t >= 150.0, 1, 0], 3.5)
    gone = r.summary()["faulty_vehicles"]
    assert gone["2"]["left_formation"] and gone["6"]["left_formation"]
    # Without recovery, every vehicle behind 2 chases it; the summary says so per follower.
    stats = r.summary()["formation"]["spacing_error_m"]
    assert stats["2"]["upstream_faulty"] == []
    assert stats["4"]["upstream_faulty"] == [2] and stats["9"]["upstream_faulty"] == [2, 6]


def test_after_the_relinks_no_follower_is_behind_a_faulty_vehicle():
    # Scenario paper-relink (Fig. 5): 3 senses 1 and 7 senses 5 once the faults are found.
    r = simulate(load_scenario("paper-relink"), seed=0)
    stats = r.summary()["formation"]["spacing_error_m"]
    behind = {v: s["upstream_faulty"] for v, s in stats.items() if s["upstream_faulty"]}
    assert behind == {}, behind


def test_same_seed_same_bits_other_seed_other_bits(paper):
    sc = paper.override(duration=30.0, faults=[])
    a, b, c = simulate(sc, seed=7), simulate(sc, seed=7), simulate(sc, seed=8)
    for name in ("state", "estimate", "measured", "forces", "command"):
        np.testing.assert_array_equal(getattr(a.traces, name), getattr(b.traces, name))
    assert not np.array_equal(a.traces.measured, c.traces.measured)


def test_nan_ends_the_run_with_a_status(paper, tmp_path):
    # A pitch inertia of 1e-6 kg m² makes the attitude dynamics far too stiff for RK4 at 10 ms:
    # the state overflows to inf/NaN within a few steps.
    sc = paper.override(duration=60.0, faults=[], vehicle={"inertia_pitch": 1e-6})
    r = simulate(sc)
    assert r.status == "nan_value"
    assert r.nan_vehicle is not None and 1 <= r.nan_vehicle <= 9
    assert 0 < r.nan_time < 300.0
    assert np.all(np.isfinite(r.traces.state))
    assert r.time[-1] <= r.nan_time
    out = r.save(tmp_path / "nan_run")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "nan_value"
    assert summary["nan"] == {"vehicle": r.nan_vehicle, "time_s": r.nan_time}


def test_scheduled_relink_changes_the_graph_mid_run(paper):
    sc = paper.override(
        duration=40.0, faults=[], relinks=[{"time": 20.0, "vehicle": 3, "sense": [1]}]
    )
    r = simulate(sc)
    links = r.traces.links[:, 2, 0]
    t = r.time
    assert np.all(links[t < 20.0] == 1) and np.all(links[t >= 20.0] == 0)
    # Vehicle 3 now aims at 1 m behind the leader: it closes on vehicle 2's slot.
    target = r.traces.target[t > 39.0, 2]
    leader = r.traces.state[t > 39.0, 0, :2]
    assert np.all(np.hypot(*(target - leader).T) < 1.01)


@pytest.mark.slow
def test_results_folder_is_whole(paper, tmp_path, fault_free):
    out = save_run(fault_free, tmp_path / "run")
    names = {p.name for p in out.iterdir()}
    assert {"summary.json", "traces.nc", "scenario.json", "paths.png", "snapshots.png"} <= names
    assert not any(p.name.startswith(".") for p in tmp_path.iterdir())
    import xarray as xr

    with xr.open_dataset(out / "traces.nc") as ds:
        assert ds["state"].dims == ("time", "vehicle", "state_channel")
        assert ds["spacing_error"].attrs["units"] == "m"
        assert ds.attrs["seed"] == 0
    summary = json.loads((out / "summary.json").read_text())
    for key in ("scenario", "seed", "duration_s", "dt_s", "status", "faults", "formation"):
        assert key in summary


def test_relink_between_relative_samples_is_bumpless(paper):
    # A re-link at an odd step (the relative sensor samples every 2 steps) must not kick the
    # derivative term of h_i(s): no feedback until the new link's first sample, then a lag
    # that starts at the current error.
    sc = paper.override(
        duration=22.0,
        record_interval=0.01,
        faults=[],
        relinks=[{"time": 20.01, "vehicle": 3, "sense": [1]}],
    )
    r = simulate(sc)
    i = np.searchsorted(r.time, 20.01)
    pitch = r.traces.command[i - 5 : i + 20, 2, 0]
    # The error jumps by ~1 m (the new target is 1 m ahead): bumpless, the command steps by
    # κ k_p Δe ≈ 0.17 rad; a derivative kick would be κ k_d/τ_I Δe ≈ 4 rad (saturated at 0.69).
    assert np.max(np.abs(np.diff(pitch))) < 0.2


def test_printed_law_cruise_offset_closed_form(paper):
    # Eq. (A4) without feed-forward: on a straight leg at speed v the follower must hold the
    # drag-balancing attitude atan(C_x v/(F_g − F_B)) with κ_i k_p e, so it lags its slot by
    # e = atan(C_x v/(F_g − F_B))/(κ_i k_p): 2.23 m for κ = 0.3, 3.35 m for κ = 0.2.
    # Ideal sensors; second leg, 60 s after the corner; 1 % covers the small-angle attitude
    # loop and the residual transient.
    sc = paper.override(faults=[], guidance={"feedforward": "none"}, sensors={"ideal": True})
    r = simulate(sc)
    leg = (r.time > 170) & (r.time < 195)
    p = sc.vehicle
    kappa = np.array(sc.guidance.kappa[1:])
    expected = math.atan(p.drag_x * 1.0 / p.net_weight) / (kappa * sc.guidance.kp)
    measured = r.spacing_error()[leg, 1:].mean(axis=0)
    np.testing.assert_allclose(measured, expected, rtol=0.01)


def test_open_waypoint_path_ends_at_rest(paper):
    # An open path: the leader's reference stops at the last waypoint, the plan feed-forward
    # vanishes past the end, and the string comes to rest behind the leader.
    sc = paper.override(
        n_vehicles=4,
        duration=120.0,
        faults=[],
        trajectory={"kind": "waypoints", "points": [[0.0, 0.0], [40.0, 0.0], [40.0, 30.0]]},
    )
    r = simulate(sc)
    end = r.traces.state[-1]
    # Hovering on a 1 m, 1 Hz GPS, the leader's estimate wanders by decimetres and the string
    # drifts with it at a few cm/s: bounds of 0.5 m and 0.15 m/s leave room for that.
    assert np.hypot(end[0, 0] - 40.0, end[0, 1] - 30.0) < 0.5
    assert np.all(np.hypot(end[:, 6], end[:, 7]) < 0.15)
    assert np.all(r.spacing_error()[-1, 1:] < 0.5)


def test_traces_that_would_not_fit_are_refused_before_allocating(paper, monkeypatch):
    from formation_dfd.errors import ScenarioError
    from formation_dfd.results.result import Traces
    from formation_dfd.simulation import engine

    sc = paper.override(duration=20.0, faults=[])
    # 20 s at 0.1 s: 201 samples; one link and one detector slot per vehicle.
    needed = Traces.nbytes_for(201, 9, 1, 1)
    assert needed == sum(a.nbytes for a in Traces.empty(201, 9, 1, 1).__dict__.values())
    monkeypatch.setattr(engine, "free_memory_bytes", lambda: 2 * needed - 2)
    with pytest.raises(ScenarioError, match="raise record_interval or shorten duration"):
        simulate(sc)
    monkeypatch.setattr(engine, "free_memory_bytes", lambda: 2 * needed)
    assert simulate(sc).status == "complete"


def test_a_sinking_vehicle_is_reported_when_it_reaches_the_ground(paper):
    # Motor 2 of vehicle 3 off at 100 s: the vehicle sinks from z_t = −10 m through z = 0
    # (Eq. A1 has no ground); the summary gives the first recorded time at z >= 0.
    r = simulate(
        paper.override(
            duration=150.0, faults=[{"vehicle": 3, "time": 100.0, "kind": "motor_off", "motor": 2}]
        )
    )
    summary = r.summary()
    contact = summary["faulty_vehicles"]["3"]["ground_contact_s"]
    assert contact is not None and 100.0 < contact < 150.0
    z = r.traces.state[:, 2, 2]
    first = int(np.argmax(z >= 0.0))
    assert r.time[first] == contact and np.all(z[:first] < 0.0)
    assert summary["ground_contact_s"] == {"3": contact}
