"""The streaming detector: the loop's detector fed samples as they arrive, at any times.

Fed the samples of one of our runs (the watcher's own estimate and its relative estimate of
the watched vehicle, every step) it gives the run's residues and its alarm at the run's step;
shuffled within its reorder horizon, the same; a sample older than what it processed is
refused; a dropout of the relative sensor holds the pair and restarts it, and raises no alarm
by itself; a target that disappears leaves its pair holding.
"""

from __future__ import annotations

import random

import numpy as np
import pytest
from test_detector import SEED, WATCHED, WATCHER, onboard_position_estimate, watched_scenario

from formation_dfd.errors import FormationDFDError
from formation_dfd.onboard.stream import FleetDetector, StaleSample, StreamingDetector
from formation_dfd.simulation.engine import simulate

FAULT_TIME = 8.0  # s, as in test_detector's run


@pytest.fixture(scope="module")
def watched_run():
    return simulate(watched_scenario(), seed=SEED)


def samples(run):
    """Per step: (t, own position, own velocity, relative position, relative velocity)."""
    y, y_dot, _ = onboard_position_estimate(run, WATCHER)
    est = run.traces.estimate[:, WATCHER - 1]
    own, own_v = est[:, :2], est[:, 6:8]
    rel, rel_v = y - own, y_dot - own_v
    return [(run.time[k], own[k], own_v[k], rel[k], rel_v[k]) for k in range(len(run.time))]


def detector_for(run, **options) -> StreamingDetector:
    pair = run.detection.tables.pair_detector(WATCHER, WATCHED)
    return StreamingDetector({WATCHED: pair}, run.scenario.dt, **options)


def feed(detector, rows, skip_relative=lambda t: False):
    steps = []
    for t, own, own_v, rel, rel_v in rows:
        steps += detector.update(t, own, own_v)
        if not skip_relative(t):
            steps += detector.update_relative(t, WATCHED, rel, rel_v)
    steps += detector.advance(max(r[0] for r in rows))  # the end of the log
    return steps


def test_fed_a_runs_samples_it_gives_the_runs_residues_and_alarm(watched_run):
    run, tr = watched_run, watched_run.traces
    stream = detector_for(run)
    steps = feed(stream, samples(run))
    assert [s.time_s for s in steps] == list(run.time)  # one result per step, in order
    residue = np.array([s.residue for s in steps])
    rms = np.array([s.rms for s in steps])
    # The same bound as PairDetector's test (test_detector.py): the input rebuilt to ~1e-14 m.
    np.testing.assert_allclose(residue, tr.residue[:, WATCHER - 1, 0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(rms, tr.rms[:, WATCHER - 1, 0], rtol=0, atol=1e-9)
    (alarm,) = [a for a in run.detection.alarms if (a.watcher, a.watched) == (WATCHER, WATCHED)]
    (streamed,) = stream.alarms
    assert streamed.time_s == alarm.time_s and "xy"[streamed.axis] == alarm.axis
    assert streamed.rms_m == pytest.approx(alarm.rms_m, abs=1e-9)


def test_samples_shuffled_within_the_horizon_give_the_same_steps(watched_run):
    rows = samples(watched_run)
    in_order = feed(detector_for(watched_run), rows)
    # Each sample up to 3 steps late: sorted back by a 0.05 s horizon.
    rng = random.Random(4)
    late = sorted(rows, key=lambda r: r[0] + rng.uniform(0.0, 0.03))
    stream = detector_for(watched_run, max_delay_s=0.05)
    shuffled = feed(stream, late)
    assert len(shuffled) == len(in_order)
    for a, b in zip(shuffled, in_order, strict=True):
        assert a.time_s == b.time_s and a.alarm == b.alarm
        assert a.residue.tobytes() == b.residue.tobytes()


def test_a_sample_older_than_what_was_processed_is_refused(watched_run):
    rows = samples(watched_run)
    stream = detector_for(watched_run)
    feed(stream, rows[:50])
    t, own, *_ = rows[10]
    before = stream.step_index
    with pytest.raises(StaleSample, match=r"t = 0.1 s: the detector has processed up to 0.49 s"):
        stream.update(t, own)
    assert stream.step_index == before
    with pytest.raises(FormationDFDError, match="vehicle 7 is not watched here"):
        stream.update_relative(1.0, 7, (0.0, 0.0))
    with pytest.raises(FormationDFDError, match="own_position"):
        stream.update(1.0, (np.nan, 0.0))


@pytest.mark.parametrize("gap", [0.6, 2.0, 5.0])
def test_a_dropout_holds_the_pair_and_raises_no_alarm_by_itself(watched_run, gap):
    rows = samples(watched_run)
    start = 2.0
    stream = detector_for(watched_run)
    steps = feed(stream, rows, skip_relative=lambda t: start < t < start + gap)
    holding = [s.time_s for s in steps if s.holding]
    # Held from gap_s (0.5 s) after the last sample until samples come again.
    assert holding[0] == pytest.approx(start + 0.51, abs=1e-9)
    assert holding[-1] < start + gap + 1e-9 and holding == sorted(holding)
    assert all(np.isnan(s.residue).all() for s in steps if s.holding)
    # No alarm before the fault, gap or not; the fault is still seen after it.
    assert [a.time_s for a in stream.alarms if a.time_s < FAULT_TIME] == []
    assert len(stream.alarms) == 1 and stream.alarms[0].time_s > FAULT_TIME


def test_a_target_that_disappears_leaves_its_pair_holding(watched_run):
    rows = samples(watched_run)
    stream = detector_for(watched_run)
    steps = feed(stream, rows, skip_relative=lambda t: t > 5.0)
    after = [s for s in steps if s.time_s > 5.5 + 1e-9]
    assert after and all(s.holding for s in after)
    assert stream.alarms == []


def test_bad_settings_are_refused(watched_run):
    for options, message in (
        ({"gap_s": 0.0}, "gap_s"),
        ({"max_delay_s": -1.0}, "max_delay_s"),
    ):
        with pytest.raises(FormationDFDError, match=message):
            detector_for(watched_run, **options)


def fleet_for(run, **options) -> FleetDetector:
    tables = run.detection.tables
    watchers = {
        w: StreamingDetector({j: tables.pair_detector(w, j)}, run.scenario.dt, **options)
        for w, j in ((2, 1), (3, 2))
    }
    return FleetDetector(watchers)


def test_a_fleet_fed_every_vehicles_position_finds_the_faulty_one_and_only_it(watched_run):
    # Without relative sensors: each watcher's estimate of its target is the target's own
    # position (here the true one, every step), time-aligned on the step.
    run, tr = watched_run, watched_run.traces
    fleet = fleet_for(run)
    steps = []
    for k, t in enumerate(run.time):
        for v in (1, 2, 3):
            steps += fleet.update(t, v, tr.state[k, v - 1, :2], tr.state[k, v - 1, 6:8])
    steps += fleet.advance(run.time[-1])
    assert {w for w, _ in steps} == {2, 3}
    assert len(steps) == 2 * len(run.time)
    alarms = fleet.alarms
    assert alarms and all(a.target == WATCHED and w == WATCHER for w, a in alarms)
    assert FAULT_TIME < alarms[0][1].time_s < FAULT_TIME + 3.0  # the hardover, within seconds
    with pytest.raises(FormationDFDError, match="vehicle 1 watches nobody here"):
        fleet.update_relative(1.0, 1, 2, (0.0, 0.0))


def test_a_fleet_passes_each_watchers_samples_to_it_alone(watched_run):
    rows = samples(watched_run)
    alone = feed(detector_for(watched_run), rows)
    fleet = fleet_for(watched_run)
    steps = []
    for t, own, own_v, rel, rel_v in rows:
        steps += fleet.update(t, WATCHER, own, own_v)  # 3's own position; 3 is nobody's target
        steps += fleet.update_relative(t, WATCHER, WATCHED, rel, rel_v)
    steps += fleet.advance(rows[-1][0])
    mine = [s for w, s in steps if w == WATCHER]
    assert [s.residue.tobytes() for s in mine] == [s.residue.tobytes() for s in alone]
    assert all(s.holding for w, s in steps if w == 2)  # 2 was given nothing: it holds


def test_the_plan_channel_streams_as_the_loop_runs_it():
    # The plan channel on (armed from 3 s so that this 16 s run uses it): fed the run's
    # samples, the stream gives the loop's |r| every step (the loop's own functions on the
    # same inputs, rebuilt to ~1e-14 m: the residue test's 1e-9 bound) and the loop's alarms,
    # at the same steps and on the same channel.
    scenario = watched_scenario().override(
        faults=[{"vehicle": WATCHED, "time": FAULT_TIME, "kind": "motor_off", "motor": 1}],
        detection={"plan_check": True, "plan_armed": 3.0},
    )
    run = simulate(scenario, seed=SEED)
    stream = detector_for(run)
    steps = feed(stream, samples(run))
    size = np.array([s.plan_residue for s in steps])
    np.testing.assert_allclose(size, run.traces.plan_residue[:, WATCHER - 1, 0], rtol=0, atol=1e-9)
    loop = [(a.time_s, a.channel) for a in run.detection.alarms if (a.watcher, a.watched) == (3, 2)]
    assert loop[0][1] == "plan" and [(a.time_s, a.channel) for a in stream.alarms] == loop


def test_the_glr_streams_as_the_loop_runs_it():
    # The GLR evaluation (onboard/evaluation.py) with a per-watcher threshold of 1.2 m (its
    # fault-free G reaches 0.82 m before the fault in this short run, 1.44 m 1 s after): fed
    # the run's samples, the stream gives the loop's G every step (the same function on the
    # same residues: the residue test's 1e-9 bound) and the loop's alarm at the same step.
    scenario = watched_scenario().override(
        detection={"evaluation": "glr", "threshold": {"1": 1.2, "2": 1.2, str(WATCHER): 1.2}}
    )
    run = simulate(scenario, seed=SEED)
    stream = detector_for(run)
    steps = feed(stream, samples(run))
    g = np.array([s.rms for s in steps])
    np.testing.assert_allclose(g, run.traces.rms[:, WATCHER - 1, 0], rtol=0, atol=1e-9)
    (alarm,) = [a for a in run.detection.alarms if (a.watcher, a.watched) == (WATCHER, WATCHED)]
    (streamed,) = stream.alarms
    assert alarm.time_s > FAULT_TIME and alarm.size_m_s2 > 0.0
    assert streamed.time_s == alarm.time_s and "xy"[streamed.axis] == alarm.axis
    assert streamed.rms_m == pytest.approx(alarm.rms_m, abs=1e-9)
