"""survey count-batch: manifest checks, the real YOLO graph (random yolov8n.yaml weights) through
the serial loop and the Ray Data actor pool with the same stored rows, resume, unreadable files,
an actor killed mid-batch."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest

from survey.batch.manifest import ManifestError, read_manifest
from survey.batch.pipeline import DetectorConfig, TileCounter, count_batch
from survey.batch.store import BatchStore, field_densities
from survey.batch.synthetic import write_synthetic_survey

ray_tests = pytest.mark.xdist_group("ray")
# 320 px canopies in 256 px tiles (64 px overlap): 4 tiles each, cheap for the untrained net.
# Its scores are ~1e-4, so a tiny threshold leaves boxes to count.
TILING = dict(conf=2e-5, tile_px=256, overlap_px=64, threads=1)


def _vision() -> bool:
    return all(importlib.util.find_spec(name) is not None for name in ("torch", "ultralytics"))


vision = pytest.mark.skipif(not _vision(), reason="vision extra not installed")


@pytest.fixture(scope="module")
def survey4(tmp_path_factory):
    root = tmp_path_factory.mktemp("season")
    manifest, rows, truth = write_synthetic_survey(root, 4, size_px=320)
    return manifest, rows, truth


@pytest.fixture(scope="module")
def yolo_config(tmp_path_factory):
    """yolov8n.yaml with random weights, saved once: every worker loads the same weights file
    (the production path; a config name would draw new random weights in each process)."""
    if not _vision():
        pytest.skip("vision extra not installed")
    from survey.counting.yolo import load_yolo

    path = tmp_path_factory.mktemp("w") / "untrained.pt"
    load_yolo("yolov8n.yaml").save(str(path))
    return DetectorConfig("yolo", str(path), **TILING)


@pytest.fixture(scope="module")
def serial_yolo(survey4, yolo_config, tmp_path_factory):
    _, rows, _ = survey4
    db = tmp_path_factory.mktemp("serial") / "counts.sqlite"
    with BatchStore(db) as store:
        report = count_batch(rows, store, yolo_config, "serial", batch_size=2, progress=False)
        return report, store.images(), store.tiles()


def test_manifest_errors_name_the_problem(tmp_path):
    with pytest.raises(ManifestError, match="not found"):
        read_manifest(tmp_path / "none.csv")
    (tmp_path / "m.csv").write_text("field,image\nf,a.jpg\n")
    with pytest.raises(ManifestError, match=r"missing column.*flight"):
        read_manifest(tmp_path / "m.csv")
    (tmp_path / "m.csv").write_text("field,flight,image\nf,1,a.jpg\nf,1,a.jpg\n")
    with pytest.raises(ManifestError, match="listed twice"):
        read_manifest(tmp_path / "m.csv")
    (tmp_path / "m.csv").write_text("field,flight,image,gsd_mm_px\nf,1,a.jpg,-1\n")
    with pytest.raises(ManifestError, match="positive"):
        read_manifest(tmp_path / "m.csv")


def test_folder_manifest_and_blob_counts_per_field(survey4, tmp_path):
    manifest, rows, truth = survey4
    from_dir = read_manifest(manifest.parent, field="farm")
    assert sorted(r.image for r in from_dir) == sorted(r.image for r in rows)
    assert {r.flight for r in from_dir} == {r.flight for r in rows}
    with BatchStore(tmp_path / "c.sqlite") as store:
        rep = count_batch(read_manifest(manifest), store, DetectorConfig("blob"), progress=False)
        assert rep.counted == 4 and rep.heads > 0
        fields = field_densities(store.field_rows(), 40.0, 0.04)
    assert [f["field"] for f in fields] == ["field0", "field1"]
    assert all(f["images"] == 2 and f["heads_per_m2"] > 0 and "yield_t_ha" in f for f in fields)


@vision
def test_yolo_graph_serial_per_tile_rows_and_resume(survey4, serial_yolo, tmp_path):
    _, rows, _ = survey4
    report, images, tiles = serial_yolo
    assert report.counted == 4 and report.failed == 0
    assert all(i["n_tiles"] == 4 and i["width_px"] == 320 for i in images)
    assert len(tiles) == 16
    # the untrained net still reports boxes, so the engines' equality below means something
    assert sum(i["heads"] for i in images) > 0
    for img in images:  # the tiles' heads add up to the image's
        assert sum(t["heads"] for t in tiles if t["image"] == img["image"]) == img["heads"]
    with BatchStore(tmp_path / "r.sqlite") as store:
        count_batch(rows[:2], store, DetectorConfig("blob"), progress=False)
        rep = count_batch(rows, store, DetectorConfig("blob"), progress=False)
        assert (rep.skipped_done, rep.counted) == (2, 2) and len(store.images()) == 4


@ray_tests
@vision
def test_yolo_through_the_ray_actor_pool_same_rows(ray_cluster, survey4, yolo_config, serial_yolo, tmp_path):
    _, rows, _ = survey4
    _, images, tiles = serial_yolo
    with BatchStore(tmp_path / "ray.sqlite") as store:
        rep = count_batch(rows, store, yolo_config, "ray", workers=1, batch_size=2, progress=False)
        assert rep.engine == "ray" and rep.counted == 4
        assert store.images() == images and store.tiles() == tiles


class DieOnceCounter(TileCounter):
    """Kills its actor process on its first batch (a worker dying mid-task)."""

    marker = ""  # set by the test; shipped with the class (by value)

    def __call__(self, batch):
        if not os.path.exists(self.marker):
            Path(self.marker).write_text(str(os.getpid()))
            os._exit(1)
        return super().__call__(batch)


@ray_tests
def test_actor_killed_mid_batch_every_image_once(ray_cluster, survey4, tmp_path):
    from .scale_helpers import register_by_value

    register_by_value(__name__)
    _, rows, _ = survey4
    marker = tmp_path / "killed"
    DieOnceCounter.marker = str(marker)
    with BatchStore(tmp_path / "k.sqlite") as store:
        rep = count_batch(
            rows,
            store,
            DetectorConfig("blob"),
            "ray",
            workers=1,
            batch_size=2,
            progress=False,
            counter_cls=DieOnceCounter,
        )
        assert marker.exists(), "the actor was not killed"
        assert rep.counted == 4
        keys = [(i["flight"], i["image"]) for i in store.images()]
        assert sorted(keys) == sorted(r.key for r in rows)


def test_unreadable_image_is_recorded_and_cli_exit_1(survey4, tmp_path):
    manifest, rows, _ = survey4
    bad = tmp_path / "bad.jpg"
    bad.write_bytes(b"not a jpeg")
    from dataclasses import replace

    from survey.batch.manifest import write_manifest

    m = write_manifest([replace(r, image=r.path) for r in rows], tmp_path / "m.csv")
    m.write_text(m.read_text() + f"field0,field0-flight0,{bad},0.5\n")
    env = {**os.environ, "PYTHONPATH": os.getcwd()}
    code = (
        "import sys; from survey.batch.cli import main; rc = main(sys.argv[1:]); "
        "assert 'ray' not in sys.modules, 'the serial engine imported ray'; sys.exit(rc)"
    )
    proc = subprocess.run(
        [
            sys.executable,
            "-c",
            code,
            str(m),
            "--detector",
            "blob",
            "--db",
            str(tmp_path / "c.sqlite"),
            "--json",
        ],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert proc.returncode == 1, proc.stderr
    import json

    out = json.loads(proc.stdout)
    assert out["report"]["counted"] == 4 and out["report"]["failed"] == 1
    with BatchStore(tmp_path / "c.sqlite") as store:
        errs = [i for i in store.images() if i["error"]]
    assert len(errs) == 1 and "bad.jpg" in errs[0]["error"]


@vision
def test_non_image_is_an_error_row_after_ultralytics_is_imported(tmp_path):
    """Ultralytics wraps PIL.Image.open on import (it then wants pi_heif for unknown files): a
    non-image must still be that image's error, not a failed detector worker."""
    from survey.batch.manifest import ManifestRow
    from survey.batch.pipeline import decode_batch, manifest_batch
    from survey.counting.offline import import_ultralytics

    import_ultralytics()
    bad = tmp_path / "x.jpg"
    bad.write_bytes(b"not an image")
    out = decode_batch(manifest_batch([ManifestRow("f", "1", "x.jpg", str(bad))]))
    assert "not an image" in out["error"][0]
