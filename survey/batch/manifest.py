"""The batch-counting manifest: which photos to count, one row per image.

A manifest is a CSV or Parquet table with columns ``field`` (field id), ``flight`` (flight id),
``image`` (a path, relative to the manifest's folder or absolute, or a ``file://`` URI) and,
optionally, ``gsd_mm_px`` (ground sampling distance, for head density). A folder can stand in
for a manifest: every image below it, ``flight`` = the image's parent folder (relative to the
given folder), ``field`` = ``--field`` (default: the folder's name).

The key of an image is (flight, image) as written in the manifest: it is what the results are
stored under, so a re-run finds what was done whatever the working directory.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import unquote, urlparse

REQUIRED = ("field", "flight", "image")


class ManifestError(ValueError):
    """A manifest that cannot be read: missing file or column, empty, duplicate keys."""


@dataclass(frozen=True, slots=True)
class ManifestRow:
    field: str
    flight: str
    image: str  # as written in the manifest: the stored key
    path: str  # where to read it (absolute)
    gsd_mm_px: float | None = None

    @property
    def key(self) -> tuple[str, str]:
        return (self.flight, self.image)


def _resolve(image: str, base: Path) -> str:
    if image.startswith("file://"):
        return unquote(urlparse(image).path)
    if "://" in image:
        raise ManifestError(
            f"image {image!r}: only local paths and file:// URIs are read "
            "here (object-store URIs need a reader on the cluster)"
        )
    p = Path(image).expanduser()
    return str(p if p.is_absolute() else (base / p).resolve())


def _gsd(value: object, where: str) -> float | None:
    if value is None or value == "":
        return None
    try:
        g = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ManifestError(f"{where}: gsd_mm_px {value!r} is not a number") from None
    if math.isnan(g):
        return None
    if not (math.isfinite(g) and g > 0):
        raise ManifestError(f"{where}: gsd_mm_px {value!r} must be positive")
    return g


def _records(path: Path) -> list[dict]:
    if path.suffix.lower() == ".parquet":
        try:
            import pyarrow.parquet as pq
        except ImportError:
            raise ManifestError(
                f"{path}: reading Parquet needs pyarrow (pip install -e '.[scale]'), or give a CSV"
            ) from None
        return pq.read_table(path).to_pylist()
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def read_manifest(path: str | Path, field: str | None = None) -> list[ManifestRow]:
    """Rows of a manifest file, or of every image below a folder (module docstring)."""
    p = Path(path)
    if p.is_dir():
        return _from_folder(p, field)
    if not p.is_file():
        raise ManifestError(f"manifest not found: {p}")
    recs = _records(p)
    if not recs:
        raise ManifestError(f"{p}: no rows")
    missing = [c for c in REQUIRED if c not in recs[0]]
    if missing:
        raise ManifestError(
            f"{p}: missing column(s) {', '.join(missing)} (need {', '.join(REQUIRED)}[, gsd_mm_px])"
        )
    base = p.parent.resolve()
    rows, seen = [], set()
    for i, r in enumerate(recs, start=2):
        where = f"{p}:{i}"
        vals = [str(r[c]).strip() if r[c] is not None else "" for c in REQUIRED]
        if not all(vals):
            raise ManifestError(f"{where}: empty field, flight or image")
        row = ManifestRow(vals[0], vals[1], vals[2], _resolve(vals[2], base), _gsd(r.get("gsd_mm_px"), where))
        if row.key in seen:
            raise ManifestError(f"{where}: image {row.image!r} of flight {row.flight!r} listed twice")
        seen.add(row.key)
        rows.append(row)
    return rows


def _from_folder(folder: Path, field: str | None) -> list[ManifestRow]:
    from survey.counting.imageio import IMAGE_SUFFIXES

    root = folder.resolve()
    paths = sorted(q for q in root.rglob("*") if q.is_file() and q.suffix.lower() in IMAGE_SUFFIXES)
    if not paths:
        raise ManifestError(f"{folder}: no image files")
    name = field or root.name
    rows = []
    for q in paths:
        rel = q.resolve().relative_to(root)
        flight = rel.parent.as_posix() if rel.parent != Path(".") else root.name
        rows.append(ManifestRow(name, flight, rel.as_posix(), str(q.resolve())))
    return rows


def write_manifest(rows: list[ManifestRow], path: str | Path) -> Path:
    """A CSV manifest (images as absolute paths)."""
    path = Path(path)
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(REQUIRED + ("gsd_mm_px",))
        for r in rows:
            w.writerow([r.field, r.flight, r.image, "" if r.gsd_mm_px is None else r.gsd_mm_px])
    return path
