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
