"""The shipped detector: its card matches its bytes, it loads offline, counts at the HERO9 GSD,
and its ONNX export gives the same detections as PyTorch (within 1 %)."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from survey.counting.model_card import MODELS_DIR, SHIPPED_NAME, shipped_weights

from .yield_helpers import vision_available

pytestmark = [
    pytest.mark.vision,
    pytest.mark.skipif(not vision_available(), reason="vision extra not installed"),
]


def _photo(seed=5, px=(1280, 960), density=450.0):
    from survey.synthetic.canopy import generate_canopy, randomized_spec

    spec = randomized_spec(np.random.default_rng(seed), *px, gsd_mm_px=1.7, heads_per_m2=density)
    return generate_canopy(spec, seed=seed)


def test_shipped_weights_match_their_card_and_are_small():
    w, card = shipped_weights()
    assert w.stat().st_size == card.size_bytes < 10_000_000
    assert card.command.startswith("survey train --preset hero9")
    assert card.inference.gsd_mm_px_range[0] <= 1.7 <= card.inference.gsd_mm_px_range[1]
    assert 0.0 < card.inference.conf < 1.0 and card.epochs >= 1


def test_shipped_detector_counts_a_photo_at_1_7_mm_px(no_network):
    from survey.counting.factory import build_detector

    photo = _photo()
    n = len(build_detector("yolo", None, backend="torch").detect(photo.image_rgb))
    assert abs(n - len(photo.heads)) <= 0.2 * len(photo.heads)
    assert no_network == []


def test_a_tampered_weights_file_is_refused_before_loading(tmp_path, capsys):
    from survey.counting import cli

    w = tmp_path / f"{SHIPPED_NAME}.pt"
    shutil.copyfile(MODELS_DIR / f"{SHIPPED_NAME}.pt", w)
    shutil.copyfile(MODELS_DIR / f"{SHIPPED_NAME}.card.json", tmp_path / f"{SHIPPED_NAME}.card.json")
    with open(w, "r+b") as fh:  # flip one byte
        fh.seek(1000)
        b = fh.read(1)
        fh.seek(1000)
        fh.write(bytes([b[0] ^ 0xFF]))
    img = tmp_path / "p.png"
    from survey.synthetic import write_image

    write_image(img, _photo(px=(200, 150)).image_rgb)
    assert cli.main([str(img), "--weights", str(w), "--no-progress"]) == 2
    assert "does not match its model card" in capsys.readouterr().err


def test_onnx_export_gives_the_pytorch_detections(tmp_path, no_network):
    pytest.importorskip("onnxruntime")
    from survey.counting.detections import match_to_truth
    from survey.counting.factory import build_detector
    from survey.counting.onnx_detector import OnnxDetector, export_onnx, matching_onnx

    w = tmp_path / f"{SHIPPED_NAME}.pt"
    shutil.copyfile(MODELS_DIR / f"{SHIPPED_NAME}.pt", w)
    shutil.copyfile(MODELS_DIR / f"{SHIPPED_NAME}.card.json", tmp_path / f"{SHIPPED_NAME}.card.json")
    assert matching_onnx(w) is None
    export_onnx(w, imgsz=640)
    assert matching_onnx(w) is not None
    onnx_det = build_detector("yolo", w)  # auto: the matching export is used
    assert isinstance(onnx_det.detector, OnnxDetector)
    torch_det = build_detector("yolo", w, backend="torch")
    img = _photo().image_rgb
    a, b = torch_det.detect(img), onnx_det.detect(img)
    assert abs(len(a) - len(b)) <= 0.01 * len(a)
    tp, _, _ = match_to_truth(b.boxes_xyxy[np.argsort(-b.scores)], a.boxes_xyxy, 0.9)
    assert tp >= 0.99 * len(a)
    # an export of other weights is not used
    w.write_bytes(w.read_bytes() + b"\0")
    assert matching_onnx(w) is None
    assert no_network == []
