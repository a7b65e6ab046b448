"""RotorPy strings (formation_dfd.peer): physics checked apart from our code, telemetry that our
checks accept, the same bits from the same seed. Short flights (a few seconds, 1-2 vehicles),
skipped where RotorPy is not installed (the optional ``peer`` extra)."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip(
    "rotorpy", reason="RotorPy is the optional peer extra: pip install -e '.[peer]'"
)

from formation_dfd.peer.flight_files import FILES, telemetry_columns, write_flight
from formation_dfd.peer.rotorpy_string import RotorFault, StringFlight, fly_string
from formation_dfd.telemetry.formation_file import read_formation
from formation_dfd.telemetry.table import KINDS, check_telemetry, read_telemetry

G = 9.81  # m/s², RotorPy's


@pytest.fixture(scope="module")
def pair():
    """A leader and one follower for 2.5 s, fault-free."""
    return fly_string(StringFlight(n_vehicles=2, duration=2.5, seed=7))


def _rows(result, kind):
    return result.gps if kind == "gps" else result.relative


def test_telemetry_is_accepted_by_our_checks(pair, tmp_path):
    columns = telemetry_columns(pair)
    log = check_telemetry(columns, "peer", vehicles=[1, 2])
    # 2.5 s of samples, both ends included: GPS at 5 Hz, relative at 10 Hz (follower only).
    gps = [int(np.sum((log.vehicle == v) & (log.kind == 0))) for v in (1, 2)]
    relative = [int(np.sum((log.vehicle == v) & (log.kind == 1))) for v in (1, 2)]
    assert gps == [13, 13] and relative == [0, 26]
    assert set(log.target[log.kind == KINDS.index("relative")].tolist()) == {1}
    out = write_flight(pair, tmp_path / "flight")
    assert all((out / name).is_file() for name in FILES)
    read = read_telemetry(out / "telemetry.csv", vehicles=[1, 2])
    np.testing.assert_array_equal(read.position, log.position)  # the text keeps every bit
    formation = read_formation(out / "formation.toml")
    assert formation.follows == {2: (1,)}
    assert (formation.slot.spacing, formation.slot.along) == (pair.flight.spacing, "world")
    # The plan channel's settings chosen for these flights: the leader's lag, the persistence,
    # the corner allowance (J_c = 2 J_v, the leader's 2.67 J_v) and the template's 1 m bins.
    assert formation.detection == {
        "plan_lag": 0.2,
        "plan_persist": 0.1,
        "plan_corner_threshold": 0.3,
        "plan_leader_corner_threshold": 0.4,
    }
    assert formation.plan_template_m == 1.0
    # The plan is what the leader flew: its reference (the 30 m square at 1 m/s, first leg
    # along +x), which SE3Control tracks with no cross-track error (1e-9 m: rounding; no
    # wind) and an along-track lag behind the 1 m/s step at t = 0 that has come down to
    # 8 cm at 1.5 s (we allow 0.1 m).
    from formation_dfd.trajectories.path import reference

    late = pair.t >= 1.5
    ref = np.array([reference(formation.plan.build(), t)[0] for t in pair.t[late]])
    error = pair.position[late, 0, :2] - ref
    assert np.max(np.abs(error[:, 1])) < 1e-9 and np.max(np.abs(error[:, 0])) < 0.1


def test_samples_carry_the_noise_asked(pair):
    """Measured minus true (from the truth at the sample's step): zero mean, the σ asked. With
    N = 13·2·3 GPS and 26·3 relative values, a sample σ is within 25 % of the true one (about
    3 standard errors of 1/√(2N) ≈ 8-9 %) and a mean within 4 σ/√N."""
    flight = pair.flight
    step = np.rint(pair.gps[:, 0] / flight.dt).astype(int)
    gps_error = pair.gps[:, 2:] - pair.position[step, pair.gps[:, 1].astype(int) - 1]
    step = np.rint(pair.relative[:, 0] / flight.dt).astype(int)
    me, it = pair.relative[:, 1].astype(int) - 1, pair.relative[:, 2].astype(int) - 1
    rel_error = pair.relative[:, 3:] - (pair.position[step, it] - pair.position[step, me])
    for error, sigma in ((gps_error, flight.gps_sigma), (rel_error, flight.relative_sigma)):
        assert abs(error.std() / sigma - 1.0) < 0.25
        assert abs(error.mean()) < 4.0 * sigma / math.sqrt(error.size)


def test_hover_thrust_balances_the_weight(pair):
    """At the start every rotor turns at the hover speed: 4 k_η ω² = m g (closed form). In flight
    at 1 m/s the vertical component of the rotors' thrust, averaged over 1-2.5 s, is the weight
    within 1 %: the altitude is held (mean vertical acceleration ~ 0), and translational lift
    and drag add about 0.3 % at this speed (k_h v² per rotor against m g / 4)."""
    qp = pair.quad_params
    weight = qp["mass"] * G
    np.testing.assert_allclose(4 * qp["k_eta"] * pair.rotor_speeds[0, 0] ** 2, weight, rtol=1e-12)
    calm = pair.t >= 1.0
    thrust = (qp["k_eta"] * pair.rotor_speeds[calm, 0] ** 2).sum(axis=1)
    vertical = thrust * np.cos(pair.tilt()[calm, 0])
    assert abs(vertical.mean() / weight - 1.0) < 0.01


def test_follower_holds_its_slot(pair):
    """From the relative sensor alone (10 Hz, σ = 5 cm) the follower stays near its slot: the
    leader's start from hover to 1 m/s, which it sees only through the sensor, moves it at most
    0.75 m off; 2 s later (its closed loop, SE3Control's gains, settles in about that) it is
    within 0.3 m. On a 90 s flight's straight legs it holds about 0.15 m (README)."""
    err = pair.slot_error()[:, 1]
    assert np.all(np.isfinite(err))
    assert err.max() < 0.75
    assert err[pair.t >= 2.0].max() < 0.3


def _single(kind: str, duration: float):
    fault = RotorFault(vehicle=1, time=0.3, kind=kind, rotor=1)
    return fly_string(StringFlight(n_vehicles=1, duration=duration, faults=(fault,), seed=3))


def test_hardover_tumbles_within_a_quarter_second():
    """A rotor forced to 1500 rad/s (thrust-to-weight about 10): the vehicle is upside down within
    0.25 s, and not sooner than the free rotation under that rotor's extra thrust alone allows
    (no controller, no motor lag: θ = α t²/2 reaches π/2 at √(π/α))."""
    result = _single("hardover", 0.7)
    qp = result.quad_params
    extra = qp["k_eta"] * (qp["rotor_speed_max"] ** 2 - result.rotor_speeds[0, 0, 0] ** 2)
    arm = float(np.hypot(*qp["rotor_pos"]["r1"][:2]))  # m from the centre: the lever arm
    inertia = 0.5 * (qp["Ixx"] + qp["Iyy"])  # about the diagonal axis (Ixy = 0)
    alpha = extra * arm / inertia  # rad/s²
    (effect,) = result.fault_effects()
    assert math.sqrt(math.pi / alpha) <= effect["tumble_s"] <= 0.25
    assert result.summary()["thrust_to_weight"] == pytest.approx(10.2, abs=0.05)


def test_motor_off_drops_the_vehicle():
    """A rotor stopped: the vehicle falls, 1 m within 1 s of the fault, its mean vertical
    acceleration over the next second downward and more than half of g (it cannot hold its
    attitude on three rotors), yet no more than g plus what the three others can push."""
    result = _single("motor_off", 1.3)
    (effect,) = result.fault_effects()
    assert effect["drop_1m_s"] is not None and effect["drop_1m_s"] < 1.0
    k0, k1 = np.searchsorted(result.t, [0.3, 1.3])
    vz = result.velocity[:, 0, 2]
    accel = (vz[k1] - vz[k0]) / (result.t[k1] - result.t[k0])
    qp = result.quad_params
    push = 3 * qp["k_eta"] * qp["rotor_speed_max"] ** 2 / qp["mass"]
    assert -(G + push) < accel < -0.5 * G


def test_same_seed_same_bits_other_seed_other_noise():
    def fly(seed):
        return fly_string(StringFlight(n_vehicles=2, duration=0.3, seed=seed, gust=0.5))

    a, b, c = fly(11), fly(11), fly(12)
    assert telemetry_columns(a) == telemetry_columns(b)
    for name in ("position", "velocity", "quaternion", "rotor_speeds"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert telemetry_columns(a)["x"] != telemetry_columns(c)["x"]
    assert not np.array_equal(a.position, c.position)  # gusts and noise move the vehicles
