"""The design polytope of Eq. (1): vertices in (ω², 2ξω), from the paper, the fleet, or a file.

A_d and B_d of Sec. IV are affine in (ω², 2ξω), not in (ω, ξ) (notes item 5), so a polytope is a
convex set of coefficient pairs k = ω² (1/s²), c = 2ξω (1/s), given by its vertices. Three
sources (issue 6, item 1):

* ``paper``: the box of Sec. IV, ω* = 0.35 rad/s, ξ* = 0.85, ±20 %, mapped to the smallest
  (ω², 2ξω) box that holds its image (as :class:`formation_dfd.detection.model.ParameterBox`);
* ``identified``: the box of the identified (ω, ξ) of the watched vehicles (followers 2-9; the
  leader on its own), from :func:`formation_dfd.identification.load_identified`, widened by a
  stated margin;
* a TOML file: ``omega = [min, max]`` and ``xi = [min, max]`` (a box, with an optional
  ``nominal = [ω*, ξ*]``), or ``vertices = [[ω², 2ξω], ...]`` (any convex polygon, with
  ``nominal``).

The (ω², 2ξω) box of an (ω, ξ) box holds pairs no (ω, ξ) in the box produces (its corners reach
ξ ≈ 1.5 for the paper's box): the design covers them too, and the certificate's grid spans them.
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from formation_dfd.errors import DesignError

__all__ = [
    "IDENTIFIED_MARGIN",
    "DesignPolytope",
    "Membership",
    "box_polytope",
    "identified_polytope",
    "load_polytope",
    "paper_polytope",
]

IDENTIFIED_MARGIN = 0.05
"""Relative widening of the identified box on each side: the noisy seeds' spread of the fits
(ω ± 0.002-0.010 rad/s, ξ ± 0.006-0.017 for the followers, docs/identification.md) is 1-3 % of
the values; 5 % covers it with room for an unseen seed."""

PARAMETER_LIMITS = (1e-4, 1e3)
"""Allowed ω (rad/s) and ξ: beyond them the model's coefficients under- or overflow the LMIs'
numerical range (ω² of 1e-8 to 1e6 against the unit blocks of Eq. (21))."""


@dataclass(frozen=True)
class Membership:
    """Whether a model lies in a polytope, and by how much it misses (0 inside)."""

    omega: float
    xi: float
    inside: bool
    distance: float  # in (ω², 2ξω) units: signed distance to the hull, < 0 inside
    omega_miss: float  # fraction of the box's ω range by which ω lies outside (0 inside)
    xi_miss: float  # same for ξ

    def to_dict(self) -> dict:
        return {
            "omega": self.omega,
            "xi": self.xi,
            "inside": self.inside,
            "hull_distance": self.distance,
            "omega_miss_fraction": self.omega_miss,
            "xi_miss_fraction": self.xi_miss,
        }


@dataclass(frozen=True, eq=False)
class DesignPolytope:
    """A polytope of (ω², 2ξω), its nominal model α* and where it came from."""

    name: str
    source: str
    vertices: NDArray[np.float64]  # (s, 2): (ω² [1/s²], 2ξω [1/s])
    nominal: tuple[float, float]  # (ω* rad/s, ξ*)
    omega_range: tuple[float, float] | None = None
    xi_range: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        v = np.asarray(self.vertices, dtype=float).reshape(-1, 2)
        if v.shape[0] < 1 or not np.all(np.isfinite(v)) or np.any(v <= 0.0):
            raise DesignError(
                f"polytope {self.name!r}: vertices must be finite pairs (ω², 2ξω) > 0"
            )
        v.setflags(write=False)
        object.__setattr__(self, "vertices", v)
        w, x = self.nominal
        if not (np.isfinite(w) and np.isfinite(x) and w > 0.0 and x > 0.0):
            raise DesignError(f"polytope {self.name!r}: the nominal (ω*, ξ*) must be positive")
        # the watcher inverts A*: Ã = A(α) - A* must be a deviation within the polytope
        inside = self.signed_distance(w * w, 2.0 * x * w)
        if inside > 1e-12 * max(1.0, w * w):
            raise DesignError(
                f"polytope {self.name!r}: the nominal model (ω* = {w:g} rad/s, ξ* = {x:g}) lies "
                "outside the polytope; move nominal inside or widen the box"
            )

    @property
    def nominal_coefficients(self) -> tuple[float, float]:
        w, x = self.nominal
        return w * w, 2.0 * x * w

    def _hull(self) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
        """Facet normals n and offsets b with n·p + b <= 0 inside; None for a degenerate hull."""
        from scipy.spatial import ConvexHull, QhullError

        if self.vertices.shape[0] < 3:
            return None
        try:
            hull = ConvexHull(self.vertices)
        except QhullError:
            return None
        return hull.equations[:, :2], hull.equations[:, 2]

    def signed_distance(self, stiffness: float, damping: float) -> float:
        """Largest facet violation of the point (0 on the boundary, < 0 inside)."""
        eq = self._hull()
        p = np.array([stiffness, damping])
        if eq is None:  # a point or a segment: distance to it
            v = self.vertices
            d = np.linalg.norm(v[:, None, :] - v[None, :, :], axis=2)
            i, j = np.unravel_index(np.argmax(d), d.shape)
            a, b = v[i], v[j]
            span = b - a
            length2 = float(span @ span)
            t = 0.0 if length2 == 0.0 else float(np.clip((p - a) @ span / length2, 0.0, 1.0))
            return float(np.linalg.norm(p - (a + t * span)))
        normals, offsets = eq
        return float(np.max(normals @ p + offsets))

    def membership(self, omega: float, xi: float) -> Membership:
        """Where the model (ω, ξ) lies relative to this polytope (1e-12 tolerance on the hull)."""
        d = self.signed_distance(omega * omega, 2.0 * xi * omega)

        def miss(value: float, rng: tuple[float, float] | None) -> float:
            if rng is None:
                return 0.0
            lo, hi = rng
            span = max(hi - lo, 1e-300)
            return float(max(lo - value, value - hi, 0.0) / span)

        return Membership(
            omega=float(omega),
            xi=float(xi),
            inside=d <= 1e-12,
            distance=d,
            omega_miss=miss(omega, self.omega_range),
            xi_miss=miss(xi, self.xi_range),
        )

    def grid(self, n: int = 20) -> list[tuple[float, float]]:
        """An n x n grid of the polytope's bounding box in (ω², 2ξω), points inside the hull.

        For a box it is the whole box, corners included (there ξ reaches far outside the (ω, ξ)
        box: the certificate must hold where the design claims it does).
        """
        lo, hi = self.vertices.min(axis=0), self.vertices.max(axis=0)
        ks = np.linspace(lo[0], hi[0], n)
        cs = np.linspace(lo[1], hi[1], n)
        pts = [(float(k), float(c)) for k in ks for c in cs]
        if self._hull() is None:
            return pts
        return [p for p in pts if self.signed_distance(*p) <= 1e-9 * max(1.0, abs(p[0]))]

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "source": self.source,
            "vertices_stiffness_damping": self.vertices.tolist(),
            "nominal_omega_xi": list(self.nominal),
            "omega_range": None if self.omega_range is None else list(self.omega_range),
            "xi_range": None if self.xi_range is None else list(self.xi_range),
        }


def box_polytope(
    name: str,
    source: str,
    omega_range: tuple[float, float],
    xi_range: tuple[float, float],
    nominal: tuple[float, float] | None = None,
) -> DesignPolytope:
    """The smallest (ω², 2ξω) box holding the image of an (ω, ξ) box (notes item 5).

    ω² grows with ω alone and 2ξω with both, so the box's corners are
    {ω_min², ω_max²} x {2 ξ_min ω_min, 2 ξ_max ω_max}.
    """
    (w0, w1), (x0, x1) = (float(v) for v in omega_range), (float(v) for v in xi_range)
    lo, hi = PARAMETER_LIMITS
    if not (lo <= w0 <= w1 <= hi and lo <= x0 <= x1 <= hi):
        raise DesignError(
            f"polytope {name!r}: omega and xi ranges must be increasing and lie in "
            f"[{lo:g}, {hi:g}] (got omega = [{w0:g}, {w1:g}] rad/s, xi = [{x0:g}, {x1:g}])"
        )
    nom = nominal if nominal is not None else (0.5 * (w0 + w1), 0.5 * (x0 + x1))
    vertices = np.array(
        [(k, c) for k in (w0 * w0, w1 * w1) for c in (2.0 * x0 * w0, 2.0 * x1 * w1)]
    )
    return DesignPolytope(name, source, vertices, nom, (w0, w1), (x0, x1))


def paper_polytope() -> DesignPolytope:
    """Sec. IV: ω* = 0.35 rad/s, ξ* = 0.85, maximal deviations 20 % of the nominal values."""
    w, x, d = 0.35, 0.85, 0.20
    return box_polytope(
        "paper",
        "Sec. IV: (0.35 rad/s, 0.85) ± 20 %",
        (w * (1 - d), w * (1 + d)),
        (x * (1 - d), x * (1 + d)),
        (w, x),
    )


def identified_polytope(
    vehicles: Mapping[int, tuple[float, float]],
    name: str,
    source: str,
    margin: float = IDENTIFIED_MARGIN,
) -> DesignPolytope:
    """The (ω, ξ) bounding box of identified vehicles, widened by ``margin`` on each side."""
    if not vehicles:
        raise DesignError(f"polytope {name!r}: no identified vehicle to bound")
    w = np.array([v[0] for v in vehicles.values()])
    x = np.array([v[1] for v in vehicles.values()])
    lo_w, hi_w = w.min() * (1 - margin), w.max() * (1 + margin)
    lo_x, hi_x = x.min() * (1 - margin), x.max() * (1 + margin)
    return box_polytope(name, source, (lo_w, hi_w), (lo_x, hi_x))


def load_polytope(path: str | Path) -> DesignPolytope:
    """A user's polytope from TOML: a box (``omega``, ``xi``) or ``vertices`` in (ω², 2ξω)."""
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError as exc:
        raise DesignError(f"polytope file {str(p)!r} does not exist") from exc
    except (UnicodeDecodeError, tomllib.TOMLDecodeError, OSError, RecursionError) as exc:
        raise DesignError(f"polytope file {str(p)!r} is not readable TOML ({exc})") from exc
    allowed = {"name", "omega", "xi", "nominal", "vertices"}
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise DesignError(
            f"polytope file: unknown key {unknown[0]!r} (allowed: {', '.join(sorted(allowed))})"
        )
    name = str(data.get("name", p.stem))

    def pair(key: str) -> tuple[float, float]:
        v = data[key]
        if not (
            isinstance(v, list)
            and len(v) == 2
            and all(isinstance(e, int | float) and not isinstance(e, bool) for e in v)
        ):
            raise DesignError(f"polytope file: {key} must be a list of two numbers")
        return float(v[0]), float(v[1])

    nominal = pair("nominal") if "nominal" in data else None
    if "vertices" in data:
        if "omega" in data or "xi" in data:
            raise DesignError("polytope file: give either vertices or omega and xi, not both")
        verts = data["vertices"]
        ok = isinstance(verts, list) and len(verts) >= 1
        rows = []
        for j, row in enumerate(verts if ok else []):
            if not (
                isinstance(row, list)
                and len(row) == 2
                and all(isinstance(e, int | float) and not isinstance(e, bool) for e in row)
            ):
                raise DesignError(f"polytope file: vertices[{j}] must be [ω², 2ξω], two numbers")
            rows.append((float(row[0]), float(row[1])))
        if not rows:
            raise DesignError("polytope file: vertices must be a non-empty list of [ω², 2ξω]")
        if nominal is None:
            raise DesignError("polytope file: a vertex list needs nominal = [ω*, ξ*]")
        return DesignPolytope(name, str(p), np.array(rows), nominal)
    if "omega" not in data or "xi" not in data:
        raise DesignError("polytope file: give omega = [min, max] and xi = [min, max], or vertices")
    return box_polytope(name, str(p), pair("omega"), pair("xi"), nominal)


class BoxLike:
    """The two things detection.team needs of a polytope: its nominal model and its vertices."""

    def __init__(self, polytope: DesignPolytope) -> None:
        from formation_dfd.detection.model import AxisModel

        self._poly = polytope
        self.nominal = AxisModel(*polytope.nominal)

    def vertex_matrices(self) -> list:
        return [
            (np.array([[0.0, 1.0], [-k, -c]]), np.array([[0.0], [k]]))
            for k, c in self._poly.vertices
        ]

    def coefficient_vertices(self) -> np.ndarray:
        return np.asarray(self._poly.vertices)


def box_like(polytope: DesignPolytope) -> BoxLike:
    """A polytope as the detection modules take a box (its nominal model and vertices)."""
    return BoxLike(polytope)
