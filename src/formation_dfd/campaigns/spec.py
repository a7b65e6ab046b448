"""The campaign spec: what a Monte Carlo campaign varies, validated like a scenario (issue 8).

A campaign is a base scenario (a built-in name or a TOML file) and axes; its runs are the
product of the axes' values, times the seeds. A spec file is TOML::

    name = "my-campaign"
    scenario = "paper"                  # built-in name or scenario file (relative to this file)
    seeds = { count = 100, first_seed = 0 }
    faulty = "watched"                  # [2, 6]: one run per vehicle; [[2, 6]]: both in one
                                        # run; "watched" (every watched vehicle); [] fault-free
    motor = "random"                    # [1, 3] or "random" (drawn per run from its seed)
    fault_time = { range = [100.0, 200.0] }   # or a list [150.0]; a range is drawn per run
    fault_kind = ["hardover", "motor_off", "loss_of_effectiveness"]
    fault_size = [0.5]                  # effectiveness kept, loss_of_effectiveness only
    noise_scale = [1.0]                 # multiplies every sensor sigma
    model_error = [{ mass_error = 0.1 }]  # onboard model errors; {} (or omitted): none
    trajectory = ["square"]
    n_vehicles = [9]
    threshold_scale = [1.0]
    recovery = [true]

A campaign that is a union of products (the built-in ``paper-mc``) lists ``[[parts]]``: each
part takes the top-level axes and seeds and replaces those it gives.

:func:`runs` expands a spec to the canonical params of docs (mc-schema): one dict per run,
deterministic (same spec, same list, same order). Values drawn per run (``motor = "random"``,
a ``fault_time`` range) come from a generator seeded with the run's seed and the faulty
vehicle, so that the runs of one seed and vehicle share their draw across kinds, sizes and the
other axes (a paired comparison of the kinds), while each vehicle draws its own. (Until
issue 16's last campaigns the draw was the seed's alone, shared by every vehicle: a sweep of 20
seeds over 8 vehicles then held 20 motors and times, not 160, and its pooled delays leaned on
them; ``DRAWS`` names the scheme, and is part of what a store keeps of its spec, so that a
folder of the old draws is not resumed with the new ones.)

**Simultaneous faults.** An item of ``faulty`` is a vehicle (one run per vehicle) or a list of
vehicles, a *set* that fails in the same run: ``faulty = [[2, 6]]`` flies the paper's two
hardovers together, ``faulty = [2, 6]`` one at a time, ``faulty = [1, [2, 6]]`` both designs.
Every fault of a set takes the same combination of ``motor``, ``fault_time``, ``fault_kind``
and ``fault_size``; a random motor or time is drawn per fault, from its vehicle's stream: the
fault of vehicle v in a set draws exactly what a single fault of v draws with the same seed.
A run's params carry its faults as a list (``"faults"``, empty when fault-free), ordered by
vehicle.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import tomllib
from collections.abc import Sequence
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import pydantic
from pydantic import BaseModel, ConfigDict, Field, Strict, field_validator, model_validator

from formation_dfd.errors import ScenarioError

__all__ = [
    "BUILTIN_DIR",
    "CAMPAIGN_FAULT_KINDS",
    "CampaignSpec",
    "builtin_campaigns",
    "canonical_json",
    "fault_sets",
    "flight_scenario",
    "load_campaign",
    "run_key",
    "runs",
    "shrink",
    "spec_from_dict",
]

BUILTIN_DIR = Path(__file__).parent / "builtin"

CAMPAIGN_FAULT_KINDS = ("hardover", "motor_off", "lock_in_place", "loss_of_effectiveness")
"""Fault kinds a campaign varies: those a number describes (polynomial and user faults need
coefficients or a function, which a campaign's axes do not carry)."""

NO_LOSS = 1.0
"""The effectiveness a fault of another kind than loss_of_effectiveness carries in its params
(unused by the simulator for those kinds; fixed so that the params are canonical)."""

PositiveReal = Annotated[float, Strict(), Field(gt=0, allow_inf_nan=False)]
NonNegativeReal = Annotated[float, Strict(), Field(ge=0, allow_inf_nan=False)]
Fraction = Annotated[float, Strict(), Field(ge=0, le=1, allow_inf_nan=False)]
ModelFraction = Annotated[float, Strict(), Field(gt=-1.0, lt=10.0, allow_inf_nan=False)]
VehicleId = Annotated[int, Strict(), Field(ge=1)]
Motor = Annotated[int, Strict(), Field(ge=1, le=4)]
Seed = Annotated[int, Strict(), Field(ge=0, lt=2**64)]


def _nonempty(values: list, key: str) -> list:
    if not values:
        raise ValueError(f"{key}: give at least one value")
    if len({json.dumps(v, sort_keys=True) for v in values}) != len(values):
        raise ValueError(f"{key}: a value is listed twice; list each once")
    return values


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class SeedsSpec(_Section):
    """The seeds of each combination: ``first_seed + k``, k = 0..count - 1."""

    count: Annotated[int, Strict(), Field(ge=1, le=10**7)] = 20
    first_seed: Seed = 0

    @model_validator(mode="after")
    def _in_range(self) -> SeedsSpec:
        if self.first_seed + self.count - 1 >= 2**64:
            raise ValueError("seeds: first_seed + count - 1 must stay below 2**64")
        return self


class RangeSpec(_Section):
    """A range [lo, hi] of s from which each run draws its fault time (uniform)."""

    range: tuple[NonNegativeReal, NonNegativeReal]

    @model_validator(mode="after")
    def _ordered(self) -> RangeSpec:
        if not self.range[0] < self.range[1]:
            raise ValueError(f"fault_time.range: {list(self.range)} must be [lo, hi], lo < hi")
        return self


class ModelErrorAxis(_Section):
    """Relative errors of every vehicle's onboard model (0.1 = 10 % high); {} is none."""

    mass_error: ModelFraction = 0.0
    drag_error: ModelFraction = 0.0
    motor_gain_error: ModelFraction = 0.0


class AxesSpec(_Section):
    """What a campaign (or one of its parts) varies; every key optional (None: inherited)."""

    seeds: SeedsSpec | None = None
    # An item: a vehicle (a run of its own) or a set of vehicles that fail in the same run.
    faulty: Literal["watched"] | list[VehicleId | list[VehicleId]] | None = None
    motor: Literal["random"] | list[Motor] | None = None
    fault_time: RangeSpec | list[NonNegativeReal] | None = None
    fault_kind: list[Literal[CAMPAIGN_FAULT_KINDS]] | None = None  # type: ignore[valid-type]
    fault_size: list[Fraction] | None = None
    noise_scale: list[PositiveReal] | None = None
    model_error: list[ModelErrorAxis] | None = None
    trajectory: list[Literal["square", "circle"]] | None = None
    n_vehicles: list[Annotated[int, Strict(), Field(ge=1, le=10_000)]] | None = None
    threshold_scale: list[PositiveReal] | None = None
    recovery: list[Annotated[bool, Strict()]] | None = None

    @field_validator(
        "motor",
        "fault_time",
        "fault_kind",
        "fault_size",
        "noise_scale",
        "model_error",
        "trajectory",
        "n_vehicles",
        "threshold_scale",
        "recovery",
    )
    @classmethod
    def _lists_nonempty(cls, value: Any, info: pydantic.ValidationInfo) -> Any:
        if isinstance(value, list):
            dumped = [v.model_dump() if isinstance(v, BaseModel) else v for v in value]
            _nonempty(dumped, str(info.field_name))
        return value

    @field_validator("faulty", mode="before")
    @classmethod
    def _faulty_sets(cls, value: Any) -> Any:
        return _fault_sets(value) if isinstance(value, list) else value


def _is_vehicle(x: Any) -> bool:
    return isinstance(x, int) and not isinstance(x, bool) and x >= 1


def _fault_sets(items: list) -> list[int | list[int]]:
    """``faulty`` checked item by item (a vehicle or a set of vehicles) and made canonical:
    a set's vehicles in increasing order, a set of one as its vehicle alone; a vehicle or a set
    listed twice refused. Pydantic would report a bad item once per form it may take."""
    out: list[int | list[int]] = []
    for i, item in enumerate(items):
        if isinstance(item, list):
            if not item:
                raise ValueError(
                    f"faulty[{i}]: an empty set; give the vehicles that fail together in one "
                    "run, e.g. [[2, 6]] (faulty = [] flies fault-free)"
                )
            for k, v in enumerate(item):
                if not _is_vehicle(v):
                    raise ValueError(
                        f"faulty[{i}][{k}]: {_short(v)} is not a vehicle id; give integers >= 1"
                    )
            twice = sorted({v for v in item if item.count(v) > 1})
            if twice:
                raise ValueError(
                    f"faulty[{i}]: vehicle {twice[0]} is listed twice in the set {item}; a "
                    "vehicle fails once in a run"
                )
            canonical: int | list[int] = sorted(item) if len(item) > 1 else item[0]
        elif _is_vehicle(item):
            canonical = item
        else:
            raise ValueError(
                f"faulty[{i}]: {_short(item)} is neither a vehicle id (an integer >= 1) nor a "
                "list of vehicles that fail together (e.g. [2, 6])"
            )
        if canonical in out:
            what = "vehicle" if isinstance(canonical, int) else "set"
            raise ValueError(
                f"faulty[{i}]: the {what} {canonical} is listed already (faulty"
                f"[{out.index(canonical)}]); list each once"
            )
        out.append(canonical)
    return out


def _short(value: Any) -> str:
    from formation_dfd.scenarios.schema import _short_repr

    return _short_repr(value, 30)


def fault_sets(faulty: list[int | list[int]]) -> list[tuple[int, ...]]:
    """The vehicle sets of a validated ``faulty`` list: one tuple per run design."""
    return [(item,) if isinstance(item, int) else tuple(item) for item in faulty]


DEFAULT_AXES: dict[str, Any] = {
    "seeds": SeedsSpec(),
    "faulty": [],
    "motor": [1],
    "fault_time": None,  # required when faulty is not []
    "fault_kind": ["hardover"],
    "fault_size": [0.5],
    "noise_scale": [1.0],
    "model_error": [ModelErrorAxis()],
    "trajectory": None,  # the base scenario's
    "n_vehicles": None,  # the base scenario's
    "threshold_scale": [1.0],
    "recovery": [True],
}


class PartSpec(AxesSpec):
    """One product of a campaign that is a union of products."""

    name: str = ""


class CampaignSpec(AxesSpec):
    """A validated campaign spec; build one with :func:`load_campaign` or
    :func:`spec_from_dict`."""

    name: str = "custom"
    description: str = ""
    scenario: str = "paper"  # built-in scenario name or TOML file
    parts: list[PartSpec] = Field(default_factory=list)

    def resolved_parts(self) -> list[dict[str, Any]]:
        """Each part's axes, the top level's where it gives none, the defaults where neither."""
        parts = self.parts or [PartSpec()]
        out = []
        for i, part in enumerate(parts):
            axes = {}
            for key, default in DEFAULT_AXES.items():
                value = getattr(part, key)
                if value is None:
                    value = getattr(self, key)
                axes[key] = default if value is None else value
            axes["name"] = part.name or (f"part{i + 1}" if self.parts else self.name)
            out.append(axes)
        return out


# ---------------------------------------------------------------------- loading
# The keys that take one of two forms, and what to say when a value has neither.
_UNION_HINTS = {
    "faulty": (
        "a list of vehicle ids (one run each) or of sets of them failing together ([[2, 6]]), "
        '"watched" (every watched vehicle) or [] (fault-free)'
    ),
    "motor": 'a list of motors 1..4 or "random"',
    "fault_time": "a list of times in s or {range = [lo, hi]}",
    "seeds": "{count = N, first_seed = S}",
}
_TYPE_ERRORS = ("literal_error", "list_type", "model_type", "dict_type", "model_attributes_type")


def _union_errors(errors: list[dict]) -> list[dict]:
    """Pydantic reports a value of a two-form key once per form. Keep the errors of the form
    the value has (a list's bad item); if it has neither form, one error with the hint."""
    out, by_key = [], {}
    for err in errors:
        field = tuple(p for p in err["loc"] if not _is_union_tag(p))
        head = next((i for i, p in enumerate(field) if p in _UNION_HINTS), None)
        if head is None or not any(_is_union_tag(p) for p in err["loc"]):
            out.append(err)
            continue
        by_key.setdefault(field[: head + 1], []).append(err)
    for key, errs in by_key.items():
        deep = [e for e in errs if e["type"] not in _TYPE_ERRORS]
        if deep:
            out.extend(deep)
        else:
            out.append(
                {
                    "loc": key,
                    "type": "value_error",
                    "msg": f"give {_UNION_HINTS[key[-1]]}",
                    "input": errs[0].get("input"),
                    "hint": True,
                }
            )
    return out


def _format_error(exc: pydantic.ValidationError, source: str) -> str:
    from formation_dfd.scenarios.schema import _key_path, _short_repr

    parts = []
    seen = set()
    for err in _union_errors(exc.errors()):
        loc = _key_path(tuple(p for p in err["loc"] if not _is_union_tag(p)))
        if err.get("hint"):
            parts.append(f"{loc}: {err['msg']} (got {_short_repr(err['input'])})")
            continue
        msg = err["msg"].removeprefix("Value error, ")
        if err["type"] in ("extra_forbidden", "unexpected_keyword_argument"):
            msg = "unknown key (check its spelling against the documented campaign keys)"
        elif "input" in err and err["type"] not in ("value_error", "assertion_error"):
            msg = f"{msg} (got {_short_repr(err['input'])})"
        last = loc.rsplit(".", 1)[-1]
        if loc and msg.startswith((last + ":", last + ".", last + "[")):
            # A validator's message that names its key already: "fault_time.range: ..."
            line = loc[: len(loc) - len(last)] + msg
        else:
            line = f"{loc}: {msg}" if loc else msg
        if line not in seen:
            seen.add(line)
            parts.append(line)
    return f"invalid campaign {source}: " + "; ".join(parts[:4])


def _is_union_tag(part: Any) -> bool:
    """Pydantic names the union member it tried (``list[...]``, ``literal[...]``, the model's
    class name) in an error's location: not a key of the spec."""
    return isinstance(part, str) and (
        "[" in part or part in ("RangeSpec", "SeedsSpec", "ModelErrorAxis")
    )


def spec_from_dict(data: dict[str, Any], source: str = "<dict>", base_dir: Path | None = None):
    """Validate a campaign given as a dict (the parsed TOML).

    ``base_dir``: the folder a relative ``scenario`` file is read from (the spec file's).

    Raises
    ------
    ScenarioError
        With one line naming each offending key.
    """
    try:
        spec = CampaignSpec.model_validate(data)
    except pydantic.ValidationError as exc:
        raise ScenarioError(_format_error(exc, source)) from None
    return _checked(spec, source, base_dir)


def _checked(spec: CampaignSpec, source: str, base_dir: Path | None) -> CampaignSpec:
    """The checks that need the base scenario: vehicles, fault times, the scenario itself."""
    from formation_dfd.scenarios.schema import builtin_scenarios

    name = spec.scenario
    if not (Path(name).suffix != ".toml" and name in builtin_scenarios()):
        path = Path(name)
        if not path.is_absolute() and base_dir is not None:
            path = base_dir / path
        if not path.is_file():
            raise ScenarioError(
                f"invalid campaign {source}: scenario: no scenario {name!r}: give a TOML file "
                f"or one of the built-in names {', '.join(builtin_scenarios())}"
            )
        spec = spec.model_copy(update={"scenario": str(path.resolve())})
    base = _base_scenario(spec.scenario, source)
    for i, axes in enumerate(spec.resolved_parts()):
        where = f"parts[{i}]." if spec.parts else ""
        fleet = axes["n_vehicles"] or [base.n_vehicles]
        if isinstance(axes["faulty"], list):
            for i, vehicles in enumerate(fault_sets(axes["faulty"])):
                for v in vehicles:
                    if v > min(fleet):
                        of = "" if len(vehicles) == 1 else f" of the set {list(vehicles)}"
                        raise ScenarioError(
                            f"invalid campaign {source}: {where}faulty[{i}]: vehicle {v}{of} is "
                            f"unknown in a fleet of {min(fleet)}; vehicles are numbered "
                            f"1..{min(fleet)}"
                        )
        if axes["faulty"] != [] and axes["fault_time"] is None:
            raise ScenarioError(
                f"invalid campaign {source}: {where}fault_time: give the fault times "
                "(a list of s, or {range = [lo, hi]}) of the faulty runs"
            )
        times = axes["fault_time"]
        latest = (
            0.0
            if times is None
            else (times.range[1] if isinstance(times, RangeSpec) else max(times))
        )
        if axes["faulty"] != [] and latest > base.duration:
            raise ScenarioError(
                f"invalid campaign {source}: {where}fault_time: {latest:g} s lies after the end "
                f"of the runs (the scenario's duration is {base.duration:g} s)"
            )
        for n in fleet:
            for scale in axes["noise_scale"]:
                # Build one scenario per fleet size and noise: what the filters refuse (a noise
                # ratio out of range) or memory cannot hold is refused now, naming the key.
                try:
                    flight_scenario(base, n_vehicles=n, noise_scale=scale)
                except ScenarioError as exc:
                    raise ScenarioError(
                        f"invalid campaign {source}: {where}n_vehicles/noise_scale "
                        f"({n}, {scale:g}): {exc}"
                    ) from None
    return spec


def _base_scenario(name: str, source: str):
    from formation_dfd.scenarios.schema import load_scenario

    try:
        return load_scenario(name)
    except ScenarioError as exc:
        raise ScenarioError(f"invalid campaign {source}: scenario: {exc}") from None


def builtin_campaigns() -> tuple[str, ...]:
    """Names of the campaigns shipped with the package."""
    return tuple(sorted(p.stem for p in BUILTIN_DIR.glob("*.toml")))


def load_campaign(name_or_path: str | Path) -> CampaignSpec:
    """Load a built-in campaign (``"paper-mc"``, ``"smoke"``) or a campaign TOML file.

    Parameters
    ----------
    name_or_path : str or path
        A built-in name or a campaign TOML file (its base scenario, axes and seeds; SI units).

    Returns
    -------
    CampaignSpec
        The validated campaign, for :func:`formation_dfd.run_campaign`.

    Raises
    ------
    ScenarioError
        Unknown name, unreadable file, bad TOML, or invalid content (one line naming the key).

    Examples
    --------
    >>> import formation_dfd as fd
    >>> from formation_dfd.campaigns.spec import runs
    >>> spec = fd.load_campaign("smoke")
    >>> spec.name, len(runs(spec))
    ('smoke', 4)
    """
    path = Path(name_or_path)
    if path.suffix != ".toml" and str(name_or_path) in builtin_campaigns():
        path = BUILTIN_DIR / f"{name_or_path}.toml"
    if not path.is_file():
        raise ScenarioError(
            f"no campaign {str(name_or_path)!r}: give a TOML file or one of the built-in names "
            f"{', '.join(builtin_campaigns())}"
        )
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from None
    except UnicodeDecodeError:
        raise ScenarioError(f"{path}: not a text file in UTF-8; a campaign is TOML") from None
    except RecursionError:
        raise ScenarioError(f"{path}: nested too deeply for the TOML reader") from None
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read: {exc.strerror}") from None
    return spec_from_dict(data, source=str(name_or_path), base_dir=path.parent)


def shrink(spec: CampaignSpec, seeds: int) -> CampaignSpec:
    """``--seeds N``: every part at most N seeds (its first N)."""
    if seeds < 1:
        raise ScenarioError(f"--seeds: {seeds}; give at least 1")

    def cut(s: SeedsSpec | None) -> SeedsSpec | None:
        return None if s is None else s.model_copy(update={"count": min(s.count, seeds)})

    top = cut(spec.seeds or SeedsSpec())
    parts = [p.model_copy(update={"seeds": cut(p.seeds)}) for p in spec.parts]
    return spec.model_copy(update={"seeds": top, "parts": parts})


# ---------------------------------------------------------------------- canonical forms
def canonical_json(value: Any) -> str:
    """JSON with sorted keys and no spaces (mc-schema's canonical form)."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"), allow_nan=False)


def run_key(params: dict[str, Any]) -> str:
    """A run's key: the first 20 hex digits of the sha256 of its canonical params JSON."""
    return hashlib.sha256(canonical_json(params).encode()).hexdigest()[:20]


def spec_document(spec: CampaignSpec) -> dict[str, Any]:
    """What a store keeps of a spec: the spec itself and the base scenario it expands over
    (so that an edited scenario file makes another campaign, not a mixed one)."""
    base = _base_scenario(spec.scenario, spec.name)
    # The parts as resolved (defaults and inherited axes filled in): two specs that expand the
    # same way are one campaign (e.g. --seeds N at or above every part's count).
    parts = [
        {
            k: (v.model_dump(mode="json") if isinstance(v, BaseModel) else _dump(v))
            for k, v in p.items()
        }
        for p in spec.resolved_parts()
    ]
    return _json_safe(
        {
            "name": spec.name,
            "scenario": spec.scenario,
            "parts": parts,
            "draws": DRAWS,
            "base_scenario": base.model_dump(mode="json"),
        }
    )


def _dump(value: Any) -> Any:
    if isinstance(value, list):
        return [v.model_dump(mode="json") if isinstance(v, BaseModel) else v for v in value]
    return value


def _json_safe(value: Any) -> Any:
    """Non-finite floats (a scenario's unlimited sensing range) as the strings "inf", "nan"."""
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    return value


# ---------------------------------------------------------------------- expansion
def watched_vehicles(base, n_vehicles: int) -> list[int]:
    """Every vehicle (1-based) some vehicle watches at t = 0 in a fleet of ``n_vehicles``."""
    from formation_dfd.simulation.detector_tables import watch_sets

    scenario = base.override(n_vehicles=n_vehicles, faults=[], relinks=[])
    rows = watch_sets(scenario, scenario.formation_graph())
    return sorted({j for row in rows for j in row})


def _model_error(axis: ModelErrorAxis) -> dict[str, float] | None:
    d = axis.model_dump()
    return None if all(v == 0.0 for v in d.values()) else {k: float(v) for k, v in d.items()}


# The draw scheme (module docstring), kept in the store's spec document.
DRAWS = "seed-and-vehicle"


def _draw(seed: int, vehicle: int) -> np.random.Generator:
    # A stream of its own (the simulator seeds default_rng(seed) itself): the tag keeps the
    # draws apart from the run's noise.
    return np.random.default_rng([seed, 0x6D63, vehicle])


def runs(spec: CampaignSpec) -> list[dict[str, Any]]:
    """The campaign's runs as canonical params (mc-schema), in a deterministic order.

    A run appearing in two parts is listed once (its first place).
    """
    base = _base_scenario(spec.scenario, spec.name)
    out: list[dict[str, Any]] = []
    seen: set[str] = set()
    for axes in spec.resolved_parts():
        seeds = axes["seeds"]
        fleet = axes["n_vehicles"] or [base.n_vehicles]
        paths = axes["trajectory"] or [
            base.trajectory.kind if base.trajectory.kind in ("square", "circle") else "square"
        ]
        common = itertools.product(
            fleet,
            paths,
            axes["noise_scale"],
            axes["model_error"],
            axes["threshold_scale"],
            axes["recovery"],
        )
        for n, path, noise, error, scale, recovery in common:
            if axes["faulty"] == "watched":
                sets = [(v,) for v in watched_vehicles(base, n)]
            elif axes["faulty"]:
                sets = fault_sets(axes["faulty"])
            else:
                sets = [()]
            for vehicles in sets:
                for fault_axes in _fault_axes(axes, vehicles):
                    for k in range(seeds.count):
                        seed = seeds.first_seed + k
                        params = {
                            "scenario": spec.scenario,
                            "seed": seed,
                            "trajectory": path,
                            "n_vehicles": int(n),
                            "noise_scale": float(noise),
                            "model_error": _model_error(error),
                            "threshold_scale": float(scale),
                            "recovery": bool(recovery),
                            "faults": _faults(fault_axes, vehicles, seed, base.dt),
                        }
                        key = run_key(params)
                        if key not in seen:
                            seen.add(key)
                            out.append(params)
    return out


def _fault_axes(axes: dict[str, Any], vehicles: tuple[int, ...]) -> list[dict[str, Any]]:
    """The fault combinations of one set of faulty vehicles, shared by every fault of the set
    (draws still to make): [{}] fault-free."""
    if not vehicles:
        return [{}]
    motors = ["random"] if axes["motor"] == "random" else axes["motor"]
    times = axes["fault_time"]
    times = [times] if isinstance(times, RangeSpec) else times
    out = []
    for kind in axes["fault_kind"]:
        sizes = axes["fault_size"] if kind == "loss_of_effectiveness" else [NO_LOSS]
        for motor, t, size in itertools.product(motors, times, sizes):
            out.append({"motor": motor, "time": t, "kind": kind, "size": size})
    return out


def _faults(
    axes: dict[str, Any], vehicles: tuple[int, ...], seed: int, dt: float
) -> list[dict[str, Any]]:
    """The faults of one run: one per vehicle of the set (increasing ids), each with its own
    draw of a random motor and time (module docstring)."""
    out = []
    for vehicle in vehicles:
        rng = _draw(seed, vehicle)
        # Both draws are always made, in this order: a run's motor does not depend on whether
        # its time is drawn too.
        motor_draw = int(rng.integers(1, 5))
        u = float(rng.random())
        motor = motor_draw if axes["motor"] == "random" else int(axes["motor"])
        t = axes["time"]
        if isinstance(t, RangeSpec):
            lo, hi = t.range
            # Whole steps of dt: the fault acts at a step, and the params stay short decimals.
            t = round((lo + u * (hi - lo)) / dt) * dt
            t = round(t, 6)
        out.append(
            {
                "vehicle": int(vehicle),
                "motor": motor,
                "time": float(t),
                "kind": axes["kind"],
                "effectiveness": float(axes["size"]),
            }
        )
    return out


# ---------------------------------------------------------------------- a run's scenario
def flight_scenario(
    base,
    *,
    n_vehicles: int | None = None,
    trajectory: str | None = None,
    noise_scale: float = 1.0,
    model_error: dict[str, float] | None = None,
    threshold_scale: float = 1.0,
    recovery: bool = True,
    faults: Sequence[dict[str, Any]] = (),
):
    """The scenario a run flies: ``base`` with the run's params applied.

    Detection is on (a campaign measures the detectors), the base's faults replaced by the
    run's ``faults`` (params ``"faults"``: dicts of vehicle, motor, time in s, kind and
    effectiveness; none: fault-free), every sensor's sigma multiplied by ``noise_scale``,
    every vehicle's onboard model off by ``model_error``.
    """
    changes: dict[str, Any] = {"faults": [], "relinks": []}
    if n_vehicles is not None:
        changes["n_vehicles"] = n_vehicles
    if trajectory is not None and trajectory != base.trajectory.kind:
        changes["trajectory"] = {"kind": trajectory}
    if noise_scale != 1.0:
        sensors = base.sensors
        changes["sensors"] = {
            name: {"sigma": getattr(sensors, name).sigma * noise_scale}
            for name in ("gps", "sonar", "tilt", "compass", "relative_range", "relative_bearing")
        }
    if model_error is not None:
        changes["onboard_model"] = {**model_error, "vehicles": {}}
    changes["detection"] = {
        "enabled": True,
        "threshold_scale": base.detection.threshold_scale * threshold_scale,
        "recovery": recovery,
    }
    changes["faults"] = [
        {
            "vehicle": fault["vehicle"],
            "motor": fault["motor"],
            "time": fault["time"],
            "kind": fault["kind"],
            "effectiveness": fault["effectiveness"],
        }
        for fault in faults
    ]
    return base.override(source=f"{base.name} (campaign run)", **changes)
