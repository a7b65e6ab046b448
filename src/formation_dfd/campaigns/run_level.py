"""False-alarm rates per run, not per pair: an extreme-value fit of each run's largest peak.

A run raises a false alarm if *any* of its detectors does. With per-pair thresholds set at a
per-pair rate P (``quantile``), a run of about fifteen pairs false-alarms at up to about 15 P;
with ``max-margin`` the rate is whatever the margin gives. The ``run-gumbel`` rule sets the rate
of the run instead (issue 16, item 4):

1. Each pair's scale s_p is the median of its fault-free peaks over the calibration runs (a
   robust size of that pair's residue; a leader's watcher and a follower's differ by 10 %).
2. Each run r gives one number, its largest peak relative to those scales,
   M_r = max_p peak_{r,p} / s_p. The run false-alarms with thresholds J_p = c s_p exactly
   when M_r > c, so a common factor c with P(M > c) = P sets the rate of the run.
3. M is a maximum (over pairs, and over the run's windows), so its tail is that of an
   extreme-value law; the windowed rms of Gaussian noise has a light (exponential-type) tail,
   hence the Gumbel law (the generalised extreme-value law with shape 0). c is the Gumbel
   (1 − P) quantile, by maximum likelihood on the calibration runs (scipy.stats.gumbel_r):
   1e-3 per run from a few hundred runs, where the empirical quantile would need about 3000.
   The free-shape GEV fit is made beside it: its shape ξ near 0 supports the choice; where
   ξ > 0 (a heavier tail than Gumbel's) c is the GEV's (1 − P) quantile if that is higher, so
   that the rule errs towards fewer false alarms (measured: ξ = −0.07 for the 1 s window of
   ``paper``, +0.07 for a 0.5 s window, whose GEV quantile is 2 % higher), and a clearly
   positive ξ is a warning.
4. Validation: the rule is fitted on the first runs and checked on the others, seeds disjoint
   from the fit: the number of validation runs with M_r > c, their rate and its exact 95 %
   (Clopper–Pearson) interval. With n validation runs and a rate of 1e-3, the interval can
   only show the rate is not much larger (0 of 300: upper bound 1.2 %).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "RunLevelFit",
    "clopper_pearson",
    "fit_run_level",
    "pair_scales",
    "run_maxima",
    "validation_split",
]


def pair_scales(peaks: np.ndarray) -> np.ndarray:
    """Per pair, the median of its finite peaks over the runs (m); NaN for a pair with none.

    ``peaks``: (n_runs, n_pairs), m, NaN where a pair was not watched long enough.
    """
    x = np.asarray(peaks, dtype=float)
    out = np.full(x.shape[1], np.nan)
    for p in range(x.shape[1]):
        col = x[:, p][np.isfinite(x[:, p])]
        if col.size:
            out[p] = float(np.median(col))
    return out


def run_maxima(peaks: np.ndarray, scales: np.ndarray) -> np.ndarray:
    """M_r = max over the pairs with a scale of peak_{r,p} / s_p (dimensionless), one per run;
    NaN for a run with no finite relative peak."""
    x = np.asarray(peaks, dtype=float)
    s = np.asarray(scales, dtype=float)
    use = np.isfinite(s) & (s > 0.0)
    rel = x[:, use] / s[use]
    rel = np.where(np.isfinite(rel), rel, -np.inf)
    m = rel.max(axis=1) if rel.shape[1] else np.full(x.shape[0], -np.inf)
    return np.where(np.isfinite(m), m, np.nan)


def validation_split(n_runs: int, validation_fraction: float = 1.0 / 3.0) -> tuple[slice, slice]:
    """The runs the rule is fitted on (the first ones) and those it is checked on (the last
    ``validation_fraction``, at least one each when n_runs ≥ 2)."""
    if n_runs < 2:
        return slice(0, n_runs), slice(n_runs, n_runs)
    n_val = min(max(1, round(n_runs * validation_fraction)), n_runs - 1)
    return slice(0, n_runs - n_val), slice(n_runs - n_val, n_runs)


def clopper_pearson(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """The exact (Clopper–Pearson) interval of a rate seen k times in n trials."""
    from scipy.stats import beta

    if n <= 0:
        return (0.0, 1.0)
    a = (1.0 - confidence) / 2.0
    lo = 0.0 if k == 0 else float(beta.ppf(a, k, n - k + 1))
    hi = 1.0 if k == n else float(beta.ppf(1.0 - a, k + 1, n - k))
    return lo, hi


@dataclass(frozen=True)
class RunLevelFit:
    """The ``run-gumbel`` rule on one calibration: the factor c and how it was set and checked."""

    rate: float  # the target false-alarm probability per run
    factor: float  # c: J_p = c s_p
    scales_m: np.ndarray  # s_p per pair (m), NaN for a pair without peaks
    gumbel_loc: float
    gumbel_scale: float
    gev_shape: float  # ξ of the free-shape GEV fit (scipy's c = −ξ); ξ > 0 may raise c
    fit_runs: int
    fit_largest: float  # max M_r over the fit runs
    fit_exceed: int  # fit runs with M_r > c
    validation_runs: int
    validation_exceed: int
    validation_interval: tuple[float, float]  # 95 % Clopper–Pearson of the rate

    @property
    def validation_rate(self) -> float:
        return self.validation_exceed / self.validation_runs if self.validation_runs else math.nan

    def warnings(self) -> list[str]:
        """What makes this fit weaker than it looks, one sentence each."""
        out = []
        if self.fit_runs < 50:
            out.append(
                f"{self.fit_runs} runs fit the Gumbel law: its 1 - P quantile is uncertain; "
                "give a few hundred"
            )
        if self.validation_runs and self.validation_interval[0] > self.rate:
            out.append(
                f"the validation runs false-alarm more often than {self.rate:g} per run: "
                f"{self.validation_exceed} of {self.validation_runs}, 95 % interval "
                f"{self.validation_interval[0]:.2g}-{self.validation_interval[1]:.2g}"
            )
        if self.gev_shape > 0.2:
            out.append(
                f"the free-shape GEV fit gives a heavy tail (shape {self.gev_shape:.2f} > 0): "
                "the Gumbel quantile may be too low"
            )
        return out


def fit_run_level(
    peaks: np.ndarray, rate: float, validation_fraction: float = 1.0 / 3.0
) -> RunLevelFit:
    """Fit the ``run-gumbel`` rule to per-run, per-pair fault-free peaks (m), runs in seed order.

    The scales and the Gumbel law come from the first runs, the check from the last
    ``validation_fraction`` of them (see the module's docstring). Raises ValueError for a rate
    outside (0, 1) or fewer than 3 fit runs with a finite maximum.
    """
    from scipy import stats

    if not (math.isfinite(rate) and 0.0 < rate < 1.0):
        raise ValueError(f"the false-alarm rate must lie in (0, 1) (got {rate!r})")
    x = np.asarray(peaks, dtype=float)
    fit_rows, val_rows = validation_split(x.shape[0], validation_fraction)
    scales = pair_scales(x[fit_rows])
    m_fit = run_maxima(x[fit_rows], scales)
    m_fit = m_fit[np.isfinite(m_fit)]
    if m_fit.size < 3:
        raise ValueError(f"{m_fit.size} runs with a peak to fit: give at least 3")
    loc, scale = stats.gumbel_r.fit(m_fit)
    factor = float(stats.gumbel_r.ppf(1.0 - rate, loc, scale))
    shape_c, gev_loc, gev_scale = stats.genextreme.fit(m_fit)
    if -shape_c > 0.0:  # scipy's c = −ξ: a heavier tail than Gumbel's
        factor = max(factor, float(stats.genextreme.ppf(1.0 - rate, shape_c, gev_loc, gev_scale)))
    m_val = run_maxima(x[val_rows], scales)
    m_val = m_val[np.isfinite(m_val)]
    k = int(np.sum(m_val > factor))
    return RunLevelFit(
        rate=rate,
        factor=factor,
        scales_m=scales,
        gumbel_loc=float(loc),
        gumbel_scale=float(scale),
        gev_shape=float(-shape_c),
        fit_runs=int(m_fit.size),
        fit_largest=float(np.max(m_fit)),
        fit_exceed=int(np.sum(m_fit > factor)),
        validation_runs=int(m_val.size),
        validation_exceed=k,
        validation_interval=clopper_pearson(k, int(m_val.size)),
    )
