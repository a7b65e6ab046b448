"""The formation: who senses whom (paper Sec. II.A)."""

from formation_dfd.formation.graph import FormationGraph

__all__ = ["FormationGraph"]
