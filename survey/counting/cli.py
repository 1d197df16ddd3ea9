"""`survey count PATH... --weights W`: head counts per image and in total, as a table, CSV or JSON.

Exit status: 0 when every file was counted, 1 when some were skipped (each is reported with its
reason), 2 when nothing could be counted or the options are wrong (e.g. missing weights).
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from collections.abc import Iterable

from survey.counting.count import CountSummary, count_images
from survey.counting.detector import CountingError
from survey.counting.factory import add_detector_arguments, detector_from_args
from survey.counting.imageio import expand_image_paths
from survey.subcommand import add_subcommand, run_standalone

_CSV_FIELDS = ("path", "heads", "width_px", "height_px", "area_m2", "heads_per_m2", "seconds", "error")


def _table(summary: CountSummary) -> str:
    from tabulate import tabulate

    rows = [
        (
            r.path,
            "-" if r.heads is None else r.heads,
            f"{r.width_px}x{r.height_px}" if r.width_px else "-",
            "-" if r.heads_per_m2 is None else f"{r.heads_per_m2:.1f}",
            "ok" if r.error is None else f"skipped: {r.error}",
        )
        for r in summary.images
    ]
    text = tabulate(rows, headers=("image", "heads", "size (px)", "heads/m²", "status"))
    total = f"\n\ntotal: {summary.total_heads} heads in {len(summary.counted)} images"
    if summary.mean_heads_per_m2 is not None:
        total += f" over {summary.total_area_m2:.3f} m² = {summary.mean_heads_per_m2:.1f} heads/m²"
    if summary.skipped:
        total += f"; {len(summary.skipped)} file(s) skipped"
    return text + total


def _handle(args: argparse.Namespace) -> int:
    paths = expand_image_paths(args.paths)
    if not paths:
        print("survey count: error: no image files found in the given paths", file=sys.stderr)
        return 2
    try:
        detector = detector_from_args(args, args.gsd_mm_px)
    except (CountingError, ValueError) as exc:
        print(f"survey count: error: {exc}", file=sys.stderr)
        return 2
    summary = count_images(
        paths,
        detector,
        area_m2=args.area_m2,
        gsd_mm_px=args.gsd_mm_px,
        annotate_dir=args.save_annotated,
        progress=not args.no_progress,
    )
    if args.csv:
        with open(args.csv, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=_CSV_FIELDS, extrasaction="ignore")
            w.writeheader()
            for r in summary.images:
                w.writerow(r.to_dict())
    if args.json:
        out = summary.to_dict()
        out.update(detector=args.detector, conf=args.conf, tile_px=args.tile, overlap_px=args.overlap)
        print(json.dumps(out, indent=2))
    else:
        print(_table(summary))
    for r in summary.skipped:
        print(f"survey count: skipped: {r.error}", file=sys.stderr)
    if not summary.counted:
        return 2
    return 1 if summary.skipped else 0


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("paths", nargs="+", metavar="PATH", help="image files or folders of images")
    add_detector_arguments(p)
    area = p.add_mutually_exclusive_group()
    area.add_argument("--area-m2", type=float, help="ground area of each image (m²), for heads/m²")
    area.add_argument("--gsd-mm-px", type=float, help="ground sampling distance (mm/px), for heads/m²")
    p.add_argument("--save-annotated", metavar="DIR", help="write annotated copies (boxes and count)")
    p.add_argument("--csv", metavar="FILE", help="also write the per-image table as CSV")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_handle)


def register(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add `survey count` to the survey CLI."""
    return add_subcommand(
        subparsers, "count", "count wheat heads in images (YOLOv8, tiled)", __doc__, add_arguments
    )


def main(argv: Iterable[str] | None = None) -> int:
    return run_standalone("survey count", add_arguments, argv)


if __name__ == "__main__":
    raise SystemExit(main())
