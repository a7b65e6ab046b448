"""The rooms stay in layers with no cycle (formation_dfd.layers): read from the code's imports.

Every ``import`` counts, function-level ones included, plus the lazy exports' ``_ORIGINS``
tables; imports under ``if TYPE_CHECKING:`` never run and do not count. The checker itself is
tried on small packages written here, and its cycle finder against plain reachability.
"""

from __future__ import annotations

import textwrap
from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st

from formation_dfd import layers

GRAPH = layers.import_graph()


def _arrows_within(component: list[str], graph: dict[str, set[str]]) -> list[str]:
    members = set(component)
    return [f"{a} -> {b}" for a in component for b in sorted(graph.get(a, ())) if b in members]


def test_no_room_imports_a_room_above_it():
    bad = layers.upward_imports(GRAPH)
    assert not bad, "imports that point up a layer (move the code, or the import):\n" + "\n".join(
        f"  {a} ({layers.room_of(a)}) -> {b} ({layers.room_of(b)})" for a, b in bad
    )


def test_no_cycle_between_modules():
    found = layers.cycles(GRAPH)
    assert not found, "module cycles, with the arrows that close them:\n" + "\n".join(
        "  " + "; ".join(_arrows_within(c, GRAPH)) for c in found
    )


def test_no_cycle_between_rooms():
    rooms = layers.room_graph(GRAPH)
    found = layers.cycles({a: set(links) for a, links in rooms.items()})
    lines = []
    for component in found:
        for a in component:
            for b in component:
                for src, dst in rooms.get(a, {}).get(b, []):
                    lines.append(f"  {a} -> {b}: {src} -> {dst}")
    assert not found, "room cycles, with the arrows that close them:\n" + "\n".join(lines)


def test_every_room_has_its_place_in_the_layers():
    declared = {room for layer in layers.LAYERS for room in layer.rooms}
    present = {layers.room_of(m) for m in GRAPH}
    assert present - declared == set(), "rooms missing from layers.LAYERS"
    assert declared - present == set(), "rooms in layers.LAYERS that no longer exist"


def test_the_command_line_is_imported_by_no_domain_room():
    into_cli = sorted(
        (a, b)
        for a, targets in GRAPH.items()
        for b in targets
        if layers.room_of(b) == "cli" and layers.room_of(a) not in ("cli", "api")
    )
    assert into_cli == []


def test_the_onboard_room_needs_neither_python_control_nor_the_simulator():
    onboard = {m: t for m, t in GRAPH.items() if layers.room_of(m) == "onboard"}
    assert onboard, "no onboard room"
    rooms = {layers.room_of(t) for targets in onboard.values() for t in targets}
    # The plan channel reads the mission plan with the leaves' own compiled functions (the
    # projection onto the path, the plan's windowed velocity): leaves that import only NumPy,
    # Numba and these three.
    assert rooms <= {"onboard", "errors", "compiled", "guidance", "trajectories", "strict_types"}


# ------------------------------------------------------------------ the checker itself
def _package(tmp_path: Path, files: dict[str, str]) -> Path:
    root = tmp_path / "formation_dfd"
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(textwrap.dedent(text))
    for folder in {p.parent for p in root.rglob("*.py")} | {root}:
        (folder / "__init__.py").touch()
    return root


def test_function_level_imports_count_and_type_checking_ones_do_not(tmp_path):
    root = _package(
        tmp_path,
        {
            "onboard/chain.py": """
                from typing import TYPE_CHECKING
                if TYPE_CHECKING:
                    from formation_dfd.simulation.engine import simulate
                def f():
                    from formation_dfd.errors import ModelError
                """,
            "simulation/engine.py": "from formation_dfd.onboard import chain\n",
            "errors.py": "",
        },
    )
    graph = layers.import_graph(root)
    assert graph["formation_dfd.onboard.chain"] == {"formation_dfd.errors"}
    assert graph["formation_dfd.simulation.engine"] == {"formation_dfd.onboard.chain"}
    assert layers.upward_imports(graph) == []
    assert layers.cycles(graph) == []


def test_an_upward_import_and_the_cycle_it_closes_are_found(tmp_path):
    root = _package(
        tmp_path,
        {
            "onboard/chain.py": """
                def f():
                    from formation_dfd.simulation import engine
                """,
            "simulation/engine.py": "from formation_dfd.onboard.chain import f\n",
        },
    )
    graph = layers.import_graph(root)
    assert layers.upward_imports(graph) == [
        ("formation_dfd.onboard.chain", "formation_dfd.simulation.engine")
    ]
    assert layers.cycles(graph) == [
        ["formation_dfd.onboard.chain", "formation_dfd.simulation.engine"]
    ]


def test_lazy_exports_and_relative_imports_are_arrows(tmp_path):
    root = _package(
        tmp_path,
        {
            "__init__.py": '_ORIGINS = {"simulate": "formation_dfd.simulation.engine"}\n',
            "simulation/engine.py": "from . import kernel\nfrom .kernel import step\n",
            "simulation/kernel.py": "from ..results import result\n",
            "results/result.py": "",
        },
    )
    graph = layers.import_graph(root)
    assert graph["formation_dfd"] == {"formation_dfd.simulation.engine"}
    assert graph["formation_dfd.simulation.engine"] == {"formation_dfd.simulation.kernel"}
    assert graph["formation_dfd.simulation.kernel"] == {"formation_dfd.results.result"}
    # results sits below simulation: no arrow points up.
    assert layers.upward_imports(graph) == []


def test_a_room_that_no_layer_holds_is_reported(tmp_path):
    root = _package(
        tmp_path,
        {"helpers.py": "", "onboard/chain.py": "from formation_dfd import helpers\n"},
    )
    assert layers.upward_imports(layers.import_graph(root)) == [
        ("formation_dfd.onboard.chain", "formation_dfd.helpers")
    ]


def _reach(graph: dict[int, set[int]], start: int) -> set[int]:
    seen, todo = set(), [start]
    while todo:
        for w in graph.get(todo.pop(), ()):
            if w not in seen:
                seen.add(w)
                todo.append(w)
    return seen


@settings(max_examples=200, deadline=None)
@given(st.dictionaries(st.integers(0, 11), st.sets(st.integers(0, 11), max_size=4), max_size=12))
def test_the_cycle_finder_agrees_with_plain_reachability(graph):
    # u and v share a component iff each reaches the other: the definition, computed apart.
    nodes = set(graph) | {v for vs in graph.values() for v in vs}
    reach = {u: _reach(graph, u) for u in nodes}
    expected = set()
    for u in nodes:
        component = frozenset(v for v in nodes if v == u or (v in reach[u] and u in reach[v]))
        if len(component) > 1:
            expected.add(component)
    as_text = {str(k): {str(v) for v in vs} for k, vs in graph.items()}
    got = {frozenset(int(v) for v in c) for c in layers.cycles(as_text)}
    assert got == expected
