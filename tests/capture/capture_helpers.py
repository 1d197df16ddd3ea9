"""Helpers for the capture tests: a scripted autopilot on loopback, a capture service in a thread,
a small plan on disk."""

from __future__ import annotations

import contextlib
import math
import os
import socket
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

# before the import: pymavlink reads MAVLINK20 when it is imported
os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil

M = mavutil.mavlink
REPO = Path(__file__).resolve().parents[2]
M_PER_DEG = 111_320.0


def free_port(kind: int = socket.SOCK_DGRAM) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def write_plan(folder: Path, field: str = "24x24m") -> tuple[Path, object]:
    from survey.export import write_bundle
    from survey.field import parse_field
    from survey.plan import make_plan, thesis_preset_options

    plan = make_plan(parse_field(field), thesis_preset_options(spacing_m=12.0, photo_spacing_m=12.0))
    write_bundle(plan, folder)
    return folder / "plan.geojson", plan


class FakeAutopilot:
    """PX4-like onboard link: HEARTBEAT, GLOBAL_POSITION_INT + ATTITUDE + HIL_STATE_QUATERNION at 50 Hz,
    SYSTEM_TIME, HOME_POSITION, TIMESYNC answers; CAMERA_TRIGGER on `trigger()`. The vehicle flies
    North at `speed_m_s` from (lat0, lon0) at `alt_m`; `true_offset_m` shifts the estimate East of
    the truth (an estimator error the geotag inherits). `link_up = False` goes silent."""

    def __init__(
        self,
        port: int,
        lat0: float,
        lon0: float,
        alt_m: float = 5.0,
        speed_m_s: float = 2.0,
        home_alt_m: float = 500.0,
        true_offset_m: float = 0.0,
    ) -> None:
        self.conn = mavutil.mavlink_connection(
            f"udpout:127.0.0.1:{port}", source_system=1, source_component=1, dialect="common"
        )
        self.lat0, self.lon0, self.alt_m, self.speed = lat0, lon0, alt_m, speed_m_s
        self.home_alt_m = home_alt_m
        self.true_offset_m = true_offset_m
        self.t0 = time.monotonic()
        self.unix0 = time.time()
        self.link_up = True
        self.seq = 0
        self.received: list = []
        self._running = True
        self._thread = threading.Thread(target=self._run, daemon=True)

    def boot_s(self) -> float:
        return time.monotonic() - self.t0

    def true_latlon(self, t_s: float) -> tuple[float, float]:
        return self.lat0 + self.speed * t_s / M_PER_DEG, self.lon0

    def __enter__(self) -> FakeAutopilot:
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._running = False
        self._thread.join(2.0)
        self.conn.close()

    def trigger(self) -> tuple[int, float]:
        t = self.boot_s()
        seq = self.seq
        self.seq += 1
        self.conn.mav.camera_trigger_send(int(t * 1e6), seq)
        return seq, t

    def _run(self) -> None:
        last_slow = 0.0
        while self._running:
            t = self.boot_s()
            ms = int(t * 1000)
            if self.link_up:
                lat, lon = self.true_latlon(t)
                est_lon = lon + self.true_offset_m / (M_PER_DEG * math.cos(math.radians(lat)))
                alt = self.home_alt_m + self.alt_m
                try:
                    self.conn.mav.global_position_int_send(
                        ms,
                        int(lat * 1e7),
                        int(est_lon * 1e7),
                        int(alt * 1000),
                        int(self.alt_m * 1000),
                        int(self.speed * 100),
                        0,
                        0,
                        0,
                    )
                    self.conn.mav.attitude_send(ms, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
                    self.conn.mav.hil_state_quaternion_send(
                        int(t * 1e6),
                        [1.0, 0.0, 0.0, 0.0],
                        0,
                        0,
                        0,
                        int(lat * 1e7),
                        int(lon * 1e7),
                        int(alt * 1000),
                        int(self.speed * 100),
                        0,
                        0,
                        0,
                        0,
                        0,
                        0,
                        0,
                    )
                    if t - last_slow > 0.5:
                        last_slow = t
                        self.conn.mav.heartbeat_send(
                            M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_PX4, 0, 0, M.MAV_STATE_ACTIVE
                        )
                        self.conn.mav.system_time_send(int((self.unix0 + t) * 1e6), ms)
                        self.conn.mav.home_position_send(
                            int(self.lat0 * 1e7),
                            int(self.lon0 * 1e7),
                            int(self.home_alt_m * 1000),
                            0,
                            0,
                            0,
                            [1, 0, 0, 0],
                            0,
                            0,
                            0,
                        )
                except OSError:
                    pass
            while True:
                try:
                    msg = self.conn.recv_match(blocking=False)
                except OSError:
                    msg = None
                if msg is None:
                    break
                self.received.append(msg)
                if msg.get_type() == "TIMESYNC" and msg.tc1 == 0 and self.link_up:
                    self.conn.mav.timesync_send(int(self.boot_s() * 1e9), msg.ts1)
            time.sleep(0.02)


@contextlib.contextmanager
def capture_service(db: Path) -> Iterator[str]:
    """`survey serve` in a thread (blob detector, no counting worker), on a free loopback port."""
    import uvicorn

    from survey.counting.blob import BlobDetector
    from survey.service.app import ServiceConfig, create_app

    port = free_port(socket.SOCK_STREAM)
    app = create_app(ServiceConfig(db_path=db), BlobDetector(), start_worker=False)
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning"))
    th = threading.Thread(target=server.run, daemon=True)
    th.start()
    deadline = time.monotonic() + 20
    while not server.started:
        if time.monotonic() > deadline:
            raise TimeoutError("capture service did not start")
        time.sleep(0.05)
    try:
        yield f"http://127.0.0.1:{port}"
    finally:
        server.should_exit = True
        th.join(10)


def capture_cmd(
    port: int, plan: Path, out: Path, mission: str, service: str | None, *extra: str
) -> list[str]:
    args = [
        sys.executable,
        "-m",
        "survey.capture.cli",
        "--connect",
        f"udpin:127.0.0.1:{port}",
        "--camera",
        "sim",
        "--plan",
        str(plan),
        "--sim-density",
        "400",
        "--out",
        str(out),
        "--mission-id",
        mission,
        "--drain-timeout",
        "60",
        *extra,
    ]
    if service:
        args += ["--service", service]
    return args


class FakeAutopilotWithCamera(FakeAutopilot):
    """The autopilot plus a Camera Protocol v2 component 100 on the same link (as mavlink-router would
    merge them): CAMERA_INFORMATION, IMAGE_START_CAPTURE -> ACK + CAMERA_IMAGE_CAPTURED with a local
    file URL; the first image message is "lost" so the client must re-request it."""

    def __init__(self, port: int, lat0: float, lon0: float, photo_dir: Path, **kw) -> None:
        super().__init__(port, lat0, lon0, **kw)
        self.photo_dir = photo_dir
        self.images: dict[int, object] = {}
        self.dropped_first = False
        self.re_requests = 0

    def _as_camera(self, fn) -> None:
        self.conn.mav.srcComponent = 100
        try:
            fn(self.conn.mav)
        finally:
            self.conn.mav.srcComponent = 1

    def _run(self) -> None:
        orig = self.conn.recv_match

        def recv_match(*a, **kw):
            msg = orig(*a, **kw)
            if msg is not None and msg.get_type() == "COMMAND_LONG" and msg.target_component == 100:
                self._camera_command(msg)
            return msg

        self.conn.recv_match = recv_match
        super()._run()

    def _camera_command(self, msg) -> None:
        ms = int(self.boot_s() * 1000)
        if msg.command == 512 and int(msg.param1) == 259:
            self._as_camera(lambda mav: mav.command_ack_send(512, 0))
            self._as_camera(
                lambda mav: mav.camera_information_send(
                    ms,
                    b"GoPro".ljust(32, b"\0"),
                    b"HERO9 Black".ljust(32, b"\0"),
                    0x48010101,
                    2.757,
                    6.17,
                    4.55,
                    5184,
                    3888,
                    0,
                    2,
                    0,
                    b"",
                )
            )
        elif msg.command == 512 and int(msg.param1) == 263:
            self.re_requests += 1
            self._as_camera(lambda mav: mav.command_ack_send(512, 0))
            m = self.images.get(int(msg.param2))
            if m is not None:
                self._as_camera(lambda mav: mav.send(m))
        elif msg.command == 2000:
            self._as_camera(lambda mav: mav.command_ack_send(2000, 0))
            index = len(self.images)
            path = self.photo_dir / f"IMG_{index:04d}.JPG"
            from PIL import Image

            Image.new("RGB", (64, 48), (index * 20 % 255, 100, 50)).save(path, "JPEG")
            lat, lon = self.true_latlon(self.boot_s())
            m = M.MAVLink_camera_image_captured_message(
                ms,
                int((self.unix0 + self.boot_s()) * 1e6),
                0,
                int(lat * 1e7),
                int(lon * 1e7),
                505000,
                5000,
                [1, 0, 0, 0],
                index,
                1,
                str(path).encode(),
            )
            self.images[index] = m
            if not self.dropped_first:
                self.dropped_first = True  # lost on the link
                return
            self._as_camera(lambda mav: mav.send(m))
