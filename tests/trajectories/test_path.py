"""Reference paths: shapes, constant speed, validation, and the compiled kernels."""

from __future__ import annotations

import math

import numpy as np
import pytest
from matplotlib.figure import Figure

from formation_dfd.errors import ScenarioError
from formation_dfd.plots.paths import plot_path
from formation_dfd.trajectories import (
    PROJECTION_HALF_WINDOW,
    PlanarPath,
    circle,
    circle_chord_error,
    lead_in_arc,
    project_onto_path,
    reference,
    reference_point,
    square,
    waypoints,
)

# Rounding of coordinates of order 100 m is ~1e-14 m; 1e-9 leaves room for a few operations.
ATOL = 1e-9  # m or m/s


def zigzag(n_points: int = 60, closed: bool = False) -> PlanarPath:
    """A path with many segments of uneven length and direction (seeded)."""
    rng = np.random.default_rng(7)
    steps = rng.uniform(0.5, 6.0, n_points)
    headings = np.cumsum(rng.uniform(-1.2, 1.2, n_points))
    points = np.cumsum(np.column_stack((steps * np.cos(headings), steps * np.sin(headings))), 0)
    return waypoints(points, speed=1.7, closed=closed, name="zigzag")


PATHS = {
    "square": square(),
    "circle": circle(),
    "zigzag": zigzag(),
    "closed zigzag": zigzag(40, closed=True),
    "tilted square": square(side=30.0, speed=2.5, start=(3.0, -4.0), heading=0.4),
}


def vertex_times(path: PlanarPath, t_max: float) -> np.ndarray:
    """Times at which the reference passes a vertex, up to ``t_max`` (s)."""
    times = path.cumulative / path.speed
    if path.closed:
        laps = np.arange(-1, math.ceil(t_max / path.period) + 1)
        times = (times[None, :] + path.period * laps[:, None]).ravel()
    return times


def brute_projection(path: PlanarPath, p: np.ndarray) -> tuple[float, float]:
    """Distance (m) from ``p`` to the nearest point of every segment, and its arc length (m)."""
    a = path.vertices
    b = np.roll(a, -1, axis=0) if path.closed else a[1:]
    a = a[: len(b)]
    d = b - a
    f = np.clip(np.einsum("ij,ij->i", p - a, d) / np.einsum("ij,ij->i", d, d), 0.0, 1.0)
    distance = np.hypot(*(a + f[:, None] * d - p).T)
    k = int(np.argmin(distance))
    cum = path.cumulative
    return float(distance[k]), float(cum[k] + f[k] * (cum[k + 1] - cum[k]))


# --------------------------------------------------------------------- the paper's square


def test_square_reference_at_hand_computed_times() -> None:
    path = square()  # 100 m at 1 m/s, first leg +x, counter-clockwise
    t = np.array([0.0, 50.0, 100.0, 250.0, 400.0, -50.0])
    position, velocity = reference(path, t)
    expected_position = [(0, 0), (50, 0), (100, 0), (50, 100), (0, 0), (0, 50)]
    expected_velocity = [(1, 0), (1, 0), (0, 1), (-1, 0), (1, 0), (0, -1)]
    np.testing.assert_allclose(position, expected_position, atol=ATOL)
    np.testing.assert_allclose(velocity, expected_velocity, atol=ATOL)
    assert path.vertices.tolist() == [[0, 0], [100, 0], [100, 100], [0, 100]]
    assert path.cumulative.tolist() == [0, 100, 200, 300, 400]
    assert path.length == 400.0
    assert path.period == 400.0
    assert path.n_segments == 4


def test_square_start_heading_and_speed() -> None:
    path = square(side=10.0, speed=2.0, start=(1.0, 2.0), heading=math.pi / 2)
    np.testing.assert_allclose(path.vertices, [(1, 2), (1, 12), (-9, 12), (-9, 2)], atol=1e-12)
    assert path.period == pytest.approx(20.0)
    position, velocity = reference(path, 7.5)  # 15 m: halfway along the second leg
    np.testing.assert_allclose(position, (-4, 12), atol=ATOL)
    np.testing.assert_allclose(velocity, (-2, 0), atol=ATOL)


@pytest.mark.parametrize("name", PATHS)
def test_constant_speed(name: str) -> None:
    path = PATHS[name]
    t_max = 1.3 * path.duration
    t = np.linspace(-0.1 * path.duration, t_max, 20_001)
    dt = 1e-3  # s
    _, velocity = reference(path, t)
    if not path.closed:
        t_away = (t > dt) & (t < path.duration - dt)
    else:
        t_away = np.ones_like(t, dtype=bool)
    # Central differences straddling a vertex see two segments: keep away from vertices.
    corners = np.sort(vertex_times(path, t_max))
    i = np.clip(np.searchsorted(corners, t), 1, len(corners) - 1)
    gap = np.minimum(np.abs(t - corners[i - 1]), np.abs(t - corners[i]))
    t_away &= gap > dt
    assert t_away.sum() > 10_000
    ahead, _ = reference(path, t + dt)
    behind, _ = reference(path, t - dt)
    difference = (ahead - behind) / (2 * dt)
    # The reference is linear in t on a segment: only rounding, ~1e-14 m / 1e-3 s, is left.
    np.testing.assert_allclose(difference[t_away], velocity[t_away], atol=1e-8)
    on_path = t_away if not path.closed else np.ones_like(t, dtype=bool)
    np.testing.assert_allclose(np.hypot(*velocity[on_path].T), path.speed, rtol=1e-12)


def test_open_path_stops_at_its_end() -> None:
    path = waypoints([(0, 0), (3, 4), (3, 10)], speed=2.0)
    assert path.length == 11.0
    assert path.duration == 5.5
    position, velocity = reference(path, [-1.0, 0.0, 1.0, 5.0, 5.5, 100.0])
    np.testing.assert_allclose(
        position, [(0, 0), (0, 0), (1.2, 1.6), (3, 9), (3, 10), (3, 10)], atol=ATOL
    )
    np.testing.assert_allclose(velocity, [(0, 0), (1.2, 1.6), (1.2, 1.6), (0, 2), (0, 0), (0, 0)])
    with pytest.raises(ScenarioError, match="open and has no period"):
        _ = path.period


def test_reference_shapes_and_nan() -> None:
    path = square()
    position, velocity = reference(path, np.zeros((3, 4)))
    assert position.shape == velocity.shape == (3, 4, 2)
    position, velocity = reference(path, 10.0)
    assert position.shape == (2,)
    position, velocity = reference(path, [np.nan, np.inf])
    assert np.isnan(position).all()
    assert np.isnan(velocity).all()


# --------------------------------------------------------------------- the circle


@pytest.mark.parametrize(("radius", "n_segments"), [(50.0, 720), (20.0, 12), (5.0, 3)])
def test_circle_stays_within_its_chord_error(radius: float, n_segments: int) -> None:
    center = np.array([3.0, -2.0])
    path = circle(radius=radius, speed=1.5, center=center, n_segments=n_segments)
    error = circle_chord_error(radius, n_segments)
    np.testing.assert_allclose(np.hypot(*(path.vertices - center).T), radius, rtol=1e-14)
    t = np.random.default_rng(1).uniform(0.0, path.period, 50_000)
    t = np.concatenate((t, (path.cumulative[:-1] + 0.5 * np.diff(path.cumulative)) / 1.5))
    position, _ = reference(path, t)
    distance = np.hypot(*(position - center).T)
    assert distance.max() <= radius + 1e-12
    assert distance.min() >= radius - error - 1e-12
    assert distance.min() <= radius - error + 1e-12  # reached at the chord midpoints: tight
    exact = 2 * n_segments * radius * math.sin(math.pi / n_segments)
    assert path.length == pytest.approx(exact, rel=1e-13)
    np.testing.assert_allclose(reference(path, 0.0)[0], center - (0, radius), atol=1e-12)


def test_default_circle_starts_at_the_origin_heading_x() -> None:
    path = circle()
    assert circle_chord_error(50.0, 720) == pytest.approx(4.76e-4, rel=1e-3)
    position, velocity = reference(path, 0.0)
    np.testing.assert_allclose(position, (0, 0), atol=1e-12)
    assert math.atan2(velocity[1], velocity[0]) == pytest.approx(math.pi / 720)
    quarter, _ = reference(path, path.period / 4)  # counter-clockwise: east side first
    np.testing.assert_allclose(quarter, (50, 50), atol=1e-3)


# --------------------------------------------------------------------- validation


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"vertices": [(0, 0)]}, r"needs at least 2 vertices, got 1"),
        ({"vertices": [(0, 0, 0), (1, 1, 1)]}, r"shape \(m, 2\), got \(2, 3\)"),
        ({"vertices": [(0, 0), (1, np.nan)]}, r"vertex 1 is not finite"),
        ({"vertices": [(0, 0), (np.inf, 1)]}, r"vertex 1 is not finite"),
        ({"vertices": [(0, 0), (1, 0), (1, 0), (2, 0)]}, r"vertices 1 and 2 coincide"),
        (
            {"vertices": [(0, 0), (1, 0), (1, 1), (0, 0)], "closed": True},
            r"last vertex repeats the first .* do not repeat the first vertex",
        ),
        ({"vertices": [(0, 0), (1, 0)], "speed": 0.0}, r"speed must be finite and positive"),
        ({"vertices": [(0, 0), (1, 0)], "speed": -1.0}, r"speed must be finite and positive"),
        ({"vertices": [(0, 0), (1, 0)], "speed": np.nan}, r"speed must be finite and positive"),
        ({"vertices": [(0, 0), (1, 0)], "speed": "fast"}, r"speed must be a number in m/s"),
        ({"vertices": "abc"}, r"vertices must be an \(m, 2\) array"),
    ],
)
def test_invalid_paths_are_refused(kwargs: dict, message: str) -> None:
    with pytest.raises(ScenarioError, match=message):
        PlanarPath(**kwargs)


@pytest.mark.parametrize(
    ("build", "message"),
    [
        (lambda: square(side=0.0), r"square: side must be finite and positive"),
        (lambda: square(start=(0.0, np.nan)), r"square: start must be a finite point"),
        (lambda: square(heading=math.inf), r"square: heading must be finite"),
        (lambda: circle(radius=-1.0), r"circle: radius must be finite and positive"),
        (lambda: circle(n_segments=2), r"circle: n_segments must be at least 3"),
        (lambda: circle(n_segments=7.5), r"circle: n_segments must be an integer"),
        (lambda: circle(center=(1.0, 2.0, 3.0)), r"circle: center must be a finite point"),
    ],
)
def test_invalid_shapes_are_refused(build, message: str) -> None:
    with pytest.raises(ScenarioError, match=message):
        build()


def test_paths_are_immutable_and_as_arrays_copies() -> None:
    path = square()
    with pytest.raises(ValueError, match="read-only"):
        path.vertices[0, 0] = 1.0
    with pytest.raises(ValueError, match="read-only"):
        path.cumulative[0] = 1.0
    vertices, cumulative, closed, speed = path.as_arrays()
    assert vertices.flags.writeable and vertices.flags.c_contiguous
    assert cumulative.flags.writeable
    assert (closed, speed) == (True, 1.0)
    vertices[0, 0] = 5.0
    assert path.vertices[0, 0] == 0.0


def test_class_constructors_equal_module_functions() -> None:
    assert np.array_equal(PlanarPath.square().vertices, square().vertices)
    assert PlanarPath.circle(n_segments=8).length == circle(n_segments=8).length


# --------------------------------------------------------------------- compiled kernels


@pytest.mark.parametrize("name", PATHS)
def test_reference_point_agrees_with_reference(name: str) -> None:
    path = PATHS[name]
    arrays = path.as_arrays()
    rng = np.random.default_rng(3)
    t = np.concatenate(
        (
            rng.uniform(-0.5 * path.duration, 2.5 * path.duration, 2000),
            vertex_times(path, 2 * path.duration),
            [0.0, path.duration, -1e-12, np.nan],
        )
    )
    position, velocity = reference(path, t)
    compiled = np.array([reference_point(*arrays, float(ti)) for ti in t])
    np.testing.assert_allclose(compiled[:, :2], position, atol=ATOL)
    np.testing.assert_allclose(compiled[:, 2:], velocity, atol=ATOL)


@pytest.mark.parametrize("name", PATHS)
def test_projection_agrees_with_brute_force(name: str) -> None:
    path = PATHS[name]
    vertices, cumulative, closed, _ = path.as_arrays()
    rng = np.random.default_rng(11)
    s_true = rng.uniform(0.0, path.length, 500)
    base, _ = reference(path, s_true / path.speed)
    points = base + rng.normal(0.0, 1.0, base.shape)  # m, within a few segments of the path
    for p in points:
        distance, s_brute = brute_projection(path, p)
        last = len(cumulative) - 2
        k_brute = min(int(np.searchsorted(cumulative, s_brute, side="right")) - 1, last)
        hint = k_brute + int(rng.integers(-PROJECTION_HALF_WINDOW, PROJECTION_HALF_WINDOW + 1))
        if not closed:
            hint = min(max(hint, 0), last)
        k, tx, ty, s = project_onto_path(vertices, cumulative, closed, p[0], p[1], hint)
        on_path, _ = reference(path, s / path.speed)
        assert np.hypot(*(on_path - p)) == pytest.approx(distance, abs=ATOL)
        s_on_k = s + path.length if closed and s < cumulative[k] - ATOL else s  # wrapped to 0
        assert cumulative[k] - ATOL <= s_on_k <= cumulative[k + 1] + ATOL
        k1 = (k + 1) % len(vertices)
        chord = vertices[k1] - vertices[k]
        np.testing.assert_allclose((tx, ty), chord / np.hypot(*chord), atol=1e-12)
        if closed:
            assert 0.0 <= s < path.length


def test_projection_hint_window_wraps_on_a_closed_path() -> None:
    path = circle()  # 720 segments
    vertices, cumulative, closed, _ = path.as_arrays()
    target = 715  # 8 segments behind segment 3, across the closing vertex
    middle = 0.5 * (vertices[target] + vertices[target + 1])
    p = middle + 0.2 * (middle - (0.0, 50.0)) / 50.0  # 0.2 m outside the circle
    for hint in (3, 3 + 720, 3 - 720, 707, 715):
        k, _, _, s = project_onto_path(vertices, cumulative, closed, p[0], p[1], hint)
        assert k == target
        assert s == pytest.approx(cumulative[target] + 0.5 * (cumulative[1] - cumulative[0]))
    # Beyond the window the search is local: the answer is the nearest point in the window's
    # segments 352..368, here the window's last vertex, which the next segment (369) holds.
    k, *_ = project_onto_path(vertices, cumulative, closed, p[0], p[1], 360)
    assert 352 <= k <= 369


def test_projection_window_is_clipped_on_an_open_path() -> None:
    path = waypoints(np.column_stack((np.arange(100.0), np.zeros(100))))  # 99 segments of 1 m
    vertices, cumulative, closed, _ = path.as_arrays()
    for hint in (10_000, 98, 82):
        k, tx, ty, s = project_onto_path(vertices, cumulative, closed, 90.5, 0.3, hint)
        assert (k, tx, ty) == (90, 1.0, 0.0)
        assert s == pytest.approx(90.5)
    k, _, _, s = project_onto_path(vertices, cumulative, closed, 120.0, 5.0, 98)
    assert (k, s) == (98, 99.0)  # past the end: the last vertex
    k, _, _, s = project_onto_path(vertices, cumulative, closed, -3.0, 1.0, -50)
    assert (k, s) == (0, 0.0)


def test_projection_of_a_non_finite_point() -> None:
    vertices, cumulative, closed, _ = square().as_arrays()
    k, tx, ty, s = project_onto_path(vertices, cumulative, closed, np.nan, 0.0, 5)
    assert k == 1
    assert math.isnan(tx) and math.isnan(ty) and math.isnan(s)


# --------------------------------------------------------------------- drawing


def test_plot_path_draws_the_closed_polyline() -> None:
    ax = Figure().add_subplot()
    assert plot_path(square(), ax) is ax
    x, y = ax.lines[0].get_data()
    assert list(zip(x, y, strict=True)) == [(0, 0), (100, 0), (100, 100), (0, 100), (0, 0)]
    assert ax.lines[0].get_label() == "square"
    assert ax.get_xlabel() == "x (m)"


def test_lead_in_arc_is_the_signed_distance_along_the_first_leg() -> None:
    # The square's first leg runs from (0, 0) along +x; a circle's first chord is tangent-like.
    vertices = PlanarPath.square(side=100.0).as_arrays()[0]
    assert lead_in_arc(vertices, -5.0, 0.0) == -5.0
    assert lead_in_arc(vertices, 3.0, 2.0) == 3.0
    chord = PlanarPath.circle(radius=30.0).as_arrays()[0]
    d = chord[1] - chord[0]
    t = d / np.hypot(*d)
    behind = chord[0] - 4.0 * t + 0.5 * np.array([-t[1], t[0]])
    assert lead_in_arc(chord, *behind) == pytest.approx(-4.0, abs=1e-12)


def test_projection_at_the_seam_reports_the_first_segment() -> None:
    # 40 segments (windowed search): a point in the wedge outside vertex 0, seen from the
    # closing leg, is nearest to vertex 0 = arc 0, which the first segment holds.
    side, per = 20.0, 10
    corners = [(0.0, 0.0), (side, 0.0), (side, side), (0.0, side)]
    steps = [(1, 0), (0, 1), (-1, 0), (0, -1)]
    points = [
        (cx + dx * side * i / per, cy + dy * side * i / per)
        for (cx, cy), (dx, dy) in zip(corners, steps, strict=True)
        for i in range(per)
    ]
    vertices, cumulative, closed, _ = PlanarPath.waypoints(points, closed=True).as_arrays()
    seg, tx, ty, s = project_onto_path(vertices, cumulative, closed, -0.05, -1.0, 39)
    assert (seg, s) == (0, 0.0) and (tx, ty) == (1.0, 0.0)


@pytest.mark.parametrize("point", [(105.0, -5.0), (100.0, -0.5), (108.0, -3.0)])
def test_a_corners_outer_wedge_projects_onto_the_outgoing_leg(point) -> None:
    # Beyond the square's first corner (100, 0) both legs are nearest at the vertex; the
    # segment that starts there holds it (the incoming one used to win the tie, and the plan
    # feed-forward then flipped between legs with the GPS noise: docs/model.md, M6). The NumPy
    # reference resolves the tie the same way.
    from formation_dfd.oracle.numpy_loop import project_onto_path_vec

    vertices, cumulative, closed, _ = PlanarPath.square(side=100.0).as_arrays()
    for hint in (0, 1):
        seg, tx, ty, s = project_onto_path(vertices, cumulative, closed, *point, hint)
        assert (seg, s, tx, ty) == (1, 100.0, 0.0, 1.0)
        vseg, vs = project_onto_path_vec(
            vertices,
            cumulative,
            closed,
            np.array([point[0]]),
            np.array([point[1]]),
            np.array([hint]),
        )
        assert (vseg[0], vs[0]) == (1, 100.0)
