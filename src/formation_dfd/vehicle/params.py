"""Physical parameters of one ALTAV (Appendix A of the paper).

Values printed unambiguously in Appendix A are taken as they are. The drag coefficients and the
rotor cant angle are missing from our copy of the paper; the values chosen here, and why, are in
``docs/model.md`` ("Vehicle parameters").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from formation_dfd.strict_types import SECTION_CONFIG, Flag, Int, Real  # noqa: F401


@dataclass(frozen=True)
class VehicleParams:
    """Parameters of Eq. (A1); SI units.

    The translational drag ``drag_x``/``drag_y`` sets the cruise attitude and the top speed
    (``top_speed``) and decides string stability (docs/model.md, "Drag and the string").

    Raises
    ------
    ValueError
        A parameter out of its range, naming it.

    Examples
    --------
    >>> import formation_dfd as fd
    >>> fd.VehicleParams().mass  # kg
    1.618
    """

    __pydantic_config__ = SECTION_CONFIG

    mass: Real = 1.618  # kg, M
    buoyancy: Real = 13.0  # N, F_B
    gravity: Real = 9.81  # m/s^2, so that F_g = M g
    inertia_yaw: Real = 0.995  # kg m^2, J_theta
    inertia_pitch: Real = 1.005  # kg m^2, J_gamma
    inertia_roll: Real = 1.005  # kg m^2, J_phi
    arm: Real = 0.941  # m, l_1 = l_2 = l_3 = l_4
    buoyancy_arm: Real = 0.16  # m, l_B
    cant_angle: Real = 0.2  # rad, rho (missing in the paper: chosen)
    drag_x: Real = 1.5  # N s/m, C_x (missing: chosen)
    drag_y: Real = 1.5  # N s/m, C_y (missing: chosen)
    drag_z: Real = 2.0  # N s/m, C_z (missing: chosen)
    drag_yaw: Real = 0.5  # N m s/rad, C_theta (missing: chosen)
    drag_pitch: Real = 0.5  # N m s/rad, C_gamma (missing: chosen)
    drag_roll: Real = 0.5  # N m s/rad, C_phi (missing: chosen)
    motor_max: Real = 3.5  # N, S_F: each motor's force lies in [0, S_F]

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not math.isfinite(value):
                raise ValueError(f"vehicle.{f.name} must be finite, got {value!r}")
            if f.name != "cant_angle" and value < 0:
                raise ValueError(f"vehicle.{f.name} must be >= 0, got {value!r}")
        for name in ("mass", "inertia_yaw", "inertia_pitch", "inertia_roll", "arm"):
            if getattr(self, name) <= 0:
                raise ValueError(f"vehicle.{name} must be > 0, got {getattr(self, name)!r}")
        if not 0.0 < abs(self.cant_angle) < math.pi / 2:
            raise ValueError("vehicle.cant_angle must lie in (0, pi/2) rad for the yaw loop to act")
        if self.weight <= self.buoyancy:
            raise ValueError(
                f"vehicle.buoyancy ({self.buoyancy} N) must be below the weight "
                f"({self.weight:.3f} N): the autopilot only pushes up"
            )

    @property
    def weight(self) -> float:
        """F_g = M g, N."""
        return self.mass * self.gravity

    @property
    def net_weight(self) -> float:
        """F_g − F_B, N: the total thrust that holds a level hover."""
        return self.weight - self.buoyancy

    def top_speed(self, attitude_limit: float) -> float:
        """Level cruise speed at the attitude-command limit, m/s: (F_g − F_B) tan(S)/C_x.

        Parameters
        ----------
        attitude_limit : float
            S, the largest pitch or roll command, rad.

        Examples
        --------
        At the autopilot's default limit of 0.69 rad, (15.87 − 13.0) N · tan(0.69) / 1.5 N s/m:

        >>> import formation_dfd as fd
        >>> round(fd.VehicleParams().top_speed(fd.AutopilotGains().tilt_limit), 2)  # m/s
        1.58
        """
        return self.net_weight * math.tan(attitude_limit) / self.drag_x

    def as_array(self) -> np.ndarray:
        """Pack for the compiled kernels, in the order of ``VEHICLE_FIELDS``.

        Examples
        --------
        >>> import formation_dfd as fd
        >>> packed = fd.VehicleParams().as_array()
        >>> packed.shape, float(packed[0])  # 16 parameters in SI units; the first, mass, in kg
        ((16,), 1.618)
        """
        return np.array([getattr(self, name) for name in VEHICLE_FIELDS], dtype=np.float64)


VEHICLE_FIELDS: tuple[str, ...] = tuple(f.name for f in fields(VehicleParams))
