"""The figures of a comparison of evaluation rules (``formation-dfd rules``).

Drawn from the comparison's document
(:func:`~formation_dfd.campaigns.rule_comparison.compare_rule_runs`) with Matplotlib's Agg
canvas: the ROC per fault kind (median delay and the share found against the false-alarm rate
per run, over a grid of threshold factors), and the delays of every fault at each rule's
calibrated thresholds.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from formation_dfd.plots.canvas import new_figure, save_png

__all__ = ["plot_rule_delays", "plot_rule_roc"]

# Okabe-Ito: one colour and one marker per rule, so the curves part in grey print too.
STYLE = {
    "rms": ("#0072B2", "o", "rms window (paper)"),
    "cusum": ("#D55E00", "s", "CUSUM of the energy"),
    "glr": ("#009E73", "^", "GLR, step in acceleration"),
}
KIND_TITLES = {
    "hardover": "hardover",
    "motor_off": "motor off",
    "loss_of_effectiveness": "loss of effectiveness",
}


def _rate_axis(values: list[float], n: int) -> list[float]:
    """False-alarm rates on a log axis: a rate of 0 drawn at half of 1/n (left of the
    smallest rate the validation runs can show), marked as such by the axis label."""
    floor = 0.5 / max(n, 1)
    return [v if v and v > 0 else floor for v in values]


def plot_rule_roc(doc: Mapping[str, Any], path: Path | str) -> Path:
    """Per fault kind: the median delay against the false-alarm rate per run, one curve per
    rule over the threshold factors; the calibrated thresholds (target rate) as a star, and
    the target rate as a dotted line. A factor where not every fault was found is drawn open,
    with the share found beside it."""
    kinds = list(doc["settings"]["kinds"])
    fig = new_figure(4.3 * len(kinds) + 0.4, 4.4)
    axes = fig.subplots(1, len(kinds), squeeze=False).ravel()
    n_val = doc["runs"]["validation"]
    target = doc["settings"]["rate"]
    for ax, kind in zip(axes, kinds, strict=True):
        for rule, d in doc["rules"].items():
            colour, marker, label = STYLE[rule]
            pts = [p for p in d["roc"] if kind in p["delay"]]
            fa = _rate_axis([p["false_alarm"]["rate"] for p in pts], n_val)
            med = [p["delay"][kind]["median_s"] for p in pts]
            full = [p["delay"][kind]["found"] == p["delay"][kind]["runs"] for p in pts]
            xs = [x for x, m in zip(fa, med, strict=True) if m is not None]
            ys = [m for m in med if m is not None]
            ax.plot(xs, ys, "-", color=colour, lw=1.3, alpha=0.8, label=label)
            for x, y, ok in zip(fa, med, full, strict=True):
                if y is None:
                    continue
                ax.plot(x, y, marker, ms=5, color=colour, mfc=colour if ok else "white")
            chosen = d["delay"].get(kind, {})
            if chosen.get("median_s") is not None:
                x = _rate_axis([d["false_alarm"]["rate"]], n_val)[0]
                ax.plot(x, chosen["median_s"], "*", ms=14, color=colour, mec="black", mew=0.6)
        ax.axvline(target, color="0.4", ls=":", lw=1.0)
        ax.set_xscale("log")
        ax.set_xlim(min(0.5 * target, 0.25 / max(n_val, 1)), 1.5)
        zero = 0.5 / max(n_val, 1)
        ax.annotate(f"0 of {n_val}", (zero, 1.0), xycoords=("data", "axes fraction"),
                    xytext=(0, -3), textcoords="offset points", ha="center", va="top",
                    fontsize=7, color="0.3")  # fmt: skip
        useful = [
            p["delay"].get(kind, {}).get("found")
            for d in doc["rules"].values()
            for p in d["roc"]
            if p["false_alarm"]["k"] < p["false_alarm"]["n"]
        ]
        if not any(useful):
            ax.text(
                0.5,
                0.5,
                "no rule finds it on this channel\nwithout false alarms in every run",
                transform=ax.transAxes,
                ha="center",
                va="center",
                fontsize=8,
                color="0.3",
            )
        ax.set_title(KIND_TITLES.get(kind, kind), fontsize=10)
        ax.set_xlabel("false alarms per run")
        ax.set_ylabel("median delay after the onset (s)")
        ax.grid(color="0.9", lw=0.6, which="both")
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], color=c, marker=m, label=lab) for c, m, lab in STYLE.values()]
    handles += [
        Line2D([], [], ls="none", marker="*", ms=12, color="0.5", mec="black", label="calibrated"),
        Line2D([], [], ls="none", marker="o", mfc="white", color="0.5", label="not all found"),
        Line2D([], [], ls=":", color="0.4", label=f"target {target:g} per run"),
    ]
    fig.legend(handles=handles, loc="outside lower center", ncol=6, fontsize=8, frameon=False)
    fig.suptitle(
        "Evaluation rules on the same residues: median delay against false alarms per run "
        f"({n_val} validation runs, a rate of 0 drawn at {0.5 / max(n_val, 1):.2g}; "
        f"{doc['runs']['faulty']} faulty runs)",
        fontsize=10,
    )
    return save_png(fig, path)


def plot_rule_delays(doc: Mapping[str, Any], path: Path | str) -> Path:
    """Every fault's delay at each rule's calibrated thresholds, per fault kind (points, with
    the median as a bar); the faults not found within the horizon counted under each rule."""
    kinds = list(doc["settings"]["kinds"])
    rules = list(doc["rules"])
    fig = new_figure(4.0 * len(kinds) + 0.4, 4.2)
    axes = fig.subplots(1, len(kinds), squeeze=False).ravel()
    rng = np.random.default_rng(0)  # jitter only: the same picture every time
    horizon = doc["settings"]["horizon_s"]
    for ax, kind in zip(axes, kinds, strict=True):
        for i, rule in enumerate(rules):
            colour, marker, _ = STYLE[rule]
            d = doc["rules"][rule]["delay"].get(kind)
            if not d:
                continue
            x = np.asarray(d["delays_s"], dtype=float)
            ax.plot(i + rng.uniform(-0.18, 0.18, x.size), x, marker, ms=3.5, color=colour,
                    alpha=0.6, ls="none")  # fmt: skip
            if d["median_s"] is not None:
                ax.plot([i - 0.3, i + 0.3], [d["median_s"]] * 2, color="black", lw=1.6)
                ax.annotate(f"{d['median_s']:.2f} s", (i + 0.32, d["median_s"]), fontsize=7,
                            va="center")  # fmt: skip
            missed = d["runs"] - d["found"]
            ax.annotate(f"{d['found']}/{d['runs']}" + (f"\n{missed} missed" if missed else ""),
                        (i, 1.0), xycoords=("data", "axes fraction"), xytext=(0, 3),
                        textcoords="offset points", ha="center", va="bottom",
                        fontsize=7)  # fmt: skip
        ax.set_xticks(range(len(rules)), [r for r in rules])
        ax.set_xlim(-0.6, len(rules) - 0.1)
        found = [
            x for r in rules for x in doc["rules"][r]["delay"].get(kind, {}).get("delays_s", [])
        ]
        ax.set_ylim(0, min(horizon, max(1.0, 1.15 * max(found))) if found else horizon)
        if not found:
            ax.text(
                0.5,
                0.5,
                f"no rule finds it within {horizon:g} s\non this channel",
                transform=ax.transAxes,
                ha="center",
                va="center",
                fontsize=8,
                color="0.3",
            )
        ax.set_title(KIND_TITLES.get(kind, kind), fontsize=10, pad=24)
        ax.set_ylabel("delay after the onset (s)")
        ax.grid(color="0.9", lw=0.6, axis="y")
    fig.suptitle(
        f"Delays at each rule's thresholds for {doc['settings']['rate']:g} false alarms per run "
        f"(faults found within {horizon:g} s)",
        fontsize=11,
    )
    return save_png(fig, path)
