"""What the formation figures show: every vehicle a reader must see is inside its frame, labels
do not overlap, and a faulty vehicle is marked the same way in every figure."""

from __future__ import annotations

import re

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.patches import FancyArrow
from matplotlib.text import Annotation

from formation_dfd.plots.formation import (
    FAULT_COLOUR,
    FAULT_MARK,
    PAPER_SNAPSHOT_TIMES,
    median_nearest,
    plot_snapshots,
)
from formation_dfd.plots.run import plot_run
from formation_dfd.scenarios import load_scenario
from formation_dfd.simulation import simulate


@pytest.fixture(scope="module")
def relinked():
    return simulate(load_scenario("paper-relink"), seed=0)


@pytest.fixture(scope="module")
def unrecovered():
    # The paper's faults without its detectors: nobody re-links, the string chases.
    return simulate(load_scenario("paper").override(detection={"enabled": False}), seed=0)


def panels(fig):
    return [ax for ax in fig.axes if ax.get_visible() and ax.get_title().startswith("t = ")]


def vehicle_labels(ax) -> list[Annotation]:
    return [
        t for t in ax.texts if isinstance(t, Annotation) and re.fullmatch(r"[\d, ]+", t.get_text())
    ]


def labelled_ids(ax) -> set[int]:
    return {int(v) for t in vehicle_labels(ax) for v in t.get_text().split(", ")}


@pytest.mark.parametrize("run", ["relinked", "unrecovered"])
def test_snapshots_frame_label_and_point_to_every_vehicle(run, request):
    result = request.getfixturevalue(run)
    fig = plot_snapshots(result)
    onset = result.fault_onset()
    try:
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
        for ax, t in zip(panels(fig), PAPER_SNAPSHOT_TIMES, strict=True):
            i = int(np.searchsorted(result.time, t))
            xy = result.traces.state[i, :, :2]
            (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
            inside = (xy[:, 0] > x0) & (xy[:, 0] < x1) & (xy[:, 1] > y0) & (xy[:, 1] < y1)
            faulty = result.time[i] >= onset
            assert inside[~faulty].all(), (t, xy[~faulty & ~inside])
            # A faulty vehicle is in the frame, or listed in a corner with its distance from
            # the frame's centre (computed here from the axes' limits).
            listing = " ".join(a.get_text() for a in ax.texts if "off the frame" in a.get_text())
            centre = np.array([(x0 + x1) / 2, (y0 + y1) / 2])
            for v in np.flatnonzero(faulty & ~inside):
                assert f"{v + 1}: {np.hypot(*(xy[v] - centre)):.0f} m" in listing, (t, v + 1)
            # One course arrow per healthy vehicle on the panel itself.
            arrows = [p for p in ax.patches if isinstance(p, FancyArrow)]
            assert len(arrows) == int((~faulty).sum())
            # Every vehicle in the frame is named once, on the panel or in its inset.
            names = [labelled_ids(a) for a in (ax, *ax.child_axes)]
            assert set().union(*names) == set(np.flatnonzero(inside) + 1), t
            assert sum(len(n) for n in names) == int(inside.sum()), t
            # No two labels overlap (their drawn boxes, in pixels).
            for a in (ax, *ax.child_axes):
                boxes = [lab.get_window_extent(renderer) for lab in vehicle_labels(a)]
                for k, b in enumerate(boxes):
                    for other in boxes[k + 1 :]:
                        assert not b.overlaps(other), (t, b, other)
    finally:
        plt.close(fig)


def test_the_crowded_260_s_panel_gets_an_inset(unrecovered):
    # Without recovery, at 260 s the six followers still healthy bunch up within 25 m while the
    # leader is 230 m behind them: drawn at the panel's scale they would share two labels.
    fig = plot_snapshots(unrecovered, times=(260.0,))
    try:
        (ax,) = panels(fig)
        (inset,) = ax.child_axes
        assert labelled_ids(inset) >= {3, 4, 5, 7, 8, 9}
        assert labelled_ids(ax) == {1}
    finally:
        plt.close(fig)


def test_faulty_vehicles_are_marked_the_same_way_in_every_figure(unrecovered):
    figs = plot_run(unrecovered)
    try:
        onset = unrecovered.fault_onset()
        for name in ("paths", "spacing_error", "altitude", "snapshots"):
            axes = [ax for ax in figs[name].axes if ax.get_visible()]
            lines = [ln for ax in axes for ln in ax.get_lines()]
            crosses = [
                ln
                for ln in lines
                if ln.get_marker() == FAULT_MARK["marker"] and ln.get_color() == FAULT_COLOUR
            ]
            if name == "snapshots":
                # Off the frame after their faults here: the figure's legend shows the mark.
                marks = [
                    h
                    for h in figs[name].legends[0].legend_handles
                    if h.get_label() == "faulty vehicle"
                ]
                assert marks[0].get_marker() == FAULT_MARK["marker"]
                assert marks[0].get_color() == FAULT_COLOUR
                continue
            # One cross per faulty vehicle, at its fault (time or place), and its line dashed.
            assert len(crosses) == 2, name
            dashed = {ln.get_label() for ln in lines if ln.get_linestyle() == "--"}
            assert dashed == {"2 (faulty)", "6 (faulty)"}, (name, dashed)
            if name != "paths":
                assert {float(c.get_xdata()[0]) for c in crosses} == {float(onset[1])}
        # The legend explains the style wherever there is a legend of vehicles.
        for name in ("paths", "spacing_error", "altitude"):
            texts = [t.get_text() for t in figs[name].axes[0].get_legend().get_texts()]
            assert any(t.startswith("faulty") for t in texts), name
    finally:
        for fig in figs.values():
            plt.close(fig)


def test_a_large_fleet_gets_a_colour_bar_not_a_legend_row_each():
    r = simulate(load_scenario("paper").override(n_vehicles=40, duration=5.0, faults=[]))
    figs = plot_run(r)
    try:
        fig = figs["spacing_error"]
        assert len(fig.axes) == 2  # the axes and its colour bar
        assert fig.axes[0].get_legend() is None  # no vehicle rows, no fault to explain
    finally:
        for fig in figs.values():
            plt.close(fig)


@pytest.mark.parametrize("n", [2, 3, 9, 60, 500])
def test_nearest_neighbours_from_all_pairs_are_the_k_d_trees(n):
    # The snapshots' arrow length: all pairs for a small fleet (no SciPy import), the same
    # distances as the k-d tree that draws the large ones.
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(n)
    for scale in (1e-3, 1.0, 1e4):
        points = rng.normal(size=(n, 2)) * scale + rng.normal(size=2) * 1e3
        points[-1] = points[0]  # two vehicles at one place: 0 m apart
        tree = float(np.median(cKDTree(points).query(points, k=2)[0][:, 1]))
        assert median_nearest(points) == tree
