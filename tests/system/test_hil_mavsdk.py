"""MAVSDK flies a mission on `flightcore hil` through its API link while the physics lives in
`sitl serve --simulator-api` (two processes, TCP lockstep between them): arm, take off, four
waypoints, Return, land, disarm, exactly as on `sitl run` (test_mavsdk.py)."""

from __future__ import annotations

import os
import socket
import subprocess
import sys

import pytest

from tests.sitl.sitl_harness import (
    REPO,
    TEST_CONTROLLER,
    SitlProcess,
    fly_square_mission,
    mavsdk_system,
    wait_for,
)

pytest.importorskip("mavsdk")
# after importorskip, so that a missing MAVSDK skips these tests instead of failing them
from mavsdk.plugins.action import Action
from mavsdk.plugins.mission import Mission
from mavsdk.plugins.telemetry import Telemetry

SPEED = 3.0
ALT_M = 5.0


def _free_tcp_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class HilProcess(SitlProcess):
    """`python -m flightcore.cli hil ...` (its ready line has sitl run's shape)."""

    def __init__(self, sim_port: int, *extra: str) -> None:
        super().__init__()
        self.args = [
            sys.executable,
            "-m",
            "flightcore.cli",
            "hil",
            "--connect",
            f"tcp:127.0.0.1:{sim_port}",
            "--gcs-port",
            str(self.gcs_port),
            "--api-port",
            str(self.api_port),
            "--gcs-bind-port",
            "0",
            "--api-bind-port",
            "0",
            *extra,
        ]
        self._env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(REPO), os.environ.get("PYTHONPATH")]))


def _wait(pred, timeout_s, what):
    return wait_for(pred, timeout_s / SPEED + 10.0, 0.05, what)


@pytest.mark.slow
def test_mavsdk_mission_on_flightcore_hil():
    sim_port = _free_tcp_port()
    sim = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "sitl.cli",
            "serve",
            "--simulator-api",
            "--port",
            str(sim_port),
            "--speed",
            str(SPEED),
            "--seed",
            "3",
            "--quiet",
        ],
        cwd=REPO,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        with HilProcess(sim_port, "--controller", TEST_CONTROLLER) as hil:
            assert hil.ready.program == "flightcore hil" and hil.ready.system_id == 1
            with mavsdk_system(hil.api_port, timeout_s=20.0) as (_, system):
                tel, action, mission = Telemetry(system), Action(system), Mission(system)
                _wait(tel.health_all_ok, 30.0, "telemetry.health_all_ok")
                action.set_takeoff_altitude(ALT_M)
                action.set_return_to_launch_altitude(ALT_M)
                fly_square_mission(tel, action, mission, _wait, ALT_M)
            assert hil.stop() == 0
            assert hil.grep(r"rejected 0 ")  # no sample was refused on the way
    finally:
        sim.terminate()
        sim.wait(10)
