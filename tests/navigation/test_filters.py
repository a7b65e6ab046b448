"""Steady-state Kalman gains against an independent Riccati iteration."""

import numpy as np
import pytest

from formation_dfd.navigation import NavigationParams, kalman_gains, steady_state_gain
from formation_dfd.sensors import SensorSpec, SensorSuite


def _iterated_gain(dt, n, sigma, q, iterations=20000):
    # The Kalman recursion run to convergence on the system lifted over the sensor period.
    h = n * dt
    phi = np.array([[1.0, h], [0.0, 1.0]])
    qd = q * np.array([[h**3 / 3, h**2 / 2], [h**2 / 2, h]])
    c = np.array([[1.0, 0.0]])
    p = np.eye(2)
    for _ in range(iterations):
        k = p @ c.T / (c @ p @ c.T + sigma**2)
        p = phi @ (p - k @ c @ p) @ phi.T + qd
    return (p @ c.T / (c @ p @ c.T + sigma**2))[:, 0]


@pytest.mark.parametrize(
    ("n", "sigma", "q"), [(100, 1.0, 1e-6), (2, 0.0349, 0.25), (1, 0.02, 0.09)]
)
def test_gain_matches_riccati_iteration(n, sigma, q):
    np.testing.assert_allclose(
        steady_state_gain(0.01, n, sigma, q), _iterated_gain(0.01, n, sigma, q), rtol=1e-8
    )


def test_gain_table_shape_and_bounds():
    gains = kalman_gains(SensorSuite(), NavigationParams(), 0.01)
    assert gains.shape == (5, 2)
    assert np.all((gains[:, 0] > 0) & (gains[:, 0] < 1))


def test_period_must_be_a_step_multiple():
    suite = SensorSuite(sonar=SensorSpec(0.01, 0.015))
    with pytest.raises(ValueError, match=r"sensors\.sonar\.period = 0.015 s is not a whole"):
        kalman_gains(suite, NavigationParams(), 0.01)
