"""The tidy telemetry table: one row per sample, checked before a detector sees it.

The table (CSV, or Parquet by its suffix ``.parquet``), one row per sample:

============== ======================================================================
``t``          time, s (any origin; increasing within each stream)
``vehicle``    the vehicle that produced the sample, a positive integer id
``kind``       ``gps``: its own position; ``relative``: its measurement of another
``x, y, z``    for ``gps`` rows: the position, m, world frame, east-north-up
``target``     for ``relative`` rows: the sensed vehicle's id
``dx, dy, dz`` for ``relative`` rows: target minus self, m, world frame
============== ======================================================================

Columns it does not know are ignored; ``z`` and ``dz`` may be left out (the detectors are
planar). A stream is the rows of one (vehicle, kind, target). What cannot be a flight log is
refused with one line naming the row (its line in the file, the header being line 1) and what
is wrong, as :class:`TelemetryError` (exit status 2 in a command): a missing column, a kind it
does not know, an id that is not a positive integer, a value that is not a finite number, a
stream whose times go back or repeat, a time jump of more than :data:`MAX_TIME_JUMP_S`, a
position beyond :data:`MAX_POSITION_M` or a stream moving faster than :data:`MAX_SPEED_M_S`
(a ``relative`` stream: :data:`MAX_RELATIVE_RATE_M_S`)
(a unit that cannot be metres and seconds: degrees ×1e7, millimetres, microseconds), and a
vehicle the formation names but the log never mentions.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from formation_dfd.errors import FormationDFDError

if TYPE_CHECKING:
    from formation_dfd.onboard.stream import FleetDetector, StreamStep

__all__ = [
    "KINDS",
    "MAX_POSITION_M",
    "MAX_RELATIVE_RATE_M_S",
    "MAX_SPEED_M_S",
    "MAX_TIME_JUMP_S",
    "Telemetry",
    "TelemetryError",
    "check_telemetry",
    "combine",
    "feed",
    "read_columns",
    "read_telemetry",
    "telemetry_from_arrays",
]

KINDS = ("gps", "relative")
MAX_TIME_JUMP_S = 600.0  # s between two samples of a stream: a clock reset, or not seconds
MAX_POSITION_M = 1.0e6  # m from the origin: a local frame, not degrees x 1e7 or millimetres
MAX_SPEED_M_S = 150.0  # m/s between two samples of a stream: no small UAV flies faster
# m/s between two relative samples: a measurement turned by its vehicle's attitude moves as
# fast as that vehicle spins (a tumbling quadrotor, 50 rad/s at 20 m: 1000 m/s); millimetres
# read as metres still move 1000 times faster than the vehicles
MAX_RELATIVE_RATE_M_S = 1500.0
_REQUIRED = {"gps": ("x", "y"), "relative": ("target", "dx", "dy")}
_OPTIONAL = {"gps": "z", "relative": "dz"}
_MISSING = ("", "nan", "NaN", "None", "<NA>")  # an optional cell left empty (CSV, Parquet)


class TelemetryError(FormationDFDError, ValueError):
    """A telemetry table that cannot be a flight log; the message names the row and the fix."""


@dataclass(frozen=True)
class Telemetry:
    """A checked telemetry table, rows in file order.

    ``t`` (s), ``vehicle`` (id), ``kind`` (index into :data:`KINDS`), ``target`` (id, −1 for
    ``gps`` rows), ``position`` ((n, 3) m: x, y, z of a ``gps`` row, dx, dy, dz of a
    ``relative`` row; NaN where z was not given), ``line`` (each row's line in the file).
    """

    source: str
    t: np.ndarray
    vehicle: np.ndarray
    kind: np.ndarray
    target: np.ndarray
    position: np.ndarray
    line: np.ndarray

    @property
    def vehicles(self) -> list[int]:
        """Every vehicle that produced a sample or was sensed."""
        ids = set(self.vehicle.tolist()) | set(self.target[self.target > 0].tolist())
        return sorted(int(v) for v in ids)

    def __len__(self) -> int:
        return int(self.t.size)


def read_telemetry(path: str | Path, vehicles: Iterable[int] | None = None) -> Telemetry:
    """Read and check a telemetry table (CSV, or Parquet for a ``.parquet`` file).

    ``vehicles``: ids that must appear (the formation's), else :class:`TelemetryError`. A log
    in another layout: :func:`formation_dfd.telemetry.mapping.read_mapped`; one of our runs
    (its ``traces.nc`` or folder): :func:`formation_dfd.telemetry.traces.read_traces` (and
    ``read_mapped``, which the commands use, takes all three).

    Parameters
    ----------
    path : path
        A tidy table (the module's docstring): one row per sample, time in s, positions in
        m, east-north-up.
    vehicles : iterable of int, optional
        Ids that must appear.

    Returns
    -------
    Telemetry
        The checked samples, sorted by time.

    Raises
    ------
    TelemetryError
        An unreadable file, a missing or bad column, or samples that cannot be a log; the
        message names the row or column.

    Examples
    --------
    >>> import formation_dfd as fd
    >>> from pathlib import Path
    >>> _ = Path("log.csv").write_text(
    ...     "t,vehicle,kind,x,y,target,dx,dy\\n"
    ...     "0.0,1,gps,0.0,0.0,,,\\n"
    ...     "0.1,1,gps,0.1,0.0,,,\\n"
    ...     "0.0,2,relative,,,1,1.5,0.0\\n"
    ... )
    >>> log = fd.read_telemetry("log.csv")
    >>> log.vehicles, len(log)
    ([1, 2], 3)
    >>> fd.read_telemetry("no-such-log.csv")
    Traceback (most recent call last):
    ...
    formation_dfd.telemetry.table.TelemetryError: ...no-such-log.csv...
    """
    return check_telemetry(read_columns(path), str(path), vehicles)


def telemetry_from_arrays(
    source: str,
    t: np.ndarray,
    vehicle: np.ndarray,
    kind: np.ndarray,
    target: np.ndarray,
    position: np.ndarray,
    vehicles: Iterable[int] | None = None,
) -> Telemetry:
    """Checked telemetry from arrays (a simulator's samples, say), rows in the given order.

    ``t`` (n,) s; ``vehicle`` (n,) ids; ``kind`` (n,) index into :data:`KINDS`; ``target`` (n,)
    ids (−1 for ``gps`` rows); ``position`` (n, 3) m (NaN z allowed). The checks of
    :func:`check_telemetry`, rows named as the lines of the same table written as CSV.
    """
    t = np.asarray(t, dtype=np.float64)
    vehicle = np.asarray(vehicle, dtype=np.int64)
    kind = np.asarray(kind, dtype=np.int64)
    target = np.asarray(target, dtype=np.int64)
    position = np.asarray(position, dtype=np.float64).reshape(-1, 3)
    n = t.size
    if not all(a.shape[0] == n for a in (vehicle, kind, target, position)):
        raise TelemetryError(f"{source}: columns of different lengths")
    problems = (
        (~np.isfinite(t), "t is not a finite number"),
        (~np.all(np.isfinite(position[:, :2]), axis=1), "a position is not a finite number"),
        (vehicle < 1, "vehicle is not a vehicle id (a positive integer)"),
        ((kind < 0) | (kind >= len(KINDS)), "kind is neither gps nor relative"),
        ((kind == 1) & ((target < 1) | (target == vehicle)), "target is not another vehicle"),
        (
            np.max(np.abs(np.nan_to_num(position, nan=0.0)), axis=1) > MAX_POSITION_M,
            f"a position is farther than {MAX_POSITION_M:.0e} m: not metres in a local frame",
        ),
    )
    for mask, what in problems:
        if np.any(mask):
            raise TelemetryError(f"{source}, line {int(np.argmax(mask)) + 2}: {what}")
    joined = Telemetry(source, t, vehicle, kind, target, position, np.arange(2, n + 2))
    return _require_vehicles(_check_streams(joined), vehicles)


def read_columns(path: str | Path) -> dict[str, list[str]]:
    """A table's columns as text (CSV, or Parquet for a ``.parquet`` file), unchecked."""
    import pandas as pd

    source = Path(path)
    if not source.is_file():
        raise TelemetryError(f"{source}: no such file (give a CSV or Parquet telemetry table)")
    try:
        if source.suffix.lower() == ".parquet":
            frame = pd.read_parquet(source)
        else:
            frame = pd.read_csv(source, dtype=str, keep_default_na=False)
    except Exception as exc:
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise TelemetryError(f"{source}: not a readable table ({reason})") from None
    return {str(name): frame[name].astype(str).tolist() for name in frame.columns}


def check_telemetry(
    columns: dict[str, Sequence[str]], source: str, vehicles: Iterable[int] | None = None
) -> Telemetry:
    """Check a table given as columns of text (or numbers); the :class:`Telemetry` or the first
    :class:`TelemetryError`, naming ``source`` and the row."""
    names = {str(k).strip(): k for k in columns}
    for name in ("t", "vehicle", "kind"):
        if name not in names:
            raise TelemetryError(
                f"{source}: no column {name!r} (a telemetry table has t, vehicle, kind, then "
                "x, y, z for gps rows and target, dx, dy, dz for relative rows)"
            )
    n = len(columns[names["t"]])
    text = {name: [str(v).strip() for v in columns[key]] for name, key in names.items()}
    kinds = text["kind"]
    t = np.empty(n)
    vehicle = np.empty(n, dtype=np.int64)
    kind = np.empty(n, dtype=np.int64)
    target = np.full(n, -1, dtype=np.int64)
    position = np.full((n, 3), np.nan)
    line = np.arange(2, n + 2)
    for i in range(n):
        where = f"{source}, line {i + 2}"
        if kinds[i] not in KINDS:
            raise TelemetryError(f"{where}: kind {kinds[i]!r}; give gps or relative")
        kind[i] = KINDS.index(kinds[i])
        t[i] = _number(text["t"][i], f"{where}: t")
        vehicle[i] = _identifier(text["vehicle"][i], f"{where}: vehicle")
        wanted = _REQUIRED[kinds[i]]
        for name in wanted:
            if name not in text:
                raise TelemetryError(
                    f"{where}: a {kinds[i]} row needs column {name!r} ({', '.join(wanted)})"
                )
        if kinds[i] == "gps":
            values = [text["x"][i], text["y"][i]]
        else:
            target[i] = _identifier(text["target"][i], f"{where}: target")
            if target[i] == vehicle[i]:
                raise TelemetryError(f"{where}: vehicle {vehicle[i]} senses itself (target)")
            values = [text["dx"][i], text["dy"][i]]
        axes = wanted[-2:]
        optional = _OPTIONAL[kinds[i]]
        if optional in text and text[optional][i] not in _MISSING:
            values.append(text[optional][i])
            axes = (*axes, optional)
        for a, (value, name) in enumerate(zip(values, axes, strict=True)):
            position[i, a] = _number(value, f"{where}: {name}")
            if abs(position[i, a]) > MAX_POSITION_M:
                raise TelemetryError(
                    f"{where}: {name} = {position[i, a]:.6g} m is farther than "
                    f"{MAX_POSITION_M:.0e} m: positions must be metres in a local frame "
                    "(not degrees x 1e7, not millimetres); a mapping file converts them"
                )
    log = Telemetry(source, t, vehicle, kind, target, position, line)
    return _require_vehicles(_check_streams(log), vehicles)


def combine(logs: Sequence[Telemetry], vehicles: Iterable[int] | None = None) -> Telemetry:
    """One flight from several checked logs (one per vehicle, say); ``vehicles`` must appear.

    Each log was checked on its own; a stream split across two logs is refused (its times
    could not be checked as one)."""
    streams: dict[tuple[int, int, int], str] = {}
    for log in logs:
        keys = zip(log.vehicle.tolist(), log.kind.tolist(), log.target.tolist(), strict=True)
        for key in set(keys):
            if key in streams and streams[key] != log.source:
                what = f"vehicle {key[0]} {KINDS[key[1]]}"
                raise TelemetryError(
                    f"{log.source}: {what} is also in {streams[key]}: give each stream once"
                )
            streams[key] = log.source
    source = " + ".join(log.source for log in logs)
    joined = Telemetry(
        source,
        *(np.concatenate([getattr(log, f) for log in logs]) for f in _ARRAYS),
    )
    return _require_vehicles(joined, vehicles)


def _require_vehicles(log: Telemetry, vehicles: Iterable[int] | None) -> Telemetry:
    """``log``, if every id of ``vehicles`` produced or was sensed in a row of it."""
    if vehicles is not None:
        seen = set(log.vehicles)
        missing = [v for v in vehicles if v not in seen]
        if missing:
            raise TelemetryError(
                f"{log.source}: no row of vehicle {', '.join(map(str, missing))}, which the "
                "formation names (a log of the whole fleet, or a formation of the vehicles "
                "logged)"
            )
    return log


_ARRAYS = ("t", "vehicle", "kind", "target", "position", "line")


def _check_streams(log: Telemetry) -> Telemetry:
    """``log``, if each of its streams moves forward in time at a speed metres can have."""
    source, t, vehicle, kind, target, position = (
        log.source,
        log.t,
        log.vehicle,
        log.kind,
        log.target,
        log.position,
    )
    last: dict[tuple[int, int, int], int] = {}
    for i in range(t.size):
        key = (int(vehicle[i]), int(kind[i]), int(target[i]))
        j = last.get(key)
        last[key] = i
        if j is None:
            continue
        what = f"vehicle {key[0]} {KINDS[key[1]]}" + (f" of {key[2]}" if key[1] == 1 else "")
        where = f"{source}, line {i + 2}"
        dt = t[i] - t[j]
        if dt == 0.0:
            raise TelemetryError(
                f"{where}: duplicates line {j + 2} (the same stream, {what}, at t = {t[i]:.6g} "
                "s): remove one"
            )
        if dt < 0.0:
            raise TelemetryError(
                f"{where}: t = {t[i]:.6g} s comes after {t[j]:.6g} s (line {j + 2}) in the same "
                f"stream ({what}): sort the table by t"
            )
        if dt > MAX_TIME_JUMP_S:
            raise TelemetryError(
                f"{where}: a time jump of {dt:.6g} s after line {j + 2} ({what}): more than "
                f"{MAX_TIME_JUMP_S:g} s, a clock reset or times not in seconds (µs?); split the "
                "log or convert the times"
            )
        step = np.hypot(*(position[i, :2] - position[j, :2]))
        limit = MAX_RELATIVE_RATE_M_S if key[1] == 1 else MAX_SPEED_M_S
        if step / dt > limit:
            raise TelemetryError(
                f"{where}: {what} moved {step:.6g} m in {dt:.6g} s since line {j + 2}, "
                f"faster than {limit:g} m/s: a unit that cannot be metres and seconds"
            )
    return log


def _number(text: str, where: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise TelemetryError(f"{where}: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise TelemetryError(f"{where}: {text!r} is not a finite number")
    return value


def _identifier(text: str, where: str) -> int:
    refused = TelemetryError(f"{where}: {text!r} is not a vehicle id (a positive integer)")
    try:
        value = float(text)
    except ValueError:
        raise refused from None
    if not (math.isfinite(value) and value == int(value) and value >= 1):
        raise refused
    return int(value)


FEED_PROGRESS_ROWS = 2000  # feed reports its progress once per this many rows


def feed(
    fleet: FleetDetector,
    telemetry: Telemetry,
    progress: Callable[[int], None] | None = None,
) -> list[tuple[int, StreamStep]]:
    """Play ``telemetry`` into ``fleet`` in time order (rows of equal time in file order), then
    process its last steps; every (watcher, step) the detectors gave. ``progress(rows_done)``
    every :data:`FEED_PROGRESS_ROWS` rows and once at the end."""
    order = np.argsort(telemetry.t, kind="stable")
    out: list[tuple[int, StreamStep]] = []
    for done, i in enumerate(order):
        if progress is not None and done % FEED_PROGRESS_ROWS == 0 and done:
            progress(done)
        t, v = float(telemetry.t[i]), int(telemetry.vehicle[i])
        if telemetry.kind[i] == 0:
            out += fleet.update(t, v, telemetry.position[i, :2])
        elif v in fleet.watchers and int(telemetry.target[i]) in fleet.watchers[v].detectors:
            out += fleet.update_relative(t, v, int(telemetry.target[i]), telemetry.position[i, :2])
    if len(telemetry):
        out += fleet.advance(float(telemetry.t.max()))
    if progress is not None:
        progress(len(telemetry))
    return out
