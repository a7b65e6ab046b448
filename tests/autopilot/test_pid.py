"""Eq. (A2): saturation, motor mixing and the gains' validation."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from formation_dfd.autopilot import AutopilotGains, mix_motors, saturate
from formation_dfd.autopilot.pid import mixing_matrix

finite = st.floats(-10, 10, allow_nan=False)


@given(finite, finite, finite, st.floats(0, 5))
def test_mixing_is_saturated_to_motor_range(f, g, h, lam):
    out = np.empty(4)
    mix_motors(f, g, h, lam, 3.5, out)
    assert np.all(out >= 0.0)
    assert np.all(out <= 3.5)
    raw = mixing_matrix() @ np.array([f, g, h, lam])
    # Same sums in another order: equal to rounding (inputs of magnitude <= 10).
    np.testing.assert_allclose(out, np.clip(raw, 0.0, 3.5), rtol=0, atol=1e-13)


def test_unsaturated_mixing_matches_the_paper():
    out = np.empty(4)
    mix_motors(0.1, 0.02, -0.05, 0.7, 3.5, out)
    np.testing.assert_allclose(out, [0.82, 0.73, 0.62, 0.63], atol=1e-15)
    # ΣF = 4λ, pitch lever F1 − F3 = 2f, roll lever F4 − F2 = 2h.
    assert out.sum() == pytest.approx(2.8)
    assert out[0] - out[2] == pytest.approx(0.2)
    assert out[3] - out[1] == pytest.approx(-0.1)


def test_saturate_limits():
    assert saturate(1.0, -0.69, 0.69) == 0.69
    assert saturate(-1.0, -0.69, 0.69) == -0.69
    assert saturate(0.1, -0.69, 0.69) == 0.1


def test_gains_validated():
    with pytest.raises(ValueError, match="tilt_limit"):
        AutopilotGains(tilt_limit=2.0)
    with pytest.raises(ValueError, match="altitude_p"):
        AutopilotGains(altitude_p=-1.0)
