"""HEARTBEAT encoding (docs/references.md P1), the extra beat, telemetry streams and rates (P2)."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as mavlink

from flightcore.api.vehicle import FlightMode, SensorHealth
from mavlink_bridge.heartbeat import HeartbeatState, base_mode, system_status
from mavlink_bridge.telemetry import CAPABILITIES, PRESENT_MASK, sys_status_bits

from .mavlink_harness import command_long

M = mavlink

# PX4's mode table (docs/references.md P1): custom_mode of each PX4 mode, decimal.
CUSTOM_MODES = {
    FlightMode.MANUAL: 65536,
    FlightMode.ALTCTL: 131072,
    FlightMode.POSCTL: 196608,
    FlightMode.AUTO_READY: 17039360,
    FlightMode.AUTO_TAKEOFF: 33816576,
    FlightMode.AUTO_LOITER: 50593792,
    FlightMode.AUTO_MISSION: 67371008,
    FlightMode.AUTO_RTL: 84148224,
    FlightMode.AUTO_LAND: 100925440,
    FlightMode.AUTO_PRECLAND: 151257088,
    FlightMode.ACRO: 327680,
    FlightMode.OFFBOARD: 393216,
    FlightMode.STABILIZED: 458752,
}


@pytest.mark.parametrize("mode", list(FlightMode))
def test_custom_mode_matches_contract_table_and_pymavlink_decodes_name(mode):
    from pymavlink import mavutil

    assert mode.custom_mode == CUSTOM_MODES[mode]
    assert mode.custom_mode & 0xFFFF == 0
    hb = HeartbeatState(mode, armed=True).message()
    # pymavlink's own PX4 decoder gives the PX4 name back (what MAVProxy shows).
    name = mavutil.interpret_px4_mode(hb.base_mode, hb.custom_mode)
    expected = {
        "AUTO_LOITER": "LOITER",
        "AUTO_MISSION": "MISSION",
        "AUTO_RTL": "RTL",
        "AUTO_LAND": "LAND",
        "AUTO_TAKEOFF": "TAKEOFF",
        # pymavlink 2.4.50's table lacks these two sub modes
        "AUTO_READY": "UNKNOWN",
        "AUTO_PRECLAND": "UNKNOWN",
    }
    assert name == expected.get(mode.name, mode.name)


def test_base_mode_flags_follow_px4_map():
    from pymavlink import mavutil

    for name, (flags, main, sub) in mavutil.px4_map.items():
        try:
            mode = FlightMode.from_custom_mode((main << 16) | (sub << 24))
        except ValueError:
            continue  # RATTITUDE, RTGS, FOLLOWME: modes we do not run
        assert base_mode(mode, armed=False) == flags, name
        assert base_mode(mode, armed=True) == flags | M.MAV_MODE_FLAG_SAFETY_ARMED
    assert system_status(False) == M.MAV_STATE_STANDBY
    assert system_status(True) == M.MAV_STATE_ACTIVE
    assert system_status(True, failsafe=True) == M.MAV_STATE_CRITICAL


def test_heartbeat_on_every_link_at_1hz_from_comp1(harness):
    gcs, api = harness.client("gcs"), harness.client("api")
    gcs.send(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
    api.send(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
    for _ in range(500):  # 5 s of app time
        harness.step(1)
        gcs.drain()
        api.drain()
    msgs = {gcs: gcs.inbox, api: api.inbox}
    for got in msgs.values():
        beats = [m for m in got if m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1]
        assert 5 <= len(beats) <= 6
        hb = beats[-1]
        assert hb.get_srcSystem() == 1
        assert (hb.type, hb.autopilot, hb.mavlink_version) == (M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_PX4, 3)
        assert hb.custom_mode == 50593792 and hb.base_mode == 29 and hb.system_status == M.MAV_STATE_STANDBY
        assert all(m.get_header().incompat_flags == 0 and m._msgbuf[0] == 0xFD for m in got)  # MAVLink 2
        cams = [m for m in got if m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 100]
        assert cams and cams[0].type == M.MAV_TYPE_CAMERA and cams[0].autopilot == M.MAV_AUTOPILOT_INVALID
    assert len(harness.backend.gcs_heartbeats) == 2


def test_sequence_numbers_contiguous_per_link_and_component(harness):
    gcs, api = harness.client("gcs"), harness.client("api")
    gcs.send(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
    api.send(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
    for _ in range(300):
        harness.step(1)
        gcs.drain()
        api.drain()
    for c in (gcs, api):
        got = c.inbox
        seqs = [m.get_seq() for m in got if m.get_srcComponent() == 1]
        assert len(seqs) > 20
        assert all((b - a) % 256 == 1 for a, b in zip(seqs, seqs[1:]))


def test_extra_heartbeat_immediately_on_arm_and_mode_change(harness):
    api = harness.client("api")
    api.send(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
    harness.wait(api, "HEARTBEAT", lambda m: m.get_srcComponent() == 1)
    harness.step(20)  # 0.2 s into the 1 s period
    api.inbox.clear()
    api.send(command_long(command=M.MAV_CMD_COMPONENT_ARM_DISARM, params=(1,)))
    got = harness.collect(api, 1)
    types = [m.get_type() for m in got]
    assert "COMMAND_ACK" in types
    hb = [m for m in got if m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1]
    assert hb, f"no extra beat in the same tick: {types}"
    assert hb[0].base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED and hb[0].system_status == M.MAV_STATE_ACTIVE
    # mode change: MAVSDK's DO_SET_MODE 4/4 (param1 = 1|128 when armed)
    api.send(command_long(command=M.MAV_CMD_DO_SET_MODE, params=(129, 4, 4)))
    hb = [m for m in harness.collect(api, 1) if m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1]
    assert hb and hb[0].custom_mode == FlightMode.AUTO_MISSION.custom_mode
    assert harness.server.counters()["extra_heartbeats"] >= 2


def test_sys_status_health_bits_as_mavsdk_reads_them():
    present, enabled, health = sys_status_bits(_snap(SensorHealth()))
    assert present == enabled == PRESENT_MASK == 0x1220002F
    assert health & 0x0220002F == 0x0220002F and health & M.MAV_SYS_STATUS_PREARM_CHECK
    # MAVSDK: gyro/accel/mag calibration ok, global position ok = present & health & GPS.
    for bit in (0x1, 0x2, 0x4, 0x20):
        assert present & bit and health & bit
    # QGC "all sensors healthy": (enabled & health) == enabled
    assert enabled & health == enabled
    _, _, bad = sys_status_bits(_snap(SensorHealth(gps=False, mag=False, prearm_check=False)))
    assert not bad & 0x20 and not bad & 0x4 and not bad & M.MAV_SYS_STATUS_PREARM_CHECK and bad & 0x1


def _snap(health):
    from .fake_backend import FakeBackend

    b = FakeBackend()
    b.health = health
    return b.telemetry()


def test_default_streams_units_and_rates(harness):
    api, gcs = harness.client("api"), harness.client("gcs")
    api.send(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
    gcs.send(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
    harness.step(1)
    for _ in range(400):  # 4 s
        harness.step(1)
        gcs.drain()
        api.drain()
    got, gcs_got = api.inbox, gcs.inbox

    def count(ms: list, t: str) -> int:
        return sum(1 for m in ms if m.get_type() == t)

    # onboard rates: GLOBAL_POSITION_INT 50 Hz, ATTITUDE 100 Hz (capped by the 100 Hz tick), SYS_STATUS 5 Hz
    assert 190 <= count(got, "GLOBAL_POSITION_INT") <= 205
    assert 380 <= count(got, "ATTITUDE") <= 405
    assert 18 <= count(got, "SYS_STATUS") <= 22
    assert 1 <= count(got, "HOME_POSITION") <= 3
    assert 3 <= count(got, "MISSION_CURRENT") <= 6
    # normal (GCS) rates: GLOBAL_POSITION_INT 5 Hz, VFR_HUD 4 Hz, no ATTITUDE_QUATERNION
    assert 18 <= count(gcs_got, "GLOBAL_POSITION_INT") <= 22
    assert 14 <= count(gcs_got, "VFR_HUD") <= 18
    assert count(gcs_got, "ATTITUDE_QUATERNION") == 0
    last = {m.get_type(): m for m in got}
    gp = last["GLOBAL_POSITION_INT"]
    assert gp.lat == 473977420 and gp.lon == 85455940 and gp.alt == 491000 and gp.relative_alt == 3000
    assert (gp.vx, gp.vy, gp.vz) == (50, -25, 10) and gp.hdg == 9000
    bat = last["BATTERY_STATUS"]
    assert bat.voltages[0] == 16200 and all(v == 65535 for v in bat.voltages[1:])
    assert bat.current_battery == 1250 and bat.temperature == 32767 and bat.battery_remaining == 87
    gps = last["GPS_RAW_INT"]
    assert gps.fix_type == 3 and gps.satellites_visible == 12 and gps.eph == 80 and gps.epv == 120
    assert last["EXTENDED_SYS_STATE"].landed_state == M.MAV_LANDED_STATE_ON_GROUND
    assert last["HOME_POSITION"].altitude == 488000
    lp = last["LOCAL_POSITION_NED"]
    assert (lp.x, lp.y, lp.z) == (1.0, 2.0, -3.0)
    mc = last["MISSION_CURRENT"]
    assert mc.total == 65535 and mc.mission_state == 1
    assert last["ALTITUDE"].altitude_relative == pytest.approx(3.0)
    assert last["VFR_HUD"].heading == 90 and last["VFR_HUD"].throttle == 48


def test_position_streams_only_while_estimate_valid(harness):
    harness.backend.health = SensorHealth(
        global_position_ok=False, local_position_ok=False, home_position_ok=False
    )
    api = harness.client("api")
    api.send(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
    got = {m.get_type() for m in harness.collect(api, 300)}
    assert "SYS_STATUS" in got
    assert not got & {"GLOBAL_POSITION_INT", "LOCAL_POSITION_NED", "HOME_POSITION"}


def test_set_message_interval_per_link_and_get(harness):
    api, gcs = harness.client("api"), harness.client("gcs")
    gcs.send(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
    api.send(
        command_long(
            command=M.MAV_CMD_SET_MESSAGE_INTERVAL, params=(M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 100_000)
        )
    )  # 10 Hz
    ack = harness.wait(api, "COMMAND_ACK")
    assert ack.result == M.MAV_RESULT_ACCEPTED and ack.command == 511
    assert (ack.target_system, ack.target_component) == (245, 190)
    got = harness.collect(api, 200)
    assert 19 <= sum(m.get_type() == "GLOBAL_POSITION_INT" for m in got) <= 21
    assert harness.server.stream_interval_us("gcs", M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT) == 200_000
    # -1 stops it, 0 restores the default
    api.send(command_long(command=511, params=(M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, -1)))
    harness.wait(api, "COMMAND_ACK")
    got = harness.collect(api, 100)
    assert not any(m.get_type() == "GLOBAL_POSITION_INT" for m in got)
    api.send(command_long(command=511, params=(M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 0)))
    harness.wait(api, "COMMAND_ACK")
    assert harness.server.stream_interval_us("api", M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT) == 20_000
    api.send(command_long(command=M.MAV_CMD_GET_MESSAGE_INTERVAL, params=(M.MAVLINK_MSG_ID_SYS_STATUS,)))
    mi = harness.wait(api, "MESSAGE_INTERVAL")
    assert mi.message_id == 1 and mi.interval_us == 200_000
    assert harness.wait(api, "COMMAND_ACK").command == M.MAV_CMD_GET_MESSAGE_INTERVAL
    # a message we cannot stream -> FAILED; NaN -> DENIED
    api.send(command_long(command=511, params=(M.MAVLINK_MSG_ID_HIL_GPS, 1000)))
    assert harness.wait(api, "COMMAND_ACK").result == M.MAV_RESULT_FAILED
    api.send(command_long(command=511, params=(math.nan, 1000)))
    assert harness.wait(api, "COMMAND_ACK").result == M.MAV_RESULT_DENIED


def test_request_autopilot_version_new_and_legacy(harness):
    api = harness.client("api")
    for cmd, params in (
        (M.MAV_CMD_REQUEST_MESSAGE, (148,) + (math.nan,) * 6),
        (M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, (1,)),
    ):
        api.send(command_long(command=cmd, params=params))
        ack = harness.wait(api, "COMMAND_ACK", lambda m, cmd=cmd: m.command == cmd)
        assert ack.result == M.MAV_RESULT_ACCEPTED
        av = harness.wait(api, "AUTOPILOT_VERSION")
        assert av.get_srcComponent() == 1
        assert av.capabilities == CAPABILITIES
        assert av.capabilities & M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
        assert not av.capabilities & (
            M.MAV_PROTOCOL_CAPABILITY_FTP
            | M.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
            | M.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
        )
        assert av.flight_sw_version >> 8 == (1 << 16) | (15 << 8) and av.uid != 0


def test_request_home_protocol_version_and_unsupported(harness):
    api = harness.client("api")
    api.send(command_long(command=512, params=(242,)))
    assert harness.wait(api, "COMMAND_ACK").result == M.MAV_RESULT_ACCEPTED
    assert harness.wait(api, "HOME_POSITION").latitude == 473977420
    api.send(command_long(command=M.MAV_CMD_REQUEST_PROTOCOL_VERSION, params=(1,)))
    assert harness.wait(api, "COMMAND_ACK").result == M.MAV_RESULT_ACCEPTED
    pv = harness.wait(api, "UNKNOWN_300")
    import struct

    payload = bytes(pv.data[10:-2]).ljust(22, b"\0")
    assert struct.unpack("<HHH", payload[:6]) == (200, 100, 200)
    for msgid in (259, 395, 397, 435):  # camera info to comp 1, component metadata, available modes
        api.send(command_long(command=512, params=(msgid,)))
        assert harness.wait(api, "COMMAND_ACK").result == M.MAV_RESULT_UNSUPPORTED


def test_heartbeat_scheduler_cadence_and_rephase():
    from mavlink_bridge.heartbeat import HeartbeatScheduler

    hb = HeartbeatScheduler(1.0)
    idle = HeartbeatState(FlightMode.AUTO_LOITER, False)
    beats = [t / 100 for t in range(350) if hb.due(t / 100, idle)]
    assert beats == [0.0, 1.0, 2.0, 3.0]
    armed = HeartbeatState(FlightMode.AUTO_LOITER, True)
    assert hb.due(3.3, armed) and hb.extra_beats == 1  # immediate on change
    assert not hb.due(3.5, armed) and not hb.due(4.2, armed) and hb.due(4.3, armed)  # next one 1 s later


def test_stream_schedule_no_drift_no_burst():
    from mavlink_bridge.telemetry import StreamSchedule

    s = StreamSchedule("normal")
    gp = M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT  # 5 Hz
    times = [i * 0.004 for i in range(2500)]  # 10 s at 250 Hz
    sent = [t for t in times if gp in s.due(t)]
    assert len(sent) == 50
    assert all(abs((b - a) - 0.2) < 0.005 for a, b in zip(sent, sent[1:]))
    # a 3 s stall of the app loop yields one message, not a catch-up burst of 15
    assert gp in s.due(13.0) and gp not in s.due(13.004)
