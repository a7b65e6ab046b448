"""Leader and follower guidance laws, Eqs. (A3) and (A4)."""

from formation_dfd.guidance.laws import (
    PAPER_KAPPA,
    GuidanceParams,
    drag_feedforward,
    formation_offset,
    kappa_for,
)

__all__ = ["PAPER_KAPPA", "GuidanceParams", "drag_feedforward", "formation_offset", "kappa_for"]
