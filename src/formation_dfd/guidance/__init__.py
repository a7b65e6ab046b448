"""Leader and follower guidance laws, Eqs. (A3) and (A4)."""

from formation_dfd.guidance.laws import (
    PAPER_KAPPA,
    GuidanceParams,
    formation_offset,
    kappa_for,
    plan_tilt,
    tilt_for_force,
)

__all__ = [
    "PAPER_KAPPA",
    "GuidanceParams",
    "formation_offset",
    "kappa_for",
    "plan_tilt",
    "tilt_for_force",
]
