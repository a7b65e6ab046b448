"""From a scenario to a result: pack the arrays, run the compiled loop, label what comes out."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numba
import numpy as np

from formation_dfd.errors import ScenarioError
from formation_dfd.faults import kinds as fault_kinds
from formation_dfd.faults.kinds import (
    CODE_USER,
    USER_FAULT_SIGNATURE,
    build_fault_table,
)
from formation_dfd.guidance.laws import kappa_for, plan_velocity_table
from formation_dfd.interrupts import deferred
from formation_dfd.navigation.filters import kalman_gains
from formation_dfd.onboard.detector import (
    AXIS_PLAN,
    D_GLR,
    D_IMU,
    D_ORPHAN,
    D_PLAN_ALPHA,
    D_PLAN_ARMED,
    D_PLAN_BEFORE,
    D_PLAN_BETA,
    D_PLAN_CORNER_THRESHOLD,
    D_PLAN_DECAY,
    D_PLAN_GAIN,
    D_PLAN_LEADER_CORNER,
    D_PLAN_LOOKAHEAD,
    D_PLAN_MIN_SPEED,
    D_PLAN_ON,
    D_PLAN_PERSIST,
    D_PLAN_THRESHOLD,
    D_PLAN_WINDOW,
    D_RANGE,
    D_RECOVERY,
    D_SELF_LIMIT,
    D_SUSPECT_ACTION,
    D_SUSPECT_HOLD,
    D_WARMUP,
    N_DCFG,
    ORPHAN_HOVER,
    ORPHAN_LEAD,
    ROLE_FOLLOWER,
    ROLE_LEADER,
    SUSPECT_HOVER,
    SUSPECT_LEAD,
    SUSPECT_NONE,
    AlarmLog,
    Detector,
    Mission,
    RecoveryLog,
)
from formation_dfd.results.detection import (
    RECOVERY_OUTCOMES,
    Alarm,
    DetectionEvents,
    Recovery,
)
from formation_dfd.results.result import SimulationResult, Traces
from formation_dfd.scenarios.resources import check_memory, free_memory_bytes
from formation_dfd.scenarios.schema import Scenario, n_steps, record_every
from formation_dfd.sensors.suite import sample_periods
from formation_dfd.simulation import kernel
from formation_dfd.simulation.compile_loop import compile_loop
from formation_dfd.simulation.detector_tables import DetectorTables, build_detectors
from formation_dfd.simulation.kernel import CFG, CFG_INDEX
from formation_dfd.vehicle.dynamics import (
    K_INV_MASS,
    K_PITCH_ARM,
    K_ROLL_ARM,
    K_YAW_ARM,
    N_COEFFICIENTS,
    P_CX,
    P_CY,
    P_CZ,
    P_MASS,
    derivative_coefficients,
)


def config_fields(scenario: Scenario) -> tuple[tuple[str, float], ...]:
    """Each field of the kernel's configuration vector (``kernel.CFG``) by name, with its value
    for ``scenario``; :func:`pack_config` puts them in place."""
    ap, gd, sn = scenario.autopilot, scenario.guidance, scenario.sensors
    return (
        ("dt", scenario.dt),
        ("tilt_limit", ap.tilt_limit),
        ("tilt_p", ap.tilt_p),
        ("tilt_i", ap.tilt_i),
        ("tilt_d", ap.tilt_d),
        ("tilt_ilim", ap.tilt_integral_limit),
        ("yaw_p", ap.yaw_p),
        ("yaw_i", ap.yaw_i),
        ("yaw_d", ap.yaw_d),
        ("yaw_ilim", ap.yaw_integral_limit),
        ("alt_p", ap.altitude_p),
        ("alt_i", ap.altitude_i),
        ("alt_d", ap.altitude_d),
        ("alt_ilim", ap.altitude_integral_limit),
        ("hover_trim", float(ap.hover_trim)),
        ("altitude", gd.altitude),
        ("yaw_ref", ap.yaw_reference),
        ("kp", gd.kp),
        ("kd", gd.kd),
        ("tau_i", gd.tau_i),
        ("spacing", gd.spacing),
        ("angle", gd.angle),
        ("feedforward", 1.0 if gd.feedforward == "plan" else 0.0),
        ("heading_min_speed", gd.heading_min_speed),
        ("ff_lookahead", gd.feedforward_lookahead),
        ("sigma_gps", sn.gps.sigma),
        ("sigma_sonar", sn.sonar.sigma),
        ("sigma_tilt", sn.tilt.sigma),
        ("sigma_compass", sn.compass.sigma),
        ("sigma_range", sn.relative_range.sigma),
        ("sigma_bearing", sn.relative_bearing.sigma),
        ("ideal", float(sn.ideal)),
        ("ff_window", gd.feedforward_window),
        ("ff_acc", float(gd.feedforward_acceleration)),
        ("sensing_range", scenario.detection.sensing_range),
        ("gps_release", gps_release_factor(scenario)),
        ("relink_blend", _decay(scenario.dt, scenario.guidance.relink_blend)),
        *self_check_fields(scenario),
        *imu_fields(scenario),
    )


def imu_fields(scenario: Scenario) -> tuple[tuple[str, float], ...]:
    """The IMU's fields (``sensors.imu``; kernel._inertial_step): per-step noise, per-update
    bias steps (one update a second), take-off bias σ, the in-flight bias estimate's weight
    dt/τ_b (τ_b = 20 s), and the own-consistency normaliser and EWMA factor (τ_c =
    ``detection.self_check_window``) of the measured-against-commanded acceleration: one step's
    accelerometer noise N_a/√dt with the model's own error (``self_check_model_sigma``; both
    sides turn the thrust by the same estimated attitude, so its error cancels). All 0
    without an IMU."""
    imu, dt = scenario.sensors.imu, scenario.dt
    names = ("imu", "imu_acc_sigma", "imu_gyro_sigma", "imu_acc_walk", "imu_gyro_walk")
    names += ("imu_acc_bias", "imu_gyro_bias", "imu_bias_every", "imu_bias_rate", "self_imu")
    names += ("imu_norm_acc",)
    if not imu.enabled or scenario.sensors.ideal:
        return tuple((name, 1.0 if name == "imu_bias_every" else 0.0) for name in names)
    every = max(1, round(IMU_BIAS_UPDATE / dt))
    h = every * dt
    acc_step = imu.accel_noise_density / math.sqrt(dt)
    gyro_step = imu.gyro_noise_density / math.sqrt(dt)
    values = (1.0, acc_step, gyro_step, imu.accel_bias_walk * math.sqrt(h))
    values += (imu.gyro_bias_walk * math.sqrt(h), imu.accel_bias, imu.gyro_bias, float(every))
    values += (dt / IMU_BIAS_WINDOW, math.exp(-dt / scenario.detection.self_check_window))
    values += (math.hypot(acc_step, scenario.detection.self_check_model_sigma),)
    return tuple(zip(names, values, strict=True))


IMU_BIAS_UPDATE = 1.0  # s between two steps of the simulated biases' random walk
IMU_BIAS_WINDOW = 20.0  # s, τ_b: the in-flight bias estimate's averaging time


def imu_generator(seed: int) -> np.random.Generator:
    """The IMU's own random stream for a run of ``seed``: a child of the run's seed
    (NumPy's ``SeedSequence(seed, spawn_key=(1,))``), so that carrying an IMU leaves every other
    sensor's noise as it was; a healthy flight is the same with or without it."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(1,)))


SUSPECT_ACTIONS = {"lead": SUSPECT_LEAD, "hover": SUSPECT_HOVER, "none": SUSPECT_NONE}


def self_check_fields(scenario: Scenario) -> tuple[tuple[str, float], ...]:
    """The own-consistency check's fields: per sensor the EWMA factor e^{−h/τ_c} of its
    period h (τ_c = ``detection.self_check_window``, at least ten GPS periods for the GPS,
    whose 1 Hz samples would otherwise leave a mean of two), and the limit (0: no check)."""
    det, suite = scenario.detection, scenario.sensors
    limit = det.self_check_limit
    tau = det.self_check_window

    def factor(period: float, at_least: float = 0.0) -> float:
        return math.exp(-period / max(tau, at_least)) if limit > 0.0 else 0.0

    return (
        ("self_gps", factor(suite.gps.period, 10.0 * suite.gps.period)),
        ("self_sonar", factor(suite.sonar.period)),
        ("self_tilt", factor(suite.tilt.period)),
        ("self_compass", factor(suite.compass.period)),
        ("self_limit", limit),
        ("suspect_hold", float(round(det.suspect_hold / scenario.dt))),
        ("suspect_action", float(SUSPECT_ACTIONS[det.suspect_action])),
    )


def _decay(dt: float, tau: float) -> float:
    """exp(−dt/τ) for τ > 0 (s), else 0."""
    return math.exp(-dt / tau) if tau > 0.0 else 0.0


def gps_release_factor(scenario: Scenario) -> float:
    """exp(−dt/τ_r) for ``detection.gps_release`` = τ_r > 0 (s), else 0: what is left, after
    one step, of a GPS correction not yet released to the detectors' own position."""
    return _decay(scenario.dt, scenario.detection.gps_release)


def pack_fields(named: Iterable[tuple[str, float]]) -> np.ndarray:
    """The configuration vector from ``(name, value)`` pairs, each at its declared index.

    Raises
    ------
    ValueError
        If a name is not declared in ``kernel.CFG``, comes twice, or a declared one is missing.
    """
    cfg = np.empty(len(CFG), dtype=np.float64)
    packed: set[str] = set()
    for name, value in named:
        if name not in CFG_INDEX:
            raise ValueError(f"configuration field {name!r} is not declared in kernel.CFG")
        if name in packed:
            raise ValueError(f"configuration field {name!r} is packed twice")
        packed.add(name)
        cfg[CFG_INDEX[name]] = value
    missing = [f.name for f in CFG if f.name not in packed]
    if missing:
        raise ValueError(f"configuration fields not packed: {', '.join(missing)}")
    return cfg


def pack_config(scenario: Scenario) -> np.ndarray:
    """The float configuration vector of the kernel, laid out as ``kernel.CFG`` declares."""
    return pack_fields(config_fields(scenario))


def initial_state(scenario: Scenario) -> tuple[np.ndarray, float]:
    """At rest at z_t, in a line along the path's first leg: the leader at the path's start and
    the followers ρ* apart behind it, in topological order of the sensing graph (for the string,
    each ρ* behind its predecessor; no two vehicles share a point for any graph).

    Returns the (n, 12) state and the first leg's heading (rad).
    """
    path = scenario.path()
    vertices = path.vertices
    heading = math.atan2(vertices[1, 1] - vertices[0, 1], vertices[1, 0] - vertices[0, 0])
    graph = scenario.formation_graph()
    state = np.zeros((scenario.n_vehicles, 12))
    state[:, 2] = scenario.guidance.altitude
    back = scenario.guidance.spacing * np.array([math.cos(heading), math.sin(heading)])
    for rank, vehicle in enumerate(graph.topological_order()):
        state[vehicle - 1, :2] = vertices[0] - rank * back
    return state, heading


@dataclass(frozen=True)
class KernelInputs:
    """Everything the compiled loop takes, packed once (reused across seeds of a campaign)."""

    n_steps: int
    rec_every: int
    cfg: np.ndarray
    periods: np.ndarray
    gains: np.ndarray
    params: np.ndarray
    kappa: np.ndarray
    links: np.ndarray
    link_gains: np.ndarray
    relink_step: np.ndarray
    relink_vehicle: np.ndarray
    relink_links: np.ndarray
    relink_gains: np.ndarray
    path: tuple[np.ndarray, np.ndarray, bool, float]
    ff_table: np.ndarray  # (n_segments, 2) m/s: the plan's velocity on each segment
    fault_code: np.ndarray
    fault_time: np.ndarray
    fault_coef: np.ndarray
    state0: np.ndarray
    heading0: float
    p_onboard: np.ndarray  # (n, fields) each vehicle's model of itself
    coef_onboard: np.ndarray  # (n, coefficients) its Eq. (A1) coefficients
    role0: np.ndarray  # (n,) detectors.ROLE_* at t = 0
    ref_lag: np.ndarray  # (n,) s, its slot along the plan: depth × ρ* / speed
    recovery: bool
    orphan: str
    mission_ptr: np.ndarray  # (n + 1,) CSR of the mission graph's predecessors
    mission_idx: np.ndarray
    detection: DetectorTables | None  # None: no detectors


def onboard_model(scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """Each vehicle's model of itself: parameters (n, fields) and Eq. (A1) coefficients.

    Identical to the plant's without ``[onboard_model]`` errors (bit for bit: the same
    arithmetic). The motor-gain error scales the coefficients that multiply the forces in the
    navigation prediction (1/M and the three arms).
    """
    plant = scenario.vehicle.as_array()
    n = scenario.n_vehicles
    params = np.tile(plant, (n, 1))
    coef = np.empty((n, N_COEFFICIENTS))
    spec = scenario.onboard_model
    uniform = not spec.vehicles
    for v in range(n):
        e = spec.for_vehicle(v + 1)
        if e.mass_error:
            params[v, P_MASS] = plant[P_MASS] * (1.0 + e.mass_error)
        if e.drag_error:
            for k in (P_CX, P_CY, P_CZ):
                params[v, k] = plant[k] * (1.0 + e.drag_error)
        if uniform and v > 0:
            coef[v] = coef[0]
            continue
        derivative_coefficients(params[v], coef[v])
        if e.motor_gain_error:
            for k in (K_INV_MASS, K_YAW_ARM, K_PITCH_ARM, K_ROLL_ARM):
                coef[v, k] *= 1.0 + e.motor_gain_error
    return params, coef


def _sensed_arrays(tables: DetectorTables, width: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """links (sensed, followed first), link_gains (1/|followed|, 0 for watched only), watch."""
    n = len(tables.sensed)
    links = np.full((n, width), -1, dtype=np.int64)
    gains = np.zeros((n, width))
    watch = np.zeros((n, width), dtype=np.bool_)
    for v in range(n):
        for m, j in enumerate(tables.sensed[v]):
            links[v, m] = j - 1
            if j in tables.followed[v]:
                gains[v, m] = 1.0 / len(tables.followed[v])
            watch[v, m] = j in tables.watched[v]
    return links, gains, watch


def prepare(scenario: Scenario) -> KernelInputs:
    """Pack a validated scenario for :func:`kernel.simulate_kernel`."""
    dt = scenario.dt
    periods = sample_periods(scenario.sensors, dt)
    graph = scenario.formation_graph()
    tables = build_detectors(scenario, graph) if scenario.detection.enabled else None
    widest = max(
        [len(p) for p in graph.predecessors]
        + [len(r.sense) for r in scenario.relinks]
        + [1, tables.width if tables else 1]
    )
    if tables is not None:
        links, link_gains, _ = _sensed_arrays(tables, widest)
    else:
        links, link_gains = graph.to_arrays(widest)
    ptr = np.zeros(scenario.n_vehicles + 1, dtype=np.int64)
    ptr[1:] = np.cumsum([len(p) for p in graph.predecessors])
    idx = np.array([j - 1 for p in graph.predecessors for j in p], dtype=np.int64)
    role0 = np.full(scenario.n_vehicles, ROLE_FOLLOWER, dtype=np.int64)
    role0[graph.leader - 1] = ROLE_LEADER
    speed = scenario.trajectory.speed
    ref_lag = np.array(
        [
            graph.depth(v) * scenario.guidance.spacing / speed
            for v in range(1, scenario.n_vehicles + 1)
        ]
    )
    relinks = sorted(scenario.relinks, key=lambda r: r.time)
    relink_links = np.full((len(relinks), widest), -1, dtype=np.int64)
    relink_gains = np.zeros((len(relinks), widest))
    current = graph
    for i, r in enumerate(relinks):
        current = current.relink(r.vehicle, r.sense)
        rows, gains = current.to_arrays(widest)
        relink_links[i] = rows[r.vehicle - 1]
        relink_gains[i] = gains[r.vehicle - 1]
    faults = build_fault_table(
        scenario.faults, scenario.n_vehicles, scenario.vehicle.motor_max, scenario.duration
    )
    state0, heading0 = initial_state(scenario)
    path = scenario.path()
    p_on, coef_on = onboard_model(scenario)
    return KernelInputs(
        n_steps=n_steps(scenario),
        rec_every=record_every(scenario),
        cfg=pack_config(scenario),
        periods=np.array(
            [periods[k] for k in ("gps", "sonar", "tilt", "compass", "relative")], dtype=np.int64
        ),
        gains=kalman_gains(scenario.sensors, scenario.navigation, dt),
        params=scenario.vehicle.as_array(),
        kappa=kappa_for(scenario.guidance, scenario.n_vehicles),
        links=links,
        link_gains=link_gains,
        relink_step=np.array([round(r.time / dt) for r in relinks], dtype=np.int64),
        relink_vehicle=np.array([r.vehicle - 1 for r in relinks], dtype=np.int64),
        relink_links=relink_links,
        relink_gains=relink_gains,
        path=path.as_arrays(),
        ff_table=plan_velocity_table(path.vertices, path.closed, path.speed),
        fault_code=faults.code,
        fault_time=faults.time,
        fault_coef=faults.coef,
        state0=state0,
        heading0=heading0,
        p_onboard=p_on,
        coef_onboard=coef_on,
        role0=role0,
        ref_lag=ref_lag,
        recovery=scenario.detection.recovery,
        orphan=scenario.detection.orphan,
        mission_ptr=ptr,
        mission_idx=idx,
        detection=tables,
    )


ALARM_CAPACITY_PER_SLOT = 4  # alarms logged per detector slot before the log overflows


def detector_state(inputs: KernelInputs, links: np.ndarray):
    """Fresh mutable arrays of the detectors for one run: (Detector, Mission, AlarmLog,
    RecoveryLog, dcfg, on). Without detection, arrays of the right types and tiny sizes (the
    compiled loop is one signature either way)."""
    n, width = links.shape
    tables = inputs.detection
    on = tables is not None
    plan = tables.plan if on else None
    n_classes = 2  # watched classes: the leader, the followers
    n_designs = len(tables.chains) if on else n_classes
    n_state = max((ch.phi.shape[0] for ch in tables.chains), default=1) if on else 1
    n_window = tables.window_steps if on else 1
    slots = width if on else 0
    phi = np.zeros((n_designs, n_state, n_state))
    gam = np.zeros((n_designs, n_state))
    cout = np.zeros((n_designs, n_state))
    dout = np.zeros(n_designs)
    m0 = np.zeros((n_designs, n_state))
    m1 = np.zeros((n_designs, n_state))
    watch = np.zeros((n, width), dtype=np.bool_)
    dclass = np.zeros((n, width), dtype=np.int64)
    thr = np.full((n, width), np.inf)
    vclass = np.zeros(n, dtype=np.int64)
    design_of = np.zeros((n, 2), dtype=np.int64)
    thr_class = np.full((n, n_classes), np.inf)
    pair_ptr = np.zeros(n + 1, dtype=np.int64)
    pair_j = np.zeros(0, dtype=np.int64)
    pair_thr = np.zeros(0)
    glr = on and tables.evaluation == "glr"
    n_onsets = tables.glr_signature[0].shape[0] if glr else 1
    gsig = np.zeros((n_designs, n_onsets))
    if glr:
        for c, sig in enumerate(tables.glr_signature):
            gsig[c] = sig
    if on:
        for c, ch in enumerate(tables.chains):
            s = ch.phi.shape[0]
            phi[c, :s, :s], gam[c, :s], cout[c, :s], m0[c, :s], m1[c, :s] = (
                ch.phi,
                ch.gamma,
                ch.c,
                ch.m0,
                ch.m1,
            )
            dout[c] = ch.d
        _, _, watch = _sensed_arrays(tables, width)
        vclass = tables.vclass.copy()
        design_of = tables.design_of.copy()
        thr_class = tables.thr_class.copy()
        by_watcher: dict[int, list[tuple[int, float]]] = {}
        for (w, j), value in sorted(tables.pairs.items()):
            by_watcher.setdefault(w - 1, []).append((j - 1, value))
        pair_ptr[1:] = np.cumsum([len(by_watcher.get(v, [])) for v in range(n)])
        pair_j = np.array([j for v in range(n) for j, _ in by_watcher.get(v, [])], np.int64)
        pair_thr = np.array([x for v in range(n) for _, x in by_watcher.get(v, [])], float)
        for v in range(n):
            for m in range(width):
                j = links[v, m]
                if j >= 0:
                    dclass[v, m] = design_of[v, vclass[j]]
                    thr[v, m] = tables.threshold(v + 1, int(j) + 1)
    det = Detector(
        watch=watch,
        dclass=dclass,
        thr=thr,
        ok=np.zeros((n, width), dtype=np.bool_),
        ready=np.zeros((n, width), dtype=np.int64),
        alarmed=np.zeros((n, width), dtype=np.bool_),
        s=np.zeros((n, width if on else 0, 2, n_state)),
        ring=np.zeros((n, width if on else 0, 2, n_window)),
        rsum=np.zeros((n, width, 2)),
        r=np.zeros((n, width, 2)),
        rms=np.zeros((n, width, 2)),
        phi=phi,
        gam=gam,
        cout=cout,
        dout=dout,
        m0=m0,
        m1=m1,
        thr_class=thr_class,
        pair_ptr=pair_ptr,
        pair_j=pair_j,
        pair_thr=pair_thr,
        vclass=vclass,
        design_of=design_of,
        # A vehicle suspects each one it alarms about: room for a cascade through the string
        # (the faulty 6 of the paper alarms about all five ahead of it).
        suspects=np.full((n, max(4 * width, 16)), -1, dtype=np.int64),
        self_suspect=np.zeros(n, dtype=np.bool_),
        suspect_step=np.full(n, -1, dtype=np.int64),
        work=np.zeros(n_state),
        pw=np.zeros((n, width, 2)),
        pn1=np.zeros((n, width, 2)),
        pn2=np.zeros((n, width, 2)),
        pd=np.zeros((n, width, 2)),
        pplan=np.zeros((n, width, 2)),
        pcourse=np.tile(np.array([1.0, 0.0]), (n, width, 1)),
        phint=np.zeros((n, width), dtype=np.int64),
        pr=np.zeros((n, width)),
        pthr=np.full((n, width), np.inf),
        pcount=np.zeros((n, width), dtype=np.int64),
        plan_vertices=inputs.path[0],
        plan_cum=inputs.path[1],
        plan_table=inputs.ff_table,
        plan_closed=np.array([1 if inputs.path[2] else 0], dtype=np.int64),
        corner_arc=plan.corner_arc if plan is not None else np.zeros(0),
        gsums=np.zeros((n, width if glr else 0, n_onsets, 2)),
        gseen=np.zeros((n, width), dtype=np.int64),
        gsize=np.zeros((n, width, 2)),
        gsig=gsig,
        genergy=np.cumsum(gsig * gsig, axis=1),
    )
    mission = Mission(
        ptr=inputs.mission_ptr,
        idx=inputs.mission_idx,
        role=inputs.role0.copy(),
        lag=inputs.ref_lag,
        visit=np.zeros(n, dtype=np.int64),
        stack=np.zeros(n, dtype=np.int64),
        cand=np.zeros(n, dtype=np.int64),
        pending=np.zeros(width, dtype=np.int64),
    )
    capacity = ALARM_CAPACITY_PER_SLOT * n * slots + 16 if on else 0
    alarms = AlarmLog(
        count=np.zeros(1, dtype=np.int64),
        watcher=np.zeros(capacity, dtype=np.int64),
        watched=np.zeros(capacity, dtype=np.int64),
        step=np.zeros(capacity, dtype=np.int64),
        axis=np.zeros(capacity, dtype=np.int64),
        rms=np.zeros(capacity),
        threshold=np.zeros(capacity),
        size=np.zeros(capacity),
    )
    recoveries = RecoveryLog(
        count=np.zeros(1, dtype=np.int64),
        vehicle=np.zeros(capacity, dtype=np.int64),
        step=np.zeros(capacity, dtype=np.int64),
        dropped=np.zeros(capacity, dtype=np.int64),
        outcome=np.zeros(capacity, dtype=np.int64),
        links=np.zeros((capacity, width), dtype=np.int64),
    )
    sc_orphan = inputs.orphan
    dcfg = np.zeros(N_DCFG)
    dcfg[D_WARMUP] = float(tables.warmup_steps if on else 0)
    dcfg[D_RECOVERY] = 1.0 if inputs.recovery else 0.0
    dcfg[D_ORPHAN] = float(ORPHAN_LEAD if sc_orphan == "lead" else ORPHAN_HOVER)
    dcfg[D_RANGE] = inputs.cfg[kernel.C_SENSING_RANGE]
    dcfg[D_SELF_LIMIT] = inputs.cfg[kernel.C_SELF_LIMIT]
    dcfg[D_SUSPECT_HOLD] = inputs.cfg[kernel.C_SUSPECT_HOLD]
    dcfg[D_SUSPECT_ACTION] = inputs.cfg[kernel.C_SUSPECT_ACTION]
    dcfg[D_IMU] = inputs.cfg[kernel.C_IMU] if inputs.cfg[kernel.C_IDEAL] <= 0.0 else 0.0
    dcfg[D_GLR] = 1.0 if glr else 0.0
    if plan is not None:
        dcfg[D_PLAN_ON] = 1.0
        dcfg[D_PLAN_ALPHA] = plan.alpha
        dcfg[D_PLAN_GAIN] = plan.gain
        dcfg[D_PLAN_BETA] = plan.beta
        dcfg[D_PLAN_LOOKAHEAD] = plan.lookahead
        dcfg[D_PLAN_WINDOW] = plan.window
        dcfg[D_PLAN_THRESHOLD] = plan.threshold
        dcfg[D_PLAN_CORNER_THRESHOLD] = plan.corner_threshold
        dcfg[D_PLAN_BEFORE] = plan.before
        dcfg[D_PLAN_DECAY] = plan.decay
        dcfg[D_PLAN_PERSIST] = float(plan.persist_steps)
        dcfg[D_PLAN_LEADER_CORNER] = plan.leader_corner_threshold
        dcfg[D_PLAN_ARMED] = float(plan.armed_step)
        dcfg[D_PLAN_MIN_SPEED] = plan.min_speed
    return det, mission, alarms, recoveries, dcfg, on


def detection_events(
    inputs: KernelInputs, alarms: AlarmLog, recoveries: RecoveryLog, dt: float
) -> DetectionEvents:
    """The kernel's alarm and recovery logs as 1-based, timed records."""
    n_alarms = int(alarms.count[0])
    kept = min(n_alarms, alarms.watcher.shape[0])
    alarm_list = [
        Alarm(
            watcher=int(alarms.watcher[i]) + 1,
            watched=int(alarms.watched[i]) + 1,
            time_s=float(alarms.step[i] * dt),
            axis="xy"[int(alarms.axis[i])] if alarms.axis[i] != AXIS_PLAN else "xy",
            rms_m=float(alarms.rms[i]),
            threshold_m=float(alarms.threshold[i]),
            channel="plan" if alarms.axis[i] == AXIS_PLAN else "acceleration",
            size_m_s2=None if not math.isfinite(alarms.size[i]) else float(alarms.size[i]),
        )
        for i in range(kept)
    ]
    n_rec = int(recoveries.count[0])
    kept_rec = min(n_rec, recoveries.vehicle.shape[0])
    recovery_list = [
        Recovery(
            vehicle=int(recoveries.vehicle[i]) + 1,
            time_s=float(recoveries.step[i] * dt),
            dropped=int(recoveries.dropped[i]) + 1,
            outcome=RECOVERY_OUTCOMES[int(recoveries.outcome[i])],
            follows=tuple(int(j) + 1 for j in recoveries.links[i] if j >= 0),
        )
        for i in range(kept_rec)
    ]
    assert inputs.detection is not None
    return DetectionEvents(
        alarms=tuple(alarm_list),
        recoveries=tuple(recovery_list),
        alarms_lost=n_alarms - kept,
        recoveries_lost=n_rec - kept_rec,
        tables=inputs.detection,
    )


UserFault = Callable[[float, float, int, int], float]


def _compiled_user_fault(user_fault: UserFault | None):
    """The user fault as a C callback of ``USER_FAULT_SIGNATURE`` (cached loop, any function)."""
    if user_fault is None:
        return fault_kinds.no_user_fault
    if isinstance(user_fault, numba.core.ccallback.CFunc):
        return user_fault
    func = getattr(user_fault, "py_func", user_fault)  # an @njit function: take its source
    try:
        return numba.cfunc(USER_FAULT_SIGNATURE)(func)
    except Exception as exc:  # Numba raises many types; the message says what to do
        raise ScenarioError(
            "user_fault must be a function f(t, nominal_force, vehicle, motor) -> force that "
            "Numba can compile (plain arithmetic and math calls on floats and ints); "
            f"Numba said: {str(exc).splitlines()[0]}"
        ) from None


def require_user_fault(scenario: Scenario, user_fault: UserFault | None) -> None:
    """Refuse a scenario with a fault of kind ``"user"`` but no function to give it."""
    for i, fault in enumerate(scenario.faults):
        if fault.kind == "user" and user_fault is None:
            raise ScenarioError(
                f"faults[{i}].kind = 'user' needs a Python function: call "
                "simulate(scenario, user_fault=f) with f(t, force, vehicle, motor) -> force; a "
                "scenario file or the command line cannot supply one"
            )


def _check_trace_memory(scenario: Scenario, needed: int) -> None:
    """Refuse, before allocating, traces that would not fit: a clear error, not a MemoryError
    (the scenario's own check estimated them; this one counts them, at the time of the run)."""
    check_memory(
        needed,
        free_memory_bytes(),
        f"the traces of this run ({scenario.n_vehicles} vehicles over {scenario.duration:g} s, "
        f"one sample every {scenario.record_interval:g} s)",
        "raise record_interval or shorten duration",
    )


Progress = Callable[[int, int], None]

CHUNK_WALL_S = 0.05  # s of wall time a call of the compiled loop aims at
FIRST_CHUNK_STEPS = 64  # steps of the first call, before the loop's speed is known


def _next_chunk(steps: int, took: float) -> int:
    """Steps for the next call, from the last call's ``steps`` and wall time ``took`` (s): about
    CHUNK_WALL_S, growing at most fourfold a call (a noisy first timing cannot overshoot)."""
    if took <= 0.0:
        return 4 * steps
    return max(1, min(4 * steps, round(steps * CHUNK_WALL_S / took)))


def fly(
    args: tuple,
    n_steps: int,
    progress: Progress | None = None,
    chunk_steps: int | None = None,
) -> tuple[int, int, int, int]:
    """Fly a run through :func:`kernel.simulate_kernel` in chunks; its (status, vehicle, step,
    n_recorded).

    ``args`` are the kernel's arguments after ``k_start`` and ``k_end``. Each call flies
    ``chunk_steps`` steps (default: as many as take about CHUNK_WALL_S); the kernel carries the
    run's whole state in its arrays, so the chunks change no bit of the result. Between two
    calls Python runs, so SIGINT and SIGTERM act (``interrupts``: :class:`Interrupted` is raised
    here) within one chunk's time, and ``progress(steps_flown, steps_total)`` is called (also
    once with 0 steps as the loop starts; not after the last chunk).
    """
    if chunk_steps is not None and chunk_steps < 1:
        raise ValueError(f"chunk_steps must be >= 1, got {chunk_steps}")
    end = n_steps + 1  # step n_steps records the last sample
    k = 0
    steps = chunk_steps or FIRST_CHUNK_STEPS
    if progress is not None:
        progress(0, end)
    while True:
        k_end = min(k + steps, end)
        tic = time.perf_counter()
        # A signal's handler raises where the interpreter is, and during this call that can be
        # inside Numba's C wrapper as it unboxes the arguments (it runs Python to read the
        # random Generator): an exception there crashed the process (SIGSEGV, about 1 in 10
        # SIGTERMs sent as a chunk began). Held until the call returns, a signal acts within
        # one chunk (CHUNK_WALL_S) all the same.
        with deferred():
            out = kernel.simulate_kernel(k, k_end, *args)
        took = time.perf_counter() - tic
        k = k_end
        if out[0] != kernel.STATUS_COMPLETE or k == end:
            return out
        if progress is not None:
            progress(k, end)
        if chunk_steps is None:
            steps = _next_chunk(steps, took)


def simulate(
    scenario: Scenario,
    seed: int | None = None,
    user_fault: UserFault | None = None,
    progress: Progress | None = None,
    chunk_steps: int | None = None,
) -> SimulationResult:
    """Simulate one run of a scenario.

    Parameters
    ----------
    scenario : Scenario
        A validated scenario (:func:`formation_dfd.load_scenario`).
    seed : int, optional
        Seed of the run's ``numpy.random.Generator``; default ``scenario.seed``. The same
        scenario and seed give bit-identical results.
    user_fault : callable, optional
        ``f(t, nominal_force, vehicle, motor) -> force`` (s, N, 1-based ids, N) for faults of
        kind ``"user"``; compiled with Numba.
    progress : callable, optional
        ``progress(steps_flown, steps_total)``, called as the compiled loop starts and between
        two of its chunks (about every CHUNK_WALL_S s), see :func:`fly`.
    chunk_steps : int, optional
        Steps per call of the compiled loop (default: sized by wall time, see :func:`fly`).
        The result does not depend on it, bit for bit.

    Returns
    -------
    SimulationResult
        Traces, status (``complete`` or ``nan_value`` with the vehicle and time) and summary.
        Times in s, positions in m (NED), angles in rad.

    Raises
    ------
    ScenarioError
        A seed outside 0..2**64-1, a fault of kind ``"user"`` without ``user_fault``, a
        ``user_fault`` Numba cannot compile, or traces that would not fit in memory.

    Notes
    -----
    Each vehicle flies the 6-DOF quadrotor model under the autopilot and the guidance law of
    Eq. (A4) (docs/model.md); with detection on, each watcher runs the observer of Eq. (13) on
    its predecessor and compares the residue's rms with its threshold (Eqs. (24)-(27),
    docs/detection.md).

    Examples
    --------
    >>> import formation_dfd as fd
    >>> scenario = fd.load_scenario("paper").override(n_vehicles=2, duration=2.0, faults=[])
    >>> result = fd.simulate(scenario, seed=1)
    >>> result.status, float(result.time[-1])
    ('complete', 2.0)
    >>> result.traces.state.shape  # (time, vehicle, state): 0.1 s samples
    (21, 2, 12)
    """
    require_user_fault(scenario, user_fault)
    if seed is not None and (isinstance(seed, bool) or not 0 <= seed < 2**64):
        raise ScenarioError(f"seed: {seed!r} is not an integer in 0..2**64-1")
    inputs = prepare(scenario)
    fn = _compiled_user_fault(user_fault) if user_fault is not None else fault_kinds.no_user_fault
    seed = scenario.seed if seed is None else seed
    rng = np.random.default_rng(seed)
    imu_rng = imu_generator(seed)
    n = scenario.n_vehicles
    n_rec = inputs.n_steps // inputs.rec_every + 1
    n_links = inputs.links.shape[1]
    n_slots = n_links if inputs.detection is not None else 0
    _check_trace_memory(scenario, Traces.nbytes_for(n_rec, n, n_links, n_slots))
    traces = Traces.empty(n_rec, n, n_links, n_slots)
    state = inputs.state0.copy()
    links = inputs.links.copy()
    link_gains = inputs.link_gains.copy()
    heading = np.full(n, inputs.heading0)
    if not np.any(inputs.fault_code == CODE_USER):
        fn = fault_kinds.no_user_fault
    det, mission, alarms, recoveries, dcfg, on = detector_state(inputs, links)
    args = (
        inputs.n_steps,
        inputs.rec_every,
        inputs.cfg,
        inputs.periods,
        inputs.gains,
        inputs.params,
        inputs.kappa,
        inputs.relink_step,
        inputs.relink_vehicle,
        inputs.relink_links,
        inputs.relink_gains,
        kernel.Plan(*inputs.path, inputs.ff_table),
        kernel.FaultState(
            inputs.fault_code,
            inputs.fault_time,
            inputs.fault_coef,
            np.zeros((n, 4)),  # the force a locked motor holds
            np.zeros((n, 4), dtype=np.bool_),  # it has been locked
        ),
        fn,
        state,
        heading,
        rng,
        imu_rng,
        kernel.new_onboard(n, n_links, links, link_gains),
        np.zeros(kernel.N_COUNTERS, dtype=np.int64),
        kernel.Recorder(
            traces.state,
            traces.estimate,
            traces.detector_position,
            traces.consistency,
            traces.measured,
            traces.relative,
            traces.forces,
            traces.command,
            traces.target,
            traces.heading,
            traces.links,
            traces.residue,
            traces.rms,
            traces.threshold,
            traces.watched,
            traces.alarmed,
            traces.role,
            traces.plan_residue,
            traces.plan_threshold,
        ),
        det,
        mission,
        alarms,
        recoveries,
        dcfg,
        on,
        inputs.p_onboard,
        inputs.coef_onboard,
    )
    # The clock is the loop's: compilation (or the cache's load) excluded.
    compile_loop(args)
    start = time.perf_counter()
    status, bad_vehicle, bad_step, recorded = fly(args, inputs.n_steps, progress, chunk_steps)
    wall = time.perf_counter() - start
    traces = traces.truncated(recorded)
    times = np.arange(recorded) * inputs.rec_every * scenario.dt
    events = detection_events(inputs, alarms, recoveries, scenario.dt) if on else None
    return SimulationResult(
        scenario=scenario,
        seed=seed,
        time=times,
        traces=traces,
        status="complete" if status == kernel.STATUS_COMPLETE else "nan_value",
        nan_vehicle=None if bad_vehicle < 0 else int(bad_vehicle) + 1,
        nan_time=None if bad_vehicle < 0 else float(bad_step * scenario.dt),
        wall_time_s=wall,
        detection=events,
    )
