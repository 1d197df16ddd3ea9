"""Run the capture service in a subprocess for the HTTP tests: blob detector, optional delay.

    python service_runner.py DB PORT TOKEN DELAY_S COUNT_LOG

``COUNT_LOG`` gets one line per finished detection (pid, image size), so a test can see work done
by the killed server and by its successor.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import uvicorn

from survey.counting.blob import BlobDetector
from survey.service.app import ServiceConfig, create_app


class SlowBlobDetector:
    def __init__(self, delay_s: float, log: Path) -> None:
        self.inner, self.delay_s, self.log = BlobDetector(), delay_s, log

    def detect(self, image_rgb):
        time.sleep(self.delay_s)
        dets = self.inner.detect(image_rgb)
        with open(self.log, "a") as fh:
            fh.write(f"{os.getpid()} {image_rgb.shape[1]}x{image_rgb.shape[0]} {len(dets)}\n")
        return dets


if __name__ == "__main__":
    db, port, token, delay, log = sys.argv[1:6]
    config = ServiceConfig(
        db_path=Path(db),
        token=token or None,
        max_upload_bytes=3_000_000,
        kernels_per_head=28,
        kernel_weight_g=0.034,
    )
    app = create_app(config, SlowBlobDetector(float(delay), Path(log)))
    uvicorn.run(app, host="127.0.0.1", port=int(port), log_level="warning")
