"""What a campaign measured: false-alarm rates, detection probabilities and delays, ROC curves.

Everything is computed from ``DIR/campaign.sqlite`` as stored (the contract of
``formation_dfd.campaigns.store``), never by re-running a simulation:

* **false alarms**: per watcher (the runs in which that watcher raised a ``fault_free`` alarm,
  over the runs in which it watched) and per run (runs with any ``fault_free`` alarm), on the
  fault-free runs and, apart, on the fault-free part of the faulty runs (an alarm's cause is
  ``fault_free`` only while both the watcher and the watched vehicle are healthy and the latter
  answers no fault, :mod:`formation_dfd.results.detection`). ``secondary`` and
  ``faulty_watcher`` alarms are counted beside them, never in them;
* **detection** per fault kind, size, number of faults in the run and faulty vehicle: the
  probability, and the delay's median (with its distribution-free 95 % interval,
  :func:`median_interval`), 90 % quantile and worst case over the detected faults.
  Every fault of every run is one trial, scored on its own (table ``run_faults``): the paper's
  simultaneous hardovers on 2 and 6 give one row for 2 and one for 6 (each with the other
  vehicles that failed in the same runs, ``together``), and a row pooling both;
* **ROC** over the threshold scale s, from the runs flown without recovery (an alarm then
  changes nothing after it, so the stored envelope is exact for any s): a run false-alarms at s
  when some watcher's ``peak_ratio`` (its largest rms before the run's first fault, over J_th)
  is >= s, and a fault is detected within the horizon when a watcher of its vehicle crosses
  s·J_th before its own t_f + horizon; the smallest s whose false-alarm rate meets a target.

Every proportion carries an exact Clopper–Pearson 95 % interval (SciPy's ``binomtest``).
Runs are grouped by *condition*: their parameters less the seed and the faults, so that two
noise scales or threshold scales of one campaign are never pooled. Runs that failed or went
non-finite are counted and listed, never dropped silently. A store of format 1 (one fault per
run, in columns of ``runs``) is read too, each run with its one fault.
"""

from __future__ import annotations

import json
import math
import sqlite3
from collections import defaultdict
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from formation_dfd.errors import FormationDFDError

__all__ = [
    "ANALYSIS_FORMAT",
    "CAMPAIGN_FORMAT",
    "DB_NAME",
    "CampaignError",
    "Run",
    "RunFault",
    "analyse_runs",
    "clopper_pearson",
    "delay_quantiles",
    "load_campaign",
    "median_interval",
    "proportion",
]

CAMPAIGN_FORMAT = "formation-dfd campaign 2"
LEGACY_FORMAT = "formation-dfd campaign 1"  # one fault per run, in columns of runs
ANALYSIS_FORMAT = "formation-dfd campaign analysis 1"
DB_NAME = "campaign.sqlite"
CONFIDENCE = 0.95
DEFAULT_TARGET_RATE = 0.01
DEFAULT_HORIZON_S = 5.0
# Parameters that tell runs of one condition apart: every one but these.
PER_RUN_PARAMS = ("seed", "faults", "fault")  # "fault": format 1
CAUSES = ("fault_free", "secondary", "faulty_watcher")


class CampaignError(FormationDFDError, ValueError):
    """DIR is not a campaign folder, or its database is not one this version reads."""


# ---------------------------------------------------------------------- proportions
def clopper_pearson(k: int, n: int, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """Exact (Clopper–Pearson) interval of a binomial proportion k/n, from SciPy.

    Parameters
    ----------
    k, n : int
        Successes and trials, 0 <= k <= n, n >= 1.
    confidence : float
        Two-sided confidence level (0.95: 2.5 % in each tail).

    Returns
    -------
    (low, high) : floats in [0, 1]
    """
    from scipy.stats import binomtest

    ci = binomtest(int(k), int(n)).proportion_ci(confidence_level=confidence, method="exact")
    return float(ci.low), float(ci.high)


def proportion(k: int, n: int) -> dict[str, Any]:
    """``{"k", "n", "rate", "low", "high"}``; rate and bounds None when n is 0."""
    if n == 0:
        return {"k": 0, "n": 0, "rate": None, "low": None, "high": None}
    low, high = clopper_pearson(k, n)
    return {"k": int(k), "n": int(n), "rate": k / n, "low": low, "high": high}


def median_interval(
    values: Sequence[float], confidence: float = CONFIDENCE
) -> tuple[float, float] | None:
    """The distribution-free interval of the median of the law ``values`` were drawn from.

    [x_(l), x_(n+1−l)], order statistics of the n sorted values, l the largest rank with
    P(B ≤ l − 1) ≤ (1 − confidence)/2, B ~ Binomial(n, 1/2) the count of values below the
    median: it covers the median with probability at least ``confidence`` whatever the law
    (continuous), and no narrower symmetric pair of ranks does. None when n is too small for
    any (n < 6 at 95 %).

    Examples
    --------
    >>> median_interval([0.1 * k for k in range(1, 11)])  # ranks 2 and 9 of 10
    (0.2, 0.9)
    >>> median_interval([1.0, 2.0, 3.0]) is None
    True
    """
    from scipy.stats import binom

    x = sorted(values)
    n = len(x)
    tail = (1.0 - confidence) / 2.0
    # binom.ppf(tail) is the smallest k with P(B <= k) >= tail: the largest l with
    # P(B <= l - 1) <= tail is that k, or one more where P(B <= k) is exactly the tail.
    rank = int(binom.ppf(tail, n, 0.5))
    if binom.cdf(rank, n, 0.5) <= tail:
        rank += 1
    if rank < 1:
        return None
    return (float(x[rank - 1]), float(x[n - rank]))


def delay_quantiles(values: Sequence[float]) -> dict[str, Any]:
    """Count, median (with :func:`median_interval`), 90 % quantile (linear interpolation,
    NumPy's default) and worst of the finite ``values`` (None and NaN left out); None for
    each but the count when there are none.

    Examples
    --------
    >>> q = delay_quantiles([0.7, 0.6, None, 0.9, float("nan"), 0.8])
    >>> q["n"], q["median"], round(q["p90"], 2), q["worst"]
    (4, 0.75, 0.87, 0.9)
    """
    import numpy as np

    x = np.asarray([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    if x.size == 0:
        return {
            "n": 0,
            "median": None,
            "median_low": None,
            "median_high": None,
            "p90": None,
            "worst": None,
        }
    interval = median_interval(x.tolist())
    return {
        "n": int(x.size),
        "median": float(np.median(x)),
        "median_low": None if interval is None else interval[0],
        "median_high": None if interval is None else interval[1],
        "p90": float(np.quantile(x, 0.9)),
        "worst": float(np.max(x)),
    }


# ---------------------------------------------------------------------- reading the database
@dataclass(frozen=True)
class RunFault:
    """One row of the ``run_faults`` table: one fault of a run, scored on its own."""

    vehicle: int
    kind: str
    time: float  # t_f, s
    motor: int | None = None
    size: float | None = None  # effectiveness kept (loss_of_effectiveness), else None
    detected: int | None = None  # 1 / 0; None when the run failed
    detected_by: int | None = None
    delay_s: float | None = None  # after this fault's own t_f, s


@dataclass(frozen=True)
class Run:
    """One row of the ``runs`` table, its JSON columns decoded, and its faults (1-based ids)."""

    run_key: str
    params: dict[str, Any]
    status: str
    error: str | None = None
    wall_s: float | None = None
    faults: tuple[RunFault, ...] = ()
    alarms: list[dict[str, Any]] = field(default_factory=list)
    peaks: dict[str, float | None] = field(default_factory=dict)
    thresholds: dict[str, float | None] = field(default_factory=dict)
    envelope: dict[str, dict[str, Any]] | None = None

    @property
    def faulty(self) -> tuple[int, ...]:
        """The vehicles that fail in this run (increasing); () when fault-free."""
        return tuple(sorted(f.vehicle for f in self.faults))

    @property
    def condition(self) -> str:
        """The canonical JSON of the parameters less the seed and the faults."""
        rest = {k: v for k, v in self.params.items() if k not in PER_RUN_PARAMS}
        return json.dumps(rest, sort_keys=True, separators=(",", ":"))

    def pairs(self) -> list[tuple[int, int]]:
        """The (watcher, watched) pairs the run's detectors watched."""
        keys = set(self.thresholds) | set(self.peaks) | set(self.envelope or {})
        return sorted(_pair(k) for k in keys)

    def watchers(self) -> set[int]:
        return {w for w, _ in self.pairs()}


def _pair(key: str) -> tuple[int, int]:
    w, j = key.split("->")
    return int(w), int(j)


def _json(text: str | None, default: Any) -> Any:
    return default if text is None else json.loads(text)


def load_campaign(folder: str | Path) -> tuple[dict[str, str], list[Run]]:
    """The ``campaign`` table and every run of ``folder/campaign.sqlite``, read-only.

    Raises
    ------
    CampaignError
        One line: ``folder`` is not a folder, holds no database, or the database is not a
        campaign of this format.
    """
    folder = Path(folder)
    if not folder.is_dir():
        what = "a file, not a folder" if folder.exists() else "no such folder"
        raise CampaignError(f"{folder}: {what}; give a campaign folder (campaign --out DIR)")
    db = folder / DB_NAME
    if not db.is_file():
        raise CampaignError(
            f"{folder} holds no {DB_NAME}: not a campaign folder (formation-dfd campaign SPEC "
            "--out DIR makes one)"
        )
    try:
        with open(db, "rb") as f:
            head = f.read(16)
    except OSError as exc:
        raise CampaignError(f"cannot read {db}: {exc.strerror or exc}") from None
    if head != b"SQLite format 3\x00":
        raise CampaignError(f"{db} is not an SQLite database; it is not a campaign")
    try:
        con = sqlite3.connect(f"{db.resolve().as_uri()}?mode=ro", uri=True)
    except sqlite3.Error as exc:
        raise CampaignError(f"cannot open {db}: {exc}") from None
    try:
        try:
            meta = dict(con.execute("SELECT key, value FROM campaign").fetchall())
        except sqlite3.Error as exc:
            raise CampaignError(
                f"{db} has no campaign table ({exc}); it is not a campaign"
            ) from None
        fmt = meta.get("format")
        if fmt not in (CAMPAIGN_FORMAT, LEGACY_FORMAT):
            raise CampaignError(
                f"{db}: format {fmt!r}, this version reads {CAMPAIGN_FORMAT!r} (and "
                f"{LEGACY_FORMAT!r})"
            )
        columns = "run_key, params, status, error, wall_s, alarms, peaks, thresholds, envelope"
        legacy = ", faulty, fault_kind, fault_size, fault_time, detected, detected_by, delay_s"
        try:
            if fmt == LEGACY_FORMAT:
                rows = con.execute(
                    f"SELECT {columns}{legacy} FROM runs ORDER BY run_key"
                ).fetchall()
                faults = {
                    r[0]: [(0, r[9], None, r[10], r[11], r[12], r[13], r[14], r[15])]
                    for r in rows
                    if r[9] is not None
                }
            else:
                rows = con.execute(f"SELECT {columns} FROM runs ORDER BY run_key").fetchall()
                faults = defaultdict(list)
                for f in con.execute(
                    "SELECT run_key, fault_index, vehicle, motor, kind, size, time, detected, "
                    "detected_by, delay_s FROM run_faults ORDER BY run_key, fault_index"
                ):
                    faults[f[0]].append(f[1:])
        except sqlite3.Error as exc:
            raise CampaignError(f"{db}: cannot read its runs ({exc})") from None
    finally:
        con.close()
    runs = []
    for row in rows:
        try:
            runs.append(
                Run(
                    run_key=row[0],
                    params=json.loads(row[1]),
                    status=row[2],
                    error=row[3],
                    wall_s=row[4],
                    faults=tuple(
                        RunFault(
                            vehicle=vehicle,
                            motor=motor,
                            kind=kind,
                            size=size,
                            time=t,
                            detected=detected,
                            detected_by=by,
                            delay_s=delay,
                        )
                        for _, vehicle, motor, kind, size, t, detected, by, delay in faults.get(
                            row[0], ()
                        )
                    ),
                    alarms=_json(row[5], []),
                    peaks=_json(row[6], {}),
                    thresholds=_json(row[7], {}),
                    envelope=_json(row[8], None),
                )
            )
        except (ValueError, TypeError) as exc:
            raise CampaignError(f"{db}: run {row[0]} has a malformed JSON column ({exc})") from None
    return meta, runs


# ---------------------------------------------------------------------- conditions
def _conditions(runs: Iterable[Run]) -> dict[str, dict[str, Any]]:
    """Condition JSON -> ``{"id", "label", "params"}``; the label names what differs."""
    keys = sorted({r.condition for r in runs})
    params = [json.loads(k) for k in keys]
    names = sorted({n for p in params for n in p})
    varying = [n for n in names if len({json.dumps(p.get(n), sort_keys=True) for p in params}) > 1]
    out = {}
    for i, (key, p) in enumerate(zip(keys, params, strict=True)):
        label = ", ".join(f"{n}={_short(p.get(n))}" for n in varying) or "all runs"
        out[key] = {"id": f"c{i + 1}", "label": label, "params": p}
    return out


def _short(value: Any) -> str:
    if isinstance(value, dict):
        return "{" + ",".join(f"{k}:{_short(v)}" for k, v in sorted(value.items())) + "}"
    if isinstance(value, float):
        return f"{value:g}"
    if value is None:
        return "none"
    return str(value).lower() if isinstance(value, bool) else str(value)


# ---------------------------------------------------------------------- false alarms
def _false_alarms(runs: Sequence[Run], population: str) -> dict[str, Any]:
    """Per-run and per-watcher rates of ``fault_free`` alarms; the other causes apart."""
    per_run = {c: 0 for c in CAUSES}
    alarms = {c: 0 for c in CAUSES}
    watcher_runs: dict[int, int] = defaultdict(int)
    watcher_alarmed: dict[int, int] = defaultdict(int)
    for r in runs:
        causes = [a.get("cause") for a in r.alarms]
        for c in CAUSES:
            alarms[c] += causes.count(c)
            per_run[c] += c in causes
        alarmed = {int(a["watcher"]) for a in r.alarms if a.get("cause") == "fault_free"}
        # A watcher that alarmed counts as watching even if its table was not stored.
        for w in r.watchers() | alarmed:
            watcher_runs[w] += 1
            watcher_alarmed[w] += w in alarmed
    n = len(runs)
    return {
        "population": population,
        "runs": n,
        "per_run": proportion(per_run["fault_free"], n),
        "per_watcher": {
            str(w): proportion(watcher_alarmed[w], watcher_runs[w]) for w in sorted(watcher_runs)
        },
        "fault_free_alarms": alarms["fault_free"],
        "secondary": {"runs": proportion(per_run["secondary"], n), "alarms": alarms["secondary"]},
        "faulty_watcher": {
            "runs": proportion(per_run["faulty_watcher"], n),
            "alarms": alarms["faulty_watcher"],
        },
    }


# ---------------------------------------------------------------------- detection
def _detection_rows(runs: Sequence[Run], condition: str) -> list[dict[str, Any]]:
    """One trial per fault of each run. Per (kind, size, faults in the run): over every
    faulty vehicle (``vehicle`` None), then per vehicle with the vehicles that failed beside
    it in the same run (``together``, () for a fault alone)."""
    groups: dict[tuple, list[RunFault]] = defaultdict(list)
    channel: dict[int, str | None] = {}  # id(fault) -> the channel of the alarm that found it
    for r in runs:
        for f in r.faults:
            size = None if f.size is None else float(f.size)
            together = tuple(v for v in r.faulty if v != f.vehicle)
            groups[(f.kind, size, len(r.faults), None, None)].append(f)
            groups[(f.kind, size, len(r.faults), f.vehicle, together)].append(f)
            channel[id(f)] = _detecting_channel(r, f)

    def order(key: tuple) -> tuple:
        kind, size, n, vehicle, together = key
        return (
            str(kind),
            -1.0 if size is None else size,
            n,
            -1 if vehicle is None else vehicle,
            together or (),
        )

    rows = []
    for key in sorted(groups, key=order):
        kind, size, n, vehicle, together = key
        members = groups[key]
        hits = [f for f in members if f.detected == 1]
        soon = [f for f in hits if f.delay_s is not None and f.delay_s <= WITHIN_S]
        rows.append(
            {
                "condition": condition,
                "kind": kind,
                "size": size,
                "faults_in_run": n,
                "vehicle": vehicle,
                "together": None if together is None else list(together),
                "detected": proportion(len(hits), len(members)),
                "detected_within_s": WITHIN_S,
                "detected_within": proportion(len(soon), len(members)),
                "by_plan_channel": sum(1 for f in hits if channel[id(f)] == "plan"),
                "delay_s": delay_quantiles([f.delay_s for f in hits]),
            }
        )
    return rows


WITHIN_S = 10.0  # s: issue 16's horizon for "found" (a 50 % loss found within 10 s)


def _detecting_channel(run: Run, fault: RunFault) -> str | None:
    """The channel ("acceleration" or "plan") of the alarm that detected ``fault``: its
    watcher's alarm about the faulty vehicle at t_f + delay (None if undetected or unknown;
    alarms recorded before the plan channel existed carry no channel: "acceleration")."""
    if fault.detected != 1 or fault.delay_s is None:
        return None
    at = fault.time + fault.delay_s
    for a in run.alarms:
        if (
            a.get("watcher") == fault.detected_by
            and a.get("watched") == fault.vehicle
            and abs(float(a.get("time_s", math.nan)) - at) < 1e-6
        ):
            return a.get("channel", "acceleration")
    return None


# ---------------------------------------------------------------------- ROC
def _scales(runs: Iterable[Run]) -> list[float]:
    """The envelope's grid of threshold scales, read from the stored keys."""
    found = set()
    for r in runs:
        for entry in (r.envelope or {}).values():
            found |= {float(s) for s in (entry.get("first_cross_s") or {})}
    return sorted(found)


def _max_peak_ratio(r: Run) -> float:
    """The largest peak_ratio of any watcher before the fault (-inf when none was stored)."""
    ratios = [e.get("peak_ratio") for e in (r.envelope or {}).values()]
    finite = [x for x in ratios if x is not None and math.isfinite(x)]
    return max(finite, default=-math.inf)


def _first_crossings(r: Run, vehicle: int) -> dict[float, float | None]:
    """Scale -> the first time a watcher of the faulty ``vehicle`` crossed scale·J_th after
    its own t_f (the envelope's "after" of a faulty vehicle, campaigns.worker)."""
    out: dict[float, float | None] = {}
    for key, entry in (r.envelope or {}).items():
        if _pair(key)[1] != vehicle:
            continue
        for s, t in (entry.get("first_cross_s") or {}).items():
            s = float(s)
            if t is not None and (out.get(s) is None or t < out[s]):
                out[s] = float(t)
            else:
                out.setdefault(s, None)
    return out


def roc_points(runs: Sequence[Run], scales: Sequence[float], horizon_s: float) -> dict[str, Any]:
    """False-alarm and detection counts at each scale, for runs of one condition.

    Parameters
    ----------
    runs : sequence of Run
        Complete runs flown with recovery off, each with an envelope.
    scales : sequence of float
        Threshold scales s (J_th multiples).
    horizon_s : float
        A fault counts as detected at s when a watcher of its vehicle crosses s·J_th within
        [t_f, t_f + horizon_s] of its own t_f, s.

    Returns
    -------
    dict
        ``false_alarm`` (all runs: any peak_ratio >= s before the first fault, or over the
        whole fault-free run), ``false_alarm_fault_free_runs`` (the fault-free runs alone) and
        ``detection`` per fault kind, over the faults (each fault of a run one trial): lists
        of proportions, one per scale.
    """
    peaks = [(r, _max_peak_ratio(r)) for r in runs]
    free = [m for r, m in peaks if not r.faults]
    kinds: dict[str, list[tuple[RunFault, dict[float, float | None]]]] = defaultdict(list)
    for r in runs:
        for f in r.faults:
            kinds[str(f.kind)].append((f, _first_crossings(r, f.vehicle)))

    def detected(fault: tuple[RunFault, dict[float, float | None]], s: float) -> bool:
        f, crossings = fault
        t = crossings.get(s)
        return t is not None and t - float(f.time) <= horizon_s

    return {
        "scales": list(scales),
        "false_alarm": [proportion(sum(m >= s for _, m in peaks), len(peaks)) for s in scales],
        "false_alarm_fault_free_runs": [
            proportion(sum(m >= s for m in free), len(free)) for s in scales
        ],
        "detection": {
            kind: [proportion(sum(detected(f, s) for f in fs), len(fs)) for s in scales]
            for kind, fs in sorted(kinds.items())
        },
        "max_peak_ratios": [m for _, m in peaks],
    }


def choose_scale(points: Mapping[str, Any], target_rate: float) -> dict[str, Any]:
    """The smallest grid scale whose false-alarm rate meets ``target_rate``.

    ``scale``: the observed rate <= target; ``confident_scale``: the interval's upper bound
    <= target too (None when no grid scale gets there: too few runs, as 0 of n needs
    n >= ln(0.025)/ln(1 - target)); ``continuous_scale``: from the runs' largest peak ratios,
    the scale above which at most ``floor(target·n)`` runs would false-alarm (any scale
    greater than it meets the target on these runs).
    """
    scales = points["scales"]
    fa = points["false_alarm"]
    pick = next((i for i, p in enumerate(fa) if p["n"] and p["rate"] <= target_rate), None)
    sure = next((i for i, p in enumerate(fa) if p["n"] and p["high"] <= target_rate), None)
    ratios = sorted((m for m in points["max_peak_ratios"] if m > -math.inf), reverse=True)
    n = len(points["max_peak_ratios"])
    allowed = math.floor(target_rate * n + 1e-9)
    continuous = ratios[allowed] if allowed < len(ratios) else None
    return {
        "target_rate": target_rate,
        "scale": None if pick is None else scales[pick],
        "false_alarm": None if pick is None else fa[pick],
        "detection": {}
        if pick is None
        else {kind: ps[pick] for kind, ps in points["detection"].items()},
        "confident_scale": None if sure is None else scales[sure],
        "continuous_scale": continuous,
    }


# ---------------------------------------------------------------------- the whole analysis
def analyse_runs(
    runs: Sequence[Run],
    meta: Mapping[str, str] | None = None,
    target_rate: float = DEFAULT_TARGET_RATE,
    horizon_s: float = DEFAULT_HORIZON_S,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """The analysis document (JSON-ready) and the samples the figures draw.

    Parameters
    ----------
    runs : sequence of Run
        Every run of the campaign, failed ones included (they are counted and listed).
    meta : mapping, optional
        The ``campaign`` table.
    target_rate : float
        False-alarm probability per run that the chosen scale must meet, 0 < P < 1.
    horizon_s : float
        Detection horizon of the ROC, s after the fault.

    Returns
    -------
    (document, samples)
        ``samples``: per condition id, ``peak_ratios`` {class: [...]} of the fault-free runs
        (class "leader" when the watched vehicle watches nobody, else "followers") and
        ``delays`` {kind: [...]} of the detected faults, s; for the faults flown with others
        (simultaneous), ``delays_by_vehicle`` {kind: {vehicle: [...]}} too.
    """
    meta = dict(meta or {})
    complete = [r for r in runs if r.status == "complete"]
    others = [r for r in runs if r.status != "complete"]
    conditions = _conditions(complete)
    by_condition: dict[str, list[Run]] = defaultdict(list)
    for r in complete:
        by_condition[r.condition].append(r)
    statuses: dict[str, int] = defaultdict(int)
    for r in runs:
        statuses[r.status] += 1

    false_alarms, detection, roc, samples, simultaneous = [], [], [], {}, []
    for key, members in sorted(by_condition.items(), key=lambda kv: conditions[kv[0]]["id"]):
        cid = conditions[key]["id"]
        free = [r for r in members if not r.faults]
        faulty = [r for r in members if r.faults]
        sets: dict[tuple[int, ...], int] = defaultdict(int)
        for r in faulty:
            if len(r.faults) > 1:
                sets[r.faulty] += 1
        simultaneous += [
            {"condition": cid, "vehicles": list(v), "runs": n} for v, n in sorted(sets.items())
        ]
        for population, group in (("fault_free_runs", free), ("faulty_runs", faulty)):
            if group:
                false_alarms.append({"condition": cid, **_false_alarms(group, population)})
        detection += _detection_rows(faulty, cid)
        flown = [r for r in members if r.params.get("recovery") is False and r.envelope]
        if flown:
            scales = _scales(flown)
            points = roc_points(flown, scales, horizon_s)
            chosen = choose_scale(points, target_rate)
            one = scales.index(1.0) if 1.0 in scales else None
            roc.append(
                {
                    "condition": cid,
                    "runs": len(flown),
                    "fault_free_runs": sum(not r.faults for r in flown),
                    "faults": sum(len(r.faults) for r in flown),
                    "horizon_s": horizon_s,
                    **{k: v for k, v in points.items() if k != "max_peak_ratios"},
                    "at_scale_1": None
                    if one is None
                    else {
                        "false_alarm": points["false_alarm"][one],
                        "detection": {k: v[one] for k, v in points["detection"].items()},
                    },
                    "chosen": chosen,
                }
            )
        samples[cid] = {
            "peak_ratios": _peak_ratios_by_class(free),
            "delays": _delays_by_kind(faulty),
            "delays_by_vehicle": _delays_by_vehicle([r for r in faulty if len(r.faults) > 1]),
        }
    doc = {
        "format": ANALYSIS_FORMAT,
        "campaign": {k: meta.get(k) for k in ("spec_hash", "created", "software")},
        "options": {
            "target_rate": target_rate,
            "horizon_s": horizon_s,
            "confidence": CONFIDENCE,
            "interval": "Clopper-Pearson (exact), scipy.stats.binomtest",
        },
        "runs": {
            "total": len(runs),
            "analysed": len(complete),
            "by_status": dict(sorted(statuses.items())),
        },
        "not_analysed": [
            {"run_key": r.run_key, "status": r.status, "error": r.error, "params": r.params}
            for r in others
        ],
        "conditions": sorted(conditions.values(), key=lambda c: c["id"]),
        "false_alarms": false_alarms,
        "simultaneous": simultaneous,
        "detection": detection,
        "roc": roc,
    }
    return doc, samples


def _peak_ratios_by_class(runs: Sequence[Run]) -> dict[str, list[float]]:
    """Fault-free peak / J_th of every pair, by the class of the watched vehicle."""
    out: dict[str, list[float]] = {"leader": [], "followers": []}
    for r in runs:
        watchers = r.watchers()
        for w, j in r.pairs():
            key = f"{w}->{j}"
            entry = (r.envelope or {}).get(key) or {}
            ratio = entry.get("peak_ratio")
            if ratio is None:
                peak, j_th = r.peaks.get(key), r.thresholds.get(key)
                ratio = peak / j_th if peak is not None and j_th else None
            if ratio is not None and math.isfinite(ratio):
                # The leader senses no vehicle, so it watches none (formation.graph).
                out["leader" if j not in watchers else "followers"].append(float(ratio))
    return {k: v for k, v in out.items() if v}


def _delays_by_kind(runs: Sequence[Run]) -> dict[str, list[float]]:
    """Delays of every detected fault, by kind, s."""
    out: dict[str, list[float]] = defaultdict(list)
    for r in runs:
        for f in r.faults:
            if f.detected == 1 and f.delay_s is not None:
                out[str(f.kind)].append(float(f.delay_s))
    return dict(sorted(out.items()))


def _delays_by_vehicle(runs: Sequence[Run]) -> dict[str, dict[str, list[float]]]:
    """Delays of every detected fault, by kind and vehicle, s."""
    out: dict[str, dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    for r in runs:
        for f in r.faults:
            if f.detected == 1 and f.delay_s is not None:
                out[str(f.kind)][str(f.vehicle)].append(float(f.delay_s))
    return {k: dict(sorted(v.items(), key=lambda kv: int(kv[0]))) for k, v in sorted(out.items())}


# ---------------------------------------------------------------------- Markdown
def _pct(p: Mapping[str, Any] | None) -> str:
    """``k/n = r % [low, high] %`` of a proportion."""
    if not p or not p["n"]:
        return "– (no runs)"
    return (
        f"{p['k']}/{p['n']} = {100 * p['rate']:.3g} % "
        f"[{100 * p['low']:.3g}, {100 * p['high']:.3g}] %"
    )


def _num(x: float | None, spec: str = ".3g") -> str:
    return "–" if x is None else format(x, spec)


def _interval_text(delay: dict[str, Any]) -> str:
    """A median's interval as "[low, high]"; "–" without one (too few, or an older
    analysis)."""
    low, high = delay.get("median_low"), delay.get("median_high")
    return "–" if low is None or high is None else f"[{_num(low)}, {_num(high)}]"


def _table(header: Sequence[str], rows: Iterable[Sequence[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return [*lines, ""]


def summary_markdown(doc: Mapping[str, Any]) -> str:
    """The analysis as Markdown tables (``summary.md``)."""
    opts = doc["options"]
    labels = {c["id"]: c["label"] for c in doc["conditions"]}
    camp = doc["campaign"]
    out = [
        "# Campaign analysis",
        "",
        f"Campaign spec {str(camp.get('spec_hash') or '?')[:12]}, created {camp.get('created')}, "
        f"software {camp.get('software')}. Intervals: exact Clopper–Pearson "
        f"{100 * opts['confidence']:g} %. Computed from the stored runs, none re-run.",
        "",
        "## Runs",
        "",
    ]
    runs = doc["runs"]
    out += _table(
        ["total", "analysed (complete)", *[f"{s}" for s in runs["by_status"]]],
        [[runs["total"], runs["analysed"], *runs["by_status"].values()]],
    )
    if doc["not_analysed"]:
        out += ["Runs not analysed (failed or non-finite):", ""]
        out += _table(
            ["run", "status", "seed", "faults", "error"],
            [
                [
                    r["run_key"],
                    r["status"],
                    r["params"].get("seed"),
                    _faults_text(r["params"]),
                    (r["error"] or "").replace("|", "\\|"),
                ]
                for r in doc["not_analysed"]
            ],
        )
    if len(labels) > 1:
        out += ["Conditions (parameters less the seed and the faults):", ""]
        out += _table(["id", "condition"], [[c, lab] for c, lab in labels.items()])
    out += ["## False alarms (cause fault_free)", ""]
    out += [
        "Per run: the runs with any fault_free alarm. Secondary and faulty-watcher alarms are "
        "counted apart and not in the rates.",
        "",
    ]
    out += _table(
        [
            "condition",
            "population",
            "runs",
            "per run",
            "fault_free alarms",
            "secondary runs",
            "secondary alarms",
            "faulty-watcher alarms",
        ],
        [
            [
                labels[f["condition"]],
                POPULATIONS[f["population"]],
                f["runs"],
                _pct(f["per_run"]),
                f["fault_free_alarms"],
                _pct(f["secondary"]["runs"]),
                f["secondary"]["alarms"],
                f["faulty_watcher"]["alarms"],
            ]
            for f in doc["false_alarms"]
        ],
    )
    rows = [
        [labels[f["condition"]], POPULATIONS[f["population"]], w, _pct(p)]
        for f in doc["false_alarms"]
        for w, p in f["per_watcher"].items()
    ]
    if rows:
        out += ["Per watcher (runs in which it raised a fault_free alarm / runs it watched):", ""]
        out += _table(["condition", "population", "watcher", "rate"], rows)
    out += ["## Detection", ""]
    det = doc["detection"]
    if det:
        out += [
            "Every fault of every run is one trial, scored on its own: detected when a watcher "
            "of its vehicle raises an alarm after its onset t_f, the delay counted from that "
            "t_f.",
            "",
        ]
        for group in doc.get("simultaneous", []):
            names = " and ".join(str(v) for v in group["vehicles"])
            out += [
                f"Simultaneous faults ({labels[group['condition']]}): vehicles {names} failed "
                f"in the same run, in {group['runs']} runs; each vehicle's row counts its own "
                "fault.",
                "",
            ]
        out += _table(
            [
                "condition",
                "kind",
                "size",
                "vehicle",
                "in the same run",
                "detected",
                "within 10 s",
                "by the plan channel",
                "median delay (s)",
                "its 95 % interval (s)",
                "90 % (s)",
                "worst (s)",
            ],
            [
                [
                    labels[d["condition"]],
                    d["kind"],
                    _num(d["size"], "g"),
                    "all" if d["vehicle"] is None else d["vehicle"],
                    _together_text(d),
                    _pct(d["detected"]),
                    _pct(d.get("detected_within")),
                    str(d.get("by_plan_channel", "–")),
                    _num(d["delay_s"]["median"]),
                    _interval_text(d["delay_s"]),
                    _num(d["delay_s"]["p90"]),
                    _num(d["delay_s"]["worst"]),
                ]
                for d in det
            ],
        )
    else:
        out += ["No faulty run.", ""]
    out += ["## ROC over the threshold scale", ""]
    if not doc["roc"]:
        out += ["No run flown with recovery off and an envelope: no ROC.", ""]
    for roc in doc["roc"]:
        kinds = list(roc["detection"])
        out += [
            f"Condition {labels[roc['condition']]}: {roc['runs']} runs without recovery "
            f"({roc['fault_free_runs']} fault-free, {roc.get('faults', '?')} faults); a fault "
            f"is detected when a watcher of its vehicle reaches s·J_th within "
            f"{roc['horizon_s']:g} s of its onset; false alarm: any watcher at or above s·J_th "
            "before the run's first fault. The curves are those of the residue's evaluation "
            "(the rms window's rms or the GLR's G: its stored envelopes); the plan channel's "
            "alarms, where it runs, are in the tables above, not here.",
            "",
        ]
        out += _table(
            [
                "scale s",
                "false alarm (all runs)",
                "false alarm (fault-free runs)",
                *[f"detected: {k}" for k in kinds],
            ],
            [
                [
                    f"{s:g}",
                    _pct(roc["false_alarm"][i]),
                    _pct(roc["false_alarm_fault_free_runs"][i]),
                    *[_pct(roc["detection"][k][i]) for k in kinds],
                ]
                for i, s in enumerate(roc["scales"])
            ],
        )
        ch = roc["chosen"]
        target = f"{100 * ch['target_rate']:g} %"
        if ch["scale"] is None:
            out += [f"No scale of the grid meets the target false-alarm rate {target}.", ""]
        else:
            out += [
                f"**Threshold for a false-alarm rate of {target}: s = {ch['scale']:g}** "
                f"(J_th × {ch['scale']:g}): false alarms {_pct(ch['false_alarm'])}"
                + "".join(f"; {k} detected {_pct(p)}" for k, p in ch["detection"].items())
                + ".",
                "",
            ]
        out += [
            "Scale whose interval's upper bound meets the target: "
            + (
                f"s = {ch['confident_scale']:g}."
                if ch["confident_scale"] is not None
                else "none on the grid (too few runs for that confidence)."
            ),
            "From the runs' peak ratios, any scale above "
            + (
                f"{ch['continuous_scale']:.4g} meets the target on these runs."
                if ch["continuous_scale"] is not None
                else "0 meets the target on these runs."
            ),
            "",
        ]
    if doc.get("figures"):
        out += ["## Figures", ""] + [f"![{name}]({name})" for name in doc["figures"]] + [""]
    return "\n".join(out)


POPULATIONS = {
    "fault_free_runs": "fault-free runs",
    "faulty_runs": "faulty runs (their fault-free part)",
}


def _faults_text(params: Mapping[str, Any]) -> str:
    """A run's faults in a few words ("none" when fault-free); format 1's one ``fault`` too."""
    faults = params.get("faults")
    if faults is None:
        faults = [params["fault"]] if params.get("fault") else []
    return " + ".join(_fault_text(f) for f in faults) or "none"


def _fault_text(fault: Mapping[str, Any]) -> str:
    size = f" {fault['effectiveness']:g}" if fault.get("kind") == "loss_of_effectiveness" else ""
    return (
        f"{fault.get('kind')}{size} on {fault.get('vehicle')}/{fault.get('motor')} "
        f"at {fault.get('time'):g} s"
    )


def _together_text(row: Mapping[str, Any]) -> str:
    """The detection table's "in the same run": the vehicles that failed beside this one."""
    if row["vehicle"] is None:
        n = row.get("faults_in_run", 1)
        return "alone" if n == 1 else f"{n} faults (simultaneous)"
    together = row.get("together") or []
    if not together:
        return "alone"
    return "with " + ", ".join(str(v) for v in together) + " (simultaneous)"


# ---------------------------------------------------------------------- the entry point
ANALYSIS_DIR = "analysis"
SUMMARY_NAME = "summary.md"
JSON_NAME = "analysis.json"
WRITTEN_BY = "formation-dfd analyze"


def check_options(target_rate: float, horizon_s: float) -> None:
    """Refuse a target rate outside (0, 1) or a horizon that is not a positive number."""
    if not (isinstance(target_rate, int | float) and 0.0 < target_rate < 1.0):
        raise CampaignError(f"--target-rate: {target_rate!r} must lie strictly between 0 and 1")
    if not (isinstance(horizon_s, int | float) and math.isfinite(horizon_s) and horizon_s > 0):
        raise CampaignError(f"--horizon: {horizon_s!r} must be a finite number of s > 0")
