"""The plan channel's fault-free template: the mean residue along the plan, learnt from flights.

The plan channel (:mod:`formation_dfd.onboard.plan_check`) holds a watched vehicle's velocity
to the plan's. Where the string turns, a fault-free vehicle departs from that model in the
same way every time it passes the same place: it cuts the corner, lags the turn and re-forms
on the next leg, pushed the same way by the same steady wind. The corner allowance J_c has
to cover that whole departure, and a fault at a corner is then found only once it exceeds it.
A flight log of a few fault-free laps says what the departure is, place by place: the mean
residue r̄(s) of each pair at arc ``s`` (m) of the watched vehicle's plan, in bins of
``bin_m`` metres. The detector then holds ``r − r̄(s)`` to its threshold, and J_c covers only
the spread around the mean (docs/telemetry.md, "The fault-free template").

This goes beyond the paper, whose detectors hold no record of earlier flights. It is learnt
by ``formation-dfd thresholds --telemetry`` when the formation file asks for it
(``[detection] plan_template = BIN_M``), saved with the thresholds it was calibrated with,
and used by ``detect`` and :class:`~formation_dfd.onboard.stream.StreamingDetector`. Our own
simulator's loop runs without it: the template is a record of one mission's flights, the
paper's experiment has none.

The functions are plain NumPy; the channel reads the template once per plan look-up
(every :data:`~formation_dfd.onboard.plan_check.PLAN_LOOKUP_STEPS` steps).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from formation_dfd.errors import ModelError

__all__ = ["PlanTemplate", "learn_plan_template"]


@dataclass(frozen=True, eq=False)
class PlanTemplate:
    """A pair's mean fault-free plan residue along the watched vehicle's plan.

    Attributes
    ----------
    bin_m : float
        Width of the arc bins, m.
    length_m : float
        Length of the plan, m (arcs wrap round it on a closed plan).
    closed : bool
        Whether the plan is a loop.
    mean : (n_bins, 2) array
        The mean residue r̄ (m/s, x and y) in each bin; bins no sample fell in are filled by
        linear interpolation between their neighbours along the plan.
    samples : (n_bins,) array of int
        How many samples each bin's mean is of (0: interpolated).
    spread : (n_bins, 2) array
        The samples' standard deviation about the mean in each bin (m/s, x and y; 0 for a
        bin of fewer than two samples): what the template leaves to the threshold.

    Examples
    --------
    >>> import numpy as np
    >>> t = PlanTemplate(1.0, 3.0, True, np.array([[0.1, 0.0], [0.2, 0.0], [0.3, 0.0]]),
    ...                  np.array([5, 5, 5]), np.zeros((3, 2)))
    >>> t.at(1.5), t.at(3.2)  # m/s at arc 1.5 m and (wrapped round) 0.2 m
    ((0.2, 0.0), (0.1, 0.0))
    """

    bin_m: float
    length_m: float
    closed: bool
    mean: NDArray[np.float64]
    samples: NDArray[np.int64]
    spread: NDArray[np.float64]

    def at(self, arc: float) -> tuple[float, float]:
        """r̄ (m/s, x and y) at arc ``arc`` (m): the bin it falls in (wrapped round a closed
        plan, clipped to an open plan's ends); (0, 0) for an arc that is not a number.

        Examples
        --------
        >>> import numpy as np
        >>> t = PlanTemplate(1.0, 2.0, False, np.array([[0.1, 0.0], [0.2, 0.0]]),
        ...                  np.array([4, 4]), np.zeros((2, 2)))
        >>> t.at(0.5), t.at(7.0), t.at(float("nan"))  # m/s; past the open plan's end: its last
        ((0.1, 0.0), (0.2, 0.0), (0.0, 0.0))
        """
        if not math.isfinite(arc):
            return 0.0, 0.0
        b = _wrap(math.floor(arc / self.bin_m), self.mean.shape[0], self.closed)
        return float(self.mean[b, 0]), float(self.mean[b, 1])

    def to_dict(self) -> dict:
        """JSON-ready: the bins' means and spreads (m/s, rounded to 1e-6) and sample counts.

        Examples
        --------
        >>> import numpy as np
        >>> mean = np.array([[0.1, 0.0], [0.2, 0.0]])
        >>> t = PlanTemplate(1.0, 2.0, False, mean, np.array([3, 0]), np.zeros((2, 2)))
        >>> PlanTemplate.from_dict(t.to_dict()).at(1.0)
        (0.2, 0.0)
        """
        return {
            "bin_m": self.bin_m,
            "length_m": self.length_m,
            "closed": self.closed,
            "mean_m_s": [[round(float(x), 6), round(float(y), 6)] for x, y in self.mean],
            "samples": [int(c) for c in self.samples],
            "spread_m_s": [[round(float(x), 6), round(float(y), 6)] for x, y in self.spread],
        }

    @classmethod
    def from_dict(cls, doc: dict) -> PlanTemplate:
        """Read :meth:`to_dict`'s document back.

        Raises
        ------
        ModelError
            A document that is not a template (one line naming what is wrong).

        Examples
        --------
        >>> t = PlanTemplate.from_dict(
        ...     {"bin_m": 2.0, "length_m": 4.0, "closed": True, "samples": [9, 9],
        ...      "mean_m_s": [[0.1, 0.0], [0.0, -0.1]], "spread_m_s": [[0.02, 0.02]] * 2})
        >>> t.at(3.0), t.spread[1].tolist()  # m/s
        ((0.0, -0.1), [0.02, 0.02])
        >>> PlanTemplate.from_dict({"bin_m": 1.0})
        Traceback (most recent call last):
        ...
        formation_dfd.errors.ModelError: a plan template needs bin_m, length_m, closed, ...
        """
        try:
            mean = np.asarray(doc["mean_m_s"], dtype=np.float64)
            samples = np.asarray(doc["samples"], dtype=np.int64)
            spread = np.asarray(doc["spread_m_s"], dtype=np.float64)
            bin_m, length = float(doc["bin_m"]), float(doc["length_m"])
            closed = bool(doc["closed"])
        except (KeyError, TypeError, ValueError) as exc:
            raise ModelError(
                "a plan template needs bin_m, length_m, closed, mean_m_s, samples, spread_m_s "
                f"({exc})"
            ) from None
        shapes = spread.shape == mean.shape and samples.shape == (mean.shape[0],)
        if mean.ndim != 2 or mean.shape[1] != 2 or not shapes:
            raise ModelError(
                "a plan template's mean_m_s and spread_m_s are lists of [x, y] per bin, samples "
                "one count per bin"
            )
        if not (bin_m > 0.0 and length > 0.0 and np.all(np.isfinite(mean))):
            raise ModelError("a plan template's bin_m and length_m are > 0 m and its means finite")
        return cls(bin_m, length, closed, mean, samples, spread)


def learn_plan_template(
    arcs: Sequence[ArrayLike],
    residues: Sequence[ArrayLike],
    length_m: float,
    closed: bool,
    bin_m: float,
) -> PlanTemplate:
    """The mean plan residue per arc bin over fault-free flights.

    Parameters
    ----------
    arcs : sequence of (n_k,) arrays
        Per flight, the watched vehicle's arc on its plan at each step (m; NaN: not
        evaluated, such as a step held by a gap or before the channel is armed).
    residues : sequence of (n_k, 2) arrays
        The channel's residue r at the same steps (m/s), without any template.
    length_m : float
        The plan's length, m.
    closed : bool
        Whether the plan is a loop (arcs wrap round it).
    bin_m : float
        Bin width, m (> 0, at most the plan's length).

    Returns
    -------
    PlanTemplate
        The bins' means; a bin no sample fell in takes the linear interpolation of the nearest
        bins that have some (round the loop on a closed plan, the nearest one past an open
        plan's last), so that a vehicle a little off where the flights went is not held to
        an uncorrected residue.

    Raises
    ------
    ModelError
        A bin width out of range, arrays that do not match, or no sample at all.

    Examples
    --------
    Two passes over a 4 m closed plan, every sample of the second metre 0.5 m/s along x:

    >>> import numpy as np
    >>> arcs = [np.array([0.2, 1.2, 1.4, 3.5])]
    >>> r = [np.array([[0.0, 0.0], [0.5, 0.0], [0.5, 0.0], [0.1, 0.0]])]
    >>> t = learn_plan_template(arcs, r, 4.0, True, 1.0)
    >>> t.mean[:, 0].round(3).tolist(), t.samples.tolist()  # bin 2 interpolated
    ([0.0, 0.5, 0.3, 0.1], [1, 2, 0, 1])
    """
    if not (math.isfinite(bin_m) and 0.0 < bin_m <= length_m):
        raise ModelError(
            f"plan_template: a bin of {bin_m!r} m; give 0 < bin <= the plan's {length_m:g} m"
        )
    if len(arcs) != len(residues):
        raise ModelError("plan template: one residue array per arc array")
    n = max(math.ceil(length_m / bin_m - 1e-9), 1)
    total = np.zeros((n, 2))
    count = np.zeros(n, dtype=np.int64)
    binned = [_binned(s, r, n, bin_m, closed) for s, r in zip(arcs, residues, strict=True)]
    for b, r in binned:
        np.add.at(total, b, r)
        np.add.at(count, b, 1)
    if not count.any():
        raise ModelError("plan template: no evaluated sample to learn from")
    mean = np.zeros((n, 2))
    seen = count > 0
    mean[seen] = total[seen] / count[seen, None]
    deviation = np.zeros((n, 2))
    for b, r in binned:  # a second pass: the spread about the mean
        np.add.at(deviation, b, (r - mean[b]) ** 2)
    many = count > 1
    spread = np.zeros((n, 2))
    spread[many] = np.sqrt(deviation[many] / (count[many, None] - 1))
    where = np.nonzero(seen)[0]
    centres = np.arange(n, dtype=np.float64)
    for a in range(2):
        if closed:
            # Periodic interpolation: the seen bins repeated one loop either side.
            xp = np.concatenate((where - n, where, where + n)).astype(np.float64)
            fp = np.tile(mean[where, a], 3)
        else:
            xp, fp = where.astype(np.float64), mean[where, a]
        mean[~seen, a] = np.interp(centres[~seen], xp, fp)
    return PlanTemplate(float(bin_m), float(length_m), bool(closed), mean, count, spread)


def _binned(
    arc: ArrayLike, r: ArrayLike, n: int, bin_m: float, closed: bool
) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """The bins of one flight's evaluated samples (finite arc and residue) and their r."""
    s = np.asarray(arc, dtype=np.float64)
    r = np.asarray(r, dtype=np.float64).reshape(-1, 2)
    if s.shape[0] != r.shape[0]:
        raise ModelError("plan template: an arc per residue sample")
    ok = np.isfinite(s) & np.all(np.isfinite(r), axis=1)
    return _wrap(np.floor(s[ok] / bin_m).astype(np.int64), n, closed), r[ok]


def _wrap(b, n: int, closed: bool):
    """Bin index ``b`` (an int or an array of them) onto the ``n`` bins: round a closed plan,
    clipped to an open plan's ends (the one rule of :meth:`PlanTemplate.at` and the learning)."""
    return b % n if closed else np.clip(b, 0, n - 1)
