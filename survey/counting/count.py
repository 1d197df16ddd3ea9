"""Count heads over many image files: per-image results, skipped files reported, never aborting.

The core of `survey count`; the CLI (`survey.counting.cli`) only parses flags and prints.
"""

from __future__ import annotations

import time
from collections.abc import Iterable
from dataclasses import asdict, dataclass
from pathlib import Path

from survey.counting.annotate import save_annotated
from survey.counting.detector import Detector, ImageReadError
from survey.counting.imageio import load_image_rgb


@dataclass(frozen=True)
class ImageCount:
    """One file's result. ``error`` is set (and ``heads`` is None) when the file was skipped."""

    path: str
    heads: int | None
    width_px: int | None = None
    height_px: int | None = None
    area_m2: float | None = None
    heads_per_m2: float | None = None
    seconds: float | None = None
    annotated: str | None = None
    error: str | None = None

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class CountSummary:
    images: tuple[ImageCount, ...]

    @property
    def counted(self) -> tuple[ImageCount, ...]:
        return tuple(r for r in self.images if r.error is None)

    @property
    def skipped(self) -> tuple[ImageCount, ...]:
        return tuple(r for r in self.images if r.error is not None)

    @property
    def total_heads(self) -> int:
        return sum(r.heads or 0 for r in self.counted)

    @property
    def total_area_m2(self) -> float | None:
        areas = [r.area_m2 for r in self.counted if r.area_m2 is not None]
        return sum(areas) if areas and len(areas) == len(self.counted) else None

    @property
    def mean_heads_per_m2(self) -> float | None:
        """Total heads over total area (pooled density)."""
        a = self.total_area_m2
        return self.total_heads / a if a else None

    def to_dict(self) -> dict:
        return {
            "images": [r.to_dict() for r in self.images],
            "n_counted": len(self.counted),
            "n_skipped": len(self.skipped),
            "total_heads": self.total_heads,
            "total_area_m2": self.total_area_m2,
            "heads_per_m2": self.mean_heads_per_m2,
        }


def count_images(
    paths: Iterable[Path],
    detector: Detector,
    area_m2: float | None = None,
    gsd_mm_px: float | None = None,
    annotate_dir: Path | None = None,
    progress: bool = False,
) -> CountSummary:
    """Count heads in each file. ``area_m2`` (each image's ground area) or ``gsd_mm_px`` gives density.

    Unreadable files (empty, not an image, corrupt) are recorded with their error and skipped.
    """
    if area_m2 is not None and gsd_mm_px is not None:
        raise ValueError("give area_m2 or gsd_mm_px, not both")
    paths = list(paths)
    it: Iterable[Path] = paths
    if progress:
        from tqdm import tqdm

        it = tqdm(paths, desc="counting", unit="img")
    results = []
    for p in it:
        t0 = time.perf_counter()
        try:
            img = load_image_rgb(p)
        except ImageReadError as exc:
            results.append(ImageCount(str(p), None, error=str(exc)))
            continue
        h, w = img.shape[:2]
        dets = detector.detect(img)
        area = (
            area_m2
            if area_m2 is not None
            else (w * h * (gsd_mm_px / 1000.0) ** 2 if gsd_mm_px is not None else None)
        )
        ann = str(save_annotated(img, dets, annotate_dir, p)) if annotate_dir is not None else None
        results.append(
            ImageCount(
                str(p),
                len(dets),
                w,
                h,
                area,
                len(dets) / area if area else None,
                round(time.perf_counter() - t0, 4),
                ann,
            )
        )
    return CountSummary(tuple(results))
