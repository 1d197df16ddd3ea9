"""`make bench` / `python -m benchmarks.suite`: the speed targets, measured side by side in one run.

Sections (medians of `--repeats` timed runs, each on one core, this process only):

* plant: steps per wall second of both plants at a 1 ms step (`benchmarks.plant`);
* closed loop: simulated seconds per wall second for the 200 s square mission (Table 6.1) at a
  1 kHz plant, for every registered controller (stsmc, smc, pid, and fuzzy-stsmc once
  registered), on each plant; target >= 20x real time;
  `realtime_factor` is simulated s per wall s (the target); `realtime_factor_cpu` divides by
  this process's CPU time instead, which is what an idle core would give: on a shared machine
  the two differ by the load, and both are printed so a reader can tell;
* sections from the other modules of `benchmarks/`, each a function returning a list of row
  dicts (printed as a table, keys as headers) — `benchmarks.fuzzy`
  (`fuzzy_benchmark`), `benchmarks.sitl_run` (`sitl_benchmark`: `sitl run --speed` real-time factor),
  `benchmarks.counting` (`counting_benchmark`: images/s; `onnx_benchmark`: the shipped detector
  on a 20 MP frame through PyTorch and ONNX Runtime side by side, target >= 2x). A section whose optional extra is not
  installed is reported as skipped; one that fails is reported as a failed row, never hides the others.

`--quick` flies 20 s instead of 200 s, once: a smoke run, not a number to quote.
"""

from __future__ import annotations

import argparse
import inspect
import json
import statistics
import sys
import time
from collections.abc import Callable
from typing import Any

from benchmarks.counting import counting_benchmark, onnx_benchmark
from benchmarks.fuzzy import fuzzy_benchmark
from benchmarks.plant import plant_step_benchmark
from benchmarks.sitl_run import sitl_benchmark

TARGET_REALTIME = 20.0
SQUARE_S = 200.0

# Sections from the other benchmark modules (each function returns list[dict] rows). They are
# imported here, statically: benchmarks sit above every runtime package, so nothing loads by name.
HOOKS: tuple[tuple[str, Callable[..., list[dict[str, Any]]]], ...] = (
    ("fuzzy", fuzzy_benchmark),
    ("sitl", sitl_benchmark),
    ("counting", counting_benchmark),
    ("counting-onnx", onnx_benchmark),
)


def plant_rows(quick: bool) -> list[dict[str, Any]]:
    """Plant steps/s, from the simulator's own benchmark (a benchmark script, not core code)."""
    res = plant_step_benchmark(steps=5_000 if quick else 20_000, repeats=1 if quick else 5)
    return [
        {"plant": name, "steps_per_s": rate, "us_per_step": 1e6 / rate, "realtime_at_1khz": rate / 1000.0}
        for name, rate in res.items()
    ]


def closed_loop_rows(
    controllers: list[str],
    plants: list[str],
    duration_s: float,
    repeats: int,
    progress: Callable[[str], None] | None = None,
) -> list[dict[str, Any]]:
    """Simulated s per wall s of the square mission at 1 kHz: median of `repeats` flights."""
    from flightcore.experiment import FlightSpec, build
    from flightcore.loop import simulate

    rows = []
    for plant in plants:
        for name in controllers:
            spec = FlightSpec(
                controller=name, plant=plant, trajectory="square", duration_s=duration_s
            ).resolved()
            walls, cpus = [], []
            for _ in range(repeats):
                p, c, traj, dist = build(spec)
                t0, c0 = time.perf_counter(), time.process_time()
                log = simulate(p, c, traj, duration_s, 1000.0, disturbance=dist, progress=False)
                walls.append(time.perf_counter() - t0)
                cpus.append(time.process_time() - c0)
                sim_s = log.sim_time_s
            wall, cpu = statistics.median(walls), statistics.median(cpus)
            ratio = sim_s / wall
            rows.append(
                {
                    "controller": name,
                    "plant": plant,
                    "sim_s": sim_s,
                    "wall_s_median": wall,
                    "realtime_factor": ratio,
                    "cpu_s_median": cpu,
                    "realtime_factor_cpu": sim_s / cpu,
                    "target": TARGET_REALTIME,
                    "ok": ratio >= TARGET_REALTIME,
                    "us_per_tick": 1e6 * wall / (sim_s * 1000.0),
                }
            )
            if progress:
                progress(f"{name} on {plant}: {ratio:.1f}x real time")
    return rows


def hook_rows(quick: bool) -> dict[str, list[dict[str, Any]]]:
    out: dict[str, list[dict[str, Any]]] = {}
    for section, fn in HOOKS:
        name = f"{fn.__module__}.{fn.__name__}"
        try:
            kwargs = {"quick": quick} if "quick" in inspect.signature(fn).parameters else {}
            out[section] = list(fn(**kwargs))
        except ImportError as exc:  # an optional extra (torch, onnxruntime) is not installed
            out[section] = [{"skipped": f"{name}: {exc}"}]
        except Exception as exc:  # a section must not take the whole benchmark down
            out[section] = [{"error": f"{name}: {type(exc).__name__}: {exc}"}]
    return out


def _fmt(v: Any) -> Any:
    if isinstance(v, bool):
        return "yes" if v else "NO"
    if isinstance(v, float):
        return f"{v:,.1f}" if abs(v) >= 10 else f"{v:.3g}"
    return v


def _table(rows: list[dict[str, Any]]) -> str:
    from tabulate import tabulate

    if not rows:
        return "(no rows)"
    headers = list(dict.fromkeys(k for r in rows for k in r))
    return tabulate([[_fmt(r.get(h, "")) for h in headers] for r in rows], headers=headers, tablefmt="github")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.suite", description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="20 s flights, one repeat (smoke run)")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--repeats", type=int, default=3, help="timed runs per case (median)")
    ap.add_argument("--plants", default="thesis,full")
    ap.add_argument(
        "--controllers", default=None, help="comma-separated (default: every registered controller)"
    )
    args = ap.parse_args(argv)
    from flightcore.control.registry import controller_names

    controllers = args.controllers.split(",") if args.controllers else list(controller_names())
    plants = [p for p in args.plants.split(",") if p]
    duration = 20.0 if args.quick else SQUARE_S
    repeats = 1 if args.quick else max(1, args.repeats)
    say = (lambda m: print(f"  {m}", file=sys.stderr, flush=True)) if not args.json else None
    if say:
        print("measuring plants ...", file=sys.stderr, flush=True)
    result: dict[str, Any] = {"plant": plant_rows(args.quick)}
    if say:
        print(
            f"measuring closed loop: {duration:.0f} s square mission at 1 kHz, median of {repeats} ...",
            file=sys.stderr,
            flush=True,
        )
    result["closed_loop"] = closed_loop_rows(controllers, plants, duration, repeats, say)
    result.update(hook_rows(args.quick))
    result["python"] = sys.version.split()[0]
    try:
        import os

        result["load_average_1min"] = os.getloadavg()[0]
        result["cpu_count"] = os.cpu_count()
    except (AttributeError, OSError):
        pass
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    print(f"\nPlant step cost (1 ms step):\n{_table(result['plant'])}")
    print(
        f"\nClosed loop, {duration:.0f} s square mission, 1 kHz plant "
        f"(target >= {TARGET_REALTIME:.0f}x real time):\n{_table(result['closed_loop'])}"
    )
    for section in [s for s, _ in HOOKS if s in result]:
        print(f"\n{section}:\n{_table(result[section])}")
    if "load_average_1min" in result:
        print(
            f"\n(load average {result['load_average_1min']:.1f} on {result['cpu_count']} cores "
            f"while measuring; Python {result['python']})"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
