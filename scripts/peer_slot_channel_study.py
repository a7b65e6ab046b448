"""An offline study of a slot channel on the RotorPy flights, from their telemetry's GPS only.

For each follower v of u (the string 1 <- 2 <- 3 <- 4, slots fixed in the world, ``spacing``
metres along -x), the slot residue s = |p_v - p_u - (-spacing, 0)| at v's GPS samples (u's GPS
interpolated to them), held against a threshold that depends on the time since the leader's
last turn (its course, from its GPS, turning by 45° or more within 1 s): in each bin of
:data:`BINS_S`, ``--margin`` times the calibration flights' largest s. An alarm: s above it at
``--persist`` GPS samples in a row (after 10 s, and for a faulty flight after the onset; a
faulty leader is judged by its follower's slot). What a ground station that has every vehicle's
GPS could do (docs/telemetry.md, "Peer flights"); not a detector of the package:

    python scripts/peer_slot_channel_study.py --calibration cal1 cal2 cal3 \\
        --fault-free held4 held5 held6 held7 --faulty hv21 hv22 hv23 hv24 hv25 hv26
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

BINS_S = ((0.0, 1.0), (1.0, 2.0), (2.0, 4.0), (4.0, 8.0), (8.0, np.inf))
SETTLE_S = 10.0


def read_gps(folder: Path) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Each vehicle's GPS samples: times (s) and planar positions (m, east-north)."""
    rows = np.genfromtxt(
        folder / "telemetry.csv", delimiter=",", names=True, dtype=None, encoding="utf-8"
    )
    gps = rows["kind"] == "gps"
    out = {}
    for v in np.unique(rows["vehicle"][gps]):
        mine = gps & (rows["vehicle"] == v)
        xy = np.c_[rows["x"][mine].astype(float), rows["y"][mine].astype(float)]
        out[int(v)] = (rows["t"][mine].astype(float), xy)
    return out


def leader_turns(gps: dict, until: float) -> np.ndarray:
    """When the leader starts each turn before ``until`` (s), from its GPS course."""
    t, p = gps[1]
    keep = t < until
    t, p = t[keep], p[keep]
    velocity = np.gradient(p, t, axis=0)
    course = np.unwrap(np.arctan2(velocity[:, 1], velocity[:, 0]))
    k = max(1, round(1.0 / float(np.median(np.diff(t)))))
    turning = t[k:][np.abs(course[k:] - course[:-k]) >= np.radians(45.0)]
    if turning.size == 0:
        return turning
    return turning[np.r_[True, np.diff(turning) > 5.0]] - 1.0


def slot_residue(gps: dict, v: int, spacing: float, until: float = np.inf):
    """Times (s), slot residue (m) and time since the leader's last turn (s) of follower ``v``."""
    t, own = gps[v]
    tu, ahead = gps[v - 1]
    at = np.c_[np.interp(t, tu, ahead[:, 0]), np.interp(t, tu, ahead[:, 1])]
    s = np.linalg.norm(own - at + np.array([spacing, 0.0]), axis=1)
    turns = leader_turns(gps, until)
    last = np.searchsorted(turns, t, side="right") - 1
    since = np.where(last >= 0, t - turns[np.maximum(last, 0)], np.inf)
    return t, s, since


def bin_of(since: np.ndarray) -> np.ndarray:
    """Each time's bin of BINS_S (before the first turn: the straight, the last bin)."""
    return np.searchsorted([lo for lo, _ in BINS_S], since, side="right") - 1


def first_alarm(t, s, since, limits, after: float, persist: int) -> float | None:
    over = (s > limits[bin_of(since)]) & (t > after)
    run = np.convolve(over.astype(int), np.ones(persist, dtype=int), mode="full")[: len(over)]
    hit = np.flatnonzero(run >= persist)
    return float(t[hit[0]]) if hit.size else None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calibration", nargs="+", type=Path, required=True)
    parser.add_argument("--fault-free", nargs="+", type=Path, required=True)
    parser.add_argument("--faulty", nargs="+", type=Path, required=True)
    parser.add_argument("--margin", type=float, default=1.25)
    parser.add_argument("--persist", type=int, default=2, help="GPS samples in a row")
    parser.add_argument("--spacing", type=float, default=2.0, help="m, the flights' slots")
    args = parser.parse_args()

    largest = np.zeros(len(BINS_S))
    for folder in args.calibration:
        gps = read_gps(folder)
        for v in sorted(gps)[1:]:
            t, s, since = slot_residue(gps, v, args.spacing)
            keep = t > SETTLE_S
            for k, value in zip(bin_of(since[keep]), s[keep], strict=True):
                largest[k] = max(largest[k], value)
    limits = args.margin * largest
    shown = ", ".join(
        f"{lo:g}-{hi:g} s: {x:.2f}" for (lo, hi), x in zip(BINS_S, limits, strict=True)
    )
    print(f"thresholds (m) by time since the leader's turn: {shown}")
    for folder in args.fault_free:
        gps = read_gps(folder)
        found = [
            first_alarm(*slot_residue(gps, v, args.spacing), limits, SETTLE_S, args.persist)
            for v in sorted(gps)[1:]
        ]
        alarms = [
            f"{v} at {a:.1f} s"
            for v, a in zip(sorted(gps)[1:], found, strict=True)
            if a is not None
        ]
        print(f"{folder.name}: false alarms: {', '.join(alarms) or 'none'}")
    delays = []
    for folder in args.faulty:
        fault = json.loads((folder / "truth.json").read_text(encoding="utf-8"))["flight"]
        vehicle, onset = int(fault["faults"][0]["vehicle"]), float(fault["faults"][0]["time"])
        gps = read_gps(folder)
        judged = vehicle if vehicle > 1 else 2
        t, s, since = slot_residue(gps, judged, args.spacing, until=onset)
        alarm = first_alarm(t, s, since, limits, onset, args.persist)
        delays.append(np.inf if alarm is None else alarm - onset)
        told = "not found" if alarm is None else f"{alarm - onset:.2f} s"
        print(f"{folder.name}: vehicle {vehicle} at {onset:g} s: first alarm {told}")
    print(f"median delay over {len(delays)} faulty flights: {np.median(delays):.2f} s")


if __name__ == "__main__":
    main()
