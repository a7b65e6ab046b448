"""The compiled loop's detector stage (onboard/detector.py), checked from outside.

The loop's residue is reproduced offline, with SciPy's own zero-order-hold simulation of the
continuous chain of :func:`formation_dfd.detection.residue.measurement_chain`, from nothing but
what the watcher has on board: its recorded navigation estimate and its recorded range and
bearing measurements of the watched vehicle, run through the relative filter written here.
That one comparison says that the chain is Eqs. (13)-(15) discretised exactly with the input
held, that the detector's input is ``p̂_v + p̂_vj`` and that no true state enters it (the same
chain on the watched vehicle's true position is off by the sensor noise). The rms window, the
alarm rule and the unbiasedness for a constant offset are checked the same way: against a
direct computation on the recorded traces.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
import scipy.signal

from formation_dfd.designs.design_file import PACKAGED_DESIGN, LoadedDesign, load_design
from formation_dfd.detection.model import AxisModel
from formation_dfd.detection.residue import measurement_chain
from formation_dfd.errors import ModelError
from formation_dfd.onboard.chain import discrete_chain
from formation_dfd.onboard.pair import PairDetector
from formation_dfd.onboard.thresholds import CLASS_FOLLOWER
from formation_dfd.results.result import SimulationResult
from formation_dfd.scenarios import load_scenario
from formation_dfd.scenarios.schema import Scenario
from formation_dfd.simulation.engine import prepare, simulate
from formation_dfd.simulation.kernel import S_GPS, S_RELATIVE

WATCHER, WATCHED = 3, 2  # 1-based: the last of three in a string watches the middle one
SENSING_RANGE = 2.5  # m: the runaway leaves it ~1.4 s after its fault
FAULT_TIME = 8.0  # s
SEED = 3

# Offline reproduction of the loop's residue. The chain's states carry the position (≲ 28 m in
# this run), so rounding in the two simulations differs by ~1e-14 m (measured: 2.8e-14 m);
# REPRODUCE_ATOL = 1e-10 m leaves a margin of 3e3. A real discrepancy is far larger: the chain
# on the true position, or with the input interpolated instead of held, is off by ≥ 2.5e-3 m.
REPRODUCE_ATOL = 1e-10  # m


@pytest.fixture(scope="module")
def design() -> LoadedDesign:
    return load_design(PACKAGED_DESIGN)


@pytest.fixture(scope="module")
def watched_run() -> SimulationResult:
    return simulate(watched_scenario(), seed=SEED)


def watched_scenario():
    """Three vehicles for 16 s, every step recorded; a hardover on vehicle 2 at 8 s, which the
    runaway carries out of 3's sensing range. Recovery off: 3 keeps watching 2 throughout."""
    return load_scenario("paper").override(
        n_vehicles=3,
        duration=16.0,
        record_interval=0.01,
        faults=[{"vehicle": WATCHED, "time": FAULT_TIME, "kind": "hardover", "motor": 1}],
        detection={
            "enabled": True,
            "thresholds": "analytic",
            "evaluation": "rms",
            "recovery": False,
            "sensing_range": SENSING_RANGE,
        },
    )


def released_own_position(run: SimulationResult, watcher: int) -> np.ndarray:
    """(n_steps + 1, 2) m: the watcher's own position as its detectors read it, rebuilt from
    its recorded estimate and GPS samples (every step recorded).

    At a GPS sample m (a step at which the held sample changes) the filter moved its estimate
    by Δ = k0 (m − x̂⁻) = k0 (m − x̂⁺) / (1 − k0), x̂⁺ = x̂⁻ + Δ being what was recorded; the
    detectors read x̂⁺ − u with u ← e^{−dt/τ_r} u + Δ per step (u ← e^{−dt/τ_r} u otherwise).
    """
    scenario, tr = run.scenario, run.traces
    v = watcher - 1
    k0 = prepare(scenario).gains[S_GPS][0]
    tau = scenario.detection.gps_release
    decay = np.exp(-scenario.dt / tau) if tau > 0 else 0.0
    gps = tr.measured[:, v, 0:2]
    fresh = np.vstack([[False, False], gps[1:] != gps[:-1]]).any(axis=1)
    fresh[0] = True  # the loop samples every sensor at step 0
    est = tr.estimate[:, v, 0:2]
    u = np.zeros(2)
    out = np.empty_like(est)
    for k in range(len(run.time)):
        u = decay * u
        if fresh[k] and tau > 0:
            u = u + k0 * (gps[k] - est[k]) / (1.0 - k0)
        out[k] = est[k] - u
    return out


def onboard_position_estimate(run: SimulationResult, watcher: int) -> np.ndarray:
    """(n_steps + 1, 2) m: the watcher's estimate of the position of its first sensed vehicle,
    own estimate plus relative estimate, rebuilt from its own records only.

    The relative estimate is the steady-state Kalman filter of the relative sensor (gains of
    the scenario's navigation): a sample (range ρ, body bearing β, turned to the world by the
    watcher's own yaw estimate θ̂) corrects it; every step it is predicted with its velocity.
    A sample is a step at which the recorded range or bearing changes (each sample carries
    fresh noise); out of sensing range none comes and the estimate coasts. Like the loop it
    starts at t = 0 aligned (the true relative position, at rest): the one use of the truth,
    the initialisation.
    """
    scenario, tr = run.scenario, run.traces
    v = watcher - 1
    j = int(tr.watched[0, v, 0])
    k0, k1 = prepare(scenario).gains[S_RELATIVE]
    measured = tr.relative[:, v]  # (K, 2) range m, bearing rad, held between samples
    before = np.vstack([[0.0, 0.0], measured[:-1]])
    sampled = (measured != before).any(axis=1)
    est = tr.estimate[:, v]
    own = released_own_position(run, watcher)
    rel = tr.state[0, j, :2] - tr.state[0, v, :2]
    rel_vel = np.zeros(2)
    out = np.empty((len(run.time), 2))
    vel = np.empty((len(run.time), 2))
    for k in range(len(run.time)):
        if sampled[k]:
            world = measured[k, 1] + est[k, 3]
            innovation = measured[k, 0] * np.array([np.cos(world), np.sin(world)]) - rel
            rel = rel + k0 * innovation
            rel_vel = rel_vel + k1 * innovation
        out[k] = own[k] + rel
        vel[k] = est[k, 6:8] + rel_vel
        rel = rel + rel_vel * scenario.dt
    return out, vel, sampled


def offline_residue(
    design: LoadedDesign, label: str, tau_d: float, t: np.ndarray, y: np.ndarray, y_dot0: float
) -> np.ndarray:
    """The residue of Eqs. (13)-(15) for the input y (m) held over each step, by
    ``scipy.signal.lsim`` of the continuous chain, started on the ramp y0 + ẏ0 t.

    The chain x' = A x + B y driven by the held ramp y_k = y0 + ẏ0 k dt stays on x_k = a + b k
    with b = −A⁻¹B ẏ0 dt and (I − Φ) a = Γ y0 − b, Φ = e^{A dt}, Γ = A⁻¹(Φ − I)B, so
    a = −A⁻¹B y0 + (I − Φ)⁻¹ A⁻¹B ẏ0 dt (the continuous ramp state, lagged by the hold).
    """
    chain = measurement_chain(design.observers[label], AxisModel(*design.nominals[label]), tau_d)
    a, b, c, d = (np.asarray(m, dtype=float) for m in (chain.A, chain.B, chain.C, chain.D))
    dt = t[1] - t[0]
    a_inv_b = np.linalg.solve(a, b[:, 0])
    phi = scipy.linalg.expm(a * dt)
    x0 = -a_inv_b * y[0] + np.linalg.solve(np.eye(len(a)) - phi, a_inv_b) * dt * y_dot0
    _, r, _ = scipy.signal.lsim((a, b, c, d), y, t, X0=x0, interp=False)
    return r


def test_residue_is_the_chain_on_the_watchers_own_data(watched_run, design):
    run, tr = watched_run, watched_run.traces
    v = WATCHER - 1
    assert tr.watched[:, v, 0].tolist() == [WATCHED - 1] * len(run.time)
    y, y_dot, sampled = onboard_position_estimate(run, WATCHER)
    # The run covers the watched vehicle beyond the sensing range: there the watcher's estimate
    # coasts, whatever the runaway does (no sample, and every sample on the sensor's clock).
    gap = tr.state[:, WATCHED - 1, :2] - tr.state[:, v, :2]
    beyond = np.hypot(gap[:, 0], gap[:, 1]) > SENSING_RANGE
    assert beyond.sum() > 500 and not sampled[beyond].any()
    label = "followers"
    assert tr.threshold[0, v, 0] == pytest.approx(run.detection.tables.threshold(WATCHER, WATCHED))
    for axis in range(2):
        r = offline_residue(
            design, label, run.scenario.detection.tau_d, run.time, y[:, axis], y_dot[0, axis]
        )
        np.testing.assert_allclose(tr.residue[:, v, 0, axis], r, rtol=0, atol=REPRODUCE_ATOL)
        # The same chain on the watched vehicle's *true* position is another signal: off by
        # the navigation and relative sensor errors (a few cm) before the fault already.
        true_y = tr.state[:, WATCHED - 1, axis]
        r_true = offline_residue(design, label, run.scenario.detection.tau_d, run.time, true_y, 0.0)
        before = run.time < FAULT_TIME
        assert np.max(np.abs(tr.residue[before, v, 0, axis] - r_true[before])) > 1e-2


def test_gps_corrections_reach_the_detectors_as_ramps(watched_run):
    run, tr = watched_run, watched_run.traces
    v = WATCHER - 1
    own = released_own_position(run, WATCHER)
    # The record against the rebuild from the estimate and GPS samples: both carry positions of
    # ≲ 30 m, so rounding differs by ~1e-14 m; 1e-10 m is far below a step missed (~1e-2 m).
    np.testing.assert_allclose(tr.detector_position[:, v], own, rtol=0, atol=1e-10)
    # What the release buys: the estimate jumps by k0 × innovation at each 1 Hz GPS sample
    # (≈ 4 cm here), the position the detectors read by 1/(τ_r / dt) of it at most.
    steps = np.abs(np.diff(tr.estimate[:, v, 0:2], axis=0) - np.diff(tr.state[:, v, 0:2], axis=0))
    smooth = np.abs(np.diff(own, axis=0) - np.diff(tr.state[:, v, 0:2], axis=0))
    gps_step = np.arange(1, len(run.time)) % 100 == 0
    assert steps[gps_step].max() > 0.02
    assert smooth[gps_step].max() < 0.1 * steps[gps_step].max()


def test_without_a_release_the_detectors_read_the_navigation_estimate():
    run = simulate(watched_scenario().override(detection={"gps_release": 0.0}), seed=SEED)
    tr = run.traces
    np.testing.assert_array_equal(tr.detector_position, tr.estimate[..., 0:2])


def test_rms_is_the_sliding_window_of_the_residue(watched_run):
    # rms_k = sqrt(Σ r_i² / N) over the N = τ/dt steps up to k; before the window is full
    # the steps the detector had not run count as 0 (it starts with an empty window).
    run, tr = watched_run, watched_run.traces
    n_window = run.detection.tables.window_steps
    assert n_window == round(run.scenario.detection.window / run.scenario.dt) == 100
    r2 = tr.residue[:, WATCHER - 1, 0, :] ** 2  # (K, 2)
    cumulative = np.vstack([np.zeros(2), np.cumsum(r2, axis=0)])
    k = np.arange(len(run.time))
    window_sum = cumulative[k + 1] - cumulative[np.maximum(k + 1 - n_window, 0)]
    expected = np.sqrt(window_sum / n_window)
    # Rounding: the loop's running sum is re-summed at every wrap of its ring; the cumulative
    # sum here loses ~1e-16 of Σ r² (69 m² over the run) = 7e-15 m² of a window's sum, which
    # through the square root at the smallest rms of the run (3.7e-6 m) is ≲ 1e-11 m
    # (measured: 1.6e-15 m). 1e-10 m is above that bound, and far below a window one step
    # off (≥ 1e-4 m once the fault shows).
    np.testing.assert_allclose(tr.rms[:, WATCHER - 1, 0, :], expected, rtol=0, atol=1e-10)


def test_alarm_is_the_first_crossing_after_the_warmup(watched_run):
    run, tr = watched_run, watched_run.traces
    tables = run.detection.tables
    v = WATCHER - 1
    thr = tables.threshold(WATCHER, WATCHED)
    peak = tr.rms[:, v, 0, :].max(axis=1)
    crossing = (peak >= thr) & (np.arange(len(run.time)) >= tables.warmup_steps)
    first = int(np.argmax(crossing))
    assert crossing.any() and run.time[first] > FAULT_TIME
    ours = [a for a in run.detection.alarms if (a.watcher, a.watched) == (WATCHER, WATCHED)]
    assert len(ours) == 1  # latched: one alarm per slot
    (alarm,) = ours
    assert alarm.time_s == run.time[first]
    assert alarm.axis == "xy"[int(np.argmax(tr.rms[first, v, 0]))]
    assert alarm.rms_m == peak[first] and alarm.threshold_m == thr
    assert not tr.alarmed[:first, v, 0].any() and tr.alarmed[first:, v, 0].all()


@pytest.mark.parametrize("label", ["leader", "followers", "followers_type2"])
def test_chain_is_unbiased_for_a_constant_offset(design, label):
    # The DC gain from the measured position to the residue is 0 for every packaged design:
    # a constant offset of the watcher's estimate (a bias of its own GPS, say) leaves no
    # residue once its transient has passed. Checked on the continuous chain and on the
    # discrete chain the loop runs, and by the step response of the latter.
    tau_d, dt = 0.05, 0.01
    nominal = design.nominals[label]
    chain = measurement_chain(design.observers[label], AxisModel(*nominal), tau_d)
    a, b, c, d = (np.asarray(m, dtype=float) for m in (chain.A, chain.B, chain.C, chain.D))
    assert np.all(np.linalg.eigvals(a).real < 0.0)
    dc = (d - c @ np.linalg.solve(a, b)).item()
    # The chain's entries are O(1 / tau_d) = 20 and its DC gain cancels y against C_F q̂: rounding
    # leaves ~1e-16 (measured ≤ 4.4e-16); 1e-12 is a margin of 2000.
    assert abs(dc) < 1e-12
    dchain = discrete_chain(design.observers[label], nominal, tau_d, dt)
    eye = np.eye(dchain.phi.shape[0])
    assert abs(dchain.c @ np.linalg.solve(eye - dchain.phi, dchain.gamma) + dchain.d) < 1e-12
    # A 1 m step of the input from rest: the residue jumps (D = 1) and decays to 0 at the
    # slowest pole's rate (−0.2 rad/s here): after 100 s, e^{-20} ≈ 2e-9 of the transient
    # (measured |r| ≤ 2.9e-10 m); 1e-6 m is a margin of 3e3.
    s = np.zeros(eye.shape[0])
    r = np.empty(10001)
    for k in range(r.shape[0]):
        r[k] = dchain.c @ s + dchain.d
        s = dchain.phi @ s + dchain.gamma
    assert r[0] == 1.0 and abs(r[-1]) < 1e-6


def translated(scenario: Scenario, shift: tuple[float, float]) -> Scenario:
    """The same scenario on the same square, every position moved by ``shift`` (m)."""
    corners = scenario.path().vertices + np.asarray(shift)
    return scenario.override(
        trajectory={
            "kind": "waypoints",
            "points": corners.tolist(),
            "closed": True,
            "speed": scenario.trajectory.speed,
        }
    )


def test_loop_residue_ignores_a_constant_offset_of_every_position():
    # In the loop: the same run with the mission (so every true position, sensor sample and
    # estimate) moved by 300 m east and 200 m south. A detector with a DC gain g would carry
    # g × 360 m into its residue; this one is unchanged up to rounding of positions 4× larger.
    base = load_scenario("paper").override(
        n_vehicles=4,
        duration=30.0,
        faults=[{"vehicle": 2, "time": 20.0, "kind": "hardover", "motor": 1}],
        detection={"enabled": True, "thresholds": "analytic", "evaluation": "rms"},
    )
    here = simulate(translated(base, (0.0, 0.0)), seed=SEED)
    there = simulate(translated(base, (300.0, -200.0)), seed=SEED)
    np.testing.assert_allclose(
        there.traces.state[..., :2] - here.traces.state[..., :2],
        np.broadcast_to([300.0, -200.0], here.traces.state[..., :2].shape),
        rtol=0,
        atol=1e-9,
    )
    # Positions differ from the shift by 1.3e-12 m and residues by 6.8e-13 m (rounding of
    # positions 4× larger); 1e-9 m leaves a margin of 1e3.
    np.testing.assert_allclose(there.traces.residue, here.traces.residue, rtol=0, atol=1e-9)
    assert [(a.watcher, a.watched, a.time_s) for a in there.detection.alarms] == [
        (a.watcher, a.watched, a.time_s) for a in here.detection.alarms
    ]
    assert here.detection.alarms  # the fault is seen, in both places


def test_a_plain_python_pair_detector_is_the_loops_own_detector(watched_run):
    # PairDetector calls the loop's compiled step functions on arrays of its own: fed the
    # watcher's estimate of the watched vehicle (rebuilt from the records, as above), it gives
    # the loop's residue and rms per step and raises the alarm at the loop's step. The input
    # is rebuilt to ~1e-14 m (the offline relative filter's rounding); through the chain's
    # gains that stays below 1e-12 m, so 1e-9 m is a margin of 1e3, far below a step's shift.
    run, tr = watched_run, watched_run.traces
    tables = run.detection.tables
    v = WATCHER - 1
    y, y_dot, _ = onboard_position_estimate(run, WATCHER)
    row = int(tables.design_of[v, CLASS_FOLLOWER])
    detector = PairDetector(
        tables.chains[row],
        tables.threshold(WATCHER, WATCHED),
        tables.window_steps,
        tables.warmup_steps,
    )
    detector.start(0, y[0], y_dot[0])
    residue = np.empty((len(run.time), 2))
    rms = np.empty((len(run.time), 2))
    raised = []
    for k in range(len(run.time)):
        out = detector.step(k, y[k])
        residue[k], rms[k] = out.residue, out.rms
        if out.alarm:
            raised.append((k, out.axis))
    np.testing.assert_allclose(residue, tr.residue[:, v, 0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(rms, tr.rms[:, v, 0], rtol=0, atol=1e-9)
    (alarm,) = [a for a in run.detection.alarms if (a.watcher, a.watched) == (WATCHER, WATCHED)]
    assert len(raised) == 1
    k, axis = raised[0]
    assert run.time[k] == alarm.time_s and "xy"[axis] == alarm.axis
    assert detector.alarm_step == k


def test_a_pair_detector_refuses_to_step_before_it_starts_and_a_bad_threshold(design):
    chain = discrete_chain(design.observers["followers"], design.nominals["followers"], 0.1, 0.01)
    with pytest.raises(ModelError, match="threshold"):
        PairDetector(chain, 0.0, 100, 100)
    detector = PairDetector(chain, 0.1, 100, 100)
    with pytest.raises(ModelError, match="start"):
        detector.step(0, (0.0, 0.0))
