"""Batch counting: manifest rows -> decode stage -> detector stage (one model per worker) -> store.

Both engines run the same two stages on the same column batches (dicts of numpy arrays, Ray
Data's ``numpy`` batch format):

* `decode_batch` (CPU, stateless): reads and decodes each image (`survey.counting.imageio`:
  a missing, empty or corrupt file becomes that image's ``error``, never a failed job) and
  computes its ground area from the GSD;
* `TileCounter` (a callable class: a Ray Data actor, or one object in the serial loop): builds
  its detector in ``__init__`` from a weights path or model config (a model object is never
  shipped to a worker: Ultralytics models stop pickling after the first predict), runs one
  warm-up predict, *then* sets torch's thread count to the CPUs it was given (Ultralytics'
  first predict resets it to ``min(8, os.cpu_count() - 1)``, the node's CPUs, not the worker's),
  and counts each image with the tiled detector (`survey.counting.tiling.TiledDetector`:
  640-px tiles, seam handling, cross-tile NMS); heads are attributed to the tile holding the
  box centre for the per-tile counts.

Engines: ``serial`` loops over batches in this process (no Ray imported); ``ray`` streams the
manifest through Ray Data (``map_batches`` for decode, an ``ActorPoolStrategy`` pool for the
detector, ``num_gpus`` per actor when asked) and the driver writes each finished batch to the
store as it arrives, so memory stays bounded by the blocks in flight. Ray Data restarts a dead
actor and retries its batch (``max_restarts=-1``, ``max_task_retries=-1``, its defaults for
actor pools); the store's upsert on (flight, image[, tile]) makes a retried batch land once.
Images already in the store are skipped before anything is read (resume).
"""

from __future__ import annotations

import json
import math
import sys
import time
from collections.abc import Iterator, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from survey.batch.manifest import ManifestRow
from survey.batch.store import BatchStore

MANIFEST_COLUMNS = ("field", "flight", "image", "path", "gsd_mm_px")


@dataclass(frozen=True)
class DetectorConfig:
    """How each worker builds its detector (small and picklable: this, not a model, travels).

    ``weights``: a trained ``.pt`` or a model config name (``yolov8n.yaml``: random weights,
    built locally, for pipeline tests and benchmarks). ``threads``: torch threads per worker.
    """

    kind: str = "yolo"
    weights: str | None = None
    conf: float = 0.25
    tile_px: int = 640
    overlap_px: int = 192
    threads: int = 1
    device: str = "cpu"

    @property
    def label(self) -> str:
        return f"{self.kind}:{self.weights}" if self.kind == "yolo" else self.kind

    def build(self) -> Any:
        from survey.counting.tiling import TiledDetector
        from survey.counting.yolo import MODEL_CONFIGS

        if self.kind == "yolo" and self.weights in MODEL_CONFIGS:
            from survey.counting.yolo import YoloDetector

            base = YoloDetector.load(
                self.weights, conf=self.conf, imgsz=self.tile_px or 640, device=self.device
            )
            return (
                TiledDetector(base, tile_px=self.tile_px, overlap_px=self.overlap_px)
                if self.tile_px > 0
                else base
            )
        from survey.counting.factory import build_detector

        return build_detector(
            self.kind, self.weights, conf=self.conf, tile_px=self.tile_px, overlap_px=self.overlap_px
        )


def manifest_batch(rows: Sequence[ManifestRow]) -> dict[str, np.ndarray]:
    """Rows as a column batch (GSD NaN where unknown)."""
    return {
        "field": np.array([r.field for r in rows], dtype=object),
        "flight": np.array([r.flight for r in rows], dtype=object),
        "image": np.array([r.image for r in rows], dtype=object),
        "path": np.array([r.path for r in rows], dtype=object),
        "gsd_mm_px": np.array([math.nan if r.gsd_mm_px is None else r.gsd_mm_px for r in rows], dtype=float),
    }


def decode_batch(batch: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Stage 1: decode each image; add ``pixels`` (uint8 RGB, an empty array on error),
    ``width_px``, ``height_px``, ``area_m2`` (NaN without GSD) and ``error`` ("" when ok)."""
    from survey.counting.detector import ImageReadError
    from survey.counting.imageio import load_image_rgb

    pixels, widths, heights, areas, errors = [], [], [], [], []
    for path, gsd in zip(batch["path"], batch["gsd_mm_px"]):
        try:
            img = load_image_rgb(str(path))
        except ImageReadError as exc:
            img, err = np.zeros((0, 0, 3), np.uint8), str(exc)
        else:
            err = ""
        h, w = img.shape[:2]
        pixels.append(img)
        widths.append(w)
        heights.append(h)
        areas.append(w * h * (gsd / 1000.0) ** 2 if err == "" and math.isfinite(gsd) else math.nan)
        errors.append(err)
    out = {k: batch[k] for k in MANIFEST_COLUMNS}
    arr = np.empty(len(pixels), dtype=object)
    arr[:] = pixels
    out.update(
        pixels=arr,
        width_px=np.array(widths, dtype=np.int64),
        height_px=np.array(heights, dtype=np.int64),
        area_m2=np.array(areas, dtype=float),
        error=np.array(errors, dtype=object),
    )
    return out


def tile_counts(detector: Any, centres_xy: np.ndarray, width_px: int, height_px: int) -> list[dict[str, int]]:
    """Heads per tile: each box centre goes to the first tile (row-major) containing it."""
    tiles = detector.tiles(width_px, height_px) if hasattr(detector, "tiles") else None
    if not tiles:
        return [{"tile": 0, "x0": 0, "y0": 0, "x1": width_px, "y1": height_px, "heads": int(len(centres_xy))}]
    owner = np.full(len(centres_xy), -1)
    for k, t in enumerate(tiles):
        inside = (
            (owner < 0)
            & (centres_xy[:, 0] >= t.x0)
            & (centres_xy[:, 0] < t.x1)
            & (centres_xy[:, 1] >= t.y0)
            & (centres_xy[:, 1] < t.y1)
        )
        owner[inside] = k
    owner[owner < 0] = 0  # a centre on the far frame edge: the first tile (never lost)
    counts = np.bincount(owner, minlength=len(tiles))
    return [
        {"tile": k, "x0": t.x0, "y0": t.y0, "x1": t.x1, "y1": t.y1, "heads": int(counts[k])}
        for k, t in enumerate(tiles)
    ]


class TileCounter:
    """Stage 2: one detector per instance (module docstring); call it on decoded batches."""

    def __init__(self, config: DetectorConfig) -> None:
        self.config = config
        self.detector = config.build()
        size = config.tile_px or 640
        self.detector.detect(np.zeros((size, size, 3), np.uint8))  # warm-up (see docstring)
        if "torch" in sys.modules:
            import torch

            torch.set_num_threads(max(1, config.threads))

    def __call__(self, batch: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        heads, n_tiles, tiles_json = [], [], []
        for img, err, w, h in zip(batch["pixels"], batch["error"], batch["width_px"], batch["height_px"]):
            if err:
                heads.append(-1)
                n_tiles.append(0)
                tiles_json.append("[]")
                continue
            dets = self.detector.detect(np.asarray(img))
            b = dets.boxes_xyxy
            centres = (
                np.column_stack([(b[:, 0] + b[:, 2]) / 2, (b[:, 1] + b[:, 3]) / 2])
                if len(b)
                else np.zeros((0, 2))
            )
            tiles = tile_counts(self.detector, centres, int(w), int(h))
            heads.append(len(dets))
            n_tiles.append(len(tiles))
            tiles_json.append(json.dumps(tiles, separators=(",", ":")))
        out = {k: batch[k] for k in (*MANIFEST_COLUMNS, "width_px", "height_px", "area_m2", "error")}
        out.update(
            heads=np.array(heads, dtype=np.int64),
            n_tiles=np.array(n_tiles, np.int64),
            tiles=np.array(tiles_json, dtype=object),
            model=np.array([self.config.label] * len(heads), dtype=object),
        )
        return out


def result_rows(batch: dict[str, np.ndarray]) -> list[dict[str, Any]]:
    """A counted batch as store rows (NaN and "" back to NULL)."""
    rows = []
    for i in range(len(batch["image"])):
        err = str(batch["error"][i]) or None
        area = float(batch["area_m2"][i])
        gsd = float(batch["gsd_mm_px"][i])
        rows.append(
            {
                "field": str(batch["field"][i]),
                "flight": str(batch["flight"][i]),
                "image": str(batch["image"][i]),
                "path": str(batch["path"][i]),
                "width_px": None if err else int(batch["width_px"][i]),
                "height_px": None if err else int(batch["height_px"][i]),
                "gsd_mm_px": None if math.isnan(gsd) else gsd,
                "area_m2": None if math.isnan(area) else area,
                "heads": None if err else int(batch["heads"][i]),
                "n_tiles": int(batch["n_tiles"][i]),
                "error": err,
                "model": str(batch["model"][i]),
                "tiles": json.loads(str(batch["tiles"][i])),
            }
        )
    return rows


@dataclass
class BatchReport:
    manifest_images: int
    skipped_done: int
    counted: int
    failed: int
    heads: int
    wall_s: float
    engine: str
    workers: int

    @property
    def images_per_s(self) -> float:
        n = self.counted + self.failed
        return n / self.wall_s if self.wall_s > 0 else math.nan

    def to_dict(self) -> dict[str, Any]:
        return {**asdict(self), "images_per_s": self.images_per_s}


def _chunks(rows: Sequence[ManifestRow], n: int) -> Iterator[Sequence[ManifestRow]]:
    for i in range(0, len(rows), n):
        yield rows[i : i + n]


def count_batch(
    rows: Sequence[ManifestRow],
    store: BatchStore,
    config: DetectorConfig,
    engine: str = "serial",
    address: str | None = None,
    cpus: int | None = None,
    workers: int | None = None,
    gpus_per_worker: float = 0.0,
    batch_size: int = 8,
    retry_errors: bool = False,
    progress: bool | None = None,
    counter_cls: type = TileCounter,
) -> BatchReport:
    """Count every manifest row not yet in `store` on `engine`; results land in `store` batch
    by batch. `workers`: actor-pool size (default: the cluster's CPUs / threads per worker,
    less one CPU for decoding). `counter_cls`: the stage-2 class (a `TileCounter`)."""
    from tqdm import tqdm

    from flightcore.engine import check_engine

    check_engine(engine)
    if batch_size < 1:
        raise ValueError(f"batch size must be >= 1, got {batch_size}")
    done = store.done_keys(retry_errors)
    todo = [r for r in rows if r.key not in done]
    bar = tqdm(
        total=len(todo),
        unit="img",
        file=sys.stderr,
        disable=(not sys.stderr.isatty()) if progress is None else not progress,
        desc=f"count-batch ({engine}, {len(rows) - len(todo)} already done)",
    )
    stats = {"counted": 0, "failed": 0, "heads": 0}

    def land(batch: dict[str, np.ndarray]) -> None:
        res = result_rows(batch)
        store.write(res)
        for r in res:
            if r["error"]:
                stats["failed"] += 1
            else:
                stats["counted"] += 1
                stats["heads"] += r["heads"]
        bar.update(len(res))

    t0 = time.perf_counter()
    n_workers = 1
    try:
        if engine == "serial":
            if todo:
                counter = counter_cls(config)
                for chunk in _chunks(todo, batch_size):
                    land(counter(decode_batch(manifest_batch(chunk))))
        elif todo:
            n_workers = _count_on_ray(
                todo, config, address, cpus, workers, gpus_per_worker, batch_size, counter_cls, land
            )
    finally:
        bar.close()
    return BatchReport(
        len(rows),
        len(rows) - len(todo),
        stats["counted"],
        stats["failed"],
        stats["heads"],
        time.perf_counter() - t0,
        engine,
        n_workers,
    )


def _count_on_ray(
    todo: Sequence[ManifestRow],
    config: DetectorConfig,
    address: str | None,
    cpus: int | None,
    workers: int | None,
    gpus_per_worker: float,
    batch_size: int,
    counter_cls: type,
    land: Any,
) -> int:
    from flightcore.engine import cluster_cpus, ray_session

    with ray_session(address, num_cpus=cpus) as ray:
        import ray.data as ray_data

        ctx = ray_data.DataContext.get_current()
        ctx.enable_progress_bars = False  # ours is the one progress bar
        ctx.verbose_progress = False
        threads = max(1, config.threads)
        n = workers or max(1, (cluster_cpus(ray) - 1) // threads)
        ds = ray_data.from_items(
            [
                {
                    c: (getattr(r, c) if c != "gsd_mm_px" or r.gsd_mm_px is not None else math.nan)
                    for c in MANIFEST_COLUMNS
                }
                for r in todo
            ],
            override_num_blocks=max(1, math.ceil(len(todo) / batch_size)),
        )
        ds = ds.map_batches(decode_batch, batch_size=batch_size, batch_format="numpy", num_cpus=1)
        ds = ds.map_batches(
            counter_cls,
            fn_constructor_args=(config,),
            batch_size=batch_size,
            batch_format="numpy",
            compute=ray_data.ActorPoolStrategy(size=n),
            num_cpus=threads,
            num_gpus=gpus_per_worker or None,
        )
        for batch in ds.iter_batches(batch_size=None, batch_format="numpy"):
            land(batch)
        return n
