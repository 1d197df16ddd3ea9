"""Missions: the upload check (`check_mission`) and the executor (`MissionExecutor`).

Supported items (everything else is refused at upload with MAV_MISSION_UNSUPPORTED and the item's
number and command, never skipped in flight):

| MAV_CMD | id | what the executor does |
|---|---|---|
| NAV_WAYPOINT | 16 | cubic leg to the point, then hold p1 s (reached: see below) |
| NAV_LOITER_UNLIM | 17 | go there and hold until the mission is changed |
| NAV_LOITER_TIME | 19 | go there (0/0 = here) and hold p1 s |
| NAV_RETURN_TO_LAUNCH | 20 | ends the mission and switches to AUTO.RTL |
| NAV_LAND | 21 | fly to the point (0/0 = here) at the current altitude, land; reached at touchdown |
| NAV_TAKEOFF | 22 | climb vertically to z (NaN = MIS_TAKEOFF_ALT) |
| NAV_DELAY | 93 | hold here p1 s (time-of-day delays, p1 < 0, are refused) |
| DO_JUMP | 177 | jump to item p1, p2 times (a cycle without navigation: see below) |
| DO_CHANGE_SPEED | 178 | cruise speed p2 m/s (<= 0 or NaN: unchanged) |
| DO_DIGICAM_CONTROL | 203 | camera (flightcore.commander.camera) |
| DO_SET_CAM_TRIGG_DIST | 206 | camera |
| IMAGE_START_CAPTURE, IMAGE_STOP_CAPTURE | 2000, 2001 | camera |

NAV_WAYPOINT: p4 is the yaw in degrees (NaN keeps the yaw), a NaN z keeps the altitude; the point
is reached inside p2 (or NAV_ACC_RAD) horizontally and NAV_MC_ALT_RAD vertically. DO_JUMP: more
than `MAX_JUMPS_WITHOUT_NAV` jumps with no navigation item completed in between end in "DO JUMP is
cycling, giving up" and a hold.

A navigation item that needs a position must use a global frame (GLOBAL, GLOBAL_RELATIVE_ALT and
their _INT forms); local and terrain frames are refused (MAV_MISSION_UNSUPPORTED_FRAME).
Starting a mission on the ground whose first navigation item is not a takeoff climbs first to
max(MIS_TAKEOFF_ALT, the item's altitude), as PX4's mission takeoff does.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from typing import Protocol

from flightcore.api.command_names import MAV_CMD_NAMES
from flightcore.api.vehicle import (
    CommandOutcome,
    CoordinateFrame,
    MissionCheck,
    MissionItem,
    MissionOutcome,
    MissionType,
)
from flightcore.commander.camera import CAMERA_COMMANDS, CameraTrigger
from flightcore.commander.geo import GeoError, LocalFrame
from flightcore.types import Vec3

NAV_WAYPOINT = 16
NAV_LOITER_UNLIM = 17
NAV_LOITER_TIME = 19
NAV_RETURN_TO_LAUNCH = 20
NAV_LAND = 21
NAV_TAKEOFF = 22
NAV_DELAY = 93
DO_JUMP = 177
DO_CHANGE_SPEED = 178
# PX4 `navigator/mission.cpp` read_mission_item follows at most 10 jumps before it says "DO JUMP
# is cycling, giving up". Ours counts jumps since the last *navigation* item completed (DO items
# complete instantly here, so a loop of DO items alone would spin inside one tick).
MAX_JUMPS_WITHOUT_NAV = 10

NAV_COMMANDS = frozenset(
    {NAV_WAYPOINT, NAV_LOITER_UNLIM, NAV_LOITER_TIME, NAV_RETURN_TO_LAUNCH, NAV_LAND, NAV_TAKEOFF, NAV_DELAY}
)
SUPPORTED_COMMANDS = NAV_COMMANDS | {DO_JUMP, DO_CHANGE_SPEED} | CAMERA_COMMANDS
_POSITIONED = frozenset({NAV_WAYPOINT, NAV_LOITER_UNLIM, NAV_LOITER_TIME, NAV_LAND, NAV_TAKEOFF})
GLOBAL_FRAMES = frozenset(
    {
        CoordinateFrame.GLOBAL,
        CoordinateFrame.GLOBAL_RELATIVE_ALT,
        CoordinateFrame.GLOBAL_INT,
        CoordinateFrame.GLOBAL_RELATIVE_ALT_INT,
    }
)
RELATIVE_FRAMES = frozenset({CoordinateFrame.GLOBAL_RELATIVE_ALT, CoordinateFrame.GLOBAL_RELATIVE_ALT_INT})

# MISSION_STATE (MAVLink common, MISSION_CURRENT.mission_state)
MISSION_STATE_NO_MISSION = 1
MISSION_STATE_NOT_STARTED = 2
MISSION_STATE_ACTIVE = 3
MISSION_STATE_PAUSED = 4
MISSION_STATE_COMPLETE = 5


def command_name(command: int) -> str:
    name = MAV_CMD_NAMES.get(command)
    return name if name is not None else f"MAV_CMD {command}"


def _finite(v: float) -> bool:
    return isinstance(v, (int, float)) and math.isfinite(v)


def has_position(item: MissionItem) -> bool:
    return not (item.x == 0 and item.y == 0)


def check_mission(items: Sequence[MissionItem], home_alt_amsl_m: float | None = None) -> MissionCheck:
    """Accept a mission only if every item can be flown. Never raises."""
    n = len(items)
    for i, it in enumerate(items):
        if not isinstance(it, MissionItem):
            return MissionCheck(MissionOutcome.ERROR, f"item {i}: not a mission item")
        where = f"item {i} ({command_name(it.command)})"
        if it.seq != i:
            return MissionCheck(MissionOutcome.INVALID_SEQUENCE, f"item {i}: has seq {it.seq}")
        if it.mission_type != MissionType.MISSION:
            return MissionCheck(MissionOutcome.UNSUPPORTED, f"{where}: mission_type {it.mission_type}")
        if it.command not in SUPPORTED_COMMANDS:
            return MissionCheck(
                MissionOutcome.UNSUPPORTED, f"{where}: command {it.command} is not supported by this vehicle"
            )
        p = (it.param1, it.param2, it.param3, it.param4)
        if any(isinstance(v, (int, float)) and math.isinf(v) for v in (*p, it.z)):
            return MissionCheck(MissionOutcome.INVALID, f"{where}: infinite parameter")
        if it.command in _POSITIONED:
            if it.frame not in GLOBAL_FRAMES:
                return MissionCheck(
                    MissionOutcome.UNSUPPORTED_FRAME,
                    f"{where}: frame {it.frame} not supported (use a global frame)",
                )
            needs_pos = it.command in (NAV_WAYPOINT, NAV_LOITER_UNLIM)
            if needs_pos and not has_position(it):
                return MissionCheck(MissionOutcome.INVALID_PARAM5_X, f"{where}: no latitude/longitude")
            if not -900_000_000 <= it.x <= 900_000_000:
                return MissionCheck(
                    MissionOutcome.INVALID_PARAM5_X, f"{where}: latitude {it.x / 1e7} out of range"
                )
            if not -1_800_000_000 <= it.y <= 1_800_000_000:
                return MissionCheck(
                    MissionOutcome.INVALID_PARAM6_Y, f"{where}: longitude {it.y / 1e7} out of range"
                )
            if _finite(it.z) and it.command != NAV_LAND:
                rel = (
                    it.z
                    if it.frame in RELATIVE_FRAMES
                    else (it.z - home_alt_amsl_m if home_alt_amsl_m is not None else 0.0)
                )
                if rel < 0.0:
                    return MissionCheck(
                        MissionOutcome.INVALID_PARAM7, f"{where}: altitude {rel:.1f} m below home"
                    )
                if rel > 10_000.0:
                    return MissionCheck(
                        MissionOutcome.INVALID_PARAM7,
                        f"{where}: altitude {rel:.1f} m above home is out of range",
                    )
        if it.command == NAV_WAYPOINT:
            if _finite(it.param1) and it.param1 < 0.0:
                return MissionCheck(MissionOutcome.INVALID_PARAM1, f"{where}: negative hold time")
            if _finite(it.param2) and it.param2 < 0.0:
                return MissionCheck(MissionOutcome.INVALID_PARAM2, f"{where}: negative acceptance radius")
        if it.command in (NAV_LOITER_TIME, NAV_DELAY) and not (_finite(it.param1) and it.param1 >= 0.0):
            return MissionCheck(
                MissionOutcome.UNSUPPORTED if it.command == NAV_DELAY else MissionOutcome.INVALID_PARAM1,
                f"{where}: needs a delay in seconds >= 0 in param1 (time-of-day delays are not supported)",
            )
        if it.command == DO_JUMP:
            if (
                not _finite(it.param1)
                or int(it.param1) != it.param1
                or not 0 <= it.param1 < n
                or int(it.param1) == i
            ):
                return MissionCheck(
                    MissionOutcome.INVALID_PARAM1,
                    f"{where}: jump target {it.param1} is not another item of 0..{n - 1}",
                )
            if not _finite(it.param2) or it.param2 < 0 or int(it.param2) != it.param2:
                return MissionCheck(
                    MissionOutcome.INVALID_PARAM2,
                    f"{where}: repeat count {it.param2} must be an integer >= 0",
                )
        if it.command in CAMERA_COMMANDS:
            r = CameraTrigger().command(
                it.command, (it.param1, it.param2, it.param3, it.param4, float(it.x), float(it.y), it.z)
            )
            if r.result != CommandOutcome.ACCEPTED:
                return MissionCheck(MissionOutcome.INVALID, f"{where}: {r.reason}")
    return MissionCheck(MissionOutcome.ACCEPTED)


def check_distances(
    items: Sequence[MissionItem],
    frame: LocalFrame,
    max_first_m: float,
    max_between_m: float,
    max_range_m: float,
) -> MissionCheck | None:
    """Why a mission's waypoints are too far apart, or None (issue 16 #6).

    PX4's MissionFeasibilityChecker refuses a mission whose first waypoint is more than
    MIS_DIST_1WP from home ("First waypoint too far away") or two subsequent waypoints more than
    MIS_DIST_WPS apart (PX4 1.12 `checkDistancesBetweenWaypoints`); a limit <= 0 is off. Any
    waypoint beyond `max_range_m` (the farthest target a command may set) is always refused, so
    nothing accepted here is cut short in flight."""
    previous: tuple[int, float, float] | None = None
    for i, it in enumerate(items):
        if it.command not in _POSITIONED or not has_position(it):
            continue
        try:
            x, y, _ = frame.to_local(it.x / 1e7, it.y / 1e7, frame.home_alt_m)
        except GeoError as exc:
            return MissionCheck(MissionOutcome.INVALID, f"item {i}: {exc}")
        from_home = math.hypot(x, y)
        where = f"item {i} ({command_name(it.command)})"
        if from_home > max_range_m:
            return MissionCheck(
                MissionOutcome.INVALID,
                f"{where}: waypoint too far away: "
                f"{from_home / 1000:.1f} km from home, {max_range_m / 1000:.0f} km max",
            )
        if previous is None and 0.0 < max_first_m < from_home:
            return MissionCheck(
                MissionOutcome.INVALID,
                f"{where}: first waypoint too far away: "
                f"{from_home / 1000:.1f} km from home, MIS_DIST_1WP {max_first_m / 1000:.1f} km",
            )
        if previous is not None and max_between_m > 0.0:
            gap = math.hypot(x - previous[1], y - previous[2])
            if gap > max_between_m:
                return MissionCheck(
                    MissionOutcome.INVALID,
                    f"{where}: waypoint too far from item {previous[0]}: {gap / 1000:.1f} km, "
                    f"MIS_DIST_WPS {max_between_m / 1000:.1f} km",
                )
        previous = (i, x, y)
    return None


class MissionHost(Protocol):
    """What the executor needs from the commander (implemented by `Commander._MissionPort`)."""

    @property
    def t_s(self) -> float: ...
    @property
    def landed(self) -> bool: ...

    def position(self) -> Vec3: ...
    def yaw(self) -> float: ...
    def param(self, name: str) -> float: ...
    def start_leg(self, target: Vec3, yaw: float | None, takeoff: bool = False) -> None: ...
    def leg_done(self) -> bool: ...
    def hold_here(self) -> None: ...
    def start_land(self) -> None: ...
    def set_cruise(self, speed_m_s: float | None) -> None: ...
    def camera_command(self, command: int, params: tuple[float, ...]) -> None: ...
    def reached(self, seq: int) -> None: ...
    def finished(self, return_to_launch: bool) -> None: ...
    def abandoned(self, reason: str) -> None: ...


class _Phase(enum.Enum):
    START = 0
    CLIMB = 1  # mission started on the ground: implicit takeoff
    MOVE = 2
    HOLD = 3
    LAND = 4


def yaw_from_item_deg(p4: float) -> float | None:
    """NAV_WAYPOINT param4 is a NED heading in degrees; ours is ENU psi (yaw_ned = pi/2 - psi)."""
    return math.pi / 2.0 - math.radians(p4) if _finite(p4) else None


class MissionExecutor:
    """Runs a checked mission item by item; `update` once per tick while in AUTO.MISSION."""

    def __init__(self, items: Sequence[MissionItem], frame: LocalFrame) -> None:
        self.items = tuple(items)
        self.frame = frame
        self.current = 0
        self.state = MISSION_STATE_NOT_STARTED if self.items else MISSION_STATE_NO_MISSION
        self._phase = _Phase.START
        self._jumps: dict[int, int] = {}
        self._jumps_without_nav = 0
        self._hold_until = 0.0
        self._target: Vec3 = (0.0, 0.0, 0.0)

    @property
    def valid(self) -> bool:
        return bool(self.items)

    def set_current(self, seq: int) -> bool:
        if not 0 <= seq < len(self.items):
            return False
        self.current = seq
        self._phase = _Phase.START
        if self.state == MISSION_STATE_COMPLETE:
            self.state = MISSION_STATE_NOT_STARTED
        return True

    def start(self) -> None:
        """(Re)enter mission mode: restart after completion, else resume the current item."""
        if self.state == MISSION_STATE_COMPLETE:
            self.current = 0
            self._jumps.clear()
        if self.state in (MISSION_STATE_COMPLETE, MISSION_STATE_NOT_STARTED):
            self._jumps.clear()
        self.state = MISSION_STATE_ACTIVE if self.items else MISSION_STATE_NO_MISSION
        self._phase = _Phase.START

    def pause(self) -> None:
        if self.state == MISSION_STATE_ACTIVE:
            self.state = MISSION_STATE_PAUSED

    # -- item geometry ---------------------------------------------------------------------
    def item_position(self, it: MissionItem, here: Vec3) -> Vec3:
        """Local ENU target of a positioned item; 0/0 lat/lon = here, NaN z = current altitude."""
        lat: float | None
        lon: float | None
        if has_position(it):
            lat, lon = it.x / 1e7, it.y / 1e7
        else:
            lat = lon = None
        if _finite(it.z):
            alt = it.z + self.frame.home_alt_m if it.frame in RELATIVE_FRAMES else it.z
        else:
            alt = None
        if lat is None or lon is None:  # both or neither
            x, y = here[0], here[1]
        else:
            try:
                x, y, _ = self.frame.to_local(lat, lon, self.frame.home_alt_m)
            except GeoError:
                x, y = here[0], here[1]
        z = here[2] if alt is None else alt - self.frame.home_alt_m
        return (x, y, z)

    # -- execution ---------------------------------------------------------------------------
    def update(self, host: MissionHost) -> None:
        if self.state != MISSION_STATE_ACTIVE:
            return
        for _ in range(4 * len(self.items) + 4):  # DO items complete instantly; bound the loop
            it = self.items[self.current]
            if not self._step(it, host):
                return
            host.reached(self.current)
            if it.command == NAV_RETURN_TO_LAUNCH:
                self.state = MISSION_STATE_COMPLETE
                host.finished(return_to_launch=True)
                return
            nxt = self.current + 1
            if it.command in NAV_COMMANDS:
                self._jumps_without_nav = 0
            if it.command == DO_JUMP:
                done = self._jumps.get(self.current, 0)
                if done < int(it.param2):
                    self._jumps[self.current] = done + 1
                    nxt = int(it.param1)
                    self._jumps_without_nav += 1
                    if self._jumps_without_nav > MAX_JUMPS_WITHOUT_NAV:
                        self._jumps_without_nav = 0
                        self.state = MISSION_STATE_PAUSED
                        host.abandoned("DO JUMP is cycling, giving up")
                        return
            self._phase = _Phase.START
            if nxt >= len(self.items):
                self.state = MISSION_STATE_COMPLETE
                host.finished(return_to_launch=False)
                return
            self.current = nxt

    def _step(self, it: MissionItem, host: MissionHost) -> bool:
        """Advance item `it`; True when it is complete."""
        c = it.command
        if c == DO_JUMP:
            return True
        if c == DO_CHANGE_SPEED:
            host.set_cruise(it.param2 if _finite(it.param2) and it.param2 > 0.0 else None)
            return True
        if c in CAMERA_COMMANDS:
            host.camera_command(
                c, (it.param1, it.param2, it.param3, it.param4, float(it.x), float(it.y), it.z)
            )
            return True
        if c == NAV_RETURN_TO_LAUNCH:
            return True
        if self._phase is _Phase.START:
            here = host.position()
            if c == NAV_DELAY:
                host.hold_here()
                self._hold_until = host.t_s + it.param1
                self._phase = _Phase.HOLD
                return False
            target = self.item_position(it, here)
            if c == NAV_TAKEOFF:
                if not _finite(it.z):
                    target = (here[0], here[1], host.param("MIS_TAKEOFF_ALT"))
                target = (here[0], here[1], max(target[2], here[2]))
                self._target = target
                host.start_leg(target, None, takeoff=True)
                self._phase = _Phase.MOVE
                return False
            if c == NAV_LAND:
                target = (target[0], target[1], here[2])
            self._target = target
            if host.landed:
                climb = max(host.param("MIS_TAKEOFF_ALT"), target[2])
                host.start_leg((here[0], here[1], climb), None, takeoff=True)
                self._phase = _Phase.CLIMB
                return False
            host.start_leg(target, yaw_from_item_deg(it.param4) if c == NAV_WAYPOINT else None)
            self._phase = _Phase.MOVE
            return False
        if self._phase is _Phase.CLIMB:
            if host.leg_done():
                host.start_leg(self._target, yaw_from_item_deg(it.param4) if c == NAV_WAYPOINT else None)
                self._phase = _Phase.MOVE
            return False
        if self._phase is _Phase.MOVE:
            if not host.leg_done() or not self._arrived(it, host):
                return False
            if c == NAV_TAKEOFF:
                return True
            if c == NAV_LAND:
                host.start_land()
                self._phase = _Phase.LAND
                return False
            if c == NAV_LOITER_UNLIM:
                self._phase = _Phase.HOLD
                self._hold_until = math.inf
                return False
            hold = it.param1 if _finite(it.param1) and it.param1 > 0.0 else 0.0
            if hold <= 0.0:
                return True
            self._hold_until = host.t_s + hold
            self._phase = _Phase.HOLD
            return False
        if self._phase is _Phase.HOLD:
            return host.t_s >= self._hold_until
        if self._phase is _Phase.LAND:
            return host.landed
        return False

    def _arrived(self, it: MissionItem, host: MissionHost) -> bool:
        p = host.position()
        radius = (
            it.param2
            if it.command == NAV_WAYPOINT and _finite(it.param2) and it.param2 > 0.0
            else host.param("NAV_ACC_RAD")
        )
        dh = math.hypot(p[0] - self._target[0], p[1] - self._target[1])
        dz = abs(p[2] - self._target[2])
        return dh <= radius and dz <= max(host.param("NAV_MC_ALT_RAD"), 0.05)
