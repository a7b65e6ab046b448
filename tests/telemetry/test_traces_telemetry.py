"""Our own ``traces.nc`` read as telemetry: a run's folder given to ``detect`` finds its alarms.

With ideal sensors every vehicle's estimate is its true position and its relative measurement
the true difference, which the traces record to the bit (range and bearing turned back by the
yaw estimate, a rounding of about 1e-15 m): detect on the folder must find the loop's alarms at
the loop's steps. Each position source gives the rows it says; bad files end in one line.
"""

from __future__ import annotations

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
)


@settings(max_examples=80, deadline=None)
@given(st.dictionaries(st.sampled_from(["spacing", "angle", "offset"]), SLOT_VALUES, max_size=3))
def test_fuzz_a_formation_files_slot_is_read_or_refused_in_one_line(tmp_path_factory, slot):
    import json

    path = tmp_path_factory.mktemp("slot") / "f.toml"
    cells = ", ".join(
        f"{k} = {json.dumps(v) if not isinstance(v, float) else _toml(v)}" for k, v in slot.items()
    )
    path.write_text(f'follows = {{ "2" = 1 }}\nslot = {{ {cells} }}\n')
    good = (
        set(slot) <= {"spacing", "angle"}
        and all(
            isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
            for v in slot.values()
        )
        and slot.get("spacing", 1.0) >= 0
    )
    try:
        plan = read_formation(path)
    except TelemetryError as exc:
        assert not good and "\n" not in str(exc) and "slot" in str(exc)
        return
    assert good
    assert (plan.slot.spacing, plan.slot.angle) == (
        float(slot.get("spacing", 1.0)),
        float(slot.get("angle", 0.0)),
    )


def _toml(x: float) -> str:
    return "nan" if math.isnan(x) else ("inf" if x > 0 else "-inf") if math.isinf(x) else repr(x)
