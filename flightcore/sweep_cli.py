"""`flightcore sweep`: the Monte-Carlo sweep's command line (flightcore.sweep does the work).

    flightcore sweep --scenario spiral-cylinder --controllers fuzzy-stsmc,stsmc,smc,pid \
        --runs 200 --vary mass=0.5:1.2,wind=0:6,wind_from=0:360,gust=0:2 \
        [--engine serial|ray] [--address ray://HOST:10001] [--cpus N] [--seed S] \
        [--plant thesis|full] [--duration S] [--out DIR] [--plot] [--json]

Writes DIR/rows.csv (the resumable journal), DIR/results.csv and DIR/results.parquet (one row
per flight), DIR/summary.json, and with --plot DIR/sweep_itae.png and DIR/sweep_failures.png;
prints the percentile table (or one JSON object). Re-running the same command resumes.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from flightcore.sweep import SweepConfig


def add_arguments(p: argparse.ArgumentParser) -> None:
    from flightcore.engine import ENGINES
    from flightcore.scenarios import SCENARIOS
    from flightcore.sweep import PARAMETERS

    p.add_argument("--scenario", required=True, choices=tuple(SCENARIOS))
    p.add_argument("--controllers", required=True, metavar="A,B,...")
    p.add_argument(
        "--runs",
        type=int,
        required=True,
        metavar="N",
        help="runs; each run's conditions are flown by every controller",
    )
    p.add_argument(
        "--vary",
        default="",
        metavar="NAME=LO:HI,...",
        help="uniformly varied parameters: " + ", ".join(f"{k} ({v[1]})" for k, v in PARAMETERS.items()),
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--plant", default="thesis")
    p.add_argument(
        "--duration", type=float, metavar="S", help="simulated seconds per flight (default: the scenario's)"
    )
    p.add_argument(
        "--engine",
        choices=ENGINES,
        default="serial",
        help="serial: in this process (default); ray: Ray Core tasks",
    )
    p.add_argument(
        "--address",
        metavar="ADDR",
        help="Ray cluster to attach (ray://HOST:10001, auto); default RAY_ADDRESS, "
        "else a local cluster of --cpus",
    )
    p.add_argument("--cpus", type=int, metavar="N", help="CPUs of a local Ray cluster")
    p.add_argument("--out", type=Path, default=Path("out/sweep"))
    p.add_argument("--plot", action="store_true", help="write the PNG figures into --out")
    p.add_argument("--json", action="store_true")
    prog = p.add_mutually_exclusive_group()
    prog.add_argument("--progress", dest="progress", action="store_true", default=None)
    prog.add_argument("--no-progress", dest="progress", action="store_false")


def config_from_args(args: argparse.Namespace) -> SweepConfig:
    from flightcore.control.registry import controller_names, has_controller
    from flightcore.ports import load_plant_class
    from flightcore.sweep import SweepConfig, SweepError, parse_vary

    names = tuple(n.strip() for n in args.controllers.split(",") if n.strip())
    unknown = [n for n in names if not has_controller(n)]
    if unknown:
        raise SweepError(
            f"unknown controller(s) {', '.join(unknown)}; available: {', '.join(controller_names())}"
        )
    try:
        load_plant_class(args.plant)
    except ValueError as exc:
        raise SweepError(str(exc)) from None
    if args.duration is not None and not args.duration > 0:
        raise SweepError(f"--duration must be positive, got {args.duration}")
    return SweepConfig(
        args.scenario, names, args.runs, parse_vary(args.vary), args.seed, args.plant, args.duration
    )


def run(args: argparse.Namespace) -> int:
    from flightcore.engine import EngineError
    from flightcore.sweep import SweepError, plot_sweep, run_sweep, summarize, summary_markdown

    try:
        config = config_from_args(args)
        result = run_sweep(config, args.out, args.engine, args.address, args.cpus, args.progress)
    except (SweepError, EngineError) as exc:
        print(f"flightcore sweep: error: {exc}", file=sys.stderr)
        return 2
    summary = summarize(result.rows, config.controllers)
    files = list(result.files)
    (args.out / "summary.json").write_text(json.dumps(summary, indent=1))
    files.append(args.out / "summary.json")
    if args.plot:
        files += plot_sweep(result.rows, config, args.out)
    timing = {
        "engine": result.engine,
        "workers": result.workers,
        "flown": result.flown,
        "wall_s": result.wall_s,
        "flights_per_min": result.flights_per_min,
    }
    if args.json:
        print(
            json.dumps(
                {
                    "config": config.to_json(),
                    "timing": timing,
                    "summary": summary,
                    "files": [str(f) for f in files],
                },
                indent=1,
                default=float,
            )
        )
        return 0
    print(summary_markdown(summary))
    print(
        f"\n{len(result.rows)} rows ({result.flown} flown now on {result.engine}, "
        f"{result.workers} worker(s), {result.wall_s:.1f} s, "
        f"{result.flights_per_min:.1f} flights/min); files: " + ", ".join(str(f) for f in files),
        file=sys.stderr,
    )
    return 0
