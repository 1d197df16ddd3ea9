"""A MAVSDK ground station (the `camera` plugin) sees `survey capture` as the vehicle's camera:
`sitl run --camera none` + `survey capture --camera sim --gcs ...` (relaying like mavlink-router):
camera found with the HERO9's identity, take_photo, capture_info carrying the geotag and the file."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time

import pytest

from tests.capture.capture_helpers import REPO, free_port, write_plan
from tests.sitl.sitl_harness import SitlProcess, mavsdk_system, wait_for

mavsdk = pytest.importorskip("mavsdk")

pytestmark = pytest.mark.slow
SPEED = 3.0


def test_mavsdk_camera_plugin_finds_and_fires_the_companion(tmp_path):
    from mavsdk.plugins.action import Action
    from mavsdk.plugins.camera import Camera
    from mavsdk.plugins.telemetry import Telemetry

    plan_path, plan = write_plan(tmp_path / "plan")
    gcs_port = free_port()
    with SitlProcess("--camera", "none", speed=SPEED) as vehicle:
        env = {**os.environ, "PYTHONUNBUFFERED": "1", "PYTHONPATH": str(REPO)}
        log = tmp_path / "capture.log"
        cap = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "survey.capture.cli",
                "--connect",
                f"udpin:127.0.0.1:{vehicle.api_port}",
                "--gcs",
                f"udpout:127.0.0.1:{gcs_port}",
                "--camera",
                "sim",
                "--plan",
                str(plan_path),
                "--sim-density",
                "300",
                "--sim-frame",
                "320x240",
                "--out",
                str(tmp_path / "cap"),
                "--mission-id",
                "mavsdk",
            ],
            cwd=REPO,
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=open(log, "w"),
        )
        try:
            with mavsdk_system(gcs_port, timeout_s=30.0) as (_, system):
                tel, action, camera = Telemetry(system), Action(system), Camera(system)
                cams = wait_for(lambda: camera.camera_list().cameras, 20.0, 0.2, "camera_list")
                info = cams[0]
                assert (
                    info.component_id == 100
                    and info.vendor_name == "GoPro"
                    and info.model_name == "HERO9 Black"
                )
                assert (info.horizontal_resolution_px, info.vertical_resolution_px) == (5184, 3888)
                assert info.focal_length_mm == pytest.approx(2.757, abs=1e-3)
                got = []
                camera.subscribe_capture_info(lambda ci, *_: got.append(ci))
                wait_for(tel.health_all_ok, 30.0, 0.1, "health_all_ok")
                action.set_takeoff_altitude(5.0)
                action.arm()
                action.takeoff()
                wait_for(lambda: tel.position().relative_altitude_m > 4.7, 40.0, 0.1, "take-off to 5 m")
                pos = tel.position()
                camera.take_photo(100)
                ci = wait_for(lambda: got and got[-1], 10.0, 0.05, "capture_info")
                assert ci.is_success and ci.index == 0 and ci.file_url.endswith(".JPG")
                assert ci.position.relative_altitude_m == pytest.approx(pos.relative_altitude_m, abs=0.5)
                d = math.hypot(
                    (ci.position.latitude_deg - pos.latitude_deg) * 111_320,
                    (ci.position.longitude_deg - pos.longitude_deg) * 111_320 * math.cos(math.radians(10.4)),
                )
                assert d < 1.0
                assert abs(ci.time_utc_us / 1e6 - time.time()) < 3600  # UTC, not boot time
                action.land()
        finally:
            cap.send_signal(signal.SIGINT)
            cap.wait(60)
    text = log.read_text()
    assert "capture: #0 100GOPRO/GOPR0001.JPG" in text, text[-2000:]
