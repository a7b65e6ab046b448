"""Eq. (A1): the 6-DOF rigid-body model of the ALTAV, as a pure compiled function.

State of one vehicle, shape (12,), SI units, z positive down::

    0 x  1 y  2 z  3 yaw θ  4 pitch γ  5 roll φ      (m, m, m, rad, rad, rad)
    6 ẋ  7 ẏ  8 ż  9 θ̇     10 γ̇       11 φ̇          (m/s, rad/s)

The fleet's state is one array of shape (n_vehicles, 12); nothing else packs or unpacks it.
"""

from __future__ import annotations

import math

import numpy as np

from formation_dfd.compiled import jit, jit_inline
from formation_dfd.vehicle.params import VEHICLE_FIELDS, VehicleParams

STATE_NAMES: tuple[str, ...] = (
    "x",
    "y",
    "z",
    "yaw",
    "pitch",
    "roll",
    "vx",
    "vy",
    "vz",
    "yaw_rate",
    "pitch_rate",
    "roll_rate",
)
STATE_UNITS: tuple[str, ...] = ("m",) * 3 + ("rad",) * 3 + ("m/s",) * 3 + ("rad/s",) * 3
N_STATES = 12

# Indices into VehicleParams.as_array(); module-level ints are compile-time constants for Numba.
P_MASS = VEHICLE_FIELDS.index("mass")
P_BUOYANCY = VEHICLE_FIELDS.index("buoyancy")
P_GRAVITY = VEHICLE_FIELDS.index("gravity")
P_J_YAW = VEHICLE_FIELDS.index("inertia_yaw")
P_J_PITCH = VEHICLE_FIELDS.index("inertia_pitch")
P_J_ROLL = VEHICLE_FIELDS.index("inertia_roll")
P_ARM = VEHICLE_FIELDS.index("arm")
P_ARM_B = VEHICLE_FIELDS.index("buoyancy_arm")
P_CANT = VEHICLE_FIELDS.index("cant_angle")
P_CX = VEHICLE_FIELDS.index("drag_x")
P_CY = VEHICLE_FIELDS.index("drag_y")
P_CZ = VEHICLE_FIELDS.index("drag_z")
P_CYAW = VEHICLE_FIELDS.index("drag_yaw")
P_CPITCH = VEHICLE_FIELDS.index("drag_pitch")
P_CROLL = VEHICLE_FIELDS.index("drag_roll")
P_MOTOR_MAX = VEHICLE_FIELDS.index("motor_max")


# Rows of ``derivative_coefficients``: Eq. (A1) divided through by the masses and inertias.
K_INV_MASS = 0
K_DRAG_X = 1
K_DRAG_Y = 2
K_DRAG_Z = 3
K_NET_GRAVITY = 4
K_YAW_ARM = 5
K_YAW_DRAG = 6
K_PITCH_ARM = 7
K_PITCH_BUOY = 8
K_PITCH_DRAG = 9
K_ROLL_ARM = 10
K_ROLL_BUOY = 11
K_ROLL_DRAG = 12
N_COEFFICIENTS = 13


@jit_inline
def derivative_coefficients(p, out):
    """Eq. (A1)'s coefficients per unit mass or inertia, from ``VehicleParams.as_array()``.

    The RK4 step multiplies by these instead of dividing by M and J four times per step.
    """
    inv_m = 1.0 / p[P_MASS]
    out[K_INV_MASS] = inv_m
    out[K_DRAG_X] = p[P_CX] * inv_m
    out[K_DRAG_Y] = p[P_CY] * inv_m
    out[K_DRAG_Z] = p[P_CZ] * inv_m
    out[K_NET_GRAVITY] = (p[P_MASS] * p[P_GRAVITY] - p[P_BUOYANCY]) * inv_m
    out[K_YAW_ARM] = p[P_ARM] * math.sin(p[P_CANT]) / p[P_J_YAW]
    out[K_YAW_DRAG] = p[P_CYAW] / p[P_J_YAW]
    out[K_PITCH_ARM] = p[P_ARM] / p[P_J_PITCH]
    out[K_PITCH_BUOY] = p[P_BUOYANCY] * p[P_ARM_B] / p[P_J_PITCH]
    out[K_PITCH_DRAG] = p[P_CPITCH] / p[P_J_PITCH]
    out[K_ROLL_ARM] = p[P_ARM] / p[P_J_ROLL]
    out[K_ROLL_BUOY] = p[P_BUOYANCY] * p[P_ARM_B] / p[P_J_ROLL]
    out[K_ROLL_DRAG] = p[P_CROLL] / p[P_J_ROLL]


@jit_inline
def derivative_with_trig(state, forces, c, sp, cp, sr, cr, out):
    """Eq. (A1) given its coefficients ``c`` (:func:`derivative_coefficients`) and the sines and
    cosines of pitch and roll (sin γ, cos γ, sin φ, cos φ), which the RK4 step reuses.

    See :func:`rigid_body_derivative` for the equations.
    """
    f1 = forces[0]
    f2 = forces[1]
    f3 = forces[2]
    f4 = forces[3]
    total = f1 + f2 + f3 + f4
    out[0] = state[6]
    out[1] = state[7]
    out[2] = state[8]
    out[3] = state[9]
    out[4] = state[10]
    out[5] = state[11]
    out[6] = total * sp * c[K_INV_MASS] - c[K_DRAG_X] * state[6]
    out[7] = total * sr * c[K_INV_MASS] - c[K_DRAG_Y] * state[7]
    out[8] = c[K_NET_GRAVITY] - total * cp * cr * c[K_INV_MASS] - c[K_DRAG_Z] * state[8]
    out[9] = (f1 - f2 + f3 - f4) * c[K_YAW_ARM] - c[K_YAW_DRAG] * state[9]
    out[10] = (f1 - f3) * c[K_PITCH_ARM] - c[K_PITCH_BUOY] * sp - c[K_PITCH_DRAG] * state[10]
    out[11] = (f4 - f2) * c[K_ROLL_ARM] - c[K_ROLL_BUOY] * sr - c[K_ROLL_DRAG] * state[11]


@jit
def rigid_body_derivative(state, forces, p, out):
    """Write d(state)/dt of Eq. (A1) into ``out``.

    Parameters
    ----------
    state : ndarray, shape (12,)
        Vehicle state (see module docstring).
    forces : ndarray, shape (4,)
        Motor forces F_1..F_4 actually produced, N (after saturation and faults).
    p : ndarray
        ``VehicleParams.as_array()``.
    out : ndarray, shape (12,)
        Written in place.

    Notes
    -----
    Eq. (A1), with z positive down (gravity enters +, buoyancy and thrust −)::

        M ẍ = ΣF sin γ − C_x ẋ           M ÿ = ΣF sin φ − C_y ẏ
        M z̈ = −ΣF cos γ cos φ − F_B + F_g − C_z ż
        J_θ θ̈ = (F1 l1 − F2 l2 + F3 l3 − F4 l4) sin ρ − C_θ θ̇
        J_γ γ̈ = F1 l1 − F3 l3 − F_B l_B sin γ − C_γ γ̇
        J_φ φ̈ = −F2 l2 + F4 l4 − F_B l_B sin φ − C_φ φ̇

    The paper's last line lacks its ``φ̇``; the drag term is restored by symmetry with pitch.
    """
    c = np.empty(N_COEFFICIENTS)
    derivative_coefficients(p, c)
    derivative_with_trig(
        state,
        forces,
        c,
        math.sin(state[4]),
        math.cos(state[4]),
        math.sin(state[5]),
        math.cos(state[5]),
        out,
    )


def hover_thrust(params: VehicleParams, pitch: float = 0.0, roll: float = 0.0) -> float:
    """Total thrust ΣF that holds altitude at the given attitude, N: (F_g − F_B)/(cos γ cos φ)."""
    return params.net_weight / (math.cos(pitch) * math.cos(roll))


def derivative(state: np.ndarray, forces: np.ndarray, params: VehicleParams) -> np.ndarray:
    """Eq. (A1) for one vehicle, allocating; for tests and notebooks."""
    out = np.empty(N_STATES)
    rigid_body_derivative(
        np.ascontiguousarray(state, dtype=np.float64),
        np.ascontiguousarray(forces, dtype=np.float64),
        params.as_array(),
        out,
    )
    return out
