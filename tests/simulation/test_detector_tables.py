"""What the loop's detectors run on (simulation/detector_tables.py, onboard/chain.py): discrete
chains, starts, thresholds, and the [detection] and [onboard_model] sections of a scenario."""

from __future__ import annotations

import json

import numpy as np
import pytest
import scipy.signal
from hypothesis import given, settings
from hypothesis import strategies as st

from formation_dfd.designs.design_file import PACKAGED_DESIGN, load_design
from formation_dfd.designs.thresholds_file import THRESHOLDS_FORMAT, load_threshold_file
from formation_dfd.detection.model import AxisModel
from formation_dfd.detection.residue import measurement_chain
from formation_dfd.errors import ScenarioError
from formation_dfd.onboard.chain import discrete_chain
from formation_dfd.onboard.thresholds import CLASS_FOLLOWER, CLASS_LEADER, PAPER_THRESHOLDS
from formation_dfd.scenarios import load_scenario
from formation_dfd.simulation.detector_tables import build_detectors
from formation_dfd.vehicle.dynamics import (
    K_DRAG_X,
    K_INV_MASS,
    K_PITCH_ARM,
    derivative_coefficients,
)

DT = 0.01


@pytest.fixture(scope="module")
def design():
    return load_design(PACKAGED_DESIGN)


@pytest.fixture(scope="module")
def paper():
    return load_scenario("paper")


@pytest.mark.parametrize("label", ["followers", "leader", "followers_type2"])
def test_the_discrete_chain_is_scipys_zero_order_hold(design, label):
    obs, nominal = design.observers[label], design.nominals[label]
    ours = discrete_chain(obs, nominal, 0.05, DT)
    sys = measurement_chain(obs, AxisModel(*nominal), 0.05)
    phi, gam, c, d, _ = scipy.signal.cont2discrete((sys.A, sys.B, sys.C, sys.D), DT, "zoh")
    assert float(np.squeeze(d)) == 1.0
    # Both are expm of the same block matrix up to the scaling-and-squaring path: 1e-12 is
    # ~1e4 ulp of entries of order 1.
    np.testing.assert_allclose(ours.phi, phi, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ours.gamma, gam[:, 0], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(ours.c, np.asarray(c)[0])
    assert ours.d == 1.0


@pytest.mark.parametrize("label", ["followers", "leader", "followers_type2"])
def test_a_ramp_start_is_the_discrete_chains_own_ramp_state(design, label):
    ch = discrete_chain(design.observers[label], design.nominals[label], 0.05, DT)
    y0, v = 37.0, 0.8
    s = ch.m0 * y0 + ch.m1 * v
    residues, states = [], []
    for k in range(500):
        y = y0 + v * k * DT
        residues.append(ch.c @ s + ch.d * y)
        states.append(s.copy())
        s = ch.phi @ s + ch.gamma * y
    steps = np.diff(np.array(states), axis=0)
    # On its ramp the state moves by the same vector each step and the residue is constant (the
    # cruise bias): 1e-9 m is the rounding of 500 steps at positions of 40 m.
    np.testing.assert_allclose(steps - steps[0], 0.0, atol=1e-9)
    np.testing.assert_allclose(np.array(residues) - residues[0], 0.0, atol=1e-9)
    # The residue is unbiased for a constant position (DC gain 0), and its ramp value is the
    # design's cruise bias (docs/design.md) plus v dt / 2: y_k reaches the residue at once while
    # the states have seen the staircase up to y_(k-1), half a step behind on average. What is
    # left (measured 2.0e-5 to 3.5e-5 m) is the hold's higher-order terms and tau_d's lag, which
    # the design's figure (ideal derivative) leaves out: 1e-4 m.
    held = ch.c @ ch.m0 + ch.d
    assert abs(held) < 1e-12
    bias = design.document["designs"][label]["residue"]["cruise_bias"]
    assert residues[0] == pytest.approx(v * (bias + DT / 2), abs=1e-4)


def test_paper_thresholds_where_the_paper_gives_them_analytic_elsewhere(paper, design):
    sc = paper.override(detection={"thresholds": "paper", "evaluation": "rms"})
    tables = build_detectors(sc, sc.formation_graph())
    analytic_leader = design.analytic_thresholds["leader"]
    assert tables.threshold(2, 1) == analytic_leader  # the paper gives none for 2 watching 1
    for watcher, value in PAPER_THRESHOLDS.items():
        assert tables.threshold(watcher, watcher - 1) == value
    assert tables.thr_class[2, CLASS_LEADER] == analytic_leader  # 3 watching 1 after a relink


def test_analytic_scaled_and_per_watcher_thresholds(paper, design):
    sc = paper.override(
        detection={
            "thresholds": "analytic",
            "evaluation": "rms",
            "threshold_scale": 1.5,
            "threshold": {"5": 0.4},
        }
    )
    tables = build_detectors(sc, sc.formation_graph())
    assert tables.threshold(3, 2) == pytest.approx(1.5 * design.analytic_thresholds["followers"])
    assert tables.threshold(5, 4) == 0.4  # a given threshold is not scaled
    assert tables.thr_class[4, CLASS_FOLLOWER] == 0.4


def test_a_thresholds_file_sets_its_pairs_and_leaves_the_rest_analytic(tmp_path, paper, design):
    f = tmp_path / "thresholds.json"
    f.write_text(
        json.dumps(
            {
                "format": THRESHOLDS_FORMAT,
                "pairs": [{"watcher": 3, "watched": 2, "threshold_m": 0.09}],
            }
        )
    )
    sc = paper.override(detection={"thresholds": str(f), "evaluation": "rms"})
    tables = build_detectors(sc, sc.formation_graph())
    assert tables.threshold(3, 2) == 0.09
    assert tables.threshold(4, 3) == design.analytic_thresholds["followers"]
    assert load_threshold_file(f) == {(3, 2): 0.09}


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("{", "not a readable JSON file"),
        ('{"format": "other"}', "is not a thresholds file"),
        (json.dumps({"format": THRESHOLDS_FORMAT, "pairs": [{"watcher": 3}]}), "pairs\\[0\\]"),
        (
            json.dumps(
                {
                    "format": THRESHOLDS_FORMAT,
                    "pairs": [{"watcher": 3, "watched": 2, "threshold_m": -1}],
                }
            ),
            "is not > 0",
        ),
    ],
)
def test_a_bad_thresholds_file_is_named(tmp_path, content, message):
    f = tmp_path / "t.json"
    f.write_text(content)
    with pytest.raises(ScenarioError, match=message):
        load_threshold_file(f)


@pytest.mark.parametrize(
    ("detection", "message"),
    [
        ({"watch": {"12": [1]}}, "detection.watch: key '12' is not a vehicle"),
        ({"watch": {"3": [3]}}, "vehicle 3 cannot watch 3"),
        ({"watch": {"3": [2, 2]}}, "listed twice"),
        ({"threshold": {"03": 0.1}}, "detection.threshold: key '03'"),
        (
            {"thresholds": "/no/such/file.json"},
            "neither 'paper', 'analytic', 'calibrated', 'calibrated-glr' nor a thresholds",
        ),
        ({"design": "/no/such/folder"}, "detection.design: no design.json"),
        ({"window": 1.005}, "detection.window"),
        ({"sensing_range": -1.0}, "detection.sensing_range"),
        ({"bogus": 1}, "detection.bogus: unknown key"),
    ],
)
def test_bad_detection_sections_are_named(paper, detection, message):
    with pytest.raises(ScenarioError, match=message):
        paper.override(detection=detection)


@settings(max_examples=60, deadline=None)
@given(
    st.dictionaries(
        st.text(alphabet="0123456789 -x", max_size=3),
        st.lists(st.integers(min_value=-2, max_value=12), max_size=3),
        max_size=3,
    )
)
def test_any_watch_table_is_accepted_or_refused_with_one_named_line(watch):
    sc = load_scenario("paper")
    try:
        out = sc.override(detection={"watch": watch})
    except ScenarioError as exc:
        assert "detection.watch" in str(exc) and "\n" not in str(exc)
    else:
        for key, row in out.detection.watch.items():
            assert 1 <= int(key) <= 9 and all(1 <= j <= 9 and j != int(key) for j in row)


def test_an_exact_onboard_model_is_the_plant_bit_for_bit(paper):
    from formation_dfd.simulation.engine import onboard_model

    params, coef = onboard_model(paper)
    plant = paper.vehicle.as_array()
    expected = np.empty(coef.shape[1])
    derivative_coefficients(plant, expected)
    np.testing.assert_array_equal(params, np.tile(plant, (9, 1)))
    np.testing.assert_array_equal(coef, np.tile(expected, (9, 1)))


def test_onboard_model_errors_scale_what_the_vehicle_believes(paper):
    from formation_dfd.simulation.engine import onboard_model

    sc = paper.override(
        onboard_model={"mass_error": 0.1, "vehicles": {"3": {"motor_gain_error": 0.05}}}
    )
    params, coef = onboard_model(sc)
    plant = paper.vehicle
    assert params[0, 0] == pytest.approx(plant.mass * 1.1)
    assert params[2, 0] == plant.mass  # vehicle 3's own table replaces the uniform errors
    assert coef[0, K_INV_MASS] == pytest.approx(1.0 / (1.1 * plant.mass))
    assert coef[0, K_DRAG_X] == pytest.approx(plant.drag_x / (1.1 * plant.mass))
    assert coef[2, K_INV_MASS] == pytest.approx(1.05 / plant.mass)
    assert coef[2, K_PITCH_ARM] == pytest.approx(1.05 * plant.arm / plant.inertia_pitch)
    with pytest.raises(ScenarioError, match=r"onboard_model\.vehicles: key '10'"):
        paper.override(onboard_model={"vehicles": {"10": {}}})


@pytest.mark.parametrize("evaluation", ["glr", "rms"])
def test_calibrated_thresholds_are_the_packaged_files(paper, evaluation):
    from formation_dfd.designs.thresholds_file import PACKAGED_FILES

    name = "calibrated-glr" if evaluation == "glr" else "calibrated"
    assert paper.detection.thresholds == "calibrated-glr"  # what paper flies
    sc = paper.override(detection={"thresholds": name, "evaluation": evaluation})
    tables = build_detectors(sc, sc.formation_graph())
    packaged = load_threshold_file(PACKAGED_FILES[name])
    for (v, j), value in packaged.items():
        assert tables.threshold(v, j) == value
    doc = json.loads(PACKAGED_FILES[name].read_text(encoding="utf-8"))
    # What the file was calibrated for is what the scenario flies, its rate checked apart.
    assert doc["peak"].get("evaluation", "rms") == evaluation
    assert doc["peak"]["window_s"] == paper.detection.window == 1.0
    assert doc["peak"]["gps_release_s"] == paper.detection.gps_release == 5.0
    if evaluation == "glr":
        assert doc["peak"]["glr_horizon_s"] == paper.detection.glr_horizon == 1.0
    assert doc["false_alarm_rate"] == 0.001 and doc["seeds"]["apart_from_false_alarm_seeds_0_999"]


@pytest.mark.parametrize(
    ("detection", "message"),
    [
        ({"window": 0.5}, r"calibrated with detection.window = 1 s; this scenario flies 0.5 s"),
        ({"gps_release": 0.0}, r"detection.gps_release = 5 s; this scenario flies 0 s"),
    ],
)
def test_thresholds_calibrated_for_other_residues_are_refused(paper, detection, message):
    sc = paper.override(detection=detection)
    with pytest.raises(ScenarioError, match=message):
        build_detectors(sc, sc.formation_graph())


def test_calibrated_thresholds_need_the_packaged_observers(tmp_path, paper):
    doc = json.loads(PACKAGED_DESIGN.read_text(encoding="utf-8"))
    same = tmp_path / "same"
    same.mkdir()
    (same / "design.json").write_text(json.dumps(doc), encoding="utf-8")
    sc = paper.override(detection={"design": str(same)})
    build_detectors(sc, sc.formation_graph())  # the same observers: accepted
    # The same LMIs solved on another machine: the type-2 observer 1.6e-8 apart (measured on
    # 2026-12-21's machine), accepted too.
    chosen = doc["designs"]["followers_type2"]
    chosen[chosen.get("chosen", "conditioned")]["filter"]["A_F"][0][0] *= 1.0 + 1.6e-8
    rounded = tmp_path / "rounded"
    rounded.mkdir()
    (rounded / "design.json").write_text(json.dumps(doc), encoding="utf-8")
    sc = paper.override(detection={"design": str(rounded)})
    build_detectors(sc, sc.formation_graph())
    chosen = doc["designs"]["followers"]
    chosen[chosen.get("chosen", "conditioned")]["filter"]["A_F"][0][0] *= 1.01
    other = tmp_path / "other"
    other.mkdir()
    (other / "design.json").write_text(json.dumps(doc), encoding="utf-8")
    sc = paper.override(detection={"design": str(other)})
    with pytest.raises(ScenarioError, match="followers observer is another: calibrate for it"):
        build_detectors(sc, sc.formation_graph())


def test_the_glr_has_no_analytic_threshold(paper):
    sc = paper.override(detection={"thresholds": "analytic", "evaluation": "glr"})
    with pytest.raises(ScenarioError, match="GLR evaluation has no analytic or paper threshold"):
        build_detectors(sc, sc.formation_graph())


def test_a_file_of_one_evaluation_is_refused_for_the_other(paper):
    sc = paper.override(detection={"thresholds": "calibrated-glr", "evaluation": "rms"})
    with pytest.raises(ScenarioError, match="holds levels of the 'glr' evaluation"):
        build_detectors(sc, sc.formation_graph())
    sc = paper.override(detection={"thresholds": "calibrated", "evaluation": "glr"})
    with pytest.raises(ScenarioError, match="holds levels of the 'rms' evaluation"):
        build_detectors(sc, sc.formation_graph())


def test_glr_pairs_beyond_the_file_take_its_largest_of_the_class(paper):
    # 12 vehicles against the packaged file's 9: watchers 10-12 take the largest followers'
    # J_th the file lists; the GLR's signature is the chain's step response over 1 s.
    sc = paper.override(n_vehicles=12)
    tables = build_detectors(sc, sc.formation_graph())
    listed = [x for (w, j), x in tables.pairs.items() if j != 1]
    assert tables.threshold(11, 10) == max(listed)
    assert tables.glr_signature[1].shape == (round(1.0 / sc.dt) + 1,)
    assert tables.glr_signature[1][0] == 0.0  # no step yet at its onset
