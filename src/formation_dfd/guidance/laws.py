"""Eqs. (A3) and (A4): the leader's tracking law and the followers' distributed law.

Leader (A3)::   u = k_p (p* − p) − k_d ṗ
Follower (A4):: u_i = h_i( Σ_{j∈N_i} k_ij [p_j − p_i − p*_ij] ),
                h_i(s) = κ_i (k_p + k_d s) / (1 + τ_I s),
                p*_ij = ρ*_ij [cos(λ*_ij + ψ_i), sin(λ*_ij + ψ_i)]

u is the pair of pitch and roll commands (rad) handed to the autopilot of Eq. (A2).

The printed law feeds back relative position only, so on a straight leg a follower needs a
steady spacing error to hold the pitch that balances drag. ``feedforward="plan"`` adds, for
every vehicle, the attitude that balances drag at the mission plan's velocity where the vehicle
is about to be, ``feedforward_lookahead`` metres ahead along its course (docs/model.md,
decision M6); ``feedforward="none"`` is the printed law.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from formation_dfd.compiled import jit
from formation_dfd.strict_types import SECTION_CONFIG, Flag, Int, Real  # noqa: F401

# Appendix A: κ_1 = 0.4, κ_2 = κ_3 = 0.3, κ_4 = 0.25, κ_5 = κ_6 = 0.23, κ_7 = κ_8 = 0.21, κ_9 = 0.2.
PAPER_KAPPA: tuple[float, ...] = (0.4, 0.3, 0.3, 0.25, 0.23, 0.23, 0.21, 0.21, 0.2)

Feedforward = Literal["plan", "none"]


@dataclass(frozen=True)
class GuidanceParams:
    """Gains of Eqs. (A3)–(A4) and the formation geometry."""

    __pydantic_config__ = SECTION_CONFIG

    kp: Real = 0.5  # rad/m, k_p (leader and followers)
    kd: Real = 0.7  # rad s/m, k_d (leader and followers)
    tau_i: Real = 0.05  # s, τ_I of h_i(s)
    kappa: tuple[float, ...] = PAPER_KAPPA  # κ_i for vehicles 1, 2, ...; the last one repeats
    spacing: Real = 1.0  # m, ρ*_ij
    angle: Real = 0.0  # rad, λ*_ij
    feedforward: Feedforward = "plan"
    feedforward_lookahead: Real = 3.0  # m: the plan is read this far ahead along the course
    heading_min_speed: Real = 0.2  # m/s: below this the course ψ_i is held, not recomputed
    altitude: Real = -10.0  # m, z_t (z positive down: −10 m is 10 m above the ground)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.feedforward_lookahead) and self.feedforward_lookahead >= 0):
            raise ValueError("guidance.feedforward_lookahead must be a finite number >= 0 (m)")
        for name in ("kp", "kd", "tau_i", "spacing", "heading_min_speed"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"guidance.{name} must be a finite number > 0, got {value!r}")
        if not self.kappa or any(not (math.isfinite(k) and k > 0) for k in self.kappa):
            raise ValueError("guidance.kappa must be a non-empty list of numbers > 0")
        if self.feedforward not in ("plan", "none"):
            raise ValueError("guidance.feedforward must be 'plan' or 'none'")


def kappa_for(params: GuidanceParams, n_vehicles: int) -> np.ndarray:
    """κ_i for vehicles 1..n, shape (n,): the listed values, the last one repeated."""
    k = list(params.kappa)[:n_vehicles]
    k += [params.kappa[-1]] * (n_vehicles - len(k))
    return np.asarray(k, dtype=np.float64)


@jit(inline="always")
def formation_offset(spacing, cos_angle, sin_angle, cos_heading, sin_heading):
    """p*_ij of Eq. (A4): ρ* [cos(λ* + ψ_i), sin(λ* + ψ_i)], m.

    Takes cos/sin of λ* and ψ_i (the simulator keeps the course as a unit vector) and expands
    the sums by angle addition.
    """
    return (
        spacing * (cos_angle * cos_heading - sin_angle * sin_heading),
        spacing * (sin_angle * cos_heading + cos_angle * sin_heading),
    )


def feedforward_table(
    path_vertices: np.ndarray,
    closed: bool,
    path_speed: float,
    drag_x: float,
    drag_y: float,
    net_weight: float,
) -> np.ndarray:
    """Drag-balancing pitch and roll of each plan segment, rad, shape (n_segments, 2).

    Segment k runs from vertex k to vertex k+1 (the last to vertex 0 on a closed path), flown at
    ``path_speed`` (m/s): atan(C v_k / (F_g − F_B)) per axis, see :func:`drag_feedforward`.
    """
    v = np.asarray(path_vertices, dtype=np.float64)
    ends = np.roll(v, -1, axis=0) if closed else v[1:]
    d = ends - v[: len(ends)]
    t = d / np.hypot(d[:, 0], d[:, 1])[:, None]
    return np.column_stack(
        (
            np.arctan(drag_x * path_speed * t[:, 0] / net_weight),
            np.arctan(drag_y * path_speed * t[:, 1] / net_weight),
        )
    )


@jit(inline="always")
def drag_feedforward(drag, velocity, net_weight):
    """Attitude that balances linear drag at a level cruise velocity, rad: atan(C v/(F_g − F_B)).

    From Eq. (A1) at constant velocity and altitude: ΣF cos γ = F_g − F_B and ΣF sin γ = C ẋ.
    """
    return math.atan(drag * velocity / net_weight)
