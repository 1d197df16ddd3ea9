"""Flight-core speed, before and after the compiled kernels, side by side in one run.

    python -m benchmarks.flight_core [--duration 200] [--repeats 1] [--base 53f28c6]

For every controller (fuzzy-stsmc, stsmc, smc, pid) on both plants (thesis, full) it flies the
square mission (Table 6.1) at a 1 kHz plant from rest and reports simulated seconds per second
of this process's CPU time (`rtf_*_cpu`: what one idle core gives; on a shared machine the wall
figure also counts the other processes' share, so both are printed) for three variants, each in
its own fresh process, one case after another so they see the same load:

* before: the flight core at commit `--base` (default 53f28c6, the last commit before the
  kernels), extracted with `git archive` into a temporary folder, flying this tree's gains,
  fuzzy ranges and airframes (CONFIG_DATA: data re-tuned since, not code); skipped if git or
  that commit is not available;
* nojit: this tree with NUMBA_DISABLE_JIT=1 (the kernels run as the plain Python they are
  written in: the same code, not a second copy; `simulate` flies the per-tick path);
* pertick: this tree, kernels compiled, FLIGHTCORE_ENGINE=python: the per-tick path (what
  `sitl run`, HIL, offboard and the commander fly: the classes calling the compiled kernels);
* after: this tree, kernels compiled, `simulate`'s compiled flight (flightcore.compiled_flight:
  the whole loop in one compiled call). A 0.2 s warm-up flight first, in every variant, so a
  first-time compile is never timed.

`same_state` says whether all variants ended the flight in the same state (to 1e-9 relative;
tests/speed/test_reference_logs.py checks whole logs). Goals (issue 14): fuzzy-stsmc >= 100x
real time on the thesis plant and >= 60x on the full plant.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
from pathlib import Path
from typing import Any

from benchmarks.trees import ROOT, extract_commit, run_json_child

BASE_COMMIT = "53f28c6"
CONFIG_DATA: tuple[str, ...] = (
    "flightcore/control/gains.toml",
    "flightcore/fuzzy/ranges.toml",
    "flightcore/fuzzy/tuned_params.json",
    "flightcore/airframes/thesis.toml",
    "flightcore/airframes/gazebo-classic-iris.toml",
)
CONTROLLERS: tuple[str, ...] = ("fuzzy-stsmc", "stsmc", "smc", "pid")
PLANTS: tuple[str, ...] = ("thesis", "full")
GOALS: dict[tuple[str, str], float] = {("fuzzy-stsmc", "thesis"): 100.0, ("fuzzy-stsmc", "full"): 60.0}

# Run in each variant's tree; uses only APIs both trees have (experiment.build, loop.simulate).
_CHILD = r"""
import json, statistics, sys, time
from flightcore.experiment import FlightSpec, build
from flightcore.loop import simulate
controller, plant, duration, repeats = sys.argv[1], sys.argv[2], float(sys.argv[3]), int(sys.argv[4])
def flight(d):
    spec = FlightSpec(controller=controller, plant=plant, trajectory="square", duration_s=d).resolved()
    p, c, traj, dist = build(spec)
    t0, c0 = time.perf_counter(), time.process_time()
    log = simulate(p, c, traj, d, 1000.0, disturbance=dist, progress=False)
    return log, time.perf_counter() - t0, time.process_time() - c0
flight(0.2)
walls, cpus = [], []
for _ in range(repeats):
    log, wall, cpu = flight(duration)
    walls.append(wall); cpus.append(cpu)
final = [float(v) for v in (*log.position[-1], *log.euler[-1], *log.omega[-1])]
print(json.dumps({"sim_s": log.sim_time_s, "wall_s": statistics.median(walls),
                  "cpu_s": statistics.median(cpus), "final": final}))
"""


def extract_base(commit: str, dest: Path) -> Path | None:
    """The packages of `commit` under dest (git archive | tar); None if git cannot give it."""
    if extract_commit(commit, dest, ("flightcore", "sitl")) is None:
        return None
    # The gains, fuzzy ranges and airframes are data, re-tuned since the base commit: the base
    # flies this tree's data so that before and after differ only in code (and same_state holds).
    for name in CONFIG_DATA:
        shutil.copyfile(ROOT / name, dest / name)
    return dest


def run_case(
    tree: Path, controller: str, plant: str, duration_s: float, repeats: int, jit: bool, engine: str = "auto"
) -> dict[str, Any]:
    """One variant of one case in a fresh interpreter whose imports come from `tree`."""
    return run_json_child(
        tree,
        _CHILD,
        (controller, plant, str(duration_s), str(repeats)),
        f"{controller} on {plant}",
        {"NUMBA_DISABLE_JIT": "0" if jit else "1", "FLIGHTCORE_ENGINE": engine},
    )


def _same(a: list[float], b: list[float]) -> bool:
    return all(abs(x - y) <= 1e-9 * max(abs(x), abs(y)) + 1e-12 for x, y in zip(a, b))


def measure(
    duration_s: float,
    repeats: int,
    base: str | None,
    controllers: tuple[str, ...] = CONTROLLERS,
    plants: tuple[str, ...] = PLANTS,
    say: Any = None,
) -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory(prefix="flight-core-base-") as tmp:
        base_tree = extract_base(base, Path(tmp)) if base else None
        variants: list[tuple[str, Path, bool, str]] = []
        if base_tree is not None:
            variants.append(("before", base_tree, False, "auto"))
        variants += [
            ("nojit", ROOT, False, "auto"),
            ("pertick", ROOT, True, "python"),
            ("after", ROOT, True, "auto"),
        ]
        for plant in plants:
            for controller in controllers:
                res = {
                    name: run_case(tree, controller, plant, duration_s, repeats, jit, engine)
                    for name, tree, jit, engine in variants
                }
                row: dict[str, Any] = {
                    "controller": controller,
                    "plant": plant,
                    "sim_s": res["after"]["sim_s"],
                }
                for name in res:
                    row[f"rtf_{name}_cpu"] = res[name]["sim_s"] / res[name]["cpu_s"]
                for name in res:
                    row[f"rtf_{name}_wall"] = res[name]["sim_s"] / res[name]["wall_s"]
                ref = res["before"] if "before" in res else res["nojit"]
                row["speedup_cpu"] = row["rtf_after_cpu"] / (ref["sim_s"] / ref["cpu_s"])
                goal = GOALS.get((controller, plant))
                row["goal"] = goal if goal is not None else ""
                row["goal_met"] = "" if goal is None else row["rtf_after_cpu"] >= goal
                row["same_state"] = all(_same(r["final"], ref["final"]) for r in res.values())
                rows.append(row)
                if say is not None:
                    say(
                        f"{controller} on {plant}: "
                        + ", ".join(f"{n} {row[f'rtf_{n}_cpu']:.1f}x" for n in res)
                        + " real time (CPU)"
                    )
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m benchmarks.flight_core", description=(__doc__ or "").splitlines()[0]
    )
    ap.add_argument(
        "--duration",
        type=float,
        default=200.0,
        help="simulated seconds per flight (the Table 6.1 square is 200 s)",
    )
    ap.add_argument("--repeats", type=int, default=1, help="timed flights per case (median)")
    ap.add_argument("--base", default=BASE_COMMIT, help="commit of the 'before' column ('' to skip it)")
    ap.add_argument("--controllers", default=",".join(CONTROLLERS))
    ap.add_argument("--plants", default=",".join(PLANTS))
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    if not (args.duration > 0.0) or args.repeats < 1:
        ap.error("--duration must be > 0 s and --repeats >= 1")
    controllers = tuple(c for c in args.controllers.split(",") if c)
    plants = tuple(p for p in args.plants.split(",") if p)

    def say(msg: str) -> None:
        print(f"  {msg}", file=sys.stderr, flush=True)

    print(
        f"flight core: {args.duration:g} s square mission at 1 kHz, before ({args.base or 'skipped'})"
        " / nojit / pertick / after ...",
        file=sys.stderr,
        flush=True,
    )
    rows = measure(args.duration, args.repeats, args.base or None, controllers, plants, say)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    if args.json:
        print(json.dumps({"rows": rows, "load_average_1min": load, "cpu_count": os.cpu_count()}, indent=2))
        return 0
    from benchmarks.suite import _table

    print(
        f"\nFlight core, {args.duration:g} s square mission, 1 kHz plant, simulated s per CPU s "
        f"(and per wall s):\n{_table(rows)}"
    )
    print(
        f"\n(load average {load:.1f} on {os.cpu_count()} cores at the end; Python {sys.version.split()[0]})"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
