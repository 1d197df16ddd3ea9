"""`flightcore` command line: verify-model, sim, compare.

    flightcore verify-model [--json]
    flightcore sim --trajectory {hover,spiral-infinity,spiral-cylinder,square} | --scenario NAME
                   --controller NAME [--duration S] [--plant {thesis,full}]
                   [--disturbance NAME] [--mass KG] [--json] [--plot DIR] [--log FILE.csv]
    flightcore compare --trajectory T | --scenario S --controllers a,b,... [--plant P] [--json]
    flightcore hil --connect tcp:HOST:4560 --airframe FILE [--controller fuzzy-stsmc]
                   [--estimator ekf|truth] [--trajectory T] [--log FILE.npz]
    flightcore offboard --connect URL (--trajectory NAME | --plan FILE) [--controller fuzzy-stsmc]
                   [--duration S] [--hover-thrust T] [--on-exit hold|land] [--then land|hold]
                   [--max-error M] [--json]
    flightcore sweep --scenario S --controllers a,b,... --runs N [--vary mass=0.5:1.2,...]
                     [--engine serial|ray]   (Monte-Carlo sweep: flightcore.sweep_cli)

Bad arguments (unknown controller, negative duration, NaN mass, ...) exit with status 2 and a
message naming the problem; `sim` exits 1 if the controller had to hold a safe output on any
tick (non-finite input), after printing the metrics and a warning. Tables are printed with
tabulate; --json prints one JSON object.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from tabulate import tabulate

from flightcore.metrics import AXES, INPUTS

if TYPE_CHECKING:
    from flightcore.experiment import FlightSpec
    from flightcore.log_stream import CsvLogStream
    from flightcore.ports import Trajectory

EXIT_USAGE = 2


class _UsageError(Exception):
    pass


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value) or value <= 0.0:
        raise argparse.ArgumentTypeError(f"must be a positive finite number, got {text!r}")
    return value


def _add_flight_args(p: argparse.ArgumentParser) -> None:
    from flightcore.scenarios import SCENARIOS, TRAJECTORIES

    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--trajectory", choices=tuple(TRAJECTORIES), help="reference trajectory")
    src.add_argument(
        "--scenario",
        choices=tuple(SCENARIOS),
        help="named thesis scenario (fixes trajectory, duration, disturbance, mass)",
    )
    p.add_argument(
        "--duration",
        type=_positive_float,
        metavar="S",
        help="simulated seconds (default: the trajectory's or scenario's)",
    )
    p.add_argument(
        "--plant", default="thesis", help="plant entry point: thesis (Section 3.1.6) or full (rigid body)"
    )
    p.add_argument(
        "--disturbance", metavar="NAME", help="external disturbance schedule (thesis = Section 6.2.3)"
    )
    p.add_argument(
        "--mass",
        type=_positive_float,
        metavar="KG",
        help="TRUE vehicle mass; the controller starts from the nominal 0.65 kg",
    )
    p.add_argument(
        "--no-mass-estimate",
        action="store_true",
        help="fly the laws with the nominal mass throughout (no in-flight "
        "hover-thrust estimate, gains.toml [hover_thrust])",
    )
    p.add_argument("--plant-rate", type=_positive_float, default=1000.0, metavar="HZ")
    p.add_argument(
        "--outer-rate", type=_positive_float, metavar="HZ", help="position-loop rate (default: gains.toml)"
    )
    p.add_argument(
        "--inner-rate", type=_positive_float, metavar="HZ", help="attitude-loop rate (default: gains.toml)"
    )
    p.add_argument("--json", action="store_true", help="print JSON instead of tables")


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="flightcore", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    vm = sub.add_parser("verify-model", help="open-loop checks of Section 3.2")
    vm.add_argument("--plant", default="thesis")
    vm.add_argument("--json", action="store_true")
    sim = sub.add_parser("sim", help="fly one controller and print its metrics")
    _add_flight_args(sim)
    sim.add_argument("--controller", default="stsmc", help="smc, stsmc, pid, fuzzy-stsmc, ...")
    sim.add_argument("--plot", metavar="DIR", help="write PNG figures (like Fig. 6.1-6.7) here")
    sim.add_argument("--log", metavar="FILE", help="write every tick to this CSV file")
    prog = sim.add_mutually_exclusive_group()
    prog.add_argument(
        "--progress",
        dest="progress",
        action="store_true",
        default=None,
        help="progress line on stderr (default: only on a terminal)",
    )
    prog.add_argument("--no-progress", dest="progress", action="store_false")
    cmp_ = sub.add_parser("compare", help="fly several controllers, one ITAE table")
    _add_flight_args(cmp_)
    cmp_.add_argument(
        "--controllers", required=True, metavar="A,B,...", help="comma-separated controller names"
    )
    from flightcore.hil_command import add_parser as add_hil_parser

    add_hil_parser(sub)
    off = sub.add_parser(
        "offboard",
        help="fly a trajectory on a PX4 autopilot in OFFBOARD: the "
        "position loop here, attitude setpoints to the autopilot",
    )
    off.add_argument(
        "--connect",
        required=True,
        metavar="URL",
        help="udpin:0.0.0.0:14540 (PX4 SITL API link), serial:/dev/ttyAMA0:921600, "
        "tcp:HOST:PORT, or MAVSDK's udp://:14540",
    )
    from flightcore.scenarios import TRAJECTORIES

    osrc = off.add_mutually_exclusive_group(required=True)
    osrc.add_argument("--trajectory", choices=tuple(TRAJECTORIES))
    osrc.add_argument(
        "--plan", metavar="FILE", help="a trajectory table (survey plan ... --out X.trajectory.json/.csv)"
    )
    off.add_argument(
        "--controller", default="fuzzy-stsmc", help="position-loop controller (default fuzzy-stsmc)"
    )
    off.add_argument(
        "--duration", type=_positive_float, metavar="S", help="fly only the first S seconds of the trajectory"
    )
    off.add_argument(
        "--hover-thrust",
        type=_positive_float,
        metavar="T",
        help="the autopilot's hover throttle (default: its MPC_THR_HOVER)",
    )
    off.add_argument(
        "--on-exit",
        choices=("hold", "land"),
        default="hold",
        help="mode commanded on Ctrl-C, an error or a lost-then-regained link",
    )
    off.add_argument(
        "--then", choices=("land", "hold"), default="land", help="mode commanded when the trajectory is done"
    )
    off.add_argument(
        "--max-error",
        type=_positive_float,
        default=3.0,
        metavar="M",
        help="position error that aborts the flight into --on-exit (default 3 m)",
    )
    off.add_argument("--connect-timeout", type=_positive_float, default=30.0, metavar="S")
    off.add_argument("--json", action="store_true", help="print the result as JSON")
    from flightcore import sweep_cli

    sweep_cli.add_arguments(sub.add_parser("sweep", help="Monte-Carlo sweep over varied conditions"))
    return parser


def _cmd_offboard(args: argparse.Namespace) -> int:
    """Exit 0: flown and `--then` commanded; 1: aborted in flight (the autopilot in control);
    2: bad arguments or the vehicle was not ready (nothing flown)."""
    from flightcore.control.registry import controller_names, has_controller, make_controller
    from flightcore.offboard import (
        LinkError,
        OffboardRefused,
        OffboardSession,
        open_autopilot_link,
        print_result,
    )
    from flightcore.params import VehicleParams
    from flightcore.scenarios import make_trajectory

    if not has_controller(args.controller):
        raise _UsageError(
            f"unknown controller {args.controller!r}; available: {', '.join(controller_names())}"
        )
    if args.hover_thrust is not None and not 0.05 <= args.hover_thrust <= 0.95:
        raise _UsageError(f"--hover-thrust {args.hover_thrust}: expected a throttle in [0.05, 0.95]")
    trajectory: Trajectory
    if args.plan:
        from flightcore.trajectory import load_trajectory_file

        try:
            trajectory = load_trajectory_file(args.plan)
        except ValueError as exc:
            raise _UsageError(f"--plan: {exc}") from None
    else:
        trajectory = make_trajectory(args.trajectory, args.duration)
    controller = make_controller(args.controller, VehicleParams())

    def log(text: str) -> None:
        print(text, file=sys.stderr, flush=True)

    try:
        link = open_autopilot_link(args.connect, args.connect_timeout)
    except LinkError as exc:
        raise _UsageError(str(exc)) from None
    log(f"offboard: connected to {args.connect}")
    try:
        with OffboardSession(
            link,
            controller,
            hover_throttle=args.hover_thrust,
            on_exit=args.on_exit.upper(),
            then=args.then.upper(),
            max_error_m=args.max_error,
            log=log,
        ) as session:
            try:
                session.start()
            except OffboardRefused as exc:
                raise _UsageError(str(exc)) from None
            result = session.fly(trajectory, args.duration)
    finally:
        link.close()
    if args.json:
        print(json.dumps(result.summary(), indent=2))
    else:
        print_result(result, sys.stdout)
    return 0 if result.completed else 1


def _spec(args: argparse.Namespace, controller: str) -> FlightSpec:
    from flightcore.control.registry import controller_names, has_controller
    from flightcore.experiment import FlightSpec, preflight
    from flightcore.scenarios import disturbance_names

    if not has_controller(controller):
        raise _UsageError(f"unknown controller {controller!r}; available: {', '.join(controller_names())}")
    if args.disturbance is not None and args.disturbance not in disturbance_names():
        raise _UsageError(
            f"unknown disturbance {args.disturbance!r}; available: {', '.join(disturbance_names()) or 'none'}"
        )
    from flightcore.ports import load_plant_class

    try:
        load_plant_class(args.plant)
    except ValueError as exc:
        raise _UsageError(str(exc)) from None
    spec = FlightSpec(
        controller=controller,
        plant=args.plant,
        trajectory=args.trajectory,
        scenario=args.scenario,
        duration_s=args.duration,
        disturbance=args.disturbance,
        true_mass_kg=args.mass,
        plant_rate_hz=args.plant_rate,
        inner_rate_hz=args.inner_rate,
        outer_rate_hz=args.outer_rate,
        controller_options={"hover_thrust": False} if args.no_mass_estimate else {},
    )
    try:
        spec, _ = preflight(spec)  # every argument checked before anything flies (issue 16 #16)
    except ValueError as exc:
        raise _UsageError(str(exc)) from None
    return spec


def _open_log(path: str | None) -> CsvLogStream | None:
    """The --log CSV stream, opened before the flight (so a bad path is exit 2, not an OSError
    after the whole flight); None without --log."""
    if path is None:
        return None
    from flightcore.log_stream import CsvLogStream

    try:
        return CsvLogStream(path)
    except OSError as exc:
        raise _UsageError(f"--log {path}: cannot write the log there: {exc.strerror or exc}") from None


def _check_plot_dir(path: str | None) -> None:
    """--plot DIR must be (or become) a writable directory before the flight."""
    if path is None:
        return
    import os
    from pathlib import Path

    try:
        Path(path).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise _UsageError(f"--plot {path}: cannot write figures there: {exc.strerror or exc}") from None
    if not os.access(path, os.W_OK):
        raise _UsageError(f"--plot {path}: the directory is not writable")


def _fmt(v: float) -> str:
    return f"{v:.4g}"


def metrics_table(summary: dict[str, Any]) -> str:
    rows = [
        [
            a,
            _fmt(summary["itae"][a]),
            _fmt(summary["iae"][a]),
            _fmt(summary["rmse"][a]),
            _fmt(summary["max_error"][a]),
        ]
        for a in AXES
    ]
    t1 = tabulate(rows, headers=["axis", "ITAE", "IAE", "RMSE", "max |e|"], tablefmt="github")
    rows2 = [
        [
            i,
            _fmt(summary["chattering"][i]["tv_per_s"]),
            _fmt(summary["chattering"][i]["hf_power_share"]),
            _fmt(summary["effort"][i]["square_integral"]),
        ]
        for i in INPUTS
    ]
    t2 = tabulate(rows2, headers=["input", "TV / s", "power > 10 Hz", "int U^2 dt"], tablefmt="github")
    rt = summary.get("realtime_factor")
    head = (
        f"{summary['controller']} on {summary['plant']} plant, "
        f"{summary['scenario'] or summary['trajectory']}: {summary['sim_time_s']:.1f} s "
        f"simulated in {summary['wall_time_s']:.2f} s wall" + (f" ({rt:.1f}x real time)" if rt else "")
    )
    m_end = summary.get("final_mass_used_kg")
    if m_end is not None and abs(m_end - summary["controller_mass_kg"]) > 1e-9:
        head += (
            f"\nmass in the position loop: {summary['controller_mass_kg']:g} kg nominal -> "
            f"{m_end:.3f} kg estimated in flight (true {summary['true_mass_kg']:g} kg)"
        )
    if summary.get("fault_ticks"):
        head += f"\nWARNING: {summary['fault_ticks']} ticks held a safe output ({summary['first_fault']})"
    return f"{head}\n\n{t1}\n\n{t2}"


def _cmd_verify(args: argparse.Namespace) -> int:
    from flightcore.model_check import render_table, verify_model

    try:
        results = verify_model(args.plant)
    except ValueError as exc:
        raise _UsageError(str(exc)) from None
    if args.json:
        print(json.dumps(results, indent=2))
    else:
        print(render_table(results))
    return 0


def _cmd_sim(args: argparse.Namespace) -> int:
    from flightcore.experiment import fly

    spec = _spec(args, args.controller)
    _check_plot_dir(args.plot)
    log = _open_log(args.log)
    try:
        result = fly(spec, progress=args.progress, log_sink=log.write if log is not None else None)
    finally:
        if log is not None:
            log.close()
    summary = result.summary()
    if log is not None:
        print(f"log: {log.path} ({log.rows} rows)", file=sys.stderr)
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")  # files only, no window (the entry point decides, not the library)
        from flightcore.plots import plot_flight

        written = plot_flight(
            result.log, args.plot, title=f"{spec.controller}, {spec.plant} plant, {spec.label}"
        )
        print(f"plots: {len(written)} PNG files in {args.plot}", file=sys.stderr)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(metrics_table(summary))
    return 0 if result.log.fault_ticks == 0 else 1


def _cmd_compare(args: argparse.Namespace) -> int:
    from flightcore.experiment import fly

    names = [n.strip() for n in args.controllers.split(",") if n.strip()]
    if not names:
        raise _UsageError("--controllers: give at least one controller name")
    specs = [_spec(args, n) for n in names]  # validate every name before flying any
    out: dict[str, Any] = {}
    for name, spec in zip(names, specs):
        out[name] = fly(spec).summary()
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        first = next(iter(out.values()))
        print(
            f"ITAE on the {first['plant']} plant, {first['scenario'] or first['trajectory']} "
            f"({first['sim_time_s']:.0f} s):"
        )
        rows = [[n, *(_fmt(s["itae"][a]) for a in AXES), f"{s['wall_time_s']:.1f}"] for n, s in out.items()]
        print(tabulate(rows, headers=["controller", *AXES, "wall s"], tablefmt="github"))
    return 0


def _cmd_hil(args: argparse.Namespace) -> int:
    from flightcore.hil import HilError
    from flightcore.hil_command import run

    try:
        return run(args)
    except HilError as exc:
        print(f"flightcore hil: error: {exc}", file=sys.stderr)
        return exc.exit_code


def main(argv: Sequence[str] | None = None) -> int:
    parser = _parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse already printed the message
        return int(exc.code) if isinstance(exc.code, int) else EXIT_USAGE
    from flightcore import sweep_cli

    handlers = {
        "verify-model": _cmd_verify,
        "sim": _cmd_sim,
        "compare": _cmd_compare,
        "hil": _cmd_hil,
        "offboard": _cmd_offboard,
        "sweep": sweep_cli.run,
    }
    try:
        return handlers[args.command](args)
    except _UsageError as exc:
        print(f"flightcore {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
