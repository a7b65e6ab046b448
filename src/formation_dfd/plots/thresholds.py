"""The figure of a threshold calibration (``formation-dfd thresholds``): per watched pair, the
fault-free rms peaks of every seed against the calibrated, analytic and paper's J_th, and the
minimum detectable fault each implies (Eq. (27)).

Draws a thresholds document (:func:`formation_dfd.campaigns.calibration.thresholds_document`)
and its per-seed peaks with Matplotlib's Agg canvas; no pyplot state is touched.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from formation_dfd.plots.canvas import new_figure, save_png

__all__ = ["plot_thresholds"]

# Okabe-Ito, colour-blind safe; the threshold sources keep one colour each.
CALIBRATED = "#0072B2"
ANALYTIC = "#D55E00"
PAPER = "#000000"
PEAKS = "#7F7F7F"
ROLE_TITLES = {
    "followed": "followed at t = 0 (k − 1 in a string)",
    "watched": "watched, not followed",
    "recovery": "a recovery's new pairs (k − 2 in a string)",
}


def plot_thresholds(
    document: Mapping[str, Any],
    peaks: Mapping[tuple[int, int], Sequence[float]],
    path: Path | str,
) -> Path:
    """Write the calibration figure as PNG.

    Parameters
    ----------
    document : mapping
        A thresholds document: ``pairs`` with watcher, watched, role, threshold_m,
        analytic_threshold_m, paper_threshold_m and the three D_min (m/s²).
    peaks : mapping
        (watcher, watched) -> the per-seed fault-free peaks, m (NaN: not watched).
    path : path
        The PNG to write.
    """
    pairs = list(document["pairs"])
    roles = [r for r in ROLE_TITLES if any(p["role"] == r for p in pairs)]
    # One group of columns per role, a gap of one column between groups.
    xs, groups, x = [], [], 0.0
    for role in roles:
        members = [p for p in pairs if p["role"] == role]
        groups.append((role, x, x + len(members) - 1))
        for p in members:
            xs.append((x, p))
            x += 1.0
        x += 1.0
    width = max(6.5, 1.2 + 0.55 * len(pairs))
    fig = new_figure(width, 6.4)
    top, bottom = fig.subplots(2, 1, sharex=True, height_ratios=(2.2, 1.0))
    rng = np.random.default_rng(0)  # the jitter only: the same figure every time
    half = 0.32
    lines = (  # (key, colour, width, dash, legend)
        ("threshold_m", CALIBRATED, 2.6, "solid", f"calibrated J_th ({_rule(document)})"),
        (
            "analytic_threshold_m",
            ANALYTIC,
            1.8,
            (0, (4, 2)),
            "analytic J_th of the design (Eqs. (24)-(27))",
        ),
        (
            "paper_threshold_m",
            PAPER,
            1.6,
            (0, (1, 1.5)),
            "paper's J_th (Sec. IV); n/N: runs whose peak reaches it",
        ),
    )
    dmin_marks = (
        ("min_detectable_fault_m_s2", CALIBRATED, "o", "calibrated"),
        ("analytic_min_detectable_fault_m_s2", ANALYTIC, "s", "analytic"),
        ("paper_min_detectable_fault_m_s2", PAPER, "x", "paper"),
    )
    for x, p in xs:
        y = _finite(peaks.get((p["watcher"], p["watched"]), []))
        jitter = rng.uniform(-0.18, 0.18, y.size)
        size = 3.2 if y.size <= 50 else 2.2  # hundreds of seeds: smaller dots, still apart
        top.plot(x + jitter, y, "o", ms=size, color=PEAKS, alpha=0.65, mec="none")
        for key, colour, lw, dash, _ in lines:
            if p.get(key) is not None:
                top.hlines(
                    p[key], x - half, x + half, colors=colour, lw=lw, linestyles=dash, zorder=3
                )
        paper = p.get("paper_threshold_m")
        above = int(np.sum(y >= paper)) if paper is not None else 0
        if above:  # runs that would have raised a false alarm at the paper's J_th
            top.annotate(
                f"{above}/{y.size}",
                (x, paper),
                xytext=(0, -4),
                textcoords="offset points",
                ha="center",
                va="top",
                fontsize=7,
            )
        for key, colour, marker, _ in dmin_marks:
            if p.get(key) is not None:
                bottom.plot(
                    x,
                    p[key],
                    marker,
                    color=colour,
                    ms=6,
                    mew=1.6,
                    mfc=colour if marker == "x" else "none",
                )
    # Legend entries drawn once, off the data.
    top.plot([], [], "o", ms=4, color=PEAKS, label="fault-free peak rms, one per seed")
    for key, colour, lw, dash, label in lines:
        if any(p.get(key) is not None for p in pairs):
            top.plot([], [], color=colour, lw=lw, ls=dash, label=label)
    for key, colour, marker, label in dmin_marks:
        if any(p.get(key) is not None for p in pairs):
            bottom.plot(
                [],
                [],
                marker,
                color=colour,
                mew=1.6,
                label=label,
                mfc=colour if marker == "x" else "none",
            )
    top.legend(loc="upper left", fontsize=8, ncols=2, framealpha=0.9)
    window = (document.get("peak") or {}).get("window_s")
    over = f"{window:g} s" if window else "τ"
    top.set_ylabel(f"peak of the {over} rms of r_x, r_y (m)")
    values = [x for _, p in xs for x in _finite(peaks.get((p["watcher"], p["watched"]), []))]
    values += [
        p[k]
        for p in pairs
        for k in ("threshold_m", "analytic_threshold_m", "paper_threshold_m")
        if p.get(k) is not None
    ]
    if values:
        lo, hi = min(values), max(values)
        span = max(hi - lo, 0.05 * hi)
        top.set_ylim(max(0.0, lo - 0.12 * span), hi + 0.35 * span)  # room for the legend
    for role, a, b in groups:
        top.annotate(
            ROLE_TITLES[role],
            xy=((a + b) / 2, 1.0),
            xycoords=("data", "axes fraction"),
            xytext=(0, 3),
            textcoords="offset points",
            ha="center",
            va="bottom",
            fontsize=9,
        )
    for _, _, b in groups[:-1]:
        for ax in (top, bottom):
            ax.axvline(b + 1.0, color="0.8", lw=0.8)
    bottom.legend(loc="upper left", fontsize=8, ncols=3, framealpha=0.9)
    bottom.set_ylabel("D_min = J_th / σ_min(Λ_G)\n(m/s², Eq. (27))")
    dmins = [
        p.get(k)
        for p in pairs
        for k in (
            "min_detectable_fault_m_s2",
            "analytic_min_detectable_fault_m_s2",
            "paper_min_detectable_fault_m_s2",
        )
        if p.get(k) is not None
    ]
    if dmins:
        lo, hi = min(dmins), max(dmins)
        span = max(hi - lo, 0.05 * hi)
        bottom.set_ylim(max(0.0, lo - 0.2 * span), hi + 0.7 * span)
    bottom.set_xticks([x for x, _ in xs])
    bottom.set_xticklabels([f"{p['watcher']}→{p['watched']}" for _, p in xs])
    bottom.set_xlabel("watcher → watched vehicle")
    if xs:
        bottom.set_xlim(-0.7, xs[-1][0] + 0.7)
    for ax in (top, bottom):
        ax.grid(axis="y", color="0.9", lw=0.6)
        ax.set_axisbelow(True)
    seeds = document.get("seeds") or {}
    first, count = seeds.get("first"), seeds.get("count")
    span_text = f"seeds {first}..{first + count - 1}" if count else "no seeds"
    fig.suptitle(
        f"Thresholds of {document.get('scenario', '?')!r}: {count} fault-free runs "
        f"({span_text}), {document.get('duration_s', float('nan')):g} s each",
        fontsize=11,
    )
    return save_png(fig, path, dpi=130)


def _finite(values: Sequence[float]) -> np.ndarray:
    x = np.asarray(values, dtype=float)
    return x[np.isfinite(x)]


def _rule(document: Mapping[str, Any]) -> str:
    if document.get("rule") == "quantile":
        return f"{1 - document['false_alarm_rate']:g} quantile of the peaks"
    if document.get("rule") == "run-gumbel":
        return f"Gumbel, {document['false_alarm_rate']:g}/run"
    return f"largest peak × {1 + (document.get('margin') or 0.0):g}"
