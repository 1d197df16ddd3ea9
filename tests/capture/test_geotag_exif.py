"""Geotag maths (interpolation, slerp, clock maps), EXIF GPS written without re-encoding and read back by
two independent readers (Pillow, exifread), sidecar formats, the field scene's projection."""

from __future__ import annotations

import io
import math

import numpy as np
import pytest

from flightcore.rotations import quaternion_from_euler
from survey.capture.exif import GeotagRow, odm_geo_txt, pix4d_csv, read_gps, write_geotagged_copy
from survey.capture.geotag import ClockMap, PoseHistory, euler_deg, slerp
from survey.capture.port import HERO9_WIDE_IDENTITY


def test_position_interpolated_linearly_between_samples():
    h = PoseHistory()
    h.add_position(10.0, 10.0, 37.0, 505.0, 5.0)
    h.add_position(10.02, 10.00001, 37.00002, 505.2, 5.2)
    g = h.at(10.005)
    assert g.pose.lat_deg == pytest.approx(10.0000025, abs=1e-12)
    assert g.pose.lon_deg == pytest.approx(37.000005, abs=1e-12)
    assert g.pose.relative_alt_m == pytest.approx(5.05)
    assert "interpolated" in g.source and g.gap_s == 0.0


def test_a_trigger_in_a_dropout_says_so_and_widens_the_accuracy():
    h = PoseHistory(base_accuracy_h_m=0.5)
    h.add_position(1.0, 10.0, 37.0, 505.0, 5.0)
    h.add_position(4.0, 10.0, 37.0, 505.0, 5.0)
    g = h.at(2.0)
    assert "nearest sample, 1.0 s" in g.source and g.accuracy_h_m == pytest.approx(0.5 + 5.0 * 1.0)
    assert "nearest sample, 2.0 s" in h.at(6.0).source


def test_slerp_halfway_yaw_and_euler_round_trip():
    a, b = quaternion_from_euler(0, 0, math.radians(10)), quaternion_from_euler(0, 0, math.radians(50))
    assert euler_deg(slerp(a, b, 0.5))[2] == pytest.approx(30.0)
    r, p, y = euler_deg(quaternion_from_euler(math.radians(3), math.radians(-2), math.radians(270)))
    assert (r, p, y) == pytest.approx((3.0, -2.0, 270.0))


def test_clock_map_takes_the_shortest_round_trip():
    c = ClockMap()
    c.add_timesync(100.0, 100.2, 50.0)  # offset -50.1 +- 0.1
    c.add_timesync(101.0, 101.01, 50.905)  # offset -50.1 +- 0.005 (better)
    assert c.boot_of_mono(102.0) == pytest.approx(51.9)
    assert c.uncertainty_s == pytest.approx(0.005)
    c.add_system_time(1_700_000_060_000_000, 60_000)
    assert c.unix_of_boot(61.5, 0.0) == pytest.approx(1_700_000_061.5)


def _jpeg() -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray((np.arange(64 * 48 * 3) % 251).astype(np.uint8).reshape(48, 64, 3)).save(buf, "JPEG")
    return buf.getvalue()


def _scan(data: bytes) -> bytes:
    return data[data.index(b"\xff\xda") :]  # start of scan to the end: the compressed image


def test_exif_gps_inserted_without_reencoding_and_read_by_pillow_and_exifread(tmp_path):
    import exifread

    src = tmp_path / "GOPR0001.JPG"
    src.write_bytes(_jpeg())
    row = GeotagRow("GOPR0001.JPG", 10.42330671, -37.88824071, 505.123, 271.5, -1.2, 0.8, 0.35, 0.9)
    out = write_geotagged_copy(src, tmp_path / "tagged.jpg", row, 1_766_059_200.25, HERO9_WIDE_IDENTITY)
    assert _scan(out.read_bytes()) == _scan(src.read_bytes())  # not re-encoded
    lat, lon, alt = read_gps(out)
    assert lat == pytest.approx(row.lat_deg, abs=1e-9) and lon == pytest.approx(row.lon_deg, abs=1e-9)
    assert alt == pytest.approx(505.123, abs=1e-3)
    with open(out, "rb") as fh:
        tags = exifread.process_file(fh, details=False)
    d, m, s = (float(x.num) / float(x.den) for x in tags["GPS GPSLatitude"].values)
    assert d + m / 60 + s / 3600 == pytest.approx(row.lat_deg, abs=1e-9)
    assert str(tags["GPS GPSLongitudeRef"]) == "W" and str(tags["Image Make"]) == "GoPro"
    assert (
        str(tags["EXIF DateTimeOriginal"]) == "2025:12:18 12:00:00"
        and str(tags["EXIF SubSecTimeOriginal"]) == "250"
    )


def test_not_a_jpeg_is_a_clear_error(tmp_path):
    from survey.capture.exif import ExifError

    p = tmp_path / "x.png"
    p.write_bytes(b"\x89PNG....")
    with pytest.raises(ExifError, match="not a JPEG"):
        write_geotagged_copy(p, tmp_path / "y.jpg", GeotagRow("x", 1, 2, 3, 0, 0, 0, 1, 1), 0.0)


def test_sidecars():
    rows = [GeotagRow("a.jpg", 10.5, 37.25, 505.0, 90.0, 1.0, 2.0, 0.3, 0.6)]
    assert pix4d_csv(rows).splitlines() == [
        "imagename,latitude,longitude,altitude,omega,phi,kappa,accuracy_horz,accuracy_vert",
        "a.jpg,10.500000000,37.250000000,505.000,2.000,1.000,90.000,0.300,0.600",
    ]
    assert odm_geo_txt(rows).splitlines() == [
        "EPSG:4326",
        "a.jpg 37.250000000 10.500000000 505.000 90.000 1.000 2.000 0.300 0.600",
    ]


def test_field_scene_projection_at_the_plans_gsd():
    """A level camera 4 m over the canopy, HERO9 Wide focal length: 1.727 mm/px; a head 1 m East of
    the nadir point lands 579 px right of the centre with yaw 0, 579 px *up* (North is the nose) with
    yaw 90 deg (the nose points East)."""
    from survey.camera import GOPRO_HERO9_WIDE
    from survey.synthetic.field_scene import CameraView, FieldScene

    scene = FieldScene(lambda x, y: 0.0, (0, 0, 10, 10))
    head = np.array([[6.0, 5.0, 0.06, 0.015, 0.0, 0.8]])
    f = GOPRO_HERO9_WIDE.focal_length_px
    v0 = CameraView(5.0, 5.0, 4.0, quaternion_from_euler(0, 0, 0), 1000, 800, f)
    assert v0.nadir_gsd_mm_px == pytest.approx(1.7267, abs=1e-3)
    px, ok = scene.project(v0, head)
    assert ok.all() and px[0, 0] == pytest.approx(500 + f / 4.0) and px[0, 1] == pytest.approx(400)
    assert px[0, 2] == pytest.approx(0.06 * f / 4.0)
    v90 = CameraView(5.0, 5.0, 4.0, quaternion_from_euler(0, 0, math.pi / 2), 1000, 800, f)
    px, _ = scene.project(v90, head)
    assert px[0, 0] == pytest.approx(500, abs=1e-6) and px[0, 1] == pytest.approx(400 - f / 4.0)


def test_field_scene_heads_are_fixed_on_the_ground():
    from survey.synthetic.field_scene import FieldScene

    a = FieldScene(lambda x, y: 400.0, (0, 0, 20, 20), seed=3).heads_in(4, 4, 8, 6)
    b = FieldScene(lambda x, y: 400.0, (0, 0, 20, 20), seed=3).heads_in(5, 4.5, 8, 6)
    inside = a[(a[:, 0] >= 5) & (a[:, 1] >= 4.5)]
    assert np.array_equal(np.sort(inside[:, 0]), np.sort(b[:, 0]))  # the same heads from another view
    assert len(a) / 8.0 == pytest.approx(400, rel=0.15)
