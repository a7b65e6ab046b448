"""The telemetry table: read, checked row by row, played into the streaming detectors.

A run's own samples written as a tidy CSV and read back give the run's residues and alarm; each
way a table can be wrong ends in one TelemetryError naming the line; a fuzz over corrupted
tables never gets past the checks with another exception, and valid tables always pass.
"""

from __future__ import annotations

import csv
import re

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from formation_dfd.onboard.stream import FleetDetector, StreamingDetector
from formation_dfd.scenarios import load_scenario
from formation_dfd.simulation.engine import simulate
from formation_dfd.telemetry.table import TelemetryError, check_telemetry, feed, read_telemetry

WATCHER, WATCHED = 3, 2
COLUMNS = ["t", "vehicle", "kind", "x", "y", "z", "target", "dx", "dy", "dz", "note"]


@pytest.fixture(scope="module")
def run():
    """Three vehicles for 14 s, every step recorded, a hardover on 2 at 8 s; ideal sensors, so
    that what 3's detector was fed (its estimate of 2's position) is 2's true position, which
    the records hold: the log is then exactly the loop's input."""
    scenario = load_scenario("paper").override(
        n_vehicles=3,
        duration=14.0,
        record_interval=0.01,
        sensors={"ideal": True},
        faults=[{"vehicle": WATCHED, "time": 8.0, "kind": "hardover", "motor": 1}],
        detection={
            "enabled": True,
            "thresholds": "analytic",
            "evaluation": "rms",
            "recovery": False,
        },
    )
    return simulate(scenario, seed=5)


def write_log(run, path, estimate_of_target):
    """3's own estimate (gps rows) and its estimate of 2 minus its own (relative rows)."""
    own = run.traces.estimate[:, WATCHER - 1, :2]
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(COLUMNS)
        for k, t in enumerate(run.time):
            x, y, t = repr(float(own[k, 0])), repr(float(own[k, 1])), float(t)
            w.writerow([repr(t), WATCHER, "gps", x, y, "", "", "", "", "", "an unknown column"])
            rel = estimate_of_target[k] - own[k]
            dx, dy = repr(float(rel[0])), repr(float(rel[1]))
            w.writerow([repr(t), WATCHER, "relative", "", "", "", WATCHED, dx, dy, "0.0", ""])


def fleet_of(run):
    pair = run.detection.tables.pair_detector(WATCHER, WATCHED)
    return FleetDetector({WATCHER: StreamingDetector({WATCHED: pair}, run.scenario.dt)})


def test_a_runs_samples_written_as_a_table_give_its_residues_and_alarm(run, tmp_path):
    log = tmp_path / "log.csv"
    write_log(run, log, run.traces.state[:, WATCHED - 1, :2])
    telemetry = read_telemetry(log, vehicles=[WATCHER, WATCHED])
    assert len(telemetry) == 2 * len(run.time) and telemetry.vehicles == [WATCHED, WATCHER]
    fleet = fleet_of(run)
    steps = [s for w, s in feed(fleet, telemetry) if w == WATCHER]
    residue = np.array([s.residue for s in steps])
    # repr() writes each float exactly, so the input is the loop's to the bit and the residue
    # its own to rounding in the sum own + relative (~1e-15 m); 1e-9 m is the stream's bound.
    np.testing.assert_allclose(residue, run.traces.residue[:, WATCHER - 1, 0], rtol=0, atol=1e-9)
    (alarm,) = [a for a in run.detection.alarms if (a.watcher, a.watched) == (WATCHER, WATCHED)]
    ((watcher, streamed),) = fleet.alarms
    assert watcher == WATCHER and streamed.time_s == alarm.time_s


GOOD = {
    "t": ["0.0", "0.0", "0.1", "0.1"],
    "vehicle": ["1", "2", "1", "2"],
    "kind": ["gps", "relative", "gps", "relative"],
    "x": ["0", "", "0.1", ""],
    "y": ["0", "", "0.0", ""],
    "target": ["", "1", "", "1"],
    "dx": ["", "-3.0", "", "-2.9"],
    "dy": ["", "0.0", "", "0.0"],
}


def with_cell(column, row, value):
    table = {k: list(v) for k, v in GOOD.items()}
    table[column][row] = value
    return table


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ({k: v for k, v in GOOD.items() if k != "t"}, "no column 't'"),
        ({k: v for k, v in GOOD.items() if k != "dx"}, "line 3: a relative row needs column 'dx'"),
        (with_cell("kind", 2, "imu"), "line 4: kind 'imu'; give gps or relative"),
        (with_cell("vehicle", 0, "1.5"), "line 2: vehicle: '1.5' is not a vehicle id"),
        (with_cell("target", 1, "2"), "line 3: vehicle 2 senses itself"),
        (with_cell("x", 2, "nan"), "line 4: x: 'nan' is not a finite number"),
        (with_cell("y", 0, "north"), "line 2: y: 'north' is not a number"),
        (with_cell("t", 2, "0.0"), "line 4: duplicates line 2"),
        (with_cell("t", 0, "0.2"), "line 4: t = 0.1 s comes after 0.2 s (line 2)"),
        (with_cell("t", 2, "1000.0"), "line 4: a time jump of 1000 s after line 2"),
        (with_cell("x", 2, "450000000"), "line 4: x = 4.5e+08 m is farther than 1e+06 m"),
        (with_cell("x", 2, "500"), "line 4: vehicle 1 gps moved 500 m in 0.1 s"),
    ],
)
def test_a_table_that_cannot_be_a_flight_log_is_refused_in_one_line(table, message):
    with pytest.raises(TelemetryError, match=re.escape(message)) as refused:
        check_telemetry(table, "log.csv")
    assert "\n" not in str(refused.value) and str(refused.value).startswith("log.csv")


def test_a_vehicle_the_formation_names_must_be_in_the_log(tmp_path):
    check_telemetry(GOOD, "log.csv", vehicles=[1, 2])
    with pytest.raises(TelemetryError, match="no row of vehicle 4, which the formation names"):
        check_telemetry(GOOD, "log.csv", vehicles=[1, 2, 4])
    with pytest.raises(TelemetryError, match="no such file"):
        read_telemetry(tmp_path / "missing.csv")
    (tmp_path / "bad.parquet").write_bytes(b"not parquet")
    with pytest.raises(TelemetryError, match="not a readable table"):
        read_telemetry(tmp_path / "bad.parquet")


def test_a_parquet_table_reads_as_its_csv(tmp_path):
    import pandas as pd

    frame = pd.DataFrame(
        {
            "t": [0.0, 0.0, 0.1, 0.1],
            "vehicle": [1, 2, 1, 2],
            "kind": ["gps", "relative", "gps", "relative"],
            "x": [0.0, np.nan, 0.1, np.nan],
            "y": [0.0, np.nan, 0.0, np.nan],
            "z": [1.0, np.nan, 1.0, np.nan],
            "target": [np.nan, 1, np.nan, 1],
            "dx": [np.nan, -3.0, np.nan, -2.9],
            "dy": [np.nan, 0.0, np.nan, 0.0],
        }
    )
    frame.to_parquet(tmp_path / "log.parquet")
    frame.to_csv(tmp_path / "log.csv", index=False)
    a, b = read_telemetry(tmp_path / "log.parquet"), read_telemetry(tmp_path / "log.csv")
    for name in ("t", "vehicle", "kind", "target", "position"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


def valid_tables():
    """Tables of 1-3 vehicles, gps and relative streams, increasing times, sane speeds."""

    @st.composite
    def build(draw):
        n_vehicles = draw(st.integers(1, 3))
        n_steps = draw(st.integers(1, 6))
        rows = {k: [] for k in ("t", "vehicle", "kind", "x", "y", "target", "dx", "dy")}
        start = [draw(st.floats(-1e3, 1e3)) for _ in range(n_vehicles)]
        for k in range(n_steps):
            for v in range(1, n_vehicles + 1):
                x = start[v - 1] + 0.5 * k  # 5 m/s
                cells = {"t": repr(0.1 * k), "vehicle": str(v), "kind": "gps", "x": repr(x)}
                cells |= {"y": "0.0", "target": "", "dx": "", "dy": ""}
                for name, value in cells.items():
                    rows[name].append(value)
                if v > 1:
                    cells = {"t": repr(0.1 * k), "vehicle": str(v), "kind": "relative"}
                    cells |= {"x": "", "y": "", "target": str(v - 1), "dx": "-3.0", "dy": "0"}
                    for name, value in cells.items():
                        rows[name].append(value)
        return rows

    return build()


CORRUPTIONS = st.sampled_from(
    ["drop-column", "kind", "vehicle", "number", "nan", "duplicate", "swap", "jump", "huge"]
)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(valid_tables(), CORRUPTIONS, st.data())
def test_fuzz_a_corrupted_table_is_refused_with_a_telemetry_error_and_a_valid_one_passes(
    table, corruption, data
):
    check_telemetry(table, "log.csv")  # valid as built
    n = len(table["t"])
    bad = {k: list(v) for k, v in table.items()}
    i = data.draw(st.integers(0, n - 1))
    if corruption == "drop-column":
        del bad[data.draw(st.sampled_from(["t", "vehicle", "kind"]))]
    elif corruption == "kind":
        bad["kind"][i] = data.draw(st.sampled_from(["GPS ", "imu", "", "rel"]))
    elif corruption == "vehicle":
        bad["vehicle"][i] = data.draw(st.sampled_from(["0", "-1", "2.5", "", "a"]))
    elif corruption == "number":
        bad["t"][i] = data.draw(st.sampled_from(["", "1,5", "t", "inf"]))
    elif corruption == "nan":
        column = "x" if bad["kind"][i] == "gps" else "dx"
        bad[column][i] = "nan"
    elif corruption in ("duplicate", "swap", "jump"):
        same = [
            j
            for j in range(n)
            if j != i and all(bad[c][j] == bad[c][i] for c in ("vehicle", "kind", "target"))
        ]
        if not same:
            return  # a stream of one sample: nothing to corrupt in its times
        j = max(same) if corruption != "swap" else min(same)
        last, first = max(i, j), min(i, j)
        if corruption == "duplicate":
            bad["t"][last] = bad["t"][first]
        elif corruption == "swap":
            bad["t"][first], bad["t"][last] = bad["t"][last], bad["t"][first]
        else:
            bad["t"][last] = repr(float(bad["t"][first]) + 1e6)
    else:
        column = "x" if bad["kind"][i] == "gps" else "dx"
        bad[column][i] = "1e9"
    with pytest.raises(TelemetryError):
        check_telemetry(bad, "log.csv")
