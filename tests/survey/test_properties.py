"""Hypothesis: random convex and concave (star-shaped) fields anywhere on Earth, in cover mode every
point is imaged; in sample mode every photo is inside the field."""

from __future__ import annotations

import math

import shapely
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from shapely.geometry import MultiPoint, Polygon

from survey.camera import GOPRO_HERO9_LINEAR, GOPRO_HERO9_WIDE
from survey.field import LatLon
from survey.plan import PlanOptions, make_plan

from .survey_helpers import field_from_local, uncovered_area_m2

SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])

origins = st.builds(LatLon, st.floats(-89.0, 89.0), st.floats(-179.0, 179.0))
overlaps = st.floats(0.0, 60.0)
headings = st.one_of(st.none(), st.floats(0.0, 180.0))
cameras = st.sampled_from([GOPRO_HERO9_WIDE, GOPRO_HERO9_LINEAR])


@st.composite
def convex_fields(draw):
    size = draw(st.floats(15.0, 250.0))
    pts = draw(st.lists(st.tuples(st.floats(0.0, size), st.floats(0.0, size)), min_size=3, max_size=12))
    hull = MultiPoint(pts).convex_hull
    assume(isinstance(hull, Polygon) and hull.area >= 50.0)
    # drop near-collinear slivers: a real field is not a needle
    assume(hull.area / hull.length**2 > 0.01)
    return list(hull.exterior.coords)[:-1]


@st.composite
def star_fields(draw):
    n = draw(st.integers(4, 14))
    r_max = draw(st.floats(15.0, 150.0))
    angles = sorted(draw(st.lists(st.floats(0.0, 2 * math.pi), min_size=n, max_size=n, unique=True)))
    assume(all(b - a > 0.05 for a, b in zip(angles, angles[1:] + [angles[0] + 2 * math.pi])))
    radii = draw(st.lists(st.floats(0.25 * r_max, r_max), min_size=n, max_size=n))
    pts = [(r * math.cos(a), r * math.sin(a)) for a, r in zip(angles, radii)]
    poly = Polygon(pts)
    assume(poly.is_valid and poly.area >= 50.0)
    return pts


def _check_cover(shell, origin, overlap, heading, camera):
    fld = field_from_local(shell, origin=origin)
    plan = make_plan(
        fld,
        PlanOptions(
            mode="cover",
            camera=camera,
            side_overlap_pct=overlap,
            front_overlap_pct=overlap,
            heading_deg=heading,
        ),
    )
    assert uncovered_area_m2(plan) <= 1e-6


@SETTINGS
@given(convex_fields(), origins, overlaps, headings, cameras)
def test_cover_convex(shell, origin, overlap, heading, camera):
    _check_cover(shell, origin, overlap, heading, camera)


@SETTINGS
@given(star_fields(), origins, overlaps, headings, cameras)
def test_cover_concave(shell, origin, overlap, heading, camera):
    _check_cover(shell, origin, overlap, heading, camera)


@SETTINGS
@given(star_fields(), origins, st.floats(5.0, 40.0), headings)
def test_sample_photos_inside(shell, origin, spacing, heading):
    fld = field_from_local(shell, origin=origin)
    try:
        plan = make_plan(fld, PlanOptions(spacing_m=spacing, heading_deg=heading))
    except ValueError as exc:
        assert "smaller than one grid cell" in str(exc)
        return
    poly = fld.polygon_m
    assert all(poly.contains(shapely.geometry.Point(c)) for c in plan.captures_xy)
    for lane in plan.pattern.lanes:
        for first, last in lane.runs:
            run = lane.captures[first : last + 1]
            assert all(abs(math.dist(p, q) - spacing) < 1e-6 for p, q in zip(run, run[1:]))
