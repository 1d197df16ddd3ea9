"""The `Camera` port: what `survey capture` needs from any camera, and the records it exchanges.

A backend presses the shutter (`trigger`), later hands over the photo's bytes (`fetch`: atomic,
size-checked, fsynced), reports its state (`status`) and can be closed. Between the two calls the
camera may still be encoding (a HERO9 takes ~1 s per photo and its HTTP server is down meanwhile),
so `trigger` returns as soon as the camera has *taken* the photo and knows its name.

Backends: `survey.capture.sim.SimCamera` (renders the synthetic field),
`survey.capture.gopro.sdk_backend.SdkGoProCamera` (HERO9 Black and later through GoPro's SDK),
`survey.capture.mavlink_camera.MavlinkCamera` (a Camera Protocol v2 component on the vehicle's link).
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol, runtime_checkable

from survey.camera import GOPRO_HERO9_WIDE
from survey.camera import Camera as CameraGeometry


class CameraError(RuntimeError):
    """The camera could not do what was asked; the message names the step and the cause.

    `retryable` says whether trying the same thing again (after a reconnect) may work."""

    def __init__(self, message: str, retryable: bool = True) -> None:
        super().__init__(message)
        self.retryable = retryable


@dataclass(frozen=True, slots=True)
class CameraIdentity:
    """Who the camera is (CAMERA_INFORMATION, EXIF Make/Model/SerialNumber, the service's record)."""

    vendor: str
    model: str
    serial: str
    firmware: str
    lens: str  # e.g. "Wide" (Open GoPro setting 122 = 101)
    geometry: CameraGeometry  # image size, focal length, sensor size (survey.camera)

    @property
    def focal_length_mm(self) -> float:
        return self.geometry.focal_length_mm


# HERO9 Black, Wide photo lens (survey.camera: gyroflow calibration scaled to 5184 x 3888, nominal
# 1/2.3" 6.17 x 4.55 mm sensor: f = 2316.5 px = 2.76 mm).
HERO9_WIDE_IDENTITY = CameraIdentity(
    "GoPro", "HERO9 Black", "C3441324500000", "HD9.01.01.72.00", "Wide", GOPRO_HERO9_WIDE
)


@dataclass(frozen=True, slots=True)
class Shot:
    """One pressed shutter. Times are the companion's monotonic clock (s); `camera_file` is the
    name the camera gave the photo ("100GOPRO/GOPR0042.JPG", a URL, or a local path)."""

    seq: int
    camera_file: str
    size_bytes: int | None
    trigger_mono_s: float  # just before the shutter command left
    ack_mono_s: float  # the camera acknowledged the shutter
    taken_mono_s: float  # the camera knew the new file (encoding done)
    protocol: tuple[str, ...] = ()  # what went over the wire for this shot (for the record / bench)
    extra: dict = field(default_factory=dict)  # backend-specific facts (sim: true pose, true heads)


@dataclass(frozen=True, slots=True)
class CameraStatus:
    """The camera's state as it last reported it."""

    ready: bool
    busy: bool = False
    encoding: bool = False
    battery_pct: int | None = None
    remaining_photos: int | None = None
    sd_ok: bool = True
    detail: str = ""


@runtime_checkable
class Camera(Protocol):
    """The port every backend implements."""

    identity: CameraIdentity

    def configure(self) -> None:
        """Connect and put the camera in the survey's photo mode (lens, GPS, no auto power-down)."""

    def trigger(self, seq: int) -> Shot:
        """Take one photo now; returns when the camera has it (raises CameraError)."""

    def fetch(self, shot: Shot, dest: Path) -> Path:
        """Write the photo of `shot` to `dest` (temp file, size check, fsync, rename)."""

    def status(self) -> CameraStatus:
        """Current state (ready, battery, storage)."""

    def close(self) -> None:
        """Release the camera (idempotent)."""


def write_atomically(dest: Path, data: bytes, expected_size: int | None = None) -> Path:
    """`data` to `dest` via a temp file, fsync and rename; refuses a size that does not match."""
    if expected_size is not None and len(data) != expected_size:
        raise CameraError(f"download of {dest.name} truncated: got {len(data)} of {expected_size} bytes")
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = dest.with_name(dest.name + f".part{os.getpid()}")
    with open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, dest)
    _fsync_dir(dest.parent)
    return dest


def temp_path_for(dest: Path) -> Path:
    """Where a download to `dest` is written before `commit_file` (same folder: the rename is atomic)."""
    dest.parent.mkdir(parents=True, exist_ok=True)
    return dest.with_name(dest.name + f".part{os.getpid()}")


def commit_file(tmp: Path, dest: Path, expected_size: int | None = None) -> Path:
    """A download already written to `tmp` (by a library that streams into a file) becomes `dest`:
    size check against what the camera declared, fsync, atomic rename, fsync of the folder. A size
    that does not match removes `tmp` and raises (retryable: download again)."""
    size = tmp.stat().st_size
    if expected_size is not None and size != expected_size:
        tmp.unlink(missing_ok=True)
        how = "truncated" if size < expected_size else "longer than declared"
        raise CameraError(f"download of {dest.name} {how}: got {size} of {expected_size} bytes")
    with open(tmp, "rb+") as fh:
        os.fsync(fh.fileno())
    os.replace(tmp, dest)
    _fsync_dir(dest.parent)
    return dest


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()
