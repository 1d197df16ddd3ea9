"""Write synthetic canopies as an Ultralytics/YOLO detection dataset.

Layout (the one Appendix H.1 trains on)::

    ROOT/data.yaml
    ROOT/images/{train,val}/NNNN.png
    ROOT/labels/{train,val}/NNNN.txt   # one "0 cx cy w h" line per head, normalised to 0..1
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

from survey.synthetic.canopy import CanopySpec, generate_canopy

CLASS_NAME = "wheat_head"


def write_image(path: Path, image_rgb: np.ndarray) -> Path:
    """Save an (H, W, 3) uint8 RGB array; the format follows the suffix (PNG, JPEG …)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    options: dict[str, Any] = {"quality": 92} if path.suffix.lower() in (".jpg", ".jpeg") else {}
    Image.fromarray(np.ascontiguousarray(image_rgb, dtype=np.uint8)).save(path, **options)
    return path


def yolo_label_lines(boxes_xyxy: np.ndarray, width_px: int, height_px: int) -> list[str]:
    """YOLO label lines ``class cx cy w h`` (normalised) for pixel boxes (N, 4) x1 y1 x2 y2."""
    lines = []
    for x1, y1, x2, y2 in np.asarray(boxes_xyxy, dtype=float).reshape(-1, 4):
        cx, cy = (x1 + x2) / 2 / width_px, (y1 + y2) / 2 / height_px
        bw, bh = (x2 - x1) / width_px, (y2 - y1) / height_px
        lines.append(f"0 {cx:.6f} {cy:.6f} {bw:.6f} {bh:.6f}")
    return lines


def write_yolo_dataset(
    root: Path,
    n_train: int,
    n_val: int,
    spec: CanopySpec | None = None,
    seed: int = 0,
    density_range_per_m2: tuple[float, float] | None = (150.0, 700.0),
    spec_sampler: Callable[[np.random.Generator], CanopySpec] | None = None,
    progress: Callable[[int, int], object] | None = None,
) -> Path:
    """Render ``n_train + n_val`` canopies into ``root`` and return the path of ``data.yaml``.

    Each image gets its own head density drawn uniformly from ``density_range_per_m2`` (None keeps
    ``spec.heads_per_m2``) so a counter is trained and judged over sparse and dense stands.
    Images are seeded ``seed + index``: the same call writes the same dataset.
    ``spec_sampler(rng)``, when given, draws each image's whole spec instead (domain randomisation,
    e.g. `survey.synthetic.canopy.randomized_spec`; its GSD and density come from it too).
    ``progress(done, total)`` is called after each image.
    """
    if n_train < 1 or n_val < 1:
        raise ValueError(f"need at least one train and one val image (got {n_train}, {n_val})")
    spec = spec or CanopySpec(width_px=640, height_px=640)
    root = Path(root).resolve()
    rng = np.random.default_rng(seed)
    done, total = 0, n_train + n_val
    for split, n, offset in (("train", n_train, 0), ("val", n_val, n_train)):
        for i in range(n):
            s = spec
            if spec_sampler is not None:
                s = spec_sampler(rng)
            elif density_range_per_m2 is not None:
                s = dataclasses.replace(spec, heads_per_m2=float(rng.uniform(*density_range_per_m2)))
            canopy = generate_canopy(s, seed=seed + offset + i)
            write_image(root / "images" / split / f"{i:04d}.png", canopy.image_rgb)
            label = root / "labels" / split / f"{i:04d}.txt"
            label.parent.mkdir(parents=True, exist_ok=True)
            label.write_text("\n".join(yolo_label_lines(canopy.boxes_xyxy, s.width_px, s.height_px)) + "\n")
            done += 1
            if progress is not None:
                progress(done, total)
    data_yaml = root / "data.yaml"
    data_yaml.write_text(
        f"# synthetic wheat canopy, GSD {'randomised' if spec_sampler else spec.gsd_mm_px} mm/px "
        "(survey.synthetic)\n"
        f"path: {root}\ntrain: images/train\nval: images/val\nnames:\n  0: {CLASS_NAME}\n"
    )
    return data_yaml
