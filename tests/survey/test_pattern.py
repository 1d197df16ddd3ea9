"""Cover mode covers every point of the field; sample mode puts photos inside it on the stated pitch.

Shapes: square, rectangles at an angle, L-shaped, concave (U and star), a field with a hole, fields at
high latitude (70 N in UTM, 85 N in UPS, 78 S) and one across a UTM zone edge (36 E).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from survey.camera import GOPRO_HERO9_LINEAR, GOPRO_HERO9_THESIS, GOPRO_HERO9_WIDE
from survey.field import LatLon, field_from_rings, parse_field
from survey.pattern import PatternError, PatternSpec, axes, candidate_headings, plan_pattern
from survey.plan import PlanError, PlanOptions, make_plan

from .survey_helpers import field_from_local, uncovered_area_m2


def _rotated_rect(w, h, deg, cx=60.0, cy=40.0):
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    pts = [(-w / 2, -h / 2), (w / 2, -h / 2), (w / 2, h / 2), (-w / 2, h / 2)]
    return [(cx + c * x - s * y, cy + s * x + c * y) for x, y in pts]


def _star(n=7, r0=30.0, r1=70.0):
    return [
        (
            (r1 if i % 2 == 0 else r0) * math.cos(math.pi * i / n),
            (r1 if i % 2 == 0 else r0) * math.sin(math.pi * i / n),
        )
        for i in range(2 * n)
    ]


SHAPES = {
    "square": lambda: parse_field("1ha"),
    "rectangle at 30 deg": lambda: field_from_local(_rotated_rect(150, 60, 30)),
    "rectangle at -65 deg": lambda: field_from_local(_rotated_rect(90, 35, -65)),
    "L-shaped": lambda: field_from_local([(0, 0), (120, 0), (120, 40), (40, 40), (40, 110), (0, 110)]),
    "U-shaped (concave)": lambda: field_from_local(
        [(0, 0), (100, 0), (100, 80), (70, 80), (70, 25), (30, 25), (30, 80), (0, 80)]
    ),
    "star (concave)": lambda: field_from_local(_star()),
    "with a hole": lambda: field_from_local(
        [(0, 0), (120, 0), (120, 90), (0, 90)], [[(40, 30), (80, 30), (80, 60), (40, 60)]]
    ),
    "70 N (UTM 34N)": lambda: field_from_local(_rotated_rect(120, 80, 10), origin=LatLon(70.0, 20.0)),
    "85 N (UPS)": lambda: field_from_local(
        [(0, 0), (150, 0), (150, 100), (60, 60), (0, 100)], origin=LatLon(85.0, 30.0)
    ),
    "78 S (UTM 33S)": lambda: field_from_local(_rotated_rect(100, 100, 45), origin=LatLon(-78.0, 15.0)),
    "across the 36 E zone edge": lambda: field_from_rings(
        [[35.9985, 10.0], [36.0015, 10.0], [36.0015, 10.0012], [35.9985, 10.0012], [35.9985, 10.0]]
    ),
}


@pytest.mark.parametrize("name", list(SHAPES))
@pytest.mark.parametrize("camera", [GOPRO_HERO9_WIDE, GOPRO_HERO9_LINEAR], ids=["wide", "linear"])
def test_cover_mode_images_every_point(name, camera):
    fld = SHAPES[name]()
    plan = make_plan(fld, PlanOptions(mode="cover", camera=camera))
    assert uncovered_area_m2(plan) <= 1e-6
    assert plan.summary()["imaged_fraction"] == pytest.approx(1.0, abs=1e-6)
    # and it is not covering by brute force: photos per area is within 2.5x of the ideal tiling
    spec = plan.pattern.spec
    ideal = fld.area_m2 / (spec.lane_spacing_m * spec.photo_spacing_m)
    assert len(plan.captures_xy) <= 2.5 * ideal + 4 * len(plan.pattern.lanes)


@pytest.mark.parametrize("overlap", [0.0, 10.0, 45.0])
def test_cover_mode_with_any_overlap_and_heading(overlap):
    fld = SHAPES["L-shaped"]()
    for heading in (0.0, 17.0, 90.0, 133.0):
        plan = make_plan(
            fld,
            PlanOptions(
                mode="cover", side_overlap_pct=overlap, front_overlap_pct=overlap, heading_deg=heading
            ),
        )
        assert uncovered_area_m2(plan) <= 1e-6
        assert plan.pattern.heading_deg == pytest.approx(heading % 180.0)


def test_zone_edge_field_straddles_two_zones():
    fld = SHAPES["across the 36 E zone edge"]()
    lons = [p[0] for p in fld.exterior_lonlat]
    assert min(lons) < 36.0 < max(lons)  # UTM zones 36 and 37 meet at 36 E
    assert fld.crs_epsg == 32637
    assert fld.area_m2 == pytest.approx(
        0.003 * 0.0012 * 111_320 * 110_574 * math.cos(math.radians(10)), rel=0.01
    )


def _track(plan, xy):
    u, v = axes(plan.pattern.heading_deg)
    return xy[0] * u[0] + xy[1] * u[1], xy[0] * v[0] + xy[1] * v[1]


def _assert_on_grid(values, pitch):
    base = values[0]
    for v in values:
        k = (v - base) / pitch
        assert k == pytest.approx(round(k), abs=1e-6)


@pytest.mark.parametrize("name", list(SHAPES))
@pytest.mark.parametrize("spacing", [20.0, 36.0])
def test_sample_mode_captures_inside_the_field_on_the_pitch(name, spacing):
    fld = SHAPES[name]()
    try:
        plan = make_plan(fld, PlanOptions(spacing_m=spacing))
    except PlanError as exc:  # a field smaller than one grid cell says so
        assert "smaller than one grid cell" in str(exc)
        return
    poly = fld.polygon_m
    caps = plan.captures_xy
    assert caps and all(poly.contains(shapely.geometry.Point(c)) for c in caps)
    a = [_track(plan, c)[0] for c in caps]
    c = [_track(plan, p)[1] for p in caps]
    _assert_on_grid(a, spacing)  # one systematic grid along ...
    _assert_on_grid(c, spacing)  # ... and across
    for lane in plan.pattern.lanes:  # and a run is photos exactly one pitch apart
        for first, last in lane.runs:
            run = lane.captures[first : last + 1]
            for p, q in zip(run, run[1:]):
                assert math.dist(p, q) == pytest.approx(spacing, abs=1e-6)
    # every grid node inside the field (by more than 1 um: nodes can fall on an edge) is a capture
    inner = poly.buffer(-1e-6)
    amin = min(a) - spacing * math.ceil(200 / spacing)
    cmin = min(c) - spacing * math.ceil(200 / spacing)
    u, v = axes(plan.pattern.heading_deg)
    ii, jj = np.meshgrid(np.arange(int(600 / spacing)), np.arange(int(600 / spacing)))
    aa, cc = amin + ii.ravel() * spacing, cmin + jj.ravel() * spacing
    nodes = int(shapely.contains_xy(inner, aa * u[0] + cc * v[0], aa * u[1] + cc * v[1]).sum())
    assert nodes == sum(inner.contains(shapely.geometry.Point(p)) for p in caps)


def test_sample_grid_on_the_thesis_square_is_18_54_90():
    plan = make_plan(parse_field("1ha"), PlanOptions(camera=GOPRO_HERO9_THESIS))
    assert plan.pattern.heading_deg == 90.0  # ties between E-W and N-S go to the thesis's E-W lanes
    assert [round(lane.start_xy[1], 6) for lane in plan.pattern.lanes] == [18.0, 54.0, 90.0]
    xs = sorted({round(c[0], 6) for c in plan.captures_xy})
    assert xs == [18.0, 54.0, 90.0]
    assert plan.pattern.lanes[0].start_xy == pytest.approx((0.0, 18.0), abs=1e-6)
    assert plan.pattern.lanes[1].start_xy == pytest.approx((100.0, 54.0), abs=1e-6)  # boustrophedon


def test_heading_minimises_turns():
    fld = field_from_local(_rotated_rect(200, 40, 30))
    plan = make_plan(fld, PlanOptions(mode="cover"))
    # lanes along the long side: bearing 90 - 30 = 60 deg
    assert plan.pattern.heading_deg == pytest.approx(60.0, abs=1e-6)
    across = make_plan(fld, PlanOptions(mode="cover", heading_deg=150.0))
    assert len(plan.pattern.lanes) < len(across.pattern.lanes)
    assert 60.0 in [round(b, 6) for b in candidate_headings(fld.polygon_m)]


def test_entry_is_the_corner_nearest_home():
    fld = parse_field("1ha")
    far = fld.latlon_of(100.0, 100.0)
    plan = make_plan(fld, PlanOptions(mode="cover", home=far))
    assert math.dist(plan.pattern.lanes[0].start_xy, (100.0, 100.0)) < 12.0
    assert plan.path_xyz[0][:2] == pytest.approx((100.0, 100.0), abs=1e-6)


def test_pattern_errors():
    with pytest.raises(PatternError, match="exceeds the footprint width"):
        PatternSpec("cover", 20.0, 5.0, 14.0, 8.4)
    with pytest.raises(PatternError, match="mode"):
        PatternSpec("grid", 20.0, 5.0, 14.0, 8.4)
    fld = field_from_local([(0, 0), (10, 0), (10, 10), (0, 10)])
    with pytest.raises(PatternError, match="smaller than one grid cell"):
        plan_pattern(fld.polygon_m, PatternSpec("sample", 36.0, 36.0, 14.0, 8.4))
    with pytest.raises(PlanError, match="exceeds the footprint"):
        make_plan(fld, PlanOptions(mode="cover", spacing_m=36.0))
    with pytest.raises(PlanError, match="km from the field"):
        make_plan(fld, PlanOptions(home=LatLon(37.888, 10.423)))
