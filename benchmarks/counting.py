"""Counting throughput on 20 MP frames with tiling, on this CPU (rows for `make bench`).

``counting_benchmark()`` returns one row per detector: the median seconds per 5184 x 3888 frame
(over ``repeats`` runs, the first warm-up run not counted) and images per second. The YOLO row
uses the shipped detector when present, else an untrained ``yolov8n.yaml`` (same network, same
cost per tile; it simply finds nothing) so no training is needed to benchmark.

``onnx_benchmark()`` times the shipped detector on one 20 MP frame at 1.7 mm/px through PyTorch
(Ultralytics, tile by tile) and through ONNX Runtime (`survey.counting.onnx_detector`, tiles in
batches), same tiles, same threads, alternating runs, and reports both, their ratio and how far
the ONNX detections are from PyTorch's (count difference and one-to-one IoU ≥ 0.5 agreement).
"""

from __future__ import annotations

import statistics
import time
from pathlib import Path
from typing import Any

FRAME_W_PX, FRAME_H_PX = 5184, 3888


def _time(detector, image, repeats: int) -> tuple[float, int]:
    n = len(detector.detect(image))  # warm-up (model load, first-call allocations)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        detector.detect(image)
        times.append(time.perf_counter() - t0)
    return statistics.median(times), n


def counting_benchmark(
    repeats: int = 3, include_yolo: bool = True, frame_px: tuple[int, int] = (FRAME_W_PX, FRAME_H_PX)
) -> list[dict]:
    """Rows: ``name``, ``median_s`` per frame, ``images_per_s``, ``tiles``, ``heads``, ``repeats``."""
    from survey.counting.blob import BlobDetector
    from survey.counting.tiling import TiledDetector, tile_grid
    from survey.synthetic import CanopySpec, generate_canopy
    from survey.training import DEMO_GSD_MM_PX

    w_px, h_px = frame_px
    frame = generate_canopy(
        CanopySpec(width_px=w_px, height_px=h_px, gsd_mm_px=DEMO_GSD_MM_PX, heads_per_m2=400), seed=2026
    ).image_rgb
    rows = []
    cases = [
        ("blob baseline, tiles 640/96", lambda: TiledDetector(BlobDetector.for_gsd(DEMO_GSD_MM_PX), 640, 96))
    ]
    if include_yolo:

        def yolo():
            from survey.counting.model_card import MODELS_DIR, SHIPPED_NAME
            from survey.counting.offline import project_cache_dir
            from survey.counting.yolo import YoloDetector

            shipped = MODELS_DIR / f"{SHIPPED_NAME}.pt"
            cached = sorted((project_cache_dir() / "demo_model").glob("*/best.pt"))
            weights = shipped if shipped.is_file() else (cached[-1] if cached else "yolov8n.yaml")
            return TiledDetector(YoloDetector.load(weights, imgsz=640), 640, 96), weights

        cases.append(("YOLOv8n, tiles 640/96", yolo))
    for name, make in cases:
        built = make()
        det, note = built if isinstance(built, tuple) else (built, None)
        median_s, heads = _time(det, frame, repeats)
        row = {
            "name": f"count {w_px * h_px / 1e6:.0f} MP frame: {name}",
            "median_s": round(median_s, 3),
            "images_per_s": round(1.0 / median_s, 3),
            "frame_px": f"{w_px}x{h_px}",
            "tiles": len(tile_grid(w_px, h_px, 640, 96)),
            "heads": heads,
            "repeats": repeats,
        }
        if note is not None:
            row["weights"] = str(note)
        rows.append(row)
    return rows


ONNX_FRAME_GSD_MM_PX = 1.7


def onnx_benchmark(
    repeats: int = 3,
    frame_px: tuple[int, int] = (FRAME_W_PX, FRAME_H_PX),
    threads: int = 2,
    weights: Path | None = None,
    quick: bool = False,
) -> list[dict]:
    """PyTorch vs ONNX Runtime on one frame, side by side (module docstring). Exports if needed.

    ``quick``: one timed run each (a smoke run, not a number to quote)."""
    repeats = 1 if quick else repeats
    import numpy as np
    import torch

    from survey.counting.detections import match_to_truth
    from survey.counting.factory import build_detector
    from survey.counting.model_card import shipped_weights, verified_weights
    from survey.counting.onnx_detector import export_onnx, matching_onnx
    from survey.synthetic.canopy import generate_canopy, randomized_spec

    torch.set_num_threads(threads)
    w, card = verified_weights(weights) if weights is not None else shipped_weights()
    if matching_onnx(w) is None:
        export_onnx(w, imgsz=card.inference.tile_px if card else 320)
    w_px, h_px = frame_px
    spec = randomized_spec(
        np.random.default_rng(2026), w_px, h_px, gsd_mm_px=ONNX_FRAME_GSD_MM_PX, heads_per_m2=450.0
    )
    frame = generate_canopy(spec, seed=2026).image_rgb
    dets: dict[str, Any] = {
        "pytorch (ultralytics)": build_detector("yolo", w, backend="torch"),
        "onnxruntime": build_detector("yolo", w, backend="onnx"),
    }
    out = {name: d.detect(frame) for name, d in dets.items()}  # warm-up, and the detections compared
    times: dict[str, list[float]] = {name: [] for name in dets}
    for _ in range(repeats):  # alternate, so a load spike on the shared machine hits both
        for name, d in dets.items():
            t0 = time.perf_counter()
            d.detect(frame)
            times[name].append(time.perf_counter() - t0)
    ref = out["pytorch (ultralytics)"]
    rows = []
    base_s = statistics.median(times["pytorch (ultralytics)"])
    for name, d in dets.items():
        med = statistics.median(times[name])
        o = out[name]
        tp, _, _ = match_to_truth(o.boxes_xyxy[np.argsort(-o.scores)], ref.boxes_xyxy, 0.5)
        rows.append(
            {
                "name": f"count {w_px * h_px / 1e6:.0f} MP frame at {ONNX_FRAME_GSD_MM_PX} mm/px: {name}",
                "median_s": round(med, 3),
                "images_per_s": round(1.0 / med, 3),
                "speedup_vs_pytorch": round(base_s / med, 2),
                "heads": len(o),
                "count_diff_vs_pytorch_pct": round(100.0 * (len(o) - len(ref)) / max(1, len(ref)), 2),
                "matched_to_pytorch_pct": round(100.0 * tp / max(1, len(ref)), 2),
                "tiles": len(d.tiles(w_px, h_px)),
                "threads": threads,
                "repeats": repeats,
                "weights": w.name,
            }
        )
    return rows


def main() -> int:
    import argparse

    from tabulate import tabulate

    p = argparse.ArgumentParser(prog="python -m benchmarks.counting")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--no-yolo", action="store_true")
    p.add_argument("--onnx", action="store_true", help="PyTorch vs ONNX Runtime on a 20 MP frame instead")
    p.add_argument(
        "--write-docs",
        metavar="FILE.md",
        help="with --onnx: put the table between <!-- bench:begin --> and <!-- bench:end --> in FILE",
    )
    a = p.parse_args()
    rows = onnx_benchmark(a.repeats) if a.onnx else counting_benchmark(a.repeats, include_yolo=not a.no_yolo)
    print(tabulate(rows, headers="keys"))
    if a.write_docs and a.onnx:
        from tools.reports.count_evaluate import replace_between

        md = tabulate(
            [{k: v for k, v in r.items() if k != "weights"} for r in rows], headers="keys", tablefmt="github"
        )
        replace_between(
            Path(a.write_docs),
            "<!-- bench:begin -->",
            "<!-- bench:end -->",
            f"<!-- written by `python -m benchmarks.counting --onnx --write-docs` -->\n\n{md}\n",
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
