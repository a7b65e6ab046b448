"""Fly a leader-to-follower string of RotorPy quadrotors and write its telemetry and truth.

A thin command line over :func:`formation_dfd.workflows.peer.fly_peer_string` (the flight:
:mod:`formation_dfd.peer.rotorpy_string`; the folder: :mod:`formation_dfd.peer.flight_files`).
Needs the peer extra: ``pip install -e '.[peer]'``.

Examples::

    python examples/rotorpy_string.py --out results/peer/nominal
    python examples/rotorpy_string.py --fault 3@40:hardover:1 --duration 50 \\
        --out results/peer/hardover
    python examples/rotorpy_string.py --fault 3@40:loss_of_effectiveness:1:0.7 \\
        --out results/peer/loe30
    formation-dfd detect results/peer/nominal/telemetry.csv \\
        --formation results/peer/nominal/formation.toml --out results/peer/nominal-detect

Exit status: 0 flown (and written); 1 the folder could not be written; 2 a bad option (one
line naming it, nothing flown).
"""

from __future__ import annotations

import argparse
import sys
import time


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="rotorpy_string.py",
        description="Fly a string of RotorPy quadrotors (the leader on a square, each follower "
        "on noisy sampled relative positions of its predecessor) and write telemetry.csv, "
        "formation.toml, truth.csv, truth.json and paths.png.",
    )
    p.add_argument("--out", metavar="DIR", help="write the flight's folder here")
    p.add_argument("--vehicles", type=int, default=4, help="the string's length (default 4)")
    p.add_argument("--vehicle", default="hummingbird", help="RotorPy's parameters: hummingbird")
    p.add_argument("--duration", type=float, default=90.0, help="s (default 90)")
    p.add_argument("--side", type=float, default=30.0, help="the square's side, m (default 30)")
    p.add_argument("--speed", type=float, default=1.0, help="the leader's speed, m/s (default 1)")
    p.add_argument("--spacing", type=float, default=2.0, help="slot spacing, m (default 2)")
    p.add_argument(
        "--slot",
        default="fixed",
        help="fixed: slots behind along -x, a fixed offset (default); course: behind along the "
        "predecessor's course",
    )
    p.add_argument("--relative-sigma", type=float, default=0.05, help="m per axis (0.05)")
    p.add_argument("--relative-period", type=float, default=0.1, help="s (default 0.1: 10 Hz)")
    p.add_argument("--gps-sigma", type=float, default=0.2, help="m per axis (default 0.2)")
    p.add_argument("--gps-period", type=float, default=0.2, help="s (default 0.2: 5 Hz)")
    p.add_argument("--wind", default="0,0,0", help="constant wind WX,WY,WZ, m/s (default 0,0,0)")
    p.add_argument("--gust", type=float, default=0.0, help="sinusoidal gusts' amplitude, m/s")
    p.add_argument(
        "--fault",
        action="append",
        default=[],
        metavar="VEHICLE@TIME[:KIND[:ROTOR[:EFFECTIVENESS]]]",
        help="a rotor fault (repeatable); KIND hardover (default), motor_off, "
        "loss_of_effectiveness; ROTOR 1..4 (default 1); EFFECTIVENESS the thrust kept, 0..1",
    )
    p.add_argument("--seed", type=int, default=0, help="noise and gusts (default 0)")
    p.add_argument("--no-figure", action="store_true", help="do not draw paths.png")
    return p


def _flight(args: argparse.Namespace):  # -> StringFlight
    from formation_dfd.cli.scenario_options import parse_fault
    from formation_dfd.peer.rotorpy_string import ROTOR_FAULT_KINDS, RotorFault, StringFlight

    faults = []
    for text in args.fault:
        f = parse_fault(text)
        if f["kind"] not in ROTOR_FAULT_KINDS:
            raise ValueError(f"--fault {text!r}: a rotor fault is one of {ROTOR_FAULT_KINDS}")
        faults.append(
            RotorFault(f["vehicle"], f["time"], f["kind"], f["motor"], f.get("effectiveness", 1.0))
        )
    try:
        wind = tuple(float(w) for w in args.wind.split(","))
    except ValueError:
        raise ValueError(f"--wind {args.wind!r}: give three speeds WX,WY,WZ in m/s") from None
    same = ("vehicle", "duration", "side", "speed", "spacing", "slot", "relative_sigma")
    same += ("relative_period", "gps_sigma", "gps_period", "gust", "seed")
    return StringFlight(
        n_vehicles=args.vehicles,
        wind=wind,
        faults=tuple(faults),
        **{name: getattr(args, name) for name in same},
    )


def main(argv: list[str] | None = None) -> int:
    from formation_dfd.errors import FormationDFDError

    args = _parser().parse_args(argv)
    started = time.perf_counter()

    def progress(t: float, duration: float) -> None:
        if round(t) % 10 == 0 or t >= duration:
            wall = time.perf_counter() - started
            print(f"\rflown {t:5.0f} of {duration:g} s ({wall:.0f} s)", end="", file=sys.stderr)

    try:
        from formation_dfd.workflows.peer import fly_peer_string

        flight = _flight(args)
        result = fly_peer_string(flight, args.out, not args.no_figure, progress)
    except (FormationDFDError, ValueError) as exc:
        print(f"rotorpy_string.py: error: {exc}", file=sys.stderr)
        return getattr(exc, "exit_status", 2)
    print(file=sys.stderr)
    summary = result.summary()
    for v, e in summary["slot_error"].items():
        if e is not None:
            print(f"vehicle {v}: slot error max {e['max_m']:.3f} m, rms {e['rms_m']:.3f} m")
    for f in summary["faults"]:
        after = {k: "never" if f[k] is None else f"{f[k]:.2f} s" for k in f if k.endswith("_s")}
        print(
            f"fault {f['kind']} on vehicle {f['vehicle']} at {f['time_s']:g} s: tilt beyond 45° "
            f"after {after['tilt_45_s']}, upside down after {after['tumble_s']}, 1 m down after "
            f"{after['drop_1m_s']}, on the ground after {after['ground_s']}"
        )
    print(f"wall time {summary['wall_time_s']:.1f} s (RotorPy {summary['rotorpy_version']})")
    if args.out:
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
