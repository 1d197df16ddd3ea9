"""Where batch counts land: SQLite tables keyed by (flight, image[, tile]), written idempotently.

The tables live beside the capture service's (`survey.service.store`; pass its database with
``--db``) or in a database of their own. Each image's row and its tiles' rows are written in one
transaction with ``INSERT OR REPLACE`` on the key: an image counted twice (a retried task, a
re-run) is stored once, with the last identical result; a kill between transactions loses at
most the images not yet committed, and those are counted again on resume.

* ``batch_images(flight, image, field, path, width_px, height_px, gsd_mm_px, area_m2, heads,
  n_tiles, error, model, counted_at)``, primary key (flight, image);
* ``batch_tiles(flight, image, tile, x0, y0, x1, y1, heads)``, primary key (flight, image, tile);
  a head is attributed to the first tile (row-major) that holds its box centre, so the tiles'
  heads sum to the image's.

Per-field head density and yield come afterwards from a GROUP BY (`field_densities`), not from
the engine.
"""

from __future__ import annotations

import datetime as dt
import sqlite3
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

SCHEMA = """
CREATE TABLE IF NOT EXISTS batch_images (
    flight     TEXT NOT NULL,
    image      TEXT NOT NULL,
    field      TEXT NOT NULL,
    path       TEXT NOT NULL,
    width_px   INTEGER,
    height_px  INTEGER,
    gsd_mm_px  REAL,
    area_m2    REAL,
    heads      INTEGER,
    n_tiles    INTEGER,
    error      TEXT,
    model      TEXT,
    counted_at TEXT NOT NULL,
    PRIMARY KEY (flight, image)
);
CREATE TABLE IF NOT EXISTS batch_tiles (
    flight TEXT NOT NULL,
    image  TEXT NOT NULL,
    tile   INTEGER NOT NULL,
    x0 INTEGER, y0 INTEGER, x1 INTEGER, y1 INTEGER,
    heads  INTEGER NOT NULL,
    PRIMARY KEY (flight, image, tile)
);
"""
IMAGE_COLUMNS = (
    "flight",
    "image",
    "field",
    "path",
    "width_px",
    "height_px",
    "gsd_mm_px",
    "area_m2",
    "heads",
    "n_tiles",
    "error",
    "model",
)
TILE_COLUMNS = ("flight", "image", "tile", "x0", "y0", "x1", "y1", "heads")


class BatchStore:
    """One writer (the driver); workers never touch the database."""

    def __init__(self, db_path: str | Path) -> None:
        self.path = Path(db_path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._db = sqlite3.connect(self.path, isolation_level=None, timeout=30.0)
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute("PRAGMA synchronous=FULL")
        self._db.executescript(SCHEMA)

    def close(self) -> None:
        self._db.close()

    def __enter__(self) -> BatchStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def done_keys(self, retry_errors: bool = False) -> set[tuple[str, str]]:
        """(flight, image) of every image already stored (with `retry_errors`, only counted
        ones: a skipped image is tried again)."""
        q = "SELECT flight, image FROM batch_images"
        if retry_errors:
            q += " WHERE error IS NULL"
        return {(f, i) for f, i in self._db.execute(q)}

    def write(self, images: Sequence[dict[str, Any]]) -> int:
        """Store image results (each with a ``tiles`` list of dicts) in one transaction."""
        if not images:
            return 0
        now = dt.datetime.now(dt.UTC).isoformat(timespec="seconds")
        cur = self._db.cursor()
        cur.execute("BEGIN IMMEDIATE")
        try:
            for r in images:
                cur.execute(
                    f"INSERT OR REPLACE INTO batch_images ({', '.join(IMAGE_COLUMNS)}, "
                    f"counted_at) VALUES ({', '.join('?' * (len(IMAGE_COLUMNS) + 1))})",
                    [r.get(c) for c in IMAGE_COLUMNS] + [now],
                )
                # a re-count replaces the image's tiles whole (a different tiling leaves no rest)
                cur.execute(
                    "DELETE FROM batch_tiles WHERE flight = ? AND image = ?", (r["flight"], r["image"])
                )
                cur.executemany(
                    f"INSERT OR REPLACE INTO batch_tiles ({', '.join(TILE_COLUMNS)}) VALUES "
                    f"({', '.join('?' * len(TILE_COLUMNS))})",
                    [
                        [r["flight"], r["image"], t["tile"], t["x0"], t["y0"], t["x1"], t["y1"], t["heads"]]
                        for t in r.get("tiles", ())
                    ],
                )
            cur.execute("COMMIT")
        except BaseException:
            cur.execute("ROLLBACK")
            raise
        return len(images)

    def images(self) -> list[dict[str, Any]]:
        cur = self._db.execute(f"SELECT {', '.join(IMAGE_COLUMNS)} FROM batch_images ORDER BY flight, image")
        return [dict(zip(IMAGE_COLUMNS, rec)) for rec in cur]

    def tiles(self) -> list[dict[str, Any]]:
        cur = self._db.execute(
            f"SELECT {', '.join(TILE_COLUMNS)} FROM batch_tiles ORDER BY flight, image, tile"
        )
        return [dict(zip(TILE_COLUMNS, rec)) for rec in cur]

    def field_rows(self) -> list[tuple[str, str, int, float | None]]:
        """(field, image, heads, area_m2) of every counted image, field by field."""
        return [
            tuple(r)
            for r in self._db.execute(
                "SELECT field, image, heads, area_m2 FROM batch_images WHERE error IS NULL "
                "ORDER BY field, flight, image"
            )
        ]

    def export_parquet(self, folder: str | Path) -> list[Path]:
        """images.parquet and tiles.parquet (needs pyarrow)."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        out = Path(folder)
        out.mkdir(parents=True, exist_ok=True)
        written = []
        for name, rows, cols in (
            ("images", self.images(), IMAGE_COLUMNS),
            ("tiles", self.tiles(), TILE_COLUMNS),
        ):
            table = pa.Table.from_pydict({c: [r[c] for r in rows] for c in cols})
            pq.write_table(table, out / f"{name}.parquet")
            written.append(out / f"{name}.parquet")
        return written


def field_densities(
    rows: Iterable[tuple[str, str, int, float | None]],
    kernels_per_head: float | None = None,
    kernel_weight_g: float | None = None,
) -> list[dict[str, Any]]:
    """Per field: images, heads, and — where every image has a ground area — the mean head
    density over images with its 95 % interval, and the yield when kernels per head and kernel
    weight are given (`survey.yield_model.field_estimate`, Section 6.3.2)."""
    from survey.yield_model import YieldInputError, field_estimate, head_density

    by_field: dict[str, list[tuple[int, float | None]]] = {}
    for field, _image, heads, area in rows:
        by_field.setdefault(field, []).append((int(heads), area))
    out = []
    for field, recs in by_field.items():
        row: dict[str, Any] = {"field": field, "images": len(recs), "heads": sum(h for h, _ in recs)}
        if all(a is not None and a > 0 for _, a in recs):
            dens = [head_density(h, a) for h, a in recs]  # type: ignore[arg-type]
            row["area_m2"] = sum(a for _, a in recs)
            row["heads_per_m2"] = sum(dens) / len(dens)
            if kernels_per_head is not None and kernel_weight_g is not None:
                try:
                    est = field_estimate(dens, kernels_per_head, kernel_weight_g)
                except YieldInputError as exc:  # e.g. an untrained detector's 0 heads/m²
                    row["yield_error"] = str(exc)
                else:
                    row.update(
                        heads_per_m2_ci95=est.heads_per_m2_ci95,
                        yield_t_ha=est.estimate.yield_t_ha,
                        yield_t_ha_ci95=est.yield_t_ha_ci95,
                        warnings=list(est.estimate.warnings),
                    )
        out.append(row)
    return out
