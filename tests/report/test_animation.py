"""The animation's data against the run it comes from, recomputed here from the traces and the
detectors' logs: frames at the rate, states at the first frame at or after the fault and the
alarm, links that change at the recoveries, the residue series, plain JSON of bounded size."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from formation_dfd.report.animation import FRAME_STATES, animation_data
from formation_dfd.results.detection import classify_alarms
from formation_dfd.scenarios import load_scenario
from formation_dfd.simulation import simulate

RATE_HZ = 2.0
FAULT_TIME_S = 30.0  # conftest.py's short run: both faults at 30 s, cut at 45 s
DURATION_S = 45.0


@pytest.fixture(scope="module")
def data(short_run):
    return animation_data(short_run, rate_hz=RATE_HZ)


def first_frame_at_or_after(t: float) -> int:
    return math.ceil(t * RATE_HZ - 1e-9)


def sample_of(run, t: float) -> int:
    """The recorded sample at time t (the run records at 10 Hz, on the frames' 2 Hz grid)."""
    (hits,) = np.flatnonzero(np.abs(run.time - t) < 1e-9)
    return int(hits)


def edges_at(run, sample: int, field: str) -> list[list[int]]:
    rows = getattr(run.traces, field)[sample]
    return sorted([i + 1, j + 1] for i, row in enumerate(rows.tolist()) for j in row if j >= 0)


def test_the_short_run_detects_and_recovers(short_run):
    # Measured: 7 detects 6 at 31.01 s and 3 detects 2 at 31.09 s, both re-link at once; the
    # faulty 6 then re-links every 2 s until none is left (41.94 s). If the loop changes, this
    # says so before the tests below fail for another reason.
    found: dict[int, int] = {}
    for a, kind in classify_alarms(short_run):
        if kind == "detection":
            found.setdefault(a.watched, a.watcher)
    assert found == {2: 3, 6: 7}
    relinks = [r for r in short_run.detection.recoveries if r.outcome != "self_suspect"]
    assert [r.vehicle for r in relinks][:2] in ([7, 3], [3, 7])


def test_frames_sample_the_run_at_the_rate(short_run, data):
    n = int(DURATION_S * RATE_HZ) + 1
    assert data["n_frames"] == n == len(data["time"]) == len(data["x"]) == len(data["state"])
    assert data["time"] == [k / RATE_HZ for k in range(n)]
    assert data["vehicles"] == list(range(1, 10))
    for k in (0, 1, 37, 62, 63, n - 1):
        s = sample_of(short_run, k / RATE_HZ)
        # rounded to the mm: within half a mm (plus float noise) of the true state
        np.testing.assert_allclose(data["x"][k], short_run.traces.state[s, :, 0], atol=5.001e-4)
        np.testing.assert_allclose(data["y"][k], short_run.traces.state[s, :, 1], atol=5.001e-4)


def test_state_turns_faulty_at_the_first_frame_at_or_after_the_fault(data):
    faulty = np.array(data["state"]) & 1
    start = first_frame_at_or_after(FAULT_TIME_S)
    for v in (2, 6):
        assert not faulty[:start, v - 1].any()
        assert faulty[start:, v - 1].all()
    healthy = [v - 1 for v in range(1, 10) if v not in (2, 6)]
    assert not faulty[:, healthy].any()


def test_state_turns_alarmed_at_the_first_frame_at_or_after_the_alarm(short_run, data):
    alarmed = np.array(data["state"]) & 2
    # the log itself, not classify_alarms: an alarm colours its vehicle unless its watcher was
    # already faulty then (it sees its healthy predecessors move relative to itself)
    onset = {f.vehicle: f.time for f in short_run.scenario.faults}
    first = {}
    for a in short_run.detection.alarms:
        if a.time_s >= onset.get(a.watcher, math.inf):
            continue
        first[a.watched] = min(first.get(a.watched, math.inf), a.time_s)
    assert set(first) == {2, 6}  # the short run: only the detections are by healthy watchers
    for v in range(1, 10):
        if v not in first:
            assert not alarmed[:, v - 1].any(), v
            continue
        k = first_frame_at_or_after(first[v])
        assert not alarmed[:k, v - 1].any() and alarmed[k:, v - 1].all(), v
    for v in (2, 6):  # faulty and alarmed about: detected, from the alarm's frame on
        k = first_frame_at_or_after(first[v])
        assert FRAME_STATES[data["state"][k][v - 1]] == "detected"
        assert FRAME_STATES[data["state"][k - 1][v - 1]] == "faulty"
    assert data["state_names"] == ["nominal", "faulty", "alarmed", "detected"]


def test_links_change_at_the_recoveries(short_run, data):
    recoveries = short_run.detection.recoveries
    changes = {k: edges for k, edges in data["links"]}
    # A vehicle that suspects itself stops following suspect_hold after it (D11).
    hold = short_run.scenario.detection.suspect_hold
    moved = [r.time_s + (hold if r.outcome == "self_suspect" else 0.0) for r in recoveries]
    assert set(changes) == {0} | {first_frame_at_or_after(t) for t in moved}
    for k, edges in changes.items():
        assert edges == edges_at(short_run, sample_of(short_run, k / RATE_HZ), "links")
    # 3 drops the faulty 2 and follows the leader at its detection (31.09 s)
    at = first_frame_at_or_after(next(r.time_s for r in recoveries if r.vehicle == 3))
    before = max(k for k in changes if k < at)
    assert [3, 2] in changes[before] and [3, 1] not in changes[before]
    assert [3, 1] in changes[at] and [3, 2] not in changes[at]
    # the watched edges are the traces' too (in the paper's run they are the links)
    for k, edges in data["watched"]:
        assert edges == edges_at(short_run, sample_of(short_run, k / RATE_HZ), "watched")


def test_alarms_recoveries_and_faults_are_listed(short_run, data):
    classified = classify_alarms(short_run)
    assert [(a["watcher"], a["watched"], a["cause"]) for a in data["alarms"]] == [
        (a.watcher, a.watched, kind) for a, kind in classified
    ]
    for a, (alarm, _) in zip(data["alarms"], classified, strict=True):
        assert a["time_s"] == pytest.approx(alarm.time_s, abs=5e-4)
        assert a["frame"] == first_frame_at_or_after(alarm.time_s)
    assert [(r["vehicle"], r["dropped"], r["follows"]) for r in data["recoveries"]] == [
        (r.vehicle, r.dropped, list(r.follows)) for r in short_run.detection.recoveries
    ]
    assert [(f["vehicle"], f["time_s"]) for f in data["faults"]] == [(2, 30.0), (6, 30.0)]


def test_residue_series_are_the_traces(short_run, data):
    res = data["residues"]
    assert res["rate_hz"] == pytest.approx(10.0)
    assert res["time"] == pytest.approx(short_run.time.tolist(), abs=5e-4)
    slots = {(s["watcher"], s["slot"]): s for s in res["slots"]}
    assert set(slots) == {(v, 0) for v in range(2, 10)}  # every follower watches one
    slot = slots[(3, 0)]
    for axis, key in ((0, "rms_x"), (1, "rms_y")):
        expected = short_run.traces.rms[:, 2, 0, axis]
        got = np.array([np.nan if v is None else v for v in slot[key]])
        assert np.array_equal(np.isnan(got), np.isnan(expected))
        # rounded to 0.1 mm
        np.testing.assert_allclose(got, expected, atol=5.001e-5, equal_nan=True)
    # 3 watches 2, then the leader after its re-link; J_th of the follower, then the leader's
    assert [j for _, j in slot["watched"]] == [2, 1]
    thresholds = [t for _, t in slot["threshold"]]
    assert len(thresholds) == 2 and thresholds[0] != thresholds[1]
    k = slot["threshold"][1][0]
    assert thresholds[1] == pytest.approx(short_run.traces.threshold[k, 2, 0], abs=5.001e-5)


def plain(value) -> bool:
    """Only what json writes back unchanged: dict, list, str, int, float, bool, None."""
    if isinstance(value, dict):
        return all(isinstance(k, str) and plain(v) for k, v in value.items())
    if isinstance(value, list):
        return all(plain(v) for v in value)
    return value is None or type(value) in (str, int, float, bool)


def test_the_data_is_plain_json(data):
    assert plain(data)
    assert json.loads(json.dumps(data, allow_nan=False)) == data


def test_the_paper_run_stays_small():
    # Measured 434 KB for the paper's 300 s at 2 Hz (601 frames, 8 watchers' rms at 10 Hz);
    # the brief's budget is 1.5 MB.
    run = simulate(load_scenario("paper"), seed=0)
    data = animation_data(run)
    assert data["n_frames"] == 601
    size = len(json.dumps(data, separators=(",", ":"), allow_nan=False))
    assert size < 1.5e6, size


def test_a_run_without_detectors_animates_states_only(kit):
    assert (kit.FAULT_TIME_S, kit.DURATION_S) == (FAULT_TIME_S, DURATION_S)
    run = simulate(kit.short_faulty_scenario().override(detection={"enabled": False}), seed=0)
    data = animation_data(run, rate_hz=1.0)
    assert data["n_frames"] == int(DURATION_S) + 1
    assert data["alarms"] == data["recoveries"] == data["residues"]["slots"] == []
    assert {FRAME_STATES[c] for row in data["state"] for c in row} == {"nominal", "faulty"}
    assert len(data["links"]) == 1  # nobody re-links


@pytest.mark.parametrize("rate", [0.0, -1.0, math.inf, math.nan])
def test_a_rate_that_is_not_positive_is_refused(short_run, rate):
    with pytest.raises(ValueError, match="rate_hz"):
        animation_data(short_run, rate_hz=rate)
