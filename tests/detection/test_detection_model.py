"""The simplified neighbour model of Eq. (1) / Sec. IV and its polytope."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from formation_dfd.detection.model import (
    SEC_IV_VEHICLES,
    AxisModel,
    ParameterBox,
    axis_matrices,
    check_minimum_phase,
    six_state_matrices,
)
from formation_dfd.errors import ModelError


def test_axis_matrices_match_sec_iv() -> None:
    a, b = axis_matrices(0.35, 0.85)
    np.testing.assert_array_equal(a, [[0.0, 1.0], [-(0.35**2), -2 * 0.85 * 0.35]])
    np.testing.assert_array_equal(b, [[0.0], [0.35**2]])


def test_axis_has_unit_dc_gain_and_the_right_poles() -> None:
    m = AxisModel(0.35, 0.85)
    poles = np.sort_complex(m.system().poles())
    expected = np.sort_complex(np.roots([1.0, 2 * 0.85 * 0.35, 0.35**2]))
    np.testing.assert_allclose(poles, expected, rtol=1e-12)
    assert float(np.squeeze(m.system().dcgain())) == pytest.approx(1.0, rel=1e-12)


def test_polytope_contains_the_image_of_the_box() -> None:
    box = ParameterBox()
    (w0, w1), (x0, x1) = box.omega_range, box.xi_range
    assert (w0, w1) == pytest.approx((0.28, 0.42))
    assert (x0, x1) == pytest.approx((0.68, 1.02))
    for w, x in itertools.product(np.linspace(w0, w1, 7), np.linspace(x0, x1, 7)):
        assert box.contains(AxisModel(w, x))
    assert not box.contains(AxisModel(0.65, 0.32))  # the leader lies outside (notes, item 1)


def test_vertex_matrices_are_affine_corners() -> None:
    box = ParameterBox()
    vertices = box.coefficient_vertices()
    assert vertices.shape == (4, 2)
    for (k, c), (a, b) in zip(vertices, box.vertex_matrices(), strict=True):
        np.testing.assert_array_equal(a, [[0.0, 1.0], [-k, -c]])
        np.testing.assert_array_equal(b, [[0.0], [k]])
    # Every follower of Sec. IV that the paper says the box covers (2 to 8) is inside.
    for i in range(2, 9):
        assert box.contains(AxisModel(*SEC_IV_VEHICLES[i]))


def test_six_state_model_blocks() -> None:
    a, b, c = six_state_matrices(0.35, 0.85)
    a_d, b_d = axis_matrices(0.35, 0.85)
    np.testing.assert_array_equal(a[4:, 4:], a_d)
    assert a[5, 1] == -0.035 and a[5, 3] == 0.01
    np.testing.assert_array_equal(b[2:4, 1:2], b_d)
    np.testing.assert_array_equal(c @ np.arange(6.0), [0.0, 2.0, 4.0])


def test_second_order_blocks_are_minimum_phase() -> None:
    m = AxisModel()
    assert check_minimum_phase(m.a, m.b, [[1.0, 0.0]]).size == 0
    a, b, c = six_state_matrices(0.35, 0.85)
    check_minimum_phase(a, b, c)


def test_non_minimum_phase_model_is_refused() -> None:
    # (1 - s) / (s^2 + s + 1): a zero at s = +1.
    a = [[0.0, 1.0], [-1.0, -1.0]]
    b = [[0.0], [1.0]]
    c = [[1.0, -1.0]]
    with pytest.raises(ModelError, match="not minimum phase"):
        check_minimum_phase(a, b, c)
    # A zero at -0.5 passes, and fails once a margin of 1 is required.
    check_minimum_phase(a, b, [[1.0, 2.0]])
    with pytest.raises(ModelError):
        check_minimum_phase(a, b, [[1.0, 2.0]], margin=1.0)


@given(
    omega=st.one_of(st.floats(max_value=0.0), st.just(float("nan")), st.just(float("inf"))),
)
def test_invalid_omega_is_refused(omega: float) -> None:
    with pytest.raises(ModelError, match="omega"):
        AxisModel(omega=omega)


@given(dev=st.one_of(st.floats(max_value=-1e-12), st.floats(min_value=1.0)))
def test_invalid_box_deviation_is_refused(dev: float) -> None:
    with pytest.raises(ModelError, match="relative_deviation"):
        ParameterBox(relative_deviation=dev)
