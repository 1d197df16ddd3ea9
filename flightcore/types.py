"""Small value types passed between the plant, the estimator, the controllers and the logger.

Frames: world ENU (x East, y North, z Up, metres); body FLU; Euler angles ZYX (phi roll,
theta pitch, psi yaw, rad), as in eq. 3.1. Plain tuples of floats keep a 1 kHz pure-Python loop
fast (numpy calls on 3-vectors cost more than the maths).
"""

from __future__ import annotations

from dataclasses import dataclass

Vec3 = tuple[float, float, float]
Vec4 = tuple[float, float, float, float]
ZERO3: Vec3 = (0.0, 0.0, 0.0)


@dataclass(frozen=True, slots=True)
class VehicleState:
    """Rigid-body state as the controllers see it (true state from a plant, or an estimate)."""

    t_s: float
    position_m: Vec3
    velocity_m_s: Vec3  # world frame
    euler_rad: Vec3  # (phi, theta, psi)
    euler_rate_rad_s: Vec3  # (phi_dot, theta_dot, psi_dot)
    body_rate_rad_s: Vec3  # (p, q, r), body frame
    rotor_speed_rad_s: Vec4 = (0.0, 0.0, 0.0, 0.0)

    @staticmethod
    def at_rest(
        position_m: Vec3 = ZERO3,
        psi_rad: float = 0.0,
        t_s: float = 0.0,
        rotor_speed_rad_s: Vec4 = (0.0, 0.0, 0.0, 0.0),
    ) -> VehicleState:
        return VehicleState(t_s, position_m, ZERO3, (0.0, 0.0, psi_rad), ZERO3, ZERO3, rotor_speed_rad_s)


@dataclass(frozen=True, slots=True)
class Reference:
    """Desired flat output at one instant: position and its derivatives, yaw and its derivatives."""

    position_m: Vec3
    velocity_m_s: Vec3 = ZERO3
    acceleration_m_s2: Vec3 = ZERO3
    jerk_m_s3: Vec3 = ZERO3
    yaw_rad: float = 0.0
    yaw_rate_rad_s: float = 0.0
    yaw_acc_rad_s2: float = 0.0


@dataclass(frozen=True, slots=True)
class Wrench:
    """External force (world frame, N) and torque (body frame, N m) acting on the vehicle."""

    force_world_n: Vec3 = ZERO3
    torque_body_nm: Vec3 = ZERO3


NO_WRENCH = Wrench()
