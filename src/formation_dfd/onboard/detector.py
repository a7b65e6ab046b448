"""The onboard detectors of the compiled loop, and the recovery an alarm triggers.

Per follower and per vehicle it watches (Sec. III.B, Eqs. (13)-(15)), per planar axis, the
watcher runs the LTI chain of :func:`formation_dfd.onboard.observer.chain_matrices` on its
*estimate* of the watched vehicle's position, ``(est[v] − unreleased[v]) + rel[v, m]`` (its
own navigation estimate plus its filtered relative measurement, never the true state). The
own part is the navigation estimate with each GPS correction released over τ_r
(``detection.gps_release``, 5 s by default; ``unreleased`` is what is left of the corrections,
:func:`formation_dfd.simulation.kernel._sense_and_correct`): a correction step of the own
estimate (k0 × innovation, about 4 cm at 1 Hz) would otherwise pass into r with gain 1 at high
frequency, where nothing the watched vehicle does can be told from it. With τ_r = 0 the
detectors read the navigation estimate itself, as in the paper (``paper-original``):

* the low-passed derivative of Eq. (15) (τ_d),
* the filtered inversion of the nominal model, Eq. (14) (τ_f, type-1 or type-2 filter),
* the observer of Eq. (13) with the design's (A_F, B_F, C_F), and the residue
  r = y − C_F q̂,

discretised exactly for the loop's step with the input held over it (zero-order hold: the
estimate the watcher reads is constant between two of its steps), so
``s ← Φ s + Γ y`` and ``r = C s + D y`` (:mod:`formation_dfd.onboard.chain` computes Φ, Γ, C,
D; :mod:`formation_dfd.simulation.detector_tables` gathers them per design class). The rms of r
over the last τ seconds (Sec. III.C) is a running sum of r² over a ring of τ/dt samples, O(1)
per step; the sum is recomputed from the ring each time the ring wraps so
that rounding cannot accumulate. An alarm is raised the first time either axis's rms reaches
the slot's threshold J_th, once the detector has run for its warm-up.

On an alarm about a vehicle it follows, the follower re-links (Sec. IV, Fig. 5) past it to
the faulty vehicle's own predecessors in the mission graph (known to every vehicle before the
mission), skipping those it already suspects (their predecessors are tried instead), those out
of sensing range and any whose link would close a cycle (checked here, in the loop). With no
candidate left it flies the documented safe action (``orphan``): hover (hold altitude, brake
to rest) or take the lead (fly the mission plan as a leader).
"""

from __future__ import annotations

import math
from collections import namedtuple

from formation_dfd.compiled import jit_inline, jit_internal, jit_stage, jit_stage_cached
from formation_dfd.onboard.evaluation import glr_push
from formation_dfd.onboard.plan_check import (
    PLAN_LOOKUP_STEPS,
    corner_threshold,
    plan_lookup,
    plan_start,
    plan_step,
)

ROLE_LEADER = 0
ROLE_FOLLOWER = 1
ROLE_HOVER = 2

ORPHAN_HOVER = 0
ORPHAN_LEAD = 1
# A suspect's safe action (detection.suspect_action): fly its slot of the plan, stop where it
# is, or nothing (it only marks itself).
SUSPECT_LEAD = 0
SUSPECT_HOVER = 1
SUSPECT_NONE = 2

# Outcomes of a recovery (RecoveryLog.outcome).
RECOVERED = 0  # the follower follows the new predecessors
ORPHAN_NONE_LEFT = 1  # every candidate was suspected or the faulty vehicle has none
ORPHAN_OUT_OF_RANGE = 2  # candidates remained, all out of sensing range
ORPHAN_CYCLE = 3  # candidates in range would have closed a cycle
SLOTS_FULL = 4  # a candidate found no free slot (max_links too small); others kept
SELF_SUSPECT = 5  # the vehicle's own-consistency check failed: it suspects itself

Detector = namedtuple(
    "Detector",
    (
        "watch",  # (n, L) bool: the slot's vehicle is watched
        "dclass",  # (n, L) int: design row of the slot (of phi, ...)
        "thr",  # (n, L) m: J_th of the slot
        "ok",  # (n, L) bool: the detector has started
        "ready",  # (n, L) int: first step at which it may raise an alarm
        "alarmed",  # (n, L) bool: raised its alarm (latched)
        "s",  # (n, L, 2, S) chain states per axis
        "ring",  # (n, L, 2, N) r² of the last N steps
        "rsum",  # (n, L, 2) running sum of the ring
        "r",  # (n, L, 2) m, residue at this step
        "rms",  # (n, L, 2) m, windowed rms
        "phi",  # (D, S, S) exact discrete state matrix per design class
        "gam",  # (D, S) input column
        "cout",  # (D, S) output row
        "dout",  # (D,) feed-through (1: the residue carries y)
        "m0",  # (D, S) steady state per metre of a held position
        "m1",  # (D, S) its correction per m/s of a ramp
        "thr_class",  # (n, D) m: a watcher's J_th for a pair not listed below
        "pair_ptr",  # (n + 1,) CSR over watchers of the listed pairs
        "pair_j",  # (n_pairs,) 0-based watched vehicle
        "pair_thr",  # (n_pairs,) m
        "vclass",  # (n,) design class of each vehicle when watched
        "design_of",  # (n, 2) the design row watcher v runs on a watched vehicle of class c
        "suspects",  # (n, K) 0-based vehicles each vehicle has raised an alarm about, −1 pad
        "self_suspect",  # (n,) bool: the vehicle's own-consistency check has failed
        "suspect_step",  # (n,) int: the step it suspected itself, until it flies safe (−1)
        "work",  # (S,) scratch for the state update
        # The plan channel (onboard.plan_check), per slot:
        "pw",  # (n, L, 2) m: low-pass of y
        "pn1",  # (n, L, 2) m/s: the plan's velocity through the lag τ_n
        "pn2",  # (n, L, 2) m/s: that through L(z), the nominal
        "pd",  # (n, L, 2) m/s: the measured velocity
        "pplan",  # (n, L, 2) m/s: the plan's velocity at the last look-up
        "pcourse",  # (n, L, 2): the watched vehicle's course (unit vector)
        "phint",  # (n, L) int: the plan segment last found
        "pr",  # (n, L) m/s: |r| of the plan channel
        "pthr",  # (n, L) m/s: the threshold it is held against now
        "pcount",  # (n, L) int: consecutive steps |r| has been at or above it
        "plan_vertices",  # (m, 2) m: the mission plan (Plan.vertices)
        "plan_cum",  # (n_segments + 1,) m
        "plan_table",  # (n_segments, 2) m/s: the plan's velocity per segment
        "plan_closed",  # (1,) int: 1 for a closed plan
        "corner_arc",  # (n_corners,) m: arcs of the plan's corners (plan_check.corner_arcs)
        # The GLR test of a step in acceleration (onboard.evaluation), with D_GLR:
        "gsums",  # (n, L, M + 1, 2) m²/(m/s²): S per onset lag and axis
        "gseen",  # (n, L) int: samples since the slot's test started
        "gsize",  # (n, L, 2) m/s²: the step's estimate at the best onset
        "gsig",  # (D, M + 1) m per m/s²: the residue's response to a unit step, per design row
        "genergy",  # (D, M + 1): its cumulative energy
    ),
)

# The detectors' float configuration ``dcfg`` (simulation.engine.detector_state), by index.
D_WARMUP = 0  # steps before a started slot may alarm
D_RECOVERY = 1  # 1: an alarm about a followed vehicle re-links
D_ORPHAN = 2  # ORPHAN_*
D_RANGE = 3  # m, the relative sensors' range
D_SELF_LIMIT = 4  # own-consistency limit (0: off)
D_PLAN_ON = 5  # 1: the plan channel runs
D_PLAN_ALPHA = 6  # 1 − exp(−dt/τ_v)
D_PLAN_GAIN = 7  # (1 − exp(−dt/τ_v))/dt, 1/s
D_PLAN_BETA = 8  # 1 − exp(−dt/τ_n)
D_PLAN_LOOKAHEAD = 9  # m
D_PLAN_WINDOW = 10  # m
D_PLAN_THRESHOLD = 11  # m/s, J_v on the straight legs
D_PLAN_CORNER_THRESHOLD = 12  # m/s, J_c near a corner
D_PLAN_BEFORE = 13  # m ahead of a corner from which J_c holds
D_PLAN_ARMED = 14  # first step of the mission at which the plan channel may alarm
D_PLAN_MIN_SPEED = 15  # m/s: below it the watched vehicle's course is held
D_PLAN_DECAY = 16  # m: past a corner, J_c − J_v decays as exp(−arc/decay)
D_PLAN_PERSIST = 17  # steps |r| must stay at or above its threshold before an alarm
D_PLAN_LEADER_CORNER = 18  # m/s, J_c of the leader's watchers (class 0: it flies the plan)
D_SUSPECT_HOLD = 19  # steps a suspect keeps flying its law before it flies the safe action
D_SUSPECT_ACTION = 20  # SUSPECT_*: a suspect's safe action
D_IMU = 21  # 1: the vehicles carry an IMU (a suspect navigates from it once it flies safe)
D_GLR = 22  # 1: the evaluation is the GLR's G (m) instead of the rms window's rms
N_DCFG = 23

# AlarmLog.axis of an alarm of the plan channel (0 and 1: the x and y rms of Eq. (15)'s residue).
AXIS_PLAN = 2
AlarmLog = namedtuple(
    "AlarmLog", ("count", "watcher", "watched", "step", "axis", "rms", "threshold", "size")
)
RecoveryLog = namedtuple("RecoveryLog", ("count", "vehicle", "step", "dropped", "outcome", "links"))
Mission = namedtuple(
    "Mission",
    (
        "ptr",  # (n + 1,) CSR of the mission graph's predecessors (followed links at t = 0)
        "idx",  # (n_edges,) 0-based
        "role",  # (n,) ROLE_* of each vehicle, rewritten by a recovery
        "lag",  # (n,) s: a vehicle flying the plan as leader follows its reference this late
        "visit",  # (n,) int work array: DFS stamps
        "stack",  # (n,) int work array
        "cand",  # (n,) int work array: accepted candidates
        "pending",  # (L,) int work array: followed vehicles alarmed about this step
    ),
)


@jit_inline
def chain_start(m0, m1, s, y, vel):
    """Start one axis of a chain on the ramp through position ``y`` (m) and velocity ``vel``
    (m/s): ``s = M0 y + M1 v`` (:func:`formation_dfd.onboard.chain.ramp_start`)."""
    for i in range(s.shape[0]):
        s[i] = m0[i] * y + m1[i] * vel


@jit_inline
def chain_step(phi, gam, cout, dout, s, y, work):
    """One step of one axis of the discrete chain: ``r = C s + D y``, then ``s ← Φ s + Γ y``.

    Returns the residue r (m) of Eq. (13); ``s`` is updated in place (``work``: scratch of its
    length). Plain arrays in and out: the loop calls it per slot and axis, and so may any
    Python code (:class:`formation_dfd.onboard.pair.PairDetector`).
    """
    n_state = s.shape[0]
    r = dout * y
    for i in range(n_state):
        r += cout[i] * s[i]
    for i in range(n_state):
        acc = gam[i] * y
        for q in range(n_state):
            acc += phi[i, q] * s[q]
        work[i] = acc
    for i in range(n_state):
        s[i] = work[i]
    return r


@jit_inline
def window_push(ring, rsum, a, pos, r):
    """Put r² into the rms window at ring position ``pos``; returns the window's rms (m).

    Sec. III.C: rms = sqrt(Σ r² / N) over the last N samples, a running sum ``rsum[a]``
    (O(1) per sample) that is summed afresh from the ring each time the ring wraps
    (``pos == N − 1``), so that rounding cannot accumulate.
    """
    r2 = r * r
    rsum[a] += r2 - ring[pos]
    ring[pos] = r2
    n_window = ring.shape[0]
    if pos == n_window - 1:
        total = 0.0
        for i in range(n_window):
            total += ring[i]
        rsum[a] = total
    ms = rsum[a] / n_window
    return math.sqrt(ms) if ms > 0.0 else 0.0


@jit_inline
def crossing(rms_x, rms_y, thr):
    """The axis whose rms has reached J_th (0 for x, 1 for y, the larger if both), or −1."""
    if rms_x >= thr or rms_y >= thr:
        return 0 if rms_x >= rms_y else 1
    return -1


@jit_internal
def _start_detector(v, m, k, est, unreleased, rel, det, warmup_steps, plan_gain):
    """Start slot m of vehicle v in the steady state of a ramp through its current estimate
    (its chain and, with ``plan_gain`` > 0, its plan channel)."""
    c = det.dclass[v, m]
    for a in range(2):
        y = (est[v, a] - unreleased[v, a]) + rel[v, m, a]
        vel = est[v, 6 + a] + rel[v, m, 2 + a]
        chain_start(det.m0[c], det.m1[c], det.s[v, m, a], y, vel)
        if plan_gain > 0.0:
            plan_start(det.pw[v, m], det.pn1[v, m], det.pn2[v, m], a, y, vel, plan_gain)
            det.pd[v, m, a] = vel
            det.pplan[v, m, a] = vel
        for i in range(det.ring.shape[3]):
            det.ring[v, m, a, i] = 0.0
        det.rsum[v, m, a] = 0.0
        det.r[v, m, a] = 0.0
        det.rms[v, m, a] = 0.0
    det.pr[v, m] = 0.0
    det.pcount[v, m] = 0
    det.gseen[v, m] = 0  # the GLR tests no onset before the start
    det.ready[v, m] = k + warmup_steps
    det.alarmed[v, m] = False
    det.ok[v, m] = True


@jit_internal
def _step_axis(v, m, a, y, pos, det):
    """One step of the chain on axis a: residue, window, state update; returns the rms."""
    c = det.dclass[v, m]
    r = chain_step(det.phi[c], det.gam[c], det.cout[c], det.dout[c], det.s[v, m, a], y, det.work)
    det.r[v, m, a] = r
    rms = window_push(det.ring[v, m, a], det.rsum[v, m], a, pos, r)
    det.rms[v, m, a] = rms
    return rms


@jit_inline
def pair_threshold(v, j, det):
    """J_th of watcher v for watched j: the listed pair's, else the watcher's class value."""
    for q in range(det.pair_ptr[v], det.pair_ptr[v + 1]):
        if det.pair_j[q] == j:
            return det.pair_thr[q]
    return det.thr_class[v, det.vclass[j]]


@jit_internal
def _glr_step(v, m, det):
    """The GLR of slot m of vehicle v on this step's residue (``det.r``): G (m), written into
    both axes of ``det.rms`` (the evaluation the alarm, the traces and the calibration read)."""
    det.gseen[v, m] += 1
    c = det.dclass[v, m]
    g = glr_push(
        det.gsums[v, m],
        det.gsig[c],
        det.genergy[c],
        det.r[v, m, 0],
        det.r[v, m, 1],
        det.gsize[v, m],
        det.gseen[v, m],
    )
    det.rms[v, m, 0] = g
    det.rms[v, m, 1] = g
    return g


@jit_internal
def _log_alarm(log, v, j, k, axis, rms, thr, size):
    i = log.count[0]
    if i < log.watcher.shape[0]:
        log.watcher[i] = v
        log.watched[i] = j
        log.step[i] = k
        log.axis[i] = axis
        log.rms[i] = rms
        log.threshold[i] = thr
        log.size[i] = size
    log.count[0] = i + 1  # counts past the capacity: the engine reports the overflow


@jit_internal
def _log_recovery(rlog, v, k, dropped, outcome, links, link_gains):
    """Append vehicle v's recovery (or its suspicion of itself) at step k, with the links it
    follows after it."""
    i = rlog.count[0]
    if i < rlog.vehicle.shape[0]:
        rlog.vehicle[i] = v
        rlog.step[i] = k
        rlog.dropped[i] = dropped
        rlog.outcome[i] = outcome
        for m in range(links.shape[1]):
            rlog.links[i, m] = links[v, m] if link_gains[v, m] > 0.0 else -1
    rlog.count[0] = i + 1  # counts past the capacity: the engine reports the overflow


@jit_internal
def _is_suspect(v, j, det):
    for q in range(det.suspects.shape[1]):
        if det.suspects[v, q] == j:
            return True
    return False


@jit_internal
def _add_suspect(v, j, det):
    for q in range(det.suspects.shape[1]):
        if det.suspects[v, q] == j:
            return
        if det.suspects[v, q] < 0:
            det.suspects[v, q] = j
            return


@jit_internal
def _depends_on(c, v, links, link_gains, mission, stamp):
    """Whether vehicle c follows v through a chain of followed links (a link v <- c would close
    a cycle). Depth-first over the current graph, marking visits with ``stamp``."""
    visit, stack = mission.visit, mission.stack
    top = 0
    stack[0] = c
    visit[c] = stamp
    top = 1
    while top > 0:
        top -= 1
        u = stack[top]
        if u == v:
            return True
        for m in range(links.shape[1]):
            w = links[u, m]
            if w >= 0 and link_gains[u, m] > 0.0 and visit[w] != stamp:
                visit[w] = stamp
                stack[top] = w
                top += 1
    return False


@jit_stage
def recover(v, j, k, ob, det, mission, state, cfg_range, orphan, rlog, stamp):
    """Vehicle v stops following j (an alarm about it) and follows j's mission predecessors.

    Returns the next free DFS stamp. See the module docstring for the rule; the outcome and the
    new links are appended to ``rlog``.
    """
    links, link_gains, rel_ok, gf_ok = ob.links, ob.link_gains, ob.rel_ok, ob.gf_ok
    n_links = links.shape[1]
    visit, stack, cand = mission.visit, mission.stack, mission.cand
    _add_suspect(v, j, det)
    # Breadth-first over the mission graph from j's predecessors; a suspected vehicle is
    # replaced by its own predecessors. ``stack`` holds the queue, ``visit`` marks queued ones.
    stamp += 1
    head = 0
    tail = 0
    for q in range(mission.ptr[j], mission.ptr[j + 1]):
        c = mission.idx[q]
        if visit[c] != stamp:
            visit[c] = stamp
            stack[tail] = c
            tail += 1
    n_cand = 0
    n_range = 0
    n_cycle = 0
    queued_stamp = stamp
    while head < tail:
        c = stack[head]
        head += 1
        if c == v:
            continue
        if _is_suspect(v, c, det):
            for q in range(mission.ptr[c], mission.ptr[c + 1]):
                u = mission.idx[q]
                if visit[u] != queued_stamp:
                    visit[u] = queued_stamp
                    stack[tail] = u
                    tail += 1
            continue
        dx = state[c, 0] - state[v, 0]
        dy = state[c, 1] - state[v, 1]
        if math.sqrt(dx * dx + dy * dy) > cfg_range:
            n_range += 1
            continue
        cand[n_cand] = c
        n_cand += 1
    # The queue is spent; the DFS of the cycle check needs its own stamps and the stack.
    stamp += 1
    for m in range(n_links):
        if links[v, m] == j:
            links[v, m] = -1
            link_gains[v, m] = 0.0
            det.watch[v, m] = False
            det.ok[v, m] = False
            rel_ok[v, m] = False
    outcome = RECOVERED
    full = False
    for q in range(n_cand):
        c = cand[q]
        stamp += 1
        if _depends_on(c, v, links, link_gains, mission, stamp):
            n_cycle += 1
            continue
        slot = -1
        for m in range(n_links):
            if links[v, m] == c:
                slot = m
                break
        if slot < 0:
            for m in range(n_links):
                if links[v, m] < 0:
                    slot = m
                    break
            if slot < 0:
                full = True
                continue
            links[v, slot] = c
            rel_ok[v, slot] = False
            det.ok[v, slot] = False
        link_gains[v, slot] = 1.0  # normalised below
        if not det.watch[v, slot]:
            det.watch[v, slot] = True
            det.ok[v, slot] = False
        det.dclass[v, slot] = det.design_of[v, det.vclass[c]]
        det.thr[v, slot] = pair_threshold(v, c, det)
    n_followed = 0
    for m in range(n_links):
        if links[v, m] >= 0 and link_gains[v, m] > 0.0:
            n_followed += 1
    if n_followed == 0:
        if n_cycle > 0:
            outcome = ORPHAN_CYCLE
        elif n_range > 0:
            outcome = ORPHAN_OUT_OF_RANGE
        else:
            outcome = ORPHAN_NONE_LEFT
        mission.role[v] = ROLE_LEADER if orphan == ORPHAN_LEAD else ROLE_HOVER
    else:
        for m in range(n_links):
            if links[v, m] >= 0 and link_gains[v, m] > 0.0:
                link_gains[v, m] = 1.0 / n_followed
        if full:
            outcome = SLOTS_FULL
    gf_ok[v] = False  # bumpless restart of the guidance lag, as a scheduled re-link
    _log_recovery(rlog, v, k, j, outcome, links, link_gains)
    return stamp


@jit_internal
def _check_self(v, k, ob, det, mission, rlog, limit, hold, action, imu):
    """Vehicle v's own-consistency check (issue 16, item 5): a vehicle whose sensors disagree
    with its own model of itself (the largest of its NIS statistics above ``limit``, see
    :func:`formation_dfd.simulation.kernel._consistency`, and of its IMU's) suspects itself,
    once: its alarms about others trigger no re-link from then on (they are kept as the alarms
    of a suspect), and ``detection.suspect_hold`` later it stops following and flies the safe
    action (:func:`_fly_safe`; none with ``suspect_action = "none"``), whether or not alarms
    re-link (``recovery``). The event is logged as a recovery with outcome SELF_SUSPECT
    (dropped: itself). With an IMU it keeps, from now, the IMU's estimate alongside."""
    worst = 0.0
    for g in range(ob.consistency.shape[1]):
        worst = max(worst, ob.consistency[v, g])
    if worst <= limit:
        return
    det.self_suspect[v] = True
    if imu:  # the IMU's own estimate from now, alongside the one it flies by in its hold
        for c in range(12):
            ob.ins[v, c] = ob.est[v, c]
        ob.reckoning[v] = True
    if action != SUSPECT_NONE:
        det.suspect_step[v] = k
        _fly_safe(v, k, ob, det, mission, hold, action)  # at once when hold is 0
    _log_recovery(rlog, v, k, v, SELF_SUSPECT, ob.links, ob.link_gains)


@jit_internal
def _fly_safe(v, k, ob, det, mission, hold, action):
    """A suspect vehicle ``hold`` steps after it suspected itself: it stops following and
    flies the safe action (hover where it is, or fly its slot of the plan as a leader). The
    hold lets its watchers see the fault's own motion first: a safe action flown at once
    changes the motion they judge it by (docs/detection.md, D11)."""
    start = det.suspect_step[v]
    if start < 0 or k < start + hold:
        return
    for m in range(ob.links.shape[1]):
        ob.link_gains[v, m] = 0.0
    mission.role[v] = ROLE_HOVER if action == SUSPECT_HOVER else ROLE_LEADER
    ob.gf_ok[v] = False
    if ob.reckoning[v]:  # from now on it navigates from its IMU: the estimate kept since
        for c in range(12):
            ob.est[v, c] = ob.ins[v, c]
        ob.reckoning[v] = False
        ob.inertial[v] = True
    det.suspect_step[v] = -1


@jit_internal
def _plan_channel(v, m, j, k, yx, yy, det, dcfg):
    """Step slot m of watcher v's plan channel (onboard.plan_check) on the watched vehicle's
    estimated position (yx, yy), m (j: the watched vehicle, 0-based, whose class, leader or
    follower, sets J_c); returns |r| (m/s) and counts the consecutive steps it has
    been at or above its threshold (``det.pcount``). At each look-up of the plan it also sets
    that threshold (``det.pthr``, :func:`corner_threshold`)."""
    closed = det.plan_closed[0] > 0
    if k % PLAN_LOOKUP_STEPS == 0:
        here, seg = plan_lookup(
            det.plan_vertices,
            det.plan_cum,
            closed,
            det.plan_table,
            yx,
            yy,
            det.pd[v, m],
            det.pcourse[v, m],
            det.phint[v, m],
            det.pplan[v, m],
            dcfg[D_PLAN_LOOKAHEAD],
            dcfg[D_PLAN_WINDOW],
            dcfg[D_PLAN_MIN_SPEED],
        )
        det.phint[v, m] = seg
        det.pthr[v, m] = corner_threshold(
            det.corner_arc,
            det.plan_cum[det.plan_cum.shape[0] - 1],
            closed,
            here,
            dcfg[D_PLAN_THRESHOLD],
            dcfg[D_PLAN_LEADER_CORNER if det.vclass[j] == 0 else D_PLAN_CORNER_THRESHOLD],
            dcfg[D_PLAN_BEFORE],
            dcfg[D_PLAN_DECAY],
        )
    alpha, gain, beta = dcfg[D_PLAN_ALPHA], dcfg[D_PLAN_GAIN], dcfg[D_PLAN_BETA]
    w, n1, n2, d, plan = det.pw[v, m], det.pn1[v, m], det.pn2[v, m], det.pd[v, m], det.pplan[v, m]
    rx = plan_step(w, n1, n2, d, plan, 0, yx, alpha, gain, beta)
    ry = plan_step(w, n1, n2, d, plan, 1, yy, alpha, gain, beta)
    size = math.hypot(rx, ry)
    det.pr[v, m] = size
    det.pcount[v, m] = det.pcount[v, m] + 1 if size >= det.pthr[v, m] else 0
    return size


@jit_stage_cached
def detect_all(k, ob, det, mission, state, log, rlog, dcfg, stamp):
    """Every watcher's detectors for step k; alarms, and the recoveries they trigger.

    ``dcfg``: the floats indexed by the ``D_*`` constants (warm-up, recovery, orphan rule,
    sensing range, own-consistency limit, the plan channel's settings). Returns the next free
    DFS stamp.
    """
    est, rel, rel_ok, links, link_gains = ob.est, ob.rel, ob.rel_ok, ob.links, ob.link_gains
    unreleased = ob.unreleased
    n_window = det.ring.shape[3]
    pos = k % n_window
    warmup_steps = int(dcfg[D_WARMUP])
    recovery = dcfg[D_RECOVERY] > 0.0
    orphan = int(dcfg[D_ORPHAN])
    pending = mission.pending
    self_limit = dcfg[D_SELF_LIMIT]
    plan_on = dcfg[D_PLAN_ON] > 0.0
    plan_gain = dcfg[D_PLAN_GAIN] if plan_on else 0.0
    hold = int(dcfg[D_SUSPECT_HOLD])
    action = int(dcfg[D_SUSPECT_ACTION])
    imu = dcfg[D_IMU] > 0.0
    glr = dcfg[D_GLR] > 0.0
    for v in range(est.shape[0]):
        if self_limit > 0.0:
            if not det.self_suspect[v]:
                _check_self(v, k, ob, det, mission, rlog, self_limit, hold, action, imu)
            _fly_safe(v, k, ob, det, mission, hold, action)
        n_pending = 0
        for m in range(links.shape[1]):
            j = links[v, m]
            if j < 0 or not det.watch[v, m] or not rel_ok[v, m]:
                continue
            if not det.ok[v, m]:
                _start_detector(v, m, k, est, unreleased, rel, det, warmup_steps, plan_gain)
            yx = (est[v, 0] - unreleased[v, 0]) + rel[v, m, 0]
            yy = (est[v, 1] - unreleased[v, 1]) + rel[v, m, 1]
            rms_x = _step_axis(v, m, 0, yx, pos, det)
            rms_y = _step_axis(v, m, 1, yy, pos, det)
            step_size = math.nan
            if glr:
                rms_x = _glr_step(v, m, det)
                rms_y = rms_x
            size = _plan_channel(v, m, j, k, yx, yy, det, dcfg) if plan_on else 0.0
            thr = det.thr[v, m]
            if det.alarmed[v, m] or k < det.ready[v, m]:
                continue
            axis = crossing(rms_x, rms_y, thr)
            value = max(rms_x, rms_y)
            if glr and axis >= 0:
                # The axis of the larger component of the estimated step, and its size.
                sx, sy = det.gsize[v, m, 0], det.gsize[v, m, 1]
                axis = 0 if abs(sx) >= abs(sy) else 1
                step_size = math.hypot(sx, sy)
            held = det.pcount[v, m] >= dcfg[D_PLAN_PERSIST]
            if axis < 0 and plan_on and k >= dcfg[D_PLAN_ARMED] and held:
                axis = AXIS_PLAN
                value = size
                thr = det.pthr[v, m]
            if axis >= 0:
                det.alarmed[v, m] = True
                _log_alarm(log, v, j, k, axis, value, thr, step_size)
                if link_gains[v, m] > 0.0:
                    pending[n_pending] = j
                    n_pending += 1
                else:
                    _add_suspect(v, j, det)
        # A suspect's alarms are kept as a suspect's: they re-link nobody, its own hold included.
        if recovery and mission.role[v] == ROLE_FOLLOWER and not det.self_suspect[v]:
            for q in range(n_pending):
                stamp = recover(
                    v, pending[q], k, ob, det, mission, state, dcfg[3], orphan, rlog, stamp
                )
    return stamp
