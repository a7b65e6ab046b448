"""One watcher's detector of one watched vehicle, as a plain Python object.

:class:`PairDetector` runs the loop's own compiled functions
(:func:`~formation_dfd.onboard.detector.chain_start`,
:func:`~formation_dfd.onboard.detector.chain_step`,
:func:`~formation_dfd.onboard.detector.window_push`,
:func:`~formation_dfd.onboard.detector.crossing`) on arrays it holds, one sample at a time:
the chain of Eqs. (13)-(15), the rms window of Sec. III.C and the latched alarm. Fed the
watcher's estimate of the watched vehicle's position at the loop's steps, it gives the loop's
residues and alarm, to rounding; it is what a detector outside our simulator (telemetry, a
peer simulator) runs, the same code rather than a third copy.

Like filterpy's ``KalmanFilter`` it keeps its state as attributes (``s``, ``ring``, ``rsum``,
``alarm_step``) and has no clock of its own: each sample names its step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from formation_dfd.errors import ModelError
from formation_dfd.onboard.chain import DiscreteChain
from formation_dfd.onboard.detector import chain_start, chain_step, crossing, window_push

__all__ = ["PairDetector", "PairStep"]


@dataclass(frozen=True)
class PairStep:
    """What one sample gave: the residue and its windowed rms per planar axis (m), and whether
    the alarm was raised at this sample (``axis``: the axis that crossed, else None)."""

    residue: NDArray[np.float64]  # (2,) m
    rms: NDArray[np.float64]  # (2,) m
    alarm: bool
    axis: int | None


class PairDetector:
    """The detector of one (watcher, watched) pair, both planar axes.

    Parameters
    ----------
    chain : DiscreteChain
        The design's chain discretised for the sample step
        (:func:`formation_dfd.onboard.chain.discrete_chain`).
    threshold : float
        J_th, m (> 0).
    window_steps : int
        N, samples in the rms window (τ / dt).
    warmup_steps : int
        Samples after :meth:`start` before an alarm may be raised.

    Attributes
    ----------
    s : (2, S) array
        The chain's state per axis.
    ring, rsum : (2, N) and (2,) arrays
        The window's r² samples and their running sums.
    ready : int
        First step at which an alarm may be raised.
    alarm_step : int or None
        The step of the (latched) alarm.

    Raises
    ------
    ModelError
        A threshold that is not a number > 0, or a window or warm-up out of range; at
        :meth:`step`, a detector not started.

    Examples
    --------
    The loop's detector of vehicle 2 watching vehicle 1 (the packaged design and
    thresholds), fed a watched vehicle at rest:

    >>> import formation_dfd as fd
    >>> from formation_dfd.simulation.detector_tables import build_detectors
    >>> scenario = fd.load_scenario("paper").override(n_vehicles=2, faults=[])
    >>> pair = build_detectors(scenario, scenario.formation_graph()).pair_detector(2, 1)
    >>> pair.start(0, position=[0.0, 0.0], velocity=[0.0, 0.0])
    >>> step = pair.step(1, [0.0, 0.0])
    >>> step.alarm, step.rms.shape
    (False, (2,))
    """

    def __init__(
        self, chain: DiscreteChain, threshold: float, window_steps: int, warmup_steps: int
    ) -> None:
        if not (np.isfinite(threshold) and threshold > 0.0):
            raise ModelError(f"threshold must be a number of m > 0 (got {threshold!r})")
        if window_steps < 1 or warmup_steps < 0:
            raise ModelError("window_steps must be >= 1 and warmup_steps >= 0")
        self.chain = chain
        self.threshold = float(threshold)
        self.warmup_steps = int(warmup_steps)
        n_state = chain.phi.shape[0]
        self._phi = np.ascontiguousarray(chain.phi, dtype=np.float64)
        self._gam = np.ascontiguousarray(chain.gamma, dtype=np.float64)
        self._cout = np.ascontiguousarray(chain.c, dtype=np.float64)
        self._m0 = np.ascontiguousarray(chain.m0, dtype=np.float64)
        self._m1 = np.ascontiguousarray(chain.m1, dtype=np.float64)
        self._work = np.zeros(n_state)
        self.s = np.zeros((2, n_state))
        self.ring = np.zeros((2, int(window_steps)))
        self.rsum = np.zeros(2)
        self.ready = 0
        self.alarm_step: int | None = None
        self.started = False

    def start(self, k: int, position: ArrayLike, velocity: ArrayLike) -> None:
        """Start at step ``k`` on the ramp through the watched vehicle's estimated position
        (m, (2,)) and velocity (m/s, (2,)), with an empty window, as the loop does."""
        y = np.asarray(position, dtype=np.float64)
        v = np.asarray(velocity, dtype=np.float64)
        for a in range(2):
            chain_start(self._m0, self._m1, self.s[a], float(y[a]), float(v[a]))
        self.ring[:] = 0.0
        self.rsum[:] = 0.0
        self.ready = int(k) + self.warmup_steps
        self.alarm_step = None
        self.started = True

    def step(self, k: int, position: ArrayLike) -> PairStep:
        """One sample at step ``k``: the estimated position of the watched vehicle (m, (2,)).

        ``k`` sets the window's ring position (k mod N), as in the loop, so that the rms is
        the loop's to the last bit of its rounding.
        """
        if not self.started:
            raise ModelError("start the detector (start(k, position, velocity)) first")
        y = np.asarray(position, dtype=np.float64)
        pos = int(k) % self.ring.shape[1]
        residue = np.empty(2)
        rms = np.empty(2)
        for a in range(2):
            r = chain_step(
                self._phi, self._gam, self._cout, self.chain.d, self.s[a], float(y[a]), self._work
            )
            residue[a] = r
            rms[a] = window_push(self.ring[a], self.rsum, a, pos, r)
        axis = None
        if self.alarm_step is None and k >= self.ready:
            crossed = crossing(rms[0], rms[1], self.threshold)
            if crossed >= 0:
                self.alarm_step = int(k)
                axis = int(crossed)
        return PairStep(residue=residue, rms=rms, alarm=axis is not None, axis=axis)
