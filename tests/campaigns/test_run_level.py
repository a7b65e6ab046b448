"""The run-gumbel rule: a false-alarm rate per run from a Gumbel fit of each run's largest peak.

Checked against independent computations: the Gumbel quantile in closed form
(loc − scale · ln(−ln(1 − P))), the Clopper–Pearson bounds in closed form (k = 0, k = n) and
against SciPy's binomtest, a run's false alarm counted pair by pair, and the rate measured on
validation runs drawn from the law that was fitted; then on a short real calibration.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from formation_dfd.campaigns import run_level as rl
from formation_dfd.cli import main

SHORT = ["paper", "--vehicles", "4", "--duration", "30", "--seeds", "6", "--workers", "1"]


def gumbel_peaks(rng, n_runs: int, scales: np.ndarray, loc=1.0, scale=0.05) -> np.ndarray:
    """Per-run, per-pair peaks whose run maximum relative to ``scales`` is exactly Gumbel:
    one pair carries the run's maximum, the others sit below it."""
    m = rng.gumbel(loc, scale, size=n_runs)
    rel = m[:, None] * rng.uniform(0.5, 1.0, size=(n_runs, scales.size))
    rel[np.arange(n_runs), rng.integers(0, scales.size, n_runs)] = m
    return rel * scales


def test_the_factor_is_the_gumbel_quantile_of_the_run_maxima():
    rng = np.random.default_rng(1)
    scales = np.array([0.12, 0.15, 0.16])
    peaks = gumbel_peaks(rng, 30000, scales)
    fit = rl.fit_run_level(peaks, 1e-3)
    # The medians of the pairs are not the scales used to draw them, so compare the factor
    # with the closed form applied to the maxima the fit saw, relative to its own scales.
    fit_rows, _ = rl.validation_split(peaks.shape[0])
    m = rl.run_maxima(peaks[fit_rows], fit.scales_m)
    from scipy import stats

    loc, scale = stats.gumbel_r.fit(m)
    gumbel_quantile = loc - scale * math.log(-math.log(1 - 1e-3))
    c, gev_loc, gev_scale = stats.genextreme.fit(m)
    gev_quantile = stats.genextreme.ppf(1 - 1e-3, c, gev_loc, gev_scale)
    expected = max(gumbel_quantile, gev_quantile) if -c > 0 else gumbel_quantile
    assert fit.factor == pytest.approx(expected, rel=1e-12)
    # A Gumbel sample: whichever law sets it, the two quantiles agree closely.
    assert fit.factor == pytest.approx(gumbel_quantile, rel=0.01)
    # And the fitted law is the one drawn: its location and scale within 5 standard errors
    # (MLE of 20000 samples: about 0.0004 and 0.0003 here).
    s_true = 1.0 / np.median(peaks[fit_rows] / scales, axis=0)  # how the medians rescaled M
    assert np.allclose(s_true, s_true[0], rtol=0.02)
    assert fit.gumbel_loc == pytest.approx(s_true[0] * 1.0, abs=0.003)
    assert fit.gumbel_scale == pytest.approx(s_true[0] * 0.05, abs=0.0015)
    assert abs(fit.gev_shape) < 0.05  # a Gumbel sample: the free shape near 0


def test_a_heavier_tail_than_gumbels_sets_the_factor_by_the_gev_quantile():
    # Run maxima from a GEV law of shape ξ = 0.2 (scipy's c = −0.2): the Gumbel quantile
    # would be too low; the rule takes the GEV's, and the validation rate holds the target.
    from scipy import stats

    rng = np.random.default_rng(5)
    scales = np.array([0.12, 0.15])
    n_runs = 30000
    m = stats.genextreme.rvs(-0.2, loc=1.0, scale=0.05, size=n_runs, random_state=rng)
    rel = m[:, None] * rng.uniform(0.5, 1.0, size=(n_runs, scales.size))
    rel[np.arange(n_runs), rng.integers(0, scales.size, n_runs)] = m
    fit = rl.fit_run_level(rel * scales, 0.01)
    assert fit.gev_shape == pytest.approx(0.2, abs=0.03)  # 3 standard errors of the MLE
    fit_rows, _ = rl.validation_split(n_runs)
    maxima = rl.run_maxima((rel * scales)[fit_rows], fit.scales_m)
    loc, scale = stats.gumbel_r.fit(maxima)
    assert fit.factor > stats.gumbel_r.ppf(0.99, loc, scale) * 1.01
    # 10000 validation runs at 1 %: 100 expected, σ = 10 (measured 0.94 %); the Gumbel factor
    # would give 2.8 % here.
    assert fit.validation_rate == pytest.approx(0.01, abs=0.003)


def test_a_run_false_alarms_exactly_when_its_largest_relative_peak_passes_the_factor():
    rng = np.random.default_rng(2)
    peaks = rng.uniform(0.05, 0.2, size=(400, 5))
    peaks[rng.random((400, 5)) < 0.1] = np.nan  # pairs not watched long enough
    scales = rl.pair_scales(peaks)
    c = 1.4
    by_pair = np.any(np.nan_to_num(peaks, nan=-1.0) > c * scales, axis=1)
    assert np.array_equal(rl.run_maxima(peaks, scales) > c, by_pair)
    assert np.allclose(scales, np.nanmedian(peaks, axis=0))


def test_the_rate_measured_on_validation_runs_is_the_target():
    rng = np.random.default_rng(3)
    peaks = gumbel_peaks(rng, 9000, np.array([0.1, 0.11, 0.12, 0.13]))
    fit = rl.fit_run_level(peaks, 0.02)
    assert fit.validation_runs == 3000 and fit.fit_runs == 6000
    lo, hi = fit.validation_interval
    assert lo <= 0.02 <= hi  # at 95 %: this seed's draw (measured 0.0197) inside, as expected
    assert fit.validation_rate == pytest.approx(0.02, abs=0.006)  # 2.4 binomial σ
    assert fit.warnings() == []


def test_clopper_pearson_against_closed_forms_and_scipy():
    from scipy.stats import binomtest

    n = 300
    lo, hi = rl.clopper_pearson(0, n)
    assert lo == 0.0 and hi == pytest.approx(1 - 0.025 ** (1 / n), rel=1e-10)  # 1.22 %
    lo, hi = rl.clopper_pearson(n, n)
    assert hi == 1.0 and lo == pytest.approx(0.025 ** (1 / n), rel=1e-10)
    ci = binomtest(7, 200).proportion_ci(confidence_level=0.95, method="exact")
    assert rl.clopper_pearson(7, 200) == pytest.approx((ci.low, ci.high), rel=1e-9)


@settings(max_examples=100, deadline=None)
@given(st.integers(min_value=0, max_value=5000), st.floats(min_value=0.01, max_value=0.9))
def test_the_validation_runs_are_disjoint_from_the_fit_runs(n, fraction):
    fit, val = rl.validation_split(n, fraction)
    rows = list(range(n))
    assert rows[fit] + rows[val] == rows  # every run once, the fit first
    if n >= 2:
        assert len(rows[fit]) >= 1 and len(rows[val]) >= 1


def test_bad_rates_and_too_few_runs_are_refused():
    peaks = np.ones((10, 2))
    with pytest.raises(ValueError, match=r"rate must lie in \(0, 1\)"):
        rl.fit_run_level(peaks, 0.0)
    with pytest.raises(ValueError, match="2 runs with a peak to fit"):
        rl.fit_run_level(np.ones((3, 2)), 0.01)


def test_a_short_calibration_writes_the_run_level_rule_and_its_check(tmp_path, capsys):
    out = tmp_path / "t"
    argv = ["thresholds", *SHORT, "--rule", "run-gumbel", "--false-alarm-rate", "0.01"]
    assert main([*argv, "--out", str(out)]) == 0
    doc = json.loads((out / "thresholds.json").read_text(encoding="utf-8"))
    assert doc["rule"] == "run-gumbel" and doc["false_alarm_rate"] == 0.01
    assert doc["false_alarm_rate_is"] == "per run (any of its pairs)"
    fit, val = doc["run_level"], doc["validation"]
    assert fit["fit_seeds"] == {"first": 1_000_000, "count": 4}
    assert val["seeds"] == {"first": 1_000_004, "count": 2}  # disjoint from the fit
    factor = fit["factor"]
    medians = {}
    peaks = (out / "peaks.csv").read_text().splitlines()[1:]
    for row in peaks:
        seed, v, j, peak = row.split(",")
        if int(seed) < 1_000_004 and peak:
            medians.setdefault((int(v), int(j)), []).append(float(peak))
    for p in doc["pairs"]:
        median = float(np.median(medians[(p["watcher"], p["watched"])]))
        assert p["threshold_m"] == pytest.approx(factor * median, rel=1e-12)
    err = capsys.readouterr().err
    assert "4 runs fit the Gumbel law" in err  # too few: said, not hidden
