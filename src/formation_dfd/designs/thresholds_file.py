"""``thresholds.json``: the calibrated thresholds a scenario names in ``detection.thresholds``.

Written by ``formation-dfd thresholds`` (:mod:`formation_dfd.workflows.thresholds`); marked by
:data:`THRESHOLDS_FORMAT`; per pair ``watcher``, ``watched`` (1-based ids) and
``threshold_m``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from formation_dfd.errors import ScenarioError

__all__ = ["THRESHOLDS_FORMAT", "load_threshold_file"]
THRESHOLDS_FORMAT = "formation-dfd thresholds 1"


def load_threshold_file(path: str | Path) -> dict[tuple[int, int], float]:
    """The calibrated J_th of a thresholds file, keyed by (watcher, watched), 1-based, m."""
    p = Path(path)
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ScenarioError(
            f"detection.thresholds: {p} is not a readable JSON file ({exc})"
        ) from None
    if not isinstance(doc, dict) or doc.get("format") != THRESHOLDS_FORMAT:
        raise ScenarioError(
            f"detection.thresholds: {p} is not a thresholds file (no {THRESHOLDS_FORMAT!r} "
            "marker); write one with formation-dfd thresholds SCENARIO --out DIR"
        )
    out: dict[tuple[int, int], float] = {}
    for i, pair in enumerate(doc.get("pairs") or []):
        try:
            key = (int(pair["watcher"]), int(pair["watched"]))
            value = float(pair["threshold_m"])
        except (KeyError, TypeError, ValueError):
            raise ScenarioError(
                f"detection.thresholds: {p}: pairs[{i}] needs watcher, watched, threshold_m"
            ) from None
        if not (math.isfinite(value) and value > 0.0):
            raise ScenarioError(
                f"detection.thresholds: {p}: pairs[{i}].threshold_m = {value} is not > 0"
            )
        out[key] = value
    return out
