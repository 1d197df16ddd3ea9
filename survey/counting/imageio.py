"""Reading capture files into RGB arrays, with clear errors for empty, corrupt or non-image files.

Pillow decodes (it is already a dependency of matplotlib, so the capture service and the counting
CLI need no OpenCV to read images). EXIF orientation is applied, so a rotated phone/GoPro JPEG is
counted as it looks.
"""

from __future__ import annotations

import contextlib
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


class ImageTooLargeError(ImageReadError):
    """The image has more pixels than the reader's budget (found from the header, before any
    pixel is decoded: a decompression bomb costs nothing to refuse)."""

    def __init__(self, message: str) -> None:
        super().__init__(message, unsupported=True)


def _open_checked(data: bytes, name: str, max_pixels: int):
    """`Image.open` with the format and pixel-budget checks (header only); the caller loads."""
    if len(data) == 0:
        raise ImageReadError(f"{name}: empty file", unsupported=True)
    im = Image.open(io.BytesIO(data))
    fmt = im.format or "?"
    if fmt not in ACCEPTED_FORMATS:
        im.close()
        raise ImageReadError(f"{name}: unsupported image format {fmt!r}", unsupported=True)
    if im.width * im.height > max_pixels:
        im.close()
        raise ImageTooLargeError(
            f"{name}: {im.width}x{im.height} px ({im.width * im.height / 1e6:.1f} MP) "
            f"is larger than the {max_pixels / 1e6:.0f} MP allowed"
        )
    return im, fmt


@contextlib.contextmanager
def _decoding(name: str):
    """Pillow's errors as `ImageReadError`s naming the file."""
    try:
        yield
    except ImageReadError:
        raise
    except (UnidentifiedImageError, ImportError):
        # ImportError: once Ultralytics is imported it patches Image.open to retry unknown content
        # as HEIF, which needs pi_heif (not installed, never auto-installed here): same meaning.
        raise ImageReadError(f"{name}: not an image (unrecognised content)", unsupported=True) from None
    except Image.DecompressionBombError as exc:  # Pillow's own header check, above 2 x its limit
        raise ImageTooLargeError(f"{name}: {exc}") from None
    except (OSError, ValueError, SyntaxError) as exc:
        raise ImageReadError(f"{name}: corrupt or truncated image ({exc})") from None


def _decode(data: bytes, name: str, max_pixels: int = MAX_PIXELS) -> tuple[str, np.ndarray]:
    with _decoding(name):
        im, fmt = _open_checked(data, name, max_pixels)
        with im:
            im.load()  # decodes fully: a truncated JPEG/PNG fails here, not later in a worker
            rgb = ImageOps.exif_transpose(im).convert("RGB")
    return fmt, np.asarray(rgb, dtype=np.uint8)


def decode_image_bytes(data: bytes, name: str = "<bytes>") -> np.ndarray:
    """Decode image bytes to an (H, W, 3) uint8 RGB array, or raise `ImageReadError`."""
    return _decode(data, name)[1]


# EXIF orientations that swap width and height (TIFF Orientation 5-8: transposed/rotated 90 deg).
_SWAPPING_ORIENTATIONS = frozenset({5, 6, 7, 8})


def decode_image_format(
    data: bytes, name: str = "<bytes>", max_pixels: int = MAX_PIXELS
) -> tuple[str, int, int]:
    """Fully decode to validate; return (Pillow format name, width px, height px) as displayed.

    Memory: one decoded copy in the file's own mode (no RGB conversion, no array), and nothing
    at all for an image over `max_pixels`, which is refused from its header (`ImageTooLargeError`).
    """
    with _decoding(name):
        im, fmt = _open_checked(data, name, max_pixels)
        with im:
            im.load()
            w, h = im.size
            if im.getexif().get(0x0112) in _SWAPPING_ORIENTATIONS:
                w, h = h, w
    return fmt, int(w), int(h)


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
