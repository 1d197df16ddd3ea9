"""Camera geometry against independent numbers (docs/references.md S3-S4, docs/thesis.md slip 9, QGC formulas)."""

from __future__ import annotations

import math

import pytest

from survey.camera import (
    GOPRO_HERO9_LINEAR,
    GOPRO_HERO9_THESIS,
    GOPRO_HERO9_WIDE,
    PRESETS,
    CameraError,
    camera_by_name,
    custom_camera,
)


def test_thesis_footprint_is_155_deg_read_as_a_diagonal():
    w, h = GOPRO_HERO9_THESIS.footprint_m(4.0)
    assert w == h == pytest.approx(2 * 4 * math.tan(math.radians(77.5)))
    assert w == pytest.approx(36.09, abs=0.005)  # Section 5.2's "36 m by 36 m"


def test_wide_lens_matches_the_gyroflow_calibration():
    # gyroflow HERO9 Wide 4:3: H ~ 120.6 deg, V ~ 92.8 deg; 14.0 x 8.4 m at 4 m (docs/thesis.md slip 9)
    assert GOPRO_HERO9_WIDE.hfov_deg == pytest.approx(120.6, abs=0.1)
    assert GOPRO_HERO9_WIDE.vfov_deg == pytest.approx(92.8, abs=0.1)
    w, h = GOPRO_HERO9_WIDE.footprint_m(4.0)
    assert (w, h) == pytest.approx((14.0, 8.4), abs=0.05)


def test_linear_lens_matches_the_gyroflow_calibration():
    assert GOPRO_HERO9_LINEAR.hfov_deg == pytest.approx(92.5, abs=0.1)
    assert GOPRO_HERO9_LINEAR.vfov_deg == pytest.approx(76.2, abs=0.1)
    assert GOPRO_HERO9_LINEAR.gsd_mm_px(4.0) == pytest.approx(1.61, abs=0.01)


def test_thesis_setup_gsd_and_warning():
    # 4 m above the canopy: f = 2373.7 px at 5312 px scaled to 5184 px -> 4000 mm / 2316.5 px
    gsd = GOPRO_HERO9_THESIS.gsd_mm_px(4.0)
    assert gsd == pytest.approx(4000.0 / (2373.7 * 5184 / 5312), rel=1e-12)
    assert 1.6 <= gsd <= 1.75
    assert GOPRO_HERO9_THESIS.head_width_px(4.0) == pytest.approx(15.0 / gsd)
    assert GOPRO_HERO9_THESIS.head_width_px(4.0) == pytest.approx(8.7, abs=0.05)
    warnings = " ".join(GOPRO_HERO9_THESIS.warnings(4.0))
    assert "Global Wheat Head Dataset" in warnings and "0.10-0.62 mm/px" in warnings
    assert "8.7 px wide" in warnings


def test_no_gsd_warning_when_inside_the_gwhd_range():
    h = 0.6 * GOPRO_HERO9_WIDE.focal_length_px / 1000.0  # 0.6 mm/px
    assert GOPRO_HERO9_WIDE.gsd_mm_px(h) == pytest.approx(0.6)
    assert GOPRO_HERO9_WIDE.warnings(h) == []


def test_custom_camera_is_qgc_pinhole():
    # QGC CameraCalc: ImageDensity (cm/px) = H * sensorW * 100 / (imageW * f); footprint = image * density
    cam = custom_camera(6.17, 4.55, 3.0, 5184, 3888)
    density_cm = 4.0 * 6.17 * 100 / (5184 * 3.0)
    assert cam.gsd_mm_px(4.0) == pytest.approx(density_cm * 10.0)
    assert cam.gsd_mm_px(4.0) == pytest.approx(1.59, abs=0.005)  # docs/references.md S4
    w, h = cam.footprint_m(4.0)
    assert w == pytest.approx(5184 * density_cm / 100) and h == pytest.approx(
        3888 * density_cm / 100 * (4.55 / 6.17) / (3888 / 5184)
    )
    assert (w, h) == pytest.approx((4 * 6.17 / 3.0, 4 * 4.55 / 3.0))


def test_bad_cameras():
    with pytest.raises(CameraError, match="unknown camera"):
        camera_by_name("hero12")
    with pytest.raises(CameraError, match="focal length"):
        custom_camera(6.17, 4.55, None, 5184, 3888)  # type: ignore[arg-type]
    with pytest.raises(CameraError, match="sensor width"):
        custom_camera(-1, 4.55, 3.0, 5184, 3888)
    with pytest.raises(CameraError, match="height above the canopy"):
        GOPRO_HERO9_WIDE.footprint_m(0.0)
    assert set(PRESETS) == {"gopro-hero9-thesis", "gopro-hero9-wide", "gopro-hero9-linear"}
