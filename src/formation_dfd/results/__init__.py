"""Results of a run: traces, xarray Dataset, summary, results folder."""

from formation_dfd.results.result import SimulationResult, Traces

__all__ = ["SimulationResult", "Traces"]
