"""Benchmark of ``formation-dfd paper``: wall time stage by stage, cold and warm, and the report.

Run ``python benchmarks/paper.py`` (``--out DIR`` to keep the folder; default a temporary
one). It runs the chain three times into one folder: cold (an empty folder, every stage
built), warm (every stage reused) and forced (``--force``: every stage rebuilt over the earlier
folder), and prints each stage's seconds per run and the report's size. The compiled loop is
loaded (or compiled, ~20 s the first time on a machine) before any clock starts. A benchmark,
not a test: nothing here asserts.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path


def _run(out: Path, force: bool) -> tuple[dict, float]:
    from formation_dfd.report.paper import reproduce_paper

    start = time.perf_counter()
    outcomes = reproduce_paper(out, force=force)
    return outcomes, time.perf_counter() - start


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, help="the report's folder (default: temporary)")
    args = parser.parse_args(argv)
    from formation_dfd.scenarios import load_scenario
    from formation_dfd.simulation import simulate

    # compile (or load) the loop before any clock starts
    simulate(load_scenario("paper").override(duration=1.0, faults=[], relinks=[]))
    with tempfile.TemporaryDirectory() as tmp:
        out = args.out or Path(tmp) / "paper"
        runs = {
            "cold": _run(out, force=False),
            "warm": _run(out, force=False),
            "forced": _run(out, force=True),
        }
        size = (out / "report.html").stat().st_size
    names = list(runs["cold"][0])
    width = max(len(n) for n in names)
    print(f"formation-dfd paper, {len(names)} stages (s)")
    print(f"{'stage':<{width}}  " + "  ".join(f"{k:>7}" for k in runs))
    for name in names:
        cells = "  ".join(f"{runs[k][0][name].seconds:7.2f}" for k in runs)
        print(f"{name:<{width}}  {cells}")
    print(f"{'total':<{width}}  " + "  ".join(f"{runs[k][1]:7.2f}" for k in runs))
    print(f"report.html: {size / 1e6:.2f} MB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
