"""HIL studies: `flightcore hil` flying `sitl serve --simulator-api` over TCP, against the same
flight in-process, and the numbers docs/hil.md quotes.

    python -m tools.reports.hil_study                    # all studies, tables on stdout
    python -m tools.reports.hil_study --write-docs       # also docs/hil_results.md, .json, the figure

* spiral: the spiral-cylinder scenario (Table 6.2, 30 s) flown by fuzzy-stsmc on the EKF, the
  full plant behind the simulator API: over TCP in lockstep (MAVLink 2 on 127.0.0.1, float32
  and integer wire fields) and in-process through `sitl.simulator_server.LoopbackPort` (the same
  simulated vehicle, sample schedule, seed and autopilot logic, float64, no sockets). ITAE per
  axis from the simulator's true state at each sample time against the reference the autopilot
  flew at that sample (joined on time_usec).
* iris hover: the Gazebo-classic iris airframe on both sides, 20 s hover at 5 m; the collective
  motor command the controller settles at (median over 10-20 s of the command whose thrust is
  the four rotors' mean) against the value the thrust curve implies for m g / 4 (Gazebo's
  formula, computed independently: ((m g / 4 / 5.84e-6)^0.5 - 100) / 1000), for several
  controllers and estimators.
* determinism: two TCP flights with one seed: the autopilot's log and the simulator's truth log
  compared array by array (bit-identical or not).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from flightcore.airframe import Airframe, load_airframe
from flightcore.commander.geo import LocalFrame
from flightcore.hil import SimulatorPort, build_hil_vehicle, run_hil
from flightcore.metrics import itae
from flightcore.rotations import wrap_angle_array
from flightcore.scenarios import make_trajectory
from sitl.config import Home
from sitl.simulator_server import LoopbackPort, SimulatedVehicle, SimulatorApiServer, start_state
from tools.templates import render

HOME = Home()
HOME_T = (HOME.lat_deg, HOME.lon_deg, HOME.alt_amsl_m)
TRACK_AXES = ("x", "y", "z", "psi")
REPO = Path(__file__).resolve().parents[2]


@dataclass
class HilFlight:
    client: dict  # flightcore.hil.HilLog arrays
    truth: dict  # sitl.simulator_server.TruthLog arrays
    wall_s: float
    sim_s: float
    autopilot_counters: dict
    server_counters: dict
    settle_s: float = 0.0

    @property
    def realtime_factor(self) -> float:
        return self.sim_s / self.wall_s if self.wall_s > 0 else math.nan


SETTLE_S = 5.0  # on the ground, idling, before the trajectory starts (SettledTrajectory)


def _vehicle(airframe: Airframe, trajectory: str, seed: int, plant: str, settle_s: float) -> SimulatedVehicle:
    return SimulatedVehicle(
        airframe,
        plant=plant,
        seed=seed,
        frame=LocalFrame(*HOME_T),
        initial_state=start_state(airframe, trajectory, settle_s == 0.0),
        record=True,
    )


def fly(
    airframe: Airframe | str,
    trajectory: str,
    duration_s: float,
    *,
    transport: str = "tcp",
    controller: str = "fuzzy-stsmc",
    estimator: str = "ekf",
    seed: int = 0,
    plant: str = "full",
    settle_s: float = SETTLE_S,
) -> HilFlight:
    """One HIL flight of a trajectory (from t = settle_s), over TCP (server thread + client
    here) or in-process (`LoopbackPort`). duration_s: the trajectory's."""
    af = load_airframe(airframe) if isinstance(airframe, str) else airframe
    vehicle = _vehicle(af, trajectory, seed, plant, settle_s)
    hv = build_hil_vehicle(
        af,
        controller=controller,
        estimator=estimator,
        home=HOME_T,
        trajectory=make_trajectory(trajectory, duration_s),
        settle_s=settle_s,
    )
    duration_s = duration_s + settle_s
    server = thread = None
    port: SimulatorPort
    if transport == "tcp":
        from mavlink_bridge.edges import simulator_client

        server = SimulatorApiServer(vehicle, port=0, free_run=False, speed=None)
        thread = threading.Thread(target=server.serve, kwargs={"duration_s": duration_s + 1.0}, daemon=True)
        thread.start()
        port = simulator_client(f"tcp:127.0.0.1:{server.address[1]}", LocalFrame(*HOME_T))
    elif transport == "loopback":
        port = LoopbackPort(vehicle)
    else:
        raise ValueError(f"transport must be 'tcp' or 'loopback', got {transport!r}")
    wall0 = time.perf_counter()
    run_hil(port, hv.autopilot, duration_s=duration_s, on_step=hv.log.record)
    wall = time.perf_counter() - wall0
    if server is not None:
        # The autopilot's last reply steps the simulator once more: wait for that step before the
        # link closes, so the truth log never depends on which thread gets there first.
        deadline = time.monotonic() + 5.0
        while server.counters.lockstep_steps < hv.autopilot.counters.replies and time.monotonic() < deadline:
            time.sleep(0.001)
    port.close()
    if server is not None and thread is not None:
        server.stop()
        thread.join(5.0)
        server.close()
    assert vehicle.log is not None  # built with record=True
    return HilFlight(
        hv.log.arrays(),
        vehicle.log.arrays(),
        wall,
        hv.autopilot.t_s,
        hv.autopilot.counters.as_dict(),
        server.counters.as_dict() if server is not None else {},
        settle_s,
    )


def tracking(f: HilFlight) -> dict[str, np.ndarray]:
    """Truth and reference at every answered sample (joined on time_usec): t, error (N, 4)."""
    idx = {int(t): i for i, t in enumerate(f.truth["time_us"])}
    rows = [(i, idx[int(t)]) for i, t in enumerate(f.client["time_us"]) if int(t) in idx]
    ci = np.array([r[0] for r in rows])
    ti = np.array([r[1] for r in rows])
    ref = f.client["ref_position"][ci]
    ok = np.all(np.isfinite(ref), axis=1)
    ci, ti, ref = ci[ok], ti[ok], ref[ok]
    pos = f.truth["position"][ti]
    psi_err = wrap_angle_array(f.truth["euler"][ti, 2] - f.client["ref_yaw"][ci])
    err = np.column_stack([pos - ref, psi_err])
    # trajectory time (ITAE weights time from the trajectory's start)
    return {"t": f.client["t"][ci] - f.settle_s, "error": err, "position": pos, "reference": ref}


def itae_by_axis(f: HilFlight) -> dict[str, float]:
    tr = tracking(f)
    values = itae(tr["t"], tr["error"])
    return {a: float(v) for a, v in zip(TRACK_AXES, np.atleast_1d(values))}


def spiral_study(duration_s: float = 30.0, seed: int = 0) -> dict:
    tcp = fly("thesis", "spiral-cylinder", duration_s, transport="tcp", seed=seed)
    loop = fly("thesis", "spiral-cylinder", duration_s, transport="loopback", seed=seed)
    a, b = itae_by_axis(tcp), itae_by_axis(loop)
    rows = [
        {
            "axis": ax,
            "itae_tcp": a[ax],
            "itae_in_process": b[ax],
            "ratio": a[ax] / b[ax] if b[ax] > 0 else math.nan,
            "within_10pct": abs(a[ax] / b[ax] - 1.0) <= 0.10 if b[ax] > 0 else False,
        }
        for ax in TRACK_AXES
    ]
    return {
        "rows": rows,
        "tcp": tcp,
        "loopback": loop,
        "tcp_counters": tcp.autopilot_counters,
        "server_counters": tcp.server_counters,
        "realtime_factor_tcp": tcp.realtime_factor,
    }


IRIS_CASES = (("fuzzy-stsmc", "truth"), ("pid", "ekf"), ("stsmc", "ekf"), ("fuzzy-stsmc", "ekf"))


def iris_hover_study(duration_s: float = 20.0, seed: int = 0, cases=IRIS_CASES) -> dict:
    """Hover at 5 m on the iris airframe over TCP (it starts there, rotors at hover speed): the
    collective command the controller settles at, against the one the thrust curve implies."""
    af = load_airframe("gazebo-classic-iris")
    m, g = af.mass_kg, af.gravity_m_s2
    # Gazebo-classic's motor model, computed independently of flightcore.airframe
    implied = (math.sqrt(m * g / 4.0 / 5.84e-6) - 100.0) / 1000.0
    rows = []
    for controller, estimator in cases:
        f = fly(
            af,
            "hover",
            duration_s,
            transport="tcp",
            seed=seed,
            controller=controller,
            estimator=estimator,
            settle_s=0.0,
        )
        t, u = f.client["t"], f.client["controls"]
        w = (t >= duration_s / 2.0) & np.all(np.isfinite(u), axis=1)
        thrust = np.vectorize(af.motor.thrust_n)(u[w]).mean(axis=1)
        u_eq = float(np.median([af.motor.u_from_thrust(x) for x in thrust]))  # collective
        tr = tracking(f)
        tail = tr["t"] >= duration_s / 2.0
        rows.append(
            {
                "controller": controller,
                "estimator": estimator,
                "hover_u_collective": u_eq,
                "implied_by_curve": implied,
                "relative_error": u_eq / implied - 1.0,
                "within_2pct": abs(u_eq / implied - 1.0) <= 0.02,
                "u_std_per_rotor": float(u[w].std(axis=0).mean()),
                "position_rms_m": float(np.sqrt(np.mean(tr["error"][tail, :3] ** 2))),
            }
        )
    return {"airframe": af.name, "airframe_hover_command": af.hover_command, "rows": rows}


def _digest(d: dict) -> str:
    h = hashlib.sha256()
    for k in sorted(d):
        h.update(k.encode())
        h.update(np.ascontiguousarray(d[k]).tobytes())
    return h.hexdigest()[:16]


def determinism_study(duration_s: float = 10.0, seed: int = 3) -> dict:
    a = fly("thesis", "spiral-cylinder", duration_s, transport="tcp", seed=seed)
    b = fly("thesis", "spiral-cylinder", duration_s, transport="tcp", seed=seed)
    same_client = all(np.array_equal(a.client[k], b.client[k], equal_nan=True) for k in a.client)
    same_truth = all(np.array_equal(a.truth[k], b.truth[k]) for k in a.truth)
    return {
        "seed": seed,
        "duration_s": duration_s,
        "client_log_identical": same_client,
        "truth_log_identical": same_truth,
        "client_digest": [_digest(a.client), _digest(b.client)],
        "truth_digest": [_digest(a.truth), _digest(b.truth)],
    }


def spiral_figure(study: dict, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from flightcore.plots import save_figure

    tcp, loop = tracking(study["tcp"]), tracking(study["loopback"])
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for i, label in enumerate(("x", "y", "z")):
        axes[0].plot(tcp["t"], tcp["error"][:, i], color=f"C{i}", label=f"{label} over TCP")
        axes[0].plot(
            loop["t"], loop["error"][:, i], "--", color=f"C{i}", alpha=0.7, label=f"{label} in-process"
        )
    axes[0].set_ylabel("position error (m)")
    axes[0].legend(ncol=3, fontsize=8)
    axes[1].plot(tcp["t"], np.degrees(tcp["error"][:, 3]), label="psi over TCP")
    axes[1].plot(loop["t"], np.degrees(loop["error"][:, 3]), "--", label="psi in-process")
    axes[1].set_ylabel("yaw error (deg)")
    axes[1].set_xlabel("t (s)")
    axes[1].legend(fontsize=8)
    return save_figure(fig, path, "Spiral cylinder, fuzzy-stsmc on the EKF: HIL over TCP vs in-process")


def _table(rows: list[dict]) -> str:
    from tabulate import tabulate

    return tabulate(rows, headers="keys", tablefmt="github", floatfmt=".4g")


def to_markdown(result: dict[str, Any], figure_name: str) -> str:
    """docs/hil_results.md from `result` (as `main` builds it and docs/hil_results.json saves it);
    the prose lives in docs/templates/hil_results.md."""
    return render(
        "hil_results.md",
        spiral_table=_table(result["spiral_itae"]),
        tcp_counters=result["spiral_counters_tcp"],
        figure_name=figure_name,
        hover_command=result["iris_hover"]["airframe_hover_command"],
        hover_table=_table(result["iris_hover"]["rows"]),
        determinism_table=_table([result["determinism"]]),
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m tools.reports.hil_study", description=__doc__.split("\n\n")[0]
    )
    ap.add_argument(
        "--write-docs",
        action="store_true",
        help="write docs/hil_results.md, docs/hil_results.json, docs/figures/hil_spiral.png",
    )
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)

    def say(m: str) -> None:
        print(m, file=sys.stderr, flush=True)

    say("spiral cylinder, 30 s, over TCP and in-process ...")
    spiral = spiral_study()
    say("iris hover, 20 s ...")
    hover = iris_hover_study()
    say("determinism, two 10 s flights, seed 3 ...")
    det = determinism_study()
    result = {
        "spiral_itae": spiral["rows"],
        "spiral_counters_tcp": spiral["tcp_counters"],
        "spiral_server_counters": spiral["server_counters"],
        "iris_hover": hover,
        "determinism": det,
    }
    if args.json:
        print(json.dumps(result, indent=2, default=float))
    else:
        print("Spiral cylinder ITAE (fuzzy-stsmc, EKF, full plant):\n" + _table(spiral["rows"]))
        print("\nIris hover (collective command at hover, median over 10-20 s):\n" + _table(hover["rows"]))
        print("\nDeterminism:\n" + _table([dict(det)]))
    if args.write_docs:
        docs = REPO / "docs"
        (docs / "hil_results.json").write_text(json.dumps(result, indent=2, default=float) + "\n")
        fig = spiral_figure(spiral, docs / "figures" / "hil_spiral.png")
        md = to_markdown(result, fig.name)
        (docs / "hil_results.md").write_text(md)
        say(f"wrote docs/hil_results.md, docs/hil_results.json, {fig}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
