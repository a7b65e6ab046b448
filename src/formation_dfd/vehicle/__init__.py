"""The ALTAV rigid body of Appendix A, Eq. (A1)."""

from formation_dfd.vehicle.dynamics import (
    STATE_NAMES,
    STATE_UNITS,
    hover_thrust,
    rigid_body_derivative,
)
from formation_dfd.vehicle.params import VehicleParams

__all__ = [
    "STATE_NAMES",
    "STATE_UNITS",
    "VehicleParams",
    "hover_thrust",
    "rigid_body_derivative",
]
