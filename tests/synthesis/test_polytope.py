"""Design polytopes (synthesis.polytope): the paper's box, boxes of a fleet, user files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from formation_dfd.detection.model import ParameterBox
from formation_dfd.errors import DesignError
from formation_dfd.synthesis.polytope import (
    box_polytope,
    identified_polytope,
    load_polytope,
    paper_polytope,
)


def test_paper_box_is_the_model_modules_box() -> None:
    # two independent writings of notes item 5's (ω², 2ξω) box of Sec. IV
    np.testing.assert_allclose(
        np.sort(paper_polytope().vertices, axis=0),
        np.sort(ParameterBox().coefficient_vertices(), axis=0),
        rtol=1e-15,
    )


def test_box_corners_reach_outside_the_omega_xi_box() -> None:
    # the (ω², 2ξω) box holds (ω_min², 2 ξ_max ω_max): ξ = ξ_max ω_max / ω_min = 1.5 ξ_max·... for
    # the paper's box that corner has ω = 0.28 and ξ = 1.02 * 0.42 / 0.28 = 1.53
    poly = paper_polytope()
    k = 0.28**2
    c = 2 * 1.02 * 0.42
    assert poly.membership(np.sqrt(k), c / (2 * np.sqrt(k))).inside
    assert c / (2 * np.sqrt(k)) == pytest.approx(1.53, abs=1e-9)
    pts = np.array(poly.grid(20))
    assert len(pts) == 400
    assert np.isclose(pts, [k, c]).all(axis=1).any()  # the corner is on the certificate's grid


def test_membership_says_how_far_outside() -> None:
    poly = paper_polytope()  # ω in [0.28, 0.42], ξ in [0.68, 1.02]
    inside = poly.membership(0.35, 0.85)
    assert inside.inside and inside.distance < 0 and inside.omega_miss == 0.0
    # identified followers 2-3 under the printed law: ω = 0.481 and 0.463 (docs/identification.md)
    out = poly.membership(0.481, 0.777)
    assert not out.inside
    assert out.omega_miss == pytest.approx((0.481 - 0.42) / 0.14, rel=1e-12)
    assert out.distance > 0


def test_identified_box_bounds_every_vehicle_with_margin() -> None:
    fleet = {2: (0.481, 0.777), 5: (0.387, 0.815), 9: (0.350, 0.849)}
    poly = identified_polytope(fleet, "followers", "test", margin=0.05)
    assert poly.omega_range == pytest.approx((0.350 * 0.95, 0.481 * 1.05))
    assert poly.xi_range == pytest.approx((0.777 * 0.95, 0.849 * 1.05))
    assert all(poly.membership(*v).inside for v in fleet.values())


def test_user_files(tmp_path: Path) -> None:
    box = tmp_path / "box.toml"
    box.write_text("omega = [0.3, 0.5]\nxi = [0.7, 0.9]\nnominal = [0.4, 0.8]\n")
    poly = load_polytope(box)
    assert poly.nominal == (0.4, 0.8)
    np.testing.assert_allclose(poly.vertices.min(axis=0), [0.09, 2 * 0.7 * 0.3])
    tri = tmp_path / "tri.toml"
    tri.write_text("vertices = [[0.1, 0.5], [0.2, 0.5], [0.15, 0.9]]\nnominal = [0.38, 0.8]\n")
    poly = load_polytope(tri)
    assert poly.membership(np.sqrt(0.15), 0.6 / (2 * np.sqrt(0.15))).inside
    assert not poly.membership(np.sqrt(0.1), 0.9 / (2 * np.sqrt(0.1))).inside
    assert all(poly.signed_distance(*p) <= 1e-9 for p in poly.grid(10))


@pytest.mark.parametrize(
    "text, message",
    [
        ("omega = [0.5, 0.3]\nxi = [0.7, 0.9]\n", "increasing"),
        ("omega = [0.3, 0.5]\n", "give omega"),
        ("omega = [0.3, 0.5]\nxi = [0.7, 0.9]\ncolour = 1\n", "unknown key 'colour'"),
        ("vertices = [[0.1, 0.5], [0.2]]\nnominal = [0.3, 0.8]\n", r"vertices\[1\]"),
        ("vertices = [[0.1, 0.5]]\n", "needs nominal"),
        ("omega = [0.3, 'a']\nxi = [0.7, 0.9]\n", "two numbers"),
        ("omega = [0.3, nan]\nxi = [0.7, 0.9]\n", "must be increasing and lie in"),
        ("omega = [", "not readable TOML"),
        ("omega = [0.3, 0.5]\nxi = [0.7, 0.9]\nnominal = [0.6, 0.8]\n", "lies outside"),
        ("vertices = [[0.1, 0.5], [0.2, 0.5], [0.15, 0.9]]\nnominal = [0.1, 0.8]\n", "outside"),
    ],
)
def test_bad_files_are_refused_naming_the_key(tmp_path: Path, text: str, message: str) -> None:
    f = tmp_path / "p.toml"
    f.write_text(text)
    with pytest.raises(DesignError, match=message):
        load_polytope(f)


@given(lo=st.floats(-1e3, 1e3), span=st.floats(-1e3, 1e3))
def test_any_numeric_box_either_loads_or_names_the_problem(lo: float, span: float) -> None:
    try:
        poly = box_polytope("p", "test", (lo, lo + span), (0.5, 0.9))
    except DesignError as exc:
        assert "omega and xi ranges" in str(exc)
        assert not (1e-4 <= lo <= lo + span <= 1e3)
    else:
        assert np.all(poly.vertices > 0)


def test_binary_file_is_refused(tmp_path: Path) -> None:
    f = tmp_path / "p.toml"
    f.write_bytes(b"\xff\xfe\x00omega")
    with pytest.raises(DesignError, match="not readable TOML"):
        load_polytope(f)
