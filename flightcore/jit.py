"""Compiled kernels for the per-tick maths, with one implementation of each law.

`kernel` wraps a plain scalar-float Python function with numba's `njit(cache=True)` when numba
is installed, and returns the function unchanged when it is not, or when the environment sets
NUMBA_DISABLE_JIT=1 (numba's own switch). So the pure-Python path is the same code as the
compiled one, never a second copy: `benchmarks/flight_core.py` flies both side by side and
tests/speed/test_reference_logs.py checks either against logs of the code before the kernels.

Kernels take and return floats and tuples of floats only (no arrays, no objects): numba's
call overhead for that is well under a microsecond, and the bodies stay readable Python.
Compiled code is cached next to the module (`__pycache__`), so only the first process on a
machine pays the compile (about a second per kernel).
"""

from __future__ import annotations

import os
from collections.abc import Callable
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


def kernel(fn: F) -> F:
    """`fn` compiled (nopython, cached; no fastmath: IEEE results, the same as Python's), or
    `fn` itself when compiling is off (module docstring)."""
    if not JIT_ENABLED or _njit is None:
        return fn
    return cast(F, _njit(cache=True, fastmath=False, nogil=True)(fn))
