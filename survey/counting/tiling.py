"""Tiled inference for large frames (a 20 MP survey photo), and the single-resized-pass contrast.

A detector trained on 640-px crops at one ground sampling distance sees heads at that pixel size
only if a 5184 x 3888 frame is cut into tiles at native resolution; shrinking the whole frame to
640 px makes a 30-px head 4 px wide and it is lost (`ResizedDetector` shows this).

Our slicer (the default, chosen over SAHI after `python -m survey.counting.compare_slicers`, see
docs/yield.md):

1. tiles of ``tile_px`` with ``overlap_px`` between neighbours; the last row/column is shifted back
   inside the frame, so every tile has full size (as SAHI's grid does);
2. in each tile, boxes that touch an edge shared with a neighbouring tile are dropped: when
   ``overlap_px`` is at least the largest head, a head cut by that edge lies whole inside the
   neighbour, which reports it — this is what stops a head on a seam being counted twice, or as
   two halves;
3. the remaining boxes are moved to frame coordinates and merged by greedy NMS (IoU) *across
   tiles only*, which removes heads seen whole in two overlapping tiles; boxes of one tile were
   already de-duplicated by the detector, and overlapping heads in a dense stand stay two heads.

SAHI merges globally — also boxes from the same slice — and its default (GREEDYNMM on
intersection-over-smaller) fuses neighbouring heads in dense canopies, which undercounts.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from PIL import Image

from survey.counting.detections import Detections, MatchMetric, greedy_nms
from survey.counting.detector import Detector, check_rgb_image


@dataclass(frozen=True)
class Tile:
    """A window [x0, x1) x [y0, y1) of the frame, px."""

    x0: int
    y0: int
    x1: int
    y1: int


def _starts(size: int, tile: int, stride: int) -> list[int]:
    if size <= tile:
        return [0]
    starts = list(range(0, size - tile, stride))
    starts.append(size - tile)  # last tile shifted back inside the frame
    return sorted(set(starts))


def tile_grid(width_px: int, height_px: int, tile_px: int, overlap_px: int) -> list[Tile]:
    """Tiles covering a frame, row by row. ``0 <= overlap_px < tile_px``."""
    if tile_px < 32:
        raise ValueError(f"tile_px={tile_px}: too small")
    if not (0 <= overlap_px < tile_px):
        raise ValueError(f"overlap_px={overlap_px}: need 0 <= overlap < tile ({tile_px})")
    stride = tile_px - overlap_px
    xs = _starts(width_px, tile_px, stride)
    ys = _starts(height_px, tile_px, stride)
    return [Tile(x, y, min(x + tile_px, width_px), min(y + tile_px, height_px)) for y in ys for x in xs]


def _interior_edge_mask(
    boxes: np.ndarray, tile: Tile, width_px: int, height_px: int, margin_px: float
) -> np.ndarray:
    """True for boxes (tile coordinates) touching a tile edge that another tile overlaps."""
    w, h = tile.x1 - tile.x0, tile.y1 - tile.y0
    touch = np.zeros(boxes.shape[0], dtype=bool)
    if tile.x0 > 0:
        touch |= boxes[:, 0] <= margin_px
    if tile.y0 > 0:
        touch |= boxes[:, 1] <= margin_px
    if tile.x1 < width_px:
        touch |= boxes[:, 2] >= w - margin_px
    if tile.y1 < height_px:
        touch |= boxes[:, 3] >= h - margin_px
    return touch


@dataclass
class TiledDetector:
    """Runs ``detector`` on overlapping tiles and merges the boxes (see the module docstring).

    ``overlap_px`` must be at least the largest head in pixels for seam handling to be exact.
    ``drop_edge_boxes=False`` with ``metric=IOS`` gives a SAHI-like merge, for comparison.
    ``progress`` is called after each tile with (done, total).
    """

    detector: Detector
    tile_px: int = 640
    overlap_px: int = 192
    merge_iou: float = 0.5
    metric: MatchMetric = MatchMetric.IOU
    drop_edge_boxes: bool = True
    edge_margin_px: float = 2.0
    progress: Callable[[int, int], None] | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        tile_grid(self.tile_px, self.tile_px, self.tile_px, self.overlap_px)  # validates

    def tiles(self, width_px: int, height_px: int) -> list[Tile]:
        return tile_grid(width_px, height_px, self.tile_px, self.overlap_px)

    def detect(self, image_rgb: np.ndarray) -> Detections:
        img = check_rgb_image(image_rgb)
        h, w = img.shape[:2]
        tiles = self.tiles(w, h)
        parts, tile_of = [], []
        for k, (t, d) in enumerate(zip(tiles, self._detect_tiles(img, tiles)), start=1):
            if self.drop_edge_boxes and len(d):
                d = d.select(~_interior_edge_mask(d.boxes_xyxy, t, w, h, self.edge_margin_px))
            parts.append(d.shifted(t.x0, t.y0))
            tile_of.append(np.full(len(d), k))
            if self.progress is not None:
                self.progress(k, len(tiles))
        merged = Detections.concatenate(parts)
        groups = np.concatenate(tile_of) if tile_of else np.zeros(0, int)
        # Only boxes from different tiles can be duplicates (see greedy_nms).
        return greedy_nms(merged, self.merge_iou, self.metric, groups=groups)

    def _detect_tiles(self, img: np.ndarray, tiles: list[Tile]):
        """Each tile's detections, in order; through ``detect_batch`` when the detector has one."""
        batch = getattr(self.detector, "detect_batch", None)
        if batch is None:
            for t in tiles:
                yield self.detector.detect(np.ascontiguousarray(img[t.y0 : t.y1, t.x0 : t.x1]))
            return
        n = max(1, int(getattr(self.detector, "batch", 8)))
        for k in range(0, len(tiles), n):
            yield from batch([img[t.y0 : t.y1, t.x0 : t.x1] for t in tiles[k : k + n]])


def resize_rgb(image_rgb: np.ndarray, width_px: int, height_px: int) -> np.ndarray:
    """Area-averaged resize (Pillow's BOX filter for shrinking), RGB in, RGB out."""
    im = Image.fromarray(check_rgb_image(image_rgb))
    return np.asarray(im.resize((width_px, height_px), Image.Resampling.BOX), dtype=np.uint8)


@dataclass
class ResizedDetector:
    """One pass over the whole frame shrunk so its long side is ``long_side_px`` (the naive way).

    For YOLO this is what ``model(frame, imgsz=640)`` does internally; it is here to show the
    heads it loses, not to be used.
    """

    detector: Detector
    long_side_px: int = 1024

    def detect(self, image_rgb: np.ndarray) -> Detections:
        img = check_rgb_image(image_rgb)
        h, w = img.shape[:2]
        s = self.long_side_px / max(h, w)
        if s >= 1.0:
            return self.detector.detect(img)
        nw, nh = max(1, round(w * s)), max(1, round(h * s))
        return self.detector.detect(resize_rgb(img, nw, nh)).scaled(w / nw, h / nh)
