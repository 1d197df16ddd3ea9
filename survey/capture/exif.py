"""Geotag outputs: EXIF GPS in a copy of the photo (no re-encoding) and photogrammetry sidecars.

- EXIF: `piexif.insert` replaces the APP1 segment of the JPEG and leaves the compressed scan data
  byte-identical (docs/references.md G5.5); the camera's original stays untouched for audit. Written:
  GPSLatitude/Longitude(+Ref), GPSAltitude (MSL), GPSTimeStamp/GPSDateStamp (UTC of the trigger),
  GPSHPositioningError (the geotag's horizontal accuracy), GPSImgDirection (heading, true north),
  GPSMapDatum WGS-84, DateTimeOriginal + SubSecTimeOriginal + OffsetTimeOriginal (UTC), and the
  camera's Make/Model/SerialNumber/LensModel. Attitude goes in the sidecars (EXIF has no roll/pitch).
- Pix4D CSV (support article 360056389172): `imagename,latitude,longitude,altitude,omega,phi,kappa,
  accuracy_horz,accuracy_vert` with yaw/pitch/roll written as kappa/phi/omega degrees.
- OpenDroneMap `geo.txt` (docs `geo.rst`): first line the CRS (`EPSG:4326`), then
  `image_name lon lat alt yaw pitch roll horz_accuracy vert_accuracy`.
"""

from __future__ import annotations

import io
import math
from collections.abc import Iterable
from dataclasses import dataclass
from datetime import UTC, datetime
from fractions import Fraction
from pathlib import Path

from survey.capture.port import CameraIdentity, write_atomically


class ExifError(ValueError):
    """The photo cannot carry EXIF (not a JPEG) or the geotag is unusable."""


@dataclass(frozen=True, slots=True)
class GeotagRow:
    """One photo's geotag, as the sidecars write it."""

    image_name: str
    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    yaw_deg: float
    pitch_deg: float
    roll_deg: float
    accuracy_h_m: float
    accuracy_v_m: float


def _rational(v: float, den: int = 10_000) -> tuple[int, int]:
    f = Fraction(v).limit_denominator(den)
    return f.numerator, f.denominator


def _dms(deg: float) -> tuple[tuple[int, int], tuple[int, int], tuple[int, int]]:
    """Degrees -> ((d, 1), (m, 1), (s * 10^6, 10^6)): micro-arcseconds (3 cm of latitude per 1e-6")."""
    a = abs(deg)
    d = int(a)
    m = int((a - d) * 60)
    s = (a - d - m / 60.0) * 3600.0
    return (d, 1), (m, 1), (int(round(s * 1_000_000)), 1_000_000)


def exif_bytes(row: GeotagRow, unix_s: float, identity: CameraIdentity | None = None) -> bytes:
    """The EXIF APP1 payload for one geotag."""
    import piexif

    for label, v in (("latitude", row.lat_deg), ("longitude", row.lon_deg), ("altitude", row.alt_amsl_m)):
        if not math.isfinite(v):
            raise ExifError(f"geotag {label} is not a number ({v!r})")
    t = datetime.fromtimestamp(unix_s, UTC)
    gps = {
        piexif.GPSIFD.GPSVersionID: (2, 3, 0, 0),
        piexif.GPSIFD.GPSLatitudeRef: b"N" if row.lat_deg >= 0 else b"S",
        piexif.GPSIFD.GPSLatitude: _dms(row.lat_deg),
        piexif.GPSIFD.GPSLongitudeRef: b"E" if row.lon_deg >= 0 else b"W",
        piexif.GPSIFD.GPSLongitude: _dms(row.lon_deg),
        piexif.GPSIFD.GPSAltitudeRef: 0 if row.alt_amsl_m >= 0 else 1,
        piexif.GPSIFD.GPSAltitude: _rational(abs(row.alt_amsl_m), 1000),
        piexif.GPSIFD.GPSTimeStamp: (
            (t.hour, 1),
            (t.minute, 1),
            (t.second * 1000 + t.microsecond // 1000, 1000),
        ),
        piexif.GPSIFD.GPSDateStamp: t.strftime("%Y:%m:%d").encode(),
        piexif.GPSIFD.GPSMapDatum: b"WGS-84",
    }
    if math.isfinite(row.accuracy_h_m):
        gps[piexif.GPSIFD.GPSHPositioningError] = _rational(row.accuracy_h_m, 1000)
    if math.isfinite(row.yaw_deg):
        gps[piexif.GPSIFD.GPSImgDirectionRef] = b"T"
        gps[piexif.GPSIFD.GPSImgDirection] = _rational(row.yaw_deg % 360.0, 100)
    zeroth: dict = {}
    exif: dict = {
        piexif.ExifIFD.DateTimeOriginal: t.strftime("%Y:%m:%d %H:%M:%S").encode(),
        piexif.ExifIFD.SubSecTimeOriginal: f"{t.microsecond // 1000:03d}".encode(),
        piexif.ExifIFD.OffsetTimeOriginal: b"+00:00",
    }
    if identity is not None:
        g = identity.geometry
        zeroth.update(
            {
                piexif.ImageIFD.Make: identity.vendor.encode(),
                piexif.ImageIFD.Model: identity.model.encode(),
                piexif.ImageIFD.Software: identity.firmware.encode(),
            }
        )
        exif.update(
            {
                piexif.ExifIFD.BodySerialNumber: identity.serial.encode(),
                piexif.ExifIFD.LensModel: identity.lens.encode(),
                piexif.ExifIFD.FocalLength: _rational(g.focal_length_mm, 1000),
            }
        )
    return piexif.dump({"0th": zeroth, "Exif": exif, "GPS": gps, "1st": {}, "thumbnail": None})


def write_geotagged_copy(
    original: Path, dest: Path, row: GeotagRow, unix_s: float, identity: CameraIdentity | None = None
) -> Path:
    """`original` with its EXIF replaced by the geotag's, written atomically to `dest`.

    Only the APP1 segment changes: the compressed image data is the camera's, byte for byte."""
    import piexif

    data = Path(original).read_bytes()
    if data[:2] != b"\xff\xd8":
        raise ExifError(f"{original}: not a JPEG (EXIF GPS needs a JPEG/MPO photo)")
    out = io.BytesIO()
    try:
        piexif.insert(exif_bytes(row, unix_s, identity), data, out)
    except Exception as exc:  # piexif raises bare ValueError/InvalidImageDataError on bad JPEGs
        raise ExifError(f"{original}: cannot insert EXIF: {exc}") from None
    return write_atomically(Path(dest), out.getvalue())


def read_gps(path: Path) -> tuple[float, float, float]:
    """(lat, lon, alt MSL) from a photo's EXIF, read with Pillow (independent of piexif)."""
    from PIL import Image

    with Image.open(path) as im:
        gps = im.getexif().get_ifd(0x8825)
    if not gps:
        raise ExifError(f"{path}: no GPS IFD in EXIF")

    def deg(v, ref) -> float:
        d, m, s = (float(x) for x in v)
        sign = -1.0 if ref in ("S", "W") else 1.0
        return sign * (d + m / 60.0 + s / 3600.0)

    lat = deg(gps[2], gps.get(1))
    lon = deg(gps[4], gps.get(3))
    alt = float(gps[6]) * (-1.0 if gps.get(5) in (1, b"\x01") else 1.0)
    return lat, lon, alt


def pix4d_csv(rows: Iterable[GeotagRow]) -> str:
    lines = ["imagename,latitude,longitude,altitude,omega,phi,kappa,accuracy_horz,accuracy_vert"]
    for r in rows:
        lines.append(
            f"{r.image_name},{r.lat_deg:.9f},{r.lon_deg:.9f},{r.alt_amsl_m:.3f},"
            f"{r.roll_deg:.3f},{r.pitch_deg:.3f},{r.yaw_deg:.3f},{r.accuracy_h_m:.3f},{r.accuracy_v_m:.3f}"
        )
    return "\n".join(lines) + "\n"


def odm_geo_txt(rows: Iterable[GeotagRow]) -> str:
    lines = ["EPSG:4326"]
    for r in rows:
        lines.append(
            f"{r.image_name} {r.lon_deg:.9f} {r.lat_deg:.9f} {r.alt_amsl_m:.3f} {r.yaw_deg:.3f} "
            f"{r.pitch_deg:.3f} {r.roll_deg:.3f} {r.accuracy_h_m:.3f} {r.accuracy_v_m:.3f}"
        )
    return "\n".join(lines) + "\n"


def write_sidecars(folder: Path, rows: list[GeotagRow]) -> tuple[Path, Path]:
    """Pix4D `geotags_pix4d.csv` and ODM `geo.txt` in `folder` (rewritten atomically)."""
    folder = Path(folder)
    a = write_atomically(folder / "geotags_pix4d.csv", pix4d_csv(rows).encode())
    b = write_atomically(folder / "geo.txt", odm_geo_txt(rows).encode())
    return a, b
