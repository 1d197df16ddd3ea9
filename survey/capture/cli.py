"""`survey capture --connect URL --camera sim|gopro|mavlink`: the companion capture process.

    survey capture --connect udpin:127.0.0.1:14540 --camera sim --plan OUT/plan/plan.geojson \\
        --service http://127.0.0.1:8000 --out OUT/capture --mission-id M

See `survey.capture.process` for what it does per photo and docs/capture.md for wiring a HERO9.
Exit codes: 0 every capture posted (or no service given), 1 some capture not posted or failed,
2 bad arguments, 3 the camera could not be opened.
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import sys
import time
from collections.abc import Callable, Iterable
from pathlib import Path

from survey.subcommand import add_subcommand, run_standalone


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--connect",
        default="udpin:127.0.0.1:14540",
        metavar="URL",
        help="the autopilot's onboard MAVLink (PX4 SITL / sitl run push their API link to "
        "14540; a serial device on hardware) (default udpin:127.0.0.1:14540)",
    )
    p.add_argument("--gcs", metavar="URL", help="also relay to a ground station here (udpout:HOST:PORT)")
    p.add_argument("--camera", choices=("sim", "gopro", "mavlink"), default="sim")
    p.add_argument("--mission-id", default=None, help="capture list / service mission id (default: UTC time)")
    p.add_argument("--out", default="out/capture", help="photos, geotagged copies, sidecars, captures.json")
    p.add_argument(
        "--queue", default=None, metavar="FILE.sqlite", help="durable queue (default OUT/queue.sqlite)"
    )
    p.add_argument("--service", default=None, metavar="URL", help="post to this `survey serve`")
    p.add_argument("--token", default=None, help="the service's bearer token")
    p.add_argument(
        "--trigger",
        choices=("autopilot", "plan"),
        default="autopilot",
        help="autopilot: CAMERA_TRIGGER / IMAGE_START_CAPTURE (default); plan: hover-and-capture "
        "at the plan's capture points",
    )
    p.add_argument(
        "--plan",
        metavar="PLAN.geojson",
        help="`survey plan`'s plan.geojson: the field (sim) and the capture points (--trigger plan)",
    )
    p.add_argument(
        "--radius", type=float, default=1.0, metavar="M", help="--trigger plan: capture radius (1 m)"
    )
    p.add_argument("--crop-height", type=float, default=1.0, metavar="M", help="crop height (1 m)")
    p.add_argument(
        "--drain-timeout",
        type=float,
        default=600.0,
        metavar="S",
        help="on exit, keep fetching/posting queued captures this long (600 s)",
    )
    s = p.add_argument_group("--camera sim")
    s.add_argument(
        "--sim-density",
        default="demo",
        metavar="demo|N",
        help="head density: demo (the demo's varying field) or N heads/m² everywhere",
    )
    s.add_argument(
        "--sim-frame",
        default=None,
        metavar="WxH",
        help="render a centre crop of W x H px at the same GSD (default: the full 5184 x 3888)",
    )
    s.add_argument("--seed", type=int, default=0)
    g = p.add_argument_group(
        "--camera gopro (HERO9 Black and later, through GoPro's open-gopro SDK: its own venv, make setup-gopro)"
    )
    g.add_argument(
        "--gopro-ble",
        metavar="DIGITS",
        help="the last 4 digits of the camera's serial (the SDK scans for 'GoPro DIGITS'); default: the "
        "first GoPro found",
    )
    g.add_argument(
        "--gopro-http",
        default="http://10.5.5.9:8080",
        metavar="URL",
        help="the camera's Wi-Fi AP HTTP server (default http://10.5.5.9:8080)",
    )
    g.add_argument(
        "--gopro-wifi-interface",
        metavar="IFACE",
        help="the companion's Wi-Fi interface that joins the camera's AP (default: the SDK's first found)",
    )
    g.add_argument("--gopro-lens", choices=("wide", "linear"), default="wide")
    g.add_argument(
        "--open-timeout", type=float, default=30.0, metavar="S", help="give up opening after S (30)"
    )
    g.add_argument(
        "--gopro-no-cohn-workaround",
        action="store_true",
        help="let the SDK query COHN on opening (HERO12+ only: a HERO9 then never opens)",
    )
    m = p.add_argument_group("--camera mavlink (a Camera Protocol v2 camera on the vehicle's link)")
    m.add_argument(
        "--camera-component",
        type=int,
        default=100,
        metavar="ID",
        help="the camera's component id (--camera mavlink) or ours (otherwise; default 100)",
    )
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=_handle)


def load_plan_geojson(path: str | Path):
    """(Field, capture points [(lat, lon)]) from `survey plan`'s plan.geojson."""
    from survey.field import LatLon, field_from_rings

    doc = json.loads(Path(path).read_text())
    field = None
    points: list[tuple[int, float, float]] = []  # (index, lat, lon)
    for f in doc.get("features", []):
        kind = f.get("properties", {}).get("kind")
        if kind == "field" and field is None:
            ring = f["geometry"]["coordinates"][0]
            lon0, lat0 = min(p[0] for p in ring), min(p[1] for p in ring)
            field = field_from_rings(ring, f["geometry"]["coordinates"][1:], origin=LatLon(lat0, lon0))
        elif kind == "capture":
            lon, lat = f["geometry"]["coordinates"][:2]
            points.append((f["properties"].get("index", len(points)), lat, lon))
    if field is None:
        raise ValueError(f"{path}: no field polygon (kind 'field')")
    points.sort()
    return field, [(lat, lon) for _, lat, lon in points]


def build_camera(args, process_ref: list):
    """The backend for --camera; `process_ref[0]` is the process once built (the sim's truth source)."""
    if args.camera == "sim":
        from shapely.geometry import Point

        from survey.capture.sim import SimCamera, SimOptions
        from survey.synthetic.field_scene import FieldScene

        if not args.plan:
            raise ValueError("--camera sim needs --plan PLAN.geojson (the field it photographs)")
        field, _ = load_plan_geojson(args.plan)
        poly = field.polygon_m
        minx, miny, maxx, maxy = poly.bounds
        if args.sim_density == "demo":
            from survey.field_demo import DensityField

            dens: Callable[[float, float], float] = DensityField(maxx - minx, maxy - miny).at
        else:
            value = float(args.sim_density)
            if not math.isfinite(value) or not 0 <= value <= 5000:
                raise ValueError(f"--sim-density must be demo or 0..5000 heads/m², got {args.sim_density!r}")

            def uniform(x: float, y: float) -> float:  # the same density everywhere
                return value

            dens = uniform

        scene = FieldScene(dens, poly.bounds, seed=args.seed, inside=lambda x, y: poly.contains(Point(x, y)))
        frame = None
        if args.sim_frame:
            w, _, h = args.sim_frame.lower().partition("x")
            frame = (int(w), int(h))

        def to_local(lon: float, lat: float):
            (x,), (y,) = field.to_local([lon], [lat])
            return x, y

        def truth():
            return process_ref[0].true_pose_now() if process_ref else None

        def unix_of_boot(boot_s: float) -> float:
            return process_ref[0].clock.unix_of_boot(boot_s, time.time()) if process_ref else time.time()

        return SimCamera(
            scene,
            to_local,
            truth,
            SimOptions(crop_height_m=args.crop_height, frame_px=frame, seed=args.seed),
            unix_of_boot=unix_of_boot,
        )
    if args.camera == "gopro":
        try:
            from survey.capture.gopro.sdk_backend import SdkGoProCamera
        except ImportError as exc:
            raise ValueError(
                f"--camera gopro needs GoPro's SDK (the gopro extra: make setup-gopro, then run "
                f".venv-gopro/bin/survey capture ...): {exc}"
            ) from None
        if args.open_timeout <= 0:
            raise ValueError(f"--open-timeout must be > 0, got {args.open_timeout}")
        return SdkGoProCamera(
            target=args.gopro_ble,
            http_base_url=args.gopro_http,
            lens=args.gopro_lens,
            open_timeout_s=args.open_timeout,
            cohn_workaround=not args.gopro_no_cohn_workaround,
            wifi_interface=args.gopro_wifi_interface,
        )
    from survey.capture.mavlink_camera import MavlinkCamera

    return MavlinkCamera(component_id=args.camera_component)


def _handle(args: argparse.Namespace) -> int:
    from survey.capture.port import CameraError
    from survey.capture.process import CaptureOptions, CaptureProcess

    mission_id = args.mission_id or time.strftime("capture-%Y%m%dT%H%M%SZ", time.gmtime())
    points = []
    try:
        if args.trigger == "plan":
            if not args.plan:
                raise ValueError("--trigger plan needs --plan PLAN.geojson")
            _, points = load_plan_geojson(args.plan)
        ref: list = []
        camera = build_camera(args, ref)
    except (ValueError, OSError, KeyError) as exc:
        print(f"survey capture: error: {exc}", file=sys.stderr)
        return 2
    opts = CaptureOptions(
        connect=args.connect,
        mission_id=mission_id,
        out=Path(args.out),
        queue_path=Path(args.queue) if args.queue else None,
        service_url=args.service,
        token=args.token,
        gcs=args.gcs,
        trigger=args.trigger,
        capture_points=points,
        radius_m=args.radius,
        crop_height_m=args.crop_height,
        component_id=191 if args.camera == "mavlink" else args.camera_component,
        want_truth=args.camera == "sim",
        drain_timeout_s=args.drain_timeout,
        advertise_camera=args.camera != "mavlink",
    )
    proc = CaptureProcess(opts, camera, log=lambda s: print(s, file=sys.stderr, flush=True))
    ref.append(proc)

    def on_signal(signum, frame):
        proc.stop()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)

    def announce_ready() -> None:  # once the camera is open: a flight may start
        if proc.camera_ready.wait(args.open_timeout + 60.0):
            print(
                f"survey capture: ready mission={mission_id} camera={args.camera} connect={args.connect}",
                file=sys.stderr,
                flush=True,
            )

    import threading

    threading.Thread(target=announce_ready, daemon=True).start()
    try:
        summary = proc.run()
    except CameraError as exc:
        print(f"survey capture: error: camera: {exc}", file=sys.stderr)
        return 3
    st = summary["states"]
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(
            f"survey capture: {summary['triggers']} triggers; "
            + ", ".join(f"{k} {v}" for k, v in st.items())
            + f"; manifest {Path(args.out) / 'captures.json'}"
        )
    pending = sum(st[k] for k in ("triggered", "taken", "fetched", "tagged")) if args.service else 0
    return 1 if (pending or st["failed"]) else 0


def register(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    return add_subcommand(
        subparsers,
        "capture",
        "the companion capture process (camera, geotags, queue, upload)",
        __doc__,
        add_arguments,
    )


def main(argv: Iterable[str] | None = None) -> int:
    return run_standalone("survey capture", add_arguments, argv, description=__doc__.split("\n\n")[0])


if __name__ == "__main__":
    raise SystemExit(main())
