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
