"""The integrator: classical RK4's fourth order, on a closed form and on the full model."""

import math

import numpy as np
import scipy.integrate

from formation_dfd.simulation.kernel import _rk4_step, _shifted_trig
from formation_dfd.vehicle import VehicleParams
from formation_dfd.vehicle.dynamics import N_COEFFICIENTS, derivative, derivative_coefficients

P = VehicleParams()
COEF = np.empty(N_COEFFICIENTS)
derivative_coefficients(P.as_array(), COEF)


def _integrate(x0, forces, dt, t_end):
    x = x0.copy()
    work = [np.empty(12) for _ in range(5)]
    trig = np.zeros(4)
    # As in the fleet loop: sin/cos carried from step to step, recomputed every 100 steps.
    for step in range(round(t_end / dt)):
        _rk4_step(x, forces, COEF, dt, trig, step % 100 == 0, *work)
    return x


def test_fourth_order_on_vertical_climb_closed_form():
    # Level, constant thrust: M z̈ = −ΣF − F_B + F_g − C_z ż from rest has the closed form
    # ż = a/c (1 − e^{−ct}), z = a/c t − a/c² (1 − e^{−ct}), a = (F_g − F_B − ΣF)/M, c = C_z/M.
    forces = np.full(4, 1.0)
    a = (P.weight - P.buoyancy - 4.0) / P.mass
    c = P.drag_z / P.mass
    t_end = 4.0
    z_exact = a / c * t_end - a / c**2 * (1 - math.exp(-c * t_end))
    errors = []
    for dt in (0.2, 0.1, 0.05, 0.025):
        errors.append(abs(_integrate(np.zeros(12), forces, dt, t_end)[2] - z_exact))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    # Classical RK4: the observed order tends to 4 as dt -> 0 (c dt = 0.25 .. 0.03 here).
    assert np.all((orders > 3.8) & (orders < 4.3)), orders
    assert abs(orders[-1] - 4.0) < 0.1, orders


def test_fourth_order_on_full_model_with_attitude():
    # The whole model with pitch and roll in motion (so the sin/cos reuse of the RK4 step is
    # exercised) against SciPy's DOP853 at rtol 1e-12.
    x0 = np.zeros(12)
    x0[4], x0[5], x0[10], x0[11], x0[6] = 0.3, -0.2, 0.5, -0.4, 0.8
    forces = np.array([1.2, 0.5, 0.4, 0.9])
    t_end = 3.0
    ref = scipy.integrate.solve_ivp(
        lambda t, x: derivative(x, forces, P),
        (0, t_end),
        x0,
        method="DOP853",
        rtol=1e-12,
        atol=1e-12,
    ).y[:, -1]
    errors = [np.max(np.abs(_integrate(x0, forces, dt, t_end) - ref)) for dt in (0.2, 0.1, 0.05)]
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all((orders > 3.7) & (orders < 4.3)), orders


def test_shifted_trig_matches_libm():
    # Angle addition with the series of sin δ, cos δ: within a few ulps of math.sin/math.cos
    # for |δ| up to the switch-over, and exactly libm beyond it.
    rng = np.random.default_rng(3)
    for a0 in rng.uniform(-3, 3, 200):
        for d in (1e-9, 1e-4, 0.01, 0.049, 0.2):
            s, c = _shifted_trig(math.sin(a0), math.cos(a0), a0, a0 + d)
            assert abs(s - math.sin(a0 + d)) < 4e-16
            assert abs(c - math.cos(a0 + d)) < 4e-16


def test_carried_trig_matches_recomputed_trig():
    # 3000 steps with sin/cos carried by angle addition vs recomputed by libm at every step:
    # the same trajectory to rounding (a few ulps per step; 1e-12 over 30 s of tumbling).
    x0 = np.zeros(12)
    x0[4], x0[5], x0[10], x0[11] = 0.3, -0.2, 0.9, -0.7
    forces = np.array([1.2, 0.5, 0.4, 0.9])
    work = [np.empty(12) for _ in range(5)]
    carried, exact = x0.copy(), x0.copy()
    trig_c, trig_e = np.zeros(4), np.zeros(4)
    for step in range(3000):
        _rk4_step(carried, forces, COEF, 0.01, trig_c, step == 0, *work)
        _rk4_step(exact, forces, COEF, 0.01, trig_e, True, *work)
    np.testing.assert_allclose(carried, exact, rtol=0, atol=1e-12)
    np.testing.assert_allclose(
        trig_c,
        [math.sin(carried[4]), math.cos(carried[4]), math.sin(carried[5]), math.cos(carried[5])],
        atol=1e-13,
    )
