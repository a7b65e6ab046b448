"""The detectors on flight logs as a job: read, detect, write ``alarms.json`` and a figure.

:func:`detect_telemetry` is what ``formation-dfd detect`` calls. It builds, from a formation
file (:mod:`formation_dfd.telemetry.formation_file`), the same detector tables as the
simulator (``simulation.detector_tables.build_detectors``: the design's chains discretised
for ``dt``, its thresholds, window and warm-up), one
:class:`~formation_dfd.onboard.stream.FleetDetector` per log, and plays each log into it
(:func:`formation_dfd.telemetry.table.feed`). With an output folder, written whole or not at
all::

    DIR/alarms.json     every alarm: log, watcher, watched, time_s, channel ("rms", or
                        "plan" for the plan channel, docs/detection.md D13), axis, size_m (the
                        windowed rms that crossed; the plan channel's |r|), threshold_m, unit
                        ("m", or "m/s" for the plan channel)
    DIR/residues.png    per log and watcher, the rms of r_x and r_y against J_th, and with a
                        plan the plan channel's |r| against its threshold; alarms marked
    DIR/report.html     the flight: the paper report's animation and residue panel on the
                        log's gps positions, the alarms table, what was run (one file, offline;
                        a second log's page is report-2.html, and so on)
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from formation_dfd.errors import CommandFailed, ScenarioError
from formation_dfd.results.folder import OutputFolderError, check_replaceable, staged_folder

if TYPE_CHECKING:
    from formation_dfd.onboard.plan_template import PlanTemplate
    from formation_dfd.onboard.stream import FleetDetector, StreamStep
    from formation_dfd.scenarios.schema import Scenario
    from formation_dfd.simulation.detector_tables import DetectorTables
    from formation_dfd.telemetry.formation_file import Formation
    from formation_dfd.telemetry.table import Telemetry
    from formation_dfd.trajectories.path import PlanarPath

__all__ = [
    "TelemetryDetection",
    "detect_telemetry",
    "formation_detectors",
    "formation_scenario",
    "plan_offsets",
    "stream_flight",
]

WRITER = "formation-dfd detect"
ALARMS_NAME = "alarms.json"
FIGURE_NAME = "residues.png"
ALARMS_FORMAT = "formation-dfd alarms 1"


@dataclass(frozen=True)
class TelemetryDetection:
    """What :func:`detect_telemetry` found: the alarms (dicts, as in ``alarms.json``) and, per
    log and watched pair, the rms traces it evaluated (time s, rms (n, 2) m, J_th m) and,
    where the plan channel ran, its traces (time s, ``|r|`` (n,) m/s, threshold (n,) m/s);
    ``plan_template``: whether the plan channel held ``|r − r̄|`` (a fault-free template) instead
    of ``|r|``."""

    alarms: list[dict[str, Any]]
    traces: dict[tuple[str, int, int], tuple[np.ndarray, np.ndarray, float]]
    plan_traces: dict[tuple[str, int, int], tuple[np.ndarray, np.ndarray, np.ndarray]] = field(
        default_factory=dict
    )
    plan_template: bool = False


def detect_telemetry(
    telemetry: Sequence[str | Path],
    formation: str | Path,
    *,
    dt: float = 0.01,
    gap_s: float = 0.5,
    max_delay_s: float = 0.0,
    mapping: str | Path | None = None,
    design: str | Path | None = None,
    thresholds: str | Path | None = None,
    out: str | Path | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> TelemetryDetection:
    """Run the detectors of ``formation`` on each telemetry log.

    Parameters
    ----------
    telemetry : sequence of paths
        Tidy telemetry tables (:mod:`formation_dfd.telemetry.table`), one flight each; entries
        written ``VEHICLE=PATH`` are one vehicle's log each, all of them one flight (every row
        of PATH is that vehicle's: PX4 writes a file per vehicle).
    formation : path
        The formation file: who follows whom, extra watched pairs, detection settings.
    dt : float
        The detectors' step, s (default 0.01 s, the paper's).
    gap_s, max_delay_s : float
        Dropout and reorder horizon of :class:`~formation_dfd.onboard.stream.StreamingDetector`.
    mapping : str or path, optional
        How the logs' columns become the table's (:mod:`formation_dfd.telemetry.mapping`: a
        built-in name such as ``px4-local-position`` or a mapping file).
    design : path, optional
        A design folder or ``design.json`` (``formation-dfd design --out``), instead of the
        formation file's ``[detection] design`` (default: the packaged design).
    thresholds : path, optional
        A ``thresholds.json`` (``formation-dfd thresholds --out``), instead of the formation
        file's ``[detection] thresholds`` (default: analytic).
    out : path, optional
        Folder for ``alarms.json``, ``residues.png`` and ``report.html``.
    progress : callable, optional
        ``progress(rows_done, rows_total)`` over all logs, as they are played in (every
        :data:`~formation_dfd.telemetry.table.FEED_PROGRESS_ROWS` rows and at each log's end).

    Returns
    -------
    TelemetryDetection
        The alarms (time s, size and threshold m) and, per log and watched pair, the rms
        traces the detectors evaluated: the observer of Eq. (13) on each watched vehicle, its
        residue's rms over the window against J_th (Eqs. (24)-(27)).

    Raises
    ------
    TelemetryError
        A log or the formation file that cannot be used (one line naming the row or key).
    ScenarioError
        Detection settings of the formation file that a scenario would refuse.
    OutputFolderError, CommandFailed
        ``out`` holds something else, or could not be written.

    Examples
    --------
    One of our runs read back as telemetry, vehicle 2 following vehicle 1:

    >>> import formation_dfd as fd
    >>> from pathlib import Path
    >>> scenario = fd.load_scenario("paper").override(n_vehicles=2, duration=2.0, faults=[])
    >>> folder = fd.save_run(fd.simulate(scenario, seed=1), "run", figures=False)
    >>> _ = Path("formation.toml").write_text('follows = { "2" = 1 }\\n')
    >>> found = fd.detect_telemetry([folder], "formation.toml")
    >>> found.alarms, [(watcher, watched) for _, watcher, watched in found.traces]
    ([], [(2, 1)])
    """
    from formation_dfd.telemetry.formation_file import read_formation
    from formation_dfd.telemetry.mapping import read_flights

    plan = read_formation(formation)
    if out is not None:
        check_replaceable(out, ALARMS_NAME, WRITER)
    tables = formation_detectors(plan, dt=dt, design=design, thresholds=thresholds)
    templates = {}
    if tables.plan is not None and tables.path is not None:
        templates = plan_templates(effective_thresholds(plan, thresholds), tables.path)
    alarms: list[dict[str, Any]] = []
    traces: dict[tuple[str, int, int], tuple[np.ndarray, np.ndarray, float]] = {}
    plan_traces: dict[tuple[str, int, int], tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
    logs = read_flights(telemetry, mapping, plan.vehicles)
    total, before = sum(len(log) for log in logs), 0
    for log in logs:
        path = log.source
        step = None if progress is None else (lambda done, b=before: progress(b + done, total))
        fleet, by_pair = stream_flight(
            log,
            plan,
            tables,
            dt,
            gap_s=gap_s,
            max_delay_s=max_delay_s,
            progress=step,
            templates=templates,
        )
        before += len(log)
        for (w, j), rows in sorted(by_pair.items()):
            t = np.array([s.time_s for s in rows])
            rms = np.array([s.rms for s in rows])
            traces[(str(path), w, j)] = (t, rms, fleet.watchers[w].detectors[j].threshold)
            if tables.plan is not None:
                size = np.array([s.plan_residue for s in rows])
                limit = np.array([s.plan_threshold for s in rows])
                plan_traces[(str(path), w, j)] = (t, size, limit)
        for w, a in fleet.alarms:
            alarms.append(
                {
                    "log": str(path),
                    "watcher": w,
                    "watched": a.target,
                    "time_s": a.time_s,
                    "channel": "rms" if a.channel == "acceleration" else a.channel,
                    "axis": "xy"[a.axis] if a.axis < 2 else "xy",
                    "size_m": a.rms_m,
                    "threshold_m": a.threshold_m,
                    "unit": "m/s" if a.channel == "plan" else "m",
                }
            )
    result = TelemetryDetection(alarms, traces, plan_traces, plan_template=bool(templates))
    if out is not None:
        pages = _flight_pages(result, logs, plan, tables, dt, design, thresholds)
        _write_folder(Path(out), result, plan, dt, pages)
    return result


def formation_detectors(
    plan: Formation,
    *,
    dt: float = 0.01,
    design: str | Path | None = None,
    thresholds: str | Path | None = None,
    thresholds_off: bool = False,
) -> DetectorTables:
    """The simulator's detector tables for a formation file's pairs: the design's chains
    discretised for ``dt``, thresholds, window and warm-up
    (``simulation.detector_tables.build_detectors`` on :func:`formation_scenario`).

    Raises
    ------
    ScenarioError
        Detection settings, a design or a thresholds file a scenario would refuse.
    """
    from formation_dfd.simulation.detector_tables import build_detectors

    scenario = formation_scenario(
        plan, dt=dt, design=design, thresholds=thresholds, thresholds_off=thresholds_off
    )
    return build_detectors(scenario, scenario.formation_graph())


def formation_scenario(
    plan: Formation,
    *,
    dt: float = 0.01,
    design: str | Path | None = None,
    thresholds: str | Path | None = None,
    thresholds_off: bool = False,
) -> Scenario:
    """The scenario whose detectors watch a formation file's pairs: the ``paper`` scenario with
    the formation's graph, plan and ``[detection]``; ``design`` and ``thresholds`` override
    its keys; ``thresholds_off`` puts every J_th out of reach, for a calibration. Its
    ``detection`` is what the detectors run (the evaluation, window, GPS release, ...).

    Raises
    ------
    ScenarioError
        Detection settings, a design or a thresholds file a scenario would refuse.

    Examples
    --------
    >>> from formation_dfd.telemetry.formation_file import Formation
    >>> from formation_dfd.telemetry.formation_file import Slot
    >>> plan = Formation("string.toml", 3, {2: (1,), 3: (2,)}, {}, {}, Slot(), None)
    >>> sc = formation_scenario(plan)
    >>> sc.n_vehicles, sc.detection.evaluation, sc.detection.thresholds
    (3, 'rms', 'analytic')
    """
    from formation_dfd.scenarios import load_scenario

    links = {str(v): list(row) for v, row in plan.follows.items()}
    if plan.plan is None and plan.detection.get("plan_check"):
        raise ScenarioError(
            f"{plan.source}: [detection] plan_check = true needs the mission plan the "
            "vehicles flew: add a [plan] table (points = [[x, y], ...] in m, speed in m/s) "
            "or remove plan_check"
        )
    # The paper's scenario lends its detectors' settings, never its plan (its 100 m square):
    # the plan channel (docs/detection.md, D13) runs on the formation file's [plan] only, on
    # by default where there is one. The evaluation is the rms window unless the formation
    # file says otherwise: its default thresholds are the analytic ones, levels of the rms
    # (the GLR's need a calibration: docs/detection.md D14).
    detection = {
        "thresholds": "analytic",
        "evaluation": "rms",
        "plan_check": plan.plan is not None,
        **plan.detection,
    }
    detection |= {"enabled": True, "recovery": False}
    if design is not None:
        detection["design"] = str(design)
    if thresholds is not None:
        detection["thresholds"] = str(thresholds)
    calibrated = None if thresholds_off else effective_thresholds(plan, thresholds)
    if calibrated is not None and detection.get("plan_check"):
        detection |= _calibrated_plan(calibrated)
    if thresholds_off:
        detection["thresholds"] = "analytic"
        detection["threshold"] = {str(v): UNREACHABLE_M for v in plan.vehicles}
    detection["watch"] = {
        str(v): sorted(set(plan.follows.get(v, ())) | set(row)) for v, row in plan.watch.items()
    }
    trajectory = {} if plan.plan is None else plan.plan.model_dump()
    return load_scenario("paper").override(
        n_vehicles=plan.n_vehicles,
        dt=dt,
        faults=[],
        relinks=[],
        graph={"links": links},
        detection=detection,
        trajectory=trajectory,
        source=str(plan.source),
    )


def _calibrated_plan(thresholds: str | Path) -> dict[str, float]:
    """The plan channel's thresholds a ``thresholds --telemetry`` file calibrated (its
    ``plan``: J_v, J_c and the leader's J_c, m/s), as detection keys; none if it has none."""
    from formation_dfd.designs.thresholds_file import load_threshold_document

    plan = load_threshold_document(thresholds).get("plan")
    if not isinstance(plan, dict):
        return {}
    keys = {
        "threshold_m_s": "plan_threshold",
        "corner_threshold_m_s": "plan_corner_threshold",
        "leader_corner_threshold_m_s": "plan_leader_corner_threshold",
    }
    return {name: float(plan[key]) for key, name in keys.items() if key in plan}


def effective_thresholds(plan: Formation, thresholds: str | Path | None) -> str | Path | None:
    """The thresholds file the detectors run on: ``thresholds`` if given, else the formation
    file's ``[detection] thresholds`` where it names a file (not ``paper``, ``analytic`` or
    ``calibrated``); None for neither.

    Examples
    --------
    >>> from formation_dfd.telemetry.formation_file import Formation
    >>> plan = Formation("f.toml", 2, {2: (1,)}, detection={"thresholds": "analytic"})
    >>> effective_thresholds(plan, None), effective_thresholds(plan, "t.json")
    (None, 't.json')
    """
    if thresholds is not None:
        return thresholds
    named = plan.detection.get("thresholds")
    if isinstance(named, str) and named not in ("paper", "analytic", "calibrated"):
        return named
    return None


def plan_templates(
    thresholds: str | Path | None, path: PlanarPath | None = None
) -> dict[tuple[int, int], PlanTemplate]:
    """The plan channel's templates a ``thresholds --telemetry`` file holds (its
    ``plan.template``, :mod:`formation_dfd.onboard.plan_template`), by (watcher, watched);
    none for no file or a file without. Given the formation's plan ``path``, each template
    must have been learnt on a plan of its length and kind (closed or open).

    Raises
    ------
    ScenarioError
        A template that cannot be read, or that was learnt on another plan (one line naming
        the pair and the fix).

    Examples
    --------
    >>> plan_templates(None)
    {}
    """
    from formation_dfd.designs.thresholds_file import load_threshold_document
    from formation_dfd.errors import ModelError
    from formation_dfd.onboard.plan_template import PlanTemplate

    if thresholds is None:
        return {}
    doc = load_threshold_document(thresholds).get("plan")
    template = doc.get("template") if isinstance(doc, dict) else None
    if not isinstance(template, dict):
        return {}
    out = {}
    for row in template.get("pairs", []):
        try:
            pair = (int(row["watcher"]), int(row["watched"]))
            read = PlanTemplate.from_dict(row)
        except (KeyError, TypeError, ValueError, ModelError) as exc:
            raise ScenarioError(
                f"{thresholds}: plan.template: a pair that cannot be read ({exc})"
            ) from None
        if path is not None and (
            abs(read.length_m - path.length) > 1e-6 * path.length or read.closed != path.closed
        ):
            kind = {True: "closed", False: "open"}
            raise ScenarioError(
                f"{thresholds}: plan.template of {pair[0]}->{pair[1]} was learnt on a "
                f"{kind[read.closed]} plan of {read.length_m:g} m, the formation's is "
                f"{kind[path.closed]} and {path.length:g} m: calibrate the thresholds on "
                "flights of this plan (thresholds --telemetry)"
            )
        out[pair] = read
    return out


UNREACHABLE_M = 1.0e9  # m: a J_th no residue reaches (a calibration watches, never alarms)


def stream_flight(
    log: Telemetry,
    plan: Formation,
    tables: DetectorTables,
    dt: float,
    *,
    gap_s: float = 0.5,
    max_delay_s: float = 0.0,
    progress: Callable[[int], None] | None = None,
    templates: dict[tuple[int, int], PlanTemplate] | None = None,
) -> tuple[FleetDetector, dict[tuple[int, int], list[StreamStep]]]:
    """One log played into one :class:`~formation_dfd.onboard.stream.FleetDetector` of the
    formation's pairs (steps from the log's first time); the fleet and each (watcher, watched)
    pair's steps in time order. ``progress(rows_done)``: as
    :func:`~formation_dfd.telemetry.table.feed`. ``templates``: the pairs' plan templates
    (:func:`plan_templates`)."""
    from formation_dfd.onboard.stream import FleetDetector, StreamingDetector
    from formation_dfd.telemetry.table import feed

    watchers = {}
    start = float(log.t.min()) if len(log) else 0.0
    offsets = plan_offsets(plan)
    templates = templates or {}
    for w in plan.vehicles:
        pairs = {
            j: tables.pair_detector(w, j, offsets[j], templates.get((w, j)))
            for j in tables.sensed[w - 1]
        }
        if pairs:
            watchers[w] = StreamingDetector(
                pairs, dt, gap_s=gap_s, max_delay_s=max_delay_s, start_time=start
            )
    fleet = FleetDetector(watchers)
    by_pair: dict[tuple[int, int], list[StreamStep]] = {}
    for w, step in feed(fleet, log, progress):
        by_pair.setdefault((w, step.target), []).append(step)
    return fleet, by_pair


def plan_offsets(plan: Formation) -> dict[int, tuple[float, float]]:
    """Per vehicle, where the formation's slots put its copy of the plan (m): none with slots
    turned by the course (every vehicle of the string flies the plan itself, behind its
    predecessor); with slots fixed in the world (``[slot] along = "world"``), the plan moved
    by −p* per slot along the vehicle's predecessors (the mean over several), p* = ρ* [cos λ*,
    sin λ*]: each follower flies its own translated copy of the plan, corners included."""
    import math

    zero = (0.0, 0.0)
    if plan.slot.along != "world":
        return dict.fromkeys(plan.vehicles, zero)
    step = (
        -plan.slot.spacing * math.cos(plan.slot.angle),
        -plan.slot.spacing * math.sin(plan.slot.angle),
    )
    out: dict[int, tuple[float, float]] = {1: zero}

    def offset(v: int) -> tuple[float, float]:
        if v not in out:
            row = [offset(p) for p in plan.follows[v]]
            out[v] = (
                sum(x for x, _ in row) / len(row) + step[0],
                sum(y for _, y in row) / len(row) + step[1],
            )
        return out[v]

    for v in plan.vehicles:
        offset(v)
    return out


def _flight_pages(
    result: TelemetryDetection,
    logs: Sequence[Telemetry],
    plan: Formation,
    tables: DetectorTables,
    dt: float,
    design: str | Path | None,
    thresholds: str | Path | None,
) -> dict[str, str]:
    """Each log's report page (:mod:`formation_dfd.plots.flight_report`), by file name."""
    from formation_dfd.plots.flight_report import (
        flight_animation_data,
        flight_report_html,
        report_name,
    )
    from formation_dfd.versions import package_version

    links = [(v, j) for v, row in plan.follows.items() for j in row]
    watched = [(w, j) for w in plan.vehicles for j in tables.sensed[w - 1]]
    by_log = {
        str(log.source): {
            (w, j): trace for (lg, w, j), trace in result.traces.items() if lg == str(log.source)
        }
        for log in logs
    }
    pairs = ", ".join(
        f"{w} watching {j}: {t[2]:.4f} m"
        for (w, j), t in sorted(next(iter(by_log.values()), {}).items())
    )
    software = f"formation-dfd {package_version()}"
    header = {
        "logs": ", ".join(str(log.source) for log in logs),
        "formation": str(plan.source),
        "follows": ", ".join(
            f"{v} follows {', '.join(map(str, row))}" for v, row in sorted(plan.follows.items())
        ),
        "design": str(design or plan.detection.get("design", "the packaged design")),
        "thresholds": str(thresholds or plan.detection.get("thresholds", "analytic")),
        "J_th": pairs or "no pair had samples",
        "detectors' step": f"{dt:g} s",
        "software": software,
    }
    pages = {}
    for k, log in enumerate(logs):
        mine = [a for a in result.alarms if a["log"] == str(log.source)]
        animation = flight_animation_data(
            log, plan.n_vehicles, links, watched, by_log[str(log.source)], mine
        )
        pages[report_name(k)] = flight_report_html(
            title=f"formation-dfd detect: {Path(log.source).name}",
            header=header,
            alarms=result.alarms,
            animation=animation,
            meta={"written by": WRITER, "software": software},
        )
    return pages


def _write_folder(
    out: Path, result: TelemetryDetection, plan: Any, dt: float, pages: dict[str, str]
) -> None:
    from formation_dfd.plots.telemetry import plot_residues

    doc = {
        "format": ALARMS_FORMAT,
        "formation": plan.source,
        "dt_s": dt,
        "alarms": result.alarms,
    }
    try:
        with staged_folder(out, ALARMS_NAME, WRITER) as tmp:
            (tmp / ALARMS_NAME).write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
            plot_residues(result, tmp / FIGURE_NAME)
            for name, text in pages.items():
                (tmp / name).write_text(text, encoding="utf-8")
    except OutputFolderError:
        raise
    except OSError as exc:
        raise CommandFailed(f"could not write {out}: {exc.strerror or exc}") from None
