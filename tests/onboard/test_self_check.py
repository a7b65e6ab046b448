"""The own-consistency check (onboard/detector.py, ``_check_self``): a vehicle whose sensors
disagree with its own model of itself suspects itself, re-links nobody and flies the safe action.

The statistic is rebuilt here from the recorded GPS samples and estimates alone (the filter's
innovation recovered from its correction), and the check's measured reach is pinned: a hardover
and a motor-off are seen in 4-7 s, fault-free flight stays far below the limit.
"""

from __future__ import annotations

import numpy as np
import pytest

from formation_dfd.onboard.detector import ROLE_FOLLOWER, ROLE_HOVER
from formation_dfd.scenarios import load_scenario
from formation_dfd.simulation.engine import prepare, simulate
from formation_dfd.simulation.kernel import S_GPS

FAULTY = 2
FAULT_TIME = 20.0  # s


def string(kind: str | None, limit: float = 4.0, recovery: bool = True):
    """Four vehicles without an IMU (the GPS, sonar, tilt and compass statistics alone), a
    suspect flying the plan at once, as before `paper` carried an IMU."""
    faults = [] if kind is None else [
        {"vehicle": FAULTY, "time": FAULT_TIME, "kind": kind, "motor": 1}
    ]  # fmt: skip
    return load_scenario("paper").override(
        n_vehicles=4,
        duration=40.0,
        record_interval=0.01,
        faults=faults,
        sensors={"imu": {"enabled": False}},
        detection={
            "self_check_limit": limit,
            "recovery": recovery,
            "suspect_hold": 0.0,
            "suspect_action": "lead",
        },
    )


def imu_string(
    kind: str | None, motor: int = 1, imu: dict | None = None, duration: float = 40.0, **detection
):
    """Four vehicles of `paper` (its BMI088 IMU, check limit 5, 1 s hold, then hover)."""
    fault = {"vehicle": FAULTY, "time": FAULT_TIME, "kind": kind, "motor": motor}
    if kind == "loss_of_effectiveness":
        fault["effectiveness"] = 0.5
    return load_scenario("paper").override(
        n_vehicles=4,
        duration=duration,
        record_interval=0.01,
        faults=[] if kind is None else [fault],
        sensors={"imu": {"enabled": True, **(imu or {})}},
        detection=detection,
    )


@pytest.fixture(scope="module")
def fault_free():
    return simulate(string(None), seed=5)


@pytest.fixture(scope="module")
def hardover():
    return simulate(string("hardover"), seed=5)


def test_gps_statistic_is_the_mean_nis_of_the_recorded_samples(fault_free):
    run, tr = fault_free, fault_free.traces
    v = 1
    k0 = prepare(run.scenario).gains[S_GPS][0]
    sigma = run.scenario.sensors.gps.sigma
    tau = max(run.scenario.detection.self_check_window, 10 * run.scenario.sensors.gps.period)
    factor = np.exp(-run.scenario.sensors.gps.period / tau)
    gps, est = tr.measured[:, v, 0:2], tr.estimate[:, v, 0:2]
    z = 0.0
    expected = np.empty(len(run.time))
    for k in range(len(run.time)):
        if k % 100 == 0:  # the 1 Hz GPS samples (every step recorded)
            # The recorded estimate is corrected: x̂⁺ = x̂⁻ + k0 ν, so ν = (m − x̂⁺) / (1 − k0).
            nu = (gps[k] - est[k]) / (1.0 - k0)
            nis = (nu**2).sum() * (1.0 - k0) / (2 * sigma**2)
            z = factor * z + (1.0 - factor) * nis
        expected[k] = z
    # Two rebuilds of the same sums on ≲ 1 m innovations: rounding ~1e-15; 1e-9 leaves room.
    np.testing.assert_allclose(tr.consistency[:, v, 0], expected, rtol=0, atol=1e-9)


def test_fault_free_flight_stays_far_below_the_limit(fault_free):
    tr = fault_free.traces
    settled = fault_free.time > 3.0
    # While the model holds each statistic is a mean of NIS of expectation ≤ 1 (the filters' q
    # covers more than the exact model's error); the peaks over 10 fault-free seeds of the
    # paper were 2.21 (GPS), 1.61 (sonar), 1.31 (tilt), 1.64 (compass), against the limit of 4.
    mean = np.nanmean(tr.consistency[settled], axis=0)
    assert (mean < 1.3).all()
    assert np.nanmax(tr.consistency[settled]) < 3.0
    assert not any(r.outcome == "self_suspect" for r in fault_free.detection.recoveries)


def test_a_hardover_vehicle_suspects_itself_and_re_links_nobody_after(hardover):
    run = hardover
    (own,) = [r for r in run.detection.recoveries if r.outcome == "self_suspect"]
    assert own.vehicle == own.dropped == FAULTY and own.follows == ()
    # Measured: 5.0 s after the fault (the GPS statistic's mean over ten 1 Hz samples); a
    # watcher finds the hardover in ~1.4 s, so the check stops only the later cascade.
    assert 3.0 <= own.time_s - FAULT_TIME <= 7.0
    after = [r for r in run.detection.recoveries if r.vehicle == FAULTY and r.time_s > own.time_s]
    assert after == []
    k = int(np.searchsorted(run.time, own.time_s + 0.1))
    assert (run.traces.links[k:, FAULTY - 1] == -1).all()  # it follows nobody
    assert (run.traces.role[k:, FAULTY - 1] == 0).all()  # and flies the plan (orphan "lead")


def test_with_no_safe_action_the_check_is_logged_and_changes_nothing():
    on = simulate(
        string("hardover", recovery=False).override(detection={"suspect_action": "none"}), seed=5
    )
    off = simulate(string("hardover", limit=0.0, recovery=False), seed=5)
    assert [r.outcome for r in on.detection.recoveries] == ["self_suspect"]
    np.testing.assert_array_equal(on.traces.state, off.traces.state)


# ----------------------------------------------------------------------------- with an IMU

IDEAL_IMU = {
    "accel_noise_density": 1e-12,
    "gyro_noise_density": 1e-12,
    "accel_bias": 0.0,
    "gyro_bias": 0.0,
    "accel_bias_walk": 0.0,
    "gyro_bias_walk": 0.0,
}


def test_a_healthy_vehicles_imu_mismatch_is_the_drag_on_its_velocity_error():
    # With a noiseless, unbiased IMU, what is left of measured minus predicted acceleration is
    # the model's own error: the IMU feels the drag of the true velocity, the model computes
    # it from the estimated one. Rebuilt from the recorded velocity errors alone, (c/m)² e²
    # per axis over the normaliser² and the three axes, it gives 0.711 against the statistic's
    # 0.768 (seed 5): the 8 % left is the thrust's turn within a step, which the model holds.
    from formation_dfd.simulation.kernel import C_IMU_NORM_ACC

    scenario = imu_string(None, imu=IDEAL_IMU, self_check_limit=1e6)
    run = simulate(scenario, seed=5)
    norm = prepare(scenario).cfg[C_IMU_NORM_ACC]
    settled = run.time > 3.0
    err = run.traces.estimate[settled][..., 6:9] - run.traces.state[settled][..., 6:9]
    p = scenario.vehicle
    drag = np.array([p.drag_x, p.drag_y, p.drag_z]) / p.mass  # 1/s
    predicted = ((drag * err) ** 2).sum(axis=-1).mean() / 3.0 / norm**2
    measured = np.nanmean(run.traces.consistency[settled][..., 4])
    assert 1.0 <= measured / predicted <= 1.2


def test_the_imu_check_of_healthy_flight_is_near_one_and_far_below_the_limit():
    # The BMI088's noise (N_a/√dt = 0.0157 m/s² a step) with the model's 0.03 m/s²: mean 0.87,
    # peak 1.73 on seed 5 (0.87-1.02 and 1.73-2.34 on seeds 5-7), against the limit of 5.
    run = simulate(imu_string(None), seed=5)
    stat = run.traces.consistency[run.time > 3.0][..., 4]
    assert 0.8 <= np.nanmean(stat) <= 1.0
    assert np.nanmax(stat) < 2.0
    assert not any(r.outcome == "self_suspect" for r in run.detection.recoveries)


@pytest.mark.parametrize(
    ("kind", "motor", "worst"),
    [
        ("hardover", 1, 0.01),  # measured 0.01 s: the step after the IMU measured it
        ("motor_off", 3, 0.12),  # 0.12 s (0.02-0.13 s over the four motors)
        ("loss_of_effectiveness", 1, 0.08),  # 50 %: 0.08 s
        ("loss_of_effectiveness", 3, 0.94),  # 50 % of the motor the autopilot leans on least
    ],
)
def test_the_imu_check_sees_every_fault_kind_within_a_second(kind, motor, worst):
    run = simulate(imu_string(kind, motor), seed=5)
    (own,) = [r for r in run.detection.recoveries if r.outcome == "self_suspect"]
    assert own.vehicle == FAULTY
    # The fault acts from the step of 20.00 s, so 0.01 s is the earliest possible.
    assert 0.01 <= own.time_s - FAULT_TIME <= worst + 0.02  # 2 steps of margin on the measured


def test_a_suspect_flies_its_law_through_the_hold_then_hovers_on_its_imu_estimate():
    hold = 1.0
    run = simulate(imu_string("loss_of_effectiveness", duration=60.0), seed=5)
    (own,) = [r for r in run.detection.recoveries if r.outcome == "self_suspect"]
    role = run.traces.role[:, FAULTY - 1]
    during = (run.time > own.time_s) & (run.time < own.time_s + hold)
    after = run.time > own.time_s + hold
    assert (role[during] == ROLE_FOLLOWER).all() and (role[after] == ROLE_HOVER).all()
    assert not any(
        r.vehicle == FAULTY and r.outcome == "recovered" for r in run.detection.recoveries
    )
    # Its own position estimate against the truth, 10 s and 39 s after the fault: 0.39 m and
    # 1.67 m from the IMU (kept alongside since the suspicion) against 2.09 m and 6.22 m for
    # the same vehicle navigating from its commanded forces (no IMU, no check).
    blind = simulate(
        imu_string("loss_of_effectiveness", duration=60.0).override(
            sensors={"imu": {"enabled": False}}, detection={"self_check_limit": 0.0}
        ),
        seed=5,
    )

    def own_error(r, t):
        k = int(np.searchsorted(r.time, t))
        e = r.traces.estimate[k, FAULTY - 1, :2] - r.traces.state[k, FAULTY - 1, :2]
        return float(np.hypot(*e))

    assert own_error(run, 30.0) < 0.5 < 1.5 < own_error(blind, 30.0)
    assert own_error(run, 59.0) < 3.0 < 5.0 < own_error(blind, 59.0)


def test_a_healthy_flight_is_the_same_with_or_without_the_imu():
    # The IMU draws from its own stream and a vehicle that trusts itself navigates from its
    # commanded forces with or without one: a fault-free flight is the same to the bit; only
    # the check's statistic (consistency "imu") is new.
    with_imu = simulate(imu_string(None), seed=9)
    without = simulate(
        imu_string(None).override(
            sensors={"imu": {"enabled": False}}, detection={"self_check_limit": 0.0}
        ),
        seed=9,
    )
    np.testing.assert_array_equal(with_imu.traces.state, without.traces.state)
    np.testing.assert_array_equal(with_imu.traces.estimate, without.traces.estimate)
    assert np.all(without.traces.consistency[..., 4] == 0.0)
    assert np.nanmean(with_imu.traces.consistency[with_imu.time > 3.0][..., 4]) > 0.5
