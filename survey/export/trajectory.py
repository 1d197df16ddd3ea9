"""The flight core's time-parameterised trajectory of a plan: the waypoint/time table (Table 6.1's
form: t, x, y, z in the local ENU frame, metres from the take-off point's frame origin) and the cubic
segments joining them (Appendix E: per axis p(t) = a0 + a1 t + a2 t^2 + a3 t^3 in absolute time, zero
velocity at each waypoint), as computed by `flightcore.trajectory.WaypointTrajectory`.

`.csv`: the waypoint table, then a blank line and the segment table. `.json`: both, plus the frame
(origin lat/lon, EPSG code), which `load_trajectory` turns back into a `WaypointTrajectory`.
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

from flightcore.trajectory import WAYPOINT_TABLE_HEADER, WaypointTrajectory, load_trajectory_file

if TYPE_CHECKING:
    from survey.plan import SurveyPlan

TABLE_HEADER = WAYPOINT_TABLE_HEADER
SEGMENT_HEADER = ("t0_s", "tf_s", "axis", "a0", "a1", "a2", "a3")


def waypoint_rows(traj: WaypointTrajectory) -> list[tuple[float, float, float, float, float]]:
    return [(w.t_s, w.x_m, w.y_m, w.z_m, w.yaw_rad) for w in traj.waypoints]


def segment_rows(traj: WaypointTrajectory) -> list[tuple[float, float, str, float, float, float, float]]:
    rows = []
    for s in traj.segments:
        for axis in ("x", "y", "z", "yaw"):
            rows.append((s.t0_s, s.tf_s, axis, *getattr(s, axis)))
    return rows


def table_csv(traj: WaypointTrajectory) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(TABLE_HEADER)
    w.writerows([[f"{v:.6f}" for v in row] for row in waypoint_rows(traj)])
    buf.write("\n")
    w.writerow(SEGMENT_HEADER)
    for row in segment_rows(traj):
        w.writerow([f"{row[0]:.6f}", f"{row[1]:.6f}", row[2], *(repr(v) for v in row[3:])])
    return buf.getvalue()


def write_table_csv(plan: SurveyPlan, path: str | Path) -> None:
    Path(path).write_text(table_csv(plan.trajectory))


def trajectory_document(plan: SurveyPlan) -> dict[str, Any]:
    traj = plan.trajectory
    return {
        "frame": {
            "axes": "ENU",
            "origin_lat_deg": plan.field.origin.lat_deg,
            "origin_lon_deg": plan.field.origin.lon_deg,
            "projection_epsg": plan.field.crs_epsg,
        },
        "speed_m_s": plan.options.speed_m_s,
        "duration_s": traj.duration_s,
        "waypoints": [dict(zip(TABLE_HEADER, row)) for row in waypoint_rows(traj)],
        "segments": [
            {
                "t0_s": s.t0_s,
                "tf_s": s.tf_s,
                "x": list(s.x),
                "y": list(s.y),
                "z": list(s.z),
                "yaw": list(s.yaw),
            }
            for s in traj.segments
        ],
    }


def write_trajectory_json(plan: SurveyPlan, path: str | Path) -> None:
    Path(path).write_text(json.dumps(trajectory_document(plan), indent=1) + "\n")


def load_trajectory(path: str | Path) -> WaypointTrajectory:
    """A `WaypointTrajectory` from a trajectory JSON written by `write_trajectory_json`
    (flightcore.trajectory.load_trajectory_file reads the CSV table too)."""
    if Path(path).suffix.lower() != ".json":
        raise ValueError(f"{path}: not a survey trajectory file: expected a .json trajectory")
    try:
        return load_trajectory_file(path)
    except ValueError as exc:
        raise ValueError(f"not a survey trajectory file: {exc}") from None
