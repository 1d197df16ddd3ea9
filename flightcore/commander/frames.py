"""ENU/FLU (ours) <-> NED/FRD (MAVLink, PX4) conversions for telemetry and setpoints.
(Quaternions <-> Euler angles: `flightcore.rotations`, the same formulas in either frame.)

World: N = y, E = x, D = -z. Body: FRD from FLU flips y and z. Euler ZYX: the roll is the same,
the pitch changes sign (a positive FLU pitch about +y-left lowers the nose, a positive FRD pitch
about +y-right raises it), and yaw_ned = pi/2 - psi (East-CCW -> North-CW).
"""

from __future__ import annotations

import math

from flightcore.rotations import wrap_angle
from flightcore.types import Vec3


def enu_to_ned(v: Vec3) -> Vec3:
    return (v[1], v[0], -v[2])


def ned_to_enu(v: Vec3) -> Vec3:
    return (v[1], v[0], -v[2])


def flu_to_frd(v: Vec3) -> Vec3:
    return (v[0], -v[1], -v[2])


def euler_enu_to_ned(euler_rad: Vec3) -> Vec3:
    """(phi, theta, psi) ENU/FLU -> (roll, pitch, yaw) NED/FRD, yaw wrapped to (-pi, pi]."""
    phi, theta, psi = euler_rad
    return (phi, -theta, wrap_angle(math.pi / 2.0 - psi))


def euler_ned_to_enu(rpy_rad: Vec3) -> Vec3:
    roll, pitch, yaw = rpy_rad
    return (roll, -pitch, wrap_angle(math.pi / 2.0 - yaw))


def yaw_ned_to_enu(yaw_ned_rad: float) -> float:
    return wrap_angle(math.pi / 2.0 - yaw_ned_rad)
