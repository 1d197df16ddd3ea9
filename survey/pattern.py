"""Boustrophedon (lawn-mower) survey pattern over a field polygon in the local ENU frame (metres).

Lanes run along a compass bearing (degrees clockwise from North, as in QGC's grid angle): along-track
axis u = (sin b, cos b), cross-track axis v = (-cos b, sin b) (u turned 90 deg to the left). Two modes:

``sample`` (default, the thesis's grid, Section 5.2): a systematic sample. Capture points are the nodes of
a square grid of pitch `photo_spacing_m` along and `lane_spacing_m` across, offset half a pitch from the
field's bounding edges (Table 6.1: lanes at 18, 54, 90 m on a 100 m square), kept where they lie inside the
field. Each lane flies the whole chord of the field it crosses; photos are samples of head density.

``cover``: every point of the field lies in some photo footprint. Lanes are spread evenly across the
field with n = ceil((W - w) / s) + 1 lanes for cross-track width W, footprint width w and lane spacing
s <= w, so the outermost footprints reach the edges. Lane k is responsible for the band of cross-track
values within s/2 of it (the outer lanes for everything beyond); the along-track extent of the field
inside that band (its connected parts, projected on u) is covered by footprints of length h at spacing
f <= h, m = ceil((L - h) / f) + 1 of them centred on each part. A point of the band is then within s/2 <=
w/2 across and within h/2 along of some capture, so concave fields and holes are covered too (the lane
may fly over a notch or a hole to reach the next part).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import cast

import numpy as np
import shapely
from shapely import affinity
from shapely.geometry import LineString, Polygon, box

MODES = ("sample", "cover")
# Refused up front, with the number (issue 16 #15): more lanes than a mission can carry (the vehicle
# takes 10,000 items; each lane is 2 waypoints plus camera items) or more photos than a survey day
# (200,000 photos at one per 2 s is 111 h of flight).
MAX_LANES = 4_000
MAX_PHOTOS = 200_000
# Lane bearings tried when none is given: the hull is simplified to this fraction of the lane
# spacing first (a wavy 10k-vertex boundary has thousands of hull edges, each one a full layout),
# and only the few bearings whose width gives the fewest lanes are laid out in full.
HULL_TOLERANCE_FRACTION = 0.01
MAX_FULL_LAYOUTS = 8
_EPS = 1e-9


class PatternError(ValueError):
    """The pattern cannot be laid out with these settings."""


@dataclass(frozen=True, slots=True)
class PatternSpec:
    mode: str  # "sample" or "cover"
    lane_spacing_m: float
    photo_spacing_m: float
    footprint_width_m: float  # across track (image width)
    footprint_height_m: float  # along track (image height)
    heading_deg: float | None = None  # lane bearing; None chooses the one with the fewest turns

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise PatternError(f"mode must be one of {', '.join(MODES)}, got {self.mode!r}")
        for label, v in (
            ("lane spacing", self.lane_spacing_m),
            ("photo spacing", self.photo_spacing_m),
            ("footprint width", self.footprint_width_m),
            ("footprint height", self.footprint_height_m),
        ):
            if not math.isfinite(v) or v <= 0.0:
                raise PatternError(f"{label} must be > 0 m, got {v!r}")
        if self.heading_deg is not None and not math.isfinite(self.heading_deg):
            raise PatternError(f"heading must be finite, got {self.heading_deg!r}")
        if self.mode == "cover":
            if self.lane_spacing_m > self.footprint_width_m * (1 + 1e-12):
                raise PatternError(
                    f"cover mode: lane spacing {self.lane_spacing_m:.2f} m exceeds the footprint width "
                    f"{self.footprint_width_m:.2f} m, so lanes leave gaps (use sample mode or a smaller "
                    f"spacing)"
                )
            if self.photo_spacing_m > self.footprint_height_m * (1 + 1e-12):
                raise PatternError(
                    f"cover mode: photo spacing {self.photo_spacing_m:.2f} m exceeds the footprint length "
                    f"{self.footprint_height_m:.2f} m, so photos leave gaps (use sample mode or a smaller "
                    f"spacing)"
                )


@dataclass(frozen=True, slots=True)
class Lane:
    """One lane, in flight order: fly `start_xy` -> `end_xy`; `captures` in flight order.

    `runs` are (first, last) indices into `captures` of photos taken at the regular pitch without a
    break, so a distance or time trigger can be started at `first` and stopped after `last`.
    """

    index: int
    start_xy: tuple[float, float]
    end_xy: tuple[float, float]
    captures: tuple[tuple[float, float], ...]
    runs: tuple[tuple[int, int], ...]

    @property
    def length_m(self) -> float:
        return math.dist(self.start_xy, self.end_xy)


@dataclass(frozen=True, slots=True)
class Pattern:
    spec: PatternSpec
    heading_deg: float  # lane bearing actually used, [0, 180)
    lanes: tuple[Lane, ...]

    @property
    def captures(self) -> list[tuple[float, float]]:
        return [c for lane in self.lanes for c in lane.captures]

    @property
    def path_xy(self) -> list[tuple[float, float]]:
        """Lane ends in flight order (the horizontal survey path, without take-off and landing)."""
        pts: list[tuple[float, float]] = []
        for lane in self.lanes:
            pts.extend((lane.start_xy, lane.end_xy))
        return pts

    @property
    def path_length_m(self) -> float:
        p = self.path_xy
        return sum(math.dist(a, b) for a, b in zip(p, p[1:]))

    def footprint(self, centre_xy: tuple[float, float]) -> Polygon:
        """The footprint rectangle of a photo taken at `centre_xy` (width across track)."""
        u, v = axes(self.heading_deg)
        hw, hh = self.spec.footprint_width_m / 2.0, self.spec.footprint_height_m / 2.0
        cx, cy = centre_xy
        corners = [
            (cx + sa * hh * u[0] + sc * hw * v[0], cy + sa * hh * u[1] + sc * hw * v[1])
            for sa, sc in ((-1, -1), (1, -1), (1, 1), (-1, 1))
        ]
        return Polygon(corners)

    def footprints(self) -> list[Polygon]:
        return [self.footprint(c) for c in self.captures]


def axes(heading_deg: float) -> tuple[tuple[float, float], tuple[float, float]]:
    """Along-track u and cross-track v unit vectors (ENU) of a lane bearing."""
    b = math.radians(heading_deg)
    u = (math.sin(b), math.cos(b))
    return u, (-u[1], u[0])


def _to_track(poly: Polygon, heading_deg: float) -> Polygon:
    """Field in track coordinates: x' = along-track a = p.u, y' = cross-track c = p.v."""
    u, v = axes(heading_deg)
    return affinity.affine_transform(poly, [u[0], u[1], v[0], v[1], 0.0, 0.0])


def _from_track(heading_deg: float, a: float, c: float) -> tuple[float, float]:
    u, v = axes(heading_deg)
    return (a * u[0] + c * v[0], a * u[1] + c * v[1])


@dataclass(frozen=True, slots=True)
class _TrackLane:
    c: float
    a_start: float
    a_end: float
    captures_a: tuple[float, ...]
    runs: tuple[tuple[int, int], ...]


def _grid(lo: float, hi: float, pitch: float, home: float) -> np.ndarray:
    """Grid nodes half a pitch in from the edge nearest home, every pitch, inside (lo, hi)."""
    n = max(0, math.ceil((hi - lo - pitch / 2.0) / pitch - _EPS))
    steps = pitch / 2.0 + pitch * np.arange(n)
    return np.sort(lo + steps) if abs(home - lo) <= abs(home - hi) else np.sort(hi - steps)


def _sample_lanes(tpoly: Polygon, spec: PatternSpec, home_ac: tuple[float, float]) -> list[_TrackLane]:
    amin, cmin, amax, cmax = tpoly.bounds
    # Anchored at the field edges nearest home: Table 6.1 takes off at the corner (0, 0) and flies
    # lanes at y = 18, 54, 90 m with photos at x = 18, 54, 90 m.
    cs = _grid(cmin, cmax, spec.lane_spacing_m, home_ac[1])
    as_ = _grid(amin, amax, spec.photo_spacing_m, home_ac[0])
    lanes: list[_TrackLane] = []
    for c in cs:
        inside = shapely.contains_xy(tpoly, as_, np.full_like(as_, c)) if len(as_) else np.zeros(0, bool)
        idx = np.nonzero(inside)[0]
        if len(idx) == 0:
            continue
        chord = tpoly.intersection(LineString([(amin - 1.0, c), (amax + 1.0, c)]))
        a0, _, a1, _ = chord.bounds
        runs: list[tuple[int, int]] = []
        start = 0
        for j in range(1, len(idx) + 1):
            if j == len(idx) or idx[j] != idx[j - 1] + 1:
                runs.append((start, j - 1))
                start = j
        lanes.append(
            _TrackLane(float(c), float(a0), float(a1), tuple(float(a) for a in as_[idx]), tuple(runs))
        )
    return lanes


def _cover_lanes(tpoly: Polygon, spec: PatternSpec) -> list[_TrackLane]:
    amin, cmin, amax, cmax = tpoly.bounds
    s, f = spec.lane_spacing_m, spec.photo_spacing_m
    w, h = spec.footprint_width_m, spec.footprint_height_m
    width = cmax - cmin
    n = 1 if width <= w else math.ceil((width - w) / s - _EPS) + 1
    centre = (cmin + cmax) / 2.0
    lanes: list[_TrackLane] = []
    for k in range(n):
        c = centre + (k - (n - 1) / 2.0) * s
        lo = cmin - 1.0 if k == 0 else c - s / 2.0
        hi = cmax + 1.0 if k == n - 1 else c + s / 2.0
        band = tpoly.intersection(box(amin - 1.0, lo, amax + 1.0, hi))
        parts = [g for g in getattr(band, "geoms", [band]) if not g.is_empty and g.area > 0.0]
        intervals = sorted((g.bounds[0], g.bounds[2]) for g in parts)
        merged: list[list[float]] = []
        for a0, a1 in intervals:
            if merged and a0 <= merged[-1][1] + 1e-9:
                merged[-1][1] = max(merged[-1][1], a1)
            else:
                merged.append([a0, a1])
        if not merged:
            continue
        caps: list[float] = []
        runs: list[tuple[int, int]] = []
        for a0, a1 in merged:
            length = a1 - a0
            m = 1 if length <= h else math.ceil((length - h) / f - _EPS) + 1
            mid = (a0 + a1) / 2.0
            first = len(caps)
            caps.extend(mid + (j - (m - 1) / 2.0) * f for j in range(m))
            runs.append((first, len(caps) - 1))
        lanes.append(_TrackLane(c, merged[0][0], merged[-1][1], tuple(caps), tuple(runs)))
    return lanes


def _assemble(
    track_lanes: list[_TrackLane], heading: float, spec: PatternSpec, home_xy: tuple[float, float]
) -> Pattern:
    """Order lanes boustrophedon-style, entering at the corner nearest home."""
    best: tuple[float, int, Pattern] | None = None
    for order_rev in (False, True):
        for first_rev in (False, True):
            seq = list(reversed(track_lanes)) if order_rev else list(track_lanes)
            lanes: list[Lane] = []
            for i, tl in enumerate(seq):
                reverse = (i % 2 == 1) != first_rev
                caps_a = list(tl.captures_a)
                runs = list(tl.runs)
                a_start, a_end = tl.a_start, tl.a_end
                if reverse:
                    a_start, a_end = a_end, a_start
                    last = len(caps_a) - 1
                    caps_a.reverse()
                    runs = [(last - b, last - a) for a, b in reversed(runs)]
                lanes.append(
                    Lane(
                        i,
                        _from_track(heading, a_start, tl.c),
                        _from_track(heading, a_end, tl.c),
                        tuple(_from_track(heading, a, tl.c) for a in caps_a),
                        tuple(runs),
                    )
                )
            pat = Pattern(spec, heading, tuple(lanes))
            d = math.dist(home_xy, lanes[0].start_xy) if lanes else 0.0
            rank = 2 * int(order_rev) + int(first_rev)  # prefer the unreversed (thesis) order on ties
            if best is None or d < best[0] - 1e-6 or (abs(d - best[0]) <= 1e-6 and rank < best[1]):
                best = (d, rank, pat)
    assert best is not None
    return best[2]


def check_size(field_m: Polygon, spec: PatternSpec, heading_deg: float) -> None:
    """Refuse, before any grid is built, a layout with more than MAX_LANES lanes or MAX_PHOTOS
    photos (bounding-box counts in track coordinates: an upper bound on lanes and on each lane's
    grid, and the area over one grid cell for the photos)."""
    amin, cmin, amax, cmax = _to_track(field_m, heading_deg % 180.0).bounds
    lanes = (cmax - cmin) / spec.lane_spacing_m
    if lanes > MAX_LANES:
        raise PatternError(
            f"lane spacing {spec.lane_spacing_m:g} m makes {lanes:.3g} lanes across the field, "
            f"more than {MAX_LANES}; use a larger --spacing (or a higher altitude)"
        )
    per_lane = (amax - amin) / spec.photo_spacing_m
    photos = field_m.area / (spec.lane_spacing_m * spec.photo_spacing_m)
    if per_lane > MAX_PHOTOS or photos > MAX_PHOTOS:
        raise PatternError(
            f"photo spacing {spec.photo_spacing_m:g} m x lane spacing {spec.lane_spacing_m:g} m "
            f"makes about {max(per_lane, photos):.3g} photos, more than {MAX_PHOTOS}; use a "
            f"larger --photo-spacing / --spacing (or a higher altitude)"
        )


def layout(
    field_m: Polygon, spec: PatternSpec, heading_deg: float, home_xy: tuple[float, float] = (0.0, 0.0)
) -> Pattern:
    """The pattern at a given lane bearing."""
    heading = heading_deg % 180.0
    check_size(field_m, spec, heading)
    tpoly = _to_track(field_m, heading)
    shapely.prepare(tpoly)  # many point-in-polygon and chord queries against one polygon
    u, v = axes(heading)
    home_ac = (home_xy[0] * u[0] + home_xy[1] * u[1], home_xy[0] * v[0] + home_xy[1] * v[1])
    track_lanes = _sample_lanes(tpoly, spec, home_ac) if spec.mode == "sample" else _cover_lanes(tpoly, spec)
    return _assemble(track_lanes, heading, spec, home_xy)


def candidate_headings(field_m: Polygon, tolerance_m: float = 0.0) -> list[float]:
    """East-West and North-South, then the bearing of every convex-hull edge (the minimum-width
    direction, which gives the fewest lanes, is parallel to one of them), the hull simplified to
    `tolerance_m` (which moves a width by at most 2 x tolerance)."""
    out = [90.0, 0.0]
    hull_poly = cast(Polygon, field_m.convex_hull)  # a field has an area: its hull is a polygon
    if tolerance_m > 0.0:
        simpler = hull_poly.simplify(tolerance_m)
        hull_poly = simpler if isinstance(simpler, Polygon) and not simpler.is_empty else hull_poly
    hull = hull_poly.exterior.coords
    for (x0, y0), (x1, y1) in zip(hull, hull[1:]):
        if math.hypot(x1 - x0, y1 - y0) < 1e-6:
            continue
        b = round(math.degrees(math.atan2(x1 - x0, y1 - y0)) % 180.0, 9) % 180.0
        if all(abs(b - o) > 1e-6 for o in out):
            out.append(b)
    return out


def _fewest_lane_headings(field_m: Polygon, spec: PatternSpec) -> list[float]:
    """The candidate bearings worth a full layout: by the lane count their cross-track width
    gives (ceil(width / spacing)), the fewest first, at most MAX_FULL_LAYOUTS of them, East-West
    and North-South kept among equals (issue 16 #14: one layout per hull edge was O(n^2))."""
    candidates = candidate_headings(field_m, HULL_TOLERANCE_FRACTION * spec.lane_spacing_m)
    hull = np.asarray(cast(Polygon, field_m.convex_hull).exterior.coords)
    ranked = []
    for order, b in enumerate(candidates):
        _, v = axes(b)
        across = hull @ np.asarray(v)
        lanes = math.ceil((float(across.max() - across.min())) / spec.lane_spacing_m - _EPS)
        ranked.append((lanes, order, b))
    ranked.sort()
    fewest = ranked[0][0]
    return [b for lanes, _, b in ranked if lanes <= fewest + 1][:MAX_FULL_LAYOUTS]


def plan_pattern(field_m: Polygon, spec: PatternSpec, home_xy: tuple[float, float] = (0.0, 0.0)) -> Pattern:
    """Lay out the pattern; with no heading given, choose the one with the fewest lanes (turns),
    then the shortest path, then East-West (the thesis's lanes run along x)."""
    if spec.heading_deg is not None:
        pat = layout(field_m, spec, spec.heading_deg, home_xy)
    else:
        best: tuple[int, float, Pattern] | None = None
        for b in _fewest_lane_headings(field_m, spec):
            pat = layout(field_m, spec, b, home_xy)
            if not pat.lanes:
                continue
            key = (len(pat.lanes), pat.path_length_m + math.dist(home_xy, pat.lanes[0].start_xy))
            if best is None or key[0] < best[0] or (key[0] == best[0] and key[1] < best[1] - 1e-6):
                best = (key[0], key[1], pat)
        pat = best[2] if best is not None else layout(field_m, spec, 90.0, home_xy)
    if not pat.lanes or not pat.captures:
        raise PatternError(
            f"no capture point falls inside the field at a {spec.lane_spacing_m:g} m x "
            f"{spec.photo_spacing_m:g} m pitch; the field is smaller than one grid cell "
            f"(use a smaller --spacing or --mode cover)"
        )
    return pat
