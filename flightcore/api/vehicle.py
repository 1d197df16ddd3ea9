"""The vehicle port: what a ground-station / API protocol service may ask of the vehicle, and the
value types it gets back. The flight core's commander implements it; `mavlink_bridge` (the wire:
framing, signing, the command / mission / parameter / camera state machines, telemetry rates)
drives it, so the bridge depends on this module and the flight core never on the bridge.

The port is split per protocol, as MAVSDK splits its server plugins, and each bridge service
takes only the ports it uses: `CommandPort` (arm, modes, takeoff, land, ...), `MissionPort`
(mission storage), `ParameterPort` (the parameter store), `OffboardPort` (setpoint streams),
`CameraPort` (camera commands) and `StatePort` (telemetry snapshot, events, GCS liveness).
`VehicleBackend` is all of them together.

Units and frames are PX4's external ones: local frame NED (metres), body FRD, angles in
radians, global positions as float degrees and metres AMSL. The enumerations (`CommandOutcome`,
`MissionOutcome`, `CoordinateFrame`, `MissionType`, landed states in
flightcore.commander.landing, mission commands in flightcore.commander.mission) are the
vehicle's own, numbered as MAVLink numbers them (MAV_RESULT, MAV_MISSION_RESULT, MAV_FRAME,
MAV_CMD), as PX4's uORB vehicle_command / ack topics are: the bridge puts them on the wire as
they are, and tests/mavlink/test_port_numbers.py checks every value against the MAVLink dialect.
"""

from __future__ import annotations

import enum
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

if TYPE_CHECKING:
    from flightcore.api.parameters import ParamStore


class CommandOutcome(enum.IntEnum):
    """What a command did (MAV_RESULT numbering)."""

    ACCEPTED = 0
    TEMPORARILY_REJECTED = 1
    DENIED = 2
    UNSUPPORTED = 3
    FAILED = 4
    IN_PROGRESS = 5


class MissionOutcome(enum.IntEnum):
    """What a mission upload check decided (MAV_MISSION_RESULT numbering)."""

    ACCEPTED = 0
    ERROR = 1
    UNSUPPORTED_FRAME = 2
    UNSUPPORTED = 3
    NO_SPACE = 4
    INVALID = 5
    INVALID_PARAM1 = 6
    INVALID_PARAM2 = 7
    INVALID_PARAM3 = 8
    INVALID_PARAM4 = 9
    INVALID_PARAM5_X = 10
    INVALID_PARAM6_Y = 11
    INVALID_PARAM7 = 12
    INVALID_SEQUENCE = 13
    DENIED = 14
    OPERATION_CANCELLED = 15


class CoordinateFrame(enum.IntEnum):
    """Coordinate frames of mission items and setpoints (MAV_FRAME numbering)."""

    GLOBAL = 0
    LOCAL_NED = 1
    MISSION = 2
    GLOBAL_RELATIVE_ALT = 3
    LOCAL_ENU = 4
    GLOBAL_INT = 5
    GLOBAL_RELATIVE_ALT_INT = 6
    LOCAL_OFFSET_NED = 7
    BODY_NED = 8
    BODY_OFFSET_NED = 9
    GLOBAL_TERRAIN_ALT = 10
    GLOBAL_TERRAIN_ALT_INT = 11
    BODY_FRD = 12


class MissionType(enum.IntEnum):
    """Which plan a mission item belongs to (MAV_MISSION_TYPE numbering)."""

    MISSION = 0
    FENCE = 1
    RALLY = 2
    ALL = 255


class FlightMode(enum.Enum):
    """PX4 modes as (main_mode, sub_mode); custom_mode = (main << 16) | (sub << 24)."""

    MANUAL = (1, 0)
    ALTCTL = (2, 0)
    POSCTL = (3, 0)
    AUTO_READY = (4, 1)
    AUTO_TAKEOFF = (4, 2)
    AUTO_LOITER = (4, 3)
    AUTO_MISSION = (4, 4)
    AUTO_RTL = (4, 5)
    AUTO_LAND = (4, 6)
    AUTO_PRECLAND = (4, 9)
    ACRO = (5, 0)
    OFFBOARD = (6, 0)
    STABILIZED = (7, 0)

    @property
    def main_mode(self) -> int:
        return self.value[0]

    @property
    def sub_mode(self) -> int:
        return self.value[1]

    @property
    def custom_mode(self) -> int:
        return (self.value[0] << 16) | (self.value[1] << 24)

    @classmethod
    def from_custom_mode(cls, custom_mode: int) -> FlightMode:
        main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
        for mode in cls:
            if mode.value == (main, sub):
                return mode
        # PX4 treats AUTO with sub 0 as AUTO_LOITER-compatible only through DO_SET_MODE param3.
        raise ValueError(f"unknown PX4 custom mode main={main} sub={sub} (0x{custom_mode:08x})")


@dataclass(frozen=True, slots=True)
class CommandResult:
    """Outcome of a command (a `CommandOutcome`) and an optional STATUSTEXT-worthy reason."""

    result: int
    reason: str = ""


@dataclass(frozen=True, slots=True)
class MissionItem:
    """One MISSION_ITEM_INT, as on the wire: x, y are degE7 for global frames (see
    `is_global`), metres x 1e4 for local frames, and the raw param5/param6 otherwise
    (MAV_FRAME_MISSION). Legacy float MISSION_ITEMs are converted to this form on upload."""

    seq: int
    frame: int
    command: int
    current: int = 0
    autocontinue: int = 1
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0
    y: int = 0
    z: float = 0.0
    mission_type: int = 0

    # Added by mavlink_bridge (E1): convenience views of the wire fields.
    @property
    def is_global(self) -> bool:
        """True for the MAV_FRAME_GLOBAL* frames (0, 3, 5, 6, 10, 11)."""
        return self.frame in GLOBAL_FRAMES

    @property
    def lat_deg(self) -> float:
        return self.x * 1e-7

    @property
    def lon_deg(self) -> float:
        return self.y * 1e-7


GLOBAL_FRAMES = frozenset(
    {
        CoordinateFrame.GLOBAL,
        CoordinateFrame.GLOBAL_RELATIVE_ALT,
        CoordinateFrame.GLOBAL_INT,
        CoordinateFrame.GLOBAL_RELATIVE_ALT_INT,
        CoordinateFrame.GLOBAL_TERRAIN_ALT,
        CoordinateFrame.GLOBAL_TERRAIN_ALT_INT,
    }
)


@dataclass(frozen=True, slots=True)
class MissionCheck:
    """Result of validating an uploaded mission (a `MissionOutcome`) and the reason if refused."""

    result: int
    reason: str = ""


@dataclass(frozen=True, slots=True)
class OffboardSetpoint:
    """A SET_POSITION_TARGET_*/SET_ATTITUDE_TARGET, decoded. NaN/None fields are 'not set'.

    `type_mask` is the MAVLink POSITION_TARGET_TYPEMASK as received (bit set = ignore), so the
    vehicle can tell position / velocity / acceleration / yaw / yaw-rate setpoints apart.
    """

    time_s: float
    type_mask: int
    frame: int
    position_ned_m: tuple[float, float, float] | None = None
    velocity_ned_m_s: tuple[float, float, float] | None = None
    acceleration_ned_m_s2: tuple[float, float, float] | None = None
    yaw_rad: float | None = None
    yaw_rate_rad_s: float | None = None
    # Global setpoints (SET_POSITION_TARGET_GLOBAL_INT): degrees and metres in `frame`.
    lat_deg: float | None = None
    lon_deg: float | None = None
    alt_m: float | None = None
    # SET_ATTITUDE_TARGET
    attitude_quaternion: tuple[float, float, float, float] | None = None
    body_rate_rad_s: tuple[float, float, float] | None = None
    thrust: float | None = None


@dataclass(frozen=True, slots=True)
class VehicleEvent:
    """Something the vehicle wants announced once (the server turns it into MAVLink messages).

    kind: "statustext" (severity, text), "mission_item_reached" (seq), "camera_trigger"
    (seq, time_usec, lat/lon/alt), "camera_image_captured" (index, lat/lon/alt, relative alt,
    time_usec, quaternion, file_url).
    """

    kind: str
    data: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class SensorHealth:
    """What SYS_STATUS's present/enabled/health bits and MAVSDK's health() are built from."""

    gyro: bool = True
    accel: bool = True
    mag: bool = True
    baro: bool = True
    gps: bool = True
    local_position_ok: bool = True
    global_position_ok: bool = True
    home_position_ok: bool = True
    battery: bool = True
    # Added by mavlink_bridge (E1): SYS_STATUS PREARM_CHECK health bit (MAVSDK is_armable, QGC
    # "Ready to fly"); False while arming checks fail.
    prearm_check: bool = True


@dataclass(frozen=True, slots=True)
class GroundTruth:
    """A simulator's true state (PX4 SITL streams it as HIL_STATE_QUATERNION): degrees, metres,
    NED velocity m/s, attitude quaternion w, x, y, z (NED/FRD), body rates FRD rad/s."""

    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    velocity_ned_m_s: tuple[float, float, float]
    attitude_quaternion: tuple[float, float, float, float]
    body_rate_frd_rad_s: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True, slots=True)
class VehicleTelemetry:
    """One snapshot of everything the telemetry streams report (taken once per server tick)."""

    time_boot_ms: int
    armed: bool
    mode: FlightMode
    landed_state: int  # flightcore.commander.landing LANDED_* (MAV_LANDED_STATE numbering)
    # Local NED (origin = EKF origin / home), FRD body
    position_ned_m: tuple[float, float, float]
    velocity_ned_m_s: tuple[float, float, float]
    attitude_rpy_rad: tuple[float, float, float]  # roll, pitch, yaw (NED yaw, 0 = North)
    body_rate_frd_rad_s: tuple[float, float, float]
    attitude_quaternion: tuple[float, float, float, float]  # w, x, y, z (NED/FRD)
    # Global
    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    relative_alt_m: float
    home_lat_deg: float
    home_lon_deg: float
    home_alt_amsl_m: float
    # Raw GPS (as the receiver reports it, with its noise and delay)
    gps_fix_type: int
    gps_satellites: int
    gps_lat_deg: float
    gps_lon_deg: float
    gps_alt_amsl_m: float
    gps_eph_m: float
    gps_epv_m: float
    # Power
    battery_voltage_v: float
    battery_current_a: float
    battery_remaining_pct: int
    battery_consumed_mah: float
    throttle_pct: int
    health: SensorHealth
    # Mission progress
    mission_current_seq: int
    mission_count: int
    mission_state: int  # MISSION_STATE (MAVLink common)
    # Extra for VFR_HUD / ALTITUDE
    groundspeed_m_s: float = 0.0
    climb_rate_m_s: float = 0.0
    heading_deg: int = 0
    # Added by mavlink_bridge (E1): armed in a failsafe -> HEARTBEAT system_status CRITICAL.
    failsafe: bool = False
    # Added by mavlink_bridge: UTC of this snapshot (SYSTEM_TIME; 0 = unknown) and, from a simulator,
    # its ground truth (HIL_STATE_QUATERNION, streamed only on request as PX4 SITL does).
    time_unix_usec: int = 0
    ground_truth: GroundTruth | None = None


@runtime_checkable
class ParameterPort(Protocol):
    """The parameter store (flightcore.api.parameters.ParamStore): names, types, ranges and
    values; the vehicle registers its PX4-named parameters and gains there and reads them back."""

    @property
    def parameters(self) -> ParamStore: ...


@runtime_checkable
class StatePort(Protocol):
    """What the telemetry streams, the heartbeat and the event announcer read."""

    def telemetry(self) -> VehicleTelemetry: ...

    def drain_events(self) -> Sequence[VehicleEvent]:
        """Events since the last call (STATUSTEXT, item reached, camera)."""
        ...

    def on_gcs_heartbeat(self, time_s: float) -> None:
        """A ground station is alive (for the NAV_DLL_ACT and COM_OF_LOSS_T failsafes)."""
        ...


@runtime_checkable
class CommandPort(Protocol):
    """COMMAND_LONG / COMMAND_INT / SET_MODE: every method returns quickly and never raises for
    bad input; a refusal is a `CommandResult` with a reason."""

    def arm(self, force: bool = False) -> CommandResult: ...

    def disarm(self, force: bool = False) -> CommandResult: ...

    def set_mode(self, mode: FlightMode) -> CommandResult: ...

    def takeoff(
        self,
        altitude_amsl_m: float | None = None,
        yaw_rad: float | None = None,
        lat_deg: float | None = None,
        lon_deg: float | None = None,
    ) -> CommandResult: ...

    def land(self) -> CommandResult: ...

    def return_to_launch(self) -> CommandResult: ...

    def start_mission(self, first_seq: int = 0, last_seq: int = -1) -> CommandResult: ...

    def set_mission_current(self, seq: int) -> CommandResult: ...

    def reposition(
        self,
        lat_deg: float | None,
        lon_deg: float | None,
        alt_amsl_m: float | None,
        yaw_rad: float | None = None,
        ground_speed_m_s: float | None = None,
    ) -> CommandResult: ...

    def change_speed(self, speed_m_s: float) -> CommandResult: ...


@runtime_checkable
class CameraPort(Protocol):
    def camera_command(self, command: int, params: tuple[float, ...]) -> CommandResult:
        """DO_SET_CAM_TRIGG_DIST, DO_DIGICAM_CONTROL, IMAGE_START_CAPTURE, IMAGE_STOP_CAPTURE."""
        ...


@runtime_checkable
class OffboardPort(Protocol):
    def offboard_setpoint(self, setpoint: OffboardSetpoint) -> None: ...


@runtime_checkable
class MissionPort(Protocol):
    """Mission storage (mission_type MISSION; fence/rally are answered empty by the bridge). A
    refused upload is a `MissionCheck` with a reason."""

    def check_mission(self, items: Sequence[MissionItem]) -> MissionCheck: ...

    def set_mission(self, items: Sequence[MissionItem]) -> None: ...

    def mission(self) -> Sequence[MissionItem]: ...

    def clear_mission(self) -> None: ...

    def set_mission_current(self, seq: int) -> CommandResult: ...


@runtime_checkable
class VehicleBackend(ParameterPort, StatePort, CommandPort, CameraPort, OffboardPort, MissionPort, Protocol):
    """Every port: what a whole vehicle (flightcore's Commander) offers the bridge's server."""
