"""The identification figure draws a fit pinned at a search bound as a failure, not a result."""

from __future__ import annotations

import numpy as np

from formation_dfd.identification import FitResult
from formation_dfd.plots.identification import plot_identification

PINNED = 15.707963  # π/(2 dt) for dt = 0.1 s: the upper bound of the ω search


def fit(vehicle: int, omega: float, xi: float, at_bound: bool = False) -> FitResult:
    return FitResult(
        omega,
        xi,
        0.01,
        0.05,
        0.99,
        0.9,
        (0.0, 0.0),
        100,
        2,
        0.0,
        10.0,
        vehicle=vehicle,
        at_bound=at_bound,
    )


def plotted_points(ax) -> list[tuple[float, float]]:
    return [(x, y) for ln in ax.get_lines() for x, y in zip(*ln.get_data(), strict=True)]


def test_pinned_fits_are_drawn_apart_and_explained_on_the_figure():
    fleet = [fit(1, 0.62, 0.74), fit(2, PINNED, 0.29, at_bound=True), fit(3, 0.46, 0.75)]
    fig = plot_identification({"plan": fleet})
    ax_w, _, ax_p = fig.axes
    # No ω of 15.7 rad/s anywhere, so no axis stretched to hold it (linear ω axis).
    assert all(abs(y - PINNED) > 1.0 for _, y in plotted_points(ax_w))
    assert ax_w.get_yscale() == "linear" and ax_w.get_ylim()[1] < 2.0
    # The plane holds the two real fits (and the paper's nine), not the failed one.
    assert (PINNED, 0.29) not in plotted_points(ax_p)
    assert len(plotted_points(ax_p)) == 2 + 9
    # Vehicle 2 appears in the ω panel only as an open marker above every tick.
    vehicle2 = [
        ln for ln in ax_w.get_lines() if np.any(np.abs(np.asarray(ln.get_xdata(), float) - 2) < 0.3)
    ]
    opens = [ln for ln in vehicle2 if ln.get_markerfacecolor() == "none" and ln.get_marker() == "o"]
    assert len(opens) == 1 and opens[0].get_ydata()[0] > max(ax_w.get_yticks())
    legend = " ".join(t.get_text() for t in fig.legends[0].get_texts())
    assert "fit failed" in legend and "15.7 rad/s" in legend and "not a result" in legend
    assert "paper (Sec. IV)" in legend and "polytope of Sec. IV" in legend


def test_without_failures_there_is_no_failure_row():
    fig = plot_identification([fit(1, 0.62, 0.74), fit(2, 0.48, 0.78)])
    legend = " ".join(t.get_text() for t in fig.legends[0].get_texts())
    assert "fit failed" not in legend
    assert not any("failed" in t.get_text() for ax in fig.axes for t in ax.texts)


def test_printed_table_explains_its_symbols():
    from formation_dfd.workflows.identify import format_table

    def row(f):
        return {**f.as_dict(), "paper_omega": 0.35, "paper_xi": 0.8, "in_polytope": False}

    payload = {
        "polytope": {"omega": [0.28, 0.42], "xi": [0.68, 1.02]},
        "cases": {
            "plan_ideal": {
                "guidance": "A4 + plan feed-forward",
                "ideal_sensors": True,
                "vehicles": [row(fit(2, PINNED, 0.29, at_bound=True))],
            }
        },
    }
    text = format_table(payload)
    assert "15.708 / 0.290*†" in text
    key = next(line for line in text.splitlines() if line.startswith("*:"))
    assert "outside the polytope" in key and "0.28–0.42 rad/s" in key
    assert "†: fit failed" in key and "not a result" in key
