"""GeoJSON (RFC 7946) of a plan: the field, the lanes, the flown path, capture points and footprints.

Positions are [lon, lat] in WGS 84 (the opposite of QGC's [lat, lon]); polygon exteriors are
counter-clockwise. Each feature has a ``kind`` property: field, lane, path, capture, footprint, home.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from shapely.geometry.polygon import orient

from survey.field import field_geojson_geometry

if TYPE_CHECKING:
    from survey.plan import SurveyPlan


def _lonlat(plan: SurveyPlan, pts: Sequence[tuple[float, ...]]) -> list[list[float]]:
    lon, lat = plan.field.to_lonlat([p[0] for p in pts], [p[1] for p in pts])
    return [[a, b] for a, b in zip(lon, lat)]


def _feature(geometry: dict[str, Any], **props: Any) -> dict[str, Any]:
    return {"type": "Feature", "geometry": geometry, "properties": props}


def plan_geojson(plan: SurveyPlan) -> dict[str, Any]:
    feats = [
        _feature(
            field_geojson_geometry(plan.field), kind="field", name=plan.field.name, area_m2=plan.field.area_m2
        )
    ]
    home = plan.home
    feats.append(_feature({"type": "Point", "coordinates": [home.lon_deg, home.lat_deg]}, kind="home"))
    for lane in plan.pattern.lanes:
        feats.append(
            _feature(
                {"type": "LineString", "coordinates": _lonlat(plan, [lane.start_xy, lane.end_xy])},
                kind="lane",
                lane=lane.index,
                length_m=lane.length_m,
            )
        )
    feats.append(
        _feature(
            {"type": "LineString", "coordinates": _lonlat(plan, [p[:2] for p in plan.path_xyz])},
            kind="path",
            length_m=plan.path_length_m,
            altitude_m=plan.options.altitude_m,
        )
    )
    n = 0
    for lane in plan.pattern.lanes:
        for c in lane.captures:
            feats.append(
                _feature(
                    {"type": "Point", "coordinates": _lonlat(plan, [c])[0]},
                    kind="capture",
                    index=n,
                    lane=lane.index,
                )
            )
            fp = orient(plan.pattern.footprint(c), sign=1.0)
            ring = _lonlat(plan, list(fp.exterior.coords))
            feats.append(
                _feature(
                    {"type": "Polygon", "coordinates": [ring]}, kind="footprint", index=n, lane=lane.index
                )
            )
            n += 1
    return {"type": "FeatureCollection", "features": feats}


def write_geojson(plan: SurveyPlan, path: str | Path) -> None:
    Path(path).write_text(json.dumps(plan_geojson(plan), indent=1) + "\n")
