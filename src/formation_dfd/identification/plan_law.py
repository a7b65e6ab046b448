"""The plan feed-forward as a known second input of Eq. (1) (decision I4).

A vehicle that flies the plan feed-forward keeps Eq. (1) with the plan-equivalent input
u + ff/(κ_i k_p): :func:`plan_feedforward` rebuilds the feed-forward from a run,
:func:`plan_equivalent_input` forms the input and :func:`fit_plan_law` fits it.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from formation_dfd.identification.fit import FitResult, fit_second_order

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from formation_dfd.results.result import SimulationResult


# ---------------------------------------------------------------------------- fleets
def default_window(result: SimulationResult, t_end: float | None) -> float:
    """End of the fault-free part of a run: the earliest fault time, else the last sample."""
    last = float(result.time[-1])
    faults = [f.time for f in result.scenario.faults]
    limit = min([last, *faults])
    return limit if t_end is None else min(float(t_end), last)


def plan_feedforward(result: SimulationResult) -> np.ndarray:
    """The plan feed-forward of every vehicle at every recorded sample, recomputed, rad.

    What a watcher computes for the vehicle it watches (docs/identification.md, decision I4):
    every vehicle carries the mission plan, so the drag-balancing attitude of the plan's
    velocity where the watched vehicle is about to be (``guidance/laws.py``, decision M6 of
    docs/model.md) follows from the plan and the watched vehicle's position and course. It is
    evaluated here with the law's own functions on the recorded *true* positions and courses
    (``traces.state``, ``traces.heading``), as ``traces.target`` is; the vehicle itself uses
    its navigation estimate and looks the plan up at 10 Hz, so with noisy sensors the two
    differ by the navigation error. Leader: the attitude of the reference velocity (Eq. (A3)
    plus feed-forward); a follower: the plan's velocity averaged over
    ``feedforward_window`` metres, ``feedforward_lookahead`` metres ahead on its course, with
    the plan's acceleration if ``feedforward_acceleration``, on the lead-in before it joins
    the plan, and none once an open plan is flown.

    Parameters
    ----------
    result : SimulationResult

    Returns
    -------
    (n_samples, n_vehicles, 2) array, rad
        Pitch and roll feed-forward; zero throughout if the scenario flies the printed law
        (``guidance.feedforward = "none"``).
    """
    from formation_dfd.guidance.laws import plan_tilt, plan_velocity, plan_velocity_table
    from formation_dfd.trajectories.path import lead_in_arc, project_onto_path, reference_point

    sc = result.scenario
    traces = result.traces
    n_samples, n_vehicles = traces.target.shape[:2]
    ff = np.zeros((n_samples, n_vehicles, 2))
    g = sc.guidance
    if g.feedforward == "none":
        return ff
    path = sc.path()
    vertices, cumulative, closed, speed = path.as_arrays()
    table = plan_velocity_table(path.vertices, path.closed, path.speed)
    veh = sc.vehicle
    net_weight = veh.mass * veh.gravity - veh.buoyancy
    drag = (veh.drag_x, veh.drag_y, veh.mass, net_weight)
    acc_gain = 1.0 if g.feedforward_acceleration else 0.0
    flown_at = math.inf if closed else float(cumulative[-1]) / speed
    hint = np.full(n_vehicles, -1, dtype=np.int64)  # −1: on the lead-in, as the kernel starts
    for r, t in enumerate(result.time):
        for v in range(n_vehicles):
            if traces.links[r, v, 0] < 0:
                _, _, rvx, rvy = reference_point(vertices, cumulative, closed, speed, float(t))
                ff[r, v] = plan_tilt(rvx, rvy, 0.0, 0.0, *drag)
                continue
            if t >= flown_at:
                continue
            heading = traces.heading[r, v]
            px = traces.state[r, v, 0] + g.feedforward_lookahead * math.cos(heading)
            py = traces.state[r, v, 1] + g.feedforward_lookahead * math.sin(heading)
            if hint[v] < 0:
                s_in = lead_in_arc(vertices, px, py)
                if s_in >= min(0.5 * g.feedforward_window, cumulative[1]):
                    hint[v] = 0
                else:
                    vel = plan_velocity(table, cumulative, False, 0, s_in, g.feedforward_window)
            if hint[v] >= 0:
                seg, _, _, s = project_onto_path(vertices, cumulative, closed, px, py, hint[v])
                hint[v] = seg
                vel = plan_velocity(table, cumulative, closed, seg, s, g.feedforward_window)
            ff[r, v] = plan_tilt(vel[0], vel[1], acc_gain * vel[2], acc_gain * vel[3], *drag)
    return ff


def feedforward_gain(result: SimulationResult) -> np.ndarray:
    """Per vehicle, the guidance gain that turns the feed-forward into metres, rad/m.

    κ_i k_p for a follower (Eq. (A4)'s proportional term), k_p for the leader (Eq. (A3) has
    no κ); which vehicles lead is read from the first recorded sample. Shape (n_vehicles,).
    """
    from formation_dfd.guidance.laws import kappa_for

    g = result.scenario.guidance
    kappa = kappa_for(g, result.scenario.n_vehicles)
    leader = result.traces.links[0, :, 0] < 0
    return g.kp * np.where(leader, 1.0, kappa)


def plan_equivalent_input(
    result: SimulationResult, feedforward: np.ndarray | None = None
) -> np.ndarray:
    """The input of Eq. (1) for a vehicle that flies the plan feed-forward (decision I4), m.

    u_eq = u + ff / g with ``u`` = ``traces.target``, ``ff`` the recomputed plan feed-forward
    (:func:`plan_feedforward`, rad) and g = :func:`feedforward_gain` (κ_i k_p, rad/m): the
    position input of the printed law whose proportional term commands the same attitude.

    Parameters
    ----------
    result : SimulationResult
    feedforward : (n_samples, n_vehicles, 2) array, rad, optional
        The feed-forward, if already computed (default: :func:`plan_feedforward`).

    Returns
    -------
    (n_samples, n_vehicles, 2) array, m
    """
    ff = plan_feedforward(result) if feedforward is None else feedforward
    return result.traces.target + ff / feedforward_gain(result)[None, :, None]


def fit_plan_law(
    t: ArrayLike,
    u: ArrayLike,
    feedforward: ArrayLike,
    y: ArrayLike,
    gain: float,
    v0: ArrayLike | None = None,
    *,
    initial: tuple[float, float] | None = None,
    vehicle: int | None = None,
) -> FitResult:
    """Fit (ω, ξ) of Eq. (1) for a vehicle that also flies a known feed-forward (decision I4).

    The model is ``x(s) = G(s) · (u(s) + ff(s)/g)``, G(s) = ω²/(s² + 2ξωs + ω²): the
    feed-forward attitude ``ff`` (rad) enters as the position offset whose proportional
    guidance term commands it, g = κ_i k_p (rad/m) for a follower, k_p for the leader. In
    the time domain, per axis, ẍ = ω²(u − x) − 2ξω ẋ + (ω²/g) ff. The fit is
    :func:`fit_second_order` on u_eq = u + ff/g.

    Parameters
    ----------
    t : (n_samples,) array, s
    u : (n_samples,) or (n_samples, n_axes) array, m
        Where the printed law puts the vehicle (``traces.target``).
    feedforward : array shaped like u, rad
        The feed-forward attitude (pitch, roll) per sample.
    y : array shaped like u, m
        Measured position.
    gain : float
        g, rad/m (> 0).
    v0, initial, vehicle
        As for :func:`fit_second_order`.

    Returns
    -------
    FitResult
        ``r2_tracking`` is relative to u_eq (1 − SSE/Σ(y − u_eq)²), ``r2_target`` to u,
        ``model_input`` is ``"plan-equivalent"``.

    Raises
    ------
    ValueError
        As :func:`fit_second_order`, and for a feed-forward not shaped like u or a gain that
        is not a finite number > 0.
    """
    u_arr = np.asarray(u, dtype=np.float64)
    ff = np.asarray(feedforward, dtype=np.float64)
    if ff.shape != u_arr.shape:
        raise ValueError(f"feedforward has shape {ff.shape} but u has shape {u_arr.shape}")
    if not (isinstance(gain, int | float | np.floating) and math.isfinite(gain) and gain > 0):
        raise ValueError(f"gain must be a finite number > 0 (rad/m), got {gain!r}")
    fit = fit_second_order(t, u_arr + ff / gain, y, v0, initial=initial, vehicle=vehicle)
    y_arr = np.asarray(y, dtype=np.float64)
    sst = float(np.sum((y_arr - u_arr) ** 2))
    sse = fit.rmse**2 * fit.n_samples * fit.n_axes
    return replace(
        fit, r2_target=1.0 - sse / sst if sst > 0 else math.nan, model_input="plan-equivalent"
    )
