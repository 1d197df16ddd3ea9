"""Compiled kernels for the per-tick maths, with one implementation of each law.

`kernel` wraps a plain scalar-float Python function with numba's `njit(cache=True)` when numba
is installed, and returns the function unchanged when it is not, or when the environment sets
NUMBA_DISABLE_JIT=1 (numba's own switch). So the pure-Python path is the same code as the
compiled one, never a second copy: `benchmarks/flight_core.py` flies both side by side and
tests/speed/test_reference_logs.py checks either against logs of the code before the kernels.

Kernels take floats, ints, bools and float64 arrays and return those or tuples of them (the
table and waypoint kernels also take lists, in plain Python, where they are faster than arrays).
Called from Python, a scalar kernel costs about a microsecond of dispatch, so the per-tick path
(the classes calling kernels) is about as fast as before; the multiples come from the compiled
flight (flightcore.compiled_flight), which calls the same kernels from inside one compiled loop.
Compiled code is cached next to the module (`__pycache__`), so only the first process on a
machine pays the compile (the whole-flight kernels: tens of seconds, once).

Cache freshness: numba checks only the source of a kernel's own file, but a kernel inlines the
kernels it calls (the whole-flight kernels in sitl/plant/flight.py call the laws in
flightcore/control, ...), so an edit of a law would leave stale compiled flights. The cache
locator registered here stamps every kernel with the contents of all of KERNEL_SOURCES
together: an edit of any of them recompiles every kernel (tests/speed checks the list names
every module that defines a kernel).
"""

from __future__ import annotations

import functools
import hashlib
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar, cast

F = TypeVar("F", bound=Callable[..., object])

_njit: Any = None
if os.environ.get("NUMBA_DISABLE_JIT", "0") in ("", "0"):  # off: not even numba's import (~0.3 s)
    try:  # numba is optional: without it every kernel runs as the plain Python it is written in
        import numba

        _njit = numba.njit
    except ImportError:  # pragma: no cover - exercised only where numba is not installed
        _njit = None

JIT_ENABLED: bool = _njit is not None

_ROOT = Path(__file__).resolve().parent.parent
# Every module that defines a kernel or compiles another module's function (module docstring).
KERNEL_SOURCES: tuple[str, ...] = (
    "flightcore/jit.py",
    "flightcore/control/attitude_target.py",
    "flightcore/control/base.py",
    "flightcore/control/cascade.py",
    "flightcore/control/compiled.py",
    "flightcore/control/hover_thrust.py",
    "flightcore/control/pid.py",
    "flightcore/control/smc.py",
    "flightcore/control/stsmc.py",
    "flightcore/control/surface.py",
    "flightcore/estimation/ekf.py",
    "flightcore/fuzzy/fast.py",
    "flightcore/mixer.py",
    "flightcore/rotations.py",
    "flightcore/trajectory.py",
    "sitl/plant/_common.py",
    "sitl/plant/flight.py",
    "sitl/plant/rigid_body.py",
    "sitl/plant/thesis.py",
)
_KERNEL_PATHS = frozenset(str(_ROOT / f) for f in KERNEL_SOURCES)


@functools.lru_cache(maxsize=8)
def _digest(stats: tuple[tuple[str, int, int], ...]) -> str:
    h = hashlib.sha256()
    for path, _, _ in stats:
        h.update(path.encode())
        h.update(Path(path).read_bytes())
    return h.hexdigest()


def sources_stamp() -> str:
    """sha256 of the contents of every KERNEL_SOURCES file (re-read when one changes)."""
    stats = []
    for path in sorted(_KERNEL_PATHS):
        st = os.stat(path)
        stats.append((path, st.st_mtime_ns, st.st_size))
    return _digest(tuple(stats))


def _register_locator() -> None:
    """Put the kernel-tree locator first in numba's cache locators (module docstring)."""
    from numba.core import caching

    class KernelTreeLocator(caching.InTreeCacheLocator):  # type: ignore[misc]
        """numba's in-tree locator, with the stamp of all KERNEL_SOURCES together."""

        def get_source_stamp(self) -> str:
            return sources_stamp()

        @classmethod
        def from_function(cls, py_func: Any, py_file: str) -> Any:
            if str(Path(py_file).resolve()) not in _KERNEL_PATHS:
                return None
            return super().from_function(py_func, py_file)

    if not any(c.__name__ == "KernelTreeLocator" for c in caching.CacheImpl._locator_classes):
        caching.CacheImpl._locator_classes.insert(0, KernelTreeLocator)


if JIT_ENABLED:
    _register_locator()


def kernel(fn: F) -> F:
    """`fn` compiled (nopython, cached; no fastmath: IEEE results, the same as Python's), or
    `fn` itself when compiling is off (module docstring)."""
    if not JIT_ENABLED or _njit is None:
        return fn
    return cast(F, _njit(cache=True, fastmath=False, nogil=True)(fn))


@kernel
def bisect_right(a: Any, x: float) -> int:
    """`bisect.bisect_right(a, x)` for a sorted 1-D array (compiled) or list (plain Python):
    the index after the last element <= x."""
    lo, hi = 0, len(a)
    while lo < hi:
        mid = (lo + hi) // 2
        if x < a[mid]:
            hi = mid
        else:
            lo = mid + 1
    return lo
