"""The compiled plant kernels compute what their own Python source computes (flightcore.jit:
one implementation, compiled or not), over wide inputs."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flightcore.jit import JIT_ENABLED
from sitl.plant.rigid_body import rigid_body_substep
from sitl.plant.thesis import rk4_step

pytestmark = pytest.mark.skipif(not JIT_ENABLED, reason="numba not installed or JIT disabled")

_f = st.floats(-50.0, 50.0, allow_nan=False)


def _python(kernel: Callable[..., Any]) -> Callable[..., Any]:
    fn: Callable[..., Any] = kernel.py_func  # type: ignore[attr-defined]
    return fn


def _close(a: tuple[float, ...], b: tuple[float, ...]) -> bool:
    return len(a) == len(b) and all(math.isclose(x, y, rel_tol=1e-12, abs_tol=1e-12) for x, y in zip(a, b))


@settings(max_examples=50, deadline=None)
@given(st.lists(_f, min_size=24, max_size=24), st.floats(1e-5, 5e-3))
def test_thesis_kernel_equals_its_python(values: list[float], h: float) -> None:
    args = (h, *values)
    assert _close(rk4_step(*args), _python(rk4_step)(*args))


@settings(max_examples=50, deadline=None)
@given(st.lists(_f, min_size=27, max_size=27), st.floats(1e-5, 5e-3), st.floats(0.5, 1.0))
def test_rigid_body_kernel_equals_its_python(values: list[float], h: float, decay: float) -> None:
    # state 17 + command 4 + wrench 6 from `values`; vehicle constants of the default airframe's
    # order of magnitude (positive masses and inertias)
    consts = (
        decay,
        decay * decay,
        1.0 / 0.65,
        9.81,
        7.5e-3,
        7.5e-3,
        1.3e-2,
        6e-5,
        0.1,
        0.01,
        3.13e-5,
        0.225 * 3.13e-5 / math.sqrt(2.0),
        7.5e-7,
    )
    values[6] = 1.0 + abs(values[6])  # qw: a quaternion away from zero (the kernel normalises it)
    args = (h, *values, *consts)
    assert _close(rigid_body_substep(*args), _python(rigid_body_substep)(*args))
