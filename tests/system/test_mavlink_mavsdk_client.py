"""MAVSDK 4 (the native C++ core in the `mavsdk` wheel) against the server with a scripted
vehicle: what docs/references.md (P) says MAVSDK needs (health bits, ACK ids, AUTOPILOT_VERSION with
MISSION_INT, MISSION_CURRENT/ITEM_REACHED, OFFBOARD in the heartbeat, MIS_TAKEOFF_ALT) is
checked by MAVSDK itself, not by our reading of it. The real vehicle's flights are tests/system/test_mavsdk.py."""

from __future__ import annotations

import math
import time

import pytest

from flightcore.api.vehicle import FlightMode, VehicleEvent
from mavlink_bridge.connection import LinkConfig
from tests.mavlink.mavlink_harness import realtime_server

mavsdk = pytest.importorskip("mavsdk")

NAN = math.nan


@pytest.fixture
def mavsdk_vehicle():
    from mavsdk import ComponentType, Configuration, ConnectionResult, Mavsdk

    def links(port: int) -> list[LinkConfig]:
        return [LinkConfig("api", "127.0.0.1", 0, ("127.0.0.1", port), "onboard")]

    with realtime_server(links) as (port, _, backend, server):
        sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        try:
            assert sdk.add_any_connection(f"udpin://127.0.0.1:{port}") == ConnectionResult.SUCCESS
            system = sdk.first_autopilot(10.0)
            assert system is not None, "MAVSDK saw no autopilot"
            yield system, backend, server
        finally:
            sdk.destroy()


def _until(pred, timeout_s=5.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if pred():
            return True
        time.sleep(0.05)
    return False


def test_mavsdk_health_commands_params_mission_offboard(mavsdk_vehicle):
    from mavsdk.plugins.action import Action
    from mavsdk.plugins.info import Info
    from mavsdk.plugins.mission import Mission, MissionItem, MissionPlan
    from mavsdk.plugins.offboard import Offboard, PositionNedYaw, VelocityNedYaw
    from mavsdk.plugins.telemetry import Telemetry

    system, backend, server = mavsdk_vehicle
    tel, act, mis, info, off = (
        Telemetry(system),
        Action(system),
        Mission(system),
        Info(system),
        Offboard(system),
    )

    assert _until(tel.health_all_ok), tel.health()
    assert info.get_version().flight_sw_major == 1
    act.arm()
    assert _until(tel.armed)
    act.takeoff()
    assert backend.calls[-1] == (
        "takeoff",
        (),
        dict(altitude_amsl_m=None, yaw_rad=None, lat_deg=None, lon_deg=None),
    )
    act.set_takeoff_altitude(5.0)
    assert backend.parameters["MIS_TAKEOFF_ALT"] == 5.0 and act.get_takeoff_altitude() == 5.0

    items = [
        MissionItem(
            47.3977 + 1e-4 * i, 8.5456, 10.0, 5.0, True, NAN, NAN, None, NAN, NAN, 1.0, NAN, NAN, None
        )
        for i in range(4)
    ]
    mis.upload_mission(MissionPlan(items))
    assert len(backend.items) == 8  # 4 waypoints + 4 DO_CHANGE_SPEED [contract E]
    back = mis.download_mission().mission_items
    assert [round(i.latitude_deg, 6) for i in back] == [round(i.latitude_deg, 6) for i in items]
    mis.start_mission()
    assert backend.mode is FlightMode.AUTO_MISSION
    assert not mis.is_mission_finished()
    for seq in range(8):  # the vehicle flies it
        backend.mission_seq, backend.mission_state = seq, 3
        backend.events.append(VehicleEvent("mission_item_reached", {"seq": seq}))
        time.sleep(0.03)
    backend.mission_state = 5  # COMPLETE
    assert _until(mis.is_mission_finished)

    off.set_position_ned(PositionNedYaw(1.0, 2.0, -5.0, 90.0))
    off.start()  # needs the heartbeat to show OFFBOARD (docs/references.md P5)
    assert backend.mode is FlightMode.OFFBOARD
    off.set_velocity_ned(VelocityNedYaw(1.0, 0.0, 0.0, 0.0))
    assert _until(lambda: backend.setpoints and backend.setpoints[-1].type_mask == 2503)
    assert backend.setpoints[-1].velocity_ned_m_s == (1.0, 0.0, 0.0)
    off.stop()
    assert backend.mode is FlightMode.AUTO_LOITER
    assert server.counters()["handler_errors"] == 0
