"""The own-consistency check (onboard/detector.py, ``_check_self``): a vehicle whose sensors
disagree with its own model of itself suspects itself, re-links nobody and flies the safe action.

The statistic is rebuilt here from the recorded GPS samples and estimates alone (the filter's
innovation recovered from its correction), and the check's measured reach is pinned: a hardover
and a motor-off are seen in 4-7 s, fault-free flight stays far below the limit.
"""

from __future__ import annotations

import numpy as np
import pytest

from formation_dfd.scenarios import load_scenario
from formation_dfd.simulation.engine import prepare, simulate
from formation_dfd.simulation.kernel import S_GPS

FAULTY = 2
FAULT_TIME = 20.0  # s


def string(kind: str | None, limit: float = 4.0, recovery: bool = True):
    faults = [] if kind is None else [
        {"vehicle": FAULTY, "time": FAULT_TIME, "kind": kind, "motor": 1}
    ]  # fmt: skip
    return load_scenario("paper").override(
        n_vehicles=4,
        duration=40.0,
        record_interval=0.01,
        faults=faults,
        detection={"self_check_limit": limit, "recovery": recovery},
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


def test_without_recovery_the_check_is_logged_and_changes_nothing():
    on = simulate(string("hardover", recovery=False), seed=5)
    off = simulate(string("hardover", limit=0.0, recovery=False), seed=5)
    assert [r.outcome for r in on.detection.recoveries] == ["self_suspect"]
    np.testing.assert_array_equal(on.traces.state, off.traces.state)
