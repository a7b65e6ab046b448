"""The figure of a peer simulator's string flight: paths, slot errors, altitudes."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from formation_dfd.plots.canvas import VEHICLE_COLOURS, new_figure

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from formation_dfd.peer.rotorpy_string import StringFlightResult

__all__ = ["plot_string_flight"]


def plot_string_flight(result: StringFlightResult) -> Figure:
    """Three panels: the true paths in the x–y plane over the leader's square (a cross where a
    fault struck, a square where a vehicle reached the ground), each follower's distance from
    its slot (m; the axis ends at 1.25 × the largest before any fault, or 0.5 m, so that a
    faulty vehicle's flight away does not flatten the others), and every altitude (m); faults
    as dotted lines in time."""
    from formation_dfd.trajectories.path import PlanarPath

    flight = result.flight
    fig = new_figure(12.0, 4.2)
    paths, slots, heights = fig.subplots(1, 3, width_ratios=(1.15, 1.0, 1.0))
    square = PlanarPath.square(side=flight.side, speed=flight.speed)
    corners = np.vstack((square.vertices, square.vertices[:1]))
    paths.plot(
        *corners.T, color="0.3", linestyle="--", linewidth=0.8, zorder=5, label="leader's square"
    )
    err = result.slot_error()
    for i in range(flight.n_vehicles):
        colour = VEHICLE_COLOURS[i % len(VEHICLE_COLOURS)]
        label = f"vehicle {i + 1}" + (" (leader)" if i == 0 else "")
        paths.plot(*result.position[:, i, :2].T, color=colour, linewidth=1.0, label=label)
        heights.plot(result.t, result.position[:, i, 2], color=colour, linewidth=1.0)
        if i > 0:
            slots.plot(result.t, err[:, i], color=colour, linewidth=0.8)
        down = result.down_at[i]
        if down is not None:
            k = min(int(np.searchsorted(result.t, down)), result.t.size - 1)
            paths.plot(*result.position[k, i, :2], marker="s", color=colour, linestyle="none")
    for fault in flight.faults:
        i = fault.vehicle - 1
        k = min(int(np.searchsorted(result.t, fault.time)), result.t.size - 1)
        paths.plot(*result.position[k, i, :2], marker="x", markersize=9, color="black")
        what = f"{fault.kind.replace('_', ' ')}, vehicle {fault.vehicle}"
        for ax in (slots, heights):
            ax.axvline(fault.time, color="black", linestyle=":", linewidth=1.0)
        slots.annotate(
            what,
            (fault.time, 1.0),
            xycoords=("data", "axes fraction"),
            xytext=(3, -3),
            textcoords="offset points",
            va="top",
            fontsize=8,
        )
    paths.set_aspect("equal", adjustable="datalim")
    paths.set(xlabel="x (east), m", ylabel="y (north), m", title="paths (true)")
    paths.legend(fontsize=8, loc="best")
    slots.set(xlabel="t, s", ylabel="distance from slot, m", title="followers' slot errors")
    first_fault = min((f.time for f in flight.faults), default=np.inf)
    calm = err[result.t < first_fault, 1:]
    top = max(0.5, 1.25 * float(np.nanmax(calm))) if calm.size else 0.5
    slots.set_ylim(0.0, top)
    slots.grid(True, linewidth=0.4)
    heights.set(xlabel="t, s", ylabel="altitude, m", title="altitudes")
    heights.set_ylim(bottom=0.0, top=max(1.5 * flight.altitude, 1.0))
    heights.grid(True, linewidth=0.4)
    fig.suptitle(
        f"{flight.n_vehicles} RotorPy {flight.vehicle}s, {flight.side:g} m square at "
        f"{flight.speed:g} m/s, {flight.spacing:g} m slots (seed {flight.seed})",
        fontsize=10,
    )
    return fig
