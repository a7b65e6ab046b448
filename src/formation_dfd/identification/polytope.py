"""The simplified model's values in the paper (Sec. IV) and its design box, Eq. (1).

The paper gives (ω_i, ξ_i) per vehicle and designs the observers on the box ω*, ξ* =
0.35 rad/s, 0.85 ± 20 %; :func:`polytope_miss` says how far an identified vehicle lies outside.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    pass


# Sec. IV: (ω_i in rad/s, ξ_i) of the simplified model, vehicles 1..9 (1 is the leader). The
# transcription prints vehicle 8 twice; the second entry (0.33, 1) is vehicle 9.
PAPER_OMEGA_XI: dict[int, tuple[float, float]] = {
    1: (0.65, 0.32),
    2: (0.35, 0.8),
    3: (0.35, 0.8),
    4: (0.39, 0.89),
    5: (0.33, 0.9),
    6: (0.33, 0.9),
    7: (0.35, 1.0),
    8: (0.35, 1.0),
    9: (0.33, 1.0),
}
POLYTOPE_NOMINAL: tuple[float, float] = (0.35, 0.85)  # (rad/s, 1): ω*, ξ* of Sec. IV
POLYTOPE_SPREAD = 0.2  # the box is nominal·[1 − 0.2, 1 + 0.2] in ω and in ξ (Sec. IV)


def in_polytope(omega: float, xi: float) -> bool:
    """Whether (ω, ξ) lies in the box of Sec. IV: ω*, ξ* = 0.35 rad/s, 0.85, ± 20 %."""
    w0, z0 = POLYTOPE_NOMINAL
    s = POLYTOPE_SPREAD
    return bool(w0 * (1 - s) <= omega <= w0 * (1 + s) and z0 * (1 - s) <= xi <= z0 * (1 + s))


def polytope_miss(
    omega: float,
    xi: float,
    nominal: tuple[float, float] = POLYTOPE_NOMINAL,
    spread: float = POLYTOPE_SPREAD,
) -> tuple[float, float]:
    """How far (ω, ξ) lies outside the box nominal·[1 − spread, 1 + spread], per coordinate.

    Returns
    -------
    (float, float)
        Distance of ω (rad/s) and of ξ to the nearest edge of their interval, 0 inside; a
        positive number above the box, negative below it.
    """
    out = []
    for value, centre in ((omega, nominal[0]), (xi, nominal[1])):
        lo, hi = centre * (1 - spread), centre * (1 + spread)
        out.append(value - hi if value > hi else value - lo if value < lo else 0.0)
    return out[0], out[1]
