"""MAVLink missions the SITL tests, benchmark and docs fly (as a ground station would upload them).

Items are `flightcore.api.vehicle.MissionItem`s in MAV_FRAME_GLOBAL_RELATIVE_ALT_INT (6), the
frame QGC and MAVSDK use: x/y latitude/longitude in degE7, z metres above home.

`thesis_survey_mission` is Table 6.1 (the thesis's square-wave survey, flightcore.trajectory
.TABLE_6_1) as a mission: take off to 5 m, DO_CHANGE_SPEED, the six survey corners, land. The
commander joins waypoints with rest-to-rest cubics (Appendix E's segments) whose PEAK speed is the
cruise speed, 1.5x the mean (flightcore.commander.navigator); Table 6.1 flies a 2 m/s mean
(docs/thesis.md slip 6), so the mission asks for 3 m/s: 18 m in 9 s, 100 m in 50 s, as the table.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from flightcore.api.vehicle import MissionItem
from flightcore.commander.geo import LocalFrame
from flightcore.trajectory import TABLE_6_1

FRAME_GLOBAL_RELATIVE_ALT_INT = 6
FRAME_MISSION = 2
NAV_WAYPOINT, NAV_RETURN_TO_LAUNCH, NAV_LAND, NAV_TAKEOFF, DO_CHANGE_SPEED = 16, 20, 21, 22, 178


def _deg_e7(v: float) -> int:
    return int(round(v * 1e7))


def mission_items(
    latlon_alt: Sequence[tuple[float, float, float]],
    takeoff_alt_m: float | None = None,
    rtl: bool = False,
    land: bool = False,
    hold_s: float = 0.0,
    acceptance_m: float = 1.0,
    speed_m_s: float | None = None,
) -> list[MissionItem]:
    """Waypoints (lat deg, lon deg, metres above home), optionally preceded by a take-off at the
    first one and a DO_CHANGE_SPEED, and followed by land (at the last) or return-to-launch."""
    items: list[MissionItem] = []

    def add(**kw) -> None:
        items.append(MissionItem(seq=len(items), current=1 if not items else 0, **kw))

    if takeoff_alt_m is not None:
        lat, lon, _ = latlon_alt[0]
        add(
            frame=FRAME_GLOBAL_RELATIVE_ALT_INT,
            command=NAV_TAKEOFF,
            param4=math.nan,
            x=_deg_e7(lat),
            y=_deg_e7(lon),
            z=takeoff_alt_m,
        )
    if speed_m_s is not None:  # param1 1 = ground speed, param3 -1 = throttle unchanged
        add(frame=FRAME_MISSION, command=DO_CHANGE_SPEED, param1=1.0, param2=speed_m_s, param3=-1.0)
    for lat, lon, alt in latlon_alt:
        add(
            frame=FRAME_GLOBAL_RELATIVE_ALT_INT,
            command=NAV_WAYPOINT,
            param1=hold_s,
            param2=acceptance_m,
            param4=math.nan,
            x=_deg_e7(lat),
            y=_deg_e7(lon),
            z=alt,
        )
    if land:
        lat, lon, _ = latlon_alt[-1]
        add(
            frame=FRAME_GLOBAL_RELATIVE_ALT_INT,
            command=NAV_LAND,
            param4=math.nan,
            x=_deg_e7(lat),
            y=_deg_e7(lon),
            z=0.0,
        )
    if rtl:
        add(frame=FRAME_MISSION, command=NAV_RETURN_TO_LAUNCH)
    return items


def local_points(
    frame: LocalFrame, east_north_up: Sequence[tuple[float, float, float]]
) -> list[tuple[float, float, float]]:
    """(east, north, up) metres from home -> (lat, lon, relative altitude)."""
    out = []
    for e, n, u in east_north_up:
        lat, lon, _ = frame.to_geodetic((e, n, 0.0))
        out.append((lat, lon, u))
    return out


def thesis_survey_mission(frame: LocalFrame, speed_m_s: float = 3.0) -> list[MissionItem]:
    """Table 6.1 as a mission: take-off to 5 m, the corners with `speed_m_s` peak (cruise) speed
    (3 m/s = the table's 2 m/s mean), land at the last corner."""
    corners = [(x, y, z) for _, x, y, z in TABLE_6_1 if z > 0.0][1:]  # thesis X, Y = east, north
    return mission_items(
        local_points(frame, corners), takeoff_alt_m=TABLE_6_1[1][3], land=True, speed_m_s=speed_m_s
    )


def square_mission(
    frame: LocalFrame, side_m: float, alt_m: float = 5.0, speed_m_s: float | None = 2.0, rtl: bool = False
) -> list[MissionItem]:
    """Take off at home, fly a square north, east, south, back home."""
    pts = [(0.0, side_m, alt_m), (side_m, side_m, alt_m), (side_m, 0.0, alt_m), (0.0, 0.0, alt_m)]
    return mission_items(local_points(frame, pts), takeoff_alt_m=alt_m, speed_m_s=speed_m_s, rtl=rtl)
