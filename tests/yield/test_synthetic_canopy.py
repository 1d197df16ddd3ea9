"""The synthetic canopy generator: determinism, labels, GSD scaling, the 30 %-visible rule."""

from __future__ import annotations

import numpy as np
import pytest

from survey.synthetic import CanopySpec, HeadPlacement, generate_canopy, write_yolo_dataset
from survey.synthetic.canopy import CanopySpecError

from .yield_helpers import clean_spec


def test_same_seed_same_image_different_seed_different_image():
    spec = CanopySpec(width_px=256, height_px=256)
    a, b, c = (generate_canopy(spec, seed=s) for s in (3, 3, 4))
    assert np.array_equal(a.image_rgb, b.image_rgb) and np.array_equal(a.boxes_xyxy, b.boxes_xyxy)
    assert not np.array_equal(a.image_rgb, c.image_rgb)


def test_head_count_follows_density():
    # Poisson count for the frame's area; labelled heads are fewer (occlusion, 30 % rule).
    spec = CanopySpec(
        width_px=1024, height_px=1024, heads_per_m2=400, leaf_cover=0.0, occluding_leaf_fraction=0.0
    )
    counts = [generate_canopy(spec, seed=s) for s in range(2)]
    placed = np.mean([len(c.heads) for c in counts])
    assert placed == pytest.approx(400 * spec.area_m2, rel=0.15)
    assert all(0.6 * len(c.heads) <= c.count <= len(c.heads) for c in counts)


def test_explicit_heads_are_labelled_where_placed_at_the_right_pixel_size():
    spec = clean_spec(width_px=400, height_px=300, gsd_mm_px=0.5)
    head = HeadPlacement(200.0, 150.0, length_px=120.0, width_px=30.0, angle_rad=0.0)
    c = generate_canopy(spec, heads=[head])
    assert c.count == 1
    x1, y1, x2, y2 = c.boxes_xyxy[0]
    assert (x2 - x1) == pytest.approx(120, abs=2) and (y2 - y1) == pytest.approx(30, abs=2)
    assert (x1 + x2) / 2 == pytest.approx(200, abs=1) and (y1 + y2) / 2 == pytest.approx(150, abs=1)


def test_heads_mostly_outside_the_frame_are_not_labelled():
    spec = clean_spec(width_px=300, height_px=300)
    inside = HeadPlacement(150.0, 150.0, 100.0, 30.0)
    sliver = HeadPlacement(-35.0, 60.0, 100.0, 30.0)  # ~15 % of its area in the frame
    half = HeadPlacement(0.0, 240.0, 100.0, 30.0)  # 50 % in
    c = generate_canopy(spec, heads=[inside, sliver, half])
    assert c.count == 2


def test_gsd_scales_head_size():
    fine = generate_canopy(CanopySpec(width_px=512, height_px=512, gsd_mm_px=0.5), seed=1)
    coarse = generate_canopy(CanopySpec(width_px=512, height_px=512, gsd_mm_px=1.0), seed=1)

    def size(c) -> float:  # median box side, px
        return float(
            np.median(
                np.maximum(c.boxes_xyxy[:, 2] - c.boxes_xyxy[:, 0], c.boxes_xyxy[:, 3] - c.boxes_xyxy[:, 1])
            )
        )

    assert size(fine) / size(coarse) == pytest.approx(2.0, rel=0.3)


def test_spec_rejects_bad_values():
    for kw in (dict(gsd_mm_px=0.0), dict(width_px=4), dict(maturity=(0.9, 0.1)), dict(leaf_cover=1.0)):
        with pytest.raises(CanopySpecError):
            CanopySpec(**kw)


def test_yolo_dataset_layout_and_labels(tmp_path):
    spec = CanopySpec(width_px=128, height_px=96)
    data = write_yolo_dataset(tmp_path / "ds", 2, 1, spec, seed=5)
    text = data.read_text()
    assert "train: images/train" in text and "0: wheat_head" in text
    labels = sorted((tmp_path / "ds" / "labels" / "train").glob("*.txt"))
    assert [p.stem for p in labels] == ["0000", "0001"]
    assert (tmp_path / "ds" / "images" / "val" / "0000.png").is_file()
    rows = [list(map(float, ln.split())) for p in labels for ln in p.read_text().split("\n") if ln]
    assert rows, "expected some heads"
    arr = np.array(rows)
    assert np.all(arr[:, 0] == 0) and np.all((arr[:, 1:] > 0) & (arr[:, 1:] <= 1))


def test_randomized_spec_stays_in_its_ranges_and_is_seeded():
    import numpy as np

    from survey.synthetic.canopy import Randomisation, randomized_spec

    r = Randomisation()
    specs = [randomized_spec(np.random.default_rng(s), 64, 64) for s in range(200)]
    assert randomized_spec(np.random.default_rng(3), 64, 64) == specs[3]
    gsd = [s.gsd_mm_px for s in specs]
    dens = [s.heads_per_m2 for s in specs]
    assert r.gsd_mm_px[0] <= min(gsd) and max(gsd) <= r.gsd_mm_px[1] and max(gsd) - min(gsd) > 0.8
    assert r.heads_per_m2[0] <= min(dens) and max(dens) <= r.heads_per_m2[1]
    assert any(s.jpeg_quality is None for s in specs) and any(s.jpeg_quality for s in specs)
    assert any(s.motion_blur_px > 0 for s in specs) and any(s.sun_elevation_deg < 40 for s in specs)
    fixed = randomized_spec(np.random.default_rng(0), 64, 64, gsd_mm_px=1.7, heads_per_m2=300)
    assert (fixed.gsd_mm_px, fixed.heads_per_m2) == (1.7, 300)


def test_sun_shadows_jpeg_and_motion_blur_change_pixels_not_labels():
    import dataclasses

    import numpy as np

    base = CanopySpec(width_px=160, height_px=120, gsd_mm_px=1.7, heads_per_m2=500)
    plain = generate_canopy(base, seed=4)
    for change in (
        {"sun_elevation_deg": 30.0, "sun_azimuth_deg": 45.0},
        {"jpeg_quality": 40},
        {"motion_blur_px": 4.0, "motion_blur_angle_deg": 30.0},
        {"colour_cast": (1.1, 1.0, 0.9)},
    ):
        other = generate_canopy(dataclasses.replace(base, **change), seed=4)
        assert np.abs(other.image_rgb.astype(int) - plain.image_rgb).mean() > 0.5, change
        np.testing.assert_array_equal(other.boxes_xyxy, plain.boxes_xyxy)
    # shadows fall away from the sun: the soil/leaves on the far side of the heads get darker
    sunny = generate_canopy(dataclasses.replace(base, sun_elevation_deg=30.0, shadow_strength=0.6), seed=4)
    assert sunny.image_rgb.mean() < plain.image_rgb.mean()
    with pytest.raises(CanopySpecError):
        CanopySpec(jpeg_quality=2)
