"""Calibrated thresholds (issue 7, item 3 (b)): the fault-free rms peaks of many noise seeds.

A detector's threshold J_th must lie above every rms of r_x and r_y it sees in fault-free
flight (Sec. III.C), or it raises false alarms. The analytic J_th of Eqs. (24)-(27) bounds that
rms from the design and a bound on the disturbance; this module measures it instead:

1. :func:`calibration_scenario`: the scenario without its faults and scheduled re-links (a
   re-link answers a fault, its transient is not fault-free flight), detectors on, recovery
   off and every threshold out of reach, so that alarms cannot change the flight. Every
   follower also watches its mission predecessors' predecessors (k − 2 in the string):
   watch-only slots do not steer (their link gain is 0), and these are the pairs a recovery
   creates, so they get a calibrated value too.
2. :func:`peak_rms`: one run, one seed: per (watcher, watched) pair the largest windowed rms of
   either axis over the run, once the detector may alarm (after its warm-up). A pure function
   of (scenario, seed), the unit of work a campaign engine can distribute.
3. :func:`run_calibration`: :func:`peak_rms` over the seeds ``first_seed + k``, on one
   process per core (``spawn``; each loads the compiled loop from Numba's cache once, and runs
   with one BLAS thread), this one bridging their start-up.
4. :func:`rule_threshold`: the threshold per pair from its per-seed peaks.

Seeds. The false-alarm checks (benchmarks, tests) fly seeds 0..999; a threshold calibrated on
those same seeds would pass them by construction. Calibration therefore uses
``CALIBRATION_FIRST_SEED + k`` (1 000 000 + k) by default.

The rule (``max-margin`` by default): J_th = (1 + margin) × the largest fault-free peak over the
seeds, margin 0.2. With tens of seeds the empirical quantile of a small false-alarm rate P is
the largest peak anyway (``quantile`` needs about 3/P runs to have three peaks above it), and
the margin covers what the seeds did not show: the tail of the peak distribution and the
sampling of the rms at the traces' interval. ``quantile`` (``false_alarm_rate = P``) gives the
(1 − P) empirical quantile of the per-run peaks (the ⌈N (1 − P)⌉-th smallest of N: a threshold
each run exceeds with probability about P), for campaigns of thousands of seeds.

Peaks are read from the recorded traces, one sample every ``PEAK_SAMPLE_S`` = 0.1 s (the rms is
over a 1 s window and moves little in 0.1 s). Measured on ``paper`` against every 10 ms step
(4 seeds x 15 pairs): the sampled peaks are 0.0-0.32 % below the step-by-step ones (median
0.08 %), well inside the margin; recording every step would cost 3.5x the run time.

Minimum detectable fault (Eq. (27)): D_min = J_th / σ_min(Λ_G), σ_min of the design class of the
watched vehicle (the leader's design for a vehicle with no predecessor, the followers' for the
others), from the design file's ``residue.sigma_min_planar``.
"""

from __future__ import annotations

import math
import multiprocessing
import os
import pickle
import queue
import signal
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from formation_dfd.campaigns.runner import default_workers
from formation_dfd.errors import FormationDFDError, ScenarioError

if TYPE_CHECKING:
    from formation_dfd.scenarios.schema import Scenario

__all__ = [
    "CALIBRATION_FIRST_SEED",
    "FALSE_ALARM_SEEDS",
    "RULES",
    "Calibration",
    "CalibrationError",
    "calibration_scenario",
    "calibration_seeds",
    "calibration_warnings",
    "peak_rms",
    "quantile_runs_needed",
    "rule_threshold",
    "run_calibration",
    "thresholds_document",
]

CALIBRATION_FIRST_SEED = 1_000_000
"""First seed of a calibration: seeds 1 000 000 + k, apart from the false-alarm checks'."""

FALSE_ALARM_SEEDS = range(0, 1000)
"""The seeds the false-alarm checks fly (benchmarks and tests): calibration stays off them."""

NO_ALARM_THRESHOLD_M = 1e9
"""m, every watcher's J_th during calibration: no alarm, so nothing latches or re-links."""

PEAK_SAMPLE_S = 0.1
"""s, the record interval of a calibration run: the rms peaks are read at this sampling."""

SPAWN_WORTH_S = 5.0
"""s of work left below which a calibration stays in this process. A spawned process needs
3-4 s (imports, loading the compiled loop) before its first result, this process runs at
2/3 of a core meanwhile (three processes on two cores), then two share the rest: spawning
pays when the work left exceeds about 4/3 of the start-up (measured on 2 cores, ``paper``:
20 seeds, 2.4 s of work, took 4.1-5.5 s with two spawned processes, 2.5-2.8 s without)."""

RULES = ("max-margin", "quantile", "run-gumbel")
Rule = Literal["max-margin", "quantile", "run-gumbel"]

Pair = tuple[int, int]  # (watcher, watched), 1-based


class CalibrationError(FormationDFDError, RuntimeError):
    """A fault-free calibration run did not complete (its state stopped being finite)."""

    exit_status = 3


# ---------------------------------------------------------------------- the calibration flight
def recovery_watches(scenario: Scenario) -> dict[int, tuple[int, ...]]:
    """Per follower (1-based): its mission predecessors' predecessors, the vehicles a recovery
    past one of its predecessors would make it follow (k − 2 in the string)."""
    graph = scenario.formation_graph()
    out = {}
    for v in range(1, scenario.n_vehicles + 1):
        seen: list[int] = []
        for p in graph.predecessors_of(v):
            for q in graph.predecessors_of(p):
                if q != v and q not in seen:
                    seen.append(q)
        if seen:
            out[v] = tuple(seen)
    return out


def calibration_scenario(scenario: Scenario) -> Scenario:
    """The fault-free flight that calibrates ``scenario``'s detectors (module docstring, 1).

    Faults and scheduled re-links dropped; detection on with the scenario's design, window,
    warm-up and sensing range; recovery off; every threshold :data:`NO_ALARM_THRESHOLD_M`;
    every follower watching what the scenario makes it watch plus :func:`recovery_watches`;
    traces recorded every :data:`PEAK_SAMPLE_S` (rounded to whole steps).
    """
    from formation_dfd.simulation.detector_tables import watch_sets

    base = scenario.override(faults=[], relinks=[])
    graph = base.formation_graph()
    watched = watch_sets(base, graph)
    extra = recovery_watches(base)
    watch = {}
    for v in range(1, base.n_vehicles + 1):
        row = list(watched[v - 1])
        row += [j for j in extra.get(v, ()) if j not in row]
        if row:
            watch[str(v)] = row
    every = max(1, round(PEAK_SAMPLE_S / base.dt))
    return base.override(
        record_interval=every * base.dt,
        detection={
            "enabled": True,
            "recovery": False,
            "thresholds": "analytic",
            "threshold_scale": 1.0,
            "threshold": {str(v): NO_ALARM_THRESHOLD_M for v in range(1, base.n_vehicles + 1)},
            "watch": watch,
        },
    )


def pair_roles(scenario: Scenario, calibration: Scenario) -> dict[Pair, str]:
    """Every pair the calibration watches: ``followed`` (the watcher follows it at t = 0),
    ``watched`` (the scenario watches it without following) or ``recovery`` (added:
    :func:`recovery_watches`)."""
    from formation_dfd.simulation.detector_tables import watch_sets

    graph = scenario.formation_graph()
    own = watch_sets(scenario, graph)
    roles = {}
    for v, row in enumerate(watch_sets(calibration, graph), start=1):
        for j in row:
            if j in own[v - 1]:
                roles[(v, j)] = "followed" if j in graph.predecessors_of(v) else "watched"
            else:
                roles[(v, j)] = "recovery"
    return roles


def peak_rms(scenario: Scenario, seed: int) -> dict[Pair, float]:
    """The largest fault-free windowed rms of each watched pair in one run (Sec. III.C), m.

    A pure function of its arguments (the same scenario and seed give the same numbers, in any
    process): the unit of work of a calibration.

    Parameters
    ----------
    scenario : Scenario
        The flight to measure, detection enabled: normally :func:`calibration_scenario`'s.
    seed : int
        Seed of the run's noise, 0..2⁶⁴ − 1.

    Returns
    -------
    dict
        ``(watcher, watched)`` (1-based) -> the maximum over the run of max(rms r_x, rms r_y)
        at the recorded samples where the slot's detector may alarm (at least its warm-up,
        ``max(detection.warmup, detection.window)``, after the slot started watching that
        vehicle); NaN for a pair watched, but never that long; a pair never watched at all
        (out of sensing range throughout) is not in the dict.

    Raises
    ------
    CalibrationError
        If the run's state stopped being finite.
    """
    from formation_dfd.simulation.engine import simulate

    if not scenario.detection.enabled:
        raise ScenarioError("peak_rms: the scenario's detection is off; see calibration_scenario")
    result = simulate(scenario, seed=seed)
    if result.status != "complete":
        raise CalibrationError(
            f"the fault-free run of seed {seed} stopped: the state of vehicle "
            f"{result.nan_vehicle} stopped being finite at t = {result.nan_time:g} s; a "
            "scenario that cannot fly without faults cannot be calibrated"
        )
    from formation_dfd.results.detection import watch_segments

    peaks: dict[Pair, float] = {}
    for v, _, j, usable, _, rms in watch_segments(result):
        key = (v + 1, j + 1)
        value = float(np.max(rms[usable])) if usable.any() else math.nan
        old = peaks.get(key, math.nan)
        peaks[key] = value if math.isnan(old) else max(old, value)
    return peaks


def calibration_seeds(count: int, first_seed: int = CALIBRATION_FIRST_SEED) -> list[int]:
    """The seeds of a calibration: ``first_seed + k`` for k = 0..count − 1."""
    if count < 1:
        raise ScenarioError(f"--seeds: {count} runs; give at least 1")
    if first_seed < 0 or first_seed + count - 1 >= 2**64:
        raise ScenarioError(
            f"--first-seed: seeds {first_seed}..{first_seed + count - 1} leave 0..2**64-1"
        )
    return [first_seed + k for k in range(count)]


def overlaps_false_alarm_seeds(seeds: Sequence[int]) -> bool:
    """Whether any seed is one the false-alarm checks fly (:data:`FALSE_ALARM_SEEDS`)."""
    return any(s in FALSE_ALARM_SEEDS for s in seeds)


# ---------------------------------------------------------------------- the rule
def quantile_runs_needed(false_alarm_rate: float) -> int:
    """Runs for about three per-run peaks above the (1 − P) quantile: ⌈3 / P⌉."""
    return math.ceil(3.0 / false_alarm_rate - 1e-9)


def rule_threshold(
    peaks: Sequence[float] | np.ndarray,
    rule: Rule = "max-margin",
    margin: float = 0.2,
    false_alarm_rate: float | None = None,
) -> float:
    """J_th (m) of one pair from its per-run fault-free peaks (m), NaN entries ignored.

    ``max-margin``: (1 + margin) × max(peaks). ``quantile``: the (1 − P) empirical quantile,
    the ⌈N (1 − P)⌉-th smallest of the N peaks (``numpy.quantile(..., method="inverted_cdf")``):
    never above the largest peak, equal to it when N < 1/P.
    """
    x = np.asarray(peaks, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return math.nan
    if rule == "max-margin":
        return float(np.max(x) * (1.0 + margin))
    if rule == "quantile":
        if false_alarm_rate is None or not 0.0 < false_alarm_rate < 1.0:
            raise ValueError(f"false_alarm_rate must lie in (0, 1) (got {false_alarm_rate!r})")
        return float(np.quantile(x, 1.0 - false_alarm_rate, method="inverted_cdf"))
    raise ValueError(f"rule must be one of {', '.join(RULES)} (got {rule!r})")


# ---------------------------------------------------------------------- running the seeds
@dataclass(frozen=True, eq=False)
class Calibration:
    """The per-seed peaks of a calibration, in seed order."""

    scenario: Scenario  # the calibrated scenario (faults and all, as given)
    flight: Scenario  # what was flown: calibration_scenario(scenario)
    seeds: tuple[int, ...]
    pairs: tuple[Pair, ...]  # sorted by watcher, then role, then watched
    roles: dict[Pair, str]
    peaks: np.ndarray  # (n_seeds, n_pairs) m, NaN where a pair was not watched long enough
    spawned: int  # processes started for it (0: it ran in this process alone)
    wall_time_s: float
    runs_here: int  # seeds this process ran (the others: the spawned processes)


ProgressFn = Callable[[int, int, float], None]  # (runs done, runs, seconds since the start)


def _worker(
    flight_bytes: bytes, seeds: Sequence[int], counter: Any, results: Any, parent: int
) -> None:
    """A calibration process: take the next seed index, run it, send the peaks; until done.

    Started with SIGINT and SIGTERM blocked (the parent's mask at its start), so that a Ctrl-C
    at the terminal, which reaches every process of the group, never prints a traceback from
    here: SIGINT is ignored (the parent stops this process), SIGTERM acts again. If the parent
    is gone (killed), nobody reads the results: stop, without waiting to flush them.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})
    flight = pickle.loads(flight_bytes)
    while True:
        if os.getppid() != parent:
            results.cancel_join_thread()
            return
        with counter.get_lock():
            i = counter.value
            counter.value = i + 1
        if i >= len(seeds):
            return
        try:
            results.put((i, peak_rms(flight, seeds[i]), None))
        except BaseException as exc:  # sent to the parent, which raises it
            try:
                pickle.dumps(exc)
            except Exception:
                exc = RuntimeError(f"{type(exc).__name__}: {exc}")
            results.put((i, None, exc))
            return


DASK_BATCH = 8
"""Seeds per Dask task: a run takes ~0.1 s, the scheduler's overhead per task some ms."""


def _peaks_of_seeds(flight: Scenario, seeds: Sequence[int]) -> list[dict[Pair, float]]:
    """:func:`peak_rms` of ``flight`` for each seed (one Dask task)."""
    return [peak_rms(flight, s) for s in seeds]


def run_calibration(
    scenario: Scenario,
    seeds: Sequence[int],
    workers: int | None = None,
    progress: ProgressFn | None = None,
    parent_runs: bool = True,
    spawn_worth_s: float | None = None,
    scheduler: str | None = None,
) -> Calibration:
    """:func:`peak_rms` of ``calibration_scenario(scenario)`` for every seed.

    Parameters
    ----------
    scenario : Scenario
        The scenario whose detectors to calibrate (its faults are dropped).
    seeds : sequence of int
        One fault-free run per seed (:func:`calibration_seeds`).
    workers : int, optional
        Processes that run seeds (default :func:`default_workers`): 1, this one alone; else
        ``workers`` started with ``spawn``, each taking the next seed when it is free, and
        this one while they start (``parent_runs``). Every process loads the compiled loop
        from Numba's cache once; a cold cache is first filled here, by the first seed, so that
        no two processes compile it.
    progress : callable, optional
        ``progress(done, total, elapsed_s)`` after each run.
    parent_runs : bool
        Whether this process runs seeds while the spawned ones start (default). False: they
        run them all and this one only collects.
    spawn_worth_s : float, optional
        s; with ``parent_runs``, processes are spawned only if the seeds left after two runs
        here would take longer than this here (default :data:`SPAWN_WORTH_S`; 0: always).
    scheduler : str, optional
        Run the seeds on the campaigns' engine (issue 8): ``"local"`` a local Dask cluster of
        ``workers`` processes, else the address of a Dask scheduler; batches of
        :data:`DASK_BATCH` seeds per task. The peaks are the same as in this process.

    Returns
    -------
    Calibration
        The peaks in seed order, the same whatever the number of workers.
    """
    from formation_dfd.compiled import cache_is_warm, compile_notice
    from formation_dfd.simulation import kernel

    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ScenarioError("--seeds: give at least one seed")
    workers = default_workers() if workers is None else int(workers)
    if workers < 1:
        raise ScenarioError(f"--workers: {workers}; give at least 1")
    workers = min(workers, len(seeds))
    spawn_worth_s = SPAWN_WORTH_S if spawn_worth_s is None else spawn_worth_s
    flight = calibration_scenario(scenario)
    roles = pair_roles(scenario, flight)
    found: list[dict[Pair, float] | None] = [None] * len(seeds)
    start = time.perf_counter()
    done = 0

    def finished(i: int, peaks: dict[Pair, float]) -> None:
        nonlocal done
        found[i] = peaks
        done += 1
        if progress is not None:
            progress(done, len(seeds), time.perf_counter() - start)

    first = 0
    if not cache_is_warm(kernel.simulate_kernel):
        with compile_notice(kernel.simulate_kernel):
            finished(0, peak_rms(flight, seeds[0]))
        first = 1
    last = 0.0
    here, spawned = first, 0
    if scheduler is not None and first < len(seeds):
        from formation_dfd.campaigns.runner import map_on_dask

        todo = list(range(first, len(seeds)))
        chunks = [todo[i : i + DASK_BATCH] for i in range(0, len(todo), DASK_BATCH)]

        def chunk_done(c: int, peaks: list[dict[Pair, float]]) -> None:
            for i, p in zip(chunks[c], peaks, strict=True):
                finished(i, p)

        map_on_dask(
            _peaks_of_seeds,
            [(flight, [seeds[i] for i in chunk]) for chunk in chunks],
            workers=workers,
            scheduler=None if scheduler == "local" else scheduler,
            done=chunk_done,
        )
        first = len(seeds)
    if workers > 1 and parent_runs and first < len(seeds):
        # Time a run here (the first run of a process also loads the loop: time the second)
        # and spawn only if what is left would take longer than a spawned process's start.
        while first < min(2, len(seeds)):
            tick = time.perf_counter()
            finished(first, peak_rms(flight, seeds[first]))
            first += 1
            last = time.perf_counter() - tick
        if (len(seeds) - first) * last < spawn_worth_s:
            workers = 1
    if scheduler is None:
        here = first
    if first < len(seeds) and (workers == 1 and parent_runs):
        for i in range(first, len(seeds)):
            finished(i, peak_rms(flight, seeds[i]))
        here = len(seeds)
    elif first < len(seeds):
        here += _run_shared(flight, seeds, first, workers, parent_runs, finished)
        spawned = workers
    elapsed = time.perf_counter() - start
    pairs = sorted(
        roles, key=lambda p: (p[0], ("followed", "watched", "recovery").index(roles[p]), p[1])
    )
    table = np.full((len(seeds), len(pairs)), np.nan)
    for i, peaks in enumerate(found):
        assert peaks is not None
        for q, pair in enumerate(pairs):
            table[i, q] = peaks.get(pair, math.nan)
    return Calibration(
        scenario=scenario,
        flight=flight,
        seeds=tuple(seeds),
        pairs=tuple(pairs),
        roles=roles,
        peaks=table,
        spawned=spawned,
        wall_time_s=elapsed,
        runs_here=here,
    )


# Each run packs its scenario again (engine.prepare): a few small LAPACK calls (the Kalman
# gains, the detectors' matrix exponentials) after which OpenBLAS's pool threads spin for about
# 0.1 s, as long as the run itself. In a process of its own that spin takes an idle core; with
# one process per core it takes the other processes' time (measured: two processes ran no
# faster than one). The spawned processes therefore run with one BLAS thread.
SINGLE_THREADED_BLAS = {
    "OPENBLAS_NUM_THREADS": "1",
    "OMP_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
}


@contextmanager
def _child_environment(changes: dict[str, str]) -> Iterator[None]:
    """``os.environ`` with ``changes`` while processes are spawned (they copy it), restored
    after."""
    saved = {k: os.environ.get(k) for k in changes}
    os.environ.update(changes)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _run_shared(
    flight: Scenario,
    seeds: list[int],
    first: int,
    spawned: int,
    parent_runs: bool,
    finished: Callable[[int, dict[Pair, float]], None],
) -> int:
    """Seeds ``first..`` on ``spawned`` new processes, a shared counter handing out the next
    seed. With ``parent_runs`` this process runs seeds too until the first result of a spawned
    one arrives (they take 2-4 s to import and load the loop), so that a short calibration is
    no slower than on this process alone; then it only collects. Returns how many seeds this
    process ran."""
    ctx = multiprocessing.get_context("spawn")
    counter = ctx.Value("q", first)
    results = ctx.Queue()
    blob = pickle.dumps(flight)
    children = []
    handled_signals = {signal.SIGINT, signal.SIGTERM}
    try:
        # Started with the signals blocked: the children inherit the mask (see _worker); a
        # signal to this process meanwhile waits and is raised when the mask is restored.
        old = signal.pthread_sigmask(signal.SIG_BLOCK, handled_signals)
        try:
            with _child_environment(SINGLE_THREADED_BLAS):
                for _ in range(spawned):
                    p = ctx.Process(
                        target=_worker,
                        args=(blob, seeds, counter, results, os.getpid()),
                        daemon=True,
                    )
                    p.start()
                    children.append(p)
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)
        remaining = len(seeds) - first
        arrived = 0  # results from the spawned processes

        def drain(block: bool) -> None:
            nonlocal remaining, arrived
            while remaining:
                try:
                    i, peaks, exc = results.get(timeout=0.2) if block else results.get_nowait()
                except queue.Empty:
                    return
                if exc is not None:
                    raise exc
                finished(i, peaks)
                remaining -= 1
                arrived += 1
                block = False

        here = 0
        while parent_runs and not arrived:
            with counter.get_lock():
                i = counter.value
                counter.value = i + 1
            if i >= len(seeds):
                break
            peaks = peak_rms(flight, seeds[i])
            finished(i, peaks)
            remaining -= 1
            here += 1
            drain(block=False)
        while remaining:
            drain(block=True)
            if remaining and not any(p.is_alive() for p in children) and results.empty():
                codes = ", ".join(str(p.exitcode) for p in children)
                raise CalibrationError(
                    f"a calibration process ended without its results (exit codes {codes})"
                )
        return here
    finally:
        for p in children:
            if p.is_alive():
                p.kill()  # they only compute: nothing of theirs is left half-written
        for p in children:
            p.join()
        results.close()
        results.cancel_join_thread()


# ---------------------------------------------------------------------- the document
def calibration_warnings(
    cal: Calibration, rule: Rule, false_alarm_rate: float | None = None
) -> list[str]:
    """What makes a calibration's thresholds weaker than they look, one sentence each."""
    out = []
    n = len(cal.seeds)
    if rule == "quantile" and false_alarm_rate is not None:
        needed = quantile_runs_needed(false_alarm_rate)
        if n < needed:
            out.append(
                f"{n} runs are too few for a false-alarm rate of {false_alarm_rate:g} per run: "
                f"the (1 - P) quantile is then about the largest peak; about 3/P = {needed} "
                "runs put three peaks above it"
            )
    if overlaps_false_alarm_seeds(cal.seeds):
        out.append(
            f"seeds {cal.seeds[0]}..{cal.seeds[-1]} include seeds of 0..999, which the "
            "false-alarm checks fly: those checks cannot fail on them"
        )
    missing = [f"{v}->{j}" for q, (v, j) in enumerate(cal.pairs) if np.isnan(cal.peaks[:, q]).all()]
    if missing:
        out.append(
            f"pairs never watched past their warm-up, left to the analytic value: "
            f"{', '.join(missing)}"
        )
    return out


def _glr_energies(flight: Scenario) -> dict[tuple[int, str], float]:
    """Per (watcher, watched class): E_M, the energy of the GLR's signature (m² per (m/s²)²)
    over the horizon, of the design row that watcher runs on that class."""
    from formation_dfd.onboard.thresholds import CLASS_FOLLOWER, CLASS_LEADER
    from formation_dfd.simulation.detector_tables import build_detectors

    tables = build_detectors(flight, flight.formation_graph())
    out = {}
    for v in range(1, flight.n_vehicles + 1):
        for c, cls in ((CLASS_LEADER, "leader"), (CLASS_FOLLOWER, "followers")):
            sig = tables.glr_signature[int(tables.design_of[v - 1, c])]
            out[(v, cls)] = float(np.sum(sig * sig))
    return out


def _design_figures(flight: Scenario) -> dict[str, Any]:
    """Per design class: label, analytic J_th (m), σ_min(Λ_G) (s²) of the scenario's design."""
    from formation_dfd.errors import DesignError
    from formation_dfd.simulation.detector_tables import scenario_design

    try:
        design = scenario_design(flight)
    except DesignError as exc:
        raise ScenarioError(f"detection.design: {exc}") from None
    out = {"path": str(design.path)}
    for cls, label in (("leader", "leader"), ("followers", flight.detection.followers_design)):
        doc = (design.document.get("designs") or {}).get(label) or {}
        sigma = (doc.get("residue") or {}).get("sigma_min_planar")
        analytic = design.analytic_thresholds.get(label, math.nan)
        out[cls] = {
            "label": label,
            "analytic_threshold_m": analytic if math.isfinite(analytic) else None,
            "sigma_min_planar_s2": None if sigma is None else float(sigma),
        }
    return out


def thresholds_document(
    cal: Calibration,
    rule: Rule = "max-margin",
    margin: float = 0.2,
    false_alarm_rate: float | None = None,
    source: str | None = None,
) -> dict[str, Any]:
    """The thresholds file (format ``"formation-dfd thresholds 1"``) of a calibration.

    ``pairs`` lists every pair with a calibrated J_th (``load_threshold_file`` reads watcher,
    watched, threshold_m) beside its peaks' max, mean and std (m, over the runs that watched
    it), its design class, the analytic and the paper's J_th and the minimum detectable fault
    of each by Eq. (27) (m/s²). Pairs without a single usable peak are listed under
    ``uncalibrated`` (a scenario naming the file takes the analytic value for them).
    """
    from formation_dfd.designs.thresholds_file import THRESHOLDS_FORMAT, peak_settings
    from formation_dfd.onboard.thresholds import PAPER_THRESHOLDS
    from formation_dfd.versions import __version__

    figures = _design_figures(cal.flight)
    graph = cal.scenario.formation_graph()
    glr_energy = _glr_energies(cal.flight) if cal.flight.detection.evaluation == "glr" else None
    run_fit = None
    if rule == "run-gumbel":
        from formation_dfd.campaigns.run_level import fit_run_level

        if false_alarm_rate is None:
            raise ValueError("the run-gumbel rule needs a false-alarm rate per run")
        try:
            run_fit = fit_run_level(cal.peaks, false_alarm_rate)
        except ValueError as exc:
            raise CalibrationError(f"run-gumbel: {exc}") from None
    pairs, uncalibrated = [], []
    for q, (v, j) in enumerate(cal.pairs):
        x = cal.peaks[:, q]
        x = x[np.isfinite(x)]
        if x.size == 0 or (run_fit is not None and not np.isfinite(run_fit.scales_m[q])):
            uncalibrated.append({"watcher": v, "watched": j, "role": cal.roles[(v, j)]})
            continue
        cls = "leader" if not graph.predecessors_of(j) else "followers"
        sigma = figures[cls]["sigma_min_planar_s2"]
        analytic = figures[cls]["analytic_threshold_m"]
        paper = PAPER_THRESHOLDS.get(v) if cls == "followers" else None
        if run_fit is not None:
            j_th = float(run_fit.factor * run_fit.scales_m[q])
        else:
            j_th = rule_threshold(x, rule, margin, false_alarm_rate)

        def d_min(value: float | None, sigma: float | None = sigma) -> float | None:
            return None if value is None or not sigma else value / sigma

        # The GLR's G of a step a at the horizon's end is |a| √E_M (onboard/evaluation.py):
        # the step that reaches J_th within the horizon; the analytic and the paper's J_th are
        # levels of the rms, kept beside it with Eq. (27)'s D_min.
        own_d_min = d_min(j_th) if glr_energy is None else j_th / math.sqrt(glr_energy[(v, cls)])

        pairs.append(
            {
                "watcher": v,
                "watched": j,
                "role": cal.roles[(v, j)],
                "class": cls,
                "threshold_m": j_th,
                "runs": int(x.size),
                "peak_max_m": float(np.max(x)),
                "peak_mean_m": float(np.mean(x)),
                "peak_std_m": float(np.std(x, ddof=1)) if x.size > 1 else 0.0,
                "min_detectable_fault_m_s2": own_d_min,
                "analytic_threshold_m": analytic,
                "analytic_min_detectable_fault_m_s2": d_min(analytic),
                "paper_threshold_m": paper,
                "paper_min_detectable_fault_m_s2": d_min(paper),
            }
        )
    det = cal.flight.detection
    doc: dict[str, Any] = {
        "format": THRESHOLDS_FORMAT,
        "scenario": cal.scenario.name,
        "scenario_source": source if source is not None else cal.scenario.name,
        "n_vehicles": cal.scenario.n_vehicles,
        "duration_s": cal.scenario.duration,
        "seeds": {
            "first": cal.seeds[0],
            "count": len(cal.seeds),
            "which": "first + k, k = 0..count - 1",
            "apart_from_false_alarm_seeds_0_999": not overlaps_false_alarm_seeds(cal.seeds),
        },
        "rule": rule,
        "rule_description": _rule_description(rule, margin, false_alarm_rate),
        "margin": margin if rule == "max-margin" else None,
        "false_alarm_rate": false_alarm_rate if rule != "max-margin" else None,
        "false_alarm_rate_is": {
            "max-margin": None,
            "quantile": "per pair (a run of n pairs: up to about n P)",
            "run-gumbel": "per run (any of its pairs)",
        }[rule],
        "peak": {
            **peak_settings(det),
            "warmup_s": max(det.warmup, det.window),
            "sampled_every_s": cal.flight.record_interval,
        },
        "design": {
            "source": det.design,
            "file": figures["path"],
            "leader": figures["leader"],
            "followers": figures["followers"],
            "min_detectable_fault": "Eq. (27): D_min = J_th / sigma_min(Lambda_G), m/s^2"
            if det.evaluation == "rms"
            else "GLR: D_min = J_th / sqrt(E_M), the step in acceleration (m/s^2) whose G "
            "reaches J_th by the end of the horizon; analytic and paper: Eq. (27)",
        },
        "pairs": pairs,
        "uncalibrated": uncalibrated,
        "warnings": calibration_warnings(cal, rule, false_alarm_rate)
        + (run_fit.warnings() if run_fit is not None else []),
        "software": {"formation_dfd": __version__},
    }
    if run_fit is not None:
        n_fit = len(cal.seeds) - run_fit.validation_runs
        doc["run_level"] = {
            "what": "J_p = factor x s_p; s_p = the pair's median peak over the fit runs; a run "
            "false-alarms iff max_p peak_p / s_p > factor",
            "factor": run_fit.factor,
            "law": "Gumbel (maximum likelihood, scipy.stats.gumbel_r) of max_p peak_p / s_p",
            "gumbel_loc": run_fit.gumbel_loc,
            "gumbel_scale": run_fit.gumbel_scale,
            "gev_shape_xi": run_fit.gev_shape,
            "fit_seeds": {"first": cal.seeds[0], "count": n_fit},
            "fit_runs_above": run_fit.fit_exceed,
            "fit_largest_relative_peak": run_fit.fit_largest,
        }
        doc["validation"] = {
            "seeds": {"first": cal.seeds[0] + n_fit, "count": run_fit.validation_runs},
            "runs_with_a_false_alarm": run_fit.validation_exceed,
            "rate_per_run": run_fit.validation_rate,
            "rate_95_interval": list(run_fit.validation_interval),
            "interval": "exact (Clopper-Pearson), 95 %",
        }
    return doc


def _rule_description(rule: str, margin: float, false_alarm_rate: float | None) -> str:
    if rule == "max-margin":
        return f"largest fault-free peak x (1 + {margin:g})"
    if rule == "quantile":
        return (
            f"(1 - {false_alarm_rate:g}) empirical quantile of the per-run peaks "
            "(numpy inverted_cdf)"
        )
    return (
        f"the pair's median peak x the Gumbel (1 - {false_alarm_rate:g}) quantile of each "
        f"run's largest relative peak: {false_alarm_rate:g} false alarms per run"
    )
