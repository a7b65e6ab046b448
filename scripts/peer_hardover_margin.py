"""How far a RotorPy hardover takes its vehicle from its slot, against how far fault-free
flights stray, by time since the leader's last turn: what any position-only detector of the
peer flights (docs/telemetry.md, "Peer flights") has to work with, from the flights' truth.

Reads the ``truth.csv`` and ``truth.json`` that ``examples/rotorpy_string.py`` writes:

    python scripts/peer_hardover_margin.py --fault-free DIR... --faulty DIR...

and prints (1) the largest slot error of the fault-free flights' followers (m; after 10 s),
binned by the time since the leader last turned (a course change of 45° or more within 1 s),
and (2) for each faulty flight, the faulty vehicle's slot error at 0, 0.25, 0.5, 0.75, 1 and
1.5 s after the onset (for a faulty leader, its follower's), with the time since the leader's
last turn at the onset. Slots as the flight flew them (``slot_error``, m).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

AFTER_S = (0.0, 0.25, 0.5, 0.75, 1.0, 1.5)  # s after the onset
BINS_S = ((0.0, 1.0), (1.0, 2.0), (2.0, 4.0), (4.0, 8.0), (8.0, np.inf))  # s after a turn
TURN_DEG = 45.0  # a course change this large within TURN_WINDOW_S is a turn of the leader
TURN_WINDOW_S = 1.0
SETTLE_S = 10.0  # the string forms first (the flights' own summary starts there too)


def read_truth(folder: Path) -> tuple[dict[str, np.ndarray], dict]:
    """The truth table's columns by name, and ``truth.json``."""
    table = np.genfromtxt(folder / "truth.csv", delimiter=",", names=True)
    columns = {name: np.asarray(table[name], dtype=float) for name in table.dtype.names}
    return columns, json.loads((folder / "truth.json").read_text(encoding="utf-8"))


def turn_times(truth: dict[str, np.ndarray], until: float = np.inf) -> np.ndarray:
    """When the leader starts each turn (s), before ``until`` (a fault's onset: a faulty
    leader's tumble is no turn): the start of each run of instants where its course changed by
    TURN_DEG or more over the last TURN_WINDOW_S, moved back by that window."""
    lead = (truth["vehicle"] == 1) & (truth["t"] < until)
    t = truth["t"][lead]
    course = np.unwrap(np.arctan2(truth["vy"][lead], truth["vx"][lead]))
    k = max(1, round(TURN_WINDOW_S / float(np.median(np.diff(t)))))
    turning = t[k:][np.abs(course[k:] - course[:-k]) >= np.radians(TURN_DEG)]
    if turning.size == 0:
        return turning
    return turning[np.r_[True, np.diff(turning) > 5.0 * TURN_WINDOW_S]] - TURN_WINDOW_S


def since_turn(t: np.ndarray, turns: np.ndarray) -> np.ndarray:
    """Seconds since the last turn that started at or before each time (inf before the first)."""
    index = np.searchsorted(turns, t, side="right") - 1
    out = np.full(t.shape, np.inf)
    out[index >= 0] = t[index >= 0] - turns[index[index >= 0]]
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fault-free", nargs="+", type=Path, required=True)
    parser.add_argument("--faulty", nargs="+", type=Path, required=True)
    args = parser.parse_args()

    worst = {b: 0.0 for b in BINS_S}
    for folder in args.fault_free:
        truth, _ = read_truth(folder)
        turns = turn_times(truth)
        follower = (truth["vehicle"] > 1) & (truth["t"] > SETTLE_S)
        since = since_turn(truth["t"][follower], turns)
        error = truth["slot_error"][follower]
        for lo, hi in BINS_S:
            inside = (since >= lo) & (since < hi)
            if inside.any():
                worst[(lo, hi)] = max(worst[(lo, hi)], float(error[inside].max()))
    print(f"fault-free flights ({len(args.fault_free)}): largest follower slot error (m)")
    for (lo, hi), value in worst.items():
        print(f"  {lo:g} to {hi:g} s after the leader turns: {value:.2f}")

    print("faulty flights: the faulty vehicle's slot error (m) after the onset")
    print("  flight  vehicle  since turn (s)  " + "  ".join(f"{a:>5.2f} s" for a in AFTER_S))
    for folder in args.faulty:
        truth, meta = read_truth(folder)
        fault = meta["flight"]["faults"][0]
        vehicle, onset = int(fault["vehicle"]), float(fault["time"])
        shown = vehicle if vehicle > 1 else vehicle + 1  # a leader has no slot: its follower
        rows = truth["vehicle"] == shown
        t, error = truth["t"][rows], truth["slot_error"][rows]
        at = [float(error[np.argmin(np.abs(t - (onset + a)))]) for a in AFTER_S]
        since = float(since_turn(np.array([onset]), turn_times(truth, onset))[0])
        who = f"{vehicle}" if vehicle == shown else f"{vehicle} ({shown})"
        print(f"  {folder.name:6s}  {who:7s}  {since:14.1f}  " + "  ".join(f"{x:7.2f}" for x in at))


if __name__ == "__main__":
    main()
