"""The plan channel's corner allowance for a formation, chosen on calibration flights alone.

For each (J_c, decay) of a grid, writes the formation file with ``plan_corner_threshold = J_c``
(the leader's watchers' ``plan_leader_corner_threshold`` in the defaults' ratio, 0.8/0.6) and
``plan_corner_decay``, calibrates with ``formation-dfd thresholds --telemetry`` at the asked
false-alarm rate, and prints the calibrated J_v, J_c and the leader's J_c with the rule's figure:
the calibrated threshold averaged over a lap of the plan (every 5 cm of arc) and over the
formation's pairs. The lowest is the rule's choice (docs/telemetry.md, "Peer flights"):

    python scripts/peer_corner_grid.py --telemetry cal1/telemetry.csv cal2/telemetry.csv \\
        cal3/telemetry.csv --formation F --design D --out DIR [--jc 0.3 0.45 0.6] \\
        [--decay 1 2 4 8]
"""

from __future__ import annotations

import argparse
import itertools
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from formation_dfd.onboard.plan_check import corner_arcs, corner_threshold
from formation_dfd.telemetry.formation_file import read_formation

LEADER_RATIO = 0.8 / 0.6  # the defaults' plan_leader_corner_threshold / plan_corner_threshold
ARC_STEP_M = 0.05


def lap_mean(path, j_v: float, j_c: float, before: float, decay: float) -> float:
    """The threshold (m/s) of corner_threshold averaged over one lap of ``path``."""
    corners = corner_arcs(path)
    length = float(path.cumulative[-1])
    arcs = np.arange(0.0, length, ARC_STEP_M)
    return float(
        np.mean(
            [
                corner_threshold(corners, length, path.closed, s, j_v, j_c, before, decay)
                for s in arcs
            ]
        )
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--telemetry", nargs="+", required=True)
    parser.add_argument("--formation", type=Path, required=True)
    parser.add_argument("--design", required=True)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--false-alarm-rate", default="0.01")
    parser.add_argument("--jc", nargs="+", type=float, default=[0.3, 0.45, 0.6])
    parser.add_argument("--decay", nargs="+", type=float, default=[1.0, 2.0, 4.0, 8.0])
    parser.add_argument("--before", type=float, default=3.0, help="plan_corner_before, m")
    args = parser.parse_args()

    text = args.formation.read_text(encoding="utf-8")
    if "[detection]" not in text:
        text += "\n[detection]\n"
    formation = read_formation(args.formation)
    path = formation.plan.build()
    leaders = {v for v in formation.vehicles if v not in formation.follows}
    pairs = [(w, v) for w, row in formation.follows.items() for v in row]
    args.out.mkdir(parents=True, exist_ok=True)
    rows = []
    for j_c, decay in itertools.product(args.jc, args.decay):
        tag = f"jc{j_c:g}_decay{decay:g}"
        trial = args.out / f"formation_{tag}.toml"
        trial.write_text(
            text
            + f"plan_corner_threshold = {j_c}\n"
            + f"plan_leader_corner_threshold = {j_c * LEADER_RATIO:.6g}\n"
            + f"plan_corner_decay = {decay}\n",
            encoding="utf-8",
        )
        out = args.out / f"thresholds_{tag}"
        done = subprocess.run(
            [
                sys.executable, "-m", "formation_dfd.cli", "thresholds",
                "--telemetry", *args.telemetry, "--formation", str(trial),
                "--design", args.design, "--false-alarm-rate", args.false_alarm_rate,
                "--out", str(out),
            ],
            capture_output=True,
            text=True,
        )  # fmt: skip
        if done.returncode:
            print(f"{tag}: thresholds failed: {done.stderr.strip().splitlines()[-1]}")
            continue
        plan = json.loads((out / "thresholds.json").read_text(encoding="utf-8"))["plan"]
        j_v_cal = plan["threshold_m_s"]
        j_c_cal = plan["corner_threshold_m_s"]
        j_l_cal = plan["leader_corner_threshold_m_s"]
        means = [
            lap_mean(path, j_v_cal, j_l_cal if v in leaders else j_c_cal, args.before, decay)
            for _, v in pairs
        ]
        rows.append((float(np.mean(means)), tag))
        print(
            f"{tag:18s} J_v {j_v_cal:.3f}  J_c {j_c_cal:.3f}  leader's J_c {j_l_cal:.3f}  "
            f"lap mean {np.mean(means):.3f} m/s",
            flush=True,
        )
    if rows:
        best = min(rows)
        print(f"lowest lap mean: {best[1]} ({best[0]:.3f} m/s)")


if __name__ == "__main__":
    main()
