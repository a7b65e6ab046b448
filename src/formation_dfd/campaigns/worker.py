"""A campaign's unit of work: :func:`run_batch`, pure and picklable, one row per run.

Each run: the scenario of its params (:func:`~formation_dfd.campaigns.spec.flight_scenario`),
:func:`~formation_dfd.simulation.engine.simulate`, then its row (the columns of
:mod:`~formation_dfd.campaigns.store`): every alarm with its cause, and from the detectors'
traces, per watched pair, its fault-free peak rms, its J_th and its envelope; and under
``"faults"`` one row per fault of the run, scored on its own by
:func:`~formation_dfd.results.detection.detection_summary`: detected or missed, by whom, and
the delay after that fault's own onset t_f.

**Which part of the run is "before" and "after" the fault**, when a run has several faults
(e.g. the paper's hardovers on 2 and 6): for every pair W->J,

* the peak (and peak_ratio) is over the samples before the run's *first* fault onset (the
  whole run when fault-free): the part of the flight that is fault-free for everyone, so that
  a peak never measures a neighbour chasing an upstream fault;
* ``first_cross_s`` is over the samples from the onset of *J's own* fault when J is faulty
  (its detection, whatever the other faults do), else from the run's first fault onset (a
  healthy vehicle's crossings after a fault are the secondary alarms it would raise).

The samples of a faulty J between the run's first onset and its own belong to neither. With
one fault both reduce to "before / after t_f".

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

__all__ = ["envelope_of", "json_ready", "run_batch", "run_one"]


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
        faults=params["faults"],
    )


def _finite(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def fault_windows(onset: np.ndarray) -> tuple[float, np.ndarray]:
    """The run's first fault onset (s, +inf fault-free) and, per watched vehicle (0-based), the
    time from which its crossings count (module docstring): its own onset if it is faulty,
    else the first onset. ``onset``: per vehicle, s, +inf when healthy
    (``SimulationResult.fault_onset``)."""
    first = float(np.min(onset)) if onset.size else math.inf
    return first, np.where(np.isfinite(onset), onset, first)


def envelope_of(result) -> dict[str, dict[str, Any]]:
    """Per watched pair ``"W->J"``: ``peak`` (m), ``threshold`` (m), ``peak_ratio`` and
    ``first_cross_s`` from the run's detector traces.

    The peak is over the recorded samples where the slot may alarm (at least
    ``max(warmup, window)`` after it started watching J, as in
    :func:`~formation_dfd.campaigns.calibration.peak_rms`) and before the run's first fault
    (the whole run when fault-free); ``first_cross_s[s]`` is the first such sample at or after
    J's own fault (J faulty) or the first fault (J healthy) with rms >= s x J_th (None if
    never, or fault-free). The faults are the scenario's (``result.fault_onset()``).
    """
    from formation_dfd.campaigns.store import ENVELOPE_SCALES
    from formation_dfd.results.detection import watch_segments

    thr, t = result.traces.threshold, result.time
    t_first, after_from = fault_windows(result.fault_onset())
    out: dict[str, dict[str, Any]] = {}
    for v, m, j, sel, live, rms in watch_segments(result):
        key = f"{v + 1}->{j + 1}"
        entry = out.setdefault(key, {"peak": math.nan, "threshold": math.nan, "first_cross_s": {}})
        th = thr[live, v, m]
        th = th[np.isfinite(th)]
        if th.size and not math.isfinite(entry["threshold"]):
            entry["threshold"] = float(th[0])
        before = sel & (t < t_first)
        if before.any():
            peak = float(np.max(rms[before]))
            entry["peak"] = peak if math.isnan(entry["peak"]) else max(entry["peak"], peak)
        after = sel & (t >= after_from[j])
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


def _alarms_into(env: dict[str, dict[str, Any]], alarms: list[dict], onset: np.ndarray):
    """Put the alarms' own crossings into the envelope: an alarm fires at a step of dt, the
    traces sample every record_interval, and after an alarm with recovery the slot may stop
    watching the pair before the next sample. An alarm's rms then bounds the peak before the
    first fault, and its time the first crossing of every scale up to rms / J_th after the
    pair's own "after" time (:func:`fault_windows`)."""
    from formation_dfd.campaigns.store import ENVELOPE_SCALES

    first, after_from = fault_windows(onset)
    for a in alarms:
        entry = env.get(f"{a['watcher']}->{a['watched']}")
        if entry is None or not (a["rms"] and a["threshold"]):
            continue
        th = entry["threshold"] if math.isfinite(entry["threshold"]) else a["threshold"]
        if a["time_s"] < first:
            entry["peak"] = a["rms"] if math.isnan(entry["peak"]) else max(entry["peak"], a["rms"])
            entry["peak_ratio"] = entry["peak"] / th
            continue
        if a["time_s"] < after_from[a["watched"] - 1]:
            continue  # a faulty J's samples between the first fault and its own: neither part
        for scale in ENVELOPE_SCALES:
            old = entry["first_cross_s"].get(str(scale))
            if a["rms"] >= scale * th - 1e-12 and (old is None or a["time_s"] < old):
                entry["first_cross_s"][str(scale)] = a["time_s"]


def _row_base(params: dict[str, Any], key: str) -> dict[str, Any]:
    from formation_dfd.versions import __version__

    return {
        "run_key": key,
        "params": params,
        "software": __version__,
        "n_faults": len(params["faults"]),
        "faults": [_fault_row(i, f) for i, f in enumerate(params["faults"])],
    }


def _fault_row(index: int, fault: dict[str, Any]) -> dict[str, Any]:
    """A fault's row (table run_faults) before it is scored: detected etc. None."""
    return {
        "fault_index": index,
        "vehicle": int(fault["vehicle"]),
        "motor": int(fault["motor"]),
        "kind": fault["kind"],
        # The size of the kinds that have one: the effectiveness kept by a loss of it.
        "size": float(fault["effectiveness"]) if fault["kind"] == "loss_of_effectiveness" else None,
        "time": float(fault["time"]),
        "detected": None,
        "detected_by": None,
        "delay_s": None,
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
    with np.errstate(all="ignore"):  # a run that goes non-finite is reported by its status
        result = simulate(scenario, seed=params["seed"])
        det = detection_summary(result)
        alarms = [{**a.as_dict(), "cause": kind} for a, kind in classify_alarms(result)]
        env = envelope_of(result)
        _alarms_into(env, alarms, result.fault_onset())
    row: dict[str, Any] = {"status": result.status, "error": None}
    if result.status != "complete":
        row["error"] = (
            f"nan_value: the state of vehicle {result.nan_vehicle} stopped being finite at "
            f"t = {result.nan_time:g} s"
        )
    faults = []
    for i, fault in enumerate(params["faults"]):
        # detection_summary scores each faulty vehicle on its own: its first alarm of cause
        # "detection" and the delay after its own onset. A set has one fault per vehicle.
        found = det["detections"].get(str(fault["vehicle"]))
        faults.append(
            {
                **_fault_row(i, fault),
                "detected": int(found is not None),
                "detected_by": None if found is None else int(found["detected_by"]),
                "delay_s": None if found is None else _finite(found["delay_s"]),
            }
        )
    row.update(
        {
            "faults": faults,
            "n_detected": sum(f["detected"] for f in faults),
            "n_alarms": len(alarms),
            "n_false_alarms": sum(a["cause"] != "detection" for a in alarms),
            "n_fault_free_alarms": sum(a["cause"] == "fault_free" for a in alarms),
            "alarms": json_ready(alarms),
            "peaks": {k: _finite(e["peak"]) for k, e in env.items()},
            "thresholds": {k: _finite(e["threshold"]) for k, e in env.items()},
            "envelope": {
                k: {"peak_ratio": _finite(e["peak_ratio"]), "first_cross_s": e["first_cross_s"]}
                for k, e in env.items()
            },
        }
    )
    return row


def json_ready(value: Any) -> Any:
    """JSON-ready: NaN and inf as None, NumPy scalars as Python's."""
    if isinstance(value, dict):
        return {k: json_ready(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_ready(v) for v in value]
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
