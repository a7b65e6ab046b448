"""Figure of the identified (ω, ξ) per vehicle beside the paper's and the polytope of Sec. IV.

Drawn on Matplotlib's Agg canvas; no pyplot state is touched. Data come from
:mod:`formation_dfd.identification`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np

from formation_dfd.identification import (
    PAPER_OMEGA_XI,
    POLYTOPE_NOMINAL,
    POLYTOPE_SPREAD,
    FitResult,
)

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["plot_identification"]

_POLYTOPE_VEHICLES = (2, 8)  # Sec. IV: one polytope encompasses ALTAVs 2 to 8
_BOX_STYLE = {"color": "tab:green", "alpha": 0.15, "lw": 0}


def _figure(width: float, height: float) -> Figure:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _maybe_log(ax: Axes, values: np.ndarray) -> None:
    v = values[np.isfinite(values) & (values > 0)]
    if v.size and v.max() / v.min() > 20.0:
        ax.set_yscale("log")


def plot_identification(
    fits: Sequence[FitResult] | Mapping[str, Sequence[FitResult]],
    paper: Mapping[int, tuple[float, float]] = PAPER_OMEGA_XI,
) -> Figure:
    """ω and ξ per vehicle, identified against the paper's, with the polytope box shaded.

    Three panels: ω (rad/s) per vehicle, ξ per vehicle, and the (ω, ξ) plane. The box of
    Sec. IV, ω ∈ 0.35·[0.8, 1.2] rad/s and ξ ∈ 0.85·[0.8, 1.2], is shaded over vehicles 2–8
    (the ones it is meant to cover) and drawn as a rectangle in the plane. A logarithmic axis
    is used when the values span more than a factor 20 (the feed-forward fits do).

    Parameters
    ----------
    fits : sequence of FitResult, or mapping label -> sequence of FitResult
        One fleet's fits, or several labelled ones (e.g. per guidance law and sensor set).
    paper : mapping vehicle id -> (ω rad/s, ξ)
        Reference values (default: Sec. IV).

    Returns
    -------
    matplotlib.figure.Figure
    """
    series = {"identified": fits} if not isinstance(fits, Mapping) else dict(fits)
    fig = _figure(13.0, 4.4)
    ax_w, ax_z, ax_p = fig.subplots(1, 3)
    w0, z0 = POLYTOPE_NOMINAL
    lo, hi = 1.0 - POLYTOPE_SPREAD, 1.0 + POLYTOPE_SPREAD
    v_lo, v_hi = _POLYTOPE_VEHICLES
    ax_w.fill_between([v_lo - 0.4, v_hi + 0.4], w0 * lo, w0 * hi, **_BOX_STYLE)
    ax_z.fill_between([v_lo - 0.4, v_hi + 0.4], z0 * lo, z0 * hi, **_BOX_STYLE)
    ax_p.fill_between(
        [w0 * lo, w0 * hi], z0 * lo, z0 * hi, label="polytope (Sec. IV)", **_BOX_STYLE
    )

    ids = np.array(sorted(paper))
    pw = np.array([paper[i][0] for i in ids])
    pz = np.array([paper[i][1] for i in ids])
    style = {"color": "k", "marker": "s", "ls": "none", "mfc": "none", "ms": 7}
    ax_w.plot(ids, pw, label="paper", **style)
    ax_z.plot(ids, pz, **style)
    ax_p.plot(pw, pz, label="paper", **style)
    for i, w, z in zip(ids, pw, pz, strict=True):
        ax_p.annotate(str(i), (w, z), textcoords="offset points", xytext=(4, 3), fontsize=7)

    all_w, all_z = [pw], [pz]
    n_series = len(series)
    for k, (label, fleet) in enumerate(series.items()):
        vid = np.array([f.vehicle if f.vehicle is not None else j + 1 for j, f in enumerate(fleet)])
        w = np.array([f.omega for f in fleet])
        z = np.array([f.xi for f in fleet])
        dx = (k - (n_series - 1) / 2) * 0.12
        colour = f"C{k}"
        ax_w.plot(vid + dx, w, "o", color=colour, label=label)
        ax_z.plot(vid + dx, z, "o", color=colour)
        ax_p.plot(w, z, "o", color=colour, ms=4)
        all_w.append(w)
        all_z.append(z)

    _maybe_log(ax_w, np.concatenate(all_w))
    _maybe_log(ax_z, np.concatenate(all_z))
    w_all, z_all = np.concatenate(all_w), np.concatenate(all_z)
    if w_all.max() / w_all.min() > 20.0 or z_all.max() / z_all.min() > 20.0:
        ax_p.set_xscale("log")
        ax_p.set_yscale("log")
    ids_all = np.arange(1, max(int(ids.max()), *(len(f) for f in series.values())) + 1)
    for ax in (ax_w, ax_z):
        ax.set_xticks(ids_all)
        ax.set_xlabel("vehicle (1 = leader)")
        ax.grid(alpha=0.3)
    ax_w.set_ylabel(r"$\omega_i$ (rad/s)")
    ax_w.set_title("natural frequency")
    ax_z.set_ylabel(r"$\xi_i$")
    ax_z.set_title("damping ratio")
    ax_p.set_xlabel(r"$\omega$ (rad/s)")
    ax_p.set_ylabel(r"$\xi$")
    ax_p.set_title(r"$(\omega, \xi)$ plane, polytope of Sec. IV shaded")
    ax_p.grid(alpha=0.3)
    fig.legend(*ax_w.get_legend_handles_labels(), loc="outside lower center", ncols=n_series + 1)
    return fig
