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
from pymavlink.dialects.v20 import common as mavlink

from flightcore.commander import Commander
from flightcore.params import VehicleParams
from flightcore.types import VehicleState
from mavlink_bridge.server import VehicleServer

from .mavlink_harness import Harness, make_links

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
        c.send(
            M.MAVLink_mission_item_message(
                1, 1, got.seq, frame, command, int(got.seq == 0), 1, p1, p2, p3, p4, x, y, z, 0
            )
        )


def wp(lat=HOME[0], lon=HOME[1], z=10.0, command=16):
    return (REL, command, 0.0, 0.0, 0.0, NAN, lat, lon, z)


def _texts(c):
    return [
        bytes(m.text).decode(errors="replace") if isinstance(m.text, bytes) else m.text
        for m in c.inbox
        if m.get_type() == "STATUSTEXT"
    ]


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
    a.send(
        M.MAVLink_mission_item_int_message(
            1, 1, 0, frame, command, 1, 1, p1, p2, p3, p4, round(x * 1e7), round(y * 1e7), z, 0
        )
    )
    req = _wait_any(vehicle, a, ("MISSION_REQUEST_INT",))
    assert req.seq == 1
    b.send(M.MAVLink_mission_count_message(1, 1, 3, 0))  # B barges in
    vehicle.step(5)
    b_ack = _wait_any(vehicle, b, ("MISSION_ACK",), steps=50)
    assert b_ack is not None and b_ack.type == M.MAV_MISSION_ERROR
    a.send(
        M.MAVLink_mission_item_int_message(
            1, 1, 1, frame, command, 0, 1, p1, p2, p3, p4, round(x * 1e7), round(y * 1e7) + 100, z, 0
        )
    )
    a_ack = _wait_any(vehicle, a, ("MISSION_ACK",), steps=50)
    assert a_ack is not None and a_ack.type == M.MAV_MISSION_ACCEPTED
    assert len(vehicle.backend.mission()) == 2


# --- the rest of the classes: other fields with NaN/inf, other far items, other interleavings --------
_FIELDS = {"x": 6, "y": 7, "z": 8, "p1": 2, "p2": 3, "p4": 5}


@pytest.mark.parametrize("value", [NAN, INF, -INF], ids=["nan", "inf", "-inf"])
@pytest.mark.parametrize("field", sorted(_FIELDS))
def test_hostile_legacy_item_fields_never_stored_silently_changed(vehicle, field, value):
    """Same sources as finding 5: every upload gets one MISSION_ACK; an accepted item keeps the
    position it was sent with (none turned into latitude/longitude 0) and lies within 50 km."""
    c = vehicle.client("gcs", sysid=255, compid=190)
    item = list(wp(lat=HOME[0] + 0.001, lon=HOME[1] + 0.001))
    item[_FIELDS[field]] = value
    ack = legacy_upload(vehicle, c, [tuple(item)])
    stored = vehicle.backend.mission()
    if ack.type == M.MAV_MISSION_ACCEPTED:
        it = stored[0]
        assert abs(it.x / 1e7 - (HOME[0] + 0.001)) < 1e-5 and abs(it.y / 1e7 - (HOME[1] + 0.001)) < 1e-5
    else:
        assert len(stored) == 0


_D = 1 / 111_320  # degrees of latitude per metre


@pytest.mark.parametrize(
    "name,items,accepted",
    [
        ("first_wp_11km", [wp(lat=HOME[0] + 11_000 * _D)], False),
        ("first_wp_9km", [wp(lat=HOME[0] + 9_000 * _D)], True),
        ("wp_60km", [wp(lat=HOME[0] + 60_000 * _D)], False),
        ("north_pole", [wp(lat=89.9)], False),
        ("gap_12km_near_home", [wp(lat=HOME[0] + 6_000 * _D), wp(lat=HOME[0] - 6_000 * _D)], False),
        ("land_far", [wp(), wp(lat=HOME[0] + 20_000 * _D, command=21)], False),
        ("takeoff_far", [wp(lat=HOME[0] + 20_000 * _D, command=22)], False),
        (
            "loiter_time_far",
            [wp(), (REL, 19, 5.0, 0.0, 0.0, NAN, HOME[0] + 20_000 * _D, HOME[1], 10.0)],
            False,
        ),
    ],
)
def test_hostile_far_items_refused_at_upload(vehicle, name, items, accepted):
    """Same sources as finding 6 (PX4 MIS_DIST_1WP / MIS_DIST_WPS, the 50 km command limit)."""
    c = vehicle.client("gcs", sysid=255, compid=190)
    ack = legacy_upload(vehicle, c, items)
    assert (ack.type == M.MAV_MISSION_ACCEPTED) is accepted
    assert len(vehicle.backend.mission()) == (len(items) if accepted else 0)


def _int_item(seq, lat=HOME[0], lon=HOME[1]):
    frame, command, p1, p2, p3, p4, _, _, z = wp()
    return M.MAVLink_mission_item_int_message(
        1, 1, seq, frame, command, int(seq == 0), 1, p1, p2, p3, p4, round(lat * 1e7), round(lon * 1e7), z, 0
    )


@pytest.mark.parametrize(
    "intrusion",
    [
        "count_before_any_item",
        "count_mid_upload",
        "item_without_count",
        "cancel_ack",
        "clear_all",
        "count_on_other_link",
    ],
)
def test_hostile_second_gcs_never_costs_the_first_its_answer(vehicle, intrusion):
    """Same source as finding 8: whatever B does while A uploads, A's upload ends with one ACCEPTED
    and its mission stored; B, if it started an upload, gets a definite ACK too."""
    a = vehicle.client("gcs", sysid=255, compid=190)
    b = vehicle.client("api" if intrusion == "count_on_other_link" else "gcs", sysid=254, compid=190)
    a.send(M.MAVLink_mission_count_message(1, 1, 3, 0))
    assert _wait_any(vehicle, a, ("MISSION_REQUEST_INT",)).seq == 0
    if intrusion != "count_before_any_item":
        a.send(_int_item(0))
        assert _wait_any(vehicle, a, ("MISSION_REQUEST_INT",)).seq == 1
    b_uploads = intrusion in ("count_before_any_item", "count_mid_upload", "count_on_other_link")
    b.send(
        {
            "item_without_count": _int_item(1, lon=HOME[1] + 0.01),
            "cancel_ack": M.MAVLink_mission_ack_message(1, 1, M.MAV_MISSION_OPERATION_CANCELLED, 0),
            "clear_all": M.MAVLink_mission_clear_all_message(1, 1, 0),
        }.get(intrusion, M.MAVLink_mission_count_message(1, 1, 1, 0))
    )
    vehicle.step(3)
    if b_uploads:
        got = _wait_any(vehicle, b, ("MISSION_ACK", "MISSION_REQUEST_INT"), steps=50)
        assert got is not None, "B got no answer"
        if got.get_type() == "MISSION_REQUEST_INT":  # B's own upload on its own link proceeds
            b.send(_int_item(0, lon=HOME[1] + 0.002))
            assert _wait_any(vehicle, b, ("MISSION_ACK",), steps=50) is not None
    for seq in range(0 if intrusion == "count_before_any_item" else 1, 3):
        a.send(_int_item(seq, lon=HOME[1] + 0.0001 * seq))
        got = _wait_any(vehicle, a, ("MISSION_REQUEST_INT", "MISSION_ACK"), steps=50)
        assert got is not None
    assert got.get_type() == "MISSION_ACK" and got.type == M.MAV_MISSION_ACCEPTED
    assert [round(it.y / 1e3) for it in vehicle.backend.mission()] == [
        round((HOME[1] + 0.0001 * s) * 1e4) for s in range(3)
    ]
