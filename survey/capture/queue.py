"""The companion's durable capture queue: SQLite in WAL mode, synchronous=FULL.

Every capture is a row, written *before* anything else happens to it, and moved through its states
in single committed transactions:

    triggered  the trigger was seen (seq, source, autopilot time); the shutter not yet pressed
    taken      the camera has the photo (its file name, the shutter/ack/encoding times)
    fetched    the original bytes are on local disk (size-checked, fsynced; sha256 kept)
    tagged     the geotagged copy (EXIF GPS) is written and fsynced
    posted     `survey serve` accepted it (201 new / 200 already known); its capture id kept
    failed     the camera never produced a file for the trigger (kept, reported, never posted)

A restart resumes from the states on disk: `taken` rows are fetched again, `fetched` ones tagged,
`tagged` ones posted. The service de-duplicates by content hash, so a post interrupted between the
service's commit and ours is re-sent safely and counted once (the 200 answer), never twice.
(mission_id, seq) is unique: a trigger seen twice (two links, a re-request) is one capture.
"""

from __future__ import annotations

import json
import sqlite3
import threading
import time
from pathlib import Path
from typing import Any

STATES = ("triggered", "taken", "fetched", "tagged", "posted", "failed")

SCHEMA = """
CREATE TABLE IF NOT EXISTS captures (
    mission_id     TEXT NOT NULL,
    seq            INTEGER NOT NULL,           -- trigger sequence (CAMERA_TRIGGER.seq or ours)
    state          TEXT NOT NULL CHECK (state IN ('triggered','taken','fetched','tagged','posted','failed')),
    trigger_source TEXT NOT NULL,
    trigger_boot_s REAL,                       -- autopilot boot clock
    trigger_unix_s REAL,                       -- UTC of the trigger (clock map)
    trigger_mono_s REAL,                       -- companion monotonic clock
    camera_file    TEXT,
    shot           TEXT,                       -- JSON: times, protocol log, backend facts
    geotag         TEXT,                       -- JSON: lat, lon, alt, attitude, source, accuracy
    original_path  TEXT,
    tagged_path    TEXT,
    sha256         TEXT,
    bytes          INTEGER,
    attempts       INTEGER NOT NULL DEFAULT 0,
    next_try_unix  REAL NOT NULL DEFAULT 0,
    last_error     TEXT,
    service_id     TEXT,
    service_dup    INTEGER,
    created_unix   REAL NOT NULL,
    posted_unix    REAL,
    PRIMARY KEY (mission_id, seq)
);
CREATE INDEX IF NOT EXISTS captures_state ON captures (state, next_try_unix);
"""


class CaptureQueue:
    """Thread-safe (one connection, one lock); every method is one committed transaction."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._lock = threading.Lock()
        self._db = sqlite3.connect(self.path, check_same_thread=False, isolation_level=None, timeout=30.0)
        self._db.row_factory = sqlite3.Row
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute("PRAGMA synchronous=FULL")
        self._db.executescript(SCHEMA)

    def close(self) -> None:
        with self._lock:
            self._db.close()

    def _exec(self, sql: str, params: tuple = ()) -> int:
        with self._lock:
            return self._db.execute(sql, params).rowcount

    # -- transitions ---------------------------------------------------------------------------------
    def record_trigger(
        self,
        mission_id: str,
        seq: int,
        source: str,
        boot_s: float | None,
        unix_s: float | None,
        mono_s: float,
    ) -> bool:
        """A new trigger (True), or one already recorded (False: do not press the shutter again)."""
        n = self._exec(
            "INSERT OR IGNORE INTO captures (mission_id, seq, state, trigger_source, trigger_boot_s, "
            "trigger_unix_s, trigger_mono_s, created_unix) VALUES (?, ?, 'triggered', ?, ?, ?, ?, ?)",
            (mission_id, seq, source, boot_s, unix_s, mono_s, time.time()),
        )
        return n == 1

    def record_shot(self, mission_id: str, seq: int, camera_file: str, shot: dict, geotag: dict) -> None:
        self._exec(
            "UPDATE captures SET state='taken', camera_file=?, shot=?, geotag=? "
            "WHERE mission_id=? AND seq=? AND state='triggered'",
            (camera_file, json.dumps(shot), json.dumps(geotag), mission_id, seq),
        )

    def update_shot(self, mission_id: str, seq: int, shot: dict) -> None:
        self._exec(
            "UPDATE captures SET shot=? WHERE mission_id=? AND seq=?", (json.dumps(shot), mission_id, seq)
        )

    def record_fetched(self, mission_id: str, seq: int, path: str, sha: str, size: int) -> None:
        self._exec(
            "UPDATE captures SET state='fetched', original_path=?, sha256=?, bytes=?, last_error=NULL "
            "WHERE mission_id=? AND seq=? AND state='taken'",
            (path, sha, size, mission_id, seq),
        )

    def record_tagged(self, mission_id: str, seq: int, path: str) -> None:
        self._exec(
            "UPDATE captures SET state='tagged', tagged_path=?, next_try_unix=0 "
            "WHERE mission_id=? AND seq=? AND state='fetched'",
            (path, mission_id, seq),
        )

    def record_posted(self, mission_id: str, seq: int, service_id: str, duplicate: bool) -> None:
        self._exec(
            "UPDATE captures SET state='posted', service_id=?, service_dup=?, posted_unix=?, last_error=NULL "
            "WHERE mission_id=? AND seq=? AND state='tagged'",
            (service_id, int(duplicate), time.time(), mission_id, seq),
        )

    def record_failure(
        self, mission_id: str, seq: int, error: str, retry_in_s: float | None, now: float | None = None
    ) -> None:
        """A failed step: retried after `retry_in_s`, or (None) the capture is given up as failed."""
        if retry_in_s is None:
            self._exec(
                "UPDATE captures SET state='failed', last_error=?, attempts=attempts+1 "
                "WHERE mission_id=? AND seq=?",
                (error, mission_id, seq),
            )
        else:
            self._exec(
                "UPDATE captures SET last_error=?, attempts=attempts+1, next_try_unix=? "
                "WHERE mission_id=? AND seq=?",
                (error, (time.time() if now is None else now) + retry_in_s, mission_id, seq),
            )

    # -- queries ----------------------------------------------------------------------------------------
    def due(self, state: str, limit: int = 50, now: float | None = None) -> list[dict]:
        with self._lock:
            rows = self._db.execute(
                "SELECT * FROM captures WHERE state=? AND next_try_unix<=? ORDER BY created_unix LIMIT ?",
                (state, time.time() if now is None else now, limit),
            ).fetchall()
        return [_decode(r) for r in rows]

    def all(self, mission_id: str | None = None) -> list[dict]:
        with self._lock:
            if mission_id is None:
                rows = self._db.execute("SELECT * FROM captures ORDER BY mission_id, seq").fetchall()
            else:
                rows = self._db.execute(
                    "SELECT * FROM captures WHERE mission_id=? ORDER BY seq", (mission_id,)
                ).fetchall()
        return [_decode(r) for r in rows]

    def counts(self) -> dict[str, int]:
        with self._lock:
            rows = self._db.execute("SELECT state, COUNT(*) FROM captures GROUP BY state").fetchall()
        out = dict.fromkeys(STATES, 0)
        out.update({r[0]: r[1] for r in rows})
        return out

    def max_seq(self, mission_id: str) -> int:
        with self._lock:
            row = self._db.execute(
                "SELECT MAX(seq) FROM captures WHERE mission_id=?", (mission_id,)
            ).fetchone()
        return -1 if row[0] is None else int(row[0])


def _decode(row: sqlite3.Row) -> dict[str, Any]:
    d = dict(row)
    for k in ("shot", "geotag"):
        if d.get(k):
            d[k] = json.loads(d[k])
    return d
