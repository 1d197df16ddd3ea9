"""Build a `Detector` from command-line style options (shared by `survey count`, `serve`, bench).

YOLO weights beside a model card (``NAME.card.json``, `survey.counting.model_card`) are checked
against the card's SHA-256 before loading, and the card's inference settings (confidence
threshold chosen on the validation split, tile and overlap for its GSD) are the defaults; an
explicit option wins. With ``backend="auto"`` an ONNX export beside the weights whose stamp
matches them (`survey export-model`) is used through ONNX Runtime, else PyTorch/Ultralytics.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from survey.counting.blob import BlobDetector
from survey.counting.detector import Detector
from survey.counting.tiling import TiledDetector

if TYPE_CHECKING:
    from survey.counting.model_card import ModelCard

DETECTOR_KINDS = ("yolo", "blob")
BACKENDS = ("auto", "torch", "onnx")
_DEFAULT_CONF, _DEFAULT_TILE_PX, _DEFAULT_OVERLAP_PX = 0.25, 640, 192


def build_detector(
    kind: str = "yolo",
    weights: str | Path | None = None,
    conf: float | None = None,
    imgsz: int = 640,
    tile_px: int | None = None,
    overlap_px: int | None = None,
    gsd_mm_px: float | None = None,
    backend: str = "auto",
) -> Detector:
    """A detector, tiled when ``tile_px > 0`` (a frame smaller than a tile is one tile).

    ``yolo`` takes ``weights`` (an existing .pt; checked before Ultralytics is touched; None = the
    shipped detector, `survey.counting.model_card.shipped_weights`). ``conf``, ``tile_px`` and
    ``overlap_px`` default to the model card's, else 0.25 / 640 / 192. ``blob`` is the classical
    baseline, scaled to ``gsd_mm_px`` when given.
    """
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r} (choose from {', '.join(BACKENDS)})")
    if kind == "yolo":
        from survey.counting.model_card import shipped_weights, verified_weights

        card: ModelCard | None
        if weights is None:
            path, card = shipped_weights()
        else:
            from survey.counting.yolo import resolve_weights

            path, card = verified_weights(resolve_weights(weights))
        inf = card.inference if card is not None else None
        conf = conf if conf is not None else (inf.conf if inf else _DEFAULT_CONF)
        tile_px = tile_px if tile_px is not None else (inf.tile_px if inf else _DEFAULT_TILE_PX)
        overlap_px = (
            overlap_px if overlap_px is not None else (inf.overlap_px if inf else _DEFAULT_OVERLAP_PX)
        )
        iou = inf.iou if inf else 0.6
        base = _yolo_backend(path, backend, conf, iou, tile_px if tile_px > 0 else imgsz)
    elif kind == "blob":
        base = BlobDetector.for_gsd(gsd_mm_px) if gsd_mm_px else BlobDetector()
    else:
        raise ValueError(f"unknown detector {kind!r} (choose from {', '.join(DETECTOR_KINDS)})")
    tile_px = _DEFAULT_TILE_PX if tile_px is None else tile_px
    overlap_px = _DEFAULT_OVERLAP_PX if overlap_px is None else overlap_px
    if tile_px > 0:
        return TiledDetector(base, tile_px=tile_px, overlap_px=min(overlap_px, tile_px - 1))
    return base


def _yolo_backend(weights: Path, backend: str, conf: float, iou: float, imgsz: int) -> Detector:
    from survey.counting.onnx_detector import OnnxDetector, OnnxModelError, matching_onnx, onnx_path_for

    if backend in ("auto", "onnx"):
        onnx = matching_onnx(weights)
        if onnx is not None:
            return OnnxDetector.load(onnx, conf=conf, iou=iou)
        if backend == "onnx":
            raise OnnxModelError(
                f"no ONNX export of {weights} that matches it at {onnx_path_for(weights)} "
                "(run `survey export-model`; onnxruntime must be installed)"
            )
    from survey.counting.yolo import YoloDetector  # lazy: imports torch

    return YoloDetector.load(weights, conf=conf, iou=iou, imgsz=imgsz)


def add_detector_arguments(p: argparse.ArgumentParser, weights_required: bool = False) -> None:
    p.add_argument(
        "--weights",
        metavar="PATH.pt",
        required=weights_required,
        help="trained YOLOv8 weights (default: the shipped detector, survey/models/)",
    )
    p.add_argument(
        "--detector",
        choices=DETECTOR_KINDS,
        default="yolo",
        help="yolo (default) or blob (classical colour baseline, no weights)",
    )
    p.add_argument(
        "--backend",
        choices=BACKENDS,
        default="auto",
        help="auto (ONNX Runtime when an export matches the weights, else PyTorch), torch, onnx",
    )
    p.add_argument(
        "--conf",
        type=float,
        default=None,
        help="confidence threshold (default: the model card's, chosen on validation; else 0.25)",
    )
    p.add_argument(
        "--tile",
        type=int,
        default=None,
        metavar="PX",
        help="tile size for large frames, 0 = one resized pass (default: the model card's, else 640)",
    )
    p.add_argument(
        "--overlap",
        type=int,
        default=None,
        metavar="PX",
        help="tile overlap, at least the largest head in px (default: the model card's, else 192)",
    )
    p.add_argument("--imgsz", type=int, default=640, help="YOLO input size when not tiling")


def detector_from_args(args: argparse.Namespace, gsd_mm_px: float | None = None) -> Detector:
    return build_detector(
        args.detector,
        args.weights,
        args.conf,
        args.imgsz,
        args.tile,
        args.overlap,
        gsd_mm_px,
        getattr(args, "backend", "auto"),
    )
