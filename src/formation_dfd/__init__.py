"""formation-dfd: decentralized fault detection in leader-to-follower formations.

The system of Léchevin and Rabbath, "Robust Decentralized Fault Detection in Leader-to-Follower
Formations of Uncertain Linearly Parameterized Systems", JGCD 30(5), 2007.

A short tour::

    import formation_dfd as fd

    scenario = fd.load_scenario("paper").override(faults=[], duration=120.0)
    result = fd.simulate(scenario, seed=1)
    result.summary()["formation"]["spacing_error_m"]
    result.dataset          # xarray Dataset: time x vehicle x channel
    result.plot("figures")  # PNG figures

The names below are imported from their modules on first use, so that ``import formation_dfd``
(and the command line's start-up) costs nothing until a name is used.
"""

from formation_dfd.errors import FormationDFDError, GraphError, ModelError, ScenarioError
from formation_dfd.lazy_exports import lazy_exports
from formation_dfd.versions import __version__

_ORIGINS = {
    "AutopilotGains": "formation_dfd.autopilot",
    "Fault": "formation_dfd.faults",
    "FormationGraph": "formation_dfd.formation",
    "GuidanceParams": "formation_dfd.guidance",
    "NavigationParams": "formation_dfd.navigation",
    "PlanarPath": "formation_dfd.trajectories",
    "Scenario": "formation_dfd.scenarios",
    "SensorSpec": "formation_dfd.sensors",
    "SensorSuite": "formation_dfd.sensors",
    "SimulationResult": "formation_dfd.results",
    "VehicleParams": "formation_dfd.vehicle",
    "builtin_scenarios": "formation_dfd.scenarios",
    "load_scenario": "formation_dfd.scenarios",
    "scenario_from_dict": "formation_dfd.scenarios",
    "simulate": "formation_dfd.simulation",
}
__getattr__, __dir__ = lazy_exports(globals(), _ORIGINS)

__all__ = [
    "FormationDFDError",
    "GraphError",
    "ModelError",
    "ScenarioError",
    "__version__",
    *_ORIGINS,
]
