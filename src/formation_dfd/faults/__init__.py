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


def __getattr__(name: str) -> object:
    """``no_user_fault``, compiled on first use (see ``faults.kinds``)."""
    if name == "no_user_fault":
        from formation_dfd.faults import kinds

        return kinds.no_user_fault
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
