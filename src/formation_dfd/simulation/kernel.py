"""The compiled fleet loop: sensors, navigation, guidance, autopilot, faults and RK4, per step.

One call of :func:`simulate_kernel` flies a range of steps of one run, keeping everything the run
carries in the arrays it is given, so the engine flies a run in chunks (and lets a signal act
between them) with the same bits as one call. Per step of ``dt`` and per vehicle, in this order:

1. scheduled re-links take effect (the graph changes mid-run);
2. each sensor due at this step samples the true state with white Gaussian noise (Table 1),
   the others hold their last sample; the navigation filter corrects its estimate;
3. guidance (Eq. A3 for the leader, Eq. A4 for followers) gives pitch/roll commands from the
   *estimates*; the autopilot (Eq. A2) gives the four motor forces, saturated; faults (Eq. 2)
   alter the forces actually produced;
4. the navigation filter predicts the next step with the vehicle's own model driven by its own
   commanded forces (it does not know about a fault);
5. the true state advances by one classical RK4 step of Eq. (A1), forces held over the step
   (sampled-data control at the integration rate, as in Sec. IV: 10 ms).

The controllers' own states (PID integrators, the lag of h_i(s)) are discrete-time at the same
rate: forward-Euler integrators and the exact discretisation of 1/(1 + τ_I s).

Randomness comes only from the ``numpy.random.Generator`` passed in, drawn in a fixed order, so
the same inputs and seed give the same bits.

The scalar parameters reach the loop as one float vector ``cfg`` whose layout is declared once,
below: each line ``C_X = _cfg("x", unit, meaning)`` appends field ``x`` to :data:`CFG` and binds
its index to a plain module-level int, so adding a field is one line (plus its value in
``engine.config_fields``, which fills the vector by name and refuses a field that is missing,
unknown or given twice). The indices stay plain global ints, not an enum or a dict looked up in
the loop, because Numba freezes a global int into the machine code as a constant when it
compiles: ``cfg[C_DT]`` is one load at a fixed offset. They are spelled out, not generated
through ``globals()``, so that readers, ruff and ``import`` see every name.
"""

from __future__ import annotations

import math
from collections import namedtuple
from dataclasses import dataclass

import numpy as np

from formation_dfd.autopilot.pid import mix_motors, saturate
from formation_dfd.compiled import jit, jit_inline, jit_internal, jit_stage, jit_stage_cached
from formation_dfd.faults.kinds import CODE_LOCK, CODE_NONE, CODE_USER, apply_fault
from formation_dfd.guidance.laws import formation_offset, plan_tilt, plan_velocity
from formation_dfd.onboard.detector import (
    ROLE_HOVER,
    ROLE_LEADER,
    detect_all,
    pair_threshold,
)
from formation_dfd.onboard.plan_check import PLAN_LOOKUP_STEPS
from formation_dfd.trajectories.path import lead_in_arc, project_onto_path, reference_point
from formation_dfd.vehicle.dynamics import (
    K_DRAG_X,
    K_DRAG_Y,
    K_DRAG_Z,
    K_INV_MASS,
    K_NET_GRAVITY,
    K_PITCH_ARM,
    K_PITCH_BUOY,
    K_PITCH_DRAG,
    K_ROLL_ARM,
    K_ROLL_BUOY,
    K_ROLL_DRAG,
    K_YAW_ARM,
    K_YAW_DRAG,
    N_COEFFICIENTS,
    P_BUOYANCY,
    P_CX,
    P_CY,
    P_GRAVITY,
    P_MASS,
    P_MOTOR_MAX,
    derivative_coefficients,
    derivative_with_trig,
)


@dataclass(frozen=True)
class CfgField:
    """One entry of the float configuration vector ``cfg``: where it sits, what it holds."""

    index: int
    name: str  # its key in engine.config_fields; its constant is C_ + NAME
    unit: str  # "1" for a flag (1.0 on, 0.0 off)
    doc: str


_declared: list[CfgField] = []


def _cfg(name: str, unit: str, doc: str) -> int:
    """Declare the next field of ``cfg`` (in order); returns its index, a plain int."""
    if any(f.name == name for f in _declared):
        raise ValueError(f"configuration field {name!r} declared twice")
    _declared.append(CfgField(len(_declared), name, unit, doc))
    return len(_declared) - 1


# The layout of ``cfg``, built by simulation.engine.pack_config: one line per field.
C_DT = _cfg("dt", "s", "step of the RK4 integration and of the controllers")
C_TILT_LIMIT = _cfg("tilt_limit", "rad", "S_φγ, saturation of the pitch and roll commands")
C_TILT_P = _cfg("tilt_p", "N/rad", "p_φγ, pitch and roll proportional gain")
C_TILT_I = _cfg("tilt_i", "N/(rad s)", "i_φγ, pitch and roll integral gain")
C_TILT_D = _cfg("tilt_d", "N s/rad", "d_φγ, pitch and roll derivative gain")
C_TILT_ILIM = _cfg("tilt_ilim", "N", "clamp of the pitch and roll integrators")
C_YAW_P = _cfg("yaw_p", "N/rad", "p_θ, yaw proportional gain")
C_YAW_I = _cfg("yaw_i", "N/(rad s)", "i_θ, yaw integral gain")
C_YAW_D = _cfg("yaw_d", "N s/rad", "d_θ, yaw derivative gain")
C_YAW_ILIM = _cfg("yaw_ilim", "N", "clamp of the yaw integrator")
C_ALT_P = _cfg("alt_p", "N/m", "p_z, altitude proportional gain")
C_ALT_I = _cfg("alt_i", "N/(m s)", "i_z, altitude integral gain")
C_ALT_D = _cfg("alt_d", "N s/m", "d_z, altitude derivative gain")
C_ALT_ILIM = _cfg("alt_ilim", "N", "clamp of the altitude integrator")
C_HOVER_TRIM = _cfg("hover_trim", "1", "add the hover thrust (F_g − F_B)/(4 cos γ cos φ) to λ")
C_ALTITUDE = _cfg("altitude", "m", "z_t, the altitude held (z positive down)")
C_YAW_REF = _cfg("yaw_ref", "rad", "yaw reference of the autopilot")
C_KP = _cfg("kp", "rad/m", "k_p of Eqs. (A3), (A4)")
C_KD = _cfg("kd", "rad s/m", "k_d of Eqs. (A3), (A4)")
C_TAU_I = _cfg("tau_i", "s", "τ_I, time constant of the lag of h_i(s)")
C_SPACING = _cfg("spacing", "m", "ρ*_ij, the formation's spacing")
C_ANGLE = _cfg("angle", "rad", "λ*_ij, the formation's angle to the course")
C_FEEDFORWARD = _cfg("feedforward", "1", "the plan feed-forward is on (guidance 'plan')")
C_HEADING_MIN_SPEED = _cfg("heading_min_speed", "m/s", "below this the course ψ_i is held")
C_FF_LOOKAHEAD = _cfg("ff_lookahead", "m", "the plan is read this far ahead along the course")
C_SIGMA_GPS = _cfg("sigma_gps", "m", "GPS noise standard deviation (x and y)")
C_SIGMA_SONAR = _cfg("sigma_sonar", "m", "sonar noise standard deviation (z)")
C_SIGMA_TILT = _cfg("sigma_tilt", "rad", "tilt sensor noise standard deviation (γ and φ)")
C_SIGMA_COMPASS = _cfg("sigma_compass", "rad", "compass noise standard deviation (θ)")
C_SIGMA_RANGE = _cfg("sigma_range", "m", "relative range noise standard deviation")
C_SIGMA_BEARING = _cfg("sigma_bearing", "rad", "relative bearing noise standard deviation")
C_IDEAL = _cfg("ideal", "1", "ideal sensors: the loops see the true state")
C_FF_WINDOW = _cfg("ff_window", "m", "arc over which the plan's velocity is averaged")
C_FF_ACC = _cfg("ff_acc", "1", "the feed-forward includes the plan's acceleration")
C_SENSING_RANGE = _cfg("sensing_range", "m", "relative sensors see this far (inf: unlimited)")
C_GPS_RELEASE = _cfg(
    "gps_release", "1", "exp(−dt/τ_r): per step, what is left of a GPS correction to release"
)
C_RELINK_BLEND = _cfg(
    "relink_blend", "1", "exp(−dt/τ_b): per step, what is left of a re-link's held-back error"
)
C_SELF_GPS = _cfg("self_gps", "1", "own-consistency EWMA factor per GPS sample (0: off)")
C_SELF_SONAR = _cfg("self_sonar", "1", "own-consistency EWMA factor per sonar sample")
C_SELF_TILT = _cfg("self_tilt", "1", "own-consistency EWMA factor per tilt sample")
C_SELF_COMPASS = _cfg("self_compass", "1", "own-consistency EWMA factor per compass sample")
C_SELF_LIMIT = _cfg("self_limit", "1", "a vehicle suspects itself above this mean NIS (0: never)")
C_SUSPECT_HOLD = _cfg("suspect_hold", "1", "steps a suspect keeps its law before flying safe")
C_SUSPECT_ACTION = _cfg("suspect_action", "1", "a suspect's safe action (detector.SUSPECT_*)")
C_IMU = _cfg("imu", "1", "the vehicles carry an IMU (a suspect navigates from it)")
C_IMU_ACC_SIGMA = _cfg("imu_acc_sigma", "m/s²", "accelerometer noise of one step, N_a/√dt")
C_IMU_GYRO_SIGMA = _cfg("imu_gyro_sigma", "rad/s", "gyro noise of one step, N_g/√dt")
C_IMU_ACC_WALK = _cfg("imu_acc_walk", "m/s²", "accelerometer bias's step per bias update")
C_IMU_GYRO_WALK = _cfg("imu_gyro_walk", "rad/s", "gyro bias's step per bias update")
C_IMU_ACC_BIAS = _cfg("imu_acc_bias", "m/s²", "σ of each accelerometer's bias at take-off")
C_IMU_GYRO_BIAS = _cfg("imu_gyro_bias", "rad/s", "σ of each gyro's bias at take-off")
C_IMU_BIAS_EVERY = _cfg("imu_bias_every", "1", "steps between two steps of the biases' walk")
C_IMU_BIAS_RATE = _cfg("imu_bias_rate", "1", "dt/τ_b: the in-flight bias estimate's step weight")
C_SELF_IMU = _cfg("self_imu", "1", "own-consistency EWMA factor per step of the IMU")
C_IMU_NORM_ACC = _cfg("imu_norm_acc", "m/s²", "σ of a healthy step's acceleration mismatch")

CFG: tuple[CfgField, ...] = tuple(_declared)
CFG_FIELDS: tuple[str, ...] = tuple(f.name for f in CFG)
CFG_INDEX: dict[str, int] = {f.name: f.index for f in CFG}

# Sensor order in ``periods`` and ``gains``.
S_GPS = 0
S_SONAR = 1
S_TILT = 2
S_COMPASS = 3
S_RELATIVE = 4

# Held measurements per vehicle, ``rec_meas`` channels.
MEAS_NAMES: tuple[str, ...] = (
    "gps_x",
    "gps_y",
    "sonar_z",
    "tilt_pitch",
    "tilt_roll",
    "compass_yaw",
)


STATUS_COMPLETE = 0
STATUS_NAN = 1

# The loop's state, grouped so that a stage takes a handful of arguments. Numba compiles
# namedtuples of arrays as plain structs; every array is indexed by vehicle first.
Onboard = namedtuple(
    "Onboard",
    (
        "est",  # (n, 12) navigation estimate of the vehicle's own state
        "unreleased",  # (n, 2) m: GPS corrections of est[:, :2] not yet passed to the detectors
        "consistency",  # (n, 5) own-consistency: EWMA of the NIS of gps, sonar, tilt, compass,
        # and of the IMU's measured-against-commanded acceleration
        "bias",  # (n, 6) estimated IMU biases: accelerometers x, y, z; gyros yaw, pitch, roll
        "imu_truth",  # (n, 6) the IMU's true biases, same order
        "inertial",  # (n,) bool: the vehicle navigates from its IMU (it flies the safe action)
        "reckoning",  # (n,) bool: suspect in its hold, it keeps the IMU's estimate alongside
        "ins",  # (n, 12) that estimate, from the step it suspected itself
        "meas",  # (n, 6) held sensor samples (MEAS_NAMES)
        "rel",  # (n, L, 4) relative position and velocity estimate of each sensed vehicle
        "rel_ok",  # (n, L) the link's estimate has had a sample
        "relmeas",  # (n, L, 4) held range, bearing offset, true dx, dy at the sample
        "integ",  # (n, 4) PID integrator contributions (pitch, roll, yaw, altitude), N
        "gfilt",  # (n, 2) lag state w of h_i(s), m
        "gf_ok",  # (n,) the lag is initialised
        "blend",  # (n, 2) m: the part of a re-link's formation error not yet acted on
        "hint",  # (n,) the plan segment last found
        "course",  # (n, 2) ψ_i as (cos ψ_i, sin ψ_i)
        "cmd",  # (n, 2) pitch and roll commands, rad
        "commanded",  # (n, 4) motor forces commanded (what the vehicle believes), N
        "applied",  # (n, 4) motor forces produced (after faults), N
        "ff_hold",  # (n, 2) plan feed-forward held between plan look-ups, rad
        "att_trig",  # (n, 6) sin/cos of the estimated pitch, roll, and those angles
        "xtrig",  # (n, 4) sin/cos of the true pitch and roll (carried by RK4)
        "links",  # (n, L) sensed vehicles, 0-based, −1 padding (rewritable mid-run)
        "link_gains",  # (n, L) k_ij
    ),
)
Plan = namedtuple("Plan", ("vertices", "cumulative", "closed", "speed", "ff_table"))
FaultState = namedtuple("FaultState", ("code", "time", "coef", "locked", "lock_set"))
Recorder = namedtuple(
    "Recorder",
    (
        "state",
        "est",
        "own_detect",  # (n_samples, n, 2) m: the own position the detectors read
        "consistency",  # (n_samples, n, 5) the own-consistency statistics
        "meas",
        "rel",
        "forces",
        "cmd",
        "target",
        "heading",
        "links",
        "residue",  # (n_samples, n, Ld, 2): Ld = L with detection, 0 without
        "rms",  # (n_samples, n, Ld, 2)
        "threshold",  # (n_samples, n, Ld)
        "watched",  # (n_samples, n, Ld): 0-based watched vehicle, −1 for none
        "alarmed",  # (n_samples, n, Ld) bool
        "role",  # (n_samples, n) ROLE_* of detectors.py
        "plan_residue",  # (n_samples, n, Ld) m/s: |r| of the plan channel
        "plan_threshold",  # (n_samples, n, Ld) m/s
    ),
)


@jit_inline
def wrap_angle(a):
    """Angle wrapped to [−π, π), rad (a branch for the usual one-turn case, else a modulo)."""
    if -math.pi <= a < math.pi:
        return a
    if math.pi <= a < 3.0 * math.pi:
        return a - 2.0 * math.pi
    if -3.0 * math.pi <= a < -math.pi:
        return a + 2.0 * math.pi
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@jit_internal
def _correct(est, v, i_val, i_rate, innovation, k0, k1):
    est[v, i_val] += k0 * innovation
    est[v, i_rate] += k1 * innovation


@jit_inline
def _consistency(consistency, v, g, factor, a, b, dof, sigma, k0):
    """Fold one sample's normalised innovation squared into vehicle v's statistic ``g``.

    The steady-state filter of a (value, rate) channel with gain k0 = P/(P + σ²) predicts its
    innovation ν = y − x̂⁻ with variance S = P + σ² = σ²/(1 − k0); NIS = Σ ν²/S per component,
    divided by ``dof`` (1 or 2), has mean 1 while the vehicle's own model of itself holds (a
    fault breaks it: the navigation predicts from the forces commanded, not those produced).
    The statistic is its exponentially weighted mean, ``factor`` = e^{−h/τ_c} per sample.
    """
    if factor > 0.0:
        nis = (a * a + b * b) * (1.0 - k0) / (sigma * sigma * dof)
        consistency[v, g] = factor * consistency[v, g] + (1.0 - factor) * nis


@jit_internal
def _sense_and_correct(
    v, due, state, est, unreleased, consistency, meas, rel, rel_ok, relmeas, links, cfg, gains,
    rng,
):  # fmt: skip
    """Step 2 for vehicle v: sample the sensors that are ``due`` now, correct the estimates.

    With a release time τ_r (``cfg[C_GPS_RELEASE]`` = exp(−dt/τ_r) > 0) the position step a GPS
    correction makes in the navigation estimate is also added to ``unreleased``, which decays by
    that factor every step: the detectors read ``est − unreleased``, an own position through
    which each correction passes as a first-order ramp of time constant τ_r instead of a step
    (see :func:`formation_dfd.onboard.detector.detect_all`).
    """
    release = cfg[C_GPS_RELEASE]
    if release > 0.0:
        unreleased[v, 0] *= release
        unreleased[v, 1] *= release
    if due[S_GPS]:
        meas[v, 0] = state[v, 0] + cfg[C_SIGMA_GPS] * rng.standard_normal()
        meas[v, 1] = state[v, 1] + cfg[C_SIGMA_GPS] * rng.standard_normal()
        ix = meas[v, 0] - est[v, 0]
        iy = meas[v, 1] - est[v, 1]
        _correct(est, v, 0, 6, ix, gains[S_GPS, 0], gains[S_GPS, 1])
        _correct(est, v, 1, 7, iy, gains[S_GPS, 0], gains[S_GPS, 1])
        if release > 0.0:
            unreleased[v, 0] += gains[S_GPS, 0] * ix
            unreleased[v, 1] += gains[S_GPS, 0] * iy
        _consistency(consistency, v, 0, cfg[C_SELF_GPS], ix, iy, 2, cfg[C_SIGMA_GPS],
                     gains[S_GPS, 0])  # fmt: skip
    if due[S_SONAR]:
        meas[v, 2] = state[v, 2] + cfg[C_SIGMA_SONAR] * rng.standard_normal()
        iz = meas[v, 2] - est[v, 2]
        _correct(est, v, 2, 8, iz, gains[S_SONAR, 0], gains[S_SONAR, 1])
        _consistency(consistency, v, 1, cfg[C_SELF_SONAR], iz, 0.0, 1, cfg[C_SIGMA_SONAR],
                     gains[S_SONAR, 0])  # fmt: skip
    if due[S_TILT]:
        meas[v, 3] = state[v, 4] + cfg[C_SIGMA_TILT] * rng.standard_normal()
        meas[v, 4] = state[v, 5] + cfg[C_SIGMA_TILT] * rng.standard_normal()
        ip = meas[v, 3] - est[v, 4]
        ir = meas[v, 4] - est[v, 5]
        _correct(est, v, 4, 10, ip, gains[S_TILT, 0], gains[S_TILT, 1])
        _correct(est, v, 5, 11, ir, gains[S_TILT, 0], gains[S_TILT, 1])
        _consistency(consistency, v, 2, cfg[C_SELF_TILT], ip, ir, 2, cfg[C_SIGMA_TILT],
                     gains[S_TILT, 0])  # fmt: skip
    if due[S_COMPASS]:
        meas[v, 5] = wrap_angle(state[v, 3] + cfg[C_SIGMA_COMPASS] * rng.standard_normal())
        innovation = wrap_angle(meas[v, 5] - est[v, 3])
        _correct(est, v, 3, 9, innovation, gains[S_COMPASS, 0], gains[S_COMPASS, 1])
        est[v, 3] = wrap_angle(est[v, 3])
        _consistency(consistency, v, 3, cfg[C_SELF_COMPASS], innovation, 0.0, 1,
                     cfg[C_SIGMA_COMPASS], gains[S_COMPASS, 0])  # fmt: skip
    if due[S_RELATIVE]:
        k0 = gains[S_RELATIVE, 0]
        k1 = gains[S_RELATIVE, 1]
        for m in range(links.shape[1]):
            j = links[v, m]
            if j < 0:
                continue
            dx = state[j, 0] - state[v, 0]
            dy = state[j, 1] - state[v, 1]
            dist = math.sqrt(dx * dx + dy * dy)
            if dist > cfg[C_SENSING_RANGE]:
                continue  # no return: the link's estimate coasts on its velocity
            rng_m = dist + cfg[C_SIGMA_RANGE] * rng.standard_normal()
            # Body-frame bearing β = atan2(dy, dx) − θ + noise. Held as (range, β − atan2(dy, dx),
            # dx, dy) so that β itself (an atan2) is only formed when recorded.
            offset = cfg[C_SIGMA_BEARING] * rng.standard_normal() - state[v, 3]
            relmeas[v, m, 0] = rng_m
            relmeas[v, m, 1] = offset
            relmeas[v, m, 2] = dx
            relmeas[v, m, 3] = dy
            # Rotated back to the world by the vehicle's own yaw estimate: the measured direction
            # is the true one turned by ε = noise + θ̂ − θ (small; sin/cos by series).
            se, ce = _shifted_trig(0.0, 1.0, 0.0, offset + est[v, 3])
            ux = 1.0  # two vehicles at one point: bearing 0, as atan2(0, 0)
            uy = 0.0
            if dist > 0.0:
                ux = dx / dist
                uy = dy / dist
            mx = rng_m * (ce * ux - se * uy)
            my = rng_m * (se * ux + ce * uy)
            if not rel_ok[v, m]:
                rel[v, m, 0] = mx
                rel[v, m, 1] = my
                rel[v, m, 2] = 0.0
                rel[v, m, 3] = 0.0
                rel_ok[v, m] = True
            else:
                ix = mx - rel[v, m, 0]
                iy = my - rel[v, m, 1]
                rel[v, m, 0] += k0 * ix
                rel[v, m, 1] += k0 * iy
                rel[v, m, 2] += k1 * ix
                rel[v, m, 3] += k1 * iy


@jit_internal
def _correct_reckoning(v, due, meas, ins, gains):
    """A suspect's IMU estimate (``ins``) corrected by the samples just taken, as ``est`` is."""
    if due[S_GPS]:
        _correct(ins, v, 0, 6, meas[v, 0] - ins[v, 0], gains[S_GPS, 0], gains[S_GPS, 1])
        _correct(ins, v, 1, 7, meas[v, 1] - ins[v, 1], gains[S_GPS, 0], gains[S_GPS, 1])
    if due[S_SONAR]:
        _correct(ins, v, 2, 8, meas[v, 2] - ins[v, 2], gains[S_SONAR, 0], gains[S_SONAR, 1])
    if due[S_TILT]:
        _correct(ins, v, 4, 10, meas[v, 3] - ins[v, 4], gains[S_TILT, 0], gains[S_TILT, 1])
        _correct(ins, v, 5, 11, meas[v, 4] - ins[v, 5], gains[S_TILT, 0], gains[S_TILT, 1])
    if due[S_COMPASS]:
        innovation = wrap_angle(meas[v, 5] - ins[v, 3])
        _correct(ins, v, 3, 9, innovation, gains[S_COMPASS, 0], gains[S_COMPASS, 1])
        ins[v, 3] = wrap_angle(ins[v, 3])


@jit_internal
def _ideal_estimates(v, state, est, meas, rel, rel_ok, relmeas, links):
    """Ideal sensors: the vehicle sees its true state and true relative positions."""
    for c in range(12):
        est[v, c] = state[v, c]
    meas[v, 0] = state[v, 0]
    meas[v, 1] = state[v, 1]
    meas[v, 2] = state[v, 2]
    meas[v, 3] = state[v, 4]
    meas[v, 4] = state[v, 5]
    meas[v, 5] = state[v, 3]
    for m in range(links.shape[1]):
        j = links[v, m]
        if j < 0:
            continue
        rel[v, m, 0] = state[j, 0] - state[v, 0]
        rel[v, m, 1] = state[j, 1] - state[v, 1]
        rel[v, m, 2] = state[j, 6] - state[v, 6]
        rel[v, m, 3] = state[j, 7] - state[v, 7]
        rel_ok[v, m] = True
        relmeas[v, m, 0] = math.hypot(rel[v, m, 0], rel[v, m, 1])
        relmeas[v, m, 1] = -state[v, 3]
        relmeas[v, m, 2] = rel[v, m, 0]
        relmeas[v, m, 3] = rel[v, m, 1]


@jit_internal
def _predict(v, est, rel, links, commanded, c, dt, att_trig):
    """Step 4 for vehicle v: propagate the estimates one step with the onboard model of (A1)."""
    acc0, acc1, acc2, acc3, acc4, acc5 = _model_acceleration(v, est, commanded, c, att_trig)
    _propagate_model(v, est, acc0, acc1, acc2, acc3, acc4, acc5, dt)
    _predict_relative(v, rel, links, dt)


@jit_inline
def _propagate_model(v, est, acc0, acc1, acc2, acc3, acc4, acc5, dt):
    """Vehicle v's estimate one step on under the model's accelerations (constant over it)."""
    half = 0.5 * dt * dt
    est[v, 0] += est[v, 6] * dt + acc0 * half
    est[v, 1] += est[v, 7] * dt + acc1 * half
    est[v, 2] += est[v, 8] * dt + acc2 * half
    est[v, 3] = wrap_angle(est[v, 3] + est[v, 9] * dt + acc3 * half)
    est[v, 4] += est[v, 10] * dt + acc4 * half
    est[v, 5] += est[v, 11] * dt + acc5 * half
    est[v, 6] += acc0 * dt
    est[v, 7] += acc1 * dt
    est[v, 8] += acc2 * dt
    est[v, 9] += acc3 * dt
    est[v, 10] += acc4 * dt
    est[v, 11] += acc5 * dt


@jit_inline
def _predict_relative(v, rel, links, dt):
    """The relative positions move with their estimated relative velocities."""
    for m in range(links.shape[1]):
        if links[v, m] >= 0:
            rel[v, m, 0] += rel[v, m, 2] * dt
            rel[v, m, 1] += rel[v, m, 3] * dt


@jit_inline
def _model_acceleration(v, est, commanded, c, att_trig):
    """What vehicle v's onboard model of Eq. (A1) predicts of its accelerations (x, y, z in
    m/s²; yaw, pitch, roll in rad/s²) from the forces it commands and its estimated state."""
    f1 = commanded[v, 0]
    f2 = commanded[v, 1]
    f3 = commanded[v, 2]
    f4 = commanded[v, 3]
    total = f1 + f2 + f3 + f4
    sp = att_trig[v, 0]
    cp = att_trig[v, 1]
    sr = att_trig[v, 2]
    cr = att_trig[v, 3]
    inv_m = c[K_INV_MASS]
    acc0 = total * sp * inv_m - c[K_DRAG_X] * est[v, 6]
    acc1 = total * sr * inv_m - c[K_DRAG_Y] * est[v, 7]
    acc2 = c[K_NET_GRAVITY] - total * cp * cr * inv_m - c[K_DRAG_Z] * est[v, 8]
    acc3 = (f1 - f2 + f3 - f4) * c[K_YAW_ARM] - c[K_YAW_DRAG] * est[v, 9]
    acc4 = (f1 - f3) * c[K_PITCH_ARM] - c[K_PITCH_BUOY] * sp - c[K_PITCH_DRAG] * est[v, 10]
    acc5 = (f4 - f2) * c[K_ROLL_ARM] - c[K_ROLL_BUOY] * sr - c[K_ROLL_DRAG] * est[v, 11]
    return acc0, acc1, acc2, acc3, acc4, acc5


@jit_inline
def _propagate_inertial(e, meas, bias, dt):
    """One step of an estimate ``e`` (12,) from the IMU's measured accelerations and rates
    ``meas`` (6,) less the estimated ``bias`` (6,): positions by v dt + a dt²/2, velocities by
    a dt, angles by the rates, which are the gyros'."""
    half = 0.5 * dt * dt
    for i in range(3):
        a = meas[i] - bias[i]
        e[i] += e[6 + i] * dt + a * half
        e[6 + i] += a * dt
    e[3] = wrap_angle(e[3] + (meas[3] - bias[3]) * dt)
    e[4] += (meas[4] - bias[4]) * dt
    e[5] += (meas[5] - bias[5]) * dt
    for i in range(3, 6):
        e[6 + i] = meas[i] - bias[i]


@jit_internal
def _inertial_step(v, x, before, scratch, ob, coef, c_onboard, cfg, dt, rng, bias_due, check):
    """Step 4 for vehicle v with an IMU (``sensors.imu``; docs/model.md, "IMU"): the IMU
    measures the step just flown; the vehicle holds it against its own model and, once it
    flies the safe action (``ob.inertial[v]``), navigates from it.

    ``before`` holds the true state's velocities (x, y, z), angles (yaw, pitch, roll) and
    sin/cos of pitch and roll at the step's start; ``x`` the state at its end. The
    accelerometers give the mean acceleration over the step (their integrated Δv, as a MEMS
    part's output) as the vehicle sees it: the specific force turned into the world by the
    *estimated* attitude, so that a tilt error δθ adds s δθ (s the specific thrust), plus the
    bias and white noise. The gyros give the mean rates over the step, plus bias and noise.

    A vehicle that trusts itself predicts from its commanded forces (:func:`_predict`, the
    better model while it holds), estimates the IMU's biases as the slow mean (weight
    ``cfg[C_IMU_BIAS_RATE]`` per step) of measured minus predicted, and folds the normalised
    square of what is left into its own-consistency (``consistency[v, 4]``, docs/detection.md
    D11): a fault makes the forces produced differ from those commanded, which this sees within
    a step. One that suspects itself propagates its estimate from the IMU, biases frozen.
    """
    est, bias, truth = ob.est, ob.bias, ob.imu_truth
    att_trig = ob.att_trig
    if bias_due:
        for i in range(3):
            truth[v, i] += cfg[C_IMU_ACC_WALK] * rng.standard_normal()
        for i in range(3, 6):
            truth[v, i] += cfg[C_IMU_GYRO_WALK] * rng.standard_normal()
    applied = ob.applied
    thrust = (applied[v, 0] + applied[v, 1] + applied[v, 2] + applied[v, 3]) * coef[K_INV_MASS]
    sp, cp, sr, cr = before[6], before[7], before[8], before[9]
    acc_sigma = cfg[C_IMU_ACC_SIGMA]
    gyro_sigma = cfg[C_IMU_GYRO_SIGMA]
    meas = scratch[:6]
    meas[0] = (x[6] - before[0]) / dt + thrust * (att_trig[v, 0] - sp)
    meas[1] = (x[7] - before[1]) / dt + thrust * (att_trig[v, 2] - sr)
    meas[2] = (x[8] - before[2]) / dt - thrust * (att_trig[v, 1] * att_trig[v, 3] - cp * cr)
    for i in range(3):
        meas[i] += truth[v, i] + acc_sigma * rng.standard_normal()
    meas[3] = wrap_angle(x[3] - before[3]) / dt
    meas[4] = (x[4] - before[4]) / dt
    meas[5] = (x[5] - before[5]) / dt
    for i in range(3, 6):
        meas[i] += truth[v, i] + gyro_sigma * rng.standard_normal()
    model = scratch[6:]
    model[0], model[1], model[2], model[3], model[4], model[5] = _model_acceleration(
        v, est, ob.commanded, c_onboard, att_trig
    )
    if ob.inertial[v]:
        _propagate_inertial(est[v], meas, bias[v], dt)
        return
    if ob.reckoning[v]:  # suspect, in its hold: the IMU's estimate alongside, biases frozen
        _propagate_inertial(ob.ins[v], meas, bias[v], dt)
        _propagate_model(v, est, model[0], model[1], model[2], model[3], model[4], model[5], dt)
        _predict_relative(v, ob.rel, ob.links, dt)
        return
    # What the model predicts of the step's accelerations against what was measured (any
    # motor fault changes the total force produced, so the three axes see every fault kind);
    # the gyros' biases against the model's rate estimates.
    blend = cfg[C_IMU_BIAS_RATE]
    nacc = cfg[C_IMU_NORM_ACC]
    nis = 0.0
    for i in range(3):
        left = meas[i] - model[i] - bias[v, i]
        nis += (left / nacc) ** 2
        bias[v, i] += blend * left
        mismatch = meas[3 + i] - est[v, 9 + i] - model[3 + i] * (0.5 * dt)
        bias[v, 3 + i] += blend * (mismatch - bias[v, 3 + i])
    if check:
        factor = cfg[C_SELF_IMU]
        ob.consistency[v, 4] = factor * ob.consistency[v, 4] + (1.0 - factor) * nis / 3.0
    # The model's prediction of the step, already computed above (``_predict`` would redo it).
    _propagate_model(v, est, model[0], model[1], model[2], model[3], model[4], model[5], dt)
    _predict_relative(v, ob.rel, ob.links, dt)


@jit_internal
def _guidance(
    v, t, ob, plan, kappa, cfg, p, project_now, cos_angle, sin_angle, lag_coef, role, ref_lag
):
    """Step 3a for vehicle v: pitch and roll commands (rad) of Eq. (A3) or (A4), saturated."""
    est, rel, rel_ok, links, link_gains = ob.est, ob.rel, ob.rel_ok, ob.links, ob.link_gains
    course, gfilt, gf_ok, hint, ff_hold, cmd = (
        ob.course,
        ob.gfilt,
        ob.gf_ok,
        ob.hint,
        ob.ff_hold,
        ob.cmd,
    )
    path_vertices, path_cum, path_closed, path_speed, ff_table = plan
    net_weight = p[P_MASS] * p[P_GRAVITY] - p[P_BUOYANCY]
    ffx = 0.0
    ffy = 0.0
    speed = math.sqrt(est[v, 6] * est[v, 6] + est[v, 7] * est[v, 7])
    if speed > cfg[C_HEADING_MIN_SPEED]:
        # ψ_i is the vehicle's course, held while it is nearly at rest.
        inv_speed = 1.0 / speed
        course[v, 0] = est[v, 6] * inv_speed
        course[v, 1] = est[v, 7] * inv_speed
    if role[v] == ROLE_HOVER:
        # Safe action of a follower left with nobody to follow (onboard/detector.py):
        # brake to rest, altitude held by its own loop.
        ux = -cfg[C_KD] * est[v, 6]
        uy = -cfg[C_KD] * est[v, 7]
    elif role[v] == ROLE_LEADER:
        # Leader, Eq. (A3): u = k_p (p* − p) − k_d ṗ on the reference trajectory.
        # A follower that took the lead (detectors.ORPHAN_LEAD) flies the plan ref_lag[v] behind
        # the leader's reference, at its own slot along the path; the leader's lag is 0.
        t_ref = max(t - ref_lag[v], 0.0)
        rx, ry, rvx, rvy = reference_point(path_vertices, path_cum, path_closed, path_speed, t_ref)
        ux = cfg[C_KP] * (rx - est[v, 0]) - cfg[C_KD] * est[v, 6]
        uy = cfg[C_KP] * (ry - est[v, 1]) - cfg[C_KD] * est[v, 7]
        if cfg[C_FEEDFORWARD] > 0.0:
            ffx, ffy = plan_tilt(rvx, rvy, 0.0, 0.0, p[P_CX], p[P_CY], p[P_MASS], net_weight)
    else:
        # Follower, Eq. (A4), with the offsets p*_ij turned by the course ψ_i.
        ox, oy = formation_offset(cfg[C_SPACING], cos_angle, sin_angle, course[v, 0], course[v, 1])
        ex = 0.0
        ey = 0.0
        seen = 0
        for m in range(links.shape[1]):
            if links[v, m] >= 0 and rel_ok[v, m] and link_gains[v, m] > 0.0:
                ex += link_gains[v, m] * (rel[v, m, 0] - ox)
                ey += link_gains[v, m] * (rel[v, m, 1] - oy)
                seen += 1
        blend = ob.blend
        release = cfg[C_RELINK_BLEND]
        if seen == 0:
            # Just re-linked, no sample of the new link yet: no feedback until one arrives.
            ex = 0.0
            ey = 0.0
        else:
            if not gf_ok[v]:
                if release > 0.0 and t > 0.0:
                    # A re-link (not the start): the new slot's error is held back and let in
                    # as e^{−t/τ_b}, so the vehicle moves to its new slot without a step.
                    blend[v, 0] = ex
                    blend[v, 1] = ey
            ex -= blend[v, 0]
            ey -= blend[v, 1]
            if release > 0.0:
                blend[v, 0] *= release
                blend[v, 1] *= release
            if not gf_ok[v]:
                # Bumpless start (and re-link): the lag starts at the current error.
                gfilt[v, 0] = ex
                gfilt[v, 1] = ey
                gf_ok[v] = True
        # h_i(s) = κ (k_p + k_d s)/(1 + τ_I s) = κ [k_p w + k_d (e − w)/τ_I], τ_I ẇ = e − w.
        ux = 0.0
        uy = 0.0
        if seen > 0:
            kap = kappa[v]
            lead = cfg[C_KD] / cfg[C_TAU_I]
            ux = kap * (cfg[C_KP] * gfilt[v, 0] + lead * (ex - gfilt[v, 0]))
            uy = kap * (cfg[C_KP] * gfilt[v, 1] + lead * (ey - gfilt[v, 1]))
            gfilt[v, 0] = lag_coef * gfilt[v, 0] + (1.0 - lag_coef) * ex
            gfilt[v, 1] = lag_coef * gfilt[v, 1] + (1.0 - lag_coef) * ey
        if cfg[C_FEEDFORWARD] > 0.0:
            if project_now:
                # Where the vehicle will be on the plan, a look-ahead distance along its course,
                # looked up every PLAN_LOOKUP_STEPS steps; the plan's velocity on each segment
                # is tabulated (ff_table), the attitude that flies it is Eq. (A1) inverted.
                pvx = pvy = pax = pay = 0.0
                px = est[v, 0] + cfg[C_FF_LOOKAHEAD] * course[v, 0]
                py = est[v, 1] + cfg[C_FF_LOOKAHEAD] * course[v, 1]
                if hint[v] < 0:
                    # Lead-in (hint −1): the string starts in a line behind the plan's start,
                    # on its first leg's extension, where a closed plan's nearest point would be
                    # its last leg. Until the look-ahead point is on the first leg (by half a
                    # window, or the leg's length), the plan is its first leg extended back.
                    s_in = lead_in_arc(path_vertices, px, py)
                    if s_in >= min(0.5 * cfg[C_FF_WINDOW], path_cum[1]):
                        hint[v] = 0
                    else:
                        pvx, pvy, pax, pay = plan_velocity(
                            ff_table, path_cum, False, 0, s_in, cfg[C_FF_WINDOW]
                        )
                if hint[v] >= 0:
                    seg, _, _, s = project_onto_path(
                        path_vertices, path_cum, path_closed, px, py, hint[v]
                    )
                    hint[v] = seg
                    pvx, pvy, pax, pay = plan_velocity(
                        ff_table, path_cum, path_closed, seg, s, cfg[C_FF_WINDOW]
                    )
                gain = cfg[C_FF_ACC]
                ff_hold[v, 0], ff_hold[v, 1] = plan_tilt(
                    pvx, pvy, gain * pax, gain * pay, p[P_CX], p[P_CY], p[P_MASS], net_weight
                )
            ffx = ff_hold[v, 0]
            ffy = ff_hold[v, 1]
            if not path_closed and path_speed * t >= path_cum[path_cum.shape[0] - 1]:
                # The plan is flown: its leader has stopped at the open end, and so does the
                # string, whatever lies ahead of each follower's look-ahead point.
                ffx = 0.0
                ffy = 0.0
    limit = cfg[C_TILT_LIMIT]
    cmd[v, 0] = saturate(ux + ffx, -limit, limit)
    cmd[v, 1] = saturate(uy + ffy, -limit, limit)


@jit_inline
def _autopilot(v, est, integ, cmd, cfg, p, dt, att_trig, exact, out):
    """Step 3b for vehicle v: the four PID loops and the motor mixing of Eq. (A2).

    Also leaves sin γ̂, cos γ̂, sin φ̂, cos φ̂ of the estimate in ``att_trig[v, :4]`` for the
    navigation filter's prediction (step 4), which needs the same four numbers. They are carried
    from the previous step's angles (``att_trig[v, 4:6]``) by angle addition, and recomputed by
    libm when ``exact`` (every TRIG_RESYNC_STEPS steps).
    """
    if exact:
        sp = math.sin(est[v, 4])
        cp = math.cos(est[v, 4])
        sr = math.sin(est[v, 5])
        cr = math.cos(est[v, 5])
    else:
        sp, cp = _shifted_trig(att_trig[v, 0], att_trig[v, 1], att_trig[v, 4], est[v, 4])
        sr, cr = _shifted_trig(att_trig[v, 2], att_trig[v, 3], att_trig[v, 5], est[v, 5])
    att_trig[v, 0] = sp
    att_trig[v, 1] = cp
    att_trig[v, 2] = sr
    att_trig[v, 3] = cr
    att_trig[v, 4] = est[v, 4]
    att_trig[v, 5] = est[v, 5]
    e_pitch = cmd[v, 0] - est[v, 4]
    e_roll = cmd[v, 1] - est[v, 5]
    e_yaw = wrap_angle(cfg[C_YAW_REF] - est[v, 3])
    e_alt = est[v, 2] - cfg[C_ALTITUDE]
    f = cfg[C_TILT_P] * e_pitch + integ[v, 0] - cfg[C_TILT_D] * est[v, 10]
    h = cfg[C_TILT_P] * e_roll + integ[v, 1] - cfg[C_TILT_D] * est[v, 11]
    g = cfg[C_YAW_P] * e_yaw + integ[v, 2] - cfg[C_YAW_D] * est[v, 9]
    lam = cfg[C_ALT_P] * e_alt + integ[v, 3] + cfg[C_ALT_D] * est[v, 8]
    if cfg[C_HOVER_TRIM] > 0.0:
        tilt = max(cp * cr, 0.5)
        lam += 0.25 * (p[P_MASS] * p[P_GRAVITY] - p[P_BUOYANCY]) / tilt
    # Integrators hold their contribution (N), clamped: a plain anti-windup.
    lim = cfg[C_TILT_ILIM]
    integ[v, 0] = saturate(integ[v, 0] + cfg[C_TILT_I] * e_pitch * dt, -lim, lim)
    integ[v, 1] = saturate(integ[v, 1] + cfg[C_TILT_I] * e_roll * dt, -lim, lim)
    lim = cfg[C_YAW_ILIM]
    integ[v, 2] = saturate(integ[v, 2] + cfg[C_YAW_I] * e_yaw * dt, -lim, lim)
    lim = cfg[C_ALT_ILIM]
    integ[v, 3] = saturate(integ[v, 3] + cfg[C_ALT_I] * e_alt * dt, -lim, lim)
    mix_motors(f, g, h, lam, p[P_MOTOR_MAX], out)


_R6, _R12, _R20, _R30, _R42, _R56, _R72 = (1.0 / k for k in (6, 12, 20, 30, 42, 56, 72))
SMALL_ANGLE = 0.05  # rad: below this, sin/cos of a stage's angle come from the step's start


@jit_inline
def _shifted_trig(s0, c0, a0, a1):
    """sin a1 and cos a1 given s0 = sin a0 and c0 = cos a0.

    For |a1 − a0| ≤ SMALL_ANGLE, by angle addition with the Taylor series of sin δ and cos δ
    to δ⁹ and δ⁸ (remainders below 3e-20, under double precision); otherwise directly.
    Within one RK4 step of 10 ms the attitude moves far less than that, so the step needs two
    sin/cos pairs instead of eight.
    """
    d = a1 - a0
    if abs(d) > SMALL_ANGLE:
        return math.sin(a1), math.cos(a1)
    d2 = d * d
    # Horner form with reciprocal constants: multiplications, not divisions, on the hot path.
    sd = d * (1.0 - d2 * _R6 * (1.0 - d2 * _R20 * (1.0 - d2 * _R42 * (1.0 - d2 * _R72))))
    cd = 1.0 - d2 * 0.5 * (1.0 - d2 * _R12 * (1.0 - d2 * _R30 * (1.0 - d2 * _R56)))
    return s0 * cd + c0 * sd, c0 * cd - s0 * sd


TRIG_RESYNC_STEPS = 100  # every this many steps the carried sin/cos are recomputed by libm


@jit_inline
def _rk4_step(x, forces, coef, dt, trig, exact, k1, k2, k3, k4, tmp):
    """One classical RK4 step of Eq. (A1), forces held; x updated in place.

    ``trig`` carries (sin γ, cos γ, sin φ, cos φ) of ``x`` from step to step: on return it
    holds those of the new state, advanced by :func:`_shifted_trig`, so a step calls no libm
    sine at all; with ``exact`` they are first recomputed from the angles (every
    TRIG_RESYNC_STEPS steps, so rounding cannot wander).
    """
    if exact:
        trig[0] = math.sin(x[4])
        trig[1] = math.cos(x[4])
        trig[2] = math.sin(x[5])
        trig[3] = math.cos(x[5])
    sp0 = trig[0]
    cp0 = trig[1]
    sr0 = trig[2]
    cr0 = trig[3]
    pitch0 = x[4]
    roll0 = x[5]
    derivative_with_trig(x, forces, coef, sp0, cp0, sr0, cr0, k1)
    for c in range(12):
        tmp[c] = x[c] + 0.5 * dt * k1[c]
    sp, cp = _shifted_trig(sp0, cp0, pitch0, tmp[4])
    sr, cr = _shifted_trig(sr0, cr0, roll0, tmp[5])
    derivative_with_trig(tmp, forces, coef, sp, cp, sr, cr, k2)
    for c in range(12):
        tmp[c] = x[c] + 0.5 * dt * k2[c]
    sp, cp = _shifted_trig(sp0, cp0, pitch0, tmp[4])
    sr, cr = _shifted_trig(sr0, cr0, roll0, tmp[5])
    derivative_with_trig(tmp, forces, coef, sp, cp, sr, cr, k3)
    for c in range(12):
        tmp[c] = x[c] + dt * k3[c]
    sp, cp = _shifted_trig(sp0, cp0, pitch0, tmp[4])
    sr, cr = _shifted_trig(sr0, cr0, roll0, tmp[5])
    derivative_with_trig(tmp, forces, coef, sp, cp, sr, cr, k4)
    sixth = dt / 6.0
    for c in range(12):
        x[c] += sixth * (k1[c] + 2.0 * k2[c] + 2.0 * k3[c] + k4[c])
    trig[0], trig[1] = _shifted_trig(sp0, cp0, pitch0, x[4])
    trig[2], trig[3] = _shifted_trig(sr0, cr0, roll0, x[5])


@jit_stage
def _control_all(
    t,
    project_now,
    exact_trig,
    ob,
    plan,
    faults,
    kappa,
    cfg,
    p,
    cos_angle,
    sin_angle,
    lag_coef,
    mix,
    user_fault_fn,
    role,
    ref_lag,
    p_onboard,
):
    """Step 3 for every vehicle: guidance, autopilot, saturation and faults (Eqs. A2–A4, 2).

    Guidance and autopilot use what the vehicle believes of itself, ``p_onboard[v]`` (its mass
    and drag in the feed-forward and the hover trim); the faults saturate at the plant's S_F.
    """
    est, integ, cmd, att_trig = ob.est, ob.integ, ob.cmd, ob.att_trig
    commanded, applied = ob.commanded, ob.applied
    fault_code, fault_time, fault_coef, locked, lock_set = faults
    dt = cfg[C_DT]
    motor_max = p[P_MOTOR_MAX]
    for v in range(est.shape[0]):
        pv = p_onboard[v]
        _guidance(
            v,
            t,
            ob,
            plan,
            kappa,
            cfg,
            pv,
            project_now,
            cos_angle,
            sin_angle,
            lag_coef,
            role,
            ref_lag,
        )
        _autopilot(v, est, integ, cmd, cfg, pv, dt, att_trig, exact_trig, mix)
        for m in range(4):
            nominal = mix[m]
            commanded[v, m] = nominal
            code = fault_code[v, m]
            if code != CODE_NONE and t >= fault_time[v, m]:
                if code == CODE_LOCK and not lock_set[v, m]:
                    locked[v, m] = nominal
                    lock_set[v, m] = True
                if code == CODE_USER:
                    value = user_fault_fn(t, nominal, v + 1, m + 1)
                    applied[v, m] = saturate(value, 0.0, motor_max)
                else:
                    applied[v, m] = apply_fault(
                        code, fault_coef[v, m], locked[v, m], nominal, motor_max
                    )
            else:
                applied[v, m] = nominal


@jit_stage_cached
def _sense_all(ideal, due, state, ob, cfg, gains, rng):
    """Step 2 for every vehicle."""
    est, meas, rel, rel_ok, relmeas, links = (
        ob.est,
        ob.meas,
        ob.rel,
        ob.rel_ok,
        ob.relmeas,
        ob.links,
    )
    for v in range(state.shape[0]):
        if ideal:
            _ideal_estimates(v, state, est, meas, rel, rel_ok, relmeas, links)
        else:
            _sense_and_correct(
                v, due, state, est, ob.unreleased, ob.consistency, meas, rel, rel_ok, relmeas,
                links, cfg, gains, rng,
            )  # fmt: skip
            if ob.reckoning[v]:
                _correct_reckoning(v, due, meas, ob.ins, gains)


@jit_stage
def _advance_all(ideal, state, ob, coef, coef_onboard, dt, exact, work, cfg, rng, k):
    """Steps 4–5 for every vehicle; returns the first vehicle whose state is not finite, or −1.

    Without an IMU the estimates are predicted from the commanded forces before the state
    moves; with one (``cfg[C_IMU]``), from what the IMU measured of the step, after it.
    """
    est, rel, links, commanded, applied = ob.est, ob.rel, ob.links, ob.commanded, ob.applied
    att_trig, xtrig = ob.att_trig, ob.xtrig
    inertial = cfg[C_IMU] > 0.0 and not ideal
    bias_due = inertial and k % int(cfg[C_IMU_BIAS_EVERY]) == 0
    before = work[5]
    for v in range(state.shape[0]):
        x = state[v]
        if inertial:
            if ob.inertial[v]:
                _predict_relative(v, rel, links, dt)
            for c in range(6):
                before[c] = x[6 + c] if c < 3 else x[c]
            if exact:  # as _rk4_step resyncs them: on the first step they are not yet set
                before[6] = math.sin(x[4])
                before[7] = math.cos(x[4])
                before[8] = math.sin(x[5])
                before[9] = math.cos(x[5])
            else:
                for c in range(4):
                    before[6 + c] = xtrig[v, c]
        elif not ideal:
            _predict(v, est, rel, links, commanded, coef_onboard[v], dt, att_trig)
        _rk4_step(
            x, applied[v], coef, dt, xtrig[v], exact, work[0], work[1], work[2], work[3], work[4]
        )
        if inertial:
            _inertial_step(
                v, x, before, work[6], ob, coef, coef_onboard[v], cfg, dt, rng, bias_due, k > 0
            )
        total = 0.0
        for c in range(12):
            total += x[c]
        if not math.isfinite(total):  # a NaN or an infinity anywhere makes the sum non-finite
            return v
    return -1


@jit_stage
def _record(r, t, state, ob, plan, cfg, cos_angle, sin_angle, rec, det, role, ref_lag):
    """Write sample r of the traces."""
    est, meas, relmeas, applied, cmd = ob.est, ob.meas, ob.relmeas, ob.applied, ob.cmd
    course, links, link_gains = ob.course, ob.links, ob.link_gains
    path_vertices, path_cum, path_closed, path_speed, _ = plan
    rec_state, rec_est, rec_meas, rec_rel, rec_forces = (
        rec.state,
        rec.est,
        rec.meas,
        rec.rel,
        rec.forces,
    )
    rec_cmd, rec_target, rec_heading, rec_links = rec.cmd, rec.target, rec.heading, rec.links
    n = state.shape[0]
    n_links = links.shape[1]
    for v in range(n):
        for c in range(12):
            rec_state[r, v, c] = state[v, c]
            rec_est[r, v, c] = est[v, c]
        rec.own_detect[r, v, 0] = est[v, 0] - ob.unreleased[v, 0]
        rec.own_detect[r, v, 1] = est[v, 1] - ob.unreleased[v, 1]
        for g in range(5):
            rec.consistency[r, v, g] = ob.consistency[v, g]
        for c in range(6):
            rec_meas[r, v, c] = meas[v, c]
        rec_rel[r, v, 0] = relmeas[v, 0, 0]
        rec_rel[r, v, 1] = wrap_angle(
            math.atan2(relmeas[v, 0, 3], relmeas[v, 0, 2]) + relmeas[v, 0, 1]
        )
        for c in range(4):
            rec_forces[r, v, c] = applied[v, c]
        rec_cmd[r, v, 0] = cmd[v, 0]
        rec_cmd[r, v, 1] = cmd[v, 1]
        rec_heading[r, v] = math.atan2(course[v, 1], course[v, 0])
        for m in range(n_links):
            # The followed graph: a watched-only slot (gain 0) is sensing, not following.
            rec_links[r, v, m] = links[v, m] if link_gains[v, m] > 0.0 else -1
        rec.role[r, v] = role[v]
        for m in range(rec.rms.shape[2]):
            watched = det.watch[v, m] and links[v, m] >= 0
            rec.watched[r, v, m] = links[v, m] if watched else -1
            rec.threshold[r, v, m] = det.thr[v, m] if watched else math.nan
            rec.alarmed[r, v, m] = det.alarmed[v, m] and watched
            live = watched and det.ok[v, m]
            for a in range(2):
                rec.residue[r, v, m, a] = det.r[v, m, a] if live else math.nan
                rec.rms[r, v, m, a] = det.rms[v, m, a] if live else math.nan
            planned = live and det.pthr[v, m] < math.inf
            rec.plan_residue[r, v, m] = det.pr[v, m] if planned else math.nan
            rec.plan_threshold[r, v, m] = det.pthr[v, m] if planned else math.nan
        # Where the vehicle's law puts it, from the true positions (spacing error).
        if role[v] == ROLE_HOVER:
            rec_target[r, v, 0] = state[v, 0]  # holding where it is: no formation target
            rec_target[r, v, 1] = state[v, 1]
        elif role[v] == ROLE_LEADER:
            t_ref = max(t - ref_lag[v], 0.0)
            rx, ry, _, _ = reference_point(path_vertices, path_cum, path_closed, path_speed, t_ref)
            rec_target[r, v, 0] = rx
            rec_target[r, v, 1] = ry
        else:
            ox, oy = formation_offset(
                cfg[C_SPACING], cos_angle, sin_angle, course[v, 0], course[v, 1]
            )
            tx = 0.0
            ty = 0.0
            for m in range(n_links):
                j = links[v, m]
                if j >= 0 and link_gains[v, m] > 0.0:
                    tx += link_gains[v, m] * (state[j, 0] - ox)
                    ty += link_gains[v, m] * (state[j, 1] - oy)
            rec_target[r, v, 0] = tx
            rec_target[r, v, 1] = ty


def new_onboard(n: int, n_links: int, links: np.ndarray, link_gains: np.ndarray) -> Onboard:
    """Fresh onboard state of a run (arrays the first chunk starts, see :func:`_start_run`).

    ``links`` and ``link_gains`` are the run's own copies: the loop rewrites them.
    """
    return Onboard(
        est=np.zeros((n, 12)),
        unreleased=np.zeros((n, 2)),
        consistency=np.zeros((n, 5)),
        bias=np.zeros((n, 6)),
        imu_truth=np.zeros((n, 6)),
        inertial=np.zeros(n, dtype=np.bool_),
        reckoning=np.zeros(n, dtype=np.bool_),
        ins=np.zeros((n, 12)),
        meas=np.zeros((n, 6)),
        rel=np.zeros((n, n_links, 4)),
        rel_ok=np.zeros((n, n_links), dtype=np.bool_),
        relmeas=np.zeros((n, n_links, 4)),
        integ=np.zeros((n, 4)),
        gfilt=np.zeros((n, 2)),
        gf_ok=np.zeros(n, dtype=np.bool_),
        blend=np.zeros((n, 2)),
        hint=np.full(n, -1, dtype=np.int64),  # every vehicle starts in the plan's lead-in
        course=np.zeros((n, 2)),
        cmd=np.zeros((n, 2)),
        commanded=np.zeros((n, 4)),
        applied=np.zeros((n, 4)),
        ff_hold=np.zeros((n, 2)),
        att_trig=np.zeros((n, 6)),
        xtrig=np.zeros((n, 4)),
        links=links,
        link_gains=link_gains,
    )


# Counters of a run carried from one call of simulate_kernel to the next (``counters``).
N_NEXT_RELINK = 0  # the next scheduled re-link to apply
N_RECORDED = 1  # samples of the traces written
N_STAMP = 2  # the next free DFS stamp of the recovery (detectors.recover)
N_COUNTERS = 3


@jit_internal
def _start_run(state, heading, ob, cfg, rng):
    """Step 0 of a run: the filters start aligned, estimates at the true initial state, links
    seen at t = 0; the course ψ_i, kept as the unit vector (cos ψ_i, sin ψ_i), from ``heading``.
    With an IMU, each vehicle's biases at take-off are drawn (vehicle by vehicle: three
    accelerometers, then three gyros) and their estimates start at 0.
    """
    if cfg[C_IMU] > 0.0 and cfg[C_IDEAL] <= 0.0:
        for v in range(state.shape[0]):
            for i in range(3):
                ob.imu_truth[v, i] = cfg[C_IMU_ACC_BIAS] * rng.standard_normal()
            for i in range(3, 6):
                ob.imu_truth[v, i] = cfg[C_IMU_GYRO_BIAS] * rng.standard_normal()
            ob.inertial[v] = False
            ob.reckoning[v] = False
            for i in range(6):
                ob.bias[v, i] = 0.0
    est, rel, rel_ok, links, course = ob.est, ob.rel, ob.rel_ok, ob.links, ob.course
    for v in range(state.shape[0]):
        course[v, 0] = math.cos(heading[v])
        course[v, 1] = math.sin(heading[v])
        for c in range(12):
            est[v, c] = state[v, c]
        ob.unreleased[v, 0] = 0.0
        ob.unreleased[v, 1] = 0.0
        for g in range(5):
            ob.consistency[v, g] = 0.0
        for m in range(links.shape[1]):
            j = links[v, m]
            if j >= 0:
                rel[v, m, 0] = state[j, 0] - state[v, 0]
                rel[v, m, 1] = state[j, 1] - state[v, 1]
                rel_ok[v, m] = True


@jit
def simulate_kernel(
    k_start,
    k_end,
    n_steps,
    rec_every,
    cfg,
    periods,
    gains,
    p,
    kappa,
    relink_step,
    relink_vehicle,
    relink_links,
    relink_gains,
    plan,
    faults,
    user_fault_fn,
    state,
    heading,
    rng,
    imu_rng,
    ob,
    counters,
    rec,
    det,
    mission,
    alarm_log,
    recovery_log,
    dcfg,
    detection_on,
    p_onboard,
    coef_onboard,
):
    """Fly steps ``k_start`` to ``k_end`` − 1 of a run of ``n_steps`` steps (k_end ≤ n_steps + 1:
    step n_steps records the final sample and does not advance).

    Everything the run carries from step to step is in the arrays given, and updated in place:
    the true ``state``, the onboard state ``ob`` (an :data:`Onboard`, from :func:`new_onboard`;
    its ``links`` and ``link_gains`` are rewritten by re-links), the faults' ``locked`` forces
    (``faults``, a :data:`FaultState`), the ``counters`` (N_* above), the detectors' arrays and
    the random generators ``rng`` (the sensors of Table 1 and the relative one) and
    ``imu_rng`` (the IMU's own stream, so that carrying one leaves the others' noise as it
    was). So a run flown in several calls, each starting where the last
    one ended, gives the same bits as one call from 0 to n_steps + 1; the call with
    ``k_start`` = 0 starts the run (:func:`_start_run`). ``heading`` receives each vehicle's
    course at the end of every call.

    ``rec`` is a :data:`Recorder` of preallocated trace arrays, (n_samples, n, ...) each.
    ``det``, ``mission``, ``alarm_log``, ``recovery_log`` and ``dcfg`` are the detectors'
    (``onboard/detector.py``); with ``detection_on`` false they are not touched, and
    ``mission.role`` alone (leader or follower) is read. ``links`` holds every sensed vehicle;
    a slot with gain 0 is watched, not followed. ``p_onboard`` (n, params) and
    ``coef_onboard`` (n, coefficients) are each vehicle's onboard model of itself (its
    guidance, hover trim and navigation prediction); the plant is ``p``.

    Returns
    -------
    status, vehicle, step, n_recorded : int
        ``status`` is STATUS_COMPLETE (the steps were flown) or STATUS_NAN; for NaN, the
        0-based vehicle and the step at which its state stopped being finite (the run ends
        there); ``n_recorded`` samples have been written so far.
    """
    n = state.shape[0]
    n_links = ob.links.shape[1]
    links, link_gains, rel_ok, gf_ok, course = (
        ob.links,
        ob.link_gains,
        ob.rel_ok,
        ob.gf_ok,
        ob.course,
    )
    dt = cfg[C_DT]
    ideal = cfg[C_IDEAL] > 0.0
    lag_coef = math.exp(-dt / cfg[C_TAU_I])
    coef = np.empty(N_COEFFICIENTS)
    derivative_coefficients(p, coef)
    cos_angle = math.cos(cfg[C_ANGLE])
    sin_angle = math.sin(cfg[C_ANGLE])
    due = np.zeros(5, dtype=np.bool_)
    work = np.empty((7, 12))
    mix = np.empty(4)
    if k_start == 0:
        _start_run(state, heading, ob, cfg, imu_rng)

    next_relink = counters[N_NEXT_RELINK]
    n_rec = counters[N_RECORDED]
    stamp = counters[N_STAMP]
    status = STATUS_COMPLETE
    bad = -1
    bad_step = -1
    for k in range(k_start, k_end):
        t = k * dt
        while next_relink < relink_step.shape[0] and relink_step[next_relink] <= k:
            v = relink_vehicle[next_relink]
            for m in range(n_links):
                if links[v, m] != relink_links[next_relink, m]:
                    rel_ok[v, m] = False
                    det.ok[v, m] = False
                links[v, m] = relink_links[next_relink, m]
                link_gains[v, m] = relink_gains[next_relink, m]
                det.watch[v, m] = detection_on and links[v, m] >= 0
                if links[v, m] >= 0:
                    det.dclass[v, m] = det.design_of[v, det.vclass[links[v, m]]]
                    # The new pair's J_th, not the one the slot held for its old vehicle.
                    det.thr[v, m] = pair_threshold(v, links[v, m], det)
            gf_ok[v] = False
            next_relink += 1

        for i in range(5):
            due[i] = k % periods[i] == 0
        _sense_all(ideal, due, state, ob, cfg, gains, rng)
        if detection_on:
            stamp = detect_all(k, ob, det, mission, state, alarm_log, recovery_log, dcfg, stamp)
        _control_all(
            t,
            k % PLAN_LOOKUP_STEPS == 0,
            k % TRIG_RESYNC_STEPS == 0,
            ob,
            plan,
            faults,
            kappa,
            cfg,
            p,
            cos_angle,
            sin_angle,
            lag_coef,
            mix,
            user_fault_fn,
            mission.role,
            mission.lag,
            p_onboard,
        )
        if k % rec_every == 0:
            _record(
                n_rec,
                t,
                state,
                ob,
                plan,
                cfg,
                cos_angle,
                sin_angle,
                rec,
                det,
                mission.role,
                mission.lag,
            )
            n_rec += 1
        if k == n_steps:
            break
        bad = _advance_all(
            ideal,
            state,
            ob,
            coef,
            coef_onboard,
            dt,
            k % TRIG_RESYNC_STEPS == 0,
            work,
            cfg,
            imu_rng,
            k,
        )
        if bad >= 0:
            status = STATUS_NAN
            bad_step = k + 1
            break
    counters[N_NEXT_RELINK] = next_relink
    counters[N_RECORDED] = n_rec
    counters[N_STAMP] = stamp
    for v in range(n):
        heading[v] = math.atan2(course[v, 1], course[v, 0])
    return status, bad, bad_step, n_rec


# The stages whose machine code may come from Numba's disk cache, written there by a second
# process while this one compiles the others (simulation.compile_loop).
STAGES_CACHED = (detect_all, _sense_all)


def stage_signatures(args: tuple) -> list[tuple[object, tuple]]:
    """The stages :func:`simulate_kernel` calls, each with the argument types it calls it with,
    for its arguments after ``k_start`` and ``k_end``: what ``simulation.compile_loop`` compiles
    ahead of the loop (a share of it in a second process).

    The types mirror the calls in :func:`simulate_kernel` (a local's type is what Numba infers
    for it: ``k`` and the counters int64, ``t``, ``dt`` and the trig float64, ``k % n == 0`` a
    boolean, the work arrays C-contiguous float64 or boolean); a test checks that compiling
    them gives each stage the one overload the loop uses.
    """
    import inspect

    import numba

    names = list(inspect.signature(simulate_kernel.py_func).parameters)[2:]
    if len(names) != len(args):
        raise ValueError(f"simulate_kernel takes {len(names)} arguments after k_end: {len(args)}")
    of = simulate_kernel.typeof_pyval
    t = {name: of(value) for name, value in zip(names, args, strict=True)}
    i64, f64, boolean = numba.int64, numba.float64, numba.boolean
    vector, matrix = numba.float64[::1], numba.float64[:, ::1]
    role, lag = of(args[names.index("mission")].role), of(args[names.index("mission")].lag)
    sense = (boolean, numba.boolean[::1], t["state"], t["ob"], t["cfg"], t["gains"], t["rng"])
    detect = (i64, t["ob"], t["det"], t["mission"], t["state"])
    detect += (t["alarm_log"], t["recovery_log"], t["dcfg"], i64)
    control = (f64, boolean, boolean, t["ob"], t["plan"], t["faults"], t["kappa"], t["cfg"])
    control += (t["p"], f64, f64, f64, vector, t["user_fault_fn"], role, lag, t["p_onboard"])
    record = (i64, f64, t["state"], t["ob"], t["plan"], t["cfg"], f64, f64, t["rec"], t["det"])
    record += (role, lag)
    advance = (boolean, t["state"], t["ob"], vector, t["coef_onboard"], f64, boolean, matrix)
    advance += (t["cfg"], t["imu_rng"], i64)
    return [
        (_sense_all, sense),
        (detect_all, detect),
        (_control_all, control),
        (_record, record),
        (_advance_all, advance),
    ]
