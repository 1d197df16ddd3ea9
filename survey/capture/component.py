"""The companion as a MAVLink camera component (Camera Protocol v2), so QGroundControl and MAVSDK
see the real camera and its photo count.

Message building is `mavlink_bridge.camera.CameraComponent`'s (the SITL's camera uses the same), fed
with the camera's real identity: CAMERA_INFORMATION (vendor, model, focal length, sensor size,
resolution, CAPTURE_IMAGE flag), CAMERA_SETTINGS, STORAGE_INFORMATION, CAMERA_CAPTURE_STATUS and one
CAMERA_IMAGE_CAPTURED per photo (time_utc UTC µs, the geotag, `image_index`, `file_url`), kept for
REQUEST_MESSAGE(263, index) re-requests.
"""

from __future__ import annotations

import math

from mavlink_bridge.camera import CameraComponent, CameraConfig
from survey.capture.port import CameraIdentity


def firmware_code(firmware: str) -> int:
    """MAVLink's firmware_version (dev << 24 | patch << 16 | minor << 8 | major) from "HD9.01.01.72.00"."""
    nums = [int(p) for p in firmware.replace("HD9", "").split(".") if p.isdigit()]
    major, minor, patch, dev = (nums + [0, 0, 0, 0])[:4]
    return (dev & 0xFF) << 24 | (patch & 0xFF) << 16 | (minor & 0xFF) << 8 | (major & 0xFF)


def camera_config(identity: CameraIdentity, component_id: int = 100) -> CameraConfig:
    g = identity.geometry
    return CameraConfig(
        vendor=identity.vendor,
        model=identity.model,
        firmware_version=firmware_code(identity.firmware),
        focal_length_mm=round(g.focal_length_mm, 3),
        sensor_width_mm=g.sensor_width_mm,
        sensor_height_mm=g.sensor_height_mm,
        resolution_h_px=g.image_width_px,
        resolution_v_px=g.image_height_px,
        component_id=component_id,
    )


class CompanionCamera(CameraComponent):
    """CameraComponent with the companion's capture state (interval capture from IMAGE_START_CAPTURE)."""

    def __init__(self, identity: CameraIdentity, component_id: int = 100) -> None:
        super().__init__(camera_config(identity, component_id))
        self.identity = identity
        self.interval_s = 0.0
        self.remaining: int | None = None  # photos left in an IMAGE_START_CAPTURE sequence (None = forever)

    def start_capture(self, params: tuple[float, ...]) -> int:
        """MAV_CMD_IMAGE_START_CAPTURE (p2 interval s, p3 count, 0 = forever): photos to take now."""
        interval, count = params[1], params[2]
        count = int(count) if math.isfinite(count) and count >= 0 else 1
        if math.isfinite(interval) and interval > 0 and count != 1:
            self.interval_s = float(interval)
            self.remaining = None if count == 0 else count - 1
            self.capturing_interval_s = self.interval_s
        return 1

    def stop_capture(self) -> None:
        self.interval_s = 0.0
        self.remaining = None
        self.capturing_interval_s = 0.0
