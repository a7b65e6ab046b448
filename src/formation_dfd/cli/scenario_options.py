"""The options that name a scenario and change it, shared by ``run`` and ``show``.

``SCENARIO`` (a built-in name or a TOML file) and the overrides ``--vehicles``, ``--duration``,
``--trajectory``, ``--fault VEHICLE@TIME[:KIND[:MOTOR[:EFFECTIVENESS]]]``, ``--no-fault``,
``--seed``, ``--ideal-sensors``, ...: parsed here, applied with
:meth:`formation_dfd.scenarios.schema.Scenario.override`.
"""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING, Any

from formation_dfd.errors import ScenarioError

if TYPE_CHECKING:
    from formation_dfd.scenarios.schema import Scenario

__all__ = ["add_scenario_arguments", "apply_overrides", "parse_fault", "scenario_from_args"]


def parse_fault(text: str) -> dict[str, Any]:
    """Parse ``VEHICLE@TIME[:KIND[:MOTOR[:EFFECTIVENESS]]]``.

    E.g. ``2@150``, ``6@150:motor_off:3``, ``4@90:loss_of_effectiveness:2:0.3`` (the motor keeps
    30 % of its force; the effectiveness is only for that kind, default 0.5).

    Raises
    ------
    ScenarioError
        Naming the malformed part.
    """
    from formation_dfd.faults.kinds import FAULT_KINDS

    form = "VEHICLE@TIME[:KIND[:MOTOR[:EFFECTIVENESS]]]"
    head, *rest = text.split(":")
    if "@" not in head or len(rest) > 3:
        raise ScenarioError(f"--fault {text!r}: expected {form}, e.g. 2@150")
    vehicle_text, time_text = head.split("@", 1)
    try:
        vehicle = int(vehicle_text)
    except ValueError:
        raise ScenarioError(
            f"--fault {text!r}: vehicle {vehicle_text!r} is not an integer"
        ) from None
    try:
        time_s = float(time_text)
    except ValueError:
        raise ScenarioError(f"--fault {text!r}: time {time_text!r} is not a number (s)") from None
    fault: dict[str, Any] = {"vehicle": vehicle, "time": time_s, "kind": "hardover", "motor": 1}
    if rest:
        kind = rest[0].replace("-", "_")
        if kind not in FAULT_KINDS or kind in ("user", "polynomial"):
            usable = ", ".join(k for k in FAULT_KINDS if k not in ("user", "polynomial"))
            raise ScenarioError(f"--fault {text!r}: kind {rest[0]!r} is not one of {usable}")
        fault["kind"] = kind
    if len(rest) >= 2:
        try:
            fault["motor"] = int(rest[1])
        except ValueError:
            raise ScenarioError(f"--fault {text!r}: motor {rest[1]!r} is not 1..4") from None
    if len(rest) == 3:
        if fault["kind"] != "loss_of_effectiveness":
            raise ScenarioError(
                f"--fault {text!r}: an EFFECTIVENESS is only for loss_of_effectiveness"
            )
        try:
            fault["effectiveness"] = float(rest[2])
        except ValueError:
            raise ScenarioError(
                f"--fault {text!r}: effectiveness {rest[2]!r} is not a number in [0, 1]"
            ) from None
    return fault


def apply_overrides(
    scenario: Scenario,
    vehicles: int | None = None,
    duration: float | None = None,
    seed: int | None = None,
    trajectory: str | None = None,
    faults: list[str] | None = None,
    no_fault: bool = False,
    ideal_sensors: bool = False,
    guidance_law: str | None = None,
    source: str | None = None,
    no_detection: bool = False,
    thresholds: str | None = None,
    evaluation: str | None = None,
) -> Scenario:
    """The scenario with the command line's overrides applied, validated again.

    ``source`` names the scenario in error messages (the file or built-in name given). A
    built-in thresholds rule implies its evaluation unless ``evaluation`` is given:
    ``analytic``, ``paper`` and ``calibrated`` are levels of the rms window,
    ``calibrated-glr`` of the GLR.
    """
    changes: dict[str, Any] = {}
    if vehicles is not None:
        changes["n_vehicles"] = vehicles
    if duration is not None:
        changes["duration"] = duration
    if seed is not None:
        changes["seed"] = seed
    if trajectory is not None:
        changes["trajectory"] = {"kind": trajectory}
    if no_fault and faults:
        raise ScenarioError("--no-fault and --fault contradict each other; give one of them")
    if no_fault:
        changes["faults"] = []
    elif faults:
        changes["faults"] = [parse_fault(f) for f in faults]
    if ideal_sensors:
        changes["sensors"] = {"ideal": True}
    if guidance_law is not None:
        changes["guidance"] = {"feedforward": "none" if guidance_law == "printed" else "plan"}
    if no_detection and (thresholds is not None or evaluation is not None):
        raise ScenarioError(
            "--no-detection and --thresholds or --evaluation contradict each other; give one"
        )
    if no_detection:
        changes["detection"] = {"enabled": False}
    elif thresholds is not None or evaluation is not None:
        changes["detection"] = {"enabled": True}
        if thresholds is not None:
            changes["detection"]["thresholds"] = thresholds
            implied = IMPLIED_EVALUATION.get(thresholds)
            if evaluation is None and implied is not None:
                changes["detection"]["evaluation"] = implied
        if evaluation is not None:
            changes["detection"]["evaluation"] = evaluation
    return scenario.override(source=source, **changes) if changes else scenario


# The evaluation a built-in thresholds rule holds levels of (--thresholds without --evaluation).
IMPLIED_EVALUATION = {
    "analytic": "rms",
    "paper": "rms",
    "calibrated": "rms",
    "calibrated-glr": "glr",
}


def add_scenario_arguments(parser: argparse.ArgumentParser) -> None:
    """The scenario and the options that override it (shared by ``run`` and ``show``)."""
    from formation_dfd.scenarios.builtin_names import builtin_scenarios

    parser.add_argument(
        "scenario",
        help=f"a scenario TOML file or a built-in name ({', '.join(builtin_scenarios())})",
    )
    parser.add_argument("--vehicles", type=int, metavar="N", help="number of vehicles")
    parser.add_argument("--duration", type=float, metavar="S", help="duration, s")
    parser.add_argument("--seed", type=int, metavar="N", help="seed of the sensor noise")
    parser.add_argument("--trajectory", choices=("square", "circle"), help="leader's path")
    parser.add_argument(
        "--fault",
        action="append",
        metavar="VEHICLE@TIME[:KIND[:MOTOR[:EFFECTIVENESS]]]",
        help="replace the scenario's faults (repeatable); KIND: hardover (default), motor_off, "
        "lock_in_place, loss_of_effectiveness; MOTOR 1..4 (default 1); EFFECTIVENESS: the "
        "fraction of force a loss_of_effectiveness leaves, 0..1 (default 0.5)",
    )
    parser.add_argument("--no-fault", action="store_true", help="remove all faults")
    parser.add_argument(
        "--ideal-sensors", action="store_true", help="guidance and autopilot see the true state"
    )
    parser.add_argument(
        "--guidance",
        choices=("plan", "printed"),
        help="plan: Eq. (A4) + plan feed-forward; printed: Eq. (A4) as printed",
    )
    parser.add_argument(
        "--no-detection", action="store_true", help="no onboard detectors (nobody re-links)"
    )
    parser.add_argument(
        "--thresholds",
        metavar="RULE",
        help="detectors on, with thresholds 'analytic', 'paper' (Sec. IV's 0.12/0.125/0.13 m), "
        "'calibrated' (these three evaluate by the rms window), 'calibrated-glr' (by the GLR) "
        "or a file written by formation-dfd thresholds",
    )
    parser.add_argument(
        "--evaluation",
        choices=("rms", "glr"),
        help="detectors on, evaluated by the rms window (Sec. III.C) or the GLR of a step in "
        "acceleration (paper's default; docs/detection.md D14)",
    )


def scenario_from_args(args: argparse.Namespace) -> Scenario:
    """The scenario named by ``args`` with its overrides applied (ScenarioError if invalid)."""
    from formation_dfd.scenarios.schema import load_scenario

    return apply_overrides(
        load_scenario(args.scenario),
        vehicles=args.vehicles,
        duration=args.duration,
        seed=args.seed,
        trajectory=args.trajectory,
        faults=args.fault,
        no_fault=args.no_fault,
        ideal_sensors=args.ideal_sensors,
        guidance_law=args.guidance,
        source=args.scenario,
        no_detection=args.no_detection,
        thresholds=args.thresholds,
        evaluation=args.evaluation,
    )
