"""The observer of Eq. (13) as data, and its measurement chain as plain matrices.

Kept free of python-control so that a run's detectors (``onboard``,
``simulation.detector_tables``) load with NumPy alone; ``detection.team`` and
``detection.residue`` build their transfer functions on these.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np
from numpy.typing import ArrayLike, NDArray

from formation_dfd.errors import ModelError

__all__ = ["InputFilter", "ObserverDesign", "chain_matrices", "input_filter_realization"]

AXIS_OUTPUT_ROW = np.array([[1.0, 0.0]])  # C of one axis (detection.model.AXIS_OUTPUT)


def _frozen(value: ArrayLike, shape: tuple[int, int], name: str) -> NDArray[np.float64]:
    arr = np.array(value, dtype=float)
    if arr.size != shape[0] * shape[1]:
        raise ModelError(f"{name} must have shape {shape} (got {arr.shape})")
    arr = arr.reshape(shape)
    arr.setflags(write=False)
    return arr


InputFilter = Literal["type-1", "type-2"]
"""The low-pass F(s) of the filtered inversion, Eq. (14).

"type-1": F = 1/(tau_f s + 1), as printed; 1 - F has one zero at s = 0, so the input estimate
lags a ramp by tau_f times its slope (the cruise bias of notes item 11).
"type-2": F = (2 tau_f s + 1)/(tau_f s + 1)^2; 1 - F = tau_f^2 s^2/(tau_f s + 1)^2 has a double
zero at s = 0, so a ramp is tracked with zero steady error (docs/detectability.md, R5).
"""


@dataclass(frozen=True, eq=False)
class ObserverDesign:
    """One axis of the observer of Eq. (13): A_F (2, 2), B_F (2, 1), C_F (1, 2), tau_f in s,
    and the input filter of Eq. (14) (see `InputFilter`)."""

    name: str
    a_f: NDArray[np.float64]
    b_f: NDArray[np.float64]
    c_f: NDArray[np.float64]
    tau_f: float = 5.0  # s, time constant of the input-estimate filter (Sec. IV)
    input_filter: InputFilter = "type-1"

    def __post_init__(self) -> None:
        object.__setattr__(self, "a_f", _frozen(self.a_f, (2, 2), "a_f"))
        object.__setattr__(self, "b_f", _frozen(self.b_f, (2, 1), "b_f"))
        object.__setattr__(self, "c_f", _frozen(self.c_f, (1, 2), "c_f"))
        if not self.tau_f > 0.0:
            raise ModelError(f"tau_f must be positive (got {self.tau_f!r})")
        if self.input_filter not in get_args(InputFilter):
            raise ModelError(
                f"input_filter must be one of {', '.join(get_args(InputFilter))} "
                f"(got {self.input_filter!r})"
            )
        if np.any(np.linalg.eigvals(self.a_f).real >= 0.0):
            raise ModelError(f"design {self.name!r}: A_F is not Hurwitz")


def input_filter_realization(
    kind: InputFilter, tau_f: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """(A_z, B_z, C_z) of the scalar input filter F(s) = C_z (sI - A_z)^-1 B_z of Eq. (14).

    Both filters are strictly proper with F(0) = 1, so s F(s) = C_z A_z (sI - A_z)^-1 B_z +
    C_z B_z is proper: the derivative in Eq. (14) is never formed.

    Parameters
    ----------
    kind : {"type-1", "type-2"}
    tau_f : float
        s, > 0.
    """
    if kind == "type-1":
        return np.array([[-1.0 / tau_f]]), np.array([[1.0 / tau_f]]), np.array([[1.0]])
    if kind == "type-2":
        # Controllable form of 1/(tau_f s + 1)^2, read out through (2 tau_f s + 1).
        a_z = np.array([[0.0, 1.0], [-1.0 / tau_f**2, -2.0 / tau_f]])
        return a_z, np.array([[0.0], [1.0 / tau_f**2]]), np.array([[1.0, 2.0 * tau_f]])
    raise ModelError(f"input_filter must be one of {', '.join(get_args(InputFilter))}")


def chain_matrices(
    design: ObserverDesign, a_star: ArrayLike, tau_d: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """(A, B, C, D) of the chain from the measured position y (m) to the residue r (m).

    Eqs. (13)-(15), one axis: qbar = [y, s y/(tau_d s + 1)] (Eq. (15)), the input estimate
    zeta = F(s) (s qbar - A* qbar) with the design's input filter F (Eq. (14)), the observer
    qh' = A_F qh + zeta + B_F y and r = y - C_F qh (Eq. (13)). States: the derivative filter
    d (1), the input filter z (2 per order of F), qh (2).

    Parameters
    ----------
    design : ObserverDesign
    a_star : array_like, shape (2, 2)
        A*, the nominal model the watcher inverts.
    tau_d : float
        s, > 0.
    """
    if not tau_d > 0.0:
        raise ModelError(f"tau_d must be positive (got {tau_d!r})")
    a_star = np.asarray(a_star, dtype=float)
    a_z, b_z, c_z = (
        np.kron(m, np.eye(2)) for m in input_filter_realization(design.input_filter, design.tau_f)
    )
    nz = a_z.shape[0]
    # qbar = qbar_d d + qbar_m y, with d' = (y - d)/tau_d the low-passed position.
    qbar_d = np.array([[0.0], [-1.0 / tau_d]])
    qbar_m = np.array([[1.0], [1.0 / tau_d]])
    state = np.block(
        [
            [np.array([[-1.0 / tau_d]]), np.zeros((1, nz)), np.zeros((1, 2))],
            [b_z @ qbar_d, a_z, np.zeros((nz, 2))],
            [c_z @ b_z @ qbar_d, c_z @ a_z - a_star @ c_z, design.a_f],
        ]
    )
    inputs = np.vstack([[[1.0 / tau_d]], b_z @ qbar_m, c_z @ b_z @ qbar_m + design.b_f])
    output = np.hstack([np.zeros((1, 1 + nz)), -design.c_f])
    return state, inputs, output, np.ones((1, 1))
