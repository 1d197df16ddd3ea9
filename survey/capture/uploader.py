"""Posting geotagged captures to `survey serve`: retry with capped exponential backoff, exactly once.

Each `tagged` row of the queue is posted as `POST /captures` (multipart: the geotagged JPEG and its
`CaptureMeta` JSON). 201 (new) and 200 (the service already has these bytes: an earlier post whose
answer we never saw) both end in `posted`; the service's SHA-256 content id makes the re-post
harmless, so "exactly once" holds across kills and restarts. Connection errors, timeouts, 5xx, 408
and 429 are retried after 1, 2, 4 ... 30 s (+-20 % jitter); another 4xx is the capture's fault
(bad metadata) and is retried only every 5 minutes, with the service's answer kept in `last_error`.
"""

from __future__ import annotations

import json
import math
import random
import threading
import time
from collections.abc import Callable
from pathlib import Path

from survey.capture.queue import CaptureQueue

BACKOFF_BASE_S = 1.0
BACKOFF_CAP_S = 30.0
PERMANENT_RETRY_S = 300.0


def backoff_s(attempts: int, rng: random.Random | None = None) -> float:
    """Delay before try number `attempts + 1` (attempts >= 0)."""
    d = min(BACKOFF_CAP_S, BACKOFF_BASE_S * 2.0 ** max(0, attempts))
    return d * (0.8 + 0.4 * (rng or random).random())


def capture_metadata(row: dict) -> dict:
    """The `CaptureMeta` JSON of a queue row."""
    g = row["geotag"]
    shot = row.get("shot") or {}
    meta = {
        "mission_id": row["mission_id"],
        "time": g.get("utc"),
        "lat": g["lat"],
        "lon": g["lon"],
        "altitude_m": g["relative_alt_m"],
        "yaw_deg": g.get("yaw_deg"),
        "capture_index": row["seq"],
        "gsd_mm_px": g.get("gsd_mm_px"),
        "camera_model": shot.get("camera_model"),
        "camera_serial": shot.get("camera_serial"),
        "lens": shot.get("lens"),
        "file_name": row.get("camera_file"),
        "trigger_seq": row["seq"],
        "geotag_source": g.get("source"),
        "geotag_accuracy_h_m": g.get("accuracy_h_m"),
        "geotag_accuracy_v_m": g.get("accuracy_v_m"),
        "roll_deg": g.get("roll_deg"),
        "pitch_deg": g.get("pitch_deg"),
    }
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in meta.items()}


class Uploader:
    """Posts due rows; `run_once` for tests and the shutdown flush, `start`/`stop` for a thread."""

    def __init__(
        self,
        queue: CaptureQueue,
        base_url: str,
        token: str | None = None,
        client=None,
        clock: Callable[[], float] = time.time,
        timeout_s: float = 60.0,
        log: Callable[[str], None] = lambda s: None,
    ) -> None:
        import httpx

        self.queue = queue
        self.base_url = base_url.rstrip("/")
        headers = {"authorization": f"Bearer {token}"} if token else {}
        self.client = client or httpx.Client(base_url=self.base_url, timeout=timeout_s, headers=headers)
        self.clock = clock
        self.log = log
        self.posts = 0  # HTTP requests made (successful or not)
        self.posted = 0
        self.duplicates = 0
        self._stop = threading.Event()
        self._wake = threading.Event()
        self._thread: threading.Thread | None = None
        self._rng = random.Random(0)
        # One pass at a time: the uploader thread and a draining caller (`survey capture` at exit) would
        # otherwise both read the same due rows and post each twice (harmless at the service, 200
        # "already known", but two requests where one is due).
        self._pass = threading.Lock()

    def notify(self) -> None:
        self._wake.set()

    def run_once(self) -> int:
        """Post every due row once; returns how many were posted. Passes never overlap."""
        with self._pass:
            return self._run_once()

    def _run_once(self) -> int:
        import httpx

        done = 0
        for row in self.queue.due("tagged", now=self.clock()):
            if self._stop.is_set():
                break
            path = Path(row["tagged_path"])
            try:
                data = path.read_bytes()
            except OSError as exc:
                self.queue.record_failure(
                    row["mission_id"],
                    row["seq"],
                    f"geotagged file unreadable: {exc}",
                    PERMANENT_RETRY_S,
                    now=self.clock(),
                )
                continue
            self.posts += 1
            try:
                r = self.client.post(
                    "/captures",
                    files={"image": (path.name, data, "image/jpeg")},
                    data={"metadata": json.dumps(capture_metadata(row))},
                )
            except httpx.HTTPError as exc:
                delay = backoff_s(row["attempts"], self._rng)
                self.queue.record_failure(
                    row["mission_id"], row["seq"], f"service unreachable: {exc!r}", delay, now=self.clock()
                )
                self.log(
                    f"capture: post of #{row['seq']} failed ({type(exc).__name__}); retry in {delay:.1f} s"
                )
                continue
            if r.status_code in (200, 201):
                body = r.json()
                self.queue.record_posted(row["mission_id"], row["seq"], body["id"], r.status_code == 200)
                self.posted += 1
                self.duplicates += r.status_code == 200
                done += 1
                self.log(
                    f"capture: #{row['seq']} posted ({'already known' if r.status_code == 200 else 'new'})"
                )
            elif r.status_code >= 500 or r.status_code in (408, 429):
                delay = backoff_s(row["attempts"], self._rng)
                self.queue.record_failure(
                    row["mission_id"],
                    row["seq"],
                    f"service {r.status_code}: {r.text[:200]}",
                    delay,
                    now=self.clock(),
                )
            else:
                self.queue.record_failure(
                    row["mission_id"],
                    row["seq"],
                    f"service refused it: {r.status_code} {r.text[:300]}",
                    PERMANENT_RETRY_S,
                    now=self.clock(),
                )
                self.log(f"capture: #{row['seq']} refused by the service: {r.status_code} {r.text[:200]}")
        return done

    def _loop(self) -> None:
        while not self._stop.is_set():
            try:
                self.run_once()
            except Exception as exc:  # never let the uploader thread die silently
                self.log(f"capture: uploader error: {exc!r}")
            self._wake.wait(0.5)
            self._wake.clear()

    def start(self) -> Uploader:
        self._thread = threading.Thread(target=self._loop, name="capture-uploader", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._wake.set()
        if self._thread is not None:
            self._thread.join(10.0)
        self.client.close()
