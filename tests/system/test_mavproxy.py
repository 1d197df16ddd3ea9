"""MAVProxy 1.8 connects to `sitl run` on the GCS port and shows PX4 mode names, the parameters
and the mission. Driven through its interactive shell on a pipe (as a user would type).

Its `mode NAME` command is broken for PX4 with pymavlink 2.4.50 (docs/references.md P7.9, a client
bug), so the mode change uses MAVProxy's own workaround: `long DO_SET_MODE 1 4 2` (AUTO.TAKEOFF).
"""

from __future__ import annotations

import re
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from tests.sitl.sitl_harness import TEST_CONTROLLER, RawGcs, SitlProcess, mission_items, square_latlon

MAVPROXY = Path(sys.executable).with_name("mavproxy.py")
pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(not MAVPROXY.exists(), reason="MAVProxy is not installed in this venv"),
]


class MavproxyShell:
    def __init__(self, port: int, basedir: Path) -> None:
        self.proc = subprocess.Popen(
            [
                sys.executable,
                str(MAVPROXY),
                f"--master=udpin:127.0.0.1:{port}",
                f"--state-basedir={basedir}",
                f"--logfile={basedir / 'mav.tlog'}",
                "--default-modules=mode,param,wp,cmdlong,misc",
            ],
            cwd=basedir,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        self.out: list[str] = []
        self._lock = threading.Lock()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            with self._lock:
                self.out.append(line.rstrip("\n"))

    def text(self, since: int = 0) -> str:
        with self._lock:
            return "\n".join(self.out[since:])

    def mark(self) -> int:
        with self._lock:
            return len(self.out)

    def expect(self, pattern: str, timeout_s: float = 20.0, since: int = 0) -> re.Match:
        deadline = time.monotonic() + timeout_s
        rx = re.compile(pattern, re.M)
        while time.monotonic() < deadline:
            m = rx.search(self.text(since))
            if m:
                return m
            time.sleep(0.1)
        raise AssertionError(f"MAVProxy never printed /{pattern}/; output:\n{self.text()}")

    def send(self, line: str) -> int:
        since = self.mark()
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()
        return since

    def close(self) -> None:
        try:
            self.send("exit")
            self.proc.wait(10)
        except (OSError, subprocess.TimeoutExpired, BrokenPipeError):
            self.proc.kill()
            self.proc.wait(5)


def test_mavproxy_shows_px4_modes_parameters_and_mission(tmp_path):
    with SitlProcess("--controller", TEST_CONTROLLER, speed=2.0) as vehicle:
        with RawGcs(vehicle.api_port, speed=2.0) as api:  # someone else planned the mission (API link)
            pts = [(lat, lon, 5.0) for lat, lon in square_latlon(6.0)]
            items = mission_items(pts, takeoff_alt_m=5.0)
            assert api.upload_mission(items) == 0
        shell = MavproxyShell(vehicle.gcs_port, tmp_path)
        try:
            shell.expect(r"Detected vehicle 1:1")
            shell.expect(r"Mode LOITER")  # PX4 AUTO.LOITER, decoded with pymavlink's px4_map
            n = int(shell.expect(r"Received (\d+) parameters", 40.0).group(1))
            assert n > 40
            since = shell.send("param show MIS_TAKEOFF_ALT")
            shell.expect(r"MIS_TAKEOFF_ALT\s+2\.5\b", since=since)
            since = shell.send("param show NAV_DLL_ACT")  # INT32, byte-wise: MAVProxy decodes it for PX4
            shell.expect(r"NAV_DLL_ACT\s+0\b", since=since)
            shell.send("param set MPC_XY_CRUISE 3.5")
            for _ in range(10):  # the PARAM_VALUE echo takes a moment to come back
                since = shell.send("param show MPC_XY_CRUISE")
                try:
                    shell.expect(r"MPC_XY_CRUISE\s+3\.5\b", timeout_s=1.0, since=since)
                    break
                except AssertionError:
                    continue
            else:
                raise AssertionError(f"MPC_XY_CRUISE never read back as 3.5:\n{shell.text()}")
            since = shell.send("wp list")
            shell.expect(r"Saved 5 waypoints", since=since)
            listing = shell.text(since)
            assert len(re.findall(r"^22 6 10\.42\d+ 37\.88\d+ 5\.0+", listing, re.M)) == 1
            assert len(re.findall(r"^16 6 10\.42\d+ 37\.88\d+ 5\.0+", listing, re.M)) == 4
            since = shell.send("long DO_SET_MODE 1 4 2")
            shell.expect(r"DO_SET_MODE: ACCEPTED", since=since)
            shell.expect(r"Mode TAKEOFF", since=since)
            since = shell.send("mode")
            shell.expect(r"Available modes:.*POSCTL.*LOITER.*MISSION.*RTL.*OFFBOARD", since=since)
        finally:
            shell.close()
        assert vehicle.stop() == 0
    print("\n" + shell.text()[-1500:])
