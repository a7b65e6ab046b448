"""Regenerate the packaged design, ``src/formation_dfd/data/design_paper.json``.

It is ``formation-dfd design`` with its defaults (the paper's polytopes, followers and leader,
the detectors' fault-sensitive choice of docs/design.md S6): about 30 s on one core.

    PYTHONPATH=src python3 scripts/packaged_design.py             # rewrite the packaged file
    PYTHONPATH=src python3 scripts/packaged_design.py --check     # compare, write nothing
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
from pathlib import Path

from formation_dfd.cli import main as cli_main
from formation_dfd.designs.design_file import PACKAGED_DESIGN


def _matrices(doc: dict) -> dict:
    return {
        label: d[d["chosen"]]["filter"] for label, d in doc["designs"].items() if d.get("chosen")
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="compare with the packaged file")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "design"
        code = cli_main(["design", "--out", str(out)])
        if code:
            return code
        fresh = out / "design.json"
        if args.check:
            new = _matrices(json.loads(fresh.read_text()))
            old = _matrices(json.loads(PACKAGED_DESIGN.read_text()))
            same = new == old
            print("packaged design matches" if same else "packaged design differs")
            return 0 if same else 1
        shutil.copyfile(fresh, PACKAGED_DESIGN)
    print(f"wrote {PACKAGED_DESIGN}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
