"""Lockstep determinism: the same seed gives the same flight log at any --speed, and the 200 s
thesis survey flown at --speed 10 over MAVLink is the same flight as the lockstep reference. How
fast sitl run flies it is `make bench`'s measurement (benchmarks/sitl_run.py), not these tests'."""

from __future__ import annotations

import numpy as np
import pytest

from flightcore.api.vehicle import FlightMode
from sitl.app import VehicleApp
from sitl.config import AppConfig
from sitl.flight_log import load_flight_log, tracking_error
from sitl.missions import square_mission, thesis_survey_mission

from .sitl_harness import TEST_CONTROLLER, RawGcs, SitlProcess, free_udp_port, home_frame

START_S = 3.0


def _flight(
    speed: float,
    seed: int,
    duration_s: float,
    mission,
    network: bool = True,
    controller: str = TEST_CONTROLLER,
    wind: bool = True,
    start_s: float = START_S,
    stop_at_s: float | None = None,
) -> tuple[VehicleApp, dict]:
    from sitl.config import WindConfig

    cfg = AppConfig(
        speed=speed,
        seed=seed,
        controller=controller,
        network=network,
        gcs_port=free_udp_port(),
        api_port=free_udp_port(),
        gcs_bind_port=0,
        api_bind_port=0,
        status_interval_s=0.0,
        wind=WindConfig(2.0, 270.0, 0.5) if wind else WindConfig(),
    )
    app = VehicleApp(cfg, status_stream=None, record=True)
    with app:
        app.run_until(start_s)
        app.commander.set_mission(mission(app.commander.frame))
        assert app.commander.start_mission().result == 0
        if stop_at_s is None:
            app.run_until(start_s + duration_s, until=lambda: not app.commander.armed)
        else:
            app.run_until(stop_at_s + 0.001)
    return app, app.log_arrays()


def test_same_seed_same_log_at_different_speeds():
    def square(frame):
        return square_mission(frame, 6.0)

    _, fast = _flight(0.0, seed=4, duration_s=12.0, mission=square)  # as fast as possible
    _, paced = _flight(4.0, seed=4, duration_s=12.0, mission=square)  # paced at 4x wall time
    _, other = _flight(0.0, seed=5, duration_s=12.0, mission=square)  # another seed
    assert fast["t"].shape == paced["t"].shape and len(fast["t"]) == round((START_S + 12.0) * 100)
    for k in fast:
        numeric = fast[k].dtype.kind in "fc"
        assert np.array_equal(fast[k], paced[k], equal_nan=numeric), f"{k} differs between speeds"
    # The comparison can fail: another seed (sensor noise, gusts) gives another flight.
    assert not np.array_equal(fast["est_position"], other["est_position"])
    assert np.nanmax(np.abs(fast["position"] - other["position"])) < 0.5  # ... on the same track


@pytest.mark.slow
def test_survey_mission_at_speed_10_over_mavlink(tmp_path):
    """The thesis survey (Table 6.1, ~210 s with take-off and landing) over MAVLink at --speed 10,
    then the same mission in-process, started on the tick the MAVLink start command took effect:
    with the same seed the two flights must be the same flight, sample for sample."""
    log_path = tmp_path / "speed10.npz"
    with (
        SitlProcess("--controller", TEST_CONTROLLER, "--seed", "2", "--log", str(log_path), speed=10.0) as v,
        RawGcs(v.gcs_port, speed=10.0) as gcs,
    ):
        m = gcs.mavlink
        gcs.wait_armable()
        items = thesis_survey_mission(home_frame())
        assert gcs.upload_mission(items) == m.MAV_MISSION_ACCEPTED
        assert gcs.command(m.MAV_CMD_MISSION_START, 0, len(items) - 1) == m.MAV_RESULT_ACCEPTED
        gcs.wait("HEARTBEAT", lambda h: h.get_srcComponent() == 1 and h.base_mode & 128, 5.0)
        gcs.wait("HEARTBEAT", lambda h: h.get_srcComponent() == 1 and not h.base_mode & 128, 420.0)
        assert v.stop() == 0
    log = load_flight_log(log_path)
    armed, t = log["armed"], log["t"]
    flight_s = t[armed][-1] - t[armed][0]
    assert flight_s > 200.0

    # The lockstep reference: no network, as fast as possible, mission started on the tick the
    # command was served (the MAVLink poll runs before the commander within a tick). The log is
    # taken every 10 ms, so that tick is known to 10 ms: try each candidate tick.
    t_armed = float(t[np.argmax(armed)])

    def reference(start_s: float, stop_at_s: float) -> dict:
        return _flight(
            0.0,
            seed=2,
            duration_s=0.0,
            mission=thesis_survey_mission,
            network=False,
            wind=False,
            start_s=start_s,
            stop_at_s=stop_at_s,
        )[1]

    def prefix_gap(start_s: float) -> float:  # the first 15 s after arming, cheap to fly
        ref = reference(start_s, t_armed + 15.0)
        n = len(ref["t"])
        return float(np.abs(log["position"][:n] - ref["position"][:n]).max())

    candidates = [round(t_armed - 0.009 + k * 0.001, 3) for k in range(10)]
    gaps = {}
    for c in candidates:
        gaps[c] = prefix_gap(c)
        if gaps[c] == 0.0:
            break
    start_s = min(gaps, key=gaps.get)
    ref = reference(start_s, float(t[-1]))
    n = min(len(t), len(ref["t"]))
    dev = np.linalg.norm(log["position"][:n] - ref["position"][:n], axis=1)
    err10 = tracking_error(log, FlightMode.AUTO_MISSION)
    err_ref = tracking_error(ref, FlightMode.AUTO_MISSION)
    print(
        f"mission started at tick t={start_s:.3f} s; lockstep reference vs --speed 10 over MAVLink: "
        f"max position difference {dev.max():.3g} m over {n} samples; mission error rms "
        f"{err10.rms_m:.3f} m (reference {err_ref.rms_m:.3f} m)"
    )
    for k in ("position", "velocity", "euler", "u", "est_position", "ref_position"):
        assert np.array_equal(log[k][:n], ref[k][:n], equal_nan=True), f"{k} differs from the lockstep run"
