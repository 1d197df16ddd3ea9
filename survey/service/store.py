"""Durable capture storage: SQLite (WAL, synchronous=FULL) for records, files for image bytes.

A capture's id is the SHA-256 of its image bytes, so posting the same photo again finds the
existing record instead of queueing it twice (idempotent uploads).

Crash safety, step by step:

* upload: bytes are written to ``images/<id[:2]>/<id><ext>`` via a temporary file, fsync and
  rename; only then is the row inserted and committed. The client is told "accepted" after the
  commit, so an accepted capture survives a kill. A kill before the commit leaves at most an
  orphan file, which the re-post overwrites;
* counting: the worker claims a row (queued → counting) in one transaction and writes the count
  (counting → done, heads) in another. A row found in ``counting`` at start-up belongs to a worker
  that died mid-count and goes back to ``queued``; its count had not been committed, so it is
  counted exactly once, by the next worker.
"""

from __future__ import annotations

import datetime as dt
import hashlib
import json
import os
import sqlite3
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any

SCHEMA = """
CREATE TABLE IF NOT EXISTS captures (
    id            TEXT PRIMARY KEY,          -- sha256 of the image bytes
    mission_id    TEXT NOT NULL,
    capture_index INTEGER,
    time          TEXT,
    lat           REAL,
    lon           REAL,
    altitude_m    REAL,
    yaw_deg       REAL,
    gsd_mm_px     REAL,
    footprint_w_m REAL,
    footprint_h_m REAL,
    width_px      INTEGER NOT NULL,
    height_px     INTEGER NOT NULL,
    area_m2       REAL,
    image_path    TEXT NOT NULL,
    bytes         INTEGER NOT NULL,
    status        TEXT NOT NULL CHECK (status IN ('queued', 'counting', 'done', 'failed')),
    heads         INTEGER,
    error         TEXT,
    attempts      INTEGER NOT NULL DEFAULT 0,
    received_at   TEXT NOT NULL,
    counted_at    TEXT
);
CREATE INDEX IF NOT EXISTS captures_mission ON captures (mission_id);
CREATE INDEX IF NOT EXISTS captures_status ON captures (status, received_at);
"""

STATUSES = ("queued", "counting", "done", "failed")

# One detector calibration per mission (`survey calibrate`): JSON of a RatioCalibration.
CALIBRATION_SCHEMA = """
CREATE TABLE IF NOT EXISTS calibrations (
    mission_id    TEXT PRIMARY KEY,
    calibration   TEXT NOT NULL,
    created_at    TEXT NOT NULL
);
"""


def _now() -> str:
    return dt.datetime.now(dt.UTC).isoformat(timespec="milliseconds")


def content_id(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


@dataclass(frozen=True)
class NewCapture:
    """What the API validated about an upload, ready to store."""

    mission_id: str
    width_px: int
    height_px: int
    extension: str
    capture_index: int | None = None
    time: str | None = None
    lat: float | None = None
    lon: float | None = None
    altitude_m: float | None = None
    yaw_deg: float | None = None
    gsd_mm_px: float | None = None
    footprint_w_m: float | None = None
    footprint_h_m: float | None = None
    provenance: dict | None = None  # camera, file, trigger, geotag source/accuracy, attitude

    @property
    def area_m2(self) -> float | None:
        """Ground area of the photo: from its footprint, else from pixels × GSD²."""
        if self.footprint_w_m is not None and self.footprint_h_m is not None:
            return self.footprint_w_m * self.footprint_h_m
        if self.gsd_mm_px is not None:
            return self.width_px * self.height_px * (self.gsd_mm_px / 1000.0) ** 2
        return None


class CaptureStore:
    """Thread-safe access to the capture database (one connection, one lock)."""

    def __init__(self, db_path: Path, images_dir: Path | None = None) -> None:
        self.db_path = Path(db_path)
        self.db_path.parent.mkdir(parents=True, exist_ok=True)
        self.images_dir = (
            Path(images_dir) if images_dir else self.db_path.parent / f"{self.db_path.stem}_images"
        )
        self.images_dir.mkdir(parents=True, exist_ok=True)
        self._lock = threading.Lock()
        self._db = sqlite3.connect(self.db_path, check_same_thread=False, isolation_level=None, timeout=30.0)
        self._db.row_factory = sqlite3.Row
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute("PRAGMA synchronous=FULL")
        self._db.executescript(SCHEMA)
        self._db.executescript(CALIBRATION_SCHEMA)
        self._migrate()

    def _migrate(self) -> None:
        """Columns added after the first release (an older database gains them, empty)."""
        have = {r[1] for r in self._db.execute("PRAGMA table_info(captures)")}
        if "provenance" not in have:
            self._db.execute("ALTER TABLE captures ADD COLUMN provenance TEXT")

    def close(self) -> None:
        with self._lock:
            self._db.close()

    # -- uploads

    def _write_image(self, cid: str, data: bytes, ext: str) -> Path:
        path = self.images_dir / cid[:2] / f"{cid}{ext}"
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + f".tmp{os.getpid()}-{threading.get_ident()}")
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
        return path

    def add(self, data: bytes, meta: NewCapture) -> tuple[dict, bool]:
        """Store an upload; returns (record, created). A known image returns its record, False."""
        cid = content_id(data)
        existing = self.get(cid)
        if existing is not None:
            return existing, False
        path = self._write_image(cid, data, meta.extension)
        try:
            created = self._insert(cid, meta, path, len(data))
        except BaseException:
            # Nothing is left behind by a refused or failed request (issue 16 #11); a concurrent
            # upload of the same bytes that committed keeps its file.
            if self.get(cid) is None:
                path.unlink(missing_ok=True)
            raise
        record = self.get(cid)
        assert record is not None
        return record, created

    def _insert(self, cid: str, meta: NewCapture, path: Path, size: int) -> bool:
        with self._lock:
            cur = self._db.execute(
                "INSERT OR IGNORE INTO captures (id, mission_id, capture_index, time, lat, lon, "
                "altitude_m, yaw_deg, gsd_mm_px, footprint_w_m, footprint_h_m, width_px, height_px, "
                "area_m2, image_path, bytes, status, received_at, provenance) "
                "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, 'queued', ?, ?)",
                (
                    cid,
                    meta.mission_id,
                    meta.capture_index,
                    meta.time,
                    meta.lat,
                    meta.lon,
                    meta.altitude_m,
                    meta.yaw_deg,
                    meta.gsd_mm_px,
                    meta.footprint_w_m,
                    meta.footprint_h_m,
                    meta.width_px,
                    meta.height_px,
                    meta.area_m2,
                    str(path),
                    size,
                    _now(),
                    json.dumps(meta.provenance) if meta.provenance else None,
                ),
            )
            return cur.rowcount == 1

    # -- queries

    def get(self, cid: str) -> dict | None:
        with self._lock:
            row = self._db.execute("SELECT * FROM captures WHERE id = ?", (cid,)).fetchone()
        return _with_provenance(dict(row)) if row else None

    def mission(self, mission_id: str) -> list[dict]:
        with self._lock:
            rows = self._db.execute(
                "SELECT * FROM captures WHERE mission_id = ? ORDER BY capture_index, received_at",
                (mission_id,),
            ).fetchall()
        return [_with_provenance(dict(r)) for r in rows]

    def status_counts(self) -> dict[str, int]:
        with self._lock:
            rows = self._db.execute("SELECT status, COUNT(*) FROM captures GROUP BY status").fetchall()
        out = dict.fromkeys(STATUSES, 0)
        out.update({r[0]: r[1] for r in rows})
        return out

    # -- the worker's side

    def requeue_interrupted(self) -> int:
        """Rows left in 'counting' by a worker that died go back to the queue (start-up only)."""
        with self._lock:
            return self._db.execute(
                "UPDATE captures SET status = 'queued' WHERE status = 'counting'"
            ).rowcount

    def claim_next(self) -> dict | None:
        """Atomically take the oldest queued capture (queued → counting)."""
        with self._lock:
            row = self._db.execute(
                "UPDATE captures SET status = 'counting', attempts = attempts + 1 "
                "WHERE id = (SELECT id FROM captures WHERE status = 'queued' "
                "            ORDER BY received_at, rowid LIMIT 1) "
                "RETURNING *"
            ).fetchone()
        return dict(row) if row else None

    def finish(self, cid: str, heads: int) -> bool:
        """Record the count (counting → done). False if the row was not being counted."""
        with self._lock:
            return (
                self._db.execute(
                    "UPDATE captures SET status = 'done', heads = ?, error = NULL, counted_at = ? "
                    "WHERE id = ? AND status = 'counting'",
                    (int(heads), _now(), cid),
                ).rowcount
                == 1
            )

    def fail(self, cid: str, error: str) -> None:
        with self._lock:
            self._db.execute(
                "UPDATE captures SET status = 'failed', error = ?, counted_at = ? "
                "WHERE id = ? AND status = 'counting'",
                (error, _now(), cid),
            )

    # -- calibration (hand counts → detector ratio), one per mission

    def set_calibration(self, mission_id: str, calibration: dict) -> None:
        """Store (replace) the mission's calibration; every later yield of the mission uses it."""
        import json

        with self._lock:
            self._db.execute(
                "INSERT INTO calibrations (mission_id, calibration, created_at) VALUES (?, ?, ?) "
                "ON CONFLICT (mission_id) DO UPDATE SET calibration = excluded.calibration, "
                "created_at = excluded.created_at",
                (mission_id, json.dumps(calibration), _now()),
            )

    def calibration(self, mission_id: str) -> dict | None:
        import json

        with self._lock:
            row = self._db.execute(
                "SELECT calibration FROM calibrations WHERE mission_id = ?", (mission_id,)
            ).fetchone()
        return json.loads(row[0]) if row else None

    def raw(self, sql: str, params: tuple[Any, ...] = ()) -> list[dict]:
        """Read-only query helper for reports and tests."""
        with self._lock:
            return [dict(r) for r in self._db.execute(sql, params).fetchall()]


def _with_provenance(record: dict) -> dict:
    """The provenance JSON column as a dict (None when the capture was posted without one)."""
    raw = record.get("provenance")
    record["provenance"] = json.loads(raw) if raw else None
    return record
