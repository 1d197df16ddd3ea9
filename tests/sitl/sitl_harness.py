"""Helpers for the SITL integration tests: free ports, a `sitl run` subprocess, client connects.

Every vehicle here binds 127.0.0.1 only, on ports the OS picked, so tests run in parallel
(pytest-xdist) without colliding with each other or with a real PX4 SITL on the default ports.
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

from flightcore.api.ready_line import ReadyLine, parse_ready_line
from sitl.missions import mission_items

__all__ = [
    "REPO",
    "TEST_CONTROLLER",
    "RawGcs",
    "SitlProcess",
    "fly_square_mission",
    "free_udp_port",
    "home_frame",
    "mavsdk_system",
    "mission_items",
    "pymavlink_connection",
    "square_latlon",
    "wait_for",
]

REPO = Path(__file__).resolve().parents[2]


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that was free a moment ago (the OS picks it)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for(
    predicate: Callable[[], object], timeout_s: float, interval_s: float = 0.05, what: str = "condition"
) -> object:
    """Poll `predicate` until it returns something truthy; raise TimeoutError naming `what`."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise TimeoutError(f"timed out after {timeout_s:g} s waiting for {what}")
        time.sleep(interval_s)


class SitlProcess:
    """`python -m sitl.cli run ...` as a child process, with its stderr collected line by line.

    The vehicle's links bind free ports (0) and send to `gcs_port` / `api_port`, which the test's
    clients bind (the PX4 SITL pattern: clients listen, the vehicle pushes).
    """

    def __init__(
        self,
        *extra_args: str,
        speed: float = 1.0,
        gcs_port: int | None = None,
        api_port: int | None = None,
        env: dict | None = None,
    ) -> None:
        self.gcs_port = gcs_port or free_udp_port()
        self.api_port = api_port or free_udp_port()
        self.args = [
            sys.executable,
            "-m",
            "sitl.cli",
            "run",
            "--gcs-port",
            str(self.gcs_port),
            "--api-port",
            str(self.api_port),
            "--gcs-bind-port",
            "0",
            "--api-bind-port",
            "0",
            "--speed",
            str(speed),
            *extra_args,
        ]
        self.lines: list[str] = []
        self.ready: ReadyLine | None = None
        self._lock = threading.Lock()
        self._env = {**os.environ, "PYTHONUNBUFFERED": "1", **(env or {})}
        self.proc: subprocess.Popen | None = None

    # -- lifecycle ------------------------------------------------------------------------------
    def start(self, ready_timeout_s: float = 60.0) -> SitlProcess:
        self.proc = subprocess.Popen(
            self.args,
            cwd=REPO,
            env=self._env,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        threading.Thread(target=self._reader, daemon=True).start()
        try:
            wait_for(
                lambda: self.ready or self.proc.poll() is not None, ready_timeout_s, what="sitl ready line"
            )
        except TimeoutError:
            self.stop()
            raise
        if self.ready is None:
            raise RuntimeError(
                f"sitl exited with {self.proc.returncode} before it was ready:\n{self.output()}"
            )
        return self

    def _reader(self) -> None:
        assert self.proc is not None and self.proc.stdout is not None
        for line in self.proc.stdout:
            with self._lock:
                self.lines.append(line.rstrip("\n"))
            if self.ready is None:
                self.ready = parse_ready_line(line)

    @property
    def gcs_vehicle_port(self) -> int:
        assert self.ready is not None
        assert self.ready.gcs_local is not None
        return self.ready.gcs_local[1]

    @property
    def api_vehicle_port(self) -> int:
        assert self.ready is not None
        assert self.ready.api_local is not None
        return self.ready.api_local[1]

    def output(self) -> str:
        with self._lock:
            return "\n".join(self.lines)

    def grep(self, pattern: str) -> list[str]:
        rx = re.compile(pattern)
        with self._lock:
            return [line for line in self.lines if rx.search(line)]

    def stop(self, sig: int = signal.SIGINT, timeout_s: float = 20.0) -> int:
        """Send `sig` (clean shutdown) and wait; kill if it does not exit in time."""
        if self.proc is None:
            return 0
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
                raise RuntimeError(
                    f"sitl did not exit within {timeout_s} s of signal {sig}:\n{self.output()}"
                ) from None
        return self.proc.returncode

    def __enter__(self) -> SitlProcess:
        return self.start()

    def __exit__(self, exc_type, *exc) -> None:
        if exc_type is not None:  # shown by pytest with the failure
            print("--- sitl output (last 40 lines) ---\n" + "\n".join(self.lines[-40:]))
        if self.proc is not None and self.proc.poll() is None:
            self.stop()


@contextlib.contextmanager
def mavsdk_system(port: int, timeout_s: float = 20.0) -> Iterator[tuple[object, object]]:
    """A MAVSDK 4 (native binding) ground station bound to udpin://127.0.0.1:port and its first
    autopilot, or TimeoutError. Yields (mavsdk, system); destroys MAVSDK afterwards."""
    from mavsdk import ComponentType, Configuration, ConnectionResult, Mavsdk

    mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    try:
        result = mavsdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        if result != ConnectionResult.SUCCESS:
            raise RuntimeError(f"MAVSDK could not bind udpin://127.0.0.1:{port}: {result!r}")
        system = mavsdk.first_autopilot(timeout_s)
        if system is None:
            raise TimeoutError(f"MAVSDK saw no autopilot on udpin://127.0.0.1:{port} within {timeout_s} s")
        yield mavsdk, system
    finally:
        mavsdk.destroy()


def pymavlink_connection(
    port: int, timeout_s: float = 10.0, source_system: int = 255, source_component: int = 190
):
    """pymavlink `udpin:` on 127.0.0.1:port, after the first vehicle heartbeat."""
    os.environ.setdefault("MAVLINK20", "1")
    from pymavlink import mavutil

    conn = mavutil.mavlink_connection(
        f"udpin:127.0.0.1:{port}",
        source_system=source_system,
        source_component=source_component,
        dialect="common",
    )
    hb = conn.wait_heartbeat(timeout=timeout_s)
    if hb is None:
        conn.close()
        raise TimeoutError(f"no vehicle heartbeat on udpin:127.0.0.1:{port} within {timeout_s} s")
    return conn


def horizontal_distance_m(a: Sequence[float], b: Sequence[float]) -> float:
    return math.hypot(a[0] - b[0], a[1] - b[1])


def home_frame():
    """The default home (thesis field) as a local ENU frame."""
    from flightcore.commander.geo import LocalFrame
    from sitl.config import Home

    h = Home()
    return LocalFrame(h.lat_deg, h.lon_deg, h.alt_amsl_m)


def square_latlon(
    side_m: float, corners: Sequence[tuple[float, float]] | None = None
) -> list[tuple[float, float]]:
    """Lat/lon of a square's corners (east, north metres from home), flown N, NE, E, home."""
    frame = home_frame()
    pts = corners or [(0.0, side_m), (side_m, side_m), (side_m, 0.0), (0.0, 0.0)]
    out = []
    for e, n in pts:
        lat, lon, _ = frame.to_geodetic((e, n, 0.0))
        out.append((lat, lon))
    return out


TEST_CONTROLLER = "stsmc"  # the integration tests fly the STSMC (fuzzy-stsmc has its own tests)


class RawGcs:
    """A pymavlink ground station (255/190) on udpin:127.0.0.1:port: a receive thread keeps every
    message, a heartbeat thread beats at 1 Hz of *simulated* time (pass the vehicle's `speed`;
    a 1 Hz wall-clock beat at --speed 5 would look like a dying link), and `beating` = False
    simulates a lost GCS link."""

    def __init__(
        self,
        port: int,
        timeout_s: float = 20.0,
        source_system: int = 255,
        source_component: int = 190,
        speed: float = 1.0,
    ) -> None:
        self.heartbeat_period_s = 1.0 / speed if speed > 0 else 0.05
        self.conn = pymavlink_connection(port, timeout_s, source_system, source_component)
        from pymavlink import mavutil

        self.mavlink = mavutil.mavlink
        self.messages: list = []
        self.vehicle_time_ms = 0  # the newest time_boot_ms heard from the vehicle
        self.last_beat_vehicle_ms = 0  # ... when our last heartbeat left
        self._cond = threading.Condition()
        self.beating = True
        self._running = True
        self._threads = [
            threading.Thread(target=self._rx, daemon=True),
            threading.Thread(target=self._beat, daemon=True),
        ]
        for t in self._threads:
            t.start()

    # -- threads --------------------------------------------------------------------------------
    def _rx(self) -> None:
        while self._running:
            try:
                msg = self.conn.recv_match(blocking=True, timeout=0.1)
            except Exception:  # socket closed under us at shutdown
                if not self._running:
                    return
                continue
            if msg is None or msg.get_type() == "BAD_DATA":
                continue
            with self._cond:
                self.messages.append(msg)
                t_ms = getattr(msg, "time_boot_ms", None)
                if t_ms is not None and msg.get_srcSystem() == 1:
                    self.vehicle_time_ms = t_ms
                self._cond.notify_all()

    def _beat(self) -> None:
        m = self.mavlink
        while self._running:
            if self.beating:
                self.conn.mav.heartbeat_send(
                    m.MAV_TYPE_GCS, m.MAV_AUTOPILOT_INVALID, 0, 0, m.MAV_STATE_ACTIVE
                )
                self.last_beat_vehicle_ms = self.vehicle_time_ms
            time.sleep(self.heartbeat_period_s)

    def close(self) -> None:
        self._running = False
        for t in self._threads:
            t.join(2.0)
        self.conn.close()

    def __enter__(self) -> RawGcs:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- receiving --------------------------------------------------------------------------------
    def mark(self) -> int:
        with self._cond:
            return len(self.messages)

    def wait(
        self,
        mtype: str,
        cond: Callable[[object], bool] = lambda m: True,
        timeout_s: float = 10.0,
        since: int | None = None,
    ) -> object:
        """The first message of `mtype` (from system 1) after `since` satisfying `cond`."""
        deadline = time.monotonic() + timeout_s
        i = self.mark() if since is None else since
        with self._cond:
            while True:
                while i < len(self.messages):
                    msg = self.messages[i]
                    i += 1
                    if msg.get_type() == mtype and msg.get_srcSystem() == 1 and cond(msg):
                        return msg
                left = deadline - time.monotonic()
                if left <= 0:
                    raise TimeoutError(f"no {mtype} matching the condition within {timeout_s} s")
                self._cond.wait(left)

    def all(self, mtype: str, since: int = 0) -> list:
        with self._cond:
            return [m for m in self.messages[since:] if m.get_type() == mtype]

    def statustexts(self, since: int = 0) -> list[tuple[int, str]]:
        """(severity, text) of every STATUSTEXT since `since`, MAVLink 2 chunks (same id)
        joined back together."""
        out: list[tuple[int, str]] = []
        open_ids: dict[int, int] = {}
        for m in self.all("STATUSTEXT", since):
            if m.get_srcSystem() != 1:
                continue
            sid = getattr(m, "id", 0)
            if sid and sid in open_ids:
                i = open_ids[sid]
                out[i] = (out[i][0], out[i][1] + m.text)
            else:
                out.append((m.severity, m.text))
                if sid:
                    open_ids[sid] = len(out) - 1
        return out

    def wait_text(self, needle: str, timeout_s: float = 10.0, since: int = 0) -> tuple[int, str]:
        """The first (severity, text) STATUSTEXT containing `needle` (case-insensitive)."""
        deadline = time.monotonic() + timeout_s
        while True:
            for sev, text in self.statustexts(since):
                if needle.lower() in text.lower():
                    return sev, text
            if time.monotonic() > deadline:
                raise TimeoutError(
                    f"no STATUSTEXT containing {needle!r} within {timeout_s} s; "
                    f"got {[t for _, t in self.statustexts(since)]}"
                )
            time.sleep(0.05)

    def wait_armable(self, timeout_s: float = 30.0):
        """Wait for SYS_STATUS to report the pre-arm checks passing (EKF converged, home set), as
        QGC's "Ready to fly" does; returns that SYS_STATUS."""
        prearm = self.mavlink.MAV_SYS_STATUS_PREARM_CHECK
        self.wait("HOME_POSITION", timeout_s=timeout_s, since=0)
        return self.wait(
            "SYS_STATUS", lambda s: s.onboard_control_sensors_health & prearm, timeout_s, since=0
        )

    def heartbeat(self, timeout_s: float = 5.0):
        return self.wait("HEARTBEAT", lambda m: m.get_srcComponent() == 1, timeout_s)

    # -- sending ---------------------------------------------------------------------------------
    def command(self, command: int, *params: float, timeout_s: float = 3.0, retries: int = 3) -> int:
        """COMMAND_LONG to 1/1 (retried like MAVSDK); returns the COMMAND_ACK result."""
        p = list(params) + [0.0] * (7 - len(params))
        for _ in range(retries):
            since = self.mark()
            self.conn.mav.command_long_send(1, 1, command, 0, *p)
            try:
                ack = self.wait("COMMAND_ACK", lambda m: m.command == command, timeout_s, since)
                return ack.result
            except TimeoutError:
                continue
        raise TimeoutError(f"no COMMAND_ACK for command {command}")

    def set_mode(self, main: int, sub: int = 0) -> int:
        return self.command(self.mavlink.MAV_CMD_DO_SET_MODE, 1, main, sub)

    def param_set(self, name: str, value: float, ptype: int | None = None, timeout_s: float = 5.0):
        """PARAM_SET with PX4's byte-wise INT32 encoding; returns the echoed PARAM_VALUE."""
        import struct

        m = self.mavlink
        ptype = m.MAV_PARAM_TYPE_REAL32 if ptype is None else ptype
        wire = (
            value
            if ptype == m.MAV_PARAM_TYPE_REAL32
            else struct.unpack("<f", struct.pack("<i", int(value)))[0]
        )
        since = self.mark()
        self.conn.mav.param_set_send(1, 1, name.encode(), wire, ptype)
        return self.wait("PARAM_VALUE", lambda v: v.param_id == name, timeout_s, since)

    def upload_mission(self, items: list, timeout_s: float = 10.0) -> int:
        """MISSION_COUNT, answer each MISSION_REQUEST_INT with MISSION_ITEM_INT; returns the ACK type."""
        m = self.mavlink
        since = self.mark()
        self.conn.mav.mission_count_send(1, 1, len(items), m.MAV_MISSION_TYPE_MISSION)
        deadline = time.monotonic() + timeout_s
        i = since
        while time.monotonic() < deadline:
            msg = self.wait_any(
                ("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"),
                since=i,
                timeout_s=deadline - time.monotonic(),
            )
            i = self.messages.index(msg) + 1
            if msg.get_type() == "MISSION_ACK":
                return msg.type
            it = items[msg.seq]
            self.conn.mav.mission_item_int_send(
                1,
                1,
                msg.seq,
                it.frame,
                it.command,
                1 if msg.seq == 0 else 0,
                it.autocontinue,
                it.param1,
                it.param2,
                it.param3,
                it.param4,
                it.x,
                it.y,
                it.z,
                m.MAV_MISSION_TYPE_MISSION,
            )
        raise TimeoutError("mission upload did not finish")

    def download_mission(self, timeout_s: float = 10.0) -> list:
        m = self.mavlink
        since = self.mark()
        self.conn.mav.mission_request_list_send(1, 1, m.MAV_MISSION_TYPE_MISSION)
        count = self.wait("MISSION_COUNT", timeout_s=timeout_s, since=since).count
        out = []
        for seq in range(count):
            since = self.mark()
            self.conn.mav.mission_request_int_send(1, 1, seq, m.MAV_MISSION_TYPE_MISSION)
            out.append(self.wait("MISSION_ITEM_INT", lambda x, seq=seq: x.seq == seq, timeout_s, since))
        self.conn.mav.mission_ack_send(1, 1, m.MAV_MISSION_ACCEPTED, m.MAV_MISSION_TYPE_MISSION)
        return out

    def wait_any(self, mtypes: tuple[str, ...], since: int, timeout_s: float):
        deadline = time.monotonic() + timeout_s
        i = since
        with self._cond:
            while True:
                while i < len(self.messages):
                    msg = self.messages[i]
                    i += 1
                    if msg.get_type() in mtypes and msg.get_srcSystem() == 1:
                        return msg
                left = deadline - time.monotonic()
                if left <= 0:
                    raise TimeoutError(f"none of {mtypes} within {timeout_s} s")
                self._cond.wait(left)


def fly_square_mission(tel, action, mission, wait: Callable, alt_m: float = 5.0, side_m: float = 8.0) -> None:
    """With MAVSDK 4's Telemetry/Action/Mission: arm, take off to alt_m, fly a 4-waypoint square
    (uploaded, downloaded and compared), Return, land, disarm, and end within 1 m of home.
    wait(predicate, simulated_timeout_s, what) scales timeouts for the vehicle's speed."""
    import pytest
    from mavsdk.plugins.mission import MissionItem, MissionPlan
    from mavsdk.plugins.telemetry import FlightMode as MavsdkMode

    action.arm()
    wait(tel.armed, 5.0, "armed")
    action.takeoff()
    wait(lambda: tel.position().relative_altitude_m > alt_m - 0.3, 30.0, f"take-off to {alt_m:g} m")
    wait(lambda: tel.flight_mode() == MavsdkMode.HOLD, 10.0, "Hold after take-off")
    items = [
        MissionItem(
            latitude_deg=lat,
            longitude_deg=lon,
            relative_altitude_m=alt_m,
            speed_m_s=2.0,
            is_fly_through=False,
            acceptance_radius_m=1.0,
        )
        for lat, lon in square_latlon(side_m)
    ]
    mission.set_return_to_launch_after_mission(False)
    mission.upload_mission(MissionPlan(items))
    downloaded = mission.download_mission()
    assert len(downloaded.mission_items) == 4
    for sent, got in zip(items, downloaded.mission_items):
        assert got.latitude_deg == pytest.approx(sent.latitude_deg, abs=1e-7)
        assert got.longitude_deg == pytest.approx(sent.longitude_deg, abs=1e-7)
        assert got.relative_altitude_m == pytest.approx(alt_m)
    mission.start_mission()
    wait(lambda: tel.flight_mode() == MavsdkMode.MISSION, 5.0, "Mission mode")
    wait(mission.is_mission_finished, 90.0, "is_mission_finished")
    action.return_to_launch()
    wait(lambda: tel.flight_mode() == MavsdkMode.RETURN_TO_LAUNCH, 5.0, "RTL mode")
    wait(lambda: not tel.in_air(), 60.0, "landed after RTL")
    wait(lambda: not tel.armed(), 20.0, "auto-disarm after landing")
    home, pos = tel.home(), tel.position()
    assert (
        math.hypot(
            (pos.latitude_deg - home.latitude_deg) * 111_000,
            (pos.longitude_deg - home.longitude_deg) * 111_000 * math.cos(math.radians(home.latitude_deg)),
        )
        < 1.0
    )
