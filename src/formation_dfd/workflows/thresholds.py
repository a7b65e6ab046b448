"""Thresholds calibrated on fault-free flight (Sec. III.C) as a job: flown, set, written.

:func:`calibrate_thresholds` is what ``formation-dfd thresholds`` calls;
:mod:`formation_dfd.campaigns.calibration` flies the seeds
(:func:`~formation_dfd.campaigns.calibration.run_calibration`) and sets the thresholds
(:func:`~formation_dfd.campaigns.calibration.thresholds_document`). With an output folder, it is
written whole or not at all::

    DIR/thresholds.json   format "formation-dfd thresholds 1": per pair J_th, the peaks' max,
                          mean and std, D_min (Eq. (27)); a scenario names it in
                          detection.thresholds
    DIR/peaks.csv         every seed's peak per pair: seed, watcher, watched, peak_rms_m
    DIR/thresholds.png    the peaks against the calibrated, analytic and paper's J_th
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from formation_dfd.errors import CommandFailed, FormationDFDError
from formation_dfd.results.folder import OutputFolderError, check_replaceable, staged_folder

if TYPE_CHECKING:
    from formation_dfd.campaigns.calibration import Calibration
    from formation_dfd.scenarios.schema import Scenario

__all__ = ["CalibratedThresholds", "calibrate_thresholds", "format_table", "peaks_csv"]

WRITER = "formation-dfd thresholds"
JSON_NAME = "thresholds.json"
PEAKS_NAME = "peaks.csv"
FIGURE_NAME = "thresholds.png"


@dataclass(frozen=True)
class CalibratedThresholds:
    """What :func:`calibrate_thresholds` computed: the thresholds file's document (``pairs``,
    ``warnings``, ...) and the per-seed peaks it was set from."""

    document: dict[str, Any]
    calibration: Calibration
    workers: int


def _check(
    seeds: int,
    first_seed: int | None,
    rule: str,
    margin: float | None,
    false_alarm_rate: float | None,
    workers: int | None,
) -> tuple[int, float | None]:
    """(first seed, margin) once every option is checked; FormationDFDError naming it if not."""
    from formation_dfd.campaigns.calibration import CALIBRATION_FIRST_SEED

    if seeds < 1:
        raise FormationDFDError(f"--seeds: {seeds} runs; give at least 1")
    if workers is not None and workers < 1:
        raise FormationDFDError(f"--workers: {workers}; give at least 1")
    first = CALIBRATION_FIRST_SEED if first_seed is None else first_seed
    if not 0 <= first or first + seeds - 1 >= 2**64:
        raise FormationDFDError(
            f"--first-seed: seeds {first}..{first + seeds - 1} must lie in 0..2**64-1"
        )
    if rule == "max-margin":
        if false_alarm_rate is not None:
            raise FormationDFDError(
                "--false-alarm-rate: only for --rule quantile or run-gumbel (max-margin takes "
                "--margin)"
            )
        margin = 0.2 if margin is None else margin
        if not (math.isfinite(margin) and 0.0 <= margin <= 10.0):
            raise FormationDFDError(f"--margin: {margin!r} must be a number in 0..10")
        return first, margin
    if rule not in ("quantile", "run-gumbel"):
        raise FormationDFDError(f"--rule: {rule!r}; give max-margin, quantile or run-gumbel")
    if margin is not None:
        raise FormationDFDError(f"--margin: only for --rule max-margin ({rule} takes P)")
    p = false_alarm_rate
    if p is None:
        raise FormationDFDError(f"--rule {rule} needs --false-alarm-rate P, 0 < P < 1")
    if not (math.isfinite(p) and 0.0 < p < 1.0):
        raise FormationDFDError(f"--false-alarm-rate: {p!r} must lie strictly between 0 and 1")
    return first, None


def calibrate_thresholds(
    scenario: Scenario,
    *,
    seeds: int = 20,
    first_seed: int | None = None,
    rule: Literal["max-margin", "quantile", "run-gumbel"] = "max-margin",
    margin: float | None = None,
    false_alarm_rate: float | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    source: str | None = None,
    out: str | Path | None = None,
    progress: Callable[[int, int, float], None] | None = None,
    log: Callable[[str], None] | None = None,
) -> CalibratedThresholds:
    """Fly ``scenario`` fault-free over ``seeds`` noise seeds and set each pair's J_th.

    Parameters
    ----------
    scenario : Scenario
        Its faults and scheduled re-links are dropped, recovery off, alarms out of reach
        (:func:`~formation_dfd.campaigns.calibration.calibration_scenario`).
    seeds : int
        Number of runs; seeds ``first_seed + k`` (default 1000000 + k, apart from the 0..999
        that false-alarm checks fly).
    rule : {"max-margin", "quantile", "run-gumbel"}
        J_th = the largest peak × (1 + ``margin``, default 0.2); or the (1 − P) quantile of
        the pair's peaks with ``false_alarm_rate`` = P (P per pair); or ``run-gumbel``: P per
        run, each pair's median peak times the Gumbel (1 − P) quantile of each run's largest
        relative peak, fitted on the first two thirds of the seeds and checked on the last
        third (:mod:`formation_dfd.campaigns.run_level`).
    workers : int, optional
        Processes (default: one per core); ``scheduler`` a Dask scheduler's address or
        ``"local"`` instead.
    source : str, optional
        How the scenario was named (recorded in the document).
    out : path, optional
        Write ``thresholds.json``, ``peaks.csv`` and ``thresholds.png`` there, whole or not at
        all.
    progress : callable, optional
        ``progress(done, total, elapsed_s)`` after each run.
    log : callable, optional
        Called with one line per step and one per warning.

    Returns
    -------
    CalibratedThresholds
        The thresholds document (each pair's J_th, m, on the rms of its residue over the
        window τ of Eqs. (24)-(25)) and the per-seed peaks (m) it was set from.

    Raises
    ------
    FormationDFDError
        A bad option (named as the command's option).
    OutputFolderError, CommandFailed
        ``out`` holds something else, or could not be written.

    Examples
    --------
    Twenty runs of the paper's string take minutes on two cores; options are checked before
    any run:

    >>> import formation_dfd as fd
    >>> cal = fd.calibrate_thresholds(fd.load_scenario("paper"), seeds=20)  # doctest: +SKIP
    >>> fd.calibrate_thresholds(fd.load_scenario("paper"), seeds=0)
    Traceback (most recent call last):
    ...
    formation_dfd.errors.FormationDFDError: --seeds: 0 runs; give at least 1
    """
    from formation_dfd.campaigns.calibration import (
        calibration_seeds,
        run_calibration,
        thresholds_document,
    )
    from formation_dfd.campaigns.runner import default_workers

    first, margin = _check(seeds, first_seed, rule, margin, false_alarm_rate, workers)
    if out is not None:
        check_replaceable(out, JSON_NAME, WRITER)
    seed_list = calibration_seeds(seeds, first)
    n_workers = min(default_workers() if workers is None else workers, len(seed_list))
    if log is not None:
        log(
            f"{len(seed_list)} fault-free runs of {scenario.name!r} ({scenario.n_vehicles} "
            f"vehicles, {scenario.duration:g} s), seeds {seed_list[0]}..{seed_list[-1]}, "
            + (
                f"on Dask ({scheduler})"
                if scheduler
                else f"on up to {n_workers} processes"
                if n_workers > 1
                else "in this process"
            )
        )
    cal = run_calibration(
        scenario, seed_list, workers=n_workers, progress=progress, scheduler=scheduler
    )
    if log is not None:
        log(
            f"{len(seed_list)} runs in {cal.wall_time_s:.1f} s, "
            + (
                f"{cal.runs_here} here and {len(seed_list) - cal.runs_here} on {cal.spawned} "
                "spawned processes"
                if cal.spawned
                else "all in this process"
            )
        )
    doc = thresholds_document(
        cal,
        rule=rule,
        margin=margin if margin is not None else 0.2,
        false_alarm_rate=false_alarm_rate,
        source=source if source is not None else scenario.name,
    )
    if log is not None:
        for warning in doc["warnings"]:
            log(f"warning: {warning}")
    if out is not None:
        _write_folder(Path(out), cal, doc)
    return CalibratedThresholds(document=doc, calibration=cal, workers=n_workers)


def _write_folder(out: Path, cal: Calibration, doc: dict[str, Any]) -> None:
    """DIR whole or not at all (:func:`formation_dfd.results.folder.staged_folder`)."""
    from formation_dfd.designs.design_file import to_json
    from formation_dfd.plots.thresholds import plot_thresholds

    try:
        with staged_folder(out, JSON_NAME, WRITER) as tmp:
            (tmp / JSON_NAME).write_text(to_json(doc), encoding="utf-8")  # NaN -> null
            (tmp / PEAKS_NAME).write_text(peaks_csv(cal), encoding="utf-8")
            peaks = {pair: cal.peaks[:, q] for q, pair in enumerate(cal.pairs)}
            plot_thresholds(doc, peaks, tmp / FIGURE_NAME)
    except OutputFolderError:
        raise
    except OSError as exc:
        raise CommandFailed(f"could not write {out}: {exc.strerror or exc}") from None


def peaks_csv(cal: Calibration) -> str:
    """Every seed's peak per pair, one line each: ``seed,watcher,watched,peak_rms_m``."""
    lines = ["seed,watcher,watched,peak_rms_m"]
    for i, seed in enumerate(cal.seeds):
        for q, (v, j) in enumerate(cal.pairs):
            x = cal.peaks[i, q]
            lines.append(f"{seed},{v},{j},{repr(float(x)) if math.isfinite(x) else ''}")
    return "\n".join(lines) + "\n"


def format_table(doc: dict[str, Any]) -> str:
    """The thresholds for a reader: per pair the peaks, J_th and D_min, beside the analytic
    and the paper's values."""

    def f(x: float | None, spec: str) -> str:
        width = spec.split(".")[0]
        return format(x, spec) if x is not None else f"{'-':>{width}}"

    if doc["rule"] == "max-margin":
        rule = f"largest peak x {1 + doc['margin']:g}"
    elif doc["rule"] == "quantile":
        rule = f"{1 - doc['false_alarm_rate']:g} quantile of the peaks"
    else:
        rule = (
            f"median peak x {doc['run_level']['factor']:.3f} (Gumbel, "
            f"{doc['false_alarm_rate']:g} false alarms per run)"
        )
    seeds = doc["seeds"]
    lines = [
        f"thresholds of {doc['scenario']}: {seeds['count']} fault-free runs (seeds "
        f"{seeds['first']}..{seeds['first'] + seeds['count'] - 1}), J_th = {rule}",
        "  pair   role      class      runs  peak max   mean    std   J_th (m)  D_min (m/s²)"
        "   analytic  D_min    paper  D_min",
    ]
    for p in doc["pairs"]:
        analytic = p["analytic_threshold_m"], p["analytic_min_detectable_fault_m_s2"]
        paper = p["paper_threshold_m"], p["paper_min_detectable_fault_m_s2"]
        lines.append(
            f"  {p['watcher']:>2}->{p['watched']:<2} {p['role']:<9} {p['class']:<9} "
            f"{p['runs']:5d}  {p['peak_max_m']:8.4f} {p['peak_mean_m']:7.4f} "
            f"{p['peak_std_m']:6.4f}  {p['threshold_m']:8.4f}  "
            f"{f(p['min_detectable_fault_m_s2'], '12.2f')}   "
            f"{f(analytic[0], '8.4f')} {f(analytic[1], '6.2f')}  "
            f"{f(paper[0], '7.3f')} {f(paper[1], '6.2f')}"
        )
    for p in doc["uncalibrated"]:
        lines.append(f"  {p['watcher']:>2}->{p['watched']:<2} {p['role']:<9} not calibrated")
    if "validation" in doc:
        val, fit = doc["validation"], doc["run_level"]
        lo, hi = val["rate_95_interval"]
        lines.append(
            f"fit on seeds {fit['fit_seeds']['first']}.."
            f"{fit['fit_seeds']['first'] + fit['fit_seeds']['count'] - 1} (GEV shape "
            f"{fit['gev_shape_xi']:+.2f}); checked on seeds {val['seeds']['first']}.."
            f"{val['seeds']['first'] + val['seeds']['count'] - 1}: "
            f"{val['runs_with_a_false_alarm']} of {val['seeds']['count']} runs false-alarm "
            f"(95 % interval {lo:.2g}-{hi:.2g} per run)"
        )
    return "\n".join(lines)
