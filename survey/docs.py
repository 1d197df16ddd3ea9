"""Write docs/survey.md (and its figures under docs/survey/) from the planner itself.

    python -m survey.docs            # regenerate docs/survey.md and docs/survey/*.png
    python -m survey.docs --check    # exit 1 if docs/survey.md differs from what the code gives

Every number in docs/survey.md comes from here; edit the prose below, never the generated file.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from tabulate import tabulate

from survey.camera import (GWHD_GSD_RANGE_MM_PX, HEAD_WIDTH_M, HERO9_IMAGE_PX, LINEAR_CALIBRATION,
                           MIN_HEAD_WIDTH_PX, PRESETS, WIDE_CALIBRATION)
from survey.field import (MAX_FIELD_AREA_M2, MAX_ORIGIN_DISTANCE_M, MIN_FIELD_AREA_M2, THESIS_ORIGIN,
                          parse_field)
from survey.mission import MAX_DISTANCE_FROM_HOME_M
from survey.plan import (COVER_OVERLAP_PCT, DEFAULT_BATTERY_WH, SUMMARY_KEYS, PlanOptions, make_plan,
                         thesis_comparison, thesis_preset_options)
from survey.plan_cli import summary_rows

ROOT = Path(__file__).resolve().parent.parent
DOC = ROOT / "docs" / "survey.md"
FIG_DIR = ROOT / "docs" / "survey"

KEY_MEANING = {
    "area_m2": "field area in the local UTM frame (holes excluded)",
    "lanes": "number of boustrophedon lanes flown",
    "captures": "photos the mission takes (capture points)",
    "path_length_m": "3-D path: climb, transit to the first lane, lanes and turns, descent (or return)",
    "flight_time_s": "duration of the flight core's trajectory: every leg a cubic at rest at both ends, "
                     "mean speed = `--speed` (plus hover holds with `--trigger waypoint`)",
    "trigger_interval_s": "photo pitch / speed (what a time trigger uses)",
    "trigger_distance_m": "photo pitch along a lane (what a distance trigger uses)",
    "altitude_m": "flight altitude above take-off = height above the canopy + crop height",
    "footprint_m": "ground rectangle one photo covers at nadir: `width` across track (image width), "
                   "`height` along track",
    "gsd_mm_px": "ground sampling distance at the image centre, from the lens's focal length in pixels",
    "head_width_px": "a 1.5 cm wheat head in pixels at nadir",
    "imaged_fraction": "share of the field inside at least one footprint",
    "overlap_m": "footprint minus spacing, `along_track` and `cross_track`; negative = gap between photos",
    "energy_wh": "hover power x flight time (see Energy)",
    "warnings": "GSD outside the detector's training range, sampling instead of coverage, battery, "
                "time-trigger caveat, and (thesis preset) thesis-vs-geometry differences",
}


def _f(v: float, nd: int = 2) -> str:
    return f"{v:.{nd}f}"


def camera_table(height_m: float = 4.0) -> str:
    rows = []
    lo, hi = GWHD_GSD_RANGE_MM_PX
    for cam in PRESETS.values():
        w, h = cam.footprint_m(height_m)
        rows.append((f"`{cam.name}`", cam.projection, f"{cam.hfov_deg:.1f} x {cam.vfov_deg:.1f}",
                     f"{cam.focal_length_px:.1f}", f"{w:.2f} x {h:.2f}", _f(cam.gsd_mm_px(height_m), 3),
                     _f(cam.head_width_px(height_m), 1), _f(hi * cam.focal_length_px / 1000.0, 2)))
    return tabulate(rows, headers=("camera", "model", "FOV (deg, H x V)", "f (px)",
                                   f"footprint at {height_m:g} m (m)", "GSD (mm/px)", "head (px)",
                                   f"height for {hi} mm/px (m)"), tablefmt="github")


def render(write_figures: bool = False) -> str:
    thesis = make_plan(parse_field("1ha"), thesis_preset_options())
    default = make_plan(parse_field("1ha"), PlanOptions())
    cover = make_plan(parse_field("1ha"), PlanOptions(mode="cover"))
    ts, ds, cs = thesis.summary(), default.summary(), cover.summary()
    if write_figures:
        from survey.export.png_map import write_png
        FIG_DIR.mkdir(parents=True, exist_ok=True)
        write_png(thesis, FIG_DIR / "thesis_preset.png")
        write_png(default, FIG_DIR / "sample_wide.png")
        write_png(cover, FIG_DIR / "cover_wide.png")

    traj_rows = [(_f(w.t_s, 1), _f(w.x_m, 1), _f(w.y_m, 1), _f(w.z_m, 1)) for w in thesis.trajectory.waypoints]
    seg_rows = []
    for s in thesis.trajectory.segments:
        moving = max(("x", "y", "z"), key=lambda a: abs(getattr(s, a)[3]))
        c = getattr(s, moving)
        seg_rows.append((f"{s.t0_s:g}-{s.tf_s:g}", moving, *(f"{0.0 if abs(v) < 1e-9 else v:.12g}" for v in c)))
    comp = [(r["quantity"], r["thesis"], r["geometry"]) for r in thesis_comparison(thesis)]
    compare = [
        ("thesis preset", ts), ("default (sample, HERO9 Wide, 0.5 m/s)", ds),
        (f"cover (HERO9 Wide, {COVER_OVERLAP_PCT:g} % overlaps)", cs)]
    crow = []
    for name, sm in compare:
        crow.append((name, sm["lanes"], sm["captures"], _f(sm["path_length_m"], 0), _f(sm["flight_time_s"] / 60, 1),
                     _f(sm["trigger_interval_s"], 1), f"{sm['footprint_m']['width']:.1f} x {sm['footprint_m']['height']:.1f}",
                     _f(sm["imaged_fraction"] * 100, 1), _f(sm["energy_wh"], 1)))
    v = thesis.options.vehicle
    p_kd = thesis.hover_power_w()
    omega = v.hover_omega_rad_s
    momentum = make_plan(parse_field("1ha"), thesis_preset_options(rotor_radius_m=0.0635)).hover_power_w()
    usable = DEFAULT_BATTERY_WH * 0.8
    from pyproj import Proj
    k_thesis = Proj(f"EPSG:{thesis.field.crs_epsg}").get_factors(THESIS_ORIGIN.lon_deg, THESIS_ORIGIN.lat_deg).meridional_scale
    k_edge = Proj("EPSG:32637").get_factors(36.0, 0.0).meridional_scale  # zone 37's west edge, equator
    k_cm = Proj("EPSG:32637").get_factors(39.0, 0.0).meridional_scale
    cover_packs = math.ceil(cs["energy_wh"] / usable)

    md = f"""# Survey planner (`survey plan`, `survey show`)

<!-- Generated by `python -m survey.docs` from the planner's own code: edit survey/docs.py, not this file. -->

A field team's first command: it turns a field into a flyable photo survey, says what the photos will
show, and writes the mission for QGroundControl/PX4 and the trajectory for our flight core.

## How to plan

```
survey plan --field 1ha                          # the thesis's 36 m grid over 1 ha, HERO9 Wide, 0.5 m/s
survey plan --field 1ha --preset thesis          # Section 5.2 / Table 6.1, with thesis-vs-geometry table
survey plan --field field.geojson --mode cover --out plan/   # every point photographed
survey plan --field 2.5ha --origin 9.03,38.74 --heading 45 -o m.plan -o map.png --json
survey show plan/mission.plan                    # summary + validation of a .plan or QGC WPL file
```

- **Field**: `1ha`, `2.5ha`, `5000m2` (a square) or `100x50m` (East x North) is a rectangle whose
  south-west corner is `--origin LAT,LON` (default: the thesis field, {THESIS_ORIGIN.lat_deg:.7f} N,
  {THESIS_ORIGIN.lon_deg:.7f} E = 10°25'23.7084" N 37°53'17.4702" E); or a GeoJSON Polygon, Feature,
  FeatureCollection (one polygon) or KML `<Polygon>` file, holes allowed. GeoJSON/KML positions are
  `[lon, lat]`; `--origin`, `--home`, QGC `.plan` files and WPL columns are lat, lon.
  Rejected with a message naming the problem: open or too-short rings, self-intersection, holes outside
  the field, coordinates out of range (a GeoJSON latitude above 90 whose longitude fits is reported as
  a probable `[lat, lon]` mix-up), a field more than {MAX_ORIGIN_DISTANCE_M / 1000:g} km from the given origin (same reason), an
  area under {MIN_FIELD_AREA_M2:g} m² or over {MAX_FIELD_AREA_M2 / 1e4:g} ha, a polygon across the antimeridian.
  `survey plan` exits with status 2 and `survey plan: error: ...`.
- **Frame**: the field is projected to the UTM zone of its centre (UPS beyond 84 N / 80 S) with pyproj;
  the local frame is ENU metres from the origin (a file's first vertex by default). Distances and areas are
  UTM grid values: the scale factor runs from {k_cm:.4f} on a zone's central meridian to {k_edge:.4f} at
  its edge ({k_thesis:.5f} at the thesis field); a field across a zone edge is projected in its centre's zone.
- **Camera**: `--camera gopro-hero9-wide` (default), `gopro-hero9-linear`, `gopro-hero9-thesis`, or
  `custom` with `--sensor-width-mm --sensor-height-mm --focal-length-mm --image-width-px --image-height-px`
  (a pinhole camera, QGC's model).
- **Pattern**: `--mode sample` (default) is the thesis's systematic grid at `--spacing` (36 m); `--mode
  cover` spaces lanes and photos from the footprint and `--side-overlap`/`--front-overlap` (default
  {COVER_OVERLAP_PCT:g} % each, margin for position error) so that every point of the field, holes and
  concave corners included, lies in a photo. Lanes run along the bearing with the fewest lanes (ties: the
  shorter path, then East-West as in Table 6.1) unless `--heading DEG` (clockwise from North); they are
  entered at the corner nearest home. Height: `--altitude-above-canopy 4 --crop-height 1` (5 m flight
  altitude), `--speed 0.5` m/s (mean ground speed), `--trigger distance|time|waypoint`, `--end land|rtl`.
- **Outputs**: `--out DIR` writes `mission.plan`, `mission.waypoints`, `plan.geojson`, `trajectory.csv`,
  `trajectory.json`, `map.png`; `-o FILE` (repeatable) writes one, by extension.

## What the numbers mean

`--json` prints exactly these keys (the printed table shows the same values):

{tabulate([(f"`{k}`", KEY_MEANING[k]) for k in SUMMARY_KEYS], headers=("key", "meaning"), tablefmt="github")}

The thesis preset's summary, as `survey plan --field 1ha --preset thesis` prints it:

```
{tabulate(summary_rows(ts), headers=("survey plan", "value"), tablefmt="simple")}
```

Three plans of the same hectare side by side:

{tabulate(crow, headers=("plan", "lanes", "photos", "path (m)", "time (min)", "interval (s)", "footprint (m)",
                          "imaged (%)", "energy (Wh)"), tablefmt="github")}

## Camera geometry

Footprint = 2 H tan(FOV/2) per axis at the image-edge midpoints; for the fisheye Wide lens the ground
rectangle with those half-sizes lies inside the barrel-shaped photo, so it is the conservative footprint.
GSD at nadir = H / f_px. The HERO9 numbers come from gyroflow's lens calibrations (Wide 4:3: f = {WIDE_CALIBRATION[1]} px
at {WIDE_CALIBRATION[0]} px, fisheye; Linear: f = {LINEAR_CALIBRATION[1]} px at {LINEAR_CALIBRATION[0]} px) scaled to {HERO9_IMAGE_PX[0]} x {HERO9_IMAGE_PX[1]} photos; the sensor size and
photo resolution are commonly reported, not confirmed by GoPro (see `/work/shared/reference/survey_anchors.md`).

{camera_table()}

Global Wheat Head Dataset images are {GWHD_GSD_RANGE_MM_PX[0]:.2f}-{GWHD_GSD_RANGE_MM_PX[1]:.2f} mm/px; the
planner warns when the nadir GSD is coarser, and again when a {HEAD_WIDTH_M * 100:g} cm head is under {MIN_HEAD_WIDTH_PX:g} px wide. At the
thesis's 4 m the HERO9 gives {ts['gsd_mm_px']:.2f} mm/px ({ts['gsd_mm_px'] / GWHD_GSD_RANGE_MM_PX[1]:.1f}x the
coarsest GWHD images, a head {ts['head_width_px']:.1f} px wide), and the GSD grows towards the image edges.

## Thesis vs geometry (NOTES.md rules 6, 7, 9)

`--preset thesis` sets the thesis's assumptions — 36 m grid, lanes along x (bearing 90), 4 m above a 1 m
crop, the 155° "diagonal" camera, Table 6.1's 2 m/s, landing at the last lane end — and reports where the
thesis's own figures differ from what its geometry gives:

{tabulate(comp, headers=("quantity", "thesis says", "geometry gives"), tablefmt="github")}

Rules followed: the trigger interval is derived from spacing and speed (rule 6: the text's 72 s assumes
0.5 m/s, Table 6.1 flies 2 m/s); the photo count and overlap are what the grid gives (rule 7); the
footprint, GSD and imaged share are stated and warned about (rule 9). Flags given with the preset win
(`--preset thesis --speed 0.5` flies the text's speed: {36.0 / 0.5:g} s interval, {4 * ts['flight_time_s']:g} s flight).

### Table 6.1 and Appendix E from the planner

The preset's path, timed by `flightcore.trajectory.WaypointTrajectory.from_path` at 2 m/s mean speed per
leg, is Table 6.1 (tests/survey/test_thesis_preset.py checks it row by row and against
`flightcore.trajectory.square_survey()`):

{tabulate(traj_rows, headers=("t (s)", "x (m)", "y (m)", "z (m)"), tablefmt="github")}

and its cubic segments (absolute time, zero velocity at both ends) are Appendix E's, to the digits the
thesis printed (the other axes are constant on each segment):

{tabulate(seg_rows, headers=("segment (s)", "axis", "a0", "a1", "a2", "a3"), tablefmt="github", disable_numparse=True)}

![thesis preset](survey/thesis_preset.png)

With the real Wide lens the same grid images {ds['imaged_fraction'] * 100:.1f} % of the field:

![36 m grid, HERO9 Wide](survey/sample_wide.png)

and full coverage takes {cs['lanes']} lanes and {cs['captures']} photos:

![cover mode, HERO9 Wide](survey/cover_wide.png)

## Energy

Hover power of the thesis's rotor model: each rotor turns at w_h = sqrt(m g / (4 k_T)) =
{omega:.1f} rad/s (Section 3.2) against the drag torque k_D w_h², so the shaft power is 4 k_D w_h³ =
{p_kd * 0.7:.1f} W; divided by a drive efficiency of 0.7 (`--drive-efficiency`) that is {p_kd:.1f} W. With
`--rotor-radius-m 0.0635` (a 5-inch propeller) the planner uses momentum theory instead,
P = 4 (m g/4)^1.5 / sqrt(2 rho pi r²) / efficiency = {momentum:.1f} W: the thesis's k_D implies a lower
power than ideal momentum theory for that propeller, so treat the estimate as a lower bound. At 0.5-2 m/s a
multirotor needs about its hover power, so energy = power x flight time. The battery (`--battery-wh`,
default {DEFAULT_BATTERY_WH:.1f} Wh, a 3S 2200 mAh pack, with `--battery-reserve` 20 %) is a parameter:
the cover plan above needs {cs['energy_wh']:.1f} Wh, {cover_packs} packs of {usable:.1f} usable Wh.

## Formats

- **QGC `.plan`**: fileType `Plan`, version 1; mission version 2, firmwareType 12 (PX4), vehicleType 2,
  `plannedHomePosition` [lat, lon, AMSL 0]; items: `NAV_TAKEOFF`, `DO_CHANGE_SPEED` [1, speed, -1],
  one Survey `ComplexItem` (version 5: polygon [lat, lon], grid angle = lane bearing in ±90°, 0 = North-South
  transects as in QGC's `SurveyComplexItem.cc`) whose `TransectStyleComplexItem.Items` are our generated
  items, then `NAV_LAND` at the last lane end (Table 6.1) or `NAV_RETURN_TO_LAUNCH`. QGC replays a loaded
  survey's `Items` verbatim. The `CameraCalc` is "Manual (no camera specs)" with our altitude, lane spacing
  and trigger distance, so if a user edits the survey in QGC it regenerates transects at our spacing (QGC's
  pinhole model cannot represent the fisheye Wide lens). QGC survey polygons have no holes: a field's holes
  are in our `Items` and GeoJSON, not in the QGC polygon.
- **Camera items**: `distance` starts `DO_SET_CAM_TRIGG_DIST` [pitch, 0, 1] at each run's first capture
  (trigger once now, then every pitch) and stops it [0, 0, 0] half a pitch after the last (QGC sends 1 on
  stop too; we send 0 so no extra photo is taken); `time` uses `IMAGE_START_CAPTURE` [0, pitch/speed, 0]
  and `IMAGE_STOP_CAPTURE`; `waypoint` is QGC's hover-and-capture: a waypoint with `--hold` seconds and
  `IMAGE_START_CAPTURE` [0, 0, 1] at every capture point. The HERO9 is not a MAVLink camera: the companion
  pairs each shot with the vehicle position (NOTES.md rule 10).
- **`QGC WPL 110`**: 12 tab-separated fields per line, line 0 = planned home, column 9 latitude, 10 longitude.
- **GeoJSON**: RFC 7946 `[lon, lat]`, counter-clockwise exteriors; features of kind field, home, lane, path,
  capture, footprint.
- **Trajectory**: `trajectory.csv` (the t/x/y/z/yaw table, a blank line, then t0/tf/axis/a0..a3 per segment)
  and `trajectory.json` (also the frame's origin and EPSG code; `survey.export.trajectory.load_trajectory`
  gives back a `WaypointTrajectory` for the flight core).
- **`survey show PLAN`** reads a `.plan` or WPL file, prints items, waypoints, camera commands, expected
  photos, path length (geodesic), speed, flight time, altitude, polygon area, and validates: QGC's required
  keys and versions, 7 params per item, unique `doJumpId`s, latitudes/longitudes in range and within {MAX_DISTANCE_FROM_HOME_M / 1000:g} km of
  home (a swapped pair lands thousands of km away). Status 0 valid, 1 read but invalid, 2 unreadable.

## Choices and limits

- Sample mode anchors the grid half a pitch from the field edges nearest home (Table 6.1's 18, 54, 90 m),
  keeps the nodes strictly inside the field and flies each lane's whole chord.
- Cover mode assigns each lane the band of cross-track values within half a lane spacing (the outer
  lanes everything beyond) and covers the along-track extent of each connected part of the field in that
  band; lanes fly over notches and holes between parts, and past an edge that is oblique to the lanes
  (by up to half a lane spacing times the tangent of the angle) so that the corner of the band is imaged. The coverage test subtracts every footprint from
  the field in turn (GEOS's floating-point union of exactly abutting rectangles can drop one and report a
  false gap; the planner's imaged share uses a 1 µm fixed-precision overlay for the same reason).
- The footprint's width (the image's long side) runs across the lanes: the camera is mounted with the
  image height along the vehicle's nose, and the vehicle flies nose-first along a lane (PX4's default yaw
  mode; the trajectory's yaw is the lane direction, 0 for Table 6.1). Reverse lanes give the same rectangle.
- The trajectory stops at every corner (zero-velocity cubics, as Appendix E): its flight time is an upper
  bound on PX4's, which cuts corners within the acceptance radius.
- Not modelled: wind, terrain (the thesis assumes level ground), the GoPro's minimum photo interval, geofence.
"""
    return md


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m survey.docs", description=__doc__.split("\n\n")[0])
    ap.add_argument("--check", action="store_true", help="fail if docs/survey.md is out of date")
    args = ap.parse_args(argv)
    if args.check:
        current = DOC.read_text() if DOC.exists() else ""
        if current != render():
            print(f"{DOC} is out of date: run python -m survey.docs", file=sys.stderr)
            return 1
        print(f"{DOC} is up to date")
        return 0
    DOC.parent.mkdir(parents=True, exist_ok=True)
    DOC.write_text(render(write_figures=True))
    print(f"wrote {DOC} and {FIG_DIR}/*.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
