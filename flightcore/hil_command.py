"""`flightcore hil`: the flight core as the autopilot of a simulator that serves PX4's simulator
API (PX4 SITL's jMAVSim / Gazebo-classic role; `sitl serve --simulator-api` is ours):

    flightcore hil --connect tcp:127.0.0.1:4560 --airframe gazebo-classic-iris
    flightcore hil --connect tcp:127.0.0.1:4560 --trajectory spiral-cylinder --log hil.npz

With the commander (default) it serves the GCS and API links of `sitl run` (UDP 14550 / 14540),
so QGroundControl, MAVSDK and `survey fly` fly missions on it; with --trajectory it flies that
reference from t = 0 (the lockstep studies). docs/hil.md.
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
import threading
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from flightcore.hil import HilAutopilot

from flightcore.api.ready_line import ReadyLine


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "hil",
        help="fly a simulator over the PX4 simulator API (TCP 4560)",
        description=__doc__.split("\n\n")[0],
    )
    p.add_argument(
        "--connect",
        default="tcp:127.0.0.1:4560",
        metavar="tcp:HOST:PORT",
        help="the simulator's TCP address (it is the server)",
    )
    p.add_argument(
        "--airframe",
        default="thesis",
        metavar="FILE|NAME",
        help="airframe TOML, or a shipped one: thesis, gazebo-classic-iris",
    )
    p.add_argument("--controller", default="fuzzy-stsmc", help="fuzzy-stsmc, stsmc, smc, pid")
    p.add_argument(
        "--estimator",
        choices=("ekf", "truth"),
        default="ekf",
        help="fly on the EKF (HIL_SENSOR/HIL_GPS) or on HIL_STATE_QUATERNION (studies)",
    )
    p.add_argument(
        "--trajectory",
        default=None,
        help="fly this reference from t = 0 instead of the commander (no GCS links)",
    )
    p.add_argument(
        "--duration",
        type=float,
        default=math.inf,
        metavar="S",
        help="stop after S seconds of simulator time (with --trajectory: of the "
        "trajectory, after the settle time)",
    )
    p.add_argument(
        "--settle",
        type=float,
        default=5.0,
        metavar="S",
        help="with --trajectory: idle on the ground S seconds (the EKF converges) "
        "before flying it; 0 = fly from t = 0 in the air",
    )
    p.add_argument(
        "--home",
        default=None,
        metavar="LAT,LON,ALT",
        help="EKF origin [the thesis field; must match the simulator's home]",
    )
    p.add_argument("--instance", type=int, default=0, help="GCS/API ports +N, system id N+1")
    p.add_argument("--gcs-port", type=int, default=14550)
    p.add_argument("--api-port", type=int, default=None, help="[14540 + instance]")
    p.add_argument("--gcs-bind-port", type=int, default=None, help="[18570 + instance; 0 = any]")
    p.add_argument("--api-bind-port", type=int, default=None, help="[14580 + instance; 0 = any]")
    p.add_argument(
        "--connect-timeout",
        type=float,
        default=30.0,
        metavar="S",
        help="retry connecting (and reconnecting) for S seconds",
    )
    p.add_argument(
        "--stall",
        type=float,
        default=0.5,
        metavar="S",
        help="re-send the last reply after S wall seconds without a sample",
    )
    p.add_argument("--log", default=None, metavar="FILE.npz")
    p.add_argument("--tlog", default=None, metavar="FILE", help="telemetry log of the GCS/API links")
    p.add_argument("--quiet", action="store_true")


def _home(text: str | None) -> tuple[float, float, float]:
    from flightcore.hil import HilError

    if text is None:
        # the thesis field, as `sitl run` / `sitl serve` default to (sitl.config.Home)
        return (10.0 + 25.0 / 60.0 + 23.7084 / 3600.0, 37.0 + 53.0 / 60.0 + 17.4702 / 3600.0, 2450.0)
    try:
        lat, lon, alt = (float(v) for v in text.split(","))
    except ValueError:
        raise HilError(f"--home expects LAT,LON,ALT, got {text!r}") from None
    return lat, lon, alt


def run(args: argparse.Namespace) -> int:
    """`flightcore hil` (late imports: `flightcore --help` must not load the flight stack)."""
    from flightcore.airframe import AirframeError, load_airframe
    from flightcore.hil import GCS_POLL_S, HilError, build_hil_vehicle, load_link, run_hil
    from flightcore.scenarios import ScenarioError, make_trajectory

    quiet = args.quiet
    server_box: list[Any] = []  # the vehicle server (mavlink_bridge, found by entry point)

    def say(severity: int, text: str) -> None:
        if not quiet:
            print(f"flightcore hil: {text}", file=sys.stderr, flush=True)
        if server_box:
            server_box[0].statustext(text, severity)

    try:
        airframe = load_airframe(args.airframe)
        trajectory = (
            None
            if args.trajectory is None
            else make_trajectory(args.trajectory, None if math.isinf(args.duration) else args.duration)
        )
        vehicle = build_hil_vehicle(
            airframe,
            controller=args.controller,
            estimator=args.estimator,
            home=_home(args.home),
            trajectory=trajectory,
            settle_s=args.settle,
            say=say,
        )
    except (AirframeError, ScenarioError, ValueError) as exc:
        raise HilError(str(exc)) from None
    if airframe.geometry_asymmetry > 0.05 and not quiet:
        print(
            f"flightcore hil: airframe {airframe.name}: rotor arms differ by "
            f"{100 * airframe.geometry_asymmetry:.0f} % between roll and pitch; the symmetric-X "
            f"mixer uses their mean ({airframe.arm_length_m:.4f} m)",
            file=sys.stderr,
        )
    from flightcore.commander.geo import LocalFrame

    frame = LocalFrame(*_home(args.home))
    try:
        port = load_link("simulator-client")(args.connect, frame, connect_timeout_s=args.connect_timeout)
    except ValueError as exc:
        raise HilError(str(exc)) from None
    server = None
    if vehicle.commander is not None:
        api_base = (args.api_port - args.instance) if args.api_port is not None else 14540
        server = load_link("vehicle-server")(
            vehicle.commander,
            instance=args.instance,
            gcs_port=args.gcs_port,
            api_port=api_base,
            gcs_bind_port=args.gcs_bind_port,
            api_bind_port=args.api_bind_port,
            tlog=args.tlog,
        )
        try:
            server.open()
        except OSError as exc:
            raise HilError(
                f"{exc} (is `sitl run` or PX4 SITL already serving these ports? try --instance N)",
                exit_code=1,
            ) from None
        server_box.append(server)
        ready = ReadyLine(
            "flightcore hil",
            args.instance + 1,
            server.link("gcs").local_address,
            ("127.0.0.1", args.gcs_port),
            server.link("api").local_address,
            ("127.0.0.1", api_base + args.instance),
        )
        print(ready.format(), file=sys.stderr, flush=True)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    next_poll = [0.0]
    modes = None if vehicle.commander is None else list(type(vehicle.commander.mode))

    commander = vehicle.commander

    def on_step(ap: HilAutopilot) -> None:
        if server is not None and ap.t_s >= next_poll[0]:
            next_poll[0] = ap.t_s + GCS_POLL_S
            server.poll(ap.t_s)
        if args.log:
            vehicle.log.record(ap, modes.index(commander.mode) if modes and commander is not None else -1)

    if not quiet:
        print(
            f"flightcore hil: connecting to {args.connect} (airframe {airframe.name}, "
            f"{args.controller}, estimator {args.estimator}, hover u = "
            f"{airframe.hover_command:.4f})",
            file=sys.stderr,
            flush=True,
        )
    duration = args.duration + (args.settle if trajectory is not None else 0.0)
    try:
        run_hil(
            port,
            vehicle.autopilot,
            duration_s=duration,
            stall_s=args.stall,
            reconnect_timeout_s=args.connect_timeout,
            on_step=on_step,
            stop=stop.is_set,
        )
    except ConnectionError as exc:
        raise HilError(str(exc), exit_code=1) from None
    finally:
        port.close()
        if server is not None:
            server.close()
        if args.log:
            vehicle.log.save(args.log)
    c = vehicle.autopilot.counters
    if not quiet:
        print(
            f"flightcore hil: stopped at t={vehicle.autopilot.t_s:.3f} s; samples {c.sensors}, "
            f"replies {c.replies}, rejected {sum(c.rejected.values())} {c.rejected or ''}, "
            f"stall re-sends {c.stall_resends}, connections {c.connections}",
            file=sys.stderr,
        )
    return 0
