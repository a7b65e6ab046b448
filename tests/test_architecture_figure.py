"""docs/figures/architecture.* is drawn from the code's imports as they are now.

The figure is made by ``python scripts/architecture_figure.py`` (Graphviz), which also writes
``architecture.json``: every room link and the drawn ones. When the code's graph changes, this
test fails until the figure is drawn again, so the picture in docs/architecture.md cannot go
stale unnoticed.
"""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "architecture_figure.py"
FIGURES = ROOT / "docs" / "figures"


def _script():
    spec = importlib.util.spec_from_file_location("architecture_figure", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_figure_shows_the_code_as_it_is():
    saved = json.loads((FIGURES / "architecture.json").read_text(encoding="utf-8"))
    assert saved == _script().document(), (
        "the rooms or their links changed: run python scripts/architecture_figure.py"
    )
    for suffix in (".png", ".svg", ".dot"):
        assert (FIGURES / f"architecture{suffix}").stat().st_size > 0


def test_the_drawn_arrows_imply_every_link():
    # The transitive reduction keeps reachability: every room link is a path of drawn arrows.
    doc = _script().document()
    drawn = doc["drawn"]

    def reach(start):
        seen, todo = set(), list(drawn.get(start, ()))
        while todo:
            v = todo.pop()
            if v not in seen:
                seen.add(v)
                todo.extend(drawn.get(v, ()))
        return seen

    for a, targets in doc["links"].items():
        assert set(targets) <= reach(a), a
    assert sum(map(len, drawn.values())) < sum(map(len, doc["links"].values()))
