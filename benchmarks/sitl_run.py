"""`sitl_benchmark()`: the real-time factor `sitl run` reaches at full speed (`--speed 0`).

Each row flies the thesis survey (Table 6.1 as a MAVLink mission, sitl.missions) in-process with
the whole vehicle running: plant at 1 kHz, sensors, estimator, commander, controller, flight log,
and the MAVLink server polling both links (no client attached, so nothing but the vehicle's own
streams costs time). `realtime_factor` = simulated s / wall s (median of `repeats`);
`realtime_factor_cpu` divides by this process's CPU time instead (what an idle core gives).
`max_speed_ok` says whether `--speed 10` can be held (factor >= 10).

The HIL rows fly the same mission with the physics behind the PX4 simulator API: `flightcore hil`
(here, in this process: commander, EKF, controller at 250 Hz, GCS/API links) against
`sitl serve --simulator-api --speed max` in its own process, lockstep over TCP on 127.0.0.1;
and the same pair in one process through `LoopbackPort` (no sockets, no MAVLink), which
separates the wire's cost from the 250 Hz stack's. Their realtime_factor_cpu counts only the
autopilot's process.

    python -m benchmarks.sitl_run            # table
    python -m benchmarks.sitl_run --json     # for machines; benchmarks.suite prints these rows too
    python -m benchmarks.sitl_run --compare  # before / after, side by side (make bench runs it)

`--compare [BASE]` flies the same survey with this tree and with commit BASE (default
388131f, the last before the EKF kernels; `git archive`d into a temporary folder), each flight
in its own fresh process, before and after alternating so both see the same load, on the EKF
and on the true state; medians of `--repeats`. It then times the parts of one tick of this
tree's EKF flight (`tick_parts`: the controller, the EKF, sensors, commander, MAVLink, plant,
the rest) so the controller's share is known.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

from benchmarks.trees import extract_commit, run_json_child
from sitl.config import DEFAULT_CONTROLLER, AppConfig

MISSION_LIMIT_S = 260.0  # the Table 6.1 mission takes ~215 s with take-off and landing
QUICK_S = 20.0


def _configs(quick: bool) -> list[tuple[str, str]]:
    from flightcore.control.registry import controller_names

    rows = [(DEFAULT_CONTROLLER, "ekf"), (DEFAULT_CONTROLLER, "truth")]  # the default vehicle first
    if "fuzzy-stsmc" in controller_names():
        rows.append(("fuzzy-stsmc", "ekf"))
    return rows[:1] if quick else rows


def fly_survey(
    controller: str, estimator: str, limit_s: float = MISSION_LIMIT_S, network: bool = True, seed: int = 0
) -> dict[str, Any]:
    """One full-speed flight of the survey mission; returns its timing and whether it finished."""
    from sitl.app import VehicleApp
    from sitl.missions import thesis_survey_mission

    cfg = AppConfig(
        speed=0.0,
        network=network,
        controller=controller,
        estimator=estimator,
        seed=seed,
        gcs_port=1,
        api_port=1,
        gcs_bind_port=0,
        api_bind_port=0,
        status_interval_s=0.0,
    )
    app = VehicleApp(cfg, status_stream=None)
    with app:
        items = thesis_survey_mission(app.commander.frame)
        app.run_until(2.0)  # EKF alignment before the mission starts
        app.commander.set_mission(items)
        start = app.commander.start_mission()
        if start.result != 0:
            raise RuntimeError(f"mission refused: {start.reason}")
        t0, c0, s0 = time.perf_counter(), time.process_time(), app.now_s
        app.run_until(limit_s, until=lambda: not app.commander.armed)
        wall, cpu, sim = time.perf_counter() - t0, time.process_time() - c0, app.now_s - s0
    return {"sim_s": sim, "wall_s": wall, "cpu_s": cpu, "finished": not app.commander.armed}


def fly_survey_hil(
    controller: str, estimator: str, limit_s: float = MISSION_LIMIT_S, transport: str = "tcp", seed: int = 0
) -> dict[str, Any]:
    """The survey mission flown by `flightcore hil` on `sitl serve --simulator-api`."""
    import socket
    import subprocess

    from flightcore.airframe import load_airframe
    from flightcore.commander.geo import LocalFrame
    from flightcore.hil import SimulatorPort, build_hil_vehicle, run_hil
    from sitl.config import Home
    from sitl.missions import thesis_survey_mission
    from sitl.simulator_server import LoopbackPort, SimulatedVehicle

    home = Home()
    home_t = (home.lat_deg, home.lon_deg, home.alt_amsl_m)
    af = load_airframe("thesis")
    hv = build_hil_vehicle(af, controller=controller, estimator=estimator, home=home_t)
    cmd = hv.commander
    assert cmd is not None  # built without a fixed trajectory: the commander flies the mission
    proc = None
    port: SimulatorPort
    if transport == "tcp":
        from mavlink_bridge.edges import simulator_client

        with socket.socket() as sk:
            sk.bind(("127.0.0.1", 0))
            port_no = sk.getsockname()[1]
        proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "sitl.cli",
                "serve",
                "--simulator-api",
                "--port",
                str(port_no),
                "--speed",
                "max",
                "--no-free-run",
                "--seed",
                str(seed),
                "--quiet",
                "--once",
            ],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        port = simulator_client(f"tcp:127.0.0.1:{port_no}", LocalFrame(*home_t))
    else:
        port = LoopbackPort(SimulatedVehicle(af, frame=LocalFrame(*home_t), seed=seed))
    state: dict[str, float | None] = {"t0": None}

    def on_step(ap) -> None:
        if state["t0"] is None and ap.t_s >= 2.0:  # EKF alignment before the mission starts
            cmd.set_mission(thesis_survey_mission(cmd.frame))
            start = cmd.start_mission()
            if start.result != 0:
                raise RuntimeError(f"mission refused: {start.reason}")
            state.update(t0=ap.t_s, wall0=time.perf_counter(), cpu0=time.process_time())

    def done() -> bool:
        return state["t0"] is not None and not cmd.armed

    try:
        run_hil(port, hv.autopilot, duration_s=limit_s, on_step=on_step, stop=done)
        wall0, cpu0 = state["wall0"], state["cpu0"]
        assert wall0 is not None and cpu0 is not None  # set when the mission started
        wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    finally:
        port.close()
        if proc is not None:
            proc.wait(10)
    t0 = state["t0"]
    assert t0 is not None
    return {"sim_s": hv.autopilot.t_s - t0, "wall_s": wall, "cpu_s": cpu, "finished": not cmd.armed}


BASE_COMMIT = "388131f"  # the last commit before the EKF kernels (flightcore/estimation/ekf.py)

# Run in each variant's tree (uses only fly_survey, which both trees have).
_CHILD = r"""
import json, sys
from benchmarks.sitl_run import fly_survey
controller, estimator = sys.argv[1], sys.argv[2]
fly_survey(controller, estimator, limit_s=3.0)  # warm-up: imports, numba's cache
print(json.dumps(fly_survey(controller, estimator)))
"""


def _extract(commit: str, dest: Path) -> Path | None:
    """The packages of `commit` under dest; None if git cannot give it."""
    return extract_commit(commit, dest, ("flightcore", "sitl", "mavlink_bridge", "benchmarks"))


def _fly_in(tree: Path, controller: str, estimator: str) -> dict[str, Any]:
    return run_json_child(
        tree, _CHILD, (controller, estimator), f"sitl run --controller {controller} --estimator {estimator}"
    )


def compare(
    base: str = BASE_COMMIT, repeats: int = 3, controller: str = DEFAULT_CONTROLLER
) -> list[dict[str, Any]]:
    """Before (commit `base`) and after (this tree), EKF and true state: one row each."""
    import tempfile

    root = Path(__file__).resolve().parent.parent
    rows = []
    with tempfile.TemporaryDirectory(prefix="sitl-run-base-") as tmp:
        before = _extract(base, Path(tmp))
        if before is None:
            raise RuntimeError(f"git archive {base} failed: no 'before' tree to compare with")
        for estimator in ("ekf", "truth"):
            runs: dict[str, list[dict[str, Any]]] = {"before": [], "after": []}
            for _ in range(repeats):
                runs["before"].append(_fly_in(before, controller, estimator))
                runs["after"].append(_fly_in(root, controller, estimator))
            row: dict[str, Any] = {"vehicle": f"sitl run --controller {controller} --estimator {estimator}"}
            for name, rs in runs.items():
                sim = statistics.median(r["sim_s"] for r in rs)
                row[f"rtf_{name}_wall"] = sim / statistics.median(r["wall_s"] for r in rs)
                row[f"rtf_{name}_cpu"] = sim / statistics.median(r["cpu_s"] for r in rs)
            row["speedup_cpu"] = row["rtf_after_cpu"] / row["rtf_before_cpu"]
            row["finished"] = all(r["finished"] for rs in runs.values() for r in rs)
            row["goal"] = 30.0 if estimator == "ekf" else ""
            row["goal_met_cpu"] = row["rtf_after_cpu"] >= 30.0 if estimator == "ekf" else ""
            rows.append(row)
    return rows


def tick_parts(
    controller: str = DEFAULT_CONTROLLER, limit_s: float = MISSION_LIMIT_S
) -> list[dict[str, Any]]:
    """Where one tick of `sitl run` on the EKF goes (this process; wall time per simulated ms of
    each part, timed by wrapping the parts' methods, so the total runs ~5 % slow). Parts nest:
    "stack: the rest" is the flight stack's step minus its estimator, controller and commander."""
    from flightcore.commander.commander import Commander
    from flightcore.vehicle import estimator as est_mod
    from flightcore.vehicle.stack import FlightStack
    from sitl import app as app_mod

    acc: dict[str, float] = {}
    targets = [
        (app_mod.VehicleApp, "_stack_task", "stack"),
        (FlightStack, "_motors", "controller (+ mixer)"),
        (est_mod.EkfEstimator, "observe", "EKF"),
        (est_mod.EkfEstimator, "state", "EKF"),
        (est_mod.EkfEstimator, "healthy", "EKF"),
        (Commander, "update", "commander"),
        (Commander, "observe_estimate", "commander"),
        (app_mod.VehicleApp, "_mavlink_task", "MAVLink server (telemetry)"),
        (app_mod.VehicleApp, "_plant_task", "plant"),
        (app_mod.VehicleApp, "_sensor_task", "sensors"),
        (app_mod.VehicleApp, "_battery_task", "battery"),
    ]
    saved = [(cls, name, cls.__dict__[name]) for cls, name, _ in targets]

    def timed(fn: Callable[..., Any], label: str) -> Callable[..., Any]:
        clock = time.perf_counter

        def wrapper(*a: Any, **k: Any) -> Any:
            t0 = clock()
            try:
                return fn(*a, **k)
            finally:
                acc[label] = acc.get(label, 0.0) + clock() - t0

        return wrapper

    try:
        for cls, name, label in targets:
            setattr(cls, name, timed(cls.__dict__[name], label))
        fly_survey(controller, "ekf", limit_s=3.0)
        acc.clear()
        t0 = time.perf_counter()
        r = fly_survey(controller, "ekf", limit_s=limit_s)
        total = time.perf_counter() - t0
    finally:
        for cls, name, fn in saved:
            setattr(cls, name, fn)
    ticks_ms = (r["sim_s"] + 2.0) * 1000.0  # the alignment's 2 s are timed too
    inner = acc["controller (+ mixer)"] + acc["EKF"] + acc["commander"]
    parts = {k: v for k, v in acc.items() if k != "stack"}
    parts["stack: the rest"] = acc["stack"] - inner
    parts["run loop, the rest"] = total - sum(
        v for k, v in acc.items() if k not in ("controller (+ mixer)", "EKF", "commander")
    )
    return [
        {"part": k, "us_per_tick": 1e6 * v / ticks_ms, "share": v / total}
        for k, v in sorted(parts.items(), key=lambda kv: -kv[1])
    ]


def _row(vehicle: str, fly: Callable[[float], dict[str, Any]], quick: bool, repeats: int) -> dict[str, Any]:
    """One table row: the medians of `repeats` flights (one when quick)."""
    runs = [fly(QUICK_S if quick else MISSION_LIMIT_S) for _ in range(1 if quick else repeats)]
    wall = statistics.median(r["wall_s"] for r in runs)
    cpu = statistics.median(r["cpu_s"] for r in runs)
    sim = statistics.median(r["sim_s"] for r in runs)
    return {
        "vehicle": vehicle,
        "mission": "Table 6.1 survey" + (" (first 20 s)" if quick else ""),
        "sim_s": round(sim, 1),
        "wall_s_median": round(wall, 2),
        "realtime_factor": round(sim / wall, 2),
        "realtime_factor_cpu": round(sim / cpu, 2),
        "max_speed_ok": sim / wall >= 10.0,
        "finished": all(r["finished"] for r in runs) if not quick else None,
    }


def hil_benchmark(quick: bool = False, repeats: int = 3) -> list[dict[str, Any]]:
    """Rows for the HIL pair beside `sitl run`'s (same controller, estimator and mission)."""
    c = DEFAULT_CONTROLLER
    return [
        _row(
            f"{label}, --controller {c} --estimator ekf",
            partial(fly_survey_hil, c, "ekf", transport=transport),
            quick,
            repeats,
        )
        for transport, label in (
            ("tcp", "flightcore hil <-TCP-> sitl serve --simulator-api"),
            ("loopback", "flightcore hil + simulator in one process (no wire)"),
        )
    ]


def sitl_benchmark(quick: bool = False, repeats: int = 3, hil: bool = True) -> list[dict[str, Any]]:
    """Rows for `make bench`: one per (controller, estimator), then the HIL pair's."""
    rows = [
        _row(f"sitl run --controller {c} --estimator {e}", partial(fly_survey, c, e), quick, repeats)
        for c, e in _configs(quick)
    ]
    return rows + (hil_benchmark(quick, repeats) if hil else [])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.sitl_run", description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="20 s of the mission, once (smoke run)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", action="store_true")
    ap.add_argument(
        "--compare",
        nargs="?",
        const=BASE_COMMIT,
        metavar="BASE",
        help=f"before (commit BASE, default {BASE_COMMIT}) / after side by side, and the tick's parts",
    )
    args = ap.parse_args(argv)
    if args.compare:
        import os

        from benchmarks.suite import _table

        load0 = os.getloadavg()[0]
        rows = compare(args.compare, max(1, args.repeats))
        parts = tick_parts()
        load1 = os.getloadavg()[0]
        if args.json:
            json.dump(
                {"rows": rows, "tick_parts": parts, "load_average_1min": [load0, load1]}, sys.stdout, indent=1
            )
            print()
            return 0
        print(
            f"sitl run --speed 0, Table 6.1 survey, before ({args.compare}) / after, median of "
            f"{max(1, args.repeats)} (simulated s per wall s and per CPU s):\n{_table(rows)}"
        )
        print(f"\nOne tick of this tree's EKF flight, by part:\n{_table(parts)}")
        print(f"\n(load average {load0:.1f} at the start, {load1:.1f} at the end, {os.cpu_count()} cores)")
        return 0
    rows = sitl_benchmark(args.quick, max(1, args.repeats))
    if args.json:
        json.dump(rows, sys.stdout, indent=1)
        print()
    else:
        from tabulate import tabulate

        print(tabulate(rows, headers="keys", floatfmt=".2f"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
