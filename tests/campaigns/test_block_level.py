"""Thresholds from blocks of a few flights: the rate per block, the block peaks, the factor.

The peaks are checked against a brute-force loop over the steps; the per-block rate against
the per-flight rate it must compose back to; the factor against the data it may not undercut.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from formation_dfd.campaigns.block_level import (
    MIN_FIT_BLOCKS,
    block_peaks,
    fit_block_level,
    rate_per_block,
)


@given(st.floats(1e-9, 0.99), st.floats(2.0, 100.0), st.integers(1, 50))
def test_independent_blocks_at_the_rate_per_block_give_the_rate_per_flight(p, block, n):
    q = rate_per_block(p, n * block, block)
    assert 0.0 < q <= p * (1 + 1e-12)  # a flight of one block: q = p, to rounding
    # n independent blocks, each false-alarming with q: 1 - (1 - q)^n per flight (1e-9 rel:
    # log1p/expm1 keep the digits that 1 - (1 - x) loses at small rates)
    assert -math.expm1(n * math.log1p(-q)) == pytest.approx(p, rel=1e-9)


@given(st.integers(0, 2**32 - 1), st.integers(0, 30), st.floats(0.3, 3.0))
def test_block_peaks_are_the_largest_evaluated_rms_of_each_block(seed, warmup, block):
    rng = np.random.default_rng(seed)
    dt, n = 0.1, 120
    t = 5.0 + dt * np.arange(n)
    rms = rng.random((n, 2))
    holding = rng.random(n) < 0.15
    traces = {(2, 1): (t, rms, holding)}
    peaks = block_peaks(traces, [(2, 1), (3, 2)], 5.0, t[-1], block, dt, warmup)
    n_blocks = math.floor((t[-1] - 5.0 + dt) / block + 1e-9)
    assert peaks.shape == (n_blocks, 2) and np.all(np.isnan(peaks[:, 1]))
    # brute force: a step is evaluated when it and the `warmup` steps before it all ran
    for b in range(n_blocks):
        best, count = -1.0, 0
        for i in range(n):
            ran = i >= warmup and not any(holding[i - warmup : i + 1])
            if ran and int(np.floor((t[i] - 5.0) / block + 1e-9)) == b:
                best, count = max(best, rms[i].max()), count + 1
        if count >= 0.5 * block / dt:
            assert peaks[b, 0] == best
        else:
            assert np.isnan(peaks[b, 0])


def test_the_factor_never_undercuts_a_block_and_few_blocks_are_refused():
    rng = np.random.default_rng(3)
    peaks = 0.1 + 0.01 * rng.gumbel(size=(12, 3))
    fit = fit_block_level(peaks, 0.01, 40.0, 10.0)
    m = (peaks / np.median(peaks, axis=0)).max(axis=1)
    assert fit.factor >= m.max() and fit.largest == pytest.approx(m.max())
    assert fit.n_blocks == 12 and fit.fit.fit_runs == 8 and fit.fit.validation_runs == 4
    assert any("beyond the 12 blocks" in w for w in fit.warnings())
    with pytest.raises(ValueError, match=f"give at least {math.ceil(1.5 * MIN_FIT_BLOCKS)}"):
        fit_block_level(peaks[:6], 0.01, 40.0, 10.0)
    with pytest.raises(ValueError, match="must lie in"):
        fit_block_level(peaks, 1.0, 40.0, 10.0)
