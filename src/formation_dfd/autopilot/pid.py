"""Eq. (A2): the autopilot's PID loops, motor mixing and saturations.

Our copy of Eq. (A2) is garbled (h uses u_x, g uses u_x − φ); the mixing fixes the roles:
f tracks the pitch command (from u_x), h the roll command (from u_y), g the yaw reference and λ
the altitude z_t. With F1 = f+g+λ, F2 = −h−g+λ, F3 = −f+g+λ, F4 = h−g+λ, Eq. (A1) gives
ΣF = 4λ, pitch torque 2 l f, roll torque 2 l h and yaw torque 4 l g sin ρ (docs/model.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from formation_dfd.compiled import jit_inline
from formation_dfd.strict_types import SECTION_CONFIG, Flag, Int, Real  # noqa: F401


@dataclass(frozen=True)
class AutopilotGains:
    """Gains of Eq. (A2). Units: N per unit of the loop's error.

    The altitude and yaw gains are the paper's (p_z = 0.6, i_z = 0.2, d_z = 5; p_θ = 1, i_θ = 0,
    d_θ = 3). The pitch/roll gains are printed garbled; docs/model.md says why P = 2, I = 0.5,
    D = 1.25 is used (soft enough to give the closed-loop (ω, ξ) of Sec. IV, stiff enough to
    hold the string; the buoyancy torque F_B l_B ≈ 2.1 N m/rad eats a weaker loop).

    Examples
    --------
    >>> import formation_dfd as fd
    >>> gains = fd.AutopilotGains()
    >>> gains.altitude_p, gains.altitude_i, gains.altitude_d
    (0.6, 0.2, 5.0)
    """

    __pydantic_config__ = SECTION_CONFIG

    tilt_p: Real = 2.0  # N/rad, p_φγ
    tilt_i: Real = 0.5  # N/(rad s), i_φγ
    tilt_d: Real = 1.25  # N s/rad, d_φγ
    tilt_integral_limit: Real = 1.0  # N, clamp of i_φγ ∫e (anti-windup)
    yaw_p: Real = 1.0  # N/rad, p_θ
    yaw_i: Real = 0.0  # N/(rad s), i_θ
    yaw_d: Real = 3.0  # N s/rad, d_θ
    yaw_integral_limit: Real = 0.5  # N
    altitude_p: Real = 0.6  # N/m, p_z
    altitude_i: Real = 0.2  # N/(m s), i_z
    altitude_d: Real = 5.0  # N s/m, d_z
    altitude_integral_limit: Real = 2.0  # N
    tilt_limit: Real = 0.69  # rad, S_φγ: saturation of the pitch and roll commands
    hover_trim: Flag = True  # add (F_g − F_B)/(4 cos γ cos φ) to λ (docs/model.md)
    yaw_reference: Real = 0.0  # rad

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool):
                continue
            if not math.isfinite(value):
                raise ValueError(f"autopilot.{f.name} must be finite, got {value!r}")
            if f.name != "yaw_reference" and value < 0:
                raise ValueError(f"autopilot.{f.name} must be >= 0, got {value!r}")
        if not 0.0 < self.tilt_limit < math.pi / 2:
            raise ValueError("autopilot.tilt_limit must lie in (0, pi/2) rad")


@jit_inline
def saturate(value, low, high):
    """Sat_{a,b}(x) of Eq. (A2): x clipped to [low, high]."""
    if value > high:
        return high
    if value < low:
        return low
    return value


@jit_inline
def mix_motors(f, g, h, lam, motor_max, out):
    """Motor mixing of Eq. (A2), each force saturated to [0, S_F]; writes F1..F4 into ``out``."""
    out[0] = saturate(f + g + lam, 0.0, motor_max)
    out[1] = saturate(-h - g + lam, 0.0, motor_max)
    out[2] = saturate(-f + g + lam, 0.0, motor_max)
    out[3] = saturate(h - g + lam, 0.0, motor_max)


def mixing_matrix() -> np.ndarray:
    """The unsaturated map (f, g, h, λ) → (F1, F2, F3, F4) of Eq. (A2), shape (4, 4)."""
    return np.array(
        [
            [1.0, 1.0, 0.0, 1.0],
            [0.0, -1.0, -1.0, 1.0],
            [-1.0, 1.0, 0.0, 1.0],
            [0.0, -1.0, 1.0, 1.0],
        ]
    )
