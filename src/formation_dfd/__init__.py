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
"""

from formation_dfd.autopilot import AutopilotGains
from formation_dfd.errors import FormationDFDError, GraphError, ModelError, ScenarioError
from formation_dfd.faults import Fault
from formation_dfd.formation import FormationGraph
from formation_dfd.guidance import GuidanceParams
from formation_dfd.navigation import NavigationParams
from formation_dfd.results import SimulationResult
from formation_dfd.scenarios import Scenario, builtin_scenarios, load_scenario, scenario_from_dict
from formation_dfd.sensors import SensorSpec, SensorSuite
from formation_dfd.simulation import simulate
from formation_dfd.trajectories import PlanarPath
from formation_dfd.vehicle import VehicleParams

__version__ = "0.1.0"

__all__ = [
    "AutopilotGains",
    "Fault",
    "FormationDFDError",
    "FormationGraph",
    "GraphError",
    "GuidanceParams",
    "ModelError",
    "NavigationParams",
    "PlanarPath",
    "Scenario",
    "ScenarioError",
    "SensorSpec",
    "SensorSuite",
    "SimulationResult",
    "VehicleParams",
    "__version__",
    "builtin_scenarios",
    "load_scenario",
    "scenario_from_dict",
    "simulate",
]
