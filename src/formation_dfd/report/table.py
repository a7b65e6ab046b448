"""The side-by-side table of ``formation-dfd paper``: the paper's figures, ours, the verdict.

Every row quotes the paper where it gives a number (:data:`PAPER_VALUES`, each with where it
says so) and says "the paper gives none" where it does not, rather than invent one. Verdicts:

``matches``
    the same value (a count, a vehicle), or a number within :data:`MATCH_TOLERANCE` of the
    paper's, or the paper's qualitative claim holds;
``better`` / ``worse``
    only where smaller is unambiguously better (a detection delay);
``differs``
    a different number from a different problem (γ, thresholds), with the reason in the note;
``not comparable``
    a parameter of the same name that plays another part in our formulation (the slack LMI's
    μ), so that no difference of the two numbers means anything;
``paper gives none``
    ours alone.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

__all__ = [
    "MATCH_TOLERANCE",
    "PAPER_VALUES",
    "VERDICTS",
    "build_table",
    "table_markdown",
]

VERDICTS = ("matches", "better", "worse", "differs", "not comparable", "paper gives none")

# Relative difference within which an identified (ω, ξ) is said to match the paper's: half the
# ±20 % the paper's own design box allows for the fleet's spread (Sec. IV).
MATCH_TOLERANCE = 0.10

# The paper's numbers (Sec. IV and its figures; ../shared/reference/paper-notes.md section 3).
PAPER_VALUES: dict[str, Any] = {
    "gamma": {"value": 0.8, "where": "Sec. IV"},
    "mu": {"value": 1.0, "where": "Sec. IV"},
    "window_s": {"value": 1.0, "where": "Sec. IV"},
    "thresholds_m": {
        "value": {"3": 0.12, "4": 0.12, "5": 0.12, "6": 0.125, "7": 0.125, "8": 0.13, "9": 0.13},
        "where": "Sec. IV",
    },
    "detection_delay_s": {"value": {"2": 4.0, "6": 9.0}, "where": "Fig. 6"},
    "detected_by": {"value": {"2": 3, "6": 7}, "where": "Fig. 6"},
    "corner_false_alarms": {"value": 0, "where": "Fig. 6 (t = 100 s)"},
    "quiet_false_alarms": {"value": 0, "where": "Sec. IV, item 3"},
    "follows_after_recovery": {"value": {"3": [1], "7": [5]}, "where": "Fig. 7"},
    "identified": {
        "value": {
            "1": [0.65, 0.32],
            "2": [0.35, 0.80],
            "3": [0.35, 0.80],
            "4": [0.39, 0.89],
            "5": [0.33, 0.90],
            "6": [0.33, 0.90],
            "7": [0.35, 1.00],
            "8": [0.35, 1.00],
            "9": [0.33, 1.00],
        },
        "where": "Sec. IV",
    },
}

_DESIGN_DOC = "docs/design.md"
# The identification cases each row quotes (formation_dfd.identification.CASES): the paper's
# own setting (A4 as printed, ideal sensors), the same with Table 1's noise, and the plan-law
# fit the design's membership check uses (decision I4).
_PRINTED_FIT = "printed_ideal"
_PRINTED_NOISY_FIT = "printed_noisy"
_PLAN_FIT = "plan_equivalent_noisy"


def _g(x: float | None, digits: int = 3) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "—"
    return f"{x:.{digits}g}"


def _row(
    group: str,
    quantity: str,
    paper: str,
    ours: str,
    difference: str,
    verdict: str,
    note: str,
    paper_value: Any = None,
    our_value: Any = None,
) -> dict[str, Any]:
    if verdict not in VERDICTS:
        raise ValueError(f"unknown verdict {verdict!r}")
    return {
        "group": group,
        "quantity": quantity,
        "paper": paper,
        "ours": ours,
        "difference": difference,
        "verdict": verdict,
        "note": note,
        "paper_value": paper_value,
        "our_value": our_value,
    }


def _design_rows(design: Mapping[str, Any]) -> list[dict[str, Any]]:
    rows = []
    pg = PAPER_VALUES["gamma"]["value"]
    printed = design["studies"].get("prop1_as_printed_mu1")
    if printed is not None:
        sol = printed[printed["chosen"]]
        rows.append(
            _row(
                "design (Prop. 1)",
                "γ, Prop. 1 as printed, paper's box, μ = 1",
                f"{pg:g}",
                f"{_g(sol['gamma'])} ({sol['status']})",
                f"{sol['gamma'] - pg:+.3g}",
                "differs",
                "Eq. (20) with w = [v_i1 − v_i2; α_i2] unscaled has infimum 0, not attained: the "
                "watcher measures the position itself (decision S2); the solver stops near 0. "
                f"γ = 0.8 cannot come from the printed data ({_DESIGN_DOC} §3).",
                pg,
                sol["gamma"],
            )
        )
    notes = {
        "followers": "The detectors' design: measurement noise σ_n in w gives the problem an "
        "optimum (S3), Luenberger structure (S4), σ_n and μ chosen for the smallest "
        "guaranteed-detectable fault (S6), certified on a 20 × 20 grid; a different w, so γ "
        "is not comparable with 0.8.",
        "leader": "The same formulation on the leader's own box (Sec. IV: ω = 0.65 rad/s, "
        "ξ = 0.32, ± 20 %): the leader's closed loop differs from the followers'.",
        "followers_type2": "An option (docs/detectability.md R5): the type-2 input filter "
        "follows a cruising neighbour without bias; not flown by default.",
    }
    for label, d in design["designs"].items():
        sol = d[d["chosen"]]
        settings = d["settings"]
        what = {
            "followers": "the followers' design (watchers of 2–8)",
            "leader": "the leader's design (watcher of 1), its own polytope",
            "followers_type2": "the type-2 followers' design (option)",
        }.get(label, label)
        rows.append(
            _row(
                "design (Prop. 1)",
                f"γ, {what}",
                f"{pg:g}" if label == "followers" else "gives none",
                f"{_g(sol['gamma'])} at μ = {sol['mu']:g}, σ_n = {settings['noise_m']:g} m",
                f"{sol['gamma'] - pg:+.3g}" if label == "followers" else "—",
                "differs" if label == "followers" else "paper gives none",
                notes.get(label, ""),
                pg if label == "followers" else None,
                sol["gamma"],
            )
        )
    fol = design["designs"]["followers"]
    mu = fol[fol["chosen"]]["mu"]
    pmu = PAPER_VALUES["mu"]["value"]
    rows.append(
        _row(
            "design (Prop. 1)",
            "μ, the slack LMI's scalar (two different LMIs), followers",
            f"{pmu:g} (Eq. (22): V scaled in −μ(V + Vᵀ) and in the column μVᵀ against −X)",
            f"{mu:g} (the multiplier G = [Vᵀ; μEᵀVᵀ], docs/design.md)",
            "—",
            "not comparable",
            "Both are the fixed scalar that makes a slack-variable LMI linear, in two different "
            "LMIs: Eq. (22)'s μ weighs the slack V against the Lyapunov matrix X (a Schur "
            "complement in μ²VᵀX⁻¹V), ours scales the slack's coupling of the state to its "
            "derivative. Ours is searched over a grid with σ_n (S6); the γ(μ) curve is in the "
            "figures.",
            pmu,
            mu,
        )
    )
    return rows


def _threshold_rows(checks: Mapping[str, Any]) -> list[dict[str, Any]]:
    rows = []
    # The paper's J_th are levels of the rms window: compare them with ours for the same
    # window, the analytic J_th the paper's chain flies (paper-original); `paper` evaluates by
    # the GLR (docs/detection.md D14), whose thresholds are levels of its G, not of an rms.
    ours = checks.get("paper_chain", {}).get("thresholds_m") or checks["thresholds_m"]
    paper = PAPER_VALUES["thresholds_m"]["value"]
    groups = (("3", "4", "5"), ("6", "7"), ("8", "9"))
    for vs in groups:
        p = paper[vs[0]]
        values = [ours[v] for v in vs if v in ours]
        o = max(values) if values else None
        rows.append(
            _row(
                "thresholds",
                f"J_th of watchers {', '.join(vs)}",
                f"{p:g} m",
                "—" if o is None else f"{o:.3f} m",
                "—" if o is None else f"{o - p:+.3f} m",
                "differs",
                "Ours from Eqs. (24)–(27) for our design (corner rms over the polytope plus the "
                "noise quantile; docs/detection.md D3), what the paper's chain flies "
                "(paper-original); the paper's values belong to its own observer. "
                "`formation-dfd run paper --thresholds paper` flies the paper's.",
                p,
                o,
            )
        )
    if "2" in ours:
        rows.append(
            _row(
                "thresholds",
                "J_th of watcher 2 (watches the leader)",
                "gives none",
                f"{ours['2']:.3f} m",
                "—",
                "paper gives none",
                "The leader's design has its own threshold (its polytope differs, Sec. IV).",
                None,
                ours["2"],
            )
        )
    pw = PAPER_VALUES["window_s"]["value"]
    w = checks["window_s"]
    rows.append(
        _row(
            "thresholds",
            "rms window τ",
            f"{pw:g} s",
            f"{w:g} s",
            f"{w - pw:+g} s",
            "matches" if math.isclose(w, pw) else "differs",
            "",
            pw,
            w,
        )
    )
    return rows


def _none_row(quantity: str, count: int, note: str = "", paper_says_none: bool = True) -> dict:
    """A count of alarms where the paper says there are none (or says nothing)."""
    return _row(
        "detection",
        quantity,
        "none" if paper_says_none else "gives none",
        "none" if count == 0 else str(count),
        "—",
        ("matches" if count == 0 else "worse") if paper_says_none else "paper gives none",
        note,
        0 if paper_says_none else None,
        count,
    )


def _delay_rows(
    detections: Mapping[str, Any], fault_time_s: float, chain: str = ""
) -> list[dict[str, Any]]:
    """Per faulty vehicle of the paper, its detection's delay beside the paper's; ``chain``
    names the detection chain when it is not ours (the paper's own, ``paper-original``)."""
    rows = []
    delays = PAPER_VALUES["detection_delay_s"]["value"]
    by = PAPER_VALUES["detected_by"]["value"]
    for v, p in delays.items():
        quantity = f"delay of the detection of vehicle {v}'s hardover{chain}"
        det = detections.get(v)
        if det is None:
            row = _row("detection", quantity, f"{p:g} s (by {by[v]})", "not detected", "—",
                       "worse", "", p, None)  # fmt: skip
            rows.append(row)
            continue
        d = det["delay_s"]
        same = det["detected_by"] == by[v]
        note = (
            f"After t_f = {fault_time_s:g} s, both faults at once, one motor at its maximum force."
            if not chain
            else "The same flight and seed with the paper's chain and rule: the own position "
            "estimate read with its GPS correction steps and the analytic J_th of Eqs. "
            "(24)-(27) (docs/detection.md, D10)."
        )
        rows.append(
            _row(
                "detection",
                quantity,
                f"{p:g} s (by {by[v]})",
                f"{d:.2f} s (by {det['detected_by']})",
                f"{d - p:+.2f} s",
                ("better" if d < p else "worse" if d > p else "matches") if same else "differs",
                note + ("" if same else " Detected by another vehicle than the paper's."),
                p,
                d,
            )
        )
    return rows


def _detection_rows(checks: Mapping[str, Any]) -> list[dict[str, Any]]:
    rows = _delay_rows(checks["detections"], checks["fault_time_s"])
    chain = checks.get("paper_chain")
    if chain is not None:
        rows += _delay_rows(
            chain["detections"], checks["fault_time_s"], f", paper's chain ({chain['scenario']})"
        )
    lo, hi = checks["corner_window_s"]
    tf, tau = checks["fault_time_s"], checks["window_s"]
    rows += [
        _none_row(
            f"false alarms at the corner (healthy watchers, {lo:g}–{hi:g} s)",
            len(checks["corner_alarms_by_healthy"]),
            "The corner changes the watched vehicle's input abruptly (docs/detection.md D1).",
        ),
        _none_row(
            f"alarms by vehicles 4, 5, 8, 9 over [t_f, t_f + τ) = [{tf:g}, {tf + tau:g}) s",
            len(checks["quiet_alarms_in_window"]),
        ),
        _none_row(
            "alarms by vehicles 4, 5, 8, 9 over the whole run",
            len(checks["quiet_alarms_whole_run"]),
            paper_says_none=False,
        ),
    ]
    counts = checks["alarm_counts"]
    rows.append(
        _row(
            "detection",
            "alarms raised by the faulty vehicles about healthy predecessors",
            "gives none",
            str(counts.get("faulty_watcher", 0)),
            "—",
            "paper gives none",
            "A faulty vehicle's own detectors see its neighbours move relative to it; they "
            "are counted apart (cause faulty_watcher), not as false alarms of the team.",
            None,
            counts.get("faulty_watcher", 0),
        )
    )
    return rows


def _recovery_rows(checks: Mapping[str, Any], spacing_m: float) -> list[dict[str, Any]]:
    rows = []
    links = checks["links_at_end"]
    for v, p in PAPER_VALUES["follows_after_recovery"]["value"].items():
        o = links.get(v, [])
        rows.append(
            _row(
                "recovery",
                f"vehicle {v} follows, after the recovery",
                ", ".join(map(str, p)),
                ", ".join(map(str, o)) or "nobody",
                "—",
                "matches" if list(o) == list(p) else "differs",
                "Re-linked past the detected vehicle to its predecessor (Fig. 5).",
                p,
                o,
            )
        )
    sp = checks["spacing_error_m"]
    worst = {t: max(v.values()) for t, v in sp.items()}
    t1, t2 = sorted(worst, key=float)
    closes = worst[t2] < worst[t1] and worst[t2] < MATCH_TOLERANCE * spacing_m
    detail = {t: ", ".join(f"{k}: {x:.2f}" for k, x in sorted(v.items())) for t, v in sp.items()}
    rows.append(
        _row(
            "recovery",
            f"spacing error at t = {t1} s (worst healthy vehicle)",
            "larger than ρ* (Fig. 8), no number",
            f"{worst[t1]:.2f} m",
            "—",
            "paper gives none",
            f"Per vehicle (m): {detail[t1]}.",
            None,
            worst[t1],
        )
    )
    rows.append(
        _row(
            "recovery",
            f"spacing error at t = {t2} s (worst healthy vehicle)",
            "near ρ* again (Fig. 8), no number",
            f"{worst[t2]:.2f} m",
            "—",
            "matches" if closes else "differs",
            f"Per vehicle (m): {detail[t2]}. The claim holds if the error has shrunk since "
            f"t = {t1} s and is under {MATCH_TOLERANCE:.0%} of the spacing ρ* = "
            f"{spacing_m:g} m.",
            None,
            worst[t2],
        )
    )
    return rows


def _fit_text(fit: Mapping[str, Any] | None, key: str) -> str:
    if fit is None:
        return "—"
    if fit.get("at_bound"):
        return "fit at its bound (no fit)"
    return f"{fit[key]:.3f}"


def _identification_rows(identification: Mapping[str, Any]) -> list[dict[str, Any]]:
    cases = identification["cases"]
    fits = {
        case: {int(f["vehicle"]): f for f in cases[case]["vehicles"]}
        for case in (_PRINTED_FIT, _PRINTED_NOISY_FIT, _PLAN_FIT)
        if case in cases
    }
    rows = []
    for v, (pw, pz) in PAPER_VALUES["identified"]["value"].items():
        f = fits[_PRINTED_FIT].get(int(v))
        if f is None:
            continue
        for name, key, p in (("ω", "omega", pw), ("ξ", "xi", pz)):
            o = f[key]
            rel = (o - p) / p
            unit = " rad/s" if name == "ω" else ""
            noisy = _fit_text(fits.get(_PRINTED_NOISY_FIT, {}).get(int(v)), key)
            plan = _fit_text(fits.get(_PLAN_FIT, {}).get(int(v)), key)
            rows.append(
                _row(
                    "identification (Eq. (1))",
                    f"{name} of vehicle {v}",
                    f"{p:g}{unit}",
                    f"{o:.3f}{unit}",
                    f"{rel:+.1%}",
                    "matches" if abs(rel) <= MATCH_TOLERANCE else "differs",
                    "Printed-law fit: Eq. (A4) as printed (the paper's setting), target input, "
                    f"ideal sensors. With Table 1's noise: {noisy}. Plan-law fit (the scenario "
                    f"as flown, plan-equivalent input, decision I4; the detectors' polytope "
                    f"check): {plan}.",
                    p,
                    o,
                )
            )
    return rows


def _first_order_rows(first_order: Mapping[str, Any]) -> list[dict[str, Any]]:
    return [
        _row(
            "first-order example (Sec. III.A)",
            "threshold J_th = 2 ē ‖H‖∞ (Eq. (11))",
            "gives none",
            f"{first_order['threshold']:.4g}",
            "—",
            "paper gives none",
            "The paper gives no numbers for this example; ours: a* = 1, L_o = 2, τ_f = 5 s, "
            "τ = 1 s, ē = 0.1 (docs/detectability.md).",
            None,
            first_order["threshold"],
        ),
        _row(
            "first-order example (Sec. III.A)",
            "smallest guaranteed-detectable step fault (Eq. (11))",
            "gives none",
            f"{first_order['min_detectable_fault']:.4g}",
            "—",
            "paper gives none",
            "",
            None,
            first_order["min_detectable_fault"],
        ),
    ]


RULE_NAMES = {
    "rms": "rms window (the paper's rule, Sec. III.C)",
    "cusum": "CUSUM of the residue's energy",
    "glr": "GLR of a step in acceleration",
}


def _rules_rows(rules: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Per evaluation rule, its delays and false alarms on the same runs (``rules.json`` of
    ``formation-dfd rules``): a Monte Carlo measure the paper, which flies one run, gives none."""
    st, runs = rules["settings"], rules["runs"]
    kinds = list(st["kinds"])
    first = kinds[0]
    rows = []
    for rule, d in rules["rules"].items():
        fa = d["false_alarm"]
        lo, hi = fa["interval"]
        x = d["delay"].get(first) or {}
        if x.get("median_s") is None:
            ours = f"{x.get('found', 0)} of {x.get('runs', 0)} found"
        else:
            ours = (
                f"{x['median_s']:.2f} / {x['p90_s']:.2f} / {x['worst_s']:.2f} s "
                f"({x['found']} of {x['runs']} found)"
            )
        others = []
        for kind in kinds[1:]:
            y = d["delay"].get(kind)
            if y:
                median = "" if y["median_s"] is None else f", median {y['median_s']:.2f} s"
                others.append(f"{kind.replace('_', ' ')} {y['found']} of {y['runs']}{median}")
        if others:
            others[0] = others[0][0].upper() + others[0][1:]
        note = (
            f"Thresholds at {st['rate']:g} false alarms per run from {runs['calibration']} "
            f"fault-free runs; {fa['k']} of {fa['n']} validation runs false-alarmed "
            f"[{100 * lo:.3g}, {100 * hi:.3g}] %. "
            + ("; ".join(others) + " (within " + f"{st['horizon_s']:g} s). " if others else "")
            + ("Fastest of the rules at this rate. " if rules["fastest"]["rule"] == rule else "")
            + "The acceleration channel alone: the plan channel, which finds the losses in "
            "the loop, is the same for every rule (docs/detection.md, D13, D14)."
        )
        rows.append(
            _row(
                "evaluation rules on the same runs (Monte Carlo)",
                f"{RULE_NAMES.get(rule, rule)}: {first.replace('_', ' ')} delay, median / p90 "
                "/ worst",
                "gives none (one run)",
                ours,
                "—",
                "paper gives none",
                note.strip(),
                None,
                x.get("median_s"),
            )
        )
    return rows


def build_table(
    *,
    design: Mapping[str, Any],
    identification: Mapping[str, Any],
    checks: Mapping[str, Any],
    first_order: Mapping[str, Any],
    spacing_m: float = 1.0,
    rules: Mapping[str, Any] | None = None,
) -> list[dict[str, Any]]:
    """The table's rows from the stages' JSON outputs.

    Parameters
    ----------
    design : dict
        ``design.json`` of ``formation-dfd design``.
    identification : dict
        ``identification.json`` of ``formation-dfd identify``.
    checks : dict
        :func:`formation_dfd.report.stages.paper_checks` of the experiment.
    first_order : dict
        ``first_order.json`` of ``formation-dfd first-order``.
    spacing_m : float
        The formation's spacing ρ*, m (the paper's: 1 m).
    rules : dict, optional
        ``rules.json`` of ``formation-dfd rules`` (``paper --rules``): a row per evaluation
        rule, its delays and false alarms on the same runs.

    Returns
    -------
    list of dict
        Rows with string cells ``group``, ``quantity``, ``paper``, ``ours``, ``difference``,
        ``verdict``, ``note`` and the numbers behind them, ``paper_value``, ``our_value``.
    """
    return [
        *_design_rows(design),
        *_threshold_rows(checks),
        *_detection_rows(checks),
        *_recovery_rows(checks, spacing_m),
        *_identification_rows(identification),
        *_first_order_rows(first_order),
        *(_rules_rows(rules) if rules is not None else []),
    ]


def table_markdown(rows: Sequence[Mapping[str, Any]]) -> str:
    """The rows as Markdown: one table per group, the notes as a column."""
    out = ["# The paper's results and ours, side by side", ""]
    group = None
    for r in rows:
        if r["group"] != group:
            group = r["group"]
            out += [
                "",
                f"## {group}",
                "",
                "| quantity | paper | ours | difference | verdict | note |",
                "| --- | --- | --- | --- | --- | --- |",
            ]
        cells = [r[k] for k in ("quantity", "paper", "ours", "difference", "verdict", "note")]
        out.append("| " + " | ".join(str(c).replace("|", "\\|") for c in cells) + " |")
    return "\n".join(out) + "\n"
