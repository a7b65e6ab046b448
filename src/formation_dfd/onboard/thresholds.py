"""The thresholds a watcher compares its residue's rms with (Sec. III.C, Sec. IV).

Per watcher and watched vehicle: the paper's numbers (:data:`PAPER_THRESHOLDS`), the analytic
J_th of Eqs. (24)-(27) for the design (docs/detection.md, D3), or a calibrated file written by
``formation-dfd thresholds`` (:mod:`formation_dfd.designs.thresholds_file`). The loop resolves a
pair's value with :func:`formation_dfd.onboard.detector.pair_threshold`.
"""

from __future__ import annotations

__all__ = ["CLASS_FOLLOWER", "CLASS_LEADER", "CLASS_NAMES", "PAPER_THRESHOLDS"]
CLASS_LEADER = 0
CLASS_FOLLOWER = 1
CLASS_NAMES = ("leader", "followers")
"""Design classes, in the row order of the kernel's tables: a vehicle with no predecessor in
the mission graph is watched with the leader's design, every other with the followers'."""


PAPER_THRESHOLDS: dict[int, float] = {
    3: 0.12,
    4: 0.12,
    5: 0.12,
    6: 0.125,
    7: 0.125,
    8: 0.13,
    9: 0.13,
}
"""J_th of Sec. IV, m, keyed by the watching vehicle (notes, section 1, 'decision')."""
