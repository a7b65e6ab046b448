"""Scenarios: the TOML schema, the built-in scenarios and their loading.

The schema (:mod:`formation_dfd.scenarios.schema`) is imported on first use of one of its
names, not with the package: :mod:`formation_dfd.scenarios.builtin_names` lists the built-in
scenarios without its imports (pydantic, Numba: 1 s).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from formation_dfd.lazy_exports import lazy_exports

if TYPE_CHECKING:
    from formation_dfd.scenarios.builtin_names import builtin_scenarios
    from formation_dfd.scenarios.schema import Scenario, load_scenario, scenario_from_dict

_ORIGINS = {
    "Scenario": "formation_dfd.scenarios.schema",
    "builtin_scenarios": "formation_dfd.scenarios.builtin_names",
    "load_scenario": "formation_dfd.scenarios.schema",
    "scenario_from_dict": "formation_dfd.scenarios.schema",
}
__getattr__, __dir__ = lazy_exports(globals(), _ORIGINS)

__all__ = ["Scenario", "builtin_scenarios", "load_scenario", "scenario_from_dict"]
