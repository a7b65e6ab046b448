"""A leader-to-follower string of RotorPy quadrotors: a peer simulator's flights.

RotorPy (``pip install -e '.[peer]'``, github.com/spencerfolk/rotorpy) is a public multirotor
simulator with its own vehicle model (``Multirotor``: rigid body, first-order motors, rotor
drag, translational lift, parasitic drag, wind), its own controller (``SE3Control``, Lee et al.
2010) and vehicle parameters (the AscTec Hummingbird: 0.5 kg, thrust-to-weight about 10). Here
``n`` of them fly one time loop together, each stepped by its own ``Multirotor.step`` (RotorPy's
``simulate`` flies one vehicle alone, and a follower needs its predecessor's state of the same
instant):

* **the leader** (vehicle 1) flies a square
  (:meth:`~formation_dfd.trajectories.path.PlanarPath.square`, constant speed, corners turned
  at once) at a fixed altitude with RotorPy's ``SE3Control`` on its own state;
* **each follower** i knows its predecessor only through a relative position sensor, sampled
  every ``relative_period`` with Gaussian noise of ``relative_sigma`` per axis and filtered by
  a (value, rate) steady-state Kalman filter per planar axis (the gain of
  :func:`formation_dfd.navigation.filters.steady_state_gain`, predicted every step, corrected
  at each sample; between samples the relative position moves by the estimated predecessor's
  velocity minus the follower's own). Its slot, at the mission altitude, is ``spacing`` metres
  behind its predecessor: with ``slot = "fixed"`` along −x, a fixed offset in the world frame
  (the string keeps its shape and flies the square translated, each follower a square of its
  own); with ``slot = "course"`` along the predecessor's course (the direction of its
  velocity, held below 0.2 m/s; the follower uses its estimate), so that on a straight leg it
  flies where its predecessor was; the slot jumps by ``spacing`` × √2 at a corner, and a
  follower's course wobble moves its follower's slot sideways, more along the string.
  ``SE3Control`` flies the follower there: position reference = own position + estimated
  relative position − slot offset, velocity reference = the predecessor's estimated velocity;
  so the controller's errors are the slot error and the relative velocity, both from the
  sensor alone. A follower's own state (position, velocity, attitude) is its own, as a
  vehicle's autopilot knows it. (The paper's slot, Eq. (A4), turns with the follower's *own*
  course: with SE3Control's gains, 20× the paper's, and 2 m spacing, that feeds a follower's
  lateral motion back into its slot with a loop gain above 1, and the string diverges);
* **GPS**: every vehicle logs its own position every ``gps_period`` with Gaussian noise of
  ``gps_sigma`` per axis (for the log only: no vehicle flies on it).

**Faults** act on a rotor's commanded speed, before RotorPy's motor model (first order, time
constant 5 ms, clipped to [0, 1500] rad/s): ``hardover`` forces it to the maximum,
``motor_off`` to the minimum, ``loss_of_effectiveness`` scales it by √e, so that the rotor's
thrust (k_η ω²) is the fraction ``e`` of the commanded one (the ``effectiveness`` of
:class:`formation_dfd.faults.kinds.Fault`, kept: e = 0.7 is a 30 % loss). A vehicle that
reaches the ground (z ≤ 0) is down: it stays where it touched, still logging.

**Wind** is RotorPy's: a ``ConstantWind`` plus, if ``gust`` > 0, a ``SinusoidWind`` on the two
horizontal axes whose frequencies (0.05–0.3 Hz) and phases are drawn from the seed; one wind
field for the whole string (its vehicles are metres apart).

**Reproducible**: every random draw comes from ``numpy.random.SeedSequence(seed)``'s children
(one per vehicle and sensor, one for the wind), so the same seed gives the same bits; RotorPy's
own draws (motor noise, from the global NumPy generator) are switched off (its standard
deviation is 0 in the Hummingbird's parameters, and held so).

Units: SI (m, s, rad, rad/s); the world frame is RotorPy's, x east, y north, z up (ENU), the
frame of the telemetry table (:mod:`formation_dfd.telemetry.table`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from formation_dfd.errors import FormationDFDError

__all__ = [
    "ROTOR_FAULT_KINDS",
    "SLOT_RULES",
    "VEHICLES",
    "PeerSimulatorMissing",
    "RotorFault",
    "StringFlight",
    "StringFlightResult",
    "fly_string",
    "rotorpy_version",
]

RotorFaultKind = Literal["hardover", "motor_off", "loss_of_effectiveness"]
SlotRule = Literal["fixed", "course"]
SLOT_RULES: tuple[str, ...] = ("fixed", "course")
ROTOR_FAULT_KINDS: tuple[str, ...] = ("hardover", "motor_off", "loss_of_effectiveness")
VEHICLES = {
    # name -> the RotorPy module of its parameters (quad_params)
    "hummingbird": "rotorpy.vehicles.hummingbird_params",
    "crazyflie": "rotorpy.vehicles.crazyflie_params",
}
HEADING_MIN_SPEED = 0.2  # m/s: below this a course is held, not recomputed (guidance's default)
GUST_FREQUENCIES_HZ = (0.05, 0.3)  # the range the gusts' frequencies are drawn from
G = 9.81  # m/s², RotorPy's gravity


class PeerSimulatorMissing(FormationDFDError, ImportError):
    """RotorPy is not installed; the message says how to install it."""


def _import_rotorpy() -> Any:
    try:
        import rotorpy
        import rotorpy.controllers.quadrotor_control
        import rotorpy.vehicles.multirotor
        import rotorpy.wind.default_winds
    except ImportError as exc:
        raise PeerSimulatorMissing(
            f"RotorPy is not installed ({exc}): pip install -e '.[peer]' (or pip install rotorpy)"
        ) from None
    return rotorpy


def rotorpy_version() -> str:
    """The installed RotorPy's version (PeerSimulatorMissing if there is none)."""
    from importlib.metadata import version

    _import_rotorpy()
    return version("rotorpy")


@dataclass(frozen=True)
class RotorFault:
    """One rotor fault: from ``time`` on, the commanded speed of ``rotor`` of ``vehicle``.

    Parameters
    ----------
    vehicle : int
        Vehicle id, 1..n (1 is the leader).
    time : float
        Fault time t_f, s.
    kind : str
        ``hardover`` (commanded speed forced to the maximum), ``motor_off`` (to the minimum) or
        ``loss_of_effectiveness`` (scaled by √effectiveness).
    rotor : int
        Rotor 1..4, RotorPy's r1..r4 (r1 front left at +x +y, then clockwise seen from above).
    effectiveness : float
        For ``loss_of_effectiveness``: the fraction of the commanded thrust the rotor keeps, in
        [0, 1] (0.7: a 30 % loss).
    """

    vehicle: int
    time: float
    kind: RotorFaultKind = "hardover"
    rotor: int = 1
    effectiveness: float = 1.0

    def __post_init__(self) -> None:
        if self.kind not in ROTOR_FAULT_KINDS:
            raise ValueError(
                f"fault kind {self.kind!r}: give one of {', '.join(ROTOR_FAULT_KINDS)}"
            )
        if not 1 <= self.rotor <= 4:
            raise ValueError(f"fault rotor {self.rotor}: give 1..4")
        if not (math.isfinite(self.time) and self.time >= 0):
            raise ValueError(f"fault time {self.time!r}: give a finite time >= 0 s")
        if not 0.0 <= self.effectiveness <= 1.0:
            raise ValueError(f"fault effectiveness {self.effectiveness!r}: give a fraction 0..1")

    def command(self, speeds: NDArray[np.float64], low: float, high: float) -> None:
        """Apply the fault to the commanded rotor speeds (rad/s), in place."""
        k = self.rotor - 1
        if self.kind == "hardover":
            speeds[k] = high
        elif self.kind == "motor_off":
            speeds[k] = low
        else:
            speeds[k] *= math.sqrt(self.effectiveness)


def _whole_steps(period: float, dt: float, what: str) -> int:
    ratio = period / dt
    steps = round(ratio)
    if steps < 1 or abs(ratio - steps) > 1e-9 * max(1.0, ratio):
        raise ValueError(
            f"{what} = {period} s is not a whole multiple of the step dt = {dt} s; "
            "choose k*dt with k a positive integer"
        )
    return steps


@dataclass(frozen=True)
class StringFlight:
    """What a string flight is asked (SI units).

    The leader starts at the origin at ``altitude``, heading +x, its followers ``spacing``
    metres apart behind it along −x, all hovering; the square's first leg leaves along +x and
    turns counter-clockwise.
    """

    n_vehicles: int = 4  # the leader and n − 1 followers, a string 1 <- 2 <- 3 ...
    vehicle: str = "hummingbird"  # RotorPy's parameters, a key of VEHICLES
    duration: float = 90.0  # s
    dt: float = 0.01  # s, the loop's step (RotorPy's examples fly at 100 Hz)
    side: float = 30.0  # m, the square's side
    speed: float = 1.0  # m/s, the leader's speed along the square
    altitude: float = 10.0  # m above the ground
    spacing: float = 2.0  # m, each follower's slot behind its predecessor (ρ*)
    slot: SlotRule = "fixed"  # behind along −x ("fixed") or along the predecessor's course
    relative_sigma: float = 0.05  # m per axis, the relative position sensor's noise
    relative_period: float = 0.1  # s (10 Hz)
    relative_q: float = 0.3**2  # (m/s²)²/Hz, the relative filter's process noise (navigation's)
    gps_sigma: float = 0.2  # m per axis
    gps_period: float = 0.2  # s (5 Hz)
    wind: tuple[float, float, float] = (0.0, 0.0, 0.0)  # m/s, constant, world frame (ENU)
    gust: float = 0.0  # m/s, amplitude of the sinusoidal gusts on x and y
    faults: tuple[RotorFault, ...] = ()
    seed: int = 0

    def __post_init__(self) -> None:
        if self.n_vehicles < 1:
            raise ValueError(f"n_vehicles = {self.n_vehicles}: give at least 1")
        if self.slot not in SLOT_RULES:
            raise ValueError(f"slot {self.slot!r}: give one of {', '.join(SLOT_RULES)}")
        if self.vehicle not in VEHICLES:
            raise ValueError(f"vehicle {self.vehicle!r}: give one of {', '.join(VEHICLES)}")
        for name in ("duration", "dt", "side", "speed", "altitude", "spacing", "relative_q"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} = {value!r}: give a finite number > 0")
        for name in ("relative_sigma", "gps_sigma", "gust"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} = {value!r}: give a finite number >= 0")
        if len(self.wind) != 3 or not all(math.isfinite(w) for w in self.wind):
            raise ValueError(f"wind = {self.wind!r}: give three finite speeds, m/s")
        _whole_steps(self.relative_period, self.dt, "relative_period")
        _whole_steps(self.gps_period, self.dt, "gps_period")
        for f in self.faults:
            if not 1 <= f.vehicle <= self.n_vehicles:
                raise ValueError(
                    f"fault on vehicle {f.vehicle}: the string has 1..{self.n_vehicles}"
                )
        if not 0 <= self.seed < 2**64:
            raise ValueError(f"seed = {self.seed}: give an integer 0..2**64-1")

    @property
    def n_steps(self) -> int:
        return round(self.duration / self.dt)

    def as_dict(self) -> dict[str, Any]:
        """The flight as plain data (JSON-ready)."""
        out: dict[str, Any] = {f.name: getattr(self, f.name) for f in fields(self)}
        out["wind"] = list(self.wind)
        out["faults"] = [
            {g.name: getattr(fault, g.name) for g in fields(fault)} for fault in self.faults
        ]
        return out


@dataclass(frozen=True)
class StringFlightResult:
    """A string flight: the truth at every step and the samples the vehicles logged.

    Arrays over the steps (``t``: 0, dt, ..., duration) and the vehicles (index i is vehicle
    i + 1): ``position``, ``velocity`` (m, m/s, world ENU), ``quaternion`` (RotorPy's
    [i, j, k, w], body to world), ``rotor_speeds`` (rad/s), ``course`` (rad, each vehicle's
    true course, held below 0.2 m/s: the true slot's direction for its follower), ``down_at``
    (s: when each vehicle reached the
    ground, None if never). ``gps``: rows (t, vehicle, x, y, z); ``relative``: rows (t,
    vehicle, target, dx, dy, dz), in time order.
    """

    flight: StringFlight
    t: NDArray[np.float64]
    position: NDArray[np.float64]
    velocity: NDArray[np.float64]
    quaternion: NDArray[np.float64]
    rotor_speeds: NDArray[np.float64]
    course: NDArray[np.float64]
    down_at: tuple[float | None, ...]
    gps: NDArray[np.float64]
    relative: NDArray[np.float64]
    wall_time_s: float
    rotorpy_version: str = ""
    quad_params: dict[str, Any] = field(default_factory=dict, repr=False)

    @property
    def predecessor(self) -> dict[int, int]:
        """Each follower's predecessor (the string: i + 1 follows i)."""
        return {v: v - 1 for v in range(2, self.flight.n_vehicles + 1)}

    def slot(self) -> NDArray[np.float64]:
        """(steps, n, 2) m: each follower's true slot, ``spacing`` behind its predecessor's
        true position along −x (``slot = "fixed"``) or along the predecessor's true course;
        NaN for the leader."""
        out = np.full((self.t.size, self.flight.n_vehicles, 2), np.nan)
        rho = self.flight.spacing
        for v, p in self.predecessor.items():
            psi = self.course[:, p - 1] if self.flight.slot == "course" else 0.0
            out[:, v - 1, 0] = self.position[:, p - 1, 0] - rho * np.cos(psi)
            out[:, v - 1, 1] = self.position[:, p - 1, 1] - rho * np.sin(psi)
        return out

    def slot_error(self) -> NDArray[np.float64]:
        """(steps, n) m: the planar distance of each follower from its slot (NaN: leader)."""
        return np.hypot(*np.moveaxis(self.position[:, :, :2] - self.slot(), -1, 0))

    def tilt(self) -> NDArray[np.float64]:
        """(steps, n) rad: the angle between each body's z axis and the world's up."""
        q = self.quaternion
        # R[2, 2] of a unit quaternion [i, j, k, w]: 1 − 2(i² + j²).
        cos_tilt = 1.0 - 2.0 * (q[..., 0] ** 2 + q[..., 1] ** 2)
        return np.arccos(np.clip(cos_tilt, -1.0, 1.0))

    def fault_effects(self) -> list[dict[str, Any]]:
        """Per fault, what it did to its vehicle, in s after the fault (None: not within the
        flight): ``tilt_45_s`` and ``tumble_s`` (tilt beyond 45° and beyond 90°, upside
        down), ``drop_1m_s`` (1 m below its altitude at the fault), ``ground_s``."""
        tilt = self.tilt()
        out = []
        for fault in self.flight.faults:
            i = fault.vehicle - 1
            after = self.t >= fault.time - 1e-12
            k0 = int(np.argmax(after))
            z0 = self.position[k0, i, 2]

            def first(mask: NDArray[np.bool_], k0: int = k0) -> float | None:
                hits = np.flatnonzero(mask[k0:])
                return None if hits.size == 0 else float(self.t[k0 + hits[0]] - self.t[k0])

            down = self.down_at[i]
            out.append(
                {
                    "vehicle": fault.vehicle,
                    "time_s": fault.time,
                    "kind": fault.kind,
                    "rotor": fault.rotor,
                    "effectiveness": fault.effectiveness,
                    "tilt_45_s": first(tilt[:, i] > math.pi / 4),
                    "tumble_s": first(tilt[:, i] > math.pi / 2),
                    "drop_1m_s": first(self.position[:, i, 2] < z0 - 1.0),
                    "ground_s": None if down is None else down - fault.time,
                }
            )
        return out

    def summary(self, warm_up: float = 10.0) -> dict[str, Any]:
        """Headline figures: per follower the largest and rms slot error (m) from ``warm_up``
        s to the first fault (or the end), the thrust-to-weight ratio, the wall time."""
        first_fault = min((f.time for f in self.flight.faults), default=math.inf)
        calm = (self.t >= warm_up) & (self.t < first_fault)
        err = self.slot_error()
        slots = {}
        for v in self.predecessor:
            e = err[calm, v - 1]
            slots[str(v)] = (
                {"max_m": float(e.max()), "rms_m": float(np.sqrt(np.mean(e**2)))}
                if e.size
                else None
            )
        qp = self.quad_params
        thrust_to_weight = (
            qp["num_rotors"] * qp["k_eta"] * qp["rotor_speed_max"] ** 2 / (qp["mass"] * G)
            if qp
            else None
        )
        return {
            "slot_error_from_s": warm_up,
            "slot_error_until_s": min(first_fault, float(self.t[-1])),
            "slot_error": slots,
            "thrust_to_weight": thrust_to_weight,
            "faults": self.fault_effects(),
            "down_at_s": {str(i + 1): d for i, d in enumerate(self.down_at) if d is not None},
            "wall_time_s": self.wall_time_s,
            "rotorpy_version": self.rotorpy_version,
        }


@dataclass
class _RelativeFilter:
    """A follower's estimate of its predecessor: the planar relative position (m) and the
    predecessor's velocity (m/s). Between samples the relative position moves by the estimated
    velocity minus the follower's own (known: its own state), so the filter need only track
    the predecessor's acceleration, as white noise of PSD ``relative_q``."""

    gain: NDArray[np.float64]  # (2,): position gain, velocity gain (1/s)
    value: NDArray[np.float64] = field(default_factory=lambda: np.full(2, np.nan))
    rate: NDArray[np.float64] = field(default_factory=lambda: np.zeros(2))

    def correct(self, sample: NDArray[np.float64]) -> None:
        if np.isnan(self.value[0]):
            self.value = sample.copy()
            return
        innovation = sample - self.value
        self.value = self.value + self.gain[0] * innovation
        self.rate = self.rate + self.gain[1] * innovation

    def predict(self, dt: float, own_velocity: NDArray[np.float64]) -> None:
        """Over one step, ``own_velocity`` the follower's mean planar velocity on it."""
        self.value = self.value + (self.rate - own_velocity) * dt


def _quad_params(name: str) -> dict[str, Any]:
    import copy
    import importlib

    params = copy.deepcopy(importlib.import_module(VEHICLES[name]).quad_params)
    params["motor_noise_std"] = 0.0  # RotorPy draws it from the global generator: not ours
    return params


def _wind(flight: StringFlight, rng: np.random.Generator) -> Any:
    from rotorpy.wind.default_winds import ConstantWind, SinusoidWind

    constant = ConstantWind(*flight.wind)
    if flight.gust == 0.0:
        return constant
    frequencies = np.append(rng.uniform(*GUST_FREQUENCIES_HZ, size=2), 0.0)
    phases = np.append(rng.uniform(0.0, 1.0, size=2) / frequencies[:2], 0.0)
    amplitudes = np.array([flight.gust, flight.gust, 0.0])
    gusts = SinusoidWind(amplitudes=amplitudes, frequencies=frequencies, phase=phases)

    class _Wind:
        def update(self, t: float, position: NDArray[np.float64]) -> NDArray[np.float64]:
            return constant.update(t, position) + gusts.update(t, position)

    return _Wind()


def _flat_output(position: Sequence[float], velocity: Sequence[float]) -> dict[str, Any]:
    """SE3Control's reference (RotorPy's flat outputs): position, velocity, the rest zero."""
    zero = np.zeros(3)
    return {
        "x": np.asarray(position, dtype=float),
        "x_dot": np.asarray(velocity, dtype=float),
        "x_ddot": zero,
        "x_dddot": zero,
        "x_ddddot": zero,
        "yaw": 0.0,
        "yaw_dot": 0.0,
        "yaw_ddot": 0.0,
    }


def fly_string(flight: StringFlight, progress: Any = None) -> StringFlightResult:
    """Fly a string of RotorPy quadrotors (see the module docstring).

    Parameters
    ----------
    flight : StringFlight
    progress : callable, optional
        Called as ``progress(t, duration)`` (s) about once per simulated second.

    Returns
    -------
    StringFlightResult
    """
    _import_rotorpy()
    from rotorpy.controllers.quadrotor_control import SE3Control
    from rotorpy.vehicles.multirotor import Multirotor

    from formation_dfd.navigation.filters import steady_state_gain
    from formation_dfd.trajectories.path import PlanarPath, reference

    started = time.perf_counter()
    n, dt, steps = flight.n_vehicles, flight.dt, flight.n_steps
    params = _quad_params(flight.vehicle)
    low, high = float(params["rotor_speed_min"]), float(params["rotor_speed_max"])
    hover = math.sqrt(params["mass"] * G / (params["num_rotors"] * params["k_eta"]))
    seeds = np.random.SeedSequence(flight.seed).spawn(2 * n + 1)
    gps_rng = [np.random.default_rng(s) for s in seeds[:n]]
    rel_rng = [np.random.default_rng(s) for s in seeds[n : 2 * n]]
    wind = _wind(flight, np.random.default_rng(seeds[2 * n]))
    path = PlanarPath.square(side=flight.side, speed=flight.speed)
    rel_steps = _whole_steps(flight.relative_period, dt, "relative_period")
    gps_steps = _whole_steps(flight.gps_period, dt, "gps_period")
    gain = steady_state_gain(dt, rel_steps, max(flight.relative_sigma, 1e-6), flight.relative_q)

    vehicles, controllers, states = [], [], []
    for i in range(n):
        state = {
            "x": np.array([-i * flight.spacing, 0.0, flight.altitude]),
            "v": np.zeros(3),
            "q": np.array([0.0, 0.0, 0.0, 1.0]),
            "w": np.zeros(3),
            "wind": np.zeros(3),
            "rotor_speeds": np.full(4, hover),
        }
        vehicles.append(Multirotor(params, initial_state=state, enable_ground=False))
        controllers.append(SE3Control(params))
        states.append(state)
    filters = [_RelativeFilter(gain) for _ in range(n)]
    course = np.zeros(n)  # each vehicle's true course (the truth's slots)
    seen_course = np.zeros(n)  # each follower's estimate of its predecessor's course
    down_at: list[float | None] = [None] * n
    faults = sorted(flight.faults, key=lambda f: f.time)

    shape = (steps + 1, n)
    position, velocity = np.empty((*shape, 3)), np.empty((*shape, 3))
    quaternion, rotors, courses = np.empty((*shape, 4)), np.empty((*shape, 4)), np.empty(shape)
    gps_rows: list[tuple[float, ...]] = []
    rel_rows: list[tuple[float, ...]] = []
    next_report = 1.0
    for k in range(steps + 1):
        t = k * dt
        for i, s in enumerate(states):
            position[k, i], velocity[k, i] = s["x"], s["v"]
            quaternion[k, i], rotors[k, i] = s["q"], s["rotor_speeds"]
            speed = math.hypot(s["v"][0], s["v"][1])
            if speed >= HEADING_MIN_SPEED and down_at[i] is None:
                course[i] = math.atan2(s["v"][1], s["v"][0])
            courses[k, i] = course[i]
        if k % gps_steps == 0:
            for i, s in enumerate(states):
                z = s["x"] + gps_rng[i].normal(0.0, flight.gps_sigma, 3)
                gps_rows.append((t, i + 1, *z))
        if k % rel_steps == 0:
            for i in range(1, n):
                d = states[i - 1]["x"] - states[i]["x"]
                z = d + rel_rng[i].normal(0.0, flight.relative_sigma, 3)
                rel_rows.append((t, i + 1, i, *z))
                filters[i].correct(z[:2])
        if k == steps:
            break
        for i, s in enumerate(states):
            if down_at[i] is not None:
                continue
            s["wind"] = np.asarray(wind.update(t, s["x"]), dtype=float)
            if i == 0:
                p, v = reference(path, t)
                flat = _flat_output((*p, flight.altitude), (*v, 0.0))
            else:
                f = filters[i]
                if flight.slot == "course" and math.hypot(*f.rate) >= HEADING_MIN_SPEED:
                    seen_course[i] = math.atan2(f.rate[1], f.rate[0])
                slot = np.array([math.cos(seen_course[i]), math.sin(seen_course[i])])
                goal = s["x"][:2] + f.value - flight.spacing * slot
                flat = _flat_output((*goal, flight.altitude), (*f.rate, 0.0))
            control = controllers[i].update(t, s, flat)
            speeds = np.array(control["cmd_motor_speeds"], dtype=float)
            for fault in faults:
                if fault.vehicle == i + 1 and t >= fault.time:
                    fault.command(speeds, low, high)
            control["cmd_motor_speeds"] = speeds
            states[i] = vehicles[i].step(s, control, dt)
            if i > 0:
                filters[i].predict(dt, 0.5 * (s["v"][:2] + states[i]["v"][:2]))
            if states[i]["x"][2] <= 0.0:
                down_at[i] = t + dt
                landed = states[i]
                landed["x"] = np.array([landed["x"][0], landed["x"][1], 0.0])
                landed["v"], landed["w"] = np.zeros(3), np.zeros(3)
                landed["rotor_speeds"] = np.zeros(4)
        if progress is not None and t + dt >= next_report:
            progress(t + dt, flight.duration)
            next_report += 1.0

    return StringFlightResult(
        flight=flight,
        t=np.arange(steps + 1) * dt,
        position=position,
        velocity=velocity,
        quaternion=quaternion,
        rotor_speeds=rotors,
        course=courses,
        down_at=tuple(down_at),
        gps=np.array(gps_rows, dtype=float).reshape(-1, 5),
        relative=np.array(rel_rows, dtype=float).reshape(-1, 6),
        wall_time_s=time.perf_counter() - started,
        rotorpy_version=rotorpy_version(),
        quad_params=params,
    )
