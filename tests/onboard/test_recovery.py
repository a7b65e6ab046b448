"""The detectors in the loop and the recovery they trigger (issue 7, items 1, 2, 4, 5, 7).

Whole-run checks: who detects whom, how soon, who stays quiet, what the graph becomes, and the
safe actions. Figures measured on seed 0 are quoted beside each bound.
"""

from __future__ import annotations

import numpy as np
import pytest

from formation_dfd import simulate
from formation_dfd.scenarios import load_scenario
from formation_dfd.scenarios.schema import Scenario

HEALTHY_CAUSES = {"fault_free", "secondary"}


@pytest.fixture(scope="module")
def paper() -> Scenario:
    return load_scenario("paper")


@pytest.fixture(scope="module")
def paper_run(paper):
    return simulate(paper, seed=0)


def alarms_by_healthy_watchers(summary) -> list:
    return [a for a in summary["detection"]["false_alarms"] if a["cause"] in HEALTHY_CAUSES]


def is_acyclic(links_at_end: dict[str, list[int]]) -> bool:
    """Kahn's algorithm on the followed graph (an independent check of the loop's DFS)."""
    preds = {int(v): set(js) for v, js in links_at_end.items()}
    done: set[int] = set()
    while True:
        ready = [v for v, js in preds.items() if v not in done and js <= done]
        if not ready:
            return len(done) == len(preds)
        done.update(ready)


def test_the_paper_experiment_detects_both_hardovers_and_recovers(paper_run):
    s = paper_run.summary()
    d = s["detection"]
    # Sec. IV: vehicle 3 detects 2 and vehicle 7 detects 6 (paper: 4 s and 9 s after t_f).
    # Measured on seed 0: 1.43 s and 1.37 s; the issue asks for 2 s at most.
    assert d["detections"]["2"]["detected_by"] == 3
    assert d["detections"]["6"]["detected_by"] == 7
    assert all(0.0 < x["delay_s"] <= 2.0 for x in d["detections"].values())
    assert d["missed"] == []
    # No healthy watcher raises anything over the whole run (the corner at 100 s included):
    # every other alarm is raised by the faulty 2 or 6 about their healthy predecessors.
    assert alarms_by_healthy_watchers(s) == []
    assert {a["cause"] for a in d["false_alarms"]} <= {"faulty_watcher"}
    assert not [a for a in d["alarms"] if a["watcher"] in (4, 5, 8, 9)]
    # Fig. 5: 3 follows the leader, 7 follows 5, from their alarms on; the graph stays acyclic.
    first = {r["vehicle"]: r for r in reversed(d["recoveries"])}
    assert first[3]["follows"] == [1] and first[7]["follows"] == [5]
    assert d["links_at_end"]["3"] == [1] and d["links_at_end"]["7"] == [5]
    assert is_acyclic(d["links_at_end"])


def test_after_recovery_the_string_closes_up_behind_the_leader(paper_run):
    err = paper_run.spacing_error()
    t = paper_run.time
    # Measured on seed 0 (spacing error from where each law puts the vehicle, m): at 175 s
    # 0.05-0.31 m for 3, 4, 5, 7, 8, 9; at 260 s at most 0.055 m. Bounds: 0.45 m at 175 s
    # (the gap of 1 m closed, the tail still settling), 0.15 m at 260 s (~3x the measured).
    at = {ts: int(np.argmin(np.abs(t - ts))) for ts in (175.0, 260.0)}
    healthy = [v - 1 for v in (3, 4, 5, 7, 8, 9)]
    assert np.all(err[at[175.0], healthy] < 0.45)
    assert np.all(err[at[260.0], healthy] < 0.15)


@pytest.mark.parametrize("kind", ["square", "circle"])
def test_fault_free_runs_raise_no_alarm(paper, kind):
    # Seeds 1 and 2 (seed 0 is the paper run above; the calibrated thresholds use seeds from
    # 1,000,000): benchmarks/detection.py runs 100 seeds per path.
    for seed in (1, 2):
        r = simulate(paper.override(faults=[], trajectory={"kind": kind}), seed=seed)
        d = r.summary()["detection"]
        assert d["alarms"] == [] and d["recoveries"] == []


def test_a_hardover_is_detected_by_its_watcher_and_nobody_healthy(paper):
    sc = paper.override(duration=90.0, faults=[{"vehicle": 4, "time": 60.0, "motor": 2}])
    s = simulate(sc, seed=0).summary()
    d = s["detection"]
    # Measured: 5 detects 4 after 1.32 s; the faulty 4 then alarms about 3, 2, 1 in turn.
    assert set(d["detections"]) == {"4"}
    assert d["detections"]["4"]["detected_by"] == 5
    assert d["detections"]["4"]["delay_s"] <= 2.0
    assert alarms_by_healthy_watchers(s) == []
    assert all(a["watcher"] == 4 for a in d["false_alarms"])
    assert d["links_at_end"]["5"] == [3]
    assert is_acyclic(d["links_at_end"])


def test_recovery_out_of_range_hovers_safely(paper):
    # Sensing range 1.6 m: when 3 drops the faulty 2, the leader is 2 rho* = 2 m away.
    sc = paper.override(
        duration=200.0,
        faults=[{"vehicle": 2, "time": 150.0}],
        # The acceleration channel alone: a vehicle that hovers has left the plan, and the plan
        # channel flags it as it would a fault (docs/detection.md, D13), re-linking its follower.
        detection={"sensing_range": 1.6, "orphan": "hover", "plan_check": False},
    )
    r = simulate(sc, seed=0)
    d = r.summary()["detection"]
    rec3 = next(x for x in d["recoveries"] if x["vehicle"] == 3)
    assert rec3["outcome"] == "orphan_out_of_range" and rec3["follows"] == []
    assert d["roles_at_end"]["3"] == "hovering"
    state = r.traces.state[:, 2]
    # Hover: brakes to rest at its altitude. Measured at 200 s: 0.0067 m/s, 0.7 mm off z_t.
    assert np.hypot(state[-1, 6], state[-1, 7]) < 0.05
    assert abs(state[-1, 2] - sc.guidance.altitude) < 0.05
    # Its own followers see it stop and, with nobody in range either, hover in turn. The plan
    # feed-forward carries them into the stopped vehicle ahead before their alarm (docs/
    # detection.md, D6: why "lead" is the default): the summary flags the approach.
    assert all(x["outcome"] != "recovered" for x in d["recoveries"])
    close = r.summary()["closest_approach"]
    assert close["below_safety"] and close["min_m"] < sc.detection.safety_distance


def test_an_orphan_can_take_the_lead_at_its_slot_of_the_plan(paper):
    sc = paper.override(  # orphan = "lead" is the default
        duration=200.0, faults=[{"vehicle": 2, "time": 150.0}], detection={"sensing_range": 1.6}
    )
    r = simulate(sc, seed=0)
    d = r.summary()["detection"]
    assert d["roles_at_end"]["3"] == "leader"
    # It flies the plan 2 s (2 rho* at 1 m/s) behind the leader's reference, so the string
    # behind it keeps formation: no other alarm than the faulty 2's.
    assert {a["watcher"] for a in d["alarms"]} == {2, 3}
    pos = r.traces.state[-1, :, :2]
    assert np.linalg.norm(pos[0] - pos[2]) > 1.0  # it did not fly onto the leader
    # Nobody healthy comes close: measured 0.54 m (vehicles 4 and 5 at the corner of 104.7 s,
    # as without any fault) against the 0.3 m safety distance.
    assert not r.summary()["closest_approach"]["below_safety"]


def test_the_loop_refuses_a_recovery_that_would_close_a_cycle(paper):
    # Mission 1 <- 2 <- 3 <- 4; scheduled re-links make 3 follow 1, then 2 follow 4. When 4
    # alarms about the faulty 3, the candidate is 3's mission predecessor 2, which now follows
    # 4: the link 4 <- 2 would close a cycle, and the loop's check refuses it.
    sc = paper.override(
        n_vehicles=4,
        duration=60.0,
        faults=[{"vehicle": 3, "time": 40.0}],
        relinks=[
            {"time": 5.0, "vehicle": 3, "sense": [1]},
            {"time": 6.0, "vehicle": 2, "sense": [4]},
        ],
    )
    d = simulate(sc, seed=0).summary()["detection"]
    rec4 = next(x for x in d["recoveries"] if x["vehicle"] == 4)
    assert rec4["dropped"] == 3 and rec4["outcome"] == "orphan_cycle"
    assert d["roles_at_end"]["4"] == "leader"  # the default safe action: it flies its slot
    assert is_acyclic(d["links_at_end"])


def test_watching_is_not_following(paper):
    # Ideal sensors: no random numbers, so a watched-only slot can change nothing but its own
    # detector: the flight before any alarm is the same bit for bit.
    base = paper.override(duration=152.0, sensors={"ideal": True})
    watched = base.override(detection={"watch": {"3": [2, 1], "7": [6, 5]}})
    a, b = simulate(base, seed=0), simulate(watched, seed=0)
    first_alarm = min(x.time_s for x in a.detection.alarms)
    before = a.time < first_alarm
    np.testing.assert_array_equal(a.traces.state[before], b.traces.state[before])
    # Vehicle 3 watches 1 from the start (slot 1, gain 0) and follows only 2 until its alarm.
    slots = b.traces.watched[0, 2]
    assert sorted(slots[slots >= 0].tolist()) == [0, 1]
    assert b.traces.links[0, 2].tolist()[:1] == [1]
    d = b.summary()["detection"]
    rec3 = next(x for x in d["recoveries"] if x["vehicle"] == 3)
    assert rec3["follows"] == [1] and rec3["outcome"] == "recovered"
    # Its detector of 1 was already running: no restart, its residue continues at the relink.
    k = int(np.searchsorted(b.time, rec3["time_s"]))
    m1 = int(np.flatnonzero(b.traces.watched[k - 1, 2] == 0)[0])
    assert np.all(np.isfinite(b.traces.rms[k - 5 : k + 5, 2, m1]))


def test_an_onboard_model_error_is_flown_and_detection_still_works(paper):
    err = {"mass_error": 0.1, "drag_error": -0.2, "motor_gain_error": 0.05}
    # Without the own-consistency check, which a model this wrong fails at once (D11), and
    # with the rms window: the GLR's thresholds, calibrated on the exact model, false-alarm on
    # this error in 13 of 30 fault-free runs (docs/detection.md D14); the rms's in none.
    paper = paper.override(
        detection={"self_check_limit": 0.0, "evaluation": "rms", "thresholds": "calibrated"}
    )
    r = simulate(paper.override(onboard_model=err), seed=0)
    d = r.summary()["detection"]
    # Measured on seed 0: 7 detects 6 after 1.27 s, 3 detects 2 after 1.42 s.
    assert d["detections"]["2"]["detected_by"] == 3 and d["detections"]["6"]["detected_by"] == 7
    assert all(x["delay_s"] <= 2.0 for x in d["detections"].values())
    # The flight differs from the exact model's (the feed-forward believes less drag).
    exact = simulate(paper, seed=0)
    assert np.max(np.abs(r.traces.state[:, :, :2] - exact.traces.state[:, :, :2])) > 0.01
