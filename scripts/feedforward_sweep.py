"""Spacing of the fault-free paper scenario against the plan feed-forward's settings and tunings.

Two tables of docs/model.md (decisions M1 and M6), each row the mean spacing error per follower
(after 60 s; averaged over seeds, and the worst seed's) with Table 1's noise:

    python scripts/feedforward_sweep.py feedforward [--seeds 8]   # look-ahead x window
    python scripts/feedforward_sweep.py tuning [--seeds 8]        # drag and attitude gains
    python scripts/feedforward_sweep.py paths [--seeds 8]         # square, circles, diagonals
"""

from __future__ import annotations

import argparse

import numpy as np

from formation_dfd import load_scenario, simulate

FEEDFORWARD_GRID = [(la, w) for la in (1.0, 1.5, 2.0, 2.5, 3.0) for w in (0.0, 1.0, 2.0, 4.0)]
PATHS = {
    "square 100 m": ({"kind": "square"}, 300.0),
    "circle R = 30 m": ({"kind": "circle", "radius": 30.0}, 200.0),
    "circle R = 15 m": ({"kind": "circle", "radius": 15.0}, 200.0),
    "zigzag at 45°": (
        {"kind": "waypoints", "points": [[0, 0], [60, 60], [120, 0], [180, 60]]},
        200.0,
    ),
}
# (label, guidance overrides): the law, and the law without its acceleration term.
LAWS = [
    ("default (look-ahead 2 m)", {}),
    ("no acceleration, look-ahead 2 m", {"feedforward_acceleration": False}),
    (
        "no acceleration, look-ahead 3 m",
        {"feedforward_acceleration": False, "feedforward_lookahead": 3.0},
    ),
]
# (C_x = C_y in N s/m, tilt P, I, D): the rows of decision M1.
TUNINGS = [
    (1.5, 2.0, 0.5, 1.25),
    (1.5, 3.0, 0.75, 1.75),
    (1.3, 2.5, 0.6, 1.5),
    (1.0, 6.0, 1.5, 3.0),
]


def spacing(overrides: dict, seeds: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per follower: mean over seeds of the mean error, the worst seed's mean, the largest max."""
    sc = load_scenario("paper").override(faults=[])
    sc = sc.override(**overrides)
    means, maxes = [], []
    for seed in range(seeds):
        stats = simulate(sc, seed=seed).spacing_statistics()
        means.append([v["mean"] for v in stats.values()])
        maxes.append([v["max"] for v in stats.values()])
    m, mx = np.array(means), np.array(maxes)
    return m.mean(0), m.max(0), mx.max(0)


def row(label: str, overrides: dict, seeds: int) -> None:
    mean, worst, largest = spacing(overrides, seeds)
    print(
        f"{label:44s} mean {mean.min():.3f}-{mean.max():.3f} (2: {mean[0]:.3f}, 9: {mean[-1]:.3f})"
        f"  worst seed {worst.max():.3f}  max {largest.max():.2f} (9: {largest[-1]:.2f})",
        flush=True,
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("table", choices=("feedforward", "tuning", "paths"))
    parser.add_argument("--seeds", type=int, default=8)
    args = parser.parse_args()
    if args.table == "feedforward":
        for la, w in FEEDFORWARD_GRID:
            g = {"feedforward_lookahead": la, "feedforward_window": w}
            row(f"look-ahead {la} m, window {w} m", {"guidance": g}, args.seeds)
    elif args.table == "paths":
        for name, (trajectory, duration) in PATHS.items():
            for label, g in LAWS:
                over = {"trajectory": trajectory, "duration": duration, "guidance": g}
                row(f"{name}, {label}", over, args.seeds)
    else:
        for cx, p, i, d in TUNINGS:
            overrides = {
                "vehicle": {"drag_x": cx, "drag_y": cx},
                "autopilot": {"tilt_p": p, "tilt_i": i, "tilt_d": d},
            }
            row(f"C_x {cx}, PID {p}/{i}/{d}", overrides, args.seeds)


if __name__ == "__main__":
    main()
