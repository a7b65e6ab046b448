"""Our own ``traces.nc`` read as telemetry: a run's folder given to ``detect`` finds its alarms.

With ideal sensors every vehicle's estimate is its true position and its relative measurement
the true difference, which the traces record to the bit (range and bearing turned back by the
yaw estimate, a rounding of about 1e-15 m): detect on the folder must find the loop's alarms at
the loop's steps. Each position source gives the rows it says; bad files end in one line.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from formation_dfd.simulation.engine import simulate
from formation_dfd.telemetry.formation_file import read_formation
from formation_dfd.telemetry.mapping import read_mapped
from formation_dfd.telemetry.table import KINDS, TelemetryError
from formation_dfd.telemetry.traces import read_traces
from formation_dfd.workflows.detect import detect_telemetry

FORMATION = 'follows = { "2" = 1, "3" = 2 }\n[detection]\nthresholds = "analytic"\n'


@pytest.fixture(scope="module")
def runs(tmp_path_factory, hardover_scenario):
    root = tmp_path_factory.mktemp("traces")
    out = {}
    for ideal in (True, False):
        run = simulate(hardover_scenario(ideal), seed=5)
        run.save(root / f"ideal_{ideal}")
        out[ideal] = (run, root / f"ideal_{ideal}")
    (root / "formation.toml").write_text(FORMATION)
    return out, root / "formation.toml"


def test_detect_on_a_runs_folder_finds_the_runs_alarms(runs):
    (run, folder), formation = runs[0][True], runs[1]
    found = detect_telemetry([folder], formation)
    streamed = [(a["watcher"], a["watched"], a["time_s"], a["axis"]) for a in found.alarms]
    assert streamed == [(a.watcher, a.watched, a.time_s, a.axis) for a in run.detection.alarms]
    assert streamed  # the hardover on 2 is seen by 3
    # the same file named directly
    again = detect_telemetry([folder / "traces.nc"], formation)
    assert again.alarms == [{**a, "log": str(folder / "traces.nc")} for a in found.alarms]


@pytest.fixture(scope="module")
def plan_run(tmp_path_factory, hardover_scenario):
    # A motor-off on 2 at 8 s with the plan channel on, armed from 3 s so that a 14 s run uses
    # it (docs/detection.md, D13): the plan channel finds the stopped motor before the residue.
    scenario = hardover_scenario(True).override(
        faults=[{"vehicle": 2, "time": 8.0, "kind": "motor_off", "motor": 1}],
        detection={"plan_check": True, "plan_armed": 3.0},
    )
    run = simulate(scenario, seed=5)
    folder = tmp_path_factory.mktemp("plan") / "run"
    run.save(folder)
    return run, folder


def test_a_formation_with_the_plan_finds_the_loops_plan_alarms(plan_run, tmp_path):
    # The formation file with the run's plan (its [trajectory], the 100 m square at 1 m/s)
    # written by hand, and the one the reader derives from the run: either way detect runs the
    # loop's plan channel on the loop's inputs (ideal sensors, every step recorded) and finds
    # the loop's alarms, plan channel and all, at the loop's steps; its |r| is the loop's to
    # 1e-9 m/s (the same functions on inputs rebuilt from range and bearing, ~1e-15 m).
    run, folder = plan_run
    channel = {"acceleration": "rms", "plan": "plan"}
    loop = [(a.watcher, a.watched, a.time_s, channel[a.channel]) for a in run.detection.alarms]
    assert [c for *_, c in loop] == ["plan"]  # the loop's plan channel fired, 3 about 2
    hand = tmp_path / "formation.toml"
    hand.write_text(
        FORMATION + "plan_armed = 3.0\n[plan]\nkind = 'square'\nside = 100.0\nspeed = 1.0\n"
    )
    for formation in (hand, folder):
        found = detect_telemetry([folder], formation, out=tmp_path / f"out-{formation.name}")
        streamed = [(a["watcher"], a["watched"], a["time_s"], a["channel"]) for a in found.alarms]
        assert streamed == loop
        assert {a["unit"] for a in found.alarms if a["channel"] == "plan"} == {"m/s"}
        ((t, size, limit),) = [v for key, v in found.plan_traces.items() if key[1:] == (3, 2)]
        k = np.searchsorted(run.time, t[0])
        np.testing.assert_allclose(size, run.traces.plan_residue[k:, 2, 0], rtol=0, atol=1e-9)
        np.testing.assert_allclose(limit, run.traces.plan_threshold[k:, 2, 0], rtol=0, atol=1e-9)
    # Without the plan, the residue alone: no alarm on the plan channel
    found = detect_telemetry([folder], runs_formation(tmp_path))
    assert found.plan_traces == {} and all(a["channel"] == "rms" for a in found.alarms)


def runs_formation(root):
    path = root / "no-plan.toml"
    path.write_text(FORMATION)
    return path


def test_a_runs_formation_is_the_runs(plan_run, tmp_path):
    # Derived from the run: the string's links, the guidance's slot, the plan flown and the
    # detection keys it changed; written out by formation_text, it reads back the same.
    from formation_dfd.telemetry.formation_file import formation_text

    run, folder = plan_run
    derived = read_formation(folder)
    assert derived.follows == {2: (1,), 3: (2,)}
    assert derived.plan == run.scenario.trajectory
    assert (
        derived.plan.build().as_arrays()[0].tolist() == run.scenario.path().as_arrays()[0].tolist()
    )
    assert (derived.slot.spacing, derived.slot.along) == (run.scenario.guidance.spacing, "course")
    assert derived.detection["plan_check"] is True and derived.detection["plan_armed"] == 3.0
    unnamed = dataclasses.replace(derived, source="")
    assert dataclasses.replace(read_formation(folder / "traces.nc"), source="") == unnamed
    path = tmp_path / "f.toml"
    path.write_text(formation_text(derived))
    assert dataclasses.replace(read_formation(path), source="") == unnamed


def test_the_rows_are_the_runs_samples(runs):
    run, folder = runs[0][False]  # noisy sensors: the three sources differ
    est = read_traces(folder, positions="estimate")
    detector = read_traces(folder)  # default: the own position the loop's detectors read
    gps = read_traces(folder, positions="gps", relative=False)
    true = read_traces(folder, positions="true")
    n_t, n_v = run.time.size, run.scenario.n_vehicles
    rows = est.kind == KINDS.index("gps")
    assert rows.sum() == n_t * n_v
    v3 = rows & (est.vehicle == 3)
    np.testing.assert_array_equal(est.position[v3, :2], run.traces.estimate[:, 2, :2])
    np.testing.assert_array_equal(est.position[v3, 2], -run.traces.estimate[:, 2, 2])  # up
    d3 = (detector.kind == 0) & (detector.vehicle == 3)
    np.testing.assert_array_equal(detector.position[d3, :2], run.traces.detector_position[:, 2])
    np.testing.assert_array_equal(detector.position[d3, 2], -run.traces.estimate[:, 2, 2])
    t3 = (true.kind == 0) & (true.vehicle == 3)
    np.testing.assert_array_equal(true.position[t3, :2], run.traces.state[:, 2, :2])
    # GPS: one row per fix, 1 s apart (Table 1), the fix's value
    g3 = gps.vehicle == 3
    assert np.all(gps.kind == 0) and 13 <= g3.sum() <= 16
    assert np.allclose(np.diff(gps.t[g3])[1:], 1.0, atol=0.011)
    # relative rows: 3's measurement of 2, its range the recorded one; 1 senses nobody
    rel = (est.kind == 1) & (est.vehicle == 3)
    assert set(est.target[rel].tolist()) == {2} and not np.any((est.kind == 1) & (est.vehicle == 1))
    rng = np.hypot(est.position[rel, 0], est.position[rel, 1])
    recorded = run.traces.relative[:, 2, 0]
    np.testing.assert_allclose(rng, recorded[np.isfinite(recorded)], rtol=1e-12)
    # against the truth: the measured vector is the true one stretched by the range noise
    # (sigma 2 cm) and turned by the bearing noise (0.01 rad) plus the yaw estimate's error,
    # which the traces record: what is left is the sensor's noise, within 5 sigma, before the
    # fault (after it, 2 flies off and a 0.02 s sample held for 0.01 s adds its motion)
    live = np.isfinite(recorded)
    calm = run.time[live] < 8.0
    truth = (run.traces.state[:, 1, :2] - run.traces.state[:, 2, :2])[live]
    yaw_error = (run.traces.estimate[:, 2, 3] - run.traces.state[:, 2, 3])[live]
    turned = np.angle(
        (est.position[rel, 0] + 1j * est.position[rel, 1]) / (truth[:, 0] + 1j * truth[:, 1])
    )
    assert np.max(np.abs(turned - yaw_error)[calm]) < 5 * 0.01
    assert np.max(np.abs(rng - np.hypot(truth[:, 0], truth[:, 1]))[calm]) < 5 * 0.02


def test_bad_traces_end_in_one_line(tmp_path, runs):
    _, folder = runs[0][True]
    (tmp_path / "x.nc").write_bytes(b"not netcdf")
    for call, message in (
        (lambda: read_traces(tmp_path / "x.nc"), "not a run's traces file"),
        (lambda: read_traces(tmp_path / "none.nc"), "no such file"),
        (lambda: read_traces(folder, positions="gnss"), "positions = 'gnss'; give one of"),
        (lambda: read_mapped(folder, vehicles=[1, 2, 3, 4]), "no row of vehicle 4"),
    ):
        with pytest.raises(TelemetryError, match=message) as refused:
            call()
        assert "\n" not in str(refused.value)


SLOT_VALUES = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-5, 5),
    st.booleans(),
    st.text(max_size=3),
    st.sampled_from(["course", "world"]),
)


@settings(max_examples=80, deadline=None)
@given(
    st.dictionaries(
        st.sampled_from(["spacing", "angle", "along", "offset"]), SLOT_VALUES, max_size=3
    )
)
def test_fuzz_a_formation_files_slot_is_read_or_refused_in_one_line(tmp_path_factory, slot):
    import json

    path = tmp_path_factory.mktemp("slot") / "f.toml"
    cells = ", ".join(
        f"{k} = {json.dumps(v) if not isinstance(v, float) else _toml(v)}" for k, v in slot.items()
    )
    path.write_text(f'follows = {{ "2" = 1 }}\nslot = {{ {cells} }}\n')
    numbers = {k: v for k, v in slot.items() if k != "along"}
    good = (
        set(slot) <= {"spacing", "angle", "along"}
        and all(
            isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
            for v in numbers.values()
        )
        and slot.get("spacing", 1.0) >= 0
        and slot.get("along", "course") in ("course", "world")
    )
    try:
        plan = read_formation(path)
    except TelemetryError as exc:
        assert not good and "\n" not in str(exc) and "slot" in str(exc)
        return
    assert good
    assert (plan.slot.spacing, plan.slot.angle, plan.slot.along) == (
        float(slot.get("spacing", 1.0)),
        float(slot.get("angle", 0.0)),
        slot.get("along", "course"),
    )


def _toml(x: float) -> str:
    return "nan" if math.isnan(x) else ("inf" if x > 0 else "-inf") if math.isinf(x) else repr(x)


PLAN_KEYS = ["kind", "speed", "side", "radius", "heading", "points", "closed", "offset"]
PLAN_VALUES = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-3, 40),
    st.booleans(),
    st.sampled_from(["square", "circle", "waypoints", "hexagon"]),
    st.text(alphabet=st.characters(blacklist_categories=("Cs",)), max_size=3),
    st.lists(st.lists(st.integers(-2, 2), min_size=1, max_size=3), max_size=4),
)


# Plans that a scenario takes (about half of those drawn here), then one key spoilt or
# dropped, or any table at all: the refusals are near misses, not only nonsense.
GOOD_PLANS = st.fixed_dictionaries(
    {"speed": st.floats(0.1, 5.0)},
    optional={
        "kind": st.sampled_from(["square", "circle", "waypoints"]),
        "side": st.floats(1.0, 100.0),
        "radius": st.floats(1.0, 100.0),
        "heading": st.floats(-3.2, 3.2),
        "points": st.lists(
            st.tuples(st.integers(-20, 20), st.integers(-20, 20)), min_size=2, max_size=5
        ).map(lambda pts: [list(p) for p in pts]),
        "closed": st.booleans(),
    },
)
PLANS = st.one_of(
    GOOD_PLANS,
    st.tuples(GOOD_PLANS, st.sampled_from(PLAN_KEYS), PLAN_VALUES).map(
        lambda c: {**c[0], c[1]: c[2]}
    ),
    st.tuples(GOOD_PLANS, st.sampled_from(PLAN_KEYS)).map(
        lambda c: {k: v for k, v in c[0].items() if k != c[1]}
    ),
    st.dictionaries(st.sampled_from(PLAN_KEYS), PLAN_VALUES, max_size=5),
)


@settings(max_examples=150, deadline=None)
@given(PLANS)
def test_fuzz_a_formation_files_plan_is_read_or_refused_in_one_line(tmp_path_factory, plan):
    # A [plan] is accepted exactly when a scenario's [trajectory] of the same keys is (kind
    # waypoints unless given; speed required; no other key), and then it is the scenario's
    # path, vertex for vertex; refused, it is one line naming plan.
    import tomlkit

    from formation_dfd.errors import ScenarioError
    from formation_dfd.scenarios.schema import scenario_from_dict

    path = tmp_path_factory.mktemp("plan") / "f.toml"
    path.write_text(tomlkit.dumps({"follows": {"2": 1}, "plan": plan}))
    trajectory = {"kind": "waypoints", **plan}
    try:
        expected = scenario_from_dict({"trajectory": trajectory}).path()
    except ScenarioError:
        expected = None
    good = expected is not None and "speed" in plan and "offset" not in plan
    try:
        found = read_formation(path)
    except TelemetryError as exc:
        assert not good and "\n" not in str(exc) and ": plan" in str(exc), str(exc)
        return
    assert good, plan
    vertices, cumulative, closed, speed = found.plan.build().as_arrays()
    ref = expected.as_arrays()
    assert vertices.tolist() == ref[0].tolist() and cumulative.tolist() == ref[1].tolist()
    assert (closed, speed) == (ref[2], ref[3])


@settings(max_examples=100, deadline=None)
@given(
    st.one_of(
        st.floats(allow_nan=True, allow_infinity=True),
        st.integers(-5, 200),
        st.booleans(),
        st.text(max_size=3),
        st.lists(st.floats(0.0, 1.0), max_size=2),
    ),
    st.booleans(),
)
def test_fuzz_a_formation_files_plan_template_is_read_or_refused_in_one_line(
    tmp_path_factory, value, with_plan
):
    # [detection] plan_template is a bin in m: a number (not a bool) from 0 to 100 m, more
    # than 0 only with a [plan]; read, it is that number and leaves [detection] (it is no
    # scenario key); refused, it is one line naming the key.
    import math

    import tomlkit

    doc = {"follows": {"2": 1}, "detection": {"plan_template": value}}
    if with_plan:
        doc["plan"] = {"kind": "square", "side": 30.0, "speed": 1.0}
    path = tmp_path_factory.mktemp("template") / "f.toml"
    path.write_text(tomlkit.dumps(doc))
    number = isinstance(value, int | float) and not isinstance(value, bool)
    good = number and math.isfinite(value) and 0.0 <= value <= 100.0
    good = good and (with_plan or value == 0)
    try:
        found = read_formation(path)
    except TelemetryError as exc:
        assert not good and "\n" not in str(exc) and "plan_template" in str(exc), str(exc)
        return
    assert good, value
    assert found.plan_template_m == float(value) and "plan_template" not in found.detection
