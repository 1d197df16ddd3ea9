"""`sitl run`: start a simulated quadcopter that ground stations and SDKs fly like PX4 SITL.

    sitl run                                  # PX4 SITL ports, thesis field, real time
    sitl run --speed 10 --tlog flight.tlog    # ten times faster than real time
    sitl run --instance 1                     # second vehicle: sysid 2, ports +1

Bad arguments give a one-line error naming the option and exit with status 2.
"""
from __future__ import annotations

import argparse
import math
import sys
from typing import Sequence

from mavlink_bridge.signing import SigningKeyError, parse_key
from sitl.config import (CONTROLLERS, DEFAULT_CONTROLLER, ESTIMATORS, PLANTS, SENSOR_NOISE, UNSIGNED_POLICIES, AppConfig,
                         ConfigError, Home, WindConfig)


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
        raise argparse.ArgumentTypeError(f"speed must be >= 0 (0 or 'max' = as fast as possible), got {text!r}")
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
    run = sub.add_parser("run", help="start a simulated vehicle on UDP MAVLink (PX4 SITL port layout)",
                         formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    net = run.add_argument_group("links (PX4 SITL layout; instance N adds N)")
    net.add_argument("--gcs-port", type=_port, default=None,
                     help="GCS port the vehicle sends to (QGroundControl listens here) [14550]")
    net.add_argument("--api-port", type=_port, default=None,
                     help="API/offboard port the vehicle sends to (MAVSDK udpin://:PORT) [14540+N]")
    net.add_argument("--gcs-bind-port", type=_port, default=None,
                     help="local port of the GCS link (0 = any free port) [18570+N]")
    net.add_argument("--api-bind-port", type=_port, default=None,
                     help="local port of the API link (0 = any free port) [14580+N]")
    net.add_argument("--bind-address", default="127.0.0.1",
                     help="address the links bind (0.0.0.0 to accept other machines)")
    net.add_argument("--remote-address", default="127.0.0.1",
                     help="address the vehicle first sends to (it then replies to whoever spoke)")
    net.add_argument("--instance", type=int, default=0, help="vehicle instance N: system id N+1, ports +N")
    net.add_argument("--signing-key", type=_key, default=None, metavar="HEX",
                     help="MAVLink 2 signing key (64 hex digits); outgoing frames are signed")
    net.add_argument("--allow-unsigned", choices=UNSIGNED_POLICIES, default="api",
                     help="with a key: links that still accept unsigned frames (MAVSDK cannot sign)")
    sim = run.add_argument_group("simulation")
    sim.add_argument("--home", type=_home, default=Home(), metavar="LAT,LON,ALT",
                     help="home position, degrees and metres AMSL [thesis field, Yebokla]")
    sim.add_argument("--speed", type=_speed, default=1.0,
                     help="simulated seconds per wall second (0 or 'max' = as fast as possible)")
    sim.add_argument("--plant", choices=PLANTS, default="full")
    sim.add_argument("--controller", choices=CONTROLLERS, default=DEFAULT_CONTROLLER,
                     help="flight controller (flightcore.control.registry)")
    sim.add_argument("--wind", type=_wind, default=WindConfig(), metavar="SPEED[,FROM_DEG[,GUST]]",
                     help="mean wind in m/s from a compass direction, with gusts (m/s rms)")
    sim.add_argument("--sensor-noise", choices=SENSOR_NOISE, default="px4-sitl")
    sim.add_argument("--estimator", choices=ESTIMATORS, default="ekf",
                     help="fly on the EKF estimate, or on the true state (studies)")
    sim.add_argument("--params", default=None, metavar="FILE",
                     help="TOML: [vehicle] physical parameters and [parameters] MAVLink parameters")
    sim.add_argument("--seed", type=_non_negative_int, default=0, help="random seed (same seed, same log)")
    sim.add_argument("--duration", type=_positive_float, default=math.inf, metavar="S",
                     help="stop after S simulated seconds (default: run until SIGINT/SIGTERM)")
    sim.add_argument("--camera", choices=("hero9", "none"), default="hero9",
                     help="built-in MAVLink camera (component 100, a GoPro HERO9 Black): hero9, or none when "
                          "a companion (`survey capture`) is the camera")
    logs = run.add_argument_group("logs")
    logs.add_argument("--tlog", default=None, metavar="FILE", help="telemetry log of every link (.tlog)")
    logs.add_argument("--log", default=None, metavar="FILE",
                      help="flight-core log: states, references, U1-U4, gains (.npz or .csv)")
    logs.add_argument("--log-rate", type=_positive_float, default=100.0, metavar="HZ",
                      help="flight-core log rate (divides 1000 Hz)")
    logs.add_argument("--quiet", action="store_true", help="no status line on stderr")
    plot = sub.add_parser("plot", help="plot a flight log (.npz from `sitl run --log`) to PNG files")
    plot.add_argument("log", metavar="LOG.npz")
    plot.add_argument("--out", default="out/sitl-plots", help="directory for the PNG files")
    plot.add_argument("--json", action="store_true", help="print the mission tracking error as JSON")
    return parser


def config_from_args(args: argparse.Namespace) -> AppConfig:
    return AppConfig(
        instance=args.instance, gcs_port=args.gcs_port, api_port=args.api_port,
        gcs_bind_port=args.gcs_bind_port, api_bind_port=args.api_bind_port,
        bind_address=args.bind_address, remote_address=args.remote_address,
        home=args.home, speed=args.speed, plant=args.plant, controller=args.controller, wind=args.wind,
        sensor_noise=args.sensor_noise, estimator=args.estimator, tlog_path=args.tlog, log_path=args.log,
        log_rate_hz=args.log_rate, signing_key=args.signing_key, allow_unsigned=args.allow_unsigned,
        params_path=args.params, seed=args.seed, duration_s=args.duration,
        status_interval_s=0.0 if args.quiet else 1.0, camera=args.camera)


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

    from flightcore.plots import plot_flight
    from mavlink_bridge.vehicle_api import FlightMode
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


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command == "plot":
        return plot_main(args)
    config = _config_or_exit(parser, args)
    from sitl.app import AppError, run_app  # late: --help must not import the flight stack

    try:
        return run_app(config)
    except AppError as exc:
        print(f"sitl: error: {exc}", file=sys.stderr)
        return exc.exit_code


if __name__ == "__main__":
    sys.exit(main())
