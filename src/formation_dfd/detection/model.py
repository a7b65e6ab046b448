"""The simplified closed-loop model of a neighbour, Eq. (1) and Sec. IV.

Per axis the paper models a vehicle in closed loop with its autopilot and guidance as a
second-order block driven by the guidance input (the neighbour's predecessor's position, less
the formation offset)::

    d/dt [x, xdot] = A_d(omega, xi) [x, xdot] + B_d(omega) u,
    A_d = [[0, 1], [-omega**2, -2 xi omega]],   B_d = [0, omega**2]^T,   y = x.

The uncertain parameter alpha = (omega, xi) lies in a box around alpha* = (0.35 rad/s, 0.85)
with +/- 20 % deviations (Sec. IV). A_d and B_d are affine in (omega**2, 2 xi omega), not in
(omega, xi), so the polytope of Eq. (1) is taken as the box in (omega**2, 2 xi omega) that
contains the image of the (omega, xi) box (reading notes, item 5). The detection uses the
planar part only, axis by axis (notes, item 6); the six-state model with its z couplings is
provided for completeness.
"""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np
from numpy.typing import ArrayLike, NDArray

from formation_dfd.errors import ModelError

__all__ = [
    "AXIS_OUTPUT",
    "SEC_IV_VEHICLES",
    "AxisModel",
    "ParameterBox",
    "axis_matrices",
    "check_minimum_phase",
    "six_state_matrices",
]

AXIS_OUTPUT: NDArray[np.float64] = np.array([[1.0, 0.0]])
"""C of one axis: the watcher measures the neighbour's position, shape (1, 2)."""

SEC_IV_VEHICLES: dict[int, tuple[float, float]] = {
    1: (0.65, 0.32),
    2: (0.35, 0.80),
    3: (0.35, 0.80),
    4: (0.39, 0.89),
    5: (0.33, 0.90),
    6: (0.33, 0.90),
    7: (0.35, 1.00),
    8: (0.35, 1.00),
    9: (0.33, 1.00),
}
"""(omega [rad/s], xi [-]) of each vehicle's simplified model, Sec. IV, numbered 1..9.

The paper prints vehicle 8 twice; the second entry (0.33, 1) is read as vehicle 9 (notes,
item 8).
"""


def axis_matrices(omega: float, xi: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """A_d(alpha) and B_d(alpha) of one axis (Sec. IV).

    Parameters
    ----------
    omega : float
        Natural frequency, rad/s, > 0.
    xi : float
        Damping ratio, dimensionless, > 0.

    Returns
    -------
    A : ndarray, shape (2, 2)
        State matrix on the state (position m, velocity m/s).
    B : ndarray, shape (2, 1)
        Input matrix; the input is a position reference, m.
    """
    return _axis_from_coefficients(omega**2, 2.0 * xi * omega)


def _axis_from_coefficients(
    stiffness: float, damping: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """A_d, B_d from (omega**2 [1/s^2], 2 xi omega [1/s]), in which they are affine."""
    a = np.array([[0.0, 1.0], [-stiffness, -damping]])
    b = np.array([[0.0], [stiffness]])
    return a, b


@dataclass(frozen=True)
class AxisModel:
    """One axis of the simplified model of Eq. (1) at a fixed alpha = (omega, xi).

    Defaults are the paper's nominal alpha* (Sec. IV).
    """

    omega: float = 0.35  # rad/s, natural frequency
    xi: float = 0.85  # -, damping ratio

    def __post_init__(self) -> None:
        if not (np.isfinite(self.omega) and self.omega > 0.0):
            raise ModelError(f"omega must be a positive number of rad/s (got {self.omega!r})")
        if not (np.isfinite(self.xi) and self.xi > 0.0):
            raise ModelError(f"xi must be a positive number (got {self.xi!r})")

    @property
    def a(self) -> NDArray[np.float64]:
        """A_d(alpha), shape (2, 2), 1/s and 1/s^2."""
        return axis_matrices(self.omega, self.xi)[0]

    @property
    def b(self) -> NDArray[np.float64]:
        """B_d(alpha), shape (2, 1), 1/s^2."""
        return axis_matrices(self.omega, self.xi)[1]

    def system(self) -> control.StateSpace:
        """The axis as a state-space system from the position reference (m) to position (m)."""
        return control.ss(self.a, self.b, AXIS_OUTPUT, np.zeros((1, 1)))


@dataclass(frozen=True)
class ParameterBox:
    """The box of alpha = (omega, xi) that the single observer must cover (Sec. IV).

    Defaults: alpha* = (0.35 rad/s, 0.85) and maximal deviations of 20 % of each nominal value,
    which the paper says bound vehicles 2 to 8.
    """

    omega_nominal: float = 0.35  # rad/s
    xi_nominal: float = 0.85  # -
    relative_deviation: float = 0.20  # -, fraction of the nominal value

    def __post_init__(self) -> None:
        if not 0.0 <= self.relative_deviation < 1.0:
            raise ModelError(
                f"relative_deviation must lie in [0, 1) (got {self.relative_deviation!r})"
            )
        AxisModel(self.omega_nominal, self.xi_nominal)  # validates the nominal values

    @property
    def nominal(self) -> AxisModel:
        """The model at alpha*."""
        return AxisModel(self.omega_nominal, self.xi_nominal)

    @property
    def omega_range(self) -> tuple[float, float]:
        """(min, max) of omega, rad/s."""
        d = self.relative_deviation
        return self.omega_nominal * (1.0 - d), self.omega_nominal * (1.0 + d)

    @property
    def xi_range(self) -> tuple[float, float]:
        """(min, max) of xi."""
        d = self.relative_deviation
        return self.xi_nominal * (1.0 - d), self.xi_nominal * (1.0 + d)

    def coefficient_vertices(self) -> NDArray[np.float64]:
        """Vertices of the polytope in (omega**2, 2 xi omega), shape (4, 2).

        omega**2 depends on omega alone and 2 xi omega increases with both omega and xi, so the
        smallest box holding the image of the (omega, xi) box has its corners at
        (omega_min**2 or omega_max**2) x (2 xi_min omega_min or 2 xi_max omega_max). The box
        also holds pairs that no (omega, xi) in the box produces: it is conservative (notes,
        item 5).
        """
        (w0, w1), (x0, x1) = self.omega_range, self.xi_range
        stiffness = (w0**2, w1**2)
        damping = (2.0 * x0 * w0, 2.0 * x1 * w1)
        return np.array([(k, c) for k in stiffness for c in damping])

    def vertex_matrices(self) -> list[tuple[NDArray[np.float64], NDArray[np.float64]]]:
        """[A_dj | B_dj] at each vertex j of the polytope of Eq. (1), in vertex order."""
        return [_axis_from_coefficients(k, c) for k, c in self.coefficient_vertices()]

    def contains(self, model: AxisModel) -> bool:
        """Whether a model's (omega**2, 2 xi omega) lies in the polytope."""
        v = self.coefficient_vertices()
        point = np.array([model.omega**2, 2.0 * model.xi * model.omega])
        return bool(np.all(point >= v.min(axis=0)) and np.all(point <= v.max(axis=0)))


def six_state_matrices(
    omega: float, xi: float, a1: float = -0.035, a2: float = 0.01
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """A_i(alpha), B_i(alpha) and the output matrix of the six-state model of Eq. (1), Sec. IV.

    State q = (x, xdot, y, ydot, z, zdot); the z velocity couples to the x and y velocities
    through a1 and a2 (1/s, Sec. IV defaults).

    Returns
    -------
    A : ndarray, shape (6, 6)
    B : ndarray, shape (6, 3)
    C : ndarray, shape (3, 6)
        Picks (x, y, z), as printed under Eq. (1).
    """
    a_d, b_d = axis_matrices(omega, xi)
    zero = np.zeros((2, 2))
    a31 = np.array([[0.0, 0.0], [0.0, a1]])
    a32 = np.array([[0.0, 0.0], [0.0, a2]])
    a = np.block([[a_d, zero, zero], [zero, a_d, zero], [a31, a32, a_d]])
    b = np.kron(np.eye(3), b_d)
    c = np.kron(np.eye(3), AXIS_OUTPUT)
    return a, b, c


def check_minimum_phase(
    a: ArrayLike,
    b: ArrayLike,
    c: ArrayLike,
    d: ArrayLike | None = None,
    *,
    margin: float = 0.0,
) -> NDArray[np.complex128]:
    """Refuse a neighbour model whose inversion would be unstable (notes, item 9).

    The input estimate of Eqs. (6) and (14) inverts the neighbour's nominal model; the
    inversion is stable only if every transmission zero lies in the open left half-plane.

    Parameters
    ----------
    a, b, c, d : array_like
        State-space matrices of the model from its input to the measured output; d defaults to
        zero.
    margin : float
        Required distance of the zeros from the imaginary axis, 1/s (zeros must satisfy
        Re z < -margin).

    Returns
    -------
    ndarray of complex
        The transmission zeros (empty for the second-order blocks of Sec. IV).

    Raises
    ------
    ModelError
        If the matrices do not fit together or a zero has Re z >= -margin.
    """
    a_, b_, c_ = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (a, b, c))
    d_ = np.zeros((c_.shape[0], b_.shape[1])) if d is None else np.atleast_2d(d).astype(float)
    try:
        zeros = np.asarray(control.ss(a_, b_, c_, d_).zeros(), dtype=complex)
    except ValueError as exc:
        raise ModelError(f"inconsistent model matrices: {exc}") from exc
    bad = zeros[zeros.real >= -margin]
    if bad.size:
        raise ModelError(
            "the neighbour model is not minimum phase (transmission zeros "
            f"{np.array2string(bad, precision=4)} are not left of Re s = {-margin:g}); "
            "the filtered inversion of Eqs. (6) and (14) would be unstable"
        )
    return zeros
