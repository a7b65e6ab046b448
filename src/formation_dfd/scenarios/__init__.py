"""Scenarios: the TOML schema, the built-in scenarios and their loading."""

from formation_dfd.scenarios.schema import (
    Scenario,
    builtin_scenarios,
    load_scenario,
    scenario_from_dict,
)

__all__ = ["Scenario", "builtin_scenarios", "load_scenario", "scenario_from_dict"]
