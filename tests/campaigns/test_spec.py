"""The campaign spec: validation with one line naming the key, expansion, determinism."""

from __future__ import annotations

import collections
import tomllib

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from formation_dfd.campaigns.spec import (
    builtin_campaigns,
    load_campaign,
    run_key,
    runs,
    shrink,
    spec_from_dict,
)
from formation_dfd.errors import ScenarioError


def test_builtin_campaigns_load():
    assert {"paper-mc", "smoke"} <= set(builtin_campaigns())
    assert len(runs(load_campaign("smoke"))) == 4


def test_paper_mc_expands_to_about_2500_runs():
    spec = load_campaign("paper-mc")
    every = runs(spec)
    # 1000 paper runs (the hardovers on 2 and 6 in the same run) + 1000 fault-free over the
    # same seeds + 8 watched vehicles (1..8 in the string of 9) x 3 kinds x 20 seeds.
    assert len(every) == 1000 + 1000 + 8 * 3 * 20 == 2480
    designs = collections.Counter(
        tuple((f["vehicle"], f["kind"]) for f in p["faults"]) for p in every
    )
    assert designs[((2, "hardover"), (6, "hardover"))] == 1000
    assert designs[()] == 1000
    paper = [p for p in every if len(p["faults"]) == 2]
    assert sorted(p["seed"] for p in paper) == list(range(1000))
    assert sorted(p["seed"] for p in every if not p["faults"]) == list(range(1000))
    assert all(p["recovery"] for p in paper)
    assert {(f["motor"], f["time"]) for p in paper for f in p["faults"]} == {(1, 150.0)}
    kinds = collections.Counter(f["kind"] for p in every for f in p["faults"])
    assert kinds == {"hardover": 2000 + 160, "motor_off": 160, "loss_of_effectiveness": 160}
    assert len({run_key(p) for p in every}) == len(every)
    sweep = [p for p in every if p["faults"] and p["faults"][0]["kind"] == "motor_off"]
    assert all(len(p["faults"]) == 1 for p in sweep)
    assert {p["faults"][0]["vehicle"] for p in sweep} == set(range(1, 9))
    assert {p["faults"][0]["motor"] for p in sweep} == {1, 2, 3, 4}
    assert all(60.0 <= p["faults"][0]["time"] <= 240.0 for p in sweep)
    # --seeds 20: every part at most 20 seeds.
    assert len(runs(shrink(spec, 20))) == 20 + 20 + 8 * 3 * 20


def test_expansion_is_deterministic_and_canonical(campaign_file):
    spec = load_campaign(campaign_file)
    a, b = runs(spec), runs(load_campaign(campaign_file))
    assert a == b and len(a) == 12
    p = a[0]
    assert set(p) == {
        "scenario",
        "seed",
        "trajectory",
        "n_vehicles",
        "noise_scale",
        "model_error",
        "threshold_scale",
        "recovery",
        "faults",
    }
    (fault,) = p["faults"]
    assert set(fault) == {"vehicle", "motor", "time", "kind", "effectiveness"}
    assert p["scenario"] == str((campaign_file.parent / "short.toml").resolve())


def test_random_draws_come_from_the_seed(campaign_file):
    data = {
        "scenario": "paper",
        "seeds": {"count": 30},
        "faulty": [2, 3],
        "motor": "random",
        "fault_time": {"range": [100.0, 200.0]},
        "fault_kind": ["hardover", "loss_of_effectiveness"],
        "fault_size": [0.25, 0.5],
    }
    every = runs(spec_from_dict(data))
    assert len(every) == 2 * (1 + 2) * 30
    by_seed_vehicle = collections.defaultdict(set)
    for p in every:
        (fault,) = p["faults"]
        by_seed_vehicle[p["seed"], fault["vehicle"]].add((fault["motor"], fault["time"]))
        assert 100.0 <= fault["time"] <= 200.0
    # One draw per seed and vehicle, shared by the kinds and sizes (a paired comparison of the
    # kinds) ...
    assert all(len(v) == 1 for v in by_seed_vehicle.values())
    draws = {k: next(iter(v)) for k, v in by_seed_vehicle.items()}
    # ... and each vehicle draws its own: the two vehicles' 30 times are nearly 60 distinct
    # floats (60 uniform draws rounded to 10^4 steps of 10 ms collide 0.18 times on average;
    # with one draw per seed there would be 30).
    assert len({t for _, t in draws.values()}) >= 58
    assert sum(draws[s, 2][0] != draws[s, 3][0] for s in range(30)) > 15


def test_a_sweep_draws_motors_as_often_as_vehicles_times_seeds():
    # The paper-mc sweep's shape: 8 watched vehicles, 20 seeds. Each of the 160 hardovers has
    # its own motor; with one draw per seed (the old scheme) motor 3 came out 72 times of 160.
    # Binomial(160, 1/4): mean 40, sd 5.5; 40 +- 20 holds with probability 1 - 4e-4 per motor.
    data = {
        "scenario": "paper",
        "seeds": {"count": 20},
        "faulty": "watched",
        "motor": "random",
        "fault_time": {"range": [60.0, 240.0]},
        "fault_kind": ["hardover"],
    }
    every = runs(spec_from_dict(data))
    motors = collections.Counter(p["faults"][0]["motor"] for p in every)
    assert len(every) == 160 and set(motors) == {1, 2, 3, 4}
    assert all(20 <= n <= 60 for n in motors.values()), motors


def test_axes_multiply():
    data = {
        "scenario": "paper",
        "seeds": {"count": 2},
        "faulty": [],
        "noise_scale": [0.5, 1.0, 2.0],
        "model_error": [{}, {"mass_error": 0.1}],
        "trajectory": ["square", "circle"],
        "threshold_scale": [1.0, 1.5],
        "recovery": [True, False],
        "n_vehicles": [3, 9],
    }
    every = runs(spec_from_dict(data))
    assert len(every) == 2 * 3 * 2 * 2 * 2 * 2 * 2
    errors = {None if p["model_error"] is None else p["model_error"]["mass_error"] for p in every}
    assert errors == {None, 0.1}


def test_watched_follows_the_fleet_size():
    every = runs(
        spec_from_dict(
            {
                "scenario": "paper",
                "faulty": "watched",
                "n_vehicles": [4],
                "fault_time": [10.0],
                "seeds": {"count": 1},
            }
        )
    )
    assert [[f["vehicle"] for f in p["faults"]] for p in every] == [[1], [2], [3]]


SETS = {
    "scenario": "paper",
    "seeds": {"count": 40},
    "motor": "random",
    "fault_time": {"range": [100.0, 200.0]},
    "fault_kind": ["hardover", "loss_of_effectiveness"],
    "fault_size": [0.5],
}


def test_a_set_fails_in_one_run():
    every = runs(spec_from_dict({**SETS, "faulty": [3, [6, 2]]}))
    # Per seed and kind: a run with 3 alone, one with 2 and 6 together (in increasing order).
    assert len(every) == 40 * 2 * 2
    designs = collections.Counter(tuple(f["vehicle"] for f in p["faults"]) for p in every)
    assert designs == {(3,): 80, (2, 6): 80}
    for p in every:
        # Every fault of a run shares its kind and size, not its drawn motor and time.
        assert len({(f["kind"], f["effectiveness"]) for f in p["faults"]}) == 1
    pairs = [p["faults"] for p in every if len(p["faults"]) == 2]
    assert sum(a["motor"] != b["motor"] or a["time"] != b["time"] for a, b in pairs) > 30


def test_draws_depend_on_the_seed_and_the_vehicle_alone():
    single = runs(spec_from_dict({**SETS, "faulty": [2, 5, 6]}))
    sets = runs(spec_from_dict({**SETS, "faulty": [[2, 6], [1, 4, 5]]}))

    def draws(every):
        return {
            (p["seed"], f["vehicle"], f["kind"]): (f["motor"], f["time"])
            for p in every
            for f in p["faults"]
        }

    # A vehicle's fault in a set draws what a single fault of that vehicle draws with the same
    # seed (bit for bit: the same floats), whatever the set's other vehicles.
    alone, together = draws(single), draws(sets)
    shared = alone.keys() & together.keys()
    assert {v for _, v, _ in shared} == {2, 5, 6}
    assert all(alone[k] == together[k] for k in shared)
    # Two vehicles of one seed draw apart.
    assert sum(together[s, 2, "hardover"] != together[s, 6, "hardover"] for s in range(40)) > 30


def test_a_set_of_one_is_its_vehicle():
    a = spec_from_dict({**SETS, "faulty": [[2]]})
    b = spec_from_dict({**SETS, "faulty": [2]})
    assert runs(a) == runs(b) and a.resolved_parts() == b.resolved_parts()


@pytest.mark.parametrize(
    ("faulty", "line"),
    [
        ([[]], "faulty[0]: an empty set; give the vehicles that fail together"),
        ([2, [6, 6]], "faulty[1]: vehicle 6 is listed twice in the set [6, 6]"),
        ([[2, 6], [6, 2]], "faulty[1]: the set [2, 6] is listed already (faulty[0])"),
        ([2, [2]], "faulty[1]: the vehicle 2 is listed already (faulty[0])"),
        ([[2, 12]], "faulty[0]: vehicle 12 of the set [2, 12] is unknown in a fleet of 9"),
        ([[2, 0]], "faulty[0][1]: 0 is not a vehicle id; give integers >= 1"),
        ([[2, "x"]], "faulty[0][1]: 'x' is not a vehicle id"),
        ([[2, True]], "faulty[0][1]: True is not a vehicle id"),
        ([1.5], "faulty[0]: 1.5 is neither a vehicle id (an integer >= 1) nor a list"),
        ([[2, [6]]], "faulty[0][1]: [6] is not a vehicle id"),
    ],
)
def test_bad_sets_are_refused_in_one_line(faulty, line):
    for data, where in (
        ({"faulty": faulty, "fault_time": [10.0]}, ""),
        ({"parts": [{"faulty": faulty, "fault_time": [10.0]}]}, "parts[0]."),
    ):
        with pytest.raises(ScenarioError) as info:
            spec_from_dict({"scenario": "paper", **data}, source="x.toml")
        text = str(info.value)
        assert text.startswith(f"invalid campaign x.toml: {where}{line}"), text
        assert "\n" not in text


FAULTY_ITEMS = st.one_of(
    st.integers(-1, 11),
    st.booleans(),
    st.lists(st.one_of(st.integers(-1, 11), st.just("x")), max_size=4),
)


@settings(max_examples=150, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(FAULTY_ITEMS, max_size=4))
def test_any_faulty_list_expands_to_its_sets_or_is_refused(faulty):
    """A list of vehicles and sets: refused in one line naming faulty, or one run design per
    item, each run's faults on distinct known vehicles in increasing order."""
    data = {"scenario": "paper", "seeds": {"count": 1}, "faulty": faulty, "fault_time": [9.0]}
    try:
        spec = spec_from_dict(data, source="x.toml")
    except ScenarioError as exc:
        text = str(exc)
        assert "\n" not in text and text.startswith("invalid campaign x.toml: faulty"), text
        return
    every = runs(spec)
    designs = [tuple(f["vehicle"] for f in p["faults"]) for p in every]
    if not faulty:
        assert designs == [()]  # fault-free
        return
    expected = {tuple(sorted(x)) if isinstance(x, list) else (x,) for x in faulty}
    assert len(designs) == len(faulty) and set(designs) == expected
    for vehicles in designs:
        assert list(vehicles) == sorted(set(vehicles)) and 1 <= vehicles[0] <= vehicles[-1] <= 9


@pytest.mark.parametrize(
    ("data", "key"),
    [
        ({"faulty": [2], "fault_time": [400.0]}, "fault_time"),
        ({"faulty": [12], "fault_time": [10.0]}, "faulty"),
        ({"faulty": [2]}, "fault_time"),
        ({"fault_kind": ["polynomial"]}, "fault_kind"),
        ({"motor": [5]}, "motor"),
        ({"seeds": {"count": 0}}, "seeds.count"),
        ({"noise_scale": [-1.0]}, "noise_scale"),
        ({"noise_scale": []}, "noise_scale"),
        ({"fault_size": [1.5]}, "fault_size"),
        ({"fault_time": {"range": [5.0, 1.0]}}, "fault_time.range"),
        ({"recovery": ["yes"]}, "recovery"),
        ({"seed": 3}, "seed"),
        ({"parts": [{"faulty": [2], "fault_time": [1.0], "colour": 1}]}, "parts[0].colour"),
        ({"scenario": "nowhere.toml"}, "scenario"),
        ({"n_vehicles": [0]}, "n_vehicles"),
    ],
)
def test_bad_specs_are_refused_naming_the_key(data, key):
    with pytest.raises(ScenarioError) as info:
        spec_from_dict({"scenario": "paper", **data}, source="x.toml")
    text = str(info.value)
    assert "\n" not in text and text.startswith("invalid campaign x.toml: ")
    assert key in text, text


@pytest.mark.parametrize(
    ("data", "line"),
    [
        ({"motor": "x"}, "motor: give a list of motors 1..4 or \"random\" (got 'x')"),
        ({"faulty": "all"}, "faulty: give a list of vehicle ids"),
        ({"faulty": {"set": [2, 6]}}, "faulty: give a list of vehicle ids"),
        ({"fault_time": 3.0}, "fault_time: give a list of times in s or {range = [lo, hi]}"),
        ({"parts": [{"motor": [5]}]}, "parts[0].motor[0]: Input should be less than or equal"),
    ],
)
def test_a_key_of_two_forms_is_reported_once(data, line):
    with pytest.raises(ScenarioError) as info:
        spec_from_dict({"scenario": "paper", **data}, source="x.toml")
    assert str(info.value).startswith(f"invalid campaign x.toml: {line}"), str(info.value)
    assert ";" not in str(info.value)  # one error, not one per form the key may take


def test_bad_files(tmp_path):
    with pytest.raises(ScenarioError, match="no campaign 'nope'"):
        load_campaign("nope")
    bad = tmp_path / "bad.toml"
    bad.write_text("scenario = [")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_campaign(bad)


VALUES = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-5, 2**70),
    st.floats(allow_nan=True),
    st.text(max_size=8),
    st.lists(st.integers(-3, 20), max_size=4),
    # faulty's sets: vehicles and lists of them, some bad (0, repeated, nested, empty).
    st.lists(st.one_of(st.integers(-1, 12), st.lists(st.integers(-1, 12), max_size=3)), max_size=4),
    st.dictionaries(st.text(max_size=5), st.integers(), max_size=2),
)
KEYS = st.sampled_from(
    [
        "seeds",
        "faulty",
        "motor",
        "fault_time",
        "fault_kind",
        "fault_size",
        "noise_scale",
        "model_error",
        "trajectory",
        "n_vehicles",
        "threshold_scale",
        "recovery",
        "scenario",
        "parts",
        "name",
        "bogus",
    ]
)


@settings(max_examples=80, suppress_health_check=[HealthCheck.too_slow])
@given(st.dictionaries(KEYS, VALUES, min_size=1, max_size=3))
def test_any_input_is_accepted_or_refused_in_one_line(data):
    """Arbitrary values: a spec, or a ScenarioError of one line; never another exception."""
    try:
        spec = spec_from_dict({"scenario": "paper", **data} if "scenario" not in data else data)
    except ScenarioError as exc:
        assert "\n" not in str(exc) and str(exc).startswith("invalid campaign")
        return
    assert runs(spec)  # an accepted spec expands


def test_builtin_files_are_valid_toml():
    from formation_dfd.campaigns.spec import BUILTIN_DIR

    for path in BUILTIN_DIR.glob("*.toml"):
        tomllib.loads(path.read_text())


def test_every_axis_of_a_part_has_a_default():
    # resolved_parts walks DEFAULT_AXES: an axis missing there would be dropped silently
    from formation_dfd.campaigns.spec import DEFAULT_AXES, AxesSpec

    assert set(DEFAULT_AXES) == set(AxesSpec.model_fields)
