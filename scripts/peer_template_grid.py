"""The plan channel's template bins and corner allowance, chosen on tuning flights.

For each (bin, ratio) of a grid, writes the formation file with ``[detection] plan_template =
bin`` (0: none), ``plan_corner_threshold = ratio × plan_threshold`` and the leader's watchers'
in the defaults' proportion (0.8/0.6), calibrates with ``formation-dfd thresholds --telemetry``
on the calibration flights at the asked false-alarm rate, detects the tuning flights, and
prints per setting the calibrated J_v and J_c, each tuning flight's first alarm about its
faulty vehicle (s after the onset its ``truth.json`` gives) and their median. The rule
(docs/telemetry.md, "The fault-free template"): the lowest median, ties to the lowest J_v.

    python scripts/peer_template_grid.py --calibration cal1 cal2 cal3 \\
        --tuning hardover tv31 tv32 tv33 tv34 --formation F --design D --out DIR \\
        [--bins 0.25 0.5 1.0] [--ratios 4 2 1.5]

The folders are flights of ``examples/rotorpy_string.py`` (``telemetry.csv``, ``truth.json``).
"""

from __future__ import annotations

import argparse
import itertools
import json
import statistics
from dataclasses import replace
from pathlib import Path

from formation_dfd.scenarios import load_scenario
from formation_dfd.telemetry.formation_file import Formation, formation_text, read_formation
from formation_dfd.workflows.detect import detect_telemetry
from formation_dfd.workflows.telemetry_thresholds import calibrate_from_telemetry

LEADER_RATIO = 0.8 / 0.6  # the defaults' plan_leader_corner_threshold / plan_corner_threshold


def onset(folder: Path) -> tuple[int, float]:
    """The faulty vehicle and the onset (s) of a peer flight."""
    (fault,) = json.loads((folder / "truth.json").read_text())["flight"]["faults"]
    return int(fault["vehicle"]), float(fault["time"])


def formation_with(base: Formation, bin_m: float, ratio: float, j_v: float) -> str:
    """``base`` with the template's bins and the corner allowance set, as a formation file."""
    detection = {
        **base.detection,
        "plan_corner_threshold": ratio * j_v,
        "plan_leader_corner_threshold": ratio * j_v * LEADER_RATIO,
    }
    return formation_text(replace(base, detection=detection, plan_template_m=bin_m))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calibration", nargs="+", type=Path, required=True)
    parser.add_argument("--tuning", nargs="+", type=Path, required=True)
    parser.add_argument("--formation", type=Path, required=True)
    parser.add_argument("--design", required=True)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--false-alarm-rate", type=float, default=0.01)
    parser.add_argument("--bins", nargs="+", type=float, default=[0.25, 0.5, 1.0])
    parser.add_argument("--ratios", nargs="+", type=float, default=[4.0, 2.0, 1.5])
    args = parser.parse_args()

    j_v = load_scenario("paper").detection.plan_threshold
    base = read_formation(args.formation)
    args.out.mkdir(parents=True, exist_ok=True)
    cal = [str(f / "telemetry.csv") for f in args.calibration]
    faulty = {str(f / "telemetry.csv"): onset(f) for f in args.tuning}
    rows = []
    for bin_m, ratio in itertools.product(args.bins, args.ratios):
        tag = f"bin{bin_m:g}_jc{ratio:g}"
        formation = args.out / f"{tag}.toml"
        formation.write_text(formation_with(base, bin_m, ratio, j_v), encoding="utf-8")
        thresholds = args.out / f"thresholds_{tag}"
        done = calibrate_from_telemetry(
            cal,
            formation,
            false_alarm_rate=args.false_alarm_rate,
            design=args.design,
            out=thresholds,
        )
        plan = done.document["plan"]
        found = detect_telemetry(
            list(faulty),
            formation,
            design=args.design,
            thresholds=thresholds / "thresholds.json",
        )
        delays = {}
        for a in found.alarms:
            vehicle, t0 = faulty[a["log"]]
            if a["watched"] == vehicle and a["time_s"] >= t0:
                delays[a["log"]] = min(delays.get(a["log"], float("inf")), a["time_s"] - t0)
        each = [delays.get(log, float("inf")) for log in faulty]
        median = statistics.median(each)
        rows.append((median, plan["threshold_m_s"], tag))
        shown = " ".join(f"{d:.2f}" for d in each)
        print(
            f"{tag:>14}: J_v {plan['threshold_m_s']:.3f}  J_c {plan['corner_threshold_m_s']:.3f}"
            f" m/s  delays {shown} s  median {median:.2f} s",
            flush=True,
        )
    best = min(rows)
    print(f"chosen (lowest median, then lowest J_v): {best[2]}")


if __name__ == "__main__":
    main()
