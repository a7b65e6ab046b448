"""The evaluation rules compared on the same runs: ROC and delays per rule (issue 16, item 3).

Each rule of :mod:`formation_dfd.onboard.evaluation` (the paper's rms window, the CUSUM of the
residue's energy, the GLR of a step in acceleration) is evaluated on the *same* residues: runs
of a scenario flown once with recovery off (an alarm changes nothing) and the residues kept at
the loop's step, so that every rule sees every sample. Three sets of runs, disjoint seeds:

* **calibration**: fault-free runs, seeds from 1,000,000 (as ``formation-dfd thresholds``):
  the scale σ of each design class's residue (the rules' fault-free statistic) from the first
  :data:`SIGMA_RUNS` of them, then each rule's thresholds at the target false-alarm rate *per
  run*, by the run-level Gumbel fit of :mod:`formation_dfd.campaigns.run_level` (J_p = c s_p,
  s_p the pair's median peak);
* **validation**: fault-free runs, seeds from 0: the false-alarm count and rate of each rule's
  thresholds, with the exact 95 % interval, and the ROC (the rate over a grid of factors);
* **faulty**: one fault per run on a watched vehicle (random motor, onset uniform in
  [60, 240] s): each rule's delay (from the onset to the first time a watcher of the faulty
  vehicle reaches its threshold), median, p90 and worst, at the calibrated thresholds and over
  the ROC's grid.

Only the acceleration channel (the residue of Eq. (13)) is compared: the plan channel and the
vehicles' checks of themselves (docs/detection.md D11, D13) are the same for every rule. Each
rule's statistic counts from ``armed_s`` (40 s, when the string has formed up behind the plan's
start; the plan channel's own arming) in every set, so that the rules are judged on the same
samples.

>>> from formation_dfd.campaigns.rule_comparison import RuleComparisonSettings, rule_run_params
>>> st = RuleComparisonSettings(calibration_runs=20, validation_runs=2, faulty_runs=1)
>>> [(p["set"], p["seed"]) for p in rule_run_params(st, [1, 2])][19:22]
[('calibration', 1000019), ('validation', 0), ('validation', 1)]
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from formation_dfd.campaigns.run_level import clopper_pearson, fit_run_level

if TYPE_CHECKING:
    from formation_dfd.campaigns.rule_store import PartialRuns

__all__ = [
    "RuleComparisonSettings",
    "compare_rule_runs",
    "first_reach",
    "fly_rule_run",
    "rule_run_params",
    "run_all",
]

SIGMA_RUNS = 20  # calibration runs that set σ per design class
CALIBRATION_FIRST_SEED = 1_000_000
ROC_FACTORS = (0.8, 0.9, 0.95, 0.97, 0.99, 1.0, 1.02, 1.05, 1.1, 1.2, 1.35, 1.5)
CURVE_STEP = 0.002  # relative growth of a running maximum worth a point of its curve


@dataclass(frozen=True)
class RuleComparisonSettings:
    """What a comparison flies and how the rules are set.

    Parameters
    ----------
    scenario : str
        A scenario name or TOML path (its detectors, sensors and plan).
    calibration_runs, validation_runs : int
        Fault-free runs; calibration seeds from 1,000,000, validation seeds from 0.
    faulty_runs : int
        Runs per fault kind, each with one fault on a watched vehicle.
    kinds : tuple of str
        Fault kinds (``faults.kinds``); a loss of effectiveness keeps ``effectiveness``.
    rate : float
        Target false-alarm probability per run.
    glr_horizon_s : float
        s, how far back the GLR looks for the onset (M dt).
    cusum_allowance : float
        ν of the CUSUM, > 1.
    armed_s : float
        s, from when the rules count.
    horizon_s : float
        s after the onset within which a fault counts as found.

    Examples
    --------
    >>> RuleComparisonSettings(cusum_allowance=0.5)
    Traceback (most recent call last):
    ...
    ValueError: cusum_allowance must exceed 1 (got 0.5)
    """

    scenario: str = "paper"
    calibration_runs: int = 200
    validation_runs: int = 300
    faulty_runs: int = 40
    kinds: tuple[str, ...] = ("hardover", "motor_off", "loss_of_effectiveness")
    effectiveness: float = 0.5
    rate: float = 1e-3
    glr_horizon_s: float = 1.0
    cusum_allowance: float = 1.5
    armed_s: float = 40.0
    horizon_s: float = 10.0
    fault_window_s: tuple[float, float] = (60.0, 240.0)

    def __post_init__(self) -> None:
        for name in ("calibration_runs", "validation_runs", "faulty_runs"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0 (got {getattr(self, name)})")
        if self.calibration_runs < SIGMA_RUNS:
            raise ValueError(
                f"calibration_runs must be at least {SIGMA_RUNS} (the runs that set σ); "
                f"got {self.calibration_runs}"
            )
        if not 0.0 < self.rate < 1.0:
            raise ValueError(f"the false-alarm rate must lie in (0, 1) (got {self.rate!r})")
        if not self.cusum_allowance > 1.0:
            raise ValueError(f"cusum_allowance must exceed 1 (got {self.cusum_allowance!r})")
        if not self.horizon_s > 0.0:
            raise ValueError(f"horizon_s must be positive (got {self.horizon_s!r})")
        if not self.glr_horizon_s > 0.0:
            raise ValueError(f"glr_horizon_s must be positive (got {self.glr_horizon_s!r})")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (tuples as lists).

        Examples
        --------
        >>> RuleComparisonSettings().to_dict()["kinds"]
        ['hardover', 'motor_off', 'loss_of_effectiveness']
        """
        return {k: list(v) if isinstance(v, tuple) else v for k, v in self.__dict__.items()}


def rule_run_params(settings: RuleComparisonSettings, n_watched: Sequence[int]) -> list[dict]:
    """The runs of a comparison, in order: calibration, validation, then the faulty runs
    (fault drawn from a generator seeded by the run's index, so a comparison is
    reproducible). ``n_watched``: the vehicles (1-based) that some follower watches."""
    out: list[dict] = []
    for i in range(settings.calibration_runs):
        out.append({"set": "calibration", "seed": CALIBRATION_FIRST_SEED + i, "faults": []})
    for i in range(settings.validation_runs):
        out.append({"set": "validation", "seed": i, "faults": []})
    lo, hi = settings.fault_window_s
    for kind in settings.kinds:
        for i in range(settings.faulty_runs):
            rng = np.random.default_rng([20_000, settings.kinds.index(kind), i])
            fault = {
                "vehicle": int(n_watched[int(rng.integers(len(n_watched)))]),
                "motor": int(rng.integers(1, 5)),
                "time": round(float(rng.uniform(lo, hi)), 2),
                "kind": kind,
                "effectiveness": settings.effectiveness,
            }
            out.append({"set": "faulty", "seed": 10_000 + i, "faults": [fault]})
    return out


@dataclass
class _Pair:
    watcher: int  # 1-based
    watched: int
    design_class: int
    residue: np.ndarray  # (n, 2) m, NaN where not watched


def _pairs(result, vclass: np.ndarray) -> list[_Pair]:
    """The pairs of a run flown without recovery: each slot watches one vehicle throughout."""
    tr = result.traces
    out = []
    _, n, slots = tr.watched.shape
    for v in range(n):
        for m in range(slots):
            w = tr.watched[:, v, m]
            ids = np.unique(w[w >= 0])
            for j in ids:
                r = np.where((w == j)[:, None], tr.residue[:, v, m, :], np.nan)
                c = int(vclass[j])
                out.append(_Pair(v + 1, int(j) + 1, c, r))
    return out


def fly_rule_run(
    params: dict, settings: RuleComparisonSettings, sigma: dict[int, float] | None
) -> dict[str, Any]:
    """One run of a comparison: its residues' σ sums (``sigma`` None) or each rule's peaks and
    post-onset running maxima per pair."""
    from formation_dfd.campaigns.spec import flight_scenario
    from formation_dfd.onboard.evaluation import acceleration_signature, glr_series, rule_statistic
    from formation_dfd.scenarios.schema import load_scenario
    from formation_dfd.simulation.detector_tables import build_detectors
    from formation_dfd.simulation.engine import simulate

    base = load_scenario(settings.scenario)
    sc = flight_scenario(base, recovery=False, faults=params["faults"]).override(
        record_interval=base.dt
    )
    with np.errstate(all="ignore"):
        result = simulate(sc, seed=params["seed"])
    t = result.time
    armed = t >= settings.armed_s - 1e-9
    tables = build_detectors(sc, sc.formation_graph())
    pairs = _pairs(result, tables.vclass)
    if sigma is None:
        sums: dict[int, list[float]] = {}
        for p in pairs:
            x = p.residue[armed]
            x = x[np.isfinite(x).all(axis=1)]
            acc = sums.setdefault(p.design_class, [0.0, 0.0])
            acc[0] += float(np.sum(x * x))
            acc[1] += 2.0 * x.shape[0]
        return {"status": result.status, "sums": sums}
    dt = sc.dt
    steps = max(1, round(settings.glr_horizon_s / dt))
    onset = result.fault_onset()
    t_first = float(np.min(onset)) if onset.size else math.inf
    rows: dict[str, Any] = {}
    for p in pairs:
        s = sigma[p.design_class]
        row = int(tables.design_of[p.watcher - 1, p.design_class])
        sig = acceleration_signature(tables.chains[row], steps, dt)
        stats = {
            "rms": rule_statistic("rms", p.residue, window_steps=tables.window_steps),
            "cusum": rule_statistic(
                "cusum", p.residue, sigma=s, allowance=settings.cusum_allowance
            ),
        }
        glr, size = glr_series(p.residue, sig)
        stats["glr"] = glr
        t_on = onset[p.watched - 1] if math.isfinite(onset[p.watched - 1]) else math.inf
        entry = {}
        for rule, x in stats.items():
            before = armed & (t < t_first) & np.isfinite(x)
            peak = float(np.max(x[before])) if before.any() else math.nan
            curve = None
            if math.isfinite(t_on):
                after = armed & (t >= t_on) & (t <= t_on + settings.horizon_s) & np.isfinite(x)
                curve = _running_max_curve(
                    t[after] - t_on, x[after], size[after] if rule == "glr" else None
                )
            entry[rule] = {"peak": peak, "curve": curve}
        rows[f"{p.watcher}->{p.watched}"] = entry
    return {"status": result.status, "pairs": rows}


def _running_max_curve(dt_s: np.ndarray, x: np.ndarray, size: np.ndarray | None) -> list:
    """The points (s after the onset, running maximum[, |size| m/s²]) where the running
    maximum of ``x`` grows by at least :data:`CURVE_STEP` of itself: the first time it reaches
    any level h is the first point at or above h (to that resolution, and exactly at the
    levels the points hold)."""
    out: list = []
    best = -math.inf
    for i in range(x.shape[0]):
        v = float(x[i])
        if v > best * (1.0 + CURVE_STEP) or (best <= 0.0 and v > best):
            best = v
            point = [round(float(dt_s[i]), 6), v]
            if size is not None:
                point.append(float(math.hypot(size[i, 0], size[i, 1])))
            out.append(point)
    return out


def first_reach(curve: list | None, level: float) -> tuple[float | None, float | None]:
    """(s after the onset, the GLR's size estimate m/s² there) of the first point at or above
    ``level``; (None, None) if never."""
    for point in curve or ():
        if point[1] >= level:
            return point[0], (point[2] if len(point) > 2 else None)
    return None, None


def _quantiles(values: Sequence[float]) -> dict[str, Any]:
    """The delays' count, median with its 95 % interval, 90 % quantile and worst (s): the
    campaign analysis's (:func:`formation_dfd.campaigns.analysis.delay_quantiles`), each key
    but the count with its unit."""
    from formation_dfd.campaigns.analysis import delay_quantiles

    return {k if k == "n" else f"{k}_s": v for k, v in delay_quantiles(values).items()}


@dataclass
class _RuleSets:
    keys: list[str]  # pair keys
    calibration: np.ndarray  # (n, pairs) peaks
    validation: np.ndarray
    faulty: list[dict] = field(default_factory=list)  # per run: fault and per-pair curves


def compare_rule_runs(
    settings: RuleComparisonSettings,
    runs: Sequence[dict],
    rows: Sequence[dict],
    sigma: dict[int, float],
) -> dict[str, Any]:
    """The comparison's document from the runs' rows (:func:`fly_rule_run`, in the order of
    :func:`rule_run_params`): per rule, its thresholds, false alarms on the validation runs,
    delays per fault kind and the ROC."""
    from formation_dfd.onboard.evaluation import RULES

    keys = sorted({k for r in rows if "pairs" in r for k in r["pairs"]})
    index = {k: i for i, k in enumerate(keys)}
    doc: dict[str, Any] = {
        "settings": settings.to_dict(),
        "sigma_m": {("leader" if c == 0 else "followers"): s for c, s in sorted(sigma.items())},
        "runs": {
            name: sum(1 for p in runs if p["set"] == name)
            for name in ("calibration", "validation", "faulty")
        },
        "failed_runs": [
            p["seed"] for p, r in zip(runs, rows, strict=True) if r["status"] != "complete"
        ],
        "rules": {},
    }
    for rule in RULES:
        peaks = {
            name: np.array(
                [
                    [r["pairs"].get(k, {}).get(rule, {}).get("peak", math.nan) for k in keys]
                    for p, r in zip(runs, rows, strict=True)
                    if p["set"] == name and "pairs" in r
                ],
                dtype=float,
            ).reshape(-1, len(keys))
            for name in ("calibration", "validation")
        }
        doc["rules"][rule] = _rule_doc(settings, rule, keys, index, peaks, runs, rows)
    fastest = _fastest(doc["rules"], settings)
    doc["fastest"] = fastest
    return doc


def _rule_doc(settings, rule, keys, index, peaks, runs, rows) -> dict[str, Any]:
    cal, val = peaks["calibration"], peaks["validation"]
    both = np.vstack([cal, val])
    frac = val.shape[0] / both.shape[0] if both.shape[0] else 0.0
    fit = fit_run_level(both, settings.rate, validation_fraction=frac)
    scales = fit.scales_m
    thresholds = {k: float(fit.factor * scales[i]) for i, k in enumerate(keys)}

    def false_alarms(factor: float) -> dict[str, Any]:
        rel = np.where(np.isfinite(val / scales), val / scales, -np.inf)
        k = int(np.sum(rel.max(axis=1) > factor)) if val.size else 0
        lo, hi = clopper_pearson(k, val.shape[0])
        return {
            "k": k,
            "n": int(val.shape[0]),
            "rate": k / val.shape[0] if val.shape[0] else None,
            "interval": [lo, hi],
        }

    def delays(factor: float) -> dict[str, Any]:
        per_kind: dict[str, Any] = {}
        for p, r in zip(runs, rows, strict=True):
            if p["set"] != "faulty" or "pairs" not in r:
                continue
            fault = p["faults"][0]
            best, size = None, None
            for key, entry in r["pairs"].items():
                if int(key.split("->")[1]) != fault["vehicle"]:
                    continue
                level = factor * scales[index[key]]
                d, s = first_reach(entry[rule]["curve"], level)
                # The curves hold the horizon they were flown with; a shorter one is read
                # from them (formation-dfd analyze --horizon).
                if d is not None and d > settings.horizon_s + 1e-9:
                    d, s = None, None
                if d is not None and (best is None or d < best):
                    best, size = d, s
            bucket = per_kind.setdefault(fault["kind"], {"delays": [], "sizes": [], "n": 0})
            bucket["n"] += 1
            if best is not None:
                bucket["delays"].append(best)
                if size is not None:
                    bucket["sizes"].append(size)
        out = {}
        for kind, b in per_kind.items():
            k = len(b["delays"])
            lo, hi = clopper_pearson(k, b["n"])
            out[kind] = {
                "found": k,
                "runs": b["n"],
                "found_interval": [lo, hi],
                **_quantiles(b["delays"]),
                "delays_s": b["delays"],
            }
            if b["sizes"]:
                out[kind]["size_median_m_s2"] = float(np.median(b["sizes"]))
        return out

    roc = []
    for f in ROC_FACTORS:
        factor = f * fit.factor
        d = delays(factor)
        roc.append(
            {
                "factor": factor,
                "relative": f,
                "false_alarm": false_alarms(factor),
                "delay": {
                    k: {kk: v[kk] for kk in ("found", "runs", "median_s", "p90_s")}
                    for k, v in d.items()
                },
            }
        )
    return {
        "factor": fit.factor,
        "gev_shape": fit.gev_shape,
        "fit_runs": fit.fit_runs,
        "fit_largest": fit.fit_largest,
        "thresholds": thresholds,
        "false_alarm": false_alarms(fit.factor),
        "warnings": fit.warnings(),
        "delay": delays(fit.factor),
        "roc": roc,
    }


def _fastest(rules: dict[str, Any], settings: RuleComparisonSettings) -> dict[str, Any]:
    """The rule with the smallest median hardover delay at its calibrated thresholds (all
    faults found), among those whose validation false alarms stay within the target rate's
    95 % interval; ties and missing kinds stated."""
    best, best_key = None, None
    kind = settings.kinds[0] if settings.kinds else None
    for rule, d in rules.items():
        fa = d["false_alarm"]
        if fa["n"] and fa["interval"][0] > settings.rate:
            continue
        delay = d["delay"].get(kind, {})
        if not delay or delay.get("median_s") is None:
            continue
        key = (delay["runs"] - delay["found"], delay["median_s"])
        if best_key is None or key < best_key:
            best, best_key = rule, key
    return {"rule": best, "by": f"median delay of {kind} at the calibrated thresholds"}


def run_all(
    settings: RuleComparisonSettings,
    workers: int = 2,
    progress: Callable[[str, int, int], None] | None = None,
    partial: PartialRuns | None = None,
) -> tuple[list[dict], list[dict], dict[int, float]]:
    """Fly the comparison's runs on ``workers`` processes: σ from the first calibration runs,
    then every run's rule rows. Returns (runs, rows, σ per design class).

    ``partial``: where σ and each row are kept as they come back; what it holds already is not
    flown again (a row depends only on its run, the settings and σ, so a resumed comparison
    gives the same rows)."""
    import concurrent.futures as cf
    import functools
    import multiprocessing as mp

    from formation_dfd.scenarios.schema import load_scenario

    sc = load_scenario(settings.scenario)
    graph = sc.formation_graph()
    watched = sorted({j for v in range(1, sc.n_vehicles + 1) for j in graph.predecessors_of(v)})
    runs = rule_run_params(settings, watched)
    sigma = partial.sigma() if partial is not None else None
    done_rows = partial.rows() if partial is not None and sigma is not None else {}
    ctx = mp.get_context("fork")
    with cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        if sigma is None:
            first = runs[:SIGMA_RUNS]
            sums: dict[int, list[float]] = {}
            done = 0
            sigma_runs = pool.map(
                functools.partial(fly_rule_run, settings=settings, sigma=None), first
            )
            for row in sigma_runs:
                for c, (sq, n) in row["sums"].items():
                    acc = sums.setdefault(int(c), [0.0, 0.0])
                    acc[0] += sq
                    acc[1] += n
                done += 1
                if progress:
                    progress("sigma", done, len(first))
            sigma = {c: math.sqrt(sq / n) for c, (sq, n) in sums.items() if n > 0}
            if partial is not None:
                partial.set_sigma(sigma)
        todo = [i for i in range(len(runs)) if i not in done_rows]
        fly = functools.partial(fly_rule_run, settings=settings, sigma=sigma)
        for n, (i, row) in enumerate(
            zip(todo, pool.map(fly, [runs[i] for i in todo], chunksize=4), strict=True),
            start=len(runs) - len(todo) + 1,
        ):
            done_rows[i] = row
            if partial is not None:
                partial.add(i, row)
            if progress:
                progress("runs", n, len(runs))
    return runs, [done_rows[i] for i in range(len(runs))], sigma
