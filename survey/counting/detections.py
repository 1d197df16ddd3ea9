"""Detections as arrays, and the box maths shared by tiling, merging and evaluation (numpy only)."""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np


@dataclass(frozen=True)
class Detections:
    """Boxes in pixel coordinates of the image they were found in.

    ``boxes_xyxy``: (N, 4) float, x1 y1 x2 y2 (x right, y down, px); ``scores``: (N,) in 0..1.
    """

    boxes_xyxy: np.ndarray
    scores: np.ndarray

    def __post_init__(self) -> None:
        boxes = np.asarray(self.boxes_xyxy, dtype=np.float64).reshape(-1, 4)
        scores = np.asarray(self.scores, dtype=np.float64).reshape(-1)
        if boxes.shape[0] != scores.shape[0]:
            raise ValueError(f"{boxes.shape[0]} boxes but {scores.shape[0]} scores")
        object.__setattr__(self, "boxes_xyxy", boxes)
        object.__setattr__(self, "scores", scores)

    @classmethod
    def empty(cls) -> Detections:
        return cls(np.zeros((0, 4)), np.zeros(0))

    @classmethod
    def concatenate(cls, parts: list[Detections]) -> Detections:
        if not parts:
            return cls.empty()
        return cls(np.concatenate([p.boxes_xyxy for p in parts]), np.concatenate([p.scores for p in parts]))

    def __len__(self) -> int:
        return int(self.scores.shape[0])

    def shifted(self, dx_px: float, dy_px: float) -> Detections:
        """The same boxes moved by (dx, dy) px — tile coordinates to frame coordinates."""
        return Detections(self.boxes_xyxy + np.array([dx_px, dy_px, dx_px, dy_px]), self.scores)

    def scaled(self, sx: float, sy: float) -> Detections:
        return Detections(self.boxes_xyxy * np.array([sx, sy, sx, sy]), self.scores)

    def select(self, keep: np.ndarray) -> Detections:
        return Detections(self.boxes_xyxy[keep], self.scores[keep])

    def above(self, conf: float) -> Detections:
        """Only detections with score >= conf."""
        return self.select(self.scores >= conf)


def box_area(boxes_xyxy: np.ndarray) -> np.ndarray:
    b = np.asarray(boxes_xyxy, dtype=np.float64).reshape(-1, 4)
    return np.clip(b[:, 2] - b[:, 0], 0, None) * np.clip(b[:, 3] - b[:, 1], 0, None)


def pairwise_intersection(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N, M) intersection areas of boxes a (N, 4) and b (M, 4)."""
    a = np.asarray(a, dtype=np.float64).reshape(-1, 4)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 4)
    w = np.minimum(a[:, None, 2], b[None, :, 2]) - np.maximum(a[:, None, 0], b[None, :, 0])
    h = np.minimum(a[:, None, 3], b[None, :, 3]) - np.maximum(a[:, None, 1], b[None, :, 1])
    return np.clip(w, 0, None) * np.clip(h, 0, None)


def pairwise_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N, M) intersection over union."""
    inter = pairwise_intersection(a, b)
    union = box_area(a)[:, None] + box_area(b)[None, :] - inter
    return np.where(union > 0, inter / np.where(union > 0, union, 1.0), 0.0)


def pairwise_ios(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N, M) intersection over the smaller box (SAHI's "IOS")."""
    inter = pairwise_intersection(a, b)
    smaller = np.minimum(box_area(a)[:, None], box_area(b)[None, :])
    return np.where(smaller > 0, inter / np.where(smaller > 0, smaller, 1.0), 0.0)


class MatchMetric(str, Enum):
    """How two boxes are judged the same object when merging tiles."""

    IOU = "iou"
    IOS = "ios"


def greedy_nms(
    dets: Detections,
    threshold: float,
    metric: MatchMetric = MatchMetric.IOU,
    groups: np.ndarray | None = None,
) -> Detections:
    """Greedy non-maximum suppression: keep the best-scoring box, drop those matching it.

    With ``groups`` (one int per box, e.g. the tile it came from), a box only suppresses boxes of
    *other* groups: boxes of one tile were already de-duplicated by the detector's own NMS, and
    two overlapping heads in one tile are two heads, not a duplicate.

    O(N²) in the worst case, vectorised per kept box; a 20 MP frame with a few thousand heads
    merges in well under a second.
    """
    n = len(dets)
    if n == 0:
        return dets
    boxes = dets.boxes_xyxy
    order = np.argsort(-dets.scores, kind="stable")
    boxes = boxes[order]
    grp = None if groups is None else np.asarray(groups).reshape(-1)[order]
    areas = box_area(boxes)
    suppressed = np.zeros(n, dtype=bool)
    keep = []
    for i in range(n):
        if suppressed[i]:
            continue
        keep.append(i)
        rest = np.arange(i + 1, n)
        rest = rest[~suppressed[rest]]
        if grp is not None:
            rest = rest[grp[rest] != grp[i]]
        if rest.size == 0:
            continue
        bi = boxes[i]
        w = np.minimum(bi[2], boxes[rest, 2]) - np.maximum(bi[0], boxes[rest, 0])
        h = np.minimum(bi[3], boxes[rest, 3]) - np.maximum(bi[1], boxes[rest, 1])
        inter = np.clip(w, 0, None) * np.clip(h, 0, None)
        touching = inter > 0
        if not touching.any():
            continue
        rest, inter = rest[touching], inter[touching]
        if metric is MatchMetric.IOU:
            denom = areas[i] + areas[rest] - inter
        else:
            denom = np.minimum(areas[i], areas[rest])
        match = inter >= threshold * np.where(denom > 0, denom, np.inf)
        suppressed[rest[match]] = True
    return dets.select(order[np.asarray(keep, dtype=int)])


# A 20 MP frame at 1.7 mm/px holds ~23,000 heads: one dense (N, M) float matrix of them is 4 GB
# and IoU needs several, so the evaluations below work on blocks of rows of at most this many pairs.
MAX_PAIRS_PER_BLOCK = 1 << 22


def _row_blocks(n_rows: int, n_cols: int, max_pairs: int) -> range:
    return range(0, n_rows, max(1, max_pairs // max(1, n_cols)))


def match_to_truth(
    pred_xyxy: np.ndarray,
    true_xyxy: np.ndarray,
    iou_threshold: float = 0.5,
    max_pairs: int = MAX_PAIRS_PER_BLOCK,
) -> tuple[int, int, int]:
    """One-to-one greedy matching at IoU >= threshold: returns (TP, FP, FN).

    Predictions are taken in the given order (pass them sorted by score). The IoU matrix is built
    a block of rows at a time (``max_pairs`` entries), so memory stays bounded on a whole frame.
    """
    pred = np.asarray(pred_xyxy, dtype=np.float64).reshape(-1, 4)
    true = np.asarray(true_xyxy, dtype=np.float64).reshape(-1, 4)
    if pred.shape[0] == 0 or true.shape[0] == 0:
        return 0, pred.shape[0], true.shape[0]
    taken = np.zeros(true.shape[0], dtype=bool)
    tp = 0
    step = _row_blocks(pred.shape[0], true.shape[0], max_pairs).step
    for start in range(0, pred.shape[0], step):
        iou = pairwise_iou(pred[start : start + step], true)
        for row_iou in iou:
            row = np.where(taken, -1.0, row_iou)
            j = int(np.argmax(row))
            if row[j] >= iou_threshold:
                taken[j] = True
                tp += 1
    return tp, pred.shape[0] - tp, true.shape[0] - tp


def count_fragment_pairs(
    boxes_xyxy: np.ndarray, ios_min: float = 0.8, iou_max: float = 0.5, max_pairs: int = MAX_PAIRS_PER_BLOCK
) -> int:
    """Pairs of boxes where one lies almost inside the other (IoS >= ``ios_min``) but they are not
    the same box (IoU < ``iou_max``): a head cut by a tile edge reported beside the whole head.
    Counted a block of rows at a time (bounded memory)."""
    b = np.asarray(boxes_xyxy, dtype=np.float64).reshape(-1, 4)
    n = b.shape[0]
    total = 0
    blocks = _row_blocks(n, n, max_pairs)
    for start in blocks:
        blk = b[start : start + blocks.step]
        hit = (pairwise_ios(blk, b) >= ios_min) & (pairwise_iou(blk, b) < iou_max)
        rows = np.arange(start, start + blk.shape[0])[:, None]
        total += int((hit & (np.arange(n)[None, :] > rows)).sum())  # each pair once (j > i)
    return total
