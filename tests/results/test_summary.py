"""The summary: figures that scale with the fleet, and valid JSON whatever the run did."""

from __future__ import annotations

import dataclasses
import json

import pytest
from hypothesis import given
from hypothesis import strategies as st

from formation_dfd.errors import GraphError
from formation_dfd.formation.graph import marked_upstream
from formation_dfd.scenarios import load_scenario, scenario_from_dict
from formation_dfd.simulation import simulate

Rows = tuple[tuple[int, ...], ...]


@st.composite
def relabelled_dags(draw: st.DrawFn, max_vehicles: int = 25) -> tuple[Rows, set[int]]:
    """A random DAG under a random numbering (so ids say nothing of the order), and a marking."""
    n = draw(st.integers(1, max_vehicles))
    label = draw(st.permutations(range(1, n + 1)))  # label[k]: id of the k-th in a topo order
    rows: list[tuple[int, ...]] = [()] * n
    for k in range(1, n):
        earlier = st.lists(st.integers(0, k - 1), max_size=min(4, k), unique=True)
        rows[label[k] - 1] = tuple(label[j] for j in draw(earlier))
    marked = set(draw(st.lists(st.integers(1, n), max_size=n)))
    return tuple(rows), marked


def upstream_by_search(rows: Rows, marked: set[int]) -> list[list[int]]:
    """The quadratic definition: from every vehicle, follow "senses" links to the end."""
    out = []
    for v in range(1, len(rows) + 1):
        seen: set[int] = set()
        stack = list(rows[v - 1])
        while stack:
            j = stack.pop()
            if j not in seen:
                seen.add(j)
                stack.extend(rows[j - 1])
        out.append(sorted(seen & marked))
    return out


@given(relabelled_dags())
def test_marked_upstream_matches_a_search_from_every_vehicle(case):
    rows, marked = case
    assert [list(u) for u in marked_upstream(rows, marked)] == upstream_by_search(rows, marked)


def test_marked_upstream_on_the_paper_string_and_a_cycle():
    string = ((), (1,), (2,), (3,), (4,))
    assert marked_upstream(string, {2, 4, 99}) == ((), (), (2,), (2,), (2, 4))
    with pytest.raises(GraphError, match="cycle 2 -> 3 -> 2"):
        marked_upstream(((), (3,), (2,)), {1})


def strict_json(text: str) -> dict:
    """Parse as JSON proper: NaN and Infinity are not JSON."""

    def refuse(constant: str) -> None:
        raise ValueError(f"{constant} in summary.json")

    return json.loads(text, parse_constant=refuse)


def test_summary_of_a_run_that_went_non_finite_is_json_with_nulls_and_the_reason(tmp_path):
    stiff = scenario_from_dict(
        {"duration": 10.0, "n_vehicles": 3, "vehicle": {"inertia_pitch": 1e-6}}
    ).override(faults=[{"vehicle": 2, "time": 0.0}])
    result = simulate(stiff)
    assert result.status == "nan_value"
    # As if its last record held the state that went non-finite (the kernel stops before).
    state, target = result.traces.state.copy(), result.traces.target.copy()
    state[-1, 1, :3] = [float("nan"), float("inf"), float("nan")]
    target[-1, 1] = float("nan")
    traces = dataclasses.replace(result.traces, state=state, target=target)
    broken = dataclasses.replace(result, traces=traces, _cache={})
    summary = broken.summary()
    text = json.dumps(summary, allow_nan=False)  # raises on NaN or inf
    assert strict_json(text)["faulty_vehicles"]["2"]["final_position_m"] == [None] * 3
    note = summary["non_finite"]
    assert f"vehicle {result.nan_vehicle} stopped being finite" in note["reason"]
    assert "faulty_vehicles.2.final_position_m[0]" in note["fields"]
    assert "faulty_vehicles.2.distance_from_law_m" in note["fields"]
    # Three coordinates, the distance from its law and to the nearest vehicle (the spacing
    # statistics start at 60 s, after this run).
    assert "faulty_vehicles.2.nearest_vehicle_m" in note["fields"]
    assert note["count"] == len(note["fields"]) == 5
    # And the folder of the real run: summary.json is strict JSON, exit 3 from the CLI aside.
    result.save(tmp_path / "o")
    written = strict_json((tmp_path / "o" / "summary.json").read_text())
    assert written["status"] == "nan_value" and written["nan"]["vehicle"] == result.nan_vehicle


def test_a_complete_run_has_no_non_finite_note():
    scenario = load_scenario("paper").override(n_vehicles=3, duration=20.0, faults=[])
    summary = simulate(scenario).summary()
    assert "non_finite" not in summary
    strict_json(json.dumps(summary, allow_nan=False))
