"""Benchmark of the campaign engine: runs per minute of the paper scenario on Dask.

Run ``python benchmarks/campaign.py`` (``--runs N``, default 240; ``--quick``: 80). It runs
the paper experiment (Sec. IV: 9 vehicles, 300 s, hardovers on vehicles 2 and 6 in the same
run at 150 s, detection and recovery on, as paper-mc's paper part) as a campaign of N runs (N
seeds) on a local cluster of 1 worker, then of 2 (one per core of the development machine),
each into a fresh folder, and prints per cluster:

* the steady throughput, runs/min: the runs recorded after every worker's first batch over
  the time since (the cluster's start and each worker's first load of the compiled loop
  excluded);
* the wall time of the whole call (cluster start-up, submission and shutdown included) and
  its runs/min;

then the 2-worker cluster's speed-up over the 1-worker one (issue 8 aims at >= 1.85x on 2
cores). A benchmark, not a test: nothing here asserts.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

from formation_dfd.campaigns.runner import default_workers, run_campaign
from formation_dfd.campaigns.spec import runs, spec_from_dict
from formation_dfd.campaigns.worker import run_one


def paper_campaign(n_runs: int):
    """The paper experiment, both hardovers in each run (vehicles 2 and 6 at 150 s), n_runs
    runs."""
    return spec_from_dict(
        {
            "name": "benchmark",
            "scenario": "paper",
            "seeds": {"count": max(1, n_runs), "first_seed": 0},
            "faulty": [[2, 6]],
            "fault_time": [150.0],
            "fault_kind": ["hardover"],
        },
        source="benchmark",
    )


def measure(spec, workers: int, batch: int) -> dict[str, float]:
    """One campaign on a fresh local cluster of ``workers``: throughput and wall time."""
    marks: list[tuple[int, float]] = []
    with tempfile.TemporaryDirectory() as folder:
        outcome = run_campaign(
            spec,
            Path(folder) / "out",
            workers=workers,
            batch=batch,
            progress=lambda done, failed, total, elapsed: marks.append((done, elapsed)),
            export=False,
        )
    # Steady state: from the moment every worker has delivered a batch (each has loaded the
    # loop) to the last batch.
    steady = marks[min(len(marks) - 1, workers)]
    done = marks[-1][0] - steady[0]
    span = marks[-1][1] - steady[1]
    return {
        "workers": workers,
        "runs": outcome.recorded,
        "steady_runs_per_min": 60.0 * done / span if span > 0 else float("nan"),
        "wall_s": outcome.wall_s,
        "wall_runs_per_min": 60.0 * outcome.recorded / outcome.wall_s,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=None, help="runs per cluster (default 240)")
    parser.add_argument("--quick", action="store_true", help="80 runs per cluster")
    parser.add_argument("--batch", type=int, default=8, help="runs per Dask task (default 8)")
    parser.add_argument("--json", type=Path, default=None, help="also write the figures here")
    args = parser.parse_args(argv)
    n_runs = args.runs or (80 if args.quick else 240)
    spec = paper_campaign(n_runs)
    run_one(runs(spec)[0])  # the compiled loop into Numba's cache (the workers load it)
    print(
        f"paper experiment, {len(runs(spec))} runs per cluster, batches of {args.batch}, "
        f"{default_workers()} cores",
        flush=True,
    )
    results = []
    for workers in (1, 2):
        r = measure(spec, workers, args.batch)
        results.append(r)
        print(
            f"  {workers} worker{'s' if workers > 1 else ' '}: {r['steady_runs_per_min']:7.0f} "
            f"runs/min steady, {r['wall_s']:6.1f} s wall for {r['runs']} runs "
            f"({r['wall_runs_per_min']:.0f} runs/min with start-up)",
            flush=True,
        )
    one, two = results
    speedup = two["steady_runs_per_min"] / one["steady_runs_per_min"]
    wall_speedup = one["wall_s"] / two["wall_s"]
    print(f"  speed-up of 2 workers over 1: {speedup:.2f}x steady, {wall_speedup:.2f}x wall")
    if args.json is not None:
        doc = {"clusters": results, "speedup_steady": speedup, "speedup_wall": wall_speedup}
        args.json.write_text(json.dumps(doc, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
