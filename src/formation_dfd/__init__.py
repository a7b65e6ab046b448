"""formation-dfd: decentralized fault detection in leader-to-follower formations.

The system of Léchevin and Rabbath, "Robust Decentralized Fault Detection in Leader-to-Follower
Formations of Uncertain Linearly Parameterized Systems", JGCD 30(5), 2007.

A short tour::

    import formation_dfd as fd

    scenario = fd.load_scenario("paper").override(faults=[], duration=120.0)
    result = fd.simulate(scenario, seed=1)
    result.summary()["formation"]["spacing_error_m"]
    result.dataset  # xarray Dataset: time x vehicle x channel
    fd.plot_run(result, "figures")  # PNG figures
    fd.save_run(result, "results/example")  # summary.json, traces.nc, PNGs

Each command of ``formation-dfd`` is a thin layer over one of these functions: ``run`` over
:func:`simulate` and :func:`save_run`, ``show`` over :func:`scenario_to_toml`, ``first-order``
over :func:`run_first_order`, ``identify`` over :func:`identify` (flight logs:
:func:`identify_telemetry`), ``design`` over :func:`design` (:func:`design_plant`),
``thresholds`` over :func:`calibrate_thresholds` (flight logs: :func:`calibrate_from_telemetry`),
``detect`` over :func:`detect_telemetry`,
``campaign`` over :func:`run_campaign`, ``analyze`` over :func:`analyze_campaign`, ``rules``
over :func:`compare_rules` and ``paper`` over :func:`reproduce_paper`.

The names below are imported from their modules on first use, so that ``import formation_dfd``
(and the command line's start-up) costs nothing until a name is used.
"""

from formation_dfd.errors import (
    DesignError,
    FormationDFDError,
    GraphError,
    ModelError,
    ScenarioError,
)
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
    "ImuSpec": "formation_dfd.sensors",
    "SensorSpec": "formation_dfd.sensors",
    "SensorSuite": "formation_dfd.sensors",
    "SimulationResult": "formation_dfd.results",
    "VehicleParams": "formation_dfd.vehicle",
    "builtin_scenarios": "formation_dfd.scenarios",
    "load_scenario": "formation_dfd.scenarios",
    "scenario_from_dict": "formation_dfd.scenarios",
    "simulate": "formation_dfd.simulation",
    "scenario_to_toml": "formation_dfd.scenarios.annotated_toml",
    "load_design": "formation_dfd.designs.design_file",
    "PairDetector": "formation_dfd.onboard.pair",
    "StreamingDetector": "formation_dfd.onboard.stream",
    "GlrTest": "formation_dfd.onboard.evaluation",
    "CusumTest": "formation_dfd.onboard.evaluation",
    "FleetDetector": "formation_dfd.onboard.stream",
    "PlanTemplate": "formation_dfd.onboard.plan_template",
    "learn_plan_template": "formation_dfd.onboard.plan_template",
    "read_telemetry": "formation_dfd.telemetry.table",
    "read_traces": "formation_dfd.telemetry.traces",
    "plot_run": "formation_dfd.plots.run",
    "save_run": "formation_dfd.workflows.run",
    "run_first_order": "formation_dfd.workflows.first_order",
    "identify": "formation_dfd.workflows.identify",
    "identify_telemetry": "formation_dfd.workflows.identify",
    "design": "formation_dfd.workflows.design",
    "design_plant": "formation_dfd.workflows.design",
    "calibrate_thresholds": "formation_dfd.workflows.thresholds",
    "calibrate_from_telemetry": "formation_dfd.workflows.telemetry_thresholds",
    "detect_telemetry": "formation_dfd.workflows.detect",
    "load_campaign": "formation_dfd.campaigns.spec",
    "run_campaign": "formation_dfd.campaigns.runner",
    "analyze_campaign": "formation_dfd.workflows.analyze",
    "RuleComparisonSettings": "formation_dfd.campaigns.rule_comparison",
    "compare_rules": "formation_dfd.workflows.rules",
    "analyze_rules": "formation_dfd.workflows.rules",
    "reproduce_paper": "formation_dfd.report.paper",
}
__getattr__, __dir__ = lazy_exports(globals(), _ORIGINS)

__all__ = [
    "DesignError",
    "FormationDFDError",
    "GraphError",
    "ModelError",
    "ScenarioError",
    "__version__",
    *_ORIGINS,
]
