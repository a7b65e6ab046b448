"""The formation file: who follows whom in a logged flight, and what else each vehicle watches.

A TOML file::

    follows = { "2" = 1, "3" = 2, "4" = [2, 3] }   # each follower's predecessor(s)
    watch = { "4" = [1] }                          # optional: pairs watched, not followed

    [slot]                                         # optional: where a follower's law puts it
    spacing = 1.0                                  # m, rho* of Eq. (A4), behind along its course
    angle = 0.0                                    # rad, lambda* of Eq. (A4)
    along = "course"                               # or "world": a fixed offset, world frame
    feedforward = "none"                           # or "velocity": the slot's velocity tracked

    [plan]                                         # optional: the mission plan the leader flew
    points = [[0.0, 0.0], [30.0, 0.0], [30.0, 30.0], [0.0, 30.0]]   # m, world frame (ENU)
    speed = 1.0                                    # m/s along the plan
    closed = true                                  # loop back to the first point

    [detection]                                    # optional: the detectors' settings
    thresholds = "analytic"                        # or "paper", or a thresholds.json
    window = 1.0                                   # any key of a scenario's [detection]
    plan_template = 0.5                            # m: learn the plan residue's fault-free
                                                   # mean in bins of 0.5 m (thresholds)

Vehicles are numbered 1..n; vehicle 1 is the leader (it follows nobody), every other vehicle
follows one or more (the graph a DAG, as in a scenario's ``graph.links``). ``[slot]`` is what
``identify --telemetry`` needs to form each follower's input (its predecessor's position less
the slot, :mod:`formation_dfd.identification.telemetry_fit`): ``along = "course"`` (our
guidance's, Eq. (A4)) turns it with the follower's course, ``along = "world"`` holds it fixed in
the world frame (ρ* behind along −x turned by λ*: a string that keeps its shape, as the peer
flights' ``--slot fixed``); ``feedforward = "velocity"`` says that the follower's law also
tracks the slot's velocity (a controller given a position and a velocity reference, as RotorPy's
``SE3Control`` in the peer flights), which the fit of Eq. (1) then takes as a known input.

``[plan]`` is the mission plan, in the scenario's ``[trajectory]`` schema
(:class:`~formation_dfd.scenarios.schema.TrajectorySpec`, the same path and velocities as in
our simulator): ``kind`` is ``"waypoints"`` unless given (``"square"`` with ``side`` and
``heading``, ``"circle"`` with ``radius``, as a scenario's), ``speed`` (m/s) is required. With a
plan the detectors run the plan channel beside the residue (docs/detection.md, D13; ``[detection]
plan_check = false`` turns it off); without one, the residue alone. Bad files end in one line
naming the key, as :class:`~formation_dfd.telemetry.table.TelemetryError`.

``[detection] plan_template`` is the formation file's own key, not a scenario's: a bin width
(m, 0 or absent: off) for ``thresholds --telemetry`` to learn the plan channel's fault-free
mean residue along the plan from its flights (:mod:`formation_dfd.onboard.plan_template`), kept
in the thresholds file with the thresholds calibrated on it.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from formation_dfd.scenarios.schema import TrajectorySpec, trajectory_from_dict
from formation_dfd.telemetry.table import TelemetryError

__all__ = [
    "SLOT_FEEDFORWARDS",
    "SLOT_FRAMES",
    "Formation",
    "Slot",
    "formation_from_dict",
    "formation_text",
    "read_formation",
    "run_formation",
]

_KEYS = {"follows", "watch", "slot", "plan", "detection"}
SLOT_FRAMES = ("course", "world")  # what [slot] is turned by: the follower's course, or nothing
SLOT_FEEDFORWARDS = ("none", "velocity")  # what else the follower's law tracks of its slot


@dataclass(frozen=True)
class Slot:
    """Where a follower's law puts it relative to a predecessor, Eq. (A4): ρ* (m) behind along
    its course ψ, turned by λ* (rad): p* = ρ* [cos(λ* + ψ), sin(λ* + ψ)]; the vehicle is put at
    the predecessor's position minus p*; with ``along = "world"``, ψ = 0 (a fixed offset in the
    world frame)."""

    spacing: float = 1.0  # m, ρ* (the guidance's default)
    angle: float = 0.0  # rad, λ*
    along: str = "course"  # "course": turned by the follower's course ψ; "world": ψ = 0
    feedforward: str = "none"  # "velocity": the follower's law also tracks the slot's velocity


@dataclass(frozen=True)
class Formation:
    """A formation file, read: ``follows`` and ``watch`` by vehicle id, ``detection`` the
    detectors' settings (a scenario's ``[detection]`` keys), ``plan`` the mission plan (a
    scenario's ``[trajectory]``, None if the file gives none)."""

    source: str
    n_vehicles: int
    follows: dict[int, tuple[int, ...]]
    watch: dict[int, tuple[int, ...]] = field(default_factory=dict)
    detection: dict[str, Any] = field(default_factory=dict)
    slot: Slot = field(default_factory=Slot)
    plan: TrajectorySpec | None = None
    plan_template_m: float = 0.0  # m, bins of the plan channel's template (0: none)

    @property
    def vehicles(self) -> list[int]:
        return list(range(1, self.n_vehicles + 1))


def read_formation(path: str | Path) -> Formation:
    """Read and check a formation file (TOML); or, given one of our runs (its folder or its
    ``traces.nc``), the formation file of that run (:func:`run_formation`).

    Examples
    --------
    >>> from pathlib import Path
    >>> _ = Path("f.toml").write_text(
    ...     'follows = { "2" = 1 }\\n[plan]\\npoints = [[0, 0], [30, 0], [30, 30]]\\nspeed = 1.0\\n'
    ... )
    >>> f = read_formation("f.toml")
    >>> f.follows, f.plan.kind, f.plan.build().length  # m
    ({2: (1,)}, 'waypoints', 60.0)
    """
    from formation_dfd.telemetry.traces import is_traces

    p = Path(path)
    if is_traces(p):
        return run_formation(p)
    try:
        doc = tomllib.loads(p.read_text(encoding="utf-8"))
    except OSError:
        raise TelemetryError(f"{p}: no such formation file") from None
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise TelemetryError(f"{p}: not a TOML file ({exc})") from None
    return formation_from_dict(doc, p)


def formation_from_dict(doc: dict[str, Any], p: str | Path) -> Formation:
    """Check a formation file's parsed TOML (``p``: where it came from, for the messages)."""
    p = Path(p)
    unknown = sorted(set(doc) - _KEYS)
    if unknown:
        raise TelemetryError(
            f"{p}: unknown key {unknown[0]!r}; a formation file has follows, watch, [slot], "
            "[plan], [detection]"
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
    slot = _slot(doc.get("slot", {}), p)
    plan = _plan(doc["plan"], p) if "plan" in doc else None
    detection = dict(detection)
    template = _template_bin(detection.pop("plan_template", 0.0), p, plan)
    return Formation(str(p), n, follows, watch, detection, slot, plan, template)


def _template_bin(value: object, p: Path, plan: TrajectorySpec | None) -> float:
    """``[detection] plan_template``: a bin width in m, 0 for none; it needs the plan."""
    ok = isinstance(value, int | float) and not isinstance(value, bool)
    if not ok or not (math.isfinite(value) and 0.0 <= value <= 100.0):
        raise TelemetryError(
            f"{p}: [detection] plan_template: {value!r}; give the template's bin, 0 to 100 m "
            "(0.5, say; 0 for none)"
        )
    if value > 0.0 and plan is None:
        raise TelemetryError(
            f"{p}: [detection] plan_template needs the mission plan: add a [plan] table or "
            "remove plan_template"
        )
    return float(value)


def run_formation(path: str | Path) -> Formation:
    """The formation file of one of our runs (its folder or ``traces.nc``): who followed whom
    at t = 0 (``graph``), the extra pairs watched (``detection.watch``), the slot of Eq. (A4)
    (``guidance.spacing``, ``angle``), the plan it flew (``[trajectory]``) and the detection
    keys it changed from their defaults (the plan channel's among them), so that ``detect``
    on the run's telemetry runs the detectors, plan channel included, that the run flew.

    Raises
    ------
    TelemetryError
        Neither a readable traces file nor a run folder with ``scenario.json``.
    """
    import json

    from formation_dfd.errors import ScenarioError
    from formation_dfd.scenarios.schema import scenario_from_dict

    p = Path(path)
    text = None
    try:
        if p.is_dir() and (p / "scenario.json").is_file():
            text = (p / "scenario.json").read_text(encoding="utf-8")
        else:
            import netCDF4

            nc_path = p / "traces.nc" if p.is_dir() else p
            with netCDF4.Dataset(str(nc_path), mode="r") as nc:
                text = nc.getncattr("scenario_json")
        asked = json.loads(text)
        # What the formation needs of the run, validated as a scenario (defaults for the
        # rest); JSON writes an infinite distance (sensing_range) as null: the default.
        detection = {k: v for k, v in asked.get("detection", {}).items() if v is not None}
        guidance = {k: asked.get("guidance", {}).get(k) for k in ("spacing", "angle")}
        needed = {k: asked[k] for k in ("n_vehicles", "graph", "trajectory") if k in asked}
        needed |= {"detection": detection, "guidance": guidance, "faults": []}
        scenario = scenario_from_dict(needed, str(p))
    except (OSError, AttributeError, KeyError, TypeError, ValueError, ScenarioError) as exc:
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise TelemetryError(f"{p}: not one of our runs, no formation in it ({reason})") from None
    graph = scenario.formation_graph()
    n = scenario.n_vehicles
    follows = {str(v): list(graph.predecessors_of(v)) for v in range(2, n + 1)}
    det = scenario.detection
    detection = det.model_dump(exclude_defaults=True, exclude={"enabled", "recovery", "watch"})
    detection["plan_check"] = det.plan_check
    doc: dict[str, Any] = {
        "follows": follows,
        "slot": {"spacing": scenario.guidance.spacing, "angle": scenario.guidance.angle},
        "plan": scenario.trajectory.model_dump(),
        "detection": detection,
    }
    if det.watch:
        doc["watch"] = {k: list(v) for k, v in det.watch.items()}
    return formation_from_dict(doc, p)


def formation_text(formation: Formation, comment: str = "") -> str:
    """``formation`` as a formation file (TOML) that :func:`read_formation` reads back to it.

    Examples
    --------
    >>> from formation_dfd.scenarios.schema import trajectory_from_dict
    >>> plan = trajectory_from_dict({"kind": "square", "side": 30.0})
    >>> print(formation_text(Formation("", 2, {2: (1,)}, plan=plan)), end="")
    follows = {2 = 1}
    <BLANKLINE>
    [slot]
    spacing = 1.0 # m, rho* of Eq. (A4)
    angle = 0.0 # rad, lambda* of Eq. (A4)
    along = "course"
    feedforward = "none"
    <BLANKLINE>
    [plan]
    kind = "square"
    speed = 1.0 # m/s
    side = 30.0 # m
    heading = 0.0 # rad, the first leg's direction
    """
    import tomlkit

    doc = tomlkit.document()
    if comment:
        doc.add(tomlkit.comment(comment))

    def ids(row: tuple[int, ...]) -> int | list[int]:
        return row[0] if len(row) == 1 else list(row)

    follows = tomlkit.inline_table()
    follows.update({str(v): ids(row) for v, row in sorted(formation.follows.items())})
    doc["follows"] = follows
    if formation.watch:
        watch = tomlkit.inline_table()
        watch.update({str(v): list(row) for v, row in sorted(formation.watch.items())})
        doc["watch"] = watch
    slot = tomlkit.table()
    slot.add("spacing", formation.slot.spacing)
    slot["spacing"].comment("m, rho* of Eq. (A4)")
    slot.add("angle", formation.slot.angle)
    slot["angle"].comment("rad, lambda* of Eq. (A4)")
    slot.add("along", formation.slot.along)
    slot.add("feedforward", formation.slot.feedforward)
    doc["slot"] = slot
    if formation.plan is not None:
        plan = tomlkit.table()
        spec = formation.plan
        plan.add("kind", spec.kind)
        plan.add("speed", spec.speed)
        plan["speed"].comment("m/s")
        if spec.kind == "square":
            plan.add("side", spec.side)
            plan["side"].comment("m")
            plan.add("heading", spec.heading)
            plan["heading"].comment("rad, the first leg's direction")
        elif spec.kind == "circle":
            plan.add("radius", spec.radius)
            plan["radius"].comment("m")
        else:
            plan.add("points", [list(point) for point in spec.points])
            plan["points"].comment("m, world frame")
            plan.add("closed", spec.closed)
        doc["plan"] = plan
    detection = dict(formation.detection)
    if formation.plan_template_m > 0.0:
        detection["plan_template"] = formation.plan_template_m
    if detection:
        doc["detection"] = detection
    return tomlkit.dumps(doc)


def _plan(doc: object, p: Path) -> TrajectorySpec:
    """``[plan]`` in the scenario's ``[trajectory]`` schema, ``kind`` waypoints by default."""
    keys = sorted(TrajectorySpec.model_fields)
    if not isinstance(doc, dict):
        raise TelemetryError(
            f"{p}: plan: a table, [plan] with points = [[x, y], ...] (m) and speed (m/s)"
        )
    unknown = sorted(set(doc) - set(keys))
    if unknown:
        raise TelemetryError(
            f"{p}: plan.{unknown[0]}: unknown key; [plan] takes {', '.join(keys)} (a "
            "scenario's [trajectory] keys)"
        )
    if "speed" not in doc:
        raise TelemetryError(f"{p}: plan.speed: give the plan's speed along its path, m/s")
    try:
        return trajectory_from_dict({"kind": "waypoints", **doc}, key="plan")
    except ValueError as exc:
        raise TelemetryError(f"{p}: {exc}") from None


def _slot(doc: object, p: Path) -> Slot:
    if not isinstance(doc, dict) or set(doc) - {"spacing", "angle", "along", "feedforward"}:
        raise TelemetryError(
            f"{p}: [slot]: a table of spacing (m), angle (rad), along (course or world) and "
            "feedforward (none or velocity)"
        )
    values: dict[str, Any] = {}
    doc = dict(doc)
    for key, allowed in (("along", SLOT_FRAMES), ("feedforward", SLOT_FEEDFORWARDS)):
        if key in doc:
            value = doc.pop(key)
            if value not in allowed:
                raise TelemetryError(
                    f"{p}: slot.{key} = {value!r}; give one of {', '.join(map(repr, allowed))}"
                )
            values[key] = value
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
