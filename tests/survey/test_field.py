"""Field input: sizes, origin, GeoJSON / KML, projection, and the errors for bad fields."""

from __future__ import annotations

import json
import math

import pytest
from pyproj import Geod

from survey.field import (
    MAX_FIELD_AREA_M2,
    MIN_FIELD_AREA_M2,
    THESIS_ORIGIN,
    FieldError,
    LatLon,
    load_field_file,
    local_crs_for,
    parse_field,
    parse_lat_lon,
    parse_size,
)

from .survey_helpers import field_from_local

GEOD = Geod(ellps="WGS84")


def test_thesis_origin_is_the_dms_in_the_thesis():
    assert THESIS_ORIGIN.lat_deg == pytest.approx(10 + 25 / 60 + 23.7084 / 3600, abs=1e-12)
    assert THESIS_ORIGIN.lon_deg == pytest.approx(37 + 53 / 60 + 17.4702 / 3600, abs=1e-12)
    p = parse_lat_lon("10 25 23.7084N, 37 53 17.4702E")
    assert (p.lat_deg, p.lon_deg) == pytest.approx((THESIS_ORIGIN.lat_deg, THESIS_ORIGIN.lon_deg))
    q = parse_lat_lon("-33.5,-70.25")
    assert (q.lat_deg, q.lon_deg) == (-33.5, -70.25)
    assert parse_lat_lon("33 30S,70 15W").lat_deg == -33.5


@pytest.mark.parametrize("text", ["95,10", "10", "10,200", "37 53E,10 25N", "a,b"])
def test_bad_origin(text):
    with pytest.raises(FieldError):
        parse_lat_lon(text)


@pytest.mark.parametrize(
    "spec,size",
    [
        ("1ha", (100.0, 100.0)),
        ("2.5ha", (math.sqrt(25e3),) * 2),
        ("100x50m", (100.0, 50.0)),
        ("5000m2", (math.sqrt(5e3),) * 2),
    ],
)
def test_sizes(spec, size):
    assert parse_size(spec) == pytest.approx(size)
    f = parse_field(spec)
    assert f.area_m2 == pytest.approx(size[0] * size[1], rel=1e-9)
    minx, miny, maxx, maxy = f.polygon_m.bounds
    assert (minx, miny) == pytest.approx((0.0, 0.0), abs=1e-6)  # SW corner at the origin
    assert (maxx, maxy) == pytest.approx(size, abs=1e-6)


def test_sized_field_sits_at_the_origin_in_utm_zone_37n():
    f = parse_field("1ha")
    assert f.crs_epsg == 32637
    lon0, lat0 = f.exterior_lonlat[0]
    assert (lat0, lon0) == pytest.approx((THESIS_ORIGIN.lat_deg, THESIS_ORIGIN.lon_deg), abs=1e-9)
    # UTM grid metres vs the ellipsoid: 100 m East is 100 m within UTM's scale error (< 0.1 %)
    _, _, d = GEOD.inv(*f.exterior_lonlat[0], *f.exterior_lonlat[1])
    assert d == pytest.approx(100.0, rel=1e-3)
    g = parse_field("1ha", LatLon(-33.9, 18.4))
    assert g.crs_epsg == 32734


def test_projection_round_trip():
    f = parse_field("100x100m")
    lon, lat = f.to_lonlat([12.5, -40.0], [33.0, 250.0])
    x, y = f.to_local(lon, lat)
    assert x == pytest.approx([12.5, -40.0], abs=1e-6) and y == pytest.approx([33.0, 250.0], abs=1e-6)


def test_local_crs_choices():
    assert local_crs_for(10.4, 37.9).to_epsg() == 32637
    assert local_crs_for(-10.0, 37.9).to_epsg() == 32737
    assert local_crs_for(85.0, 10.0).to_epsg() == 32661  # UPS North
    assert local_crs_for(-85.0, 10.0).to_epsg() == 32761  # UPS South
    assert local_crs_for(10.0, 180.0).to_epsg() == 32660


def _square_lonlat(lon0=37.888, lat0=10.423, d=0.001):
    return [[lon0, lat0], [lon0 + d, lat0], [lon0 + d, lat0 + d], [lon0, lat0 + d], [lon0, lat0]]


def test_geojson_forms_agree(tmp_path):
    ring = _square_lonlat()
    hole = [
        [37.8883, 10.4233],
        [37.8883, 10.4236],
        [37.8886, 10.4236],
        [37.8886, 10.4233],
        [37.8883, 10.4233],
    ]
    poly = {"type": "Polygon", "coordinates": [ring, hole]}
    docs = {
        "polygon.geojson": poly,
        "feature.geojson": {"type": "Feature", "properties": {}, "geometry": poly},
        "collection.geojson": {
            "type": "FeatureCollection",
            "features": [
                {
                    "type": "Feature",
                    "properties": {},
                    "geometry": {"type": "Point", "coordinates": [37.9, 10.4]},
                },
                {"type": "Feature", "properties": {}, "geometry": poly},
            ],
        },
        "multi.json": {"type": "MultiPolygon", "coordinates": [[ring, hole]]},
    }
    areas = []
    for name, doc in docs.items():
        (tmp_path / name).write_text(json.dumps(doc))
        f = load_field_file(tmp_path / name)
        assert len(f.polygon_m.interiors) == 1
        areas.append(f.area_m2)
    # independent: geodesic area of the shell minus the hole (WGS 84 ellipsoid); UTM within 0.1 %
    shell_area = abs(GEOD.polygon_area_perimeter([p[0] for p in ring], [p[1] for p in ring])[0])
    hole_area = abs(GEOD.polygon_area_perimeter([p[0] for p in hole], [p[1] for p in hole])[0])
    for a in areas:
        assert a == pytest.approx(areas[0], rel=1e-12)
        assert a == pytest.approx(shell_area - hole_area, rel=1e-3)


def test_kml_with_hole(tmp_path):
    ring = " ".join(f"{lon},{lat},0" for lon, lat in _square_lonlat())
    hole = "37.8883,10.4233 37.8883,10.4236 37.8886,10.4236 37.8886,10.4233 37.8883,10.4233"
    kml = f"""<?xml version="1.0" encoding="UTF-8"?>
<kml xmlns="http://www.opengis.net/kml/2.2"><Document><Placemark><name>plot</name><Polygon>
<outerBoundaryIs><LinearRing><coordinates>{ring}</coordinates></LinearRing></outerBoundaryIs>
<innerBoundaryIs><LinearRing><coordinates>{hole}</coordinates></LinearRing></innerBoundaryIs>
</Polygon></Placemark></Document></kml>"""
    (tmp_path / "plot.kml").write_text(kml)
    f = parse_field(str(tmp_path / "plot.kml"))
    (tmp_path / "plot.geojson").write_text(
        json.dumps(
            {
                "type": "Polygon",
                "coordinates": [_square_lonlat(), [[float(v) for v in t.split(",")] for t in hole.split()]],
            }
        )
    )
    g = parse_field(str(tmp_path / "plot.geojson"))
    assert f.area_m2 == pytest.approx(g.area_m2, rel=1e-12)
    assert len(f.polygon_m.interiors) == 1


# --- bad fields: each a clear error naming the problem ---------------------------------------------


def _write(tmp_path, coords, name="f.geojson"):
    (tmp_path / name).write_text(json.dumps({"type": "Polygon", "coordinates": coords}))
    return str(tmp_path / name)


BAD = {
    "open ring": ([[[37.888, 10.423], [37.889, 10.423], [37.889, 10.424], [37.888, 10.424]]], "not closed"),
    "self-intersection": (
        [[[37.888, 10.423], [37.889, 10.424], [37.889, 10.423], [37.888, 10.424], [37.888, 10.423]]],
        "intersects itself",
    ),
    "1 m2": ([_square_lonlat(d=0.000009)], "too small"),
    "10000 ha": ([_square_lonlat(d=0.9)], "too large"),
    "lat > 90": (
        [[[37.888, 95.0], [37.889, 95.0], [37.889, 95.001], [37.888, 95.0]]],
        "latitude 95.0 out of range",
    ),
    "lon > 180": ([[[181.0, 10.0], [181.001, 10.0], [181.001, 10.001], [181.0, 10.0]]], "longitude 181.0"),
    "too few positions": ([[[37.888, 10.423], [37.889, 10.423], [37.888, 10.423]]], "at least 4 positions"),
    "empty": ([[]], "empty"),
    "no rings": ([], "no rings"),
    "hole outside": ([_square_lonlat(), _square_lonlat(lon0=37.9, d=0.0001)], "hole"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_fields_raise_clear_errors(tmp_path, case):
    coords, expected = BAD[case]
    path = _write(tmp_path, coords)
    with pytest.raises(FieldError) as err:
        parse_field(path)
    msg = str(err.value)
    assert path in msg  # the message names the file ...
    if expected is not None:
        assert expected in msg  # ... and the problem
    print(case, "->", msg)


def test_swapped_lat_lon_far_from_the_origin_is_caught(tmp_path):
    # [lat, lon] that still reads as a valid [lon, lat] (a place in Tunisia): caught by the distance
    # from the stated origin
    coords = [[[10.423, 37.888], [10.424, 37.888], [10.424, 37.889], [10.423, 37.888]]]
    with pytest.raises(FieldError, match=r"km from the origin .* check the coordinate order"):
        load_field_file(_write(tmp_path, coords), THESIS_ORIGIN)


def test_swapped_lat_lon_is_named_as_such(tmp_path):
    # [lat, lon] with lon > 90 cannot be read as [lon, lat]
    coords = [[[10.423, 137.888], [10.424, 137.888], [10.424, 137.889], [10.423, 137.888]]]
    with pytest.raises(FieldError, match=r"looks like \[lat, lon\]"):
        parse_field(_write(tmp_path, coords))


@pytest.mark.parametrize(
    "spec,expected",
    [("0.0001ha", "too small"), ("10000ha", "too large"), ("nonsense", "not a size"), ("0x10m", "positive")],
)
def test_bad_sizes(spec, expected):
    with pytest.raises(FieldError, match=expected):
        parse_field(spec)


def test_bad_files(tmp_path):
    (tmp_path / "a.geojson").write_text("{not json")
    with pytest.raises(FieldError, match="not valid JSON"):
        parse_field(str(tmp_path / "a.geojson"))
    (tmp_path / "b.geojson").write_text(
        json.dumps(
            {
                "type": "FeatureCollection",
                "features": [
                    {"type": "Feature", "geometry": {"type": "Polygon", "coordinates": [_square_lonlat()]}}
                ]
                * 2,
            }
        )
    )
    with pytest.raises(FieldError, match="2 polygons"):
        parse_field(str(tmp_path / "b.geojson"))
    (tmp_path / "c.kml").write_text("<kml><Document/></kml>")
    with pytest.raises(FieldError, match="no <Polygon>"):
        parse_field(str(tmp_path / "c.kml"))
    (tmp_path / "d.geojson").write_text(json.dumps({"type": "Polygon", "coordinates": [[[37.9, "x"]] * 4]}))
    with pytest.raises(FieldError, match="non-numeric"):
        parse_field(str(tmp_path / "d.geojson"))


def test_limits_are_documented_values():
    assert MIN_FIELD_AREA_M2 == 25.0 and MAX_FIELD_AREA_M2 == 1e7
    f = field_from_local([(0, 0), (6, 0), (6, 6), (0, 6)])
    assert f.area_m2 == pytest.approx(36.0, rel=1e-6)


def test_antimeridian_is_rejected():
    from survey.field import field_from_rings

    ring = [[179.9995, 0.0], [-179.9995, 0.0], [-179.9995, 0.001], [179.9995, 0.001], [179.9995, 0.0]]
    with pytest.raises(FieldError, match="antimeridian"):
        field_from_rings(ring)
    assert math.isfinite(parse_field("1ha", LatLon(0.0, 179.99)).area_m2)


def test_area_limits_are_inclusive():
    assert parse_field("1000ha").area_m2 == pytest.approx(MAX_FIELD_AREA_M2)
    assert parse_field("25m2").area_m2 == pytest.approx(MIN_FIELD_AREA_M2)
    with pytest.raises(FieldError, match="too large"):
        parse_field("1000.1ha")
    with pytest.raises(FieldError, match="too small"):
        parse_field("24.9m2")
