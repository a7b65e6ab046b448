"""The scenario schema: one pydantic model, every default from the paper's dataclasses.

A scenario file is TOML. Sections ``[vehicle]``, ``[autopilot]``, ``[guidance]``,
``[sensors]``, ``[navigation]`` take the fields of the dataclasses of those subpackages (their
defaults are the paper's, or our documented choices); ``[trajectory]``, ``[graph]``,
``[[faults]]`` and ``[[relinks]]`` are defined here. Every key is optional, also inside a
sensor's table (``gps = {sigma = 0.5}`` keeps the GPS period). Unknown keys, wrong types,
non-finite numbers, negative periods, step counts beyond ``MAX_STEPS``, faults outside the run,
a vehicle that cannot hover and a fleet that cannot fit in memory are refused with one line that
names the key.
"""

from __future__ import annotations

import dataclasses
import math
import re
import tomllib
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import pydantic
from pydantic import BaseModel, ConfigDict, Field, Strict, model_validator

from formation_dfd.autopilot.pid import AutopilotGains
from formation_dfd.errors import GraphError, ScenarioError
from formation_dfd.faults.kinds import Fault
from formation_dfd.formation.graph import FormationGraph
from formation_dfd.guidance.laws import GuidanceParams
from formation_dfd.navigation.filters import NavigationParams, check_noise_ratios
from formation_dfd.scenarios.builtin_names import BUILTIN_DIR, builtin_scenarios
from formation_dfd.scenarios.resources import check_memory, free_memory_bytes, run_memory_bytes
from formation_dfd.sensors.suite import SensorSuite, sample_periods
from formation_dfd.trajectories.path import PlanarPath
from formation_dfd.vehicle.params import VehicleParams

PositiveReal = Annotated[float, Strict(), Field(gt=0, allow_inf_nan=False)]
NonNegativeReal = Annotated[float, Strict(), Field(ge=0, allow_inf_nan=False)]
FiniteReal = Annotated[float, Strict(), Field(allow_inf_nan=False)]
VehicleId = Annotated[int, Strict(), Field(ge=1)]
Seed = Annotated[int, Strict(), Field(ge=0, lt=2**64)]  # numpy's seeds and NetCDF's uint64

MAX_STEPS = 10**9
"""Most steps of dt a run may take, and most steps between two samples of a sensor or of the
record: a billion RK4 steps of one vehicle take some seven minutes on the development machine
(0.12 s for 30,000 steps of 9 vehicles), and the counts stay far inside the kernel's int64."""

# Vehicle ids as keys of graph.links: decimal, no sign, spaces or leading zeros, so that "3"
# and "03" cannot name one vehicle twice; 18 digits stay below int64 and Python's limit on
# converting long strings.
_VEHICLE_KEY = re.compile(r"[1-9][0-9]{0,17}")

# Hover (Eq. A1, level): the four motors hold F_g − F_B, λ = (F_g − F_B)/4 each. The attitude
# loops of Eq. (A2) push each motor up and down around λ (F1 = f + g + λ, F3 = −f + g + λ, ...);
# with λ above S_F/2 they have less room up than down and saturate first. Measured on the paper
# scenario (150 s, no fault): S_F = 1.5 N (λ = 0.48 S_F) flies as S_F = 3.5 N does (spacing
# error 0.66 m against 0.61 m), S_F = 1.25 N (λ = 0.57 S_F) already lets it grow to 3 m.
HOVER_SHARE_MAX = 0.5


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class TrajectorySpec(_Section):
    """The leader's reference path (Sec. IV: a 100 m square at 1 m/s)."""

    kind: Literal["square", "circle", "waypoints"] = "square"  # square | circle | waypoints
    speed: PositiveReal = 1.0  # m/s, constant along the path
    side: PositiveReal = 100.0  # m, square
    radius: PositiveReal = 50.0  # m, circle
    heading: FiniteReal = 0.0  # rad, direction of the first leg of the square
    points: list[tuple[FiniteReal, FiniteReal]] = Field(default_factory=list)  # m, waypoints
    closed: Annotated[bool, Strict()] = False  # waypoints: loop back to the first point

    @model_validator(mode="after")
    def _points_for_waypoints(self) -> TrajectorySpec:
        if self.kind == "waypoints" and len(self.points) < 2:
            raise ValueError("trajectory.points: a waypoint path needs at least 2 points [x, y]")
        # Build the path now, so that a bad one is refused when the scenario is read, not when
        # it is flown, and the message names the key.
        key = {"square": "trajectory.side", "circle": "trajectory.radius"}.get(
            self.kind, "trajectory.points"
        )
        try:
            with np.errstate(over="ignore", invalid="ignore"):  # an overflow is refused below
                path = self.build()
        except (ValueError, TypeError) as exc:
            raise ValueError(f"{key}: {exc}") from None
        if not math.isfinite(path.length):
            raise ValueError(
                f"{key}: the {self.kind} path's length overflows a float (over 1.8e308 m); "
                "give a smaller path"
            )
        if not math.isfinite(self.speed * path.length):  # bounds speed × each leg, m²/s
            raise ValueError(
                f"trajectory.speed: {self.speed:g} m/s along {path.length:g} m overflows a float "
                "in the plan's velocity; give a speed the vehicles can fly (the paper's top out at "
                "1.58 m/s)"
            )
        return self

    def build(self) -> PlanarPath:
        """The path as a :class:`PlanarPath`."""
        if self.kind == "square":
            return PlanarPath.square(self.side, self.speed, heading=self.heading)
        if self.kind == "circle":
            return PlanarPath.circle(self.radius, self.speed)
        return PlanarPath.waypoints(self.points, self.speed, closed=self.closed)


class GraphSpec(_Section):
    """The sensing graph (Sec. II.A). ``string``: N_i = {i−1}. ``links`` overrides vehicles:
    ``links = { "4" = [2, 3] }`` makes vehicle 4 sense vehicles 2 and 3."""

    kind: Literal["string"] = "string"  # string: N_i = {i−1}, before the links below
    links: dict[str, list[VehicleId]] = Field(default_factory=dict)  # {"4" = [2, 3]}: 4 senses 2, 3


class RelinkSpec(_Section):
    """A scheduled change of one vehicle's links during the run."""

    time: NonNegativeReal  # s
    vehicle: VehicleId  # the follower whose links change
    sense: list[VehicleId]  # the vehicles it senses from then on


ModelFraction = Annotated[float, Strict(), Field(gt=-1.0, lt=10.0, allow_inf_nan=False)]


class ModelErrorSpec(_Section):
    """Relative errors of a vehicle's onboard model of itself (fractions: 0.1 = 10 % high)."""

    mass_error: ModelFraction = 0.0  # believed mass = (1 + e) × true mass
    drag_error: ModelFraction = 0.0  # believed drag_x, drag_y, drag_z = (1 + e) × true
    motor_gain_error: ModelFraction = 0.0  # believed force = (1 + e) × force commanded


class OnboardModelSpec(ModelErrorSpec):
    """What each vehicle believes of itself, where it differs from the plant (issue 7, item 7).

    By default every vehicle knows its plant exactly (the paper's assumption): its navigation
    filter predicts with Eq. (A1)'s true coefficients and its feed-forward and hover trim use
    the true mass and drag. The errors above apply to every vehicle; ``vehicles`` overrides
    them per vehicle: ``vehicles = { "3" = { mass_error = -0.1 } }``.
    """

    vehicles: dict[str, ModelErrorSpec] = Field(default_factory=dict)  # {"3" = {mass_error=0.1}}

    def for_vehicle(self, vehicle: int) -> ModelErrorSpec:
        """The errors of one vehicle (1-based)."""
        return self.vehicles.get(str(vehicle), self)


# detection.thresholds, besides a file
THRESHOLD_RULES = ("paper", "analytic", "calibrated", "calibrated-glr")


class DetectionSpec(_Section):
    """The onboard detectors and the recovery (Secs. III.B-C, IV; docs/detection.md).

    Each follower watches the vehicles it follows unless ``watch`` says otherwise
    (``watch = { "4" = [3, 2] }``: vehicle 4 also watches 2, which it does not follow, so it
    is ready to take it over). Thresholds: ``"paper"`` (Sec. IV's 0.12 / 0.125 / 0.13 m for
    watchers 3-9 of a follower; the analytic value where the paper gives none), ``"analytic"``
    (Eqs. (24)-(27) for the design, per design class), or the path of a file written by
    ``formation-dfd thresholds`` (calibrated; pairs it does not list take the analytic value),
    or ``"calibrated"``: the packaged design's file, calibrated on ``paper`` at 1e-3 false
    alarms per run for the rms window, ``"calibrated-glr"`` the same for the GLR (what
    ``paper`` flies). ``evaluation``: the residue's rms over ``window`` (Sec. III.C) or the GLR
    test of a step in the watched vehicle's acceleration over the last ``glr_horizon``
    (onboard/evaluation.py; docs/detection.md D14).
    ``threshold = { "3" = 0.2 }`` sets one watcher's J_th for every vehicle it watches.
    """

    enabled: bool = False  # detectors on every follower (the built-in "paper" turns them on)
    design: str = "packaged"  # "packaged" (the paper's polytopes) or a design.json / its folder
    followers_design: Literal["followers", "followers_type2"] = "followers"  # or type-2 filter
    watcher_design: dict[str, Literal["followers", "followers_type2"]] = Field(
        default_factory=dict
    )  # {"5" = "followers_type2"}: the design watcher 5 runs on the followers it watches
    thresholds: str = "paper"  # "paper" | "analytic" | "calibrated" | a thresholds file
    threshold_scale: PositiveReal = 1.0  # every J_th multiplied by this
    threshold: dict[str, PositiveReal] = Field(default_factory=dict)  # {"3" = 0.2}: m
    window: PositiveReal = 1.0  # s, tau of the rms (Sec. IV: 1 s)
    evaluation: Literal["rms", "glr"] = "rms"  # what the alarm holds against J_th
    glr_horizon: PositiveReal = 1.0  # s, how far back the GLR looks for the step's onset
    tau_d: PositiveReal = 0.05  # s, derivative filter of Eq. (15) (Sec. IV)
    warmup: NonNegativeReal = 2.0  # s a detector runs, after it starts, before it may alarm
    # Each GPS correction of the watcher's own position estimate reaches its detectors as a
    # first-order ramp, not a step (onboard/detector.py; docs/detection.md, D7).
    gps_release: NonNegativeReal = 5.0  # s, τ_r of that ramp (0: at once, as in the paper)
    # A vehicle whose sensors disagree with its own model of itself suspects itself: its alarms
    # then re-link nobody and it flies `orphan` (onboard/detector.py; docs/detection.md, D11).
    self_check_limit: NonNegativeReal = 0.0  # mean NIS that makes it suspect (0: no check)
    self_check_window: PositiveReal = 1.0  # s, τ_c of the NIS's exponential mean
    # With an IMU, a healthy step's acceleration differs from what the vehicle's model predicts
    # by the accelerometer's noise and by the model's own error, mostly the drag on the
    # estimated velocity (c/m ≈ 0.93 1/s times its error): measured, 0.027 m/s² on the square.
    self_check_model_sigma: PositiveReal = 0.03  # m/s², that error's σ in the check's normaliser
    # A suspect keeps flying its law for suspect_hold, then flies the safe action, whether or
    # not alarms about others re-link (`recovery`); "none" only marks it suspect.
    suspect_hold: NonNegativeReal = 0.0  # s
    suspect_action: Literal["hover", "lead", "none"] = "lead"  # stop, fly its slot, or nothing
    # The plan channel: the watched vehicle's velocity against the plan's where it will be
    # (onboard/plan_check.py; docs/detection.md, D13), beside the paper's residue.
    plan_check: bool = False  # on beside Eq. (13)'s residue
    plan_threshold: PositiveReal = 0.15  # m/s, J_v of |r| on the plan's straight legs
    plan_corner_threshold: PositiveReal = 0.6  # m/s, J_c at a corner (a follower watched)
    plan_leader_corner_threshold: PositiveReal = 0.8  # m/s, J_c of the leader's watchers
    plan_corner_before: NonNegativeReal = 3.0  # m ahead of a corner from which J_c holds
    plan_corner_decay: PositiveReal = 8.0  # m: past a corner J_c − J_v decays as exp(−arc/·)
    plan_filter: PositiveReal = 1.0  # s, τ_v of the low-pass L of both velocities
    plan_lag: PositiveReal = 1.5  # s, τ_n: the watched vehicle's lag behind its plan
    plan_armed: NonNegativeReal = 40.0  # s from the mission's start (the string forming up)
    plan_persist: NonNegativeReal = 0.5  # s |r| must stay at or above its threshold
    watch: dict[str, list[VehicleId]] = Field(default_factory=dict)  # {"4" = [3, 2]}
    recovery: bool = True  # on an alarm about a followed vehicle, re-link past it (Fig. 5)
    orphan: Literal["lead", "hover"] = "lead"  # nobody left to follow: fly its slot, or stop
    sensing_range: Annotated[float, Strict(), Field(gt=0)] = math.inf  # m; inf: unlimited
    safety_distance: PositiveReal = 0.3  # m: closer than this, two vehicles are flagged

    @model_validator(mode="after")
    def _corner_allowance_above_the_straight_threshold(self) -> DetectionSpec:
        # The corner threshold decays towards J_v along the next leg: below J_v it would
        # tighten the threshold at the corners, where the string strays most.
        for name in ("plan_corner_threshold", "plan_leader_corner_threshold"):
            if getattr(self, name) < self.plan_threshold:
                raise ValueError(
                    f"detection.{name} = {getattr(self, name)} m/s is below plan_threshold = "
                    f"{self.plan_threshold} m/s; a corner's threshold must be at least the "
                    "straight legs'"
                )
        return self


class Scenario(_Section):
    """A complete, validated scenario. Build one with :func:`load_scenario` or
    :func:`scenario_from_dict`; change one with :meth:`override`.

    SI units and radians throughout (``formation-dfd show NAME`` writes every key with its
    unit).

    Examples
    --------
    >>> import formation_dfd as fd
    >>> scenario = fd.load_scenario("paper")
    >>> scenario.name, scenario.duration
    ('paper', 300.0)
    """

    name: str = "custom"
    description: str = ""
    n_vehicles: VehicleId = 9
    duration: PositiveReal = 300.0  # s
    dt: PositiveReal = 0.01  # s, RK4 step and control period (Sec. IV: 10 ms)
    record_interval: PositiveReal = 0.1  # s, sampling of the saved traces
    seed: Seed = 0
    trajectory: TrajectorySpec = Field(default_factory=TrajectorySpec)
    graph: GraphSpec = Field(default_factory=GraphSpec)
    vehicle: VehicleParams = Field(default_factory=VehicleParams)
    autopilot: AutopilotGains = Field(default_factory=AutopilotGains)
    guidance: GuidanceParams = Field(default_factory=GuidanceParams)
    sensors: SensorSuite = Field(default_factory=SensorSuite)
    navigation: NavigationParams = Field(default_factory=NavigationParams)
    faults: list[Fault] = Field(default_factory=list)
    relinks: list[RelinkSpec] = Field(default_factory=list)
    detection: DetectionSpec = Field(default_factory=DetectionSpec)
    onboard_model: OnboardModelSpec = Field(default_factory=OnboardModelSpec)

    @model_validator(mode="before")
    @classmethod
    def _fill_partial_sensors(cls, data: Any) -> Any:
        """A sensor's table that gives some of its keys takes the others from that sensor's
        defaults: ``gps = {sigma = 0.5}`` keeps the GPS period of 1 s."""
        sensors = data.get("sensors") if isinstance(data, dict) else None
        if not isinstance(sensors, dict):
            return data
        defaults = SensorSuite()
        filled = dict(sensors)
        for f in dataclasses.fields(SensorSuite):
            given, default = sensors.get(f.name), getattr(defaults, f.name)
            if isinstance(given, dict) and dataclasses.is_dataclass(default):
                filled[f.name] = {**dataclasses.asdict(default), **given}
        return {**data, "sensors": filled}

    @model_validator(mode="after")
    def _consistent(self) -> Scenario:
        # Counts first: everything after them (the graph above all) costs O(n_vehicles).
        steps = _step_count("duration", self.duration, self.dt)
        if abs(self.duration / self.dt - steps) > 1e-6 * steps:
            raise ValueError(f"duration: {self.duration} s is not a whole number of steps dt")
        every = _step_count("record_interval", self.record_interval, self.dt)
        if abs(self.record_interval / self.dt - every) > 1e-9 * every:
            raise ValueError(
                f"record_interval: {self.record_interval} s must be a whole multiple of dt "
                f"({self.dt} s)"
            )
        for name, spec in self.sensors.specs().items():
            _step_count(f"sensors.{name}.period", spec.period, self.dt)
        try:
            sample_periods(self.sensors, self.dt)
            check_noise_ratios(self.sensors, self.navigation, self.dt)
        except ValueError as exc:
            raise ValueError(str(exc)) from None
        if not math.isfinite(self.guidance.spacing * self.n_vehicles):
            raise ValueError(
                f"guidance.spacing: {self.n_vehicles} vehicles {self.guidance.spacing:g} m apart "
                "make a line longer than a float holds; give a spacing of metres"
            )
        self._check_hover()
        self._check_memory(steps // every + 1)
        for i, fault in enumerate(self.faults):
            if not 1 <= fault.vehicle <= self.n_vehicles:
                raise ValueError(
                    f"faults[{i}].vehicle: vehicle {fault.vehicle} is unknown; vehicles are "
                    f"numbered 1..{self.n_vehicles}"
                )
            if fault.time > self.duration:
                raise ValueError(
                    f"faults[{i}].time: t_f = {fault.time} s lies after the end of the run "
                    f"(duration = {self.duration} s); lengthen the run, move the fault, or drop "
                    "the faults (--no-fault)"
                )
        seen = set()
        for i, fault in enumerate(self.faults):
            if (fault.vehicle, fault.motor) in seen:
                raise ValueError(
                    f"faults[{i}]: a second fault on motor {fault.motor} of vehicle "
                    f"{fault.vehicle}; give each motor at most one fault"
                )
            seen.add((fault.vehicle, fault.motor))
        graph = self.formation_graph()
        self._check_detection()
        for i, relink in enumerate(sorted(self.relinks, key=lambda r: r.time)):
            if relink.time > self.duration:
                raise ValueError(
                    f"relinks[{i}].time: {relink.time} s lies after the end of the run; "
                    "lengthen the run or move the relink"
                )
            try:
                graph = graph.relink(relink.vehicle, relink.sense)
            except GraphError as exc:
                raise ValueError(f"relinks[{i}]: {exc}") from None
        return self

    def _check_detection(self) -> None:
        """The [detection] keys that depend on the rest: ids, window in steps, files."""
        d = self.detection
        window = _step_count("detection.window", d.window, self.dt)
        if abs(d.window / self.dt - window) > 1e-9 * window:
            raise ValueError(
                f"detection.window: {d.window} s must be a whole multiple of dt ({self.dt} s)"
            )
        for key in self.onboard_model.vehicles:
            if not _VEHICLE_KEY.fullmatch(key) or not 1 <= int(key) <= self.n_vehicles:
                raise ValueError(
                    f"onboard_model.vehicles: key {key!r} is not a vehicle of this scenario; "
                    f"write a vehicle id 1..{self.n_vehicles} in decimal"
                )
        for table in ("watch", "threshold", "watcher_design"):
            for key, value in getattr(d, table).items():
                if not _VEHICLE_KEY.fullmatch(key) or not 1 <= int(key) <= self.n_vehicles:
                    raise ValueError(
                        f"detection.{table}: key {key!r} is not a vehicle of this scenario; "
                        f"write a vehicle id 1..{self.n_vehicles} in decimal"
                    )
                if table == "watch":
                    v = int(key)
                    for j in value:
                        if not 1 <= j <= self.n_vehicles or j == v:
                            raise ValueError(
                                f"detection.watch.{key}: vehicle {v} cannot watch {j}; give "
                                f"other vehicles' ids 1..{self.n_vehicles}"
                            )
                    if len(set(value)) != len(value):
                        raise ValueError(
                            f"detection.watch.{key}: a vehicle is listed twice; list each once"
                        )
        if d.thresholds not in THRESHOLD_RULES and not Path(d.thresholds).is_file():
            raise ValueError(
                f"detection.thresholds: {d.thresholds!r} is neither 'paper', 'analytic', "
                "'calibrated', 'calibrated-glr' nor a thresholds file; write one with "
                "formation-dfd thresholds "
                "SCENARIO --out DIR"
            )
        if d.design != "packaged":
            p = Path(d.design)
            if not (p.is_file() or (p / "design.json").is_file()):
                raise ValueError(
                    f"detection.design: no design.json at {d.design!r}; give 'packaged' or the "
                    "folder written by formation-dfd design --out DIR"
                )

    def _check_hover(self) -> None:
        """Refuse motors that cannot hold a level hover with room for the attitude loops."""
        v = self.vehicle
        per_motor = v.net_weight / 4.0
        if per_motor > HOVER_SHARE_MAX * v.motor_max:
            raise ValueError(
                f"vehicle.motor_max: no vehicle can hover and steer: Eq. (A1) needs "
                f"(F_g − F_B)/4 = ({v.mass:g} kg × {v.gravity:g} m/s² − {v.buoyancy:g} N)/4 = "
                f"{per_motor:.4g} N from each motor, more than half of S_F = {v.motor_max:g} N, "
                "the room the attitude loops of Eq. (A2) need; make motor_max at least "
                f"{per_motor / HOVER_SHARE_MAX:.4g} N (or lower vehicle.mass, raise "
                "vehicle.buoyancy)"
            )

    def _check_memory(self, n_samples: int) -> None:
        """Refuse, in O(1), a fleet whose run would not fit in memory (before any graph)."""
        widest = max(
            [1]
            + [len(sense) for sense in self.graph.links.values()]
            + [len(r.sense) for r in self.relinks]
            + [len(w) + 1 for w in self.detection.watch.values()]
        )
        slots = widest if self.detection.enabled else 0  # the detectors' traces, per slot
        check_memory(
            run_memory_bytes(self.n_vehicles, n_samples, widest, slots),
            free_memory_bytes(),
            f"n_vehicles: {self.n_vehicles} vehicles over {self.duration:g} s (their traces, "
            f"one sample every {self.record_interval:g} s, and the simulator's tables)",
            "use fewer vehicles, a longer record_interval or a shorter duration",
        )

    def formation_graph(self) -> FormationGraph:
        """The sensing graph at t = 0.

        Examples
        --------
        >>> import formation_dfd as fd
        >>> print(fd.load_scenario("paper").override(n_vehicles=3, faults=[]).formation_graph())
        2<-1, 3<-2
        """
        try:
            if not self.graph.links:
                return FormationGraph.string(self.n_vehicles)
            mapping: dict[int, list[int]] = {}
            for key, value in self.graph.links.items():
                if not _VEHICLE_KEY.fullmatch(key):
                    raise GraphError(
                        f"graph.links: key {key!r} is not a vehicle number; write each id "
                        f"1..{self.n_vehicles} in decimal, without sign, spaces or leading zeros"
                    )
                mapping[int(key)] = value
            return FormationGraph.from_mapping(self.n_vehicles, mapping)
        except GraphError as exc:
            msg = str(exc)
            raise ValueError(msg if msg.startswith("graph.") else f"graph: {msg}") from None

    def path(self) -> PlanarPath:
        """The leader's reference path.

        Examples
        --------
        >>> import formation_dfd as fd
        >>> path = fd.load_scenario("paper").path()  # the 100 m square of Sec. IV at 1 m/s
        >>> path.name, path.length, path.period  # m, s
        ('square', 400.0, 400.0)
        """
        return self.trajectory.build()

    def override(self, *, source: str | None = None, **changes: Any) -> Scenario:
        """A new validated scenario with top-level keys replaced (e.g. ``n_vehicles=20``).

        Nested sections take dicts, merged into the current section at every depth:
        ``guidance={"spacing": 2}``, ``sensors={"gps": {"sigma": 0.5}}``. ``source`` names
        the scenario in error messages (say its file); default: its ``name``.

        Raises
        ------
        ScenarioError
            An unknown key, or a value the scenario's schema refuses.

        Examples
        --------
        >>> import formation_dfd as fd
        >>> fd.load_scenario("paper").override(guidance={"spacing": 2.0}).guidance.spacing
        2.0
        """
        data = self.model_dump()
        for key in changes:
            if key not in data:
                raise ScenarioError(f"scenario has no key {key!r}")
        label = f"{self.name if source is None else source} (overridden)"
        return scenario_from_dict(_merge(data, changes), source=label)


def _step_count(key: str, value: float, dt: float) -> int:
    """``value`` (s) in steps of ``dt``, rounded; refused, naming ``key``, unless 1..MAX_STEPS."""
    ratio = value / dt
    if not ratio <= MAX_STEPS:  # also catches an overflow to inf
        raise ValueError(
            f"{key}: {value:g} s is {ratio:.3g} steps of dt = {dt:g} s, more than the "
            f"{MAX_STEPS:.0e} allowed; shorten it or raise dt"
        )
    steps = round(ratio)
    if steps < 1:
        raise ValueError(f"{key}: {value:g} s is less than one step dt = {dt:g} s")
    return steps


def _merge(base: dict[str, Any], changes: dict[str, Any]) -> dict[str, Any]:
    """``base`` with ``changes`` applied, dicts merged at every depth (lists replaced)."""
    out = dict(base)
    for key, value in changes.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = value
    return out


_KEY_PATH = re.compile(r"[A-Za-z_]\w*(\[\d+\])*(\.[A-Za-z_]\w*(\[\d+\])*)*")


def _key_path(loc: tuple) -> str:
    """Pydantic's location as the scenario's key path: ``faults[0].time``, ``sensors.gps``."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            # A key that is not a plain word ("a\nb", a tab, a quote) is quoted as Python
            # would, so that the one-line message stays one line and shows what was typed.
            name = str(part)
            name = name if name.isprintable() and name.strip() == name else repr(name)
            out += f".{name}" if out else name
    return out


def _short_repr(value: Any, limit: int = 60) -> str:
    """``repr(value)``, cut to ``limit`` characters: a wrong value may be a huge table."""
    try:
        text = repr(value)
    except RecursionError:  # nested deeper than repr goes
        return f"a {type(value).__name__} nested too deeply to print"
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _format_error(exc: pydantic.ValidationError, source: str) -> str:
    parts = []
    for err in exc.errors():
        loc = _key_path(err["loc"])
        msg = err["msg"].removeprefix("Value error, ")
        if err["type"] == "extra_forbidden" or err["type"] == "unexpected_keyword_argument":
            msg = "unknown key (check its spelling against the documented scenario keys)"
        elif "input" in err and err["type"] not in ("value_error", "assertion_error"):
            msg = f"{msg} (got {_short_repr(err['input'])})"
        # A validator's message that already starts with the full key path keeps it alone
        # ("graph.links: ..." rather than "graph: graph.links: ...").
        lead = _KEY_PATH.match(msg)
        if loc and lead and (lead.group(0) == loc or lead.group(0).startswith(loc + ".")):
            parts.append(msg)
        else:
            parts.append(f"{loc}: {msg}" if loc else msg)
    return f"invalid scenario {source}: " + "; ".join(parts)


class _TrajectoryTable(_Section):
    trajectory: TrajectorySpec


def trajectory_from_dict(data: dict[str, Any], key: str = "trajectory") -> TrajectorySpec:
    """Validate a ``[trajectory]`` table on its own: the scenario's path schema wherever a
    mission plan is written (a formation file's ``[plan]``,
    :mod:`formation_dfd.telemetry.formation_file`).

    Parameters
    ----------
    data : dict
        The table's keys (``kind``, ``speed`` m/s, ``side`` m, ``radius`` m, ``heading`` rad,
        ``points`` m, ``closed``).
    key : str
        The table's name in the file, which the error messages use (``plan.points: ...``).

    Returns
    -------
    TrajectorySpec

    Raises
    ------
    ValueError
        One line naming each offending key as ``key.name``.

    Examples
    --------
    >>> trajectory_from_dict({"kind": "waypoints", "points": [[0, 0], [10, 0]]}).build().length
    10.0
    >>> trajectory_from_dict({"kind": "waypoints", "points": [[0, 0]]}, key="plan")
    Traceback (most recent call last):
    ...
    ValueError: plan.points: a waypoint path needs at least 2 points [x, y]
    """
    try:
        return _TrajectoryTable.model_validate({"trajectory": data}).trajectory
    except pydantic.ValidationError as exc:
        text = _format_error(exc, "").removeprefix("invalid scenario : ")
    except (ValueError, TypeError) as exc:  # raised by a path constructor, say
        text = f"trajectory: {exc}"
    # Each part of the message leads with its key path, ``trajectory...``: name ``key``'s.
    raise ValueError(re.sub(r"(^|; )trajectory(?=[.\[:])", rf"\g<1>{key}", text)) from None


def scenario_from_dict(data: dict[str, Any], source: str = "<dict>") -> Scenario:
    """Validate a scenario given as a dict (the parsed TOML).

    Parameters
    ----------
    data : dict
        The scenario's keys, as in its TOML file (SI units and radians: ``dt`` and
        ``duration`` in s, distances in m).
    source : str
        Where the data came from, named in the error message.

    Returns
    -------
    Scenario
        The validated scenario; keys left out take their defaults.

    Raises
    ------
    ScenarioError
        With one line naming each offending key.

    Examples
    --------
    >>> import formation_dfd as fd
    >>> fd.scenario_from_dict({"n_vehicles": 3, "duration": 10.0}).n_vehicles
    3
    >>> fd.scenario_from_dict({"n_vehicles": 0})
    Traceback (most recent call last):
    ...
    formation_dfd.errors.ScenarioError: invalid scenario <dict>: n_vehicles: ...
    """
    try:
        return Scenario.model_validate(data)
    except pydantic.ValidationError as exc:
        raise ScenarioError(_format_error(exc, source)) from None
    except (ValueError, TypeError) as exc:  # raised by a path constructor, say
        raise ScenarioError(f"invalid scenario {source}: {exc}") from None


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a built-in scenario by name (``"paper"``) or a TOML file by path.

    Parameters
    ----------
    name_or_path : str or path
        One of :func:`formation_dfd.builtin_scenarios`, or a TOML file (SI units and radians,
        ``formation-dfd show NAME`` writes every key with its unit).

    Returns
    -------
    Scenario
        The validated scenario; its
        :meth:`~formation_dfd.scenarios.schema.Scenario.override` changes keys of a copy.

    Raises
    ------
    ScenarioError
        Unknown name, missing or unreadable file, bad TOML, or invalid content.

    Examples
    --------
    >>> import formation_dfd as fd
    >>> scenario = fd.load_scenario("paper")
    >>> scenario.n_vehicles, scenario.dt
    (9, 0.01)
    >>> short = scenario.override(n_vehicles=2, duration=2.0, faults=[])
    >>> short.duration
    2.0
    """
    text_path = Path(name_or_path)
    if text_path.suffix != ".toml" and str(name_or_path) in builtin_scenarios():
        text_path = BUILTIN_DIR / f"{name_or_path}.toml"
    if not text_path.is_file():
        raise ScenarioError(
            f"no scenario {str(name_or_path)!r}: give a TOML file or one of the built-in "
            f"names {', '.join(builtin_scenarios())}"
        )
    try:
        data = tomllib.loads(text_path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{text_path}: not valid TOML: {exc}") from None
    except UnicodeDecodeError as exc:
        raise ScenarioError(
            f"{text_path}: not a text file in UTF-8 (byte {exc.object[exc.start]:#04x} at "
            f"offset {exc.start}); a scenario is a TOML text file"
        ) from None
    except RecursionError:
        raise ScenarioError(
            f"{text_path}: arrays or tables nested too deeply for the TOML reader; a scenario "
            "nests at most a few levels"
        ) from None
    except OSError as exc:
        raise ScenarioError(f"{text_path}: cannot read: {exc.strerror}") from None
    return scenario_from_dict(data, source=str(text_path))


def n_steps(scenario: Scenario) -> int:
    """Number of RK4 steps of the run."""
    return round(scenario.duration / scenario.dt)


def record_every(scenario: Scenario) -> int:
    """Steps between two saved samples."""
    return max(1, round(scenario.record_interval / scenario.dt))
