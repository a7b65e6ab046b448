"""The formation file: who follows whom in a logged flight, and what else each vehicle watches.

A TOML file::

    follows = { "2" = 1, "3" = 2, "4" = [2, 3] }   # each follower's predecessor(s)
    watch = { "4" = [1] }                          # optional: pairs watched, not followed

    [slot]                                         # optional: where a follower's law puts it
    spacing = 1.0                                  # m, rho* of Eq. (A4), behind along its course
    angle = 0.0                                    # rad, lambda* of Eq. (A4)

    [detection]                                    # optional: the detectors' settings
    thresholds = "analytic"                        # or "paper", or a thresholds.json
    window = 1.0                                   # any key of a scenario's [detection]

Vehicles are numbered 1..n; vehicle 1 is the leader (it follows nobody), every other vehicle
follows one or more (the graph a DAG, as in a scenario's ``graph.links``). ``[slot]`` is what
``identify --telemetry`` needs to form each follower's input (its predecessor's position less
the slot, :mod:`formation_dfd.identification.telemetry_fit`). Bad files end in one
line naming the key, as :class:`~formation_dfd.telemetry.table.TelemetryError`.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from formation_dfd.telemetry.table import TelemetryError

__all__ = ["Formation", "Slot", "read_formation"]

_KEYS = {"follows", "watch", "slot", "detection"}


@dataclass(frozen=True)
class Slot:
    """Where a follower's law puts it relative to a predecessor, Eq. (A4): ρ* (m) behind along
    its course ψ, turned by λ* (rad): p* = ρ* [cos(λ* + ψ), sin(λ* + ψ)]; the vehicle is put at
    the predecessor's position minus p*."""

    spacing: float = 1.0  # m, ρ* (the guidance's default)
    angle: float = 0.0  # rad, λ*


@dataclass(frozen=True)
class Formation:
    """A formation file, read: ``follows`` and ``watch`` by vehicle id, ``detection`` the
    detectors' settings (a scenario's ``[detection]`` keys)."""

    source: str
    n_vehicles: int
    follows: dict[int, tuple[int, ...]]
    watch: dict[int, tuple[int, ...]] = field(default_factory=dict)
    detection: dict[str, Any] = field(default_factory=dict)
    slot: Slot = field(default_factory=Slot)

    @property
    def vehicles(self) -> list[int]:
        return list(range(1, self.n_vehicles + 1))


def read_formation(path: str | Path) -> Formation:
    """Read and check a formation file (TOML)."""
    p = Path(path)
    try:
        doc = tomllib.loads(p.read_text(encoding="utf-8"))
    except OSError:
        raise TelemetryError(f"{p}: no such formation file") from None
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise TelemetryError(f"{p}: not a TOML file ({exc})") from None
    unknown = sorted(set(doc) - _KEYS)
    if unknown:
        raise TelemetryError(
            f"{p}: unknown key {unknown[0]!r}; a formation file has follows, watch, [slot], "
            "[detection]"
        )
    if not isinstance(doc.get("follows"), dict) or not doc["follows"]:
        raise TelemetryError(
            f'{p}: follows: give each follower\'s predecessor, follows = {{ "2" = 1 }}'
        )
    follows = {_id(k, p, "follows"): _ids(v, p, f"follows.{k}") for k, v in doc["follows"].items()}
    watch_doc = doc.get("watch", {})
    if not isinstance(watch_doc, dict):
        raise TelemetryError(f'{p}: watch: a table, watch = {{ "4" = [1] }}')
    watch = {_id(k, p, "watch"): _ids(v, p, f"watch.{k}") for k, v in watch_doc.items()}
    detection = doc.get("detection", {})
    if not isinstance(detection, dict):
        raise TelemetryError(f"{p}: [detection]: a table of a scenario's detection keys")
    ids = set(follows) | {j for row in follows.values() for j in row}
    ids |= set(watch) | {j for row in watch.values() for j in row}
    n = max(ids)
    missing = sorted(set(range(1, n + 1)) - ids)
    if missing:
        raise TelemetryError(
            f"{p}: vehicle {missing[0]} is in no pair: number the vehicles 1..{n} without a gap"
        )
    if 1 in follows:
        raise TelemetryError(f"{p}: follows.1: vehicle 1 is the leader and follows nobody")
    lost = [v for v in range(2, n + 1) if v not in follows]
    if lost:
        raise TelemetryError(f"{p}: follows: vehicle {lost[0]} follows nobody; only 1 leads")
    for v, row in {**follows, **watch}.items():
        if v in row:
            raise TelemetryError(f"{p}: vehicle {v} follows or watches itself")
    return Formation(str(p), n, follows, watch, dict(detection), _slot(doc.get("slot", {}), p))


def _slot(doc: object, p: Path) -> Slot:
    if not isinstance(doc, dict) or set(doc) - {"spacing", "angle"}:
        raise TelemetryError(f"{p}: [slot]: a table of spacing (m) and angle (rad)")
    values = {}
    for key, value in doc.items():
        ok = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
        if not ok or (key == "spacing" and value < 0):
            unit = "a distance of m >= 0" if key == "spacing" else "an angle in rad"
            raise TelemetryError(f"{p}: slot.{key} = {value!r}; give {unit}")
        values[key] = float(value)
    return Slot(**values)


def _id(key: object, p: Path, where: str) -> int:
    text = str(key)
    if not text.isdigit() or text.startswith("0"):
        raise TelemetryError(f"{p}: {where}: key {text!r} is not a vehicle id (1, 2, ...)")
    return int(text)


def _ids(value: object, p: Path, where: str) -> tuple[int, ...]:
    row = value if isinstance(value, list) else [value]
    if not row or not all(isinstance(v, int) and not isinstance(v, bool) and v >= 1 for v in row):
        raise TelemetryError(f"{p}: {where}: {value!r}; give a vehicle id or a list of them")
    return tuple(row)
