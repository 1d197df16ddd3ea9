"""Airframe files (flightcore.airframe): loader validation, the curve's inverse, the shipped
airframes' numbers against independent computations from their sources."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from flightcore.airframe import PX4_TO_MIXER, AirframeError, airframe_from_mapping, load_airframe
from flightcore.mixer import Mixer
from flightcore.params import VehicleParams


def test_thesis_airframe_is_table_3_1():
    assert load_airframe("thesis").vehicle_params() == VehicleParams()


def test_iris_numbers_from_gazebo_formula():
    af = load_airframe("gazebo-classic-iris")
    p = af.vehicle_params()
    assert (p.omega_min_rad_s, p.omega_max_rad_s) == (100.0, 1100.0)  # 1000 u + 100
    # Gazebo motor model at u = 0.5: w = 600 rad/s, thrust 5.84e-6 * 600^2
    assert af.motor.thrust_n(0.5) == pytest.approx(5.84e-6 * 600.0**2, rel=1e-12)
    # hover: 1.545 kg * 9.80665 / 4 = k (1000 u + 100)^2 -> u (docs/references.md H1.4: ~0.70)
    u_h = (math.sqrt(1.545 * 9.80665 / 4.0 / 5.84e-6) - 100.0) / 1000.0
    assert af.hover_command == pytest.approx(u_h, rel=1e-12)
    assert 0.69 < af.hover_command < 0.71
    assert p.k_drag_nm_s2 == pytest.approx(0.06 * 5.84e-6)
    assert af.geometry_asymmetry == pytest.approx((0.21 - 0.13) / 0.34)


def test_px4_order_maps_to_mixer_rotors():
    # a positive roll torque (U2 > 0 about FLU x: left side up) speeds up the left rotors
    af = load_airframe("thesis")
    mixer = Mixer(af.vehicle_params())
    w = mixer.inverse(6.3765, 0.05, 0.0, 0.0)
    u = af.commands_from_rotor_speeds(w)
    fr, rl, fl, rr = u
    assert fl > fr and rl > rr
    assert PX4_TO_MIXER == (2, 0, 1, 3)
    # and back: the simulator side recovers the mixer's speeds
    back = af.rotor_speeds_from_commands(u)
    assert back == pytest.approx(w, rel=1e-12)
    assert af.commands_from_rotor_speeds(w, armed=False) == (0.0,) * 4
    assert af.rotor_speeds_from_commands(u, armed=False) == (0.0,) * 4


@given(st.floats(0.0, 1.0))
def test_thrust_curve_inverse_round_trips(u):
    for name in ("thesis", "gazebo-classic-iris"):
        m = load_airframe(name).motor
        assert m.u_from_thrust(m.thrust_n(u)) == pytest.approx(u, abs=1e-9)
        assert m.u_from_omega(m.omega_rad_s(u)) == pytest.approx(u, abs=1e-9)


def _jmavsim(**motor):
    base = {"curve": "thrust", "thrust_n": [0.0, 4.0], "torque_nm": [0.0, 0.05], "time_constant_up_s": 0.005}
    base.update(motor)
    return {
        "name": "jmavsim",
        "body": {"mass_kg": 0.8, "inertia_kg_m2": [0.005, 0.005, 0.009], "gravity_m_s2": 9.80665},
        "geometry": {"arm_length_m": 0.33},
        "motor": base,
    }


def test_linear_thrust_curve_jmavsim():
    af = airframe_from_mapping(_jmavsim())
    assert af.hover_command == pytest.approx(0.8 * 9.80665 / 16.0)  # 0.4903
    assert af.motor.moment_constant_m == pytest.approx(0.0125)
    assert af.vehicle_params().omega_max_rad_s == pytest.approx(1000.0)


@pytest.mark.parametrize(
    "motor, message",
    [
        ({"torque_nm": [0.0, 0.05, 0.01]}, "multiple of thrust_n"),
        ({"thrust_n": [0.0, -1.0], "torque_nm": [0.0, -0.0125]}, "must increase"),
        ({"thrust_n": [0.0, 1.0], "torque_nm": [0.0, 0.0125]}, "not enough to hover"),
        ({"curve": "cubic"}, "curve"),
        ({"u_idle": 0.5, "u_max": 0.4}, "u_idle < u_max"),
        ({"thrust_n": [0.0, float("nan")], "torque_nm": [0.0, 0.1]}, "finite"),
        ({"rpm": 3}, "unknown key"),
    ],
)
def test_bad_motor_tables_are_named(motor, message):
    with pytest.raises(AirframeError, match=message):
        airframe_from_mapping(_jmavsim(**motor))


def test_rotor_order_and_spin_checked():
    data = _jmavsim()
    rotors = [
        {"position_frd_m": p, "spin": s}
        for p, s in (([0.1, 0.1], "ccw"), ([-0.1, -0.1], "ccw"), ([0.1, -0.1], "cw"), ([-0.1, 0.1], "cw"))
    ]
    data["geometry"] = {"rotor": rotors}
    assert airframe_from_mapping(data).arm_length_m == pytest.approx(math.sqrt(2) * 0.1)
    rotors[0], rotors[2] = rotors[2], rotors[0]  # FL listed first
    with pytest.raises(AirframeError, match="front-right"):
        airframe_from_mapping(data)
    rotors[0], rotors[2] = rotors[2], rotors[0]
    rotors[1]["spin"] = "cw"
    with pytest.raises(AirframeError, match="spin"):
        airframe_from_mapping(data)


def test_missing_and_malformed_files(tmp_path):
    with pytest.raises(AirframeError, match="not found"):
        load_airframe(tmp_path / "none.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("name = \n")
    with pytest.raises(AirframeError, match="not valid TOML"):
        load_airframe(bad)
    bad.write_text('name = "x"\n[body]\nmass_kg = 1\n')
    with pytest.raises(AirframeError, match="inertia_kg_m2"):
        load_airframe(bad)
