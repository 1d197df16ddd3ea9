"""Estimator accuracy and cost on synthetic flights: `python -m tools.reports.estimator_report [--json]`.

The flights are smooth, physically consistent true states (Euler rates and body rates agree
through eq. 3.3), sampled at the IMU rate by `sitl.sensors` and fused by the flight stack's EKF
(`flightcore.vehicle.FlightStack` with `EkfEstimator`, never armed: `NoGuidance`), the same
object `sitl run` flies on. The table gives RMS errors after the first 6 s
(alignment and climb) and the EKF's cost in microseconds of CPU time (process time, so other
load on the machine inflates it less) per second of flight (median
over `--repeat` runs). Targets (issue 4): < 0.5 m horizontal, < 0.3 m vertical, < 2 deg attitude.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator
from typing import cast

import numpy as np

from flightcore.commander.geo import LocalFrame
from flightcore.estimation.ekf import EkfConfig, NavigationEkf
from flightcore.params import VehicleParams
from flightcore.rotations import body_rates, wrap_angle_array
from flightcore.types import VehicleState
from flightcore.vehicle import EkfEstimator, FlightStack, NoGuidance
from sitl.sensors import SensorConfig, SensorSuite

FRAME = LocalFrame(10.4232523, 37.8881862, 2450.0)


def hover(t: float) -> VehicleState:
    """On the ground 2 s, then hovering at 5 m with small attitude wobble (gusty hover).

    The wobble starts at zero phase so the true attitude is continuous at lift-off (a jump here
    would be charged to the filter as tilt error)."""
    if t < 2.0:
        return VehicleState(t, (0.0, 0.0, 0.0), (0.0,) * 3, (0.0, 0.0, 0.3), (0.0,) * 3, (0.0,) * 3)
    tt = t - 2.0
    z, vz = 5.0 * (1 - math.exp(-tt / 2)), 2.5 * math.exp(-tt / 2)
    e = (0.03 * math.sin(1.3 * tt), 0.03 * math.sin(0.9 * tt), 0.3)
    de = (0.039 * math.cos(1.3 * tt), 0.027 * math.cos(0.9 * tt), 0.0)
    return VehicleState(t, (0.0, 0.0, z), (0.0, 0.0, vz), e, de, body_rates(e[0], e[1], de))


def circle(speed_m_s: float = 2.0, radius_m: float = 10.0):
    def f(t: float) -> VehicleState:
        if t < 2.0:
            return VehicleState(t, (0.0,) * 3, (0.0,) * 3, (0.0, 0.0, 0.3), (0.0,) * 3, (0.0,) * 3)
        tt = t - 2.0
        w = speed_m_s / radius_m
        ramp = min(1.0, tt / 5.0)  # accelerate over 5 s (angle = w (tt^2/10) then w (tt - 2.5))
        ang = w * (tt * tt / 10.0 if tt < 5.0 else tt - 2.5)
        dang = w * ramp
        x, y = radius_m * math.sin(ang), radius_m * (1 - math.cos(ang))
        vx, vy = radius_m * dang * math.cos(ang), radius_m * dang * math.sin(ang)
        z, vz = 5.0 * (1 - math.exp(-tt / 2)), 2.5 * math.exp(-tt / 2)
        # bank into the turn like a real quad would, plus yaw following the path
        phi, th = -0.2 * ramp + 0.02 * math.sin(2 * tt), 0.05 * math.sin(0.5 * tt)
        dphi = -0.2 * (1 / 5.0 if tt < 5.0 else 0.0) + 0.04 * math.cos(2 * tt)
        dth = 0.025 * math.cos(0.5 * tt)
        psi, dpsi = 0.3 + ang, dang
        e, de = (phi, th, psi), (dphi, dth, dpsi)
        return VehicleState(t, (x, y, z), (vx, vy, vz), e, de, body_rates(phi, th, de))

    return f


class Replay:
    """A prescribed flight replayed through the simulated sensors into a flight stack that only
    estimates (EKF, never armed): the one loop behind `record`, so `fly` (RMS errors, cost) and
    `trace` (the time series docs/estimation.md plots) are the same flight."""

    def __init__(self, preset: str = "px4-sitl", seed: int = 2, config: EkfConfig = EkfConfig()) -> None:
        self.sensors = SensorSuite(SensorConfig.preset(preset), FRAME, seed=seed)
        # NoGuidance has nothing to do: its tick (which asks the EKF for its health) once a second
        # keeps the measured cost the filter's own.
        self.stack = FlightStack(
            None, EkfEstimator(FRAME, config), NoGuidance(), params=VehicleParams(), guidance_rate_hz=1.0
        )

    @property
    def ekf(self) -> NavigationEkf:
        return cast(EkfEstimator, self.stack.estimator).ekf  # built with one in __init__

    def run(
        self, truth: Callable[[float], VehicleState], seconds: float, dt_s: float = 0.004
    ) -> Iterator[tuple[float, VehicleState, float]]:
        """(t, true state, CPU seconds the stack's step took) for t = dt_s, 2 dt_s, ... seconds;
        the estimate is `self.stack.estimate`."""
        step, sample = self.stack.step, self.sensors.sample
        for k in range(1, int(round(seconds / dt_s)) + 1):
            t = k * dt_s
            s = truth(t)
            frame = sample(s)
            t0 = time.process_time()
            step(t, frame)
            yield t, s, time.process_time() - t0


def record(
    replay: Replay,
    truth: Callable[[float], VehicleState],
    seconds: float,
    dt_s: float = 0.004,
    every: int = 1,
    aligned_only: bool = True,
) -> dict[str, np.ndarray]:
    """Run `replay` on `truth` and keep every `every`-th sample of the true and estimated state and
    biases (`aligned_only`: from the EKF's alignment on, before which the estimate is only its
    prior); "cpu_s" is the stack's CPU time over the whole flight, every step counted."""
    sensors, ekf, stack = replay.sensors, replay.ekf, replay.stack
    cols: dict[str, list] = {
        k: [] for k in ("t", "p", "p_est", "v", "v_est", "e", "e_est", "ba", "ba_est", "bg", "bg_est")
    }
    cpu_s = 0.0
    for k, (t, s, dt_cpu) in enumerate(replay.run(truth, seconds, dt_s), start=1):
        cpu_s += dt_cpu
        if k % every or (aligned_only and not ekf.aligned):
            continue
        est = stack.estimate
        if est is None:  # the stack has not estimated yet: nothing to compare
            continue
        for key, val in (
            ("t", t),
            ("p", s.position_m),
            ("p_est", est.position_m),
            ("v", s.velocity_m_s),
            ("v_est", est.velocity_m_s),
            ("e", s.euler_rad),
            ("e_est", est.euler_rad),
            ("ba", sensors.accel_bias),
            ("ba_est", ekf.accel_bias),
            ("bg", sensors.gyro_bias),
            ("bg_est", ekf.gyro_bias),
        ):
            cols[key].append(val)
    out = {k: np.asarray(v, dtype=float) for k, v in cols.items()}
    out["cpu_s"] = np.asarray(cpu_s)
    return out


def trace(
    truth: Callable[[float], VehicleState],
    seconds: float,
    preset: str = "px4-sitl",
    seed: int = 2,
    config: EkfConfig = EkfConfig(),
    dt_s: float = 0.004,
    every: int = 1,
) -> dict[str, np.ndarray]:
    """The time series of one flight from the EKF's alignment on (`record` on a fresh `Replay`)."""
    return record(Replay(preset, seed, config), truth, seconds, dt_s, every)


def errors(tr: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The estimate's errors per sample: horizontal distance and vertical offset (m), tilt (roll and
    pitch combined) and yaw (deg, wrapped to (-180, 180]), velocity (m/s)."""
    dp = tr["p_est"] - tr["p"]
    de = wrap_angle_array(tr["e_est"] - tr["e"])
    return {
        "h_m": np.hypot(dp[:, 0], dp[:, 1]),
        "v_m": dp[:, 2],
        "tilt_deg": np.degrees(np.hypot(de[:, 0], de[:, 1])),
        "yaw_deg": np.degrees(de[:, 2]),
        "vel_m_s": np.linalg.norm(tr["v_est"] - tr["v"], axis=1),
    }


def rms(tr: dict[str, np.ndarray], skip_s: float = 6.0) -> dict[str, float]:
    """RMS of each error from `skip_s` on (alignment and climb excluded)."""
    keep = tr["t"] >= skip_s
    return {k: float(np.sqrt(np.mean(v[keep] ** 2))) for k, v in errors(tr).items()}


def fly(
    truth,
    seconds: float,
    preset: str = "px4-sitl",
    seed: int = 2,
    config: EkfConfig = EkfConfig(),
    dt_s: float = 0.004,
    skip_s: float = 6.0,
) -> dict:
    """Replay `truth` through sensors + EKF; RMS errors after `skip_s` and the EKF cost."""
    replay = Replay(preset, seed, config)
    tr = record(replay, truth, seconds, dt_s, aligned_only=False)
    r: dict = rms(tr, skip_s)
    r.update(us_per_s=float(tr["cpu_s"]) / seconds * 1e6, ekf=replay.ekf, sensors=replay.sensors)
    return r


SCENARIOS = {"hover": hover, "circle 2 m/s": circle(2.0), "circle 5 m/s": circle(5.0, 15.0)}


def measure(
    seconds: float = 40.0,
    presets: tuple[str, ...] = ("px4-sitl", "px4-sitl-biased"),
    repeat: int = 3,
    seed: int = 2,
    progress: bool = True,
) -> list[dict]:
    from tqdm import tqdm

    rows = []
    jobs = [(p, n) for p in presets for n in SCENARIOS]
    for preset, name in tqdm(jobs, desc="EKF flights", disable=not progress):
        runs = [fly(SCENARIOS[name], seconds, preset=preset, seed=seed) for _ in range(repeat)]
        r = runs[0]
        rows.append(
            {
                "sensors": preset,
                "flight": name,
                "horizontal_rms_m": float(r["h_m"]),
                "vertical_rms_m": float(abs(r["v_m"])),
                "tilt_rms_deg": float(r["tilt_deg"]),
                "yaw_rms_deg": float(abs(r["yaw_deg"])),
                "velocity_rms_m_s": float(r["vel_m_s"]),
                "ekf_us_per_s_flight": float(np.median([x["us_per_s"] for x in runs])),
            }
        )
    return rows


def main(argv: list[str] | None = None) -> int:
    import argparse
    import json

    from tabulate import tabulate

    ap = argparse.ArgumentParser(
        prog="python -m tools.reports.estimator_report", description=__doc__.splitlines()[0]
    )
    ap.add_argument("--seconds", type=float, default=40.0, help="length of each flight (s)")
    ap.add_argument("--repeat", type=int, default=3, help="runs per flight for the cost median")
    ap.add_argument("--seed", type=int, default=2)
    ap.add_argument("--json", action="store_true", help="print JSON instead of a table")
    a = ap.parse_args(argv)
    if a.seconds <= 8.0 or a.repeat < 1:
        ap.error("--seconds must be > 8 and --repeat >= 1")
    rows = measure(a.seconds, repeat=a.repeat, seed=a.seed, progress=not a.json)
    if a.json:
        print(json.dumps(rows, indent=2))
    else:
        print(
            tabulate(
                [
                    [
                        r["sensors"],
                        r["flight"],
                        r["horizontal_rms_m"],
                        r["vertical_rms_m"],
                        r["tilt_rms_deg"],
                        r["yaw_rms_deg"],
                        r["velocity_rms_m_s"],
                        r["ekf_us_per_s_flight"],
                    ]
                    for r in rows
                ],
                headers=[
                    "sensors",
                    "flight",
                    "horiz. RMS (m)",
                    "vert. RMS (m)",
                    "tilt RMS (deg)",
                    "yaw RMS (deg)",
                    "vel. RMS (m/s)",
                    "EKF us / s of flight",
                ],
                floatfmt=("", "", ".3f", ".3f", ".2f", ".2f", ".3f", ".0f"),
            )
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
