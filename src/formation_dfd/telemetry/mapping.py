"""Mapping files: a user's own logs read as the tidy telemetry table (renamed, scaled, turned).

A mapping (TOML) says which of the log's columns is each of ours, by what to multiply it, in
which frame its positions are, and the values of columns the log does not have::

    frame = "ned"            # "enu" (default) or "ned": x north, y east, z down
    kind = "gps"             # every row's kind, where the log has no kind column
    vehicle = 2              # every row's vehicle (or give the file as 2=PATH)
    [columns]                # ours = the log's
    t = "timestamp"
    [scale]                  # ours = the log's x scale
    t = 1e-6                 # µs to s

Built in: ``px4-local-position``, the CSV that PX4's ``ulog2csv`` writes for the
``vehicle_local_position`` topic (``timestamp`` in µs; ``x, y, z`` north-east-down, m): one
file per vehicle, named on the command line as ``VEHICLE=PATH``.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from formation_dfd.telemetry.table import (
    Telemetry,
    TelemetryError,
    check_telemetry,
    combine,
    read_columns,
)

__all__ = [
    "BUILTIN_MAPPINGS",
    "LogMapping",
    "apply_mapping",
    "load_mapping",
    "read_flights",
    "read_mapped",
]

OURS = ("t", "vehicle", "kind", "x", "y", "z", "target", "dx", "dy", "dz")


@dataclass(frozen=True)
class LogMapping:
    """How a log's columns become ours: ``columns`` (ours -> the log's), ``scale`` (ours ->
    factor), ``frame`` ("enu" or "ned"), ``constants`` (ours -> the value of every row)."""

    name: str
    columns: dict[str, str] = field(default_factory=dict)
    scale: dict[str, float] = field(default_factory=dict)
    frame: str = "enu"
    constants: dict[str, str] = field(default_factory=dict)


BUILTIN_MAPPINGS = {
    "px4-local-position": LogMapping(
        name="px4-local-position",
        columns={"t": "timestamp", "x": "x", "y": "y", "z": "z"},
        scale={"t": 1e-6},
        frame="ned",
        constants={"kind": "gps"},
    ),
}


def load_mapping(spec: str | Path) -> LogMapping:
    """A built-in mapping by name, or a mapping file (TOML)."""
    if str(spec) in BUILTIN_MAPPINGS:
        return BUILTIN_MAPPINGS[str(spec)]
    p = Path(spec)
    if not p.is_file():
        raise TelemetryError(
            f"mapping {spec}: neither a built-in ({', '.join(BUILTIN_MAPPINGS)}) nor a file"
        )
    try:
        doc = tomllib.loads(p.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise TelemetryError(f"mapping {p}: not a TOML file ({exc})") from None
    unknown = sorted(set(doc) - {"frame", "kind", "vehicle", "columns", "scale"})
    if unknown:
        raise TelemetryError(
            f"mapping {p}: unknown key {unknown[0]!r}; a mapping has frame, kind, vehicle, "
            "[columns], [scale]"
        )
    columns = _table(doc.get("columns", {}), p, "columns", str)
    scale = _table(doc.get("scale", {}), p, "scale", float)
    for key, value in scale.items():
        if not (math.isfinite(value) and value != 0.0):
            raise TelemetryError(f"mapping {p}: scale.{key} = {value!r}; give a finite factor")
    frame = doc.get("frame", "enu")
    if frame not in ("enu", "ned"):
        raise TelemetryError(f"mapping {p}: frame = {frame!r}; give enu or ned")
    constants = {k: str(doc[k]) for k in ("kind", "vehicle") if k in doc}
    return LogMapping(str(p), columns, scale, frame, constants)


def _table(value: Any, p: Path, where: str, kind: type) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise TelemetryError(f"mapping {p}: [{where}] must be a table")
    out = {}
    for key, item in value.items():
        if key not in OURS:
            raise TelemetryError(
                f"mapping {p}: {where}.{key}: not a column of the telemetry table "
                f"({', '.join(OURS)})"
            )
        if kind is float and (isinstance(item, bool) or not isinstance(item, int | float)):
            raise TelemetryError(f"mapping {p}: {where}.{key} = {item!r}; give a number")
        if kind is str and not isinstance(item, str):
            raise TelemetryError(f"mapping {p}: {where}.{key} = {item!r}; give a column name")
        out[key] = kind(item)
    return out


def apply_mapping(
    columns: Mapping[str, Sequence[str]],
    mapping: LogMapping,
    source: str,
    vehicle: int | None = None,
) -> dict[str, list[str]]:
    """The log's columns (text) as the tidy table's: renamed, scaled, turned to ENU, with the
    mapping's constants (and ``vehicle``, for a file given as ``VEHICLE=PATH``)."""
    n = len(next(iter(columns.values()))) if columns else 0
    out: dict[str, list[str]] = {k: list(v) for k, v in columns.items() if k in OURS}
    for ours, theirs in mapping.columns.items():
        if theirs not in columns:
            raise TelemetryError(
                f"{source}: no column {theirs!r}, which mapping {mapping.name} reads as {ours}"
            )
        out[ours] = list(columns[theirs])
    constants = dict(mapping.constants)
    if vehicle is not None:
        constants["vehicle"] = str(vehicle)
    for ours, value in constants.items():
        out[ours] = [value] * n
    for ours, factor in mapping.scale.items():
        if ours in out:
            out[ours] = [_scaled(v, factor) for v in out[ours]]
    if mapping.frame == "ned":  # east = y_ned, north = x_ned, up = -z_ned
        for x, y, z in (("x", "y", "z"), ("dx", "dy", "dz")):
            if x in out and y in out:
                out[x], out[y] = out[y], out[x]
            if z in out:
                out[z] = [_scaled(v, -1.0) for v in out[z]]
    return out


def _scaled(text: str, factor: float) -> str:
    try:
        return repr(float(text) * factor)
    except ValueError:
        return text  # not a number: the table's checks name the row


def read_mapped(
    path: str | Path,
    mapping: LogMapping | str | Path | None = None,
    vehicle: int | None = None,
    vehicles: Iterable[int] | None = None,
) -> Telemetry:
    """Read a log through ``mapping`` (a :class:`LogMapping`, a built-in name or a mapping
    file; None: the tidy table as it is), every row of vehicle ``vehicle`` if given, and
    check it (``vehicles``: ids that must appear). One of our runs (``traces.nc`` or its
    folder, no mapping) is read by :func:`formation_dfd.telemetry.traces.read_traces`."""
    from formation_dfd.telemetry.traces import is_traces, read_traces

    if mapping is None and vehicle is None and is_traces(path):
        return read_traces(path, vehicles=None if vehicles is None else list(vehicles))
    columns = read_columns(path)
    if mapping is not None or vehicle is not None:
        rule = mapping if isinstance(mapping, LogMapping) else None
        if rule is None:
            rule = load_mapping(mapping) if mapping is not None else LogMapping("none")
        columns = apply_mapping(columns, rule, str(path), vehicle)
    return check_telemetry(columns, str(path), vehicles)


def read_flights(
    entries: Iterable[str | Path],
    mapping: LogMapping | str | Path | None = None,
    vehicles: Iterable[int] | None = None,
) -> list[Telemetry]:
    """The flights named on a command line: each entry a whole flight's log (a table, or one
    of our runs' ``traces.nc`` or folder), except entries written ``VEHICLE=PATH``, one
    vehicle's log each (every row of PATH is that vehicle's: PX4 writes a file per vehicle),
    which together are one more flight (:func:`~formation_dfd.telemetry.table.combine`).
    ``vehicles``: ids every flight must hold."""
    wanted = None if vehicles is None else list(vehicles)
    flights, per_vehicle = [], []
    for entry in entries:
        head, sep, tail = str(entry).partition("=")
        if sep and head.isdigit() and int(head) >= 1:
            per_vehicle.append(read_mapped(tail, mapping, vehicle=int(head)))
        else:
            flights.append(read_mapped(entry, mapping, vehicles=wanted))
    if per_vehicle:
        flights.append(combine(per_vehicle, vehicles=wanted))
    return flights
