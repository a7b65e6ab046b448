"""The input of Eq. (1) from a log, ``identification.telemetry_fit.flight_signals``: the slot
turned by the follower's course (our guidance's, Eq. (A4)) or fixed in the world frame."""

from __future__ import annotations

import numpy as np
import pytest

from formation_dfd.identification.telemetry_fit import flight_signals
from formation_dfd.telemetry.formation_file import Slot
from formation_dfd.telemetry.table import telemetry_from_arrays


def _log():
    # Vehicle 1 flies north at 1 m/s; vehicle 2 flies north too, 2 m west of it, no relative
    # rows (its input comes from 1's own positions).
    t = np.arange(0.0, 20.0, 0.1)
    one = np.stack((np.zeros_like(t), t, np.full_like(t, 10.0)), axis=1)
    two = one - [2.0, 0.0, 0.0]
    times = np.repeat(t, 2)
    vehicle = np.tile([1, 2], t.size)
    position = np.stack((one, two), axis=1).reshape(-1, 3)
    target = np.full_like(vehicle, -1)  # gps rows name no target
    return telemetry_from_arrays("log", times, vehicle, np.zeros_like(vehicle), target, position)


@pytest.mark.parametrize(
    ("slot", "offset"),
    [
        (Slot(spacing=2.0, along="world"), [2.0, 0.0]),  # fixed: 2 m along -x, whatever the course
        (Slot(spacing=2.0), [0.0, 2.0]),  # along the course (north): 2 m behind, to the south
    ],
)
def test_the_slot_is_turned_by_the_course_or_held_in_the_world(slot, offset):
    signals = flight_signals(_log(), 2, [1], slot, step=0.1)
    one = np.stack((np.zeros_like(signals.t), signals.t), axis=1)
    # linear interpolation of a straight line is exact, to rounding (1e-12 m)
    np.testing.assert_allclose(signals.u, one - offset, atol=1e-12)


def test_a_velocity_feed_forward_law_is_fitted_with_its_rate():
    # x = ω²(1 + 2ξs/ω)/(s² + 2ξωs + ω²) · u, simulated apart from our code (scipy's lsim,
    # the input linear between samples as our fit takes it), for an input that turns like a
    # string at a corner; the fit given u̇ finds (ω, ξ) to 1e-3 (u̇ steps at the corner: lsim
    # holds it piecewise constant, the fit takes it linear between samples, one sample's
    # mismatch that moves ω by 3e-4). Without u̇ the printed Eq. (1) cannot follow it (no lag
    # behind the ramp): its output error is a hundred times larger.
    from scipy import signal

    from formation_dfd.identification.fit import fit_second_order

    omega, xi = 1.9, 0.55
    t = np.arange(0.0, 40.0, 0.05)
    u = np.stack((np.minimum(t, 20.0), np.maximum(t - 20.0, 0.0)), axis=1)  # a 90° corner
    u_rate = np.gradient(u, 0.05, axis=0)
    u_rate[t < 20.0], u_rate[t > 20.0] = [1.0, 0.0], [0.0, 1.0]  # exact off the corner
    plant = signal.lti([2 * xi * omega, omega**2], [1.0, 2 * xi * omega, omega**2])
    y = np.stack([signal.lsim(plant, u[:, a], t, interp=True)[1] for a in range(2)], axis=1)
    fit = fit_second_order(t, u, y, v0=[0.0, 0.0], input_rate=u_rate)
    assert (fit.omega, fit.xi) == (pytest.approx(omega, rel=1e-3), pytest.approx(xi, rel=1e-3))
    plain = fit_second_order(t, u, y, v0=[0.0, 0.0])
    assert plain.rmse > 100 * fit.rmse
