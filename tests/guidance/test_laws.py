"""The plan feed-forward of decision M6 (docs/model.md): its arc-averaged drag-balancing attitude.

``plan_feedforward`` walks the segments around ``s``; the references here integrate the same
piecewise-constant attitude by adaptive quadrature (SciPy's ``quad``, told where the breaks
are) and by the NumPy reference's interpolated integral. The integrand is constant between
breaks, so both are exact up to rounding: a tolerance of 1e-12 rad (|ff| < 0.7 rad, a handful
of additions) would already be loose; 1e-10 leaves quad's own error estimate room.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad

from formation_dfd.guidance.laws import GuidanceParams, feedforward_table, plan_feedforward
from formation_dfd.simulation.numpy_reference import _windowed_plan_attitude
from formation_dfd.trajectories.path import PlanarPath, project_onto_path
from formation_dfd.vehicle import VehicleParams

TOL = 1e-10  # rad: exact integration of a step function, rounding only (module docstring)
P = VehicleParams()


def plan(path: PlanarPath):
    vertices, cumulative, closed = path.as_arrays()[:3]
    table = feedforward_table(vertices, closed, 1.0, P.drag_x, P.drag_y, P.net_weight)
    return vertices, cumulative, closed, table


SQUARE = PlanarPath.square(side=100.0, speed=1.0)
OPEN = PlanarPath.waypoints([[0.0, 0.0], [10.0, 0.0], [10.0, 4.0], [2.0, 9.0]], speed=1.0)


def step_attitude(table, cumulative, closed, sigma, axis):
    """The plan's attitude at arc ``sigma``, extended past the ends as the law states."""
    length = cumulative[-1]
    if closed:
        sigma = sigma % length
    elif sigma < 0.0:
        return table[0, axis]
    elif sigma >= length:
        return 0.0
    k = min(np.searchsorted(cumulative, sigma, side="right") - 1, table.shape[0] - 1)
    return table[k, axis]


def quadrature(table, cumulative, closed, s, window, axis):
    a, b = s - window / 2, s + window / 2
    length = cumulative[-1]
    laps = range(math.floor(a / length) - 1, math.floor(b / length) + 2) if closed else [0]
    breaks = [c + k * length for k in laps for c in cumulative if a < c + k * length < b]
    value, _ = quad(
        lambda x: step_attitude(table, cumulative, closed, x, axis),
        a,
        b,
        points=breaks or None,
        limit=200,
        epsabs=1e-13,
    )
    return value / window


def segment_of(cumulative, closed, s):
    n = cumulative.shape[0] - 1
    return int(
        np.clip(
            np.searchsorted(cumulative, s % cumulative[-1] if closed else s, "right") - 1, 0, n - 1
        )
    )


@pytest.mark.parametrize("path", [SQUARE, OPEN], ids=["square", "open"])
@pytest.mark.parametrize("window", [0.5, 2.0, 7.0])
def test_windowed_attitude_is_the_arc_average(path, window):
    _, cumulative, closed, table = plan(path)
    length = cumulative[-1]
    # Arcs on both sides of every corner, at the ends and (closed) across the seam.
    arcs = sorted(
        {*np.linspace(0.0, length - 1e-9, 37), *(cumulative[1:-1] - 0.3), *(cumulative[1:-1] + 0.2)}
    )
    for s in arcs:
        got = plan_feedforward(
            table, cumulative, closed, segment_of(cumulative, closed, s), s, window
        )
        for axis in range(2):
            expected = quadrature(table, cumulative, closed, s, window, axis)
            assert abs(got[axis] - expected) < TOL, (s, axis)
        ref = _windowed_plan_attitude(table, cumulative, closed, np.array([s]), window)[0]
        np.testing.assert_allclose(got, ref, rtol=0, atol=TOL)


def test_zero_window_is_the_segment_step_and_none_past_an_open_end():
    _, cumulative, closed, table = plan(OPEN)
    for k in range(table.shape[0]):
        s = 0.5 * (cumulative[k] + cumulative[k + 1])
        assert plan_feedforward(table, cumulative, closed, k, s, 0.0) == tuple(table[k])
    end = cumulative[-1]
    last = table.shape[0] - 1
    for window in (0.0, 2.0):
        assert plan_feedforward(table, cumulative, closed, last, end, window) == (0.0, 0.0)


def test_corner_ramp_is_linear_and_centred():
    # On the square's first corner (arc 100 m: +x → +y), a window w turns the step into a
    # ramp from pitch-only to roll-only over [100 − w/2, 100 + w/2], half-way at the corner.
    _, cumulative, closed, table = plan(SQUARE)
    full = math.atan(P.drag_x * 1.0 / P.net_weight)
    w = 2.0
    for s, frac in ((99.0, 0.0), (99.5, 0.25), (100.0, 0.5), (100.5, 0.75), (101.0, 1.0)):
        seg = 0 if s < 100.0 else 1
        pitch, roll = plan_feedforward(table, cumulative, closed, seg, s, w)
        assert pitch == pytest.approx((1 - frac) * full, abs=TOL)
        assert roll == pytest.approx(frac * full, abs=TOL)


def test_window_of_a_whole_lap_averages_the_loop_to_zero():
    # A closed square flown at constant speed: over one lap every direction cancels.
    _, cumulative, closed, table = plan(SQUARE)
    for s in (0.0, 37.0, 250.0):
        got = plan_feedforward(
            table, cumulative, closed, segment_of(cumulative, closed, s), s, cumulative[-1]
        )
        np.testing.assert_allclose(got, 0.0, atol=TOL)


@settings(max_examples=200, deadline=None)
@given(
    x=st.floats(-20.0, 130.0),
    y=st.floats(-20.0, 130.0),
    window=st.floats(0.0, 50.0),
)
def test_windowed_attitude_stays_within_the_plans_range(x, y, window):
    vertices, cumulative, closed, table = plan(SQUARE)
    seg, _, _, s = project_onto_path(vertices, cumulative, closed, x, y, 0)
    got = plan_feedforward(table, cumulative, closed, seg, s, window)
    assert np.all(np.array(got) >= table.min(axis=0) - TOL)
    assert np.all(np.array(got) <= table.max(axis=0) + TOL)


def test_negative_or_infinite_window_is_refused():
    for bad in (-1.0, math.inf, math.nan):
        with pytest.raises(ValueError, match="feedforward_window"):
            GuidanceParams(feedforward_window=bad)
