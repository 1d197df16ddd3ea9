"""`--camera sim`: a simulated HERO9 that photographs the georeferenced synthetic field.

`trigger` freezes the vehicle's *true* pose at the shutter (from the simulator's ground truth:
HIL_STATE_QUATERNION, as PX4 SITL streams its ground truth); `fetch` renders what the camera sees from
there (`survey.synthetic.field_scene`) at the plan's true GSD and writes it as a JPEG with the
camera's own EXIF (Make GoPro, Model, serial, firmware, lens, focal length, camera-clock
DateTimeOriginal; no GPS: the companion geotags). Rendering in `fetch` stands for the camera's
encoding and the Wi-Fi download: it may run after the shot, off the trigger path.
"""

from __future__ import annotations

import io
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from datetime import UTC
from pathlib import Path

from survey.capture.geotag import Pose
from survey.capture.port import (
    HERO9_WIDE_IDENTITY,
    CameraError,
    CameraIdentity,
    CameraStatus,
    Shot,
    write_atomically,
)
from survey.synthetic.field_scene import CameraView, FieldScene


@dataclass(frozen=True)
class SimOptions:
    crop_height_m: float = 1.0  # the canopy's height: camera height above it = relative alt - this
    frame_px: tuple[int, int] | None = None  # None: the full sensor (5184 x 3888); else a centre crop
    jpeg_quality: int = 92
    seed: int = 0
    camera_clock_offset_s: float = 0.0  # the camera's clock minus UTC (a HERO9's is set to 1 s)


class SimCamera:
    """The `Camera` port over a `FieldScene`."""

    def __init__(
        self,
        scene: FieldScene,
        to_local: Callable[[float, float], tuple[float, float]],
        truth: Callable[[], Pose | None],
        options: SimOptions = SimOptions(),
        identity: CameraIdentity = HERO9_WIDE_IDENTITY,
        unix_of_boot: Callable[[float], float] | None = None,
    ) -> None:
        self.scene = scene
        self.to_local = to_local  # (lon, lat) -> field-local (x, y) metres
        self.truth = truth
        self.options = options
        self.identity = identity
        self.unix_of_boot = unix_of_boot or (lambda boot_s: time.time())
        self._lock = threading.Lock()
        self._open = False
        self.photos = 0

    def configure(self) -> None:
        self._open = True

    def trigger(self, seq: int) -> Shot:
        if not self._open:
            raise CameraError("sim camera: not configured", retryable=True)
        t0 = time.monotonic()
        pose = self.truth()
        if pose is None:
            raise CameraError("sim camera: no true pose from the simulator yet (HIL_STATE_QUATERNION)")
        with self._lock:
            self.photos += 1
            n = self.photos
        name = f"100GOPRO/GOPR{n:04d}.JPG"
        t1 = time.monotonic()
        return Shot(
            seq,
            name,
            None,
            t0,
            t1,
            t1,
            ("sim: shutter",),
            {
                "true_pose": {
                    "time_boot_s": pose.time_boot_s,
                    "lat": pose.lat_deg,
                    "lon": pose.lon_deg,
                    "alt_amsl_m": pose.alt_amsl_m,
                    "relative_alt_m": pose.relative_alt_m,
                    "q_wxyz": list(pose.q_wxyz),
                }
            },
        )

    def view_of(self, pose: dict) -> CameraView:
        g = self.identity.geometry
        x, y = self.to_local(pose["lon"], pose["lat"])
        w, h = self.options.frame_px or (g.image_width_px, g.image_height_px)
        return CameraView(
            x,
            y,
            pose["relative_alt_m"] - self.options.crop_height_m,
            tuple(pose["q_wxyz"]),
            int(w),
            int(h),
            g.focal_length_px,
        )

    def fetch(self, shot: Shot, dest: Path) -> Path:
        from PIL import Image

        pose = shot.extra.get("true_pose")
        if pose is None:
            raise CameraError(f"sim camera: shot {shot.seq} has no pose", retryable=False)
        view = self.view_of(pose)
        try:
            fv = self.scene.render(view, seed=self.options.seed * 100_003 + shot.seq)
        except ValueError as exc:
            raise CameraError(f"sim camera: {exc}", retryable=False) from None
        # The camera's own EXIF: identity and its clock, no position (the companion geotags).
        unix = self.unix_of_boot(pose["time_boot_s"]) + self.options.camera_clock_offset_s
        cam_exif = _camera_exif(self.identity, unix)
        buf = io.BytesIO()
        Image.fromarray(fv.image_rgb).save(buf, "JPEG", quality=self.options.jpeg_quality, exif=cam_exif)
        data = buf.getvalue()
        shot.extra.update(
            {
                "true_heads": fv.labelled_heads,
                "true_heads_in_frame": fv.heads_in_frame,
                "true_x_m": view.x_m,
                "true_y_m": view.y_m,
                "true_gsd_mm_px": fv.gsd_mm_px,
                "true_area_m2": fv.area_m2,
                "true_heads_per_m2_at_centre": self.scene.true_density(view.x_m, view.y_m),
                "frame_px": [view.image_width_px, view.image_height_px],
            }
        )
        return write_atomically(Path(dest), data)

    def status(self) -> CameraStatus:
        return CameraStatus(
            ready=self._open, battery_pct=100, remaining_photos=9999, detail="simulated HERO9 Black"
        )

    def close(self) -> None:
        self._open = False


def _camera_exif(identity: CameraIdentity, unix_s: float) -> bytes:
    from datetime import datetime

    import piexif

    t = datetime.fromtimestamp(unix_s, UTC)
    g = identity.geometry
    return piexif.dump(
        {
            "0th": {
                piexif.ImageIFD.Make: identity.vendor.encode(),
                piexif.ImageIFD.Model: identity.model.encode(),
                piexif.ImageIFD.Software: identity.firmware.encode(),
            },
            "Exif": {
                piexif.ExifIFD.DateTimeOriginal: t.strftime(
                    "%Y:%m:%d %H:%M:%S"
                ).encode(),  # 1 s, camera clock
                piexif.ExifIFD.BodySerialNumber: identity.serial.encode(),
                piexif.ExifIFD.LensModel: identity.lens.encode(),
                piexif.ExifIFD.FocalLength: (int(round(g.focal_length_mm * 1000)), 1000),
            },
            "GPS": {},
            "1st": {},
            "thumbnail": None,
        }
    )


def scene_from_plan(
    plan, heads_per_m2: Callable[[float, float], float], seed: int = 0
) -> tuple[FieldScene, Callable]:
    """The field scene of a `survey.plan.Plan`'s field, and its (lon, lat) -> local (x, y) map."""
    from shapely.geometry import Point

    poly = plan.field.polygon_m
    scene = FieldScene(heads_per_m2, poly.bounds, seed=seed, inside=lambda x, y: poly.contains(Point(x, y)))

    def to_local(lon: float, lat: float) -> tuple[float, float]:
        (x,), (y,) = plan.field.to_local([lon], [lat])
        return x, y

    return scene, to_local
