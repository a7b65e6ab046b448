"""Cost of the streaming detector per sample (issue 17, item 5).

Run ``python3 benchmarks/streaming.py`` (``--vehicles N``, ``--seconds S``, ``--rate HZ``). A
string of N vehicles (vehicle 1 leads, each follower watches its predecessor) fed as a
companion computer would feed it: at each tick of the rate, every vehicle's own position
(``FleetDetector.update``) and every follower's relative measurement of its predecessor
(``update_relative``), on the detectors' 0.01 s step, with the packaged design and analytic
thresholds. It prints the wall time per update call (µs, the mean over the run and the best of
three runs), per tick for the whole fleet, and the share of one core that 100 Hz takes.
The positions are a straight 1 m/s flight with 1 cm of noise: the cost does not depend on them.
``--plan`` gives the formation a plan (a 100 m square at 1 m/s, the flight along its first leg),
so that every pair runs the plan channel beside the residue; ``--template`` also gives each
pair a fault-free template of 1 m bins (onboard.plan_template; its values do not change the
cost), as the peer flights' detectors run.
A benchmark, not a test: nothing here asserts.
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vehicles", type=int, default=10)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--rate", type=float, default=100.0, help="samples per second (Hz)")
    ap.add_argument("--plan", action="store_true", help="run the plan channel too")
    ap.add_argument("--template", action="store_true", help="with --plan: and a template")
    args = ap.parse_args()

    from formation_dfd.onboard.plan_template import PlanTemplate
    from formation_dfd.onboard.stream import FleetDetector, StreamingDetector
    from formation_dfd.scenarios.schema import trajectory_from_dict
    from formation_dfd.telemetry.formation_file import Formation
    from formation_dfd.workflows.detect import formation_detectors

    n = args.vehicles
    square = trajectory_from_dict({"kind": "square", "side": 100.0, "speed": 1.0})
    follows = {v: (v - 1,) for v in range(2, n + 1)}
    plan = Formation("benchmark", n, follows, plan=square if args.plan else None)
    dt = 0.01
    tables = formation_detectors(plan, dt=dt)
    rng = np.random.default_rng(0)
    bins = 400
    template = None
    if args.template:
        mean = 0.1 * rng.standard_normal((bins, 2))
        template = PlanTemplate(1.0, 400.0, True, mean, np.ones(bins, np.int64), 0 * mean)
    ticks = int(args.seconds * args.rate)
    times = np.arange(ticks) / args.rate
    x = times[:, None] - np.arange(n)[None, :] * 1.0  # 1 m/s along x, 1 m apart
    noise = 0.01 * rng.standard_normal((ticks, n, 2))

    def fly() -> tuple[float, int]:
        watchers = {
            w: StreamingDetector(
                {w - 1: tables.pair_detector(w, w - 1, plan_template=template)}, dt
            )
            for w in range(2, n + 1)
        }
        fleet = FleetDetector(watchers)
        calls = 0
        start = time.perf_counter()
        for k, t in enumerate(times):
            for v in range(1, n + 1):
                fleet.update(t, v, (x[k, v - 1] + noise[k, v - 1, 0], noise[k, v - 1, 1]))
                calls += 1
            for w in range(2, n + 1):
                rel = (x[k, w - 2] - x[k, w - 1], 0.0)
                fleet.update_relative(t, w, w - 1, rel)
                calls += 1
        return time.perf_counter() - start, calls

    fly()  # the first run pays for the compiled step's first call
    runs = [fly() for _ in range(3)]
    wall, calls = min(runs)
    per_call = wall / calls * 1e6
    per_tick = wall / ticks * 1e6
    what = (
        "residue" + (" + plan channel" if args.plan else "") + (" + template" if template else "")
    )
    print(f"{n} vehicles, {args.seconds:g} s at {args.rate:g} Hz: {ticks} ticks, {calls} calls")
    print(f"  detectors: {what}")
    print(f"  per update call: {per_call:.1f} µs (best of 3 runs; mean over the run)")
    print(f"  per tick, whole fleet: {per_tick:.0f} µs")
    print(f"  one core's share at {args.rate:g} Hz: {per_tick * args.rate / 1e4:.1f} %")


if __name__ == "__main__":
    main()
