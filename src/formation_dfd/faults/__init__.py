"""Actuator faults, Eqs. (2), (3) and (28)."""

from formation_dfd.faults.kinds import (
    FAULT_KINDS,
    Fault,
    FaultTable,
    apply_fault,
    build_fault_table,
    hardover,
    lock_in_place,
    loss_of_effectiveness,
    motor_off,
    user_fault,
)
from formation_dfd.lazy_exports import lazy_exports

__all__ = [
    "FAULT_KINDS",
    "Fault",
    "FaultTable",
    "apply_fault",
    "build_fault_table",
    "hardover",
    "lock_in_place",
    "loss_of_effectiveness",
    "motor_off",
    "no_user_fault",
    "user_fault",
]


# Compiled on first use (faults.kinds): read through the package's lazy names.
__getattr__, __dir__ = lazy_exports(globals(), {"no_user_fault": "formation_dfd.faults.kinds"})
