"""A campaign's unit of work: :func:`run_batch`, pure and picklable, one row per run.

Each run: the scenario of its params (:func:`~formation_dfd.campaigns.spec.flight_scenario`),
:func:`~formation_dfd.simulation.engine.simulate`, then its row of mc-schema: the detections
and delays of :func:`~formation_dfd.results.detection.detection_summary`, every alarm with its
cause, and from the detectors' traces, per watched pair, its fault-free peak rms (the largest
of either axis, after the detector's warm-up, before the fault), its J_th and its envelope
(peak / J_th, and the first time after the fault the rms reaches each of
:data:`~formation_dfd.campaigns.store.ENVELOPE_SCALES` x J_th).

Nothing raises out of :func:`run_batch`: a run that raised is a ``"failed"`` row with its error
(``Type: message``), one whose state stopped being finite a ``"nan_value"`` row. A worker
process loads the base scenario once (cached) and the compiled loop from Numba's cache on its
first run.
"""

from __future__ import annotations

import datetime
import functools
import math
import time
from typing import Any

import numpy as np

__all__ = ["envelope_of", "run_batch", "run_one"]


@functools.lru_cache(maxsize=16)
def _base(name: str):
    from formation_dfd.scenarios.schema import load_scenario

    return load_scenario(name)


def _scenario(params: dict[str, Any]):
    from formation_dfd.campaigns.spec import flight_scenario

    return flight_scenario(
        _base(params["scenario"]),
        n_vehicles=params["n_vehicles"],
        trajectory=params["trajectory"],
        noise_scale=params["noise_scale"],
        model_error=params["model_error"],
        threshold_scale=params["threshold_scale"],
        recovery=params["recovery"],
        fault=params["fault"],
    )


def _finite(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def envelope_of(result, fault_time: float | None) -> dict[str, dict[str, Any]]:
    """Per watched pair ``"W->J"``: ``peak`` (m), ``threshold`` (m), ``peak_ratio`` and
    ``first_cross_s`` (mc-schema) from the run's detector traces.

    The peak is over the recorded samples where the slot may alarm (at least
    ``max(warmup, window)`` after it started watching J, as in
    :func:`~formation_dfd.detection.calibration.peak_rms`) and before ``fault_time`` (the whole
    run when None); ``first_cross_s[s]`` is the first such sample at t >= ``fault_time`` with
    rms >= s x J_th (None if never, or fault-free).
    """
    from formation_dfd.campaigns.store import ENVELOPE_SCALES
    from formation_dfd.results.detection import watch_segments

    thr, t = result.traces.threshold, result.time
    tf = math.inf if fault_time is None else float(fault_time)
    out: dict[str, dict[str, Any]] = {}
    for v, m, j, sel, live, rms in watch_segments(result):
        key = f"{v + 1}->{j + 1}"
        entry = out.setdefault(key, {"peak": math.nan, "threshold": math.nan, "first_cross_s": {}})
        th = thr[live, v, m]
        th = th[np.isfinite(th)]
        if th.size and not math.isfinite(entry["threshold"]):
            entry["threshold"] = float(th[0])
        before = sel & (t < tf)
        if before.any():
            peak = float(np.max(rms[before]))
            entry["peak"] = peak if math.isnan(entry["peak"]) else max(entry["peak"], peak)
        after = sel & (t >= tf)
        if after.any() and math.isfinite(entry["threshold"]):
            ta, ra = t[after], rms[after]
            for s in ENVELOPE_SCALES:
                hit = np.flatnonzero(ra >= s * entry["threshold"])
                # Sample times are k x record_interval: rounded to the µs, so that
                # 153.2 is not stored as 153.20000000000002.
                first = round(float(ta[hit[0]]), 6) if hit.size else None
                old = entry["first_cross_s"].get(str(s))
                if first is not None and (old is None or first < old):
                    entry["first_cross_s"][str(s)] = first
                else:
                    entry["first_cross_s"].setdefault(str(s), old)
    for entry in out.values():
        for s in ENVELOPE_SCALES:
            entry["first_cross_s"].setdefault(str(s), None)
        peak, th = entry["peak"], entry["threshold"]
        entry["peak_ratio"] = peak / th if math.isfinite(peak) and th > 0 else math.nan
    return out


def _alarms_into(env: dict[str, dict[str, Any]], alarms: list[dict], fault_time: float | None):
    """Put the alarms' own crossings into the envelope: an alarm fires at a step of dt, the
    traces sample every record_interval, and after an alarm with recovery the slot may stop
    watching the pair before the next sample. An alarm's rms then bounds the peak before the
    fault, and its time the first crossing of every scale up to rms / J_th after it."""
    from formation_dfd.campaigns.store import ENVELOPE_SCALES

    tf = math.inf if fault_time is None else float(fault_time)
    for a in alarms:
        entry = env.get(f"{a['watcher']}->{a['watched']}")
        if entry is None or not (a["rms"] and a["threshold"]):
            continue
        th = entry["threshold"] if math.isfinite(entry["threshold"]) else a["threshold"]
        if a["time_s"] < tf:
            entry["peak"] = a["rms"] if math.isnan(entry["peak"]) else max(entry["peak"], a["rms"])
            entry["peak_ratio"] = entry["peak"] / th
            continue
        for scale in ENVELOPE_SCALES:
            old = entry["first_cross_s"].get(str(scale))
            if a["rms"] >= scale * th - 1e-12 and (old is None or a["time_s"] < old):
                entry["first_cross_s"][str(scale)] = a["time_s"]


def _row_base(params: dict[str, Any], key: str) -> dict[str, Any]:
    from formation_dfd import __version__

    fault = params["fault"]
    return {
        "run_key": key,
        "params": params,
        "software": __version__,
        "faulty": None if fault is None else fault["vehicle"],
        "fault_kind": None if fault is None else fault["kind"],
        "fault_size": (
            fault["effectiveness"]
            if fault is not None and fault["kind"] == "loss_of_effectiveness"
            else None
        ),
        "fault_time": None if fault is None else fault["time"],
    }


def run_one(params: dict[str, Any]) -> dict[str, Any]:
    """One run's row (mc-schema); never raises."""
    from formation_dfd.campaigns.spec import run_key

    start = time.perf_counter()
    key = run_key(params)
    row = _row_base(params, key)
    try:
        row.update(_simulate_row(params))
    except Exception as exc:  # a run's failure is its row, never the campaign's
        message = " ".join(f"{type(exc).__name__}: {exc}".split())
        row.update({"status": "failed", "error": message[:2000]})
    row["wall_s"] = time.perf_counter() - start
    row["finished_at"] = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
    return row


def _simulate_row(params: dict[str, Any]) -> dict[str, Any]:
    from formation_dfd.results.detection import classify_alarms, detection_summary
    from formation_dfd.simulation.engine import simulate

    scenario = _scenario(params)
    fault = params["fault"]
    with np.errstate(all="ignore"):  # a run that goes non-finite is reported by its status
        result = simulate(scenario, seed=params["seed"])
        det = detection_summary(result)
        alarms = [{**a.as_dict(), "cause": kind} for a, kind in classify_alarms(result)]
        env = envelope_of(result, None if fault is None else fault["time"])
        _alarms_into(env, alarms, None if fault is None else fault["time"])
    row: dict[str, Any] = {"status": result.status, "error": None}
    if result.status != "complete":
        row["error"] = (
            f"nan_value: the state of vehicle {result.nan_vehicle} stopped being finite at "
            f"t = {result.nan_time:g} s"
        )
    found = det["detections"].get(str(fault["vehicle"])) if fault is not None else None
    row.update(
        {
            "detected": None if fault is None else int(found is not None),
            "detected_by": None if found is None else int(found["detected_by"]),
            "delay_s": None if found is None else _finite(found["delay_s"]),
            "n_alarms": len(alarms),
            "n_false_alarms": sum(a["cause"] != "detection" for a in alarms),
            "n_fault_free_alarms": sum(a["cause"] == "fault_free" for a in alarms),
            "alarms": _clean(alarms),
            "peaks": {k: _finite(e["peak"]) for k, e in env.items()},
            "thresholds": {k: _finite(e["threshold"]) for k, e in env.items()},
            "envelope": {
                k: {"peak_ratio": _finite(e["peak_ratio"]), "first_cross_s": e["first_cross_s"]}
                for k, e in env.items()
            },
        }
    )
    return row


def _clean(value: Any) -> Any:
    """JSON-ready: NaN and inf as None, NumPy scalars as Python's."""
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float):
        return _finite(value)
    return value


def run_batch(params_list: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The rows of a batch of runs, in order (mc-schema); never raises.

    The unit of work of a campaign's Dask task: several runs to a task so that the
    scheduler's overhead per task (some ms) vanishes against the runs (~0.3 s each).
    """
    return [run_one(p) for p in params_list]
