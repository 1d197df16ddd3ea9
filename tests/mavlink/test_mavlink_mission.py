"""The mission protocol (docs/references.md P4): upload (INT and legacy), download round trip, clear,
set current, fence/rally empty, refusal via check_mission, retries and timeouts."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as mavlink

from flightcore.api.vehicle import MissionItem
from mavlink_bridge.mission import item_from_message

M = mavlink
NAN = math.nan


def mavsdk_like_items(n=4):
    """What MAVSDK's Mission plugin makes of n waypoints with speed set: WAYPOINT (frame 6)
    + DO_CHANGE_SPEED (frame 2) pairs; NaN yaw, as MAVSDK sends [E]."""
    items, seq = [], 0
    for i in range(n):
        items.append(
            MissionItem(
                seq,
                6,
                16,
                1 if seq == 0 else 0,
                1,
                0.0,
                1.0,
                0.0,
                NAN,
                473977420 + 100 * i,
                85455940 + 70 * i,
                10.0 + i,
            )
        )
        seq += 1
        items.append(MissionItem(seq, 2, 178, 0, 1, 1.0, 5.0, -1.0, 0.0, 0, 0, NAN))
        seq += 1
    return items


def _int_msg(item, target=(1, 1)):
    return M.MAVLink_mission_item_int_message(
        target[0],
        target[1],
        item.seq,
        item.frame,
        item.command,
        item.current,
        item.autocontinue,
        item.param1,
        item.param2,
        item.param3,
        item.param4,
        item.x,
        item.y,
        item.z,
        item.mission_type,
    )


def upload(harness, c, items, legacy=False):
    c.send(M.MAVLink_mission_count_message(1, 1, len(items), 0))
    while True:
        got = _next_of(harness, c, ("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"))
        if got.get_type() == "MISSION_ACK":
            return got
        assert (got.target_system, got.target_component) == (c.mav.srcSystem, c.mav.srcComponent)
        if legacy and got.get_type() == "MISSION_REQUEST_INT":
            # an old GCS: refuse INT requests, the vehicle falls back to MISSION_REQUEST
            c.send(M.MAVLink_mission_ack_message(1, 1, M.MAV_MISSION_UNSUPPORTED, 0))
            continue
        it = items[got.seq]
        if legacy:
            c.send(
                M.MAVLink_mission_item_message(
                    1,
                    1,
                    it.seq,
                    it.frame,
                    it.command,
                    it.current,
                    it.autocontinue,
                    it.param1,
                    it.param2,
                    it.param3,
                    it.param4,
                    it.x,
                    it.y,
                    it.z,
                    0,
                )
            )
        else:
            c.send(_int_msg(it))


def _next_of(harness, c, types, max_steps=200):
    for _ in range(max_steps):
        for m in c.inbox:
            if m.get_type() in types:
                c.inbox.remove(m)
                return m
        harness.step(1)
    raise AssertionError(f"none of {types}")


def download(harness, c, mission_type=0, use_int=True):
    c.send(M.MAVLink_mission_request_list_message(1, 1, mission_type))
    cnt = _next_of(harness, c, ("MISSION_COUNT",))
    assert cnt.mission_type == mission_type
    out = []
    for seq in range(cnt.count):
        cls = M.MAVLink_mission_request_int_message if use_int else M.MAVLink_mission_request_message
        c.send(cls(1, 1, seq, mission_type))
        out.append(_next_of(harness, c, ("MISSION_ITEM_INT" if use_int else "MISSION_ITEM",)))
    c.send(M.MAVLink_mission_ack_message(1, 1, 0, mission_type))
    return out


def _same(a: MissionItem, b: MissionItem) -> bool:
    fa = [getattr(a, f) for f in MissionItem.__slots__]
    fb = [getattr(b, f) for f in MissionItem.__slots__]
    return all((isinstance(x, float) and math.isnan(x) and math.isnan(y)) or x == y for x, y in zip(fa, fb))


def test_upload_download_round_trip_equal(harness):
    c = harness.client("api")
    items = mavsdk_like_items(4)
    ack = upload(harness, c, items)
    assert ack.type == M.MAV_MISSION_ACCEPTED and ack.mission_type == 0
    assert all(_same(a, b) for a, b in zip(harness.backend.items, items)) and len(harness.backend.items) == 8
    mc = harness.wait(c, "MISSION_CURRENT", lambda m: m.mission_state != 1)
    assert mc.seq == 0 and mc.mission_state == 2 and mc.total == 8  # NOT_STARTED after upload
    back = [item_from_message(m) for m in download(harness, c)]
    assert len(back) == 8 and all(_same(a, b) for a, b in zip(back, items))


def test_legacy_float_items_round_trip(harness):
    c = harness.client("gcs", sysid=255, compid=190)
    # legacy MISSION_ITEM carries degrees as float32: use float32-exact values
    import struct

    def f32(v: float) -> float:
        return struct.unpack("<f", struct.pack("<f", v))[0]

    lat, lon = f32(47.3977419), f32(8.5455938)
    legacy = [
        MissionItem(0, 3, 22, 1, 1, 0, 0, 0, NAN, lat, lon, 10.0),
        MissionItem(1, 3, 16, 0, 1, 2, 1, 0, 0, f32(lat + 1e-4), lon, 12.0),
        MissionItem(2, 1, 16, 0, 1, 0, 0, 0, 0, 12.5, -3.25, -5.0),  # local NED metres
        MissionItem(3, 3, 21, 0, 1, 0, 0, 0, NAN, lat, lon, 0.0),
    ]
    ack = upload(harness, c, legacy, legacy=True)
    assert ack.type == M.MAV_MISSION_ACCEPTED
    stored = harness.backend.items
    assert stored[0].x == round(lat * 1e7) and stored[2].x == 125000 and stored[2].y == -32500
    back = download(harness, c, use_int=False)
    for b, orig in zip(back, legacy):
        assert (b.x, b.y, b.z, b.command, b.frame) == (orig.x, orig.y, orig.z, orig.command, orig.frame)


def test_count_zero_clears_and_clear_all(harness):
    c = harness.client("api")
    upload(harness, c, mavsdk_like_items(1))
    assert harness.backend.items
    c.send(M.MAVLink_mission_clear_all_message(1, 1, 0))
    ack = _next_of(harness, c, ("MISSION_ACK",))
    assert ack.type == M.MAV_MISSION_ACCEPTED and harness.backend.items == ()
    upload(harness, c, mavsdk_like_items(1))
    ack = upload(harness, c, [])
    assert ack.type == M.MAV_MISSION_ACCEPTED and harness.backend.items == ()
    assert download(harness, c) == []


@pytest.mark.parametrize("mtype", [M.MAV_MISSION_TYPE_FENCE, M.MAV_MISSION_TYPE_RALLY])
def test_fence_and_rally_are_empty(harness, mtype):
    c = harness.client("gcs")
    assert download(harness, c, mtype) == []
    c.send(M.MAVLink_mission_count_message(1, 1, 0, mtype))
    ack = _next_of(harness, c, ("MISSION_ACK",))
    assert ack.type == M.MAV_MISSION_ACCEPTED and ack.mission_type == mtype
    c.send(M.MAVLink_mission_count_message(1, 1, 3, mtype))
    assert _next_of(harness, c, ("MISSION_ACK",)).type == M.MAV_MISSION_UNSUPPORTED
    c.send(M.MAVLink_mission_clear_all_message(1, 1, mtype))
    assert _next_of(harness, c, ("MISSION_ACK",)).type == M.MAV_MISSION_ACCEPTED


def test_unsupported_item_refused_at_upload_old_mission_kept(harness):
    c = harness.client("api")
    good = mavsdk_like_items(2)
    upload(harness, c, good)
    bad = mavsdk_like_items(1) + [MissionItem(2, 2, M.MAV_CMD_DO_VTOL_TRANSITION, 0, 1, 3)]
    ack = upload(harness, c, bad)
    assert ack.type == M.MAV_MISSION_UNSUPPORTED
    assert "VTOL" in harness.wait(c, "STATUSTEXT").text
    assert len(harness.backend.items) == 4


def test_lost_items_are_requested_again_then_timeout(harness):
    c = harness.client("api")
    c.send(M.MAVLink_mission_count_message(1, 1, 2, 0))
    first = _next_of(harness, c, ("MISSION_REQUEST_INT",))
    assert first.seq == 0
    harness.step(110)  # 1.1 s without the item: asked again
    again = _next_of(harness, c, ("MISSION_REQUEST_INT",))
    assert again.seq == 0
    harness.step(600)  # 5 retries exhausted
    assert "timed out" in _next_of(harness, c, ("STATUSTEXT",)).text
    assert harness.server.counters()["mission"]["uploads_timed_out"] == 1
    assert harness.backend.items == ()


def test_duplicate_item_and_lost_ack(harness):
    c = harness.client("api")
    items = mavsdk_like_items(1)
    c.send(M.MAVLink_mission_count_message(1, 1, 2, 0))
    _next_of(harness, c, ("MISSION_REQUEST_INT",))
    c.send(_int_msg(items[0]))
    c.send(_int_msg(items[0]))  # duplicate: vehicle asks for seq 1 again
    harness.step(3)
    reqs = [m.seq for m in c.inbox if m.get_type() == "MISSION_REQUEST_INT"]
    assert reqs == [1, 1]
    c.inbox.clear()
    c.send(_int_msg(items[1]))
    assert _next_of(harness, c, ("MISSION_ACK",)).type == 0
    c.send(_int_msg(items[1]))  # the GCS did not get our ACK: the same ACK again
    assert _next_of(harness, c, ("MISSION_ACK",)).type == 0
    assert [n for n, *_ in harness.backend.calls].count("check_mission") == 1


def test_resent_count_restarts_request(harness):
    c = harness.client("api")
    c.send(M.MAVLink_mission_count_message(1, 1, 2, 0))
    c.send(M.MAVLink_mission_count_message(1, 1, 2, 0))
    harness.step(2)
    assert [m.seq for m in c.inbox if m.get_type() == "MISSION_REQUEST_INT"] == [0, 0]


def test_set_current_message_and_invalid_download_seq(harness):
    c = harness.client("api")
    upload(harness, c, mavsdk_like_items(2))
    c.inbox.clear()
    c.send(M.MAVLink_mission_set_current_message(1, 1, 2))
    mc = harness.wait(c, "MISSION_CURRENT", lambda m: m.seq == 2)
    assert mc.total == 4
    c.send(M.MAVLink_mission_set_current_message(1, 1, 99))
    assert "99" in harness.wait(c, "STATUSTEXT").text
    c.send(M.MAVLink_mission_request_int_message(1, 1, 17, 0))
    assert _next_of(harness, c, ("MISSION_ACK",)).type == M.MAV_MISSION_INVALID_SEQUENCE


def test_mission_current_sent_on_change_with_state(harness):
    c = harness.client("api")
    upload(harness, c, mavsdk_like_items(2))
    c.inbox.clear()
    harness.backend.mission_seq, harness.backend.mission_state = 3, 5  # COMPLETE
    mc = harness.wait(c, "MISSION_CURRENT", lambda m: m.seq == 3, max_steps=2)
    assert mc.mission_state == 5 and mc._msgbuf[0] == 0xFD
