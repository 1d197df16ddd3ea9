"""A recorded sensor stream and the navigation EKF's answers to it, for the EKF speed work.

    python -m benchmarks.ekf_stream [--out tests/estimation/ekf_stream.npz] [--duration 30]

Flies the Table 6.1 survey on `sitl run`'s vehicle (fast mode, EKF, seed 0) and records every
sensor frame the estimator is given (IMU, magnetometer, barometer, GPS, and whether the
on-ground constraint was on), then what the EKF held after each: its state vector after every
5th IMU sample, the upper triangle of its covariance after every 50th, the estimate it handed
the stack, and its fused / rejected / reset counters at the end.

The stored fixture was written by this script at commit 388131f, when the filter was filterpy's
`ExtendedKalmanFilter` (predict and update in numpy), before the EKF's compiled kernels, so
tests/estimation/test_ekf_kernels.py checks today's filter against filterpy's own answers on
the same stream. Re-running it on a later commit overwrites that baseline: do it only for a
deliberate change of the filter, and say so in the commit.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from flightcore.estimation.samples import BaroSample, GpsSample, ImuSample, MagSample, SensorFrame
from flightcore.vehicle.estimator import EkfEstimator

DEFAULT_OUT = Path(__file__).resolve().parent.parent / "tests" / "estimation" / "ekf_stream.npz"
X_STRIDE = 5  # state vector after every 5th IMU sample
P_STRIDE = 50  # covariance (upper triangle) after every 50th
IU = np.triu_indices(16)


@dataclass(frozen=True)
class Call:
    """One `Estimator.observe` call that carried samples."""

    t_s: float
    frame: SensorFrame
    on_ground: bool


def encode(calls: list[Call]) -> dict[str, np.ndarray]:
    """The calls as flat arrays (column 0 of each sample table: the call's index)."""
    imu, mag, baro, gps = [], [], [], []
    for k, c in enumerate(calls):
        f = c.frame
        imu += [(k, s.t_s, s.dt_s, *s.accel_flu_m_s2, *s.gyro_flu_rad_s) for s in f.imu]
        mag += [(k, s.t_s, *s.field_flu_gauss) for s in f.mag]
        baro += [(k, s.t_s, s.pressure_pa, s.altitude_amsl_m, s.temperature_c) for s in f.baro]
        gps += [
            (k, g.t_s, g.lat_deg, g.lon_deg, g.alt_amsl_m, *g.velocity_ned_m_s, g.fix_type, g.satellites)
            + (g.eph_m, g.epv_m, g.speed_accuracy_m_s)
            for g in f.gps
        ]
    return {
        "call_t_s": np.array([c.t_s for c in calls]),
        "call_on_ground": np.array([c.on_ground for c in calls]),
        "imu": np.array(imu, dtype=float).reshape(-1, 9),
        "mag": np.array(mag, dtype=float).reshape(-1, 5),
        "baro": np.array(baro, dtype=float).reshape(-1, 5),
        "gps": np.array(gps, dtype=float).reshape(-1, 13),
    }


def decode(d: Any) -> list[Call]:
    """`encode`'s arrays back into the calls, samples as the estimator received them."""
    n = len(d["call_t_s"])
    parts: list[dict[str, list[Any]]] = [{"imu": [], "mag": [], "baro": [], "gps": []} for _ in range(n)]
    for r in d["imu"].tolist():
        parts[int(r[0])]["imu"].append(ImuSample(r[1], r[2], (r[3], r[4], r[5]), (r[6], r[7], r[8])))
    for r in d["mag"].tolist():
        parts[int(r[0])]["mag"].append(MagSample(r[1], (r[2], r[3], r[4])))
    for r in d["baro"].tolist():
        parts[int(r[0])]["baro"].append(BaroSample(r[1], r[2], r[3], r[4]))
    for r in d["gps"].tolist():
        parts[int(r[0])]["gps"].append(
            GpsSample(r[1], r[2], r[3], r[4], (r[5], r[6], r[7]), int(r[8]), int(r[9]), r[10], r[11], r[12])
        )
    return [
        Call(
            float(t),
            SensorFrame(tuple(p["imu"]), tuple(p["gps"]), tuple(p["baro"]), tuple(p["mag"])),
            bool(g),
        )
        for t, g, p in zip(d["call_t_s"].tolist(), d["call_on_ground"].tolist(), parts)
    ]


def replay(calls: list[Call], estimator: Any) -> dict[str, np.ndarray]:
    """Feed the calls to an `EkfEstimator`; what its filter held along the way."""
    ekf = estimator.ekf
    xs, ps, states = [], [], []
    n_imu = 0
    for c in calls:
        estimator.observe(c.t_s, c.frame, None, c.on_ground)
        if c.frame.imu:
            n_imu += 1
            if n_imu % X_STRIDE == 0:
                xs.append(np.array(ekf.x_vector, dtype=float))
                s = estimator.state(c.t_s, (0.0, 0.0, 0.0, 0.0))
                states.append(
                    (*s.position_m, *s.velocity_m_s, *s.euler_rad, *s.euler_rate_rad_s, *s.body_rate_rad_s)
                )
            if n_imu % P_STRIDE == 0:
                ps.append(np.array(ekf.covariance, dtype=float)[IU])
    counters = [
        *(ekf.fused[k] for k in ("gps", "baro", "mag", "imu", "ground")),
        *(ekf.rejected[k] for k in ("gps", "baro", "mag", "imu")),
        *(ekf.resets[k] for k in ("gps", "baro")),
    ]
    return {
        "x": np.array(xs),
        "p_upper": np.array(ps),
        "state": np.array(states),
        "counters": np.array(counters, dtype=np.int64),
    }


def record(duration_s: float, seed: int = 0) -> tuple[list[Call], tuple[float, float, float], np.ndarray]:
    """The sensor frames the EKF of `sitl run` is given over the first `duration_s` of the
    survey, the vehicle's home (lat, lon, alt: the EKF's local frame) and the live filter's
    last state (for main's check that the stream is what the filter saw)."""
    from sitl.app import VehicleApp
    from sitl.config import AppConfig
    from sitl.missions import thesis_survey_mission

    app = VehicleApp(AppConfig(speed=0.0, network=False, estimator="ekf", seed=seed), status_stream=None)
    calls: list[Call] = []
    inner = app.stack.estimator
    if not isinstance(inner, EkfEstimator):
        raise RuntimeError(f"sitl run built a {type(inner).__name__}, not the EKF")

    class Recorder:
        name = inner.name

        def observe(self, t_s: float, sensors: SensorFrame | None, truth: Any, on_ground: bool) -> None:
            if sensors is not None and (sensors.imu or sensors.mag or sensors.baro or sensors.gps):
                calls.append(
                    Call(t_s, SensorFrame(sensors.imu, sensors.gps, sensors.baro, sensors.mag), on_ground)
                )
            inner.observe(t_s, sensors, truth, on_ground)

        def state(self, t_s: float, rotor_speed_rad_s: Any) -> Any:
            return inner.state(t_s, rotor_speed_rad_s)

        def healthy(self, t_s: float) -> bool:
            return bool(inner.healthy(t_s))

    app.stack.estimator = Recorder()
    f = app.commander.frame
    with app:
        app.run_until(2.0)
        app.commander.set_mission(thesis_survey_mission(app.commander.frame))
        if app.commander.start_mission().result != 0:
            raise RuntimeError("mission refused")
        app.run_until(duration_s)
    return calls, (f.home_lat_deg, f.home_lon_deg, f.home_alt_m), np.array(inner.ekf.x_vector)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.ekf_stream", description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT)
    ap.add_argument("--duration", type=float, default=30.0, help="simulated seconds (default 30)")
    args = ap.parse_args(argv)
    from flightcore.commander.geo import LocalFrame

    calls, home, live = record(args.duration)
    est = EkfEstimator(LocalFrame(*home))
    answers = replay(decode(encode(calls)), est)
    if not np.array_equal(live, np.array(est.ekf.x_vector)):  # the stream must be what the EKF saw
        raise SystemExit("replaying the recorded stream does not reproduce the live filter's state")
    arrays: dict[str, Any] = {"home": np.array(home), **encode(calls), **answers}
    np.savez_compressed(args.out, **arrays)
    print(
        f"{args.out}: {len(calls)} calls, {len(answers['x'])} states, {len(answers['p_upper'])} covariances"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
