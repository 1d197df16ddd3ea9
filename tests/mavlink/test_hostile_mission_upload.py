"""Issue 16 findings 5, 6 and 8: hostile but well-formed mission uploads, against the real
Commander (not the fake backend), so the answer is the vehicle's.

Sources: MAVLink mission protocol (https://mavlink.io/en/services/mission.html, "Upload a
Mission to the Vehicle": the vehicle answers every upload with one MISSION_ACK, an error type if
it cannot accept it, and keeps the old mission; MAV_MISSION_RESULT names the bad field, e.g.
MAV_MISSION_INVALID_PARAM5_X); PX4 `navigator/MissionFeasibility` MIS_DIST_1WP / MIS_DIST_WPS.
"""
from __future__ import annotations

import math

import pytest
from mavlink_harness import Harness, make_links
from pymavlink.dialects.v20 import common as mavlink

from flightcore.commander import Commander
from flightcore.params import VehicleParams
from flightcore.types import VehicleState
from mavlink_bridge.server import VehicleServer

M = mavlink
HOME = (47.397742, 8.545594, 488.0)
REL = M.MAV_FRAME_GLOBAL_RELATIVE_ALT
NAN, INF = math.nan, math.inf


@pytest.fixture
def vehicle():
    cmd = Commander(VehicleParams(), *HOME)
    cmd.update(0.0, VehicleState.at_rest(t_s=0.0))
    h = Harness(VehicleServer(cmd, make_links()).open(), cmd)
    yield h
    h.close()


def _wait_any(h, c, types, steps=300):
    """The next message of `types` addressed to `c` (a link sends to every peer; a GCS filters by
    target, as MAVSDK and QGC do)."""
    for _ in range(steps):
        for m in c.inbox:
            if m.get_type() in types and getattr(m, "target_system", c.mav.srcSystem) == c.mav.srcSystem:
                c.inbox.remove(m)
                return m
        h.step(1)
    return None


def legacy_upload(h, c, items):
    """Send `items` ((frame, command, p1..p4, x, y, z) tuples) as legacy MISSION_ITEM; the ACK."""
    c.send(M.MAVLink_mission_count_message(1, 1, len(items), 0))
    while True:
        got = _wait_any(h, c, ("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"))
        assert got is not None, "no MISSION_ACK: the uploader got no definite answer"
        if got.get_type() == "MISSION_ACK":
            return got
        frame, command, p1, p2, p3, p4, x, y, z = items[got.seq]
        c.send(M.MAVLink_mission_item_message(1, 1, got.seq, frame, command, int(got.seq == 0), 1,
                                              p1, p2, p3, p4, x, y, z, 0))


def wp(lat=HOME[0], lon=HOME[1], z=10.0, command=16):
    return (REL, command, 0.0, 0.0, 0.0, NAN, lat, lon, z)


def _texts(c):
    return [bytes(m.text).decode(errors="replace") if isinstance(m.text, bytes) else m.text
            for m in c.inbox if m.get_type() == "STATUSTEXT"]


def test_f05_legacy_mission_item_with_nan_latitude_is_refused(vehicle):
    """Finding 5: a legacy MISSION_ITEM (float x/y) whose latitude is NaN must not be stored as
    latitude 0 deg (1,150 km from home): MISSION_ACK MAV_MISSION_INVALID_PARAM5_X, old mission kept."""
    c = vehicle.client("gcs", sysid=255, compid=190)
    assert legacy_upload(vehicle, c, [wp()]).type == M.MAV_MISSION_ACCEPTED
    ack = legacy_upload(vehicle, c, [wp(lat=NAN)])
    assert ack.type == M.MAV_MISSION_INVALID_PARAM5_X
    kept = vehicle.backend.mission()
    assert len(kept) == 1 and abs(kept[0].x - HOME[0] * 1e7) < 100  # (float32 latitude)


def test_f06_waypoint_1112_km_away_is_refused_at_upload(vehicle):
    """Finding 6: a waypoint 10 deg of latitude (1,112 km) from home is refused at upload with the
    distance in the reason (PX4 MissionFeasibility: "First waypoint too far away"), not accepted
    and silently cut to 50 km in flight."""
    c = vehicle.client("gcs", sysid=255, compid=190)
    ack = legacy_upload(vehicle, c, [wp(lat=HOME[0] + 10.0)])
    assert ack.type != M.MAV_MISSION_ACCEPTED
    vehicle.step(5)
    assert any("too far" in t and "km" in t for t in _texts(c)), _texts(c)
    assert len(vehicle.backend.mission()) == 0


def _acks(c):
    return [m for m in c.inbox if m.get_type() == "MISSION_ACK"]


def test_f08_interleaved_upload_every_uploader_gets_a_definite_answer(vehicle):
    """Finding 8: GCS B sends MISSION_COUNT on the same link while GCS A's upload is in progress.
    PX4 (`mavlink_mission.cpp handle_mission_count`, "WPM: REJ. CMD: Busy") answers the busy case
    with MISSION_ACK MAV_MISSION_ERROR and carries on with the transfer it has; so A's upload
    completes with ACCEPTED and B gets a definite ERROR ACK (never silence)."""
    a = vehicle.client("gcs", sysid=255, compid=190)
    b = vehicle.client("gcs", sysid=254, compid=190)
    a.send(M.MAVLink_mission_count_message(1, 1, 2, 0))
    req = _wait_any(vehicle, a, ("MISSION_REQUEST_INT",))
    frame, command, p1, p2, p3, p4, x, y, z = wp()
    a.send(M.MAVLink_mission_item_int_message(1, 1, 0, frame, command, 1, 1, p1, p2, p3, p4,
                                              round(x * 1e7), round(y * 1e7), z, 0))
    req = _wait_any(vehicle, a, ("MISSION_REQUEST_INT",))
    assert req.seq == 1
    b.send(M.MAVLink_mission_count_message(1, 1, 3, 0))  # B barges in
    vehicle.step(5)
    b_ack = _wait_any(vehicle, b, ("MISSION_ACK",), steps=50)
    assert b_ack is not None and b_ack.type == M.MAV_MISSION_ERROR
    a.send(M.MAVLink_mission_item_int_message(1, 1, 1, frame, command, 0, 1, p1, p2, p3, p4,
                                              round(x * 1e7), round(y * 1e7) + 100, z, 0))
    a_ack = _wait_any(vehicle, a, ("MISSION_ACK",), steps=50)
    assert a_ack is not None and a_ack.type == M.MAV_MISSION_ACCEPTED
    assert len(vehicle.backend.mission()) == 2
