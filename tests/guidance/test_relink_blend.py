"""A re-link's new formation error let in over τ_b (guidance.relink_blend, docs/detection.md
D12): no step in the tilt command at the re-link, the new slot reached all the same."""

from __future__ import annotations

import numpy as np
import pytest

from formation_dfd.scenarios import load_scenario
from formation_dfd.simulation.engine import simulate

RELINK_TIME = 20.0  # s


def relinked(tau_b: float):
    # Vehicle 3 of three drops 2 and follows the leader at 20 s: a slot 1 m ahead of it.
    scenario = load_scenario("paper").override(
        n_vehicles=3,
        duration=50.0,
        record_interval=0.01,
        faults=[],
        detection={"enabled": False},
        # Without the IMU: the noise realisation (the IMU draws its own numbers) the figures
        # below were measured on; the blend does not depend on it.
        sensors={"imu": {"enabled": False}},
        guidance={"relink_blend": tau_b},
        relinks=[{"vehicle": 3, "time": RELINK_TIME, "sense": [1]}],
    )
    return simulate(scenario, seed=2)


@pytest.fixture(scope="module")
def runs():
    return {tau: relinked(tau) for tau in (0.0, 5.0)}


def test_the_blend_takes_the_step_out_of_the_command(runs):
    steps, jitter = {}, {}
    for tau, r in runs.items():
        k = int(np.searchsorted(r.time, RELINK_TIME))
        step = np.abs(np.diff(r.traces.command[:, 2], axis=0)).max(axis=1)  # vehicle 3, rad
        steps[tau] = step[k - 5 : k + 50].max()
        jitter[tau] = step[k - 300 : k - 5].max()  # the noise's own step-to-step changes
    # Measured: the re-link makes a step of 0.173 rad without the blend (the 1.2 m jump times
    # κ k_p and the lead of h_i(s)); with it the largest step near the re-link is 0.076 rad,
    # the noise's (0.074 rad over the 3 s before). 1.2 × the jitter leaves room for the noise.
    assert steps[0.0] > 2.0 * jitter[0.0]
    assert steps[5.0] < 1.2 * jitter[5.0]


def test_the_new_slot_is_reached_all_the_same(runs):
    for tau, r in runs.items():
        err = r.spacing_error()[:, 2]
        assert err[r.time > RELINK_TIME + 4 * max(tau, 2.0)].max() < 0.2, tau  # measured 0.05
        assert err[np.searchsorted(r.time, RELINK_TIME) + 5] > 0.8  # the jump itself, 1.2 m


def test_the_start_of_a_run_is_not_blended(runs):
    before = runs[0.0].time < RELINK_TIME
    np.testing.assert_array_equal(runs[0.0].traces.state[before], runs[5.0].traces.state[before])
