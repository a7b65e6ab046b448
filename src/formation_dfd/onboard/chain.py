"""The detector's chain of Eqs. (13)-(15), discretised exactly for the loop's step.

For each design class (the leader, the followers; docs/design.md) the chain from the watcher's
estimate y of the watched vehicle's position to the residue r is
:func:`formation_dfd.onboard.observer.chain_matrices`, continuous-time
(``ṡ = A s + B y, r = C s + D y``). The loop holds y over each step of dt (the watcher's
estimate changes only at its steps), so the zero-order-hold discretisation
``Φ = e^{A dt}, Γ = ∫_0^dt e^{A t} dt B`` is exact for it (:func:`discrete_chain`).

A detector starts (at t = 0, or when a recovery gives it a new vehicle to watch) in the state
that a ramp y = y0 + v t through its present estimate of the watched vehicle's position y0 and
velocity v would have reached: ``s = M0 y0 + M1 v`` (:func:`ramp_start`), so that a vehicle
cruising when first watched gives no start-up transient beyond the cruise bias.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from formation_dfd.onboard.observer import ObserverDesign, chain_matrices

__all__ = ["DiscreteChain", "discrete_chain", "ramp_start"]


@dataclass(frozen=True)
class DiscreteChain:
    """One axis of the detector at step dt: ``s ← Φ s + Γ y``, ``r = C s + D y``."""

    phi: NDArray[np.float64]  # (S, S)
    gamma: NDArray[np.float64]  # (S,)
    c: NDArray[np.float64]  # (S,)
    d: float
    m0: NDArray[np.float64]  # (S,) steady state per metre of held y
    m1: NDArray[np.float64]  # (S,) ramp correction per m/s


def discrete_chain(
    design: ObserverDesign, nominal: tuple[float, float], tau_d: float, dt: float
) -> DiscreteChain:
    """The chain of Eqs. (13)-(15) for ``design``, exact at step ``dt`` with y held (ZOH).

    Parameters
    ----------
    design : ObserverDesign
    nominal : (float, float)
        (ω* rad/s, ξ*) of the model the watcher inverts (Eq. (14)).
    tau_d : float
        s, derivative filter of Eq. (15).
    dt : float
        s, the loop's step.
    """
    # Imported here: the figures' process (plots.figure_worker) imports this module, not SciPy.
    import scipy.linalg

    omega, xi = nominal
    a_star = np.array([[0.0, 1.0], [-(omega**2), -2.0 * xi * omega]])  # Eq. (1), Sec. IV
    a, b, c, d = chain_matrices(design, a_star, tau_d)
    n = a.shape[0]
    block = np.zeros((n + 1, n + 1))
    block[:n, :n], block[:n, n:] = a, b
    e = scipy.linalg.expm(block * dt)
    phi, gamma = e[:n, :n], e[:n, n]
    m0, m1 = ramp_start(phi, gamma, dt)
    return DiscreteChain(
        phi=phi,
        gamma=gamma,
        c=c[0].copy(),
        d=float(d[0, 0]),
        m0=m0,
        m1=m1,
    )


def ramp_start(
    phi: NDArray[np.float64], gamma: NDArray[np.float64], dt: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(M0, M1): the discrete chain's state on the ramp y_k = y0 + v k dt is M0 y0 + M1 v.

    With s_k = a + b k in ``s ← Φ s + Γ y``: b = (I − Φ)⁻¹ Γ v dt and a = (I − Φ)⁻¹ (Γ y0 − b),
    exact for the discrete system (not its continuous original, whose ramp state differs by
    the hold's half-step delay).
    """
    eye = np.eye(phi.shape[0])
    m0 = np.linalg.solve(eye - phi, gamma)
    m1 = -np.linalg.solve(eye - phi, m0) * dt
    return m0, m1
