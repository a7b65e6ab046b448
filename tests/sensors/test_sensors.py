"""Table 1 in the loop: sample-and-hold at each sensor's period, noise of the stated size."""

import numpy as np
import pytest

from formation_dfd.scenarios import load_scenario
from formation_dfd.sensors import SensorSpec
from formation_dfd.simulation import simulate


@pytest.fixture(scope="module")
def hover_run():
    # Record every step to see the holds; 4 vehicles hovering on a path of zero speed would
    # not be valid, so fly the paper's square for 30 s.
    sc = load_scenario("paper").override(
        n_vehicles=2, duration=30.0, record_interval=0.01, faults=[]
    )
    return simulate(sc, seed=5)


def test_each_sensor_holds_between_samples(hover_run):
    m = hover_run.dataset["measured"].sel(vehicle=1)
    for channel, period_steps in (("gps_x", 100), ("sonar_z", 2), ("tilt_pitch", 1)):
        values = m.sel(sensor_channel=channel).values
        changes = np.flatnonzero(np.diff(values) != 0) + 1
        assert np.all(changes % period_steps == 0), channel
        assert len(changes) >= 0.9 * (len(values) - 1) / period_steps


def test_noise_has_the_stated_standard_deviation(hover_run):
    ds = hover_run.dataset
    truth = ds["state"].sel(vehicle=1)
    meas = ds["measured"].sel(vehicle=1)
    gps_err = (meas.sel(sensor_channel="gps_x") - truth.sel(state_channel="x")).values[::100]
    tilt_err = (meas.sel(sensor_channel="tilt_pitch") - truth.sel(state_channel="pitch")).values
    # 30 GPS samples: the sample std is within ±40 % of σ = 1 m with high probability (χ²);
    # 3000 tilt samples: within ±6 % of σ = 0.0349 rad.
    assert 0.6 < np.std(gps_err) < 1.4
    assert 0.94 * 0.0349 < np.std(tilt_err) < 1.06 * 0.0349


def test_estimates_are_better_than_raw_gps(hover_run):
    ds = hover_run.dataset
    est = ds["estimate"].sel(vehicle=1, state_channel="x")
    truth = ds["state"].sel(vehicle=1, state_channel="x")
    assert float(np.sqrt(np.mean((est - truth).values[500:] ** 2))) < 0.5


def test_bad_sensor_specs():
    with pytest.raises(ValueError, match="period"):
        SensorSpec(0.1, -1.0)
    with pytest.raises(ValueError, match="sigma"):
        SensorSpec(-0.1, 1.0)
