"""The simulation engine: the compiled fleet loop and its Python front."""

from formation_dfd.simulation.engine import prepare, simulate

__all__ = ["prepare", "simulate"]
