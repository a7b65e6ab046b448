"""The first-order example of Sec. III.A: Eqs. (4)-(7), simulation, Fig. 3 data, Eq. (11)."""

from __future__ import annotations

import dataclasses

import control
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from formation_dfd.detection import detectability as d
from formation_dfd.detection import first_order as fo

FREQS = np.geomspace(1e-3, 1e3, 61)  # rad/s


@pytest.mark.parametrize("a_tilde", [0.0, 0.4, -0.3])
def test_error_transfer_equals_the_simulated_interconnection(a_tilde: float) -> None:
    # H(s) is derived by hand; the interconnection is Eqs. (4)-(6) written as they stand.
    # Both are rational functions evaluated in floating point: 1e-10 relative.
    p = fo.FirstOrderParams(a=1.0, a_tilde=a_tilde, lo=2.0, tau_f=5.0)
    h = fo.error_transfer(p)
    loop = fo.closed_loop_system(p)
    for channel in (0, 1):  # delta and e enter alike
        np.testing.assert_allclose(
            loop[0, channel](1j * FREQS), h(1j * FREQS), rtol=1e-10, atol=1e-14
        )


def test_printed_eq7_equals_the_derivation_only_without_uncertainty() -> None:
    p0 = fo.FirstOrderParams(a_tilde=0.0)
    np.testing.assert_allclose(
        fo.printed_error_transfer(p0)(1j * FREQS), fo.error_transfer(p0)(1j * FREQS), rtol=1e-12
    )
    p1 = fo.FirstOrderParams(a_tilde=0.4)
    gap = np.abs(fo.printed_error_transfer(p1)(1j * FREQS) - fo.error_transfer(p1)(1j * FREQS))
    assert np.max(gap) > 1e-3


def test_input_estimate_recovers_the_fault() -> None:
    # With a~ = 0, (delta + e)^ = (delta + e) / (tau_f s + 1): a step is recovered with lag tau_f.
    p = fo.FirstOrderParams()
    t = np.linspace(0.0, 60.0, 6001)
    r = fo.simulate(p, t, np.ones_like(t), np.zeros_like(t))
    expected = 1.0 - np.exp(-t / p.tau_f)
    np.testing.assert_allclose(r.input_estimate[1:], expected[1:], atol=1e-4)  # FOH at t = 0


def test_simulation_matches_lsim_of_h() -> None:
    p = fo.FirstOrderParams(a_tilde=0.3)
    t = np.linspace(0.0, 40.0, 4001)
    delta = fo.step_fault(t, 0.7, 10.0)
    e = 0.1 * np.sin(0.3 * t)
    r = fo.simulate(p, t, delta, e)
    ref = control.forced_response(fo.error_transfer(p), t, delta + e).y[0]
    # Same inputs and the same discretisation (first-order hold): equal to rounding.
    np.testing.assert_allclose(r.error, ref, atol=1e-10)
    np.testing.assert_allclose(r.error, r.x_hat - r.x, atol=1e-12)


def _error_rms_after_fault(p: fo.FirstOrderParams, amplitude: float, t_f: float = 5.0) -> float:
    dt = 1e-3
    t = np.arange(round((t_f + p.tau) / dt) + 1) * dt
    r = fo.simulate(p, t, fo.step_fault(t, amplitude, t_f), np.zeros_like(t))
    return float(d.sliding_rms(t, r.error, p.tau)[-1])  # window [t_f, t_f + tau]


@pytest.mark.parametrize(
    "params",
    [fo.FirstOrderParams(), fo.FirstOrderParams(a=0.5, lo=5.0, tau_f=1.0, tau=2.0, e_bar=0.3)],
)
def test_fault_just_above_the_bound_is_detected_and_just_below_is_not(params) -> None:
    # Eq. (11) is exact for the window [t_f, t_f + tau] with e = 0: a 1 % margin either side
    # dwarfs the first-order-hold smearing of the step over one 1 ms sample (< 0.1 %).
    figs = fo.figures(params)
    assert _error_rms_after_fault(params, 1.01 * figs.min_detectable_fault) > figs.threshold
    assert _error_rms_after_fault(params, 0.99 * figs.min_detectable_fault) < figs.threshold


def _scaled_to_e_bar(t: np.ndarray, e: np.ndarray, tau: float, e_bar: float) -> np.ndarray:
    return e * e_bar / np.max(d.sliding_rms(t, e, tau))  # every window has rms <= e_bar


@pytest.mark.parametrize("a_tilde", [0.0, 0.5])
def test_fault_free_error_stays_below_threshold_for_the_worst_sinusoid(a_tilde: float) -> None:
    p = fo.FirstOrderParams(a_tilde=a_tilde)
    figs = fo.figures(p)
    h = fo.error_transfer(p)
    w = np.geomspace(1e-3, 1e2, 4001)
    w_peak = w[np.argmax(np.abs(h(1j * w)))]  # the frequency that attains ||H||_inf
    t = np.linspace(0.0, 200.0, 20001)
    e = _scaled_to_e_bar(t, np.sin(w_peak * t), p.tau, p.e_bar)
    err = fo.simulate(p, t, np.zeros_like(t), e).error
    worst = np.max(d.sliding_rms(t, err, p.tau))
    assert worst <= figs.threshold
    # Not vacuous: the steady windowed rms reaches ||H||_inf e_bar within 5 %, half of J_th.
    assert worst >= 0.95 * p.e_bar * figs.hinf_norm


@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), cutoff=st.floats(0.05, 5.0))
def test_fault_free_error_stays_below_threshold_for_smooth_random_disturbances(
    seed: int, cutoff: float
) -> None:
    p = fo.FirstOrderParams()
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 100.0, 5001)
    white = rng.standard_normal(t.size)
    smooth = control.forced_response(control.tf([cutoff], [1.0, cutoff]), t, white).y[0]
    e = _scaled_to_e_bar(t, smooth, p.tau, p.e_bar)
    err = fo.simulate(p, t, np.zeros_like(t), e).error
    assert np.max(d.sliding_rms(t, err, p.tau)) <= fo.figures(p).threshold


def test_fig3_data_shows_the_fault_dominating() -> None:
    p = fo.FirstOrderParams()
    data = fo.fig3_data(p)
    before = data.t < data.scenario.t_fault
    assert np.all(data.error_fault[before] == 0.0)
    assert np.max(np.abs(data.error_fault)) > 3.0 * np.max(np.abs(data.error_disturbance))
    assert np.max(np.abs(data.error_disturbance)) < data.threshold
    # The disturbance has the stated rms (sqrt(2) e_rms sin): over whole periods, e_rms.
    period = 2 * np.pi / data.scenario.e_frequency
    whole = data.t <= period * np.floor(data.t[-1] / period)
    assert d.window_rms(data.t[whole], data.e[whole]) == pytest.approx(data.scenario.e_rms, 1e-4)


def test_figures_use_the_closed_form_without_uncertainty() -> None:
    p = fo.FirstOrderParams()
    figs = fo.figures(p)
    assert figs.lambda_h_method.startswith("closed form")
    assert figs.hinf_norm == pytest.approx(d.hinf_norm_first_order(p.a, p.lo, p.tau_f), rel=1e-9)
    assert figs.threshold == pytest.approx(2 * p.e_bar * figs.hinf_norm)
    assert figs.min_detectable_fault == pytest.approx(figs.threshold / figs.lambda_h)
    assert fo.figures(dataclasses.replace(p, a_tilde=0.2)).lambda_h_method.startswith("numerical")


def test_tradeoff_grid_agrees_with_figures_and_shows_the_trade_off() -> None:
    p = fo.FirstOrderParams()
    tau_f = np.array([0.5, 2.0, 8.0])
    lo = np.array([0.0, 2.0, 10.0])
    g = fo.tradeoff_grid(p, tau_f, lo)
    for i, j in [(0, 0), (1, 2), (2, 1)]:
        f = fo.figures(dataclasses.replace(p, lo=lo[i], tau_f=tau_f[j]))
        assert g.min_detectable_fault[i, j] == pytest.approx(f.min_detectable_fault, rel=1e-8)
    # Noise gain grows with L_o and with 1/tau_f: the price of a fast observer.
    assert np.all(np.diff(g.noise_gain, axis=0) > 0)
    assert np.all(np.diff(g.noise_gain, axis=1) < 0)
    # With large tau_f, a larger L_o lowers the minimum detectable fault.
    assert (
        g.min_detectable_fault[2, 2] < g.min_detectable_fault[1, 2] < g.min_detectable_fault[0, 2]
    )


def test_measurement_noise_transfer_matches_the_interconnection() -> None:
    # Feed noise n as if x were measured as x + n: xh responds through M(s).
    p = fo.FirstOrderParams(lo=1.5, tau_f=2.0)
    s = control.tf("s")
    filt = (s / p.a + 1) / (p.tau_f * s + 1)  # Eq. (6) applied to n
    expected = (p.a * filt + p.lo) / (s + p.a + p.lo)  # Eq. (5) with x replaced by n
    np.testing.assert_allclose(
        fo.measurement_noise_transfer(p)(1j * FREQS), expected(1j * FREQS), rtol=1e-12
    )


_bad = {
    "a": st.floats(max_value=0.0),
    "tau": st.floats(max_value=0.0),
    "tau_f": st.floats(max_value=0.0),
    "lo": st.floats(max_value=-1e-9),
    "e_bar": st.floats(max_value=-1e-9),
}


@given(data=st.data(), name=st.sampled_from(sorted(_bad)))
def test_bad_parameters_are_refused_by_name(data: st.DataObject, name: str) -> None:
    value = data.draw(_bad[name])
    with pytest.raises(fo.ParameterError) as info:
        fo.FirstOrderParams(**{name: value})
    assert info.value.name == name


@given(value=st.sampled_from([float("nan"), float("inf"), -float("inf")]))
def test_non_finite_parameters_are_refused(value: float) -> None:
    with pytest.raises(fo.ParameterError):
        fo.FirstOrderParams(a_tilde=value)


def test_a_tilde_must_keep_the_plant_stable() -> None:
    with pytest.raises(fo.ParameterError, match="a_tilde"):
        fo.FirstOrderParams(a=1.0, a_tilde=-1.0)
