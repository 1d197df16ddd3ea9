"""Outputs: QGC .plan (re-read with identical items, QGC's structure), WPL, GeoJSON, trajectory, PNG."""

from __future__ import annotations

import copy
import csv
import json

import pytest

from survey.export import BUNDLE, ExportError, write_bundle, write_file
from survey.export.qgc_plan import parse_plan_document, plan_document, read_plan
from survey.export.trajectory import load_trajectory
from survey.export.wpl import parse_wpl, read_wpl
from survey.field import parse_field
from survey.mission import (
    DO_CHANGE_SPEED,
    DO_SET_CAM_TRIGG_DIST,
    IMAGE_START_CAPTURE,
    IMAGE_STOP_CAPTURE,
    NAV_LAND,
    NAV_RETURN_TO_LAUNCH,
    NAV_TAKEOFF,
    NAV_WAYPOINT,
)
from survey.plan import PlanOptions, make_plan

from .survey_helpers import field_from_local


def _items_equal(a, b):
    return len(a) == len(b) and all(x.same_as(y) for x, y in zip(a, b))


@pytest.mark.parametrize("trigger", ["distance", "time", "waypoint"])
def test_plan_round_trip_identical_items(tmp_path, thesis_plan, trigger):
    from dataclasses import replace

    plan = make_plan(thesis_plan.field, replace(thesis_plan.options, trigger=trigger))
    path = tmp_path / "m.plan"
    write_file(plan, path)
    loaded, problems = read_plan(path)
    assert problems == []
    assert _items_equal(loaded.items, plan.mission.items)
    assert loaded.describe()["expected_photos"] == len(plan.captures_xy) == 9


def test_plan_has_the_structure_qgc_expects(tmp_path, thesis_plan):
    doc = json.loads(json.dumps(plan_document(thesis_plan)))  # as written, NaN -> null
    assert doc["fileType"] == "Plan" and doc["version"] == 1 and doc["groundStation"] == "QGroundControl"
    m = doc["mission"]
    assert m["version"] == 2 and m["firmwareType"] == 12 and m["vehicleType"] == 2
    assert doc["geoFence"]["version"] == 2 and doc["rallyPoints"]["version"] == 2
    lat0, lon0, _ = m["plannedHomePosition"]
    assert (lat0, lon0) == pytest.approx((10.4232523, 37.8881862), abs=1e-7)  # [lat, lon], not GeoJSON order
    kinds = [it["type"] for it in m["items"]]
    assert kinds == ["SimpleItem", "SimpleItem", "ComplexItem", "SimpleItem"]
    assert [m["items"][i]["command"] for i in (0, 1, 3)] == [NAV_TAKEOFF, DO_CHANGE_SPEED, NAV_LAND]
    survey = m["items"][2]
    assert survey["complexItemType"] == "survey" and survey["version"] == 5
    for key in ("angle", "entryLocation", "flyAlternateTransects", "splitConcavePolygons", "polygon"):
        assert key in survey
    assert all(abs(p[0] - 10.42) < 0.01 and abs(p[1] - 37.89) < 0.01 for p in survey["polygon"])  # lat, lon
    ts = survey["TransectStyleComplexItem"]
    assert ts["version"] == 2 and ts["CameraShots"] == 9
    assert ts["CameraCalc"]["AdjustedFootprintSide"] == 36.0 and ts["CameraCalc"]["DistanceToSurface"] == 5.0
    sub = ts["Items"]
    jump_ids = [
        m["items"][0]["doJumpId"],
        m["items"][1]["doJumpId"],
        *(s["doJumpId"] for s in sub),
        m["items"][3]["doJumpId"],
    ]
    assert jump_ids == list(range(1, len(jump_ids) + 1))
    for it in [m["items"][0], m["items"][1], *sub, m["items"][3]]:
        assert it["type"] == "SimpleItem" and len(it["params"]) == 7 and isinstance(it["autoContinue"], bool)
        if it["command"] in (NAV_WAYPOINT, NAV_TAKEOFF, NAV_LAND):
            assert it["params"][3] is None  # yaw NaN written as null
            assert abs(it["params"][4] - 10.42) < 0.01 and abs(it["params"][5] - 37.89) < 0.01
    cams = [s for s in sub if s["command"] == DO_SET_CAM_TRIGG_DIST]
    assert [c["params"][0] for c in cams] == [36.0, 0.0] * 3  # start and stop on each lane
    assert cams[0]["params"][2] == 1  # trigger once immediately: the photo at the first capture point


def test_validation_catches_what_qgc_would_reject(thesis_plan):
    good = json.loads(json.dumps(plan_document(thesis_plan)))
    assert parse_plan_document(good)[1] == []

    def broken(mutate):
        doc = copy.deepcopy(good)
        mutate(doc)
        return " | ".join(parse_plan_document(doc)[1])

    assert "fileType" in broken(lambda d: d.update(fileType="Mission"))
    assert "version" in broken(lambda d: d.update(version=2))

    def sub(d: dict) -> list:
        return d["mission"]["items"][2]["TransectStyleComplexItem"]["Items"]

    assert "exactly 7 params" in broken(lambda d: sub(d)[0]["params"].pop())
    assert "missing 'command'" in broken(lambda d: sub(d)[0].pop("command"))
    assert "doJumpId values repeat" in broken(lambda d: sub(d)[1].update(doJumpId=1))

    def swap_item(d):
        p = sub(d)[0]["params"]
        p[4], p[5] = p[5], p[4]

    assert "swapped" in broken(swap_item)

    def swap_polygon(d):
        d["mission"]["items"][2]["polygon"] = [[b, a] for a, b in d["mission"]["items"][2]["polygon"]]

    assert "swapped" in broken(swap_polygon)  # 37.9 N, 10.4 E is valid, but 3,000 km from home

    def swap_all(d):
        for it in sub(d):
            if it["command"] == NAV_WAYPOINT:
                it["params"][4], it["params"][5] = it["params"][5], it["params"][4]

    assert "swapped" in broken(swap_all)
    assert "[lat, lon]" in broken(lambda d: d["mission"]["items"][2].update(polygon=[[137.9, 10.4]] * 3))
    assert parse_plan_document([])[0] is None


def test_wpl_round_trip(tmp_path, thesis_plan):
    path = tmp_path / "m.waypoints"
    write_file(thesis_plan, path)
    lines = path.read_text().splitlines()
    assert lines[0] == "QGC WPL 110"
    fields = [ln.split("\t") for ln in lines[1:]]
    assert all(len(f) == 12 for f in fields)
    assert fields[0][:4] == ["0", "1", "0", "16"]  # seq 0 is the planned home
    assert float(fields[0][8]) == pytest.approx(10.4232523, abs=1e-7)  # column 9 = latitude
    assert float(fields[0][9]) == pytest.approx(37.8881862, abs=1e-7)
    loaded, problems = read_wpl(path)
    assert problems == [] and _items_equal(loaded.items, thesis_plan.mission.items)
    assert parse_wpl("QGC WPL 110\n0\t1\t0\t16\t0\t0\n")[1][0].endswith("QGC requires 12")
    assert "expected 'QGC WPL 110'" in parse_wpl("QGC WPL 120\n")[1][0]


def test_plan_and_wpl_from_a_cover_plan_with_a_hole_agree(tmp_path):
    fld = field_from_local([(0, 0), (120, 0), (120, 90), (0, 90)], [[(40, 30), (80, 30), (80, 60), (40, 60)]])
    plan = make_plan(fld, PlanOptions(mode="cover", end="rtl"))
    write_bundle(plan, tmp_path)
    a, pa = read_plan(tmp_path / "mission.plan")
    b, pb = read_wpl(tmp_path / "mission.waypoints")
    assert pa == pb == []
    assert _items_equal(a.items, b.items) and a.items[-1].command == NAV_RETURN_TO_LAUNCH
    d = a.describe()
    assert d["expected_photos"] == len(plan.captures_xy)
    # geodesic path length of the mission vs the planner's UTM path (UTM scale error < 0.1 %)
    assert d["path_length_m"] == pytest.approx(plan.path_length_m, rel=1e-3)


def test_time_trigger_items(thesis_plan):
    from dataclasses import replace

    plan = make_plan(thesis_plan.field, replace(thesis_plan.options, trigger="time"))
    starts = [i for i in plan.mission.items if i.command == IMAGE_START_CAPTURE]
    stops = [i for i in plan.mission.items if i.command == IMAGE_STOP_CAPTURE]
    assert len(starts) == len(stops) == 3
    assert starts[0].params[1] == pytest.approx(36.0 / 2.0)  # interval = pitch / speed


def test_geojson_is_lon_lat(tmp_path, thesis_plan):
    path = tmp_path / "p.geojson"
    write_file(thesis_plan, path)
    doc = json.loads(path.read_text())
    kinds = [f["properties"]["kind"] for f in doc["features"]]
    assert kinds.count("field") == 1 and kinds.count("lane") == 3 and kinds.count("path") == 1
    assert kinds.count("capture") == kinds.count("footprint") == 9
    field = next(f for f in doc["features"] if f["properties"]["kind"] == "field")
    lon, lat = field["geometry"]["coordinates"][0][0]
    assert (lat, lon) == pytest.approx((10.4232523, 37.8881862), abs=1e-6)
    ring = field["geometry"]["coordinates"][0]
    signed = sum(x0 * y1 - x1 * y0 for (x0, y0), (x1, y1) in zip(ring, ring[1:]))
    assert signed > 0  # RFC 7946: exterior counter-clockwise
    # re-reading our own GeoJSON gives the same field
    (tmp_path / "f.geojson").write_text(json.dumps(field))
    assert parse_field(str(tmp_path / "f.geojson")).area_m2 == pytest.approx(
        thesis_plan.field.area_m2, rel=1e-9
    )


def test_trajectory_files(tmp_path, thesis_plan):
    write_file(thesis_plan, tmp_path / "t.json")
    traj = load_trajectory(tmp_path / "t.json")
    assert traj.duration_s == 200.0
    ref = thesis_plan.trajectory
    for t in (0.0, 5.0, 40.0, 100.0, 199.0):
        assert traj.sample(t).position_m == pytest.approx(ref.sample(t).position_m, abs=1e-9)
    write_file(thesis_plan, tmp_path / "t.csv")
    text = (tmp_path / "t.csv").read_text()
    table, segments = text.split("\n\n")
    rows = list(csv.reader(table.splitlines()))
    assert rows[0] == ["t_s", "x_m", "y_m", "z_m", "yaw_rad"]
    assert [float(r[0]) for r in rows[1:]] == [0, 2.5, 11.5, 61.5, 79.5, 129.5, 147.5, 197.5, 200]
    seg_rows = list(csv.reader(segments.splitlines()))
    assert seg_rows[0] == ["t0_s", "tf_s", "axis", "a0", "a1", "a2", "a3"] and len(seg_rows) == 1 + 8 * 4
    with pytest.raises(ValueError, match="not a survey trajectory"):
        load_trajectory(tmp_path / "t.csv")


def test_png_and_bundle(tmp_path, thesis_plan):
    out = write_bundle(thesis_plan, tmp_path / "out")
    assert sorted(p.name for p in out) == sorted(BUNDLE)
    assert (tmp_path / "out" / "map.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(ExportError, match="unknown output type"):
        write_file(thesis_plan, tmp_path / "x.kmz")
    with pytest.raises(ExportError, match="does not exist"):
        write_file(thesis_plan, tmp_path / "nope" / "x.plan")
