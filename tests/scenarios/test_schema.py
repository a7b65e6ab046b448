"""Scenario validation: one-line errors that name the key; property tests with hypothesis."""

import re

import pytest
from hypothesis import given
from hypothesis import strategies as st

from formation_dfd.cli.scenario_options import apply_overrides, parse_fault
from formation_dfd.errors import ScenarioError
from formation_dfd.scenarios import builtin_scenarios, load_scenario, scenario_from_dict


def _error(data):
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(data)
    message = str(info.value)
    assert "\n" not in message
    return message


def test_builtins_load_and_paper_matches_sec_iv():
    assert {"paper", "paper-printed", "paper-relink"} <= set(builtin_scenarios())
    sc = load_scenario("paper")
    assert (sc.n_vehicles, sc.duration, sc.dt) == (9, 300.0, 0.01)
    assert [(f.vehicle, f.time, f.kind) for f in sc.faults] == [
        (2, 150.0, "hardover"),
        (6, 150.0, "hardover"),
    ]
    assert sc.trajectory.side == 100.0 and sc.trajectory.speed == 1.0
    assert sc.guidance.spacing == 1.0 and sc.guidance.angle == 0.0
    assert load_scenario("paper-printed").guidance.feedforward == "none"


@given(
    section=st.sampled_from(["", "vehicle", "autopilot", "guidance", "sensors", "navigation"]),
    key=st.from_regex(r"[a-z]{3,10}_typo", fullmatch=True),
)
def test_unknown_keys_are_named(section, key):
    data = {key: 1.0} if not section else {section: {key: 1.0}}
    message = _error(data)
    assert key in message and "unknown key" in message


@given(
    path=st.sampled_from(
        [("duration",), ("dt",), ("vehicle", "drag_x"), ("autopilot", "tilt_p"), ("guidance", "kp")]
    ),
    value=st.one_of(st.text(min_size=1, max_size=5), st.booleans(), st.lists(st.integers())),
)
def test_wrong_types_are_named(path, value):
    data: dict = {}
    node = data
    for part in path[:-1]:
        node = node.setdefault(part, {})
    node[path[-1]] = value
    message = _error(data)
    assert path[-1] in message


@given(
    sensor=st.sampled_from(["gps", "sonar", "tilt", "compass"]),
    period=st.floats(max_value=0.0, allow_nan=False, allow_infinity=False),
)
def test_negative_periods_are_refused(sensor, period):
    message = _error({"sensors": {sensor: {"sigma": 0.1, "period": period}}})
    assert "sensors" in message and "period" in message


@given(time=st.floats(min_value=300.001, max_value=1e6))
def test_fault_after_the_run_is_refused(time):
    message = _error({"faults": [{"vehicle": 2, "time": time}]})
    assert "faults[0].time" in message


@given(vehicle=st.integers(min_value=10, max_value=1000))
def test_fault_on_unknown_vehicle_is_refused(vehicle):
    message = _error({"faults": [{"vehicle": vehicle, "time": 10.0}]})
    assert f"vehicle {vehicle} is unknown" in message


@given(
    n=st.integers(min_value=2, max_value=40),
    data=st.data(),
)
def test_valid_scenarios_are_accepted(n, data):
    vehicle = data.draw(st.integers(min_value=1, max_value=n))
    t_f = data.draw(st.floats(min_value=0.0, max_value=100.0))
    sc = scenario_from_dict(
        {
            "n_vehicles": n,
            "duration": 100.0,
            "faults": [{"vehicle": vehicle, "time": t_f, "kind": "motor_off", "motor": 2}],
        }
    )
    assert sc.formation_graph().n_vehicles == n
    assert sc.faults[0].vehicle == vehicle


def test_cyclic_graph_and_self_link_are_refused():
    assert "cycle" in _error({"n_vehicles": 4, "graph": {"links": {"2": [3], "3": [2]}}})
    assert "senses itself" in _error({"n_vehicles": 4, "graph": {"links": {"3": [3]}}})
    assert "unknown" in _error({"n_vehicles": 4, "graph": {"links": {"3": [7]}}})
    assert "relinks[0]" in _error(
        {"n_vehicles": 4, "relinks": [{"time": 1.0, "vehicle": 2, "sense": [3]}]}
    )


def test_general_dag_is_accepted():
    sc = scenario_from_dict({"n_vehicles": 5, "graph": {"links": {"4": [2, 3], "5": [1, 4]}}})
    assert sc.formation_graph().predecessors[3] == (2, 3)


def test_step_multiples_are_checked():
    assert "record_interval" in _error({"record_interval": 0.015})
    assert "sonar" in _error({"sensors": {"sonar": {"sigma": 0.01, "period": 0.025}}})


def test_files_and_names(tmp_path):
    with pytest.raises(ScenarioError, match="built-in names"):
        load_scenario("no-such-scenario")
    bad = tmp_path / "bad.toml"
    bad.write_text("duration = = 3\n")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(bad)
    good = tmp_path / "mine.toml"
    good.write_text('name = "mine"\nn_vehicles = 3\n[trajectory]\nkind = "circle"\nradius = 20.0\n')
    assert load_scenario(good).path().name == "circle"
    wrong = tmp_path / "wrong.toml"
    wrong.write_text("[vehicle]\ndrag_x = -2.0\n")
    with pytest.raises(ScenarioError, match=re.escape("vehicle.drag_x must be >= 0")):
        load_scenario(wrong)


def test_fault_option_parsing():
    assert parse_fault("2@150") == {"vehicle": 2, "time": 150.0, "kind": "hardover", "motor": 1}
    assert parse_fault("6@10.5:motor-off:3")["kind"] == "motor_off"
    loe = parse_fault("4@90:loss_of_effectiveness:2:0.3")
    assert (loe["kind"], loe["motor"], loe["effectiveness"]) == ("loss_of_effectiveness", 2, 0.3)
    bad_forms = ("2", "x@1", "2@y", "2@1:bogus", "2@1:hardover:z", "2@1:a:b:c:d")
    for bad in (*bad_forms, "2@1:hardover:1:0.3", "2@1:loss_of_effectiveness:1:most"):
        with pytest.raises(ScenarioError, match="--fault"):
            parse_fault(bad)
    # The fraction reaches the scenario, and its range is the schema's.
    sc = apply_overrides(load_scenario("paper"), faults=["4@90:loss-of-effectiveness:2:0.3"])
    assert sc.faults[0].effectiveness == 0.3
    with pytest.raises(ScenarioError, match="effectiveness must lie in"):
        apply_overrides(load_scenario("paper"), faults=["4@90:loss_of_effectiveness:2:1.5"])


def test_command_line_overrides():
    sc = apply_overrides(load_scenario("paper"), vehicles=4, duration=50.0, no_fault=True)
    assert (sc.n_vehicles, sc.duration, sc.faults) == (4, 50.0, [])
    with pytest.raises(ScenarioError, match="faults"):
        apply_overrides(load_scenario("paper"), vehicles=4)  # the fault on vehicle 6 is gone
    with pytest.raises(ScenarioError, match="contradict"):
        apply_overrides(load_scenario("paper"), faults=["2@10"], no_fault=True)


def test_override_merges_nested_sections():
    sc = load_scenario("paper").override(sensors={"gps": {"sigma": 0.5}}, guidance={"kp": 0.4})
    assert sc.sensors.gps.sigma == 0.5 and sc.sensors.gps.period == 1.0
    assert sc.guidance.kp == 0.4 and sc.guidance.kd == 0.7
    with pytest.raises(ScenarioError, match="no key"):
        load_scenario("paper").override(bogus=1)


@pytest.mark.parametrize("name", builtin_scenarios())
def test_every_builtin_scenario_runs(name):
    from formation_dfd.simulation import simulate

    sc = load_scenario(name)
    short = sc.override(duration=5.0, faults=[], relinks=[])
    assert simulate(short).status == "complete"


@given(vehicle=st.integers(max_value=0) | st.integers(min_value=10, max_value=10**6))
def test_fault_on_a_vehicle_outside_1_to_n_is_named(vehicle):
    message = _error({"faults": [{"vehicle": vehicle, "time": 10.0}]})
    assert message.startswith("invalid scenario <dict>: faults[0]")
    assert str(vehicle) in message


@pytest.mark.parametrize(
    ("points", "closed", "fragment"),
    [
        ([[0.0, 0.0], [0.0, 0.0], [5.0, 0.0]], False, "coincide"),
        ([[0.0, 0.0], [5.0, 0.0], [5.0, 5.0], [0.0, 0.0]], True, "repeats the first"),
    ],
)
def test_bad_waypoints_are_refused_when_read_naming_the_key(points, closed, fragment):
    # Refused by the schema (load time), not later by the simulator.
    data = {"trajectory": {"kind": "waypoints", "points": points, "closed": closed}}
    message = _error(data)
    assert "trajectory.points:" in message and fragment in message


def test_key_paths_are_written_one_way_and_once():
    # List items as [i], nested keys with dots, and no "graph: graph.links:" repetition.
    assert "faults[0].time:" in _error({"faults": [{"vehicle": 2, "time": 400.0}]})
    assert "faults[0].sevrity: unknown key" in _error(
        {"faults": [{"vehicle": 2, "time": 4.0, "sevrity": 1}]}
    )
    message = _error({"graph": {"links": {"x": [1]}}})
    assert "graph.links: key 'x'" in message and "graph: graph" not in message
    message = _error({"guidance": {"feedforward_window": -1.0}})
    assert "guidance.feedforward_window must" in message and "guidance: guidance" not in message


@given(
    straight=st.floats(min_value=0.01, max_value=2.0),
    corner=st.floats(min_value=0.01, max_value=2.0),
    leader=st.floats(min_value=0.01, max_value=2.0),
)
def test_the_plan_channels_corner_thresholds_are_at_least_the_straight_one(
    straight, corner, leader
):
    # The corner allowance decays towards J_v (docs/detection.md, D13): a J_c below J_v is
    # refused in one line naming the key; any other combination loads.
    detection = {
        "enabled": True,
        "plan_check": True,
        "plan_threshold": straight,
        "plan_corner_threshold": corner,
        "plan_leader_corner_threshold": leader,
    }
    if min(corner, leader) < straight:
        message = _error({"detection": detection})
        low = "plan_corner_threshold" if corner < straight else "plan_leader_corner_threshold"
        assert low in message and "plan_threshold" in message
    else:
        assert scenario_from_dict({"detection": detection}).detection.plan_threshold == straight
