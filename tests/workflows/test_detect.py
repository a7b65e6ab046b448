"""``formation-dfd detect``: the detectors on flight logs, the same as in the loop.

A run with ideal sensors (so the loop's detectors were fed every vehicle's true position) is
written as a gps-only log of those positions: detect finds the loop's alarms, at the loop's
times; bad logs and formation files end in one line naming the row or key, nothing written.
"""

from __future__ import annotations

import csv
import json
import re

import pytest

from formation_dfd.cli import main
from formation_dfd.simulation.engine import simulate
from formation_dfd.telemetry.formation_file import read_formation
from formation_dfd.telemetry.table import TelemetryError

FORMATION = 'follows = { "2" = 1, "3" = 2 }\n[detection]\nthresholds = "analytic"\n'


@pytest.fixture(scope="module")
def flight(tmp_path_factory, hardover_scenario):
    root = tmp_path_factory.mktemp("detect")
    scenario = hardover_scenario(ideal=True)
    run = simulate(scenario, seed=5)
    log = root / "flight.csv"
    with open(log, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t", "vehicle", "kind", "x", "y", "z", "battery"])
        for k, t in enumerate(run.time):
            for v in (1, 2, 3):
                x, y, z = (repr(float(c)) for c in run.traces.state[k, v - 1, :3])
                w.writerow([repr(float(t)), v, "gps", x, y, z, "12.1"])
    formation = root / "formation.toml"
    formation.write_text(FORMATION)
    return run, log, formation


def test_detect_on_a_log_of_a_run_finds_the_runs_alarms(flight, tmp_path, capsys):
    run, log, formation = flight
    out = tmp_path / "out"
    assert main(["detect", str(log), "--formation", str(formation), "--out", str(out)]) == 0
    doc = json.loads((out / "alarms.json").read_text())
    assert doc["format"] == "formation-dfd alarms 1"
    found = [(a["watcher"], a["watched"], a["time_s"], a["axis"]) for a in doc["alarms"]]
    assert found == [(a.watcher, a.watched, a.time_s, a.axis) for a in run.detection.alarms]
    assert found  # the hardover is seen
    for a in doc["alarms"]:
        assert a["channel"] == "rms" and a["size_m"] > a["threshold_m"]
    assert (out / "residues.png").stat().st_size > 10_000
    assert "3 alarms about 2 at 9.09 s" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("formation", "message"),
    [
        ("", "follows: give each follower's predecessor"),
        ('follows = { "3" = 1 }', "vehicle 2 is in no pair"),
        ('follows = { "2" = 1, "3" = 3 }', "vehicle 3 follows or watches itself"),
        ('follows = { "2" = 1 }\ncolor = 1', "unknown key 'color'"),
        ('follows = { "02" = 1 }', "key '02' is not a vehicle id"),
        ('follows = { "2" = "one" }', "follows.2: 'one'; give a vehicle id"),
        ('follows = { "1" = 2, "2" = 1 }', "vehicle 1 is the leader"),
        ("follows = [", "not a TOML file"),
        ('follows = { "2" = 1 }\nplan = 3', r"plan: a table, \[plan\] with points"),
        ('follows = { "2" = 1 }\n[plan]\npoints = [[0, 0], [9, 0]]', "plan.speed: give the"),
        ('follows = { "2" = 1 }\n[plan]\nspeed = 1.0', r"plan.points: a waypoint path needs at"),
        ('follows = { "2" = 1 }\n[plan]\nspeed = 1\npoints = [[0, 0], [0, 0]]', "coincide"),
        ('follows = { "2" = 1 }\n[plan]\nspeed = 1.0\nkind = "oval"', "plan.kind: Input should"),
        ('follows = { "2" = 1 }\n[plan]\nspeed = 1.0\nwidth = 2', "plan.width: unknown key"),
        ('follows = { "2" = 1 }\n[plan]\nspeed = -1.0\nkind = "square"', "plan.speed: Input"),
        ('follows = { "2" = 1 }\n[slot]\nalong = "north"', "slot.along = 'north'; give one of"),
        ('follows = { "2" = 1 }\n[detection]\nplan_template = 0.5', "plan_template needs the"),
        ('follows = { "2" = 1 }\n[detection]\nplan_template = -1', "plan_template: -1; give"),
        ('follows = { "2" = 1 }\n[detection]\nplan_template = "1"', "plan_template: '1'; give"),
        ('follows = { "2" = 1 }\n[detection]\nplan_template = true', "plan_template: True; giv"),
    ],
)
def test_a_bad_formation_file_is_refused_in_one_line(tmp_path, formation, message):
    path = tmp_path / "f.toml"
    path.write_text(formation)
    with pytest.raises(TelemetryError, match=message):
        read_formation(path)


def test_the_template_key_is_the_formation_files_own_and_is_written_back(tmp_path):
    from formation_dfd.telemetry.formation_file import formation_text

    path = tmp_path / "f.toml"
    path.write_text(
        'follows = { "2" = 1 }\n[plan]\nkind = "square"\nside = 30.0\nspeed = 1.0\n'
        "[detection]\nplan_template = 0.5\nplan_lag = 0.2\n"
    )
    read = read_formation(path)
    assert read.plan_template_m == 0.5 and read.detection == {"plan_lag": 0.2}
    again = tmp_path / "again.toml"
    again.write_text(formation_text(read))
    back = read_formation(again)
    assert (back.plan_template_m, back.detection) == (0.5, {"plan_lag": 0.2})


def test_bad_input_ends_in_one_line_and_writes_nothing(flight, tmp_path, capsys):
    _, log, formation = flight
    bad_log = tmp_path / "bad.csv"
    bad_log.write_text("t,vehicle,kind,x,y\n0.0,1,gps,0,0\n0.0,1,gps,0,0\n")
    cases = [
        ([str(bad_log), "--formation", str(formation)], "line 3: duplicates line 2"),
        ([str(log), "--formation", str(tmp_path / "none.toml")], "no such formation file"),
        ([str(log), "--formation", str(formation), "--dt", "0"], "--dt: 0.0 must be"),
    ]
    for argv, message in cases:
        out = tmp_path / "out"
        assert main(["detect", *argv, "--out", str(out)]) == 2
        (line,) = capsys.readouterr().err.splitlines()
        assert line.startswith("formation-dfd detect: error: ") and message in line, line
        assert not out.exists()


def test_px4_logs_one_file_per_vehicle_give_the_same_alarms(flight, tmp_path):
    # The same flight as PX4's ulog2csv writes vehicle_local_position: one file per vehicle,
    # timestamp in µs, x north, y east, z down; read through the built-in mapping.
    run, _, formation = flight
    files = []
    for v in (1, 2, 3):
        path = tmp_path / f"uav{v}_vehicle_local_position_0.csv"
        with open(path, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["timestamp", "x", "y", "z", "vx", "vy", "vz", "heading"])
            for k, t in enumerate(run.time):
                east, north, up = (float(c) for c in run.traces.state[k, v - 1, :3])
                w.writerow([round(t * 1e6), repr(north), repr(east), repr(-up), 0, 0, 0, 0])
        files.append(f"{v}={path}")
    out = tmp_path / "out"
    argv = ["detect", *files, "--mapping", "px4-local-position", "--formation", str(formation)]
    assert main([*argv, "--out", str(out)]) == 0
    doc = json.loads((out / "alarms.json").read_text())
    found = [(a["watcher"], a["watched"], a["time_s"], a["axis"]) for a in doc["alarms"]]
    assert found == [(a.watcher, a.watched, a.time_s, a.axis) for a in run.detection.alarms]


def test_a_mapping_file_renames_scales_and_turns(tmp_path):
    from formation_dfd.telemetry.mapping import apply_mapping, load_mapping

    path = tmp_path / "m.toml"
    path.write_text(
        'frame = "ned"\nkind = "gps"\nvehicle = 4\n[columns]\nt = "time_ms"\nx = "n"\ny = "e"\n'
        'z = "d"\n[scale]\nt = 1e-3\n'
    )
    rule = load_mapping(path)
    log = {"time_ms": ["1500"], "n": ["2.0"], "e": ["3.0"], "d": ["-1.0"]}
    cols = apply_mapping(log, rule, "log")
    assert cols["t"] == ["1.5"] and cols["vehicle"] == ["4"] and cols["kind"] == ["gps"]
    assert (cols["x"], cols["y"], cols["z"]) == (["3.0"], ["2.0"], ["1.0"])  # east, north, up
    for text, message in (
        ('frame = "nwu"', "frame = 'nwu'; give enu or ned"),
        ("[columns]\nspeed = 'v'", "columns.speed: not a column of the telemetry table"),
        ("[scale]\nt = 0", "scale.t = 0.0; give a finite factor"),
        ("units = 1", "unknown key 'units'"),
    ):
        path.write_text(text)
        with pytest.raises(TelemetryError, match=re.escape(message)):
            load_mapping(path)
    with pytest.raises(TelemetryError, match="neither a built-in"):
        load_mapping("px5")
    with pytest.raises(TelemetryError, match="no column 'timestamp', which mapping px4"):
        apply_mapping({"t": ["0"]}, load_mapping("px4-local-position"), "log.csv")


def test_report_html_shows_the_flight_offline_with_its_alarms(flight, tmp_path):
    from formation_dfd.plots.animation_page import external_references

    run, log, formation = flight
    out = tmp_path / "out"
    assert main(["detect", str(log), "--formation", str(formation), "--out", str(out)]) == 0
    page = (out / "report.html").read_text(encoding="utf-8")
    assert external_references(page) == []  # nothing fetched: it opens offline
    alarms = json.loads((out / "alarms.json").read_text())["alarms"]
    data = json.loads(re.search(r'id="anim-data">(.*?)</script>', page).group(1))
    # the alarms table and the animation's alarms are alarms.json's
    assert f"<h2>Alarms ({len(alarms)})</h2>" in page
    for a in alarms:
        assert f"{a['time_s']:.3f} s" in page and f"{a['size_m']:.4f} m" in page
    assert [(a["watcher"], a["watched"], a["time_s"]) for a in data["alarms"]] == [
        (a["watcher"], a["watched"], round(a["time_s"], 3)) for a in alarms
    ]
    # frames at 2 Hz of the 14 s log; each vehicle at the log's last gps row at or before the
    # frame (the run's state at that time: the log was written from it), to the mm of rounding
    assert data["n_frames"] == 29 and data["links"] == [[0, [[2, 1], [3, 2]]]]
    for k in (0, 13, 28):
        row = round(k * 0.5 / 0.01)
        for v in (1, 2, 3):
            assert abs(data["x"][k][v - 1] - run.traces.state[row, v - 1, 0]) <= 5e-4
            assert abs(data["y"][k][v - 1] - run.traces.state[row, v - 1, 1]) <= 5e-4
    # vehicle 2 is marked alarmed about from the first frame at or after its alarm on
    first = min(a["time_s"] for a in alarms if a["watched"] == 2)
    assert [s[1] for s in data["state"]] == [2 if t >= first else 0 for t in data["time"]]
    # each pair's rms at 10 Hz against its J_th, as alarms.json's threshold
    (slot,) = [s for s in data["residues"]["slots"] if s["watcher"] == 3]
    assert slot["threshold"] == [[0, round(alarms[0]["threshold_m"], 4)]]
    assert max(v for v in slot["rms_x"] if v is not None) > alarms[0]["threshold_m"]


def test_progress_is_reported_over_the_rows_of_all_logs(flight):
    from formation_dfd.telemetry.table import FEED_PROGRESS_ROWS
    from formation_dfd.workflows.detect import detect_telemetry

    _, log, formation = flight
    calls = []
    detect_telemetry(
        [log, log], formation, progress=lambda done, total: calls.append((done, total))
    )
    rows = len(log.read_text().splitlines()) - 1  # the header line
    total = 2 * rows
    assert {t for _, t in calls} == {total}
    done = [d for d, _ in calls]
    assert done == sorted(done) and done[-1] == total and (rows, total) in calls
    assert len(calls) >= total // FEED_PROGRESS_ROWS  # a call every FEED_PROGRESS_ROWS rows


def test_the_progress_line_says_samples_rate_and_time_left():
    import io

    from formation_dfd.cli.detect import SampleProgress
    from formation_dfd.cli.run import PROGRESS_AFTER_S, PROGRESS_EVERY_S

    now = [0.0]
    stream = io.StringIO()  # not a terminal: a kept line every PROGRESS_EVERY_S at most
    with SampleProgress(stream, clock=lambda: now[0]) as progress:
        for k in range(1, 101):
            now[0] = 0.125 * k  # s, exact in binary: no rounding at the 3 s and 5 s edges
            progress(1000 * k, 100_000)
    # The clock starts at the first call (1000 rows done, 0.125 s); the first line once
    # PROGRESS_AFTER_S have passed (k = 25): 24000 rows in 3 s, 8000 rows/s, 75000 left;
    # the next PROGRESS_EVERY_S later (k = 65).
    assert (PROGRESS_AFTER_S, PROGRESS_EVERY_S) == (3.0, 5.0)
    assert stream.getvalue().splitlines() == [
        "formation-dfd detect: 25000/100000 samples (25.0 %), 8000 samples/s, about 9 s left",
        "formation-dfd detect: 65000/100000 samples (65.0 %), 8000 samples/s, about 4 s left",
    ]


def test_the_flight_close_up_follows_the_formation_not_a_vehicle_flying_away():
    import numpy as np

    from formation_dfd.plots.flight_report import flight_animation_data, flight_script
    from formation_dfd.telemetry.table import telemetry_from_arrays

    # A string of 5 vehicles 2 m apart flying east at 1 m/s for 10 s; vehicle 3 leaves at
    # 5 s, north at 100 m/s. The close-up's centre is the median position per axis (the
    # middle slot throughout), its half width 1.15 x the spread of the others + 1.5 m.
    t = np.arange(0.0, 10.01, 0.5)
    rows = []
    for v in range(1, 6):
        for tk in t:
            y = 100.0 * (tk - 5.0) if v == 3 and tk > 5.0 else 0.0
            rows.append((tk, v, tk - 2.0 * (v - 1), y))
    tt, vv, xx, yy = (np.array(c) for c in zip(*sorted(rows), strict=True))
    log = telemetry_from_arrays(
        "string.csv",
        tt,
        vv,
        np.zeros(tt.size, int),
        np.full(tt.size, -1),
        np.column_stack([xx, yy, np.zeros(tt.size)]),
    )
    links = [(v, v - 1) for v in range(2, 6)]
    data = flight_animation_data(log, 5, links, links, {}, [])
    assert data["half_view_m"] == round(1.15 * 4.0 + 1.5, 3)  # vehicles 1 and 5: 4 m off
    for k, tk in enumerate(data["time"]):
        assert data["centres"][k] == [round(tk - 4.0, 3), 0.0]
    script = flight_script()
    assert "D.centres ? D.centres[k2]" in script and "D.half_view_m ||" in script


def test_telemetry_detectors_run_the_plan_channel_on_the_formation_files_plan(tmp_path):
    # The tables borrow the paper's detector settings, never its 100 m square: the plan
    # channel (docs/detection.md, D13) runs on the formation file's [plan] only (on by default
    # with one, off with plan_check = false), and asking for it without a plan is refused in
    # one line that names the fix.
    from formation_dfd.errors import ScenarioError
    from formation_dfd.workflows.detect import formation_detectors

    path = tmp_path / "f.toml"
    path.write_text('follows = { "2" = 1 }\n')
    assert formation_detectors(read_formation(path)).plan is None
    path.write_text('follows = { "2" = 1 }\n[detection]\nplan_check = true\n')
    with pytest.raises(ScenarioError, match=r"plan_check = true needs the mission plan.*add a"):
        formation_detectors(read_formation(path))
    plan = "[plan]\npoints = [[0, 0], [30, 0], [30, 30], [0, 30]]\nspeed = 1.5\nclosed = true\n"
    path.write_text('follows = { "2" = 1 }\n' + plan)
    tables = formation_detectors(read_formation(path))
    assert tables.path.as_arrays()[0].tolist() == [[0, 0], [30, 0], [30, 30], [0, 30]]
    assert tables.path.as_arrays()[2:] == (True, 1.5)
    assert tables.plan.corner_arc.tolist() == [0.0, 30.0, 60.0, 90.0]  # the square's corners
    channel = tables.pair_detector(2, 1).plan
    assert channel is not None and channel.table.shape[0] == 4
    path.write_text('follows = { "2" = 1 }\n' + plan + "[detection]\nplan_check = false\n")
    assert formation_detectors(read_formation(path)).plan is None


def test_with_world_fixed_slots_each_vehicle_is_held_to_its_own_copy_of_the_plan(tmp_path):
    # A string whose slots are fixed in the world (RotorPy's --slot fixed) flies the plan
    # translated by -p* per slot: vehicle 3 of a 2 m string flies it 4 m to the west, and its
    # watcher's plan channel is held to that copy (corners and all), not to the leader's.
    import math

    import numpy as np

    from formation_dfd.workflows.detect import formation_detectors, plan_offsets

    path = tmp_path / "f.toml"
    plan = "[plan]\nkind = 'square'\nside = 30.0\nspeed = 1.0\n"
    path.write_text('follows = { "2" = 1, "3" = 2, "4" = [2, 3] }\n' + plan)
    assert set(plan_offsets(read_formation(path)).values()) == {(0.0, 0.0)}  # along the course
    path.write_text(
        'follows = { "2" = 1, "3" = 2, "4" = [2, 3] }\n'
        f'[slot]\nspacing = 2.0\nangle = {math.pi / 2}\nalong = "world"\n' + plan
    )
    formation = read_formation(path)
    offsets = plan_offsets(formation)
    assert offsets[1] == (0.0, 0.0)
    np.testing.assert_allclose(offsets[3], (0.0, -4.0), atol=1e-12)  # two slots of 2 m, +y
    np.testing.assert_allclose(offsets[4], (0.0, -5.0), atol=1e-12)  # mean of 2's and 3's, -2
    tables = formation_detectors(formation)
    channel = tables.pair_detector(4, 3, offsets[3]).plan
    shifted = tables.path.vertices + np.array([0.0, -4.0])
    np.testing.assert_allclose(channel.vertices, shifted, atol=1e-12)
    assert tables.pair_detector(4, 3).plan.vertices.tolist() == tables.path.vertices.tolist()
