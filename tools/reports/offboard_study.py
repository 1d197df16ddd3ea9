"""Offboard study: the numbers and figures of docs/offboard.md.

    python -m tools.reports.offboard_study [--quick]

1. Offboard flights: `flightcore.offboard` (the companion's position loop, SET_ATTITUDE_TARGET at
   100 Hz) against the in-process `sitl run` vehicle (`sitl.offboard_link`: EKF on simulated
   sensors, the bridge's decoder, the vehicle's attitude loop alone), for the spiral cylinder and
   the square survey: RMS and max position error per axis, setpoint rate, hover-throttle estimate.
2. Delay margin of the split cascade (lockstep, true state): the position loop at 50 / 100 Hz,
   its setpoint reaching the attitude loop 0-40 ms late, per controller: why the link's latency
   matters more for fuzzy-stsmc than for stsmc.

Writes docs/offboard.md (from docs/templates/offboard.md), docs/figures/offboard_spiral.png and
docs/figures/offboard_delay.png, and prints the tables.
"""

from __future__ import annotations

import argparse
import collections
import math
import sys
import time
from pathlib import Path

import numpy as np
from tabulate import tabulate

from flightcore.control.attitude_target import AttitudeSetpoint
from flightcore.control.registry import make_controller
from flightcore.loop import simulate
from flightcore.offboard import OffboardResult, OffboardSession
from flightcore.params import VehicleParams
from flightcore.plots import save_figure
from flightcore.ports import load_plant_class
from flightcore.scenarios import make_trajectory
from flightcore.trajectory import SpiralCylinder
from sitl.offboard_link import InProcessAutopilotLink

ROOT = Path(__file__).resolve().parents[2]
DOC = Path("docs/offboard.md")
FIG_SPIRAL = Path("docs/figures/offboard_spiral.png")
FIG_DELAY = Path("docs/figures/offboard_delay.png")
CONTROLLERS = ("fuzzy-stsmc", "stsmc", "pid")
FLIGHTS = (("spiral-cylinder", 8.0), ("square", 30.0))
DELAYS_S = (0.0, 0.01, 0.02, 0.04)
RATES_HZ = (50.0, 100.0)


def fly_offboard(controller: str, trajectory: str, duration_s: float, seed: int = 1) -> OffboardResult:
    link = InProcessAutopilotLink(estimator="ekf", seed=seed)
    with OffboardSession(link, make_controller(controller, VehicleParams())) as s:
        s.start()
        return s.fly(make_trajectory(trajectory, duration_s), duration_s)


class DelayedSplit:
    """A lockstep controller made of the two halves: `companion.position_loop` at `rate_hz` on the
    true state, its setpoint reaching `vehicle.attitude_loop` `delay_s` later (the link)."""

    def __init__(self, companion, vehicle, rate_hz: float, delay_s: float) -> None:
        self.companion, self.vehicle = companion, vehicle
        self.period, self.delay_s = 1.0 / rate_hz, delay_s
        self._queue: collections.deque = collections.deque()
        self._next = 0.0
        self._sp: AttitudeSetpoint | None = None

    def __getattr__(self, name):
        return getattr(self.vehicle, name)

    def reset(self, state=None) -> None:
        self.companion.reset(state)
        self.vehicle.reset(state)

    def update(self, ref, state, t_s):
        if t_s + 1e-9 >= self._next:
            self._next += self.period
            self._queue.append((t_s + self.delay_s, self.companion.position_loop(ref, state, t_s)))
        while self._queue and self._queue[0][0] <= t_s + 1e-9:
            self._sp = self._queue.popleft()[1]
        if self._sp is None:  # before the first setpoint arrives: where the first one points
            self._sp = self._queue[0][1]
        return self.vehicle.attitude_loop(self._sp, state, t_s)


def delay_margin(controllers=("fuzzy-stsmc", "stsmc"), duration_s: float = 8.0) -> list[dict]:
    p = VehicleParams()
    plant_cls = load_plant_class("thesis")
    rows = []
    for name in controllers:
        for rate in RATES_HZ:
            for d in DELAYS_S:
                ctrl = DelayedSplit(make_controller(name, p), make_controller("stsmc", p), rate, d)
                log = simulate(plant_cls(p), ctrl, SpiralCylinder(duration_s))
                e = log.ref_position - log.position
                rms = np.sqrt(np.mean(e**2, axis=0))
                rows.append(
                    {
                        "controller": name,
                        "rate_hz": rate,
                        "delay_ms": d * 1000.0,
                        "rms_x_m": float(rms[0]),
                        "rms_y_m": float(rms[1]),
                        "rms_z_m": float(rms[2]),
                    }
                )
    return rows


def plot_spiral(result: OffboardResult, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4.2))
    r, p = result.reference_m, result.position_m
    a.plot(r[:, 0] - r[0, 0], r[:, 1] - r[0, 1], "k--", label="reference")
    a.plot(p[:, 0] - r[0, 0], p[:, 1] - r[0, 1], "C0", label="autopilot estimate")
    a.set_xlabel("x east (m)")
    a.set_ylabel("y north (m)")
    a.set_aspect("equal")
    a.legend()
    t = result.t_s - result.t_s[0]
    err = np.linalg.norm(r - p, axis=1)
    b.plot(t, err, "C3")
    b.set_xlabel("t (s)")
    b.set_ylabel("|position error| (m)")
    b.grid(True, alpha=0.3)
    save_figure(fig, path, "fuzzy-stsmc offboard (SET_ATTITUDE_TARGET, 100 Hz) on sitl run: spiral cylinder")


def plot_delay(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    for name, style in (("fuzzy-stsmc", "-"), ("stsmc", "--")):
        for rate, color in zip(RATES_HZ, ("C0", "C1")):
            pts = [
                (r["delay_ms"], math.hypot(r["rms_x_m"], r["rms_y_m"]))
                for r in rows
                if r["controller"] == name and r["rate_hz"] == rate
            ]
            if pts:
                ax.plot(*zip(*pts), style, color=color, marker="o", label=f"{name}, {rate:.0f} Hz")
    ax.set_yscale("log")
    ax.set_xlabel("setpoint delay (ms)")
    ax.set_ylabel("horizontal RMS error (m)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    save_figure(fig, path, "Split cascade, spiral cylinder 8 s: position loop rate and link delay")


def _flight_table(flights: dict) -> str:
    rows = []
    for (ctrl, traj), r in flights.items():
        tr = r.tracking()
        rows.append(
            [
                ctrl,
                traj,
                f"{r.flown_s:.1f}",
                f"{r.setpoint_rate_hz:.0f}",
                *(f"{tr[a]['rms_m']:.3f}" for a in "xyz"),
                f"{max(tr[a]['max_abs_m'] for a in 'xyz'):.3f}",
                f"{r.hover_throttle:.3f} / {r.hover_throttle_estimate:.3f}",
                r.end_mode,
            ]
        )
    return tabulate(
        rows,
        headers=[
            "controller",
            "trajectory",
            "flown s",
            "setpoints Hz",
            "RMS x m",
            "RMS y m",
            "RMS z m",
            "max abs m",
            "hover thr. true / est.",
            "end",
        ],
        tablefmt="github",
    )


def _delay_table(rows: list[dict]) -> str:
    table = [
        [
            r["controller"],
            f"{r['rate_hz']:.0f}",
            f"{r['delay_ms']:.0f}",
            f"{r['rms_x_m']:.3f}",
            f"{r['rms_y_m']:.3f}",
            f"{r['rms_z_m']:.3f}",
        ]
        for r in rows
    ]
    return tabulate(
        table,
        headers=["position loop", "rate Hz", "delay ms", "RMS x m", "RMS y m", "RMS z m"],
        tablefmt="github",
    )


def delay_summary(rows: list[dict], factor: float = 2.0) -> str:
    """One sentence from the delay sweep: per position loop and rate, the largest delay measured
    at which the horizontal RMS error stays within `factor` times its undelayed value."""
    parts = []
    for name in ("fuzzy-stsmc", "stsmc"):
        per_rate = []
        for rate in RATES_HZ:
            pts = sorted(
                (r["delay_ms"], math.hypot(r["rms_x_m"], r["rms_y_m"]))
                for r in rows
                if r["controller"] == name and r["rate_hz"] == rate
            )
            if not pts or pts[0][0] != 0.0:
                continue
            base, ok = pts[0][1], 0.0
            for d, e in pts:
                if e > factor * base:
                    break
                ok = d
            per_rate.append(f"{ok:.0f} ms at {rate:.0f} Hz")
        if per_rate:
            parts.append(f"{name} up to {' and '.join(per_rate)}")
    if not parts:
        return ""
    return (
        f"Measured: the horizontal RMS error stays within {factor:g}x its undelayed value for "
        f"{'; '.join(parts)} (of the delays swept, {', '.join(f'{d * 1e3:.0f}' for d in DELAYS_S)} ms)."
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m tools.reports.offboard_study", description=__doc__.splitlines()[0]
    )
    ap.add_argument("--quick", action="store_true", help="fuzzy-stsmc only, no delay sweep (a smoke run)")
    ap.add_argument("--root", type=Path, default=ROOT, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    t0 = time.monotonic()
    controllers = ("fuzzy-stsmc",) if a.quick else CONTROLLERS
    flights = {}
    for ctrl in controllers:
        for traj, dur in FLIGHTS:
            print(f"offboard flight: {ctrl}, {traj} {dur:.0f} s ...", file=sys.stderr, flush=True)
            flights[(ctrl, traj)] = fly_offboard(ctrl, traj, dur)
    ft = _flight_table(flights)
    print(ft)
    rows = [] if a.quick else delay_margin()
    dt = _delay_table(rows) if rows else ""
    if dt:
        print(dt)
    if a.quick:
        return 0
    plot_spiral(flights[("fuzzy-stsmc", "spiral-cylinder")], a.root / FIG_SPIRAL)
    plot_delay(rows, a.root / FIG_DELAY)
    from tools.templates import render

    figs = {
        "fig_spiral": FIG_SPIRAL.relative_to("docs").as_posix(),
        "fig_delay": FIG_DELAY.relative_to("docs").as_posix(),
    }
    (a.root / DOC).write_text(
        render(
            "offboard.md",
            flight_table=ft,
            delay_table=dt,
            delay_summary=delay_summary(rows),
            seconds=time.monotonic() - t0,
            **figs,
        )
    )
    print(f"wrote {DOC}, {FIG_SPIRAL}, {FIG_DELAY} ({time.monotonic() - t0:.0f} s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
