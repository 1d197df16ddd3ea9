"""The real Ultralytics path, offline: an untrained yolov8n.yaml, saved, reloaded and run.

The autouse ``no_network`` fixture (conftest) fails any non-loopback connect or DNS lookup, and
each test also asserts that none was attempted.
"""

from __future__ import annotations

import numpy as np
import pytest

from survey.counting.detector import WeightsNotFoundError

from .yield_helpers import vision_available

pytestmark = [
    pytest.mark.vision,
    pytest.mark.skipif(not vision_available(), reason="vision extra not installed"),
]


@pytest.fixture(scope="module")
def untrained_weights(tmp_path_factory):
    from survey.counting.yolo import load_yolo

    path = tmp_path_factory.mktemp("w") / "untrained.pt"
    load_yolo("yolov8n.yaml").save(str(path))
    return path


def test_untrained_model_loads_and_runs_offline(untrained_weights, no_network):
    from survey.counting.yolo import YoloDetector

    det = YoloDetector.load(untrained_weights, conf=0.0, imgsz=320, max_det=50)
    img = np.random.default_rng(0).integers(0, 255, (300, 400, 3), dtype=np.uint8)
    d = det.detect(img)
    assert d.boxes_xyxy.shape[1] == 4 and len(d) <= 50
    assert np.all(d.boxes_xyxy[:, [0, 2]] <= 400 + 1) and np.all(d.boxes_xyxy[:, [1, 3]] <= 300 + 1)
    assert no_network == []


def test_untrained_model_through_the_tiler_and_count_cli(untrained_weights, tmp_path, capsys, no_network):
    import json

    from survey.counting import cli
    from survey.synthetic import CanopySpec, generate_canopy, write_image

    write_image(
        tmp_path / "a.png", generate_canopy(CanopySpec(width_px=700, height_px=500), seed=0).image_rgb
    )
    rc = cli.main(
        [
            str(tmp_path / "a.png"),
            "--weights",
            str(untrained_weights),
            "--tile",
            "320",
            "--overlap",
            "96",
            "--conf",
            "0.001",
            "--json",
            "--no-progress",
            "--gsd-mm-px",
            "0.5",
        ]
    )
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and out["n_counted"] == 1 and out["images"][0]["width_px"] == 700
    img = out["images"][0]
    # an untrained model counts whatever it counts; the row's arithmetic is checked independently:
    # 700 x 500 px at 0.5 mm/px is 0.0875 m², the density is heads over that area
    assert img["area_m2"] == pytest.approx(700 * 500 * 0.0005**2)
    assert isinstance(img["heads"], int) and img["heads_per_m2"] == pytest.approx(
        img["heads"] / img["area_m2"]
    )
    assert no_network == []


def test_offline_environment_is_set(untrained_weights):
    import os

    from ultralytics import settings

    assert os.environ["YOLO_OFFLINE"] == "1" and os.environ["YOLO_AUTOINSTALL"] == "false"
    assert settings["sync"] is False
    from ultralytics.utils import USER_CONFIG_DIR

    assert (USER_CONFIG_DIR / "Arial.ttf").is_file()  # local font: check_font never downloads


def test_missing_weights_fail_before_ultralytics_is_called(tmp_path, monkeypatch, no_network):
    from survey.counting.offline import import_ultralytics
    from survey.counting.yolo import YoloDetector

    ultralytics = import_ultralytics()  # offline first: a bare `import ultralytics` probes DNS

    called = []
    monkeypatch.setattr(ultralytics, "YOLO", lambda *a, **k: called.append(a))
    with pytest.raises(WeightsNotFoundError, match="not found"):
        YoloDetector.load(tmp_path / "best.pt")
    with pytest.raises(WeightsNotFoundError):
        YoloDetector.load("yolov8n.pt")  # a hub name: would be downloaded by Ultralytics
    assert called == [] and no_network == []


def test_rgb_input_reaches_ultralytics_as_bgr():
    from types import SimpleNamespace

    import torch

    from survey.counting.yolo import YoloDetector

    class RecordingModel:
        """Stands in for ultralytics.YOLO: records the array it is given, returns one box."""

        def predict(self, arr, **kw):
            self.arr, self.kw = arr, kw
            boxes = SimpleNamespace(xyxy=torch.tensor([[1.0, 1.0, 3.0, 3.0]]), conf=torch.tensor([0.9]))
            return [SimpleNamespace(boxes=boxes)]

    m = RecordingModel()
    img = np.zeros((4, 4, 3), np.uint8)
    img[..., 0] = 200  # pure red in RGB
    d = YoloDetector(m, conf=0.4, imgsz=320).detect(img)
    assert m.arr[0, 0].tolist() == [0, 0, 200]  # Ultralytics' BGR convention
    assert m.kw["conf"] == 0.4 and m.kw["imgsz"] == 320
    assert d.boxes_xyxy.tolist() == [[1.0, 1.0, 3.0, 3.0]] and d.scores.tolist() == pytest.approx([0.9])


@pytest.mark.slow
def test_one_epoch_training_smoke_run(tmp_path, no_network):
    import json

    from survey.synthetic import CanopySpec, write_yolo_dataset
    from survey.training import train

    data = write_yolo_dataset(tmp_path / "ds", 4, 2, CanopySpec(width_px=160, height_px=160, gsd_mm_px=1.0))
    result = train(data, tmp_path / "out", epochs=1, imgsz=160, batch=4)
    assert (tmp_path / "out" / "best.pt").is_file()
    summary = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert set(summary) >= {"precision", "recall", "map50", "map50_95", "weights"}
    assert 0.0 <= result.map50 <= 1.0
    assert no_network == []
    from survey.counting.yolo import YoloDetector

    YoloDetector.load(result.weights, imgsz=160).detect(np.zeros((160, 160, 3), np.uint8))


def test_training_refuses_dataset_with_download_key_or_missing_split(tmp_path):
    from survey.training import TrainingError, train

    bad = tmp_path / "d.yaml"
    bad.write_text("path: /nonexistent\ntrain: images/train\nval: images/val\nnames: {0: h}\n")
    with pytest.raises(TrainingError, match="not found"):
        train(bad, tmp_path / "o", epochs=1)
    bad.write_text(f"path: {tmp_path}\ntrain: .\nval: .\nnames: {{0: h}}\ndownload: https://x/y.zip\n")
    with pytest.raises(TrainingError, match="download"):
        train(bad, tmp_path / "o", epochs=1)


def test_gwhd_csv_conversion_holds_out_whole_domains(tmp_path):
    from survey.training import TrainingError, gwhd_to_yolo

    imgs = tmp_path / "images"
    imgs.mkdir()
    for n in ("a.png", "b.png", "c.png"):
        (imgs / n).write_bytes(b"x")
    csv_path = tmp_path / "competition_train.csv"
    csv_path.write_text(
        "image_name,BoxesString,domain\n"
        "a.png,0 0 512 256;100 100 200 300,Arvalis_1\n"
        "b.png,no_box,Arvalis_1\n"
        "c.png,10 20 30 40,Ethz_1\n"
    )
    data = gwhd_to_yolo([csv_path], imgs, tmp_path / "yolo", val_domains=["Ethz_1"])
    out = tmp_path / "yolo"
    assert sorted(p.name for p in (out / "images" / "train").iterdir()) == ["a.png", "b.png"]
    assert [p.name for p in (out / "images" / "val").iterdir()] == ["c.png"]
    assert (out / "labels" / "train" / "a.txt").read_text().split("\n")[
        0
    ] == "0 0.250000 0.125000 0.500000 0.250000"
    assert (out / "labels" / "train" / "b.txt").read_text() == ""
    assert "Ethz_1" in data.read_text()
    other = tmp_path / "val.csv"
    other.write_text("image_name,BoxesString,domain\nc.png,10 20 30 40,Ethz_1\n")
    train_csv = tmp_path / "train.csv"
    train_csv.write_text("image_name,BoxesString,domain\na.png,no_box,Arvalis_1\n")
    gwhd_to_yolo([train_csv], imgs, tmp_path / "y3", val_csv_paths=[other])
    assert [p.name for p in (tmp_path / "y3" / "images" / "val").iterdir()] == ["c.png"]
    with pytest.raises(TrainingError, match="not in the CSVs"):
        gwhd_to_yolo([csv_path], imgs, tmp_path / "y2", val_domains=["Nope"])
