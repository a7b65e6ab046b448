"""Eqs. (A3) and (A4): the leader's tracking law and the followers' distributed law.

Leader (A3)::   u = k_p (p* − p) − k_d ṗ
Follower (A4):: u_i = h_i( Σ_{j∈N_i} k_ij [p_j − p_i − p*_ij] ),
                h_i(s) = κ_i (k_p + k_d s) / (1 + τ_I s),
                p*_ij = ρ*_ij [cos(λ*_ij + ψ_i), sin(λ*_ij + ψ_i)]

u is the pair of pitch and roll commands (rad) handed to the autopilot of Eq. (A2).

The printed law feeds back relative position only, so on a straight leg a follower needs a
steady spacing error to hold the pitch that balances drag. ``feedforward="plan"`` adds, for
every vehicle, the attitude that balances drag at the mission plan's velocity where the vehicle
is about to be, ``feedforward_lookahead`` metres ahead along its course, averaged over
``feedforward_window`` metres of the plan's arc (docs/model.md, decision M6);
``feedforward="none"`` is the printed law.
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
    feedforward: Feedforward = "plan"  # "plan": (A4) + plan feed-forward (M6); "none": as printed
    feedforward_lookahead: Real = 3.0  # m: the plan is read this far ahead along the course
    feedforward_window: Real = 2.0  # m: arc length over which the plan's attitude is averaged
    heading_min_speed: Real = 0.2  # m/s: below this the course ψ_i is held, not recomputed
    altitude: Real = -10.0  # m, z_t (z positive down: −10 m is 10 m above the ground)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.feedforward_lookahead) and self.feedforward_lookahead >= 0):
            raise ValueError("guidance.feedforward_lookahead must be a finite number >= 0 (m)")
        if not (math.isfinite(self.feedforward_window) and self.feedforward_window >= 0):
            raise ValueError("guidance.feedforward_window must be a finite number >= 0 (m)")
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


@jit
def plan_feedforward(ff_table, cumulative, closed, segment, s, window):
    """The plan's drag-balancing attitude at arc length ``s``, averaged over ``window`` metres.

    The plan's attitude is piecewise constant (one value per segment, :func:`feedforward_table`);
    a vehicle that locates itself on the plan with an error of a few tenths of a metre (1 Hz GPS)
    would switch it early or late at every corner. Averaging over the arc
    ``[s − window/2, s + window/2]`` turns each switch into a ramp of ``window`` metres, so a
    location error shifts the ramp instead of triggering the whole step (docs/model.md, M6).
    On an open path: none once ``s`` reaches the end (the look-ahead point has left the plan:
    time to stop), the first segment's value before the start (the vehicles start in a line on
    the first leg), and within the window, nothing past the end. ``window = 0`` is the
    segment's own value.

    Parameters
    ----------
    ff_table : numpy.ndarray, shape (n_segments, 2)
        Pitch and roll of each segment, rad.
    cumulative : numpy.ndarray, shape (n_segments + 1,)
        Arc length at each vertex and at the path end, m.
    closed : bool
        Whether the path loops.
    segment : int
        Segment holding ``s`` (from :func:`~formation_dfd.trajectories.path.project_onto_path`).
    s : float
        Arc length, m.
    window : float
        Averaging length, m (>= 0).

    Returns
    -------
    (float, float)
        Pitch and roll feed-forward, rad.
    """
    n = ff_table.shape[0]
    length = cumulative[n]
    if not closed and s >= length:
        return 0.0, 0.0
    if window <= 0.0:
        return ff_table[segment, 0], ff_table[segment, 1]
    half = 0.5 * window
    acc0 = 0.0
    acc1 = 0.0
    # Divided by the sum of the pieces rather than by ``window``: where the attitude is
    # constant the mean is then that value to rounding, however small the window is against s.
    covered = 0.0
    # Forward from s to s + half, segment by segment (wrapping round a closed path).
    k = segment
    shift = 0.0
    lo = s
    end_arc = s + half
    while lo < end_arc:
        hi = min(cumulative[k + 1] + shift, end_arc)
        if hi > lo:
            acc0 += (hi - lo) * ff_table[k, 0]
            acc1 += (hi - lo) * ff_table[k, 1]
            covered += hi - lo
            lo = hi
        if lo >= end_arc:
            break
        k += 1
        if k == n:
            if not closed:
                covered += end_arc - lo  # past the end of an open plan: no feed-forward
                break
            k = 0
            shift += length
    # Backward from s to s − half.
    k = segment
    shift = 0.0
    hi = s
    start_arc = s - half
    while hi > start_arc:
        lo = max(cumulative[k] + shift, start_arc)
        if hi > lo:
            acc0 += (hi - lo) * ff_table[k, 0]
            acc1 += (hi - lo) * ff_table[k, 1]
            covered += hi - lo
            hi = lo
        if hi <= start_arc:
            break
        k -= 1
        if k < 0:
            if not closed:
                # Before the start of an open plan: its first leg.
                acc0 += (hi - start_arc) * ff_table[0, 0]
                acc1 += (hi - start_arc) * ff_table[0, 1]
                covered += hi - start_arc
                break
            k = n - 1
            shift -= length
    if covered <= 0.0:  # a window below the arc's resolution: the segment's own value
        return ff_table[segment, 0], ff_table[segment, 1]
    return acc0 / covered, acc1 / covered


@jit(inline="always")
def drag_feedforward(drag, velocity, net_weight):
    """Attitude that balances linear drag at a level cruise velocity, rad: atan(C v/(F_g − F_B)).

    From Eq. (A1) at constant velocity and altitude: ΣF cos γ = F_g − F_B and ΣF sin γ = C ẋ.
    """
    return math.atan(drag * velocity / net_weight)
