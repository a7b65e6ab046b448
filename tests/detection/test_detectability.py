"""Detectability figures, Eqs. (8)-(12): closed forms against independent computations."""

from __future__ import annotations

import itertools

import control
import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import quad

from formation_dfd.detection import detectability as d
from formation_dfd.detection.first_order import FirstOrderParams, error_transfer

GRID = list(
    itertools.product(
        (0.1, 0.5, 1.0, 3.0),  # a*, 1/s
        (0.0, 0.5, 2.0, 10.0),  # L_o, 1/s
        (0.2, 1.0, 5.0, 20.0),  # tau_f, s
        (0.05, 1.0, 10.0),  # tau, s
    )
)


def _step_response_by_expm(sys: control.StateSpace):
    """y(t) = [C D] expm([[A, B], [0, 0]] t) [0; 1]: the step response, independent of Eq. (12)."""
    n = sys.nstates
    a_bar = np.block([[sys.A, sys.B], [np.zeros((1, n + 1))]])
    c_bar = np.hstack([sys.C, sys.D])
    x0 = np.zeros(n + 1)
    x0[-1] = 1.0
    return lambda t: float((c_bar @ scipy.linalg.expm(a_bar * t) @ x0)[0])


def _step_response_modal(sys: control.StateSpace):
    """y(t) = Y_inf + C V exp(L t) V^-1 A^-1 B from an eigendecomposition (distinct poles)."""
    lam, v = np.linalg.eig(sys.A)
    x0 = np.linalg.solve(sys.A, sys.B)[:, 0]
    y_inf = float(sys.D[0, 0] - (sys.C @ x0)[0])
    left = (sys.C @ v)[0]
    right = np.linalg.solve(v, x0)
    return lambda t: y_inf + float(np.real(np.sum(left * np.exp(lam * t) * right)))


def _distinct_poles(sys: control.StateSpace) -> bool:
    lam = np.linalg.eigvals(sys.A)
    gaps = np.abs(lam[:, None] - lam[None, :])
    np.fill_diagonal(gaps, np.inf)
    return bool(np.min(gaps) > 1e-2 * np.max(np.abs(lam)))


def _lambda_by_quadrature(sys: control.StateSpace, tau: float, modal: bool = True) -> float:
    # The modal form is fast but ill-conditioned near a double pole; expm is used there.
    fast = modal and _distinct_poles(sys)
    y = _step_response_modal(sys) if fast else _step_response_by_expm(sys)
    val, err = quad(lambda t: y(t) ** 2, 0.0, tau, epsabs=0.0, epsrel=1e-13, limit=200)
    assert err <= 1e-12 * val
    return float(np.sqrt(val / tau))


@pytest.mark.parametrize(("a", "lo", "tau_f", "tau"), GRID)
def test_closed_form_lambda_h_equals_quadrature(a, lo, tau_f, tau) -> None:
    # quad is asked for 1e-13 relative on a smooth integrand; 1e-9 leaves room for the
    # conditioning of expm and the cancellation guard of the closed form (both ~1e-14).
    sys = control.ss(error_transfer(FirstOrderParams(a=a, lo=lo, tau_f=tau_f, tau=tau)))
    closed = d.lambda_h_first_order(a, lo, tau_f, tau)
    assert closed == pytest.approx(_lambda_by_quadrature(sys, tau), rel=1e-9)


@pytest.mark.parametrize("offset", [0.0, 1e-12, 1e-8, 1e-5, 1e-3, 0.05, 0.2])
def test_closed_form_is_accurate_near_the_double_pole(offset: float) -> None:
    # tau_f (a + L_o) = 1 makes the two poles coincide; the series branch must carry on.
    a, tau_f, tau = 1.0, 0.5, 1.0
    lo = 1.0 / tau_f - a + offset
    sys = control.ss(error_transfer(FirstOrderParams(a=a, lo=lo, tau_f=tau_f, tau=tau)))
    assert d.lambda_h_first_order(a, lo, tau_f, tau) == pytest.approx(
        _lambda_by_quadrature(sys, tau, modal=False), rel=1e-9
    )


@pytest.mark.parametrize(("a", "lo", "tau_f", "tau"), GRID[::7])
def test_van_loan_gramian_equals_closed_form(a, lo, tau_f, tau) -> None:
    # Two exact methods; 1e-9 covers expm's rounding on the stiffest grid points.
    h = error_transfer(FirstOrderParams(a=a, lo=lo, tau_f=tau_f, tau=tau))
    assert d.step_rms(h, tau) == pytest.approx(d.lambda_h_first_order(a, lo, tau_f, tau), rel=1e-9)


def test_van_loan_gramian_equals_quadrature_with_uncertainty() -> None:
    # a~ != 0 has no closed form here: the numerical value is checked by quadrature.
    h = control.ss(error_transfer(FirstOrderParams(a=1.0, a_tilde=0.4, lo=2.0, tau_f=5.0)))
    assert d.step_rms(h, 1.0) == pytest.approx(_lambda_by_quadrature(h, 1.0), rel=1e-9)


def test_matrix_operator_of_a_diagonal_system() -> None:
    # Lambda_G of diag(G1, G2) is diag(Lambda_G1, Lambda_G2); sigma_min picks the smaller.
    g1 = error_transfer(FirstOrderParams(a=1.0, lo=2.0, tau_f=5.0))
    g2 = error_transfer(FirstOrderParams(a=0.5, lo=0.0, tau_f=1.0))
    lam = d.step_rms_matrix(control.append(control.ss(g1), control.ss(g2)), 1.0)
    l1, l2 = d.step_rms(g1, 1.0), d.step_rms(g2, 1.0)
    np.testing.assert_allclose(lam, np.diag([l1, l2]), rtol=1e-10, atol=1e-14)
    assert d.min_singular_value(lam) == pytest.approx(min(l1, l2), rel=1e-10)


@pytest.mark.parametrize(
    ("a", "lo", "tau_f"), [(1.0, 2.0, 5.0), (0.1, 0.0, 0.2), (3.0, 10.0, 20.0), (0.5, 0.5, 1.0)]
)
def test_hinf_norm_closed_form_python_control_and_sweep(a, lo, tau_f) -> None:
    h = error_transfer(FirstOrderParams(a=a, lo=lo, tau_f=tau_f))
    closed = d.hinf_norm_first_order(a, lo, tau_f)
    # python-control's bisection is asked for 1e-10 relative.
    assert d.hinf_norm(h) == pytest.approx(closed, rel=1e-9)
    # An independent dense sweep straddling the peak w* = sqrt((a + L_o)/tau_f): a grid with
    # 1e-4 relative spacing misses the (quadratic) peak by at most ~1e-8 relative.
    w_peak = np.sqrt((a + lo) / tau_f)
    w = w_peak * np.geomspace(0.5, 2.0, 20001)
    sweep = np.max(np.abs(h(1j * w)))
    assert sweep == pytest.approx(closed, rel=1e-7)
    assert sweep <= closed * (1 + 1e-12)
    # The sweep over a wide band never exceeds the norm.
    wide = np.geomspace(1e-4, 1e4, 4001)
    assert np.max(np.abs(h(1j * wide))) <= closed * (1 + 1e-12)


def test_hinf_norm_of_a_non_square_system() -> None:
    # python-control 0.10.2 fails on non-square systems; the padding keeps the norm.
    g = control.ss([[-1.0]], [[1.0, 2.0]], [[1.0]], [[0.0, 0.0]])
    assert d.hinf_norm(g) == pytest.approx(np.sqrt(5.0), rel=1e-9)
    tall = control.ss([[-1.0]], [[1.0]], [[1.0], [2.0]], [[0.0], [0.0]])
    assert d.hinf_norm(tall) == pytest.approx(np.sqrt(5.0), rel=1e-9)


def test_hinf_norm_refuses_unstable() -> None:
    with pytest.raises(ValueError, match="stable"):
        d.hinf_norm(control.tf([1.0], [1.0, -1.0]))


def test_threshold_and_min_detectable_fault() -> None:
    assert d.threshold(0.1, 0.3125) == pytest.approx(0.0625)
    assert d.min_detectable_fault(0.1, 0.3125, 0.25) == pytest.approx(0.25)


def test_window_and_sliding_rms() -> None:
    t = np.linspace(0.0, 2 * np.pi, 20001)
    x = np.sin(t)
    # Exact rms of sin over a period is 1/sqrt(2); trapezoid error is O(dt^2) ~ 1e-8.
    assert d.window_rms(t, x) == pytest.approx(1 / np.sqrt(2), rel=1e-7)
    s = d.sliding_rms(t, np.ones_like(t), 1.0)
    np.testing.assert_allclose(s[t >= 1.0], 1.0, rtol=1e-9)
    np.testing.assert_allclose(s[t < 1.0], np.sqrt(t[t < 1.0]), rtol=1e-9, atol=1e-12)
    with pytest.raises(ValueError):
        d.sliding_rms(t, x, 0.0)
