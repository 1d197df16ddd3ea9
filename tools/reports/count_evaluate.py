"""Measure the detector on synthetic canopies: counting error, and slicers on a 20 MP frame.

    python -m tools.reports.count_evaluate [--weights W] [--json FILE] [--write-docs docs/yield.md]
    python -m tools.reports.count_evaluate --from-json FILE --write-docs docs/yield.md

1. **Counting on held-out images**: ``--n-test`` synthetic 640-px images (seeds never used in
   training, densities 150–700 heads/m²): MAE, signed bias, RMSE, rRMSE in heads per image and
   R², for YOLO and for the blob baseline.
2. **A 5184 x 3888 frame** at the training GSD: recall (IoU ≥ 0.5, one-to-one), count and time for
   our slicer, SAHI (default GREEDYNMM/IOS, and NMS/IOU), the same model on 1024-px crops (GWHD's
   image size; heads on crop borders are cut) and one resized pass over the whole frame.

With ``--write-docs FILE`` the tables replace the text between ``<!-- eval:begin -->`` and
``<!-- eval:end -->`` in FILE, so the numbers in the docs are the ones this command printed.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from survey.counting.detections import Detections, count_fragment_pairs, match_to_truth
from survey.counting.tiling import ResizedDetector, TiledDetector
from survey.synthetic import CanopySpec, generate_canopy

TEST_SEED0 = 10_000  # training uses seeds 0..n_train+n_val


def count_metrics(pred: list[int], true: list[int]) -> dict:
    """MAE, bias (mean pred − true), RMSE, rRMSE = RMSE / mean(true), R² (heads per image)."""
    p, t = np.asarray(pred, float), np.asarray(true, float)
    err = p - t
    ss_tot = float(((t - t.mean()) ** 2).sum())
    return {
        "n_images": len(t),
        "mean_true": round(float(t.mean()), 2),
        "MAE": round(float(np.abs(err).mean()), 2),
        "bias": round(float(err.mean()), 2),
        "RMSE": round(float(math.sqrt((err**2).mean())), 2),
        "rRMSE": round(float(math.sqrt((err**2).mean()) / t.mean()), 3),
        "R2": round(1.0 - float((err**2).sum()) / ss_tot, 3) if ss_tot > 0 else None,
    }


def frame_scores(dets: Detections, truth: np.ndarray) -> dict:
    """Recall and precision (one-to-one, IoU >= 0.5), count error, and fragment pairs.

    A fragment pair is two detections where one lies almost inside the other (IoS >= 0.8) but
    they do not match (IoU < 0.5): typically a head cut by a tile edge reported beside the whole
    head — the seam double count that tiling must avoid.
    """
    order = np.argsort(-dets.scores)
    tp, fp, fn = match_to_truth(dets.boxes_xyxy[order], truth, 0.5)
    frag = count_fragment_pairs(dets.boxes_xyxy, 0.8, 0.5)
    return {
        "heads": len(dets),
        "count_error_pct": round(100.0 * (len(dets) - len(truth)) / len(truth), 1),
        "recall": round(tp / max(1, len(truth)), 3),
        "precision": round(tp / max(1, tp + fp), 3),
        "fragment_pairs": frag,
    }


class SahiSlicer:
    """SAHI's sliced prediction over an Ultralytics model (numpy input is RGB for SAHI)."""

    def __init__(
        self,
        yolo_model,
        tile_px: int,
        overlap_ratio: float,
        conf: float,
        postprocess: str = "GREEDYNMM",
        metric: str = "IOS",
    ) -> None:
        from sahi import AutoDetectionModel

        self.model = AutoDetectionModel.from_pretrained(
            model_type="ultralytics",
            model=yolo_model,
            confidence_threshold=conf,
            device="cpu",
            image_size=tile_px,
        )
        self.tile_px, self.overlap, self.post, self.metric = tile_px, overlap_ratio, postprocess, metric

    def detect(self, image_rgb: np.ndarray) -> Detections:
        from sahi.predict import get_sliced_prediction

        res = get_sliced_prediction(
            image_rgb,
            self.model,
            slice_height=self.tile_px,
            slice_width=self.tile_px,
            overlap_height_ratio=self.overlap,
            overlap_width_ratio=self.overlap,
            perform_standard_pred=False,
            postprocess_type=self.post,
            postprocess_match_metric=self.metric,
            verbose=0,
        )
        preds = res.object_prediction_list
        boxes = np.array([p.bbox.to_xyxy() for p in preds]).reshape(-1, 4)
        return Detections(boxes, np.array([p.score.value for p in preds]))


def _display_path(p: Path) -> str:
    try:
        return str(Path(p).resolve().relative_to(Path.cwd()))
    except ValueError:
        return str(p)


def evaluate(
    weights: Path,
    n_test: int,
    gsd_mm_px: float,
    conf: float,
    frame_density: float,
    counting_only: bool = False,
) -> dict:
    from survey.counting.blob import BlobDetector
    from survey.counting.yolo import YoloDetector

    yolo = YoloDetector.load(weights, conf=conf, imgsz=640)
    blob = BlobDetector.for_gsd(gsd_mm_px)
    rng = np.random.default_rng(TEST_SEED0)
    truth: list[Any] = []
    by_det: dict[str, list[Any]] = {"YOLOv8n": [], "blob baseline": []}
    for i in range(n_test):
        spec = CanopySpec(
            width_px=640, height_px=640, gsd_mm_px=gsd_mm_px, heads_per_m2=float(rng.uniform(150, 700))
        )
        c = generate_canopy(spec, seed=TEST_SEED0 + i)
        truth.append(c.count)
        by_det["YOLOv8n"].append(len(yolo.detect(c.image_rgb)))
        by_det["blob baseline"].append(len(blob.detect(c.image_rgb)))
    counting = {name: count_metrics(pred, truth) for name, pred in by_det.items()}
    from survey.counting.model_card import card_path_for, read_card

    summary = Path(weights).with_name("metrics.json")
    training = json.loads(summary.read_text()) if summary.is_file() else None
    if card_path_for(weights).is_file():
        card = read_card(card_path_for(weights))
        training = {
            **card.validation["tiles"],
            "epochs": card.epochs,
            "imgsz": card.imgsz,
            "seconds": card.train_seconds,
        }
    if training:
        training = {
            k: training[k]
            for k in ("precision", "recall", "map50", "map50_95", "epochs", "imgsz", "seconds")
            if k in training
        }
    if counting_only:
        return {
            "weights": _display_path(weights),
            "gsd_mm_px": gsd_mm_px,
            "conf": conf,
            "training": training,
            "counting": counting,
        }

    spec = CanopySpec(width_px=5184, height_px=3888, gsd_mm_px=gsd_mm_px, heads_per_m2=frame_density)
    frame = generate_canopy(spec, seed=TEST_SEED0 + 999)
    img, gt = frame.image_rgb, frame.boxes_xyxy
    overlap_px = int(math.ceil(spec.max_head_extent_px / 32) * 32)
    slicers: dict[str, Any] = {
        f"ours: tiles 640, overlap {overlap_px} px, edge-drop + NMS": TiledDetector(yolo, 640, overlap_px),
        f"SAHI GREEDYNMM/IOS 0.5 (default), overlap {overlap_px / 640:.2f}": SahiSlicer(
            yolo.model, 640, overlap_px / 640, conf
        ),
        f"SAHI NMS/IOU 0.5, overlap {overlap_px / 640:.2f}": SahiSlicer(
            yolo.model, 640, overlap_px / 640, conf, "NMS", "IOU"
        ),
        f"ours: tiles 1024, overlap {overlap_px} px (same input size as the crops)": TiledDetector(
            dataclasses.replace(yolo, imgsz=1024), 1024, overlap_px
        ),
        "1024-px crops (GWHD size), no overlap, native scale": None,
        "one pass, frame resized to 640": ResizedDetector(dataclasses.replace(yolo), 640),
    }
    crop_yolo = dataclasses.replace(yolo, imgsz=1024)  # a 1024 crop at native scale, not shrunk
    frame_rows = []
    for name, det in slicers.items():
        t0 = time.perf_counter()
        if det is None:
            parts = [
                crop_yolo.detect(np.ascontiguousarray(img[y : y + 1024, x : x + 1024])).shifted(x, y)
                for y in range(0, img.shape[0], 1024)
                for x in range(0, img.shape[1], 1024)
            ]
            dets = Detections.concatenate(parts)
        else:
            dets = det.detect(img)
        frame_rows.append(
            {"method": name, **frame_scores(dets, gt), "seconds": round(time.perf_counter() - t0, 1)}
        )
    return {
        "weights": _display_path(weights),
        "gsd_mm_px": gsd_mm_px,
        "conf": conf,
        "training": training,
        "counting": counting,
        "frame": {
            "size": "5184x3888",
            "heads_per_m2": frame_density,
            "true_heads": frame.count,
            "rows": frame_rows,
        },
    }


def to_markdown(res: dict) -> str:
    """The evaluation section of docs/yield.md from `res` (as `evaluate` returns it or --json saved
    it); the prose lives in docs/templates/count_evaluation*.md."""
    from tabulate import tabulate

    from tools.templates import render

    c_rows = [{"detector": k, **v} for k, v in res["counting"].items()]
    md = ""
    if res.get("training"):
        t = {k: round(v, 3) if isinstance(v, float) else v for k, v in res["training"].items()}
        md += (
            render(
                "count_evaluation_training.md",
                training_table=tabulate([t], headers="keys", tablefmt="github"),
            )
            + "\n"
        )
    md += render(
        "count_evaluation.md",
        gsd_mm_px=res["gsd_mm_px"],
        conf=res["conf"],
        counting_table=tabulate(c_rows, headers="keys", tablefmt="github"),
    )
    if "frame" not in res:
        return md
    f = res["frame"]
    return md + render(
        "count_evaluation_frame.md",
        size=f["size"],
        heads_per_m2=f["heads_per_m2"],
        true_heads=f["true_heads"],
        frame_table=tabulate(f["rows"], headers="keys", tablefmt="github"),
    )


def replace_between(path: Path, begin: str, end: str, body: str) -> None:
    """Replace the text between two marker lines of a document (the markers stay)."""
    text = path.read_text()
    if begin not in text or end not in text:
        raise SystemExit(f"{path}: markers {begin} / {end} not found")
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    path.write_text(f"{head}{begin}\n{body}{end}{tail}")


def write_docs(path: Path, md: str) -> None:
    replace_between(
        path,
        "<!-- eval:begin -->",
        "<!-- eval:end -->",
        f"<!-- written by `python -m tools.reports.count_evaluate` -->\n\n{md}\n",
    )


def main() -> int:
    from survey.counting.model_card import shipped_weights, verified_weights

    p = argparse.ArgumentParser(prog="python -m tools.reports.count_evaluate")
    p.add_argument("--weights", help="default: the shipped detector (survey/models/)")
    p.add_argument("--n-test", type=int, default=20)
    p.add_argument("--conf", type=float, default=None, help="default: the model card's threshold, else 0.25")
    p.add_argument(
        "--gsd-mm-px", type=float, default=1.7, help="GSD of the test images (default 1.7, HERO9 at 4 m)"
    )
    p.add_argument("--frame-density", type=float, default=400.0)
    p.add_argument("--json", metavar="FILE", help="also write the results as JSON")
    p.add_argument("--write-docs", metavar="FILE.md")
    p.add_argument("--from-json", metavar="FILE", help="re-print (and --write-docs) results saved by --json")
    a = p.parse_args()
    if a.from_json:
        res = json.loads(Path(a.from_json).read_text())
    else:
        weights, card = verified_weights(Path(a.weights)) if a.weights else shipped_weights()
        conf = a.conf if a.conf is not None else (card.inference.conf if card else 0.25)
        res = evaluate(weights, a.n_test, a.gsd_mm_px, conf, a.frame_density)
    md = to_markdown(res)
    print(md)
    if a.json:
        Path(a.json).write_text(json.dumps(res, indent=2) + "\n")
    if a.write_docs:
        write_docs(Path(a.write_docs), md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
