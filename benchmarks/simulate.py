"""Benchmark of the fleet simulator: compile time, wall time, cost per vehicle-step.

Run ``python benchmarks/simulate.py`` (``--quick`` for fewer repetitions, ``--json PATH`` to
write the figures). It prints:

* the kernel's compile time in a fresh process, with an empty Numba cache
  (``NUMBA_CACHE_DIR`` set to a new temporary folder: "cold"), and its load time from the
  cache that first process wrote ("cached"): the time ``simulate`` spends in
  ``simulation.compile_loop`` before it starts the loop's clock (on two free cores, a forked
  child compiles a share of the stages);
* the wall time of the paper scenario without its detectors (the simulator alone: 9 vehicles,
  300 s, Table 1 noise, its faults) and with them, best of
  5 warm runs (``--quick``: 2), and ns per vehicle-step (vehicles × RK4 steps);
* the same for 100 and 1000 vehicles (``record_interval = 1 s``; 1000 vehicles fly 30 s, so
  without the paper's faults at 150 s), best of 3 runs (``--quick``: 1), to show the cost is
  linear in the number of vehicles;
* the plain-NumPy reference on the paper's 9 vehicles over 10 s, extrapolated per vehicle-step,
  and the speed-up.

The times are the kernel's own (``SimulationResult.wall_time_s``, packing excluded) and, for
the reference, its loop; both on one core. A benchmark, not a test: nothing here asserts.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from formation_dfd.oracle.numpy_loop import simulate_reference
from formation_dfd.scenarios import load_scenario
from formation_dfd.scenarios.schema import Scenario, n_steps
from formation_dfd.simulation.engine import prepare, simulate

SEED = 0

# Run in a fresh interpreter: time the first call and a warm one, and within the first the
# compilation (or cache load) that simulate does before it starts the loop's clock.
_COMPILE_PROBE = """
import json, time
t0 = time.perf_counter()
from formation_dfd.scenarios import load_scenario
from formation_dfd.simulation import engine, kernel
t1 = time.perf_counter()
spent = []


def timed(compile_function):
    def timed_compile(*args):
        start = time.perf_counter()
        compile_function(*args)
        spent.append(time.perf_counter() - start)

    return timed_compile


# engine.compile_loop (shared with a forked child where a core is free), or in sources from
# before it, engine.compile_for
name = "compile_loop" if hasattr(engine, "compile_loop") else "compile_for"
setattr(engine, name, timed(getattr(engine, name)))
scenario = load_scenario("paper").override(duration=1.0, faults=[])
t2 = time.perf_counter()
engine.simulate(scenario, seed=0)
t3 = time.perf_counter()
engine.simulate(scenario, seed=0)
t4 = time.perf_counter()
stats = kernel.simulate_kernel.stats
print(json.dumps({
    "import_s": t1 - t0,
    "first_call_s": t3 - t2,
    "warm_call_s": t4 - t3,
    "compile_s": spent[0],
    "cache_hits": sum(stats.cache_hits.values()),
    "cache_misses": sum(stats.cache_misses.values()),
}))
"""


def probe_compile(cache_dir: str) -> dict[str, Any]:
    """Run the compile probe in a fresh process with ``NUMBA_CACHE_DIR=cache_dir``."""
    env = {**os.environ, "NUMBA_CACHE_DIR": cache_dir}
    out = subprocess.run(
        [sys.executable, "-c", _COMPILE_PROBE], env=env, capture_output=True, text=True, check=True
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def time_kernel(scenario: Scenario, repeats: int) -> dict[str, Any]:
    """Best kernel wall time of ``repeats`` warm runs, and ns per vehicle-step."""
    times = []
    status = "complete"
    for _ in range(repeats):
        result = simulate(scenario, seed=SEED)
        times.append(result.wall_time_s)
        status = result.status
    vehicle_steps = scenario.n_vehicles * n_steps(scenario)
    best = min(times)
    return {
        "n_vehicles": scenario.n_vehicles,
        "duration_s": scenario.duration,
        "repeats": repeats,
        "best_s": best,
        "ns_per_vehicle_step": best / vehicle_steps * 1e9,
        "status": status,
    }


def time_reference(scenario: Scenario, repeats: int) -> dict[str, Any]:
    """Best wall time of the NumPy reference's loop, and ns per vehicle-step."""
    inputs = prepare(scenario)
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        simulate_reference(inputs, SEED)
        times.append(time.perf_counter() - start)
    best = min(times)
    return {
        "n_vehicles": scenario.n_vehicles,
        "duration_s": scenario.duration,
        "repeats": repeats,
        "best_s": best,
        "ns_per_vehicle_step": best / (scenario.n_vehicles * n_steps(scenario)) * 1e9,
    }


def run(quick: bool = False) -> dict[str, Any]:
    """All the figures, as a dict (what ``--json`` writes)."""
    repeats = 2 if quick else 5
    with tempfile.TemporaryDirectory(prefix="numba-cache-") as cache_dir:
        cold = probe_compile(cache_dir)
        cached = probe_compile(cache_dir)

    with_detectors = load_scenario("paper")
    # The simulator alone (benchmarks/detection.py times the detectors against it).
    paper = with_detectors.override(detection={"enabled": False})
    simulate(paper.override(duration=1.0, faults=[]), seed=SEED)  # warm-up: compile or load
    simulate(with_detectors.override(duration=1.0, faults=[]), seed=SEED)
    fleets = {
        "paper_9": paper,
        # The IMU's cost: six normal draws and the check per vehicle-step (docs/model.md 5.1).
        "paper_9_no_imu": paper.override(sensors={"imu": {"enabled": False}}),
        "paper_9_detectors": with_detectors,
        # The GLR's cost: an O(M) update of every onset's sums per slot-step (D14).
        "paper_9_detectors_rms": with_detectors.override(
            detection={"evaluation": "rms", "thresholds": "calibrated"}
        ),
        "fleet_100": paper.override(n_vehicles=100, record_interval=1.0),
        "fleet_1000": paper.override(
            n_vehicles=1000, record_interval=1.0, duration=30.0, faults=[]
        ),
    }
    kernel = {
        name: time_kernel(s, repeats if name.startswith("paper_9") else max(1, repeats - 2))
        for name, s in fleets.items()
    }
    ref_scenario = paper.override(duration=10.0, faults=[])
    reference = time_reference(ref_scenario, 1 if quick else 3)
    reference["extrapolated_paper_s"] = (
        reference["ns_per_vehicle_step"] * 1e-9 * paper.n_vehicles * n_steps(paper)
    )
    reference["speedup"] = (
        reference["ns_per_vehicle_step"] / kernel["paper_9"]["ns_per_vehicle_step"]
    )
    return {
        "python": sys.version.split()[0],
        "quick": quick,
        "compile": {"cold": cold, "cached": cached},
        "kernel": kernel,
        "reference": reference,
    }


def report(fig: dict[str, Any]) -> str:
    """The figures as a readable table."""
    lines = []
    cold, cached = fig["compile"]["cold"], fig["compile"]["cached"]
    lines.append("Kernel compile or cache load (fresh process; the loop's clock excludes it)")
    lines.append(f"  {'':28s} {'first call':>11s} {'warm call':>10s} {'compile/load':>13s}  cache")
    for label, c in (("cold (empty NUMBA_CACHE_DIR)", cold), ("cached (second process)", cached)):
        lines.append(
            f"  {label:28s} {c['first_call_s']:10.2f}s {c['warm_call_s']:9.3f}s "
            f"{c['compile_s']:12.2f}s  hits {c['cache_hits']}, misses {c['cache_misses']}"
        )
    lines.append(f"  (import of the package: {cold['import_s']:.2f} s, not included)")
    lines.append("")
    lines.append("Kernel wall time (best of warm runs, seed 0)")
    lines.append(
        f"  {'run':34s} {'vehicles':>8s} {'steps':>7s} {'runs':>4s} {'best':>9s} "
        f"{'ns/veh-step':>11s}  status"
    )
    labels = {
        "paper_9": "paper, the simulator alone",
        "paper_9_no_imu": "paper, the simulator, no IMU",
        "paper_9_detectors": "paper with its 8 detectors (GLR)",
        "paper_9_detectors_rms": "the same, rms window instead",
        "fleet_100": "paper, 100 vehicles, rec 1 s",
        "fleet_1000": "paper, 1000 veh, 30 s, no faults",
    }
    for name, k in fig["kernel"].items():
        steps = round(k["duration_s"] / 0.01)
        lines.append(
            f"  {labels[name]:34s} {k['n_vehicles']:8d} {steps:7d} {k['repeats']:4d} "
            f"{k['best_s']:8.3f}s {k['ns_per_vehicle_step']:11.1f}  {k['status']}"
        )
    base = fig["kernel"]["paper_9"]["ns_per_vehicle_step"]
    ratios = ", ".join(
        f"{k['n_vehicles']}: {k['ns_per_vehicle_step'] / base:.2f}" for k in fig["kernel"].values()
    )
    lines.append(f"  cost per vehicle-step relative to 9 vehicles (1.00 = linear): {ratios}")
    lines.append("")
    r = fig["reference"]
    lines.append(
        f"NumPy reference: {r['n_vehicles']} vehicles, {r['duration_s']:.0f} s (no faults: "
        f"they fall at 150 s), best of {r['repeats']}"
    )
    lines.append(
        f"  {r['best_s']:.2f} s = {r['ns_per_vehicle_step']:.0f} ns/vehicle-step; "
        f"extrapolated to the 300 s paper run: {r['extrapolated_paper_s']:.0f} s; "
        f"the kernel is {r['speedup']:.0f}x faster"
    )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repetitions")
    parser.add_argument("--json", type=Path, metavar="PATH", help="write the figures as JSON")
    args = parser.parse_args(argv)
    figures = run(quick=args.quick)
    print(report(figures))
    if args.json is not None:
        args.json.write_text(json.dumps(figures, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
