"""MAVSDK-Python 4 (the native binding; its C++ core ships in the wheel) flies `sitl run` over UDP.

The client binds udpin://127.0.0.1:<api port> and the vehicle pushes to it, as MAVSDK does with
PX4 SITL's API link (docs/references.md P0). MAVSDK keeps wall-clock timeouts (3 s heartbeat, 0.5 s command
retries, 20 Hz offboard stream), so these flights run at --speed 3: fast enough for CI, slow
enough that every MAVSDK timer still sees PX4-like timing.
"""

from __future__ import annotations

import math
import time

import pytest

from flightcore.api.vehicle import FlightMode
from sitl.flight_log import load_flight_log, tracking_error
from tests.sitl.sitl_harness import TEST_CONTROLLER, SitlProcess, fly_square_mission, mavsdk_system, wait_for

pytest.importorskip("mavsdk")
# after importorskip, so that a missing MAVSDK skips these tests instead of failing them
from mavsdk.plugins.action import Action
from mavsdk.plugins.mission import Mission
from mavsdk.plugins.offboard import Offboard, PositionNedYaw, VelocityNedYaw
from mavsdk.plugins.telemetry import FlightMode as MavsdkMode
from mavsdk.plugins.telemetry import Telemetry

SPEED = 3.0
ALT_M = 5.0


def _wait(pred, timeout_s, what):
    """Wall-clock wait scaled for the simulated speed (timeouts are in simulated seconds)."""
    return wait_for(pred, timeout_s / SPEED + 10.0, 0.05, what)


@pytest.mark.slow
def test_mavsdk_takeoff_mission_rtl_land(tmp_path):
    log_path = tmp_path / "flight.npz"
    with SitlProcess(
        "--controller", TEST_CONTROLLER, "--log", str(log_path), "--seed", "3", speed=SPEED
    ) as vehicle:
        with mavsdk_system(vehicle.api_port, timeout_s=20.0) as (_, system):
            tel, action, mission = Telemetry(system), Action(system), Mission(system)
            _wait(tel.health_all_ok, 30.0, "telemetry.health_all_ok")
            # set_takeoff_altitude is PARAM_SET MIS_TAKEOFF_ALT + read-back (docs/references.md P3b).
            action.set_takeoff_altitude(ALT_M)
            assert action.get_takeoff_altitude() == pytest.approx(ALT_M)
            action.set_return_to_launch_altitude(ALT_M)
            assert action.get_return_to_launch_altitude() == pytest.approx(ALT_M)

            fly_square_mission(tel, action, mission, _wait, ALT_M)
        assert vehicle.stop() == 0
    log = load_flight_log(log_path)
    err = tracking_error(log, FlightMode.AUTO_MISSION)
    print(
        f"\nMAVSDK mission (8 m square at 5 m, 2 m/s, EKF on px4-sitl noise, {TEST_CONTROLLER}): "
        f"{err.duration_s:.1f} s, position error rms {err.rms_m:.3f} m, p95 {err.p95_m:.3f} m, "
        f"max {err.max_m:.3f} m"
    )
    assert err.duration_s > 10.0
    assert err.rms_m < 0.5 and err.max_m < 1.5


@pytest.mark.slow
def test_mavsdk_offboard_position_and_velocity(tmp_path):
    log_path = tmp_path / "offboard.npz"
    with SitlProcess("--controller", TEST_CONTROLLER, "--log", str(log_path), speed=SPEED) as vehicle:
        with mavsdk_system(vehicle.api_port, timeout_s=20.0) as (_, system):
            tel, action, offboard = Telemetry(system), Action(system), Offboard(system)
            _wait(tel.health_all_ok, 30.0, "telemetry.health_all_ok")
            action.set_takeoff_altitude(4.0)
            action.arm()
            action.takeoff()
            _wait(lambda: tel.position().relative_altitude_m > 3.7, 30.0, "take-off")
            # MAVSDK needs a setpoint before start() (NO_SETPOINT_SET otherwise), then streams at 20 Hz.
            offboard.set_position_ned(PositionNedYaw(0.0, 0.0, -4.0, 0.0))
            offboard.start()
            _wait(lambda: tel.flight_mode() == MavsdkMode.OFFBOARD, 5.0, "Offboard mode")
            offboard.set_position_ned(PositionNedYaw(3.0, -2.0, -5.0, 90.0))

            def at_target():
                p = tel.position_velocity_ned().position
                return math.dist((p.north_m, p.east_m, p.down_m), (3.0, -2.0, -5.0)) < 0.3

            _wait(at_target, 30.0, "offboard position setpoint")
            _wait(lambda: abs(tel.attitude_euler().yaw_deg - 90.0) < 5.0, 15.0, "offboard yaw 90 deg")

            offboard.set_velocity_ned(VelocityNedYaw(0.0, 1.0, 0.0, 90.0))  # 1 m/s east
            _wait(lambda: abs(tel.velocity_ned().east_m_s - 1.0) < 0.2, 15.0, "offboard velocity 1 m/s east")
            e0 = tel.position_velocity_ned().position.east_m
            t0 = time.monotonic()
            time.sleep(2.0)
            moved = tel.position_velocity_ned().position.east_m - e0
            sim_s = (time.monotonic() - t0) * SPEED
            assert moved == pytest.approx(sim_s * 1.0, rel=0.35)
            offboard.stop()  # = DO_SET_MODE Hold
            _wait(lambda: tel.flight_mode() == MavsdkMode.HOLD, 5.0, "Hold after offboard.stop()")
            action.land()
            _wait(lambda: not tel.armed(), 60.0, "landed and disarmed")
        assert vehicle.stop() == 0
    log = load_flight_log(log_path)
    err = tracking_error(log, FlightMode.OFFBOARD)
    print(f"\nMAVSDK offboard: {err.duration_s:.1f} s in OFFBOARD, error to reference rms {err.rms_m:.3f} m")
