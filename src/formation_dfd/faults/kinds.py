"""Eq. (2): F_i(t) = K_i[t_f, t, F_in(t)], injected on one motor's output force.

K_i is the identity before t_f and, after, one of:

- ``hardover``: stuck at the motor's maximum S_F (Eq. 28: 3.5 N);
- ``motor_off``: stuck at 0 N;
- ``lock_in_place``: held at the value it had at t_f;
- ``loss_of_effectiveness``: a fraction ``effectiveness`` of the nominal force;
- ``polynomial``: Σ c_k F_in^k (the general form of Sec. II.C), clipped to [0, S_F];
- ``user``: a function ``f(t, nominal, vehicle, motor) -> force`` (s, N, ids 1..; N), given to
  the simulator and compiled by Numba as a C callback, clipped to [0, S_F].

F_in is the nominal motor force after the autopilot's saturation of Eq. (A2).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numba
import numpy as np

from formation_dfd.compiled import jit_inline
from formation_dfd.strict_types import SECTION_CONFIG, Flag, Int, Real, Reals  # noqa: F401

FaultKind = Literal[
    "hardover", "motor_off", "lock_in_place", "loss_of_effectiveness", "polynomial", "user"
]
FAULT_KINDS: tuple[str, ...] = (
    "hardover",
    "motor_off",
    "lock_in_place",
    "loss_of_effectiveness",
    "polynomial",
    "user",
)

# Codes in the compiled loop.
CODE_NONE = 0
CODE_POLYNOMIAL = 1
CODE_LOCK = 2
CODE_USER = 3


@dataclass(frozen=True)
class Fault:
    """One actuator fault.

    Parameters
    ----------
    vehicle : int
        Vehicle id, 1..n (1 is the leader).
    time : float
        t_f, s.
    kind : str
        One of ``FAULT_KINDS``.
    motor : int
        Motor 1..4 (Eq. A2's numbering).
    effectiveness : float
        For ``loss_of_effectiveness``: the fraction of the nominal force kept, in [0, 1].
    coefficients : tuple of float
        For ``polynomial``: c_0, c_1, ... (N, dimensionless, 1/N, ...), at most 4.

    Raises
    ------
    ValueError
        A field out of its range (a vehicle id below 1, say), naming it.

    Examples
    --------
    >>> import formation_dfd as fd
    >>> fd.Fault(vehicle=2, time=8.0, kind="hardover", motor=1)
    Fault(vehicle=2, time=8.0, kind='hardover', motor=1, effectiveness=0.5, coefficients=(0.0, 1.0))
    """

    __pydantic_config__ = SECTION_CONFIG

    vehicle: Int  # 1..n
    time: Real  # s, t_f
    kind: FaultKind = "hardover"  # one of FAULT_KINDS
    motor: Int = 1  # 1..4
    effectiveness: Real = 0.5  # loss_of_effectiveness: the fraction of the force kept
    coefficients: Reals = field(default=(0.0, 1.0))  # polynomial: c_0..c_3 (N)

    def __post_init__(self) -> None:
        if self.kind not in FAULT_KINDS:
            raise ValueError(f"fault kind {self.kind!r} is unknown; use one of {FAULT_KINDS}")
        if self.vehicle < 1:
            raise ValueError(
                f"fault vehicle must be >= 1 (vehicles are numbered from 1, the leader), "
                f"got {self.vehicle!r}"
            )
        if self.motor not in (1, 2, 3, 4):
            raise ValueError(f"fault motor must be 1, 2, 3 or 4, got {self.motor!r}")
        if not (math.isfinite(self.time) and self.time >= 0):
            raise ValueError(f"fault time must be >= 0 s, got {self.time!r}")
        if not 0.0 <= self.effectiveness <= 1.0:
            raise ValueError(f"fault effectiveness must lie in [0, 1], got {self.effectiveness}")
        if not 1 <= len(self.coefficients) <= 4:
            raise ValueError("fault coefficients: give 1 to 4 polynomial coefficients c0..c3")

    def as_dict(self) -> dict:
        """The summary.json form: ``{vehicle, motor, kind, time_s}`` (+ the kind's parameter).

        Examples
        --------
        Motor 1 of vehicle 2 keeps half its force from t = 50 s:

        >>> import formation_dfd as fd
        >>> fd.Fault(2, 50.0, "loss_of_effectiveness", effectiveness=0.5).as_dict()
        {'vehicle': 2, 'motor': 1, 'kind': 'loss_of_effectiveness', 'time_s': 50.0,
         'effectiveness': 0.5}
        """
        out: dict = {"vehicle": self.vehicle, "motor": self.motor, "kind": self.kind}
        out["time_s"] = self.time
        if self.kind == "loss_of_effectiveness":
            out["effectiveness"] = self.effectiveness
        if self.kind == "polynomial":
            out["coefficients"] = list(self.coefficients)
        return out


def hardover(vehicle: int, time: float, motor: int = 1) -> Fault:
    """Motor stuck at S_F from t_f (Eq. 28)."""
    return Fault(vehicle, time, "hardover", motor)


def motor_off(vehicle: int, time: float, motor: int = 1) -> Fault:
    """Motor stuck at 0 N from t_f."""
    return Fault(vehicle, time, "motor_off", motor)


def lock_in_place(vehicle: int, time: float, motor: int = 1) -> Fault:
    """Motor held at its force at t_f."""
    return Fault(vehicle, time, "lock_in_place", motor)


def loss_of_effectiveness(vehicle: int, time: float, motor: int = 1, kept: float = 0.5) -> Fault:
    """Motor gives only ``kept`` × its nominal force from t_f."""
    return Fault(vehicle, time, "loss_of_effectiveness", motor, effectiveness=kept)


def user_fault(vehicle: int, time: float, motor: int = 1) -> Fault:
    """Motor force given by the simulator's ``user_fault`` function from t_f."""
    return Fault(vehicle, time, "user", motor)


@dataclass(frozen=True)
class FaultTable:
    """Faults packed per (vehicle, motor) for the compiled loop; 0-based indices."""

    code: np.ndarray  # (n, 4) int64
    time: np.ndarray  # (n, 4) float64, s
    coef: np.ndarray  # (n, 4, 4) float64, polynomial c0..c3


def build_fault_table(
    faults: Sequence[Fault], n_vehicles: int, motor_max: float, duration: float
) -> FaultTable:
    """Pack faults; refuse unknown vehicles, faults outside the run and two faults on one motor."""
    code = np.zeros((n_vehicles, 4), dtype=np.int64)
    time = np.full((n_vehicles, 4), np.inf)
    coef = np.zeros((n_vehicles, 4, 4))
    coef[:, :, 1] = 1.0
    for fault in faults:
        if not 1 <= fault.vehicle <= n_vehicles:
            raise ValueError(
                f"fault on vehicle {fault.vehicle}: vehicles are numbered 1..{n_vehicles}"
            )
        if fault.time > duration:
            raise ValueError(
                f"fault on vehicle {fault.vehicle} at t = {fault.time} s lies after the end of the "
                f"run ({duration} s)"
            )
        v, m = fault.vehicle - 1, fault.motor - 1
        if code[v, m] != CODE_NONE:
            raise ValueError(f"two faults on motor {fault.motor} of vehicle {fault.vehicle}")
        time[v, m] = fault.time
        c = np.zeros(4)
        if fault.kind == "hardover":
            c[0] = motor_max
        elif fault.kind == "motor_off":
            pass
        elif fault.kind == "loss_of_effectiveness":
            c[1] = fault.effectiveness
        elif fault.kind == "polynomial":
            c[: len(fault.coefficients)] = fault.coefficients
        coef[v, m] = c
        if fault.kind == "lock_in_place":
            code[v, m] = CODE_LOCK
        elif fault.kind == "user":
            code[v, m] = CODE_USER
        else:
            code[v, m] = CODE_POLYNOMIAL
    return FaultTable(code, time, coef)


USER_FAULT_SIGNATURE = numba.types.float64(
    numba.types.float64, numba.types.float64, numba.types.int64, numba.types.int64
)
"""Signature of a user fault: (t in s, nominal force in N, vehicle id, motor id) -> force in N.

User functions are compiled as C callbacks of this one signature (``numba.cfunc``), so the
simulator's compiled loop is cached once for all of them.
"""


def _nominal_force(t, nominal, vehicle, motor):
    """The default user fault: none (returns the nominal force)."""
    return nominal


@functools.cache
def _compiled_no_user_fault() -> numba.core.ccallback.CFunc:
    return numba.cfunc(USER_FAULT_SIGNATURE, cache=True)(_nominal_force)


def __getattr__(name: str) -> object:
    """``no_user_fault``, the default user fault as a C callback, made on first use.

    Not at import: building a cfunc, even from Numba's cache, imports Numba's compiler
    (0.4 s), which every command would then pay, those that never fly included, and the
    process that draws ``run --out``'s figures (``plots.figure_worker``) before it is ready.
    """
    if name == "no_user_fault":
        return _compiled_no_user_fault()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


@jit_inline
def apply_fault(code, coef, locked, nominal, motor_max):
    """K_i of Eq. (2) after t_f for the codes that need no user function; force in N."""
    if code == CODE_POLYNOMIAL:
        value = coef[0] + nominal * (coef[1] + nominal * (coef[2] + nominal * coef[3]))
    elif code == CODE_LOCK:
        value = locked
    else:
        value = nominal
    if value > motor_max:
        return motor_max
    if value < 0.0:
        return 0.0
    return value
