"""The figure of a RotorPy string flight: one line per vehicle in each panel that draws it."""

from __future__ import annotations

import pytest

pytest.importorskip(
    "rotorpy", reason="RotorPy is the optional peer extra: pip install -e '.[peer]'"
)

from formation_dfd.peer.rotorpy_string import RotorFault, StringFlight, fly_string
from formation_dfd.plots.peer_flight import plot_string_flight


def test_three_panels_a_line_per_vehicle():
    fault = RotorFault(vehicle=2, time=0.2, kind="loss_of_effectiveness", effectiveness=0.7)
    result = fly_string(StringFlight(n_vehicles=2, duration=0.4, faults=(fault,)))
    fig = plot_string_flight(result)
    paths, slots, heights = fig.axes
    assert [line.get_label() for line in paths.get_lines()[:3]] == [
        "leader's square",
        "vehicle 1 (leader)",
        "vehicle 2",
    ]
    assert len(slots.get_lines()) == 1 + 1  # the follower's slot error, the fault's time
    assert len(heights.get_lines()) == 2 + 1  # every vehicle's altitude, the fault's time
    assert "loss of effectiveness, vehicle 2" in [t.get_text() for t in slots.texts]
