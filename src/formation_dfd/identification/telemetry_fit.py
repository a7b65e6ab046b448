"""Eq. (1) fitted to flight logs: (ω, ξ) of every follower from its fault-free telemetry.

The model is the one :mod:`formation_dfd.identification.fit` fits to our simulator's runs, per
planar axis ``x(s) = ω²/(s² + 2ξωs + ω²) · u(s)``, with the input and output a log can give:

* **output** ``y``: the follower's own position (its ``gps`` rows);
* **input** ``u``: the slot its predecessor's measured position gives, as the follower's law
  (A4) puts it there: ``u = mean_j (p_j − p*_j)`` over its predecessors j, with
  ``p*_j = ρ* [cos(λ* + ψ), sin(λ* + ψ)]`` (Eq. (A4)) turned by the follower's course ψ
  (ψ = 0 for a slot fixed in the world frame, ``[slot] along = "world"``). The
  predecessor's position p_j is the follower's own position plus its ``relative`` rows of j
  where the log has them (what the follower itself measures: the error of its own position
  then cancels in y − u, the tracking error the fit explains), else j's own ``gps`` rows.
  The slot's distance ρ* and angle λ* are the formation file's ``[slot]`` (default 1 m behind,
  our guidance's): on a straight leg at constant speed a constant slot cannot be told apart
  from the lag 2ξω⁻¹·v of Eq. (1) behind a ramp, so it is given, not estimated. The course
  ψ is the direction of the follower's velocity, differenced from its positions and averaged
  over ``course_window_s``, held while it flies slower than ``heading_min_speed`` (as the
  simulator's guidance holds it below 0.2 m/s).

A follower whose law also tracks its slot's velocity (``[slot] feedforward = "velocity"``: a
controller given a position and a velocity reference, as RotorPy's ``SE3Control``) flies
ẍ = ω²(u − x) + 2ξω(u̇ − ẋ), no lag behind a ramp; fitted as Eq. (1) it would show none of its
dynamics (every fit on a search bound), so the fit takes u̇ (the input's velocity, differenced
and averaged over ``course_window_s``) as the known second input
(:func:`~formation_dfd.identification.fit.fit_second_order`'s ``input_rate``).

Every stream is interpolated linearly onto a uniform grid of ``step`` over the span all of a
follower's streams cover (the fit needs uniform samples), and the initial velocity is fitted
with (ω, ξ) (a log gives no velocity). Several flights are fitted one by one and averaged
(:func:`~formation_dfd.identification.fleet.averaged_fits`: the spread over the flights is the
figure of how well the data fix (ω, ξ)). The leader is not fitted: its input, the reference
point of its mission, is not in a log.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np
from scipy.ndimage import uniform_filter1d

from formation_dfd.identification.fit import FitResult, fit_second_order
from formation_dfd.identification.fleet import averaged_fits
from formation_dfd.telemetry.formation_file import Slot
from formation_dfd.telemetry.table import Telemetry, TelemetryError

__all__ = [
    "DEFAULT_STEP_S",
    "FlightSignals",
    "flight_signals",
    "identify_followers",
]

DEFAULT_STEP_S = 0.05  # s: the fit's grid (20 Hz resolves ω ≈ 0.35 rad/s 360 times over)
MIN_SPAN_S = 10.0  # s: the shortest flight fitted (as fleet.MIN_DURATION_S for our runs)


@dataclass(frozen=True)
class FlightSignals:
    """One follower's fit data from one flight, on a uniform grid: ``t`` (n,) s, ``u`` (n, 2)
    m the input, ``y`` (n, 2) m its position, ``course`` (n,) rad, ``u_rate`` (n, 2) m/s the
    input's velocity (centred differences averaged over the course window: what a law with a
    velocity feed-forward tracks, ``[slot] feedforward = "velocity"``)."""

    t: np.ndarray
    u: np.ndarray
    y: np.ndarray
    course: np.ndarray
    u_rate: np.ndarray


def _stream(log: Telemetry, vehicle: int, kind: int, target: int = -1) -> tuple[np.ndarray, ...]:
    rows = (log.vehicle == vehicle) & (log.kind == kind) & (log.target == target)
    order = np.argsort(log.t[rows], kind="stable")
    return log.t[rows][order], log.position[rows][order, :2]


def _on_grid(times: np.ndarray, values: np.ndarray, grid: np.ndarray) -> np.ndarray:
    return np.stack([np.interp(grid, times, values[:, a]) for a in range(2)], axis=1)


def _course(y: np.ndarray, step: float, window_s: float, min_speed: float) -> np.ndarray:
    """The direction of the velocity (rad), averaged over ``window_s``, held when slow."""
    from scipy.ndimage import uniform_filter1d

    velocity = np.gradient(y, step, axis=0)
    width = max(1, round(window_s / step))
    velocity = uniform_filter1d(velocity, size=width, axis=0, mode="nearest")
    speed = np.hypot(velocity[:, 0], velocity[:, 1])
    course = np.arctan2(velocity[:, 1], velocity[:, 0])
    moving = speed >= min_speed
    if not np.any(moving):
        return np.zeros(y.shape[0])  # it never moved: any course (the fit will say so)
    index = np.where(moving, np.arange(y.shape[0]), -1)
    index = np.maximum.accumulate(index)  # the last moving sample, held
    index[index < 0] = int(np.argmax(moving))  # before it first moved: its first course
    return course[index]


def flight_signals(
    log: Telemetry,
    follower: int,
    predecessors: Sequence[int],
    slot: Slot | None = None,
    *,
    step: float = DEFAULT_STEP_S,
    course_window_s: float = 1.0,
    heading_min_speed: float = 0.2,
) -> FlightSignals:
    """The input and output of Eq. (1) for one follower in one log (module docstring).

    Raises
    ------
    TelemetryError
        The follower or a predecessor has too few samples, or the streams overlap for less
        than :data:`MIN_SPAN_S`.
    """
    slot = Slot() if slot is None else slot
    own_t, own_p = _stream(log, follower, 0)
    sources = []
    for j in predecessors:
        rel_t, rel_p = _stream(log, follower, 1, j)
        if rel_t.size >= 2:
            sources.append(("relative", j, rel_t, rel_p))
        else:
            j_t, j_p = _stream(log, j, 0)
            sources.append(("gps", j, j_t, j_p))
    for what, (times, vehicle) in {
        "gps": (own_t, follower),
        **{f"{kind} of {j}": (times, j) for kind, j, times, _ in sources},
    }.items():
        if times.size < 2:
            raise TelemetryError(
                f"{log.source}: vehicle {vehicle} has {times.size} {what} samples; the fit of "
                f"vehicle {follower} needs its own positions and its predecessors'"
            )
    start = max([own_t[0], *(s[2][0] for s in sources)])
    end = min([own_t[-1], *(s[2][-1] for s in sources)])
    if end - start < MIN_SPAN_S:
        raise TelemetryError(
            f"{log.source}: vehicle {follower}'s streams overlap for {max(end - start, 0):.3g} "
            f"s; the fit of Eq. (1) needs at least {MIN_SPAN_S:g} s of flight"
        )
    grid = start + step * np.arange(math.floor((end - start) / step + 1e-9) + 1)
    y = _on_grid(own_t, own_p, grid)
    course = _course(y, step, course_window_s, heading_min_speed)
    turn = slot.angle + (course if slot.along == "course" else np.zeros_like(course))
    offset = slot.spacing * np.stack((np.cos(turn), np.sin(turn)), axis=1)
    u = np.zeros_like(y)
    for kind, _, times, values in sources:
        p_j = _on_grid(times, values, grid) + (y if kind == "relative" else 0.0)
        u += p_j - offset
    u = u / len(sources)
    rate = uniform_filter1d(
        np.gradient(u, step, axis=0), max(round(course_window_s / step), 1), axis=0, mode="nearest"
    )
    return FlightSignals(grid, u, y, course, rate)


def identify_followers(
    logs: Sequence[Telemetry],
    follows: Mapping[int, Sequence[int]],
    slot: Slot | None = None,
    *,
    step: float = DEFAULT_STEP_S,
) -> tuple[dict[int, FitResult], dict[int, list[FitResult]]]:
    """(ω, ξ) of Eq. (1) for every follower, from fault-free logs.

    Parameters
    ----------
    logs : sequence of Telemetry
        Fault-free flights of the formation.
    follows : mapping
        Each follower's predecessors (the formation file's ``follows``).
    slot : Slot, optional
        ρ*, λ* of Eq. (A4) (default 1 m behind, along the course).
    step : float
        The fit's grid, s.

    Returns
    -------
    (dict, dict)
        Per follower: its fit (one flight's, or the mean over the flights with their spread),
        and the fit of each flight.

    Raises
    ------
    TelemetryError
        A log too short or missing a vehicle's samples (named).
    """
    if not (math.isfinite(step) and 0.0 < step <= 1.0):
        raise TelemetryError(f"step = {step!r}: give the fit's grid step, 0 < step <= 1 s")
    per_flight: dict[int, list[FitResult]] = {}
    for v in sorted(follows):
        fits = []
        for log in logs:
            s = flight_signals(log, v, follows[v], slot, step=step)
            rate = s.u_rate if slot is not None and slot.feedforward == "velocity" else None
            fit = fit_second_order(s.t, s.u, s.y, vehicle=v, input_rate=rate)
            fits.append(replace(fit, r2_target=fit.r2_tracking, message=f"{log.source}"))
        per_flight[v] = fits
    averaged = {v: averaged_fits([[f] for f in fits])[0] for v, fits in per_flight.items()}
    return averaged, per_flight
