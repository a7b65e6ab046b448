"""Evaluation rules of the residue: the rms window, a CUSUM and a GLR test (issue 16, item 3).

Sec. III.C of the paper evaluates the residue r of Eq. (13) by its rms over a window τ and
holds it against J_th. Two classical alternatives for "has the watched vehicle's acceleration
changed?" (Basseville and Nikiforov, *Detection of Abrupt Changes*, 1993, §2.2 and §2.4):

* **CUSUM of the residue's energy** (Page's test): z_k = (r_x² + r_y²) / (2 σ²), whose
  fault-free mean is about 1 (σ² the fault-free mean square of one axis, a statistic of the
  design), g_k = max(0, g_{k−1} + z_k − ν) with allowance ν > 1; an alarm when g_k ≥ h. It is
  the recursive counterpart of the rms window: no window length, memory as long as the energy
  stays above ν.
* **GLR of a step in the watched vehicle's acceleration.** A step of size a (m/s², a planar
  vector) at step k0 adds a g(k − k0) to the residue, g the chain's response to
  y(t) = t²/2 (:func:`acceleration_signature`; the chain of Eqs. (13)-(15) is linear in y).
  With S_L = Σ_{j=0}^{L} g(j) r_{k−L+j} (per axis) and E_L = Σ_{j≤L} g(j)², the least-squares
  step from onset k − L is â = S_L / E_L (m/s²), and on white noise of variance σ² the
  log-likelihood ratio of "a step at k − L" against "none", maximised over a, is
  ``|S_L|² / (2 σ² E_L)``. The test is its maximum over the onsets of the last M steps; we state
  it in metres, ``G = max_L |S_L| / √E_L`` (the residue's component along the best onset's
  signature, normalised), so that its thresholds read like the rms window's and need no σ
  (the log-likelihood ratio is G² / (2σ²), a monotone function of G). The maximising onset
  gives the size â, reported with the alarm. S is updated for every onset in O(M) per step
  (S_L(k) = S_{L−1}(k − 1) + g(L) r_k).

**Whitening.** The tests are stated for white noise. We scale the residue (order-0 whitening:
σ from fault-free runs) and do not filter it: a least-squares AR(6) prediction-error filter
fitted on 60 fault-free runs of ``paper`` at 100 Hz (coefficients summing to 0.999: close to a
difference) made every rule slower, because it turns the fault's smooth signature into
something close to its derivative while the residue's innovations are set by the sensors'
sample-and-hold steps (measured on 100 hardovers at equal false-alarm level: the GLR's median
delay 1.39 s whitened, 0.60 s scaled). docs/detection.md D14 gives the figures.

The step functions are plain array functions that Numba compiles into a loop
(:func:`glr_push`, :func:`cusum_push`); :class:`GlrTest` and :class:`CusumTest` hold their
state for one pair and call them sample by sample, and :func:`rule_statistic` runs a whole
recorded residue.

>>> import numpy as np
>>> from formation_dfd.onboard.evaluation import rule_statistic
>>> r = np.full((5, 2), 0.1)  # m: a constant residue
>>> rule_statistic("cusum", r, sigma=0.1, allowance=1.5).tolist()  # z = 1 < ν: nothing grows
[0.0, 0.0, 0.0, 0.0, 0.0]
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from formation_dfd.compiled import jit_inline, loop_jit
from formation_dfd.onboard.chain import DiscreteChain

__all__ = [
    "RULES",
    "CusumTest",
    "GlrTest",
    "acceleration_signature",
    "cusum_push",
    "glr_push",
    "glr_series",
    "rule_statistic",
]

RULES = ("rms", "cusum", "glr")


def acceleration_signature(chain: DiscreteChain, steps: int, dt: float) -> NDArray[np.float64]:
    """The residue's response (m) to a unit step (1 m/s²) in the watched vehicle's acceleration.

    The chain of Eqs. (13)-(15) (``chain``, one axis, exact at step ``dt`` s) from rest, fed
    y(k dt) = (k dt)²/2 (m); ``steps + 1`` samples, the first at the onset. Linear in the step:
    a step of a m/s² adds a times this to r.
    """
    if steps < 0 or not dt > 0.0:
        raise ValueError(f"need steps >= 0 and dt > 0 (got {steps}, {dt})")
    s = np.zeros(chain.gamma.shape[0])
    out = np.empty(steps + 1)
    for k in range(steps + 1):
        y = 0.5 * (k * dt) ** 2
        out[k] = float(chain.c @ s) + chain.d * y
        s = chain.phi @ s + chain.gamma * y
    return out


@jit_inline
def glr_push(sums, sig, energy, rx, ry, size, seen):
    """One sample of the GLR test of a step in acceleration (module docstring).

    ``sums``: (M + 1, 2) S_L per onset lag L = 0..M and axis, updated in place; ``sig``:
    (M + 1,) the signature g (m per m/s²); ``energy``: (M + 1,) its cumulative energy E_L;
    (``rx``, ``ry``): the residue of this sample (m); ``seen``: the samples since the test
    started, this one included (onsets before the start are not tested). Returns
    ``G = max_L |S_L| / √E_L`` (m) and writes the maximising step S_L / E_L (m/s², per axis) into
    ``size`` (2,).
    """
    n = sums.shape[0]
    for q in range(n - 1, 0, -1):
        sums[q, 0] = sums[q - 1, 0] + sig[q] * rx
        sums[q, 1] = sums[q - 1, 1] + sig[q] * ry
    sums[0, 0] = sig[0] * rx
    sums[0, 1] = sig[0] * ry
    best = 0.0
    size[0] = 0.0
    size[1] = 0.0
    for q in range(min(n, seen)):
        e = energy[q]
        if e > 0.0:
            val = (sums[q, 0] * sums[q, 0] + sums[q, 1] * sums[q, 1]) / e
            if val > best:
                best = val
                size[0] = sums[q, 0] / e
                size[1] = sums[q, 1] / e
    return math.sqrt(best)


@jit_inline
def cusum_push(g, z, allowance):
    """One step of Page's CUSUM: max(0, g + z − ν) (``z`` the sample's normalised energy,
    ``allowance`` ν)."""
    x = g + z - allowance
    return x if x > 0.0 else 0.0


# Whole recorded series, called from Python (arrays preallocated: the loop's functions are
# compiled without Numba's allocator).
_jit_series = loop_jit(inline=False, python=True, cache=True)


@_jit_series
def _glr_series(r, sig, energy, sums, size, out, sizes):
    seen = 0
    for k in range(r.shape[0]):
        if math.isfinite(r[k, 0]) and math.isfinite(r[k, 1]):
            seen += 1
            out[k] = glr_push(sums, sig, energy, r[k, 0], r[k, 1], size, seen)
            sizes[k, 0] = size[0]
            sizes[k, 1] = size[1]
        else:  # not watched: the test restarts
            seen = 0
            out[k] = np.nan
            sizes[k, 0] = np.nan
            sizes[k, 1] = np.nan


@_jit_series
def _cusum_series(z, allowance, out):
    g = 0.0
    for k in range(z.shape[0]):
        if math.isfinite(z[k]):
            g = cusum_push(g, z[k], allowance)
            out[k] = g
        else:
            g = 0.0
            out[k] = np.nan


@dataclass
class GlrTest:
    """The GLR test of one pair, sample by sample (module docstring).

    Parameters
    ----------
    signature : array
        m per m/s²: :func:`acceleration_signature` over the onsets tested (M + 1 samples).

    Examples
    --------
    >>> import numpy as np
    >>> g = np.array([0.0, 0.03, 0.04])  # m per m/s²: a made-up signature
    >>> test = GlrTest(g)
    >>> [round(test.update(2.0 * np.array([x, 0.0])), 6) for x in g]  # a 2 m/s² step in x
    [0.0, 0.06, 0.1]
    >>> test.size.round(6).tolist()  # m/s²
    [2.0, 0.0]
    """

    signature: NDArray[np.float64]
    sums: NDArray[np.float64] = field(init=False, repr=False)
    size: NDArray[np.float64] = field(init=False)  # m/s², the step's estimate at the maximum
    seen: int = field(init=False, default=0)

    def __post_init__(self) -> None:
        sig = np.ascontiguousarray(self.signature, dtype=float)
        if sig.ndim != 1 or not sig.size or not np.all(np.isfinite(sig)):
            raise ValueError("the signature must be a non-empty 1-D array of finite numbers")
        self._sig = sig
        self._energy = np.cumsum(sig * sig)
        self.sums = np.zeros((sig.shape[0], 2))
        self.size = np.zeros(2)

    def update(self, residue: ArrayLike) -> float:
        """Feed one residue sample (m, planar axes); returns G (m). ``size`` then holds the
        step's estimate (m/s²) at the best onset.

        Examples
        --------
        >>> round(GlrTest(np.array([0.01])).update([0.03, 0.04]), 12)  # lag 0: the norm of r
        0.05
        """
        r = np.asarray(residue, dtype=float)
        self.seen += 1
        val = glr_push(
            self.sums, self._sig, self._energy, float(r[0]), float(r[1]), self.size, self.seen
        )
        return float(val)

    def log_likelihood_ratio(self, value: float, sigma: float) -> float:
        """G (m) as the log-likelihood ratio G² / (2σ²) on white noise of rms ``sigma`` (m).

        Examples
        --------
        >>> round(GlrTest(np.array([0.01])).log_likelihood_ratio(0.05, 0.01), 12)
        12.5
        """
        return float(value) ** 2 / (2.0 * sigma**2)

    def reset(self) -> None:
        """Start again (a new watched vehicle, a gap): no onset before this point is tested.

        Examples
        --------
        >>> test = GlrTest(np.array([0.01]))
        >>> _ = test.update([0.03, 0.04]); test.reset(); test.seen
        0
        """
        self.sums[:] = 0.0
        self.seen = 0
        self.size[:] = 0.0


@dataclass
class CusumTest:
    """Page's CUSUM of the residue's normalised energy for one pair (module docstring).

    Examples
    --------
    >>> test = CusumTest(sigma=0.1, allowance=1.5)
    >>> [test.update([0.2, 0.0]) for _ in range(3)]  # z = 2 each: g grows by z − ν = 0.5
    [0.5, 1.0, 1.5]
    """

    sigma: float  # m, fault-free rms of one axis
    allowance: float  # ν, > 1
    g: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.sigma) and self.sigma > 0.0):
            raise ValueError(f"sigma must be a positive number of metres (got {self.sigma!r})")
        if not self.allowance > 1.0:
            raise ValueError(
                f"the allowance must exceed 1, the fault-free mean of the normalised energy "
                f"(got {self.allowance!r})"
            )

    def update(self, residue: ArrayLike) -> float:
        """Feed one residue sample (m); returns g (dimensionless).

        Examples
        --------
        >>> CusumTest(sigma=0.1, allowance=1.5).update([0.0, 0.0])  # never below 0
        0.0
        """
        r = np.asarray(residue, dtype=float)
        z = (r[0] * r[0] + r[1] * r[1]) / (2.0 * self.sigma**2)
        self.g = float(cusum_push(self.g, z, self.allowance))
        return self.g

    def reset(self) -> None:
        """Start again from g = 0.

        Examples
        --------
        >>> test = CusumTest(sigma=0.1, allowance=1.5)
        >>> _ = test.update([0.2, 0.0]); test.reset(); test.g
        0.0
        """
        self.g = 0.0


def glr_series(
    residue: ArrayLike, signature: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The GLR statistic G (m) and the step's estimate (m/s², (n, 2)) over a recorded residue
    ((n, 2) m at the loop's step; NaN where not watched: the test restarts)."""
    r = np.ascontiguousarray(residue, dtype=float)
    test = GlrTest(np.asarray(signature, dtype=float))
    out = np.empty(r.shape[0])
    sizes = np.empty((r.shape[0], 2))
    _glr_series(r, test._sig, test._energy, test.sums, np.zeros(2), out, sizes)
    return out, sizes


def rule_statistic(
    rule: str,
    residue: ArrayLike,
    *,
    sigma: float = 1.0,
    window_steps: int = 100,
    allowance: float = 1.5,
    signature: ArrayLike | None = None,
) -> NDArray[np.float64]:
    """A rule's statistic over a recorded residue sampled at the loop's step.

    ``residue``: (n, 2) m, NaN where the pair is not watched (the rule restarts). ``"rms"``:
    the larger axis's rms over ``window_steps`` (m, Sec. III.C, NaN until the window has
    filled); ``"cusum"``: g (``sigma``, ``allowance``); ``"glr"``: G in m (``signature``).
    """
    r = np.asarray(residue, dtype=float)
    if r.ndim != 2 or r.shape[1] != 2:
        raise ValueError(f"residue must be (n, 2) (got shape {r.shape})")
    if rule == "rms":
        if window_steps < 1:
            raise ValueError(f"window_steps must be >= 1 (got {window_steps})")
        sq = r * r
        c = np.cumsum(np.vstack([np.zeros((1, 2)), np.where(np.isfinite(sq), sq, 0.0)]), axis=0)
        bad = np.cumsum(np.concatenate(([0], ~np.isfinite(sq).all(axis=1))))
        out = np.full(r.shape[0], np.nan)
        n = window_steps
        if r.shape[0] >= n:
            ms = (c[n:] - c[:-n]) / n
            full = (bad[n:] - bad[:-n]) == 0
            out[n - 1 :] = np.where(full, np.sqrt(np.max(ms, axis=1)), np.nan)
        return out
    if rule == "cusum":
        CusumTest(sigma, allowance)  # validates
        z = (r[:, 0] ** 2 + r[:, 1] ** 2) / (2.0 * sigma**2)
        out = np.empty(r.shape[0])
        _cusum_series(np.ascontiguousarray(z), float(allowance), out)
        return out
    if rule == "glr":
        if signature is None:
            raise ValueError("the GLR needs the signature (acceleration_signature)")
        return glr_series(r, np.asarray(signature, dtype=float))[0]
    raise ValueError(f"unknown rule {rule!r}: one of {', '.join(RULES)}")
