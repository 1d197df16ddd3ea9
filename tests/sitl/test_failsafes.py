"""Failsafes over real UDP, each announced by STATUSTEXT: GCS link loss mid-mission runs
NAV_DLL_ACT, offboard setpoint loss holds position, leaving the geofence returns to launch.
The failsafe parameters come from a `--params` TOML file, as an operator would set them."""

from __future__ import annotations

import math
import threading
import time

import numpy as np
import pytest

from flightcore.api.vehicle import FlightMode
from sitl.flight_log import load_flight_log

from .sitl_harness import TEST_CONTROLLER, RawGcs, SitlProcess, mission_items, square_latlon

SPEED = 5.0
pytestmark = pytest.mark.slow


def _mode(gcs: RawGcs, mode: FlightMode, timeout_s: float, since: int | None = None):
    return gcs.wait(
        "HEARTBEAT",
        lambda h: h.get_srcComponent() == 1 and FlightMode.from_custom_mode(h.custom_mode) == mode,
        timeout_s,
        since,
    )


def _vehicle(tmp_path, params: dict[str, float], *extra: str, speed: float = SPEED) -> SitlProcess:
    p = tmp_path / "failsafe.toml"
    p.write_text("[parameters]\n" + "".join(f"{k} = {v}\n" for k, v in params.items()))
    return SitlProcess(
        "--controller",
        TEST_CONTROLLER,
        "--params",
        str(p),
        "--log",
        str(tmp_path / "fs.npz"),
        *extra,
        speed=speed,
    )


def _start_mission(gcs: RawGcs, items) -> None:
    m = gcs.mavlink
    gcs.wait_armable()
    assert gcs.upload_mission(items) == m.MAV_MISSION_ACCEPTED
    # MISSION_START arms and switches to AUTO.MISSION (PX4 Commander.cpp, docs/references.md P3b).
    assert gcs.command(m.MAV_CMD_MISSION_START, 0, len(items) - 1) == m.MAV_RESULT_ACCEPTED
    _mode(gcs, FlightMode.AUTO_MISSION, 5.0)


def test_gcs_heartbeat_loss_mid_mission_returns_to_launch(tmp_path):
    params = {"NAV_DLL_ACT": 2, "COM_DL_LOSS_T": 5, "RTL_RETURN_ALT": 5.0, "MIS_TAKEOFF_ALT": 5.0}
    with _vehicle(tmp_path, params) as vehicle, RawGcs(vehicle.gcs_port, speed=SPEED) as gcs:
        pts = [(lat, lon, 5.0) for lat, lon in square_latlon(20.0)]
        items = mission_items(pts, takeoff_alt_m=5.0, speed_m_s=3.0)
        _start_mission(gcs, items)
        gcs.wait("MISSION_ITEM_REACHED", lambda r: r.seq >= 2, 60.0)  # first waypoint reached
        since = gcs.mark()
        gcs.beating = False  # the GCS goes quiet; the vehicle keeps sending to it
        time.sleep(2.0 / SPEED)  # let the last beat go out
        t_silent = gcs.last_beat_vehicle_ms
        severity, text = gcs.wait_text("GCS connection lost", 30.0, since)
        t_noticed = gcs.vehicle_time_ms
        waited_sim_s = (t_noticed - t_silent) / 1000.0  # vehicle (simulated) time
        assert "Return" in text and "NAV_DLL_ACT=2" in text
        assert severity <= gcs.mavlink.MAV_SEVERITY_CRITICAL
        assert 4.8 <= waited_sim_s <= 7.0, waited_sim_s  # COM_DL_LOSS_T = 5 s
        _mode(gcs, FlightMode.AUTO_RTL, 3.0, since)
        cur = gcs.wait("MISSION_CURRENT", timeout_s=3.0)
        assert cur.seq < len(items) - 1  # interrupted mid-mission
        gcs.wait("HEARTBEAT", lambda h: h.get_srcComponent() == 1 and not h.base_mode & 128, 60.0)
        assert vehicle.stop() == 0
    log = load_flight_log(tmp_path / "fs.npz")
    assert np.hypot(*log["position"][-1, :2]) < 1.0  # landed back at home


def test_offboard_setpoint_loss_holds_position(tmp_path):
    # The setpoint stream is wall-clock (20 Hz, as MAVSDK's): at --speed 2 a 1 s COM_OF_LOSS_T is
    # 0.5 s of wall time, so a loaded test machine cannot fake a loss while it still streams.
    speed = 2.0
    params = {"COM_OF_LOSS_T": 1.0, "COM_OBL_RC_ACT": 0, "MIS_TAKEOFF_ALT": 4.0}
    with _vehicle(tmp_path, params, speed=speed) as vehicle, RawGcs(vehicle.gcs_port, speed=speed) as gcs:
        m = gcs.mavlink
        gcs.wait_armable()
        assert gcs.command(m.MAV_CMD_COMPONENT_ARM_DISARM, 1) == m.MAV_RESULT_ACCEPTED
        assert gcs.command(m.MAV_CMD_NAV_TAKEOFF, *([math.nan] * 7)) == m.MAV_RESULT_ACCEPTED
        gcs.wait("GLOBAL_POSITION_INT", lambda g: g.relative_alt > 3700, 30.0)
        target = [2.0, 1.0, -4.0]  # north, east, down
        streaming = threading.Event()
        streaming.set()

        def stream():
            while streaming.is_set():  # MAVSDK's 20 Hz, position + yaw (type_mask 2552)
                gcs.conn.mav.set_position_target_local_ned_send(
                    0, 1, 1, m.MAV_FRAME_LOCAL_NED, 2552, *target, 0, 0, 0, 0, 0, 0, 0.0, 0.0
                )
                time.sleep(0.05)

        th = threading.Thread(target=stream, daemon=True)
        th.start()
        try:
            time.sleep(0.2)
            assert gcs.set_mode(6, 0) == m.MAV_RESULT_ACCEPTED
            _mode(gcs, FlightMode.OFFBOARD, 3.0)
            gcs.wait("LOCAL_POSITION_NED", lambda p: math.dist((p.x, p.y, p.z), target) < 0.3, 30.0)
            since = gcs.mark()
        finally:
            streaming.clear()
            th.join(1.0)
        _, text = gcs.wait_text("no offboard setpoint", 10.0, since)
        assert "Position hold" in text and "COM_OBL_RC_ACT=0" in text
        hb = gcs.wait(
            "HEARTBEAT",
            lambda h: (
                h.get_srcComponent() == 1
                and FlightMode.from_custom_mode(h.custom_mode) != FlightMode.OFFBOARD
            ),
            5.0,
            since,
        )
        assert FlightMode.from_custom_mode(hb.custom_mode) in (FlightMode.POSCTL, FlightMode.AUTO_LOITER)
        # It holds where it was: over the next 2 simulated seconds it stays within 0.5 m.
        time.sleep(2.0 / speed)
        p = gcs.wait("LOCAL_POSITION_NED", timeout_s=2.0)
        assert math.dist((p.x, p.y, p.z), target) < 0.5
        assert gcs.command(m.MAV_CMD_NAV_LAND) == m.MAV_RESULT_ACCEPTED
        gcs.wait("HEARTBEAT", lambda h: h.get_srcComponent() == 1 and not h.base_mode & 128, 60.0)
        assert vehicle.stop() == 0


def test_leaving_the_geofence_returns_to_launch(tmp_path):
    params = {"GF_MAX_HOR_DIST": 8.0, "GF_ACTION": 3, "RTL_RETURN_ALT": 5.0}
    with _vehicle(tmp_path, params) as vehicle, RawGcs(vehicle.gcs_port, speed=SPEED) as gcs:
        pts = [(lat, lon, 5.0) for lat, lon in square_latlon(0.0, corners=[(0.0, 15.0), (0.0, 0.0)])]
        _start_mission(gcs, mission_items(pts, takeoff_alt_m=5.0, speed_m_s=2.0))
        since = gcs.mark()
        _, text = gcs.wait_text("Geofence", 40.0, since)
        assert "GF_MAX_HOR_DIST" in text and "Return" in text
        _mode(gcs, FlightMode.AUTO_RTL, 3.0, since)
        gcs.wait("HEARTBEAT", lambda h: h.get_srcComponent() == 1 and not h.base_mode & 128, 60.0)
        assert vehicle.stop() == 0
    log = load_flight_log(tmp_path / "fs.npz")
    dist = np.hypot(log["position"][:, 0], log["position"][:, 1])
    assert 8.0 < dist.max() < 10.0  # crossed the fence, braked, turned back
    assert dist[-1] < 1.0
