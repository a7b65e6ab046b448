"""What sets the GLR's level, and what a bias-free residue would change (docs/detection.md, D14).

    python scripts/glr_bias_study.py                # 150 + 150 fault-free runs, 120 hardovers
    python scripts/glr_bias_study.py --quick        # 30 + 30 + 24: a few minutes less, rougher

Flies ``paper`` with recovery off and its residues kept at every step (as ``formation-dfd
rules`` does): fault-free calibration runs (seeds 1,000,000+), fault-free validation runs
(seeds 0+) and hardovers on a random watched vehicle, motor and onset in 60–240 s. On each
pair's residue it evaluates four tests of a step in the watched vehicle's acceleration:

* ``plain``: the GLR that ``paper`` flies (``onboard.evaluation.glr_push``: G = max_L
  ``|S_L|``/√E_L over the last second);
* ``projected``: the same with an unknown constant over the last 2 s projected out of every
  onset's signature (S_L − C_L R/W over E_L − C_L²/W, C_L = Σ g, R the window's sum);
* ``bias-free``: the plain GLR of r − β v, β fitted per pair on the calibration runs' straight
  legs (v the watched vehicle's true velocity through a 1 s low-pass), against a threshold set
  apart from 10 m before a corner of the plan to 15 m after it;
* ``both``: ``plain`` at half the rate or ``bias-free`` at a quarter per zone;
* ``along-track``: the bias-free residue with the bias taken from the *plan* (r − β n, n the
  plan's velocity at the watched vehicle's look-ahead point through the plan channel's lag
  τ_n and low-pass τ_v, which the watcher knows on board and the fault does not move), its
  component along n, tested alone (two-sided, one axis) against the same two zones;
* ``plain + along-track``: ``plain`` at half the rate or ``along-track`` at a quarter per zone;
* ``plain + along + cross``: the same with the cross-track component too, at a third of the
  rate for ``plain`` and a sixth per zone for each component.

Thresholds are per pair at 1e-3 false alarms per run by the run-level Gumbel fit
(:func:`formation_dfd.campaigns.run_level.fit_run_level`) on the calibration runs; the
validation runs count the false alarms, the hardovers the delays (median, p90, worst). It
prints the table of D14. Runs on two processes; nothing is written. The calibration runs are
flown twice, once for β and once for their peaks, rather than kept (2 MB of residues each).
"""

from __future__ import annotations

import argparse
import math
from multiprocessing import Pool

import numba
import numpy as np

from formation_dfd.onboard.evaluation import glr_push

RATE = 1e-3
ARMED_S = 40.0
BIAS_WINDOW = 201  # samples (2 s at 10 ms): the projected test's constant
BEFORE_M, AFTER_M = 10.0, 15.0  # the corner zone, m of the plan before and after a vertex
VELOCITY_TAU_S = 1.0


# Not cached on disk: Numba cannot reload a cached function of a file imported by its path
# (the tests load this script so), and it compiles in about a second.
@numba.njit
def glr(r, g, window):
    """G (m) per sample of the residue r (n, 2), NaN where unwatched (the test restarts);
    ``window`` > 0 projects an unknown constant over that many samples out. The sums S_L are
    the loop's own (:func:`formation_dfd.onboard.evaluation.glr_push`, whose G is the plain
    test's)."""
    n, m1 = r.shape[0], g.shape[0]
    c = np.cumsum(g)
    e = np.cumsum(g * g)
    sums = np.zeros((m1, 2))
    size = np.zeros(2)
    ring = np.zeros((max(window, 1), 2))
    total = np.zeros(2)
    out = np.full(n, np.nan)
    seen = 0
    for k in range(n):
        rx, ry = r[k, 0], r[k, 1]
        if not (np.isfinite(rx) and np.isfinite(ry)):
            seen = 0
            ring[:] = 0.0
            total[:] = 0.0
            continue
        seen += 1
        plain = glr_push(sums, g, e, rx, ry, size, seen)
        if window <= 0:
            out[k] = plain
            continue
        i = seen % window
        total[0] += rx - ring[i, 0]
        total[1] += ry - ring[i, 1]
        ring[i, 0] = rx
        ring[i, 1] = ry
        w = min(seen, window)
        best = 0.0
        for q in range(min(m1, seen, w - 1)):  # onsets with a sample before them to tell b
            d = e[q] - c[q] * c[q] / w
            if d > 1e-15:
                nx = sums[q, 0] - c[q] * total[0] / w
                ny = sums[q, 1] - c[q] * total[1] / w
                best = max(best, (nx * nx + ny * ny) / d)
        out[k] = math.sqrt(best)
    return out


def corner_zone(arc, corners, length):
    """True where the arc (m) lies from BEFORE_M ahead of a corner to AFTER_M past it."""
    past = np.min([(arc - c) % length for c in corners], axis=0)
    ahead = np.min([(c - arc) % length for c in corners], axis=0)
    return (past <= AFTER_M) | (ahead <= BEFORE_M)


def arcs_on_plan(xy, vertices, cumulative, closed):
    """Arc (m) of the nearest point of the plan to each position (k, 2)."""
    best = np.full(xy.shape[0], np.inf)
    arc = np.zeros(xy.shape[0])
    n = len(cumulative) - 1
    for i in range(n):
        a = vertices[i]
        b = vertices[(i + 1) % len(vertices)] if closed else vertices[i + 1]
        d = b - a
        length = float(np.hypot(*d))
        u = np.clip(((xy - a) @ d) / (length * length), 0.0, 1.0)
        dist = np.hypot(*(xy - (a + u[:, None] * d)).T)
        better = dist < best
        best[better] = dist[better]
        arc[better] = cumulative[i] + u[better] * length
    return arc


def plan_nominal(xy, sc, path, cumulative, length, dt):
    """The plan's velocity (m/s, (k, 2)) at the look-ahead point of the watched vehicle's
    positions ``xy`` (its nearest point on the plan plus ``feedforward_lookahead``), through the
    plan channel's lag τ_n and low-pass τ_v (docs/detection.md, D13; the segment's own velocity,
    without the channel's averaging window)."""
    from scipy.signal import lfilter

    from formation_dfd.guidance.laws import plan_velocity_table

    vertices = np.asarray(path.vertices, float)
    table = plan_velocity_table(vertices, path.closed, sc.trajectory.speed)
    ahead = arcs_on_plan(xy, vertices, cumulative, path.closed) + sc.guidance.feedforward_lookahead
    ahead = ahead % length if path.closed else np.minimum(ahead, length - 1e-9)
    segment = np.clip(np.searchsorted(cumulative, ahead, side="right") - 1, 0, len(table) - 1)
    nominal = table[segment]
    for tau in (sc.detection.plan_lag, sc.detection.plan_filter):
        e = math.exp(-dt / tau)
        nominal = lfilter([1.0 - e], [1.0, -e], nominal, axis=0)
    return nominal


def components(r, n):
    """The residue's components (m) along the plan's direction n and across it, each as the
    first axis of an (k, 2) array whose second is zero (a one-axis GLR)."""
    u = n / np.maximum(np.hypot(n[:, 0], n[:, 1]), 1e-9)[:, None]
    along, cross = np.zeros_like(r), np.zeros_like(r)
    along[:, 0] = r[:, 0] * u[:, 0] + r[:, 1] * u[:, 1]
    cross[:, 0] = -r[:, 0] * u[:, 1] + r[:, 1] * u[:, 0]
    return along, cross


def fly(params):
    """One run: per pair its residue, signature, the watched vehicle's velocity, the plan's
    nominal velocity for it and its zone."""
    from scipy.signal import lfilter

    from formation_dfd.campaigns.spec import flight_scenario
    from formation_dfd.onboard.evaluation import acceleration_signature
    from formation_dfd.onboard.plan_check import corner_arcs
    from formation_dfd.scenarios.schema import load_scenario
    from formation_dfd.simulation.detector_tables import build_detectors
    from formation_dfd.simulation.engine import simulate

    base = load_scenario("paper")
    sc = flight_scenario(base, recovery=False, faults=params["faults"]).override(
        record_interval=base.dt
    )
    with np.errstate(all="ignore"):
        res = simulate(sc, seed=params["seed"])
    tr, dt = res.traces, sc.dt
    tables = build_detectors(sc, sc.formation_graph())
    path = sc.path()
    vertices = np.asarray(path.vertices, float)
    cumulative = np.asarray(path.cumulative, float)
    corners, length = corner_arcs(path), float(cumulative[-1])
    steps = round(sc.detection.glr_horizon / dt)
    e = math.exp(-dt / VELOCITY_TAU_S)
    pairs = {}
    _, n, slots = tr.watched.shape
    for v in range(n):
        for m in range(slots):
            watched = tr.watched[:, v, m]
            for j in np.unique(watched[watched >= 0]):
                j = int(j)
                row = int(tables.design_of[v, tables.vclass[j]])
                xy = tr.state[:, j, :2].astype(float)
                vel = np.zeros_like(xy)
                vel[1:] = np.diff(xy, axis=0) / dt
                pairs[(v + 1, j + 1)] = {
                    "r": np.where((watched == j)[:, None], tr.residue[:, v, m, :], np.nan),
                    "g": acceleration_signature(tables.chains[row], steps, dt),
                    "v": lfilter([1.0 - e], [1.0, -e], vel, axis=0),
                    "n": plan_nominal(xy, sc, path, cumulative, length, dt),
                    "zone": corner_zone(
                        arcs_on_plan(xy, vertices, cumulative, path.closed), corners, length
                    ),
                }
    return {"t": res.time, "pairs": pairs, "faults": params["faults"]}


def statistics(run, beta):
    """Per pair: the plain, projected, bias-free, along- and cross-track G."""
    out = {}
    for p, x in run["pairs"].items():
        b, b_plan = beta[p]
        along, cross = components(x["r"] - b_plan * x["n"], x["n"])
        out[p] = {
            "plain": glr(x["r"], x["g"], 0),
            "projected": glr(x["r"], x["g"], BIAS_WINDOW),
            "free": glr(x["r"] - b * x["v"], x["g"], 0),
            "along": glr(along, x["g"], 0),
            "cross": glr(cross, x["g"], 0),
            "zone": x["zone"],
        }
    return out


def fly_and_fit_beta(params):
    """A calibration run's β sums per pair (straight legs, from ARMED_S) and its peaks."""
    run = fly(params)
    armed = run["t"] >= ARMED_S
    sums = {}
    for p, x in run["pairs"].items():
        ok = armed & ~x["zone"] & np.isfinite(x["r"]).all(axis=1)
        r, v, n = x["r"][ok], x["v"][ok], x["n"][ok]
        sums[p] = (
            float(np.sum(r * v)),
            float(np.sum(v**2)),
            float(np.sum(r * n)),
            float(np.sum(n**2)),
        )
    return params, sums


def peaks_of(params_beta):
    """A fault-free run's peaks per pair: plain and projected; bias-free, along- and
    cross-track on the legs and at corners apart."""
    params, beta = params_beta
    run = fly(params)
    armed = run["t"] >= ARMED_S
    out = {}
    for p, s in statistics(run, beta).items():
        z = s["zone"]
        out[p] = {
            "plain": float(np.nanmax(np.where(armed, s["plain"], 0.0))),
            "projected": float(np.nanmax(np.where(armed, s["projected"], 0.0))),
        }
        for key in ("free", "along", "cross"):
            out[p][f"{key}_leg"] = float(np.nanmax(np.where(armed & ~z, s[key], 0.0)))
            out[p][f"{key}_corner"] = float(np.nanmax(np.where(armed & z, s[key], 0.0)))
    return out


def traces_after(params_beta):
    """A hardover run: the faulty vehicle's watcher's statistics over the 10 s after onset."""
    params, beta = params_beta
    run = fly(params)
    fault = params["faults"][0]
    j, t0 = fault["vehicle"], fault["time"]
    sel = (run["t"] >= t0) & (run["t"] <= t0 + 10.0)
    p = (j + 1, j)
    s = statistics({"pairs": {p: run["pairs"][p]}}, beta)[p]
    return {
        "pair": p,
        "t": run["t"][sel] - t0,
        **{k: s[k][sel] for k in ("plain", "projected", "free", "along", "cross", "zone")},
    }


def main() -> None:
    from formation_dfd.campaigns.run_level import fit_run_level

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="30 + 30 fault-free runs, 24 hardovers")
    args = ap.parse_args()
    n_cal, n_val, n_hard = (30, 30, 24) if args.quick else (150, 150, 120)
    cal = [{"seed": 1_000_000 + i, "faults": []} for i in range(n_cal)]
    val = [{"seed": i, "faults": []} for i in range(n_val)]
    hard = []
    for i in range(n_hard):
        rng = np.random.default_rng([20_000, 0, i])
        fault = {
            "vehicle": int(rng.integers(1, 9)),
            "motor": int(rng.integers(1, 5)),
            "time": round(float(rng.uniform(60.0, 240.0)), 2),
            "kind": "hardover",
            "effectiveness": 0.5,  # unused by a hardover; the campaigns' fault rows carry it
        }
        hard.append({"seed": 10_000 + i, "faults": [fault]})
    with Pool(2) as pool:
        fitted = pool.map(fly_and_fit_beta, cal, chunksize=2)
        num: dict = {}
        for _, sums in fitted:
            for p, terms in sums.items():
                acc = num.setdefault(p, np.zeros(4))
                acc += terms
        beta = {p: (a[0] / a[1], a[2] / a[3]) for p, a in num.items()}
        for k, name in enumerate(("velocity", "plan")):
            fitted_beta = {f"{w}->{j}": round(float(b[k]), 4) for (w, j), b in sorted(beta.items())}
            print(f"beta on the {name} (s):", fitted_beta)
        peaks = pool.map(peaks_of, [(p, beta) for p in cal + val], chunksize=2)
        after = pool.map(traces_after, [(p, beta) for p in hard], chunksize=2)
    pairs = sorted(peaks[0])
    table = {k: np.array([[run[p][k] for p in pairs] for run in peaks]) for k in peaks[0][pairs[0]]}

    def thresholds(kind, rate):
        fit = fit_run_level(table[kind][:n_cal], rate)
        return dict(zip(pairs, fit.factor * fit.scales_m, strict=True))

    def false_alarms(limits):
        hits = np.zeros(n_val, dtype=bool)
        for kind, j_th in limits:
            hits |= (table[kind][n_cal:] > np.array([j_th[p] for p in pairs])).any(axis=1)
        return int(hits.sum())

    def delays(crossed):
        out = []
        for a in after:
            hit = np.flatnonzero(crossed(a))
            out.append(float(a["t"][hit[0]]) if hit.size else math.inf)
        return np.array(out)

    j_plain, j_proj = thresholds("plain", RATE), thresholds("projected", RATE)
    j_leg, j_corner = thresholds("free_leg", RATE / 2), thresholds("free_corner", RATE / 2)
    h_plain = thresholds("plain", RATE / 2)
    h_leg, h_corner = thresholds("free_leg", RATE / 4), thresholds("free_corner", RATE / 4)

    def zoned(a, key, leg, corner):
        return a[key] >= np.where(a["zone"], corner[a["pair"]], leg[a["pair"]])

    def free_crossed(a, leg, corner):
        return zoned(a, "free", leg, corner)

    free_limits = [("free_leg", j_leg), ("free_corner", j_corner)]
    al, ac = thresholds("along_leg", RATE / 2), thresholds("along_corner", RATE / 2)
    hl, hc = thresholds("along_leg", RATE / 4), thresholds("along_corner", RATE / 4)
    third = thresholds("plain", RATE / 3)
    sixth = {
        k: thresholds(k, RATE / 6)
        for k in ("along_leg", "along_corner", "cross_leg", "cross_corner")
    }
    both_limits = [("plain", h_plain), ("free_leg", h_leg), ("free_corner", h_corner)]
    rows = [
        (
            "plain GLR (what paper flies)",
            false_alarms([("plain", j_plain)]),
            delays(lambda a: a["plain"] >= j_plain[a["pair"]]),
        ),
        (
            "constant projected out (2 s)",
            false_alarms([("projected", j_proj)]),
            delays(lambda a: a["projected"] >= j_proj[a["pair"]]),
        ),
        (
            "bias-free, corner-scheduled",
            false_alarms(free_limits),
            delays(lambda a: free_crossed(a, j_leg, j_corner)),
        ),
        (
            "both in parallel",
            false_alarms(both_limits),
            delays(lambda a: (a["plain"] >= h_plain[a["pair"]]) | free_crossed(a, h_leg, h_corner)),
        ),
        (
            "along-track (bias from the plan)",
            false_alarms([("along_leg", al), ("along_corner", ac)]),
            delays(lambda a: zoned(a, "along", al, ac)),
        ),
        (
            "plain + along-track",
            false_alarms([("plain", h_plain), ("along_leg", hl), ("along_corner", hc)]),
            delays(lambda a: (a["plain"] >= h_plain[a["pair"]]) | zoned(a, "along", hl, hc)),
        ),
        (
            "plain + along + cross",
            false_alarms([("plain", third), *sixth.items()]),
            delays(
                lambda a: (
                    (a["plain"] >= third[a["pair"]])
                    | zoned(a, "along", sixth["along_leg"], sixth["along_corner"])
                    | zoned(a, "cross", sixth["cross_leg"], sixth["cross_corner"])
                )
            ),
        ),
    ]
    for key in ("along", "cross"):
        for zone in ("leg", "corner"):
            limits = thresholds(f"{key}_{zone}", RATE / 4)
            print(f"{key}-track J_th on the {zone}s at a quarter of the rate (m):", _named(limits))
    print("plain J_th at half the rate (m):", _named(h_plain))
    print(f"{n_cal} calibration, {n_val} validation fault-free runs; {n_hard} hardovers")
    print(f"{'evaluation':32s} {'false alarms':>13s}  hardover median / p90 / worst (s)")
    for name, fa, d in rows:
        found = np.isfinite(d)
        worst = np.max(d[found]) if found.any() else math.nan
        print(
            f"{name:32s} {fa:>6d} of {n_val:<4d}  {np.median(d):.2f} / "
            f"{np.percentile(d, 90):.2f} / {worst:.2f} ({found.sum()} of {len(d)} found)"
        )


def _named(limits):
    return {f"{w}->{j}": round(float(v), 3) for (w, j), v in sorted(limits.items())}


if __name__ == "__main__":
    main()
