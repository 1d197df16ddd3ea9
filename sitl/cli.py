"""`sitl run`: start a simulated quadcopter that ground stations and SDKs fly like PX4 SITL.

    sitl run                                  # PX4 SITL ports, thesis field, real time
    sitl run --speed 10 --tlog flight.tlog    # ten times faster than real time
    sitl run --instance 1                     # second vehicle: sysid 2, ports +1
    sitl serve --simulator-api                # PX4 simulator API on tcp 127.0.0.1:4560 (HIL)
    sitl serve --ardupilot-json               # ArduPilot's JSON SITL interface on udp 127.0.0.1:9002

Bad arguments give a one-line error naming the option and exit with status 2.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence

from mavlink_bridge.signing import SigningKeyError, parse_key
from sitl.config import (
    CONTROLLERS,
    DEFAULT_CONTROLLER,
    ESTIMATORS,
    PLANTS,
    SENSOR_NOISE,
    UNSIGNED_POLICIES,
    AppConfig,
    ConfigError,
    Home,
    WindConfig,
)


def _port(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a port number: {text!r}") from None
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"port must be in [0, 65535], got {value}")
    return value


def _home(text: str) -> Home:
    try:
        return Home.parse(text)
    except ConfigError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _wind(text: str) -> WindConfig:
    try:
        return WindConfig.parse(text)
    except ConfigError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _speed(text: str) -> float:
    if text.strip().lower() in ("max", "inf", "fast"):
        return 0.0
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"speed must be a number or 'max', got {text!r}") from None
    if not math.isfinite(value) or value < 0.0:
        raise argparse.ArgumentTypeError(
            f"speed must be >= 0 (0 or 'max' = as fast as possible), got {text!r}"
        )
    return value


def _key(text: str) -> bytes:
    try:
        return parse_key(text)
    except SigningKeyError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not value > 0.0:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}")
    return value


def _non_negative_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text!r}")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="sitl", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    run = sub.add_parser(
        "run",
        help="start a simulated vehicle on UDP MAVLink (PX4 SITL port layout)",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    net = run.add_argument_group("links (PX4 SITL layout; instance N adds N)")
    net.add_argument(
        "--gcs-port",
        type=_port,
        default=None,
        help="GCS port the vehicle sends to (QGroundControl listens here) [14550]",
    )
    net.add_argument(
        "--api-port",
        type=_port,
        default=None,
        help="API/offboard port the vehicle sends to (MAVSDK udpin://:PORT) [14540+N]",
    )
    net.add_argument(
        "--gcs-bind-port",
        type=_port,
        default=None,
        help="local port of the GCS link (0 = any free port) [18570+N]",
    )
    net.add_argument(
        "--api-bind-port",
        type=_port,
        default=None,
        help="local port of the API link (0 = any free port) [14580+N]",
    )
    net.add_argument(
        "--bind-address",
        default="127.0.0.1",
        help="address the links bind (0.0.0.0 to accept other machines)",
    )
    net.add_argument(
        "--remote-address",
        default="127.0.0.1",
        help="address the vehicle first sends to (it then replies to whoever spoke)",
    )
    net.add_argument("--instance", type=int, default=0, help="vehicle instance N: system id N+1, ports +N")
    net.add_argument(
        "--signing-key",
        type=_key,
        default=None,
        metavar="HEX",
        help="MAVLink 2 signing key (64 hex digits); outgoing frames are signed",
    )
    net.add_argument(
        "--allow-unsigned",
        choices=UNSIGNED_POLICIES,
        default="api",
        help="with a key: links that still accept unsigned frames (MAVSDK cannot sign)",
    )
    sim = run.add_argument_group("simulation")
    sim.add_argument(
        "--home",
        type=_home,
        default=Home(),
        metavar="LAT,LON,ALT",
        help="home position, degrees and metres AMSL [thesis field, Yebokla]",
    )
    sim.add_argument(
        "--speed",
        type=_speed,
        default=1.0,
        help="simulated seconds per wall second (0 or 'max' = as fast as possible)",
    )
    sim.add_argument("--plant", choices=PLANTS, default="full")
    sim.add_argument(
        "--controller",
        choices=CONTROLLERS,
        default=DEFAULT_CONTROLLER,
        help="flight controller (flightcore.control.registry)",
    )
    sim.add_argument(
        "--wind",
        type=_wind,
        default=WindConfig(),
        metavar="SPEED[,FROM_DEG[,GUST]]",
        help="mean wind in m/s from a compass direction, with gusts (m/s rms)",
    )
    sim.add_argument("--sensor-noise", choices=SENSOR_NOISE, default="px4-sitl")
    sim.add_argument(
        "--estimator",
        choices=ESTIMATORS,
        default="ekf",
        help="fly on the EKF estimate, or on the true state (studies)",
    )
    sim.add_argument(
        "--params",
        default=None,
        metavar="FILE",
        help="TOML: [vehicle] physical parameters and [parameters] MAVLink parameters",
    )
    sim.add_argument("--seed", type=_non_negative_int, default=0, help="random seed (same seed, same log)")
    sim.add_argument(
        "--duration",
        type=_positive_float,
        default=math.inf,
        metavar="S",
        help="stop after S simulated seconds (default: run until SIGINT/SIGTERM)",
    )
    sim.add_argument(
        "--camera",
        choices=("hero9", "none"),
        default="hero9",
        help="built-in MAVLink camera (component 100, a GoPro HERO9 Black): hero9, or none when "
        "a companion (`survey capture`) is the camera",
    )
    logs = run.add_argument_group("logs")
    logs.add_argument("--tlog", default=None, metavar="FILE", help="telemetry log of every link (.tlog)")
    logs.add_argument(
        "--log",
        default=None,
        metavar="FILE",
        help="flight-core log: states, references, U1-U4, gains (.npz or .csv)",
    )
    logs.add_argument(
        "--log-rate",
        type=_positive_float,
        default=100.0,
        metavar="HZ",
        help="flight-core log rate (divides 1000 Hz)",
    )
    logs.add_argument("--quiet", action="store_true", help="no status line on stderr")
    _add_serve_parser(sub)
    plot = sub.add_parser("plot", help="plot a flight log (.npz from `sitl run --log`) to PNG files")
    plot.add_argument("log", metavar="LOG.npz")
    plot.add_argument("--out", default="out/sitl-plots", help="directory for the PNG files")
    plot.add_argument("--json", action="store_true", help="print the mission tracking error as JSON")
    return parser


def _step_timeout(text: str) -> float | None:
    if text.strip().lower() in ("none", "forever", "inf"):
        return None
    return _positive_float(text)


def _add_serve_parser(sub) -> None:
    serve = sub.add_parser(
        "serve",
        help="serve the built-in plant and sensors on the PX4 simulator API (TCP 4560)",
        description="The simulator's side of PX4's simulator MAVLink API (HIL): PX4 SITL "
        "(simulator_mavlink start -c 4560) or `flightcore hil` connects and flies "
        "the plant in lockstep. docs/hil.md.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    proto = serve.add_mutually_exclusive_group(required=True)
    proto.add_argument(
        "--simulator-api",
        action="store_true",
        help="serve PX4's simulator MAVLink API (HIL_SENSOR/HIL_GPS, TCP)",
    )
    proto.add_argument(
        "--ardupilot-json",
        action="store_true",
        help="serve ArduPilot's JSON SITL interface (servo packets in, JSON state "
        "out, UDP; ArduPilot SITL --model JSON:127.0.0.1); the sensor, rate "
        "and lockstep options below are the simulator API's (ArduPilot models "
        "its own sensors and sets the step)",
    )
    serve.add_argument(
        "--port",
        type=_port,
        default=None,
        help="TCP port [4560 + instance]; UDP [9002 + instance] with --ardupilot-json",
    )
    serve.add_argument("--instance", type=_non_negative_int, default=0)
    serve.add_argument(
        "--airframe",
        default="thesis",
        metavar="FILE|NAME",
        help="airframe TOML (or thesis, gazebo-classic-iris): the simulated vehicle "
        "and its motor command -> thrust curve",
    )
    serve.add_argument("--plant", choices=PLANTS, default="full")
    serve.add_argument("--sensor-noise", choices=SENSOR_NOISE, default="px4-sitl")
    serve.add_argument("--seed", type=_non_negative_int, default=0)
    serve.add_argument("--home", type=_home, default=Home(), metavar="LAT,LON,ALT")
    serve.add_argument(
        "--rate",
        type=_positive_float,
        default=250.0,
        metavar="HZ",
        help="physics/HIL_SENSOR rate (PX4: 250 Hz)",
    )
    serve.add_argument(
        "--step-timeout",
        type=_step_timeout,
        default=None,
        metavar="S|none",
        help="lockstep: after S wall seconds without HIL_ACTUATOR_CONTROLS step anyway "
        "(Gazebo-classic: 1); none = wait forever (jMAVSim)",
    )
    serve.add_argument(
        "--no-free-run",
        action="store_true",
        help="lockstep from the first sample (it waits for its reply) instead of "
        "free-running until the first actuator message; repeatable runs",
    )
    serve.add_argument(
        "--speed",
        type=_speed,
        default=1.0,
        help="simulated seconds per wall second (PX4_SIM_SPEED_FACTOR); lockstep is "
        "paced to it too; 0 or 'max' = lockstep as fast as the autopilot answers "
        "(free-run then at 1x)",
    )
    serve.add_argument(
        "--duration",
        type=_positive_float,
        default=math.inf,
        metavar="S",
        help="stop after S simulated seconds",
    )
    serve.add_argument(
        "--start-trajectory",
        default=None,
        metavar="NAME",
        help="start at rest on this trajectory's first point and heading, rotors at "
        "hover speed (the lockstep studies' start); default: home, facing north, "
        "rotors stopped",
    )
    serve.add_argument("--log", default=None, metavar="FILE.npz", help="true state at every step")
    serve.add_argument("--once", action="store_true", help="stop when the (first) autopilot disconnects")
    serve.add_argument("--quiet", action="store_true")


def serve_main(args: argparse.Namespace) -> int:
    """`sitl serve --simulator-api`: build the simulated vehicle and serve it until done/SIGINT."""
    import signal

    if args.ardupilot_json:
        return _serve_ardupilot_json(args)

    from flightcore.airframe import AirframeError, load_airframe
    from flightcore.commander.geo import LocalFrame
    from mavlink_bridge.simulator_api import SimulatorLinkError
    from sitl.simulator_server import SimulatedVehicle, SimulatorApiServer, start_state, write_truth_log

    try:
        airframe = load_airframe(args.airframe)
        initial = start_state(airframe, args.start_trajectory)
        frame = LocalFrame(args.home.lat_deg, args.home.lon_deg, args.home.alt_amsl_m)
        vehicle = SimulatedVehicle(
            airframe,
            plant=args.plant,
            sensor_noise=args.sensor_noise,
            seed=args.seed,
            frame=frame,
            rate_hz=args.rate,
            initial_state=initial,
            record=args.log is not None,
        )
    except (AirframeError, ValueError) as exc:
        print(f"sitl serve: error: {exc}", file=sys.stderr)
        return 2
    port = args.port if args.port is not None else 4560 + args.instance
    try:
        server = SimulatorApiServer(
            vehicle,
            port=port,
            step_timeout_s=args.step_timeout,
            free_run=not args.no_free_run,
            speed=args.speed or None,
            status=None if args.quiet else sys.stderr,
        )
    except (SimulatorLinkError, ValueError) as exc:
        print(f"sitl serve: error: {exc}", file=sys.stderr)
        return 1
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: server.stop())
    host, bound = server.address
    print(
        f"sitl serve: simulator API on tcp:{host}:{bound} airframe={airframe.name} plant={args.plant} "
        f"seed={args.seed}",
        file=sys.stderr,
        flush=True,
    )
    if args.once:
        server.stop_on_disconnect = True
    try:
        server.serve(args.duration)
    finally:
        server.close()
        if args.log is not None:
            write_truth_log(vehicle, args.log)
    c = server.counters
    print(
        f"sitl serve: stopped at t={server.time_us * 1e-6:.3f} s simulated; lockstep steps "
        f"{c.lockstep_steps}, free-run {c.free_run_steps}, timeouts {c.timeout_steps}, "
        f"bad frames {c.bad_frames}",
        file=sys.stderr,
        flush=True,
    )
    return 0


def config_from_args(args: argparse.Namespace) -> AppConfig:
    return AppConfig(
        instance=args.instance,
        gcs_port=args.gcs_port,
        api_port=args.api_port,
        gcs_bind_port=args.gcs_bind_port,
        api_bind_port=args.api_bind_port,
        bind_address=args.bind_address,
        remote_address=args.remote_address,
        home=args.home,
        speed=args.speed,
        plant=args.plant,
        controller=args.controller,
        wind=args.wind,
        sensor_noise=args.sensor_noise,
        estimator=args.estimator,
        tlog_path=args.tlog,
        log_path=args.log,
        log_rate_hz=args.log_rate,
        signing_key=args.signing_key,
        allow_unsigned=args.allow_unsigned,
        params_path=args.params,
        seed=args.seed,
        duration_s=args.duration,
        status_interval_s=0.0 if args.quiet else 1.0,
        camera=args.camera,
    )


def parse_config(argv: Sequence[str] | None = None) -> AppConfig:
    """Parse `sitl run ...` into a validated config; bad arguments exit 2 with a message."""
    parser = build_parser()
    args = parser.parse_args(argv)
    return _config_or_exit(parser, args)


def _config_or_exit(parser: argparse.ArgumentParser, args: argparse.Namespace) -> AppConfig:
    try:
        return config_from_args(args)
    except ConfigError as exc:
        parser.error(str(exc))  # prints "sitl: error: ..." and exits 2
        raise  # unreachable: parser.error exits


def plot_main(args: argparse.Namespace) -> int:
    """`sitl plot LOG.npz`: flightcore's flight figures, and the tracking error per flight mode."""
    import json
    from pathlib import Path

    import matplotlib

    matplotlib.use("Agg")
    from tabulate import tabulate

    from flightcore.api.vehicle import FlightMode
    from flightcore.plots import plot_flight
    from sitl.flight_log import load_flight_log, read_simlog, tracking_error

    try:
        log = read_simlog(args.log)
        data = load_flight_log(args.log)
    except (OSError, KeyError, ValueError) as exc:
        print(f"sitl plot: error: {args.log}: not a readable sitl flight log ({exc})", file=sys.stderr)
        return 2
    paths = plot_flight(log, Path(args.out), title=f"sitl run: {log.controller} on {log.plant}")
    rows = []
    for mode in FlightMode:
        try:
            rows.append({"mode": mode.name, **tracking_error(data, mode).as_dict()})
        except ValueError:
            continue
    if args.json:
        print(json.dumps(rows, indent=1))
    else:
        print(tabulate(rows, headers="keys", floatfmt=".3f"))
        print("\n".join(f"wrote {p}" for p in paths))
    return 0


def _serve_ardupilot_json(args: argparse.Namespace) -> int:
    """`sitl serve --ardupilot-json`: the plant behind ArduPilot's JSON interface (UDP 9002)."""
    import signal

    from flightcore.airframe import AirframeError, load_airframe
    from sitl import ardupilot_json as aj
    from sitl.simulator_server import start_state

    try:
        airframe = load_airframe(args.airframe)
        backend = aj.ArduPilotJsonBackend(
            airframe, plant=args.plant, initial_state=start_state(airframe, args.start_trajectory)
        )
    except (AirframeError, ValueError) as exc:
        print(f"sitl serve: error: {exc}", file=sys.stderr)
        return 2
    port = args.port if args.port is not None else aj.DEFAULT_PORT + args.instance
    try:
        server = aj.ArduPilotJsonServer(backend, port=port)
    except OSError as exc:
        print(f"sitl serve: error: {exc}", file=sys.stderr)
        return 1
    for sig in (signal.SIGINT, signal.SIGTERM):
        try:
            signal.signal(sig, lambda *_: server.stop())
        except ValueError:  # not the main thread (embedded use): stop() still works
            pass
    host, bound = server.address
    print(
        f"sitl serve: ArduPilot JSON on udp:{host}:{bound} airframe={airframe.name} plant={args.plant}",
        file=sys.stderr,
        flush=True,
    )
    try:
        server.serve(args.duration)
    finally:
        server.close()
    c = backend.counters
    if not args.quiet:
        print(
            f"sitl serve: stopped at t={backend.t_s:.3f} s simulated; steps {c.steps}, "
            f"duplicates {c.duplicates}, lost frames {c.lost_frames}, resets {c.resets}, "
            f"bad packets {dict(c.bad_packets)}",
            file=sys.stderr,
            flush=True,
        )
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command == "plot":
        return plot_main(args)
    if args.command == "serve":
        return serve_main(args)
    config = _config_or_exit(parser, args)
    from sitl.app import AppError, run_app  # late: --help must not import the flight stack

    try:
        return run_app(config)
    except AppError as exc:
        print(f"sitl: error: {exc}", file=sys.stderr)
        return exc.exit_code


if __name__ == "__main__":
    sys.exit(main())
