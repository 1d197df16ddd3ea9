"""flightcore.jit.KERNEL_SOURCES names every module that defines a kernel: the cache stamp of
the compiled kernels covers all the code they inline (flightcore/jit.py says why)."""

from __future__ import annotations

from pathlib import Path

from flightcore.jit import KERNEL_SOURCES, sources_stamp

ROOT = Path(__file__).resolve().parents[2]


def test_every_kernel_module_is_in_the_stamp() -> None:
    found = set()
    for package in ("flightcore", "sitl", "mavlink_bridge", "survey"):
        for path in (ROOT / package).rglob("*.py"):
            text = path.read_text(encoding="utf-8")
            if "@kernel" in text or "= kernel(" in text:
                found.add(path.relative_to(ROOT).as_posix())
    found.add("flightcore/rotations.py")  # compiled from sitl/plant/rigid_body.py
    assert found == set(KERNEL_SOURCES)


def test_stamp_is_a_content_digest() -> None:
    a = sources_stamp()
    assert a == sources_stamp() and len(a) == 64
