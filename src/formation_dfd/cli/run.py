"""``formation-dfd run``: simulate a scenario, print its headline, write its results folder."""

from __future__ import annotations

import argparse
import json
import math
import sys
import textwrap
import time
from contextlib import AbstractContextManager, nullcontext
from pathlib import Path
from typing import TYPE_CHECKING, Any

from formation_dfd.cli.scenario_options import add_scenario_arguments, scenario_from_args
from formation_dfd.errors import CommandFailed

if TYPE_CHECKING:
    from formation_dfd.plots.figure_worker import FigureWorker
    from formation_dfd.results.result import SimulationResult
    from formation_dfd.scenarios.schema import Scenario


def _fmt(value: float | None, spec: str) -> str:
    """A number in ``spec``, or a dash of the same width where there is none (or NaN)."""
    if value is None or value != value:
        width = spec.split(".")[0]
        return f"{'-':>{width}}" if width else "-"
    return format(value, spec)


def _covering(s: dict) -> str:
    """The time range a statistics row covers, e.g. ``60-149.9 s`` (blank if no samples)."""
    if s.get("from_s") is None:
        return ""
    return f"{s['from_s']:g}-{s['to_s']:g} s"


HEADLINE_WIDTH = 96  # characters a headline line of the detectors' part wraps at
HEADLINE_LISTED = 10  # alarms, recoveries, ... listed one a line, at most; the rest counted
CAUSES = (
    ("faulty_watcher", "by a faulty watcher"),
    ("secondary", "secondary"),
    ("fault_free", "in fault-free flight"),
)
OUTCOMES = {
    "orphan_none_left": "nobody left to follow",
    "orphan_out_of_range": "every candidate out of sensing range",
    "orphan_cycle": "every candidate would close a cycle",
    "slots_full": "no free slot for a candidate",
}


def _wrapped(line: str) -> list[str]:
    """``line`` broken at HEADLINE_WIDTH, the continuation indented two more spaces."""
    indent = " " * (len(line) - len(line.lstrip()) + 2)
    return textwrap.wrap(line, HEADLINE_WIDTH, subsequent_indent=indent, break_on_hyphens=False)


def _listed(items: list[str], indent: str = "    ") -> list[str]:
    """``items`` one a line, at most HEADLINE_LISTED, then how many more there are."""
    lines = [indent + item for item in items[:HEADLINE_LISTED]]
    if len(items) > HEADLINE_LISTED:
        lines.append(f"{indent}... and {len(items) - HEADLINE_LISTED} more (summary.json)")
    return lines


SAFE_ACTIONS = {"leader": "flies its slot of the plan", "hovering": "hovering"}
"""How the headline names a vehicle's safe action (detection.orphan), by its role at the end."""


def _detection_lines(summary: dict) -> list[str]:
    """The detectors' part of the headline (issue 7, item 6): what was detected, by whom and
    how fast, false alarms by cause, misses, recoveries, the links at the end and the vehicles
    in a safe mode. Empty without detectors."""
    det = summary.get("detection") or {}
    if not det.get("enabled"):
        return []
    source = (det.get("thresholds") or {}).get("source") or {}
    rule = source.get("rule", "?")
    scale = source.get("scale")
    rule += f" x {scale}" if scale not in (None, "1", 1, 1.0) else ""
    faulty = {str(f["vehicle"]) for f in summary.get("faults") or []}
    detections = det.get("detections") or {}
    missed = det.get("missed") or []
    false = det.get("false_alarms") or []
    lines = [
        f"detection (thresholds: {rule}): {len(detections)} of {len(detections) + len(missed)} "
        f"faulty vehicles detected, {len(false)} false alarms"
    ]
    if detections:
        lines.append("  detected:")
        lines += _listed(
            [
                f"vehicle {v} by {d['detected_by']} after {_fmt(d['delay_s'], '.2f')} s "
                f"(t = {_fmt(d['time_s'], '.2f')} s)"
                for v, d in sorted(detections.items(), key=lambda kv: int(kv[0]))
            ]
        )
    if faulty or missed:
        gone = [
            f"{m['vehicle']} (fault at {m['fault_time_s']:g} s"
            + ("" if m.get("watched") else ", watched by nobody")
            + ")"
            for m in missed
        ]
        lines.append("  missed: " + (", ".join(gone) or "none"))
    counts = {c: sum(1 for a in false if a.get("cause") == c) for c, _ in CAUSES}
    lines.append(
        f"  false alarms: {len(false)}"
        + (" (" + ", ".join(f"{counts[c]} {text}" for c, text in CAUSES) + ")" if false else "")
    )
    lines += _listed(
        [
            f"{a['watcher']} about {a['watched']} at {_fmt(a['time_s'], '.2f')} s, "
            f"{dict(CAUSES).get(a.get('cause'), a.get('cause'))} (on r_{a['axis']}: "
            f"rms {_fmt(a['rms'], '.3f')} m, J_th {_fmt(a['threshold'], '.3f')} m)"
            for a in false
        ]
    )
    recoveries = det.get("recoveries") or []
    lines.append(f"  recoveries: {len(recoveries) or 'none'}")
    lines += _listed(
        [
            f"{r['vehicle']} at {_fmt(r['time_s'], '.2f')} s drops {r['dropped']}, "
            + (
                f"follows {', '.join(map(str, r['follows']))}"
                if r["outcome"] == "recovered"
                else OUTCOMES.get(r["outcome"], r["outcome"])
                + (f", follows {', '.join(map(str, r['follows']))}" if r["follows"] else "")
            )
            for r in recoveries
        ]
    )
    links = det.get("links_at_end") or {}
    roles = det.get("roles_at_end") or {}
    if links:
        moved = {str(r["vehicle"]) for r in recoveries}
        shown = links if len(links) <= 12 else {v: links[v] for v in links if v in moved}
        text = ", ".join(
            f"{v} <- {'+'.join(map(str, row)) if row else '-'}" for v, row in shown.items()
        )
        tail = "" if len(shown) == len(links) else " (those re-linked; the others as at t = 0)"
        lines += _wrapped(
            f"  links at the end (vehicle <- what it follows): {text or 'none'}{tail}"
        )
    safe = {}
    for r in recoveries:
        # orphan_* outcomes leave a vehicle leading or hovering; slots_full still follows
        if r["outcome"].startswith("orphan_") and str(r["vehicle"]) not in safe:
            safe[str(r["vehicle"])] = r
    lines += _wrapped(
        "  safe mode: "
        + (
            ", ".join(
                f"{v} {SAFE_ACTIONS.get(roles.get(v, '?'), roles.get(v, '?'))} from "
                f"{_fmt(r['time_s'], '.2f')} s "
                f"({OUTCOMES.get(r['outcome'], r['outcome'])})"
                for v, r in safe.items()
            )
            or "none"
        )
    )
    return lines


def _safety_lines(summary: dict, indent: str = "") -> list[str]:
    """Closest approach of two vehicles (flagged below the safety distance) and the vehicles
    whose pitch or roll passed 90 deg (Eq. (A1) means nothing there)."""
    lines = []
    close = summary.get("closest_approach")
    if close is not None:
        if close.get("min_m") is None:
            lines.append(f"{indent}closest approach: -")
        else:
            a, b = close["vehicles"]
            flag = (
                f"BELOW the safety distance of {close['safety_distance_m']:g} m"
                if close.get("below_safety")
                else f"safety distance {close['safety_distance_m']:g} m"
            )
            lines.append(
                f"{indent}closest approach: {close['min_m']:.2f} m, vehicles {a} and {b} at "
                f"{close['time_s']:g} s ({flag})"
            )
    flipped = summary.get("attitude_beyond_90deg")
    if flipped is not None:
        text = ", ".join(
            f"{v} from {f['first_s']:g} s ({100 * f['fraction_after']:.0f} % of the time after)"
            for v, f in flipped.items()
        )
        lines += _wrapped(
            f"{indent}pitch or roll beyond 90 deg (Eq. (A1) no longer valid): {text or 'none'}"
        )
    return lines


def format_headline(summary: dict) -> str:
    """The run's headline for a reader: faults, spacing per follower, where faulty vehicles went.

    The same figures as ``summary.json`` (stdout gets them as JSON, for scripts). With
    detectors, what they did comes first (detections with their delays, false alarms by cause,
    misses, recoveries, links at the end, vehicles in a safe mode), then the closest approach
    of two vehicles and the vehicles flipped past 90 deg; without, those two close the
    headline. Spacing is in two tables: followers in formation, and followers while they
    chase a faulty vehicle upstream (whose error measures the runaway, not the formation);
    each row says which samples it covers.
    """
    form = summary["formation"]
    detection = _detection_lines(summary)
    lines = [*detection, *_safety_lines(summary, "  ")] if detection else []
    faults = [
        f"vehicle {f['vehicle']} motor {f['motor']} {f['kind']} at {f['time_s']:g} s"
        for f in summary.get("faults") or []
    ]
    lines.append("faults: " + (", ".join(faults) or "none"))
    settle = form.get("settle_time_s", 0.0)
    lines.append(
        f"spacing error in formation (m): after {settle:g} s, while the follower and every "
        "vehicle upstream of it are healthy"
    )
    lines.append("  vehicle    mean     max  samples  covering")
    for vehicle, s in form["spacing_error_m"].items():
        row = f"  {vehicle:>7}  {_fmt(s['mean'], '6.3f')}  {_fmt(s['max'], '6.2f')}  "
        lines.append(f"{row}{s['samples']:7d}  {_covering(s)}".rstrip())
    chasers = form.get("chasing_spacing_error_m") or {}
    if chasers:
        lines.append(
            "chasers (m): healthy followers while a vehicle upstream of them is faulty (samples "
            "left out above);\n  they follow a runaway, so this is not a formation error"
        )
        lines.append("  vehicle      mean       max  samples  covering         chasing")
        for vehicle, s in chasers.items():
            lines.append(
                f"  {vehicle:>7}  {_fmt(s['mean'], '8.2f')}  {_fmt(s['max'], '8.2f')}  "
                f"{s['samples']:7d}  {_covering(s):<15}  {', '.join(map(str, s['chasing']))}"
            )
    lead = form.get("leader_tracking_error_m") or {}
    if lead.get("mean") is not None:
        lines.append(
            f"leader: {_fmt(lead['mean'], '.2f')} m mean, {_fmt(lead['max'], '.2f')} m max from "
            "its reference (Eq. A3 lags it by k_d v / k_p on a leg)"
        )
    for vehicle, f in (summary.get("faulty_vehicles") or {}).items():
        where = "left the formation" if f.get("left_formation") else "stayed near its slot"
        pos = ", ".join(_fmt(c, ".1f") for c in f.get("final_position_m") or [None] * 3)
        ground = f.get("ground_contact_s")
        landed = (
            f"; reached the ground (z = 0) at {ground:g} s, Eq. (A1) has no ground: later "
            "positions are not physical"
            if ground is not None
            else ""
        )
        if f.get("hovering"):
            # In the safe hover a vehicle has no formation law: say how far it is from the rest.
            away = f"hovering, {_fmt(f.get('nearest_vehicle_m'), '.1f')} m from the nearest vehicle"
        else:
            away = f"{_fmt(f.get('distance_from_law_m'), '.1f')} m from where its law puts it"
        lines.append(f"faulty vehicle {vehicle}: {where}, ends at ({pos}) m, {away}{landed}")
    if not detection:
        lines += _safety_lines(summary)
    return "\n".join(lines)


EPILOG = """\
examples:
  formation-dfd run paper --out results/paper     # the paper's experiment, results folder
  formation-dfd run paper --no-fault --duration 60 --vehicles 4

The headline table goes to stderr; the same figures as JSON go to stdout when it is not a
terminal (a pipe, a file) or with --json.

exit status: 0 complete run; 1 the run was fine but DIR could not be written; 2 bad scenario
or option (one line naming the key, nothing written); 3 the state stopped being finite (the
results say which vehicle and when); 130 interrupted"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``formation-dfd run``."""
    add_scenario_arguments(parser)
    parser.add_argument(
        "--out",
        type=Path,
        metavar="DIR",
        help="write the results folder here, whole or not at all (default: write nothing)",
    )
    parser.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    parser.add_argument(
        "--json",
        action="store_true",
        help="print the figures as JSON on stdout even when it is a terminal",
    )
    parser.epilog = EPILOG
    parser.set_defaults(handler=run_from_args)


PROGRESS_AFTER_S = 3.0  # a run shows its progress once its loop has run this long
PROGRESS_REDRAW_S = 0.2  # on a terminal the line is redrawn in place at most this often
PROGRESS_EVERY_S = 5.0  # elsewhere (a pipe, a log file): one line this often at most


class ProgressLine:
    """A long run's progress on stderr (``engine.simulate``'s ``progress`` callback).

    Nothing for a run whose loop ends within PROGRESS_AFTER_S. Past that, on a terminal, one
    line redrawn in place (simulated time, percent, wall time, an estimate of the rest) and
    erased when the run ends or stops; elsewhere (stderr a pipe or a file), the same line as a
    new line every PROGRESS_EVERY_S, kept. stdout, which carries the JSON, is never touched.
    """

    def __init__(self, duration_s: float, stream: Any = None, clock: Any = time.monotonic):
        self.duration_s = duration_s
        self.stream = sys.stderr if stream is None else stream
        self.tty = self.stream.isatty()
        self.clock = clock
        self.start: float | None = None
        self.shown = -math.inf  # when the line was last drawn
        self.drawn = False

    def __call__(self, steps: int, total: int) -> None:
        now = self.clock()
        if self.start is None:
            self.start = now  # the first call comes as the loop starts
        elapsed = now - self.start
        period = PROGRESS_REDRAW_S if self.tty else PROGRESS_EVERY_S
        if elapsed < PROGRESS_AFTER_S or now - self.shown < period or total <= 0:
            return
        line = self.describe(steps, total, elapsed)
        if self.tty:
            self.stream.write(f"\r{line}\x1b[K")
        else:
            self.stream.write(line + "\n")
        self.stream.flush()
        self.shown = now
        self.drawn = True

    def describe(self, steps: int, total: int, elapsed: float) -> str:
        """The line for ``steps`` of ``total`` done in ``elapsed`` s of wall time."""
        fraction = steps / total
        left = f", about {elapsed * (1.0 - fraction) / fraction:.0f} s left" if steps else ""
        return (
            f"simulated {fraction * self.duration_s:.1f} s of {self.duration_s:g} s "
            f"({100.0 * fraction:.1f} %) in {elapsed:.0f} s{left}"
        )

    def __enter__(self) -> ProgressLine:
        return self

    def __exit__(self, *exc: object) -> None:
        if self.tty and self.drawn:
            self.stream.write("\r\x1b[K")  # the lines that follow say how the run ended
            self.stream.flush()


def run_from_args(args: argparse.Namespace) -> int:
    """Handler of ``formation-dfd run``; returns the exit status (errors raise, see cli.main).

    With figures to draw, their process is forked as the flight starts (after the imports it
    shares with this one), so that it has Matplotlib imported and warm when the run ends
    (:mod:`formation_dfd.plots.figure_worker`).
    """
    from formation_dfd.results.folder import OutputFolderError, check_replaceable

    # What a run is made of, imported before the figures' process is forked (it inherits them)
    from formation_dfd.simulation import engine  # noqa: F401

    scenario = scenario_from_args(args)
    if args.out is not None:
        try:
            check_replaceable(args.out, "summary.json", "formation-dfd run")
        except OutputFolderError as exc:
            raise OutputFolderError(f"--out: {exc}") from None
    print(
        f"simulating {scenario.name!r}: {scenario.n_vehicles} vehicles, {scenario.duration:g} s "
        f"at dt = {scenario.dt:g} s, seed {scenario.seed}",
        file=sys.stderr,
    )
    with _figure_worker(args) as worker:
        result = _fly(scenario)
        summary = result.summary()
        print(format_headline(summary), file=sys.stderr)
        if args.json or not sys.stdout.isatty():
            keys = ("status", "formation", "detection", "closest_approach", "attitude_beyond_90deg")
            print(json.dumps({k: summary[k] for k in keys if k in summary}, indent=1))
        if args.out is not None:
            _write_folder(result, args, worker)
    return 0 if result.status == "complete" else 3


def _fly(scenario: Scenario) -> SimulationResult:
    """Simulate ``scenario``, saying on stderr how long it took and how the run ended."""
    from formation_dfd.compiled import compile_notice
    from formation_dfd.simulation import kernel
    from formation_dfd.simulation.engine import simulate

    start = time.perf_counter()
    with compile_notice(kernel.simulate_kernel), ProgressLine(scenario.duration) as progress:
        result = simulate(scenario, progress=progress)
    print(
        f"done in {time.perf_counter() - start:.2f} s (loop {result.wall_time_s:.3f} s): "
        f"status {result.status}",
        file=sys.stderr,
    )
    if result.status != "complete":
        print(
            f"formation-dfd run: the state of vehicle {result.nan_vehicle} stopped being finite "
            f"at t = {result.nan_time:g} s; traces end there (check the scenario's parameters)",
            file=sys.stderr,
        )
    return result


def _write_folder(
    result: SimulationResult, args: argparse.Namespace, worker: FigureWorker | None
) -> None:
    """Write ``--out`` (one line naming the problem if it cannot be written)."""
    from formation_dfd.results.folder import OutputFolderError
    from formation_dfd.workflows.run import save_run

    try:
        out = save_run(result, args.out, figures=not args.no_figures, worker=worker)
    except OutputFolderError as exc:
        raise OutputFolderError(f"--out: {exc}") from None
    except OSError as exc:
        raise CommandFailed(
            f"could not write {args.out}: {exc.strerror or exc} (nothing was written; the "
            "earlier folder, if any, is untouched)"
        ) from None
    print(f"results written to {out}", file=sys.stderr)


def _figure_worker(args: argparse.Namespace) -> AbstractContextManager[FigureWorker | None]:
    """The process that will draw the figures of ``--out`` (none without them)."""
    if args.out is None or args.no_figures:
        return nullcontext()
    from formation_dfd.plots.figure_worker import FigureWorker

    return FigureWorker()
