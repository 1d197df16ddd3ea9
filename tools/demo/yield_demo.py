"""End-to-end yield demo on synthetic photos: the shipped detector → count (tiled) → yield.

    python -m tools.demo.yield_demo [--out out/yield-demo] [--photos 4]

Renders ``--photos`` synthetic 1280 x 960 canopies at the HERO9's 1.7 mm/px (3.55 m² each), counts
them with the shipped YOLOv8n (survey/models/, nothing trained or downloaded), writes annotated
copies, and estimates the field's yield with the thesis's kernels per head and kernel weight
(28, 0.034 g) — printing the detector's counts beside the true ones (every head in the photo's
area), so its bias is visible rather than hidden.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from tabulate import tabulate

from survey.counting.count import count_images
from survey.counting.factory import build_detector
from survey.synthetic import CanopySpec, generate_canopy, write_image
from survey.yield_model import field_estimate

GSD_MM_PX = 1.7  # HERO9 at 4 m, nadir


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m tools.demo.yield_demo")
    p.add_argument("--out", default="out/yield-demo")
    p.add_argument("--photos", type=int, default=4)
    a = p.parse_args(argv)
    out = Path(a.out)
    truth, paths = {}, []
    for i in range(a.photos):
        spec = CanopySpec(width_px=1280, height_px=960, gsd_mm_px=GSD_MM_PX, heads_per_m2=350 + 40 * i)
        c = generate_canopy(spec, seed=20_000 + i)
        path = write_image(out / "photos" / f"photo_{i:02d}.png", c.image_rgb)
        truth[str(path)] = len(c.heads)
        paths.append(path)
    det = build_detector("yolo", None)  # the shipped detector, its card's threshold and tiles
    summary = count_images(paths, det, gsd_mm_px=GSD_MM_PX, annotate_dir=out / "annotated", progress=True)
    rows = [(Path(r.path).name, truth[r.path], r.heads, f"{r.heads_per_m2:.0f}") for r in summary.counted]
    print(tabulate(rows, headers=("photo", "true heads", "detected", "detected heads/m²")))
    # counted with a GSD: every row has its area and density
    fe = field_estimate([r.heads_per_m2 for r in summary.counted if r.heads_per_m2 is not None], 28, 0.034)
    true_fe = field_estimate(
        [truth[r.path] / r.area_m2 for r in summary.counted if r.area_m2 is not None], 28, 0.034
    )
    result = {
        "detected": fe.to_dict(),
        "true_heads": true_fe.to_dict(),
        "weights": "shipped (survey/models/)",
    }
    (out / "yield.json").write_text(json.dumps(result, indent=2) + "\n")
    lo, hi = fe.yield_t_ha_ci95 or (float("nan"), float("nan"))
    print(
        f"\nyield from detections: {fe.estimate.yield_t_ha:.2f} t/ha (95 % interval {lo:.2f}–{hi:.2f}); "
        f"from the true heads: {true_fe.estimate.yield_t_ha:.2f} t/ha"
    )
    print(f"annotated photos in {out / 'annotated'}, results in {out / 'yield.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
