"""MAVLink mission items for a survey: the one representation both exporters (`.plan`, WPL) write and
`survey show` reads back.

Commands and parameters follow MAVLink common.xml and QGC's survey expansion
(docs/references.md S2): take-off, a ground-speed change, per lane the entry waypoint, camera
start/stop at the capture runs, the exit waypoint, then LAND at the last lane end (as Table 6.1 does) or
RTL. Three trigger styles:

- ``distance``: ``DO_SET_CAM_TRIGG_DIST [d, 0, 1, 0, 0, 0, 0]`` at the first capture of a run ("trigger
  once immediately", then every d metres), ``[0, 0, 0, ...]`` half a pitch after its last capture (we
  send trigger-once = 0 on stop so no extra photo is taken; QGC sends 1);
- ``time``: ``IMAGE_START_CAPTURE [0, interval_s, 0, 0, NaN, NaN, NaN]`` at the first capture and
  ``IMAGE_STOP_CAPTURE [0, NaN, ...]`` after the last (interval = pitch / speed; assumes steady speed);
- ``waypoint`` (QGC's hover-and-capture): a waypoint with a hold at every capture followed by
  ``IMAGE_START_CAPTURE [0, 0, 1, 0, NaN, NaN, NaN]`` (one photo).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from survey.pattern import Pattern

# MAV_CMD (common.xml)
NAV_WAYPOINT = 16
NAV_RETURN_TO_LAUNCH = 20
NAV_LAND = 21
NAV_TAKEOFF = 22
DO_CHANGE_SPEED = 178
DO_SET_CAM_TRIGG_DIST = 206
IMAGE_START_CAPTURE = 2000
IMAGE_STOP_CAPTURE = 2001
COMMAND_NAMES = {
    NAV_WAYPOINT: "NAV_WAYPOINT",
    NAV_RETURN_TO_LAUNCH: "NAV_RETURN_TO_LAUNCH",
    NAV_LAND: "NAV_LAND",
    NAV_TAKEOFF: "NAV_TAKEOFF",
    DO_CHANGE_SPEED: "DO_CHANGE_SPEED",
    DO_SET_CAM_TRIGG_DIST: "DO_SET_CAM_TRIGG_DIST",
    IMAGE_START_CAPTURE: "IMAGE_START_CAPTURE",
    IMAGE_STOP_CAPTURE: "IMAGE_STOP_CAPTURE",
}
NAV_COMMANDS = frozenset({NAV_WAYPOINT, NAV_LAND, NAV_TAKEOFF})  # those that carry lat/lon/alt
# MAV_FRAME
FRAME_GLOBAL = 0
FRAME_MISSION = 2
FRAME_GLOBAL_RELATIVE_ALT = 3
SPEED_TYPE_GROUNDSPEED = 1
TRIGGERS = ("distance", "time", "waypoint")
ENDS = ("land", "rtl")
NAN = float("nan")


@dataclass(frozen=True, slots=True)
class MissionItem:
    """One MAVLink mission item; `params` are p1..p7 (p5/p6 = lat/lon in degrees for NAV commands)."""

    command: int
    frame: int
    params: tuple[float, float, float, float, float, float, float]
    autocontinue: bool = True

    def __post_init__(self) -> None:
        if len(self.params) != 7:
            raise ValueError(f"a mission item has 7 params, got {len(self.params)}")

    @property
    def name(self) -> str:
        return COMMAND_NAMES.get(self.command, f"MAV_CMD_{self.command}")

    @property
    def is_nav(self) -> bool:
        return self.command in NAV_COMMANDS

    def same_as(self, other: MissionItem, tol: float = 1e-9) -> bool:
        """Equal up to `tol`, NaN equal to NaN (QGC writes NaN params as null)."""
        if (self.command, self.frame, self.autocontinue) != (other.command, other.frame, other.autocontinue):
            return False
        for a, b in zip(self.params, other.params):
            if math.isnan(a) or math.isnan(b):
                if not (math.isnan(a) and math.isnan(b)):
                    return False
            elif abs(a - b) > tol * max(1.0, abs(a)):
                return False
        return True


@dataclass(frozen=True, slots=True)
class Mission:
    """`pre` (take-off, speed), `survey` (what QGC keeps inside its Survey item), `post` (land/RTL)."""

    pre: tuple[MissionItem, ...]
    survey: tuple[MissionItem, ...]
    post: tuple[MissionItem, ...]

    @property
    def items(self) -> tuple[MissionItem, ...]:
        return self.pre + self.survey + self.post


def waypoint(lat: float, lon: float, alt_m: float, hold_s: float = 0.0) -> MissionItem:
    # p2 acceptance radius 0 (vehicle default), p3 pass-through, p4 yaw NaN (keep the yaw mode)
    return MissionItem(NAV_WAYPOINT, FRAME_GLOBAL_RELATIVE_ALT, (hold_s, 0.0, 0.0, NAN, lat, lon, alt_m))


def build_mission(
    pattern: Pattern,
    to_latlon: Callable[[float, float], tuple[float, float]],
    home_xy: tuple[float, float],
    altitude_m: float,
    speed_m_s: float,
    trigger: str = "distance",
    end: str = "land",
    hold_s: float = 2.0,
) -> Mission:
    """Mission items for `pattern`; `to_latlon(x, y)` maps local metres to (lat, lon) degrees."""
    if trigger not in TRIGGERS:
        raise ValueError(f"trigger must be one of {', '.join(TRIGGERS)}, got {trigger!r}")
    if end not in ENDS:
        raise ValueError(f"end must be one of {', '.join(ENDS)}, got {end!r}")
    pitch = pattern.spec.photo_spacing_m
    hlat, hlon = to_latlon(*home_xy)
    pre = (
        MissionItem(NAV_TAKEOFF, FRAME_GLOBAL_RELATIVE_ALT, (0.0, 0.0, 0.0, NAN, hlat, hlon, altitude_m)),
        MissionItem(
            DO_CHANGE_SPEED, FRAME_MISSION, (SPEED_TYPE_GROUNDSPEED, speed_m_s, -1.0, 0.0, 0.0, 0.0, 0.0)
        ),
    )
    items: list[MissionItem] = []
    last_xy: list[tuple[float, float] | None] = [None]

    def goto(xy: tuple[float, float], hold: float = 0.0) -> None:
        if last_xy[0] is not None and math.dist(last_xy[0], xy) < 1e-3 and hold == 0.0:
            return  # already there
        lat, lon = to_latlon(*xy)
        items.append(waypoint(lat, lon, altitude_m, hold))
        last_xy[0] = xy

    for lane in pattern.lanes:
        goto(lane.start_xy)
        if trigger == "waypoint":
            for c in lane.captures:
                goto(c, hold_s)
                items.append(
                    MissionItem(IMAGE_START_CAPTURE, FRAME_MISSION, (0.0, 0.0, 1.0, 0.0, NAN, NAN, NAN))
                )
        else:
            direction = _unit(lane.start_xy, lane.end_xy)
            for first, last in lane.runs:
                goto(lane.captures[first])
                if trigger == "distance":
                    items.append(
                        MissionItem(
                            DO_SET_CAM_TRIGG_DIST, FRAME_MISSION, (pitch, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0)
                        )
                    )
                else:
                    interval_s = pitch / speed_m_s
                    items.append(
                        MissionItem(
                            IMAGE_START_CAPTURE, FRAME_MISSION, (0.0, interval_s, 0.0, 0.0, NAN, NAN, NAN)
                        )
                    )
                # Stop half a pitch after the last capture (or at the lane end if that comes first):
                # the next photo would be a whole pitch after it.
                lx, ly = lane.captures[last]
                to_end = math.dist((lx, ly), lane.end_xy)
                step = min(pitch / 2.0, to_end)
                goto(
                    (lx + direction[0] * step, ly + direction[1] * step)
                    if step > 1e-3
                    else lane.captures[last]
                )
                if trigger == "distance":
                    items.append(
                        MissionItem(DO_SET_CAM_TRIGG_DIST, FRAME_MISSION, (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
                    )
                else:
                    items.append(
                        MissionItem(IMAGE_STOP_CAPTURE, FRAME_MISSION, (0.0, NAN, NAN, NAN, NAN, NAN, NAN))
                    )
        goto(lane.end_xy)
    if end == "land":
        lat, lon = to_latlon(*pattern.lanes[-1].end_xy)
        post = (MissionItem(NAV_LAND, FRAME_GLOBAL_RELATIVE_ALT, (0.0, 0.0, 0.0, NAN, lat, lon, 0.0)),)
    else:
        post = (MissionItem(NAV_RETURN_TO_LAUNCH, FRAME_MISSION, (0.0,) * 7),)
    return Mission(pre, tuple(items), post)


def _unit(a: Sequence[float], b: Sequence[float]) -> tuple[float, float]:
    d = math.dist(a, b)
    if d < 1e-12:
        return (0.0, 0.0)
    return ((b[0] - a[0]) / d, (b[1] - a[1]) / d)


# --- missions read back (`survey show`) -----------------------------------------------------------


class MissionError(ValueError):
    """A mission file cannot be read."""


MAX_DISTANCE_FROM_HOME_M = 50_000.0  # a multirotor survey never leaves this radius


@dataclass(frozen=True, slots=True)
class LoadedMission:
    """Mission items read from a `.plan` or WPL file, with the planned home (lat, lon) and AMSL alt."""

    items: tuple[MissionItem, ...]
    home: tuple[float, float]
    home_alt_m: float
    polygon: tuple[tuple[float, float], ...]  # survey polygon (lat, lon), if the file has one
    speed_m_s: float | None
    source_format: str

    def problems(self) -> list[str]:
        """Semantic checks: coordinates in range, in lat/lon order, near home; known frames."""
        from pyproj import Geod

        geod = Geod(ellps="WGS84")
        out: list[str] = []
        for i, it in enumerate(self.items):
            if it.frame not in (0, 2, 3, 10):
                out.append(f"item {i} ({it.name}): unknown MAV_FRAME {it.frame}")
            if not it.is_nav:
                continue
            lat, lon = it.params[4], it.params[5]
            if math.isnan(lat) or math.isnan(lon):
                if it.command != NAV_LAND:
                    out.append(f"item {i} ({it.name}): no position (params 5/6 are NaN)")
                continue
            if abs(lat) > 90.0:
                out.append(
                    f"item {i} ({it.name}): latitude {lat!r} out of range; params 5 and 6 are "
                    f"latitude, longitude (they look swapped)"
                )
                continue
            if abs(lon) > 180.0:
                out.append(f"item {i} ({it.name}): longitude {lon!r} out of range")
                continue
            _, _, d = geod.inv(self.home[1], self.home[0], lon, lat)
            if d > MAX_DISTANCE_FROM_HOME_M:
                out.append(
                    f"item {i} ({it.name}): {d / 1000:.0f} km from the planned home; are latitude "
                    f"and longitude swapped?"
                )
        return out

    def describe(self) -> dict[str, object]:
        """What the mission flies: counts, path length, expected photos, time at its speed."""
        from pyproj import Geod

        geod = Geod(ellps="WGS84")
        dist = 0.0
        pos: tuple[float, float, float] | None = (self.home[0], self.home[1], 0.0)
        speed = self.speed_m_s
        trig_dist: float | None = None
        active: tuple[str, float, float] | None = None  # kind, start distance, pitch (m or s)
        photos = 0
        altitude = 0.0
        camera_cmds = 0
        waypoints = 0
        end = "none"

        def close(at: float) -> int:
            assert active is not None
            kind, s0, pitch = active
            if kind == "time":
                pitch = pitch * (speed or 0.0)
            return int(math.floor((at - s0) / pitch + 1e-6)) + 1 if pitch > 0 else 1

        for it in self.items:
            if it.is_nav and not math.isnan(it.params[4]):
                alt = 0.0 if it.command == NAV_LAND else it.params[6]
                nxt = (it.params[4], it.params[5], alt)
                if pos is not None:
                    _, _, d = geod.inv(pos[1], pos[0], nxt[1], nxt[0])
                    dist += math.hypot(d, nxt[2] - pos[2])
                pos = nxt
                altitude = max(altitude, alt)
                waypoints += it.command == NAV_WAYPOINT
                if it.command == NAV_LAND:
                    end = "land"
            elif it.command == NAV_RETURN_TO_LAUNCH:
                end = "rtl"
                if pos is not None:
                    _, _, d = geod.inv(pos[1], pos[0], self.home[1], self.home[0])
                    dist += d + pos[2]
                    pos = (self.home[0], self.home[1], 0.0)
            elif it.command == DO_CHANGE_SPEED:
                speed = it.params[1]
            elif it.command == DO_SET_CAM_TRIGG_DIST:
                camera_cmds += 1
                if active is not None:
                    photos += close(dist)
                    active = None
                if it.params[0] > 0:
                    trig_dist = it.params[0]
                    active = ("distance", dist, it.params[0])
            elif it.command == IMAGE_START_CAPTURE:
                camera_cmds += 1
                if it.params[1] > 0 and it.params[2] == 0:
                    active = ("time", dist, it.params[1])
                else:
                    photos += int(it.params[2]) if it.params[2] > 0 else 1
            elif it.command == IMAGE_STOP_CAPTURE:
                camera_cmds += 1
                if active is not None:
                    photos += close(dist)
                    active = None
        if active is not None:
            photos += close(dist)
        area = None
        if len(self.polygon) >= 3:
            lats = [p[0] for p in self.polygon]
            lons = [p[1] for p in self.polygon]
            area = abs(geod.polygon_area_perimeter(lons, lats)[0])
        return {
            "format": self.source_format,
            "items": len(self.items),
            "waypoints": waypoints,
            "camera_commands": camera_cmds,
            "expected_photos": photos,
            "path_length_m": dist,
            "speed_m_s": speed,
            "flight_time_s": dist / speed if speed else None,
            "altitude_m": altitude,
            "trigger_distance_m": trig_dist,
            "survey_area_m2": area,
            "home": list(self.home),
            "ends_with": end,
        }
