"""Ultralytics YOLOv8 behind the `Detector` port (the thesis's detector, Appendix H.2).

Colour order: `Detector.detect` takes RGB. Ultralytics treats a numpy array as **BGR** (the
``cv2.imread`` convention) and flips it to RGB itself, so we pass ``image_rgb[..., ::-1]``;
passing RGB straight in would swap the red and blue channels the model was trained on.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from survey.counting.detections import Detections
from survey.counting.detector import WeightsNotFoundError, check_rgb_image
from survey.counting.offline import import_ultralytics

MODEL_CONFIGS = ("yolov8n.yaml", "yolov8s.yaml", "yolov8m.yaml")


def resolve_weights(weights: str | Path) -> Path:
    """An existing weights file as an absolute path, or `WeightsNotFoundError`.

    Ultralytics, given a path that does not exist, queries GitHub and tries to download it;
    offline that waits on timeouts before failing, so we check first.
    """
    p = Path(weights).expanduser()
    if not p.is_file():
        raise WeightsNotFoundError(
            f"weights file not found: {p} (pass --weights PATH to a trained .pt file; "
            "`survey train` writes one, and nothing is downloaded)"
        )
    if p.suffix != ".pt":
        raise WeightsNotFoundError(f"{p}: expected a PyTorch .pt weights file")
    return p.resolve()


def load_yolo(model: str | Path) -> Any:
    """An ``ultralytics.YOLO``: from a model config name (``yolov8n.yaml``, untrained, built
    locally) or from an existing ``.pt`` file. Never downloads."""
    name = str(model)
    path = None if name in MODEL_CONFIGS else resolve_weights(model)  # fail fast, before torch loads
    ultralytics = import_ultralytics()
    return ultralytics.YOLO(name if path is None else str(path))


@dataclass
class YoloDetector:
    """YOLOv8 detector around a loaded ``ultralytics.YOLO`` (use `YoloDetector.load` for a path).

    ``imgsz``: network input size (px); tiles of that size are not resized. ``conf``: confidence
    threshold; ``iou``: YOLO's own NMS threshold; ``max_det``: cap per call (Ultralytics defaults
    to 300, too few for a dense 1024-px tile).
    """

    model: Any
    conf: float = 0.25
    iou: float = 0.6
    imgsz: int = 640
    max_det: int = 1000
    device: str = "cpu"

    def __post_init__(self) -> None:
        if not (0.0 <= self.conf <= 1.0):
            raise ValueError(f"conf={self.conf}: need 0..1")

    @classmethod
    def load(cls, weights: str | Path, **kwargs: Any) -> YoloDetector:
        """Load weights (an existing .pt, or a model config name for an untrained net)."""
        return cls(load_yolo(weights), **kwargs)

    def detect(self, image_rgb: np.ndarray) -> Detections:
        img = check_rgb_image(image_rgb)
        bgr = np.ascontiguousarray(img[..., ::-1])  # Ultralytics wants BGR ndarrays (module doc)
        results = self.model.predict(
            bgr,
            conf=self.conf,
            iou=self.iou,
            imgsz=self.imgsz,
            max_det=self.max_det,
            device=self.device,
            verbose=False,
        )
        boxes = results[0].boxes
        return Detections(boxes.xyxy.cpu().numpy(), boxes.conf.cpu().numpy())
