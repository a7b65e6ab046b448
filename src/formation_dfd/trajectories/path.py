"""The leader's reference trajectory: a planar polyline flown at constant speed (Sec. IV).

The paper's leader tracks a 100 m square at 1 m/s. Every shape is stored as a polyline, so that
one compiled routine serves all of them: the reference point at time ``t`` is the point at arc
length ``s = speed · t`` from the first vertex, and its velocity is ``speed`` times the unit
tangent of the segment it lies on.

Conventions
-----------
* Coordinates are planar ``(x, y)`` in m; headings are in rad from +x towards +y. "Counter-
  clockwise" means turning from +x towards +y, as seen in a plot with x right and y up.
* A closed path does not repeat its first vertex: its last segment, from the last vertex back
  to the first, is implied. It has as many segments as vertices; an open path has one fewer.
* Segment ``k`` covers the arc lengths ``cumulative[k] <= s < cumulative[k + 1]``: at a vertex,
  the velocity is that of the segment leaving it.
* A closed path is periodic in time, negative times included. An open path starts at ``t = 0``:
  before it, the point rests at the first vertex; from ``t = length / speed`` on, it rests at
  the last one (zero velocity).

Two sets of routines do the same work: :func:`reference`, vectorised NumPy, for analysis and
tests; :func:`reference_point` and :func:`project_onto_path`, Numba-compiled scalar kernels, for
the simulator loop. The kernels take the plain arrays of :meth:`PlanarPath.as_arrays`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from formation_dfd.compiled import jit
from formation_dfd.errors import ScenarioError

__all__ = [
    "FULL_SEARCH_MAX_SEGMENTS",
    "PROJECTION_HALF_WINDOW",
    "PlanarPath",
    "circle",
    "circle_chord_error",
    "project_onto_path",
    "reference",
    "reference_point",
    "square",
    "waypoints",
]

MIN_SEGMENT_LENGTH = 1e-9  # m; a shorter segment counts as a duplicate point
PROJECTION_HALF_WINDOW = 8  # segments searched on either side of the hint
FULL_SEARCH_MAX_SEGMENTS = 32  # paths with at most this many segments are searched whole


def circle_chord_error(radius: float, n_segments: int) -> float:
    """Largest distance between a circle and its inscribed regular polygon, in m.

    The sagitta ``r (1 − cos(π / N))`` of a chord spanning ``2π / N`` rad. Every point of the
    polygon is at a distance from the centre between ``r − error`` and ``r``.

    Parameters
    ----------
    radius : float
        Circle radius ``r``, m.
    n_segments : int
        Number ``N`` of sides of the polygon.
    """
    return radius * (1.0 - math.cos(math.pi / n_segments))


def _finite_positive(value: object, what: str, unit: str) -> float:
    """``value`` as a finite positive float, or a `ScenarioError` naming ``what``."""
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ScenarioError(f"{what} must be a number in {unit}, got {value!r}") from None
    if not (math.isfinite(number) and number > 0.0):
        raise ScenarioError(f"{what} must be finite and positive, in {unit}; got {value!r}")
    return number


def _point(value: object, what: str) -> np.ndarray:
    """``value`` as a finite float64 array of shape (2,), or a `ScenarioError`."""
    try:
        point = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ScenarioError(f"{what} must be a point (x, y) in m, got {value!r}") from None
    if point.shape != (2,) or not np.isfinite(point).all():
        raise ScenarioError(f"{what} must be a finite point (x, y) in m, got {value!r}")
    return point


@dataclass(frozen=True, eq=False)
class PlanarPath:
    """A planar polyline flown at constant speed: the leader's reference (Sec. IV).

    Parameters
    ----------
    vertices : array_like, shape (m, 2)
        Corner points in m, in the order flown, ``m >= 2``. For a closed path do not repeat the
        first vertex: the closing segment is implied. Stored as a read-only float64 copy.
    closed : bool, default False
        Whether the path loops back from its last vertex to its first.
    speed : float, default 1.0
        Constant speed along the path, m/s.
    name : str, default "path"
        Label for plots, results and error messages.

    Raises
    ------
    ScenarioError
        If ``vertices`` is not ``(m, 2)`` with ``m >= 2``, holds a non-finite value, has two
        consecutive equal points (a segment shorter than ``MIN_SEGMENT_LENGTH`` = 1 nm; for a
        closed path this includes a last vertex repeating the first), or if ``speed`` is not
        finite and positive.

    Notes
    -----
    Paths compare by identity (``eq=False``): they hold arrays. Use :func:`square`,
    :func:`circle` and :func:`waypoints` to build one.

    Examples
    --------
    >>> import numpy as np
    >>> import formation_dfd as fd
    >>> path = fd.PlanarPath(np.array([[0.0, 0.0], [10.0, 0.0]]), speed=2.0)
    >>> float(path.length), float(path.duration)
    (10.0, 5.0)
    """

    vertices: np.ndarray  # (m, 2), m
    closed: bool = False
    speed: float = 1.0  # m/s
    name: str = "path"
    _cumulative: np.ndarray = field(init=False, repr=False)  # (n_segments + 1,), m

    def __post_init__(self) -> None:
        name = str(self.name)
        try:
            vertices = np.array(self.vertices, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise ScenarioError(
                f"path {name!r}: vertices must be an (m, 2) array of numbers in m ({exc})"
            ) from None
        if vertices.ndim != 2 or vertices.shape[1] != 2:
            raise ScenarioError(
                f"path {name!r}: vertices must have shape (m, 2), got {vertices.shape}"
            )
        m = vertices.shape[0]
        if m < 2:
            raise ScenarioError(f"path {name!r} needs at least 2 vertices, got {m}")
        bad = np.flatnonzero(~np.isfinite(vertices).all(axis=1))
        if bad.size:
            k = int(bad[0])
            raise ScenarioError(
                f"path {name!r}: vertex {k} is not finite ({vertices[k].tolist()}); "
                "give finite coordinates in m"
            )
        speed = _finite_positive(self.speed, f"path {name!r}: speed", "m/s")
        closed = bool(self.closed)
        ends = np.roll(vertices, -1, axis=0) if closed else vertices[1:]
        lengths = np.hypot(*(ends - vertices[: len(ends)]).T)
        short = np.flatnonzero(lengths <= MIN_SEGMENT_LENGTH)
        if short.size:
            k = int(short[0])
            if closed and k == m - 1:
                raise ScenarioError(
                    f"path {name!r}: the last vertex repeats the first "
                    f"({vertices[0].tolist()}); for a closed path do not repeat the first "
                    "vertex, the closing segment is implied"
                )
            raise ScenarioError(
                f"path {name!r}: vertices {k} and {k + 1} coincide ({vertices[k].tolist()}), "
                "a zero-length segment; remove the duplicate point"
            )
        cumulative = np.concatenate(([0.0], np.cumsum(lengths)))
        vertices.flags.writeable = False
        cumulative.flags.writeable = False
        object.__setattr__(self, "vertices", vertices)
        object.__setattr__(self, "closed", closed)
        object.__setattr__(self, "speed", speed)
        object.__setattr__(self, "name", name)
        object.__setattr__(self, "_cumulative", cumulative)

    # ----------------------------------------------------------------- constructors

    @classmethod
    def square(
        cls,
        side: float = 100.0,
        speed: float = 1.0,
        start: Sequence[float] = (0.0, 0.0),
        heading: float = 0.0,
        name: str = "square",
    ) -> PlanarPath:
        """The paper's square (Sec. IV, Fig. 4: 100 m at 1 m/s), closed.

        The first leg leaves ``start`` along ``heading``; each corner turns counter-clockwise
        (from +x towards +y) by 90°. With the defaults the corners are, in order, (0, 0),
        (100, 0), (100, 100) and (0, 100) m, reached at t = 0, 100, 200, 300 s; the period is
        400 s.

        Parameters
        ----------
        side : float, default 100.0
            Side length, m.
        speed : float, default 1.0
            Speed along the path, m/s.
        start : (float, float), default (0, 0)
            First corner, m.
        heading : float, default 0.0
            Direction of the first leg, rad from +x towards +y.
        name : str, default "square"

        Examples
        --------
        >>> import formation_dfd as fd
        >>> path = fd.PlanarPath.square()
        >>> path.vertices  # m
        array([[  0.,   0.],
               [100.,   0.],
               [100., 100.],
               [  0., 100.]])
        >>> path.length, path.period  # m, s
        (400.0, 400.0)
        """
        side = _finite_positive(side, "square: side", "m")
        if not math.isfinite(heading):
            raise ScenarioError(f"square: heading must be finite, in rad; got {heading!r}")
        c, s = math.cos(heading), math.sin(heading)
        # Unit directions of the four legs, each the previous one turned by +90° (exactly).
        legs = np.array([(c, s), (-s, c), (-c, -s), (s, -c)])
        corners = _point(start, "square: start") + side * np.vstack(
            ([0.0, 0.0], np.cumsum(legs[:3], axis=0))
        )
        return cls(corners, closed=True, speed=speed, name=name)

    @classmethod
    def circle(
        cls,
        radius: float = 50.0,
        speed: float = 1.0,
        center: Sequence[float] | None = None,
        n_segments: int = 720,
        name: str = "circle",
    ) -> PlanarPath:
        """A circle flown counter-clockwise, as a closed regular polygon.

        The path starts at the bottom of the circle, ``center − (0, radius)``, heading +x,
        and turns counter-clockwise (towards +y). With ``center=None`` the centre is
        ``(0, radius)``, so the path starts at the origin heading +x.

        The vertices lie on the circle; between them the chords cut inside it by at most
        :func:`circle_chord_error` ``= r (1 − cos(π / N))`` (4.8e-4 m for the defaults
        r = 50 m, N = 720). The polygon is shorter than the circle by the factor
        ``sin(π / N) / (π / N)`` (3.2e-6 relative for N = 720), and so is the period; the first
        chord heads ``π / N`` rad above +x.

        Parameters
        ----------
        radius : float, default 50.0
            Radius, m.
        speed : float, default 1.0
            Speed along the path, m/s.
        center : (float, float), optional
            Centre, m. Default ``(0, radius)``.
        n_segments : int, default 720
            Number of chords, at least 3.
        name : str, default "circle"

        Examples
        --------
        The default 50 m circle at 1 m/s, its period 2π · 50 m / (1 m/s) to 3e-6 relative:

        >>> import formation_dfd as fd
        >>> path = fd.PlanarPath.circle()
        >>> path.n_segments, round(path.period, 3)  # s
        (720, 314.158)
        """
        radius = _finite_positive(radius, "circle: radius", "m")
        if isinstance(n_segments, bool) or not isinstance(n_segments, int | np.integer):
            raise ScenarioError(f"circle: n_segments must be an integer, got {n_segments!r}")
        if n_segments < 3:
            raise ScenarioError(f"circle: n_segments must be at least 3, got {n_segments}")
        middle = np.array([0.0, radius]) if center is None else _point(center, "circle: center")
        theta = 2.0 * np.pi * np.arange(n_segments) / n_segments
        points = middle + radius * np.column_stack((np.sin(theta), -np.cos(theta)))
        return cls(points, closed=True, speed=speed, name=name)

    @classmethod
    def waypoints(
        cls,
        points: Sequence[Sequence[float]] | np.ndarray,
        speed: float = 1.0,
        closed: bool = False,
        name: str = "waypoints",
    ) -> PlanarPath:
        """A path through ``points`` (m), in order, flown at ``speed`` (m/s).

        An open path ends at its last point; a closed one loops back to its first, which must
        not be repeated.

        Examples
        --------
        >>> import formation_dfd as fd
        >>> path = fd.PlanarPath.waypoints([(0.0, 0.0), (30.0, 40.0)], speed=2.0)
        >>> path.length, path.duration  # m, s
        (50.0, 25.0)
        """
        return cls(np.asarray(points, dtype=np.float64), closed=closed, speed=speed, name=name)

    # ----------------------------------------------------------------- derived quantities

    @property
    def n_segments(self) -> int:
        """Number of straight segments: m for a closed path, m − 1 for an open one."""
        return len(self._cumulative) - 1

    @property
    def cumulative(self) -> np.ndarray:
        """Arc length at each segment start plus the path end, m; shape (n_segments + 1,).

        ``cumulative[k]`` is the arc length at vertex ``k``; the last entry is the length
        (for a closed path, at the end of the closing segment). Read-only.
        """
        return self._cumulative

    @property
    def length(self) -> float:
        """Total arc length, m (including the closing segment of a closed path)."""
        return float(self._cumulative[-1])

    @property
    def duration(self) -> float:
        """Time to fly the path once, ``length / speed``, s."""
        return self.length / self.speed

    @property
    def period(self) -> float:
        """Period of a closed path, ``length / speed``, s.

        Raises
        ------
        ScenarioError
            For an open path, which has no period (see :attr:`duration`).
        """
        if not self.closed:
            raise ScenarioError(
                f"path {self.name!r} is open and has no period; use duration for its flight time"
            )
        return self.duration

    def as_arrays(self) -> tuple[np.ndarray, np.ndarray, bool, float]:
        """The arguments of the compiled kernels: ``(vertices, cumulative, closed, speed)``.

        The arrays are fresh writable C-contiguous float64 copies (shapes (m, 2) and
        (n_segments + 1,)), so that Numba sees the same array types as for any other array.

        Examples
        --------
        >>> import formation_dfd as fd
        >>> vertices, cumulative, closed, speed = fd.PlanarPath.waypoints(
        ...     [(0.0, 0.0), (30.0, 40.0)], speed=2.0
        ... ).as_arrays()
        >>> vertices.shape, cumulative, closed, speed  # m, m, -, m/s
        ((2, 2), array([ 0., 50.]), False, 2.0)
        """
        return (
            np.ascontiguousarray(self.vertices).copy(),
            self._cumulative.copy(),
            self.closed,
            self.speed,
        )


square = PlanarPath.square
circle = PlanarPath.circle
waypoints = PlanarPath.waypoints


# --------------------------------------------------------------------- NumPy reference


def reference(path: PlanarPath, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Reference position and velocity at time ``t``, vectorised (Sec. IV).

    Parameters
    ----------
    path : PlanarPath
    t : float or array_like, any shape
        Time since the start of the path, s.

    Returns
    -------
    position : numpy.ndarray, shape t.shape + (2,)
        Point at arc length ``s = speed · t`` (wrapped for a closed path, held at the ends for
        an open one), m.
    velocity : numpy.ndarray, shape t.shape + (2,)
        ``speed`` times the unit tangent of the segment (the one leaving a vertex, at a
        vertex); zero for an open path before ``t = 0`` and from its end on, m/s.
        A NaN time (and, on a closed path, an infinite one) gives NaN in both.
    """
    t = np.asarray(t, dtype=np.float64)
    cum = path.cumulative
    vertices = path.vertices
    with np.errstate(invalid="ignore"):
        s = path.speed * t
        if path.closed:
            s = np.mod(s, path.length)
            moving = np.isfinite(s)
        else:
            moving = (s >= 0.0) & (s < path.length)
            s = np.clip(s, 0.0, path.length)
    k = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, path.n_segments - 1)
    start = vertices[k]
    end = vertices[(k + 1) % len(vertices)]
    seg_len = (cum[k + 1] - cum[k])[..., None]
    with np.errstate(invalid="ignore"):
        f = (s - cum[k])[..., None] / seg_len
    position = (1.0 - f) * start + f * end
    velocity = np.where(moving[..., None], path.speed * ((end - start) / seg_len), 0.0)
    undefined = np.isnan(s)
    position[undefined] = np.nan
    velocity[undefined] = np.nan
    return position, velocity


# --------------------------------------------------------------------- compiled kernels


@jit
def _segment_at(cumulative: np.ndarray, s: float) -> int:
    """Largest ``k`` in ``0..n_segments − 1`` with ``cumulative[k] <= s`` (binary search)."""
    lo = 0
    hi = cumulative.shape[0] - 2
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if cumulative[mid] <= s:
            lo = mid
        else:
            hi = mid - 1
    return lo


@jit
def reference_point(
    vertices: np.ndarray,
    cumulative: np.ndarray,
    closed: bool,
    speed: float,
    t: float,
) -> tuple[float, float, float, float]:
    """Reference position and velocity at one time ``t``: the compiled :func:`reference`.

    Locates the segment by binary search on ``cumulative``: O(log m), about 10 comparisons
    for the 720 chords of the default circle, and no state to carry between calls.

    Parameters
    ----------
    vertices : numpy.ndarray, shape (m, 2)
        Vertices, m (from :meth:`PlanarPath.as_arrays`).
    cumulative : numpy.ndarray, shape (n_segments + 1,)
        Arc length at each vertex and at the path end, m.
    closed : bool
        Whether the path loops.
    speed : float
        Speed along the path, m/s.
    t : float
        Time, s.

    Returns
    -------
    x, y : float
        Position, m.
    vx, vy : float
        Velocity, m/s (zero at rest at an end of an open path; NaN with the position when
        ``t`` is NaN, or infinite on a closed path).
    """
    n_segments = cumulative.shape[0] - 1
    length = cumulative[n_segments]
    s = speed * t
    moving = True
    if closed:
        if not math.isfinite(s):
            return math.nan, math.nan, math.nan, math.nan
        s = s % length
    elif math.isnan(s):
        return math.nan, math.nan, math.nan, math.nan
    elif s < 0.0:
        s = 0.0
        moving = False
    elif s >= length:
        s = length
        moving = False
    k = _segment_at(cumulative, s)
    k1 = k + 1 if k + 1 < vertices.shape[0] else 0
    seg_len = cumulative[k + 1] - cumulative[k]
    f = (s - cumulative[k]) / seg_len
    ax, ay = vertices[k, 0], vertices[k, 1]
    bx, by = vertices[k1, 0], vertices[k1, 1]
    x = (1.0 - f) * ax + f * bx
    y = (1.0 - f) * ay + f * by
    if not moving:
        return x, y, 0.0, 0.0
    return x, y, speed * ((bx - ax) / seg_len), speed * ((by - ay) / seg_len)


@jit
def lead_in_arc(vertices: np.ndarray, px: float, py: float) -> float:
    """Arc length of ``(px, py)`` along the first leg's line, m: negative behind the start.

    The formation starts in a line behind the plan's first vertex, on the extension of its first
    leg (``simulation.engine.initial_state``); this places a point of that lead-in on the plan's
    arc, which :func:`project_onto_path` cannot (it clips to the path, and a closed path's
    nearest point to its lead-in is on its last leg).
    """
    dx = vertices[1, 0] - vertices[0, 0]
    dy = vertices[1, 1] - vertices[0, 1]
    inv = 1.0 / math.sqrt(dx * dx + dy * dy)
    return ((px - vertices[0, 0]) * dx + (py - vertices[0, 1]) * dy) * inv


@jit
def project_onto_path(
    vertices: np.ndarray,
    cumulative: np.ndarray,
    closed: bool,
    px: float,
    py: float,
    hint: int,
) -> tuple[int, float, float, float]:
    """Nearest point of the polyline to ``(px, py)``, searched around segment ``hint``.

    Paths with at most ``FULL_SEARCH_MAX_SEGMENTS`` (32) segments are searched whole. Longer
    ones are searched over the ``2 · PROJECTION_HALF_WINDOW + 1`` (17) segments
    ``hint − 8 .. hint + 8``: wrapping round for a closed path; shifted to stay inside the
    path, with the hint clipped to it, for an open one. The answer is the nearest point within
    that window, which is the global one when the true nearest segment is within 8 segments
    of the hint: pass the previous answer as the next hint and move less than 8 segments per
    call. Among equally near segments the first one searched wins.

    Parameters
    ----------
    vertices : numpy.ndarray, shape (m, 2)
        Vertices, m (from :meth:`PlanarPath.as_arrays`).
    cumulative : numpy.ndarray, shape (n_segments + 1,)
        Arc length at each vertex and at the path end, m.
    closed : bool
        Whether the path loops.
    px, py : float
        The point, m.
    hint : int
        A segment index near the answer (any integer: wrapped or clipped as above).

    Returns
    -------
    segment : int
        Index of the segment holding the nearest point (the next hint).
    tx, ty : float
        Unit tangent of that segment, in the direction of travel.
    s : float
        Arc length at the nearest point, m; in ``[0, length)`` for a closed path. If the
        point is not finite: the wrapped or clipped hint, and NaN for ``tx, ty, s``.
    """
    m = vertices.shape[0]
    n_segments = cumulative.shape[0] - 1
    if closed:
        hint = hint % n_segments
    else:
        hint = min(max(hint, 0), n_segments - 1)
    if not (math.isfinite(px) and math.isfinite(py)):
        return hint, math.nan, math.nan, math.nan
    if n_segments <= FULL_SEARCH_MAX_SEGMENTS:
        first, count = 0, n_segments
    else:
        count = 2 * PROJECTION_HALF_WINDOW + 1
        first = hint - PROJECTION_HALF_WINDOW
        if not closed:
            first = min(max(first, 0), n_segments - count)
    best_k = hint
    best_f = 0.0
    best_d2 = math.inf
    for i in range(count):
        k = (first + i) % n_segments
        k1 = k + 1 if k + 1 < m else 0
        ax, ay = vertices[k, 0], vertices[k, 1]
        bx, by = vertices[k1, 0], vertices[k1, 1]
        dx, dy = bx - ax, by - ay
        f = ((px - ax) * dx + (py - ay) * dy) / (dx * dx + dy * dy)
        f = min(max(f, 0.0), 1.0)
        qx = (1.0 - f) * ax + f * bx
        qy = (1.0 - f) * ay + f * by
        d2 = (px - qx) ** 2 + (py - qy) ** 2
        if d2 < best_d2:
            best_k, best_f, best_d2 = k, f, d2
    if best_f >= 1.0 and (closed or best_k < n_segments - 1):
        # A nearest point on a vertex (every point of a corner's outer wedge) is held by the
        # segment that starts there, whichever of the two the search met first; on a closed
        # path the end of the last segment is the start of the first.
        best_k = (best_k + 1) % n_segments
        best_f = 0.0
    k1 = best_k + 1 if best_k + 1 < m else 0
    seg_len = cumulative[best_k + 1] - cumulative[best_k]
    tx = (vertices[k1, 0] - vertices[best_k, 0]) / seg_len
    ty = (vertices[k1, 1] - vertices[best_k, 1]) / seg_len
    return best_k, tx, ty, cumulative[best_k] + best_f * seg_len
