"""The survey camera as a MAVLink camera component (docs/references.md P3b "Camera").

What worked with MAVSDK [E]: a separate **component 100** on the same socket and system that
beats HEARTBEAT MAV_TYPE_CAMERA / autopilot INVALID, answers REQUEST_MESSAGE for
CAMERA_INFORMATION (259), CAMERA_SETTINGS (260), STORAGE_INFORMATION (261) and
CAMERA_CAPTURE_STATUS (262), and on IMAGE_START_CAPTURE (2000) ACKs and later sends
CAMERA_IMAGE_CAPTURED with an increasing `image_index` and `capture_result=1`. MAVSDK asks for
missed images with REQUEST_MESSAGE(263, param2=index), so captured images are kept by index.

The trigger logic (distance triggering, one-shots) is the vehicle's: camera commands go to
`VehicleBackend.camera_command`, and the vehicle reports "camera_trigger" /
"camera_image_captured" events, which the server turns into CAMERA_TRIGGER (from component 1,
as PX4's camera_trigger driver) and CAMERA_IMAGE_CAPTURED (from this component).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from mavlink_bridge.mavtypes import MAVLinkMessage

M = mavlink


@dataclass(frozen=True, slots=True)
class CameraConfig:
    """The camera's identity and optics, for CAMERA_INFORMATION. The default is the thesis's
    GoPro HERO9 Black with the Wide photo lens, as `survey.camera.GOPRO_HERO9_WIDE` models it:
    5184 x 3888 photos on a nominal 1/2.3" 6.17 x 4.55 mm sensor, f = 2316.5 px = 2.757 mm
    (gyroflow calibration; tests/capture checks the two agree). `firmware_version` packs
    HD9.01.01.72 as MAVLink's (dev << 24 | patch << 16 | minor << 8 | major): 72.01.01 -> 0x48010101."""

    vendor: str = "GoPro"
    model: str = "HERO9 Black"
    firmware_version: int = 0x48_01_01_01
    focal_length_mm: float = 2.757
    sensor_width_mm: float = 6.17
    sensor_height_mm: float = 4.55
    resolution_h_px: int = 5184
    resolution_v_px: int = 3888
    component_id: int = M.MAV_COMP_ID_CAMERA  # 100
    lens_id: int = 0
    cam_definition_uri: str = ""


def _text(s: str, n: int) -> list[int]:
    raw = s.encode("ascii", errors="replace")[:n]
    return list(raw.ljust(n, b"\0"))


def _i32(v: float) -> int:
    return 0 if v is None or not math.isfinite(v) else max(-(2**31), min(2**31 - 1, int(round(v))))


class CameraComponent:
    """Messages of the camera component; the server sends them from `config.component_id`."""

    MAX_KEPT = 10_000

    def __init__(self, config: CameraConfig | None = None) -> None:
        self.config = config or CameraConfig()
        self._captured: dict[int, object] = {}
        self.image_count = 0
        self.capturing_interval_s = 0.0

    # --- information ----------------------------------------------------------------------------
    def information(self, time_boot_ms: int) -> MAVLinkMessage:
        c = self.config
        flags = M.CAMERA_CAP_FLAGS_CAPTURE_IMAGE
        return M.MAVLink_camera_information_message(
            time_boot_ms & 0xFFFFFFFF,
            _text(c.vendor, 32),
            _text(c.model, 32),
            c.firmware_version,
            c.focal_length_mm,
            c.sensor_width_mm,
            c.sensor_height_mm,
            c.resolution_h_px,
            c.resolution_v_px,
            c.lens_id,
            flags,
            0,
            c.cam_definition_uri.encode()[:140],
            0,
            0,
        )

    def settings(self, time_boot_ms: int) -> MAVLinkMessage:
        return M.MAVLink_camera_settings_message(
            time_boot_ms & 0xFFFFFFFF, M.CAMERA_MODE_IMAGE, float("nan"), float("nan"), 0
        )

    def storage(self, time_boot_ms: int) -> MAVLinkMessage:
        # One ready storage with plenty of space (images are simulated).
        return M.MAVLink_storage_information_message(
            time_boot_ms & 0xFFFFFFFF,
            1,
            1,
            M.STORAGE_STATUS_READY,
            64_000.0,
            0.0,
            64_000.0,
            float("nan"),
            float("nan"),
            M.STORAGE_TYPE_SD,
            b"sim",
            0,
        )

    def capture_status(self, time_boot_ms: int) -> MAVLinkMessage:
        image_status = 2 if self.capturing_interval_s > 0 else 0  # 2 = interval capture in progress
        return M.MAVLink_camera_capture_status_message(
            time_boot_ms & 0xFFFFFFFF,
            image_status,
            0,
            float(self.capturing_interval_s),
            0,
            64_000.0,
            self.image_count,
            0,
        )

    def message_for(self, msgid: int, time_boot_ms: int, param2: float = math.nan) -> MAVLinkMessage | None:
        """The reply to REQUEST_MESSAGE(msgid) sent to the camera, or None if we have none."""
        if msgid == M.MAVLINK_MSG_ID_CAMERA_INFORMATION:
            return self.information(time_boot_ms)
        if msgid == M.MAVLINK_MSG_ID_CAMERA_SETTINGS:
            return self.settings(time_boot_ms)
        if msgid == M.MAVLINK_MSG_ID_STORAGE_INFORMATION:
            return self.storage(time_boot_ms)
        if msgid == M.MAVLINK_MSG_ID_CAMERA_CAPTURE_STATUS:
            return self.capture_status(time_boot_ms)
        if msgid == M.MAVLINK_MSG_ID_CAMERA_IMAGE_CAPTURED:
            if not math.isfinite(param2):
                return None
            return self._captured.get(int(param2))
        return None

    def note_command(self, command: int, params: tuple[float, ...], accepted: bool) -> None:
        """Track capture state for CAMERA_CAPTURE_STATUS after an accepted capture command."""
        if not accepted:
            return
        if command == M.MAV_CMD_IMAGE_START_CAPTURE:
            interval = params[1]
            count = params[2]
            self.capturing_interval_s = (
                interval if math.isfinite(interval) and count != 1 and interval > 0 else 0.0
            )
        elif command == M.MAV_CMD_IMAGE_STOP_CAPTURE:
            self.capturing_interval_s = 0.0

    # --- events ----------------------------------------------------------------------------------
    def image_captured(self, data: dict[str, Any], time_boot_ms: int) -> MAVLinkMessage:
        """CAMERA_IMAGE_CAPTURED from a "camera_image_captured" event's data (degrees, metres)."""
        index = int(data.get("index", self.image_count))
        q = list(data.get("quaternion", data.get("q", (1.0, 0.0, 0.0, 0.0))))
        url = str(data.get("file_url", ""))[:205].encode("ascii", errors="replace")
        msg = M.MAVLink_camera_image_captured_message(
            time_boot_ms & 0xFFFFFFFF,
            int(data.get("time_usec", 0)),
            0,
            _i32(data.get("lat_deg", data.get("lat", 0.0)) * 1e7),
            _i32(data.get("lon_deg", data.get("lon", 0.0)) * 1e7),
            _i32(data.get("alt_amsl_m", data.get("alt", 0.0)) * 1000.0),
            _i32(data.get("relative_alt_m", data.get("relative_alt", 0.0)) * 1000.0),
            [float(v) for v in q[:4]],
            index,
            int(data.get("capture_result", 1)),
            url,
        )
        self._captured[index] = msg
        if len(self._captured) > self.MAX_KEPT:
            del self._captured[min(self._captured)]
        self.image_count = max(self.image_count, index + 1)
        return msg


def camera_trigger(data: dict[str, Any]) -> MAVLinkMessage:
    """CAMERA_TRIGGER (from component 1) from a "camera_trigger" event."""
    return M.MAVLink_camera_trigger_message(int(data.get("time_usec", 0)), int(data.get("seq", 0)))
