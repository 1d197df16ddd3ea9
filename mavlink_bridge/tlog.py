"""`.tlog` telemetry logs: every frame each link sends or receives, as MAVProxy writes them.

Format (read by `pymavlink.mavutil.mavlink_connection(path)`, MAVExplorer, QGC): a sequence of
records, each an 8-byte big-endian timestamp in µs since the Unix epoch followed by one raw
MAVLink frame (signature included). Timestamps come from the app clock:
`epoch_us + now_s * 1e6`, so a lockstep run at `--speed 10` logs simulated time; pass a fixed
`epoch_us` for byte-identical logs from identical runs.
"""

from __future__ import annotations

import struct
import time
from pathlib import Path
from typing import BinaryIO

_TS = struct.Struct(">Q")


class TlogWriter:
    def __init__(self, path: str | Path, epoch_us: int | None = None, flush_every: int = 256) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.epoch_us = int(time.time() * 1e6) if epoch_us is None else int(epoch_us)
        self._file: BinaryIO | None = open(self.path, "wb")
        self._pending = 0
        self.flush_every = flush_every
        self.frames = 0

    def write(self, now_s: float, frame: bytes) -> None:
        if self._file is None:
            return
        self._file.write(_TS.pack(max(0, self.epoch_us + int(now_s * 1e6))))
        self._file.write(frame)
        self.frames += 1
        self._pending += 1
        if self._pending >= self.flush_every:
            self._file.flush()
            self._pending = 0

    def flush(self) -> None:
        if self._file is not None:
            self._file.flush()
            self._pending = 0

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None

    def __enter__(self) -> TlogWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
