"""The evaluation rules (onboard/evaluation.py) against direct computations.

The GLR's O(M) recursion against the brute-force sum over every onset; its size estimate
against a residue made of a known step; the signature against SciPy's own zero-order-hold
simulation of the continuous chain and against the chain's ramp bias (a step in acceleration is
a ramp in velocity, so r grows as β v with β = C M1, the cruise bias of a 1 m/s cruise); the
CUSUM against its closed form; the rms rule against the loop's own window.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.signal
from hypothesis import given, settings
from hypothesis import strategies as st

from formation_dfd.designs.design_file import PACKAGED_DESIGN, load_design
from formation_dfd.onboard.chain import discrete_chain
from formation_dfd.onboard.detector import window_push
from formation_dfd.onboard.evaluation import (
    CusumTest,
    GlrTest,
    acceleration_signature,
    glr_series,
    rule_statistic,
)
from formation_dfd.onboard.observer import chain_matrices

DT = 0.01  # s, the loop's step


@pytest.fixture(scope="module")
def chain_and_matrices():
    design = load_design(PACKAGED_DESIGN)
    obs, nominal = design.observers["followers"], design.nominals["followers"]
    omega, xi = nominal
    a_star = np.array([[0.0, 1.0], [-(omega**2), -2.0 * xi * omega]])
    return discrete_chain(obs, nominal, 0.05, DT), chain_matrices(obs, a_star, 0.05)


def test_signature_is_scipy_zoh_response(chain_and_matrices):
    chain, (a, b, c, d) = chain_and_matrices
    steps = 300
    g = acceleration_signature(chain, steps, DT)
    disc = scipy.signal.cont2discrete((a, b, c, d), DT, method="zoh")
    t = np.arange(steps + 1) * DT
    _, y, _ = scipy.signal.dlsim((*disc[:4], DT), 0.5 * t**2)
    # Both are the exact ZOH response; they differ by rounding only (|g| <= 0.2 m here, the
    # measured difference is ~1e-15 m).
    np.testing.assert_allclose(g, y[:, 0], rtol=0, atol=1e-12)


def test_signature_grows_as_the_ramp_bias(chain_and_matrices):
    """Long after the step, r = β v + const with v = t (m/s per m/s² of step) and β = C M1."""
    chain, _ = chain_and_matrices
    g = acceleration_signature(chain, 20_000, DT)  # 200 s: the slowest pole (τ_f) has settled
    beta = float(chain.c @ chain.m1)
    slope = (g[-1] - g[-1001]) / (1000 * DT)
    # The remaining transient at 200 s is e^{-200/τ} of the slowest pole; 1e-6 s is its bound.
    assert slope == pytest.approx(beta, abs=1e-6)


@given(st.integers(min_value=1, max_value=40), st.integers(min_value=0, max_value=2**31))
@settings(max_examples=25, deadline=None)
def test_glr_recursion_is_the_brute_force_maximum(m, seed):
    rng = np.random.default_rng(seed)
    sig = rng.normal(size=m + 1)
    r = rng.normal(scale=float(rng.uniform(0.1, 2.0)), size=(80, 2))
    got, size = glr_series(r, sig)
    energy = np.cumsum(sig**2)
    for k in range(r.shape[0]):
        best, best_size = 0.0, np.zeros(2)
        for lag in range(min(k, m) + 1):
            s = sum(sig[q] * r[k - lag + q] for q in range(lag + 1))
            if float(s @ s) / energy[lag] > best:
                best, best_size = float(s @ s) / energy[lag], s / energy[lag]
        # Sums of at most 41 products of O(1) numbers: rounding well under 1e-10.
        assert got[k] == pytest.approx(math.sqrt(best), rel=1e-10, abs=1e-12)
        np.testing.assert_allclose(size[k], best_size, rtol=1e-9, atol=1e-12)


def test_glr_estimates_the_step(chain_and_matrices):
    chain, _ = chain_and_matrices
    m = 100
    g = acceleration_signature(chain, m, DT)
    a = np.array([1.5, -0.7])  # m/s²
    k0 = 40
    n = k0 + m + 1
    r = np.zeros((n, 2))
    r[k0:] = np.outer(g, a)
    test = GlrTest(g)
    for k in range(n):
        value = test.update(r[k])
    # At the last sample the true onset is lag M, whose statistic is |a| √E_M exactly, and no
    # other onset can beat the true one on a noiseless step (Cauchy-Schwarz).
    assert value == pytest.approx(math.sqrt(float(a @ a) * float(np.sum(g**2))), rel=1e-12)
    np.testing.assert_allclose(test.size, a, rtol=1e-12)


def test_glr_restarts_where_not_watched():
    sig = np.ones(5)
    r = np.ones((12, 2))
    r[6] = np.nan
    stat = rule_statistic("glr", r, signature=sig)
    assert math.isnan(stat[6])
    np.testing.assert_allclose(stat[7:12], stat[0:5])


def test_cusum_closed_form():
    z_level = 3.0  # normalised energy (r_x² + r_y²)/(2σ²) of a constant residue
    sigma = 0.02
    r = np.full((50, 2), sigma * math.sqrt(z_level))
    g = rule_statistic("cusum", r, sigma=sigma, allowance=1.5)
    np.testing.assert_allclose(g, (np.arange(50) + 1) * (z_level - 1.5), rtol=1e-12)
    quiet = rule_statistic("cusum", r * 0.5, sigma=sigma, allowance=1.5)  # z = 0.75 < ν
    assert np.all(quiet == 0.0)
    test = CusumTest(sigma, 1.5)
    for row in r[:10]:
        test.update(row)
    assert test.g == pytest.approx(g[9], rel=1e-12)


def test_rms_rule_is_the_loops_window():
    rng = np.random.default_rng(4)
    r = rng.normal(scale=0.05, size=(350, 2))
    n = 100
    ring = np.zeros((2, n))
    rsum = np.zeros(2)
    loop = np.empty(350)
    for k in range(350):
        loop[k] = max(window_push(ring[a], rsum, a, k % n, r[k, a]) for a in range(2))
    got = rule_statistic("rms", r, window_steps=n)
    # The loop's window is exact from the first full ring on; sums of 100 squares of 0.05 m
    # round at ~1e-17 m².
    np.testing.assert_allclose(got[n - 1 :], loop[n - 1 :], rtol=1e-10)
    assert np.all(np.isnan(got[: n - 1]))


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"rule": "cusum", "sigma": 0.0}, "sigma must be a positive"),
        ({"rule": "cusum", "sigma": 0.1, "allowance": 1.0}, "allowance must exceed 1"),
        ({"rule": "glr"}, "needs the signature"),
        ({"rule": "median"}, "unknown rule 'median'"),
    ],
)
def test_bad_settings_are_named(kwargs, message):
    rule = kwargs.pop("rule")
    with pytest.raises(ValueError, match=message):
        rule_statistic(rule, np.zeros((5, 2)), **kwargs)
