"""A field to survey: a polygon (holes allowed) in WGS 84, projected to a local metric frame.

Input forms (`parse_field`):
- a size: ``1ha``, ``2.5ha``, ``5000m2``, ``100x100m`` (width East x height North), a rectangle whose
  south-west corner is the origin (default: the thesis field near Yebokla, Section 5.2);
- a file: GeoJSON Polygon / MultiPolygon of one part / Feature / FeatureCollection with one polygon, or a
  KML ``<Polygon>``.

Coordinate order is a classic source of silent errors, so it is fixed by type and name here:
GeoJSON and KML positions are ``(lon, lat)``; everything user-facing (``--origin LAT,LON``, QGC ``.plan``)
is ``(lat, lon)``; ``LatLon`` is the only pair type this module hands out. A GeoJSON position whose second
value cannot be a latitude (``|v| > 90``) is rejected with a message that says the pair looks swapped.

The local frame is ENU metres: UTM (or UPS beyond 84 N / 80 S) easting/northing minus the local origin,
so ``x`` is East and ``y`` North on the UTM grid (grid convergence ignored: < 3 deg anywhere a field
of at most `MAX_FIELD_AREA_M2` lies, and the plan is built and exported in the same frame, so it only
turns the lane heading by that angle, never distorts a lane).
"""

from __future__ import annotations

import json
import math
import re
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import shapely
from pyproj import CRS, Transformer
from shapely.geometry import Polygon
from shapely.geometry.polygon import orient
from shapely.validation import explain_validity

# Thesis field near Yebokla (thesis.md "Survey and yield"): 10 deg 25' 23.7084" N, 37 deg 53' 17.4702" E.
THESIS_ORIGIN_LAT_DEG = 10.0 + 25.0 / 60.0 + 23.7084 / 3600.0
THESIS_ORIGIN_LON_DEG = 37.0 + 53.0 / 60.0 + 17.4702 / 3600.0

# Limits. A field smaller than a 5 m x 5 m plot is one photo taken from the ground, not a survey; a
# field larger than 1000 ha is days of flight at survey speed and should be split into missions (and one
# projected frame per field stays accurate to better than 0.1 % of scale at that size).
MIN_FIELD_AREA_M2 = 25.0
MAX_FIELD_AREA_M2 = 1000.0 * 10_000.0
M2_PER_HA = 10_000.0
# A boundary with more vertices than this is refused (simplify it first): far above a GPS-walked
# boundary of a 1000 ha field (~13 km at 1 point per metre), and what `survey plan` handles in seconds.
MAX_FIELD_VERTICES = 50_000
MAX_ORIGIN_DISTANCE_M = 50_000.0  # a field, its frame origin and its take-off point are this close


class FieldError(ValueError):
    """The field description is unusable; the message names the problem."""


@dataclass(frozen=True, slots=True)
class LatLon:
    """A WGS 84 position in degrees, latitude first (the order of QGC and of ``--origin``)."""

    lat_deg: float
    lon_deg: float

    def __post_init__(self) -> None:
        check_lat_lon(self.lat_deg, self.lon_deg)

    def __str__(self) -> str:
        return f"{self.lat_deg:.7f},{self.lon_deg:.7f}"


def check_lat_lon(lat_deg: float, lon_deg: float, where: str = "") -> None:
    """Raise FieldError unless lat in [-90, 90] and lon in [-180, 180] (both finite)."""
    prefix = f"{where}: " if where else ""
    for name, v in (("latitude", lat_deg), ("longitude", lon_deg)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise FieldError(f"{prefix}{name} must be a finite number, got {v!r}")
    if not -90.0 <= lat_deg <= 90.0:
        raise FieldError(f"{prefix}latitude {lat_deg!r} is out of range [-90, 90]")
    if not -180.0 <= lon_deg <= 180.0:
        raise FieldError(f"{prefix}longitude {lon_deg!r} is out of range [-180, 180]")


THESIS_ORIGIN = LatLon(THESIS_ORIGIN_LAT_DEG, THESIS_ORIGIN_LON_DEG)


def parse_lat_lon(text: str) -> LatLon:
    """Parse ``LAT,LON`` in decimal degrees or D M S (``10 25 23.7084N,37 53 17.4702E``)."""
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != 2:
        raise FieldError(f"origin {text!r}: expected LAT,LON")
    return LatLon(_parse_angle(parts[0], "NS", text), _parse_angle(parts[1], "EW", text))


def _parse_angle(text: str, hemis: str, whole: str) -> float:
    sign = 1.0
    t = text.strip().upper()
    if t and t[-1] in "NSEW":
        if t[-1] not in hemis:
            raise FieldError(f"origin {whole!r}: hemisphere {t[-1]!r} in the wrong place (LAT,LON)")
        sign = -1.0 if t[-1] in "SW" else 1.0
        t = t[:-1]
    nums = [n for n in re.split(r"[\s°'\"′″]+", t.strip()) if n]
    try:
        vals = [float(n) for n in nums]
    except ValueError:
        raise FieldError(f"origin {whole!r}: {text!r} is not an angle") from None
    if not 1 <= len(vals) <= 3 or any(v < 0 for v in vals[1:]):
        raise FieldError(f"origin {whole!r}: {text!r} is not an angle")
    deg = abs(vals[0]) + sum(v / 60.0**i for i, v in enumerate(vals[1:], start=1))
    negative = t.strip().startswith("-") or sign < 0.0
    return -deg if negative else deg


def _epsg(crs: CRS) -> int:
    code = crs.to_epsg()
    if code is None:  # local_crs_for builds UTM/UPS CRSs from EPSG codes: never
        raise FieldError(f"field: the local CRS {crs.name!r} has no EPSG code")
    return int(code)


def local_crs_for(lat_deg: float, lon_deg: float) -> CRS:
    """UTM zone of the point (WGS 84, EPSG 326xx/327xx); UPS (EPSG 32661/32761) beyond 84 N / 80 S.

    The zone is the regular 6-degree one (no Norway/Svalbard exceptions): it is a computation frame,
    not a map sheet, and a regular zone keeps the rule simple to state.
    """
    check_lat_lon(lat_deg, lon_deg)
    if lat_deg > 84.0:
        return CRS.from_epsg(32661)
    if lat_deg < -80.0:
        return CRS.from_epsg(32761)
    zone = min(60, int(math.floor((lon_deg + 180.0) / 6.0)) + 1)
    return CRS.from_epsg((32600 if lat_deg >= 0.0 else 32700) + zone)


@dataclass(frozen=True)
class Field:
    """A field polygon in WGS 84 and in the local ENU frame (metres from `origin`)."""

    exterior_lonlat: tuple[tuple[float, float], ...]  # (lon, lat), closed ring
    holes_lonlat: tuple[tuple[tuple[float, float], ...], ...]
    origin: LatLon  # local frame (0, 0); also the default home/take-off point
    crs_epsg: int
    name: str = "field"

    @cached_property
    def _to_proj(self) -> Transformer:
        return Transformer.from_crs("EPSG:4326", f"EPSG:{self.crs_epsg}", always_xy=True)

    @cached_property
    def _from_proj(self) -> Transformer:
        return Transformer.from_crs(f"EPSG:{self.crs_epsg}", "EPSG:4326", always_xy=True)

    @cached_property
    def _origin_en(self) -> tuple[float, float]:
        e, n = self._to_proj.transform(self.origin.lon_deg, self.origin.lat_deg)
        return float(e), float(n)

    def to_local(self, lon_deg: Sequence[float], lat_deg: Sequence[float]) -> tuple[list[float], list[float]]:
        """WGS 84 (lon, lat arrays) -> local ENU metres (x, y arrays)."""
        e, n = self._to_proj.transform(list(lon_deg), list(lat_deg))
        e0, n0 = self._origin_en
        return [float(v) - e0 for v in e], [float(v) - n0 for v in n]

    def to_lonlat(self, x_m: Sequence[float], y_m: Sequence[float]) -> tuple[list[float], list[float]]:
        """Local ENU metres -> WGS 84 (lon, lat arrays)."""
        e0, n0 = self._origin_en
        lon, lat = self._from_proj.transform([v + e0 for v in x_m], [v + n0 for v in y_m])
        return [float(v) for v in lon], [float(v) for v in lat]

    def latlon_of(self, x_m: float, y_m: float) -> LatLon:
        lon, lat = self.to_lonlat([x_m], [y_m])
        return LatLon(lat[0], lon[0])

    @cached_property
    def polygon_m(self) -> Polygon:
        """The field in the local frame (shapely, metres), exterior counter-clockwise."""

        def ring(coords: Iterable[tuple[float, float]]) -> list[tuple[float, float]]:
            lon, lat = zip(*coords)
            x, y = self.to_local(lon, lat)
            return list(zip(x, y))

        poly = Polygon(ring(self.exterior_lonlat), [ring(h) for h in self.holes_lonlat])
        return orient(poly, sign=1.0)

    @property
    def area_m2(self) -> float:
        return float(self.polygon_m.area)


def field_from_rings(
    exterior_lonlat: Sequence[Sequence[float]],
    holes_lonlat: Sequence[Sequence[Sequence[float]]] = (),
    origin: LatLon | None = None,
    name: str = "field",
    where: str = "field",
) -> Field:
    """Validate GeoJSON-ordered rings ``[[lon, lat], ...]`` and build a Field.

    Errors name the ring and the problem: too few positions, open ring, a coordinate out of range or
    apparently given as lat,lon, self-intersection, holes outside the shell, area out of bounds.
    """
    n_vertices = _vertex_count(exterior_lonlat, holes_lonlat)
    if n_vertices > MAX_FIELD_VERTICES:
        raise FieldError(
            f"{where}: the boundary has {n_vertices} vertices, more than the {MAX_FIELD_VERTICES} "
            f"a field may have; simplify it (e.g. to 0.1 m) and plan again"
        )
    ext = _clean_ring(exterior_lonlat, f"{where}: exterior ring")
    holes = tuple(_clean_ring(h, f"{where}: hole {i + 1}") for i, h in enumerate(holes_lonlat))
    lons = [p[0] for p in ext]
    if max(lons) - min(lons) > 180.0:
        raise FieldError(
            f"{where}: the polygon crosses the antimeridian (longitudes span "
            f"{min(lons):.4f}..{max(lons):.4f}); split it or shift it"
        )
    if origin is None:
        origin = LatLon(ext[0][1], ext[0][0])
    else:
        # A field far from the stated origin is almost always a [lat, lon] / [lon, lat] mix-up.
        from pyproj import Geod

        _, _, dist = Geod(ellps="WGS84").inv(origin.lon_deg, origin.lat_deg, ext[0][0], ext[0][1])
        if dist > MAX_ORIGIN_DISTANCE_M:
            raise FieldError(
                f"{where}: the field lies {dist / 1000:.0f} km from the origin {origin} (lat, lon); check the "
                f"coordinate order (GeoJSON/KML: [lon, lat]; --origin: LAT,LON)"
            )
    centre_lon = (min(lons) + max(lons)) / 2.0
    lats = [p[1] for p in ext]
    centre_lat = (min(lats) + max(lats)) / 2.0
    crs = local_crs_for(centre_lat, centre_lon)
    fld = Field(ext, holes, origin, _epsg(crs), name)
    poly = fld.polygon_m
    if not poly.is_valid:
        reason = explain_validity(poly)
        if "Self-intersection" in reason or "Ring Self-intersection" in reason:
            raise FieldError(
                f"{where}: the polygon intersects itself ({reason}); a field boundary must not cross itself"
            )
        if "Hole" in reason or "hole" in reason:
            raise FieldError(f"{where}: a hole is not inside the field or touches another ring ({reason})")
        raise FieldError(f"{where}: invalid polygon ({reason})")
    area = poly.area
    if area < MIN_FIELD_AREA_M2 * (1.0 - 1e-9):
        raise FieldError(
            f"{where}: area {area:.3g} m^2 is too small to survey (minimum {MIN_FIELD_AREA_M2:g} m^2)"
        )
    if area > MAX_FIELD_AREA_M2 * (1.0 + 1e-9):  # tolerance: 1000ha is sqrt(1e7)^2
        raise FieldError(
            f"{where}: area {area / M2_PER_HA:.4g} ha is too large for one mission "
            f"(maximum {MAX_FIELD_AREA_M2 / M2_PER_HA:g} ha); split the field"
        )
    return fld


def _vertex_count(exterior: Any, holes: Any) -> int:
    """Vertices in all rings (positions less the closing repeat), counted before they are checked
    one by one (cheap, never raises)."""
    rings = [exterior, *holes] if isinstance(holes, (list, tuple)) else [exterior]
    return sum(max(0, len(r) - 1) for r in rings if isinstance(r, (list, tuple)))


def _clean_ring(ring: Any, where: str) -> tuple[tuple[float, float], ...]:
    if not isinstance(ring, (list, tuple)):
        raise FieldError(f"{where}: expected a list of [lon, lat] positions, got {type(ring).__name__}")
    pts: list[tuple[float, float]] = []
    for i, p in enumerate(ring):
        if not isinstance(p, (list, tuple)) or len(p) < 2:
            raise FieldError(f"{where}: position {i} is not [lon, lat]: {p!r}")
        lon, lat = p[0], p[1]
        for v in (lon, lat):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise FieldError(f"{where}: position {i} has a non-numeric coordinate: {p!r}")
        if abs(lat) > 90.0 and abs(lon) <= 90.0:
            raise FieldError(
                f"{where}: position {i} {list(p[:2])!r} has latitude {lat!r} out of range [-90, 90]; "
                f"it looks like [lat, lon] — GeoJSON and KML positions are [lon, lat]"
            )
        if abs(lat) > 90.0:
            raise FieldError(f"{where}: position {i} has latitude {lat!r} out of range [-90, 90]")
        if abs(lon) > 180.0:
            raise FieldError(f"{where}: position {i} has longitude {lon!r} out of range [-180, 180]")
        pts.append((float(lon), float(lat)))
    if len(pts) == 0:
        raise FieldError(f"{where}: the ring is empty")
    if pts[0] != pts[-1]:
        raise FieldError(
            f"{where}: the ring is not closed (first position {list(pts[0])} differs from "
            f"the last {list(pts[-1])}); GeoJSON and KML rings repeat the first position"
        )
    if len(pts) < 4:
        raise FieldError(
            f"{where}: a ring needs at least 4 positions (3 corners and the closing repeat), got {len(pts)}"
        )
    return tuple(pts)


# --- sizes -----------------------------------------------------------------------------------------

_SIZE_HA = re.compile(r"^\s*([0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)\s*ha\s*$", re.IGNORECASE)
_SIZE_M2 = re.compile(r"^\s*([0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)\s*(?:m2|m\^2|sqm)\s*$", re.IGNORECASE)
_SIZE_WH = re.compile(r"^\s*([0-9]*\.?[0-9]+)\s*[x×]\s*([0-9]*\.?[0-9]+)\s*m\s*$", re.IGNORECASE)


def rectangle_field(
    width_m: float, height_m: float, origin: LatLon = THESIS_ORIGIN, name: str = "field"
) -> Field:
    """A width (East) x height (North) rectangle with its south-west corner at `origin`.

    Built in the local UTM frame so that its sides are exact in metres (Table 6.1's field runs
    0..100 m in x and y), then expressed in WGS 84.
    """
    for label, v in (("width", width_m), ("height", height_m)):
        if not math.isfinite(v) or v <= 0.0:
            raise FieldError(f"field {label} must be a positive number of metres, got {v!r}")
    area = width_m * height_m
    if area < MIN_FIELD_AREA_M2 * (1.0 - 1e-9):
        raise FieldError(
            f"field: area {area:.3g} m^2 is too small to survey (minimum {MIN_FIELD_AREA_M2:g} m^2)"
        )
    if area > MAX_FIELD_AREA_M2 * (1.0 + 1e-9):  # tolerance: 1000ha is sqrt(1e7)^2
        raise FieldError(
            f"field: area {area / M2_PER_HA:.4g} ha is too large for one mission "
            f"(maximum {MAX_FIELD_AREA_M2 / M2_PER_HA:g} ha); split the field"
        )
    crs = local_crs_for(origin.lat_deg, origin.lon_deg)
    probe = Field(((origin.lon_deg, origin.lat_deg),) * 4, (), origin, _epsg(crs), name)
    xs = [0.0, width_m, width_m, 0.0, 0.0]
    ys = [0.0, 0.0, height_m, height_m, 0.0]
    lon, lat = probe.to_lonlat(xs, ys)
    for la in lat:
        if abs(la) > 90.0 or not math.isfinite(la):
            raise FieldError(
                f"field: a {width_m:g} x {height_m:g} m rectangle at {origin} runs past the pole"
            )
    ring = list(zip(lon, lat))
    return field_from_rings(ring, (), origin=origin, name=name)


def parse_size(spec: str) -> tuple[float, float] | None:
    """``1ha`` -> (100, 100); ``100x50m`` -> (100, 50); ``5000m2`` -> square; None if not a size."""
    m = _SIZE_HA.match(spec)
    if m:
        side = math.sqrt(float(m.group(1)) * M2_PER_HA)
        return side, side
    m = _SIZE_M2.match(spec)
    if m:
        side = math.sqrt(float(m.group(1)))
        return side, side
    m = _SIZE_WH.match(spec)
    if m:
        return float(m.group(1)), float(m.group(2))
    return None


def parse_field(spec: str, origin: LatLon | None = None) -> Field:
    """A field from a size (``1ha``, ``2.5ha``, ``100x100m``) or a GeoJSON/KML file path."""
    size = parse_size(spec)
    if size is not None:
        return rectangle_field(size[0], size[1], origin or THESIS_ORIGIN, name=spec.strip())
    path = Path(spec)
    if not path.exists():
        raise FieldError(f"field {spec!r}: not a size (like 1ha, 2.5ha, 100x100m) and no such file")
    return load_field_file(path, origin)


def load_field_file(path: str | Path, origin: LatLon | None = None) -> Field:
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise FieldError(f"{path}: cannot read field file: {exc}") from None
    if path.suffix.lower() == ".kml" or text.lstrip().startswith("<"):
        ext, holes = _kml_polygon(text, str(path))
    else:
        ext, holes = _geojson_polygon(text, str(path))
    return field_from_rings(ext, holes, origin=origin, name=path.stem, where=str(path))


def _geojson_polygon(text: str, where: str) -> tuple[list, list]:
    try:
        obj = json.loads(text)
    except json.JSONDecodeError as exc:
        raise FieldError(f"{where}: not valid JSON: {exc}") from None
    polys = list(_geojson_polygons(obj, where))
    if not polys:
        raise FieldError(
            f"{where}: no Polygon found (expected a GeoJSON Polygon, a Feature or a "
            f"FeatureCollection with one polygon)"
        )
    if len(polys) > 1:
        raise FieldError(f"{where}: {len(polys)} polygons found; give one field per file")
    rings = polys[0]
    if not isinstance(rings, list) or not rings:
        raise FieldError(f"{where}: the Polygon has no rings (empty coordinates)")
    return rings[0], rings[1:]


def _geojson_polygons(obj: Any, where: str) -> Iterable[Any]:  # JSON rings: checked by the caller
    if not isinstance(obj, dict):
        raise FieldError(f"{where}: expected a GeoJSON object, got {type(obj).__name__}")
    kind = obj.get("type")
    if kind == "FeatureCollection":
        for f in obj.get("features") or []:
            yield from _geojson_polygons(f, where)
    elif kind == "Feature":
        geom = obj.get("geometry")
        if geom is not None:
            yield from _geojson_polygons(geom, where)
    elif kind == "GeometryCollection":
        for g in obj.get("geometries") or []:
            yield from _geojson_polygons(g, where)
    elif kind == "Polygon":
        yield obj.get("coordinates")
    elif kind == "MultiPolygon":
        yield from (obj.get("coordinates") or [])
    elif kind in ("Point", "MultiPoint", "LineString", "MultiLineString"):
        return
    else:
        raise FieldError(f"{where}: unknown GeoJSON type {kind!r}")


def _kml_polygon(text: str, where: str) -> tuple[list, list]:
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise FieldError(f"{where}: not valid KML/XML: {exc}") from None

    def local(tag: str) -> str:
        return tag.rsplit("}", 1)[-1]

    polys = [el for el in root.iter() if local(el.tag) == "Polygon"]
    if not polys:
        raise FieldError(f"{where}: no <Polygon> in the KML")
    if len(polys) > 1:
        raise FieldError(f"{where}: {len(polys)} polygons found; give one field per file")

    def ring_of(boundary: ET.Element) -> list:
        for el in boundary.iter():
            if local(el.tag) == "coordinates":
                return _kml_coords(el.text or "", where)
        raise FieldError(f"{where}: a boundary has no <coordinates>")

    outer = [c for c in polys[0] if local(c.tag) == "outerBoundaryIs"]
    if len(outer) != 1:
        raise FieldError(f"{where}: the <Polygon> needs exactly one <outerBoundaryIs>")
    inner = [c for c in polys[0] if local(c.tag) == "innerBoundaryIs"]
    return ring_of(outer[0]), [ring_of(b) for b in inner]


def _kml_coords(text: str, where: str) -> list:
    pts = []
    for tup in text.split():
        parts = tup.split(",")
        if len(parts) < 2:
            raise FieldError(f"{where}: KML coordinate {tup!r} is not lon,lat[,alt]")
        try:
            pts.append([float(parts[0]), float(parts[1])])
        except ValueError:
            raise FieldError(f"{where}: KML coordinate {tup!r} is not numeric") from None
    return pts


def field_geojson_geometry(field: Field) -> dict[str, Any]:
    """The field as a GeoJSON Polygon (RFC 7946: [lon, lat], exterior counter-clockwise)."""
    poly = orient(Polygon(field.exterior_lonlat, field.holes_lonlat), sign=1.0)
    return dict(shapely.geometry.mapping(poly))
