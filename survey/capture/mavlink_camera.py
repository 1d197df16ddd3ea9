"""`--camera mavlink`: a Camera Protocol v2 camera component on the vehicle's link (a MAVLink camera
manager, a camera with MAVLink built in, or the SITL's camera).

`configure` asks for CAMERA_INFORMATION (REQUEST_MESSAGE 259) and takes the camera's identity from
it; `trigger` sends MAV_CMD_IMAGE_START_CAPTURE (p3 count 1, p4 sequence) and waits for the
CAMERA_IMAGE_CAPTURED of the next `image_index`; a missing index is re-requested with
REQUEST_MESSAGE(263, index) (mavlink-devguide services/camera.md). `fetch` downloads `file_url`
(http/https), copies a local path, and refuses an empty one (the camera keeps the file: fetch it
after landing). The backend shares the capture process's MAVLink connection: the process feeds it
every message (`on_mavlink`) and gives it a sender (`attach`).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

from survey.camera import custom_camera
from survey.capture.port import (
    HERO9_WIDE_IDENTITY,
    CameraError,
    CameraIdentity,
    CameraStatus,
    Shot,
    write_atomically,
)

REQUEST_MESSAGE = 512
IMAGE_START_CAPTURE = 2000
CAMERA_INFORMATION = 259
CAMERA_IMAGE_CAPTURED = 263


class MavlinkCamera:
    def __init__(self, component_id: int = 100, target_system: int = 1, timeout_s: float = 5.0) -> None:
        self.component_id = component_id
        self.target_system = target_system
        self.timeout_s = timeout_s
        self.identity: CameraIdentity = HERO9_WIDE_IDENTITY
        self._send: Callable | None = None
        self._cv = threading.Condition()
        self._images: dict[int, object] = {}
        self._acks: list[tuple[int, int]] = []
        self._info = None
        self.next_index: int | None = None
        self.re_requests = 0

    # -- wiring to the capture process ---------------------------------------------------------------
    def attach(self, send: Callable[[Callable], None]) -> None:
        """`send(fn)`: fn(mav) is called with the process's pymavlink MAVLink object."""
        self._send = send

    def on_mavlink(self, msg) -> None:
        if msg.get_srcComponent() != self.component_id:
            return
        t = msg.get_type()
        with self._cv:
            if t == "CAMERA_IMAGE_CAPTURED":
                self._images[int(msg.image_index)] = msg
            elif t == "CAMERA_INFORMATION":
                self._info = msg
            elif t == "COMMAND_ACK":
                self._acks.append((int(msg.command), int(msg.result)))
            else:
                return
            self._cv.notify_all()

    def _command(self, command: int, *params: float) -> None:
        if self._send is None:
            raise CameraError("mavlink camera: not attached to a MAVLink connection")
        p = [float(v) for v in params] + [0.0] * (7 - len(params))
        self._send(lambda mav: mav.command_long_send(self.target_system, self.component_id, command, 0, *p))

    def _wait(self, cond: Callable[[], object], what: str, timeout_s: float | None = None):
        deadline = time.monotonic() + (timeout_s or self.timeout_s)
        with self._cv:
            while True:
                got = cond()
                if got:
                    return got
                left = deadline - time.monotonic()
                if left <= 0:
                    raise CameraError(
                        f"mavlink camera {self.component_id}: no {what} within "
                        f"{timeout_s or self.timeout_s:g} s"
                    )
                self._cv.wait(min(left, 0.1))

    # -- the port ------------------------------------------------------------------------------------------
    def configure(self) -> None:
        for _ in range(3):  # QGC retries the information request up to 3 times
            self._command(REQUEST_MESSAGE, CAMERA_INFORMATION)
            try:
                info = self._wait(lambda: self._info, "CAMERA_INFORMATION", 2.0)
                break
            except CameraError:
                continue
        else:
            raise CameraError(
                f"mavlink camera {self.component_id}: no CAMERA_INFORMATION after 3 requests "
                f"(is a camera component on this link?)"
            )
        vendor = bytes(info.vendor_name).rstrip(b"\0").decode("ascii", "replace")
        model = bytes(info.model_name).rstrip(b"\0").decode("ascii", "replace")
        if info.sensor_size_h > 0 and info.focal_length > 0 and info.resolution_h > 0:
            geom = custom_camera(
                info.sensor_size_h,
                info.sensor_size_v,
                info.focal_length,
                info.resolution_h,
                info.resolution_v,
                name=f"{vendor} {model}",
            )
        else:
            geom = self.identity.geometry
        self.identity = replace(
            self.identity,
            vendor=vendor,
            model=model,
            serial="",
            firmware=str(info.firmware_version),
            lens="",
            geometry=geom,
        )

    def trigger(self, seq: int) -> Shot:
        with self._cv:
            index = (
                self.next_index
                if self.next_index is not None
                else (max(self._images) + 1 if self._images else 0)
            )
            self._acks.clear()
        t0 = time.monotonic()
        self._command(IMAGE_START_CAPTURE, 0, 0, 1, seq + 1)
        ack = self._wait(
            lambda: next((a for a in self._acks if a[0] == IMAGE_START_CAPTURE), None),
            "COMMAND_ACK for IMAGE_START_CAPTURE",
        )
        t_ack = time.monotonic()
        if ack[1] != 0:
            raise CameraError(f"mavlink camera refused IMAGE_START_CAPTURE: MAV_RESULT {ack[1]}")
        try:
            msg = self._wait(lambda: self._images.get(index), f"CAMERA_IMAGE_CAPTURED {index}")
        except CameraError:
            self.re_requests += 1  # lost on the link: ask for that index again
            self._command(REQUEST_MESSAGE, CAMERA_IMAGE_CAPTURED, index)
            msg = self._wait(lambda: self._images.get(index), f"CAMERA_IMAGE_CAPTURED {index} (re-requested)")
        self.next_index = index + 1
        if msg.capture_result != 1:
            raise CameraError(
                f"mavlink camera: image {index} failed (capture_result {msg.capture_result})", retryable=False
            )
        url = (
            bytes(msg.file_url).rstrip(b"\0").decode("ascii", "replace")
            if not isinstance(msg.file_url, str)
            else msg.file_url.rstrip("\0")
        )
        return Shot(
            seq,
            url or f"image-{index}",
            None,
            t0,
            t_ack,
            time.monotonic(),
            (f"COMMAND_LONG {IMAGE_START_CAPTURE} -> comp {self.component_id}",),
            {
                "image_index": index,
                "camera_time_utc_us": int(msg.time_utc),
                "camera_lat": msg.lat / 1e7,
                "camera_lon": msg.lon / 1e7,
            },
        )

    def fetch(self, shot: Shot, dest: Path) -> Path:
        url = shot.camera_file
        if url.startswith(("http://", "https://")):
            import httpx

            try:
                r = httpx.get(url, timeout=30.0)
            except httpx.HTTPError as exc:
                raise CameraError(f"mavlink camera: download of {url} failed: {exc}") from exc
            if r.status_code != 200:
                raise CameraError(
                    f"mavlink camera: {url}: HTTP {r.status_code}", retryable=r.status_code != 404
                )
            length = r.headers.get("content-length")
            return write_atomically(
                Path(dest), r.content, int(length) if length and length.isdigit() else None
            )
        src = Path(url.removeprefix("file://"))
        if url and src.is_file():  # a camera manager on this computer writes its photos locally
            return write_atomically(Path(dest), src.read_bytes())
        raise CameraError(
            f"mavlink camera: image {shot.extra.get('image_index')} has no file URL the companion "
            f"can read ({url!r}): the photo stays on the camera",
            retryable=False,
        )

    def status(self) -> CameraStatus:
        return CameraStatus(
            ready=self._info is not None, detail=f"MAVLink camera component {self.component_id}"
        )

    def close(self) -> None:
        pass
