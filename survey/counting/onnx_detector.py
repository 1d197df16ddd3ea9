"""The detector on ONNX Runtime: `survey export-model` and `OnnxDetector` (faster CPU counting).

``export_onnx(weights)`` has Ultralytics write the network as ONNX (dynamic batch and size, no
graph simplifier: that would pip-install onnxslim) and stamps the source weights' SHA-256 into
the model's metadata (``source_sha256``). `onnx_path_for` is where it goes: beside the weights,
``NAME.onnx``. The counting factory uses it when it is there and its stamp matches the weights —
a stale export of other weights is ignored, never silently used.

`OnnxDetector` reproduces Ultralytics' own pre- and post-processing for a tile: RGB → float
0..1 NCHW, pad to a multiple of 32 with grey 114 (bottom/right), confidence filter, class-agnostic
NMS at IoU ``iou`` (one class), boxes clipped to the image, at most ``max_det``. `detect_batch`
runs several tiles in one call, which `TiledDetector` uses; that batching plus ONNX Runtime's
CPU kernels is where the speed comes from (measured by `make bench`, benchmarks.counting).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from survey.counting.detections import Detections, greedy_nms
from survey.counting.detector import CountingError, VisionStackMissingError, check_rgb_image
from survey.counting.model_card import sha256_file

SOURCE_SHA_KEY = "source_sha256"
_PAD_GREY = 114
_STRIDE = 32


class OnnxModelError(CountingError, ValueError):
    """The ONNX file is missing, unreadable, or was exported from other weights."""


def onnx_path_for(weights: str | Path) -> Path:
    return Path(weights).with_suffix(".onnx")


def _import_ort():
    try:
        import onnxruntime as ort
    except ImportError as exc:
        raise VisionStackMissingError(
            f"onnxruntime is not installed ({exc}); pip install onnxruntime"
        ) from None
    return ort


def export_onnx(weights: str | Path, out: str | Path | None = None, imgsz: int = 320) -> Path:
    """Export ``weights`` (.pt) to ONNX at ``out`` (default `onnx_path_for`), stamped with its SHA-256."""
    import onnx

    from survey.counting.yolo import load_yolo

    weights = Path(weights)
    target = Path(out) if out is not None else onnx_path_for(weights)
    digest = sha256_file(weights)
    yolo = load_yolo(weights)
    written = Path(
        yolo.export(format="onnx", imgsz=imgsz, dynamic=True, simplify=False, device="cpu", verbose=False)
    )
    model = onnx.load(str(written))
    meta = {p.key: p for p in model.metadata_props}
    if SOURCE_SHA_KEY in meta:
        meta[SOURCE_SHA_KEY].value = digest
    else:
        entry = model.metadata_props.add()
        entry.key, entry.value = SOURCE_SHA_KEY, digest
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = target.with_suffix(".onnx.tmp")
    onnx.save(model, str(tmp))
    tmp.replace(target)
    if written.resolve() != target.resolve() and written.is_file():
        written.unlink()
    return target


def onnx_source_sha(path: str | Path) -> str | None:
    """The ``source_sha256`` stamp of an exported model (None if absent)."""
    ort = _import_ort()
    try:
        sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    except Exception as exc:  # onnxruntime raises its own untyped errors for a bad file
        raise OnnxModelError(f"{path}: not a readable ONNX model ({exc})") from None
    return sess.get_modelmeta().custom_metadata_map.get(SOURCE_SHA_KEY)


def matching_onnx(weights: str | Path) -> Path | None:
    """The export beside ``weights`` if there is one, onnxruntime is installed, and its stamp matches."""
    p = onnx_path_for(weights)
    if not p.is_file():
        return None
    try:
        _import_ort()
        return p if onnx_source_sha(p) == sha256_file(weights) else None
    except (VisionStackMissingError, OnnxModelError):
        return None


@dataclass
class OnnxDetector:
    """YOLOv8 on ONNX Runtime (CPU) behind the `Detector` port; same settings as `YoloDetector`."""

    session: Any
    conf: float = 0.25
    iou: float = 0.6
    max_det: int = 1000
    batch: int = 8
    input_name: str = field(init=False, default="images")

    def __post_init__(self) -> None:
        if not (0.0 <= self.conf <= 1.0):
            raise ValueError(f"conf={self.conf}: need 0..1")
        self.input_name = self.session.get_inputs()[0].name

    @classmethod
    def load(cls, path: str | Path, threads: int | None = None, **kwargs: Any) -> OnnxDetector:
        ort = _import_ort()
        p = Path(path)
        if not p.is_file():
            raise OnnxModelError(f"ONNX model not found: {p} (make it with `survey export-model`)")
        opts = ort.SessionOptions()
        if threads is None:
            import torch

            threads = torch.get_num_threads()
        opts.intra_op_num_threads = max(1, int(threads))
        opts.inter_op_num_threads = 1
        try:
            sess = ort.InferenceSession(str(p), sess_options=opts, providers=["CPUExecutionProvider"])
        except Exception as exc:
            raise OnnxModelError(f"{p}: not a readable ONNX model ({exc})") from None
        return cls(sess, **kwargs)

    def detect(self, image_rgb: np.ndarray) -> Detections:
        return self.detect_batch([image_rgb])[0]

    def detect_batch(self, images_rgb: Sequence[np.ndarray]) -> list[Detections]:
        """Detections for each image; images of one size go through the network together."""
        imgs = [check_rgb_image(im) for im in images_rgb]
        out: list[Detections | None] = [None] * len(imgs)
        by_shape: dict[tuple[int, int], list[int]] = {}
        for i, im in enumerate(imgs):
            by_shape.setdefault(im.shape[:2], []).append(i)
        for (h, w), idx in by_shape.items():
            ph, pw = -(-h // _STRIDE) * _STRIDE, -(-w // _STRIDE) * _STRIDE
            for k in range(0, len(idx), self.batch):
                chunk = idx[k : k + self.batch]
                x: np.ndarray = np.full((len(chunk), ph, pw, 3), _PAD_GREY, dtype=np.uint8)
                for j, i in enumerate(chunk):
                    x[j, :h, :w] = imgs[i]
                x = np.ascontiguousarray(x.transpose(0, 3, 1, 2), dtype=np.float32) / 255.0
                pred = self.session.run(None, {self.input_name: x})[0]  # (B, 4 + classes, anchors)
                for j, i in enumerate(chunk):
                    out[i] = self._postprocess(pred[j], w, h)
        return [d if d is not None else Detections.empty() for d in out]

    def _postprocess(self, pred: np.ndarray, w: int, h: int) -> Detections:
        scores = pred[4:].max(axis=0)
        keep = scores > self.conf
        if not keep.any():
            return Detections.empty()
        cx, cy, bw, bh = pred[0, keep], pred[1, keep], pred[2, keep], pred[3, keep]
        boxes = np.stack([cx - bw / 2, cy - bh / 2, cx + bw / 2, cy + bh / 2], axis=1).astype(np.float64)
        boxes[:, [0, 2]] = boxes[:, [0, 2]].clip(0, w)
        boxes[:, [1, 3]] = boxes[:, [1, 3]].clip(0, h)
        dets = greedy_nms(Detections(boxes, scores[keep].astype(np.float64)), self.iou)
        if len(dets) > self.max_det:
            dets = dets.select(np.argsort(-dets.scores, kind="stable")[: self.max_det])
        return dets


# ---------------------------------------------------------------- `survey export-model`


def _handle(args) -> int:
    import sys

    from survey.counting.model_card import shipped_weights, verified_weights
    from survey.counting.yolo import resolve_weights

    try:
        if args.weights:
            weights, card = verified_weights(resolve_weights(args.weights))
        else:
            weights, card = shipped_weights()
        imgsz = args.imgsz or (card.inference.tile_px if card is not None else 640)
        out = export_onnx(weights, args.out, imgsz=imgsz)
    except CountingError as exc:
        print(f"survey export-model: error: {exc}", file=sys.stderr)
        return 2
    print(
        f"wrote {out} ({out.stat().st_size / 1e6:.1f} MB, from {weights.name}, SHA-256 "
        f"{sha256_file(weights)[:16]}…); `survey count`/`serve` use it when it lies beside the weights"
    )
    return 0


def add_arguments(p) -> None:
    p.add_argument("--weights", metavar="PATH.pt", help="weights to export (default: the shipped detector)")
    p.add_argument(
        "--out", metavar="PATH.onnx", help="default: beside the weights, NAME.onnx (where it is used)"
    )
    p.add_argument("--imgsz", type=int, default=None, help="export size (default: the card's tile size)")
    p.set_defaults(func=_handle)


def register(subparsers):
    """Add `survey export-model` to the survey CLI."""
    from survey.subcommand import add_subcommand

    return add_subcommand(
        subparsers,
        "export-model",
        "export the detector to ONNX for faster CPU counting",
        __doc__,
        add_arguments,
    )


def main(argv=None) -> int:
    from survey.subcommand import run_standalone

    return run_standalone("survey export-model", add_arguments, argv)


if __name__ == "__main__":
    raise SystemExit(main())
