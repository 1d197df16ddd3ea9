"""Telemetry streams: PX4's default rates and the messages built from a `VehicleTelemetry`.

Rates are PX4's `configure_streams_to_default` (docs/references.md P2a), "onboard" for the API link and
"normal" for the GCS link, in Hz of *app* time (so `--speed 10` streams ten times as many
messages per wall second, as PX4 lockstep SITL does). SET_MESSAGE_INTERVAL changes one link's
schedule: -1 stops, 0 restores the default, >0 sets the interval in µs.

The legacy REQUEST_DATA_STREAM message is counted and ignored, as PX4 does (MAVProxy sends it at
connect; honouring it would let MAVProxy override the GCS link's rates). The legacy request
*commands* (REQUEST_AUTOPILOT_CAPABILITIES 520, REQUEST_PROTOCOL_VERSION 519, GET_HOME_POSITION
410, REQUEST_CAMERA_* ...) are answered like REQUEST_MESSAGE (mavlink_bridge.commands).

Units are the MAVLink ones that MAVSDK decodes exactly (docs/references.md P2a): degE7, mm, cm/s, cdeg,
mV, cA. Every integer field is clamped to its wire type so that a wild value (NaN, an
estimator blow-up) yields a sentinel instead of a struct.error.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar

from pymavlink.dialects.v20 import common as mavlink

from flightcore.api.vehicle import FlightMode, VehicleTelemetry
from mavlink_bridge.mavtypes import MAVLinkCodec, MAVLinkMessage

M = mavlink
UINT16_MAX = 65535
INT16_MAX = 32767

# MAV_SYS_STATUS_SENSOR bits we report present/enabled (docs/references.md P2b "recommended masks").
SENSOR_GYRO: int = M.MAV_SYS_STATUS_SENSOR_3D_GYRO  # 0x1
SENSOR_ACCEL: int = M.MAV_SYS_STATUS_SENSOR_3D_ACCEL  # 0x2
SENSOR_MAG: int = M.MAV_SYS_STATUS_SENSOR_3D_MAG  # 0x4
SENSOR_BARO: int = M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE  # 0x8
SENSOR_GPS: int = M.MAV_SYS_STATUS_SENSOR_GPS  # 0x20
SENSOR_AHRS: int = M.MAV_SYS_STATUS_AHRS  # 0x200000
SENSOR_BATTERY: int = M.MAV_SYS_STATUS_SENSOR_BATTERY  # 0x2000000
SENSOR_PREARM: int = M.MAV_SYS_STATUS_PREARM_CHECK  # 0x10000000
SENSOR_EXTENSION_USED = 0x80000000  # MAV_SYS_STATUS_EXTENSION_USED, as PX4 sets in health
PRESENT_MASK = (
    SENSOR_GYRO
    | SENSOR_ACCEL
    | SENSOR_MAG
    | SENSOR_BARO
    | SENSOR_GPS
    | SENSOR_AHRS
    | SENSOR_BATTERY
    | SENSOR_PREARM
)  # 0x1220002F

# Capability bits we honour (docs/references.md P2c): no FTP, FENCE or RALLY (QGC would download plans).
CAPABILITIES = (
    M.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
    | M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    | M.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
    | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
    | M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
)

# Default rates in Hz: msgid -> (onboard, normal). 0 = not streamed by default.
DEFAULT_RATES_HZ: dict[int, tuple[float, float]] = {
    M.MAVLINK_MSG_ID_SYS_STATUS: (5.0, 1.0),
    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: (5.0, 1.0),
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: (50.0, 5.0),
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: (30.0, 1.0),
    M.MAVLINK_MSG_ID_ATTITUDE: (100.0, 15.0),
    M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: (50.0, 0.0),
    M.MAVLINK_MSG_ID_GPS_RAW_INT: (5.0, 1.0),
    M.MAVLINK_MSG_ID_ALTITUDE: (10.0, 1.0),
    M.MAVLINK_MSG_ID_BATTERY_STATUS: (0.5, 0.5),
    M.MAVLINK_MSG_ID_HOME_POSITION: (0.5, 0.5),
    M.MAVLINK_MSG_ID_VFR_HUD: (10.0, 4.0),
    M.MAVLINK_MSG_ID_MISSION_CURRENT: (1.0, 1.0),
    M.MAVLINK_MSG_ID_SYSTEM_TIME: (1.0, 1.0),
    M.MAVLINK_MSG_ID_HIL_STATE_QUATERNION: (0.0, 0.0),  # ground truth: on request only
}


def _i(value: float, lo: int, hi: int, invalid: int | None = None) -> int:
    """Round and clamp to [lo, hi]; NaN/inf -> `invalid` (or lo)."""
    if value is None or not math.isfinite(value):
        return lo if invalid is None else invalid
    return max(lo, min(hi, int(round(value))))


def _f(value: float) -> float:
    """A float32-safe value (inf/huge -> clamped, NaN stays NaN, which MAVLink allows)."""
    if value is None:
        return float("nan")
    if math.isnan(value):
        return value
    return max(-3.4e38, min(3.4e38, float(value)))


def _i32(v: float) -> int:
    return _i(v, -(2**31), 2**31 - 1, 0)


def _i16(v: float) -> int:
    return _i(v, -32768, 32767, 0)


def _u16(v: float, invalid: int = UINT16_MAX) -> int:
    return _i(v, 0, UINT16_MAX, invalid)


def _cdeg_heading(yaw_rad: float) -> int:
    if not math.isfinite(yaw_rad):
        return UINT16_MAX
    return int(round(math.degrees(yaw_rad) * 100.0)) % 36000


def sys_status_bits(t: VehicleTelemetry) -> tuple[int, int, int]:
    """(present, enabled, health) per docs/references.md P2b."""
    h = t.health
    health = 0
    for ok, bit in (
        (h.gyro, SENSOR_GYRO),
        (h.accel, SENSOR_ACCEL),
        (h.mag, SENSOR_MAG),
        (h.baro, SENSOR_BARO),
        (h.gps and h.global_position_ok, SENSOR_GPS),
        (h.gyro and h.accel and h.local_position_ok, SENSOR_AHRS),
        (h.battery, SENSOR_BATTERY),
        (h.prearm_check, SENSOR_PREARM),
    ):
        if ok:
            health |= bit
    return PRESENT_MASK, PRESENT_MASK, health | SENSOR_EXTENSION_USED


def sys_status(t: VehicleTelemetry, errors_comm: int = 0) -> MAVLinkMessage:
    present, enabled, health = sys_status_bits(t)
    current_ca = _i(t.battery_current_a * 100.0, -1, INT16_MAX, -1) if t.battery_current_a >= 0 else -1
    return M.MAVLink_sys_status_message(
        present,
        enabled,
        health,
        0,
        _u16(t.battery_voltage_v * 1000.0),
        current_ca,
        _i(t.battery_remaining_pct, -1, 100, -1),
        0,
        min(errors_comm, UINT16_MAX),
        0,
        0,
        0,
        0,
    )


def extended_sys_state(t: VehicleTelemetry) -> MAVLinkMessage:
    return M.MAVLink_extended_sys_state_message(M.MAV_VTOL_STATE_UNDEFINED, t.landed_state)


def global_position_int(t: VehicleTelemetry) -> MAVLinkMessage:
    vn, ve, vd = t.velocity_ned_m_s
    return M.MAVLink_global_position_int_message(
        t.time_boot_ms & 0xFFFFFFFF,
        _i32(t.lat_deg * 1e7),
        _i32(t.lon_deg * 1e7),
        _i32(t.alt_amsl_m * 1000.0),
        _i32(t.relative_alt_m * 1000.0),
        _i16(vn * 100.0),
        _i16(ve * 100.0),
        _i16(vd * 100.0),
        _cdeg_heading(t.attitude_rpy_rad[2]),
    )


def local_position_ned(t: VehicleTelemetry) -> MAVLinkMessage:
    x, y, z = t.position_ned_m
    vx, vy, vz = t.velocity_ned_m_s
    return M.MAVLink_local_position_ned_message(
        t.time_boot_ms & 0xFFFFFFFF, _f(x), _f(y), _f(z), _f(vx), _f(vy), _f(vz)
    )


def attitude(t: VehicleTelemetry) -> MAVLinkMessage:
    r, p, y = t.attitude_rpy_rad
    rr, pr, yr = t.body_rate_frd_rad_s
    return M.MAVLink_attitude_message(
        t.time_boot_ms & 0xFFFFFFFF, _f(r), _f(p), _f(y), _f(rr), _f(pr), _f(yr)
    )


def attitude_quaternion(t: VehicleTelemetry) -> MAVLinkMessage:
    w, x, y, z = t.attitude_quaternion
    rr, pr, yr = t.body_rate_frd_rad_s
    return M.MAVLink_attitude_quaternion_message(
        t.time_boot_ms & 0xFFFFFFFF, _f(w), _f(x), _f(y), _f(z), _f(rr), _f(pr), _f(yr), [0.0, 0.0, 0.0, 0.0]
    )


def gps_raw_int(t: VehicleTelemetry) -> MAVLinkMessage:
    vn, ve, _ = t.velocity_ned_m_s
    speed = math.hypot(vn, ve) if math.isfinite(vn) and math.isfinite(ve) else float("nan")
    cog = (int(round(math.degrees(math.atan2(ve, vn)) * 100.0)) % 36000) if speed > 0.2 else UINT16_MAX
    return M.MAVLink_gps_raw_int_message(
        (t.time_boot_ms * 1000) & 0xFFFFFFFFFFFFFFFF,
        t.gps_fix_type,
        _i32(t.gps_lat_deg * 1e7),
        _i32(t.gps_lon_deg * 1e7),
        _i32(t.gps_alt_amsl_m * 1000.0),
        _u16(t.gps_eph_m * 100.0),
        _u16(t.gps_epv_m * 100.0),
        _u16(speed * 100.0),
        cog,
        _i(t.gps_satellites, 0, 255, 255),
        _i32(t.gps_alt_amsl_m * 1000.0),
        _i(t.gps_eph_m * 1000.0, 0, 2**32 - 1, 0),
        _i(t.gps_epv_m * 1000.0, 0, 2**32 - 1, 0),
        0,
        0,
        0,
    )


def altitude(t: VehicleTelemetry) -> MAVLinkMessage:
    nan = float("nan")
    return M.MAVLink_altitude_message(
        (t.time_boot_ms * 1000),
        _f(t.alt_amsl_m),
        _f(t.alt_amsl_m),
        _f(-t.position_ned_m[2]),
        _f(t.relative_alt_m),
        nan,
        nan,
    )


def vfr_hud(t: VehicleTelemetry) -> MAVLinkMessage:
    return M.MAVLink_vfr_hud_message(
        _f(t.groundspeed_m_s),
        _f(t.groundspeed_m_s),
        _i(t.heading_deg, -32768, 32767, 0) % 360 if math.isfinite(t.heading_deg) else 0,
        _u16(t.throttle_pct, 0),
        _f(t.alt_amsl_m),
        _f(t.climb_rate_m_s),
    )


def battery_charge_state(remaining_pct: int) -> int:
    # PX4 defaults BAT_LOW_THR 15 %, BAT_CRIT_THR 7 %, BAT_EMERGEN_THR 5 %.
    if remaining_pct < 0:
        return int(M.MAV_BATTERY_CHARGE_STATE_UNDEFINED)
    if remaining_pct <= 5:
        return int(M.MAV_BATTERY_CHARGE_STATE_EMERGENCY)
    if remaining_pct <= 7:
        return int(M.MAV_BATTERY_CHARGE_STATE_CRITICAL)
    if remaining_pct <= 15:
        return int(M.MAV_BATTERY_CHARGE_STATE_LOW)
    return int(M.MAV_BATTERY_CHARGE_STATE_OK)


def battery_status(t: VehicleTelemetry) -> MAVLinkMessage:
    # One entry with the pack voltage; the rest UINT16_MAX = unused cell (MAVSDK sums cells).
    voltages = [_u16(t.battery_voltage_v * 1000.0, UINT16_MAX)] + [UINT16_MAX] * 9
    current_ca = _i(t.battery_current_a * 100.0, -1, INT16_MAX, -1) if t.battery_current_a >= 0 else -1
    return M.MAVLink_battery_status_message(
        0,
        M.MAV_BATTERY_FUNCTION_ALL,
        M.MAV_BATTERY_TYPE_LIPO,
        INT16_MAX,
        voltages,
        current_ca,
        _i32(t.battery_consumed_mah),
        -1,
        _i(t.battery_remaining_pct, -1, 100, -1),
        0,
        battery_charge_state(t.battery_remaining_pct),
        [0, 0, 0, 0],
        0,
        0,
    )


def home_position(t: VehicleTelemetry) -> MAVLinkMessage:
    return M.MAVLink_home_position_message(
        _i32(t.home_lat_deg * 1e7),
        _i32(t.home_lon_deg * 1e7),
        _i32(t.home_alt_amsl_m * 1000.0),
        0.0,
        0.0,
        0.0,
        [1.0, 0.0, 0.0, 0.0],
        0.0,
        0.0,
        0.0,
        t.time_boot_ms * 1000,
    )


def mission_current(t: VehicleTelemetry, seq: int | None = None, state: int | None = None) -> MAVLinkMessage:
    """MISSION_CURRENT with mission_state (MAVLink 2 extension; docs/references.md P7.6)."""
    count = t.mission_count
    total = UINT16_MAX if count <= 0 else min(count, UINT16_MAX - 1)
    mission_mode = 1 if t.mode is FlightMode.AUTO_MISSION else (2 if count > 0 else 0)
    return M.MAVLink_mission_current_message(
        _u16(t.mission_current_seq if seq is None else seq, 0),
        total,
        t.mission_state if state is None else state,
        mission_mode,
    )


def system_time(t: VehicleTelemetry) -> MAVLinkMessage:
    return M.MAVLink_system_time_message(max(0, int(t.time_unix_usec)), t.time_boot_ms & 0xFFFFFFFF)


def hil_state_quaternion(t: VehicleTelemetry) -> MAVLinkMessage:
    """PX4's HIL_STATE_QUATERNION stream: the simulator's ground truth (lat/lon degE7, alt mm,
    velocity cm/s NED); accelerations and airspeeds are not filled (0)."""
    g = t.ground_truth
    assert g is not None
    vn, ve, vd = g.velocity_ned_m_s
    rr, pr, yr = g.body_rate_frd_rad_s
    return M.MAVLink_hil_state_quaternion_message(
        t.time_boot_ms * 1000,
        [float(v) for v in g.attitude_quaternion],
        _f(rr),
        _f(pr),
        _f(yr),
        _i(g.lat_deg * 1e7, -(2**31), 2**31 - 1),
        _i(g.lon_deg * 1e7, -(2**31), 2**31 - 1),
        _i(g.alt_amsl_m * 1000.0, -(2**31), 2**31 - 1),
        _i(vn * 100, -32768, 32767),
        _i(ve * 100, -32768, 32767),
        _i(vd * 100, -32768, 32767),
        0,
        0,
        0,
        0,
        0,
    )


BUILDERS: dict[int, Callable[[VehicleTelemetry], object]] = {
    M.MAVLINK_MSG_ID_SYS_STATUS: sys_status,
    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: extended_sys_state,
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: global_position_int,
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: local_position_ned,
    M.MAVLINK_MSG_ID_ATTITUDE: attitude,
    M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: attitude_quaternion,
    M.MAVLINK_MSG_ID_GPS_RAW_INT: gps_raw_int,
    M.MAVLINK_MSG_ID_ALTITUDE: altitude,
    M.MAVLINK_MSG_ID_VFR_HUD: vfr_hud,
    M.MAVLINK_MSG_ID_BATTERY_STATUS: battery_status,
    M.MAVLINK_MSG_ID_HOME_POSITION: home_position,
    M.MAVLINK_MSG_ID_MISSION_CURRENT: mission_current,
    M.MAVLINK_MSG_ID_SYSTEM_TIME: system_time,
    M.MAVLINK_MSG_ID_HIL_STATE_QUATERNION: hil_state_quaternion,
}


def available(msgid: int, t: VehicleTelemetry) -> bool:
    """PX4 only publishes position messages while the estimate is valid (so MAVSDK's
    is_local/global/home_position_ok mean something)."""
    h = t.health
    if msgid == M.MAVLINK_MSG_ID_SYSTEM_TIME:
        return t.time_unix_usec > 0
    if msgid == M.MAVLINK_MSG_ID_HIL_STATE_QUATERNION:
        return t.ground_truth is not None
    if msgid == M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT:
        return h.global_position_ok
    if msgid == M.MAVLINK_MSG_ID_LOCAL_POSITION_NED:
        return h.local_position_ok
    if msgid == M.MAVLINK_MSG_ID_HOME_POSITION:
        return h.home_position_ok
    return True


# ---------------------------------------------------------------------------------------------
# AUTOPILOT_VERSION and PROTOCOL_VERSION
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class VersionInfo:
    """What AUTOPILOT_VERSION reports. We present as PX4 1.15.0 release (QGC warns < 1.4.1)."""

    major: int = 1
    minor: int = 15
    patch: int = 0
    version_type: int = 255  # FIRMWARE_VERSION_TYPE_OFFICIAL
    uid: int = 0x5748454154434F50  # "WHEATCOP"
    custom_version: bytes = b"wheatcop"

    @property
    def flight_sw_version(self) -> int:
        return (self.major << 24) | (self.minor << 16) | (self.patch << 8) | self.version_type


def autopilot_version(info: VersionInfo) -> MAVLinkMessage:
    uid2 = list(info.uid.to_bytes(8, "big")) + [0] * 10
    return M.MAVLink_autopilot_version_message(
        CAPABILITIES,
        info.flight_sw_version,
        0,
        0,
        0,
        list(info.custom_version[:8].ljust(8, b"\0")),
        [0] * 8,
        [0] * 8,
        0,
        0,
        info.uid,
        uid2,
    )


# Named as pymavlink names its generated message classes (MAVLink_<name>_message); pymavlink ships
# no types, so its message base class is Any to mypy.
class MAVLink_protocol_version_message(mavlink.MAVLink_message):  # type: ignore[misc]  # noqa: N801
    """PROTOCOL_VERSION (300), which pymavlink 2.4.50's v20 dialects lack (docs/references.md P2c):
    payload `<HHH8s8s` (version, min, max, spec hash, library hash), CRC_EXTRA 217."""

    id = 300
    msgname = "PROTOCOL_VERSION"
    fieldnames: ClassVar[list[str]] = [
        "version",
        "min_version",
        "max_version",
        "spec_version_hash",
        "library_version_hash",
    ]
    ordered_fieldnames = fieldnames
    crc_extra = 217
    unpacker = struct.Struct("<HHH8s8s")

    def __init__(
        self,
        version: int = 200,
        min_version: int = 100,
        max_version: int = 200,
        spec_version_hash: bytes = b"\0" * 8,
        library_version_hash: bytes = b"\0" * 8,
    ) -> None:
        M.MAVLink_message.__init__(self, 300, "PROTOCOL_VERSION")
        self._fieldnames = self.fieldnames
        self._instance_field = None
        self._instance_offset = -1
        self.version, self.min_version, self.max_version = version, min_version, max_version
        self.spec_version_hash, self.library_version_hash = spec_version_hash, library_version_hash

    def pack(self, mav: MAVLinkCodec, force_mavlink1: bool = False) -> bytes:
        packed: bytes = self._pack(
            mav,
            self.crc_extra,
            self.unpacker.pack(
                self.version,
                self.min_version,
                self.max_version,
                self.spec_version_hash,
                self.library_version_hash,
            ),
            force_mavlink1=force_mavlink1,
        )
        return packed


# ---------------------------------------------------------------------------------------------
# Per-link schedule
# ---------------------------------------------------------------------------------------------


class StreamSchedule:
    """Which telemetry messages one link streams, and when each is next due (app time)."""

    def __init__(self, mode: str, rate_scale: float = 1.0) -> None:
        col = 0 if mode == "onboard" else 1
        self._default = {mid: rates[col] * rate_scale for mid, rates in DEFAULT_RATES_HZ.items()}
        self.interval_s: dict[int, float] = {mid: 1.0 / hz for mid, hz in self._default.items() if hz > 0}
        self._next: dict[int, float] = {}

    @staticmethod
    def streamable(msgid: int) -> bool:
        return msgid in BUILDERS

    def set_interval_us(self, msgid: int, interval_us: float) -> bool:
        """SET_MESSAGE_INTERVAL semantics; False for a message we cannot stream."""
        if not self.streamable(msgid) or not math.isfinite(interval_us):
            return False
        if interval_us < 0:
            self.interval_s.pop(msgid, None)
        elif interval_us == 0:
            hz = self._default.get(msgid, 0.0)
            if hz > 0:
                self.interval_s[msgid] = 1.0 / hz
            else:
                self.interval_s.pop(msgid, None)
        else:
            self.interval_s[msgid] = interval_us * 1e-6
        self._next.pop(msgid, None)  # start the new rate now
        return True

    def interval_us(self, msgid: int) -> int:
        """For MESSAGE_INTERVAL: -1 disabled, else µs."""
        iv = self.interval_s.get(msgid)
        return -1 if iv is None else int(round(iv * 1e6))

    def due(self, now_s: float) -> list[int]:
        out = []
        for mid, iv in self.interval_s.items():
            nxt = self._next.get(mid)
            if nxt is None or now_s >= nxt:
                out.append(mid)
                # Keep the phase (no drift) but never burst to catch up after a stall.
                nxt = now_s + iv if nxt is None else nxt + iv
                if nxt <= now_s:
                    nxt = now_s + iv
                self._next[mid] = nxt
        return out
