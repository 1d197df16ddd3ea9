"""The compiled kernels compute what their own Python source computes (flightcore.jit: one
implementation, compiled or not), over wide inputs."""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flightcore.control.attitude_target import thrust_and_attitude
from flightcore.control.compiled import _wrap
from flightcore.control.hover_thrust import hover_thrust_step
from flightcore.control.smc import smc_law
from flightcore.control.stsmc import stsmc_law
from flightcore.fuzzy.fast import table_lerp2, table_lerp3
from flightcore.jit import JIT_ENABLED, bisect_right
from flightcore.mixer import mixer_inverse
from flightcore.rotations import wrap_angle
from sitl.plant.rigid_body import rigid_body_euler, rigid_body_substep
from sitl.plant.thesis import rk4_step

pytestmark = pytest.mark.skipif(not JIT_ENABLED, reason="numba not installed or JIT disabled")

_f = st.floats(-50.0, 50.0, allow_nan=False)


def _python(kernel: Callable[..., Any]) -> Callable[..., Any]:
    fn: Callable[..., Any] = kernel.py_func  # type: ignore[attr-defined]
    return fn


def _close(a: tuple[Any, ...], b: tuple[Any, ...]) -> bool:
    return len(a) == len(b) and all(
        x == y if isinstance(x, (bool, int)) else math.isclose(x, y, rel_tol=1e-12, abs_tol=1e-12)
        for x, y in zip(a, b)
    )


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


@settings(max_examples=200, deadline=None)
@given(st.floats(-1e6, 1e6, allow_nan=False))
def test_compiled_wrap_equals_rotations_wrap_angle(a: float) -> None:
    assert _wrap(a) == wrap_angle(a)


@settings(max_examples=50, deadline=None)
@given(st.lists(_f, min_size=16, max_size=16), st.floats(1e-4, 1e-2), st.sampled_from([-1.0, 0.0, 1.0]))
def test_law_kernels_equal_their_python(values: list[float], dt: float, sat: float) -> None:
    kp, ki, kd, k1, k2, e, ed, acc, drift, inertia, integral, nu = values[:12]
    kd, inertia = 0.1 + abs(kd), 0.1 + abs(inertia)
    kp, ki, k1, k2 = abs(kp), abs(ki), abs(k1), abs(k2)
    args = (kp, ki, kd, k1, k2, e, ed, acc, drift, inertia, dt, sat, integral, 2.0, nu, 8.0)
    assert _close(stsmc_law(*args), _python(stsmc_law)(*args))
    args = (kp, ki, kd, k1, abs(values[12]) % 1.0, e, ed, acc, drift, inertia, dt, sat, integral, 2.0)
    assert _close(smc_law(*args), _python(smc_law)(*args))
    fx, fy, fz, psi = values[12:16]
    args3 = (fx, fy, 5.0 + abs(fz), psi, 1.0, 12.0, 1.0)
    assert _close(thrust_and_attitude(*args3), _python(thrust_and_attitude)(*args3))


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-1e3, 1e3, allow_nan=False), min_size=4, max_size=4), st.floats(0.0, 0.5))
def test_mixer_kernel_equals_its_python(u: list[float], reserve: float) -> None:
    consts = (0.3, 25.0, 80.0, 100.0**2, 900.0**2, 100.0, 900.0, 3e-5, 5e-6, 7e-7)
    for allow in (True, False):
        args = (*u, *consts, allow, reserve)
        assert _close(mixer_inverse(*args), _python(mixer_inverse)(*args))


@settings(max_examples=50, deadline=None)
@given(st.floats(-2.0, 30.0, allow_nan=False), st.floats(-5.0, 5.0), st.floats(0.0, 20.0))
def test_table_and_estimator_kernels_equal_their_python(x: float, vz: float, tz: float) -> None:
    grid = np.linspace(0.0, 25.0, 101)
    cols3 = np.vstack([np.sin(grid), np.cos(grid), grid**2])
    c = list(cols3)
    assert _close(table_lerp3(x, grid, *c), _python(table_lerp3)(x, grid, *c))
    assert _close(table_lerp2(x, grid, *c[:2]), _python(table_lerp2)(x, grid, *c[:2]))
    # the plain-Python bisection (on lists, as without numba) is bisect's
    assert (
        _python(bisect_right)(grid.tolist(), x)
        == bisect.bisect_right(grid.tolist(), x)
        == bisect_right(grid, x)
    )
    args = (1.5, 0.1, 0.2, True, 6.0, 0.0, vz, tz, 0.005, 0.05, 9.81, 0.3, 0.01, 0.22, 3.0, 0.75, 3.0)
    assert _close(hover_thrust_step(*args), _python(hover_thrust_step)(*args))
    q = (1.0, 0.1 * vz, 0.01 * tz, 0.05 * x)
    n = math.sqrt(sum(c * c for c in q))
    args2 = (*(c / n for c in q), vz, tz, x)
    assert _close(rigid_body_euler(*args2), _python(rigid_body_euler)(*args2))
