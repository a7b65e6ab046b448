"""Table 1: sensor noise and sampling periods, and the step-multiple check.

Each sensor adds zero-mean white Gaussian noise and is sampled at its own period, a whole
multiple of the integration step; between samples its output is held (sample and hold).

Reading of Table 1 (docs/model.md, "Sensors"): GPS 1 m² is a variance (σ = 1 m); sonar 2 cm² a
variance (σ ≈ 1.41 cm); the tilt and compass figure 0.0349 "rad²" is read as a standard
deviation of 0.0349 rad (2°), since σ = 0.187 rad (10.7°) would make a tilt sensor useless. Every
figure is configurable.

The paper says that vehicle i "measures the relative distance r_ij" to each j ∈ N_i with onboard
sensors, but Table 1 lists no such sensor; ``relative`` is ours: range and bearing (in the body
frame) to each sensed vehicle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from formation_dfd.strict_types import SECTION_CONFIG, Flag, Int, Real  # noqa: F401


@dataclass(frozen=True)
class SensorSpec:
    """One sensor: noise standard deviation (the unit of the measured quantity) and period (s).

    Examples
    --------
    >>> import formation_dfd as fd
    >>> fd.SensorSpec(sigma=0.1, period=0.1)
    SensorSpec(sigma=0.1, period=0.1)
    """

    __pydantic_config__ = SECTION_CONFIG

    sigma: Real
    period: Real

    def __post_init__(self) -> None:
        if not (math.isfinite(self.sigma) and self.sigma >= 0):
            raise ValueError(f"sensor sigma must be finite and >= 0, got {self.sigma!r}")
        if not (math.isfinite(self.period) and self.period > 0):
            raise ValueError(f"sensor period must be finite and > 0 s, got {self.period!r}")


_DEGREE = math.pi / 180.0  # rad


@dataclass(frozen=True)
class ImuSpec:
    """A MEMS inertial measurement unit: a triad of accelerometers and one of gyros, sampled at
    every integration step (Table 1 has none; docs/model.md, "Inertial navigation").

    The defaults are those of the Bosch Sensortec BMI088 (the IMU of many small-UAV flight
    controllers), from its datasheet (BST-BMI088-DS001, rev. 1.4, Table 1 accelerometer and
    Table 2 gyroscope, as we read them): accelerometer noise density 160 µg/√Hz, zero-g offset
    ±20 mg; gyroscope noise density 0.014 °/s/√Hz, zero-rate offset ±1 °/s, bias stability
    2 °/h. The offsets are calibrated out at rest before take-off, as flight controllers do; what
    is left (``accel_bias``, ``gyro_bias``, one tenth of the datasheet's offset and of its
    zero-rate offset's calibration accuracy: our reading, not a datasheet figure) is drawn per
    vehicle and run, and drifts as a random walk (``*_bias_walk``: the datasheet gives bias
    stability, not a random walk; ours reaches the 2 °/h over a 500 s mission for the gyro,
    and 0.1 mg over 500 s for the accelerometer).

    Fields: ``enabled`` (off: the paper's vehicles, which navigate from their commanded
    forces); ``accel_noise_density`` (m/s²)/√Hz; ``accel_bias`` m/s² (σ); ``accel_bias_walk``
    (m/s²)/√s; ``gyro_noise_density`` (rad/s)/√Hz; ``gyro_bias`` rad/s (σ);
    ``gyro_bias_walk`` (rad/s)/√s.

    Examples
    --------
    >>> import formation_dfd as fd
    >>> round(fd.ImuSpec().accel_noise_density, 5)  # 160 µg/√Hz in (m/s²)/√Hz
    0.00157
    """

    __pydantic_config__ = SECTION_CONFIG

    enabled: Flag = False
    accel_noise_density: Real = 160e-6 * 9.80665  # (m/s²)/√Hz
    accel_bias: Real = 2e-3 * 9.80665  # m/s²: σ of the bias left by the at-rest calibration
    accel_bias_walk: Real = 1e-4 * 9.80665 / 500.0**0.5  # (m/s²)/√s
    gyro_noise_density: Real = 0.014 * _DEGREE  # (rad/s)/√Hz
    gyro_bias: Real = 0.1 * _DEGREE  # rad/s: σ of the bias left by the at-rest calibration
    gyro_bias_walk: Real = 2.0 / 3600.0 * _DEGREE / 500.0**0.5  # (rad/s)/√s

    def __post_init__(self) -> None:
        for name in (
            "accel_noise_density",
            "accel_bias",
            "accel_bias_walk",
            "gyro_noise_density",
            "gyro_bias",
            "gyro_bias_walk",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"sensors.imu.{name} must be finite and >= 0, got {value!r}")
        if self.enabled and (self.accel_noise_density <= 0 or self.gyro_noise_density <= 0):
            raise ValueError(
                "sensors.imu: an enabled IMU needs accel_noise_density > 0 and "
                "gyro_noise_density > 0 (its filter's gains come from them)"
            )


CONSISTENCY_SENSORS = ("gps", "sonar", "tilt", "compass", "imu")
"""The own-consistency statistics a run records (``traces.consistency``), in their order: the
mean normalised innovation squared of each sensor's filter, and the IMU's
measured-against-commanded acceleration (docs/detection.md, D11)."""

MEASURED_NAMES = ("gps_x", "gps_y", "sonar_z", "tilt_pitch", "tilt_roll", "compass_yaw")
"""The held sensor outputs a run records (``traces.measured``), in their order."""
MEASURED_UNITS = ("m", "m", "m", "rad", "rad", "rad")
_SONAR_SIGMA = math.sqrt(2.0) * 0.01  # m: Table 1's variance of 2 cm²


@dataclass(frozen=True)
class SensorSuite:
    """All sensors of one vehicle (every vehicle carries the same suite).

    Each a :class:`SensorSpec` (σ in the unit of its quantity: m, rad; period in s);
    ``ideal`` flies noiseless sensors sampled every step.

    Examples
    --------
    >>> import formation_dfd as fd
    >>> fd.load_scenario("paper").sensors.gps.period
    1.0
    """

    __pydantic_config__ = SECTION_CONFIG

    gps: SensorSpec = field(default_factory=lambda: SensorSpec(1.0, 1.0))  # m, s: x and y
    sonar: SensorSpec = field(default_factory=lambda: SensorSpec(_SONAR_SIGMA, 0.02))  # m: z
    tilt: SensorSpec = field(default_factory=lambda: SensorSpec(0.0349, 0.01))  # rad: γ and φ
    compass: SensorSpec = field(default_factory=lambda: SensorSpec(0.0349, 0.02))  # rad: θ
    relative_range: SensorSpec = field(default_factory=lambda: SensorSpec(0.02, 0.02))  # m
    relative_bearing: SensorSpec = field(default_factory=lambda: SensorSpec(0.01, 0.02))  # rad
    ideal: Flag = False  # True: guidance and autopilot see the true state (no noise, no filter)
    imu: ImuSpec = field(default_factory=ImuSpec)  # off by default (the paper's vehicles)

    def __post_init__(self) -> None:
        if self.relative_range.period != self.relative_bearing.period:
            raise ValueError(
                "sensors.relative_range.period and sensors.relative_bearing.period must be equal"
                " (one sensor gives both)"
            )

    def specs(self) -> dict[str, SensorSpec]:
        """The sensors by name, in the order the simulator samples them.

        Examples
        --------
        >>> import formation_dfd as fd
        >>> specs = fd.SensorSuite().specs()
        >>> list(specs)
        ['gps', 'sonar', 'tilt', 'compass', 'relative']
        >>> specs["gps"]  # sigma in m, period in s (Table 1)
        SensorSpec(sigma=1.0, period=1.0)
        """
        return {
            "gps": self.gps,
            "sonar": self.sonar,
            "tilt": self.tilt,
            "compass": self.compass,
            "relative": self.relative_range,
        }


def sample_periods(suite: SensorSuite, dt: float) -> dict[str, int]:
    """Each sensor's period as a whole number of steps of ``dt``.

    Raises
    ------
    ValueError
        If a period is not a whole multiple of the step (within 1e-9 relative), naming it.
    """
    steps = {}
    for name, spec in suite.specs().items():
        ratio = spec.period / dt
        n = round(ratio)
        if n < 1 or abs(ratio - n) > 1e-9 * max(1.0, ratio):
            raise ValueError(
                f"sensors.{name}.period = {spec.period} s is not a whole multiple of the step "
                f"dt = {dt} s; choose a period k*dt with k a positive integer"
            )
        steps[name] = int(n)
    return steps
