"""The command protocol (docs/references.md P3): one ACK per command to the sender's ids, PX4 parameter
semantics, idempotent retries, NaN refusals, SET_MODE, camera commands."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as mavlink

from flightcore.api.vehicle import FlightMode

from .mavlink_harness import command_long

M = mavlink
NAN = math.nan


def _ack(harness, client, command):
    ack = harness.wait(client, "COMMAND_ACK", lambda m: m.command == command)
    assert (ack.target_system, ack.target_component) == (client.mav.srcSystem, client.mav.srcComponent)
    assert ack.get_srcSystem() == 1
    return ack


def _acks_after(harness, client, steps=30):
    return [m for m in harness.collect(client, steps) if m.get_type() == "COMMAND_ACK"]


@pytest.mark.parametrize(
    "params, call",
    [
        ((1,), ("arm", (), {"force": False})),
        ((0,), ("disarm", (), {"force": False})),
        ((1, 21196), ("arm", (), {"force": True})),
        ((0, 21196), ("disarm", (), {"force": True})),  # MAVSDK kill(): forced disarm
    ],
)
def test_arm_disarm_force(harness, params, call):
    c = harness.client("api")
    c.send(command_long(command=M.MAV_CMD_COMPONENT_ARM_DISARM, params=params))
    assert _ack(harness, c, 400).result == M.MAV_RESULT_ACCEPTED
    assert harness.backend.calls == [call]


def test_ack_goes_to_sender_ids_and_from_addressed_component(harness):
    # pymavlink defaults: 255/0 and target_component 0 (broadcast) are accepted (docs/references.md P3a).
    c = harness.client("gcs", sysid=255, compid=0)
    c.send(command_long(client_target=(1, 0), command=400, params=(1,)))
    ack = _ack(harness, c, 400)
    assert ack.get_srcComponent() == 1 and ack.result == M.MAV_RESULT_ACCEPTED


def test_commands_for_other_systems_or_components_are_not_answered(harness):
    c = harness.client("api")
    c.send(command_long(client_target=(2, 1), command=400, params=(1,)))
    c.send(command_long(client_target=(1, 42), command=400, params=(1,)))
    assert _acks_after(harness, c) == []
    assert harness.backend.calls == []


def test_retry_is_acked_again_but_not_executed_twice(harness):
    c = harness.client("api")
    for _ in range(3):  # MAVSDK resends the same packet (confirmation 0) after 0.5 s
        c.send(command_long(command=M.MAV_CMD_NAV_TAKEOFF, params=(NAN,) * 7))
        harness.step(50)
    c.drain()
    acks = [m for m in c.inbox if m.get_type() == "COMMAND_ACK"]
    c.inbox.clear()
    assert [a.result for a in acks] == [M.MAV_RESULT_ACCEPTED] * 3
    assert [name for name, *_ in harness.backend.calls] == ["takeoff"]
    assert harness.server.counters()["command_duplicates"] == 2
    # the spec's retry style (confirmation counting up) is a retry too
    c.send(command_long(command=M.MAV_CMD_NAV_TAKEOFF, params=(NAN,) * 7, confirmation=1))
    assert _ack(harness, c, 22).result == M.MAV_RESULT_ACCEPTED
    assert len(harness.backend.calls) == 1


def test_same_command_after_another_or_after_window_executes_again(harness):
    c = harness.client("api")
    for p in (1, 0, 1):  # arm, disarm, arm: each is new
        c.send(command_long(command=400, params=(p,)))
        _ack(harness, c, 400)
    c.send(command_long(command=400, params=(1,)))
    harness.step(400)  # 4 s later: beyond the 3 s retry window
    c.send(command_long(command=400, params=(1,)))
    harness.step(5)
    assert [n for n, *_ in harness.backend.calls] == ["arm", "disarm", "arm", "arm"]


def test_refusal_is_acked_with_backend_result_and_statustext(harness):
    harness.backend.refuse_commands.add("arm")
    c = harness.client("api")
    c.send(command_long(command=400, params=(1,)))
    assert _ack(harness, c, 400).result == M.MAV_RESULT_TEMPORARILY_REJECTED
    st = harness.wait(c, "STATUSTEXT")
    assert "arm refused" in st.text


@pytest.mark.parametrize(
    "command, params, what",
    [
        (M.MAV_CMD_COMPONENT_ARM_DISARM, (NAN,), "ARM_DISARM"),
        (M.MAV_CMD_DO_SET_MODE, (1, NAN, 3), "DO_SET_MODE"),
        (M.MAV_CMD_DO_SET_MISSION_CURRENT, (NAN,), "DO_SET_MISSION_CURRENT"),
        (M.MAV_CMD_DO_CHANGE_SPEED, (1, NAN), "DO_CHANGE_SPEED"),
        (M.MAV_CMD_DO_SET_CAM_TRIGG_DIST, (NAN,), "DO_SET_CAM_TRIGG_DIST"),
        (M.MAV_CMD_REQUEST_MESSAGE, (NAN,), "REQUEST_MESSAGE"),
    ],
)
def test_nan_where_a_value_is_required_is_denied_with_statustext(harness, command, params, what):
    c = harness.client("api")
    c.send(command_long(command=command, params=params))
    assert _ack(harness, c, command).result == M.MAV_RESULT_DENIED
    st = harness.wait(c, "STATUSTEXT")
    assert what in st.text and "NaN" in st.text
    assert harness.backend.calls == []


def test_unsupported_command(harness):
    c = harness.client("api")
    c.send(command_long(command=M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, params=(1,)))
    assert _ack(harness, c, 246).result == M.MAV_RESULT_UNSUPPORTED


@pytest.mark.parametrize(
    "p1, main, sub, mode",
    [
        (129, 4, 3, FlightMode.AUTO_LOITER),  # MAVSDK hold, armed (1|128)
        (1, 4, 5, FlightMode.AUTO_RTL),
        (1, 4, 2, FlightMode.AUTO_TAKEOFF),
        (1, 4, 6, FlightMode.AUTO_LAND),
        (1, 4, 4, FlightMode.AUTO_MISSION),
        (1, 6, 0, FlightMode.OFFBOARD),
        (1, 1, 0, FlightMode.MANUAL),
        (81, 3, 0, FlightMode.POSCTL),  # pymavlink px4_map
        (29, 4, 0, FlightMode.AUTO_MISSION),  # AUTO with sub 0 = Mission
    ],
)
def test_do_set_mode_px4_encoding(harness, p1, main, sub, mode):
    c = harness.client("api")
    c.send(command_long(command=M.MAV_CMD_DO_SET_MODE, params=(p1, main, sub)))
    assert _ack(harness, c, 176).result == M.MAV_RESULT_ACCEPTED
    assert harness.backend.calls == [("set_mode", (mode,), {})]


def test_do_set_mode_unknown_or_without_custom_flag(harness):
    c = harness.client("api")
    c.send(command_long(command=176, params=(1, 9, 0)))
    assert _ack(harness, c, 176).result == M.MAV_RESULT_UNSUPPORTED
    c.send(command_long(command=176, params=(0, 4, 4)))
    assert _ack(harness, c, 176).result == M.MAV_RESULT_UNSUPPORTED
    assert harness.backend.calls == []


def test_set_mode_message_is_acked_as_do_set_mode(harness):
    c = harness.client("gcs", sysid=255, compid=230)
    c.send(M.MAVLink_set_mode_message(1, 1, FlightMode.AUTO_RTL.custom_mode))
    ack = _ack(harness, c, 176)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    assert harness.backend.mode is FlightMode.AUTO_RTL


def test_takeoff_params_px4_semantics(harness):
    c = harness.client("api")
    c.send(command_long(command=22, params=(NAN,) * 7))  # MAVSDK: all NaN
    _ack(harness, c, 22)
    c.send(command_long(command=22, params=(-1, 0, 0, 0.5, 47.1, 8.2, 500.0)))  # QGC: p7 AMSL
    _ack(harness, c, 22)
    assert harness.backend.calls[0] == (
        "takeoff",
        (),
        dict(altitude_amsl_m=None, yaw_rad=None, lat_deg=None, lon_deg=None),
    )
    assert harness.backend.calls[1] == (
        "takeoff",
        (),
        dict(altitude_amsl_m=500.0, yaw_rad=0.5, lat_deg=pytest.approx(47.1), lon_deg=pytest.approx(8.2)),
    )


def test_land_rtl_mission_start(harness):
    c = harness.client("api")
    c.send(command_long(command=M.MAV_CMD_NAV_LAND, params=(NAN,) * 7))
    assert _ack(harness, c, 21).result == M.MAV_RESULT_ACCEPTED
    c.send(command_long(command=M.MAV_CMD_NAV_RETURN_TO_LAUNCH))
    assert _ack(harness, c, 20).result == M.MAV_RESULT_ACCEPTED
    c.send(command_long(command=M.MAV_CMD_MISSION_START, params=(0, 0)))
    assert _ack(harness, c, 300).result == M.MAV_RESULT_DENIED  # no mission
    assert [n for n, *_ in harness.backend.calls] == ["land", "return_to_launch", "start_mission"]


def test_reposition_command_int_frames_and_flags(harness):
    c = harness.client("api")
    # MAVSDK goto_location: COMMAND_INT, frame 0 [E], param2 = 1, z AMSL
    c.send(
        M.MAVLink_command_int_message(
            1, 1, 0, M.MAV_CMD_DO_REPOSITION, 0, 0, -1, 1, 0, 0.25, 473977420, 85455940, 510.0
        )
    )
    assert _ack(harness, c, 192).result == M.MAV_RESULT_ACCEPTED
    name, args, kw = harness.backend.calls[-1]
    assert name == "reposition" and args == (pytest.approx(47.397742), pytest.approx(8.545594), 510.0)
    assert kw == {"yaw_rad": 0.25, "ground_speed_m_s": None}
    # relative-altitude frame: z + home altitude (488 m)
    c.send(M.MAVLink_command_int_message(1, 1, 6, 192, 0, 0, 3.0, 1, 0, NAN, 473977420, 85455940, 20.0))
    _ack(harness, c, 192)
    assert harness.backend.calls[-1][1][2] == pytest.approx(508.0)
    assert harness.backend.calls[-1][2]["ground_speed_m_s"] == 3.0
    # without CHANGE_MODE (param2 = 0) -> UNSUPPORTED; a local frame -> UNSUPPORTED
    c.send(command_long(command=192, params=(-1, 0, 0, NAN, NAN, NAN, NAN)))
    assert _ack(harness, c, 192).result == M.MAV_RESULT_UNSUPPORTED
    c.send(M.MAVLink_command_int_message(1, 1, 1, 192, 0, 0, -1, 1, 0, NAN, 0, 0, 5.0))
    assert _ack(harness, c, 192).result == M.MAV_RESULT_UNSUPPORTED
    assert len(harness.backend.calls) == 2


def test_change_speed_and_set_mission_current(harness):
    c = harness.client("api")
    c.send(command_long(command=178, params=(1, 7.5, -1)))
    _ack(harness, c, 178)
    c.send(command_long(command=178, params=(1, -2, -1)))  # -2: back to MPC_XY_CRUISE
    _ack(harness, c, 178)
    c.send(command_long(command=178, params=(1, -1, -1)))  # -1: no change
    assert _ack(harness, c, 178).result == M.MAV_RESULT_ACCEPTED
    assert harness.backend.calls == [("change_speed", (7.5,), {}), ("change_speed", (5.0,), {})]
    c.send(command_long(command=M.MAV_CMD_DO_SET_MISSION_CURRENT, params=(0,)))
    assert _ack(harness, c, 224).result == M.MAV_RESULT_ACCEPTED


def test_camera_commands_reach_vehicle_and_camera_component_acks(harness):
    c = harness.client("api")
    c.send(command_long(command=M.MAV_CMD_DO_SET_CAM_TRIGG_DIST, params=(12.0, 0, 1)))
    assert _ack(harness, c, 206).result == M.MAV_RESULT_ACCEPTED
    c.send(command_long(command=M.MAV_CMD_DO_DIGICAM_CONTROL, params=(0, 0, 0, 0, 1)))
    assert _ack(harness, c, 203).result == M.MAV_RESULT_ACCEPTED
    # MAVSDK take_photo to the camera component 100
    c.send(command_long(client_target=(1, 100), command=M.MAV_CMD_IMAGE_START_CAPTURE, params=(0, 0, 1, 1)))
    ack = _ack(harness, c, 2000)
    assert ack.get_srcComponent() == 100 and ack.result == M.MAV_RESULT_ACCEPTED
    cmds = [args[0] for name, args, _ in harness.backend.calls]
    assert cmds == [206, 203, 2000]
    # the camera is not an autopilot
    c.send(command_long(client_target=(1, 100), command=400, params=(1,)))
    assert _ack(harness, c, 400).result == M.MAV_RESULT_UNSUPPORTED


def test_camera_component_information_and_images(harness):
    c = harness.client("api")
    for msgid, reply in (
        (259, "CAMERA_INFORMATION"),
        (260, "CAMERA_SETTINGS"),
        (261, "STORAGE_INFORMATION"),
        (262, "CAMERA_CAPTURE_STATUS"),
    ):
        c.send(command_long(client_target=(1, 100), command=512, params=(msgid,)))
        assert _ack(harness, c, 512).get_srcComponent() == 100
        m = harness.wait(c, reply)
        assert m.get_srcComponent() == 100
        if reply == "CAMERA_INFORMATION":
            assert m.flags & M.CAMERA_CAP_FLAGS_CAPTURE_IMAGE and m.resolution_h == 5184  # the HERO9
    from flightcore.api.vehicle import VehicleEvent

    harness.backend.events += [
        VehicleEvent("camera_trigger", {"seq": 0, "time_usec": 1234}),
        VehicleEvent(
            "camera_image_captured",
            {
                "index": 0,
                "lat_deg": 47.1,
                "lon_deg": 8.2,
                "alt_amsl_m": 520.5,
                "relative_alt_m": 32.5,
                "time_usec": 1234,
                "quaternion": (1, 0, 0, 0),
                "file_url": "img0.jpg",
            },
        ),
    ]
    trig = harness.wait(c, "CAMERA_TRIGGER")
    assert trig.seq == 0 and trig.get_srcComponent() == 1
    img = harness.wait(c, "CAMERA_IMAGE_CAPTURED")
    assert img.get_srcComponent() == 100 and img.image_index == 0 and img.capture_result == 1
    assert (img.lat, img.lon, img.alt, img.relative_alt) == (471000000, 82000000, 520500, 32500)
    # MAVSDK re-requests a missed image by index
    c.send(command_long(client_target=(1, 100), command=512, params=(263, 0)))
    assert _ack(harness, c, 512).result == M.MAV_RESULT_ACCEPTED
    assert harness.wait(c, "CAMERA_IMAGE_CAPTURED").file_url == "img0.jpg"
    c.send(command_long(client_target=(1, 100), command=512, params=(263, 5)))
    assert _ack(harness, c, 512).result == M.MAV_RESULT_UNSUPPORTED


def test_events_statustext_chunks_and_item_reached(harness):
    from flightcore.api.vehicle import VehicleEvent

    c = harness.client("gcs")
    c.send(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
    long_text = "Failsafe: GCS connection lost, returning to launch at RTL_RETURN_ALT 60 m"
    harness.backend.events += [
        VehicleEvent("statustext", {"severity": 2, "text": long_text}),
        VehicleEvent("mission_item_reached", {"seq": 3}),
        VehicleEvent("nonsense", {}),
    ]
    got = harness.collect(c, 5)
    texts = [m for m in got if m.get_type() == "STATUSTEXT"]
    assert len(texts) == 2 and texts[0].id == texts[1].id != 0 and [t.chunk_seq for t in texts] == [0, 1]
    assert (texts[0].text + texts[1].text) == long_text and texts[0].severity == 2
    assert [m.seq for m in got if m.get_type() == "MISSION_ITEM_REACHED"] == [3]


def test_ping_and_timesync(harness):
    c = harness.client("api")
    c.send(M.MAVLink_ping_message(123456, 7, 0, 0))
    p = harness.wait(c, "PING")
    assert (p.time_usec, p.seq, p.target_system, p.target_component) == (123456, 7, 245, 190)
    c.send(M.MAVLink_timesync_message(0, 999))
    ts = harness.wait(c, "TIMESYNC")
    assert ts.ts1 == 999 and ts.tc1 > 0


def test_mavftp_is_nakked(harness):
    import struct

    c = harness.client("gcs", sysid=255, compid=230)
    req = struct.pack("<HBBBBBBI", 5, 0, 4, 0, 0, 0, 0, 0) + b"@PARAM/param.pck"
    c.send(M.MAVLink_file_transfer_protocol_message(0, 1, 1, list(req.ljust(251, b"\0"))))
    ftp = harness.wait(c, "FILE_TRANSFER_PROTOCOL")
    seq, session, opcode, size, req_opcode = struct.unpack_from("<HBBBB", bytes(ftp.payload))
    assert (seq, opcode, size, req_opcode, ftp.payload[12]) == (6, 129, 1, 4, 10)
    assert (ftp.target_system, ftp.target_component) == (255, 230)


def test_backend_exception_becomes_failed_ack(harness):
    def boom(force=False):
        raise RuntimeError("kaboom")

    harness.backend.arm = boom
    c = harness.client("api")
    c.send(command_long(command=400, params=(1,)))
    assert _ack(harness, c, 400).result == M.MAV_RESULT_FAILED
    assert "kaboom" in harness.wait(c, "STATUSTEXT").text


def test_set_mission_current_command_announces_mission_current(harness):
    c = harness.client("api")
    harness.backend.items = tuple(range(5))  # any 5 items: the fake only counts them
    c.send(command_long(command=M.MAV_CMD_DO_SET_MISSION_CURRENT, params=(3,)))
    got = harness.collect(c, 1)
    types = [m.get_type() for m in got]
    assert types.index("COMMAND_ACK") < types.index("MISSION_CURRENT")
    assert next(m.seq for m in got if m.get_type() == "MISSION_CURRENT") == 3


def test_second_instance_system_id():
    from mavlink_bridge.server import VehicleServer

    from .fake_backend import FakeBackend
    from .mavlink_harness import Harness, make_links

    backend = FakeBackend()
    h = Harness(VehicleServer(backend, make_links(), system_id=2).open(), backend)
    try:
        c = h.client("api")
        c.send(command_long(client_target=(1, 1), command=400, params=(1,)))  # not us any more
        c.send(command_long(client_target=(2, 1), command=400, params=(0,)))
        ack = h.wait(c, "COMMAND_ACK")
        assert ack.get_srcSystem() == 2 and [n for n, *_ in backend.calls] == ["disarm"]
        assert h.wait(c, "HEARTBEAT").get_srcSystem() == 2
    finally:
        h.close()


def test_retry_after_effect_undone_or_after_refusal_is_executed_again(harness):
    c = harness.client("api")
    c.send(command_long(command=400, params=(1,)))
    _ack(harness, c, 400)
    harness.backend.armed = False  # the vehicle auto-disarmed: an identical arm is not a no-op
    c.send(command_long(command=400, params=(1,)))
    _ack(harness, c, 400)
    assert [n for n, *_ in harness.backend.calls] == ["arm", "arm"] and harness.backend.armed
    harness.backend.refuse_commands.add("set_mode")
    c.send(command_long(command=176, params=(1, 6, 0)))
    assert _ack(harness, c, 176).result == M.MAV_RESULT_TEMPORARILY_REJECTED
    harness.backend.refuse_commands.clear()  # e.g. the offboard setpoint stream has started
    c.send(command_long(command=176, params=(1, 6, 0)))
    assert _ack(harness, c, 176).result == M.MAV_RESULT_ACCEPTED
    assert harness.backend.mode is FlightMode.OFFBOARD


def test_exactly_one_ack_even_when_a_request_handler_breaks(harness, monkeypatch):
    def broken(*a, **k):
        raise KeyError("broken")

    monkeypatch.setattr(harness.server, "request_message", broken)
    c = harness.client("api")
    c.send(command_long(command=512, params=(148,)))
    acks = [m for m in harness.collect(c, 5) if m.get_type() == "COMMAND_ACK"]
    assert [a.result for a in acks] == [M.MAV_RESULT_FAILED]
    assert harness.server.counters()["handler_errors"] == 1
