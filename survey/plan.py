"""A survey plan: field + camera + pattern -> path, captures, mission items, trajectory and summary.

Heights: the camera flies `altitude_above_canopy_m` above the crop (footprint and GSD use it) and
`altitude_above_canopy_m + crop_height_m` above the take-off point (the mission altitude); Section 5.2
and Table 6.1: 4 m + 1 m = 5 m.

The path (local ENU metres from the take-off point's frame) is: climb at home, fly to the first lane, the
lanes boustrophedon-style, then land at the last lane end (Table 6.1) or return home. The flight core
times it with cubic legs at rest at every corner (`flightcore.trajectory.WaypointTrajectory.from_path`,
Appendix E), so the flight time is path length / speed (plus the holds of a hover-and-capture plan).

Energy: hover power of the thesis's rotor model, P = 4 k_D w_h^3 (shaft power: drag torque k_D w^2
times w, with 4 k_T w_h^2 = m g), or momentum theory P = 4 (m g / 4)^(3/2) / sqrt(2 rho pi r^2) when a
rotor radius is given; divided by a drive efficiency. At 0.5-2 m/s a multirotor needs about its hover
power, so energy = P * flight time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from dataclasses import field as dc_field
from typing import Any

import shapely
from shapely.geometry import Polygon

from flightcore.params import VehicleParams
from flightcore.trajectory import Waypoint, WaypointTrajectory
from survey.camera import GOPRO_HERO9_THESIS, GOPRO_HERO9_WIDE, Camera
from survey.field import Field, LatLon
from survey.mission import Mission, build_mission
from survey.pattern import Pattern, PatternSpec, axes, plan_pattern

THESIS_GRID_M = 36.0  # Section 5.2: one photo every 36 m, lanes 36 m apart (Table 6.1)
COVER_OVERLAP_PCT = 20.0  # default side/front overlap in cover mode: margin for position error
AIR_DENSITY_KG_M3 = 1.225
DEFAULT_BATTERY_WH = 3 * 3.7 * 2.2  # a 3S 2200 mAh LiPo, 24.4 Wh (a parameter, not in the thesis)
SUMMARY_KEYS = (
    "area_m2",
    "lanes",
    "captures",
    "path_length_m",
    "flight_time_s",
    "trigger_interval_s",
    "trigger_distance_m",
    "altitude_m",
    "footprint_m",
    "gsd_mm_px",
    "head_width_px",
    "imaged_fraction",
    "overlap_m",
    "energy_wh",
    "warnings",
)
MAX_HOME_DISTANCE_M = 5_000.0  # take-off within radio/visual range of the field
# The flight path (not the photo positions) is rounded to the micrometre: it removes the 1e-10 m
# projection round-trip noise from the trajectory table (Table 6.1 reads 0, 18, 100 m exactly).
_SNAP_M = 1e-6


class PlanError(ValueError):
    """The options do not make a plan; the message says which."""


@dataclass(frozen=True)
class PlanOptions:
    mode: str = "sample"
    camera: Camera = GOPRO_HERO9_WIDE
    spacing_m: float | None = None  # lane spacing (and photo pitch unless photo_spacing_m)
    photo_spacing_m: float | None = None
    side_overlap_pct: float | None = None
    front_overlap_pct: float | None = None
    heading_deg: float | None = None
    altitude_above_canopy_m: float = 4.0
    crop_height_m: float = 1.0
    speed_m_s: float = 0.5
    trigger: str = "distance"
    hold_s: float = 2.0
    end: str = "land"
    home: LatLon | None = None
    vehicle: VehicleParams = dc_field(default_factory=VehicleParams)
    battery_wh: float = DEFAULT_BATTERY_WH
    battery_reserve: float = 0.2
    drive_efficiency: float = 0.7
    rotor_radius_m: float | None = None  # None: P = 4 k_D w^3; else momentum theory
    preset: str | None = None

    def __post_init__(self) -> None:
        checks = (
            ("altitude above canopy", self.altitude_above_canopy_m, 0.0, 500.0),
            ("speed", self.speed_m_s, 0.0, 30.0),
            ("battery capacity", self.battery_wh, 0.0, 1e5),
            ("drive efficiency", self.drive_efficiency, 0.0, 1.0),
        )
        for label, v, lo, hi in checks:
            if not math.isfinite(v) or not lo < v <= hi:
                raise PlanError(f"{label} must be in ({lo:g}, {hi:g}], got {v!r}")
        if not math.isfinite(self.crop_height_m) or self.crop_height_m < 0.0:
            raise PlanError(f"crop height must be >= 0 m, got {self.crop_height_m!r}")
        if not math.isfinite(self.hold_s) or self.hold_s < 0.0:
            raise PlanError(f"hold must be >= 0 s, got {self.hold_s!r}")
        if not 0.0 <= self.battery_reserve < 1.0:
            raise PlanError(f"battery reserve must be in [0, 1), got {self.battery_reserve!r}")
        for label, opt in (
            ("side overlap", self.side_overlap_pct),
            ("front overlap", self.front_overlap_pct),
        ):
            if opt is not None and (not math.isfinite(opt) or not 0.0 <= opt <= 95.0):
                raise PlanError(f"{label} must be in [0, 95] %, got {opt!r}")
        for label, opt in (
            ("spacing", self.spacing_m),
            ("photo spacing", self.photo_spacing_m),
            ("rotor radius", self.rotor_radius_m),
        ):
            if opt is not None and (not math.isfinite(opt) or opt <= 0.0):
                raise PlanError(f"{label} must be > 0 m, got {opt!r}")

    @property
    def altitude_m(self) -> float:
        return self.altitude_above_canopy_m + self.crop_height_m


@dataclass(frozen=True)
class SurveyPlan:
    field: Field
    options: PlanOptions
    pattern: Pattern
    home_xy: tuple[float, float]
    path_xyz: tuple[tuple[float, float, float], ...]
    trajectory: WaypointTrajectory
    mission: Mission

    @property
    def camera(self) -> Camera:
        return self.options.camera

    @property
    def footprint_m(self) -> tuple[float, float]:
        return self.camera.footprint_m(self.options.altitude_above_canopy_m)

    @property
    def captures_xy(self) -> list[tuple[float, float]]:
        return self.pattern.captures

    def latlon(self, x_m: float, y_m: float) -> tuple[float, float]:
        p = self.field.latlon_of(x_m, y_m)
        return p.lat_deg, p.lon_deg

    @property
    def home(self) -> LatLon:
        return self.field.latlon_of(*self.home_xy)

    @property
    def path_length_m(self) -> float:
        p = self.path_xyz
        return sum(math.dist(a, b) for a, b in zip(p, p[1:]))

    def footprints(self) -> list[Polygon]:
        return self.pattern.footprints()

    def imaged_fraction(self, footprints: list[Polygon] | None = None) -> float:
        fps = self.footprints() if footprints is None else footprints
        if not fps:
            return 0.0
        poly = self.field.polygon_m
        # Fixed-precision (1 um grid) overlay: GEOS's floating overlay can drop a whole rectangle when
        # many footprints abut exactly (0 % overlap); snapping changes the area by < perimeter x 1 um.
        union = shapely.union_all(fps, grid_size=_SNAP_M)
        return min(1.0, float(shapely.intersection(poly, union, grid_size=_SNAP_M).area / poly.area))

    def hover_power_w(self) -> float:
        """Electrical hover power (W): shaft power of the rotor model over the drive efficiency."""
        v = self.options.vehicle
        if self.options.rotor_radius_m is None:
            shaft = 4.0 * v.k_drag_nm_s2 * v.hover_omega_rad_s**3  # k_D w^2 torque times w
        else:
            thrust = v.weight_n / 4.0  # per rotor; ideal induced power T^1.5 / sqrt(2 rho A)
            area = math.pi * self.options.rotor_radius_m**2
            shaft = 4.0 * thrust**1.5 / math.sqrt(2.0 * AIR_DENSITY_KG_M3 * area)
        return shaft / self.options.drive_efficiency

    def energy_wh(self) -> float:
        return self.hover_power_w() * self.trajectory.duration_s / 3600.0

    def summary(self) -> dict[str, Any]:
        """The summary with exactly `SUMMARY_KEYS` (issue 5, item 5)."""
        o = self.options
        w, h = self.footprint_m
        spec = self.pattern.spec
        warnings = list(self.camera.warnings(o.altitude_above_canopy_m))
        frac = self.imaged_fraction()
        if o.mode == "sample" and frac < 0.999:
            warnings.append(
                f"sample mode: the photos image {frac * 100:.1f} % of the field; they are a "
                f"systematic sample of head density, not a map (use --mode cover to image "
                f"all of it)"
            )
        energy = self.energy_wh()
        usable = o.battery_wh * (1.0 - o.battery_reserve)
        if energy > usable:
            warnings.append(
                f"the flight needs {energy:.1f} Wh, more than the {usable:.1f} Wh usable from a "
                f"{o.battery_wh:.1f} Wh battery with {o.battery_reserve * 100:.0f} % reserve: "
                f"about {math.ceil(energy / usable)} battery packs"
            )
        if o.trigger == "time":
            warnings.append(
                "time triggering assumes a steady ground speed; wind and turns shift the photos "
                "along the lane"
            )
        if o.preset == "thesis":
            warnings.extend(thesis_discrepancies(self))
        return {
            "area_m2": self.field.area_m2,
            "lanes": len(self.pattern.lanes),
            "captures": len(self.captures_xy),
            "path_length_m": self.path_length_m,
            "flight_time_s": self.trajectory.duration_s,
            "trigger_interval_s": spec.photo_spacing_m / o.speed_m_s,
            "trigger_distance_m": spec.photo_spacing_m,
            "altitude_m": o.altitude_m,
            "footprint_m": {"width": w, "height": h},
            "gsd_mm_px": self.camera.gsd_mm_px(o.altitude_above_canopy_m),
            "head_width_px": self.camera.head_width_px(o.altitude_above_canopy_m),
            "imaged_fraction": frac,
            "overlap_m": {"along_track": h - spec.photo_spacing_m, "cross_track": w - spec.lane_spacing_m},
            "energy_wh": energy,
            "warnings": warnings,
        }


def resolve_spacing(options: PlanOptions) -> tuple[float, float]:
    """(lane spacing, photo pitch) in metres.

    Explicit --spacing / --photo-spacing win; otherwise overlaps with the camera footprint (always in
    cover mode, COVER_OVERLAP_PCT by default); otherwise the thesis's 36 m grid.
    """
    w, h = options.camera.footprint_m(options.altitude_above_canopy_m)
    cover = options.mode == "cover"
    if options.spacing_m is not None:
        lane = options.spacing_m
    elif options.side_overlap_pct is not None or cover:
        side = COVER_OVERLAP_PCT if options.side_overlap_pct is None else options.side_overlap_pct
        lane = w * (1.0 - side / 100.0)
    else:
        lane = THESIS_GRID_M
    if options.photo_spacing_m is not None:
        photo = options.photo_spacing_m
    elif options.spacing_m is not None and not cover:
        photo = options.spacing_m
    elif options.front_overlap_pct is not None or cover:
        front = COVER_OVERLAP_PCT if options.front_overlap_pct is None else options.front_overlap_pct
        photo = h * (1.0 - front / 100.0)
    else:
        photo = THESIS_GRID_M
    return lane, photo


def _snap(v: float) -> float:
    return round(v / _SNAP_M) * _SNAP_M + 0.0


def lane_yaw_rad(heading_deg: float) -> float:
    """ENU yaw (from East, counter-clockwise) of the along-track axis: the camera's image height runs
    along the lane and its width across, as the footprint assumes (Table 6.1: lanes along x, yaw 0)."""
    u, _ = axes(heading_deg)
    return round(math.atan2(u[1], u[0]), 12) + 0.0  # round: bearing 90 gives exactly 0 (Appendix E)


def make_plan(fld: Field, options: PlanOptions) -> SurveyPlan:
    """Lay out the pattern over `fld`, build the 3-D path (take-off at home, climb, lanes, land or
    return), time it with the flight core's cubic legs and expand it into mission items."""
    lane_m, photo_m = resolve_spacing(options)
    w, h = options.camera.footprint_m(options.altitude_above_canopy_m)
    home_xy = (0.0, 0.0)
    if options.home is not None:
        xs, ys = fld.to_local([options.home.lon_deg], [options.home.lat_deg])
        home_xy = (_snap(xs[0]), _snap(ys[0]))
        d = fld.polygon_m.exterior.distance(shapely.geometry.Point(home_xy))
        if d > MAX_HOME_DISTANCE_M:
            raise PlanError(
                f"home {options.home} (lat, lon) is {d / 1000:.1f} km from the field; check "
                f"the coordinate order (LAT,LON)"
            )
    try:
        spec = PatternSpec(options.mode, lane_m, photo_m, w, h, options.heading_deg)
        pattern = plan_pattern(fld.polygon_m, spec, home_xy)
    except ValueError as exc:
        raise PlanError(str(exc)) from None
    alt = options.altitude_m
    path: list[tuple[float, float, float]] = [(home_xy[0], home_xy[1], 0.0), (home_xy[0], home_xy[1], alt)]
    holds: dict[int, float] = {}
    for lane in pattern.lanes:
        path.append((*lane.start_xy, alt))
        if options.trigger == "waypoint":
            for c in lane.captures:
                if math.dist(c, path[-1][:2]) > 1e-3:
                    path.append((*c, alt))
                holds[len(path) - 1] = options.hold_s
        path.append((*lane.end_xy, alt))
    if options.end == "land":
        path.append((*pattern.lanes[-1].end_xy, 0.0))
    else:
        path.extend([(home_xy[0], home_xy[1], alt), (home_xy[0], home_xy[1], 0.0)])
    dedup: list[tuple[float, float, float]] = []
    dedup_holds: dict[int, float] = {}
    path = [(_snap(x), _snap(y), _snap(z)) for x, y, z in path]
    for i, p in enumerate(path):
        if not dedup or math.dist(p, dedup[-1]) > 1e-9:
            dedup.append(p)
        if i in holds:
            dedup_holds[len(dedup) - 1] = dedup_holds.get(len(dedup) - 1, 0.0) + holds[i]
    yaw = lane_yaw_rad(pattern.heading_deg)
    traj = WaypointTrajectory.from_path(dedup, options.speed_m_s, 0.0, yaw)
    if dedup_holds:
        traj = _with_holds(traj, dedup_holds)
    mission = build_mission(
        pattern,
        lambda x, y: _latlon(fld, x, y),
        home_xy,
        alt,
        options.speed_m_s,
        options.trigger,
        options.end,
        options.hold_s,
    )
    return SurveyPlan(fld, options, pattern, home_xy, tuple(dedup), traj, mission)


def _latlon(fld: Field, x: float, y: float) -> tuple[float, float]:
    p = fld.latlon_of(x, y)
    return p.lat_deg, p.lon_deg


def _with_holds(traj: WaypointTrajectory, holds: dict[int, float]) -> WaypointTrajectory:
    """Insert a hover of holds[i] seconds at waypoint i (hover-and-capture)."""
    out: list[Waypoint] = []
    shift = 0.0
    for i, w in enumerate(traj.waypoints):
        out.append(Waypoint(w.t_s + shift, w.x_m, w.y_m, w.z_m, w.yaw_rad))
        hold = holds.get(i, 0.0)
        if hold > 0.0:
            shift += hold
            out.append(Waypoint(w.t_s + shift, w.x_m, w.y_m, w.z_m, w.yaw_rad))
    return WaypointTrajectory(out)


# --- thesis preset --------------------------------------------------------------------------------

THESIS_TEXT_SPEED_M_S = 0.5  # Section 5.2 / 6.2.2 text
THESIS_TABLE_SPEED_M_S = 2.0  # Table 6.1: 18 m in 9 s, 100 m in 50 s (docs/thesis.md slip 6)
THESIS_PHOTOS_PER_HA = 10  # Section 5.2
THESIS_OVERLAP_M = 0.04  # Section 5.2
THESIS_INTERVAL_S = 72.0  # Section 5.2


def thesis_preset_options(**overrides: Any) -> PlanOptions:
    """Section 5.2 and Table 6.1: 36 m grid, lanes along x (bearing 90), 4 m above a 1 m crop, the
    thesis's camera assumption, flown at Table 6.1's 2 m/s, landing at the last lane end."""
    base: dict[str, Any] = dict(
        mode="sample",
        camera=GOPRO_HERO9_THESIS,
        spacing_m=THESIS_GRID_M,
        photo_spacing_m=THESIS_GRID_M,
        heading_deg=90.0,
        altitude_above_canopy_m=4.0,
        crop_height_m=1.0,
        speed_m_s=THESIS_TABLE_SPEED_M_S,
        trigger="distance",
        end="land",
        preset="thesis",
    )
    base.update(overrides)
    return PlanOptions(**base)


def thesis_comparison(plan: SurveyPlan) -> list[dict[str, str]]:
    """Rows: quantity, what the thesis says, what the geometry gives (docs/thesis.md slips 6, 7, 9)."""
    o = plan.options
    w, h = plan.footprint_m
    spec = plan.pattern.spec
    wide_w, wide_h = GOPRO_HERO9_WIDE.footprint_m(o.altitude_above_canopy_m)
    wide_spec = replace(spec, footprint_width_m=wide_w, footprint_height_m=wide_h)
    wide_fps = replace(plan.pattern, spec=wide_spec).footprints()
    wide_frac = plan.imaged_fraction(wide_fps)
    photos_per_ha = len(plan.captures_xy) / (plan.field.area_m2 / 10_000.0)
    interval = spec.photo_spacing_m / o.speed_m_s
    gsd = plan.camera.gsd_mm_px(o.altitude_above_canopy_m)
    return [
        {
            "quantity": "photos per hectare",
            "thesis": f"{THESIS_PHOTOS_PER_HA}",
            "geometry": f"{photos_per_ha:.0f} ({len(plan.pattern.lanes)} lanes x "
            f"{len(plan.pattern.lanes[0].captures)} photos on the {spec.photo_spacing_m:g} m grid)",
        },
        {
            "quantity": "overlap of neighbouring photos",
            "thesis": f"{THESIS_OVERLAP_M} m",
            "geometry": f"{w - spec.lane_spacing_m:.2f} m with the thesis's {w:.2f} m footprint; "
            f"{wide_w - spec.lane_spacing_m:.1f} m across / {wide_h - spec.photo_spacing_m:.1f} m "
            f"along (gaps) with the HERO9 Wide lens",
        },
        {
            "quantity": f"footprint at {o.altitude_above_canopy_m:g} m",
            "thesis": "36 m x 36 m (1296 m^2) at 4 m",
            "geometry": f"{w:.2f} m square = 2 x {o.altitude_above_canopy_m:g} m x tan(155/2 deg), 155 deg read "
            f"as a rectilinear diagonal; HERO9 Wide: {wide_w:.1f} x {wide_h:.1f} m",
        },
        {
            "quantity": "share of the field imaged",
            "thesis": "complete coverage",
            "geometry": f"{plan.imaged_fraction() * 100:.1f} % with the thesis footprint, "
            f"{wide_frac * 100:.1f} % with the HERO9 Wide lens",
        },
        {
            "quantity": "speed",
            "thesis": f"{THESIS_TEXT_SPEED_M_S} m/s (text)",
            "geometry": f"Table 6.1 flies {THESIS_TABLE_SPEED_M_S:g} m/s (18 m in 9 s, 100 m in 50 s); "
            f"this plan flies {o.speed_m_s:g} m/s",
        },
        {
            "quantity": "photo interval",
            "thesis": f"{THESIS_INTERVAL_S:g} s",
            "geometry": f"{spec.photo_spacing_m:g} m / {o.speed_m_s:g} m/s = {interval:g} s in this plan "
            f"({spec.photo_spacing_m / THESIS_TEXT_SPEED_M_S:g} s at the text's "
            f"{THESIS_TEXT_SPEED_M_S} m/s)",
        },
        {
            "quantity": "ground sampling distance",
            "thesis": "not stated",
            "geometry": f"{gsd:.2f} mm/px at nadir (GWHD training images: 0.10-0.62 mm/px)",
        },
    ]


def thesis_discrepancies(plan: SurveyPlan) -> list[str]:
    return [
        f"thesis vs geometry, {r['quantity']}: thesis {r['thesis']}; geometry {r['geometry']}"
        for r in thesis_comparison(plan)
        if r["thesis"] != "not stated"
    ]
