"""A peer simulator's flights: strings of RotorPy quadrotors, rotor faults, telemetry and truth.

The detectors are meant for anyone's formation; this room flies one that is not ours, in
RotorPy (an optional extra: ``pip install -e '.[peer]'``, imported only when a flight is
flown), and writes what a research group would hand us: the telemetry table of
:mod:`formation_dfd.telemetry.table`, a formation file, and the truth beside them.

* ``rotorpy_string``: :func:`~formation_dfd.peer.rotorpy_string.fly_string` flies a
  leader-to-follower string, each follower on noisy sampled relative positions, with faults at
  the rotor level;
* ``flight_files``: :func:`~formation_dfd.peer.flight_files.write_flight` writes a flight's
  folder (``telemetry.csv``, ``formation.toml``, ``truth.csv``, ``truth.json``).
"""
