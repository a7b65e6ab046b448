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
    # 2 x 500 paper runs (one hardover each: a run carries one fault) + 1000 fault-free +
    # 8 watched vehicles (1..8 in the string of 9) x 3 kinds x 20 seeds.
    assert len(every) == 1000 + 1000 + 8 * 3 * 20 == 2480
    kinds = collections.Counter((p["fault"] or {}).get("kind") for p in every)
    assert kinds == {
        "hardover": 1000 + 160,
        None: 1000,
        "motor_off": 160,
        "loss_of_effectiveness": 160,
    }
    assert len({run_key(p) for p in every}) == len(every)
    sweep = [p for p in every if p["fault"] and p["fault"]["kind"] == "motor_off"]
    assert {p["fault"]["vehicle"] for p in sweep} == set(range(1, 9))
    assert {p["fault"]["motor"] for p in sweep} == {1, 2, 3, 4}
    assert all(60.0 <= p["fault"]["time"] <= 240.0 for p in sweep)
    # --seeds 20: every part at most 20 seeds.
    assert len(runs(shrink(spec, 20))) == 2 * 20 + 20 + 8 * 3 * 20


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
        "fault",
    }
    assert set(p["fault"]) == {"vehicle", "motor", "time", "kind", "effectiveness"}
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
    by_seed = collections.defaultdict(set)
    for p in every:
        by_seed[p["seed"]].add((p["fault"]["motor"], p["fault"]["time"]))
        assert 100.0 <= p["fault"]["time"] <= 200.0
    # One draw per seed, shared by the vehicles and kinds of that seed (a paired design).
    assert all(len(v) == 1 for v in by_seed.values())
    assert len({next(iter(v)) for v in by_seed.values()}) > 20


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
    assert [p["fault"]["vehicle"] for p in every] == [1, 2, 3]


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
