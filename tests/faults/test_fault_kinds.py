"""Eq. (2)/(28): each fault kind alters the motor force as defined, from t_f on."""

import decimal
import math

import numpy as np
import pytest

from formation_dfd.errors import ScenarioError
from formation_dfd.faults import Fault, build_fault_table
from formation_dfd.scenarios import load_scenario
from formation_dfd.simulation import simulate

BASE = load_scenario("paper").override(n_vehicles=3, duration=30.0, record_interval=0.01, faults=[])


def _run(kind, **extra):
    fault = {"vehicle": 2, "time": 10.0, "kind": kind, "motor": 3, **extra}
    return simulate(BASE.override(faults=[fault]), seed=1, user_fault=extra.pop("fn", None))


def test_hardover_and_motor_off():
    for kind, value in (("hardover", 3.5), ("motor_off", 0.0)):
        r = _run(kind)
        after = r.time >= 10.0
        np.testing.assert_array_equal(r.traces.forces[after, 1, 2], value)
        assert np.any(r.traces.forces[~after, 1, 2] != value)


def test_lock_in_place_holds_the_value_at_tf():
    r = _run("lock_in_place")
    forces = r.traces.forces[:, 1, 2]
    i = np.searchsorted(r.time, 10.0)
    assert np.all(forces[i:] == forces[i])
    assert np.unique(forces[:i]).size > 10


def test_loss_of_effectiveness_scales_the_nominal_force():
    healthy = simulate(BASE.override(faults=[]), seed=1)
    r = _run("loss_of_effectiveness", effectiveness=0.3)
    i = np.searchsorted(r.time, 10.0)
    # At t_f both runs command the same nominal force; the faulty one produces 30 % of it.
    assert r.traces.forces[i, 1, 2] == pytest.approx(0.3 * healthy.traces.forces[i, 1, 2])
    np.testing.assert_array_equal(r.traces.forces[:i], healthy.traces.forces[:i])


def test_user_function_equals_the_builtin_kind_it_mimics():
    hard = _run("hardover")
    scenario = BASE.override(faults=[{"vehicle": 2, "time": 10.0, "kind": "user", "motor": 3}])
    user = simulate(scenario, seed=1, user_fault=lambda t, f, v, m: 3.5)
    np.testing.assert_array_equal(hard.traces.state, user.traces.state)
    wobble = simulate(scenario, seed=1, user_fault=lambda t, f, v, m: f * (1 + 0.5 * math.sin(t)))
    i = np.searchsorted(wobble.time, 10.0)
    assert not np.array_equal(
        wobble.traces.forces[i + 5 :, 1, 2], hard.traces.forces[i + 5 :, 1, 2]
    )


def test_user_kind_needs_a_function_and_a_compilable_one():
    scenario = BASE.override(faults=[{"vehicle": 2, "time": 10.0, "kind": "user"}])
    with pytest.raises(ScenarioError, match="needs a Python function"):
        simulate(scenario)
    with pytest.raises(ScenarioError, match="Numba can compile"):
        simulate(scenario, user_fault=lambda t, f, v, m: decimal.Decimal(f))


def test_fault_table_refuses_bad_faults():
    with pytest.raises(ValueError, match=r"numbered 1\.\.3"):
        build_fault_table([Fault(vehicle=4, time=1.0)], 3, 3.5, 10.0)
    with pytest.raises(ValueError, match="two faults"):
        build_fault_table([Fault(2, 1.0), Fault(2, 2.0)], 3, 3.5, 10.0)
    with pytest.raises(ValueError, match="motor"):
        Fault(vehicle=2, time=1.0, motor=5)


def test_no_user_fault_is_the_nominal_force_made_on_first_use():
    import numba

    from formation_dfd import faults
    from formation_dfd.faults import kinds

    fn = faults.no_user_fault
    assert fn is kinds.no_user_fault  # one callback, so the cached loop is compiled once
    assert isinstance(fn, numba.core.ccallback.CFunc)
    assert fn.ctypes(0.5, 2.25, 1, 3) == 2.25  # (t s, nominal N, vehicle, motor) -> N
    with pytest.raises(AttributeError, match="no_user_faults"):
        faults.no_user_faults  # noqa: B018
