"""Eqs. (A3) and (A4): the leader's tracking law and the followers' distributed law.

Leader (A3) and follower (A4)::

    u   = k_p (p* − p) − k_d ṗ                                   (A3)
    u_i = h_i( Σ_{j∈N_i} k_ij [p_j − p_i − p*_ij] ),             (A4)
          h_i(s) = κ_i (k_p + k_d s) / (1 + τ_I s),
          p*_ij = ρ*_ij [cos(λ*_ij + ψ_i), sin(λ*_ij + ψ_i)]

u is the pair of pitch and roll commands (rad) handed to the autopilot of Eq. (A2).

The printed law feeds back relative position only, so on a straight leg a follower needs a
steady spacing error to hold the pitch that balances drag. ``feedforward="plan"`` adds, for
every vehicle, the attitude that balances drag at the mission plan's velocity where the vehicle
is about to be, ``feedforward_lookahead`` metres ahead along its course, averaged over
``feedforward_window`` metres of the plan's arc, with the plan's acceleration there
(``feedforward_acceleration``), inverted exactly through Eq. (A1) (docs/model.md, decision M6);
``feedforward="none"`` is the printed law.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from formation_dfd.compiled import jit, jit_inline
from formation_dfd.strict_types import SECTION_CONFIG, Flag, Int, Real, Reals  # noqa: F401

# Appendix A: κ_1 = 0.4, κ_2 = κ_3 = 0.3, κ_4 = 0.25, κ_5 = κ_6 = 0.23, κ_7 = κ_8 = 0.21, κ_9 = 0.2.
PAPER_KAPPA: tuple[float, ...] = (0.4, 0.3, 0.3, 0.25, 0.23, 0.23, 0.21, 0.21, 0.2)

Feedforward = Literal["plan", "none"]


@dataclass(frozen=True)
class GuidanceParams:
    """Gains of Eqs. (A3)–(A4) and the formation geometry.

    ``spacing`` is ρ* (m) and ``angle`` λ* (rad) of Eq. (A4); ``altitude`` the NED z
    reference, m (negative: above the ground).

    Examples
    --------
    >>> import formation_dfd as fd
    >>> guidance = fd.GuidanceParams()
    >>> guidance.spacing, guidance.angle, guidance.altitude
    (1.0, 0.0, -10.0)
    """

    __pydantic_config__ = SECTION_CONFIG

    kp: Real = 0.5  # rad/m, k_p (leader and followers)
    kd: Real = 0.7  # rad s/m, k_d (leader and followers)
    tau_i: Real = 0.05  # s, τ_I of h_i(s)
    kappa: Reals = PAPER_KAPPA  # κ_i for vehicles 1, 2, ...; the last one repeats
    spacing: Real = 1.0  # m, ρ*_ij
    angle: Real = 0.0  # rad, λ*_ij
    feedforward: Feedforward = "plan"  # "plan": (A4) + plan feed-forward (M6); "none": as printed
    feedforward_lookahead: Real = 2.0  # m: the plan is read this far ahead along the course
    feedforward_window: Real = 2.0  # m: arc length over which the plan's velocity is averaged
    feedforward_acceleration: Flag = True  # with the plan's acceleration, not drag alone
    heading_min_speed: Real = 0.2  # m/s: below this the course ψ_i is held, not recomputed
    altitude: Real = -10.0  # m, z_t (z positive down: −10 m is 10 m above the ground)
    relink_blend: Real = 5.0  # s, τ_b: a re-link's new error acts as 1 − e^{−t/τ_b} (0: at once)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.feedforward_lookahead) and self.feedforward_lookahead >= 0):
            raise ValueError("guidance.feedforward_lookahead must be a finite number >= 0 (m)")
        w = self.feedforward_window
        if not (math.isfinite(w) and (w == 0.0 or 0.01 <= w <= 10_000.0)):
            raise ValueError(
                "guidance.feedforward_window must be 0 (the plan read at a point) or between "
                f"0.01 and 10000 m, got {w!r}"
            )
        for name in ("kp", "kd", "tau_i", "spacing", "heading_min_speed"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"guidance.{name} must be a finite number > 0, got {value!r}")
        if not (math.isfinite(self.relink_blend) and self.relink_blend >= 0):
            raise ValueError(
                f"guidance.relink_blend must be a finite number >= 0 (s), got {self.relink_blend!r}"
            )
        if not self.kappa or any(not (math.isfinite(k) and k > 0) for k in self.kappa):
            raise ValueError("guidance.kappa must be a non-empty list of numbers > 0")
        if self.feedforward not in ("plan", "none"):
            raise ValueError("guidance.feedforward must be 'plan' or 'none'")


def kappa_for(params: GuidanceParams, n_vehicles: int) -> np.ndarray:
    """κ_i for vehicles 1..n, shape (n,): the listed values, the last one repeated."""
    k = list(params.kappa)[:n_vehicles]
    k += [params.kappa[-1]] * (n_vehicles - len(k))
    return np.asarray(k, dtype=np.float64)


@jit_inline
def formation_offset(spacing, cos_angle, sin_angle, cos_heading, sin_heading):
    """p*_ij of Eq. (A4): ρ* [cos(λ* + ψ_i), sin(λ* + ψ_i)], m.

    Takes cos/sin of λ* and ψ_i (the simulator keeps the course as a unit vector) and expands
    the sums by angle addition.
    """
    return (
        spacing * (cos_angle * cos_heading - sin_angle * sin_heading),
        spacing * (sin_angle * cos_heading + cos_angle * sin_heading),
    )


def plan_velocity_table(path_vertices: np.ndarray, closed: bool, path_speed: float) -> np.ndarray:
    """The plan's velocity on each segment, m/s, shape (n_segments, 2).

    Segment k runs from vertex k to vertex k+1 (the last to vertex 0 on a closed path), flown at
    ``path_speed`` along its direction.
    """
    v = np.asarray(path_vertices, dtype=np.float64)
    ends = np.roll(v, -1, axis=0) if closed else v[1:]
    d = ends - v[: len(ends)]
    return path_speed * d / np.hypot(d[:, 0], d[:, 1])[:, None]


@jit
def plan_velocity(velocity_table, cumulative, closed, segment, s, window):
    """The plan's velocity at arc ``s`` averaged over ``window`` metres, and its acceleration.

    The plan's velocity is piecewise constant (one value per segment, :func:`plan_velocity_table`);
    a vehicle that locates itself on the plan with an error of a few tenths of a metre (1 Hz GPS)
    would switch it early or late at every corner. Averaged over the arc
    ``[s − window/2, s + window/2]``, each switch becomes a ramp of ``window`` metres, so a
    location error shifts the ramp instead of triggering the whole step (docs/model.md, M6). The
    acceleration is that of a point moving along the averaged plan at the plan's speed v:
    d/dt of the mean = v (v(s + window/2) − v(s − window/2)) / window, the ramp's slope (on a
    circle of radius R, v²/R inwards). On an open path: none once ``s`` reaches the end (the
    look-ahead point has left the plan: time to stop), the first segment's velocity before the
    start (the vehicles start in a line on the first leg), and, within the window, zero past the
    end. ``window = 0`` is the segment's own velocity and no acceleration.

    Parameters
    ----------
    velocity_table : numpy.ndarray, shape (n_segments, 2)
        Velocity of each segment, m/s.
    cumulative : numpy.ndarray, shape (n_segments + 1,)
        Arc length at each vertex and at the path end, m.
    closed : bool
        Whether the path loops.
    segment : int
        Segment holding ``s`` (from :func:`~formation_dfd.trajectories.path.project_onto_path`;
        at a vertex, the segment that starts there).
    s : float
        Arc length, m.
    window : float
        Averaging length, m (>= 0).

    Returns
    -------
    (float, float, float, float)
        Mean velocity (m/s) and acceleration (m/s²), x then y.
    """
    n = velocity_table.shape[0]
    length = cumulative[n]
    if not closed and s >= length:
        return 0.0, 0.0, 0.0, 0.0
    if window <= 0.0:
        return velocity_table[segment, 0], velocity_table[segment, 1], 0.0, 0.0
    half = 0.5 * window
    acc0 = 0.0
    acc1 = 0.0
    # Divided by the sum of the pieces rather than by ``window``: where the velocity is
    # constant the mean is then that value to rounding, however small the window is against s.
    covered = 0.0
    # Forward from s to s + half, segment by segment (wrapping round a closed path).
    k = segment
    shift = 0.0
    lo = s
    end_arc = s + half
    ahead0 = velocity_table[segment, 0]
    ahead1 = velocity_table[segment, 1]
    while lo < end_arc:
        hi = min(cumulative[k + 1] + shift, end_arc)
        if hi > lo:
            acc0 += (hi - lo) * velocity_table[k, 0]
            acc1 += (hi - lo) * velocity_table[k, 1]
            covered += hi - lo
            ahead0 = velocity_table[k, 0]
            ahead1 = velocity_table[k, 1]
            lo = hi
        if lo >= end_arc:
            break
        k += 1
        if k == n:
            if not closed:
                covered += end_arc - lo  # past the end of an open plan: at rest
                ahead0 = 0.0
                ahead1 = 0.0
                break
            k = 0
            shift += length
    # Backward from s to s − half.
    k = segment
    shift = 0.0
    hi = s
    start_arc = s - half
    behind0 = velocity_table[segment, 0]
    behind1 = velocity_table[segment, 1]
    while hi > start_arc:
        lo = max(cumulative[k] + shift, start_arc)
        if hi > lo:
            acc0 += (hi - lo) * velocity_table[k, 0]
            acc1 += (hi - lo) * velocity_table[k, 1]
            covered += hi - lo
            behind0 = velocity_table[k, 0]
            behind1 = velocity_table[k, 1]
            hi = lo
        if hi <= start_arc:
            break
        k -= 1
        if k < 0:
            if not closed:
                # Before the start of an open plan: its first leg.
                acc0 += (hi - start_arc) * velocity_table[0, 0]
                acc1 += (hi - start_arc) * velocity_table[0, 1]
                covered += hi - start_arc
                behind0 = velocity_table[0, 0]
                behind1 = velocity_table[0, 1]
                break
            k = n - 1
            shift -= length
    if covered <= 0.0:  # s not finite: no piece was walked
        return velocity_table[segment, 0], velocity_table[segment, 1], 0.0, 0.0
    speed = math.sqrt(velocity_table[segment, 0] ** 2 + velocity_table[segment, 1] ** 2)
    return (
        acc0 / covered,
        acc1 / covered,
        speed * (ahead0 - behind0) / window,
        speed * (ahead1 - behind1) / window,
    )


@jit_inline
def tilt_for_force(fx, fy):
    """Pitch and roll (rad) whose thrust, holding altitude, gives horizontal forces fx, fy.

    Eq. (A1): with total thrust ΣF, the forces are ΣF sin γ along x, ΣF sin φ along y and
    ΣF cos γ cos φ up; holding altitude, ΣF cos γ cos φ = F_g − F_B = W. ``fx``, ``fy`` are the
    wanted horizontal forces over W (dimensionless). With k = cos γ cos φ: sin γ = fx k,
    sin φ = fy k and (1 − fx² k²)(1 − fy² k²) = k², a quadratic in k² whose root in (0, 1] is
    taken. Along one axis this is atan(f); along a diagonal it is not: atan per axis gives too
    much force, by 1/cos of the other angle (7 % at 45° and 1 m/s).
    """
    s = fx * fx + fy * fy
    # k² = [(1 + s) − √((1 + s)² − 4 fx² fy²)] / (2 fx² fy²), rationalised so fx fy = 0 is fine.
    k2 = 2.0 / ((1.0 + s) + math.sqrt((1.0 + s) * (1.0 + s) - 4.0 * fx * fx * fy * fy))
    k = math.sqrt(k2)
    # |fx k| <= 1 in exact arithmetic; rounding can put it a few ulp above for huge forces.
    return math.asin(min(max(fx * k, -1.0), 1.0)), math.asin(min(max(fy * k, -1.0), 1.0))


@jit_inline
def plan_tilt(vx, vy, ax, ay, drag_x, drag_y, mass, net_weight):
    """The attitude that flies the plan: balances drag at velocity (vx, vy) and gives the
    acceleration (ax, ay), at constant altitude (Eq. A1 with ż = z̈ = 0), rad."""
    return tilt_for_force(
        (drag_x * vx + mass * ax) / net_weight, (drag_y * vy + mass * ay) / net_weight
    )
