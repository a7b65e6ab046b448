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
import scipy.linalg

from formation_dfd.sensors.suite import SensorSuite, sample_periods
from formation_dfd.strict_types import SECTION_CONFIG, Flag, Int, Real  # noqa: F401


@dataclass(frozen=True)
class NavigationParams:
    """Process-noise intensities (white acceleration, continuous PSD), units (unit/s²)²/Hz.

    They say how far each channel's model is trusted between samples: the acceleration that the
    vehicle's own model of Eq. (A1) does not predict (parameter error, an unseen fault) and, for
    the relative position, the predecessor's acceleration relative to one's own.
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
    h = period_steps * dt
    phi = np.array([[1.0, h], [0.0, 1.0]])
    qd = q * np.array([[h**3 / 3.0, h**2 / 2.0], [h**2 / 2.0, h]])
    c = np.array([[1.0, 0.0]])
    r = np.array([[max(sigma, 1e-9) ** 2]])
    # Prior covariance of the sampled system: P = Φ P Φᵀ − Φ P Cᵀ (C P Cᵀ + R)⁻¹ C P Φᵀ + Q.
    p = scipy.linalg.solve_discrete_are(phi.T, c.T, qd, r)
    k = p @ c.T @ np.linalg.inv(c @ p @ c.T + r)
    return k[:, 0]


def kalman_gains(suite: SensorSuite, nav: NavigationParams, dt: float) -> np.ndarray:
    """Gains of all channels, shape (5, 2): rows gps (x, y), sonar (z), tilt (γ, φ), compass (θ),
    relative (x and y of each link; bearing noise mapped to a lateral σ at 1 m)."""
    steps = sample_periods(suite, dt)
    rel_sigma = math.hypot(suite.relative_range.sigma, suite.relative_bearing.sigma * 1.0)
    rows = [
        steady_state_gain(dt, steps["gps"], suite.gps.sigma, nav.position_q),
        steady_state_gain(dt, steps["sonar"], suite.sonar.sigma, nav.altitude_q),
        steady_state_gain(dt, steps["tilt"], suite.tilt.sigma, nav.attitude_q),
        steady_state_gain(dt, steps["compass"], suite.compass.sigma, nav.attitude_q),
        steady_state_gain(dt, steps["relative"], rel_sigma, nav.relative_q),
    ]
    return np.vstack(rows)
