"""The simulator-API mapping against the stock pymavlink dialect and PX4's reading of the fields
(docs/references.md H, SimulatorMavlink.cpp): our bytes decoded by a fresh pymavlink parser."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as mavlink

from flightcore.commander.geo import LocalFrame
from flightcore.estimation.samples import GpsSample, from_hil_sensor
from flightcore.hil import ActuatorCommand
from flightcore.rotations import rotation_matrix
from mavlink_bridge import simulator_api as api

FRAME = LocalFrame(10.42, 37.89, 2450.0)


def _wire(msg):
    """Pack with our encoder, parse with an independent stock pymavlink parser."""
    ours = mavlink.MAVLink(None, srcSystem=1, srcComponent=51)
    theirs = mavlink.MAVLink(None)
    out = theirs.parse_buffer(msg.pack(ours))
    assert out and len(out) == 1
    return out[0]


def test_group_bits_are_px4s_sensor_source():
    assert (api.ACCEL_BITS, api.GYRO_BITS, api.MAG_BITS, api.BARO_BITS) == (7, 56, 448, 6656)
    assert api.ALL_SENSOR_BITS == 0x1BFF  # what jMAVSim sends
    assert api.RESET_BIT == 1 << 31


def test_hil_sensor_units_and_frames_on_the_wire():
    mav = mavlink.MAVLink(None)
    # level, at rest, facing north: specific force up (FLU +z) reads z = -g in FRD
    m = _wire(
        api.hil_sensor(
            mav,
            4000,
            (0.1, 0.2, 9.81),
            (0.01, 0.02, 0.03),
            (0.3, 0.01, -0.02),
            75144.9,
            2450.0,
            15.0,
            api.sensor_fields(True, True, True),
        )
    )
    assert m.get_type() == "HIL_SENSOR" and m.time_usec == 4000 and m.id == 0
    assert (m.xacc, m.yacc, m.zacc) == pytest.approx((0.1, -0.2, -9.81), abs=1e-6)
    assert (m.xgyro, m.ygyro, m.zgyro) == pytest.approx((0.01, -0.02, -0.03), abs=1e-7)
    assert (m.xmag, m.ymag, m.zmag) == pytest.approx((0.3, -0.01, 0.02), abs=1e-7)
    assert m.abs_pressure == pytest.approx(751.449, abs=1e-3)  # hPa: PX4 multiplies by 100
    assert m.fields_updated == 0x1BFF
    # and the flight core's reading of it (FLU, Pa) gives the original back
    f = from_hil_sensor(
        0.004,
        0.004,
        m.fields_updated,
        (m.xacc, m.yacc, m.zacc),
        (m.xgyro, m.ygyro, m.zgyro),
        (m.xmag, m.ymag, m.zmag),
        m.abs_pressure,
        m.pressure_alt,
        m.temperature,
    )
    assert f.imu[0].accel_flu_m_s2 == pytest.approx((0.1, 0.2, 9.81), abs=1e-6)
    assert f.baro[0].pressure_pa == pytest.approx(75144.9, abs=0.01)


def test_partial_groups_are_not_used():
    # gyro group incomplete (bit 5 missing): no IMU; baro without temperature: no baro
    fields = api.ACCEL_BITS | 0b011000 | api.MAG_BITS | (1 << 9) | (1 << 11)
    f = from_hil_sensor(0.0, 0.004, fields, (0, 0, -9.8), (0, 0, 0), (0.3, 0, 0.1), 900.0, 1000.0, 15.0)
    assert not f.imu and not f.baro and f.mag


def test_hil_gps_units_as_px4_reads_them():
    g = GpsSample(1.0, 10.4232512, 37.8881839, 2450.021, (1.234, -0.5, 0.2), 3, 10, 0.9, 1.78)
    m = _wire(api.hil_gps(mavlink.MAVLink(None), 1_000_000, g))
    assert (m.lat, m.lon, m.alt) == (104232512, 378881839, 2450021)  # degE7, mm
    assert (m.eph, m.epv) == (90, 178)  # cm (PX4: eph * 1e-2 -> m)
    assert (m.vn, m.ve, m.vd) == (123, -50, 20)  # cm/s NED
    assert m.vel == round(math.hypot(1.234, 0.5) * 100)
    assert m.cog == round(math.degrees(math.atan2(-0.5, 1.234)) % 360 * 100)
    assert m.fix_type == 3 and m.satellites_visible == 10
    hover = api.hil_gps(mavlink.MAVLink(None), 0, GpsSample(0, 10.4, 37.9, 2450, (0.0, 0.0, 0.0)))
    assert _wire(hover).cog == 65535  # unknown when not moving


@pytest.mark.parametrize("euler", [(0.0, 0.0, math.pi / 2), (0.3, -0.2, 1.0), (-0.5, 0.4, -2.5)])
def test_attitude_quaternion_is_body_frd_to_ned(euler):
    q = api.quaternion_ned_frd(euler)
    r_ned_frd = api._quaternion_to_matrix(q)
    r_enu_flu = rotation_matrix(*euler)
    # a body-x (forward) vector must point the same way in both conventions
    fwd_enu = tuple(r_enu_flu[i][0] for i in range(3))
    fwd_ned = tuple(r_ned_frd[i][0] for i in range(3))
    assert fwd_ned == pytest.approx(api.enu_to_ned(fwd_enu), abs=1e-12)
    # body-z: up in FLU is minus down in FRD
    up_enu = tuple(r_enu_flu[i][2] for i in range(3))
    down_ned = tuple(r_ned_frd[i][2] for i in range(3))
    assert down_ned == pytest.approx(tuple(-c for c in api.enu_to_ned(up_enu)), abs=1e-12)
    assert api.euler_enu_flu(q) == pytest.approx(euler, abs=1e-12)


def test_facing_north_is_ned_yaw_zero():
    assert api.quaternion_ned_frd((0.0, 0.0, math.pi / 2)) == pytest.approx((1, 0, 0, 0), abs=1e-12)


def test_hil_state_quaternion_round_trip():
    mav = mavlink.MAVLink(None)
    m = _wire(
        api.hil_state_quaternion(
            mav, 8000, FRAME, (3.0, -4.0, 5.0), (1.0, 2.0, -0.5), (0.1, -0.2, 0.7), (0.01, 0.02, 0.03)
        )
    )
    assert (m.vx, m.vy, m.vz) == (200, 100, 50)  # cm/s NED: vn = v_north, vd = -v_up
    t = api.decode_hil_state_quaternion(m, FRAME)
    assert t.position_m == pytest.approx((3.0, -4.0, 5.0), abs=0.02)  # degE7 ~ 1.1 cm
    assert t.velocity_m_s == pytest.approx((1.0, 2.0, -0.5), abs=0.01)
    assert t.euler_rad == pytest.approx((0.1, -0.2, 0.7), abs=1e-6)
    assert t.body_rate_rad_s == pytest.approx((0.01, 0.02, 0.03), abs=1e-7)


def test_actuator_controls_mode_flags_and_clamping():
    mav = mavlink.MAVLink(None)
    armed = _wire(api.hil_actuator_controls(mav, ActuatorCommand(12, (0.5, 1.7, -0.2, math.nan), True)))
    assert armed.mode == 129 and armed.flags == 1
    assert list(armed.controls[:4]) == pytest.approx([0.5, 1.0, 0.0, 0.0])
    assert list(armed.controls[4:]) == [0.0] * 12
    off = _wire(api.hil_actuator_controls(mav, ActuatorCommand(12, (0.5, 0.5, 0.5, 0.5), False)))
    assert off.mode == 1 and list(off.controls) == [0.0] * 16  # PX4: 0 when disarmed
    back = api.decode_hil_actuator_controls(armed)
    assert back.armed and back.lockstep and back.controls[0] == pytest.approx(0.5)


def test_heartbeat_and_interval_request_are_px4s():
    mav = mavlink.MAVLink(None)
    hb = _wire(api.autopilot_heartbeat(mav, armed=False))
    assert (hb.autopilot, hb.type, hb.base_mode) == (12, 0, 0)
    assert _wire(api.autopilot_heartbeat(mav, armed=True)).base_mode == 128
    req = _wire(api.request_ground_truth(mav))
    assert (req.command, req.param1, req.param2) == (511, 115.0, 5000.0)


@pytest.mark.parametrize(
    "url, expect", [("tcp:127.0.0.1:4560", ("127.0.0.1", 4560)), ("tcp:localhost", ("localhost", 4560))]
)
def test_connect_urls(url, expect):
    a = api.SimulatorAddress.parse(url)
    assert (a.host, a.port) == expect


@pytest.mark.parametrize("url", ["udp:127.0.0.1:4560", "tcp:", "tcp:host:port", "tcp:h:70000"])
def test_bad_connect_urls_are_named(url):
    with pytest.raises(ValueError, match="--connect"):
        api.SimulatorAddress.parse(url)


def test_garbage_on_the_stream_is_counted_not_raised():
    lst = api.SimulatorListener(0)
    try:
        client = api.connect_simulator("127.0.0.1", lst.address[1], timeout_s=5)
        server = lst.accept(5)
        client.sock.setblocking(True)
        client.sock.sendall(b"\xfd\x09garbage\x00\x01" * 20)
        client.send(api.autopilot_heartbeat(client.mav, False))
        got = []
        for _ in range(20):
            got += server.receive(0.1)
            if got:
                break
        assert [m.get_type() for m in got] == ["HEARTBEAT"]
        assert server.bad_frames >= 1
        client.close()
        assert server.receive(0.5) == [] and server.receive(0.5) == []
        assert server.closed
    finally:
        lst.close()


def test_connect_gives_up_with_a_clear_error():
    lst = api.SimulatorListener(0)
    port = lst.address[1]
    lst.close()
    with pytest.raises(api.SimulatorLinkError, match=f"tcp:127.0.0.1:{port}"):
        api.connect_simulator("127.0.0.1", port, timeout_s=0.3)
