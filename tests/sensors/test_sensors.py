"""Table 1 in the loop: sample-and-hold at each sensor's period, noise of the stated size."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from formation_dfd.errors import ScenarioError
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


def _true_range_bearing(result, follower: int, sensed: int):
    """Range (m) and body-frame bearing (rad) from the recorded true states, written out."""
    s = result.traces.state
    dx = s[:, sensed, 0] - s[:, follower, 0]
    dy = s[:, sensed, 1] - s[:, follower, 1]
    bearing = np.arctan2(dy, dx) - s[:, follower, 3]  # from the body's x axis, yaw θ
    return np.hypot(dx, dy), np.angle(np.exp(1j * bearing))


def test_relative_sensor_geometry_with_ideal_sensors():
    # A bent string (angle λ* = 0.6 rad, 1.5 m apart) so that the bearing is not zero: what the
    # follower records is exactly the range and the body-frame bearing of where the other is.
    sc = load_scenario("paper").override(
        n_vehicles=3,
        duration=20.0,
        faults=[],
        sensors={"ideal": True},
        guidance={"angle": 0.6, "spacing": 1.5},
    )
    r = simulate(sc, seed=0)
    for follower in (1, 2):
        rng, bearing = _true_range_bearing(r, follower, follower - 1)
        np.testing.assert_allclose(r.traces.relative[:, follower, 0], rng, rtol=0, atol=1e-12)
        err = np.angle(np.exp(1j * (r.traces.relative[:, follower, 1] - bearing)))
        np.testing.assert_allclose(err, 0.0, atol=1e-12)
    # The case is not degenerate: late in the run the bearing is far from zero (the angle
    # λ* = 0.6 rad turns the slot off the course), measured 0.48 rad.
    late = r.time > 15.0
    assert np.median(np.abs(r.traces.relative[late, 2, 1])) > 0.3


def test_relative_sensor_noise_statistics(hover_run):
    # Table 1 has no relative sensor; ours has σ = 0.02 m on range and 0.01 rad on bearing,
    # sampled every 2 steps (fresh samples at even recorded steps here, held in between).
    rng, bearing = _true_range_bearing(hover_run, 1, 0)
    fresh = slice(2, None, 2)
    e_range = (hover_run.traces.relative[:, 1, 0] - rng)[fresh]
    e_bearing = np.angle(np.exp(1j * (hover_run.traces.relative[:, 1, 1] - bearing)))[fresh]
    n = e_range.size  # 1500 samples: the sample std is within ±6 % of σ (χ², 4 sigma-ish)
    assert n == 1500
    assert 0.94 * 0.02 < np.std(e_range) < 1.06 * 0.02
    assert 0.94 * 0.01 < np.std(e_bearing) < 1.06 * 0.01
    # Unbiased: the means lie within 4 standard errors of zero.
    assert abs(np.mean(e_range)) < 4 * 0.02 / np.sqrt(n)
    assert abs(np.mean(e_bearing)) < 4 * 0.01 / np.sqrt(n)
    # Held between samples: each odd step repeats the even one before it, and each fresh
    # sample is new.
    held = hover_run.traces.relative[:, 1, 0]
    odd = held[3::2]
    np.testing.assert_array_equal(odd, held[2::2][: odd.size])
    assert np.all(np.diff(held[2::2]) != 0)


def test_imu_defaults_are_the_bmi088_datasheet_figures_in_si():
    from formation_dfd.sensors.suite import ImuSpec

    imu = ImuSpec()
    g = 9.80665
    assert imu.accel_noise_density == pytest.approx(160e-6 * g)  # 160 µg/√Hz
    assert imu.gyro_noise_density == pytest.approx(math.radians(0.014))  # 0.014 °/s/√Hz
    # The gyro's random walk reaches the datasheet's 2 °/h bias stability over 500 s.
    assert imu.gyro_bias_walk * math.sqrt(500.0) == pytest.approx(math.radians(2.0) / 3600.0)
    assert not imu.enabled  # the paper's vehicles carry none (Table 1)


@given(
    field=st.sampled_from(
        ["accel_noise_density", "accel_bias", "accel_bias_walk", "gyro_noise_density",
         "gyro_bias", "gyro_bias_walk"]
    ),
    value=st.one_of(st.floats(max_value=-1e-12), st.just(math.nan), st.just(math.inf)),
)  # fmt: skip
def test_a_wrong_imu_figure_is_refused_naming_its_key(field, value):
    with pytest.raises(ScenarioError, match=f"sensors.imu.{field}"):
        load_scenario("paper").override(sensors={"imu": {field: value}})
