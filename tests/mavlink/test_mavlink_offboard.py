"""Offboard setpoint decoding with the masks MAVSDK sends (docs/references.md P5)."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as mavlink

from mavlink_bridge.offboard import Rejected, decode

M = mavlink
NAN = math.nan


def local(
    mask, frame=1, pos=(1.0, 2.0, -3.0), vel=(0.5, 0.25, -0.1), acc=(0.0, 0.1, 0.2), yaw=0.3, yaw_rate=0.05
):
    return M.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, frame, mask, *pos, *vel, *acc, yaw, yaw_rate
    )


@pytest.mark.parametrize(
    "mask, has",
    [
        (2552, {"pos", "yaw"}),  # set_position_ned
        (2503, {"vel", "yaw"}),  # set_velocity_ned
        (2496, {"pos", "vel", "yaw"}),  # set_position_velocity_ned
        (2048, {"pos", "vel", "acc", "yaw"}),  # pos + vel + acc
        (3135, {"acc"}),  # set_acceleration_ned
    ],
)
def test_mavsdk_local_masks(mask, has):
    sp = decode(local(mask), 1.5)
    assert not isinstance(sp, Rejected), sp
    got = {
        k
        for k, v in (
            ("pos", sp.position_ned_m),
            ("vel", sp.velocity_ned_m_s),
            ("acc", sp.acceleration_ned_m_s2),
            ("yaw", sp.yaw_rad),
            ("rate", sp.yaw_rate_rad_s),
        )
        if v is not None
    }
    assert got == has
    assert sp.type_mask == mask and sp.frame == 1 and sp.time_s == 1.5
    if "pos" in has:
        assert sp.position_ned_m == (1.0, 2.0, -3.0)


def test_unused_fields_may_be_nan_used_fields_may_not():
    # MAVSDK set_velocity_ned puts NaN nowhere, but other clients fill ignored fields with NaN
    sp = decode(local(2503, pos=(NAN, NAN, NAN)), 0.0)
    assert sp.velocity_ned_m_s == (0.5, 0.25, -0.1) and sp.position_ned_m is None
    bad = decode(local(2552, pos=(1.0, NAN, 2.0)), 0.0)
    assert isinstance(bad, Rejected) and "position y" in bad.reason
    assert isinstance(decode(local(2552, yaw=NAN), 0.0), Rejected)


def test_partial_axes_keep_nan_for_ignored():
    mask = 1 | 2 | 64 | 128 | 256 | 1024 | 2048  # x, y ignored; z and velocity used
    sp = decode(local(mask), 0.0)
    assert (
        math.isnan(sp.position_ned_m[0]) and math.isnan(sp.position_ned_m[1]) and sp.position_ned_m[2] == -3.0
    )


def test_body_ned_velocity_rotated_by_yaw():
    # set_velocity_body: 1479, frame BODY_NED (8), uses yaw_rate; vehicle yaw 90 deg (facing East)
    sp = decode(local(1479, frame=8, vel=(1.0, 0.0, 0.5)), 0.0, current_yaw_rad=math.pi / 2)
    assert sp.frame == M.MAV_FRAME_LOCAL_NED and sp.position_ned_m is None
    n, e, d = sp.velocity_ned_m_s
    assert n == pytest.approx(0.0, abs=1e-12) and e == pytest.approx(1.0) and d == 0.5
    assert sp.yaw_rate_rad_s == 0.05 and sp.yaw_rad is None


@pytest.mark.parametrize(
    "msg, why",
    [
        (local(2552, frame=7), "frame"),
        (local(512 | 2552 & ~(64 | 128 | 256)), "force"),
        (local(0b111111111111 & ~1024 & ~2048 | 0), "no position"),
    ],
)
def test_rejections(msg, why):
    out = decode(msg, 0.0)
    assert isinstance(out, Rejected) and why in out.reason


def test_global_int_masks_and_frames():
    for frame in (5, 6, 11):
        m = M.MAVLink_set_position_target_global_int_message(
            0, 1, 1, frame, 2552, 473977420, 85455940, 15.0, 0, 0, 0, 0, 0, 0, 0.5, 0
        )
        sp = decode(m, 2.0)
        assert (sp.lat_deg, sp.lon_deg, sp.alt_m, sp.frame) == (
            pytest.approx(47.397742),
            pytest.approx(8.545594),
            15.0,
            frame,
        )
        assert sp.yaw_rad == 0.5
    m = M.MAVLink_set_position_target_global_int_message(0, 1, 1, 1, 2552, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0)
    assert isinstance(decode(m, 0.0), Rejected)


def test_attitude_target_masks():
    att = decode(M.MAVLink_set_attitude_target_message(0, 1, 1, 7, [1, 0, 0, 0], 0, 0, 0, 0.6), 0.0)
    assert (
        att.attitude_quaternion == (1.0, 0.0, 0.0, 0.0) and att.body_rate_rad_s is None and att.thrust == 0.6
    )
    rate = decode(M.MAVLink_set_attitude_target_message(0, 1, 1, 128, [NAN] * 4, 0.1, -0.2, 0.3, 0.5), 0.0)
    assert rate.attitude_quaternion is None and rate.body_rate_rad_s == pytest.approx((0.1, -0.2, 0.3))
    assert isinstance(
        decode(M.MAVLink_set_attitude_target_message(0, 1, 1, 7, [NAN] * 4, 0, 0, 0, 0.5), 0.0), Rejected
    )
    assert isinstance(
        decode(M.MAVLink_set_attitude_target_message(0, 1, 1, 7, [2, 0, 0, 0], 0, 0, 0, 0.5), 0.0), Rejected
    )
    assert isinstance(
        decode(M.MAVLink_set_attitude_target_message(0, 1, 1, 7, [1, 0, 0, 0], 0, 0, 0, 3.0), 0.0), Rejected
    )


def test_server_forwards_valid_counts_invalid_and_announces_once(harness):
    c = harness.client("api")
    for _ in range(20):  # 20 Hz MAVSDK stream for 1 s
        c.send(local(2552))
        c.send(local(2552, pos=(NAN, 0, 0)))
        harness.step(5)
    assert len(harness.backend.setpoints) == 20
    counters = harness.server.counters()["other"]
    assert counters["offboard_rejected"] == 20 and counters["offboard_setpoints"] == 20
    notes = [m for m in c.inbox if m.get_type() == "STATUSTEXT"]
    assert len(notes) == 1 and "position x" in notes[0].text
    # addressed elsewhere: ignored
    c.send(M.MAVLink_set_position_target_local_ned_message(0, 2, 1, 1, 2552, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0))
    harness.step(2)
    assert len(harness.backend.setpoints) == 20
