"""Detectability figures of Sec. III.A and III.C, Eqs. (8)-(12) and (26)-(27).

A step fault of amplitude D at t_f seen through an error transfer H(s) gives the residue
D * L^-1{H(s)/s}(t - t_f). The paper measures it with the rms over a window of length tau,
||x||_tau = sqrt(1/tau int_0^tau x^T x dt); Lambda_H(tau - t_f) is that rms of the step response
over the window that opens at the fault, [t_f, t_f + tau] (docs/detectability.md, decision D2).

The functions below are pure: they take systems or numbers and return numbers.
"""

from __future__ import annotations

import control
import numpy as np
import scipy.linalg
import scipy.special
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import cumulative_trapezoid

__all__ = [
    "hinf_norm",
    "hinf_norm_first_order",
    "lambda_h_first_order",
    "min_detectable_fault",
    "min_singular_value",
    "sliding_rms",
    "step_rms",
    "step_rms_matrix",
    "threshold",
    "window_rms",
]

_HINF_TOL = 1e-10  # relative tolerance of the Hamiltonian bisection in control.norm


def window_rms(t: ArrayLike, x: ArrayLike) -> float:
    """rms of a sampled signal over its whole time span, ||x||_tau (under Eq. (8)).

    Parameters
    ----------
    t : array_like, shape (n,)
        Increasing sample times, s; the window is [t[0], t[-1]].
    x : array_like, shape (n,) or (n, m)
        Samples; a vector signal is summed over its components (x^T x).

    Returns
    -------
    float
        sqrt(1/tau int x^T x dt) by the trapezoidal rule, in the unit of x.
    """
    t_ = np.asarray(t, dtype=float)
    sq = _squared_norm(x)
    span = t_[-1] - t_[0]
    if span <= 0.0:
        raise ValueError("the window must have a positive length")
    return float(np.sqrt(np.trapezoid(sq, t_) / span))


def sliding_rms(t: ArrayLike, x: ArrayLike, tau: float) -> NDArray[np.float64]:
    """rms over the trailing window [t - tau, t], the detector's decision signal (Sec. IV).

    Before a full window has elapsed (t < t[0] + tau) the signal is taken as zero before t[0],
    so the integral still divides by tau.

    Parameters
    ----------
    t : array_like, shape (n,)
        Increasing sample times, s.
    x : array_like, shape (n,) or (n, m)
        Samples.
    tau : float
        Window length, s, > 0.

    Returns
    -------
    ndarray, shape (n,)
        The windowed rms at each sample time.
    """
    if not tau > 0.0:
        raise ValueError(f"tau must be positive (got {tau!r})")
    t_ = np.asarray(t, dtype=float)
    cum = cumulative_trapezoid(_squared_norm(x), t_, initial=0.0)
    lagged = np.interp(t_ - tau, t_, cum, left=0.0)
    return np.sqrt(np.maximum(cum - lagged, 0.0) / tau)


def _squared_norm(x: ArrayLike) -> NDArray[np.float64]:
    x_ = np.asarray(x, dtype=float)
    return x_**2 if x_.ndim == 1 else np.sum(x_**2, axis=1)


def hinf_norm(system: control.LTI) -> float:
    """||H||_inf of a stable continuous-time system, by python-control (Hamiltonian bisection).

    Parameters
    ----------
    system : control.StateSpace or control.TransferFunction
        Asymptotically stable.

    Returns
    -------
    float
        The peak gain over frequency, in the unit of output per unit of input.
    """
    sys = control.ss(system)
    if np.any(np.real(sys.poles()) >= 0.0):
        raise ValueError("the H-infinity norm is only finite here for a stable system")
    return float(control.norm(_squared_up(sys), "inf", tol=_HINF_TOL, method="scipy"))


def _squared_up(sys: control.StateSpace) -> control.StateSpace:
    """Pad with zero outputs or inputs to a square system; the H-infinity norm is unchanged.

    python-control 0.10.2's scipy method sizes the identity of its Hamiltonian by the number
    of outputs where the number of inputs is meant, which fails for non-square systems.
    """
    ny, nu = sys.noutputs, sys.ninputs
    k = max(ny, nu)
    b = np.hstack([sys.B, np.zeros((sys.nstates, k - nu))])
    c = np.vstack([sys.C, np.zeros((k - ny, sys.nstates))])
    d = np.zeros((k, k))
    d[:ny, :nu] = sys.D
    return control.ss(sys.A, b, c, d)


def hinf_norm_first_order(a: float, lo: float, tau_f: float) -> float:
    """Closed form of ||H||_inf for the first-order example with a~ = 0 (Eq. (7)).

    ``|H(jw)|^2 = a^2 tau_f^2 w^2 / ((1 + tau_f^2 w^2)(w^2 + b^2))`` with ``b = a + L_o``
    peaks at ``w^2 = b / tau_f``, where it equals ``(a tau_f / (1 + tau_f b))^2``
    (docs/detectability.md).

    Parameters
    ----------
    a : float
        Nominal pole a*, 1/s.
    lo : float
        Observer gain L_o, 1/s.
    tau_f : float
        Time constant of the inversion filter of Eq. (6), s.

    Returns
    -------
    float
        ||H||_inf, dimensionless (x~ per unit of delta + e).
    """
    return a * tau_f / (1.0 + tau_f * (a + lo))


def threshold(e_bar: float, hinf: float) -> float:
    """J_th = 2 e_bar ||H||_inf, the paper's threshold (text under Eq. (11)).

    Parameters
    ----------
    e_bar : float
        Bound on the windowed rms of the disturbance, ||e||_tau <= e_bar (unit of e).
    hinf : float
        ||H||_inf of the error transfer.
    """
    return 2.0 * e_bar * hinf


def min_detectable_fault(e_bar: float, hinf: float, lambda_h: float) -> float:
    """The minimum detectable fault amplitude of Eq. (11): ``|D| >= 2 e_bar ||H||_inf / Lambda_H``.

    Parameters
    ----------
    e_bar : float
        Disturbance bound, unit of e.
    hinf : float
        ||H||_inf.
    lambda_h : float
        Lambda_H(tau - t_f), the rms of the unit-step response over the window after the fault.

    Returns
    -------
    float
        D_min, in the unit of delta.
    """
    return threshold(e_bar, hinf) / lambda_h


def lambda_h_first_order(a: float, lo: float, tau_f: float, tau: float) -> float:
    """Closed form of Lambda_H(tau - t_f) for the first-order example with a~ = 0 (Eq. (12)).

    With p = 1/tau_f, b = a + L_o, c = b - p and m = b + p, the unit-step response of H is
    y(t) = -(a/c) (exp(-p t) - exp(-b t)), so

        tau Lambda_H^2 = int_0^tau y^2 dt = (a/c)^2 [g(2p) + g(2b) - 2 g(m)],
        g(r) = (1 - exp(-r tau)) / r,

    which is the corrected Eq. (12) (derivation in docs/detectability.md). The bracket is a
    second difference of g with step c and cancels when c tau or c/m is small; there the exact
    series

        int_0^tau y^2 dt = a^2 sum_{j>=1} 2 c^(2j-2) P(2j+1, m tau) / m^(2j+1)

    (P the regularized lower incomplete gamma function) is summed instead. Both are exact; the
    switch only keeps the rounding error near machine precision, including at c = 0
    (tau_f (a + L_o) = 1, a double pole).

    Parameters
    ----------
    a : float
        Nominal pole a*, 1/s, > 0.
    lo : float
        Observer gain L_o, 1/s, >= 0.
    tau_f : float
        Inversion filter time constant, s, > 0.
    tau : float
        rms window length, s, > 0.

    Returns
    -------
    float
        Lambda_H, dimensionless (rms of x~ per unit step of delta).
    """
    p, b = 1.0 / tau_f, a + lo
    c, m = b - p, b + p
    if abs(c) * min(tau, 1.0 / m) < 0.1:
        j = np.arange(1, 31)
        terms = (
            2.0 * c ** (2 * j - 2) * scipy.special.gammainc(2 * j + 1, m * tau) / m ** (2 * j + 1)
        )
        integral = a**2 * float(np.sum(terms[::-1]))  # smallest first

    else:

        def g(r: float) -> float:
            return -np.expm1(-r * tau) / r

        integral = (a / c) ** 2 * (g(2.0 * p) + g(2.0 * b) - 2.0 * g(m))
    return float(np.sqrt(integral / tau))


def step_rms_matrix(system: control.LTI, tau: float) -> NDArray[np.float64]:
    """The matrix operator Lambda_G(tau - t_f) of Eq. (26), and Lambda_x of Eq. (8).

    Lambda = sqrt(1/tau int_0^tau Y(t)^T Y(t) dt) with Y(t) = L^-1{G(s)/s} the step-response
    matrix (outputs x inputs), the matrix square root taken as the positive semi-definite one.
    For a Hurwitz A, Y(t) = Y_inf + C exp(A t) X0 with X0 = A^-1 B and Y_inf = D - C X0, so the
    integral is exact in terms of expm(A tau), int_0^tau exp(A t) dt = A^-1 (expm(A tau) - I)
    and the finite-horizon observability Gramian W(tau) = W - expm(A tau)^T W expm(A tau),
    W the solution of A^T W + W A + C^T C = 0 (all decaying exponentials, so no overflow).

    Parameters
    ----------
    system : control.StateSpace or control.TransferFunction
        Continuous-time, asymptotically stable, shape (n_out, n_in).
    tau : float
        Window length, s, > 0.

    Returns
    -------
    ndarray, shape (n_in, n_in)
        Symmetric positive semi-definite, in the unit of output per unit of input.
    """
    if not tau > 0.0:
        raise ValueError(f"tau must be positive (got {tau!r})")
    sys = control.ss(system)
    a, b, c, dd = sys.A, sys.B, sys.C, sys.D
    if np.any(np.linalg.eigvals(a).real >= 0.0):
        raise ValueError("the step-response rms is computed here for a stable system only")
    x0 = np.linalg.solve(a, b)
    y_inf = dd - c @ x0
    e = scipy.linalg.expm(a * tau)
    phi = np.linalg.solve(a, e - np.eye(a.shape[0]))
    w_inf = scipy.linalg.solve_continuous_lyapunov(a.T, -c.T @ c)
    w_tau = w_inf - e.T @ w_inf @ e
    cross = y_inf.T @ c @ phi @ x0
    integral = tau * y_inf.T @ y_inf + cross + cross.T + x0.T @ w_tau @ x0
    mean_square = 0.5 * (integral + integral.T) / tau
    w, v = np.linalg.eigh(mean_square)
    return (v * np.sqrt(np.clip(w, 0.0, None))) @ v.T


def step_rms(system: control.LTI, tau: float) -> float:
    """Lambda_H(tau - t_f) of a single-input system: rms of its step response over [0, tau].

    Parameters
    ----------
    system : control.StateSpace or control.TransferFunction
        Single input (outputs are summed in x^T x).
    tau : float
        Window length, s.
    """
    lam = step_rms_matrix(system, tau)
    if lam.shape != (1, 1):
        raise ValueError("step_rms takes a single-input system; use step_rms_matrix")
    return float(lam[0, 0])


def min_singular_value(matrix: ArrayLike) -> float:
    """The smallest singular value, sigma_min, of the denominator of Eqs. (26)-(27)."""
    return float(np.linalg.svd(np.atleast_2d(matrix), compute_uv=False)[-1])
