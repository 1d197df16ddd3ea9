"""`survey count` end to end on files: table/JSON/CSV, annotated images, bad files skipped."""

from __future__ import annotations

import csv
import json

import pytest
from PIL import Image

from survey.counting import cli
from survey.counting.blob import BlobDetector
from survey.synthetic import CanopySpec, generate_canopy, write_image


@pytest.fixture
def folder(tmp_path):
    d = tmp_path / "photos"
    expected = {}
    for i in range(2):
        c = generate_canopy(CanopySpec(width_px=512, height_px=384, heads_per_m2=150), seed=i)
        write_image(d / f"p{i}.jpg", c.image_rgb)
        # JPEG changes pixels a little: expectation from the decoded file, as the CLI sees it.
        import numpy as np

        expected[f"p{i}.jpg"] = len(
            BlobDetector().detect(np.asarray(Image.open(d / f"p{i}.jpg").convert("RGB")))
        )
    (d / "empty.png").write_bytes(b"")
    (d / "notes.jpg").write_text("not a photo")
    good = (d / "p0.jpg").read_bytes()
    (d / "cut.jpg").write_bytes(good[: len(good) // 3])
    return d, expected


def test_count_folder_json_skips_bad_files(folder, tmp_path, capsys):
    d, expected = folder
    rc = cli.main(
        [
            str(d),
            "--detector",
            "blob",
            "--gsd-mm-px",
            "0.5",
            "--json",
            "--no-progress",
            "--save-annotated",
            str(tmp_path / "ann"),
            "--csv",
            str(tmp_path / "c.csv"),
        ]
    )
    cap = capsys.readouterr()
    out = json.loads(cap.out)
    assert rc == 1  # some files skipped, the rest counted
    by_name = {r["path"].split("/")[-1]: r for r in out["images"]}
    assert {k: by_name[k]["heads"] for k in expected} == expected
    assert out["total_heads"] == sum(expected.values())
    area = 512 * 384 * 0.5e-3**2
    assert by_name["p0.jpg"]["heads_per_m2"] == pytest.approx(expected["p0.jpg"] / area)
    assert "empty" in by_name["empty.png"]["error"]
    assert "not an image" in by_name["notes.jpg"]["error"]
    assert "corrupt" in by_name["cut.jpg"]["error"] or "truncated" in by_name["cut.jpg"]["error"]
    assert out["n_counted"] == 2 and out["n_skipped"] == 3
    assert "skipped" in cap.err
    ann = sorted(p.name for p in (tmp_path / "ann").iterdir())
    assert ann == ["p0_heads.jpg", "p1_heads.jpg"]
    assert Image.open(tmp_path / "ann" / "p0_heads.jpg").size == (512, 384)
    rows = list(csv.DictReader(open(tmp_path / "c.csv")))
    assert len(rows) == 5 and {r["path"].split("/")[-1] for r in rows} >= set(expected)


def test_count_table_output_and_all_good_exit_zero(folder, capsys):
    d, expected = folder
    rc = cli.main(
        [str(d / "p0.jpg"), str(d / "p1.jpg"), "--detector", "blob", "--area-m2", "0.05", "--no-progress"]
    )
    out = capsys.readouterr().out
    assert rc == 0
    assert f"total: {sum(expected.values())} heads in 2 images" in out
    assert "heads/m²" in out


def test_missing_weights_is_a_clear_error(tmp_path, capsys):
    img = tmp_path / "a.png"
    write_image(img, generate_canopy(CanopySpec(width_px=64, height_px=64), seed=0).image_rgb)
    rc = cli.main([str(img), "--weights", str(tmp_path / "nope.pt"), "--no-progress"])
    assert rc == 2
    assert "weights file not found" in capsys.readouterr().err


def test_no_images_found(tmp_path, capsys):
    assert cli.main([str(tmp_path), "--detector", "blob"]) == 2
    assert "no image files" in capsys.readouterr().err


def test_counting_benchmark_rows_on_a_small_frame():
    from benchmarks.counting import counting_benchmark

    rows = counting_benchmark(repeats=1, include_yolo=False, frame_px=(1300, 700))
    assert len(rows) == 1
    r = rows[0]
    assert r["frame_px"] == "1300x700" and r["tiles"] == 6 and r["repeats"] == 1
    assert r["images_per_s"] == pytest.approx(1 / r["median_s"], rel=0.01) and r["heads"] > 0
