"""Steady-state Kalman gains of the onboard navigation filters.

Every channel (x, y, z, yaw, pitch, roll of the vehicle itself, and the x, y components of the
relative position of each sensed vehicle) is a (value, rate) pair propagated at every step by
the vehicle's own model of Eq. (A1) driven by its own motor commands (for the relative position:
no input, the formation moving as one), and corrected when its sensor delivers a sample. The
gain is that of the steady-state Kalman filter of the sampled system: the model is lifted over
the sensor's period and the discrete algebraic Riccati equation solved by SciPy.
docs/model.md ("Navigation") says why a filter is needed and what it costs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from formation_dfd.errors import ScenarioError
from formation_dfd.sensors.suite import SensorSuite, sample_periods
from formation_dfd.strict_types import SECTION_CONFIG, Flag, Int, Real  # noqa: F401


@dataclass(frozen=True)
class NavigationParams:
    """Process-noise intensities (white acceleration, continuous PSD), units (unit/s²)²/Hz.

    They say how far each channel's model is trusted between samples: the acceleration that the
    vehicle's own model of Eq. (A1) does not predict (parameter error, an unseen fault) and, for
    the relative position, the predecessor's acceleration relative to one's own.

    Examples
    --------
    >>> import formation_dfd as fd
    >>> fd.NavigationParams().altitude_q
    0.04
    """

    __pydantic_config__ = SECTION_CONFIG

    position_q: Real = 1e-6  # (m/s²)²/Hz, own x and y (σ_a = 1 mm/s²/√Hz)
    altitude_q: Real = 0.04  # (m/s²)²/Hz, own z (σ_a = 0.2 m/s²/√Hz)
    attitude_q: Real = 0.5**2  # (rad/s²)²/Hz, own yaw, pitch and roll
    relative_q: Real = 0.3**2  # (m/s²)²/Hz, relative position of a sensed vehicle

    def __post_init__(self) -> None:
        for name in ("position_q", "altitude_q", "attitude_q", "relative_q"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"navigation.{name} must be a finite number > 0, got {value!r}")


def steady_state_gain(dt: float, period_steps: int, sigma: float, q: float) -> np.ndarray:
    """Kalman gain (2,) of a (value, rate) channel with white-acceleration process noise.

    Parameters
    ----------
    dt : float
        Integration step, s.
    period_steps : int
        Sensor period in steps: the filter predicts every step and corrects every period.
    sigma : float
        Measurement noise standard deviation (unit of the value).
    q : float
        Process-noise PSD of the acceleration, (unit/s²)²/Hz.

    Returns
    -------
    ndarray, shape (2,)
        Gain K applied as x̂ ← x̂ + K (y − x̂_value) at a sample.
    """
    # Imported here: the figures' process (plots.figure_worker) imports this module, not SciPy.
    import scipy.linalg

    h = period_steps * dt
    # In the units (σ, σ/h) of (value, rate) the sampled system is Φ = [[1, 1], [0, 1]] with
    # R = 1 and Q = x [[1/3, 1/2], [1/2, 1]], x = q h³/σ²: the gain depends on x alone, and the
    # solver never meets the extreme magnitudes of σ² or q themselves.
    x = noise_ratio(h, sigma, q)
    phi = np.array([[1.0, 1.0], [0.0, 1.0]])
    qd = x * np.array([[1.0 / 3.0, 0.5], [0.5, 1.0]])
    c = np.array([[1.0, 0.0]])
    # Prior covariance of the sampled system: P = Φ P Φᵀ − Φ P Cᵀ (C P Cᵀ + R)⁻¹ C P Φᵀ + Q.
    p = scipy.linalg.solve_discrete_are(phi.T, c.T, qd, np.eye(1))
    k = p[:, 0] / (p[0, 0] + 1.0)
    return np.array([k[0], k[1] / h])


# The gain of a channel depends on its noise ratio x = q h³ / σ² alone (steady_state_gain).
# SciPy's DARE solver returns a gain for every x from 10^-37.7 to 10^33.4 (checked on a grid of
# step 10^0.05); the range accepted leaves nine decades of margin at each end. Beyond it the
# filter would trust only its model or only the sensor, to within rounding.
NOISE_RATIO_RANGE = (1e-24, 1e24)


@dataclass(frozen=True)
class FilterChannel:
    """One row of :func:`kalman_gains`: what it filters and the scenario keys that set it."""

    sensor: str  # key of the period in sample_periods
    sigma_key: str  # scenario key of σ
    q_key: str  # scenario key of q
    sigma: float  # unit of the value
    q: float  # (unit/s²)²/Hz


def filter_channels(suite: SensorSuite, nav: NavigationParams) -> tuple[FilterChannel, ...]:
    """The channels of :func:`kalman_gains`, in its row order."""
    # Bearing noise mapped to a lateral σ at 1 m.
    rel_sigma = math.hypot(suite.relative_range.sigma, suite.relative_bearing.sigma * 1.0)
    return (
        FilterChannel("gps", "sensors.gps.sigma", "navigation.position_q", suite.gps.sigma,
                      nav.position_q),
        FilterChannel("sonar", "sensors.sonar.sigma", "navigation.altitude_q", suite.sonar.sigma,
                      nav.altitude_q),
        FilterChannel("tilt", "sensors.tilt.sigma", "navigation.attitude_q", suite.tilt.sigma,
                      nav.attitude_q),
        FilterChannel("compass", "sensors.compass.sigma", "navigation.attitude_q",
                      suite.compass.sigma, nav.attitude_q),
        FilterChannel("relative", "sensors.relative_range.sigma and relative_bearing.sigma",
                      "navigation.relative_q", rel_sigma, nav.relative_q),
    )  # fmt: skip


def noise_ratio(period: float, sigma: float, q: float) -> float:
    """q h³ / σ² of a channel sampled every ``period`` = h seconds (σ floored at 1e-9 as in
    :func:`steady_state_gain`); computed in logarithms, so it never overflows (0 or inf at the
    ends of the float range)."""
    log_ratio = math.log10(q) + 3.0 * math.log10(period) - 2.0 * math.log10(max(sigma, 1e-9))
    return math.inf if log_ratio > 308 else 10.0**log_ratio


def check_noise_ratios(suite: SensorSuite, nav: NavigationParams, dt: float) -> None:
    """Refuse a channel whose noise ratio q h³ / σ² lies outside ``NOISE_RATIO_RANGE``.

    Raises
    ------
    ValueError
        Naming the channel's σ and q keys, the ratio and the range.
    """
    steps = sample_periods(suite, dt)
    low, high = NOISE_RATIO_RANGE
    for ch in filter_channels(suite, nav):
        period = steps[ch.sensor] * dt
        ratio = noise_ratio(period, ch.sigma, ch.q)
        if not low <= ratio <= high:
            raise ValueError(
                f"{ch.q_key} = {ch.q:g} with {ch.sigma_key} = {ch.sigma:g} (period {period:g} s): "
                f"the filter's noise ratio q h³/σ² = {ratio:.3g} lies outside [{low:g}, {high:g}]"
                ", where its Riccati equation has no usable solution; bring q and σ² closer"
            )


def kalman_gains(suite: SensorSuite, nav: NavigationParams, dt: float) -> np.ndarray:
    """Gains of all channels, shape (5, 2): rows gps (x, y), sonar (z), tilt (γ, φ), compass (θ),
    relative (x and y of each link; bearing noise mapped to a lateral σ at 1 m).

    Raises
    ------
    ScenarioError
        If a channel's noise ratio is out of range or its Riccati equation cannot be solved,
        naming the channel's keys.
    """
    try:
        check_noise_ratios(suite, nav, dt)
    except ValueError as exc:
        raise ScenarioError(str(exc)) from None
    steps = sample_periods(suite, dt)
    rows = []
    for ch in filter_channels(suite, nav):
        try:
            gain = steady_state_gain(dt, steps[ch.sensor], ch.sigma, ch.q)
        except (ArithmeticError, ValueError, np.linalg.LinAlgError) as exc:
            gain, why = None, str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        else:
            why = f"gain {gain.tolist()}"
        if gain is None or not (np.all(np.isfinite(gain)) and 0.0 < gain[0] <= 1.0):
            raise ScenarioError(
                f"{ch.q_key} = {ch.q:g} with {ch.sigma_key} = {ch.sigma:g}: the filter's "
                f"Riccati equation has no usable solution ({why}); bring q and σ² closer"
            )
        rows.append(gain)
    return np.vstack(rows)
