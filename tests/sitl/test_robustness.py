"""100,000 random and mutated datagrams at both links during a mission: nothing crashes, no
exception escapes, and the vehicle tracks its mission as well as it does without them.

The vehicle runs in-process at full speed (the lockstep clock does not care), the datagrams come
over real UDP from another socket. The same mission is flown once without the flood from the
same seed and start tick: lockstep makes that the exact reference for "its normal error".
"""

from __future__ import annotations

import json
import threading
import time

import numpy as np
import pytest

from flightcore.api.vehicle import FlightMode
from sitl.app import VehicleApp
from sitl.config import AppConfig
from sitl.flight_log import tracking_error

from . import fuzz_datagrams
from .sitl_harness import TEST_CONTROLLER, free_udp_port, mission_items, square_latlon

N_DATAGRAMS = 100_000
WINDOW = 64
START_S = 5.0  # EKF converged; the mission starts at this tick in both flights


def _app(network: bool, speed: float = 0.0) -> VehicleApp:
    cfg = AppConfig(
        speed=speed,
        network=network,
        gcs_port=free_udp_port(),
        api_port=free_udp_port(),
        gcs_bind_port=0,
        api_bind_port=0,
        controller=TEST_CONTROLLER,
        seed=11,
        status_interval_s=0.0,
    )
    return VehicleApp(cfg, status_stream=None, record=True)


def _mission():
    pts = [(lat, lon, 5.0) for lat, lon in square_latlon(10.0)]
    return mission_items(pts, takeoff_alt_m=5.0, speed_m_s=2.0)


def _fly(app: VehicleApp, until_done, limit_s: float = 200.0) -> None:
    app.run_until(START_S)
    c = app.commander
    assert c.check_mission(_mission()).result == 0
    c.set_mission(_mission())
    assert c.start_mission().result == 0  # arms and switches to AUTO.MISSION
    app.run_until(limit_s, until=until_done)


def _complete(app: VehicleApp) -> bool:
    return app.commander.telemetry().mission_state == 5  # MISSION_STATE_COMPLETE


def _log_arrays(app: VehicleApp) -> dict:
    return app.log_arrays()


@pytest.mark.slow
def test_hundred_thousand_bad_datagrams_during_a_mission():
    clean = _app(network=False)
    _fly(clean, lambda: _complete(clean))
    clean_log = _log_arrays(clean)
    clean_err = tracking_error(clean_log, FlightMode.AUTO_MISSION)
    t_done = clean.now_s

    # Paced (lockstep: the log does not depend on it) so that the flood spans most of the mission.
    app = _app(network=True, speed=3.0)
    app.open()
    failure: list[BaseException] = []
    blast_done = threading.Event()

    def fly():
        try:
            # Keep flying until the flood is over, at least as long as the clean flight.
            _fly(app, lambda: blast_done.is_set() and app.now_s >= t_done, limit_s=600.0)
        except BaseException as exc:  # an exception escaping the vehicle fails the test
            failure.append(exc)

    flight = threading.Thread(target=fly, daemon=True)
    flight.start()
    while app.now_s < START_S + 1.0:
        time.sleep(0.01)
    ports = [app.server.link("gcs").local_address[1], app.server.link("api").local_address[1]]
    counters = app.server.link("gcs").counters, app.server.link("api").counters

    wall0 = time.monotonic()
    sent = 0
    dropped = 0

    def received() -> int:
        return counters[0].datagrams_in + counters[1].datagrams_in

    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for i, data in enumerate(fuzz_datagrams.datagrams(N_DATAGRAMS, seed=5)):
            s.sendto(data, ("127.0.0.1", ports[i % 2]))
            sent += 1
            if sent % WINDOW == 0:
                # Flow control: at most WINDOW datagrams in flight, so the kernel's receive
                # buffer never overflows (a drop would be the kernel's doing, not the vehicle's).
                t_wait = time.monotonic()
                while sent - dropped - received() > WINDOW and flight.is_alive():
                    if time.monotonic() - t_wait > 2.0:  # lost in the kernel after all: count it
                        dropped = sent - received()
                        break
                    time.sleep(0.0005)
    while sent - dropped - received() > 0 and flight.is_alive() and time.monotonic() - wall0 < 120.0:
        time.sleep(0.01)
    blast_s = time.monotonic() - wall0
    sim_during_blast = app.now_s
    blast_done.set()
    flight.join(300.0)
    app.close()
    assert not failure, f"exception escaped the vehicle: {failure[0]!r}"
    assert not flight.is_alive()

    c = app.link_counters()
    n_received = sum(link["datagrams_in"] for link in c["links"].values())
    bad_reasons: dict[str, int] = {}
    for link in c["links"].values():
        for k, v in link["bad_reasons"].items():
            bad_reasons[k] = bad_reasons.get(k, 0) + v
    fuzz_log = _log_arrays(app)
    fuzz_err = tracking_error(fuzz_log, FlightMode.AUTO_MISSION)
    identical = all(
        np.array_equal(clean_log[k], fuzz_log[k][: len(clean_log[k])], equal_nan=True)
        for k in ("position", "u")
    )
    report = {
        "datagrams_sent": sent,
        "datagrams_received": n_received,
        "dropped_by_kernel": dropped,
        "bad_frames": c["bad_frames"],
        "bad_reasons": bad_reasons,
        "handler_errors": c["handler_errors"],
        "good_frames": sum(link["frames_in"] for link in c["links"].values()),
        "blast_wall_s": round(blast_s, 1),
        "sim_s_at_end_of_blast": round(sim_during_blast, 1),
        "mission_error_clean": clean_err.as_dict(),
        "mission_error_fuzzed": fuzz_err.as_dict(),
        "flight_log_identical_to_clean": identical,
    }
    print("\nrobustness:", json.dumps(report, indent=1, default=float))

    assert n_received >= N_DATAGRAMS  # every datagram reached the vehicle's parser
    assert c["bad_frames"] > N_DATAGRAMS // 3  # the random third alone is (almost) all bad
    assert c["handler_errors"] == 0, c["other"]
    assert _complete(app), "the mission did not complete under the flood"
    assert app.commander.armed or app.commander.mode in (FlightMode.AUTO_LOITER, FlightMode.AUTO_LAND)
    # Its normal error: the flood may not make tracking measurably worse.
    assert fuzz_err.rms_m <= 1.2 * clean_err.rms_m + 0.02
    assert fuzz_err.max_m <= 1.2 * clean_err.max_m + 0.05
