"""The animation's frames as JSON-able lists: sampling a record at frame times, rounding, and
piecewise-constant series as change lists (what :data:`formation_dfd.plots.animation_page.SCRIPT`
expands back), for the paper's run and a flight log alike."""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["EPS_S", "changes", "round_list", "sample_indices"]

EPS_S = 1e-9  # s: a time "at or after" another within float noise of the recorded clock


def round_list(values: np.ndarray, digits: int) -> list:
    """``values`` as nested lists of Python floats rounded to ``digits``; NaN/inf -> None."""
    rounded = np.round(np.asarray(values, dtype=float), digits)
    return np.where(np.isfinite(rounded), rounded, None).tolist()


def sample_indices(time: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Per time in ``times``: the last recorded sample at or before it (within ``EPS_S``)."""
    idx = np.searchsorted(time, times + EPS_S, side="right") - 1
    return np.clip(idx, 0, len(time) - 1)


def changes(values: list) -> list[list]:
    """``[[index, value], ...]`` at the start and wherever a piecewise-constant series changes."""
    out: list[list] = []
    previous: Any = object()
    for k, v in enumerate(values):
        if v != previous:
            out.append([k, v])
            previous = v
    return out
