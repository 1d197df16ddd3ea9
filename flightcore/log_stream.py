"""The flight log's CSV, written block by block while the flight runs.

`CsvLogStream(path)` opens (creates) the file at once, so an impossible path or a directory is an
error before anything is flown; `write(log)` appends a `SimLog` block's rows (the header, naming
the columns, with the first block); `SimLog.to_csv` writes a whole log through it. The format is
the one `flightcore sim --log` has always written (`%.9g`, comma-separated, one header line).
"""

from __future__ import annotations

from pathlib import Path
from typing import IO, TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from flightcore.loop import SimLog


class CsvLogStream:
    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if self.path.is_dir():
            raise IsADirectoryError(f"{self.path} is a directory")
        if not self.path.parent.exists():
            self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fh: IO[str] | None = open(self.path, "w", encoding="ascii", newline="")
        self._columns: tuple[str, ...] | None = None
        self.rows = 0

    def write(self, log: SimLog) -> None:
        assert self._fh is not None, "log stream closed"
        if self._columns is None:
            self._columns = log.columns
            self._fh.write(",".join(self._columns) + "\n")
        elif log.columns != self._columns:
            raise ValueError(f"log block columns {log.columns} differ from the file's {self._columns}")
        np.savetxt(self._fh, log.table(), delimiter=",", fmt="%.9g")
        self._fh.flush()
        self.rows += len(log.t)

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None

    def __enter__(self) -> CsvLogStream:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
