"""Benchmark of the onboard detectors in the loop (issue 7, "What to measure and show").

Run ``python3 benchmarks/detection.py`` (``--quick`` for a short look, ``--json PATH`` to write
every figure, ``--workers N`` processes, default the core count). It prints:

1. the paper experiment (scenario ``paper``, seed 0): who detected whom and when, false alarms
   by cause, in the paper's window [t_f, t_f + τ) and over the whole run, the recoveries, and
   the spacing errors at t = 175 s and 260 s;
2. hardover faults on every watched vehicle (1-8 in the string; vehicle 9 with vehicle 8
   watching it, watch-only), random motor and fault time, on the square and the circle:
   detection delay median and worst, misses, false alarms by cause;
3. motor-off, 50 % loss-of-effectiveness and lock-in-place faults, the same way;
4. fault-free runs over noise seeds 0.. on the square and on the circle, with the exact onboard
   model and with the two model errors of ``ONBOARD_ERRORS``: alarms (every one is false), by
   cause, and the largest fault-free rms over the threshold;
5. the cost: the paper run with the detectors against the same run without them, and with the
   residue alone (``detection.plan_check = false``), best of 5, interleaved.

Seeds: faults runs use seeds 0..; the calibrated thresholds of ``formation-dfd thresholds``
use seeds from 1,000,000, so the false-alarm figures here are not their calibration data.
A benchmark, not a test: nothing here asserts.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np

ONBOARD_ERRORS = {
    "moderate": {"mass_error": 0.02, "drag_error": -0.1, "motor_gain_error": 0.05},
    "severe": {"mass_error": 0.1, "drag_error": -0.2, "motor_gain_error": 0.05},
}
"""Onboard model errors of item 7: each vehicle believes itself 2 % (10 %) heavier, with 10 %
(20 %) less drag and 5 % stronger motors than it is. The ALTAV's buoyancy carries 82 % of its
weight, so a 10 % mass error is a 55 % error in the net weight the feed-forward and the hover
trim divide by: "severe" is a stress case."""

FAULT_WINDOW = (60.0, 250.0)  # s: fault times drawn uniformly here (after the settling)


def _scenario(
    trajectory: str,
    faults: list,
    onboard: dict | None,
    watch: dict | None = None,
    thresholds: str | None = None,
):
    from formation_dfd.scenarios import load_scenario

    sc = load_scenario("paper")
    changes: dict[str, Any] = {"faults": faults, "trajectory": {"kind": trajectory}}
    if onboard:
        changes["onboard_model"] = onboard
    detection: dict[str, Any] = {}
    if watch:
        detection["watch"] = watch
    if thresholds:
        detection["thresholds"] = thresholds
    if detection:
        changes["detection"] = detection
    return sc.override(**changes)


def one_run(job: dict) -> dict:
    """Fly one job; the figures of its summary that the tables need."""
    from formation_dfd import simulate

    sc = _scenario(
        job["trajectory"],
        job["faults"],
        job.get("onboard"),
        job.get("watch"),
        job.get("thresholds"),
    )
    result = simulate(sc, seed=job["seed"])
    s = result.summary()
    d = s["detection"]
    rms = result.traces.rms
    t = result.time
    onset = min((f["time"] for f in job["faults"]), default=math.inf)
    before = t < onset
    # Largest fault-free rms relative to the slot's threshold, before any fault.
    thr = result.traces.threshold[..., None]
    ratio = rms / thr
    peak_ratio = float(np.nanmax(ratio[before])) if before.any() else math.nan
    return {
        **{k: job[k] for k in ("trajectory", "seed", "label")},
        "faulty": [f["vehicle"] for f in job["faults"]],
        "detections": d["detections"],
        "missed": [m["vehicle"] for m in d["missed"]],
        "false": [(a["watcher"], a["watched"], a["time_s"], a["cause"]) for a in d["false_alarms"]],
        "peak_ratio": peak_ratio,
        "wall_s": result.wall_time_s,
    }


def _fault_jobs(kind: str, runs: int, rng: np.random.Generator, extra: dict | None = None):
    jobs = []
    for trajectory in ("square", "circle"):
        for r in range(runs):
            vehicle = 1 + r % 9
            fault = {
                "vehicle": vehicle,
                "motor": int(rng.integers(1, 5)),
                "time": round(float(rng.uniform(*FAULT_WINDOW)), 2),
                "kind": kind,
                **(extra or {}),
            }
            jobs.append(
                {
                    "label": kind,
                    "trajectory": trajectory,
                    "seed": r,
                    "faults": [fault],
                    # Nobody follows the last vehicle: its predecessor watches it (watch-only).
                    "watch": {"8": [7, 9]} if vehicle == 9 else None,
                }
            )
    return jobs


def _delays(rows: list[dict]) -> dict[str, Any]:
    delays, missed, by_cause = [], 0, {}
    for row in rows:
        v = row["faulty"][0]
        found = row["detections"].get(str(v))
        if found is None:
            missed += 1
        else:
            delays.append(found["delay_s"])
        for *_, cause in row["false"]:
            by_cause[cause] = by_cause.get(cause, 0) + 1
    return {
        "runs": len(rows),
        "detected": len(delays),
        "missed": missed,
        "median_delay_s": statistics.median(delays) if delays else None,
        "worst_delay_s": max(delays) if delays else None,
        "within_2s": sum(d <= 2.0 for d in delays),
        "false_alarms_by_cause": by_cause,
    }


def paper_experiment(thresholds: str | None = None) -> dict[str, Any]:
    from formation_dfd import simulate
    from formation_dfd.scenarios import load_scenario

    sc = load_scenario("paper")
    if thresholds:
        sc = sc.override(detection={"thresholds": thresholds})
    result = simulate(sc, seed=0)
    s = result.summary()
    d = s["detection"]
    tau = result.scenario.detection.window
    t_f = 150.0
    in_window = [a for a in d["false_alarms"] if t_f <= a["time_s"] < t_f + tau]
    healthy_watchers = {4, 5, 8, 9}
    err = result.spacing_error()
    spacing = {}
    for t_s in (175.0, 260.0):
        k = int(np.argmin(np.abs(result.time - t_s)))
        spacing[str(t_s)] = {str(v): round(float(err[k, v - 1]), 3) for v in (3, 4, 5, 7, 8, 9)}
    return {
        "detections": d["detections"],
        "false_alarms": d["false_alarms"],
        "alarms_in_4589": [a for a in d["alarms"] if a["watcher"] in healthy_watchers],
        "false_in_paper_window": in_window,
        "recoveries": d["recoveries"],
        "spacing_error_m": spacing,
        "closest_approach": s["closest_approach"],
    }


def speed(repeats: int) -> dict[str, float]:
    from formation_dfd import simulate
    from formation_dfd.scenarios import load_scenario

    sc = load_scenario("paper")
    off = sc.override(detection={"enabled": False})
    residue_only = sc.override(detection={"plan_check": False})
    runs = {"with_s": sc, "without_s": off, "residue_only_s": residue_only}
    for scenario in runs.values():
        simulate(scenario)
    best = {key: math.inf for key in runs}
    for _ in range(repeats):  # interleaved: the three see the same load
        for key, scenario in runs.items():
            best[key] = min(best[key], simulate(scenario).wall_time_s)
    return {**best, "ratio": best["with_s"] / best["without_s"]}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a few runs of each kind")
    parser.add_argument("--runs", type=int, help="hardover runs per path (default 54)")
    parser.add_argument("--seeds", type=int, help="fault-free seeds per path (default 100)")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--json", help="write every figure to this file")
    parser.add_argument(
        "--thresholds",
        help="threshold rule or file for every run (default: the scenario's, analytic)",
    )
    args = parser.parse_args(argv)
    runs = args.runs or (9 if args.quick else 54)
    seeds = args.seeds or (5 if args.quick else 100)
    other_runs = max(9, runs // 3)
    rng = np.random.default_rng(2026)
    jobs = _fault_jobs("hardover", runs, rng)
    jobs += _fault_jobs("motor_off", other_runs, rng)
    jobs += _fault_jobs("loss_of_effectiveness", other_runs, rng, {"effectiveness": 0.5})
    jobs += _fault_jobs("lock_in_place", other_runs, rng)
    models = (("exact", None), *ONBOARD_ERRORS.items())
    for trajectory in ("square", "circle"):
        for name, onboard in models:
            jobs += [
                {
                    "label": f"fault-free, {name} model",
                    "trajectory": trajectory,
                    "seed": s,
                    "faults": [],
                    "onboard": onboard,
                }
                for s in range(seeds)
            ]
    for job in jobs:
        job["thresholds"] = args.thresholds
    start = time.perf_counter()
    rows = []
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        for i, row in enumerate(pool.map(one_run, jobs, chunksize=4), start=1):
            rows.append(row)
            if i % 20 == 0 or i == len(jobs):
                rate = i / (time.perf_counter() - start)
                print(f"\r{i}/{len(jobs)} runs, {rate:.1f}/s", end="", file=sys.stderr)
    print(file=sys.stderr)
    out: dict[str, Any] = {
        "thresholds": args.thresholds or "the scenario's (analytic)",
        "paper": paper_experiment(args.thresholds),
        "speed": speed(2 if args.quick else 5),
    }
    for label in ("hardover", "motor_off", "loss_of_effectiveness", "lock_in_place"):
        for trajectory in ("square", "circle"):
            sel = [r for r in rows if r["label"] == label and r["trajectory"] == trajectory]
            out[f"{label} / {trajectory}"] = _delays(sel)
            if label == "hardover":
                by_vehicle: dict[str, list[float]] = {}
                for r in sel:
                    found = r["detections"].get(str(r["faulty"][0]))
                    if found:
                        by_vehicle.setdefault(str(r["faulty"][0]), []).append(found["delay_s"])
                out[f"{label} / {trajectory}"]["worst_delay_by_vehicle_s"] = {
                    v: round(max(d), 2) for v, d in sorted(by_vehicle.items())
                }
    for trajectory in ("square", "circle"):
        for name, _ in models:
            label = f"fault-free, {name} model"
            sel = [r for r in rows if r["label"] == label and r["trajectory"] == trajectory]
            causes: dict[str, int] = {}
            for r in sel:
                for *_, cause in r["false"]:
                    causes[cause] = causes.get(cause, 0) + 1
            out[f"{label} / {trajectory}"] = {
                "runs": len(sel),
                "runs_with_alarm": sum(bool(r["false"]) for r in sel),
                "alarms_by_cause": causes,
                "largest_rms_over_threshold": max(r["peak_ratio"] for r in sel),
            }
    out["wall_s"] = time.perf_counter() - start
    _print(out)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)
    return 0


def _print(out: dict[str, Any]) -> None:
    p = out["paper"]
    print("paper experiment (seed 0)")
    for v, d in sorted(p["detections"].items()):
        print(f"  vehicle {v}: detected by {d['detected_by']} after {d['delay_s']:.2f} s")
    false = [(a["watcher"], a["watched"], a["time_s"], a["cause"]) for a in p["false_alarms"]]
    print(f"  false alarms: {false}")
    print(f"  alarms raised by 4, 5, 8, 9: {len(p['alarms_in_4589'])} over the whole run")
    print(f"  false alarms in [t_f, t_f + tau): {len(p['false_in_paper_window'])}")
    rec = [
        (r["vehicle"], r["time_s"], r["dropped"], r["follows"], r["outcome"])
        for r in p["recoveries"]
    ]
    print(f"  recoveries: {rec}")
    print(f"  spacing error (m): {p['spacing_error_m']}")
    print(f"  closest approach: {p['closest_approach']}")
    s = out["speed"]
    print(
        f"speed: paper run {s['with_s']:.3f} s with detectors, {s['without_s']:.3f} s without "
        f"({s['ratio']:.2f}x); {s['residue_only_s']:.3f} s with the residue alone (no plan "
        "channel)"
    )
    for key, value in out.items():
        if " / " in key:
            print(f"{key}: {value}")
    print(f"campaign wall time {out['wall_s']:.0f} s")


if __name__ == "__main__":
    sys.exit(main())
