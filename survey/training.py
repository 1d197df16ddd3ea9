"""`survey train`: YOLOv8 training on a YOLO-format dataset, offline (thesis Appendix H.1).

The thesis fine-tunes the COCO-pretrained ``yolov8n.pt`` for 70 epochs on 3,000 GWHD images.
Nothing is downloaded here: ``--model`` is a model config (``yolov8n.yaml``, random init, built
locally) or a ``.pt`` file already on disk (e.g. a ``yolov8n.pt`` you copied in, for transfer
learning as in the thesis). The run writes ``best.pt`` and ``metrics.json`` (precision, recall,
mAP50, mAP50-95 on the validation split) into ``--out``.

`demo_weights()` trains a tiny detector on synthetic canopies once and caches it under the
project cache (``.cache/demo_model``), for `make demo` and for the measurement scripts.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from collections.abc import Iterable
from dataclasses import asdict, dataclass
from pathlib import Path

from survey.counting.detector import CountingError
from survey.counting.offline import project_cache_dir
from survey.subcommand import add_subcommand, run_standalone

_METRIC_KEYS = {
    "precision": "metrics/precision(B)",
    "recall": "metrics/recall(B)",
    "map50": "metrics/mAP50(B)",
    "map50_95": "metrics/mAP50-95(B)",
}


class TrainingError(CountingError, ValueError):
    """The dataset or model given to `train` is unusable."""


@dataclass(frozen=True)
class TrainResult:
    """Where the weights are and how they scored on the validation split."""

    weights: str
    precision: float
    recall: float
    map50: float
    map50_95: float
    epochs: int
    imgsz: int
    seconds: float
    data: str
    model: str


def _read_data_yaml(data_yaml: Path) -> dict:
    import yaml

    if not data_yaml.is_file():
        raise TrainingError(f"dataset file not found: {data_yaml}")
    try:
        cfg = yaml.safe_load(data_yaml.read_text()) or {}
    except yaml.YAMLError as exc:
        raise TrainingError(f"{data_yaml}: not valid YAML ({exc})") from None
    if "download" in cfg:
        # Ultralytics would run the download script/URL when the images are missing.
        raise TrainingError(f"{data_yaml}: remove the 'download' key; datasets are never fetched here")
    root = Path(cfg.get("path", data_yaml.parent))
    if not root.is_absolute():
        root = (data_yaml.parent / root).resolve()
    for split in ("train", "val"):
        if split not in cfg:
            raise TrainingError(f"{data_yaml}: missing '{split}:'")
        p = Path(cfg[split])
        p = p if p.is_absolute() else root / p
        if not p.exists():
            raise TrainingError(f"{data_yaml}: {split} images not found at {p}")
    if "names" not in cfg:
        raise TrainingError(f"{data_yaml}: missing 'names:' (e.g. names: {{0: wheat_head}})")
    return cfg


def train(
    data_yaml: str | Path,
    out_dir: str | Path,
    model: str | Path = "yolov8n.yaml",
    epochs: int = 70,
    imgsz: int = 640,
    batch: int = 16,
    device: str = "cpu",
    seed: int = 0,
    workers: int = 0,
    patience: int = 100,
    augment: dict | None = None,
) -> TrainResult:
    """Train, validate, and write ``out_dir/best.pt`` and ``out_dir/metrics.json``.

    Plots are off (they would fetch a font and cost time); the Ultralytics run folder is kept in
    ``out_dir/run`` (results.csv has the per-epoch losses and metrics; weights/last.pt and best.pt
    are saved every epoch). ``augment`` passes Ultralytics augmentation settings (``scale``,
    ``flipud``, ``mosaic`` …) through.
    """
    from survey.counting.yolo import load_yolo

    data_yaml = Path(data_yaml).resolve()
    _read_data_yaml(data_yaml)
    if epochs < 1 or imgsz < 32 or batch < 1:
        raise TrainingError(f"need epochs >= 1, imgsz >= 32, batch >= 1 (got {epochs}, {imgsz}, {batch})")
    out_dir = Path(out_dir).resolve()
    out_dir.mkdir(parents=True, exist_ok=True)
    yolo = load_yolo(model)  # checks a .pt path exists before Ultralytics sees it
    t0 = time.perf_counter()
    yolo.train(
        data=str(data_yaml),
        epochs=epochs,
        imgsz=imgsz,
        batch=batch,
        device=device,
        workers=workers,
        seed=seed,
        deterministic=True,
        plots=False,
        amp=False,
        project=str(out_dir),
        name="run",
        exist_ok=True,
        verbose=False,
        patience=patience,
        **(augment or {}),
    )
    seconds = time.perf_counter() - t0
    trainer = yolo.trainer
    best = Path(trainer.best if Path(trainer.best).is_file() else trainer.last)
    weights = out_dir / "best.pt"
    shutil.copyfile(best, weights)
    metrics = trainer.metrics or {}
    result = TrainResult(
        weights=str(weights),
        epochs=epochs,
        imgsz=imgsz,
        seconds=round(seconds, 1),
        data=str(data_yaml),
        model=str(model),
        **{k: float(metrics.get(v, float("nan"))) for k, v in _METRIC_KEYS.items()},
    )
    (out_dir / "metrics.json").write_text(json.dumps(asdict(result), indent=2) + "\n")
    return result


# ------------------------------------------------------------------ GWHD 2021, split by domain


def gwhd_to_yolo(
    csv_paths: Iterable[str | Path],
    images_dir: str | Path,
    out_dir: str | Path,
    val_domains: Iterable[str] = (),
    val_csv_paths: Iterable[str | Path] = (),
    image_px: int = 1024,
) -> Path:
    """Convert Global Wheat Head Dataset 2021 CSVs to a YOLO dataset with a domain-held-out split.

    GWHD 2021 ships CSVs with columns ``image_name, BoxesString, domain``; ``BoxesString`` is
    ``"x1 y1 x2 y2;x1 y1 x2 y2;..."`` in pixels of the 1024 x 1024 image, or ``"no_box"``.
    Every image of a domain in ``val_domains``, and every row of ``val_csv_paths`` (e.g. the
    official validation CSV, whose domains are disjoint from the training CSV's), goes to ``val``;
    all others to ``train``. The validation score then measures generalisation to unseen
    sites/sessions (GWHD's own protocol) rather than to more photos of fields already seen.
    Images are linked, not copied.
    """
    import csv

    images_dir, out = Path(images_dir), Path(out_dir).resolve()
    held_out = set(val_domains)
    seen_domains: set[str] = set()
    n = {"train": 0, "val": 0}
    sources = [(p, False) for p in csv_paths] + [(p, True) for p in val_csv_paths]
    for csv_path, whole_csv_is_val in sources:
        with open(csv_path, newline="") as fh:
            for row in csv.DictReader(fh):
                name, domain = row["image_name"], row["domain"]
                seen_domains.add(domain)
                split = "val" if (whole_csv_is_val or domain in held_out) else "train"
                src = images_dir / name
                if not src.is_file():
                    raise TrainingError(f"{csv_path}: image {src} not found")
                dst = out / "images" / split / name
                dst.parent.mkdir(parents=True, exist_ok=True)
                if not dst.exists():
                    dst.symlink_to(src.resolve())
                lines = []
                boxes = row["BoxesString"].strip()
                if boxes and boxes != "no_box":
                    for b in boxes.split(";"):
                        x1, y1, x2, y2 = (float(v) for v in b.split())
                        lines.append(
                            f"0 {(x1 + x2) / 2 / image_px:.6f} {(y1 + y2) / 2 / image_px:.6f} "
                            f"{(x2 - x1) / image_px:.6f} {(y2 - y1) / image_px:.6f}"
                        )
                label = out / "labels" / split / (Path(name).stem + ".txt")
                label.parent.mkdir(parents=True, exist_ok=True)
                label.write_text("\n".join(lines) + ("\n" if lines else ""))
                n[split] += 1
    missing = held_out - seen_domains
    if missing:
        raise TrainingError(f"val domains not in the CSVs: {sorted(missing)}")
    if not n["train"] or not n["val"]:
        raise TrainingError(f"empty split: {n}")
    data = out / "data.yaml"
    data.write_text(
        f"# GWHD 2021, held-out domains: {sorted(held_out)}\npath: {out}\n"
        f"train: images/train\nval: images/val\nnames:\n  0: wheat_head\n"
    )
    return data


# ------------------------------------------------------------------ cached demo detector

DEMO_GSD_MM_PX = 1.0
DEMO_VERSION = "v1"


@dataclass(frozen=True)
class DemoRecipe:
    """The tiny synthetic training run behind `demo_weights` (kept small: a 2-core CPU)."""

    n_train: int = 48
    n_val: int = 12
    tile_px: int = 320
    epochs: int = 30
    batch: int = 8
    gsd_mm_px: float = DEMO_GSD_MM_PX
    seed: int = 0


def demo_weights(
    cache_dir: Path | None = None, recipe: DemoRecipe = DemoRecipe(), retrain: bool = False
) -> Path:
    """Weights of a small detector trained on synthetic canopies; trained on first call, then cached.

    Returns ``<cache>/demo_model/<version>/best.pt``; ``metrics.json`` lies beside it.
    """
    from survey.synthetic import CanopySpec, write_yolo_dataset

    root = Path(cache_dir) if cache_dir is not None else project_cache_dir()
    run_dir = root / "demo_model" / f"{DEMO_VERSION}-{recipe.tile_px}px-{recipe.epochs}ep"
    weights = run_dir / "best.pt"
    if weights.is_file() and not retrain:
        return weights
    spec = CanopySpec(width_px=recipe.tile_px, height_px=recipe.tile_px, gsd_mm_px=recipe.gsd_mm_px)
    data = write_yolo_dataset(run_dir / "data", recipe.n_train, recipe.n_val, spec, seed=recipe.seed)
    train(
        data,
        run_dir,
        model="yolov8n.yaml",
        epochs=recipe.epochs,
        imgsz=recipe.tile_px,
        batch=recipe.batch,
        seed=recipe.seed,
    )
    return weights


# ------------------------------------------------------------------ presets: the shipped detector


@dataclass(frozen=True)
class TrainPreset:
    """A complete, seeded recipe: synthetic data spec, training settings, validation photos.

    The data are ``n_train + n_val`` tiles of ``tile_px`` drawn by
    `survey.synthetic.canopy.randomized_spec` (GSD, density and appearance all randomised; image
    seeds ``seed + index``). After training, the confidence threshold is chosen on
    ``n_select_photos`` separate validation photos (seeds from ``select_seed0``; never the test
    fields of `tools.reports.yield_validation`) so that the tiled count is unbiased against the heads in
    each photo's area.
    """

    name: str
    n_train: int
    n_val: int
    tile_px: int
    epochs: int
    batch: int
    seed: int = 0
    scale_aug: float = 0.25  # Ultralytics random scale ±25 %: widens the GSD range seen
    flipud: float = 0.5  # a nadir photo has no "up"
    close_mosaic: int = 2
    warmup_epochs: float = 1.0
    cache: bool = True  # decoded tiles in RAM (no PNG decode per epoch)
    torch_threads: int = 2
    # Inference: the network is fully convolutional, so it counts on larger tiles than it was
    # trained on (same GSD, same head size in px); 640-px tiles waste less on overlap.
    infer_tile_px: int = 640
    overlap_px: int = 96  # ≥ the longest head (95 mm) at the finest GSD (1.2 mm/px) = 79 px
    n_select_photos: int = 32
    select_photo_px: tuple[int, int] = (960, 720)
    select_seed0: int = 700_000

    def data_spec(self) -> dict:
        from survey.synthetic.canopy import Randomisation

        return {
            "generator": "survey.synthetic.canopy.randomized_spec",
            "tile_px": self.tile_px,
            "n_train": self.n_train,
            "n_val": self.n_val,
            "image_seeds": f"{self.seed}..{self.seed + self.n_train + self.n_val - 1}",
            "randomisation": asdict(Randomisation()),
            "labels": "heads with >= 30 % of their area visible (GWHD rule), box = visible pixels",
        }


PRESETS: dict[str, TrainPreset] = {
    # The shipped detector: 1,100 tiles of 256 px at 1.2–2.2 mm/px, 8 epochs — sized for a shared
    # 2-core CPU (about an hour); a GPU could afford far more.
    "hero9": TrainPreset("hero9", n_train=1000, n_val=100, tile_px=256, epochs=8, batch=16),
    # Seconds, for tests of the pipeline (not a usable detector).
    "smoke": TrainPreset(
        "smoke",
        n_train=8,
        n_val=4,
        tile_px=128,
        epochs=1,
        batch=4,
        infer_tile_px=128,
        overlap_px=48,
        n_select_photos=2,
        select_photo_px=(256, 192),
    ),
}


def preset_dataset(preset: TrainPreset, root: Path, progress: bool = True) -> Path:
    """Render the preset's synthetic dataset into ``root`` (same preset, same images)."""
    import numpy as np

    from survey.synthetic.canopy import randomized_spec
    from survey.synthetic.dataset import write_yolo_dataset

    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=preset.n_train + preset.n_val, desc="rendering tiles", unit="img")

    def sampler(rng: np.random.Generator):
        return randomized_spec(rng, preset.tile_px, preset.tile_px)

    data = write_yolo_dataset(
        root,
        preset.n_train,
        preset.n_val,
        seed=preset.seed,
        spec_sampler=sampler,
        progress=(lambda d, n: bar.update(1)) if bar is not None else None,
    )
    if bar is not None:
        bar.close()
    return data


def selection_photos(preset: TrainPreset):
    """The validation photos the confidence threshold is chosen on: (image, heads in its area, GSD)."""
    import numpy as np

    from survey.synthetic.canopy import generate_canopy, randomized_spec

    rng = np.random.default_rng(preset.select_seed0)
    w, h = preset.select_photo_px
    for i in range(preset.n_select_photos):
        spec = randomized_spec(rng, w, h)
        c = generate_canopy(spec, seed=preset.select_seed0 + 1 + i)
        yield c.image_rgb, len(c.heads), spec.gsd_mm_px


def choose_conf(
    weights: Path, preset: TrainPreset, grid: tuple[float, float, float] = (0.05, 0.7, 0.01)
) -> dict:
    """The confidence threshold at which the tiled count over the selection photos is unbiased.

    Counts every photo once at the lowest threshold, keeping scores, then evaluates the pooled
    bias (detected − true heads) / true at each threshold of the grid and takes the one closest
    to zero. The truth is the heads whose centre lies in the photo (what a hand count of the
    photo's ground area finds), so occlusion losses are part of what the threshold corrects.
    """
    import numpy as np

    from survey.counting.tiling import TiledDetector
    from survey.counting.yolo import YoloDetector

    lo, hi, step = grid
    det = TiledDetector(
        YoloDetector.load(weights, conf=lo, imgsz=preset.infer_tile_px),
        preset.infer_tile_px,
        preset.overlap_px,
    )
    scores, truth = [], []
    for img, n_true, _ in selection_photos(preset):
        scores.append(det.detect(img).scores)
        truth.append(n_true)
    t = np.asarray(truth, float)
    rows = []
    for c in np.arange(lo, hi + 1e-9, step):
        pred = np.array([(s > c).sum() for s in scores], float)
        rows.append((float(c), float((pred.sum() - t.sum()) / t.sum()), float(np.abs(pred - t).mean())))
    best = min(rows, key=lambda r: abs(r[1]))
    return {
        "conf": round(best[0], 3),
        "pooled_bias": round(best[1], 4),
        "mae_heads": round(best[2], 2),
        "photos": preset.n_select_photos,
        "photo_px": list(preset.select_photo_px),
        "seeds": f"{preset.select_seed0}..",
        "grid": list(grid),
    }


def write_card(
    weights: Path, preset: TrainPreset, result: TrainResult, selection: dict, command: str
) -> Path:
    """Write ``NAME.card.json`` beside ``weights`` (SHA-256, data spec, epochs, metrics, settings)."""
    from survey.counting.model_card import InferenceSettings, ModelCard, card_path_for, sha256_file
    from survey.synthetic.canopy import Randomisation

    card = ModelCard(
        name=weights.stem,
        weights_file=weights.name,
        sha256=sha256_file(weights),
        architecture="YOLOv8n (ultralytics yolov8n.yaml, random init, 1 class: wheat_head)",
        command=command,
        preset=asdict(preset),
        data=preset.data_spec(),
        epochs=result.epochs,
        imgsz=result.imgsz,
        train_seconds=result.seconds,
        validation={
            "tiles": {k: round(getattr(result, k), 4) for k in ("precision", "recall", "map50", "map50_95")},
            "conf_selection": selection,
        },
        inference=InferenceSettings(
            conf=selection["conf"],
            tile_px=preset.infer_tile_px,
            overlap_px=preset.overlap_px,
            gsd_mm_px_range=Randomisation().gsd_mm_px,
        ),
        size_bytes=weights.stat().st_size,
        notes=(
            "validation numbers are on the preset's own validation tiles and selection photos; the "
            "held-out test fields are in docs/yield.md (python -m tools.reports.yield_validation)",
        )
        + (
            (
                f"training was stopped after {result.epochs} of the preset's {preset.epochs} epochs (time limit of "
                "the session); the best checkpoint by Ultralytics' fitness was shipped (--skip-train), so the "
                "learning rate had not decayed to its final value",
            )
            if result.epochs < preset.epochs
            else ()
        ),
    )
    return card.write(card_path_for(weights))


def train_preset(name: str, out_dir: str | Path, ship: bool = False, skip_train: bool = False) -> Path:
    """`survey train --preset NAME`: data → training → threshold on validation photos → card.

    ``skip_train`` re-uses ``out_dir/best.pt`` and ``metrics.json`` (e.g. to redo the threshold
    and card). ``ship`` copies the weights and card into ``survey/models/`` under the shipped name.
    """
    import torch

    from survey.counting.model_card import MODELS_DIR, SHIPPED_NAME, card_path_for

    if name not in PRESETS:
        raise TrainingError(f"unknown preset {name!r} (choose from {', '.join(PRESETS)})")
    preset = PRESETS[name]
    out = Path(out_dir).resolve()
    torch.set_num_threads(preset.torch_threads)
    if skip_train:
        metrics = out / "metrics.json"
        if not metrics.is_file():
            raise TrainingError(f"--skip-train: {metrics} not found (train first)")
        result = TrainResult(**json.loads(metrics.read_text()))
    else:
        data = preset_dataset(preset, out / "data")
        result = train(
            data,
            out,
            model="yolov8n.yaml",
            epochs=preset.epochs,
            imgsz=preset.tile_px,
            batch=preset.batch,
            seed=preset.seed,
            augment={
                "scale": preset.scale_aug,
                "flipud": preset.flipud,
                "close_mosaic": preset.close_mosaic,
                "warmup_epochs": preset.warmup_epochs,
                "cache": preset.cache,
            },
        )
    weights = Path(result.weights)
    selection = choose_conf(weights, preset)
    card = write_card(weights, preset, result, selection, f"survey train --preset {name} --out {out_dir}")
    if ship:
        MODELS_DIR.mkdir(parents=True, exist_ok=True)
        shipped = MODELS_DIR / f"{SHIPPED_NAME}.pt"
        shutil.copyfile(weights, shipped)
        c = json.loads(card.read_text())
        c.update(name=SHIPPED_NAME, weights_file=shipped.name)
        card_path_for(shipped).write_text(json.dumps(c, indent=2) + "\n")
        return shipped
    return weights


# ------------------------------------------------------------------ `survey train`


def _handle(args: argparse.Namespace) -> int:
    try:
        if args.preset:
            w = train_preset(args.preset, args.out, ship=args.ship, skip_train=args.skip_train)
            from survey.counting.model_card import card_path_for

            print(card_path_for(w).read_text())
            return 0
        if args.demo:
            w = demo_weights(retrain=args.retrain)
            print(Path(w).with_name("metrics.json").read_text())
            return 0
        if not args.data:
            raise TrainingError("--data DATA.yaml is required (or --demo)")
        result = train(
            args.data,
            args.out,
            model=args.model,
            epochs=args.epochs,
            imgsz=args.imgsz,
            batch=args.batch,
            device=args.device,
            seed=args.seed,
        )
    except CountingError as exc:
        print(f"survey train: error: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(asdict(result), indent=2))
    else:
        from tabulate import tabulate

        print(
            tabulate(
                [
                    ("P", f"{result.precision:.3f}"),
                    ("R", f"{result.recall:.3f}"),
                    ("mAP50", f"{result.map50:.3f}"),
                    ("mAP50-95", f"{result.map50_95:.3f}"),
                    ("epochs", result.epochs),
                    ("time (s)", result.seconds),
                    ("weights", result.weights),
                ],
                tablefmt="simple",
            )
        )
    return 0


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--data", metavar="DATA.yaml", help="YOLO dataset description (train/val/names)")
    p.add_argument(
        "--model",
        default="yolov8n.yaml",
        help="yolov8n.yaml (random init) or an existing PATH.pt to fine-tune (default yolov8n.yaml)",
    )
    p.add_argument("--epochs", type=int, default=70, help="epochs (thesis: 70)")
    p.add_argument("--imgsz", type=int, default=640)
    p.add_argument("--batch", type=int, default=16)
    p.add_argument("--device", default="cpu", help="cpu, or a CUDA index such as 0")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="runs/train", help="output folder for best.pt and metrics.json")
    p.add_argument(
        "--preset",
        choices=sorted(PRESETS),
        help="a complete seeded recipe (data, training, threshold, model card); hero9 = the shipped detector",
    )
    p.add_argument(
        "--ship", action="store_true", help="with --preset: copy weights + card into survey/models/"
    )
    p.add_argument(
        "--skip-train",
        action="store_true",
        help="with --preset: reuse OUT/best.pt, redo the threshold choice and the card",
    )
    p.add_argument(
        "--demo", action="store_true", help="train (once) and cache the small synthetic demo model"
    )
    p.add_argument("--retrain", action="store_true", help="with --demo: train again even if cached")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_handle)


def register(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add `survey train` to the survey CLI."""
    return add_subcommand(
        subparsers, "train", "train a YOLOv8 wheat-head detector (offline)", __doc__, add_arguments
    )


def main(argv: Iterable[str] | None = None) -> int:
    return run_standalone("survey train", add_arguments, argv)


if __name__ == "__main__":
    raise SystemExit(main())
