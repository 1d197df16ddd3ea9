"""Rotations, ZYX Euler angles, quaternions and angle wrapping: the one home for all of them.

Frames: world ENU, body FLU inside the flight core; the same formulas serve MAVLink's NED/FRD
(`flightcore.commander.frames` converts between the two). R = Rz(psi) Ry(theta) Rx(phi) maps body
vectors to world vectors (eq. 3.1). Body rates relate to Euler rates by eq. 3.3:
(p, q, r) = T^-1 (phi', theta', psi'); `euler_rates` is T. Quaternions are (w, x, y, z), scalar
first (MAVLink's ATTITUDE_QUATERNION order), rotating body -> world like R.

Angles wrap into (-pi, pi]. That half-open end is chosen because it is `math.atan2`'s range: every
angle computed from a quaternion or a magnetometer heading (atan2 outputs) already lies in it, so
wrapping them changes nothing, and the logs, the EKF's yaw state and the controllers' yaw errors
all share the one range. A yaw error of exactly a half turn comes out +pi (turn the positive way);
for every other angle the value is the same as in the [-pi, pi) convention, bit for bit
(`wrap_angle` and Python's `(a + pi) % (2 pi) - pi` differ only where that remainder is exactly 0).
Plain floats (no numpy) for the per-tick paths; `wrap_angle_array` for logs.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from flightcore.types import Vec3

Quat = tuple[float, float, float, float]
Mat3 = tuple[Vec3, Vec3, Vec3]


def rotation_matrix(phi: float, theta: float, psi: float) -> Mat3:
    """Body FLU -> world ENU, rows of R = Rz(psi) Ry(theta) Rx(phi) (eq. 3.1)."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    return (
        (ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp),
        (ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp),
        (-st, sf * ct, cf * ct),
    )


def body_to_world(r: Mat3, v: Vec3) -> Vec3:
    return (
        r[0][0] * v[0] + r[0][1] * v[1] + r[0][2] * v[2],
        r[1][0] * v[0] + r[1][1] * v[1] + r[1][2] * v[2],
        r[2][0] * v[0] + r[2][1] * v[1] + r[2][2] * v[2],
    )


def world_to_body(r: Mat3, v: Vec3) -> Vec3:
    return (
        r[0][0] * v[0] + r[1][0] * v[1] + r[2][0] * v[2],
        r[0][1] * v[0] + r[1][1] * v[1] + r[2][1] * v[2],
        r[0][2] * v[0] + r[1][2] * v[1] + r[2][2] * v[2],
    )


def euler_rates(phi: float, theta: float, body_rate: Vec3) -> Vec3:
    """(phi', theta', psi') from body rates (p, q, r): the inverse of eq. 3.3. Singular at
    theta = +-90 deg (never reached by a multicopter in flight; clamped to stay finite)."""
    p, q, r = body_rate
    sf, cf = math.sin(phi), math.cos(phi)
    ct = math.cos(theta)
    if abs(ct) < 1e-6:
        ct = math.copysign(1e-6, ct)
    tt = math.sin(theta) / ct
    return (p + sf * tt * q + cf * tt * r, cf * q - sf * r, (sf * q + cf * r) / ct)


def body_rates(phi: float, theta: float, euler_rate: Vec3) -> Vec3:
    """(p, q, r) from Euler rates (eq. 3.3)."""
    dphi, dth, dpsi = euler_rate
    sf, cf = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    return (dphi - st * dpsi, cf * dth + sf * ct * dpsi, -sf * dth + cf * ct * dpsi)


# -- angle wrapping ----------------------------------------------------------------------------
def wrap_angle(a_rad: float) -> float:
    """Angle wrapped to (-pi, pi] (the module docstring says why this end)."""
    w = math.fmod(a_rad + math.pi, 2.0 * math.pi)
    if w <= 0.0:
        w += 2.0 * math.pi
    return w - math.pi


def wrap_angle_array(a_rad: ArrayLike) -> NDArray[np.float64]:
    """Angles wrapped to (-pi, pi], elementwise; equal to `wrap_angle` on each element."""
    a = np.asarray(a_rad, dtype=float)
    w = np.fmod(a + np.pi, 2.0 * np.pi)
    w = np.where(w <= 0.0, w + 2.0 * np.pi, w)
    return np.asarray(w - np.pi, dtype=float)


# -- quaternions -------------------------------------------------------------------------------
def quaternion_from_euler(phi: float, theta: float, psi: float) -> Quat:
    """ZYX Euler angles (eq. 3.1) -> unit quaternion (w, x, y, z), body -> world."""
    cr, sr = math.cos(0.5 * phi), math.sin(0.5 * phi)
    cp, sp = math.cos(0.5 * theta), math.sin(0.5 * theta)
    cy, sy = math.cos(0.5 * psi), math.sin(0.5 * psi)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


def euler_from_unit_quaternion(qw: float, qx: float, qy: float, qz: float) -> Vec3:
    """Unit quaternion -> ZYX Euler angles (phi, theta, psi) matching eq. 3.1's R; phi and psi in
    (-pi, pi], theta in [-pi/2, pi/2]. No normalisation: for quaternions kept unit (the plant's)."""
    phi = math.atan2(2.0 * (qw * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy))
    s = 2.0 * (qw * qy - qz * qx)  # = -R31 = sin(theta); rounding may push it past +-1
    theta = math.asin(1.0 if s > 1.0 else (-1.0 if s < -1.0 else s))
    psi = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))  # as below, inline
    return (phi, theta, psi)


def yaw_from_unit_quaternion(qw: float, qx: float, qy: float, qz: float) -> float:
    """psi of `euler_from_unit_quaternion` alone (the heading a resting vehicle keeps)."""
    return math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))


def euler_from_quaternion(q: tuple[float, ...]) -> Vec3:
    """Any non-zero quaternion (w, x, y, z), e.g. one received over MAVLink -> ZYX Euler angles;
    normalised first. Raises ValueError for a zero or non-finite one (it has no direction)."""
    if len(q) != 4:
        raise ValueError(f"quaternion {q!r}: needs 4 components (w, x, y, z)")
    w, x, y, z = (float(c) for c in q)
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if not n > 0.0 or not math.isfinite(n):
        raise ValueError(f"quaternion {q!r} has no direction")
    return euler_from_unit_quaternion(w / n, x / n, y / n, z / n)
