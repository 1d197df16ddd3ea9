"""Box maths, NMS, the tile grid, and tiled counting with the deterministic blob detector."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from survey.counting.blob import BlobDetector
from survey.counting.detections import (
    Detections,
    MatchMetric,
    greedy_nms,
    match_to_truth,
    pairwise_ios,
    pairwise_iou,
)
from survey.counting.tiling import ResizedDetector, TiledDetector, tile_grid
from survey.synthetic import CanopySpec, HeadPlacement, generate_canopy

from .yield_helpers import clean_spec


def test_iou_and_ios_known_values():
    a = np.array([[0, 0, 10, 10]])
    b = np.array([[5, 0, 15, 10], [0, 0, 5, 5], [20, 20, 30, 30]])
    assert pairwise_iou(a, b)[0] == pytest.approx([50 / 150, 25 / 100, 0.0])
    assert pairwise_ios(a, b)[0] == pytest.approx([0.5, 1.0, 0.0])


def test_nms_keeps_best_of_duplicates_and_separate_boxes():
    d = Detections(np.array([[0, 0, 10, 10], [1, 0, 11, 10], [50, 50, 60, 60]]), np.array([0.6, 0.9, 0.5]))
    kept = greedy_nms(d, 0.5)
    assert len(kept) == 2 and 0.9 in kept.scores and 0.6 not in kept.scores


def test_nms_with_groups_only_merges_across_groups():
    # Two overlapping heads in one tile (IoU 0.54) stay two; the same box from another tile merges.
    b = np.array([[0, 0, 20, 10], [6, 0, 26, 10], [0, 0, 20, 10]])
    d = Detections(b, np.array([0.9, 0.8, 0.7]))
    assert len(greedy_nms(d, 0.5)) == 1
    kept = greedy_nms(d, 0.5, groups=np.array([1, 1, 2]))
    assert len(kept) == 2 and sorted(kept.scores.tolist()) == [0.8, 0.9]


boxes_strategy = st.lists(
    st.tuples(st.floats(0, 500), st.floats(0, 500), st.floats(2, 80), st.floats(2, 80), st.floats(0, 1)),
    min_size=0,
    max_size=40,
)


@settings(max_examples=80, deadline=None)
@given(boxes_strategy, st.floats(0.2, 0.8), st.sampled_from(list(MatchMetric)))
def test_nms_output_has_no_matching_pair_and_is_a_subset(raw, thr, metric):
    b = np.array([(x, y, x + w, y + h) for x, y, w, h, _ in raw]).reshape(-1, 4)
    s = np.array([c for *_, c in raw])
    kept = greedy_nms(Detections(b, s), thr, metric)
    if len(kept) > 1:
        m = (pairwise_iou if metric is MatchMetric.IOU else pairwise_ios)(kept.boxes_xyxy, kept.boxes_xyxy)
        np.fill_diagonal(m, 0)
        assert m.max() < thr
    for box in kept.boxes_xyxy:
        assert any(np.allclose(box, x) for x in b)
    if len(b):
        assert s.max() in kept.scores  # the best box always survives


@settings(max_examples=60, deadline=None)
@given(st.integers(40, 3000), st.integers(40, 3000), st.integers(64, 800), st.floats(0, 0.45))
def test_tile_grid_covers_frame_with_full_size_tiles(w, h, tile, frac):
    overlap = int(frac * tile)
    tiles = tile_grid(w, h, tile, overlap)
    cover = np.zeros((h, w), bool)
    for t in tiles:
        assert t.x1 - t.x0 == min(tile, w) and t.y1 - t.y0 == min(tile, h)
        assert t.x0 >= 0 and t.x1 <= w and t.y0 >= 0 and t.y1 <= h
        cover[t.y0 : t.y1, t.x0 : t.x1] = True
    assert cover.all()


def test_match_to_truth_counts():
    truth = np.array([[0, 0, 10, 10], [20, 20, 30, 30]])
    pred = np.array([[0, 0, 10, 11], [0, 0, 10, 10], [100, 100, 110, 110]])
    assert match_to_truth(pred, truth) == (1, 2, 1)


def _seam_heads(tiles, width, height):
    """Heads centred on interior tile edges (vertical and horizontal seams), spaced apart."""
    xs = sorted({t.x0 for t in tiles if t.x0 > 0} | {t.x1 for t in tiles if t.x1 < width})
    ys = sorted({t.y0 for t in tiles if t.y0 > 0} | {t.y1 for t in tiles if t.y1 < height})
    heads = []
    for i, x in enumerate(xs):
        for y in np.arange(90 + 40 * (i % 2), height - 90, 260):
            heads.append(HeadPlacement(float(x), float(y), 120.0, 30.0, angle_rad=0.3 * i))
    for j, y in enumerate(ys):
        for x in np.arange(200 + 60 * (j % 2), width - 90, 330):
            heads.append(HeadPlacement(float(x), float(y), 110.0, 28.0, angle_rad=1.2 + 0.4 * j))
    return heads


def _non_overlapping(heads, min_dist):
    kept = []
    for h in heads:
        if all(np.hypot(h.x_px - k.x_px, h.y_px - k.y_px) >= min_dist for k in kept):
            kept.append(h)
    return kept


def test_heads_on_seams_are_counted_once():
    w, h = 1700, 1250
    tiled = TiledDetector(BlobDetector(), tile_px=640, overlap_px=192)
    heads = _non_overlapping(_seam_heads(tiled.tiles(w, h), w, h), 130)
    canopy = generate_canopy(clean_spec(width_px=w, height_px=h), heads=heads)
    assert canopy.count == len(heads) >= 12
    # The whole frame in one pass at native resolution is the reference.
    assert len(BlobDetector().detect(canopy.image_rgb)) == canopy.count
    dets = tiled.detect(canopy.image_rgb)
    assert len(dets) == canopy.count
    tp, fp, fn = match_to_truth(dets.boxes_xyxy, canopy.boxes_xyxy, 0.7)
    assert (fp, fn) == (0, 0)


def test_without_edge_handling_seam_heads_are_double_counted():
    # The contrast that shows what drop_edge_boxes does: plain NMS keeps both halves of a cut head.
    w, h = 1700, 1250
    naive = TiledDetector(BlobDetector(), tile_px=640, overlap_px=192, drop_edge_boxes=False)
    heads = _non_overlapping(_seam_heads(naive.tiles(w, h), w, h), 130)
    canopy = generate_canopy(clean_spec(width_px=w, height_px=h), heads=heads)
    assert len(naive.detect(canopy.image_rgb)) > canopy.count


def test_tiled_equals_full_frame_on_a_realistic_canopy(sparse_canopies):
    for c in sparse_canopies:
        full = BlobDetector().detect(c.image_rgb)
        tiled = TiledDetector(BlobDetector(), tile_px=384, overlap_px=192).detect(c.image_rgb)
        # Identical up to blobs that a tile edge splits differently (erosion near the border).
        assert abs(len(tiled) - len(full)) <= max(1, 0.05 * len(full))


def test_progress_callback_sees_every_tile():
    seen = []
    img = generate_canopy(CanopySpec(width_px=700, height_px=500), seed=0).image_rgb
    TiledDetector(BlobDetector(), 320, 96, progress=lambda k, n: seen.append((k, n))).detect(img)
    assert seen[-1][0] == seen[-1][1] == len(seen) == len(tile_grid(700, 500, 320, 96))


def _recall(dets, canopy):
    tp, _, _ = match_to_truth(dets.boxes_xyxy[np.argsort(-dets.scores)], canopy.boxes_xyxy, 0.5)
    return tp / canopy.count


@pytest.mark.slow
def test_20mp_frame_tiling_vs_1024_crops_vs_single_resized_pass():
    """5184 x 3888 frame at the detector's scale (0.5 mm/px, heads 80-170 px long)."""
    spec = CanopySpec(width_px=5184, height_px=3888, heads_per_m2=120, leaf_cover=0.35)
    canopy = generate_canopy(spec, seed=11)
    det = BlobDetector()
    tiled = TiledDetector(det, tile_px=1024, overlap_px=192).detect(canopy.image_rgb)
    crops = []
    for y in range(0, 3888, 1024):
        for x in range(0, 5184, 1024):
            crops.append(
                det.detect(np.ascontiguousarray(canopy.image_rgb[y : y + 1024, x : x + 1024])).shifted(x, y)
            )
    crop_dets = Detections.concatenate(crops)
    resized = ResizedDetector(det, long_side_px=1024).detect(canopy.image_rgb)
    r_tiled, r_crops, r_resized = (_recall(d, canopy) for d in (tiled, crop_dets, resized))
    assert r_tiled >= r_crops
    assert r_resized < 0.5 * r_tiled
    assert len(resized) < 0.5 * len(tiled)


def _random_boxes(rng: np.random.Generator, n: int, extent: float = 400.0) -> np.ndarray:
    xy = rng.uniform(0, extent, (n, 2))
    wh = rng.uniform(5, 40, (n, 2))
    return np.hstack([xy, xy + wh])


@pytest.mark.parametrize("max_pairs", [1, 37, 10_000, 1 << 22])
def test_blockwise_matching_and_fragments_equal_the_dense_computation(max_pairs: int) -> None:
    from survey.counting.detections import count_fragment_pairs

    rng = np.random.default_rng(7)
    pred, true = _random_boxes(rng, 180), _random_boxes(rng, 150)
    pred = np.vstack([pred, pred[:20] * [1, 1, 1, 1] + [0, 0, -8, -8]])  # fragments inside whole boxes
    # dense references, written out independently of the block code
    iou = pairwise_iou(pred, true)
    taken, tp = np.zeros(len(true), bool), 0
    for i in range(len(pred)):
        cand = np.where(~taken & (iou[i] >= 0.5))[0]
        if cand.size:
            taken[cand[np.argmax(iou[i, cand])]] = True
            tp += 1
    assert match_to_truth(pred, true, 0.5, max_pairs=max_pairs) == (tp, len(pred) - tp, len(true) - tp)
    dense = int(np.triu((pairwise_ios(pred, pred) >= 0.8) & (pairwise_iou(pred, pred) < 0.5), k=1).sum())
    assert dense > 0
    assert count_fragment_pairs(pred, 0.8, 0.5, max_pairs=max_pairs) == dense
