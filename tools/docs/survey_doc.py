"""Write docs/survey.md (and its figures under docs/survey/) from the planner itself.

    python -m tools.docs.survey_doc            # regenerate docs/survey.md and docs/survey/*.png
    python -m tools.docs.survey_doc --check    # exit 1 if docs/survey.md differs from what the code gives

Every number in docs/survey.md comes from here and its prose from docs/templates/survey.md; edit
those, never the generated file.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from tabulate import tabulate

from survey.camera import (
    GWHD_GSD_RANGE_MM_PX,
    HEAD_WIDTH_M,
    HERO9_IMAGE_PX,
    LINEAR_CALIBRATION,
    MIN_HEAD_WIDTH_PX,
    PRESETS,
    WIDE_CALIBRATION,
)
from survey.field import (
    MAX_FIELD_AREA_M2,
    MAX_ORIGIN_DISTANCE_M,
    MIN_FIELD_AREA_M2,
    THESIS_ORIGIN,
    parse_field,
)
from survey.mission import MAX_DISTANCE_FROM_HOME_M
from survey.plan import (
    COVER_OVERLAP_PCT,
    DEFAULT_BATTERY_WH,
    SUMMARY_KEYS,
    PlanOptions,
    make_plan,
    thesis_comparison,
    thesis_preset_options,
)
from survey.plan_cli import summary_rows
from tools.templates import render as render_template

ROOT = Path(__file__).resolve().parents[2]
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
        rows.append(
            (
                f"`{cam.name}`",
                cam.projection,
                f"{cam.hfov_deg:.1f} x {cam.vfov_deg:.1f}",
                f"{cam.focal_length_px:.1f}",
                f"{w:.2f} x {h:.2f}",
                _f(cam.gsd_mm_px(height_m), 3),
                _f(cam.head_width_px(height_m), 1),
                _f(hi * cam.focal_length_px / 1000.0, 2),
            )
        )
    return tabulate(
        rows,
        headers=(
            "camera",
            "model",
            "FOV (deg, H x V)",
            "f (px)",
            f"footprint at {height_m:g} m (m)",
            "GSD (mm/px)",
            "head (px)",
            f"height for {hi} mm/px (m)",
        ),
        tablefmt="github",
    )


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

    traj_rows = [
        (_f(w.t_s, 1), _f(w.x_m, 1), _f(w.y_m, 1), _f(w.z_m, 1)) for w in thesis.trajectory.waypoints
    ]
    seg_rows = []
    for s in thesis.trajectory.segments:
        moving = max(("x", "y", "z"), key=lambda a: abs(getattr(s, a)[3]))
        c = getattr(s, moving)
        seg_rows.append(
            (f"{s.t0_s:g}-{s.tf_s:g}", moving, *(f"{0.0 if abs(v) < 1e-9 else v:.12g}" for v in c))
        )
    comp = [(r["quantity"], r["thesis"], r["geometry"]) for r in thesis_comparison(thesis)]
    compare = [
        ("thesis preset", ts),
        ("default (sample, HERO9 Wide, 0.5 m/s)", ds),
        (f"cover (HERO9 Wide, {COVER_OVERLAP_PCT:g} % overlaps)", cs),
    ]
    crow = []
    for name, summary in compare:
        crow.append(
            (
                name,
                summary["lanes"],
                summary["captures"],
                _f(summary["path_length_m"], 0),
                _f(summary["flight_time_s"] / 60, 1),
                _f(summary["trigger_interval_s"], 1),
                f"{summary['footprint_m']['width']:.1f} x {summary['footprint_m']['height']:.1f}",
                _f(summary["imaged_fraction"] * 100, 1),
                _f(summary["energy_wh"], 1),
            )
        )
    v = thesis.options.vehicle
    p_kd = thesis.hover_power_w()
    omega = v.hover_omega_rad_s
    momentum = make_plan(parse_field("1ha"), thesis_preset_options(rotor_radius_m=0.0635)).hover_power_w()
    usable = DEFAULT_BATTERY_WH * 0.8
    from pyproj import Proj

    k_thesis = (
        Proj(f"EPSG:{thesis.field.crs_epsg}")
        .get_factors(THESIS_ORIGIN.lon_deg, THESIS_ORIGIN.lat_deg)
        .meridional_scale
    )
    k_edge = Proj("EPSG:32637").get_factors(36.0, 0.0).meridional_scale  # zone 37's west edge, equator
    k_cm = Proj("EPSG:32637").get_factors(39.0, 0.0).meridional_scale
    cover_packs = math.ceil(cs["energy_wh"] / usable)

    return render_template(
        "survey.md",
        thesis_origin_lat_deg=THESIS_ORIGIN.lat_deg,
        thesis_origin_lon_deg=THESIS_ORIGIN.lon_deg,
        max_origin_distance_km=MAX_ORIGIN_DISTANCE_M / 1000,
        min_field_area_m2=MIN_FIELD_AREA_M2,
        max_field_area_ha=MAX_FIELD_AREA_M2 / 1e4,
        k_cm=k_cm,
        k_edge=k_edge,
        k_thesis=k_thesis,
        cover_overlap_pct=COVER_OVERLAP_PCT,
        summary_key_table=tabulate(
            [(f"`{k}`", KEY_MEANING[k]) for k in SUMMARY_KEYS], headers=("key", "meaning"), tablefmt="github"
        ),
        thesis_summary_table=tabulate(summary_rows(ts), headers=("survey plan", "value"), tablefmt="simple"),
        camera_plan_table=tabulate(
            crow,
            headers=(
                "plan",
                "lanes",
                "photos",
                "path (m)",
                "time (min)",
                "interval (s)",
                "footprint (m)",
                "imaged (%)",
                "energy (Wh)",
            ),
            tablefmt="github",
        ),
        wide_calibration_1=WIDE_CALIBRATION[1],
        wide_calibration_0=WIDE_CALIBRATION[0],
        linear_calibration_1=LINEAR_CALIBRATION[1],
        linear_calibration_0=LINEAR_CALIBRATION[0],
        hero9_image_px_0=HERO9_IMAGE_PX[0],
        hero9_image_px_1=HERO9_IMAGE_PX[1],
        camera_table=camera_table(),
        gwhd_gsd_range_mm_px_0=GWHD_GSD_RANGE_MM_PX[0],
        gwhd_gsd_range_mm_px_1=GWHD_GSD_RANGE_MM_PX[1],
        head_width_cm=HEAD_WIDTH_M * 100,
        min_head_width_px=MIN_HEAD_WIDTH_PX,
        ts_gsd_mm_px=ts["gsd_mm_px"],
        gsd_over_gwhd_max=ts["gsd_mm_px"] / GWHD_GSD_RANGE_MM_PX[1],
        ts_head_width_px=ts["head_width_px"],
        thesis_vs_geometry_table=tabulate(
            comp, headers=("quantity", "thesis says", "geometry gives"), tablefmt="github"
        ),
        interval_s_at_0_5_m_s=36.0 / 0.5,
        four_times_flight_time_s=4 * ts["flight_time_s"],
        trajectory_table=tabulate(traj_rows, headers=("t (s)", "x (m)", "y (m)", "z (m)"), tablefmt="github"),
        segment_table=tabulate(
            seg_rows,
            headers=("segment (s)", "axis", "a0", "a1", "a2", "a3"),
            tablefmt="github",
            disable_numparse=True,
        ),
        imaged_pct=ds["imaged_fraction"] * 100,
        cs_lanes=cs["lanes"],
        cs_captures=cs["captures"],
        omega=omega,
        p_kd_70pct=p_kd * 0.7,
        p_kd=p_kd,
        momentum=momentum,
        default_battery_wh=DEFAULT_BATTERY_WH,
        cs_energy_wh=cs["energy_wh"],
        cover_packs=cover_packs,
        usable=usable,
        max_distance_from_home_km=MAX_DISTANCE_FROM_HOME_M / 1000,
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tools.docs.survey_doc", description=__doc__.split("\n\n")[0])
    ap.add_argument("--check", action="store_true", help="fail if docs/survey.md is out of date")
    args = ap.parse_args(argv)
    if args.check:
        current = DOC.read_text() if DOC.exists() else ""
        if current != render():
            print(f"{DOC} is out of date: run python -m tools.docs.survey_doc", file=sys.stderr)
            return 1
        print(f"{DOC} is up to date")
        return 0
    DOC.parent.mkdir(parents=True, exist_ok=True)
    DOC.write_text(render(write_figures=True))
    print(f"wrote {DOC} and {FIG_DIR}/*.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
