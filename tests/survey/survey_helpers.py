"""Helpers for the survey-planner tests: fields from local-metre polygons at any place on Earth.

A plain module, not a package: a `tests/survey/__init__.py` would make pytest import this folder
as `survey` and shadow the real package."""

from __future__ import annotations

from collections.abc import Sequence

import shapely

from survey.field import Field, LatLon, field_from_rings, local_crs_for


def field_from_local(
    shell_m: Sequence[tuple[float, float]],
    holes_m: Sequence[Sequence[tuple[float, float]]] = (),
    origin: LatLon = LatLon(10.4232523, 37.8881862),
    name: str = "test",
) -> Field:
    """A field given in metres East/North of `origin` (projected in the origin's UTM/UPS zone)."""
    crs = local_crs_for(origin.lat_deg, origin.lon_deg)
    probe = Field(((origin.lon_deg, origin.lat_deg),) * 4, (), origin, int(crs.to_epsg()))

    def ring(pts: Sequence[tuple[float, float]]) -> list[list[float]]:
        pts = list(pts)
        if pts[0] != pts[-1]:
            pts.append(pts[0])
        lon, lat = probe.to_lonlat([p[0] for p in pts], [p[1] for p in pts])
        return [[a, b] for a, b in zip(lon, lat)]

    return field_from_rings(ring(shell_m), [ring(h) for h in holes_m], origin=origin, name=name)


def uncovered_area_m2(plan) -> float:
    """Area of the field outside every photo footprint (m^2): field minus the union of footprints.

    Computed with GEOS's fixed-precision overlay on a 1e-10 m grid. The floating-point overlay is not
    robust when footprints abut exactly (0 % overlap tiles the field edge to edge): it can drop a whole
    rectangle from a union, or leave phantom slivers in a difference, and report a false gap. Snapping
    to 1e-10 m changes the area by at most (total edge length) x 1e-10 m, far under the 1e-6 m^2 bound.
    """
    grid = 1e-10
    union = shapely.union_all(plan.footprints(), grid_size=grid)
    return float(shapely.difference(plan.field.polygon_m, union, grid_size=grid).area)
