"""The plan channel: the watched vehicle's velocity against what the mission plan says it flies.

The paper's residue (Eqs. (13)-(15)) is, for any observer gain, a band-pass of the watched
vehicle's apparent acceleration (docs/detection.md, D13): it sees nothing of a steady offset
and little of a slow drift, so a motor that stops (the vehicle sinks back at about 1 m/s
before it tumbles) is found only at the tumble, and a 50 % loss of effectiveness (0.1-0.5 m/s²)
never. Every vehicle carries the mission plan, and what the plan asks of a vehicle cruising
in the string is known on board: the plan's velocity where the vehicle will be, the
feed-forward its own guidance flies (:func:`formation_dfd.guidance.laws.plan_velocity`, docs/
model.md M6). This channel holds the watcher's estimate of the watched vehicle's velocity
against it:

* **measured**: d = L(z) (1 − z⁻¹)/dt · y, the backward difference of the position the
  acceleration channel reads, y = (own estimate − unreleased GPS corrections) + relative
  estimate, through the first-order low-pass L(z) = (1 − e) / (1 − e z⁻¹), e = exp(−dt/τ_v):
  the zero-order-hold discretisation of τ_v s/(τ_v s + 1) · (1/τ_v), exact for a ramp (d = v
  in steady state, to rounding);
* **nominal**: the plan's velocity at the watched vehicle's look-ahead point (its position
  estimate plus ``lookahead`` metres along its course, the plan averaged over ``window``
  metres, looked up every few steps), through a first-order lag τ_n (the vehicle's response
  to its feed-forward), then through the same L(z);
* **residue** r = d − L(z) n (m/s, both axes) and its magnitude ``|r|``, held against a
  threshold (:func:`corner_threshold`): J_v on the plan's straight legs, J_c (larger) at a
  corner (a vertex where the plan turns by at least ``CORNER_MIN_TURN_DEG``, and the two ends
  of an open plan), where the string cuts the corner and the first-order model of the
  response is poorest, decaying back to J_v along the next leg as the string re-forms.

The functions below are plain Numba functions of arrays and floats: the compiled loop calls
them per watcher, slot and axis (:func:`formation_dfd.onboard.detector.detect_all`).
"""

from __future__ import annotations

import math

import numpy as np

from formation_dfd.compiled import jit_inline
from formation_dfd.guidance.laws import plan_velocity
from formation_dfd.trajectories.path import PlanarPath, project_onto_path

__all__ = [
    "CORNER_MIN_TURN_DEG",
    "PLAN_LOOKUP_STEPS",
    "corner_arcs",
    "corner_threshold",
    "plan_lookup",
    "plan_start",
    "plan_step",
]

# A vertex where the plan turns by less than this is not a corner: a circle drawn as a polygon
# turns by 360°/n at each vertex (3.6° for the 100-segment circle), which the lag follows.
CORNER_MIN_TURN_DEG = 15.0

# The plan is looked up every this many steps (10 Hz at dt = 10 ms): by each vehicle's own
# feed-forward (simulation.kernel) and by the plan channel of its watchers.
PLAN_LOOKUP_STEPS = 10


def corner_arcs(path: PlanarPath, min_turn_deg: float = CORNER_MIN_TURN_DEG) -> np.ndarray:
    """Arc lengths (m) of the plan's corners: vertices where it turns by ``min_turn_deg`` or
    more, and, on an open plan, its start and its end (where the string starts and stops).

    Examples
    --------
    >>> import formation_dfd as fd
    >>> corner_arcs(fd.load_scenario("paper").path()).tolist()
    [0.0, 100.0, 200.0, 300.0]
    """
    vertices = np.asarray(path.vertices, dtype=float)
    cum = np.asarray(path.cumulative, dtype=float)
    n_seg = cum.shape[0] - 1
    arcs: list[float] = []
    limit = math.radians(min_turn_deg)
    if not path.closed:
        arcs.append(0.0)
    for i in range(0 if path.closed else 1, n_seg):
        # Vertex i joins segment i − 1 (arriving; the last one for i = 0 on a closed plan)
        # and segment i (leaving).
        a_in = vertices[i] - vertices[i - 1]
        a_out = vertices[(i + 1) % len(vertices)] - vertices[i]
        turn = abs(math.atan2(a_in[0] * a_out[1] - a_in[1] * a_out[0], float(a_in @ a_out)))
        if turn >= limit:
            arcs.append(float(cum[i]))
    if not path.closed:
        arcs.append(float(cum[-1]))
    return np.asarray(arcs, dtype=float)


@jit_inline
def corner_threshold(corner_arc, length, closed, s, j_v, j_c, before, decay):
    """The plan channel's threshold (m/s) for a watched vehicle at arc ``s`` (m).

    J_c from ``before`` metres ahead of a corner (where the string starts to turn) to the
    corner; after it, an allowance that decays along the next leg, J_v + (J_c − J_v)
    exp(−a/``decay``) at ``a`` metres past the corner (the string re-forms on the new leg:
    docs/detection.md, D13); J_v elsewhere. On a closed plan of ``length`` metres arcs wrap
    round; on an open one a corner counts only on its own side.
    """
    ahead = math.inf
    past = math.inf
    for i in range(corner_arc.shape[0]):
        d = corner_arc[i] - s
        if closed:
            d = d % length
        if d >= 0.0:
            ahead = min(ahead, d)
        e = s - corner_arc[i]
        if closed:
            e = e % length
        if e >= 0.0:
            past = min(past, e)
    if ahead <= before:
        return j_c
    if past < math.inf:
        return j_v + (j_c - j_v) * math.exp(-past / decay)
    return j_v


@jit_inline
def plan_start(w, n1, n2, a, y, vel, gain):
    """Start axis ``a`` of a slot's plan channel on the ramp through position ``y`` (m) at
    velocity ``vel`` (m/s): the measured velocity reads ``vel`` at once, and the nominal starts
    there too (it then moves to the plan's velocity with the lag τ_n). ``gain`` = (1 − e)/dt."""
    w[a] = y - vel / gain
    n1[a] = vel
    n2[a] = vel


@jit_inline
def plan_step(w, n1, n2, d, plan, a, y, alpha, gain, beta):
    """One step of axis ``a`` of the plan channel; returns the residue r (m/s).

    d = gain (y − w) is the measured velocity L(z)(1 − z⁻¹)/dt y (``gain`` = (1 − e)/dt, ``w``
    the low-pass of y up to the previous step), then ``w ← w + α (y − w)`` (α = 1 − e); the
    nominal n2 = L(z) n1 of the lagged plan velocity n1, which then moves towards the plan's
    velocity ``plan[a]`` (``beta`` = 1 − exp(−dt/τ_n)). ``d[a]`` keeps the measured velocity
    (the course of the next look-up).
    """
    vel = gain * (y - w[a])
    w[a] += alpha * (y - w[a])
    n2[a] += alpha * (n1[a] - n2[a])
    r = vel - n2[a]
    n1[a] += beta * (plan[a] - n1[a])
    d[a] = vel
    return r


@jit_inline
def plan_lookup(
    vertices, cumulative, closed, table, yx, yy, d, course, hint, plan, lookahead, window, min_speed
):
    """Look up the plan for a watched vehicle at (yx, yy) (m) moving at ``d`` (m/s): its course
    (``d``'s direction, held below ``min_speed``) and the plan's velocity at its look-ahead
    point into ``plan`` (m/s); returns the arc (m) where the vehicle itself is on the plan
    (the look-ahead point's, less the look-ahead) and the plan segment found (the next
    look-up's ``hint``)."""
    speed = math.hypot(d[0], d[1])
    if speed >= min_speed:
        course[0] = d[0] / speed
        course[1] = d[1] / speed
    px = yx + lookahead * course[0]
    py = yy + lookahead * course[1]
    seg, _, _, s = project_onto_path(vertices, cumulative, closed, px, py, hint)
    vx, vy, _, _ = plan_velocity(table, cumulative, closed, seg, s, window)
    plan[0] = vx
    plan[1] = vy
    return s - lookahead, seg
