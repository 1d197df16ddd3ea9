"""From the outer loop's virtual inputs (Ux, Uy, Uz) to thrust U1 and the desired roll and pitch.

Eqs 3.56-3.58: the thrust vector the vehicle must produce in the world frame is
F = (Ux, Uy, Uz + m g) and U1 = |F| (eq. 3.58). With R = Rz(psi) Ry(theta) Rx(phi) (eq. 3.1) the
thrust direction is R e3 = (c phi s theta c psi + s phi s psi, c phi s theta s psi - s phi c psi,
c phi c theta) (eq. 3.57). Rotating F into the yaw frame, F' = Rz(-psi) F, removes psi:

    Ry(theta) Rx(phi) e3 = (c phi s theta, -s phi, c phi c theta) = F' / U1

    F'x =  c psi Fx + s psi Fy,     F'y = -s psi Fx + c psi Fy,     F'z = Fz

so  phi_d   = asin(-F'y / U1) = asin((Fx s psi - Fy c psi) / U1)      (this is eq. 3.63), and
    theta_d = atan2(F'x, F'z) = atan2(c psi Fx + s psi Fy, Fz)

(cos phi > 0 cancels in the ratio). Appendix D derives eq. 3.63 the same way, but gets theta_d by
dividing by cos(phi) cos(psi) (eq. 3.62), singular at psi = +-90 deg (docs/thesis.md slip 3); the atan2
form holds for every yaw and agrees with eq. 3.62 wherever that is defined.

Limits, applied to F before the angles (PX4's order, docs/references.md C1.3: vertical
has priority): Fz is clamped to [U1_min, U1_max]; the horizontal part is scaled down (direction
kept) to at most Fz tan(tilt_max) and to what is left of U1_max, sqrt(U1_max^2 - Fz^2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from flightcore.jit import kernel
from flightcore.params import VehicleParams
from flightcore.types import Vec3


@dataclass(frozen=True, slots=True)
class AttitudeSetpoint:
    """What the position loop hands the attitude loop: PX4's vehicle_attitude_setpoint (or, with
    `body_rate_rad_s`, vehicle_rates_setpoint). Frames: world ENU, body FLU, ZYX Euler angles.

    thrust_n: collective thrust U1 (N, eq. 3.58); euler_rad: (phi_d, theta_d, psi_d);
    yaw_rate_rad_s: yaw-rate feed-forward (psi_d'); body_rate_rad_s: desired body rates
    (p, q, r) instead of an attitude (euler_rad is then ignored). An offboard SET_ATTITUDE_TARGET
    arrives as one of these (`flightcore.commander`), and the companion's position loop produces
    one per outer tick (`flightcore.offboard`).
    """

    thrust_n: float
    euler_rad: Vec3 = (0.0, 0.0, 0.0)
    yaw_rate_rad_s: float = 0.0
    body_rate_rad_s: Vec3 | None = None

    def finite(self) -> bool:
        v = (self.thrust_n, *self.euler_rad, self.yaw_rate_rad_s, *(self.body_rate_rad_s or ()))
        s: float = sum(v)
        return s - s == 0.0


def max_collective_thrust_n(params: VehicleParams) -> float:
    """4 kT w_max^2 (eq. 3.27 with every rotor at w_max): what normalised thrust 1 means."""
    return 4.0 * params.k_thrust_n_s2 * params.omega_max_rad_s**2


def hover_thrust_normalised(params: VehicleParams) -> float:
    """m g / (4 kT w_max^2): the normalised collective thrust that hovers this vehicle (PX4's
    MPC_THR_HOVER for a perfectly linearised thrust curve)."""
    return params.weight_n / max_collective_thrust_n(params)


def thrust_from_normalised(thrust_norm: float, params: VehicleParams) -> float:
    """The autopilot side of SET_ATTITUDE_TARGET.thrust: PX4 hands the normalised collective
    thrust to its rate controller and mixer unchanged (vehicle_attitude_setpoint.thrust_body[2]
    = -thrust), so U1 = thrust * 4 kT w_max^2 (our mixer is exact in thrust: w^2 from U1)."""
    return thrust_norm * max_collective_thrust_n(params)


def normalised_from_thrust(thrust_n: float, hover_thrust_n: float, hover_thrust_norm: float) -> float:
    """The companion side: a thrust demand U1 (N) as PX4's normalised thrust, scaled so the
    estimated hover thrust maps to the autopilot's hover throttle (PX4's own position controller
    does the same with its hover-thrust estimate, `PositionControl::_hover_thrust`):
    thrust = U1 / (m g) * hover_thrust_norm, clipped to [0, 1]."""
    t = thrust_n / hover_thrust_n * hover_thrust_norm
    return 0.0 if not t > 0.0 else (1.0 if t > 1.0 else t)


@kernel
def thrust_and_attitude(
    fx_n: float,
    fy_n: float,
    fz_n: float,
    psi_rad: float,
    u1_min_n: float,
    u1_max_n: float,
    tan_tilt_max: float,
) -> tuple[float, float, float, float, float, float]:
    """(U1 N, phi_d rad, theta_d rad, sat_x, sat_y, sat_z) for the world thrust vector
    (fx, fy, fz) = (Ux, Uy, Uz + m g) at yaw psi.

    sat_*: +1/-1 when that component was cut at its upper/lower limit, else 0 (for the
    outer loop's anti-windup). Requires 0 < u1_min < u1_max, tan_tilt_max > 0.
    """
    sat_z = 0.0
    if fz_n > u1_max_n:
        fz_n, sat_z = u1_max_n, 1.0
    elif fz_n < u1_min_n:  # also catches a demand for more than 1 g downwards
        fz_n, sat_z = u1_min_n, -1.0
    h_max = fz_n * tan_tilt_max
    room = math.sqrt(max(u1_max_n * u1_max_n - fz_n * fz_n, 0.0))
    if room < h_max:
        h_max = room
    h = math.sqrt(fx_n * fx_n + fy_n * fy_n)
    sat_x = sat_y = 0.0
    if h > h_max:
        k = h_max / h
        sat_x = 1.0 if fx_n > 0.0 else (-1.0 if fx_n < 0.0 else 0.0)
        sat_y = 1.0 if fy_n > 0.0 else (-1.0 if fy_n < 0.0 else 0.0)
        fx_n *= k
        fy_n *= k
    u1 = math.sqrt(fx_n * fx_n + fy_n * fy_n + fz_n * fz_n)  # eq. 3.58
    sp, cp = math.sin(psi_rad), math.cos(psi_rad)
    sin_phi = (fx_n * sp - fy_n * cp) / u1  # eq. 3.63
    sin_phi = 1.0 if sin_phi > 1.0 else (-1.0 if sin_phi < -1.0 else sin_phi)
    phi_d = math.asin(sin_phi)
    theta_d = math.atan2(cp * fx_n + sp * fy_n, fz_n)  # yaw-frame form of eq. 3.62
    return u1, phi_d, theta_d, sat_x, sat_y, sat_z


def tilt_of(phi_rad: float, theta_rad: float) -> float:
    """Angle between body z and world z for ZYX roll/pitch: acos(cos phi cos theta)."""
    c = math.cos(phi_rad) * math.cos(theta_rad)
    return math.acos(1.0 if c > 1.0 else (-1.0 if c < -1.0 else c))
