"""`survey count-batch MANIFEST|DIR`: count a season's photos on one machine or a Ray cluster.

    survey count-batch manifest.csv|manifest.parquet|DIR --weights W.pt
        [--engine serial|ray] [--address ray://HOST:10001] [--cpus N] [--workers N]
        [--threads N] [--gpus-per-worker G] [--batch-size N] [--db counts.sqlite]
        [--parquet DIR] [--kernels-per-head K --kernel-weight-g W] [--retry-errors] [--json]

Per-image and per-tile counts go to --db (the capture service's database works: the tables are
its own), keyed by (flight, image[, tile]); a re-run skips images already stored. Afterwards the
per-field head density (and yield, given kernels per head and kernel weight) is printed.
Exit status: 0 when every image was counted, 1 when some were skipped as unreadable, 2 on bad
options, a bad manifest or an engine that cannot start.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Iterable
from pathlib import Path

from survey.subcommand import add_subcommand, run_standalone


def add_arguments(p: argparse.ArgumentParser) -> None:
    from flightcore.engine import ENGINES
    from survey.counting.factory import DETECTOR_KINDS

    p.add_argument(
        "manifest",
        metavar="MANIFEST|DIR",
        help="CSV/Parquet with field, flight, image[, gsd_mm_px], or a folder of flight folders",
    )
    p.add_argument("--field", help="field id for a folder (default: the folder's name)")
    p.add_argument("--gsd-mm-px", type=float, help="GSD for images the manifest gives none")
    p.add_argument(
        "--weights",
        metavar="PATH.pt|yolov8n.yaml",
        help="trained weights (a model config name builds random weights)",
    )
    p.add_argument("--detector", choices=DETECTOR_KINDS, default="yolo")
    p.add_argument("--conf", type=float, default=0.25)
    p.add_argument("--tile", type=int, default=640, metavar="PX")
    p.add_argument("--overlap", type=int, default=192, metavar="PX")
    p.add_argument("--engine", choices=ENGINES, default="serial")
    p.add_argument(
        "--address",
        help="Ray cluster (ray://HOST:10001, auto); default RAY_ADDRESS, else a local cluster of --cpus",
    )
    p.add_argument("--cpus", type=int, help="CPUs of a local Ray cluster (default: all)")
    p.add_argument("--workers", type=int, help="detector actors (default: CPUs/threads - 1)")
    p.add_argument("--threads", type=int, default=1, help="torch threads per detector worker")
    p.add_argument(
        "--gpus-per-worker",
        type=float,
        default=0.0,
        help="GPUs per detector actor (e.g. 1 or 0.5), with --device cuda",
    )
    p.add_argument("--device", default="cpu")
    p.add_argument("--batch-size", type=int, default=8, help="images per block")
    p.add_argument("--db", type=Path, default=Path("out/count-batch/counts.sqlite"))
    p.add_argument(
        "--parquet", type=Path, metavar="DIR", help="also export images.parquet and tiles.parquet here"
    )
    p.add_argument("--kernels-per-head", type=float)
    p.add_argument("--kernel-weight-g", type=float)
    p.add_argument("--retry-errors", action="store_true", help="count again images stored as unreadable")
    p.add_argument("--json", action="store_true")
    prog = p.add_mutually_exclusive_group()
    prog.add_argument("--progress", dest="progress", action="store_true", default=None)
    prog.add_argument("--no-progress", dest="progress", action="store_false")
    p.set_defaults(func=_handle)


def _handle(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from flightcore.engine import EngineError
    from survey.batch.manifest import ManifestError, read_manifest
    from survey.batch.pipeline import DetectorConfig, count_batch
    from survey.batch.store import BatchStore, field_densities
    from survey.counting.detector import CountingError

    def fail(msg: str) -> int:
        print(f"survey count-batch: error: {msg}", file=sys.stderr)
        return 2

    if args.detector == "yolo" and not args.weights:
        return fail("the yolo detector needs --weights PATH.pt (or yolov8n.yaml: untrained)")
    if args.threads < 1 or args.batch_size < 1 or (args.workers is not None and args.workers < 1):
        return fail("--threads, --batch-size and --workers must be >= 1")
    try:
        rows = read_manifest(args.manifest, args.field)
    except ManifestError as exc:
        return fail(str(exc))
    if args.gsd_mm_px is not None:
        if not args.gsd_mm_px > 0:
            return fail("--gsd-mm-px must be positive")
        rows = [r if r.gsd_mm_px is not None else replace(r, gsd_mm_px=args.gsd_mm_px) for r in rows]
    config = DetectorConfig(
        args.detector, args.weights, args.conf, args.tile, args.overlap, args.threads, args.device
    )
    with BatchStore(args.db) as store:
        try:
            report = count_batch(
                rows,
                store,
                config,
                args.engine,
                args.address,
                args.cpus,
                args.workers,
                args.gpus_per_worker,
                args.batch_size,
                args.retry_errors,
                args.progress,
            )
        except (EngineError, CountingError, ValueError) as exc:
            return fail(str(exc))
        fields = field_densities(store.field_rows(), args.kernels_per_head, args.kernel_weight_g)
        files = store.export_parquet(args.parquet) if args.parquet else []
    out = {
        "report": report.to_dict(),
        "fields": fields,
        "db": str(args.db),
        "parquet": [str(f) for f in files],
    }
    if args.json:
        print(json.dumps(out, indent=1, default=float))
    else:
        from tabulate import tabulate

        def cell(v: object) -> object:
            return f"{v[0]:.4g}-{v[1]:.4g}" if isinstance(v, (tuple, list)) else v

        print(
            tabulate(
                [{k: cell(v) for k, v in f.items() if k != "warnings"} for f in fields],
                headers="keys",
                tablefmt="github",
                floatfmt=".4g",
            )
        )
        print(
            f"\n{report.counted} counted, {report.failed} unreadable, {report.skipped_done} "
            f"already done; {report.heads} heads; {report.wall_s:.1f} s on {report.engine} "
            f"({report.workers} detector worker(s), {report.images_per_s:.2f} img/s); "
            f"results in {args.db}",
            file=sys.stderr,
        )
    return 1 if report.failed else 0


def register(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    return add_subcommand(
        subparsers,
        "count-batch",
        "count a manifest of photos on the serial or Ray engine, resumable",
        __doc__,
        add_arguments,
    )


def main(argv: Iterable[str] | None = None) -> int:
    return run_standalone("survey count-batch", add_arguments, argv, __doc__.split("\n\n")[0])


if __name__ == "__main__":
    raise SystemExit(main())
