"""Reading capture files into RGB arrays, with clear errors for empty, corrupt or non-image files.

Pillow decodes (it is already a dependency of matplotlib, so the capture service and the counting
CLI need no OpenCV to read images). EXIF orientation is applied, so a rotated phone/GoPro JPEG is
counted as it looks.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
from PIL import Image, ImageOps, UnidentifiedImageError

from survey.counting.detector import ImageReadError

IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".tif", ".tiff", ".bmp", ".webp")
# Formats accepted from the network, by Pillow's name (sniffed from the bytes, not the filename).
ACCEPTED_FORMATS = frozenset({"JPEG", "PNG", "TIFF", "BMP", "WEBP", "MPO"})
# A 20 MP frame is 2e7 px; refuse decompression bombs well above any real camera.
MAX_PIXELS = 120_000_000


def _decode(data: bytes, name: str) -> tuple[str, np.ndarray]:
    if len(data) == 0:
        raise ImageReadError(f"{name}: empty file", unsupported=True)
    try:
        with Image.open(io.BytesIO(data)) as im:
            fmt = im.format or "?"
            if fmt not in ACCEPTED_FORMATS:
                raise ImageReadError(f"{name}: unsupported image format {fmt!r}", unsupported=True)
            if im.width * im.height > MAX_PIXELS:
                raise ImageReadError(f"{name}: {im.width}x{im.height} px is larger than allowed",
                                     unsupported=True)
            im.load()  # decodes fully: a truncated JPEG/PNG fails here, not later in a worker
            rgb = ImageOps.exif_transpose(im).convert("RGB")
    except ImageReadError:
        raise
    except UnidentifiedImageError:
        raise ImageReadError(f"{name}: not an image (unrecognised content)", unsupported=True) from None
    except ImportError:
        # Once ultralytics is imported it wraps PIL.Image.open: an unidentified file makes it try
        # to import pi_heif (HEIF support), which is not installed -> ModuleNotFoundError.
        raise ImageReadError(f"{name}: not an image (unrecognised content)", unsupported=True) from None
    except (OSError, ValueError, SyntaxError, Image.DecompressionBombError) as exc:
        raise ImageReadError(f"{name}: corrupt or truncated image ({exc})") from None
    return fmt, np.asarray(rgb, dtype=np.uint8)


def decode_image_bytes(data: bytes, name: str = "<bytes>") -> np.ndarray:
    """Decode image bytes to an (H, W, 3) uint8 RGB array, or raise `ImageReadError`."""
    return _decode(data, name)[1]


def decode_image_format(data: bytes, name: str = "<bytes>") -> tuple[str, int, int]:
    """Fully decode to validate; return (Pillow format name, width px, height px) as displayed."""
    fmt, rgb = _decode(data, name)
    return fmt, int(rgb.shape[1]), int(rgb.shape[0])


def load_image_rgb(path: Path | str) -> np.ndarray:
    """Read an image file to RGB; raises `ImageReadError` naming the file and the problem."""
    p = Path(path)
    if not p.is_file():
        raise ImageReadError(f"{p}: no such file")
    return decode_image_bytes(p.read_bytes(), str(p))


def expand_image_paths(paths: list[str | Path]) -> list[Path]:
    """Files as given, and directories expanded to the image files inside them (sorted, not recursive).

    Files named explicitly are kept whatever their suffix, so a mis-named or non-image file is
    reported by the reader rather than silently ignored.
    """
    out: list[Path] = []
    for raw in paths:
        p = Path(raw)
        if p.is_dir():
            out.extend(sorted(f for f in p.iterdir() if f.is_file() and f.suffix.lower() in IMAGE_SUFFIXES))
        else:
            out.append(p)
    return out
