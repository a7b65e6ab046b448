"""What a peer flight refuses, and the message when RotorPy is missing: no RotorPy needed."""

from __future__ import annotations

import sys

import pytest

from formation_dfd.peer.rotorpy_string import (
    PeerSimulatorMissing,
    RotorFault,
    StringFlight,
    fly_string,
)


@pytest.mark.parametrize(
    ("changes", "named"),
    [
        ({"relative_period": 0.015}, "relative_period"),
        ({"gps_period": 0.0}, "gps_period"),
        ({"spacing": -1.0}, "spacing"),
        ({"vehicle": "blimp"}, "vehicle"),
        ({"slot": "diagonal"}, "slot"),
        ({"wind": (1.0, float("nan"), 0.0)}, "wind"),
        ({"faults": (RotorFault(vehicle=5, time=1.0),)}, "vehicle 5"),
    ],
)
def test_bad_flights_are_refused_naming_the_field(changes, named):
    with pytest.raises(ValueError, match=named):
        StringFlight(n_vehicles=4, **changes)


@pytest.mark.parametrize(
    ("changes", "named"),
    [({"kind": "lock_in_place"}, "kind"), ({"rotor": 5}, "rotor"), ({"effectiveness": 1.5}, "eff")],
)
def test_bad_faults_are_refused(changes, named):
    with pytest.raises(ValueError, match=named):
        RotorFault(vehicle=2, time=1.0, **changes)


def test_missing_rotorpy_says_how_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "rotorpy", None)  # import rotorpy -> ImportError
    with pytest.raises(PeerSimulatorMissing, match=r"pip install -e '\.\[peer\]'"):
        fly_string(StringFlight(n_vehicles=1, duration=0.1))
