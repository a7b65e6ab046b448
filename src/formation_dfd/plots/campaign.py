"""The figures of a campaign analysis (``formation-dfd analyze``).

Drawn from the analysis document (:func:`formation_dfd.campaigns.analysis.analyse_runs`) and
its samples with Matplotlib's Agg canvas; no pyplot state is touched. Every proportion is drawn
with its exact Clopper–Pearson 95 % interval.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from formation_dfd.plots.canvas import new_figure, save_png

__all__ = ["plot_delays", "plot_detection_vs_size", "plot_peak_ratios", "plot_roc"]

# Okabe-Ito, colour-blind safe: one colour per condition (or fault kind), in order.
COLOURS = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000")
CLASS_TITLES = {
    "leader": "watchers of the leader (design 'leader')",
    "followers": "watchers of a follower",
}


def _bin_count(n: int) -> int:
    """Histogram bins: about 2√n, 10 to 40 (a few dozen runs should not look like a comb)."""
    return int(np.clip(round(2 * np.sqrt(max(n, 1))), 10, 40))


def _headroom(ax) -> None:
    """Counts as integers, and room above the bars for the legend."""
    from matplotlib.ticker import MaxNLocator

    ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_ylim(0, ax.get_ylim()[1] * 1.45)


def _labels(doc: Mapping[str, Any]) -> dict[str, str]:
    return {c["id"]: c["label"] for c in doc["conditions"]}


def _empty(ax, text: str) -> None:
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, color="0.4")
    ax.set_xticks([])
    ax.set_yticks([])


def _chosen_scales(doc: Mapping[str, Any]) -> dict[str, float]:
    return {
        r["condition"]: r["chosen"]["scale"] for r in doc["roc"] if r["chosen"]["scale"] is not None
    }


def plot_peak_ratios(doc: Mapping[str, Any], samples: Mapping[str, Any], path: Path | str) -> Path:
    """Histograms of the fault-free peak rms over J_th, one panel per watcher class.

    A ratio >= 1 is a false alarm at the stored threshold; the chosen scale of each condition
    (target false-alarm rate) is drawn as a dashed line.
    """
    labels = _labels(doc)
    classes = [c for c in CLASS_TITLES if any(c in s["peak_ratios"] for s in samples.values())]
    fig = new_figure(6.8, 2.9 * max(1, len(classes)) + 0.4)
    axes = fig.subplots(max(1, len(classes)), 1, squeeze=False)[:, 0]
    if not classes:
        _empty(axes[0], "no fault-free run")
    chosen = _chosen_scales(doc)
    for ax, cls in zip(axes, classes, strict=False):
        values = [np.asarray(s["peak_ratios"].get(cls, []), dtype=float) for s in samples.values()]
        every = np.concatenate([v for v in values if v.size] or [np.zeros(0)])
        hi = max(1.2, float(np.max(every)) * 1.05, *chosen.values()) if every.size else 1.2
        bins = np.linspace(0.0, hi, _bin_count(every.size) + 1)
        # J_th first: a chosen scale of 1 is drawn dashed over it, both visible.
        ax.axvline(1.0, color="black", lw=1.2, label="J_th (scale 1)")
        for i, (cid, v) in enumerate(zip(samples, values, strict=True)):
            if v.size:
                ax.hist(
                    v,
                    bins=bins,
                    weights=np.full(v.size, 1.0 / v.size),
                    histtype="step",
                    lw=1.6,
                    color=COLOURS[i % len(COLOURS)],
                    label=f"{labels.get(cid, cid)}: {v.size} pair-runs, "
                    f"{int(np.sum(v >= 1.0))} ≥ 1",
                )
            if cid in chosen:
                ax.axvline(
                    chosen[cid],
                    color=COLOURS[i % len(COLOURS)],
                    ls=(0, (4, 2)),
                    lw=1.2,
                    label=f"chosen scale {chosen[cid]:g} "
                    f"({100 * doc['options']['target_rate']:g} % false alarms)",
                )
        ax.set_title(CLASS_TITLES[cls], fontsize=10)
        ax.set_ylabel("pair-runs")
        _headroom(ax)
        ax.legend(fontsize=8, loc="upper left", framealpha=0.9)
        ax.grid(axis="y", color="0.9", lw=0.6)
        ax.set_axisbelow(True)
    axes[-1].set_xlabel("fault-free peak rms / J_th (largest of r_x, r_y after warm-up)")
    fig.suptitle("Fault-free peak residue rms over the threshold, per watched pair", fontsize=11)
    return save_png(fig, path)


def _delay_series(
    doc: Mapping[str, Any], samples: Mapping[str, Any], kind: str
) -> list[tuple[str, np.ndarray]]:
    """The delay histograms of one kind: one per condition, or per vehicle for a condition
    whose faults of that kind failed together (each simultaneous fault on its own)."""
    labels = _labels(doc)
    out = []
    for cid, s in samples.items():
        by_vehicle = (s.get("delays_by_vehicle") or {}).get(kind)
        if by_vehicle and sum(map(len, by_vehicle.values())) == len(s["delays"].get(kind, [])):
            for vehicle, values in by_vehicle.items():
                together = _together(doc, cid, kind, int(vehicle))
                out.append(
                    (
                        f"{labels.get(cid, cid)}, vehicle {vehicle}{together}",
                        np.asarray(values, dtype=float),
                    )
                )
        else:
            out.append((labels.get(cid, cid), np.asarray(s["delays"].get(kind, []), dtype=float)))
    return out


def _together(doc: Mapping[str, Any], cid: str, kind: str, vehicle: int) -> str:
    """ " (with 6)": the vehicles that failed in the same runs, from the detection rows."""
    for d in doc["detection"]:
        if (d["condition"], d["kind"], d["vehicle"]) == (cid, kind, vehicle) and d.get("together"):
            return " (with " + ", ".join(str(v) for v in d["together"]) + ")"
    return ""


def plot_delays(doc: Mapping[str, Any], samples: Mapping[str, Any], path: Path | str) -> Path:
    """Histograms of the detection delays (s after each fault's own t_f), one panel per fault
    kind; the faults of a simultaneous set (the paper's 2 and 6) each a histogram of its own.

    Each histogram is the share of its own detected faults per bin, so that series of
    different sizes read on one axis (the 160 sweep hardovers of ``paper-mc`` beside its two
    series of 1000: in counts the sweep's two modes were a few pixels high); its size is in
    the legend."""
    kinds = sorted({k for s in samples.values() for k in s["delays"]})
    fig = new_figure(6.8, 2.4 * max(1, len(kinds)) + 0.4)
    axes = fig.subplots(max(1, len(kinds)), 1, squeeze=False)[:, 0]
    if not kinds:
        _empty(axes[0], "no detected fault")
    for ax, kind in zip(axes, kinds, strict=False):
        series = _delay_series(doc, samples, kind)
        every = np.concatenate([v for _, v in series if v.size])
        bins = np.linspace(0.0, max(float(np.max(every)) * 1.05, 1e-3), _bin_count(every.size) + 1)
        for i, (name, v) in enumerate(series):
            if v.size:
                ax.hist(
                    v,
                    bins=bins,
                    weights=np.full(v.size, 1.0 / v.size),
                    histtype="step",
                    lw=1.6,
                    color=COLOURS[i % len(COLOURS)],
                    label=f"{name}: {v.size} detected, median "
                    f"{np.median(v):.2g} s, worst {np.max(v):.2g} s",
                )
        ax.set_title(kind.replace("_", " "), fontsize=10)
        ax.set_ylabel("share of its faults")
        ax.set_ylim(0, ax.get_ylim()[1] * 1.45)  # room above the bars for the legend
        ax.legend(fontsize=8, loc="upper right", framealpha=0.9)
        ax.grid(axis="y", color="0.9", lw=0.6)
        ax.set_axisbelow(True)
    axes[-1].set_xlabel("detection delay after the fault's own onset t_f (s)")
    fig.suptitle("Detection delays per fault kind (stored thresholds)", fontsize=11)
    return save_png(fig, path)


def _errorbars(ps: Sequence[Mapping[str, Any]]) -> tuple[np.ndarray, np.ndarray]:
    rate = np.array([np.nan if p["rate"] is None else p["rate"] for p in ps])
    low = np.array([np.nan if p["low"] is None else p["low"] for p in ps])
    high = np.array([np.nan if p["high"] is None else p["high"] for p in ps])
    return rate, np.vstack([rate - low, high - rate])


def plot_roc(doc: Mapping[str, Any], path: Path | str) -> Path:
    """ROC per fault kind: detection within the horizon (each fault against its own t_f)
    against false alarm per run, over the threshold scale, with both intervals; scale 1 (o)
    and the chosen scale (*) marked. One legend for every panel, below them: the curves run
    along the panels' edges, where a legend inside would cover them."""
    labels = _labels(doc)
    kinds = sorted({k for r in doc["roc"] for k in r["detection"]})
    ncols = min(2, max(1, len(kinds)))
    nrows = max(1, -(-len(kinds) // ncols))
    fig = new_figure(4.2 * ncols + 0.6, 3.9 * nrows + 0.9)
    axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
    if not kinds:
        _empty(axes[0], "no faulty run without recovery: no ROC")
    for ax in axes[len(kinds) :]:
        ax.set_visible(False) if kinds else None
    for ax, kind in zip(axes, kinds, strict=False):
        for i, roc in enumerate(doc["roc"]):
            if kind not in roc["detection"]:
                continue
            colour = COLOURS[i % len(COLOURS)]
            fa, fa_err = _errorbars(roc["false_alarm"])
            pd, pd_err = _errorbars(roc["detection"][kind])
            ax.errorbar(
                fa, pd, xerr=fa_err, yerr=pd_err, color=colour, lw=1.4, elinewidth=0.7,
                capsize=1.5, marker=".", ms=5, alpha=0.9,
                label=f"{labels[roc['condition']]} ({roc['runs']} runs, "
                f"{roc.get('faults', '?')} faults)",
            )  # fmt: skip
            scales = roc["scales"]
            for j in (0, len(scales) - 1):  # the ends of the curve: which way the scale runs
                # Towards the middle of the panel, clear of the axes and of the markers.
                right, up = fa[j] < 0.5, pd[j] < 0.5
                ax.annotate(
                    f"s={scales[j]:g}", (fa[j], pd[j]),
                    xytext=(9 if right else -9, 8 if up else -8), textcoords="offset points",
                    ha="left" if right else "right", va="bottom" if up else "top",
                    fontsize=7, color=colour,
                )  # fmt: skip
            if 1.0 in scales:
                j = scales.index(1.0)
                ax.plot(fa[j], pd[j], "o", ms=9, mfc="none", mec=colour, mew=1.8)
            chosen = roc["chosen"]["scale"]
            if chosen is not None:
                j = scales.index(chosen)
                ax.plot(fa[j], pd[j], "*", ms=13, color=colour, mec="black", mew=0.6)
        ax.set_xlim(-0.03, 1.03)
        ax.set_ylim(-0.03, 1.03)
        ax.set_title(kind.replace("_", " "), fontsize=10)
        ax.set_xlabel("false alarm per run (before the first fault)")
        ax.set_ylabel(f"detected within {doc['options']['horizon_s']:g} s of t_f")
        ax.grid(color="0.9", lw=0.6)
    if kinds:
        from matplotlib.lines import Line2D

        entries: dict[str, Any] = {}  # the curves of every panel, once each, then the markers
        for ax in axes[: len(kinds)]:
            for handle, name in zip(*ax.get_legend_handles_labels(), strict=True):
                entries.setdefault(name, handle)
        entries["scale 1 (stored J_th)"] = Line2D(
            [], [], ls="none", marker="o", ms=9, mfc="none", mec="0.3", mew=1.8
        )
        entries[f"chosen scale ({100 * doc['options']['target_rate']:g} % false alarms)"] = Line2D(
            [], [], ls="none", marker="*", ms=13, color="0.6", mec="black", mew=0.6
        )
        handles, names = list(entries.values()), list(entries)
        # One panel (one fault kind) is 4.8 in wide: three legend columns ran past both
        # edges and were cut; one entry a row there.
        fig.legend(
            handles, names, loc="outside lower center", ncols=min(3 if ncols > 1 else 1,
            len(names)), fontsize=8, frameon=False,
        )  # fmt: skip
    # ... and the title on one line (6.6 in at 11 pt) too: two lines there.
    join = "\n" if ncols == 1 else " "
    fig.suptitle(
        f"ROC over the threshold scale s (J_th × s),{join}runs without recovery; 95 % intervals",
        fontsize=11,
    )
    return save_png(fig, path)


def plot_detection_vs_size(doc: Mapping[str, Any], path: Path | str) -> Path:
    """Detection probability (stored thresholds) against fault size with intervals: pooled
    over the vehicles for the kinds with a size (loss of effectiveness: the fraction of the
    force kept), and per kind for those without one, the faults of a simultaneous set (the
    paper's 2 and 6) each on its own."""
    labels = _labels(doc)
    pooled = [d for d in doc["detection"] if d["vehicle"] is None]
    sized = [d for d in pooled if d["size"] is not None]
    sizeless = [
        d
        for d in doc["detection"]
        if d["size"] is None
        and (
            (d["vehicle"] is None and d.get("faults_in_run", 1) == 1)
            or (d["vehicle"] is not None and d.get("together"))
        )
    ]
    panels = [p for p in (sized, sizeless) if p]
    fig = new_figure(5.0 * max(1, len(panels)) + 0.4, 4.0)
    axes = fig.subplots(1, max(1, len(panels)), squeeze=False)[0]
    if not panels:
        _empty(axes[0], "no faulty run")
    multi = len(labels) > 1
    for ax, rows in zip(axes, panels, strict=False):
        if rows is sized:
            series: dict[tuple, list] = {}
            for d in rows:
                key = (d["condition"], d["kind"], d.get("faults_in_run", 1))
                series.setdefault(key, []).append(d)
            for i, ((cid, kind, n), ds) in enumerate(sorted(series.items())):
                ds.sort(key=lambda d: d["size"])
                rate, err = _errorbars([d["detected"] for d in ds])
                x = [d["size"] for d in ds]
                name = kind.replace("_", " ") + (f", {labels[cid]}" if multi else "")
                name += f", {n} faults per run" if n > 1 else ""
                ax.errorbar(
                    x, rate, yerr=err, color=COLOURS[i % len(COLOURS)], marker="o", ms=5,
                    capsize=3, lw=1.5, label=f"{name} (all vehicles)",
                )  # fmt: skip
            ax.set_xlim(-0.03, 1.03)  # an effectiveness, a fraction of the nominal force
            ax.set_xlabel("fault size (loss of effectiveness: fraction of the force kept)")
            ax.legend(fontsize=8, loc="best", framealpha=0.9)
        else:
            names = [
                d["kind"].replace("_", " ")
                + (f"\n{labels[d['condition']]}" if multi else "")
                + (
                    f"\nvehicle {d['vehicle']} (with "
                    + ", ".join(str(v) for v in d["together"])
                    + ")"
                    if d["vehicle"] is not None
                    else ""
                )
                for d in rows
            ]
            rate, err = _errorbars([d["detected"] for d in rows])
            x = np.arange(len(rows))
            ax.errorbar(x, rate, yerr=err, fmt="o", ms=7, capsize=5, color=COLOURS[0])
            for xi, d in zip(x, rows, strict=True):
                p = d["detected"]
                ax.annotate(
                    f"{p['k']}/{p['n']}", (xi, p["rate"]), xytext=(8, 0),
                    textcoords="offset points", va="center", fontsize=8,
                )  # fmt: skip
            ax.set_xticks(x)
            ax.set_xticklabels(names, fontsize=8)
            ax.set_xlim(-0.6, len(rows) - 0.4)
            ax.set_xlabel("fault kind (no size)")
        ax.set_ylim(-0.03, 1.05)
        ax.set_ylabel("detection probability")
        ax.grid(color="0.9", lw=0.6)
        ax.set_axisbelow(True)
    fig.suptitle("Detection probability with the stored thresholds; 95 % intervals", fontsize=11)
    return save_png(fig, path)
