"""QGroundControl `.plan` (JSON) writer and reader (docs/references.md S1).

Layout written (QGC's current format): top level fileType "Plan", version 1, groundStation, mission
(version 2, firmwareType 12 = PX4, vehicleType 2 = quadrotor, hoverSpeed, plannedHomePosition
[lat, lon, AMSL alt], items), geoFence and rallyPoints (empty, version 2). Items: take-off and speed as
SimpleItems, then one Survey ComplexItem (version 5) holding our polygon, grid angle and a
TransectStyleComplexItem (version 2) whose ``Items`` are the generated mission items — QGC replays a
loaded survey's Items verbatim and regenerates them only if the user edits the survey — and then
land/RTL. The CameraCalc is "Manual (no camera specs)": its DistanceToSurface is the altitude,
AdjustedFootprintSide the lane spacing and AdjustedFootprintFrontal the trigger distance, exactly
ours, so a survey QGC regenerates keeps our spacing (QGC's pinhole camera model cannot represent the
HERO9's fisheye Wide lens).

Coordinates: QGC's ``polygon``, ``VisualTransectPoints`` and ``plannedHomePosition`` are [lat, lon];
mission item params 5/6 are lat/lon. NaN params are written as null (QGC reads null as NaN).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

from survey.mission import MAX_DISTANCE_FROM_HOME_M, LoadedMission, MissionError, MissionItem

if TYPE_CHECKING:
    from survey.plan import SurveyPlan

FIRMWARE_PX4 = 12
VEHICLE_QUADROTOR = 2
ALT_MODE_RELATIVE = 1


def _num(v: float) -> float | None:
    return None if math.isnan(v) else v


def _item_json(item: MissionItem, jump_id: int, top_level: bool) -> dict[str, Any]:
    d: dict[str, Any] = {
        "autoContinue": item.autocontinue,
        "command": item.command,
        "doJumpId": jump_id,
        "frame": item.frame,
        "params": [_num(p) for p in item.params],
        "type": "SimpleItem",
    }
    if top_level and item.is_nav:
        # QGC's plan-level SimpleItem also writes the altitude fields for items with a coordinate
        # (SimpleMissionItem::save; plan.md example); the survey's nested Items are plain MissionItems.
        d["AMSLAltAboveTerrain"] = None
        d["Altitude"] = item.params[6]
        d["AltitudeMode"] = ALT_MODE_RELATIVE
    return d


def plan_document(plan: SurveyPlan, home_amsl_m: float = 0.0) -> dict[str, Any]:
    """The `.plan` JSON document of `plan`."""
    m = plan.mission
    jump = 1
    items: list[dict[str, Any]] = []
    for it in m.pre:
        items.append(_item_json(it, jump, True))
        jump += 1
    survey_items = []
    for it in m.survey:
        survey_items.append(_item_json(it, jump, False))
        jump += 1
    spec = plan.pattern.spec
    transect_pts = []
    for lane in plan.pattern.lanes:
        for xy in (lane.start_xy, lane.end_xy):
            lat, lon = plan.latlon(*xy)
            transect_pts.append([lat, lon])
    lonlat = plan.field.exterior_lonlat[:-1]  # QGC polygons are not closed
    # QGC's grid angle: 0 = North-South transects, clamped to +-90 (SurveyComplexItem.cc).
    angle = plan.pattern.heading_deg if plan.pattern.heading_deg <= 90.0 else plan.pattern.heading_deg - 180.0
    survey = {
        "TransectStyleComplexItem": {
            "CameraCalc": {
                "AdjustedFootprintFrontal": spec.photo_spacing_m,
                "AdjustedFootprintSide": spec.lane_spacing_m,
                "CameraName": "Manual (no camera specs)",
                "DistanceMode": ALT_MODE_RELATIVE,
                "DistanceToSurface": plan.options.altitude_m,
                "version": 2,
            },
            "CameraShots": len(plan.captures_xy),
            "CameraTriggerInTurnAround": False,
            "HoverAndCapture": plan.options.trigger == "waypoint",
            "Items": survey_items,
            "Refly90Degrees": False,
            "TurnAroundDistance": 0.0,
            "VisualTransectPoints": transect_pts,
            "version": 2,
        },
        "angle": angle,
        "complexItemType": "survey",
        "entryLocation": 0,
        "flyAlternateTransects": False,
        "polygon": [[lat, lon] for lon, lat in lonlat],
        "splitConcavePolygons": False,
        "type": "ComplexItem",
        "version": 5,
    }
    items.append(survey)
    for it in m.post:
        items.append(_item_json(it, jump, True))
        jump += 1
    home = plan.home
    return {
        "fileType": "Plan",
        "geoFence": {"circles": [], "polygons": [], "version": 2},
        "groundStation": "QGroundControl",
        "mission": {
            "cruiseSpeed": plan.options.speed_m_s,
            "firmwareType": FIRMWARE_PX4,
            "globalPlanAltitudeMode": ALT_MODE_RELATIVE,
            "hoverSpeed": plan.options.speed_m_s,
            "items": items,
            "plannedHomePosition": [home.lat_deg, home.lon_deg, home_amsl_m],
            "vehicleType": VEHICLE_QUADROTOR,
            "version": 2,
        },
        "rallyPoints": {"points": [], "version": 2},
        "version": 1,
    }


def write_plan(plan: SurveyPlan, path: str | Path) -> None:
    Path(path).write_text(json.dumps(plan_document(plan), indent=4, allow_nan=False) + "\n")


# --- reading and validation ----------------------------------------------------------------------


def _need(obj: dict, key: str, types: type | tuple[type, ...], where: str, problems: list[str]) -> Any:
    if not isinstance(obj, dict) or key not in obj:
        problems.append(f"{where}: missing {key!r}")
        return None
    v = obj[key]
    if isinstance(v, bool) and bool not in (types if isinstance(types, tuple) else (types,)):
        problems.append(f"{where}.{key}: expected {types}, got {v!r}")
        return None
    if not isinstance(v, types):
        problems.append(
            f"{where}.{key}: expected {getattr(types, '__name__', types)}, got {type(v).__name__}"
        )
        return None
    return v


def _parse_simple(d: Any, where: str, problems: list[str]) -> MissionItem | None:
    if not isinstance(d, dict):
        problems.append(f"{where}: not an object")
        return None
    if d.get("type") != "SimpleItem":
        problems.append(f"{where}: type {d.get('type')!r}, expected 'SimpleItem'")
        return None
    cmd = _need(d, "command", int, where, problems)
    frame = _need(d, "frame", int, where, problems)
    auto = _need(d, "autoContinue", bool, where, problems)
    _need(d, "doJumpId", int, where, problems)
    params = _need(d, "params", list, where, problems)
    if params is not None and len(params) != 7:
        problems.append(f"{where}.params: QGC requires exactly 7 params, got {len(params)}")
        return None
    if cmd is None or frame is None or auto is None or params is None:
        return None
    vals = []
    for i, p in enumerate(params):
        if p is None:
            vals.append(float("nan"))
        elif isinstance(p, (int, float)) and not isinstance(p, bool):
            vals.append(float(p))
        else:
            problems.append(f"{where}.params[{i}]: not a number: {p!r}")
            return None
    return MissionItem(cmd, frame, tuple(vals), auto)  # type: ignore[arg-type]


def _latlon_list(v: Any, where: str, problems: list[str]) -> list[tuple[float, float]]:
    out: list[tuple[float, float]] = []
    if not isinstance(v, list):
        problems.append(f"{where}: expected a list of [lat, lon]")
        return out
    for i, p in enumerate(v):
        if not isinstance(p, list) or len(p) < 2 or not all(isinstance(c, (int, float)) for c in p[:2]):
            problems.append(f"{where}[{i}]: expected [lat, lon], got {p!r}")
            continue
        lat, lon = float(p[0]), float(p[1])
        if abs(lat) > 90.0:
            problems.append(
                f"{where}[{i}]: latitude {lat!r} out of range; QGC writes [lat, lon], "
                f"not GeoJSON's [lon, lat]"
            )
        elif abs(lon) > 180.0:
            problems.append(f"{where}[{i}]: longitude {lon!r} out of range")
        out.append((lat, lon))
    return out


def parse_plan_document(doc: Any, where: str = "plan") -> tuple[LoadedMission | None, list[str]]:
    """Check `doc` against the structure QGC's loader expects; the mission and a list of problems."""
    problems: list[str] = []
    if not isinstance(doc, dict):
        return None, [f"{where}: the top level is not a JSON object"]
    if doc.get("fileType") != "Plan":
        problems.append(f"{where}: fileType is {doc.get('fileType')!r}, expected 'Plan'")
    if doc.get("version") != 1:
        problems.append(f"{where}: version is {doc.get('version')!r}, expected 1")
    mission = _need(doc, "mission", dict, where, problems)
    if mission is None:
        return None, problems
    w = f"{where}.mission"
    if mission.get("version") != 2:
        problems.append(f"{w}: version is {mission.get('version')!r}, expected 2")
    for key in ("firmwareType", "vehicleType"):
        _need(mission, key, int, w, problems)
    home = _need(mission, "plannedHomePosition", list, w, problems)
    home_ll = None
    home_alt = 0.0
    if home is not None:
        if len(home) != 3 or not all(isinstance(c, (int, float)) for c in home):
            problems.append(f"{w}.plannedHomePosition: expected [lat, lon, alt], got {home!r}")
        else:
            hl = _latlon_list([home[:2]], f"{w}.plannedHomePosition", problems)
            home_ll = hl[0] if hl else None
            home_alt = float(home[2])
    raw_items = _need(mission, "items", list, w, problems)
    items: list[MissionItem] = []
    polygon: list[tuple[float, float]] = []
    jump_ids: list[int] = []
    if raw_items is not None:
        if not raw_items:
            problems.append(f"{w}.items: a plan needs at least one item")
        for i, d in enumerate(raw_items):
            wi = f"{w}.items[{i}]"
            if isinstance(d, dict) and d.get("type") == "ComplexItem":
                if d.get("complexItemType") != "survey":
                    problems.append(f"{wi}: complexItemType {d.get('complexItemType')!r} is not read here")
                    continue
                if d.get("version") not in (4, 5):
                    problems.append(f"{wi}: survey version {d.get('version')!r}, expected 4 or 5")
                for key in ("angle", "entryLocation", "flyAlternateTransects"):
                    if key not in d:
                        problems.append(f"{wi}: missing {key!r}")
                if d.get("version") == 5 and "splitConcavePolygons" not in d:
                    problems.append(f"{wi}: version 5 requires 'splitConcavePolygons'")
                polygon = _latlon_list(d.get("polygon"), f"{wi}.polygon", problems)
                if len(polygon) < 3:
                    problems.append(f"{wi}.polygon: a survey polygon needs at least 3 vertices")
                ts = _need(d, "TransectStyleComplexItem", dict, wi, problems)
                if ts is None:
                    continue
                wt = f"{wi}.TransectStyleComplexItem"
                for key in (
                    "TurnAroundDistance",
                    "CameraTriggerInTurnAround",
                    "HoverAndCapture",
                    "Refly90Degrees",
                    "CameraShots",
                    "VisualTransectPoints",
                ):
                    if key not in ts:
                        problems.append(f"{wt}: missing {key!r}")
                cc = _need(ts, "CameraCalc", dict, wt, problems)
                if cc is not None:
                    for key in (
                        "version",
                        "CameraName",
                        "DistanceToSurface",
                        "DistanceMode",
                        "AdjustedFootprintFrontal",
                        "AdjustedFootprintSide",
                    ):
                        if key not in cc:
                            problems.append(f"{wt}.CameraCalc: missing {key!r}")
                _latlon_list(ts.get("VisualTransectPoints", []), f"{wt}.VisualTransectPoints", problems)
                sub = _need(ts, "Items", list, wt, problems) or []
                for j, sd in enumerate(sub):
                    it = _parse_simple(sd, f"{wt}.Items[{j}]", problems)
                    if it is not None:
                        items.append(it)
                        jump_ids.append(sd["doJumpId"])
            else:
                it = _parse_simple(d, wi, problems)
                if it is not None:
                    items.append(it)
                    jump_ids.append(d["doJumpId"])
    if len(set(jump_ids)) != len(jump_ids):
        problems.append(f"{w}: doJumpId values repeat")
    if home_ll is None:
        return None, problems
    if polygon:
        from pyproj import Geod

        geod = Geod(ellps="WGS84")
        for i, (lat, lon) in enumerate(polygon):
            if abs(lat) <= 90.0 and abs(lon) <= 180.0:
                d = geod.inv(home_ll[1], home_ll[0], lon, lat)[2]
                if d > MAX_DISTANCE_FROM_HOME_M:
                    problems.append(
                        f"{w}: survey polygon vertex {i} is {d / 1000:.0f} km from the planned "
                        f"home; are latitude and longitude swapped?"
                    )
                    break
    speed = mission.get("hoverSpeed")
    loaded = LoadedMission(
        tuple(items),
        home_ll,
        home_alt,
        tuple(polygon),
        float(speed) if isinstance(speed, (int, float)) else None,
        "QGC plan",
    )
    problems.extend(loaded.problems())
    return loaded, problems


def read_plan(path: str | Path) -> tuple[LoadedMission | None, list[str]]:
    path = Path(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise MissionError(f"{path}: cannot read: {exc}") from None
    except json.JSONDecodeError as exc:
        raise MissionError(f"{path}: not valid JSON: {exc}") from None
    return parse_plan_document(doc, str(path))
