"""results/detection.py: an alarm's cause (docs/detection.md, D7), on hand-made masks."""

from __future__ import annotations

import numpy as np

from formation_dfd.results.detection import HOVERING, _answers_a_fault


def _masks(n_samples=3, n=4):
    return np.zeros((n_samples, n), dtype=bool), np.zeros((n_samples, n), dtype=np.int8)


def test_a_watcher_dragged_by_the_faulty_vehicle_it_follows_raises_a_secondary_alarm():
    chasing, roles = _masks()
    chasing[1:, 3] = True  # vehicle 4 follows a faulty 3 from sample 1
    # 4 about 2 (healthy, not chasing: it is ahead of the fault) at sample 2: secondary.
    assert _answers_a_fault(2, 2, 4, 20.0, chasing, roles, {})
    # The same alarm before 4 chased anything: nothing answers a fault.
    assert not _answers_a_fault(0, 2, 4, 20.0, chasing, roles, {})


def test_the_other_causes_still_hold():
    chasing, roles = _masks()
    assert not _answers_a_fault(1, 2, 3, 20.0, chasing, roles, {})
    chasing[1, 1] = True  # the watched vehicle chases
    assert _answers_a_fault(1, 2, 3, 20.0, chasing, roles, {})
    chasing[:] = False
    roles[1, 1] = HOVERING
    assert _answers_a_fault(1, 2, 3, 20.0, chasing, roles, {})
    roles[:] = 0
    # A re-link of the watcher 10 s before (within 15 s), strictly before the alarm.
    assert _answers_a_fault(1, 2, 3, 20.0, chasing, roles, {3: [10.0]})
    assert not _answers_a_fault(1, 2, 3, 20.0, chasing, roles, {3: [20.0]})
    assert not _answers_a_fault(1, 2, 3, 20.0, chasing, roles, {3: [4.0]})
    assert not _answers_a_fault(None, 2, 3, 20.0, chasing, roles, {})
