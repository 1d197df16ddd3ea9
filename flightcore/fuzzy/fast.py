"""Fast evaluation of the fuzzy gain schedulers for the 1 kHz loop.

Method (exact, then tabulated):

1. `exact_outputs` computes what a Mamdani system with one input, triangular sets, min
   implication, max aggregation and centroid defuzzification gives, *exactly*: the aggregated
   output set max_i min(T_i(y), alpha_i) is piecewise linear in y, so its breakpoints (set vertices,
   cut points T_i(y) = alpha_i, and crossings of two clipped sets) are found and the centroid is
   the closed-form moment/area of the trapezoids between them. With a strong input partition at
   most two adjacent sets fire (alpha_k + alpha_{k+1} = 1).
2. In one input segment between two neighbouring set peaks the output is a smooth function of the
   input, so `FastScheduler` tabulates `exact_outputs` on a uniform grid per segment (the peaks are
   grid points, so the kinks of the curve lie on nodes) and interpolates linearly. The per-tick
   path is the `table_lerp3` / `table_lerp2` kernels (flightcore.jit): one bisection and a lerp
   per output, compiled when numba is there, the same Python otherwise.

scikit-fuzzy's `ControlSystemSimulation` does the same sums on a sampled universe with the cut
points inserted, so it agrees with the exact value up to its sampling of the crossings;
tests/fuzzy/test_fast.py checks ours against it (max abs deviation <= 1e-4 of the output range).
Tables are built from the config at start-up (about 0.1 s for all 12) and memoised per config
digest, so no disk cache is needed.
"""

from __future__ import annotations

import math
from bisect import bisect_right as _bisect_right
from functools import lru_cache
from typing import Any

import numpy as np

from flightcore.fuzzy.config import FuzzyConfig, MamdaniSpec, Variable
from flightcore.jit import JIT_ENABLED, bisect_right, kernel

# Grid intervals per input segment: lerp error ~ h^2 f''/8, far below 1e-6 of the output range.
DEFAULT_SEGMENT_INTERVALS = 256


def input_memberships(var: Variable, x: float) -> list[float]:
    """Degrees of every set of a strong triangular partition at x (x saturated to the universe)."""
    p = var.peaks
    n = len(p)
    mu = [0.0] * n
    if x <= p[0]:
        mu[0] = 1.0
        return mu
    if x >= p[-1]:
        mu[-1] = 1.0
        return mu
    k = _bisect_right(p, x) - 1  # p[k] <= x < p[k+1]
    w = (x - p[k]) / (p[k + 1] - p[k])
    mu[k] = 1.0 - w
    mu[k + 1] = w
    return mu


def _tri(abc: tuple[float, float, float], y: float) -> float:
    a, b, c = abc
    if y < a or y > c:
        return 0.0
    if y <= b:
        return 1.0 if b == a else (y - a) / (b - a)
    return 1.0 if c == b else (c - y) / (c - b)


def clipped_centroid(var: Variable, alphas: list[float]) -> float:
    """Exact centroid of max_i min(T_i, alpha_i) over the universe of `var` (piecewise linear)."""
    tris = var.triangles()
    active = [(abc, a) for abc, a in zip(tris, alphas) if a > 0.0]
    if not active:
        raise ValueError(f"fuzzy output {var.name}: no rule fires")
    pts = {var.lo, var.hi}
    for (a, b, c), alpha in active:
        pts.update((a, b, c))
        if b > a:
            pts.add(a + alpha * (b - a))  # cut point on the rising edge
        if c > b:
            pts.add(c - alpha * (c - b))  # cut point on the falling edge
    xs = sorted(pts)

    def clipped(i: int, y: float) -> float:
        abc, alpha = active[i]
        t = _tri(abc, y)
        return t if t < alpha else alpha

    # Between consecutive breakpoints every clipped set is linear; the max of them can still
    # kink where two cross, so add those crossings.
    full = [xs[0]]
    for x0, x1 in zip(xs, xs[1:]):
        for i in range(len(active)):
            for j in range(i + 1, len(active)):
                d0 = clipped(i, x0) - clipped(j, x0)
                d1 = clipped(i, x1) - clipped(j, x1)
                if d0 * d1 < 0.0:
                    full.append(x0 + (x1 - x0) * d0 / (d0 - d1))
        full.append(x1)
    full.sort()
    area = moment = 0.0
    prev_x = full[0]
    prev_m = max(clipped(i, prev_x) for i in range(len(active)))
    for x in full[1:]:
        m = max(clipped(i, x) for i in range(len(active)))
        dx = x - prev_x
        if dx > 0.0:
            area += 0.5 * (prev_m + m) * dx
            moment += dx * (prev_x * (2.0 * prev_m + m) + x * (prev_m + 2.0 * m)) / 6.0
        prev_x, prev_m = x, m
    return moment / area


def exact_outputs(spec: MamdaniSpec, x: float) -> tuple[float, ...]:
    """Exact Mamdani output of one scheduler (identity rule base: input set i fires output set i)."""
    if math.isnan(x):
        raise ValueError(f"fuzzy scheduler {spec.name}: input {spec.input.name} is NaN")
    alphas = input_memberships(spec.input, x)
    return tuple(clipped_centroid(out, alphas) for out in spec.outputs)


@kernel
def table_lerp3(x: float, grid: Any, c0: Any, c1: Any, c2: Any) -> tuple[float, float, float]:
    """The tabulated three-output scheduler at x (grid: the nodes; c0..c2: the outputs there;
    float64 arrays compiled, lists in plain Python), saturated beyond the grid; x must not be
    NaN. The one implementation: `FastScheduler` and the compiled flight call it."""
    n = len(grid)
    if x <= grid[0]:
        return c0[0], c1[0], c2[0]
    if x >= grid[n - 1]:
        return c0[n - 1], c1[n - 1], c2[n - 1]
    j = bisect_right(grid, x) - 1
    g0 = grid[j]
    f = (x - g0) / (grid[j + 1] - g0)
    a0, b0, d0 = c0[j], c1[j], c2[j]
    return (a0 + f * (c0[j + 1] - a0), b0 + f * (c1[j + 1] - b0), d0 + f * (c2[j + 1] - d0))


@kernel
def table_lerp2(x: float, grid: Any, c0: Any, c1: Any) -> tuple[float, float]:
    """`table_lerp3` for the two-output |S| -> (k1, k2) schedulers."""
    n = len(grid)
    if x <= grid[0]:
        return c0[0], c1[0]
    if x >= grid[n - 1]:
        return c0[n - 1], c1[n - 1]
    j = bisect_right(grid, x) - 1
    g0 = grid[j]
    f = (x - g0) / (grid[j + 1] - g0)
    a0, b0 = c0[j], c1[j]
    return (a0 + f * (c0[j + 1] - a0), b0 + f * (c1[j + 1] - b0))


class FastScheduler:
    """Tabulated `exact_outputs`; `evaluate(x)` is the per-tick path (the table kernels)."""

    __slots__ = (
        "_cols",
        "_first",
        "_grid",
        "_hi",
        "_last",
        "_lo",
        "_n",
        "_tables",
        "cols_array",
        "grid_array",
        "name",
        "spec",
    )

    def __init__(self, spec: MamdaniSpec, segment_intervals: int = DEFAULT_SEGMENT_INTERVALS):
        if segment_intervals < 2:
            raise ValueError("segment_intervals must be >= 2")
        self.spec = spec
        self.name = spec.name
        p = spec.input.peaks
        grid: list[float] = []
        for a, b in zip(p, p[1:]):
            h = (b - a) / segment_intervals
            grid.extend(a + k * h for k in range(segment_intervals))
        grid.append(p[-1])
        rows = [exact_outputs(spec, x) for x in grid]
        self._grid = grid
        self._cols = tuple([r[j] for r in rows] for j in range(len(spec.outputs)))
        self._lo, self._hi = grid[0], grid[-1]
        self._first, self._last = rows[0], rows[-1]
        self._n = len(grid)
        # the same table as float64 arrays, for the kernels (table_lerp3 / table_lerp2); the
        # per-tick calls pass the arrays to the compiled kernels, the lists to plain Python
        self.grid_array = np.array(grid, dtype=np.float64)
        self.cols_array = np.array(self._cols, dtype=np.float64)
        self._tables: tuple[Any, Any] = (
            (self.grid_array, list(self.cols_array)) if JIT_ENABLED else (grid, self._cols)
        )

    def evaluate(self, x: float) -> tuple[float, ...]:
        """Outputs for input x; beyond the universe the input saturates; NaN raises ValueError."""
        if len(self._cols) == 3:
            return self.evaluate3(x)
        if len(self._cols) == 2:
            return self.evaluate2(x)
        if x <= self._lo:
            return self._first
        if x >= self._hi:
            return self._last
        if x != x:  # NaN fails both comparisons above
            raise ValueError(
                f"fuzzy scheduler {self.name} (axis {self.spec.axis}): input {self.spec.input.name} is NaN"
            )
        grid = self._grid
        j = _bisect_right(grid, x) - 1
        g0 = grid[j]
        f = (x - g0) / (grid[j + 1] - g0)
        return tuple(c[j] + f * (c[j + 1] - c[j]) for c in self._cols)

    def evaluate3(self, x: float) -> tuple[float, float, float]:
        """`evaluate` for the three-output |e| -> (Kp, Ki, Kd) schedulers (`table_lerp3`)."""
        if x != x:
            raise ValueError(
                f"fuzzy scheduler {self.name} (axis {self.spec.axis}): input {self.spec.input.name} is NaN"
            )
        g, c = self._tables
        return table_lerp3(x, g, c[0], c[1], c[2])

    def evaluate2(self, x: float) -> tuple[float, float]:
        """`evaluate` for the two-output |S| -> (k1, k2) schedulers (`table_lerp2`)."""
        if x != x:
            raise ValueError(
                f"fuzzy scheduler {self.name} (axis {self.spec.axis}): input {self.spec.input.name} is NaN"
            )
        g, c = self._tables
        return table_lerp2(x, g, c[0], c[1])


@lru_cache(maxsize=16)
def _build(spec: MamdaniSpec, segment_intervals: int) -> FastScheduler:
    return FastScheduler(spec, segment_intervals)


def fast_schedulers(
    config: FuzzyConfig, segment_intervals: int = DEFAULT_SEGMENT_INTERVALS
) -> dict[str, FastScheduler]:
    """All 12 fast schedulers keyed by name ("x-pid", "x-st", ...), memoised per spec."""
    return {s.name: _build(s, segment_intervals) for s in config.systems()}
