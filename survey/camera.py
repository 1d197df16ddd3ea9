"""Camera geometry: ground footprint, ground sampling distance (GSD) at nadir, wheat-head size in pixels.

A camera is described by its image size, the full field of view across the image's width and height
(measured at the edge midpoints) and its focal length in pixels at the image centre. For a nadir camera
at height H above the canopy:

- footprint across the image width  = 2 H tan(HFOV/2), across the height = 2 H tan(VFOV/2)
  (exact for any radially symmetric lens at the edge midpoints; for a fisheye (barrel) lens the ground
  rectangle with those half-sizes lies inside the photo, so it is the conservative footprint);
- GSD at nadir = H / f_px (pinhole near the axis; a fisheye's GSD grows towards the edges).

Presets (docs/references.md S3, docs/thesis.md slip 9):
- ``gopro-hero9-thesis``: the thesis's assumption, 155 deg read as the diagonal of a distortion-free lens
  and used as the side of a square: 2 * 4 m * tan(77.5 deg) = 36.09 m at 4 m. Its GSD is that of the
  Wide lens the thesis flies (the 36 m square is not something the sensor's pixels resolve).
- ``gopro-hero9-wide``: gyroflow's HERO9 Black Wide 4:3 calibration (5312 px wide, f = 2373.7 px,
  fisheye), scaled to 5184 x 3888 photos: 120.6 x 92.8 deg, f = 2316.5 px.
- ``gopro-hero9-linear``: gyroflow's Linear 4:3 calibration (5120 px, f = 2449.7 px, rectilinear),
  scaled to 5184 px: 92.5 x 76.2 deg, f = 2480.3 px.
- ``custom``: a rectilinear camera from sensor size, focal length and image size (QGC's model).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

# Global Wheat Head Dataset (David et al. 2020, Table 2): nadir images at 0.10-0.62 mm/px.
GWHD_GSD_RANGE_MM_PX = (0.10, 0.62)
HEAD_WIDTH_M = 0.015  # a wheat head is about 1.5 cm wide (GWHD summary)
MIN_HEAD_WIDTH_PX = 10.0  # heuristic: below ~10 px a small detector sees texture, not heads

# HERO9 Black photos (docs/references.md S3.1, commonly reported, unconfirmed): 5184 x 3888 px on a
# nominal 1/2.3" (6.17 x 4.55 mm) sensor.
HERO9_IMAGE_PX = (5184, 3888)
HERO9_SENSOR_MM = (6.17, 4.55)


class CameraError(ValueError):
    """A camera description is unusable."""


@dataclass(frozen=True, slots=True)
class Camera:
    """A nadir camera. Angles in degrees; `focal_length_px` is the focal length at the image centre."""

    name: str
    image_width_px: int
    image_height_px: int
    hfov_deg: float  # across the image width, edge midpoint to edge midpoint
    vfov_deg: float  # across the image height
    focal_length_px: float
    projection: str  # "rectilinear", "fisheye" or "thesis-diagonal"
    sensor_width_mm: float = HERO9_SENSOR_MM[0]
    sensor_height_mm: float = HERO9_SENSOR_MM[1]
    description: str = ""

    def __post_init__(self) -> None:
        for label, v in (
            ("image width", self.image_width_px),
            ("image height", self.image_height_px),
            ("focal length", self.focal_length_px),
            ("sensor width", self.sensor_width_mm),
            ("sensor height", self.sensor_height_mm),
        ):
            if not math.isfinite(v) or v <= 0:
                raise CameraError(f"camera {self.name}: {label} must be > 0, got {v!r}")
        for label, v in (("horizontal FOV", self.hfov_deg), ("vertical FOV", self.vfov_deg)):
            if not math.isfinite(v) or not 0.0 < v < 180.0:
                raise CameraError(f"camera {self.name}: {label} must be in (0, 180) deg, got {v!r}")

    @property
    def focal_length_mm(self) -> float:
        return self.focal_length_px * self.sensor_width_mm / self.image_width_px

    def footprint_m(self, height_above_canopy_m: float) -> tuple[float, float]:
        """(width, height) of the ground footprint in metres; width runs across the image width."""
        h = _positive_height(height_above_canopy_m)
        if self.projection == "thesis-diagonal":
            # Section 5.2: "155 deg ... at a height of 4 meters, it can cover 36 m by 36 m" (docs/thesis.md slip 9).
            side = 2.0 * h * math.tan(math.radians(self.hfov_deg) / 2.0)
            return side, side
        return (
            2.0 * h * math.tan(math.radians(self.hfov_deg) / 2.0),
            2.0 * h * math.tan(math.radians(self.vfov_deg) / 2.0),
        )

    def gsd_mm_px(self, height_above_canopy_m: float) -> float:
        """Ground sampling distance at nadir, mm per pixel (pinhole near the optical axis)."""
        return _positive_height(height_above_canopy_m) * 1000.0 / self.focal_length_px

    def head_width_px(self, height_above_canopy_m: float, head_width_m: float = HEAD_WIDTH_M) -> float:
        return head_width_m * 1000.0 / self.gsd_mm_px(height_above_canopy_m)

    def warnings(self, height_above_canopy_m: float) -> list[str]:
        """Why photos from this height may not suit a detector trained on GWHD."""
        gsd = self.gsd_mm_px(height_above_canopy_m)
        out: list[str] = []
        lo, hi = GWHD_GSD_RANGE_MM_PX
        if gsd > hi:
            # Height at which the nadir GSD reaches the coarsest GWHD images.
            h_max = hi * self.focal_length_px / 1000.0
            out.append(
                f"GSD {gsd:.2f} mm/px at nadir is {gsd / hi:.1f}x coarser than the Global Wheat Head "
                f"Dataset images detectors are trained on ({lo:.2f}-{hi:.2f} mm/px), and coarser still "
                f"towards the image edges; fly at most {h_max:.2f} m above the canopy to match them"
            )
        heads = self.head_width_px(height_above_canopy_m)
        if heads < MIN_HEAD_WIDTH_PX:
            out.append(
                f"a wheat head ({HEAD_WIDTH_M * 100:.1f} cm) is only {heads:.1f} px wide in "
                f"these photos (under {MIN_HEAD_WIDTH_PX:.0f} px): expect missed and merged heads"
            )
        if self.projection == "thesis-diagonal":
            out.append(
                "the footprint is the thesis's assumption (155 deg read as a rectilinear diagonal "
                "and used as a square's side); the HERO9 Wide lens images about 120.6 x 92.8 deg "
                "(use --camera gopro-hero9-wide for the real footprint)"
            )
        return out


def _positive_height(h: float) -> float:
    if not math.isfinite(h) or h <= 0.0:
        raise CameraError(f"height above the canopy must be > 0 m, got {h!r}")
    return h


def _from_calibration(
    name: str, calib_width_px: int, calib_focal_px: float, projection: str, description: str
) -> Camera:
    """A HERO9 photo camera from a gyroflow lens calibration made at another image width."""
    w, h = HERO9_IMAGE_PX
    f_px = calib_focal_px * w / calib_width_px
    if projection == "fisheye":
        # OpenCV fisheye with distortion k (gyroflow): theta_d = theta (1 + k1 t^2 + k2 t^4 + ...).
        hfov = 2.0 * _fisheye_angle(w / 2.0 / f_px)
        vfov = 2.0 * _fisheye_angle(h / 2.0 / f_px)
    else:
        hfov = 2.0 * math.atan(w / 2.0 / f_px)
        vfov = 2.0 * math.atan(h / 2.0 / f_px)
    return Camera(
        name, w, h, math.degrees(hfov), math.degrees(vfov), f_px, projection, description=description
    )


# gyroflow lens_profiles GoPro/GoPro_HERO9 Black_Wide_4by3.json distortion coefficients.
_WIDE_K = (0.0329, 0.0557, -0.0384, 0.0069)


def _fisheye_angle(r_over_f: float) -> float:
    """Invert theta_d(theta) = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8) = r / f."""
    lo, hi = 0.0, math.pi / 2.0
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        t2 = mid * mid
        k1, k2, k3, k4 = _WIDE_K
        theta_d = mid * (1 + k1 * t2 + k2 * t2**2 + k3 * t2**3 + k4 * t2**4)
        if theta_d < r_over_f:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def _thesis_camera() -> Camera:
    wide = GOPRO_HERO9_WIDE
    return Camera(
        "gopro-hero9-thesis",
        wide.image_width_px,
        wide.image_height_px,
        155.0,
        155.0,
        wide.focal_length_px,
        "thesis-diagonal",
        description="thesis Section 5.2: 155 deg as a distortion-free diagonal, 36 m square "
        "footprint at 4 m; GSD of the Wide lens",
    )


# gyroflow lens_profiles: (calibration image width px, focal length px) of the 4:3 profiles.
WIDE_CALIBRATION = (5312, 2373.7)
LINEAR_CALIBRATION = (5120, 2449.7)

GOPRO_HERO9_WIDE = _from_calibration(
    "gopro-hero9-wide",
    *WIDE_CALIBRATION,
    "fisheye",
    "HERO9 Black Wide photo lens (gyroflow 4:3 calibration, fisheye)",
)
GOPRO_HERO9_LINEAR = _from_calibration(
    "gopro-hero9-linear",
    *LINEAR_CALIBRATION,
    "rectilinear",
    "HERO9 Black Linear photo lens (gyroflow 4:3 calibration, rectilinear)",
)
GOPRO_HERO9_THESIS = _thesis_camera()

PRESETS: dict[str, Camera] = {c.name: c for c in (GOPRO_HERO9_THESIS, GOPRO_HERO9_WIDE, GOPRO_HERO9_LINEAR)}


def custom_camera(
    sensor_width_mm: float,
    sensor_height_mm: float,
    focal_length_mm: float,
    image_width_px: int,
    image_height_px: int,
    name: str = "custom",
) -> Camera:
    """A rectilinear (pinhole) camera, QGC's model: f_px = f_mm * image_width_px / sensor_width_mm."""
    for label, v in (
        ("sensor width", sensor_width_mm),
        ("sensor height", sensor_height_mm),
        ("focal length", focal_length_mm),
        ("image width", image_width_px),
        ("image height", image_height_px),
    ):
        if v is None:
            raise CameraError(f"--camera custom needs the {label}")
        if not math.isfinite(v) or v <= 0:
            raise CameraError(f"custom camera: {label} must be > 0, got {v!r}")
    f_px = focal_length_mm * image_width_px / sensor_width_mm
    hfov = math.degrees(2.0 * math.atan(sensor_width_mm / 2.0 / focal_length_mm))
    vfov = math.degrees(2.0 * math.atan(sensor_height_mm / 2.0 / focal_length_mm))
    return Camera(
        name,
        int(image_width_px),
        int(image_height_px),
        hfov,
        vfov,
        f_px,
        "rectilinear",
        sensor_width_mm,
        sensor_height_mm,
        description=f"rectilinear {sensor_width_mm:g} x {sensor_height_mm:g} mm sensor, "
        f"f = {focal_length_mm:g} mm, {image_width_px} x {image_height_px} px",
    )


def camera_by_name(name: str) -> Camera:
    try:
        return PRESETS[name]
    except KeyError:
        raise CameraError(f"unknown camera {name!r}; presets: {', '.join(PRESETS)}, or custom") from None
