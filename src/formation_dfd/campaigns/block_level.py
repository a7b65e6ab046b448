"""Thresholds from a few fault-free flights: the ``run-gumbel`` rule on blocks of flight.

A campaign sets a false-alarm rate per run from hundreds of simulated runs
(:mod:`formation_dfd.campaigns.run_level`). A user with real vehicles has a few flights (two
to four of two minutes, say): too few maxima for an extreme-value fit. Each flight is cut into
non-overlapping blocks of ``block_s`` seconds (default 15 s) and each block is one "run" of the
``run-gumbel`` rule: per pair its peak windowed rms over the block (the samples a detector
evaluates: not holding, past its warm-up); the pair's scale s_p the median of its block peaks;
each block's largest relative peak M_b = max_p peak_{b,p} / s_p; the Gumbel law fitted to the
first two thirds of the blocks (in flight order) and checked on the last third
(:func:`~formation_dfd.campaigns.run_level.fit_run_level`, Clopper–Pearson interval): that
check is of the method. The thresholds then come from every block (a few flights are too few
to leave a third out): the scales and the Gumbel law refitted on all of them, the factor c
never below the largest M_b seen (a threshold that the calibration flights themselves cross
is no fault-free threshold; with eight blocks the fitted Gumbel (1 − p) quantile can be).

**The assumption.** Blocks are taken as independent and alike: the residue's memory (the
1 s rms window, the observer's poles of a few tenths of a second) is short beside a 10-20 s
block, and a flight is taken to be stationary (a block with a corner of the mission and one
on a straight leg are draws of the same law, their mixture). Then a rate P per flight of T s
is a rate per block p = 1 − (1 − P)^(block_s / T), and J_p = c s_p with c the Gumbel
(1 − p) quantile.

**What the data can support.** n fitted blocks show the law's body up to about a rate 1/n per
block; a smaller p is the Gumbel tail's extrapolation, said as such
(:attr:`BlockLevelFit.extrapolation`); the held-out blocks can confirm a rate only down to
about 3/n_check (zero alarms in n trials bound the rate by about 3/n at 95 %). Fewer than
:data:`MIN_FIT_BLOCKS` blocks are refused, fewer than :data:`FEW_FIT_BLOCKS` warned.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from formation_dfd.campaigns.run_level import RunLevelFit, fit_run_level, pair_scales, run_maxima

__all__ = [
    "DEFAULT_BLOCK_S",
    "FEW_FIT_BLOCKS",
    "MIN_FIT_BLOCKS",
    "BlockLevelFit",
    "block_peaks",
    "fit_block_level",
    "rate_per_block",
]

DEFAULT_BLOCK_S = 15.0  # s: 15 windows of 1 s, eight blocks in a two-minute flight
MIN_FIT_BLOCKS = 5  # fewer blocks to fit than this: no Gumbel law (3 would solve, 5 is thin)
FEW_FIT_BLOCKS = 20  # fewer than this: the fitted quantile's uncertainty is large; warned
MIN_COVERAGE = 0.5  # a pair's block counts if it evaluated at least this fraction of it


def rate_per_block(rate_per_flight: float, flight_s: float, block_s: float) -> float:
    """p = 1 − (1 − P)^(block_s / flight_s): the per-block rate of independent blocks that
    gives P per flight of ``flight_s`` s (both s)."""
    return float(-math.expm1(math.log1p(-rate_per_flight) * block_s / flight_s))


def block_peaks(
    traces: Mapping[tuple[int, int], tuple[np.ndarray, np.ndarray, np.ndarray]],
    pairs: Sequence[tuple[int, int]],
    start_s: float,
    end_s: float,
    block_s: float,
    dt: float,
    warmup_steps: int,
) -> np.ndarray:
    """Per block of one flight and pair, the peak windowed rms it evaluated, m.

    Parameters
    ----------
    traces : mapping
        (watcher, watched) -> (t (n,) s, rms (n, 2) m, holding (n,) bool): a pair's steps
        (:func:`formation_dfd.workflows.detect.stream_flight`).
    pairs : sequence
        The columns, in order; a pair missing from ``traces`` gives NaN.
    start_s, end_s : float
        The flight's span, s; blocks [start + b block_s, start + (b + 1) block_s) that end by
        ``end_s + dt`` (a last, shorter block is dropped).
    warmup_steps : int
        Steps after each (re)start of a pair that it does not evaluate (its warm-up).

    Returns
    -------
    (n_blocks, n_pairs) array, m
        NaN where a pair evaluated less than half of a block.
    """
    n_blocks = math.floor((end_s - start_s + dt) / block_s + 1e-9)
    out = np.full((max(n_blocks, 0), len(pairs)), np.nan)
    per_block = block_s / dt
    for q, pair in enumerate(pairs):
        if pair not in traces or n_blocks <= 0:
            continue
        t, rms, holding = traces[pair]
        live = ~np.asarray(holding, dtype=bool)
        since = np.zeros(t.size, dtype=np.int64)  # steps since the pair last (re)started
        count = -1
        for i in range(t.size):
            count = count + 1 if live[i] else -1
            since[i] = count
        evaluated = live & (since >= warmup_steps)
        block = np.floor((t - start_s) / block_s + 1e-9).astype(np.int64)
        peak = np.fmax(rms[:, 0], rms[:, 1])  # the larger axis (the alarm's crossing)
        for b in range(n_blocks):
            rows = (block == b) & evaluated
            if rows.sum() >= MIN_COVERAGE * per_block:
                out[b, q] = float(peak[rows].max())
    return out


@dataclass(frozen=True)
class BlockLevelFit:
    """The ``run-gumbel`` rule on blocks: the per-flight rate asked, the per-block rate it
    means, the fit (:class:`~formation_dfd.campaigns.run_level.RunLevelFit`, its runs the
    blocks), and what the data can support."""

    rate_per_flight: float
    flight_s: float
    block_s: float
    rate_per_block: float
    fit: RunLevelFit  # the split: fitted on the first two thirds, checked on the last
    factor: float  # c of the thresholds: from every block, at least the largest M_b
    scales_m: np.ndarray  # s_p of the thresholds (m): medians over every block
    gumbel_factor: float  # the Gumbel (1 − p) quantile of every block's M_b
    largest: float  # the largest M_b of every block
    n_blocks: int  # blocks with a peak

    @property
    def floored(self) -> bool:
        """Whether c is the largest block seen rather than the Gumbel quantile."""
        return self.largest > self.gumbel_factor

    @property
    def return_period_blocks(self) -> float:
        """Blocks per false alarm at the per-block rate: 1/p."""
        return 1.0 / self.rate_per_block

    @property
    def extrapolation(self) -> float:
        """How far beyond the fitted blocks the quantile lies: (1/p) / n_fit (≤ 1: within)."""
        return self.return_period_blocks / self.n_blocks

    def warnings(self) -> list[str]:
        """What the data cannot support, one sentence each."""
        fit, p = self.fit, self.rate_per_block
        out = []
        if fit.fit_runs < FEW_FIT_BLOCKS:
            out.append(
                f"{fit.fit_runs} blocks of {self.block_s:g} s fit the Gumbel law: its quantile "
                f"is uncertain; {FEW_FIT_BLOCKS} or more (more or longer flights) narrow it"
            )
        if self.extrapolation > 1.0:
            out.append(
                f"the rate asked, {self.rate_per_flight:g} per {self.flight_s:g} s flight, is "
                f"{p:.2g} per {self.block_s:g} s block (one in {self.return_period_blocks:.0f}): "
                f"{self.extrapolation:.0f} times beyond the {self.n_blocks} blocks, the "
                "threshold is the Gumbel tail's extrapolation, not a rate the data show"
            )
        if self.floored:
            out.append(
                f"the Gumbel quantile ({self.gumbel_factor:.3f}) lies below the largest block "
                f"seen ({self.largest:.3f}): the thresholds are set at that block, the data's "
                "own fault-free peak (too few blocks for the tail)"
            )
        if fit.validation_runs and fit.validation_runs < 3.0 / p:
            out.append(
                f"the {fit.validation_runs} held-out blocks cannot confirm {p:.2g} per block: "
                f"{fit.validation_exceed} false alarms bound it by "
                f"{fit.validation_interval[1]:.2g} (95 %); confirming it would take about "
                f"{math.ceil(3.0 / p)} blocks"
            )
        if fit.validation_runs and fit.validation_interval[0] > p:
            out.append(
                f"the rule fitted on two thirds of the blocks false-alarms on the last third more "
                f"often than {p:.2g} per block: {fit.validation_exceed} of "
                f"{fit.validation_runs}"
            )
        if fit.gev_shape > 0.2:
            out.append(
                f"the free-shape GEV fit gives a heavy tail (shape {fit.gev_shape:.2f} > 0): "
                "the Gumbel quantile may be too low"
            )
        return out


def fit_block_level(
    peaks: np.ndarray, rate_per_flight: float, flight_s: float, block_s: float
) -> BlockLevelFit:
    """Fit the rule to block peaks ((n_blocks, n_pairs) m, blocks in flight order) for a rate
    ``rate_per_flight`` per flight of ``flight_s`` s.

    Raises
    ------
    ValueError
        A rate outside (0, 1), or fewer than :data:`MIN_FIT_BLOCKS` blocks to fit.
    """
    if not (math.isfinite(rate_per_flight) and 0.0 < rate_per_flight < 1.0):
        raise ValueError(f"the false-alarm rate must lie in (0, 1) (got {rate_per_flight!r})")
    x = np.asarray(peaks, dtype=float)
    usable = int(np.sum(np.any(np.isfinite(x), axis=1)))
    n_fit = usable - max(1, round(usable / 3.0)) if usable >= 2 else usable
    if n_fit < MIN_FIT_BLOCKS:
        raise ValueError(
            f"{usable} blocks of {block_s:g} s with a peak, {n_fit} to fit: give at least "
            f"{math.ceil(1.5 * MIN_FIT_BLOCKS)} (more or longer flights, or shorter blocks)"
        )
    from scipy import stats

    x = x[np.any(np.isfinite(x), axis=1)]
    p = rate_per_block(rate_per_flight, flight_s, block_s)
    split = fit_run_level(x, p)
    scales = pair_scales(x)
    m = run_maxima(x, scales)
    m = m[np.isfinite(m)]
    loc, scale = stats.gumbel_r.fit(m)
    gumbel = float(stats.gumbel_r.ppf(1.0 - p, loc, scale))
    largest = float(np.max(m))
    return BlockLevelFit(
        rate_per_flight,
        flight_s,
        block_s,
        p,
        split,
        max(gumbel, largest),
        scales,
        gumbel,
        largest,
        int(m.size),
    )
