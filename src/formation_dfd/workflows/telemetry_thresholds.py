"""Thresholds from a few fault-free flight logs as a job: streamed, blocked, fitted, written.

:func:`calibrate_from_telemetry` is what ``formation-dfd thresholds --telemetry`` calls. The
formation's detectors (:func:`formation_dfd.workflows.detect.formation_detectors`, thresholds
out of reach) run over each flight (:func:`~formation_dfd.workflows.detect.stream_flight`);
each pair's windowed rms is cut into blocks and the ``run-gumbel`` rule is fitted on the block
peaks (:mod:`formation_dfd.campaigns.block_level`, which states the assumption: blocks
independent and alike). With an output folder, written whole or not at all::

    DIR/thresholds.json   format "formation-dfd thresholds 1" (``detect --thresholds`` reads
                          it): per pair J_th, its scale and block peaks; the rate asked, per
                          flight and per block; the fit, its check, what the data support,
                          the warnings
    DIR/peaks.csv         every block's peak per pair: flight, block, start_s, watcher,
                          watched, peak_rms_m
    DIR/thresholds.png    each block's largest relative peak against the Gumbel factor
    DIR/plan_template.png with ``[detection] plan_template``: each pair's fault-free mean
                          plan residue along the plan (onboard.plan_template), ± its spread
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from formation_dfd.errors import CommandFailed, FormationDFDError, ModelError
from formation_dfd.results.folder import OutputFolderError, check_replaceable, staged_folder

if TYPE_CHECKING:
    from formation_dfd.onboard.plan_template import PlanTemplate

__all__ = ["TelemetryThresholds", "calibrate_from_telemetry", "format_telemetry_thresholds"]

WRITER = "formation-dfd thresholds"
JSON_NAME = "thresholds.json"
PEAKS_NAME = "peaks.csv"
FIGURE_NAME = "thresholds.png"
TEMPLATE_FIGURE_NAME = "plan_template.png"


@dataclass(frozen=True)
class TelemetryThresholds:
    """What :func:`calibrate_from_telemetry` computed: the thresholds document, the block
    peaks ((n_blocks, n_pairs) m, blocks in flight order), the pairs (columns) and, per
    block, its flight's index and its start (s)."""

    document: dict[str, Any]
    peaks: np.ndarray
    pairs: list[tuple[int, int]]
    block_flight: np.ndarray
    block_start_s: np.ndarray


def calibrate_from_telemetry(
    telemetry: Sequence[str | Path],
    formation: str | Path,
    *,
    false_alarm_rate: float,
    design: str | Path | None = None,
    block_s: float | None = None,
    flight_s: float | None = None,
    dt: float = 0.01,
    gap_s: float = 0.5,
    max_delay_s: float = 0.0,
    mapping: str | Path | None = None,
    out: str | Path | None = None,
    log: Callable[[str], None] | None = None,
) -> TelemetryThresholds:
    """Each pair's J_th from fault-free flight logs, at a false-alarm rate per flight.

    Parameters
    ----------
    telemetry : sequence of paths
        Fault-free flights (tables, our runs' ``traces.nc`` or folders, ``VEHICLE=PATH``).
    formation : path
        The formation file (its ``[detection]`` keys: window, warm-up, design).
    false_alarm_rate : float
        P, 0 < P < 1: the probability that a flight of ``flight_s`` s raises any false alarm.
    design : path, optional
        The observers' design folder (``formation-dfd design --out``; default the formation
        file's, else the packaged one).
    block_s : float, optional
        The blocks' length, s (default 15 s).
    flight_s : float, optional
        The flight length P is stated for, s (default: the mean of the flights given).
    dt, gap_s, max_delay_s, mapping
        As :func:`formation_dfd.workflows.detect.detect_telemetry`.
    out : path, optional
        Write ``thresholds.json``, ``peaks.csv`` and ``thresholds.png`` there.
    log : callable, optional
        Called with one line per step and per warning.

    Returns
    -------
    TelemetryThresholds
        The thresholds document (each pair's J_th, m, on its residue's windowed rms) and the
        block peaks (m) it was fitted on.

    Raises
    ------
    FormationDFDError
        A bad option, or too few blocks to fit (one line naming it).
    TelemetryError, ScenarioError
        A log, the formation file or the design that cannot be used.
    OutputFolderError, CommandFailed
        ``out`` holds something else, or could not be written.

    Examples
    --------
    A fit needs many blocks of ``block_s`` s of fault-free flight; a two-second run is
    refused in one line:

    >>> import formation_dfd as fd
    >>> from pathlib import Path
    >>> scenario = fd.load_scenario("paper").override(n_vehicles=2, duration=2.0, faults=[])
    >>> folder = fd.save_run(fd.simulate(scenario, seed=1), "run", figures=False)
    >>> _ = Path("formation.toml").write_text('follows = { "2" = 1 }\\n')
    >>> fd.calibrate_from_telemetry([folder], "formation.toml", false_alarm_rate=0.01)
    Traceback (most recent call last):
    ...
    formation_dfd.errors.FormationDFDError: --block: 15 s is longer than the flights ...
    """
    from formation_dfd.campaigns.block_level import (
        DEFAULT_BLOCK_S,
        block_peaks,
        fit_block_level,
    )
    from formation_dfd.designs.thresholds_file import THRESHOLDS_FORMAT, peak_settings
    from formation_dfd.simulation.detector_tables import build_detectors
    from formation_dfd.telemetry.formation_file import read_formation
    from formation_dfd.telemetry.mapping import read_flights
    from formation_dfd.workflows.detect import formation_scenario, stream_flight

    say = log or (lambda _line: None)
    p = false_alarm_rate
    if not (isinstance(p, int | float) and math.isfinite(p) and 0.0 < p < 1.0):
        raise FormationDFDError(f"--false-alarm-rate: {p!r} must lie strictly between 0 and 1")
    block = DEFAULT_BLOCK_S if block_s is None else float(block_s)
    if not (math.isfinite(block) and 2.0 <= block <= 3600.0):
        raise FormationDFDError(f"--block: {block!r}; give a block of 2 to 3600 s")
    if flight_s is not None and not (math.isfinite(flight_s) and flight_s >= block):
        raise FormationDFDError(f"--flight-duration: {flight_s!r}; give s >= the block")
    plan = read_formation(formation)
    if out is not None:
        check_replaceable(out, JSON_NAME, WRITER)
    scenario = formation_scenario(plan, dt=dt, design=design, thresholds_off=True)
    tables = build_detectors(scenario, scenario.formation_graph())
    flights = read_flights(telemetry, mapping, plan.vehicles)
    pairs = sorted({(w, j) for w in plan.vehicles for j in tables.sensed[w - 1]})
    rows, owner, starts, spans, plan_flights = [], [], [], [], []
    for k, flight in enumerate(flights):
        t0, t1 = float(flight.t.min()), float(flight.t.max())
        spans.append(t1 - t0)
        _, by_pair = stream_flight(flight, plan, tables, dt, gap_s=gap_s, max_delay_s=max_delay_s)
        traces = {
            pair: (
                np.array([s.time_s for s in steps]),
                np.array([s.rms for s in steps]),
                np.array([s.holding for s in steps]),
            )
            for pair, steps in by_pair.items()
        }
        peaks = block_peaks(traces, pairs, t0, t1, block, dt, tables.warmup_steps)
        if tables.plan is not None:
            plan_flights.append((t0, t1, plan_arrays(by_pair, tables.plan, t0, dt)))
        say(f"{flight.source}: {t1 - t0:.1f} s, {peaks.shape[0]} blocks of {block:g} s")
        rows.append(peaks)
        owner += [k] * peaks.shape[0]
        starts += [t0 + b * block for b in range(peaks.shape[0])]
    all_peaks = np.concatenate(rows) if rows else np.empty((0, len(pairs)))
    flight_len = float(np.mean(spans)) if flight_s is None else float(flight_s)
    if flight_len < block:
        raise FormationDFDError(
            f"--block: {block:g} s is longer than the flights ({flight_len:.3g} s on average)"
        )
    try:
        fit = fit_block_level(all_peaks, p, flight_len, block)
    except ValueError as exc:
        raise FormationDFDError(f"--telemetry: {exc}") from None
    rl = fit.fit
    n_fit = rl.fit_runs
    pairs_doc, uncalibrated = [], []
    for q, (w, j) in enumerate(pairs):
        column = all_peaks[:, q][np.isfinite(all_peaks[:, q])]
        scale = float(fit.scales_m[q])
        if not (math.isfinite(scale) and scale > 0.0):
            uncalibrated.append({"watcher": w, "watched": j, "reason": "no block evaluated"})
            continue
        pairs_doc.append(
            {
                "watcher": w,
                "watched": j,
                "role": "followed" if j in tables.followed[w - 1] else "watched",
                "threshold_m": fit.factor * scale,
                "scale_m": scale,
                "blocks": int(column.size),
                "peak_max_m": float(column.max()),
                "analytic_threshold_m": float(
                    tables.analytic[int(tables.design_of[w - 1, tables.vclass[j - 1]])]
                ),
            }
        )
    warnings = fit.warnings()
    if uncalibrated:
        warnings.append(
            "pairs without an evaluated block keep the formation's thresholds: "
            + ", ".join(f"{u['watcher']}->{u['watched']}" for u in uncalibrated)
        )
    plan_doc = None
    if plan_flights:
        assert tables.path is not None  # the plan channel runs on a plan
        templates: dict[tuple[int, int], PlanTemplate] = {}
        if plan.plan_template_m > 0.0:
            say(f"plan channel: learning its template in bins of {plan.plan_template_m:g} m")
            templates, held_out = leave_one_out_templates(
                [arrays for _, _, arrays in plan_flights],
                tables.path.length,
                tables.path.closed,
                plan.plan_template_m,
            )
        else:
            held_out = [{} for _ in plan_flights]
        plan_rows = [
            block_peaks(_plan_ratio_traces(arrays, tables.plan, kept), pairs, t0, t1, block, dt, 0)
            for (t0, t1, arrays), kept in zip(plan_flights, held_out, strict=True)
        ]
        plan_doc, plan_warnings = _plan_scale(np.concatenate(plan_rows), p, flight_len, block)
        if templates:
            in_sample = [
                block_peaks(
                    _plan_ratio_traces(arrays, tables.plan, templates), pairs, t0, t1, block, dt, 0
                )
                for t0, t1, arrays in plan_flights
            ]
            in_doc, _ = _plan_scale(np.concatenate(in_sample), p, flight_len, block)
            plan_doc["template"] = {
                "bin_m": plan.plan_template_m,
                "corners_m": [float(c) for c in tables.plan.corner_arc],
                "method": "per pair, the mean residue r (m/s) of the calibration flights in "
                "each bin of the watched vehicle's arc on its plan; the scale is fitted on "
                "each flight's |r - mean| with the mean of the other flights (leave one "
                "flight out), the saved mean is of them all",
                "in_sample_scale": in_doc["scale"],
                "pairs": [
                    {"watcher": w, "watched": j, **templates[(w, j)].to_dict()}
                    for (w, j) in pairs
                    if (w, j) in templates
                ],
            }
        plan_doc |= {
            key: value * plan_doc["scale"]
            for key, value in (
                ("threshold_m_s", tables.plan.threshold),
                ("corner_threshold_m_s", tables.plan.corner_threshold),
                ("leader_corner_threshold_m_s", tables.plan.leader_corner_threshold),
            )
        }
        warnings += [f"plan channel: {line}" for line in plan_warnings]
    for line in warnings:
        say(f"warning: {line}")
    document: dict[str, Any] = {
        "format": THRESHOLDS_FORMAT,
        "source": "telemetry",
        "rule": "block-gumbel",
        "flights": [f.source for f in flights],
        "formation": plan.source,
        "design": tables.design_names[0],
        "false_alarm_rate": p,
        "false_alarm_rate_per": f"flight of {flight_len:g} s",
        "flight_s": flight_len,
        "block_s": block,
        "rate_per_block": fit.rate_per_block,
        "assumption": "blocks of one flight and of different flights are independent and "
        "alike: p_block = 1 - (1 - P)^(block_s / flight_s)",
        # What the J_th are levels of: a detector that evaluates otherwise refuses the file.
        "peak": peak_settings(scenario.detection, over="a block"),
        "pairs": pairs_doc,
        "uncalibrated": uncalibrated,
        "run_level": {
            "factor": fit.factor,
            "gumbel_factor": fit.gumbel_factor,
            "largest_block": fit.largest,
            "floored_at_largest_block": fit.floored,
            "blocks": fit.n_blocks,
        },
        "validation": {
            "method": "the rule fitted on the first two thirds of the blocks, checked on the "
            "last third",
            "fit_blocks": n_fit,
            "split_factor": rl.factor,
            "gumbel_loc": rl.gumbel_loc,
            "gumbel_scale": rl.gumbel_scale,
            "gev_shape_xi": rl.gev_shape,
            "blocks": rl.validation_runs,
            "blocks_with_a_false_alarm": rl.validation_exceed,
            "rate_95_interval": list(rl.validation_interval),
        },
        "support": {
            "return_period_blocks": fit.return_period_blocks,
            "extrapolation_beyond_fit": fit.extrapolation,
            "confirmable_rate_per_block": 3.0 / rl.validation_runs if rl.validation_runs else 1.0,
        },
        "warnings": warnings,
    }
    if plan_doc is not None:
        document["plan"] = plan_doc
    result = TelemetryThresholds(
        document, all_peaks, pairs, np.array(owner, dtype=np.int64), np.array(starts)
    )
    if out is not None:
        _write_folder(Path(out), result)
    return result


@dataclass(frozen=True)
class PlanArrays:
    """One pair's plan channel over one flight, step by step: time (s), the watched vehicle's
    arc on its plan (m), the residue r and ``|r|`` (m/s), the threshold profile (m/s), whether
    the step is held (a gap, or no residue) and whether the channel is armed."""

    t: np.ndarray
    arc: np.ndarray
    r: np.ndarray
    size: np.ndarray
    threshold: np.ndarray
    holding: np.ndarray
    armed: np.ndarray

    @property
    def counted(self) -> np.ndarray:
        """The steps a template learns from: evaluated, armed."""
        return ~self.holding & self.armed


def plan_arrays(
    by_pair: dict[tuple[int, int], list], plan: Any, start_s: float, dt: float
) -> dict[tuple[int, int], PlanArrays]:
    """Per pair, its plan channel's steps from
    :func:`~formation_dfd.workflows.detect.stream_flight` as arrays (:class:`PlanArrays`);
    steps before the channel is armed (``plan.armed_step`` after ``start_s``) do not count."""
    out = {}
    for pair, steps in by_pair.items():
        t = np.array([s.time_s for s in steps])
        r = np.array([s.plan_vector for s in steps], dtype=np.float64).reshape(-1, 2)
        threshold = np.array([s.plan_threshold for s in steps])
        size = np.array([s.plan_residue for s in steps])
        holding = np.array([s.holding for s in steps]) | ~np.isfinite(size / threshold)
        armed = t >= start_s + plan.armed_step * dt - 1e-9
        arc = np.array([s.plan_arc for s in steps])
        out[pair] = PlanArrays(t, arc, r, size, threshold, holding, armed)
    return out


def leave_one_out_templates(
    flights: Sequence[dict[tuple[int, int], PlanArrays]],
    length_m: float,
    closed: bool,
    bin_m: float,
) -> tuple[dict[tuple[int, int], PlanTemplate], list[dict[tuple[int, int], PlanTemplate]]]:
    """Each pair's template (:func:`~formation_dfd.onboard.plan_template.learn_plan_template`)
    from every flight, and for each flight the templates learnt without it: what a flight the
    calibration has not seen is held to, so that the scale fitted on those residues covers
    the template's own error (with one flight's template, its in-sample residues would).

    Raises
    ------
    FormationDFDError
        Fewer than two flights.
    """
    from formation_dfd.onboard.plan_template import learn_plan_template

    if len(flights) < 2:
        raise FormationDFDError(
            "[detection] plan_template: the template is learnt leaving one flight out; give "
            "two or more fault-free flights (--telemetry A B ...), or remove plan_template"
        )

    def learn(pair: tuple[int, int], which: Sequence[int]) -> PlanTemplate | None:
        """The pair's template from the flights ``which`` that have it; None if none has."""
        have = [flights[k][pair] for k in which if pair in flights[k]]
        if not have:
            return None
        arcs = [np.where(a.counted, a.arc, np.nan) for a in have]
        return learn_plan_template(arcs, [a.r for a in have], length_m, closed, bin_m)

    def learnt(
        pairs: Sequence[tuple[int, int]], which: Sequence[int]
    ) -> dict[tuple[int, int], PlanTemplate]:
        found = {pair: learn(pair, which) for pair in pairs}
        return {pair: t for pair, t in found.items() if t is not None}

    every = range(len(flights))
    try:
        full = learnt(sorted({pair for f in flights for pair in f}), every)
        # A pair that only one flight has keeps no template there: its raw residue, the
        # cautious side of the scale.
        held_out = [learnt(sorted(flights[k]), [j for j in every if j != k]) for k in every]
    except ModelError as exc:
        raise FormationDFDError(f"[detection] plan_template: {exc}") from None
    return full, held_out


def _plan_ratio_traces(
    arrays: dict[tuple[int, int], PlanArrays],
    plan: Any,
    templates: dict[tuple[int, int], PlanTemplate],
) -> dict[tuple[int, int], tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Per pair, the plan channel's |r| (less the pair's template, if given) relative to its
    threshold profile as an alarm reads it: the least ratio over the last ``persist_steps``
    steps (|r| must hold at or above its threshold that long); as the rms traces of
    :func:`~formation_dfd.campaigns.block_level.block_peaks` (both columns the ratio)."""
    from scipy.ndimage import minimum_filter1d

    out = {}
    for pair, a in arrays.items():
        size = a.size
        template = templates.get(pair)
        if template is not None:
            # As the channel computes it (math.hypot of r less the template), to the bit.
            size = np.array(
                [
                    math.hypot(x - mx, y - my)
                    for (x, y), (mx, my) in zip(a.r, map(template.at, a.arc), strict=True)
                ]
            )
        ratio = size / a.threshold
        holding = a.holding | ~np.isfinite(ratio)
        held = minimum_filter1d(
            np.where(holding, 0.0, ratio), plan.persist_steps, origin=(plan.persist_steps - 1) // 2
        )
        out[pair] = (a.t, np.stack((held, held), axis=1), holding | ~a.armed)
    return out


def _plan_scale(
    ratios: np.ndarray, p: float, flight_s: float, block_s: float
) -> tuple[dict[str, Any], list[str]]:
    """One scale of the plan channel's threshold profile for the formation (J_v, J_c and the
    leader's J_c alike), at the rate asked: the block rule on the blocks' peak ratios, each
    pair's scale times the factor, the largest over the pairs."""
    from formation_dfd.campaigns.block_level import fit_block_level

    try:
        fit = fit_block_level(ratios, p, flight_s, block_s)
    except ValueError as exc:
        raise FormationDFDError(f"--telemetry: the plan channel: {exc}") from None
    scales = fit.factor * np.asarray(fit.scales_m, dtype=float)
    scale = float(np.nanmax(scales)) if np.any(np.isfinite(scales)) else math.nan
    doc = {
        "rule": "block-gumbel on |r| / threshold held over the persistence, one scale for "
        "the formation",
        "scale": scale,
        "factor": fit.factor,
        "blocks": fit.n_blocks,
        "peak_ratio_max": float(np.nanmax(ratios)) if np.any(np.isfinite(ratios)) else None,
    }
    return doc, fit.warnings()


def _write_folder(out: Path, result: TelemetryThresholds) -> None:
    from formation_dfd.designs.design_file import to_json
    from formation_dfd.plots.telemetry import plot_block_peaks, plot_plan_template

    lines = ["flight,block,start_s,watcher,watched,peak_rms_m"]
    for b in range(result.peaks.shape[0]):
        for q, (w, j) in enumerate(result.pairs):
            x = result.peaks[b, q]
            lines.append(
                f"{result.block_flight[b]},{b},{result.block_start_s[b]!r},{w},{j},"
                + (repr(float(x)) if math.isfinite(x) else "")
            )
    try:
        with staged_folder(out, JSON_NAME, WRITER) as tmp:
            (tmp / JSON_NAME).write_text(to_json(result.document), encoding="utf-8")
            (tmp / PEAKS_NAME).write_text("\n".join(lines) + "\n", encoding="utf-8")
            plot_block_peaks(result, tmp / FIGURE_NAME)
            if "template" in result.document.get("plan", {}):
                plot_plan_template(result.document, tmp / TEMPLATE_FIGURE_NAME)
    except OutputFolderError:
        raise
    except OSError as exc:
        raise CommandFailed(f"could not write {out}: {exc.strerror or exc}") from None


def format_telemetry_thresholds(doc: dict[str, Any]) -> str:
    """The thresholds for a reader: the rate asked and per block, the fit and its check, per
    pair J_th against its scale and peaks (the warnings are the document's ``warnings``)."""
    fit, val = doc["run_level"], doc["validation"]
    lo, hi = val["rate_95_interval"]
    lines = [
        f"thresholds from {len(doc['flights'])} flight(s): {doc['false_alarm_rate']:g} false "
        f"alarms per {doc['false_alarm_rate_per']} = {doc['rate_per_block']:.3g} per "
        f"{doc['block_s']:g} s block; J_th = scale x {fit['factor']:.3f} ("
        + ("the largest block seen" if fit["floored_at_largest_block"] else "Gumbel")
        + f", {fit['blocks']} blocks); the rule fitted on {val['fit_blocks']} blocks (GEV "
        f"shape {val['gev_shape_xi']:+.2f}) and checked on {val['blocks']} others: "
        f"{val['blocks_with_a_false_alarm']} false alarms (95 % interval {lo:.2g}-{hi:.2g} "
        "per block)",
        "  pair   role      blocks  peak max  scale (m)  J_th (m)  analytic (m)",
    ]
    for q in doc["pairs"]:
        lines.append(
            f"  {q['watcher']:>2}->{q['watched']:<2} {q['role']:<9} {q['blocks']:6d}  "
            f"{q['peak_max_m']:8.4f}  {q['scale_m']:9.4f}  {q['threshold_m']:8.4f}  "
            f"{q['analytic_threshold_m']:12.4f}"
        )
    return "\n".join(lines)
