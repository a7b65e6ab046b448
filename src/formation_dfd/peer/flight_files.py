"""A peer flight's folder: what a research group would hand us, and the truth beside it.

=================== ===========================================================================
``telemetry.csv``   the tidy telemetry table of :mod:`formation_dfd.telemetry.table`: ``t``
                    (s), ``vehicle``, ``kind`` = ``gps`` (``x, y, z``, m, ENU) or ``relative``
                    (``target, dx, dy, dz``, m, world frame, target minus self)
``formation.toml``  the formation file (:mod:`formation_dfd.telemetry.formation_file`): each
                    follower's predecessor, ``follows = { "2" = 1, "3" = 2, ... }``, the
                    ``[slot]`` flown and the ``[plan]`` the leader flew (its square)
``truth.csv``       the truth at every step of the loop: ``t``, ``vehicle``, position ``x, y,
                    z`` (m), velocity ``vx, vy, vz`` (m/s), attitude quaternion ``qx, qy, qz,
                    qw`` (body to world), ``tilt`` (rad from upright), rotor speeds ``w1..w4``
                    (rad/s), the slot ``slot_x, slot_y`` and the distance from it
                    ``slot_error`` (m; empty for the leader), ``down`` (1 once on the ground)
``truth.json``      the flight asked (every parameter, the faults), what the faults did, the
                    slot errors, RotorPy's version, the wall time
=================== ===========================================================================

The folder is written whole or not at all (:func:`formation_dfd.results.folder.staged_folder`).
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from formation_dfd.peer.rotorpy_string import StringFlight, StringFlightResult

if TYPE_CHECKING:
    from formation_dfd.telemetry.formation_file import Formation

__all__ = [
    "FILES",
    "PEER_DETECTION",
    "PEER_TEMPLATE_M",
    "TELEMETRY_COLUMNS",
    "WRITER",
    "flight_formation",
    "formation_text",
    "telemetry_columns",
    "truth_document",
    "write_flight",
    "write_flight_files",
]

WRITER = "peer rotorpy-string"  # the folder's marker: what wrote it
FILES = ("telemetry.csv", "formation.toml", "truth.csv", "truth.json")
TELEMETRY_COLUMNS = ("t", "vehicle", "kind", "x", "y", "z", "target", "dx", "dy", "dz")
_TRUTH_COLUMNS = (
    "t",
    "vehicle",
    *("x", "y", "z", "vx", "vy", "vz", "qx", "qy", "qz", "qw", "tilt"),
    *("w1", "w2", "w3", "w4", "slot_x", "slot_y", "slot_error", "down"),
)


def _time(t: float) -> str:
    return repr(round(float(t), 9))  # the loop's k·dt, without its last-bit rounding


def _number(x: float) -> str:
    return repr(float(x))  # the shortest text that reads back to the same bits


def telemetry_columns(result: StringFlightResult) -> dict[str, list[str]]:
    """The flight's telemetry table as columns of text, rows in time order (at one time: by
    vehicle, its gps row before its relative row), as ``check_telemetry`` takes them."""
    rows: list[tuple[float, int, int, list[str]]] = []
    for t, v, x, y, z in result.gps:
        cells = [_time(t), str(int(v)), "gps", _number(x), _number(y), _number(z), "", "", "", ""]
        rows.append((t, int(v), 0, cells))
    for t, v, target, dx, dy, dz in result.relative:
        cells = [_time(t), str(int(v)), "relative", "", "", "", str(int(target))]
        rows.append((t, int(v), 1, [*cells, _number(dx), _number(dy), _number(dz)]))
    rows.sort(key=lambda r: r[:3])
    return {name: [r[3][j] for r in rows] for j, name in enumerate(TELEMETRY_COLUMNS)}


# The plan channel's settings written into the flights' formation file ([detection]), chosen
# on flights that judge nothing (docs/telemetry.md, "Peer flights"):
# * plan_lag, τ_n (s): SE3Control flies the leader's reference in time, with no lag of a
#   guidance law behind its plan (our guidance's default, 1.5 s). Calibrated on the three
#   fault-free calibration flights (thresholds --telemetry at 0.01 per flight), J_v is
#   0.196-0.202 m/s for τ_n from 0.05 to 0.3 s, 0.21 at 0.5, 0.29 at 0.8, 0.44 at 1.5 s: 0.2;
# * plan_persist (s): of 0.5, 0.2 and 0.1 s (with plan_filter 1.0, 0.7, 0.5 and 0.3 s), the
#   lowest median first-alarm delay over five tuning hardovers (seeds 11 and 31-34), ties
#   going to the lowest calibrated J_v: 0.1 s with the default filter (0.39 s; J_v 0.34 m/s);
# * plan_corner_threshold and the leader's (m/s, before the calibration's scale) with the
#   fault-free template (PEER_TEMPLATE_M): of corner allowances 4 (the defaults' ratio), 2 and
#   1.5 times J_v and template bins of 0.25, 0.5 and 1 m, by the same rule on the same tuning
#   flights: J_c = 2 J_v (the leader's 2.67 J_v, the defaults' proportion) with 1 m bins
#   (0.39 s; J_v 0.38 m/s). Without the template, J_c = 2 J_v costs J_v 0.62 m/s and 0.88 s.
PEER_DETECTION: dict[str, float] = {
    "plan_lag": 0.2,
    "plan_persist": 0.1,
    "plan_corner_threshold": 0.3,
    "plan_leader_corner_threshold": 0.4,
}
PEER_TEMPLATE_M = 1.0  # m, the bins of the plan channel's fault-free template


def flight_formation(flight: StringFlight) -> Formation:
    """The formation of the flight: each follower's predecessor, the slot it flew (``spacing``
    behind, fixed in the world frame along −x for ``slot = "fixed"``, along the course for
    ``"course"``), the plan the leader flew (the square, in the scenario's ``[trajectory]``
    schema: the same path and velocities as our simulator's) and the plan channel's lag of
    the leader behind it, the persistence and corner allowance chosen for these flights, and
    the bins of the fault-free template that ``thresholds --telemetry`` learns
    (``[detection]``, :data:`PEER_DETECTION`, :data:`PEER_TEMPLATE_M`)."""
    from formation_dfd.scenarios.schema import trajectory_from_dict
    from formation_dfd.telemetry.formation_file import Formation, Slot

    plan = trajectory_from_dict(
        {"kind": "square", "side": flight.side, "speed": flight.speed, "heading": 0.0}
    )
    along = "world" if flight.slot == "fixed" else "course"
    return Formation(
        source="",
        n_vehicles=flight.n_vehicles,
        follows={v: (v - 1,) for v in range(2, flight.n_vehicles + 1)},  # the string
        # SE3Control is given the slot and the predecessor's estimated velocity: the slot's
        # velocity (fixed slot) or nearly (along the course)
        slot=Slot(spacing=flight.spacing, angle=0.0, along=along, feedforward="velocity"),
        plan=plan,
        detection=dict(PEER_DETECTION),
        plan_template_m=PEER_TEMPLATE_M,
    )


def formation_text(result: StringFlightResult) -> str:
    """The formation file of the flight (TOML, :func:`flight_formation`)."""
    from formation_dfd.telemetry.formation_file import formation_text as text

    comment = "A string of RotorPy quadrotors, vehicle 1 leading (formation-dfd)"
    return text(flight_formation(result.flight), comment)


def _truth_rows(result: StringFlightResult) -> list[list[str]]:
    slot, err, tilt = result.slot(), result.slot_error(), result.tilt()
    rows = []
    for k, t in enumerate(result.t):
        for i in range(result.flight.n_vehicles):
            down = result.down_at[i] is not None and t >= result.down_at[i] - 1e-12
            values = [
                *result.position[k, i],
                *result.velocity[k, i],
                *result.quaternion[k, i],
                tilt[k, i],
                *result.rotor_speeds[k, i],
            ]
            tail = ["", "", ""] if i == 0 else [_number(slot[k, i, 0]), _number(slot[k, i, 1])]
            if i > 0:
                tail.append(_number(err[k, i]))
            rows.append([_time(t), str(i + 1), *map(_number, values), *tail, str(int(down))])
    return rows


def truth_document(result: StringFlightResult) -> dict[str, Any]:
    """``truth.json``'s content: the flight asked, the headline figures, the frames."""
    from formation_dfd.versions import __version__

    return {
        "simulator": "rotorpy",
        "rotorpy_version": result.rotorpy_version,
        "formation_dfd_version": __version__,
        "frame": "world east-north-up (RotorPy's x, y, z), m, s, rad",
        "flight": result.flight.as_dict(),
        "summary": result.summary(),
        "files": list(FILES),
    }


def write_flight_files(result: StringFlightResult, folder: str | Path) -> None:
    """Write the flight's files (see the module docstring) into an existing ``folder``."""
    folder = Path(folder)
    columns = telemetry_columns(result)
    with open(folder / "telemetry.csv", "w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f, lineterminator="\n")
        writer.writerow(TELEMETRY_COLUMNS)
        writer.writerows(zip(*columns.values(), strict=True))
    (folder / "formation.toml").write_text(formation_text(result), encoding="utf-8")
    with open(folder / "truth.csv", "w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f, lineterminator="\n")
        writer.writerow(_TRUTH_COLUMNS)
        writer.writerows(_truth_rows(result))
    text = json.dumps(truth_document(result), indent=2, default=_plain) + "\n"
    (folder / "truth.json").write_text(text, encoding="utf-8")


def write_flight(result: StringFlightResult, out: str | Path) -> Path:
    """Write the flight's folder (see the module docstring), whole or not at all; its path.

    Raises
    ------
    formation_dfd.results.folder.OutputFolderError
        If ``out`` cannot be written, or holds something this writer did not write.
    """
    from formation_dfd.results.folder import staged_folder

    with staged_folder(out, WRITER, WRITER) as tmp:
        write_flight_files(result, tmp)
    return Path(out)


def _plain(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"{type(value).__name__} is not JSON")
