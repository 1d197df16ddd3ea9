"""Reference trajectories (`flightcore.ports.Trajectory`): flat outputs and their derivatives.

* `Hover`, `Step` — hold a point; hold then jump to another (an ideal step: zero derivatives).
* `SpiralInfinity` — Chapter 6.2.1: X = 1 - cos t, Y = 0.5 sin 2t, Z = t, psi = 0.
* `SpiralCylinder` — Chapter 6.2.4: X = 1 - cos t, Y = sin t, Z = t, psi = sin t.
* `WaypointTrajectory` — any waypoint table joined per axis by cubic segments with zero end
  velocities, solved from Appendix E's boundary conditions (`cubic_coefficients`);
  `square_survey()` is Table 6.1. `WaypointTrajectory.from_path` times a path from a speed.

Positions in m (world ENU, the thesis's X, Y, Z), times in s, yaw in rad. Yaw between
waypoints is joined along the shorter way round and NOT wrapped: the reference yaw is continuous
(it may leave (-pi, pi]); controllers wrap the yaw error. `sample` calls
the trajectories' sample kernels (flightcore.jit), which the compiled flight calls too.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from flightcore.jit import JIT_ENABLED, bisect_right, kernel
from flightcore.rotations import wrap_angle
from flightcore.types import Reference, Vec3

Cubic = tuple[float, float, float, float]  # (a0, a1, a2, a3): p(t) = a0 + a1 t + a2 t^2 + a3 t^3


def _check_finite(name: str, *values: float) -> None:
    for v in values:
        if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
            raise ValueError(f"{name}: expected finite numbers, got {values!r}")


def _check_duration(duration_s: float) -> float:
    _check_finite("duration_s", duration_s)
    if duration_s <= 0.0:
        raise ValueError(f"duration_s: must be > 0, got {duration_s!r}")
    return float(duration_s)


_Sample = tuple[
    float, float, float, float, float, float, float, float, float, float, float, float, float, float, float
]  # position, velocity, acceleration, jerk (3 each), yaw, yaw rate, yaw acceleration


def _reference(r: _Sample) -> Reference:
    return Reference(
        (r[0], r[1], r[2]), (r[3], r[4], r[5]), (r[6], r[7], r[8]), (r[9], r[10], r[11]), r[12], r[13], r[14]
    )


# -- simple references -------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class Hover:
    """Hold `position` (m) at `yaw` (rad) for `duration` s."""

    position: Vec3 = (0.0, 0.0, 5.0)
    yaw: float = 0.0
    duration: float = 10.0

    def __post_init__(self) -> None:
        _check_finite("Hover.position", *self.position)
        _check_finite("Hover.yaw", self.yaw)
        _check_duration(self.duration)

    @property
    def duration_s(self) -> float:
        return self.duration

    def sample(self, t_s: float) -> Reference:
        return Reference(self.position, yaw_rad=self.yaw)


@dataclass(frozen=True, slots=True)
class Step:
    """Hold `start` until `t_step_s`, then `end` (an ideal step; derivatives stay zero)."""

    start: Vec3 = (0.0, 0.0, 5.0)
    end: Vec3 = (1.0, 1.0, 6.0)
    t_step_s: float = 2.0
    duration: float = 10.0
    yaw: float = 0.0
    yaw_end: float | None = None  # None: keep `yaw`

    def __post_init__(self) -> None:
        _check_finite("Step.start", *self.start)
        _check_finite("Step.end", *self.end)
        _check_finite("Step.t_step_s", self.t_step_s)
        _check_finite("Step.yaw", self.yaw, self.yaw if self.yaw_end is None else self.yaw_end)
        _check_duration(self.duration)

    @property
    def duration_s(self) -> float:
        return self.duration

    def sample(self, t_s: float) -> Reference:
        if t_s < self.t_step_s:
            return Reference(self.start, yaw_rad=self.yaw)
        return Reference(self.end, yaw_rad=self.yaw if self.yaw_end is None else self.yaw_end)


@dataclass(frozen=True, slots=True)
class SpiralInfinity:
    """Section 6.2.1: Xd = 1 - cos t, Yd = 0.5 sin 2t, Zd = t, psi_d = 0."""

    duration: float = 30.0

    def __post_init__(self) -> None:
        _check_duration(self.duration)

    @property
    def duration_s(self) -> float:
        return self.duration

    def sample(self, t_s: float) -> Reference:
        return _reference(spiral_infinity_sample(t_s))


@kernel
def spiral_infinity_sample(t_s: float) -> _Sample:
    """`SpiralInfinity.sample` as 15 floats (the one implementation; the compiled flight calls it)."""
    s, c = math.sin(t_s), math.cos(t_s)
    s2, c2 = math.sin(2.0 * t_s), math.cos(2.0 * t_s)
    return (1.0 - c, 0.5 * s2, t_s, s, c2, 1.0, c, -2.0 * s2, 0.0, -s, -4.0 * c2, 0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True, slots=True)
class SpiralCylinder:
    """Section 6.2.4: Xd = 1 - cos t, Yd = sin t, Zd = t, psi_d = sin t."""

    duration: float = 30.0

    def __post_init__(self) -> None:
        _check_duration(self.duration)

    @property
    def duration_s(self) -> float:
        return self.duration

    def sample(self, t_s: float) -> Reference:
        return _reference(spiral_cylinder_sample(t_s))


@kernel
def spiral_cylinder_sample(t_s: float) -> _Sample:
    """`SpiralCylinder.sample` as 15 floats (the one implementation; the compiled flight calls it)."""
    s, c = math.sin(t_s), math.cos(t_s)
    return (1.0 - c, s, t_s, s, c, 1.0, c, -s, 0.0, -s, -c, 0.0, s, c, -s)


# -- cubic segments (Appendix E) ---------------------------------------------------------------
def cubic_coefficients(
    t0_s: float, tf_s: float, p0: float, pf: float, v0: float = 0.0, vf: float = 0.0
) -> Cubic:
    """(a0, a1, a2, a3) of p(t) = a0 + a1 t + a2 t^2 + a3 t^3 in ABSOLUTE time t, from Appendix E's
    boundary conditions p(t0) = p0, p'(t0) = v0, p(tf) = pf, p'(tf) = vf (the 4x4 system)."""
    _check_finite("cubic_coefficients", t0_s, tf_s, p0, pf, v0, vf)
    if not tf_s > t0_s:
        raise ValueError(f"cubic_coefficients: need tf_s > t0_s, got t0={t0_s!r}, tf={tf_s!r}")
    a = np.array(
        [
            [1.0, t0_s, t0_s**2, t0_s**3],
            [0.0, 1.0, 2.0 * t0_s, 3.0 * t0_s**2],
            [1.0, tf_s, tf_s**2, tf_s**3],
            [0.0, 1.0, 2.0 * tf_s, 3.0 * tf_s**2],
        ]
    )
    # Partial-pivoting LU solves this system to ~1e-16 relative even at t ~ 200 s (the Table 6.1
    # segments are checked against exact rational solutions in tests/trajectory).
    coef = np.linalg.solve(a, np.array([p0, v0, pf, vf], dtype=float))
    return (float(coef[0]), float(coef[1]), float(coef[2]), float(coef[3]))


@dataclass(frozen=True, slots=True)
class Waypoint:
    """Where the vehicle must be (m, rad) at time t_s, at rest."""

    t_s: float
    x_m: float
    y_m: float
    z_m: float
    yaw_rad: float = 0.0

    def __post_init__(self) -> None:
        _check_finite("Waypoint", self.t_s, self.x_m, self.y_m, self.z_m, self.yaw_rad)


@dataclass(frozen=True, slots=True)
class CubicSegment:
    """One leg between two waypoints: per-axis cubics in ABSOLUTE time on [t0_s, tf_s]."""

    t0_s: float
    tf_s: float
    x: Cubic
    y: Cubic
    z: Cubic
    yaw: Cubic


class WaypointTrajectory:
    """Waypoints joined per axis (x, y, z, yaw) by cubics with zero velocity at each waypoint.

    Before the first waypoint and after the last the reference holds that waypoint. `segments`
    gives the absolute-time coefficients (Appendix E's form); `sample` evaluates each segment in
    time measured from its start (same polynomial, no cancellation at t ~ 200 s).
    """

    __slots__ = ("_first", "_last", "_local", "_sample_args", "_t0", "arrays", "segments", "waypoints")

    def __init__(self, waypoints: Iterable[Waypoint]) -> None:
        wps = list(waypoints)
        if len(wps) < 2:
            raise ValueError(f"a waypoint trajectory needs at least 2 waypoints, got {len(wps)}")
        for i, w in enumerate(wps):
            if not isinstance(w, Waypoint):
                raise ValueError(f"waypoint {i}: expected a Waypoint, got {w!r}")
        for i in range(1, len(wps)):
            if not wps[i].t_s > wps[i - 1].t_s:
                raise ValueError(
                    f"waypoint {i}: times must increase, got t={wps[i].t_s!r} after t={wps[i - 1].t_s!r}"
                )
        yaws = [wps[0].yaw_rad]
        for w in wps[1:]:  # continuous yaw: the shorter way round
            yaws.append(yaws[-1] + wrap_angle(w.yaw_rad - yaws[-1]))
        self.waypoints: tuple[Waypoint, ...] = tuple(wps)
        segs: list[CubicSegment] = []
        local: list[tuple[Cubic, Cubic, Cubic, Cubic]] = []
        for a, b, ya, yb in zip(wps, wps[1:], yaws, yaws[1:]):
            T = b.t_s - a.t_s
            axes = ((a.x_m, b.x_m), (a.y_m, b.y_m), (a.z_m, b.z_m), (ya, yb))
            # absolute-time coefficients for inspection; the same solve at t0 = 0 for sampling
            x, y, z, yaw = (cubic_coefficients(0.0, T, p0, pf) for p0, pf in axes)
            local.append((x, y, z, yaw))
            x, y, z, yaw = (cubic_coefficients(a.t_s, b.t_s, p0, pf) for p0, pf in axes)
            segs.append(CubicSegment(a.t_s, b.t_s, x, y, z, yaw))
        self.segments: tuple[CubicSegment, ...] = tuple(segs)
        self._t0 = [s.t0_s for s in segs]
        self._local = local
        self._first = Reference((wps[0].x_m, wps[0].y_m, wps[0].z_m), yaw_rad=yaws[0])
        self._last = Reference((wps[-1].x_m, wps[-1].y_m, wps[-1].z_m), yaw_rad=yaws[-1])
        # what `waypoint_sample` reads: segment starts, the end time, per-segment local
        # coefficients (x, y, z, yaw; c0..c3 each), the first and last waypoint (x, y, z, yaw)
        self.arrays: tuple[np.ndarray, float, np.ndarray, np.ndarray, np.ndarray] = (
            np.array(self._t0, dtype=np.float64),
            float(wps[-1].t_s),
            np.array([[c for axis in seg for c in axis] for seg in local], dtype=np.float64),
            np.array([wps[0].x_m, wps[0].y_m, wps[0].z_m, yaws[0]], dtype=np.float64),
            np.array([wps[-1].x_m, wps[-1].y_m, wps[-1].z_m, yaws[-1]], dtype=np.float64),
        )
        # what `sample` hands the kernel: the arrays when compiled, the same as lists when not
        t0s, t_end, coefs, first, last = self.arrays
        self._sample_args: tuple[Any, ...] = (
            self.arrays
            if JIT_ENABLED
            else (t0s.tolist(), t_end, [tuple(r) for r in coefs.tolist()], first.tolist(), last.tolist())
        )

    @property
    def duration_s(self) -> float:
        return self.waypoints[-1].t_s

    def sample(self, t_s: float) -> Reference:
        if t_s <= self._t0[0]:
            return self._first
        if t_s >= self.waypoints[-1].t_s:
            return self._last
        t0s, t_end, coefs, first, last = self._sample_args
        return _reference(waypoint_sample(t_s, t0s, t_end, coefs, first, last))

    @classmethod
    def from_path(
        cls,
        points_xyz: Sequence[Sequence[float]],
        speed_m_s: float,
        t0_s: float = 0.0,
        yaw_rad: float = 0.0,
        speed_kind: Literal["mean", "peak"] = "mean",
        vertical_speed_m_s: float | None = None,
    ) -> WaypointTrajectory:
        """Time a path (stop at every point) from a cruise speed.

        `speed_m_s` is the MEAN speed of each leg (length / duration) by default — Table 6.1's
        "2 m/s" (docs/thesis.md slip 6). A zero-end-velocity cubic peaks at 1.5x its mean speed
        mid-leg; pass speed_kind="peak" to make `speed_m_s` that peak instead (duration = 1.5 L/v).
        `vertical_speed_m_s` (same kind), if given, bounds the climb/descent part of a leg:
        duration = max(horizontal / speed, vertical / vertical_speed). Repeated points are skipped.
        """
        _check_finite("from_path speed_m_s", speed_m_s)
        _check_finite("from_path t0_s/yaw_rad", t0_s, yaw_rad)
        if speed_m_s <= 0.0:
            raise ValueError(f"from_path: speed_m_s must be > 0, got {speed_m_s!r}")
        if speed_kind not in ("mean", "peak"):
            raise ValueError(f"from_path: speed_kind must be 'mean' or 'peak', got {speed_kind!r}")
        if vertical_speed_m_s is not None:
            _check_finite("from_path vertical_speed_m_s", vertical_speed_m_s)
            if vertical_speed_m_s <= 0.0:
                raise ValueError(f"from_path: vertical_speed_m_s must be > 0, got {vertical_speed_m_s!r}")
        factor = 1.5 if speed_kind == "peak" else 1.0
        pts: list[tuple[float, float, float]] = []
        for i, p in enumerate(points_xyz):
            if len(p) != 3:
                raise ValueError(f"from_path point {i}: expected (x, y, z), got {p!r}")
            x, y, z = (float(v) for v in p)
            _check_finite(f"from_path point {i}", x, y, z)
            if not pts or (x, y, z) != pts[-1]:
                pts.append((x, y, z))
        if len(pts) < 2:
            raise ValueError("from_path: need at least 2 distinct points")
        t = float(t0_s)
        wps = [Waypoint(t, *pts[0], yaw_rad)]
        for a, b in zip(pts, pts[1:]):
            horiz = math.hypot(b[0] - a[0], b[1] - a[1])
            vert = abs(b[2] - a[2])
            if vertical_speed_m_s is None:
                dur = math.sqrt(horiz * horiz + vert * vert) / speed_m_s
            else:
                dur = max(horiz / speed_m_s, vert / vertical_speed_m_s)
            t += factor * dur
            wps.append(Waypoint(t, *b, yaw_rad))
        return cls(wps)


@kernel
def waypoint_sample(t_s: float, t0s: Any, t_end_s: float, coefs: Any, first: Any, last: Any) -> _Sample:
    """`WaypointTrajectory.sample` as 15 floats, from its `arrays` (compiled) or the same as
    lists (plain Python): the one implementation of the cubic segments' evaluation (the
    compiled flight calls it too)."""
    if t_s <= t0s[0]:
        return (first[0], first[1], first[2], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, first[3], 0.0, 0.0)
    if t_s >= t_end_s:
        return (last[0], last[1], last[2], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, last[3], 0.0, 0.0)
    i = bisect_right(t0s, t_s) - 1
    tau = t_s - t0s[i]
    c = coefs[i]
    x0, x1, x2, x3 = c[0], c[1], c[2], c[3]
    y0, y1, y2, y3 = c[4], c[5], c[6], c[7]
    z0, z1, z2, z3 = c[8], c[9], c[10], c[11]
    w0, w1, w2, w3 = c[12], c[13], c[14], c[15]
    t2 = tau * tau
    # p = c0 + c1 tau + c2 tau^2 + c3 tau^3 and its derivatives, per axis
    return (
        x0 + x1 * tau + x2 * t2 + x3 * t2 * tau,
        y0 + y1 * tau + y2 * t2 + y3 * t2 * tau,
        z0 + z1 * tau + z2 * t2 + z3 * t2 * tau,
        x1 + 2.0 * x2 * tau + 3.0 * x3 * t2,
        y1 + 2.0 * y2 * tau + 3.0 * y3 * t2,
        z1 + 2.0 * z2 * tau + 3.0 * z3 * t2,
        2.0 * x2 + 6.0 * x3 * tau,
        2.0 * y2 + 6.0 * y3 * tau,
        2.0 * z2 + 6.0 * z3 * tau,
        6.0 * x3,
        6.0 * y3,
        6.0 * z3,
        w0 + w1 * tau + w2 * t2 + w3 * t2 * tau,
        w1 + 2.0 * w2 * tau + 3.0 * w3 * t2,
        2.0 * w2 + 6.0 * w3 * tau,
    )


# Table 6.1 (Chapter 6.2.2): time (s), X, Y, Z (m). Flown at 2 m/s mean speed (18 m in 9 s,
# 100 m in 50 s) although the text says 0.5 m/s (docs/thesis.md slip 6).
TABLE_6_1: tuple[tuple[float, float, float, float], ...] = (
    (0.0, 0.0, 0.0, 0.0),
    (2.5, 0.0, 0.0, 5.0),
    (11.5, 0.0, 18.0, 5.0),
    (61.5, 100.0, 18.0, 5.0),
    (79.5, 100.0, 54.0, 5.0),
    (129.5, 0.0, 54.0, 5.0),
    (147.5, 0.0, 90.0, 5.0),
    (197.5, 100.0, 90.0, 5.0),
    (200.0, 100.0, 90.0, 0.0),
)


def square_survey() -> WaypointTrajectory:
    """The square-wave survey of Table 6.1 (Appendix E's preset), yaw 0."""
    return WaypointTrajectory(Waypoint(t, x, y, z, 0.0) for t, x, y, z in TABLE_6_1)


WAYPOINT_TABLE_HEADER = ("t_s", "x_m", "y_m", "z_m", "yaw_rad")


def load_trajectory_file(path: str | os.PathLike[str]) -> WaypointTrajectory:
    """A `WaypointTrajectory` from a trajectory file (`survey plan` writes them): JSON with a
    "waypoints" list of {t_s, x_m, y_m, z_m, yaw_rad}, or CSV whose first table has the header
    t_s,x_m,y_m,z_m,yaw_rad (local ENU metres, seconds). ValueError names what is wrong."""
    import csv
    import json
    from pathlib import Path

    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"{p}: cannot read the trajectory file: {exc}") from None
    try:
        if p.suffix.lower() == ".json":
            doc = json.loads(text)
            rows: Sequence[Sequence[Any]] = [
                (w["t_s"], w["x_m"], w["y_m"], w["z_m"], w.get("yaw_rad", 0.0)) for w in doc["waypoints"]
            ]
        else:
            lines = text.splitlines()
            end = lines.index("") if "" in lines else len(lines)
            table = list(csv.reader(lines[:end]))
            if not table or tuple(c.strip() for c in table[0]) != WAYPOINT_TABLE_HEADER:
                raise ValueError(f"first row must be {','.join(WAYPOINT_TABLE_HEADER)}")
            rows = table[1:]
        wps = [Waypoint(*(float(v) for v in row)) for row in rows]
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"{p}: not a trajectory file: {exc}") from None
    return WaypointTrajectory(wps)


# -- the compiled flight's view of the standard trajectories -----------------------------------
TRAJ_WAYPOINTS, TRAJ_HOLD, TRAJ_SPIRAL_INFINITY, TRAJ_SPIRAL_CYLINDER, TRAJ_STEP = 0, 1, 2, 3, 4
CompiledTrajectory = tuple[int, np.ndarray, float, np.ndarray, np.ndarray, np.ndarray]


def compiled_trajectory(trajectory: object) -> CompiledTrajectory | None:
    """(kind, t0s, t_end_s, coefs, first, last) for `trajectory_sample`, for exactly the
    trajectories of this module (a subclass or any other object may sample differently: None,
    the compiled flight is then not used)."""
    t = type(trajectory)
    empty = np.zeros((1, 16))
    zero = np.zeros(1)
    if t is WaypointTrajectory:
        t0s, t_end, coefs, first, last = trajectory.arrays  # type: ignore[attr-defined]
        return TRAJ_WAYPOINTS, t0s, t_end, coefs, first, last
    if t is Hover:
        h: Hover = trajectory  # type: ignore[assignment]
        pos = np.array([*h.position, h.yaw], dtype=np.float64)
        return TRAJ_HOLD, zero, 0.0, empty, pos, pos
    if t is Step:
        s: Step = trajectory  # type: ignore[assignment]
        a = np.array([*s.start, s.yaw], dtype=np.float64)
        b = np.array([*s.end, s.yaw if s.yaw_end is None else s.yaw_end], dtype=np.float64)
        return TRAJ_STEP, zero, float(s.t_step_s), empty, a, b
    if t is SpiralInfinity:
        return TRAJ_SPIRAL_INFINITY, zero, 0.0, empty, np.zeros(4), np.zeros(4)
    if t is SpiralCylinder:
        return TRAJ_SPIRAL_CYLINDER, zero, 0.0, empty, np.zeros(4), np.zeros(4)
    return None


@kernel
def _hold(p: np.ndarray) -> _Sample:
    return (p[0], p[1], p[2], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, p[3], 0.0, 0.0)


@kernel
def trajectory_sample(
    kind: int,
    t_s: float,
    t0s: np.ndarray,
    t_end_s: float,
    coefs: np.ndarray,
    first: np.ndarray,
    last: np.ndarray,
) -> _Sample:
    """The sample at t_s of the trajectory `compiled_trajectory` described (each kind's own
    sample kernel; Hover and Step hold a point exactly as their `sample`)."""
    if kind == TRAJ_WAYPOINTS:
        return waypoint_sample(t_s, t0s, t_end_s, coefs, first, last)
    if kind == TRAJ_SPIRAL_INFINITY:
        return spiral_infinity_sample(t_s)
    if kind == TRAJ_SPIRAL_CYLINDER:
        return spiral_cylinder_sample(t_s)
    if kind == TRAJ_STEP and not t_s < t_end_s:
        return _hold(last)
    return _hold(first)
