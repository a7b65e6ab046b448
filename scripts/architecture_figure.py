"""Draw docs/figures/architecture.png: the rooms in their layers, from the code's imports.

    python scripts/architecture_figure.py     # architecture.{json,dot,png,svg} (needs Graphviz)

Each box is a room of ``formation_dfd`` (a subpackage, or a module of the foundation), each row
a layer of :data:`formation_dfd.layers.LAYERS`, bottom first, laid out by Graphviz's ``dot``.
The arrows are the transitive
reduction of the room graph read by :func:`formation_dfd.layers.import_graph`: an arrow a -> b
is drawn only when no longer path a -> ... -> b implies it, so that the picture shows the
structure rather than every one of the links. ``architecture.json`` lists every room link and
the drawn ones; ``tests/test_architecture_figure.py`` fails when the code's graph no longer
matches it, so the figure cannot go stale unnoticed.
"""

from __future__ import annotations

import itertools
import json
import shutil
import subprocess
import sys
from pathlib import Path

from formation_dfd import layers

OUT = Path(__file__).resolve().parents[1] / "docs" / "figures"


def room_links() -> dict[str, list[str]]:
    """Room -> the rooms it imports (sorted), from the code."""
    rooms = layers.room_graph(layers.import_graph())
    return {a: sorted(links) for a, links in sorted(rooms.items())}


def transitive_reduction(links: dict[str, list[str]]) -> dict[str, list[str]]:
    """The arrows of a DAG that no longer path implies."""

    def reach(start: str) -> set[str]:
        seen: set[str] = set()
        todo = list(links.get(start, ()))
        while todo:
            v = todo.pop()
            if v not in seen:
                seen.add(v)
                todo.extend(links.get(v, ()))
        return seen

    far = {a: set().union(*(reach(b) for b in bs)) if bs else set() for a, bs in links.items()}
    return {a: [b for b in bs if b not in far[a]] for a, bs in links.items()}


def document() -> dict[str, object]:
    links = room_links()
    return {
        "layers": [{"name": layer.name, "rooms": dict(layer.rooms)} for layer in layers.LAYERS],
        "links": links,
        "drawn": transitive_reduction(links),
    }


def dot_source(doc: dict[str, object]) -> str:
    """The layers as Graphviz DOT: one row (``rank=same``) per layer, bottom first."""
    rows = doc["layers"]
    foundation = set(rows[0]["rooms"])
    lines = [
        "digraph formation_dfd {",
        '  graph [rankdir=TB, nodesep=0.25, ranksep=0.45, fontname="Helvetica", fontsize=12,',
        '         label="formation_dfd: rooms in layers, read from the imports\\n'
        "arrows: the transitive reduction of the room links, without those into the "
        'foundation, which every room may use", labelloc=t];',
        '  node [shape=box, style="rounded,filled", fillcolor=white, fontname="Helvetica",',
        "        fontsize=11, height=0.35];",
        '  edge [color="#4c72b0", arrowsize=0.6];',
    ]
    for i, row in enumerate(rows):
        lines.append(f"  subgraph cluster_{i} {{")
        fill = "#f2f2f2" if i % 2 else "#fafafa"
        lines.append(
            f'    label="{row["name"]}"; labeljust=l; style=filled; color="{fill}"; '
            f'fillcolor="{fill}"; fontcolor="#555555"; fontsize=10;'
        )
        names = list(row["rooms"])
        for name in names:
            label = "formation_dfd" if name == layers.FRONT_DOOR else name
            lines.append(f'    "{name}" [label="{label}"];')
        lines.append("    {rank=same; " + " ".join(f'"{n}";' for n in names) + "}")
        lines.append("  }")
    # Invisible arrows keep the layers stacked in their order, whatever the real arrows do.
    for lower, upper in itertools.pairwise(rows):
        lines.append(
            f'  "{next(iter(upper["rooms"]))}" -> "{next(iter(lower["rooms"]))}" '
            "[style=invis, weight=10];"
        )
    for a, targets in doc["drawn"].items():
        for b in targets:
            if b in foundation and a not in foundation:
                continue
            lines.append(f'  "{a}" -> "{b}";')
    lines.append("}")
    return "\n".join(lines) + "\n"


def draw(doc: dict[str, object], stem: Path) -> None:
    """PNG and SVG of :func:`dot_source` by Graphviz's ``dot`` (Debian: apt-get install
    graphviz)."""
    dot = shutil.which("dot")
    if dot is None:
        sys.exit("architecture_figure.py: Graphviz's dot is needed: apt-get install graphviz")
    source = dot_source(doc)
    stem.with_suffix(".dot").write_text(source, encoding="utf-8")
    for fmt in ("png", "svg"):
        subprocess.run(
            [dot, f"-T{fmt}", "-Gdpi=96", "-o", str(stem.with_suffix(f".{fmt}"))],
            input=source.encode(),
            check=True,
        )


def main() -> int:
    doc = document()
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "architecture.json").write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    draw(doc, OUT / "architecture")
    print(f"wrote {OUT / 'architecture.png'} and architecture.json", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
