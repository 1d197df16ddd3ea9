"""`sitl run` flies SET_ATTITUDE_TARGET as PX4 does (contract section 5): attitude + thrust and
body rates + thrust, type_mask ignore-bits decoded by the bridge, the attitude loop alone flying
the target (position loop bypassed), thrust as PX4's normalised collective thrust, and the
COM_OF_LOSS_T failsafe from an attitude stream. In-process (no sockets), simulated time."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as mavlink

from flightcore import rotations
from flightcore.api.vehicle import FlightMode
from flightcore.commander import frames
from mavlink_bridge.offboard import decode
from sitl.app import VehicleApp
from sitl.config import AppConfig

from .sitl_harness import TEST_CONTROLLER

ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
ATTITUDE = 0b00000111  # MAVSDK set_attitude: ignore the three body rates
RATES = 0b10000000  # MAVSDK set_attitude_rate: ignore the attitude


def attitude_target(mask, roll=0.0, pitch=0.0, yaw=0.0, rates=(0.0, 0.0, 0.0), thrust=0.5):
    q = rotations.quaternion_from_euler(roll, pitch, yaw)
    return mavlink.MAVLink_set_attitude_target_message(0, 1, 1, mask, q, *rates, thrust)


@pytest.fixture
def hovering():
    """A vehicle taken off to 6 m, holding (each test its own: xdist may split the file)."""
    app = VehicleApp(
        AppConfig(
            speed=0.0, network=False, controller=TEST_CONTROLLER, estimator="truth", status_interval_s=0.0
        ),
        status_stream=None,
    )
    c = app.commander
    c.parameters.set("MIS_TAKEOFF_ALT", 6.0)
    app.run_for(0.5)
    assert c.arm().result == ACCEPTED and c.takeoff().result == ACCEPTED
    app.run_for(12.0, until=lambda: c.mode is FlightMode.AUTO_LOITER)
    app.run_for(2.0)
    assert c.mode is FlightMode.AUTO_LOITER
    return app


def stream(app, msg, seconds, rate_hz=50.0):
    for _ in range(int(round(seconds * rate_hz))):
        sp = decode(msg, app.now_s)
        assert not hasattr(sp, "reason"), sp
        app.commander.offboard_setpoint(sp)
        app.run_for(1.0 / rate_hz)


def test_hover_throttle_parameter_is_the_vehicles(hovering):
    p = hovering.vehicle_params
    assert hovering.store["MPC_THR_HOVER"] == pytest.approx(
        p.mass_kg * p.gravity_m_s2 / (4 * p.k_thrust_n_s2 * p.omega_max_rad_s**2), rel=1e-6
    )


def enter_offboard(app):
    """Level hover setpoints streamed before and after the switch (PX4 needs them first)."""
    yaw_ned = frames.euler_enu_to_ned(app.plant.state.euler_rad)[2]
    level = attitude_target(ATTITUDE, yaw=yaw_ned, thrust=app.store["MPC_THR_HOVER"])
    stream(app, level, 0.3)
    assert app.commander.set_mode(FlightMode.OFFBOARD).result == ACCEPTED
    stream(app, level, 2.0)
    assert app.commander.attitude_setpoint is not None
    return level, yaw_ned


def test_attitude_and_thrust_fly_without_the_position_loop(hovering):
    app = hovering
    t_hover = app.store["MPC_THR_HOVER"]
    level, yaw_ned = enter_offboard(app)
    assert abs(app.plant.state.velocity_m_s[2]) < 0.15  # the hover throttle holds height
    # nose down 8 deg (NED pitch -8 deg) facing north, thrust so the vertical part still hovers
    pitch = math.radians(-8.0)
    fwd = attitude_target(ATTITUDE, pitch=pitch, yaw=yaw_ned, thrust=t_hover / math.cos(pitch))
    v0 = app.plant.state.velocity_m_s
    stream(app, fwd, 2.0)
    st = app.plant.state
    assert frames.euler_enu_to_ned(st.euler_rad)[1] == pytest.approx(pitch, abs=math.radians(1.0))
    # accelerates north (ENU +y) at about g tan 8 deg, nothing else
    a_north = (st.velocity_m_s[1] - v0[1]) / 2.0
    assert a_north == pytest.approx(9.81 * math.tan(-pitch), rel=0.2)
    assert abs(st.velocity_m_s[0]) < 0.2 and abs(st.velocity_m_s[2]) < 0.3


def test_body_rates_and_thrust(hovering):
    app = hovering
    enter_offboard(app)
    t_hover = app.store["MPC_THR_HOVER"]
    spin = attitude_target(RATES, rates=(0.0, 0.0, 0.6), thrust=t_hover)  # FRD yaw rate: clockwise
    psi0 = app.plant.state.euler_rad[2]
    stream(app, spin, 2.0)
    st = app.plant.state
    assert app.commander.attitude_setpoint.body_rate_rad_s == pytest.approx((0.0, 0.0, -0.6))
    assert st.body_rate_rad_s[2] == pytest.approx(-0.6, abs=0.06)  # FLU r = -FRD r
    assert math.remainder(st.euler_rad[2] - psi0, 2 * math.pi) < -0.9  # turned clockwise
    assert abs(st.euler_rad[0]) < 0.05 and abs(st.euler_rad[1]) < 0.05
    # an ignored rate axis (mask bit) is 0 rad/s, not the field's value
    stop = attitude_target(RATES | 4, rates=(0.0, 0.0, 5.0), thrust=t_hover)
    stream(app, stop, 1.0)
    assert abs(app.plant.state.body_rate_rad_s[2]) < 0.05


def test_throttle_ignored_is_refused_and_loss_brakes_and_holds(hovering):
    app = hovering
    c = app.commander
    enter_offboard(app)
    t0 = app.now_s
    before = c.attitude_setpoint
    c.offboard_setpoint(decode(attitude_target(ATTITUDE | 64, thrust=0.9), app.now_s))
    app.run_for(0.1)
    assert c.attitude_setpoint is before  # refused, the last one stays
    assert any("throttle may not be ignored" in e.data.get("text", "") for e in c.drain_events())
    # no more setpoints: COM_OF_LOSS_T (1 s) after the last valid one -> COM_OBL_RC_ACT 0 (Position)
    app.run_for(3.0, until=lambda: c.mode is not FlightMode.OFFBOARD)
    assert c.mode is FlightMode.POSCTL and app.now_s - t0 == pytest.approx(0.9, abs=0.1)
    assert c.attitude_setpoint is None
    app.run_for(5.0)
    st = app.plant.state
    assert math.hypot(*st.velocity_m_s) < 0.1 and st.position_m[2] > 4.0
