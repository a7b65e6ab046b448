"""What ``prepare()`` hands the loop, against the paper's numbers written out by hand.

The NumPy reference (tests/oracle/test_numpy_loop.py) runs on the same prepared inputs as the
kernel, so a misreading shared by both (a gain in the wrong slot, a period off by one) would
pass there.
These checks read the packed arrays by name and compare them with Sec. IV, Table 1 and
App. A as printed, and check a trim of the closed loop against its closed form.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from formation_dfd.scenarios import load_scenario
from formation_dfd.simulation import simulate
from formation_dfd.simulation.engine import prepare
from formation_dfd.simulation.kernel import CFG_FIELDS


@pytest.fixture(scope="module")
def paper_inputs():
    return prepare(load_scenario("paper"))


def test_configuration_holds_the_paper_gains_by_name(paper_inputs):
    cfg = dict(zip(CFG_FIELDS, paper_inputs.cfg.tolist(), strict=True))
    # App. A, as printed: altitude p_z = 0.6, i_z = 0.2, d_z = 5; yaw p_θ = 1, i_θ = 0, d_θ = 3;
    # k_p = 0.5, k_d = 0.7, τ_I = 0.05 s, S_φγ = 0.69 rad; Sec. IV: ρ* = 1 m, λ* = 0, z_t 10 m up.
    expected = {
        "dt": 0.01,
        "alt_p": 0.6,
        "alt_i": 0.2,
        "alt_d": 5.0,
        "yaw_p": 1.0,
        "yaw_i": 0.0,
        "yaw_d": 3.0,
        "kp": 0.5,
        "kd": 0.7,
        "tau_i": 0.05,
        "tilt_limit": 0.69,
        "spacing": 1.0,
        "angle": 0.0,
        "altitude": -10.0,
        # Table 1's standard deviations (the sonar's variance is 2 cm²).
        "sigma_gps": 1.0,
        "sigma_sonar": math.sqrt(2.0) * 0.01,
        "sigma_tilt": 0.0349,
        "sigma_compass": 0.0349,
        "ideal": 0.0,
    }
    for name, value in expected.items():
        assert cfg[name] == pytest.approx(value, rel=1e-15), name


def test_vehicle_parameters_kappas_and_periods(paper_inputs):
    from formation_dfd.vehicle.params import VEHICLE_FIELDS

    p = dict(zip(VEHICLE_FIELDS, paper_inputs.params.tolist(), strict=True))
    assert p["motor_max"] == 3.5  # S_F, N
    assert p["mass"] * p["gravity"] - p["buoyancy"] == pytest.approx(2.87258, abs=1e-5)
    # κ_1..κ_9 of Sec. IV.
    np.testing.assert_array_equal(
        paper_inputs.kappa, [0.4, 0.3, 0.3, 0.25, 0.23, 0.23, 0.21, 0.21, 0.2]
    )
    # Table 1 at dt = 10 ms: GPS 1 s, sonar 1/50 s, tilt 1/100 s, compass 1/50 s; our relative
    # sensor 1/50 s. Periods in steps, in the kernel's sensor order.
    np.testing.assert_array_equal(paper_inputs.periods, [100, 2, 1, 2, 2])


def test_string_links_and_the_hardovers(paper_inputs):
    # N_i = {i − 1}, k_ij = 1 (0-based rows, −1 for the leader's empty row).
    links = paper_inputs.links
    assert links.shape == (9, 1)
    np.testing.assert_array_equal(links[:, 0], [-1, 0, 1, 2, 3, 4, 5, 6, 7])
    np.testing.assert_array_equal(paper_inputs.link_gains[1:, 0], 1.0)
    # Motor 1 of vehicles 2 and 6 stuck at S_F = 3.5 N from t_f = 150 s; nothing else faulty.
    faulty = np.argwhere(np.isfinite(paper_inputs.fault_time))
    np.testing.assert_array_equal(faulty, [[1, 0], [5, 0]])
    assert np.all(paper_inputs.fault_time[1, 0] == 150.0) and paper_inputs.fault_time[5, 0] == 150.0
    # A hardover's polynomial in the nominal force: the constant 3.5 N, no dependence on it.
    np.testing.assert_array_equal(paper_inputs.fault_coef[1, 0], [3.5, 0.0, 0.0, 0.0])


def test_initial_state_is_the_string_at_rest_behind_the_start(paper_inputs):
    # The square starts at the origin heading +x: the leader there, follower i (i − 1) m
    # behind it, 10 m up, level and at rest.
    x0 = paper_inputs.state0
    expected = np.zeros((9, 12))
    expected[:, 0] = -np.arange(9.0)
    expected[:, 2] = -10.0
    np.testing.assert_allclose(x0, expected, atol=1e-12)
    assert paper_inputs.heading0 == pytest.approx(0.0, abs=1e-15)


def test_cruise_trim_of_the_closed_loop_is_the_closed_form():
    # On a straight leg at v = 1 m/s with ideal sensors, level flight needs ΣF cos γ = F_g − F_B
    # and ΣF sin γ = C_x v (Eq. A1 with no acceleration), so ΣF = √((F_g − F_B)² + (C_x v)²)
    # = 3.2406 N and γ = atan(C_x v / (F_g − F_B)) = 0.4812 rad: what the hover trim and the
    # loops must settle at, whatever their gains. Second leg, far from the corners.
    sc = load_scenario("paper").override(
        n_vehicles=3, duration=190.0, faults=[], sensors={"ideal": True}
    )
    r = simulate(sc)
    p = sc.vehicle
    leg = (r.time > 150.0) & (r.time < 190.0)
    total = r.traces.forces[leg].sum(axis=2)  # (samples, vehicles)
    pitch_or_roll = np.abs(r.traces.state[leg][..., 4:6]).max(axis=2)
    expected_total = math.hypot(p.net_weight, p.drag_x * 1.0)
    expected_tilt = math.atan(p.drag_x * 1.0 / p.net_weight)
    # Measured: ΣF within 1.3e-6 (relative) and the tilt within 2.4e-6 rad of these; bounds of
    # 1e-4 leave room for the leg's last transients without letting a wrong trim through.
    np.testing.assert_allclose(total.mean(axis=0), expected_total, rtol=1e-4)
    np.testing.assert_allclose(pitch_or_roll.mean(axis=0), expected_tilt, atol=1e-4)


def test_every_declared_configuration_field_is_packed_once_with_a_unit():
    from formation_dfd.simulation import kernel
    from formation_dfd.simulation.engine import config_fields, pack_config, pack_fields

    scenario = load_scenario("paper")
    named = config_fields(scenario)
    names = [name for name, _ in named]
    assert len(names) == len(set(names)) and sorted(names) == sorted(kernel.CFG_FIELDS)
    cfg = pack_config(scenario)
    assert cfg.shape == (len(kernel.CFG),) and cfg.dtype == np.float64
    for name, value in named:
        assert cfg[kernel.CFG_INDEX[name]] == value, name  # filled by name
    for i, field in enumerate(kernel.CFG):
        assert field.index == i and field.unit and field.doc, field
        # The constant the loop reads is the declaration's index, a plain int.
        constant = getattr(kernel, "C_" + field.name.upper())
        assert type(constant) is int and constant == i, field.name
    constants = {name for name in vars(kernel) if name.startswith("C_")}
    assert constants == {"C_" + f.name.upper() for f in kernel.CFG}  # no stray index
    with pytest.raises(ValueError, match="'dt' is packed twice"):
        pack_fields([*named, named[0]])
    with pytest.raises(ValueError, match=r"not packed: dt$"):
        pack_fields(named[1:])
    with pytest.raises(ValueError, match="'gain' is not declared"):
        pack_fields([*named, ("gain", 1.0)])


def test_numba_freezes_the_configuration_indices_as_constants():
    # A global int is a compile-time constant of the machine code: cfg[C_X] is a load at a
    # fixed offset (a static_getitem), not an index looked up at run time.
    import io

    import numba

    from formation_dfd.simulation.kernel import C_SENSING_RANGE

    @numba.njit
    def read(cfg):
        return cfg[C_SENSING_RANGE]

    assert read(np.arange(40.0)) == C_SENSING_RANGE
    typed = io.StringIO()
    read.inspect_types(file=typed)
    assert f"static_getitem(value=cfg, index={C_SENSING_RANGE}," in typed.getvalue()
