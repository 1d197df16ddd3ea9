"""`survey serve`: run the capture service (FastAPI on uvicorn) on this machine.

The token may also come from ``$WHEATCOPTER_TOKEN`` (keeps it out of the process list). Bind to
127.0.0.1 unless the companion computer must serve the field network.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Iterable
from pathlib import Path

from survey.counting.detector import CountingError
from survey.subcommand import add_subcommand, run_standalone


def _handle(args: argparse.Namespace) -> int:
    try:
        import uvicorn

        from survey.counting.factory import detector_from_args
        from survey.service.app import ServiceConfig, create_app
    except ImportError as exc:
        print(f"survey serve: error: {exc}; install the vision extra", file=sys.stderr)
        return 2
    try:
        detector = detector_from_args(args, None)
    except (CountingError, ValueError) as exc:
        print(f"survey serve: error: {exc}", file=sys.stderr)
        return 2
    token = args.token or os.environ.get("WHEATCOPTER_TOKEN") or None
    config = ServiceConfig(
        db_path=Path(args.db),
        images_dir=Path(args.images_dir) if args.images_dir else None,
        token=token,
        max_upload_bytes=int(args.max_upload_mb * 1024 * 1024),
        kernels_per_head=args.kernels_per_head,
        kernel_weight_g=args.kernel_weight_g,
        kernels_per_head_sd=args.kernels_per_head_sd,
        kernel_weight_g_sd=args.kernel_weight_g_sd,
    )
    app = create_app(config, detector)
    uvicorn.run(app, host=args.host, port=args.port, log_level=args.log_level)
    return 0


def add_arguments(p: argparse.ArgumentParser) -> None:
    from survey.counting.factory import add_detector_arguments

    p.add_argument("--db", default="captures.sqlite", help="SQLite database (WAL); images go beside it")
    p.add_argument("--images-dir", help="where image files are kept (default: DB_images/ beside the DB)")
    p.add_argument("--host", default="127.0.0.1")
    p.add_argument("--port", type=int, default=8080)
    p.add_argument("--token", help="require 'Authorization: Bearer TOKEN' (or set $WHEATCOPTER_TOKEN)")
    p.add_argument("--max-upload-mb", type=float, default=40.0, help="largest accepted upload (MiB)")
    p.add_argument("--kernels-per-head", type=float, help="default for /missions/{id}/yield")
    p.add_argument("--kernel-weight-g", type=float, help="default for /missions/{id}/yield")
    p.add_argument(
        "--kernels-per-head-sd", type=float, default=0.0, help="its sd, for the calibrated interval"
    )
    p.add_argument(
        "--kernel-weight-g-sd", type=float, default=0.0, help="its sd, for the calibrated interval"
    )
    p.add_argument("--log-level", default="info")
    add_detector_arguments(p)
    p.set_defaults(func=_handle)


def register(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add `survey serve` to the survey CLI."""
    return add_subcommand(
        subparsers, "serve", "HTTP capture service: upload, count, mission yield", __doc__, add_arguments
    )


def main(argv: Iterable[str] | None = None) -> int:
    return run_standalone("survey serve", add_arguments, argv)


if __name__ == "__main__":
    raise SystemExit(main())
