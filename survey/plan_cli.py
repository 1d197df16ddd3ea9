"""`survey plan` (field -> photo survey, summary, mission files) and `survey show` (read back and validate).

Exit status: 0 on success; 2 when the field, camera or options are unusable (the message names the
problem); `survey show` gives 1 when a file is read but fails validation, 2 when it cannot be read.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from survey.camera import PRESETS, CameraError, camera_by_name, custom_camera
from survey.field import FieldError, parse_field, parse_lat_lon
from survey.mission import ENDS, TRIGGERS, MissionError
from survey.pattern import MODES

PLAN_DEFAULTS: dict[str, Any] = {
    "field": "1ha",
    "camera": "gopro-hero9-wide",
    "mode": "sample",
    "altitude_above_canopy": 4.0,
    "crop_height": 1.0,
    "speed": 0.5,
    "trigger": "distance",
    "end": "land",
    "hold": 2.0,
}


def add_plan_arguments(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("field")
    g.add_argument(
        "--field",
        metavar="SPEC|FILE",
        help="1ha, 2.5ha, 5000m2, 100x100m (a rectangle, SW corner at --origin), or a GeoJSON/KML "
        "polygon file (default 1ha)",
    )
    g.add_argument(
        "--origin",
        metavar="LAT,LON",
        help="SW corner of a sized field and the local frame origin (default: the thesis field, "
        "10°25'23.7084\" N 37°53'17.4702\" E); for a file: frame origin (default: first vertex)",
    )
    g.add_argument("--home", metavar="LAT,LON", help="take-off point (default: the frame origin)")
    p.add_argument(
        "--preset",
        choices=("thesis",),
        help="thesis: Section 5.2 / Table 6.1 (36 m grid, lanes along x, 5 m, 2 m/s, thesis camera)",
    )
    c = p.add_argument_group("camera")
    c.add_argument(
        "--camera", metavar="NAME", help=f"{', '.join(PRESETS)} or custom (default gopro-hero9-wide)"
    )
    c.add_argument("--sensor-width-mm", type=float)
    c.add_argument("--sensor-height-mm", type=float)
    c.add_argument("--focal-length-mm", type=float)
    c.add_argument("--image-width-px", type=int)
    c.add_argument("--image-height-px", type=int)
    q = p.add_argument_group("pattern")
    q.add_argument(
        "--mode",
        choices=MODES,
        help="sample: the thesis's systematic grid (default); cover: footprints cover the whole field",
    )
    q.add_argument(
        "--spacing",
        type=float,
        metavar="M",
        help="lane spacing (and photo pitch), default 36 m in sample mode, from overlaps in cover mode",
    )
    q.add_argument("--photo-spacing", type=float, metavar="M", help="distance between photos along a lane")
    q.add_argument("--side-overlap", type=float, metavar="PCT", help="lane spacing from the footprint width")
    q.add_argument("--front-overlap", type=float, metavar="PCT", help="photo pitch from the footprint length")
    q.add_argument(
        "--heading",
        type=float,
        metavar="DEG",
        help="lane bearing, degrees clockwise from North (default: fewest turns)",
    )
    q.add_argument("--altitude-above-canopy", type=float, metavar="M", help="camera height over the crop (4)")
    q.add_argument("--crop-height", type=float, metavar="M", help="crop height (1): altitude = sum (5 m)")
    q.add_argument("--speed", type=float, metavar="M/S", help="mean ground speed (0.5; thesis preset 2)")
    q.add_argument(
        "--trigger",
        choices=TRIGGERS,
        help="distance (DO_SET_CAM_TRIGG_DIST), time "
        "(IMAGE_START_CAPTURE interval = pitch / speed) or "
        "waypoint (hover and capture)",
    )
    q.add_argument(
        "--hold", type=float, metavar="S", help="hover time at each photo with --trigger waypoint (2)"
    )
    q.add_argument("--end", choices=ENDS, help="land at the last lane end (default, as Table 6.1) or RTL")
    e = p.add_argument_group("energy")
    e.add_argument("--vehicle", metavar="FILE.toml", help="vehicle parameters (default: Table 3.1)")
    e.add_argument("--battery-wh", type=float, help="battery capacity (default 24.4 Wh, a 3S 2200 mAh pack)")
    e.add_argument("--battery-reserve", type=float, metavar="PCT", default=20.0, help="kept in reserve (20)")
    e.add_argument("--drive-efficiency", type=float, default=0.7, help="motor+ESC+propeller efficiency (0.7)")
    e.add_argument(
        "--rotor-radius-m",
        type=float,
        help="use momentum theory with this rotor radius instead of P = 4 k_D w^3",
    )
    o = p.add_argument_group("output")
    o.add_argument(
        "--out",
        metavar="DIR",
        help="write mission.plan, mission.waypoints, plan.geojson, trajectory.csv/.json and map.png here",
    )
    o.add_argument(
        "-o",
        dest="outputs",
        action="append",
        metavar="FILE",
        default=[],
        help="write one file, type by extension: .plan .waypoints/.txt .geojson .csv .json .png (repeatable)",
    )
    o.add_argument("--json", action="store_true", help="print the summary as JSON")


def _value(args: argparse.Namespace, name: str, preset: dict[str, Any]) -> Any:
    v = getattr(args, name)
    if v is not None:
        return v
    if name in preset:
        return preset[name]
    return PLAN_DEFAULTS.get(name)


def build_plan(args: argparse.Namespace):  # -> SurveyPlan
    from flightcore.params import VehicleParams
    from survey.plan import DEFAULT_BATTERY_WH, THESIS_GRID_M, THESIS_TABLE_SPEED_M_S, PlanOptions, make_plan

    preset: dict[str, Any] = {}
    if args.preset == "thesis":
        preset = {
            "field": "1ha",
            "camera": "gopro-hero9-thesis",
            "mode": "sample",
            "spacing": THESIS_GRID_M,
            "photo_spacing": THESIS_GRID_M,
            "heading": 90.0,
            "altitude_above_canopy": 4.0,
            "crop_height": 1.0,
            "speed": THESIS_TABLE_SPEED_M_S,
            "trigger": "distance",
            "end": "land",
        }
    origin = parse_lat_lon(args.origin) if args.origin else None
    home = parse_lat_lon(args.home) if args.home else None
    fld = parse_field(_value(args, "field", preset), origin)
    cam_name = _value(args, "camera", preset)
    if cam_name == "custom":
        cam = custom_camera(
            args.sensor_width_mm,
            args.sensor_height_mm,
            args.focal_length_mm,
            args.image_width_px,
            args.image_height_px,
        )
    else:
        cam = camera_by_name(cam_name)
    vehicle = VehicleParams.from_toml(args.vehicle) if args.vehicle else VehicleParams()
    opts = PlanOptions(
        mode=_value(args, "mode", preset),
        camera=cam,
        spacing_m=_value(args, "spacing", preset),
        photo_spacing_m=_value(args, "photo_spacing", preset),
        side_overlap_pct=args.side_overlap,
        front_overlap_pct=args.front_overlap,
        heading_deg=_value(args, "heading", preset),
        altitude_above_canopy_m=_value(args, "altitude_above_canopy", preset),
        crop_height_m=_value(args, "crop_height", preset),
        speed_m_s=_value(args, "speed", preset),
        trigger=_value(args, "trigger", preset),
        hold_s=_value(args, "hold", preset),
        end=_value(args, "end", preset),
        home=home,
        vehicle=vehicle,
        battery_wh=args.battery_wh if args.battery_wh is not None else DEFAULT_BATTERY_WH,
        battery_reserve=args.battery_reserve / 100.0,
        drive_efficiency=args.drive_efficiency,
        rotor_radius_m=args.rotor_radius_m,
        preset=args.preset,
    )
    return make_plan(fld, opts)


def summary_rows(s: dict[str, Any]) -> list[tuple[str, str]]:
    fp, ov = s["footprint_m"], s["overlap_m"]
    return [
        ("area", f"{s['area_m2']:.1f} m² ({s['area_m2'] / 1e4:.3f} ha)"),
        ("lanes", f"{s['lanes']}"),
        ("capture points", f"{s['captures']}"),
        ("path length", f"{s['path_length_m']:.1f} m"),
        ("flight time", f"{s['flight_time_s']:.1f} s ({s['flight_time_s'] / 60:.1f} min)"),
        ("trigger interval", f"{s['trigger_interval_s']:.2f} s"),
        ("trigger distance", f"{s['trigger_distance_m']:.2f} m"),
        ("altitude", f"{s['altitude_m']:.2f} m above take-off"),
        ("footprint", f"{fp['width']:.2f} m across x {fp['height']:.2f} m along track"),
        ("GSD at nadir", f"{s['gsd_mm_px']:.3f} mm/px"),
        ("wheat-head width", f"{s['head_width_px']:.1f} px"),
        ("field imaged", f"{s['imaged_fraction'] * 100:.1f} %"),
        ("overlap (-: gap)", f"{ov['along_track']:.2f} m along, {ov['cross_track']:.2f} m across"),
        ("energy", f"{s['energy_wh']:.2f} Wh (hover power)"),
    ]


def _handle_plan(args: argparse.Namespace) -> int:
    from tabulate import tabulate

    from flightcore.params import ParameterError
    from survey.export import ExportError, write_bundle, write_file
    from survey.plan import PlanError, thesis_comparison

    try:
        plan = build_plan(args)
        written = []
        if args.out:
            written.extend(write_bundle(plan, args.out))
        for path in args.outputs:
            written.append(write_file(plan, path))
    except (FieldError, CameraError, PlanError, ExportError, ParameterError) as exc:
        print(f"survey plan: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"survey plan: error: cannot write output: {exc}", file=sys.stderr)
        return 2
    s = plan.summary()
    if args.json:
        print(json.dumps(s, indent=2))
        return 0
    print(tabulate(summary_rows(s), headers=("survey plan", "value"), tablefmt="simple"))
    if plan.options.preset == "thesis":
        rows = [(r["quantity"], r["thesis"], r["geometry"]) for r in thesis_comparison(plan)]
        print()
        print(
            tabulate(
                rows,
                headers=("thesis vs geometry", "thesis says", "geometry gives"),
                tablefmt="simple",
                maxcolwidths=[24, 22, 70],
            )
        )
    warnings = [w for w in s["warnings"] if not w.startswith("thesis vs geometry")]
    if warnings:
        print("\nwarnings:")
        for w in warnings:
            print(f"  - {w}")
    if written:
        print("\nwrote: " + ", ".join(str(p) for p in written))
    return 0


def load_mission_file(path: str | Path):
    """(LoadedMission | None, problems) from a `.plan` or `QGC WPL` file (format from the content)."""
    from survey.export import qgc_plan, wpl

    path = Path(path)
    try:
        head = path.read_text(encoding="utf-8", errors="replace")[:64]
    except OSError as exc:
        raise MissionError(f"{path}: cannot read: {exc}") from None
    if head.lstrip().startswith("QGC WPL"):
        return wpl.read_wpl(path)
    return qgc_plan.read_plan(path)


def _handle_show(args: argparse.Namespace) -> int:
    from tabulate import tabulate

    try:
        loaded, problems = load_mission_file(args.plan)
    except MissionError as exc:
        print(f"survey show: error: {exc}", file=sys.stderr)
        return 2
    if loaded is None:
        if args.json:
            print(json.dumps({"valid": False, "problems": problems, "summary": None}, indent=2))
        else:
            print(f"survey show: {args.plan}: not a usable mission:", file=sys.stderr)
            for p in problems:
                print(f"  - {p}", file=sys.stderr)
        return 2
    d = loaded.describe()
    if args.json:
        print(json.dumps({"valid": not problems, "problems": problems, "summary": d}, indent=2))
    else:

        def f(v: Any, fmt: str, unit: str = "") -> str:
            return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:{fmt}}{unit}"

        rows = [
            ("format", d["format"]),
            ("mission items", d["items"]),
            ("waypoints", d["waypoints"]),
            ("camera commands", d["camera_commands"]),
            ("expected photos", d["expected_photos"]),
            ("path length", f(d["path_length_m"], ".1f", " m")),
            ("speed", f(d["speed_m_s"], ".2f", " m/s")),
            ("flight time", f(d["flight_time_s"], ".1f", " s")),
            ("altitude", f(d["altitude_m"], ".2f", " m")),
            ("trigger distance", f(d["trigger_distance_m"], ".2f", " m")),
            ("survey polygon area", f(d["survey_area_m2"], ".1f", " m²")),
            ("home", f"{d['home'][0]:.7f}, {d['home'][1]:.7f} (lat, lon)"),
            ("ends with", d["ends_with"]),
        ]
        print(tabulate(rows, headers=(str(args.plan), ""), tablefmt="simple"))
        if problems:
            print("\nINVALID:")
            for p in problems:
                print(f"  - {p}")
        else:
            print("\nvalid: structure and coordinates check out")
    return 1 if problems else 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add `survey plan` and `survey show`."""
    p = subparsers.add_parser(
        "plan",
        help="plan a photo survey of a field",
        description="Turn a field into a photo survey: lanes, capture points, "
        "mission files, trajectory, and what the photos will show.",
    )
    add_plan_arguments(p)
    p.set_defaults(func=_handle_plan)
    s = subparsers.add_parser("show", help="summarise and validate a .plan or QGC WPL file")
    s.add_argument("plan", metavar="PLAN", help="a QGroundControl .plan or QGC WPL 110 file")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=_handle_show)
