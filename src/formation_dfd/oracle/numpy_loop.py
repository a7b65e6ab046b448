"""A plain-NumPy reference of the compiled fleet loop, vectorised over vehicles.

:func:`simulate_reference` does what :func:`formation_dfd.simulation.kernel.simulate_kernel`
does, step for step and in the same order, written independently with whole-fleet arrays
(shape ``(n_vehicles, ...)``) instead of per-vehicle scalar code. It exists to check the fast
path: same inputs and seed, same recorded arrays up to floating-point rounding. It is about two
orders of magnitude slower; use it on short runs.

Per step ``k`` (time ``t = k dt``):

1. scheduled re-links take effect;
2. the sensors due at step ``k`` sample the true state with white Gaussian noise (Table 1) and
   the navigation filters correct (or, with ideal sensors, the estimates are the true state);
   a vehicle beyond the sensing range gives no relative sample (and costs no random number);

   (2b) with detection on, every watcher's detectors (Eqs. (13)-(15), exact at dt with the input
   held, on its estimate ``p̂_v + p̂_vj`` of each watched vehicle), the rms windows, the alarms
   and the recoveries they trigger (``onboard/detector.py``);
3. guidance, Eq. (A3) for the leader and Eq. (A4) for followers (hovering vehicles brake),
   gives the pitch and roll commands; the autopilot, Eq. (A2), the four motor forces; faults,
   Eq. (2), alter them. Guidance (the plan feed-forward) and autopilot (the hover trim) use
   each vehicle's onboard model of itself (``[onboard_model]``: believed mass and drag); the
   faults saturate at the plant's S_F. A follower that took the lead flies the plan
   ``ref_lag`` behind the leader's reference, at its own slot;
4. every ``rec_every`` steps the signals are recorded;
5. the navigation filters predict with the onboard model of Eq. (A1): believed mass, drag
   and motor gain;
6. the true state advances by one classical RK4 step of Eq. (A1), forces held;
7. a vehicle whose state is no longer finite ends the run (``STATUS_NAN``).

Where the two implementations differ on purpose:

* the RK4 stages call ``np.sin``/``np.cos`` at every stage, where the kernel shifts the
  step's first sines and cosines by an angle-addition series (``kernel._shifted_trig``);
* the leaders' references come from the vectorised :func:`formation_dfd.trajectories.reference`
  (evaluated once for all steps and every distinct lag), the followers' path projection from
  a vectorised search written here, not from the compiled ``reference_point`` /
  ``project_onto_path``;
* the onboard model enters Eq. (A1) in its physical form, each vehicle's believed parameters
  and its commanded forces times its believed motor gain (:func:`onboard_beliefs`), where the
  kernel multiplies by the engine's coefficients ``coef_onboard`` (gain folded into 1/M and
  the arms);
* the random numbers are drawn as one vector per step, ``rng.standard_normal(count)``, and
  scattered to the sensors; NumPy's ``Generator`` gives the same sequence as ``count`` scalar
  draws, which is what the kernel makes, in the order vehicle, then sensor (GPS x, GPS y,
  sonar, tilt pitch, tilt roll, compass, then range and bearing of each link in range);
* the detectors run as matrix products over the stack of running (watcher, slot, axis)
  chains (``einsum``), where the kernel loops over scalars; the window is re-summed by
  ``numpy.sum`` (pairwise) where the kernel adds in ring order; both differ by rounding only;
* a recovery's breadth-first search and cycle check are plain Python over sets and lists; each
  vehicle's suspects are an unbounded list (the kernel keeps ``max(4 L, 16)`` per vehicle, L
  the width of a sensing row: enough for the runs the tests compare).

Like the kernel (compiled with ``error_model="numpy"``), a division by zero or an overflow gives
inf/NaN silently; the finite-state check reports it as a status.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from formation_dfd.faults.kinds import CODE_LOCK, CODE_NONE, CODE_POLYNOMIAL, CODE_USER
from formation_dfd.onboard.detector import (
    ROLE_FOLLOWER,
    ROLE_HOVER,
    ROLE_LEADER,
    SUSPECT_HOVER,
    SUSPECT_NONE,
)
from formation_dfd.results.detection import Alarm, DetectionEvents, Recovery
from formation_dfd.results.result import SimulationResult, Traces
from formation_dfd.scenarios.schema import Scenario
from formation_dfd.simulation.engine import (
    KernelInputs,
    imu_generator,
    prepare,
    require_user_fault,
)
from formation_dfd.simulation.kernel import (
    C_ALT_D,
    C_ALT_I,
    C_ALT_ILIM,
    C_ALT_P,
    C_ALTITUDE,
    C_ANGLE,
    C_DT,
    C_FEEDFORWARD,
    C_FF_ACC,
    C_FF_LOOKAHEAD,
    C_FF_WINDOW,
    C_GPS_RELEASE,
    C_HEADING_MIN_SPEED,
    C_HOVER_TRIM,
    C_IDEAL,
    C_IMU,
    C_IMU_ACC_BIAS,
    C_IMU_ACC_SIGMA,
    C_IMU_ACC_WALK,
    C_IMU_BIAS_EVERY,
    C_IMU_BIAS_RATE,
    C_IMU_GYRO_BIAS,
    C_IMU_GYRO_SIGMA,
    C_IMU_GYRO_WALK,
    C_IMU_NORM_ACC,
    C_KD,
    C_KP,
    C_RELINK_BLEND,
    C_SELF_COMPASS,
    C_SELF_GPS,
    C_SELF_IMU,
    C_SELF_LIMIT,
    C_SELF_SONAR,
    C_SELF_TILT,
    C_SENSING_RANGE,
    C_SIGMA_BEARING,
    C_SIGMA_COMPASS,
    C_SIGMA_GPS,
    C_SIGMA_RANGE,
    C_SIGMA_SONAR,
    C_SIGMA_TILT,
    C_SPACING,
    C_SUSPECT_ACTION,
    C_SUSPECT_HOLD,
    C_TAU_I,
    C_TILT_D,
    C_TILT_I,
    C_TILT_ILIM,
    C_TILT_LIMIT,
    C_TILT_P,
    C_YAW_D,
    C_YAW_I,
    C_YAW_ILIM,
    C_YAW_P,
    C_YAW_REF,
    PLAN_LOOKUP_STEPS,
    S_COMPASS,
    S_GPS,
    S_RELATIVE,
    S_SONAR,
    S_TILT,
    STATUS_COMPLETE,
    STATUS_NAN,
)
from formation_dfd.trajectories.path import (
    FULL_SEARCH_MAX_SEGMENTS,
    PROJECTION_HALF_WINDOW,
    PlanarPath,
    reference,
)
from formation_dfd.vehicle.dynamics import (
    K_INV_MASS,
    P_ARM,
    P_ARM_B,
    P_BUOYANCY,
    P_CANT,
    P_CPITCH,
    P_CROLL,
    P_CX,
    P_CY,
    P_CYAW,
    P_CZ,
    P_GRAVITY,
    P_J_PITCH,
    P_J_ROLL,
    P_J_YAW,
    P_MASS,
    P_MOTOR_MAX,
)

if TYPE_CHECKING:
    from formation_dfd.simulation.detector_tables import DetectorTables, PlanCheckTables

__all__ = [
    "ReferenceRun",
    "UserFault",
    "links_in_range",
    "noise_slots",
    "onboard_beliefs",
    "project_onto_path_vec",
    "rigid_body_derivative_vec",
    "rk4_step_vec",
    "simulate_reference",
    "simulate_scenario_reference",
    "wrap_angle",
]

UserFault = Callable[[float, float, int, int], float]

# Columns of the per-step noise matrix (see noise_slots): own sensors, then (range, bearing)
# of each link m at columns N_OWN_SLOTS + 2 m and N_OWN_SLOTS + 2 m + 1.
N_OWN_SLOTS = 6  # gps x, gps y, sonar z, tilt pitch, tilt roll, compass yaw
_OWN_SLOT_SENSOR = (S_GPS, S_GPS, S_SONAR, S_TILT, S_TILT, S_COMPASS)


@dataclass(frozen=True)
class ReferenceRun:
    """What :func:`simulate_reference` returns: the kernel's outputs, in NumPy form.

    Attributes
    ----------
    traces : Traces
        The recorded signals, truncated to the ``n_recorded`` samples written.
    status : int
        ``kernel.STATUS_COMPLETE`` or ``kernel.STATUS_NAN``.
    nan_vehicle : int
        0-based vehicle whose state stopped being finite, −1 if none.
    nan_step : int
        Step at which it did (``n_steps`` for a complete run).
    n_recorded : int
        Number of samples recorded.
    state : numpy.ndarray, shape (n_vehicles, 12)
        True state at the end of the run.
    heading : numpy.ndarray, shape (n_vehicles,)
        Course ψ_i at the end of a complete run, rad (the initial heading after a NaN stop,
        like the kernel, which leaves it untouched then).
    links, link_gains : numpy.ndarray, shape (n_vehicles, n_links)
        The sensing graph at the end of the run (after the re-links and recoveries; a slot
        with gain 0 is watched, not followed).
    role : numpy.ndarray of int, shape (n_vehicles,)
        ``detectors.ROLE_*`` of each vehicle at the end of the run.
    alarms, recoveries : tuple
        The detectors' :class:`~formation_dfd.results.detection.Alarm` and
        :class:`~formation_dfd.results.detection.Recovery` records, in the order they
        happened (empty without detection).
    """

    traces: Traces
    status: int
    nan_vehicle: int
    nan_step: int
    n_recorded: int
    state: np.ndarray
    heading: np.ndarray
    links: np.ndarray
    link_gains: np.ndarray
    role: np.ndarray
    alarms: tuple[Alarm, ...] = ()
    recoveries: tuple[Recovery, ...] = ()


# --------------------------------------------------------------------------- small pieces


def wrap_angle(a: np.ndarray | float) -> np.ndarray:
    """Angle wrapped to [−π, π), rad (floored modulo, as Python's ``%``)."""
    return np.mod(np.add(a, math.pi), 2.0 * math.pi) - math.pi


def rigid_body_derivative_vec(x: np.ndarray, forces: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Eq. (A1) for the whole fleet: d(state)/dt, shape (n, 12).

    Parameters
    ----------
    x : numpy.ndarray, shape (n, 12)
        States (``vehicle.dynamics`` layout: x, y, z, yaw θ, pitch γ, roll φ, then the rates).
    forces : numpy.ndarray, shape (n, 4)
        Motor forces F_1..F_4 actually produced, N.
    p : numpy.ndarray
        ``VehicleParams.as_array()``.

    Notes
    -----
    With z positive down::

        M ẍ = ΣF sin γ − C_x ẋ           M ÿ = ΣF sin φ − C_y ẏ
        M z̈ = −ΣF cos γ cos φ − F_B + F_g − C_z ż
        J_θ θ̈ = (F1 − F2 + F3 − F4) l sin ρ − C_θ θ̇
        J_γ γ̈ = (F1 − F3) l − F_B l_B sin γ − C_γ γ̇
        J_φ φ̈ = (F4 − F2) l − F_B l_B sin φ − C_φ φ̇
    """
    f1, f2, f3, f4 = forces[:, 0], forces[:, 1], forces[:, 2], forces[:, 3]
    total = f1 + f2 + f3 + f4
    sp, cp = np.sin(x[:, 4]), np.cos(x[:, 4])
    sr, cr = np.sin(x[:, 5]), np.cos(x[:, 5])
    mass = p[P_MASS]
    arm = p[P_ARM]
    buoy_torque = p[P_BUOYANCY] * p[P_ARM_B]
    out = np.empty_like(x)
    out[:, 0:6] = x[:, 6:12]
    out[:, 6] = (total * sp - p[P_CX] * x[:, 6]) / mass
    out[:, 7] = (total * sr - p[P_CY] * x[:, 7]) / mass
    out[:, 8] = (-total * cp * cr - p[P_BUOYANCY] + mass * p[P_GRAVITY] - p[P_CZ] * x[:, 8]) / mass
    out[:, 9] = ((f1 - f2 + f3 - f4) * arm * math.sin(p[P_CANT]) - p[P_CYAW] * x[:, 9]) / p[P_J_YAW]
    out[:, 10] = ((f1 - f3) * arm - buoy_torque * sp - p[P_CPITCH] * x[:, 10]) / p[P_J_PITCH]
    out[:, 11] = ((f4 - f2) * arm - buoy_torque * sr - p[P_CROLL] * x[:, 11]) / p[P_J_ROLL]
    return out


def rk4_step_vec(x: np.ndarray, forces: np.ndarray, p: np.ndarray, dt: float) -> np.ndarray:
    """One classical RK4 step of Eq. (A1) for the fleet, forces held; returns the new (n, 12)."""
    k1 = rigid_body_derivative_vec(x, forces, p)
    k2 = rigid_body_derivative_vec(x + 0.5 * dt * k1, forces, p)
    k3 = rigid_body_derivative_vec(x + 0.5 * dt * k2, forces, p)
    k4 = rigid_body_derivative_vec(x + dt * k3, forces, p)
    return x + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def noise_slots(
    due: np.ndarray, links: np.ndarray, in_range: np.ndarray | None = None
) -> np.ndarray:
    """Which noise samples are drawn at a step, shape (n, 6 + 2 n_links), bool.

    Row ``v`` holds vehicle ``v``'s draws in the kernel's order: GPS x, GPS y, sonar, tilt
    pitch, tilt roll, compass (when that sensor is ``due``), then range and bearing of each
    link ``m`` with ``links[v, m] >= 0`` and ``in_range[v, m]`` (when the relative sensor is
    due; a vehicle beyond the sensing range returns nothing and costs no draw). Read row by row,
    the ``True`` slots are the order of the kernel's scalar ``standard_normal()`` calls, so
    ``noise[slots] = rng.standard_normal(slots.sum())`` puts each number where the kernel uses
    it.

    Parameters
    ----------
    due : numpy.ndarray of bool, shape (5,)
        Sensors sampled at this step (``kernel.S_*`` order).
    links : numpy.ndarray of int, shape (n, n_links)
        Sensed vehicles, 0-based, −1 padding.
    in_range : numpy.ndarray of bool, shape (n, n_links), optional
        The sensed vehicle is within the sensing range; default all.
    """
    n, n_links = links.shape
    slots = np.zeros((n, N_OWN_SLOTS + 2 * n_links), dtype=bool)
    slots[:, :N_OWN_SLOTS] = due[list(_OWN_SLOT_SENSOR)]
    if due[S_RELATIVE]:
        valid = links >= 0
        if in_range is not None:
            valid = valid & in_range
        slots[:, N_OWN_SLOTS::2] = valid
        slots[:, N_OWN_SLOTS + 1 :: 2] = valid
    return slots


def links_in_range(state: np.ndarray, links: np.ndarray, sensing_range: float) -> np.ndarray:
    """(n, n_links) bool: each sensed vehicle is within ``sensing_range`` (m) of its sensor.

    Planar distance between the true positions (the sensor either gets a return or not); a
    distance exactly at the range is in range, as in the kernel.
    """
    j = np.where(links >= 0, links, 0)
    dist = np.hypot(state[j, 0] - state[:, None, 0], state[j, 1] - state[:, None, 1])
    return (links >= 0) & ~(dist > sensing_range)


def project_onto_path_vec(
    vertices: np.ndarray,
    cumulative: np.ndarray,
    closed: bool,
    px: np.ndarray,
    py: np.ndarray,
    hint: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Nearest point of the polyline to each point ``(px, py)``, searched around ``hint``.

    The same search as the compiled ``trajectories.project_onto_path``, for many points at
    once: the whole path if it has at most ``FULL_SEARCH_MAX_SEGMENTS`` segments, otherwise the
    ``2 · PROJECTION_HALF_WINDOW + 1`` segments around the hint (wrapped on a closed path,
    shifted inside an open one). Among equally near segments the first one searched wins.

    Parameters
    ----------
    vertices : numpy.ndarray, shape (m, 2)
        Vertices, m.
    cumulative : numpy.ndarray, shape (n_segments + 1,)
        Arc length at each vertex and at the path end, m.
    closed : bool
        Whether the path loops.
    px, py : numpy.ndarray, shape (k,)
        The points, m.
    hint : numpy.ndarray of int, shape (k,)
        Segment indices near the answers.

    Returns
    -------
    segment : numpy.ndarray of int64, shape (k,)
        Segment holding each nearest point (the wrapped or clipped hint for a non-finite
        point).
    s : numpy.ndarray, shape (k,)
        Arc length at the nearest point, m (in ``[0, length)`` on a closed path); NaN for a
        non-finite point.
    """
    m = vertices.shape[0]
    n_segments = cumulative.shape[0] - 1
    hint = np.mod(hint, n_segments) if closed else np.clip(hint, 0, n_segments - 1)
    if n_segments <= FULL_SEARCH_MAX_SEGMENTS:
        window = np.broadcast_to(np.arange(n_segments), (px.shape[0], n_segments))
    else:
        count = 2 * PROJECTION_HALF_WINDOW + 1
        first = hint - PROJECTION_HALF_WINDOW
        if not closed:
            first = np.clip(first, 0, n_segments - count)
        window = np.mod(first[:, None] + np.arange(count), n_segments)
    a = vertices[window]  # (k, count, 2)
    b = vertices[np.mod(window + 1, m)]
    d = b - a
    qx_rel = px[:, None] - a[..., 0]
    qy_rel = py[:, None] - a[..., 1]
    f = (qx_rel * d[..., 0] + qy_rel * d[..., 1]) / (d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1])
    f = np.clip(f, 0.0, 1.0)
    qx = (1.0 - f) * a[..., 0] + f * b[..., 0]
    qy = (1.0 - f) * a[..., 1] + f * b[..., 1]
    d2 = (px[:, None] - qx) ** 2 + (py[:, None] - qy) ** 2
    best = np.argmin(d2, axis=1)
    rows = np.arange(px.shape[0])
    seg = window[rows, best]
    f_best = f[rows, best]
    # On a vertex, the segment that starts there (the first one after the last, if closed).
    on_vertex = (f_best >= 1.0) & (closed | (seg < n_segments - 1))
    seg = np.where(on_vertex, np.mod(seg + 1, n_segments), seg)
    f_best = np.where(on_vertex, 0.0, f_best)
    s = cumulative[seg] + f_best * (cumulative[seg + 1] - cumulative[seg])
    finite = np.isfinite(px) & np.isfinite(py)
    return np.where(finite, seg, hint).astype(np.int64), np.where(finite, s, np.nan)


# --------------------------------------------------------------------------- the loop state


@dataclass
class _Fleet:
    """The loop's mutable arrays (the kernel's locals), all stacked over vehicles."""

    state: np.ndarray  # (n, 12) true state
    est: np.ndarray  # (n, 12) onboard estimate
    unreleased: np.ndarray  # (n, 2) GPS corrections of est[:, :2] not yet released, m
    consistency: np.ndarray  # (n, 5) exponential mean of the NIS: gps, sonar, tilt, compass, imu
    meas: np.ndarray  # (n, 6) held own-sensor samples
    rel: np.ndarray  # (n, L, 4) relative position and velocity estimate of each link, m, m/s
    rel_ok: np.ndarray  # (n, L) bool: the link's relative estimate is initialised
    relmeas: np.ndarray  # (n, L, 2) held range (m) and body-frame bearing (rad)
    integ: np.ndarray  # (n, 4) PID integrator contributions (pitch, roll, yaw, altitude), N
    gfilt: np.ndarray  # (n, 2) state w of the lag 1/(1 + τ_I s) of h_i(s), m
    gf_ok: np.ndarray  # (n,) bool: the lag is initialised
    blend: np.ndarray  # (n, 2) m: the part of a re-link's formation error not yet acted on
    hint: np.ndarray  # (n,) int: last path segment found by the projection
    ff_hold: np.ndarray  # (n, 2) plan feed-forward held between plan look-ups, rad
    course: np.ndarray  # (n, 2) the course ψ_i as (cos ψ_i, sin ψ_i)
    cmd: np.ndarray  # (n, 2) pitch and roll commands, rad
    commanded: np.ndarray  # (n, 4) motor forces commanded by the autopilot, N
    applied: np.ndarray  # (n, 4) motor forces produced (after faults), N
    locked: np.ndarray  # (n, 4) lock-in-place values, N
    lock_set: np.ndarray  # (n, 4) bool
    links: np.ndarray  # (n, L) int: 0-based sensed vehicles, −1 padding
    link_gains: np.ndarray  # (n, L) k_ij; 0 for a vehicle watched, not followed
    role: np.ndarray  # (n,) int: ROLE_LEADER, ROLE_FOLLOWER or ROLE_HOVER (safe action)
    bias: np.ndarray  # (n, 6) estimated IMU biases (accelerometers x, y, z; gyros yaw, pitch, roll)
    imu_truth: np.ndarray  # (n, 6) the IMU's true biases
    inertial: np.ndarray  # (n,) bool: it navigates from its IMU (it flies the safe action)
    reckoning: np.ndarray  # (n,) bool: suspect in its hold, it keeps the IMU's estimate alongside
    ins: np.ndarray  # (n, 12) that estimate


def _initial_fleet(inputs: KernelInputs) -> _Fleet:
    """The kernel's initial values: estimates at the true state, links seen at t = 0."""
    state = np.array(inputs.state0, dtype=np.float64)
    links = inputs.links.copy()
    n, n_links = links.shape
    valid = links >= 0
    j = np.where(valid, links, 0)
    rel = np.zeros((n, n_links, 4))
    rel[..., 0:2] = np.where(valid[..., None], state[j, 0:2] - state[:, None, 0:2], 0.0)
    heading = np.full(n, inputs.heading0)
    return _Fleet(
        state=state,
        est=state.copy(),
        unreleased=np.zeros((n, 2)),
        consistency=np.zeros((n, 5)),
        meas=np.zeros((n, 6)),
        rel=rel,
        rel_ok=valid.copy(),
        relmeas=np.zeros((n, n_links, 2)),
        integ=np.zeros((n, 4)),
        gfilt=np.zeros((n, 2)),
        gf_ok=np.zeros(n, dtype=bool),
        blend=np.zeros((n, 2)),
        hint=np.full(n, -1, dtype=np.int64),  # every vehicle starts in the plan's lead-in
        ff_hold=np.zeros((n, 2)),
        course=np.column_stack((np.cos(heading), np.sin(heading))),
        cmd=np.zeros((n, 2)),
        commanded=np.zeros((n, 4)),
        applied=np.zeros((n, 4)),
        locked=np.zeros((n, 4)),
        lock_set=np.zeros((n, 4), dtype=bool),
        links=links,
        link_gains=inputs.link_gains.copy(),
        # The leader is the one vehicle that follows nobody (formation.graph); it may still
        # watch some (detection.watch), with gain 0.
        role=np.where((inputs.link_gains > 0.0).any(axis=1), ROLE_FOLLOWER, ROLE_LEADER).astype(
            np.int64
        ),
        bias=np.zeros((n, 6)),
        imu_truth=np.zeros((n, 6)),
        inertial=np.zeros(n, dtype=bool),
        reckoning=np.zeros(n, dtype=bool),
        ins=np.zeros((n, 12)),
    )


@dataclass
class _Detectors:
    """The onboard detectors' state (onboard/detector.py), per (watcher, slot) of ``links``.

    The slot ``m`` of vehicle ``v`` watches ``links[v, m]`` when ``watch[v, m]``. Per planar
    axis ``a`` its chain (Eqs. (13)-(15), ZOH at dt) has state ``s[v, m, a]``; the squares of
    its last ``N`` residues sit in ``ring[v, m, a]`` at ``k mod N``.
    """

    tables: DetectorTables
    watch: np.ndarray  # (n, L) bool
    dclass: np.ndarray  # (n, L) int: design class of the watched vehicle
    thr: np.ndarray  # (n, L) m, J_th of the slot
    ok: np.ndarray  # (n, L) bool: the slot's chain has started
    ready: np.ndarray  # (n, L) int: first step at which it may raise an alarm
    alarmed: np.ndarray  # (n, L) bool, latched
    s: np.ndarray  # (n, L, 2, S)
    ring: np.ndarray  # (n, L, 2, N) m², r² of the last N steps
    rsum: np.ndarray  # (n, L, 2) m², running sum of the ring
    r: np.ndarray  # (n, L, 2) m, residue at this step
    rms: np.ndarray  # (n, L, 2) m, windowed rms
    phi: np.ndarray  # (D, S, S) per design class, zero-padded to the largest chain
    gam: np.ndarray  # (D, S)
    cout: np.ndarray  # (D, S)
    dout: np.ndarray  # (D,)
    m0: np.ndarray  # (D, S)
    m1: np.ndarray  # (D, S)
    mission: tuple[tuple[int, ...], ...]  # per vehicle, 0-based predecessors at t = 0
    suspects: list[list[int]]  # per vehicle, 0-based, in the order they were suspected
    warmup: int  # steps
    recovery: bool
    orphan_role: int  # ROLE_HOVER or ROLE_LEADER
    self_limit: float  # mean NIS above which a vehicle suspects itself (0: no check)
    self_suspect: np.ndarray  # (n,) bool
    suspect_step: np.ndarray  # (n,) int: the step it suspected itself, until it flies safe (−1)
    suspect_hold: int  # steps
    suspect_action: int  # SUSPECT_* of onboard/detector.py: the safe action
    imu: bool  # the vehicles carry an IMU
    sensing_range: float  # m
    alarms: list[Alarm]
    recoveries: list[Recovery]
    # The plan channel (onboard/plan_check.py), None when off; its state per slot and axis.
    plan: PlanCheckTables | None
    path: tuple[np.ndarray, np.ndarray, bool]  # the plan's vertices, cumulative arcs, closed
    plan_table: np.ndarray  # (n_segments, 2) m/s, the plan's velocity per segment
    pw: np.ndarray  # (n, L, 2) m, low-pass of y
    pn1: np.ndarray  # (n, L, 2) m/s, the plan's velocity through the lag τ_n
    pn2: np.ndarray  # (n, L, 2) m/s, that through L(z)
    pd: np.ndarray  # (n, L, 2) m/s, the measured velocity
    pplan: np.ndarray  # (n, L, 2) m/s, the plan's velocity at the last look-up
    pcourse: np.ndarray  # (n, L, 2), the watched vehicle's course
    phint: np.ndarray  # (n, L) int, the plan segment last found
    pr: np.ndarray  # (n, L) m/s, |r|
    pthr: np.ndarray  # (n, L) m/s, the threshold |r| is held against
    pcount: np.ndarray  # (n, L) int, consecutive steps |r| has been at or above it
    # The GLR evaluation (onboard/evaluation.py), None when the rms window is the evaluation:
    # per design row the lower-triangular Toeplitz matrix T[L, i] = g(L − i) of its signature,
    # so that the sums over every onset are one product with the last M + 1 residues, not the
    # loop's recursion.
    glr_toeplitz: np.ndarray | None  # (D, M + 1, M + 1) m per m/s²
    glr_history: np.ndarray  # (n, L, M + 1, 2) m: the slot's residues, the newest first
    glr_seen: np.ndarray  # (n, L) int: samples since the slot started
    glr_size: np.ndarray  # (n, L, 2) m/s²: the step at the best onset


def _glr_toeplitz(signatures: tuple[np.ndarray, ...]) -> np.ndarray | None:
    if not signatures:
        return None
    n = signatures[0].shape[0]
    lag = np.subtract.outer(np.arange(n), np.arange(n))  # L − i
    return np.stack([np.where(lag >= 0, g[np.clip(lag, 0, None)], 0.0) for g in signatures])


def _initial_detectors(inputs: KernelInputs, fleet: _Fleet) -> _Detectors | None:
    """The detectors at t = 0 from the scenario's tables (None without detection)."""
    tables = inputs.detection
    if tables is None:
        return None
    links = fleet.links
    n, n_links = links.shape
    n_classes = len(tables.chains)
    size = max(ch.phi.shape[0] for ch in tables.chains)
    phi = np.zeros((n_classes, size, size))
    gam, cout, m0, m1 = (np.zeros((n_classes, size)) for _ in range(4))
    dout = np.zeros(n_classes)
    for c, ch in enumerate(tables.chains):
        k = ch.phi.shape[0]
        phi[c, :k, :k] = ch.phi
        gam[c, :k], cout[c, :k], m0[c, :k], m1[c, :k] = ch.gamma, ch.c, ch.m0, ch.m1
        dout[c] = ch.d
    valid = links >= 0
    watch = np.zeros((n, n_links), bool)
    thr = np.full((n, n_links), np.inf)
    for v, m in np.argwhere(valid):
        j = int(links[v, m]) + 1  # 1-based, as the tables
        watch[v, m] = j in tables.watched[v]
        thr[v, m] = tables.threshold(int(v) + 1, j)
    window = tables.window_steps
    return _Detectors(
        tables=tables,
        watch=watch,
        dclass=np.where(
            valid,
            np.take_along_axis(tables.design_of, tables.vclass[np.where(valid, links, 0)], axis=1),
            0,
        ),
        thr=thr,
        ok=np.zeros((n, n_links), bool),
        ready=np.zeros((n, n_links), np.int64),
        alarmed=np.zeros((n, n_links), bool),
        s=np.zeros((n, n_links, 2, size)),
        ring=np.zeros((n, n_links, 2, window)),
        rsum=np.zeros((n, n_links, 2)),
        r=np.zeros((n, n_links, 2)),
        rms=np.zeros((n, n_links, 2)),
        phi=phi,
        gam=gam,
        cout=cout,
        dout=dout,
        m0=m0,
        m1=m1,
        mission=tuple(tuple(i - 1 for i in row) for row in tables.followed),
        suspects=[[] for _ in range(n)],
        warmup=tables.warmup_steps,
        recovery=bool(inputs.recovery),
        orphan_role=ROLE_LEADER if inputs.orphan == "lead" else ROLE_HOVER,
        self_limit=float(inputs.cfg[C_SELF_LIMIT]),
        self_suspect=np.zeros(n, bool),
        suspect_step=np.full(n, -1),
        suspect_hold=int(inputs.cfg[C_SUSPECT_HOLD]),
        suspect_action=int(inputs.cfg[C_SUSPECT_ACTION]),
        imu=bool(inputs.cfg[C_IMU] > 0.0 and inputs.cfg[C_IDEAL] <= 0.0),
        sensing_range=float(inputs.cfg[C_SENSING_RANGE]),
        alarms=[],
        recoveries=[],
        plan=tables.plan,
        path=(inputs.path[0], inputs.path[1], bool(inputs.path[2])),
        plan_table=inputs.ff_table,
        pw=np.zeros((n, n_links, 2)),
        pn1=np.zeros((n, n_links, 2)),
        pn2=np.zeros((n, n_links, 2)),
        pd=np.zeros((n, n_links, 2)),
        pplan=np.zeros((n, n_links, 2)),
        pcourse=np.tile(np.array([1.0, 0.0]), (n, n_links, 1)),
        phint=np.zeros((n, n_links), np.int64),
        pr=np.zeros((n, n_links)),
        pthr=np.full((n, n_links), np.inf),
        pcount=np.zeros((n, n_links), np.int64),
        glr_toeplitz=_glr_toeplitz(tables.glr_signature if tables.evaluation == "glr" else ()),
        glr_history=np.zeros(
            (n, n_links, tables.glr_signature[0].shape[0] if tables.glr_signature else 1, 2)
        ),
        glr_seen=np.zeros((n, n_links), np.int64),
        glr_size=np.zeros((n, n_links, 2)),
    )


def _glr(det: _Detectors, run: np.ndarray, r: np.ndarray) -> None:
    """The GLR's G (m) of the running slots, written into both axes of ``det.rms``.

    For every onset lag L < samples seen, S_L = Σ_i T[L, i] r_{k−i} (the Toeplitz product)
    and G = max_L |S_L| / √E_L, E_L = Σ_{j≤L} g(j)²; the step's estimate S_L / E_L at the
    maximising L (the first of equal maxima, as the loop's strict comparison keeps)."""
    hist = det.glr_history[run]  # (R, M + 1, 2), a copy
    hist[:, 1:] = hist[:, :-1]
    hist[:, 0] = r
    det.glr_history[run] = hist
    det.glr_seen[run] += 1
    c = det.dclass[run]
    t = det.glr_toeplitz[c]  # (R, M + 1, M + 1)
    sums = np.einsum("rli,ria->rla", t, hist)  # (R, M + 1, 2)
    g = t[:, :, 0]  # T[L, 0] = g(L)
    energy = np.cumsum(g * g, axis=1)
    lags = np.arange(energy.shape[1])
    valid = (lags[None, :] < det.glr_seen[run][:, None]) & (energy > 0.0)
    value = np.where(valid, (sums**2).sum(axis=-1) / np.where(energy > 0.0, energy, 1.0), 0.0)
    best = np.argmax(value, axis=1)
    rows = np.arange(value.shape[0])
    top = value[rows, best]
    size = sums[rows, best] / energy[rows, best][:, None]
    det.glr_size[run] = np.where((top > 0.0)[:, None], size, 0.0)
    det.rms[run] = np.sqrt(top)[:, None]


def _corner_thresholds(
    plan: PlanCheckTables, length: float, closed: bool, s: np.ndarray, leader: np.ndarray
) -> np.ndarray:
    """The plan channel's threshold at arcs ``s`` (k,), m/s: J_c (the leader's where ``leader``)
    from ``before`` m ahead of a corner to it, J_v + (J_c − J_v) exp(−a/decay) at ``a`` m past
    the last corner, J_v with neither (docs/detection.md, D13)."""
    corners = plan.corner_arc
    if corners.size == 0:
        return np.full(s.shape, plan.threshold)
    j_c = np.where(leader, plan.leader_corner_threshold, plan.corner_threshold)
    ahead = corners[None, :] - s[:, None]  # (k, c) m
    past = s[:, None] - corners[None, :]
    if closed:
        ahead, past = np.mod(ahead, length), np.mod(past, length)
    nearest_ahead = np.where(ahead >= 0.0, ahead, np.inf).min(axis=1)
    nearest_past = np.where(past >= 0.0, past, np.inf).min(axis=1)
    allowance = (j_c - plan.threshold) * np.exp(-nearest_past / plan.decay)
    out = plan.threshold + allowance  # exp(−inf) = 0: J_v with no corner behind
    return np.where(nearest_ahead <= plan.before, j_c, out)


def _plan_channel(
    det: _Detectors, run: np.ndarray, y: np.ndarray, k: int, links: np.ndarray
) -> None:
    """The plan channel of every running slot at step ``k`` (onboard/plan_check.py).

    Every ``PLAN_LOOKUP_STEPS`` steps: the watched vehicle's course (its measured velocity's
    direction, held below the minimum speed), the plan's velocity at its look-ahead point
    (averaged over the window) and the threshold where it is on the plan. Then per axis the
    measured velocity d = g (y − w) (g = α/dt), w ← w + α (y − w), the nominal n2 ← n2 +
    α (n1 − n2), r = d − n2, and n1 ← n1 + β (plan − n1); |r| over both axes, and the count
    of consecutive steps it has been at or above its threshold.
    """
    plan = det.plan
    vertices, cumulative, closed = det.path
    if k % PLAN_LOOKUP_STEPS == 0:
        d = det.pd[run]  # (R, 2)
        speed = np.hypot(d[:, 0], d[:, 1])
        moving = speed >= plan.min_speed
        course = det.pcourse[run]
        course[moving] = d[moving] / speed[moving, None]
        det.pcourse[run] = course
        ahead = y[run] + plan.lookahead * course
        seg, arc = project_onto_path_vec(
            vertices, cumulative, closed, ahead[:, 0], ahead[:, 1], det.phint[run]
        )
        det.phint[run] = seg
        if plan.window > 0.0:
            det.pplan[run] = _windowed_plan_velocity(
                det.plan_table, cumulative, closed, arc, plan.window
            )[0]
        else:  # the nearest segment's velocity; none past an open end
            on_plan = np.full(seg.shape[0], True) if closed else arc < cumulative[-1]
            det.pplan[run] = np.where(on_plan[:, None], det.plan_table[seg], 0.0)
        leader = det.tables.vclass[links[run]] == 0  # the watched vehicles' classes
        det.pthr[run] = _corner_thresholds(
            plan, float(cumulative[-1]), closed, arc - plan.lookahead, leader
        )
    yr = y[run]
    w, n1, n2 = det.pw[run], det.pn1[run], det.pn2[run]
    vel = plan.gain * (yr - w)
    det.pw[run] = w + plan.alpha * (yr - w)
    n2 = n2 + plan.alpha * (n1 - n2)
    det.pn2[run] = n2
    r = vel - n2
    det.pn1[run] = n1 + plan.beta * (det.pplan[run] - n1)
    det.pd[run] = vel
    size = np.hypot(r[:, 0], r[:, 1])
    det.pr[run] = size
    det.pcount[run] = np.where(size >= det.pthr[run], det.pcount[run] + 1, 0)


# --------------------------------------------------------------------------- step 1


def _apply_relinks(
    fleet: _Fleet, det: _Detectors | None, inputs: KernelInputs, k: int, next_relink: int
) -> int:
    """Step 1: the re-links scheduled at or before step ``k``; returns the next one's index.

    A link whose sensed vehicle changes loses its relative estimate (and its detector, which
    restarts on the new vehicle's first sample); the vehicle's guidance lag restarts
    (bumpless) at its next guidance call. The new row is the vehicle's whole sensing row: it
    watches what it follows, each slot with the J_th of its new pair.
    """
    while next_relink < inputs.relink_step.shape[0] and inputs.relink_step[next_relink] <= k:
        v = inputs.relink_vehicle[next_relink]
        new_links = inputs.relink_links[next_relink]
        changed = fleet.links[v] != new_links
        fleet.rel_ok[v, changed] = False
        fleet.links[v] = new_links
        fleet.link_gains[v] = inputs.relink_gains[next_relink]
        fleet.gf_ok[v] = False
        if det is not None:
            det.ok[v, changed] = False
            det.watch[v] = new_links >= 0
            for m in np.flatnonzero(new_links >= 0):
                j = int(new_links[m])
                det.dclass[v, m] = det.tables.design_of[v, det.tables.vclass[j]]
                det.thr[v, m] = det.tables.threshold(int(v) + 1, j + 1)
        next_relink += 1
    return next_relink


# --------------------------------------------------------------------------- step 2


def _correct(
    est: np.ndarray, i_val: int, i_rate: int, innovation: np.ndarray, gain: np.ndarray
) -> None:
    """Steady-state Kalman correction of a (value, rate) channel: x̂ ← x̂ + K (y − x̂_value)."""
    est[:, i_val] += gain[0] * innovation
    est[:, i_rate] += gain[1] * innovation


def _fold_nis(
    fleet: _Fleet, g: int, factor: float, innovation: np.ndarray, sigma: float, k0: float
) -> None:
    """The own-consistency statistic ``g`` after a sample: the exponential mean (``factor`` per
    sample) of the normalised innovation squared, Σ ν² (1 − k0) / (σ² dof), whose mean is 1
    while the vehicle's model of itself holds (the innovation's variance is σ²/(1 − k0))."""
    if factor > 0.0:
        dof = innovation.shape[1]
        nis = (innovation**2).sum(axis=1) * (1.0 - k0) / (sigma * sigma * dof)
        fleet.consistency[:, g] = factor * fleet.consistency[:, g] + (1.0 - factor) * nis


def _sense_and_correct(
    fleet: _Fleet,
    due: np.ndarray,
    noise: np.ndarray,
    cfg: np.ndarray,
    gains: np.ndarray,
    in_range: np.ndarray,
) -> None:
    """Step 2, noisy sensors (Table 1): sample the sensors due now, correct the estimates.

    ``noise`` is the (n, 6 + 2 L) matrix of standard normal draws laid out by
    :func:`noise_slots` (zero where nothing was drawn). Between samples a sensor's output is
    held. The relative sensor gives range and body-frame bearing to each sensed vehicle
    within the sensing range (``in_range``; the others' estimates coast on their velocity);
    the bearing is turned into the world frame with the vehicle's own yaw estimate.
    """
    state, est, meas = fleet.state, fleet.est, fleet.meas
    # The release of GPS corrections to the detectors: what is left of each decays by
    # exp(−dt/τ_r) per step; a new correction's position step joins it (0: none kept).
    release = cfg[C_GPS_RELEASE]
    if release > 0.0:
        fleet.unreleased *= release
    if due[S_GPS]:
        meas[:, 0] = state[:, 0] + cfg[C_SIGMA_GPS] * noise[:, 0]
        meas[:, 1] = state[:, 1] + cfg[C_SIGMA_GPS] * noise[:, 1]
        innovation = meas[:, 0:2] - est[:, 0:2]
        _correct(est, 0, 6, innovation[:, 0], gains[S_GPS])
        _correct(est, 1, 7, innovation[:, 1], gains[S_GPS])
        if release > 0.0:
            fleet.unreleased += gains[S_GPS][0] * innovation
        _fold_nis(fleet, 0, cfg[C_SELF_GPS], innovation, cfg[C_SIGMA_GPS], gains[S_GPS][0])
    if due[S_SONAR]:
        meas[:, 2] = state[:, 2] + cfg[C_SIGMA_SONAR] * noise[:, 2]
        innovation = meas[:, 2:3] - est[:, 2:3]
        _correct(est, 2, 8, innovation[:, 0], gains[S_SONAR])
        _fold_nis(fleet, 1, cfg[C_SELF_SONAR], innovation, cfg[C_SIGMA_SONAR], gains[S_SONAR][0])
    if due[S_TILT]:
        meas[:, 3] = state[:, 4] + cfg[C_SIGMA_TILT] * noise[:, 3]
        meas[:, 4] = state[:, 5] + cfg[C_SIGMA_TILT] * noise[:, 4]
        innovation = meas[:, 3:5] - est[:, 4:6]
        _correct(est, 4, 10, innovation[:, 0], gains[S_TILT])
        _correct(est, 5, 11, innovation[:, 1], gains[S_TILT])
        _fold_nis(fleet, 2, cfg[C_SELF_TILT], innovation, cfg[C_SIGMA_TILT], gains[S_TILT][0])
    if due[S_COMPASS]:
        meas[:, 5] = wrap_angle(state[:, 3] + cfg[C_SIGMA_COMPASS] * noise[:, 5])
        innovation = wrap_angle(meas[:, 5:6] - est[:, 3:4])
        _correct(est, 3, 9, innovation[:, 0], gains[S_COMPASS])
        est[:, 3] = wrap_angle(est[:, 3])
        _fold_nis(
            fleet, 3, cfg[C_SELF_COMPASS], innovation, cfg[C_SIGMA_COMPASS], gains[S_COMPASS][0]
        )
    if due[S_RELATIVE]:
        valid = (fleet.links >= 0) & in_range
        j = np.where(valid, fleet.links, 0)
        dx = state[j, 0] - state[:, None, 0]  # (n, L)
        dy = state[j, 1] - state[:, None, 1]
        range_m = np.hypot(dx, dy) + cfg[C_SIGMA_RANGE] * noise[:, N_OWN_SLOTS::2]
        bearing_m = wrap_angle(
            np.arctan2(dy, dx)
            - state[:, None, 3]
            + cfg[C_SIGMA_BEARING] * noise[:, N_OWN_SLOTS + 1 :: 2]
        )
        fleet.relmeas[valid] = np.stack((range_m, bearing_m), axis=-1)[valid]
        world = bearing_m + est[:, None, 3]
        mx = range_m * np.cos(world)
        my = range_m * np.sin(world)
        rel = fleet.rel
        fresh = valid & ~fleet.rel_ok  # first sample of a link: start at the measurement
        update = valid & fleet.rel_ok
        ix = mx - rel[..., 0]
        iy = my - rel[..., 1]
        k0, k1 = gains[S_RELATIVE]
        rel[..., 0] = np.where(fresh, mx, np.where(update, rel[..., 0] + k0 * ix, rel[..., 0]))
        rel[..., 1] = np.where(fresh, my, np.where(update, rel[..., 1] + k0 * iy, rel[..., 1]))
        rel[..., 2] = np.where(fresh, 0.0, np.where(update, rel[..., 2] + k1 * ix, rel[..., 2]))
        rel[..., 3] = np.where(fresh, 0.0, np.where(update, rel[..., 3] + k1 * iy, rel[..., 3]))
        fleet.rel_ok |= valid


def _ideal_estimates(fleet: _Fleet) -> None:
    """Step 2, ideal sensors: every vehicle sees its true state and true relative positions."""
    state = fleet.state
    fleet.est[:] = state
    fleet.meas[:] = state[:, [0, 1, 2, 4, 5, 3]]
    valid = fleet.links >= 0
    j = np.where(valid, fleet.links, 0)
    true_rel = np.stack(
        (
            state[j, 0] - state[:, None, 0],
            state[j, 1] - state[:, None, 1],
            state[j, 6] - state[:, None, 6],
            state[j, 7] - state[:, None, 7],
        ),
        axis=-1,
    )
    fleet.rel[valid] = true_rel[valid]
    fleet.rel_ok |= valid
    rx, ry = fleet.rel[..., 0], fleet.rel[..., 1]
    seen = np.stack((np.hypot(rx, ry), wrap_angle(np.arctan2(ry, rx) - state[:, None, 3])), -1)
    fleet.relmeas[valid] = seen[valid]


# --------------------------------------------------------------------------- step 2b


def _detect(fleet: _Fleet, det: _Detectors, k: int, dt: float) -> None:
    """Step 2b: every watcher's detectors at step ``k``, alarms, and the recoveries.

    A slot runs when it watches a vehicle whose relative estimate has had a sample. Its
    chain input per axis is the watcher's *estimate* of the watched vehicle's position,
    ``y = (p̂_v − u_v) + p̂_vj`` (own navigation estimate, less the GPS corrections not yet
    released to the detectors, plus relative estimate: no true state). A
    chain that starts now is put where a ramp through (y, its estimated velocity) would have
    brought it, ``s = M0 y + M1 ẏ``. Then, for all running slots at once,
    ``r = C s + D y`` and ``s ← Φ s + Γ y`` as matrix products over the (slot, axis) stack,
    the window's sum of r² updated (and re-summed from the ring when it wraps), and an alarm
    the first time either axis's rms reaches J_th after the warm-up. Alarms about followed
    vehicles trigger a recovery (:func:`_recover`), per watcher in vehicle order.
    """
    links, est, rel = fleet.links, fleet.est, fleet.rel
    suspects_now = []
    if det.self_limit > 0.0:
        fails = ~det.self_suspect & (fleet.consistency.max(axis=1) > det.self_limit)
        suspects_now = [int(v) for v in np.flatnonzero(fails)]
        for v in suspects_now:
            det.self_suspect[v] = True
            if det.imu:  # the IMU's own estimate from now (the kernel's _check_self)
                fleet.ins[v] = fleet.est[v]
                fleet.reckoning[v] = True
            if det.suspect_action != SUSPECT_NONE:
                det.suspect_step[v] = k
        # The safe action, suspect_hold steps after the suspicion (the kernel's _fly_safe).
        due = (det.suspect_step >= 0) & (k >= det.suspect_step + det.suspect_hold)
        for v in np.flatnonzero(due):
            fleet.link_gains[v] = 0.0
            fleet.role[v] = ROLE_HOVER if det.suspect_action == SUSPECT_HOVER else ROLE_LEADER
            fleet.gf_ok[v] = False
            if fleet.reckoning[v]:
                fleet.est[v] = fleet.ins[v]
                fleet.reckoning[v] = False
                fleet.inertial[v] = True
            det.suspect_step[v] = -1
    run = (links >= 0) & det.watch & fleet.rel_ok  # (n, L)
    y = (est[:, None, 0:2] - fleet.unreleased[:, None, :]) + rel[..., 0:2]  # (n, L, 2) m
    start = run & ~det.ok
    if start.any():
        ydot = est[:, None, 6:8] + rel[..., 2:4]  # m/s
        c = det.dclass[start]
        det.s[start] = (
            det.m0[c][:, None, :] * y[start][..., None]
            + det.m1[c][:, None, :] * ydot[start][..., None]
        )
        det.ring[start] = 0.0
        det.rsum[start] = 0.0
        det.r[start] = 0.0
        det.rms[start] = 0.0
        det.glr_seen[start] = 0
        det.ready[start] = k + det.warmup
        det.alarmed[start] = False
        det.ok[start] = True
        if det.plan is not None:  # started on the ramp: measured and nominal read ẏ at once
            det.pw[start] = y[start] - ydot[start] / det.plan.gain
            det.pn1[start] = ydot[start]
            det.pn2[start] = ydot[start]
            det.pd[start] = ydot[start]
            det.pplan[start] = ydot[start]
            det.pr[start] = 0.0
            det.pcount[start] = 0
    if not run.any():
        _log_and_recover(fleet, det, suspects_now, {}, k, dt)
        return
    c = det.dclass[run]  # (R,)
    s = det.s[run]  # (R, 2, S)
    yr = y[run]  # (R, 2)
    r = np.einsum("rj,raj->ra", det.cout[c], s) + det.dout[c][:, None] * yr
    det.s[run] = np.einsum("rij,raj->rai", det.phi[c], s) + det.gam[c][:, None, :] * yr[..., None]
    det.r[run] = r
    window = det.ring.shape[-1]
    pos = k % window
    ring = det.ring[run]  # (R, 2, N), a copy
    rsum = det.rsum[run] + (r * r - ring[..., pos])
    ring[..., pos] = r * r
    if pos == window - 1:  # the ring has wrapped: re-sum it, so that rounding cannot drift
        rsum = ring.sum(axis=-1)
    det.ring[run] = ring
    det.rsum[run] = rsum
    ms = rsum / window
    det.rms[run] = np.sqrt(np.where(ms > 0.0, ms, 0.0))
    if det.glr_toeplitz is not None:
        _glr(det, run, r)

    rms = det.rms
    crossed = (rms[..., 0] >= det.thr) | (rms[..., 1] >= det.thr)
    planned = np.zeros_like(crossed)
    if det.plan is not None:
        _plan_channel(det, run, y, k, links)
        planned = (k >= det.plan.armed_step) & (det.pcount >= det.plan.persist_steps)
    fired = run & ~det.alarmed & (k >= det.ready) & (crossed | planned)
    pending: dict[int, list[int]] = {}
    for v, m in np.argwhere(fired):  # row-major: the order in which the watchers run
        v, m, j = int(v), int(m), int(links[v, m])
        det.alarmed[v, m] = True
        rx, ry = float(rms[v, m, 0]), float(rms[v, m, 1])
        by_plan = not crossed[v, m]  # Eq. (13)'s rms first, as the loop tests it
        step = None
        if det.glr_toeplitz is not None and not by_plan:
            # The axis of the estimated step's larger component, and its size (m/s²).
            sx, sy = (float(x) for x in det.glr_size[v, m])
            rx, ry = (1.0, 0.0) if abs(sx) >= abs(sy) else (0.0, 1.0)
            step = math.hypot(sx, sy)
        det.alarms.append(
            Alarm(
                watcher=v + 1,
                watched=j + 1,
                time_s=k * dt,
                axis="xy" if by_plan else ("x" if rx >= ry else "y"),
                rms_m=float(det.pr[v, m]) if by_plan else float(rms[v, m].max()),
                threshold_m=float(det.pthr[v, m] if by_plan else det.thr[v, m]),
                channel="plan" if by_plan else "acceleration",
                size_m_s2=step,
            )
        )
        if fleet.link_gains[v, m] > 0.0:
            pending.setdefault(v, []).append(j)
        elif j not in det.suspects[v]:
            det.suspects[v].append(j)  # watched only: nothing to drop, but not a candidate
    _log_and_recover(fleet, det, suspects_now, pending, k, dt)


def _log_and_recover(
    fleet: _Fleet,
    det: _Detectors,
    suspects_now: list[int],
    pending: dict[int, list[int]],
    k: int,
    dt: float,
) -> None:
    """Log the vehicles that suspect themselves now and run the recoveries of the alarms.

    The loop runs each vehicle's own check, then its detectors and recoveries, vehicle by
    vehicle: the log interleaves the two kinds in that order."""
    for v in sorted(set(suspects_now) | set(pending)):
        if v in suspects_now:
            followed = (fleet.links[v] >= 0) & (fleet.link_gains[v] > 0.0)
            det.recoveries.append(
                Recovery(
                    vehicle=v + 1,
                    time_s=k * dt,
                    dropped=v + 1,
                    outcome="self_suspect",
                    follows=tuple(int(i) + 1 for i in fleet.links[v][followed]),
                )
            )
        if not det.recovery or fleet.role[v] != ROLE_FOLLOWER or det.self_suspect[v]:
            continue
        for j in pending.get(v, []):
            _recover(fleet, det, v, j, k, dt)


def _follows(fleet: _Fleet, c: int, v: int) -> bool:
    """Whether vehicle c follows v through followed links of the current graph (so that v
    following c would close a cycle): the set of vehicles c depends on, grown to a fixpoint."""
    followed = (fleet.links >= 0) & (fleet.link_gains > 0.0)
    reached = {c}
    frontier = [c]
    while frontier:
        nxt = {int(w) for u in frontier for w in fleet.links[u][followed[u]]} - reached
        if v in nxt:
            return True
        reached |= nxt
        frontier = list(nxt)
    return c == v


def _recover(fleet: _Fleet, det: _Detectors, v: int, j: int, k: int, dt: float) -> None:
    """Vehicle v stops following j and follows j's predecessors in the mission graph (Fig. 5).

    Candidates are found breadth-first from j's mission predecessors: v itself is skipped, a
    vehicle v suspects is replaced by its own predecessors, one beyond the sensing range (true
    positions: a return or none) is counted out; a candidate whose link would close a cycle in
    the current followed graph is refused. Each accepted candidate takes the slot where v
    already senses it, else the first free slot (none left: ``slots_full``), and is followed
    and watched with its pair's J_th. The followed links share k_ij = 1/|N_v|. With none left,
    v flies the safe action (hover or lead). The guidance lag restarts (bumpless).
    """
    if j not in det.suspects[v]:
        det.suspects[v].append(j)
    queue = list(det.mission[j])
    queued = set(queue)
    candidates: list[int] = []
    out_of_range = 0
    head = 0
    while head < len(queue):
        c = queue[head]
        head += 1
        if c == v:
            continue
        if c in det.suspects[v]:
            for u in det.mission[c]:
                if u not in queued:
                    queued.add(u)
                    queue.append(u)
            continue
        d = math.hypot(*(fleet.state[c, 0:2] - fleet.state[v, 0:2]))
        if d > det.sensing_range:
            out_of_range += 1
            continue
        candidates.append(c)
    gone = fleet.links[v] == j
    fleet.links[v, gone] = -1
    fleet.link_gains[v, gone] = 0.0
    det.watch[v, gone] = False
    det.ok[v, gone] = False
    fleet.rel_ok[v, gone] = False
    cycles = 0
    full = False
    for c in candidates:
        if _follows(fleet, c, v):
            cycles += 1
            continue
        here = np.flatnonzero(fleet.links[v] == c)
        if here.size:
            m = int(here[0])
        else:
            free = np.flatnonzero(fleet.links[v] < 0)
            if not free.size:
                full = True
                continue
            m = int(free[0])
            fleet.links[v, m] = c
            fleet.rel_ok[v, m] = False  # a new link: its estimate waits for a first sample
            det.ok[v, m] = False
        fleet.link_gains[v, m] = 1.0
        if not det.watch[v, m]:
            det.watch[v, m] = True
            det.ok[v, m] = False
        det.dclass[v, m] = det.tables.design_of[v, det.tables.vclass[c]]
        det.thr[v, m] = det.tables.threshold(v + 1, c + 1)
    followed = (fleet.links[v] >= 0) & (fleet.link_gains[v] > 0.0)
    n_followed = int(followed.sum())
    if n_followed == 0:
        if cycles:
            outcome = "orphan_cycle"
        elif out_of_range:
            outcome = "orphan_out_of_range"
        else:
            outcome = "orphan_none_left"
        fleet.role[v] = det.orphan_role
    else:
        fleet.link_gains[v, followed] = 1.0 / n_followed
        outcome = "slots_full" if full else "recovered"
    fleet.gf_ok[v] = False
    det.recoveries.append(
        Recovery(
            vehicle=v + 1,
            time_s=k * dt,
            dropped=j + 1,
            outcome=outcome,
            follows=tuple(int(i) + 1 for i in fleet.links[v][followed]),
        )
    )


# --------------------------------------------------------------------------- step 3


@dataclass(frozen=True)
class _Guidance:
    """Constants of Eqs. (A3)-(A4) used at every step."""

    kp: float  # rad/m
    kd: float  # rad s/m
    tau_i: float  # s
    lag_coef: float  # exp(−dt/τ_I): exact discretisation of 1/(1 + τ_I s)
    spacing: float  # m, ρ*
    cos_angle: float  # cos λ*
    sin_angle: float  # sin λ*
    heading_min_speed: float  # m/s
    ff_lookahead: float  # m
    ff_window: float  # m
    ff_acceleration: float  # 1.0: the plan's acceleration is fed forward, 0.0: drag only
    feedforward: bool
    tilt_limit: float  # rad
    relink_blend: float  # exp(−dt/τ_b) per step (0: a re-link's error acts at once)


def _segment_velocity_at(
    table: np.ndarray, cumulative: np.ndarray, closed: bool, sigma: np.ndarray, edge: str
) -> np.ndarray:
    """The plan's velocity at arcs ``sigma`` (k, 2), with the compiled law's conventions past
    the ends: periodic on a closed path; the first leg before the start and rest after the end
    of an open one. On a vertex, the window's front edge (``edge="ahead"``) takes the segment
    that ends there, its back edge (``"behind"``) the one that starts there."""
    length = cumulative[-1]
    r = np.mod(sigma, length) if closed else sigma
    if edge == "ahead":
        if closed:
            r = np.where(r == 0.0, length, r)  # a front edge on the seam ends the last segment
        k = np.searchsorted(cumulative, r, side="left") - 1
    else:
        k = np.searchsorted(cumulative, r, side="right") - 1
    out = table[np.clip(k, 0, table.shape[0] - 1)].copy()
    if not closed:
        out[(sigma > length) if edge == "ahead" else (sigma >= length)] = 0.0
        out[sigma < 0.0] = table[0]
    return out


def _windowed_plan_velocity(
    table: np.ndarray, cumulative: np.ndarray, closed: bool, s: np.ndarray, window: float
) -> tuple[np.ndarray, np.ndarray]:
    """The plan's velocity averaged over ``[s − window/2, s + window/2]`` and its acceleration,
    m/s and m/s², each shaped (k, 2).

    Written from the integral F(σ) = ∫_0^σ v, piecewise linear through the vertices: the mean
    is (F(s + w/2) − F(s − w/2))/w and its rate along the plan, at the plan's speed, is
    speed · (v(s + w/2) − v(s − w/2))/w. F continues past the ends as the compiled
    ``plan_velocity`` does: periodic drift F(L)·(laps) on a closed path; the first leg's slope
    before the start and flat after the end of an open one.
    """
    seg_len = np.diff(cumulative)
    F = np.vstack((np.zeros(2), np.cumsum(seg_len[:, None] * table, axis=0)))  # (m+1, 2)
    length = cumulative[-1]

    def integral(sigma: np.ndarray) -> np.ndarray:
        if closed:
            laps = np.floor(sigma / length)
            r = sigma - laps * length
            return np.column_stack(
                [np.interp(r, cumulative, F[:, a]) + laps * F[-1, a] for a in range(2)]
            )
        below = np.minimum(sigma, 0.0)[:, None] * table[0]
        inside = np.column_stack(
            [np.interp(np.clip(sigma, 0.0, length), cumulative, F[:, a]) for a in range(2)]
        )
        return inside + below

    half = 0.5 * window
    mean = (integral(s + half) - integral(s - half)) / window
    speed = float(np.hypot(*table[0]))
    ahead = _segment_velocity_at(table, cumulative, closed, s + half, "ahead")
    behind = _segment_velocity_at(table, cumulative, closed, s - half, "behind")
    accel = speed * (ahead - behind) / window
    if not closed:
        gone = s >= length  # the look-ahead point has left the plan: time to stop
        mean[gone] = 0.0
        accel[gone] = 0.0
    return mean, accel


def _tilt_for_force(fx: np.ndarray, fy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (A1) inverted at constant altitude: sin γ = fx k, sin φ = fy k, k = cos γ cos φ.

    k² is the root in (0, 1] of fx² fy² k⁴ − (1 + fx² + fy²) k² + 1 = 0, in the rationalised
    form 2 / (b + √(b² − 4 fx² fy²)), b = 1 + fx² + fy², which has no cancellation.
    """
    b = 1.0 + fx**2 + fy**2
    k = np.sqrt(2.0 / (b + np.sqrt(b * b - 4.0 * (fx * fy) ** 2)))
    return np.arcsin(np.clip(fx * k, -1.0, 1.0)), np.arcsin(np.clip(fy * k, -1.0, 1.0))


def _formation_offset(g: _Guidance, course: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """p*_ij of Eq. (A4), ρ* [cos(λ* + ψ_i), sin(λ* + ψ_i)], m, from the course unit vectors."""
    ch, sh = course[:, 0], course[:, 1]
    return (
        g.spacing * (g.cos_angle * ch - g.sin_angle * sh),
        g.spacing * (g.sin_angle * ch + g.cos_angle * sh),
    )


def _guidance(
    fleet: _Fleet,
    g: _Guidance,
    ref: np.ndarray,
    kappa: np.ndarray,
    p_on: np.ndarray,
    path: tuple[np.ndarray, np.ndarray, bool, float],
    ff_table: np.ndarray,
    project_now: bool,
    t: float,
) -> None:
    """Step 3a: pitch and roll commands of Eq. (A3) (leaders) or (A4) (followers), saturated;
    a hovering vehicle brakes to rest.

    ``ref`` (n, 4) is each vehicle's plan reference ``(x, y, vx, vy)`` at this step (m, m/s),
    read ``ref_lag`` behind the true leader's (:func:`_lagged_references`): the row a vehicle
    flies when it is a leader. ``p_on`` (n, params) is what each vehicle believes of itself
    (its drag and mass in the plan feed-forward). ``t`` is the time (s). Writes ``fleet.cmd``
    (rad); updates every vehicle's course and each follower's guidance lag and path hint.
    Roles are ``fleet.role``'s (a recovery can change them).
    """
    est = fleet.est
    leader = fleet.role == ROLE_LEADER
    ux = np.zeros(est.shape[0])
    uy = np.zeros(est.shape[0])
    ffx = np.zeros(est.shape[0])
    ffy = np.zeros(est.shape[0])
    # F_g − F_B as the vehicle believes it, N: what the feed-forward's attitude has to tilt.
    net_weight = p_on[:, P_MASS] * p_on[:, P_GRAVITY] - p_on[:, P_BUOYANCY]

    # Leader, Eq. (A3): u = k_p (p* − p) − k_d ṗ, plus the drag-balancing attitude at ṗ*. A
    # follower that took the lead flies its own slot of the plan (its row of ``ref``).
    lead = np.flatnonzero(leader)
    rx, ry, rvx, rvy = ref[lead].T
    ux[lead] = g.kp * (rx - est[lead, 0]) - g.kd * est[lead, 6]
    uy[lead] = g.kp * (ry - est[lead, 1]) - g.kd * est[lead, 7]
    if g.feedforward:
        lx, ly = _tilt_for_force(
            p_on[lead, P_CX] * rvx / net_weight[lead],
            p_on[lead, P_CY] * rvy / net_weight[lead],
        )
        ffx[lead], ffy[lead] = lx, ly

    # Every vehicle's course ψ_i, held while it is nearly at rest.
    speed = np.hypot(est[:, 6], est[:, 7])
    moving = speed > g.heading_min_speed
    fleet.course[:] = np.divide(
        est[:, 6:8], speed[:, None], out=fleet.course, where=moving[:, None]
    )

    # Hovering (the safe action of a follower left with nobody to follow): brake to rest,
    # no plan feed-forward; the altitude is the autopilot's.
    hover = np.flatnonzero(fleet.role == ROLE_HOVER)
    ux[hover] = -g.kd * est[hover, 6]
    uy[hover] = -g.kd * est[hover, 7]

    # Followers, Eq. (A4): u_i = h_i(Σ_j k_ij [p_j − p_i − p*_ij]) from the relative estimates
    # of the vehicles they follow (a slot with k_ij = 0 is watched, not followed).
    fol = np.flatnonzero(fleet.role == ROLE_FOLLOWER)
    e = est[fol]
    ox, oy = _formation_offset(g, fleet.course[fol])
    ex = np.zeros(fol.shape[0])
    ey = np.zeros(fol.shape[0])
    seen = np.zeros(fol.shape[0], dtype=np.int64)
    for m in range(fleet.links.shape[1]):  # a few links: summed in link order, as Eq. (A4)
        gain = fleet.link_gains[fol, m]
        use = (fleet.links[fol, m] >= 0) & fleet.rel_ok[fol, m] & (gain > 0.0)
        ex = ex + np.where(use, gain * (fleet.rel[fol, m, 0] - ox), 0.0)
        ey = ey + np.where(use, gain * (fleet.rel[fol, m, 1] - oy), 0.0)
        seen += use
    # Just re-linked with no sample of the new link yet: no feedback until one arrives.
    has = seen > 0
    error = np.column_stack((ex, ey))
    # A re-link (not the start) holds its new error back and lets it in as e^{−t/τ_b}.
    if g.relink_blend > 0.0 and t > 0.0:
        starting = fol[has & ~fleet.gf_ok[fol]]
        fleet.blend[starting] = error[has & ~fleet.gf_ok[fol]]
    error = np.where(has[:, None], error - fleet.blend[fol], error)
    ex, ey = error[:, 0], error[:, 1]
    if g.relink_blend > 0.0:
        fleet.blend[fol[has]] *= g.relink_blend
    # Bumpless start (and re-link): the lag starts at the current error.
    w = np.where((fleet.gf_ok[fol] | ~has)[:, None], fleet.gfilt[fol], error)
    fleet.gf_ok[fol] = fleet.gf_ok[fol] | has
    # h_i(s) = κ (k_p + k_d s)/(1 + τ_I s) = κ [k_p w + k_d (e − w)/τ_I], τ_I ẇ = e − w.
    kap = kappa[fol]
    ux[fol] = np.where(has, kap * (g.kp * w[:, 0] + g.kd / g.tau_i * (ex - w[:, 0])), 0.0)
    uy[fol] = np.where(has, kap * (g.kp * w[:, 1] + g.kd / g.tau_i * (ey - w[:, 1])), 0.0)
    fleet.gfilt[fol] = np.where(has[:, None], g.lag_coef * w + (1.0 - g.lag_coef) * error, w)
    if g.feedforward and fol.size:
        if project_now:  # the plan is looked up every PLAN_LOOKUP_STEPS steps, then held
            vertices, cumulative, closed, _ = path
            ahead = g.ff_lookahead * fleet.course[fol]  # the plan is read ahead on the course
            px, py = e[:, 0] + ahead[:, 0], e[:, 1] + ahead[:, 1]
            # Lead-in (hint −1): arc along the first leg's line, negative behind the start; a
            # vehicle joins the plan once its look-ahead point is half a window (or the first
            # leg's length) onto it.
            tangent = (vertices[1] - vertices[0]) / np.hypot(*(vertices[1] - vertices[0]))
            s_in = (px - vertices[0, 0]) * tangent[0] + (py - vertices[0, 1]) * tangent[1]
            lead_in = fleet.hint[fol] < 0
            joins = lead_in & (s_in >= min(0.5 * g.ff_window, cumulative[1]))
            fleet.hint[fol[joins]] = 0
            lead_in &= ~joins
            seg, s = project_onto_path_vec(
                vertices, cumulative, closed, px, py, np.maximum(fleet.hint[fol], 0)
            )
            fleet.hint[fol] = np.where(lead_in, -1, seg)
            vel = np.empty((fol.shape[0], 2))
            acc = np.zeros((fol.shape[0], 2))
            if g.ff_window > 0.0:
                vel[:], acc[:] = _windowed_plan_velocity(
                    ff_table, cumulative, closed, s, g.ff_window
                )
                vel[lead_in], acc[lead_in] = _windowed_plan_velocity(
                    ff_table, cumulative, False, s_in[lead_in], g.ff_window
                )
            else:
                # The plan's velocity on the nearest segment; none past an open end.
                on_plan = np.full(fol.shape[0], True) if closed else s < cumulative[-1]
                vel[:, 0] = np.where(on_plan, ff_table[seg, 0], 0.0)
                vel[:, 1] = np.where(on_plan, ff_table[seg, 1], 0.0)
                vel[lead_in] = ff_table[0]
            pf = p_on[fol]
            force = (
                pf[:, [P_CX, P_CY]] * vel + g.ff_acceleration * pf[:, P_MASS, None] * acc
            ) / net_weight[fol, None]
            tilt_x, tilt_y = _tilt_for_force(force[:, 0], force[:, 1])
            fleet.ff_hold[fol] = np.column_stack((tilt_x, tilt_y))
        ffx[fol] = fleet.ff_hold[fol, 0]
        ffy[fol] = fleet.ff_hold[fol, 1]
        _, cumulative, closed, speed = path
        if not closed and speed * t >= cumulative[-1]:  # the plan is flown: all stop
            ffx[fol] = 0.0
            ffy[fol] = 0.0

    fleet.cmd[:, 0] = np.clip(ux + ffx, -g.tilt_limit, g.tilt_limit)
    fleet.cmd[:, 1] = np.clip(uy + ffy, -g.tilt_limit, g.tilt_limit)


def _autopilot(fleet: _Fleet, cfg: np.ndarray, p_on: np.ndarray) -> np.ndarray:
    """Step 3b: the PID loops and the motor mixing of Eq. (A2); returns the (n, 4) forces, N.

    f tracks the pitch command, h the roll command, g the yaw reference, λ the altitude; then
    F1 = f+g+λ, F2 = −h−g+λ, F3 = −f+g+λ, F4 = h−g+λ, each saturated to [0, S_F]. The
    integrators (forward Euler) hold their contribution in N, clamped (anti-windup). The hover
    trim and S_F are each vehicle's own belief, ``p_on`` (n, params): a vehicle that thinks
    itself heavier trims for that weight.
    """
    est, integ, cmd, dt = fleet.est, fleet.integ, fleet.cmd, cfg[C_DT]
    e_pitch = cmd[:, 0] - est[:, 4]
    e_roll = cmd[:, 1] - est[:, 5]
    e_yaw = wrap_angle(cfg[C_YAW_REF] - est[:, 3])
    e_alt = est[:, 2] - cfg[C_ALTITUDE]
    f = cfg[C_TILT_P] * e_pitch + integ[:, 0] - cfg[C_TILT_D] * est[:, 10]
    h = cfg[C_TILT_P] * e_roll + integ[:, 1] - cfg[C_TILT_D] * est[:, 11]
    g = cfg[C_YAW_P] * e_yaw + integ[:, 2] - cfg[C_YAW_D] * est[:, 9]
    lam = cfg[C_ALT_P] * e_alt + integ[:, 3] + cfg[C_ALT_D] * est[:, 8]
    if cfg[C_HOVER_TRIM] > 0.0:
        tilt = np.maximum(np.cos(est[:, 4]) * np.cos(est[:, 5]), 0.5)
        weight = p_on[:, P_MASS] * p_on[:, P_GRAVITY] - p_on[:, P_BUOYANCY]
        lam = lam + 0.25 * weight / tilt
    lim = cfg[C_TILT_ILIM]
    integ[:, 0] = np.clip(integ[:, 0] + cfg[C_TILT_I] * e_pitch * dt, -lim, lim)
    integ[:, 1] = np.clip(integ[:, 1] + cfg[C_TILT_I] * e_roll * dt, -lim, lim)
    lim = cfg[C_YAW_ILIM]
    integ[:, 2] = np.clip(integ[:, 2] + cfg[C_YAW_I] * e_yaw * dt, -lim, lim)
    lim = cfg[C_ALT_ILIM]
    integ[:, 3] = np.clip(integ[:, 3] + cfg[C_ALT_I] * e_alt * dt, -lim, lim)
    forces = np.column_stack((f + g + lam, -h - g + lam, -f + g + lam, h - g + lam))
    return np.clip(forces, 0.0, p_on[:, P_MOTOR_MAX, None])


def _apply_faults(
    fleet: _Fleet,
    nominal: np.ndarray,
    t: float,
    inputs: KernelInputs,
    motor_max: float,
    user_fault: UserFault | None,
) -> None:
    """Step 3c, Eq. (2): F_i = K_i[t_f, t, F_in] on each (vehicle, motor); writes
    ``fleet.commanded`` (the nominal forces) and ``fleet.applied`` (those produced), N."""
    code = inputs.fault_code
    active = (code != CODE_NONE) & (t >= inputs.fault_time)
    new_lock = active & (code == CODE_LOCK) & ~fleet.lock_set
    fleet.locked[new_lock] = nominal[new_lock]
    fleet.lock_set |= new_lock
    c = inputs.fault_coef
    polynomial = c[..., 0] + nominal * (c[..., 1] + nominal * (c[..., 2] + nominal * c[..., 3]))
    faulty = np.where(code == CODE_POLYNOMIAL, polynomial, nominal)
    faulty = np.where(code == CODE_LOCK, fleet.locked, faulty)
    applied = np.where(active, np.clip(faulty, 0.0, motor_max), nominal)
    for v, m in np.argwhere(active & (code == CODE_USER)):  # row-major: the kernel's order
        value = (
            nominal[v, m]
            if user_fault is None
            else user_fault(t, float(nominal[v, m]), int(v) + 1, int(m) + 1)
        )
        applied[v, m] = np.clip(value, 0.0, motor_max)
    fleet.commanded[:] = nominal
    fleet.applied[:] = applied


# --------------------------------------------------------------------------- step 4


def _record(
    traces: Traces,
    r: int,
    fleet: _Fleet,
    det: _Detectors | None,
    g: _Guidance,
    ref: np.ndarray,
) -> None:
    """Step 4: write sample ``r`` of the traces.

    The target is where the vehicle's law puts it, from the true positions: for a leader its
    row of ``ref`` (n, 4), the plan read its ``ref_lag`` late (:func:`_lagged_references`);
    Σ_j k_ij (p_j − p*_ij) over the vehicles a follower follows (with its current course);
    its own position for a hovering vehicle. ``links`` records the followed graph (a
    watched-only slot reads −1); the detector traces hold, per slot, the watched vehicle, its
    J_th and alarm flag, and the residue and rms of a chain that has started (NaN otherwise).
    """
    state, links = fleet.state, fleet.links
    followed = (links >= 0) & (fleet.link_gains > 0.0)
    traces.state[r] = state
    traces.estimate[r] = fleet.est
    traces.detector_position[r] = fleet.est[:, 0:2] - fleet.unreleased
    traces.consistency[r] = fleet.consistency
    traces.measured[r] = fleet.meas
    traces.relative[r] = fleet.relmeas[:, 0, :]
    traces.forces[r] = fleet.applied
    traces.command[r] = fleet.cmd
    traces.heading[r] = np.arctan2(fleet.course[:, 1], fleet.course[:, 0])
    traces.links[r] = np.where(followed, links, -1)
    traces.role[r] = fleet.role
    ox, oy = _formation_offset(g, fleet.course)
    tx = np.zeros(state.shape[0])
    ty = np.zeros(state.shape[0])
    for m in range(links.shape[1]):
        use = followed[:, m]
        j = np.where(use, links[:, m], 0)
        tx = tx + np.where(use, fleet.link_gains[:, m] * (state[j, 0] - ox), 0.0)
        ty = ty + np.where(use, fleet.link_gains[:, m] * (state[j, 1] - oy), 0.0)
    role = fleet.role[:, None]
    target = np.column_stack((tx, ty))
    target = np.where(role == ROLE_LEADER, ref[:, 0:2], target)
    traces.target[r] = np.where(role == ROLE_HOVER, state[:, 0:2], target)
    if det is not None:
        watched = det.watch & (links >= 0)
        live = (watched & det.ok)[..., None]
        traces.watched[r] = np.where(watched, links, -1)
        traces.threshold[r] = np.where(watched, det.thr, np.nan)
        traces.alarmed[r] = det.alarmed & watched
        traces.residue[r] = np.where(live, det.r, np.nan)
        traces.rms[r] = np.where(live, det.rms, np.nan)
        planned = live[..., 0] & np.isfinite(det.pthr)
        traces.plan_residue[r] = np.where(planned, det.pr, np.nan)
        traces.plan_threshold[r] = np.where(planned, det.pthr, np.nan)


# --------------------------------------------------------------------------- step 5


def _inertial_step(
    fleet: _Fleet,
    start: tuple[np.ndarray, np.ndarray],
    p: np.ndarray,
    p_on: np.ndarray,
    motor_gain: np.ndarray,
    cfg: np.ndarray,
    rng: np.random.Generator,
    k: int,
    dt: float,
) -> None:
    """Step 5 with an IMU (the kernel's ``_inertial_step``), for all vehicles at once.

    ``start`` is the true state and the estimate at the step's start. The IMU gives the step's
    mean acceleration (Δv/dt) with the thrust turned by the estimated tilt instead of the true
    one, and its mean rates, each plus bias and white noise; the biases walk once every
    ``imu_bias_every`` steps. A vehicle flying the safe action propagates its estimate from
    them (biases frozen); the others keep the model's prediction (made by :func:`_predict`),
    update their bias estimates by the slow mean of measured minus predicted and fold the
    normalised square of what is left into ``consistency[:, 4]``.
    """
    x0, est0 = start
    x, n = fleet.state, x0.shape[0]
    walk = np.repeat([cfg[C_IMU_ACC_WALK], cfg[C_IMU_GYRO_WALK]], 3)
    noise_sigma = np.repeat([cfg[C_IMU_ACC_SIGMA], cfg[C_IMU_GYRO_SIGMA]], 3)
    due = k % int(cfg[C_IMU_BIAS_EVERY]) == 0
    draws = rng.standard_normal((n, 12 if due else 6))  # the kernel's order, vehicle by vehicle
    if due:
        fleet.imu_truth += walk * draws[:, :6]
    noise = draws[:, -6:] * noise_sigma
    thrust = fleet.applied.sum(axis=1) / p[P_MASS]
    sp_hat, sr_hat = np.sin(est0[:, 4]), np.sin(est0[:, 5])
    cp_hat, cr_hat = np.cos(est0[:, 4]), np.cos(est0[:, 5])
    meas = np.empty((n, 6))
    meas[:, 0] = (x[:, 6] - x0[:, 6]) / dt + thrust * (sp_hat - np.sin(x0[:, 4]))
    meas[:, 1] = (x[:, 7] - x0[:, 7]) / dt + thrust * (sr_hat - np.sin(x0[:, 5]))
    meas[:, 2] = (x[:, 8] - x0[:, 8]) / dt - thrust * (
        cp_hat * cr_hat - np.cos(x0[:, 4]) * np.cos(x0[:, 5])
    )
    meas[:, 3] = wrap_angle(x[:, 3] - x0[:, 3]) / dt
    meas[:, 4:6] = (x[:, 4:6] - x0[:, 4:6]) / dt
    meas += fleet.imu_truth + noise
    model = _model_acceleration(est0, fleet.commanded, p_on, motor_gain)
    ins, rec = fleet.inertial, fleet.reckoning
    if ins.any():
        fleet.est[ins] = _propagate_inertial(est0[ins], meas[ins] - fleet.bias[ins], dt)
    if rec.any():
        fleet.ins[rec] = _propagate_inertial(fleet.ins[rec], meas[rec] - fleet.bias[rec], dt)
    ok = ~ins & ~rec
    left = meas[ok, 0:3] - model[ok, 0:3] - fleet.bias[ok, 0:3]
    nis = ((left / cfg[C_IMU_NORM_ACC]) ** 2).sum(axis=1)
    blend = cfg[C_IMU_BIAS_RATE]
    fleet.bias[ok, 0:3] += blend * left
    gyro = meas[ok, 3:6] - est0[ok, 9:12] - model[ok, 3:6] * (0.5 * dt)
    fleet.bias[ok, 3:6] += blend * (gyro - fleet.bias[ok, 3:6])
    if k > 0:
        factor = cfg[C_SELF_IMU]
        fleet.consistency[ok, 4] = factor * fleet.consistency[ok, 4] + (1.0 - factor) * nis / 3.0


def _propagate_inertial(e: np.ndarray, a: np.ndarray, dt: float) -> np.ndarray:
    """Estimates ``e`` (m, 12) one step on, from the IMU's bias-corrected accelerations and
    rates ``a`` (m, 6)."""
    e = e.copy()
    e[:, 0:3] += e[:, 6:9] * dt + a[:, 0:3] * (0.5 * dt * dt)
    e[:, 6:9] += a[:, 0:3] * dt
    e[:, 3] = wrap_angle(e[:, 3] + a[:, 3] * dt)
    e[:, 4:6] += a[:, 4:6] * dt
    e[:, 9:12] = a[:, 3:6]
    return e


def _correct_reckoning(fleet: _Fleet, due: np.ndarray, gains: np.ndarray) -> None:
    """The suspects' IMU estimates corrected by the samples just taken (the kernel's
    ``_correct_reckoning``)."""
    rec = fleet.reckoning
    if not rec.any():
        return
    e, m = fleet.ins[rec], fleet.meas[rec]
    for sensor, pairs in (
        (S_GPS, ((0, 6, 0), (1, 7, 1))),
        (S_SONAR, ((2, 8, 2),)),
        (S_TILT, ((4, 10, 3), (5, 11, 4))),
    ):
        if due[sensor]:
            for i_val, i_rate, j in pairs:
                _correct(e, i_val, i_rate, m[:, j] - e[:, i_val], gains[sensor])
    if due[S_COMPASS]:
        _correct(e, 3, 9, wrap_angle(m[:, 5] - e[:, 3]), gains[S_COMPASS])
        e[:, 3] = wrap_angle(e[:, 3])
    fleet.ins[rec] = e


def _model_acceleration(
    est: np.ndarray, commanded: np.ndarray, p_on: np.ndarray, motor_gain: np.ndarray
) -> np.ndarray:
    """(n, 6): what each vehicle's model of Eq. (A1) predicts of its accelerations (x, y, z in
    m/s²; yaw, pitch, roll in rad/s²) from its commanded forces and its estimate."""
    forces = motor_gain[:, None] * commanded
    p = p_on.T  # p[P_MASS] etc. are (n,) columns: each vehicle's own
    f1, f2, f3, f4 = forces[:, 0], forces[:, 1], forces[:, 2], forces[:, 3]
    total = f1 + f2 + f3 + f4
    mass = p[P_MASS]
    sp = np.sin(est[:, 4])
    sr = np.sin(est[:, 5])
    acc = np.empty((est.shape[0], 6))
    acc[:, 0] = (total * sp - p[P_CX] * est[:, 6]) / mass
    acc[:, 1] = (total * sr - p[P_CY] * est[:, 7]) / mass
    acc[:, 2] = (
        -total * np.cos(est[:, 4]) * np.cos(est[:, 5])
        - p[P_BUOYANCY]
        + mass * p[P_GRAVITY]
        - p[P_CZ] * est[:, 8]
    ) / mass
    acc[:, 3] = ((f1 - f2 + f3 - f4) * p[P_ARM] * np.sin(p[P_CANT]) - p[P_CYAW] * est[:, 9]) / p[
        P_J_YAW
    ]
    bt = p[P_BUOYANCY] * p[P_ARM_B]
    acc[:, 4] = ((f1 - f3) * p[P_ARM] - bt * sp - p[P_CPITCH] * est[:, 10]) / p[P_J_PITCH]
    acc[:, 5] = ((f4 - f2) * p[P_ARM] - bt * sr - p[P_CROLL] * est[:, 11]) / p[P_J_ROLL]
    return acc


def _predict(fleet: _Fleet, p_on: np.ndarray, motor_gain: np.ndarray, dt: float) -> None:
    """Step 5: propagate the estimates one step with the onboard model of Eq. (A1).

    Each vehicle drives its model with its own commanded forces (it does not know about a
    fault), as it believes its motors produce them: ``motor_gain`` (n,) times the command,
    with its own parameters ``p_on`` (n, params) in Eq. (A1) (issue 7, item 7; the plant's
    with no onboard error). Positions by ``v dt + a dt²/2``, rates by ``a dt``, from the
    step's start. The relative positions move with their estimated relative velocities.
    """
    est = fleet.est
    acc = _model_acceleration(est, fleet.commanded, p_on, motor_gain)
    half = 0.5 * dt * dt
    yaw = wrap_angle(est[:, 3] + est[:, 9] * dt + acc[:, 3] * half)
    est[:, 0:6] += est[:, 6:12] * dt + acc * half
    est[:, 3] = yaw
    est[:, 6:12] += acc * dt
    valid = fleet.links >= 0
    fleet.rel[..., 0] = np.where(
        valid, fleet.rel[..., 0] + fleet.rel[..., 2] * dt, fleet.rel[..., 0]
    )
    fleet.rel[..., 1] = np.where(
        valid, fleet.rel[..., 1] + fleet.rel[..., 3] * dt, fleet.rel[..., 1]
    )


# --------------------------------------------------------------------------- the run


def onboard_beliefs(inputs: KernelInputs) -> tuple[np.ndarray, np.ndarray]:
    """What each vehicle believes of itself (issue 7, item 7): its parameters and motor gain.

    Parameters
    ----------
    inputs : KernelInputs
        From :func:`formation_dfd.simulation.engine.prepare`.

    Returns
    -------
    params : numpy.ndarray, shape (n_vehicles, params)
        ``inputs.p_onboard``: the plant's ``VehicleParams.as_array()`` with the believed mass
        and drag (its guidance, hover trim and navigation prediction use them).
    motor_gain : numpy.ndarray, shape (n_vehicles,)
        1 + e: the force a vehicle believes each motor produces per newton commanded. It is
        no parameter of its own: the engine folds it into the force coefficients of
        ``inputs.coef_onboard`` (1/M and the arms of Eq. (A1)), whence it is read back as
        their ratio to 1/M (exactly 1.0 with no error: both are the same ``1/M``).
    """
    params = np.asarray(inputs.p_onboard, dtype=np.float64)
    motor_gain = inputs.coef_onboard[:, K_INV_MASS] / (1.0 / params[:, P_MASS])
    return params, motor_gain


def _lagged_references(
    path: tuple[np.ndarray, np.ndarray, bool, float], lag: np.ndarray, n_steps: int, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """The plan reference (x, y, vx, vy) of Eq. (A3) at every step, per slot along the plan.

    A vehicle flying as leader follows the reference at ``max(k dt − lag_v, 0)``: the true
    leader's lag is 0; a follower that took the lead (``orphan = "lead"``) flies its own slot,
    ``lag_v`` = depth × ρ* / speed behind (``KernelInputs.ref_lag``). Evaluated once for every
    step by the vectorised :func:`formation_dfd.trajectories.reference`, per distinct lag.

    Returns
    -------
    table : numpy.ndarray, shape (n_steps + 1, n_lags, 4)
        m and m/s.
    slot : numpy.ndarray of int, shape (n_vehicles,)
        Each vehicle's column of ``table``.
    """
    lags, slot = np.unique(np.asarray(lag, dtype=np.float64), return_inverse=True)
    vertices, _, closed, speed = path
    times = np.maximum(np.arange(n_steps + 1)[:, None] * dt - lags[None, :], 0.0)
    pos, vel = reference(PlanarPath(vertices, closed, speed), times)
    return np.concatenate((pos, vel), axis=-1), slot.reshape(-1)


def simulate_reference(
    inputs: KernelInputs,
    seed: int,
    n_steps: int | None = None,
    user_fault: UserFault | None = None,
) -> ReferenceRun:
    """Simulate a run as :func:`kernel.simulate_kernel` does, in vectorised NumPy.

    Parameters
    ----------
    inputs : KernelInputs
        From :func:`formation_dfd.simulation.engine.prepare`; not modified.
    seed : int
        Seed of the run's ``numpy.random.Generator`` (``default_rng(seed)``), as in
        :func:`formation_dfd.simulation.engine.simulate`.
    n_steps : int, optional
        Number of steps; default ``inputs.n_steps``.
    user_fault : callable, optional
        ``f(t, nominal_force, vehicle, motor) -> force`` (s, N, 1-based ids, N) for the motors
        with a fault of kind ``"user"``, called as plain Python (a Numba dispatcher such as
        ``faults.kinds.no_user_fault`` works too). Default: none, the nominal force.

    Returns
    -------
    ReferenceRun
        Traces of ``n_steps // inputs.rec_every + 1`` samples (fewer after a NaN stop), the
        status and the final state.
    """
    n_steps = inputs.n_steps if n_steps is None else int(n_steps)
    rng = np.random.default_rng(seed)
    imu_rng = imu_generator(seed)
    cfg, p, dt = inputs.cfg, inputs.params, float(inputs.cfg[C_DT])
    ideal = cfg[C_IDEAL] > 0.0
    motor_max = float(p[P_MOTOR_MAX])
    g = _Guidance(
        kp=float(cfg[C_KP]),
        kd=float(cfg[C_KD]),
        tau_i=float(cfg[C_TAU_I]),
        lag_coef=math.exp(-dt / cfg[C_TAU_I]),
        spacing=float(cfg[C_SPACING]),
        cos_angle=math.cos(cfg[C_ANGLE]),
        sin_angle=math.sin(cfg[C_ANGLE]),
        heading_min_speed=float(cfg[C_HEADING_MIN_SPEED]),
        ff_lookahead=float(cfg[C_FF_LOOKAHEAD]),
        ff_window=float(cfg[C_FF_WINDOW]),
        ff_acceleration=float(cfg[C_FF_ACC]),
        feedforward=bool(cfg[C_FEEDFORWARD] > 0.0),
        tilt_limit=float(cfg[C_TILT_LIMIT]),
        relink_blend=float(cfg[C_RELINK_BLEND]),
    )
    p_on, motor_gain = onboard_beliefs(inputs)
    refs, slot = _lagged_references(inputs.path, inputs.ref_lag, n_steps, dt)

    fleet = _initial_fleet(inputs)
    imu = cfg[C_IMU] > 0.0 and not ideal
    if imu:  # the biases at take-off, vehicle by vehicle: three accelerometers, three gyros
        fleet.imu_truth[:] = imu_rng.standard_normal((fleet.state.shape[0], 6)) * np.repeat(
            [cfg[C_IMU_ACC_BIAS], cfg[C_IMU_GYRO_BIAS]], 3
        )
    det = _initial_detectors(inputs, fleet)
    n, n_links = fleet.links.shape
    traces = Traces.empty(
        n_steps // inputs.rec_every + 1, n, n_links, 0 if det is None else n_links
    )
    heading = np.full(n, inputs.heading0)
    sensing_range = float(cfg[C_SENSING_RANGE])
    n_rec = 0
    next_relink = 0
    # As the kernel's error_model="numpy": inf/NaN propagate silently to the finite check.
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for k in range(n_steps + 1):
            t = k * dt
            next_relink = _apply_relinks(fleet, det, inputs, k, next_relink)
            if ideal:
                _ideal_estimates(fleet)
            else:
                due = k % inputs.periods == 0
                in_range = links_in_range(fleet.state, fleet.links, sensing_range)
                slots = noise_slots(due, fleet.links, in_range)
                noise = np.zeros(slots.shape)
                noise[slots] = rng.standard_normal(int(slots.sum()))
                _sense_and_correct(fleet, due, noise, cfg, inputs.gains, in_range)
                _correct_reckoning(fleet, due, inputs.gains)
            if det is not None:
                _detect(fleet, det, k, dt)
            ref = refs[k, slot]  # (n, 4): each vehicle's slot of the plan at this step
            _guidance(
                fleet,
                g,
                ref,
                inputs.kappa,
                p_on,
                inputs.path,
                inputs.ff_table,
                k % PLAN_LOOKUP_STEPS == 0,
                t,
            )
            nominal = _autopilot(fleet, cfg, p_on)
            _apply_faults(fleet, nominal, t, inputs, motor_max, user_fault)
            if k % inputs.rec_every == 0:
                _record(traces, n_rec, fleet, det, g, ref)
                n_rec += 1
            if k == n_steps:
                break
            start = (fleet.state.copy(), fleet.est.copy()) if imu else None
            if not ideal:
                _predict(fleet, p_on, motor_gain, dt)
            fleet.state = rk4_step_vec(fleet.state, fleet.applied, p, dt)
            if imu:
                _inertial_step(fleet, start, p, p_on, motor_gain, cfg, imu_rng, k, dt)
            bad = np.flatnonzero(~np.isfinite(fleet.state).all(axis=1))
            if bad.size:
                return _finish(traces, STATUS_NAN, int(bad[0]), k + 1, n_rec, fleet, det, heading)
    heading = np.arctan2(fleet.course[:, 1], fleet.course[:, 0])
    return _finish(traces, STATUS_COMPLETE, -1, n_steps, n_rec, fleet, det, heading)


def _finish(
    traces: Traces,
    status: int,
    bad: int,
    step: int,
    n_rec: int,
    fleet: _Fleet,
    det: _Detectors | None,
    heading: np.ndarray,
) -> ReferenceRun:
    return ReferenceRun(
        traces=traces.truncated(n_rec),
        status=status,
        nan_vehicle=bad,
        nan_step=step,
        n_recorded=n_rec,
        state=fleet.state,
        heading=heading,
        links=fleet.links,
        link_gains=fleet.link_gains,
        role=fleet.role,
        alarms=() if det is None else tuple(det.alarms),
        recoveries=() if det is None else tuple(det.recoveries),
    )


def simulate_scenario_reference(
    scenario: Scenario,
    seed: int | None = None,
    user_fault: UserFault | None = None,
) -> SimulationResult:
    """:func:`formation_dfd.simulation.engine.simulate`, on the NumPy reference.

    Parameters
    ----------
    scenario : Scenario
        A validated scenario.
    seed : int, optional
        Seed of the run's generator; default ``scenario.seed``.
    user_fault : callable, optional
        For faults of kind ``"user"``: ``f(t, nominal_force, vehicle, motor) -> force``, plain
        Python.

    Returns
    -------
    SimulationResult
        As ``engine.simulate`` returns it (same traces, status, summary and plots).

    Raises
    ------
    ScenarioError
        As ``engine.simulate``: a fault of kind ``"user"`` without ``user_fault``.
    """
    require_user_fault(scenario, user_fault)
    inputs = prepare(scenario)
    seed = scenario.seed if seed is None else seed
    start = time.perf_counter()
    run = simulate_reference(inputs, seed, user_fault=user_fault)
    wall = time.perf_counter() - start
    nan = run.status == STATUS_NAN
    events = None
    if inputs.detection is not None:
        events = DetectionEvents(
            alarms=run.alarms,
            recoveries=run.recoveries,
            alarms_lost=0,
            recoveries_lost=0,
            tables=inputs.detection,
        )
    return SimulationResult(
        scenario=scenario,
        seed=seed,
        time=np.arange(run.n_recorded) * inputs.rec_every * scenario.dt,
        traces=run.traces,
        status="nan_value" if nan else "complete",
        nan_vehicle=run.nan_vehicle + 1 if nan else None,
        nan_time=run.nan_step * scenario.dt if nan else None,
        wall_time_s=wall,
        detection=events,
    )
