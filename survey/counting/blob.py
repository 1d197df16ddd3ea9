"""A classical wheat-head detector: yellow-ness threshold, erosion to split touching heads, blobs.

It is the baseline a learned detector must beat, and — being deterministic, fast and free of
torch — the stand-in `Detector` for tests of tiling, merging, counting and the capture service.
Heads are told from leaves and soil by colour: ripening heads are yellow (R and G high, B low),
leaves are green (R low), soil is brown (G low). The feature, scaled by brightness so that it is
insensitive to exposure, is

    f = (min(R, G) − B) / max(R, G, B)

It is tuned on `survey.synthetic` canopies; on real photographs use YOLO.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from survey.counting.detections import Detections
from survey.counting.detector import check_rgb_image


@dataclass(frozen=True)
class BlobDetector:
    """Colour-blob head detector. Sizes in px of the image it is given.

    ``threshold``: minimum feature f; ``erode_px``: erosion that separates touching heads (boxes
    are grown back by the same amount); ``min_area_px``: smallest blob (after erosion) kept.
    """

    threshold: float = 0.28
    min_brightness: float = 0.25
    erode_px: int = 3
    min_area_px: int = 60

    def __post_init__(self) -> None:
        if not (0.0 < self.threshold < 1.0) or self.erode_px < 0 or self.min_area_px < 1:
            raise ValueError(f"invalid BlobDetector parameters: {self}")

    @classmethod
    def for_gsd(cls, gsd_mm_px: float) -> BlobDetector:
        """Parameters scaled from the 0.5 mm/px tuning to another ground sampling distance."""
        s = 0.5 / gsd_mm_px
        return cls(erode_px=max(0, round(3 * s)), min_area_px=max(1, round(60 * s * s)))

    def feature(self, image_rgb: np.ndarray) -> np.ndarray:
        """Per-pixel yellow-ness f (H, W) float32 in about -1..1."""
        img = check_rgb_image(image_rgb).astype(np.float32) * (1.0 / 255.0)
        r, g, b = img[..., 0], img[..., 1], img[..., 2]
        mx = np.maximum(np.maximum(r, g), b)
        f = (np.minimum(r, g) - b) / (mx + 1e-3)
        f[mx < self.min_brightness] = -1.0
        return f

    def detect(self, image_rgb: np.ndarray) -> Detections:
        f = self.feature(image_rgb)
        mask = f > self.threshold
        if self.erode_px > 0:
            mask = ndimage.binary_erosion(mask, structure=np.ones((3, 3), bool), iterations=self.erode_px)
        labels, n = ndimage.label(mask)
        if n == 0:
            return Detections.empty()
        areas = np.bincount(labels.ravel(), minlength=n + 1)
        mean_f = ndimage.mean(f, labels, index=np.arange(1, n + 1))
        h, w = mask.shape
        e = self.erode_px
        boxes, scores = [], []
        for i, sl in enumerate(ndimage.find_objects(labels), start=1):
            if sl is None or areas[i] < self.min_area_px:
                continue
            ys, xs = sl
            boxes.append(
                (max(0, xs.start - e), max(0, ys.start - e), min(w, xs.stop + e), min(h, ys.stop + e))
            )
            # A confidence-like score: how far the blob's mean colour is above the threshold.
            scores.append(float(np.clip(0.5 + (mean_f[i - 1] - self.threshold), 0.0, 1.0)))
        return Detections(np.asarray(boxes, float).reshape(-1, 4), np.asarray(scores, float))
