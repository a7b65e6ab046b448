"""The sensing graph: validation, constructors, changes of links, queries and arrays."""

from __future__ import annotations

import itertools
import re

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from formation_dfd.errors import GraphError
from formation_dfd.formation import FormationGraph

Rows = tuple[tuple[int, ...], ...]


@st.composite
def dag_rows(draw: st.DrawFn, max_vehicles: int = 12) -> Rows:
    """Rows of a random valid DAG with leader 1: each follower senses lower ids only."""
    n = draw(st.integers(1, max_vehicles))
    rows: list[tuple[int, ...]] = [()]
    for i in range(2, n + 1):
        preds = st.lists(st.integers(1, i - 1), min_size=1, max_size=min(4, i - 1), unique=True)
        rows.append(tuple(draw(preds)))
    return tuple(rows)


def longest_chain(rows: Rows, vehicle: int) -> int:
    """Links on the longest chain from ``vehicle`` to a vehicle that senses none (brute force)."""
    return max((1 + longest_chain(rows, j) for j in rows[vehicle - 1]), default=0)


# --------------------------------------------------------------------- the paper's string


def test_string_of_nine() -> None:
    g = FormationGraph.string(9)
    assert g.predecessors == ((), (1,), (2,), (3,), (4,), (5,), (6,), (7,), (8,))
    assert str(g) == "2<-1, 3<-2, 4<-3, 5<-4, 6<-5, 7<-6, 8<-7, 9<-8"
    assert g.topological_order() == tuple(range(1, 10))
    assert [g.depth(v) for v in range(1, 10)] == list(range(9))
    assert g.successors(4) == (5,)
    assert g.successors(9) == ()
    assert g.predecessors_of(1) == ()
    assert g.edges()[:2] == ((2, 1), (3, 2))


def test_lone_leader() -> None:
    g = FormationGraph.string(1)
    links, gains = g.to_arrays()
    assert links.tolist() == [[-1]]
    assert gains.tolist() == [[0.0]]
    assert g.depth(1) == 0
    assert "leader" in str(g)


def test_graph_is_frozen_hashable_and_compares_by_value() -> None:
    g = FormationGraph.string(3)
    assert g == FormationGraph(3, [[], [1], [2]])  # lists are normalised to tuples
    assert hash(g) == hash(FormationGraph.string(3))
    with pytest.raises(AttributeError):
        g.n_vehicles = 4  # type: ignore[misc]


# --------------------------------------------------------------------- random DAGs


@given(dag_rows())
def test_random_dags_are_accepted_and_round_trip(rows: Rows) -> None:
    n = len(rows)
    g = FormationGraph(n, rows)
    assert g.predecessors == rows

    links, gains = g.to_arrays()
    assert links.dtype == np.int64
    assert gains.dtype == np.float64
    assert links.shape == gains.shape == (n, max(1, *map(len, rows)))
    back = tuple(tuple(int(j) + 1 for j in row if j >= 0) for row in links)
    assert back == rows
    assert np.all((links >= 0) == (gains > 0))  # gains exactly where links are
    for i, row in enumerate(rows[1:], start=1):
        assert np.all(gains[i, : len(row)] == 1.0 / len(row))
    assert np.allclose(gains.sum(axis=1)[1:], 1.0)
    assert gains[0].sum() == 0.0

    wide_links, wide_gains = g.to_arrays(max_links=6)
    assert wide_links.shape == (n, 6)
    assert np.array_equal(wide_links[:, : links.shape[1]], links)
    assert np.all(wide_links[:, links.shape[1] :] == -1)
    assert np.all(wide_gains[:, links.shape[1] :] == 0.0)

    assert FormationGraph.from_edges(n, g.edges()) == g
    assert FormationGraph.from_mapping(n, {v: row for v, row in enumerate(rows, 1)}) == g


@given(dag_rows())
def test_topological_order_and_depth(rows: Rows) -> None:
    g = FormationGraph(len(rows), rows)
    order = g.topological_order()
    assert sorted(order) == list(range(1, len(rows) + 1))
    place = {v: k for k, v in enumerate(order)}
    for follower, sensed in g.edges():
        assert place[sensed] < place[follower]
    for v in range(1, len(rows) + 1):
        assert g.depth(v) == longest_chain(rows, v)
        assert g.successors(v) == tuple(i for i, row in enumerate(rows, 1) if v in row)


@given(dag_rows(), st.randoms(use_true_random=False))
def test_relabelled_dags_with_any_leader_are_accepted(rows: Rows, random) -> None:
    n = len(rows)
    new_id = list(range(1, n + 1))
    random.shuffle(new_id)
    relabelled: list[tuple[int, ...]] = [()] * n
    for v, row in enumerate(rows, 1):
        relabelled[new_id[v - 1] - 1] = tuple(new_id[j - 1] for j in row)
    g = FormationGraph(n, tuple(relabelled), leader=new_id[0])
    assert g.topological_order()[0] == g.leader
    for v in range(1, n + 1):
        assert g.depth(new_id[v - 1]) == longest_chain(rows, v)


@given(dag_rows(), st.data())
def test_back_edge_closing_a_cycle_is_refused_naming_the_cycle(rows: Rows, data) -> None:
    n = len(rows)
    # Walk "senses" links down from some vehicle; any follower met on the way, made to sense
    # the start, closes a cycle.
    top = data.draw(st.integers(1, n))
    chain = [top]
    while rows[chain[-1] - 1]:
        chain.append(data.draw(st.sampled_from(rows[chain[-1] - 1])))
    followers = [v for v in chain[1:] if v != 1]
    if not followers:
        return
    low = data.draw(st.sampled_from(followers))
    bad = list(rows)
    bad[low - 1] = (*rows[low - 1], top)

    with pytest.raises(GraphError, match="cycle") as caught:
        FormationGraph(n, tuple(bad))
    message = str(caught.value)
    assert "upstream" in message  # the fix
    cycle = [int(v) for v in re.search(r"cycle ((?:\d+ -> )+\d+)", message).group(1).split(" -> ")]
    assert cycle[0] == cycle[-1]
    assert len(set(cycle[:-1])) == len(cycle) - 1  # a simple cycle
    hops = list(itertools.pairwise(cycle))
    assert all(j in bad[i - 1] for i, j in hops)  # each vehicle senses the next
    assert (low, top) in hops  # every new cycle goes through the new link


def test_two_vehicle_cycle_message() -> None:
    with pytest.raises(GraphError) as caught:
        FormationGraph(4, ((), (1,), (4,), (3,)))
    assert "sensing graph has a cycle 3 -> 4 -> 3" in str(caught.value)


# --------------------------------------------------------------------- refused graphs


@given(dag_rows(), st.data())
def test_self_link_is_refused_naming_the_vehicle(rows: Rows, data) -> None:
    if len(rows) < 2:
        return
    v = data.draw(st.integers(2, len(rows)))
    bad = list(rows)
    bad[v - 1] = (*rows[v - 1], v)
    with pytest.raises(GraphError, match=rf"^vehicle {v} senses itself; remove {v}"):
        FormationGraph(len(rows), tuple(bad))


@given(dag_rows(), st.data())
def test_unknown_id_is_refused_naming_it(rows: Rows, data) -> None:
    n = len(rows)
    if n < 2:
        return
    v = data.draw(st.integers(2, n))
    unknown = data.draw(st.integers(n + 1, n + 50) | st.integers(-50, 0))
    bad = list(rows)
    bad[v - 1] = (*rows[v - 1], unknown)
    with pytest.raises(GraphError) as caught:
        FormationGraph(n, tuple(bad))
    assert str(caught.value) == (
        f"vehicle {v} senses vehicle {unknown}, which is unknown: vehicles are numbered 1..{n}"
    )


@given(dag_rows(), st.data())
def test_orphan_follower_is_refused_naming_it(rows: Rows, data) -> None:
    if len(rows) < 2:
        return
    v = data.draw(st.integers(2, len(rows)))
    bad = list(rows)
    bad[v - 1] = ()
    with pytest.raises(GraphError) as caught:
        FormationGraph(len(rows), tuple(bad))
    assert str(caught.value) == f"follower {v} senses no vehicle; give it at least one predecessor"


@pytest.mark.parametrize(
    ("n", "rows", "leader", "message"),
    [
        (2, ((2,), (1,)), 1, r"^the leader \(vehicle 1\) must sense no vehicle, but senses 2;"),
        (3, ((), (1, 1), (2,)), 1, r"^vehicle 2 senses vehicle 1 twice; list each"),
        (0, (), 1, r"at least one vehicle; n_vehicles is 0, make it >= 1"),
        (2.0, ((), (1,)), 1, r"n_vehicles must be an integer"),
        (3, ((), (1,)), 1, r"predecessors has 2 rows for 3 vehicles; give one row per vehicle"),
        (3, ((), (1,), (2,)), 4, r"^leader 4 is unknown: vehicles are numbered 1..3$"),
        (3, ((), 1, (2,)), 1, r"predecessors of vehicle 2 must be a sequence.*write \(1,\)"),
        (3, ((), (1.0,), (2,)), 1, r"vehicle 2 senses 1.0, which is not a vehicle id"),
        (3, ((), (True,), (2,)), 1, r"vehicle 2 senses True, which is not a vehicle id"),
        (3, ((), (), (2,)), 2, r"^follower 1 senses no vehicle"),
    ],
)
def test_invalid_graphs_are_refused(n, rows, leader, message) -> None:
    with pytest.raises(GraphError, match=message):
        FormationGraph(n, rows, leader=leader)


def test_graph_error_is_a_value_error() -> None:
    with pytest.raises(ValueError, match="senses itself"):
        FormationGraph(2, ((), (2,)))


# --------------------------------------------------------------------- constructors


def test_from_mapping_defaults_missing_followers_to_the_string() -> None:
    g = FormationGraph.from_mapping(5, {4: [2, 3]})
    assert g.predecessors == ((), (1,), (2,), (2, 3), (4,))
    assert str(g) == "2<-1, 3<-2, 4<-2, 4<-3, 5<-4"
    assert FormationGraph.from_mapping(3, {}) == FormationGraph.string(3)


def test_from_mapping_with_another_leader() -> None:
    g = FormationGraph.from_mapping(3, {1: [2], 2: []}, leader=2)
    assert g.predecessors == ((2,), (), (2,))
    assert g.topological_order() == (2, 1, 3)
    with pytest.raises(GraphError, match="follower 1 senses no vehicle"):
        FormationGraph.from_mapping(3, {}, leader=2)


def test_from_mapping_refuses_unknown_keys() -> None:
    with pytest.raises(GraphError, match=r"vehicle 12 \(a key of the mapping\) is unknown: .*1..9"):
        FormationGraph.from_mapping(9, {12: [1]})


def test_from_edges() -> None:
    g = FormationGraph.from_edges(4, [(3, 1), (2, 1), (4, 3), (4, 2)])
    assert g.predecessors == ((), (1,), (1,), (3, 2))
    with pytest.raises(GraphError, match=r"^follower 4 senses no vehicle"):
        FormationGraph.from_edges(4, [(2, 1), (3, 2)])
    with pytest.raises(GraphError, match=r"vehicle 5 \(follower of edge \(5, 1\)\) is unknown"):
        FormationGraph.from_edges(4, [(5, 1)])
    with pytest.raises(GraphError, match="is not a pair"):
        FormationGraph.from_edges(4, [(2, 1, 0)])
    with pytest.raises(GraphError, match="vehicle 2 senses vehicle 1 twice"):
        FormationGraph.from_edges(3, [(2, 1), (3, 2), (2, 1)])


# --------------------------------------------------------------------- changes of links


@pytest.mark.parametrize("k", range(3, 10))
def test_bypass_on_the_string_makes_k_sense_k_minus_2(k: int) -> None:
    string = FormationGraph.string(9)
    g = string.bypass(k - 1)
    assert g.predecessors_of(k) == (k - 2,)
    assert g.successors(k - 1) == ()
    assert g.predecessors_of(k - 1) == (k - 2,)  # the faulty vehicle keeps its own link
    others = [v for v in range(1, 10) if v != k]
    assert all(g.predecessors_of(v) == string.predecessors_of(v) for v in others)
    assert g == string.relink(k, [k - 2])  # the paper's recovery, written both ways


def test_bypass_replaces_in_place_and_keeps_links_once() -> None:
    g = FormationGraph.from_mapping(5, {4: [3, 2], 5: [2, 4]})
    assert g.bypass(3).predecessors_of(4) == (2,)  # 3 -> its predecessor 2, already there
    assert g.bypass(4).predecessors_of(5) == (2, 3)
    assert g.bypass(2).predecessors == ((), (1,), (1,), (3, 1), (1, 4))


def test_bypass_refuses_the_leader() -> None:
    with pytest.raises(GraphError, match=r"^cannot bypass the leader \(vehicle 1\)"):
        FormationGraph.string(9).bypass(1)
    with pytest.raises(GraphError, match="vehicle 10 is unknown"):
        FormationGraph.string(9).bypass(10)


@given(dag_rows(), st.data())
def test_bypass_of_any_follower(rows: Rows, data) -> None:
    n = len(rows)
    if n < 2:
        return
    f = data.draw(st.integers(2, n))
    g = FormationGraph(n, rows).bypass(f)
    assert g.successors(f) == ()
    for v, row in enumerate(rows, 1):
        new = g.predecessors_of(v)
        if f in row:
            assert set(new) == (set(row) - {f}) | set(rows[f - 1])
            assert len(new) == len(set(new))
        else:
            assert new == row


def test_relink_is_validated_and_leaves_the_original() -> None:
    g = FormationGraph.string(5)
    assert g.relink(5, [1, 3]).predecessors_of(5) == (1, 3)
    assert g.predecessors_of(5) == (4,)
    with pytest.raises(GraphError, match="cycle 2 -> 4 -> 3 -> 2"):
        g.relink(2, [4])
    with pytest.raises(GraphError, match=r"^follower 3 senses no vehicle"):
        g.relink(3, [])
    with pytest.raises(GraphError, match="must sense no vehicle"):
        g.relink(1, [2])
    with pytest.raises(GraphError, match="vehicle 6 is unknown"):
        g.relink(6, [1])


# --------------------------------------------------------------------- arrays


def test_to_arrays_of_a_mixed_graph() -> None:
    g = FormationGraph.from_mapping(4, {3: [2, 1], 4: [1, 2, 3]})
    links, gains = g.to_arrays()
    assert links.tolist() == [[-1, -1, -1], [0, -1, -1], [1, 0, -1], [0, 1, 2]]
    assert np.allclose(gains, [[0, 0, 0], [1, 0, 0], [0.5, 0.5, 0], [1 / 3, 1 / 3, 1 / 3]])


def test_to_arrays_refuses_too_few_columns() -> None:
    g = FormationGraph.from_mapping(4, {4: [1, 2, 3]})
    with pytest.raises(GraphError, match=r"max_links = 2 is too small: vehicle 4 senses 3 veh"):
        g.to_arrays(max_links=2)
    with pytest.raises(GraphError, match="max_links must be an integer"):
        g.to_arrays(max_links=3.0)  # type: ignore[arg-type]
