"""What the formation figures show: every vehicle a reader must see is inside its frame."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pytest

from formation_dfd.plots.formation import PAPER_SNAPSHOT_TIMES, plot_snapshots
from formation_dfd.scenarios import load_scenario
from formation_dfd.simulation import simulate


@pytest.fixture(scope="module")
def relinked():
    return simulate(load_scenario("paper-relink"), seed=0)


def test_snapshots_frame_every_healthy_vehicle_and_point_to_the_faulty(relinked):
    fig = plot_snapshots(relinked)
    onset = relinked.fault_onset()
    try:
        for ax, t in zip(fig.axes, PAPER_SNAPSHOT_TIMES, strict=True):
            i = int(np.searchsorted(relinked.time, t))
            xy = relinked.traces.state[i, :, :2]
            (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
            inside = (xy[:, 0] > x0) & (xy[:, 0] < x1) & (xy[:, 1] > y0) & (xy[:, 1] < y1)
            faulty = relinked.time[i] >= onset
            assert inside[~faulty].all(), (t, xy[~faulty & ~inside])
            labels = {a.get_text().split(":")[0] for a in ax.texts if "away" in a.get_text()}
            # A faulty vehicle is either in the frame or named by an arrow at its edge.
            for v in np.flatnonzero(faulty):
                assert inside[v] or str(v + 1) in labels, (t, v + 1)
            # One course arrow per healthy vehicle.
            assert len(ax.patches) == int((~faulty).sum())
    finally:
        plt.close(fig)
