"""A raw pymavlink ground station flies `sitl run` on the GCS link: parameters, mission upload
and download round trip, arm, take-off, mission, RTL, land, disarm — message by message."""

from __future__ import annotations

import math
import struct

import pytest

from flightcore.api.vehicle import FlightMode
from sitl.flight_log import load_flight_log, tracking_error

from .sitl_harness import TEST_CONTROLLER, RawGcs, SitlProcess, mission_items, square_latlon

SPEED = 4.0


def hb_mode(hb) -> FlightMode:
    return FlightMode.from_custom_mode(hb.custom_mode)


def armed(hb) -> bool:
    return bool(hb.base_mode & 128)


@pytest.mark.slow
def test_pymavlink_raw_messages_full_flight(tmp_path):
    log_path = tmp_path / "raw.npz"
    with (
        SitlProcess("--controller", TEST_CONTROLLER, "--log", str(log_path), speed=SPEED) as vehicle,
        RawGcs(vehicle.gcs_port, speed=SPEED) as gcs,
    ):
        m = gcs.mavlink
        hb = gcs.heartbeat()
        assert (hb.type, hb.autopilot) == (m.MAV_TYPE_QUADROTOR, m.MAV_AUTOPILOT_PX4)
        assert hb.base_mode & m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED and not armed(hb)

        # --- parameters: list, read by name, set with the same type and value echoed --------------
        since = gcs.mark()
        gcs.conn.mav.param_request_list_send(1, 1)
        first = gcs.wait("PARAM_VALUE", since=since)
        total = first.param_count
        names = set()

        def have_all(_):
            names.update(p.param_id for p in gcs.all("PARAM_VALUE", since))
            return len(names) >= total

        gcs.wait("PARAM_VALUE", have_all, timeout_s=20.0, since=since)
        assert {"MIS_TAKEOFF_ALT", "RTL_RETURN_ALT", "MPC_XY_CRUISE", "NAV_DLL_ACT", "FC_KP_X"} <= names
        echo = gcs.param_set("MIS_TAKEOFF_ALT", 5.0)
        assert (echo.param_value, echo.param_type) == (5.0, m.MAV_PARAM_TYPE_REAL32)
        echo = gcs.param_set("RTL_RETURN_ALT", 6.0)
        assert echo.param_value == 6.0
        echo = gcs.param_set("COM_DISARM_LAND", 1.0)
        # INT32 parameters travel byte-wise (docs/references.md P6).
        since = gcs.mark()
        gcs.conn.mav.param_request_read_send(1, 1, b"NAV_DLL_ACT", -1)
        v = gcs.wait("PARAM_VALUE", lambda p: p.param_id == "NAV_DLL_ACT", since=since)
        assert v.param_type == m.MAV_PARAM_TYPE_INT32
        assert struct.unpack("<i", struct.pack("<f", v.param_value))[0] == 0

        # --- mission upload / download round trip ------------------------------------------------------
        pts = [(lat, lon, 5.0) for lat, lon in square_latlon(6.0)]
        items = mission_items(pts, takeoff_alt_m=5.0, speed_m_s=2.0)
        assert gcs.upload_mission(items) == m.MAV_MISSION_ACCEPTED
        back = gcs.download_mission()
        assert len(back) == len(items)
        for sent, got in zip(items, back):
            assert (got.seq, got.frame, got.command, got.x, got.y) == (
                sent.seq,
                sent.frame,
                sent.command,
                sent.x,
                sent.y,
            )
            assert got.z == pytest.approx(sent.z)
            for k in ("param1", "param2", "param3", "param4"):
                a, b = getattr(sent, k), getattr(got, k)
                assert (math.isnan(a) and math.isnan(b)) or a == pytest.approx(b)
        cur = gcs.wait("MISSION_CURRENT", timeout_s=5.0)
        assert cur.seq == 0 and cur.total == len(items)

        # --- arm when ready, take off (NAV_TAKEOFF, AMSL param7), hold -------------------------------------
        gcs.wait_armable()
        assert gcs.command(m.MAV_CMD_COMPONENT_ARM_DISARM, 1) == m.MAV_RESULT_ACCEPTED
        gcs.wait("HEARTBEAT", lambda h: h.get_srcComponent() == 1 and armed(h), 5.0)
        home = gcs.wait("HOME_POSITION", timeout_s=10.0)
        res = gcs.command(
            m.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, home.altitude / 1000.0 + 5.0
        )
        assert res == m.MAV_RESULT_ACCEPTED
        gcs.wait("GLOBAL_POSITION_INT", lambda g: g.relative_alt > 4700, 30.0)
        gcs.wait(
            "HEARTBEAT", lambda h: h.get_srcComponent() == 1 and hb_mode(h) == FlightMode.AUTO_LOITER, 10.0
        )

        # --- mission: DO_SET_MODE AUTO.MISSION, every item reached, state COMPLETE ------------------------
        since = gcs.mark()
        assert gcs.set_mode(4, 4) == m.MAV_RESULT_ACCEPTED
        gcs.wait("MISSION_CURRENT", lambda c: c.mission_state == 5, 60.0, since)  # MISSION_STATE_COMPLETE
        reached = sorted({r.seq for r in gcs.all("MISSION_ITEM_REACHED", since)})
        waypoint_seqs = [it.seq for it in items if it.command == 16]
        assert set(waypoint_seqs) <= set(reached)

        # --- RTL (NAV_RETURN_TO_LAUNCH, what pymavlink's set_mode_rtl sends), land, auto-disarm --------
        assert gcs.command(m.MAV_CMD_NAV_RETURN_TO_LAUNCH) == m.MAV_RESULT_ACCEPTED
        gcs.wait("HEARTBEAT", lambda h: h.get_srcComponent() == 1 and hb_mode(h) == FlightMode.AUTO_RTL, 5.0)
        gcs.wait("EXTENDED_SYS_STATE", lambda e: e.landed_state == m.MAV_LANDED_STATE_ON_GROUND, 60.0)
        gcs.wait("HEARTBEAT", lambda h: h.get_srcComponent() == 1 and not armed(h), 20.0)
        gcs.wait_text("Mission finished", 1.0)
        # The per-link sequence numbers are contiguous: pymavlink counts no loss on loopback.
        assert gcs.conn.mav_loss == 0
        assert vehicle.stop() == 0
    err = tracking_error(load_flight_log(log_path), FlightMode.AUTO_MISSION)
    print(f"\npymavlink mission: {err.duration_s:.1f} s, error rms {err.rms_m:.3f} m, max {err.max_m:.3f} m")
    assert err.rms_m < 0.5
