"""The plan feed-forward of decision M6 (docs/model.md): arc-averaged plan velocity, its
acceleration, and the attitude that flies them (Eq. A1 inverted).

``plan_velocity`` walks the segments around ``s``; the references here integrate the same
piecewise-constant velocity by adaptive quadrature (SciPy's ``quad``, told where the breaks
are) and by the NumPy reference's interpolated integral. The integrand is constant between
breaks, so both are exact up to rounding: 1e-10 (m/s) leaves quad's own error estimate room.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad

from formation_dfd.guidance.laws import (
    GuidanceParams,
    plan_tilt,
    plan_velocity,
    plan_velocity_table,
    tilt_for_force,
)
from formation_dfd.oracle.numpy_loop import _tilt_for_force, _windowed_plan_velocity
from formation_dfd.trajectories.path import PlanarPath, project_onto_path
from formation_dfd.vehicle import VehicleParams

TOL = 1e-10  # m/s, m/s², rad: exact integration of a step function, rounding only
P = VehicleParams()


def plan(path: PlanarPath):
    vertices, cumulative, closed = path.as_arrays()[:3]
    return vertices, cumulative, closed, plan_velocity_table(vertices, closed, path.speed)


SQUARE = PlanarPath.square(side=100.0, speed=1.0)
OPEN = PlanarPath.waypoints([[0.0, 0.0], [10.0, 0.0], [10.0, 4.0], [2.0, 9.0]], speed=1.0)


def step_velocity(table, cumulative, closed, sigma, axis):
    """The plan's velocity at arc ``sigma``, extended past the ends as the law states."""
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
        lambda x: step_velocity(table, cumulative, closed, x, axis),
        a,
        b,
        points=breaks or None,
        limit=200,
        epsabs=1e-13,
    )
    return value / window


def segment_of(cumulative, closed, s):
    n = cumulative.shape[0] - 1
    r = s % cumulative[-1] if closed else s
    return int(np.clip(np.searchsorted(cumulative, r, "right") - 1, 0, n - 1))


def test_velocity_table_is_the_plan_speed_along_each_leg():
    _, _, _, table = plan(SQUARE)
    np.testing.assert_allclose(table, [[1, 0], [0, 1], [-1, 0], [0, -1]], atol=1e-15)


@pytest.mark.parametrize("path", [SQUARE, OPEN], ids=["square", "open"])
@pytest.mark.parametrize("window", [0.5, 2.0, 7.0])
def test_windowed_velocity_is_the_arc_average(path, window):
    _, cumulative, closed, table = plan(path)
    length = cumulative[-1]
    # Arcs on both sides of every corner, at the ends and (closed) across the seam.
    inner = cumulative[1:-1]
    arcs = sorted({*np.linspace(0.0, length - 1e-9, 37), *(inner - 0.3), *(inner + 0.2)})
    for s in arcs:
        seg = segment_of(cumulative, closed, s)
        got = plan_velocity(table, cumulative, closed, seg, s, window)
        for axis in range(2):
            expected = quadrature(table, cumulative, closed, s, window, axis)
            assert abs(got[axis] - expected) < TOL, (s, axis)
        mean, accel = _windowed_plan_velocity(table, cumulative, closed, np.array([s]), window)
        np.testing.assert_allclose(got[:2], mean[0], rtol=0, atol=TOL)
        np.testing.assert_allclose(got[2:], accel[0], rtol=0, atol=TOL)


def test_acceleration_is_the_rate_of_the_mean_velocity():
    # d/dt of the window mean, for a point moving at the plan's speed: a central difference
    # of plan_velocity along the arc, away from the kinks of the ramp.
    for path in (SQUARE, OPEN, PlanarPath.circle(radius=15.0)):
        _, cumulative, closed, table = plan(path)
        speed = path.speed
        for s in np.linspace(0.7, 19.3, 23):
            d = 1e-4
            ahead = plan_velocity(
                table, cumulative, closed, segment_of(cumulative, closed, s + d), s + d, 2.0
            )
            behind = plan_velocity(
                table, cumulative, closed, segment_of(cumulative, closed, s - d), s - d, 2.0
            )
            here = plan_velocity(
                table, cumulative, closed, segment_of(cumulative, closed, s), s, 2.0
            )
            rate = speed * (np.array(ahead[:2]) - np.array(behind[:2])) / (2 * d)
            if np.allclose(ahead[2:], behind[2:]):  # not at a kink of the ramp
                np.testing.assert_allclose(here[2:], rate, atol=1e-6)


def test_acceleration_on_a_circle_is_centripetal():
    # 720 chords of a 15 m circle at 1 m/s: |a| = v²/R pointing at the centre. The window's
    # ends fall on whole chords, so the turn it sees is quantised to one chord (0.13 m) in its
    # 2 m: 7 % relative at most.
    path = PlanarPath.circle(radius=15.0, speed=1.0)
    vertices, cumulative, closed, table = plan(path)
    centre = np.array([0.0, 15.0])
    for s in (5.0, 30.0, 77.0):
        seg = segment_of(cumulative, closed, s)
        _, _, ax, ay = plan_velocity(table, cumulative, closed, seg, s, 2.0)
        point = vertices[seg]
        inward = (centre - point) / np.linalg.norm(centre - point)
        assert math.hypot(ax, ay) == pytest.approx(1.0 / 15.0, rel=0.07)
        assert np.dot([ax, ay], inward) / math.hypot(ax, ay) > 0.999


def test_zero_window_is_the_segment_velocity_and_none_past_an_open_end():
    _, cumulative, closed, table = plan(OPEN)
    for k in range(table.shape[0]):
        s = 0.5 * (cumulative[k] + cumulative[k + 1])
        assert plan_velocity(table, cumulative, closed, k, s, 0.0) == (*table[k], 0.0, 0.0)
    end = cumulative[-1]
    last = table.shape[0] - 1
    for window in (0.0, 2.0):
        assert plan_velocity(table, cumulative, closed, last, end, window) == (0.0,) * 4


def test_corner_ramp_is_linear_and_centred():
    # On the square's first corner (arc 100 m: +x → +y), a window w turns the step into a
    # ramp of the velocity over [100 − w/2, 100 + w/2], half-way at the corner, with a constant
    # acceleration v (v_after − v_before)/w across it.
    _, cumulative, closed, table = plan(SQUARE)
    w = 2.0
    for s, frac in ((99.0, 0.0), (99.5, 0.25), (100.0, 0.5), (100.5, 0.75), (101.0, 1.0)):
        seg = 0 if s < 100.0 else 1
        vx, vy, ax, ay = plan_velocity(table, cumulative, closed, seg, s, w)
        assert (vx, vy) == pytest.approx((1 - frac, frac), abs=TOL)
        if 0.0 < frac < 1.0:
            assert (ax, ay) == pytest.approx((-0.5, 0.5), abs=TOL)


@settings(max_examples=300, deadline=None)
@given(fx=st.floats(-1.5, 1.5), fy=st.floats(-1.5, 1.5))
def test_tilt_gives_the_wanted_forces_through_eq_a1(fx, fy):
    # Forward check with Eq. (A1): thrust ΣF = W/(cos γ cos φ) holds altitude, and then
    # ΣF sin γ = fx W, ΣF sin φ = fy W. W = 1 here (the forces are per unit W).
    pitch, roll = tilt_for_force(fx, fy)
    thrust = 1.0 / (math.cos(pitch) * math.cos(roll))
    assert thrust * math.sin(pitch) == pytest.approx(fx, abs=1e-12)
    assert thrust * math.sin(roll) == pytest.approx(fy, abs=1e-12)
    ref = _tilt_for_force(np.array([fx]), np.array([fy]))
    assert (ref[0][0], ref[1][0]) == pytest.approx((pitch, roll), abs=1e-9)


def test_one_axis_tilt_is_atan_and_a_diagonal_is_not():
    # Along one axis the balance is tan γ = C v/W (the cruise trim of docs/model.md); along a
    # diagonal the per-axis atan overshoots the force by 1/cos of the other angle.
    w = P.net_weight
    pitch, roll = plan_tilt(1.0, 0.0, 0.0, 0.0, P.drag_x, P.drag_y, P.mass, w)
    assert pitch == pytest.approx(math.atan(P.drag_x / w), abs=1e-15) and roll == 0.0
    v = 1.0 / math.sqrt(2.0)
    pitch, roll = plan_tilt(v, v, 0.0, 0.0, P.drag_x, P.drag_y, P.mass, w)
    per_axis = math.atan(P.drag_x * v / w)
    assert pitch < per_axis
    thrust = w / (math.cos(pitch) * math.cos(roll))
    assert thrust * math.sin(pitch) == pytest.approx(P.drag_x * v, rel=1e-12)


@settings(max_examples=200, deadline=None)
@given(x=st.floats(-20.0, 130.0), y=st.floats(-20.0, 130.0), window=st.floats(0.0, 50.0))
def test_windowed_velocity_stays_within_the_plans_range(x, y, window):
    vertices, cumulative, closed, table = plan(SQUARE)
    seg, _, _, s = project_onto_path(vertices, cumulative, closed, x, y, 0)
    got = np.array(plan_velocity(table, cumulative, closed, seg, s, window)[:2])
    assert np.all(got >= table.min(axis=0) - TOL) and np.all(got <= table.max(axis=0) + TOL)


def test_negative_infinite_or_meaningless_window_is_refused():
    # 0 is the point read-out; below a centimetre or above 10 km a window means nothing.
    for bad in (-1.0, math.inf, math.nan, 1e-6, 1e5):
        with pytest.raises(ValueError, match="feedforward_window"):
            GuidanceParams(feedforward_window=bad)


def test_tilt_stays_finite_for_huge_forces():
    # A few ulp of rounding must not push asin out of its domain.
    for fx, fy in ((-1.69e8, -6.76e7), (1e12, 3e11), (5e7, 0.0)):
        pitch, roll = tilt_for_force(fx, fy)
        assert math.isfinite(pitch) and math.isfinite(roll)
