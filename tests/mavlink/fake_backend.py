"""A scripted `VehicleBackend` for protocol tests: records every call, answers like PX4 would
for the simple cases (arming on the ground, mode changes, takeoff while disarmed), and lets a
test override any result."""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mavlink

from flightcore.api.parameters import INT32, REAL32, ParamDef, ParamStore
from flightcore.api.vehicle import (
    CommandResult,
    FlightMode,
    MissionCheck,
    MissionItem,
    OffboardSetpoint,
    SensorHealth,
    VehicleEvent,
    VehicleTelemetry,
)

ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
HOME = (47.397742, 8.545594, 488.0)


def default_params() -> ParamStore:
    return ParamStore(
        [
            ParamDef("MIS_TAKEOFF_ALT", 2.5, REAL32, 0.0, 100.0, "takeoff altitude above home [m]"),
            ParamDef("RTL_RETURN_ALT", 60.0, REAL32, 0.0, 500.0, "RTL altitude [m]"),
            ParamDef("MPC_XY_CRUISE", 5.0, REAL32, 0.5, 20.0, "cruise speed [m/s]"),
            ParamDef("NAV_DLL_ACT", 0, INT32, 0, 6, "GCS loss action"),
            ParamDef("CAL_GYRO0_ID", 1311244, INT32, description="gyro calibration id"),
            ParamDef("SYS_AUTOSTART", 10016, INT32, 0, 9_999_999),
            ParamDef("NEG_INT", -1, INT32),
        ]
        + [ParamDef(f"GAIN_{i:02d}", 0.1 * i, REAL32, 0.0, 100.0) for i in range(40)]
    )


class FakeBackend:
    def __init__(self) -> None:
        self.parameters = default_params()
        self.calls: list[tuple] = []
        self.events: list[VehicleEvent] = []
        self.setpoints: list[OffboardSetpoint] = []
        self.gcs_heartbeats: list[float] = []
        self.items: tuple[MissionItem, ...] = ()
        self.refuse_commands: set[int] = set()
        self.mission_check_result = MissionCheck(mavlink.MAV_MISSION_ACCEPTED)
        self.time_boot_ms = 0
        self.armed = False
        self.mode = FlightMode.AUTO_LOITER
        self.mission_seq = 0
        self.mission_state = 1
        self.health = SensorHealth()
        self.raise_in_telemetry = False

    # --- state ------------------------------------------------------------------------------
    def telemetry(self) -> VehicleTelemetry:
        if self.raise_in_telemetry:
            raise RuntimeError("telemetry blew up")
        lat, lon, alt = HOME
        return VehicleTelemetry(
            time_boot_ms=self.time_boot_ms,
            armed=self.armed,
            mode=self.mode,
            landed_state=mavlink.MAV_LANDED_STATE_ON_GROUND,
            position_ned_m=(1.0, 2.0, -3.0),
            velocity_ned_m_s=(0.5, -0.25, 0.1),
            attitude_rpy_rad=(0.01, -0.02, math.radians(90.0)),
            body_rate_frd_rad_s=(0.0, 0.0, 0.1),
            attitude_quaternion=(1.0, 0.0, 0.0, 0.0),
            lat_deg=lat,
            lon_deg=lon,
            alt_amsl_m=alt + 3.0,
            relative_alt_m=3.0,
            home_lat_deg=lat,
            home_lon_deg=lon,
            home_alt_amsl_m=alt,
            gps_fix_type=3,
            gps_satellites=12,
            gps_lat_deg=lat,
            gps_lon_deg=lon,
            gps_alt_amsl_m=alt + 3.1,
            gps_eph_m=0.8,
            gps_epv_m=1.2,
            battery_voltage_v=16.2,
            battery_current_a=12.5,
            battery_remaining_pct=87,
            battery_consumed_mah=321.0,
            throttle_pct=48,
            health=self.health,
            mission_current_seq=self.mission_seq,
            mission_count=len(self.items),
            mission_state=self.mission_state,
            groundspeed_m_s=0.56,
            climb_rate_m_s=-0.1,
            heading_deg=90,
        )

    def drain_events(self):
        out, self.events = self.events, []
        return out

    def on_gcs_heartbeat(self, time_s: float) -> None:
        self.gcs_heartbeats.append(time_s)

    # --- commands ---------------------------------------------------------------------------
    def _result(self, name: str, *args, **kwargs) -> CommandResult:
        self.calls.append((name, args, kwargs))
        if name in self.refuse_commands:
            return CommandResult(mavlink.MAV_RESULT_TEMPORARILY_REJECTED, f"{name} refused by fake")
        return CommandResult(ACCEPTED)

    def arm(self, force: bool = False) -> CommandResult:
        r = self._result("arm", force=force)
        if r.result == ACCEPTED:
            self.armed = True
        return r

    def disarm(self, force: bool = False) -> CommandResult:
        r = self._result("disarm", force=force)
        if r.result == ACCEPTED:
            self.armed = False
        return r

    def set_mode(self, mode: FlightMode) -> CommandResult:
        r = self._result("set_mode", mode)
        if r.result == ACCEPTED:
            self.mode = mode
        return r

    def takeoff(self, altitude_amsl_m=None, yaw_rad=None, lat_deg=None, lon_deg=None) -> CommandResult:
        r = self._result(
            "takeoff", altitude_amsl_m=altitude_amsl_m, yaw_rad=yaw_rad, lat_deg=lat_deg, lon_deg=lon_deg
        )
        if r.result == ACCEPTED:
            self.mode = FlightMode.AUTO_TAKEOFF
        return r

    def land(self) -> CommandResult:
        r = self._result("land")
        if r.result == ACCEPTED:
            self.mode = FlightMode.AUTO_LAND
        return r

    def return_to_launch(self) -> CommandResult:
        r = self._result("return_to_launch")
        if r.result == ACCEPTED:
            self.mode = FlightMode.AUTO_RTL
        return r

    def start_mission(self, first_seq: int = 0, last_seq: int = -1) -> CommandResult:
        if not self.items:
            self.calls.append(("start_mission", (first_seq, last_seq), {}))
            return CommandResult(mavlink.MAV_RESULT_DENIED, "no mission")
        r = self._result("start_mission", first_seq, last_seq)
        self.mode, self.armed = FlightMode.AUTO_MISSION, True
        return r

    def set_mission_current(self, seq: int) -> CommandResult:
        if not 0 <= seq < max(1, len(self.items)):
            self.calls.append(("set_mission_current", (seq,), {}))
            return CommandResult(mavlink.MAV_RESULT_DENIED, f"no item {seq}")
        r = self._result("set_mission_current", seq)
        self.mission_seq = seq
        return r

    def reposition(self, lat_deg, lon_deg, alt_amsl_m, yaw_rad=None, ground_speed_m_s=None) -> CommandResult:
        return self._result(
            "reposition", lat_deg, lon_deg, alt_amsl_m, yaw_rad=yaw_rad, ground_speed_m_s=ground_speed_m_s
        )

    def change_speed(self, speed_m_s: float) -> CommandResult:
        return self._result("change_speed", speed_m_s)

    def camera_command(self, command: int, params) -> CommandResult:
        return self._result("camera_command", command, tuple(params))

    def offboard_setpoint(self, setpoint: OffboardSetpoint) -> None:
        self.setpoints.append(setpoint)

    # --- mission ----------------------------------------------------------------------------
    def check_mission(self, items) -> MissionCheck:
        self.calls.append(("check_mission", (len(items),), {}))
        for it in items:
            if it.command == mavlink.MAV_CMD_DO_VTOL_TRANSITION:
                return MissionCheck(mavlink.MAV_MISSION_UNSUPPORTED, f"item {it.seq}: VTOL transition")
        return self.mission_check_result

    def set_mission(self, items) -> None:
        self.items = tuple(items)
        self.mission_seq, self.mission_state = 0, 2

    def mission(self):
        return self.items

    def clear_mission(self) -> None:
        self.items = ()
        self.mission_seq, self.mission_state = 0, 1
