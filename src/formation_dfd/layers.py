"""The package's rooms, their order, and the import graph that must respect it.

A room is a top-level subpackage of ``formation_dfd`` (``onboard``, ``simulation``, ...) or a
top-level module of the foundation (``errors``, ``compiled``, ...); ``formation_dfd/__init__.py``
is the front door (``api``). The rooms are stacked in :data:`LAYERS`, bottom first, and a
module may import only from its own room, from a room of a lower layer, or from a room listed
before its own in the same layer. In one sentence: the foundation, the physical parts of the
system, what flies on board, the files a detector is given, what a run produced, what a run is
asked, the simulator and its NumPy oracle, the offline analysis and a peer simulator's flights,
campaigns, figures, one function per job, the paper's report, the command line, and the front
door on top.

:func:`import_graph` reads the graph from the code as a reader would: every ``import`` and
``from ... import``, function-level ones included, those under ``if TYPE_CHECKING:`` left out
(they never run), plus the modules that a package's lazy exports (``_ORIGINS`` tables, PEP 562)
import on first use. ``tests/test_layers.py`` fails on any arrow that points up a layer and on
any cycle, between rooms or between modules; ``scripts/architecture_figure.py`` draws the
layers from the same graph (``docs/architecture.md``).

This module imports nothing from the package and nothing but the standard library.
"""

from __future__ import annotations

import ast
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

__all__ = [
    "LAYERS",
    "Layer",
    "cycles",
    "import_graph",
    "layer_of",
    "room_graph",
    "room_of",
    "upward_imports",
]

PACKAGE = "formation_dfd"
FRONT_DOOR = "api"  # the room of formation_dfd/__init__.py


@dataclass(frozen=True)
class Layer:
    """One layer: its name, its rooms (in the order they may import each other) and what they
    hold, one line per room."""

    name: str
    rooms: Mapping[str, str]


LAYERS: tuple[Layer, ...] = (
    Layer(
        "foundation",
        {
            "errors": "the package's exceptions, each with the exit status of its command",
            "strict_types": "type checks for the compiled kernels' arguments",
            "versions": "the package's version (one source) and the numerical libraries'",
            "lazy_exports": "public names imported on first use (PEP 562)",
            "interrupts": "SIGINT and SIGTERM as exceptions; sections that must not be cut",
            "compiled": "the one Numba decorator and its package-stamped cache",
            "forking": "a share of a long job done by a forked child, on a second core",
            "layers": "this order of the rooms, and the import graph that must keep it",
        },
    ),
    Layer(
        "physical parts",
        {
            "vehicle": "the 6-DOF ALTAV rigid body, Eq. (A1)",
            "autopilot": "PID autopilot, motor mixing, saturations, Eq. (A2)",
            "guidance": "leader and follower guidance laws, Eqs. (A3), (A4)",
            "sensors": "GPS, sonar, tilt, compass, relative range and bearing (Table 1)",
            "navigation": "the onboard navigation filters (steady-state Kalman)",
            "faults": "actuator faults: hardover, motor off, lock, loss of effectiveness, ...",
            "trajectories": "reference paths: square, circle, waypoints",
            "formation": "the sensing graph: any DAG, links that change mid-run",
        },
    ),
    Layer(
        "on board",
        {
            "onboard": "what a vehicle runs in flight to detect and recover: the observer's "
            "chain of Eqs. (13)-(15) discretised, residue, rms window, alarm, re-link",
        },
    ),
    Layer(
        "detector files",
        {
            "designs": "design.json and thresholds.json: what a detector is given, read and "
            "written",
        },
    ),
    Layer(
        "run data",
        {"results": "what a run produced: traces, summary, alarms, folders written whole"},
    ),
    Layer(
        "scenarios",
        {
            "scenarios": "what a run is asked: the TOML schema (pydantic), built-in scenarios",
            "telemetry": "flight logs in: the tidy table of samples, checked row by row, fed "
            "to the streaming detectors; the formation file, its plan in the scenario's schema",
        },
    ),
    Layer(
        "simulator",
        {
            "simulation": "prepared inputs, the compiled fleet loop (RK4), detector tables",
            "oracle": "the plain NumPy loop the tests and the benchmark hold the kernel to",
        },
    ),
    Layer(
        "analysis",
        {
            "detection": "detectability offline: first-order example, residue figures, "
            "team bounds, Eqs. (4)-(12), (19), (24)-(27)",
            "identification": "the fit of Eq. (1) per vehicle from fault-free flights",
            "synthesis": "robust observers by the LMIs of Prop. 1 (cvxpy, Clarabel), certified",
            "peer": "a peer simulator's flights: strings of RotorPy quadrotors, rotor faults, "
            "their telemetry and truth",
        },
    ),
    Layer(
        "campaigns",
        {"campaigns": "Monte Carlo on Dask, SQLite store, calibration, statistics"},
    ),
    Layer("figures", {"plots": "every figure, drawn from data"}),
    Layer(
        "jobs",
        {"workflows": "one function per job of the command line: compute, draw, write"},
    ),
    Layer("report", {"report": "the paper end to end: cached stages, table, report.html"}),
    Layer("command line", {"cli": "one module per command: options, one-line errors"}),
    Layer("front door", {FRONT_DOOR: "formation_dfd's public names, imported on first use"}),
)


def _rank() -> dict[str, tuple[int, int]]:
    return {room: (i, j) for i, layer in enumerate(LAYERS) for j, room in enumerate(layer.rooms)}


def room_of(module: str) -> str:
    """The room of a module (``formation_dfd.onboard.chain`` -> ``onboard``)."""
    parts = module.split(".")
    return FRONT_DOOR if len(parts) == 1 else parts[1]


def layer_of(room: str) -> str:
    """The name of the layer that holds ``room``; KeyError if it is in none."""
    for layer in LAYERS:
        if room in layer.rooms:
            return layer.name
    raise KeyError(room)


def _module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _imported(tree: ast.Module, module: str, is_package: bool, known: set[str]) -> set[str]:
    """The package's modules that ``tree`` imports, at any depth, TYPE_CHECKING left out."""
    out: set[str] = set()
    package = PACKAGE

    def add(name: str) -> None:
        # The longest known prefix: ``formation_dfd.onboard.chain.discrete_chain`` -> the module.
        while name and name not in known:
            name = name.rpartition(".")[0]
        if name:
            out.add(name)

    def visit(node: ast.AST) -> None:
        if isinstance(node, ast.If) and _is_type_checking(node.test):
            for child in node.orelse:
                visit(child)
            return
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name == package or alias.name.startswith(package + "."):
                    add(alias.name)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module.split(".") if is_package else module.split(".")[:-1]
                base = base[: len(base) - (node.level - 1)]
                source = ".".join(base + ([node.module] if node.module else []))
            else:
                source = node.module or ""
            if source == package or source.startswith(package + "."):
                for alias in node.names:
                    add(f"{source}.{alias.name}")
        elif isinstance(node, ast.Assign | ast.AnnAssign):
            # A lazy-export table: {"name": "formation_dfd.module", ...} imported on first use.
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            if any(isinstance(t, ast.Name) and t.id == "_ORIGINS" for t in targets):
                value = node.value
                if isinstance(value, ast.Dict):
                    for v in value.values:
                        if isinstance(v, ast.Constant) and isinstance(v.value, str):
                            add(v.value)
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(tree)
    out.discard(module)
    return out


def import_graph(package_dir: str | Path | None = None) -> dict[str, set[str]]:
    """Module -> the package's modules it imports (see the module docstring for what counts).

    Parameters
    ----------
    package_dir : path, optional
        The folder of a package named ``formation_dfd`` (default: this one).
    """
    root = Path(__file__).resolve().parent if package_dir is None else Path(package_dir)
    files = {_module_name(p, root): p for p in sorted(root.rglob("*.py"))}
    known = set(files)
    return {
        name: _imported(
            ast.parse(path.read_text(encoding="utf-8"), filename=str(path)),
            name,
            path.name == "__init__.py",
            known,
        )
        for name, path in files.items()
    }


def room_graph(graph: Mapping[str, Iterable[str]]) -> dict[str, dict[str, list[tuple[str, str]]]]:
    """Room -> room it imports -> the (module, module) arrows that make the link."""
    out: dict[str, dict[str, list[tuple[str, str]]]] = {}
    for src, targets in graph.items():
        for dst in targets:
            a, b = room_of(src), room_of(dst)
            if a != b:
                out.setdefault(a, {}).setdefault(b, []).append((src, dst))
    for links in out.values():
        for arrows in links.values():
            arrows.sort()
    return out


def cycles(graph: Mapping[str, Iterable[str]]) -> list[list[str]]:
    """The strongly connected components of more than one node (Tarjan), each sorted."""
    nodes = sorted(set(graph) | {v for vs in graph.values() for v in vs})
    edges = {n: sorted(graph.get(n, ())) for n in nodes}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    counter = 0
    for start in nodes:
        if start in index:
            continue
        # Iterative DFS: (node, iterator position) frames.
        work = [(start, 0)]
        while work:
            node, i = work.pop()
            if i == 0:
                index[node] = low[node] = counter
                counter += 1
                stack.append(node)
                on_stack.add(node)
            successors = edges[node]
            if i < len(successors):
                work.append((node, i + 1))
                nxt = successors[i]
                if nxt not in index:
                    work.append((nxt, 0))
                elif nxt in on_stack:
                    low[node] = min(low[node], index[nxt])
                continue
            if low[node] == index[node]:
                component = []
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    component.append(w)
                    if w == node:
                        break
                if len(component) > 1:
                    found.append(sorted(component))
            if work:
                parent = work[-1][0]
                low[parent] = min(low[parent], low[node])
    return sorted(found)


def upward_imports(graph: Mapping[str, Iterable[str]]) -> list[tuple[str, str]]:
    """The (module, module) arrows from a room to one above it (or to an undeclared room)."""
    rank = _rank()
    bad = []
    for src, targets in graph.items():
        for dst in targets:
            a, b = room_of(src), room_of(dst)
            if a == b:
                continue
            if a not in rank or b not in rank or rank[b] > rank[a]:
                bad.append((src, dst))
    return sorted(bad)
