"""Offboard setpoints: SET_POSITION_TARGET_LOCAL_NED / _GLOBAL_INT and SET_ATTITUDE_TARGET.

PX4 does not match whole type_mask values (docs/references.md P5; `mavlink_receiver.cpp`): each ignore
bit makes its field "not set", and position / velocity / acceleration control follow from which
groups have fields set. We do the same, so every mask MAVSDK sends works:

    set_position_ned 2552, set_velocity_ned 2503, set_position_velocity_ned 2496,
    pos+vel+acc 2048, set_acceleration_ned 3135, set_velocity_body 1479 (frame 8),
    set_position_global 2552 (frames 5/6/11), set_attitude 7, set_attitude_rate 128.

A group is reported as a 3-tuple when any of its axes is used; ignored axes are NaN inside it.
Refused (returned as `Rejected`, counted by the server, setpoint dropped): a used field that is
NaN/inf, a frame other than LOCAL_NED (1) / BODY_NED (8) (local) or GLOBAL_INT (5) /
GLOBAL_RELATIVE_ALT_INT (6) / GLOBAL_TERRAIN_ALT_INT (11) (global), FORCE with acceleration, no
position/velocity/acceleration at all, a quaternion far from unit norm, thrust outside [-1, 1].

BODY_NED: velocity and acceleration are rotated by the current yaw into LOCAL_NED (PX4 ignores
position in that frame), so the vehicle always gets NED setpoints with `frame` = LOCAL_NED.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from flightcore.api.vehicle import OffboardSetpoint
from mavlink_bridge.mavtypes import MAVLinkMessage

M = mavlink
IGNORE_X, IGNORE_Y, IGNORE_Z = 1, 2, 4
IGNORE_VX, IGNORE_VY, IGNORE_VZ = 8, 16, 32
IGNORE_AX, IGNORE_AY, IGNORE_AZ = 64, 128, 256
FORCE_SET = 512
IGNORE_YAW, IGNORE_YAW_RATE = 1024, 2048
# SET_ATTITUDE_TARGET type_mask
ATT_IGNORE_ROLL_RATE, ATT_IGNORE_PITCH_RATE, ATT_IGNORE_YAW_RATE = 1, 2, 4
ATT_THRUST_BODY, ATT_IGNORE_THROTTLE, ATT_IGNORE_ATTITUDE = 32, 64, 128

LOCAL_FRAMES = frozenset({M.MAV_FRAME_LOCAL_NED, M.MAV_FRAME_BODY_NED})
GLOBAL_INT_FRAMES = frozenset(
    {M.MAV_FRAME_GLOBAL_INT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT}
)


@dataclass(frozen=True, slots=True)
class Rejected:
    """Why a setpoint message was dropped."""

    reason: str


def _group(
    values: tuple[float, float, float], mask: int, bits: tuple[int, int, int], name: str
) -> tuple[float, float, float] | Rejected | None:
    used = [not (mask & b) for b in bits]
    if not any(used):
        return None
    out = []
    for v, u, axis in zip(values, used, "xyz"):
        if u:
            if not math.isfinite(v):
                return Rejected(f"{name} {axis} is {v} but used")
            out.append(float(v))
        else:
            out.append(math.nan)
    return (out[0], out[1], out[2])


def _scalar(v: float, used: bool, name: str) -> float | Rejected | None:
    if not used:
        return None
    if not math.isfinite(v):
        return Rejected(f"{name} is {v} but used")
    return float(v)


def _rotate_yaw(v: tuple[float, float, float] | None, yaw_rad: float) -> tuple[float, float, float] | None:
    """Body-NED (forward, right, down, yaw-aligned) -> local NED."""
    if v is None:
        return None
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    f, r, d = v
    return (c * f - s * r, s * f + c * r, d)


_Vec = tuple[float, float, float]
# (position, velocity, acceleration, yaw, yaw rate, type mask, frame) of a position target
_TargetFields = tuple[_Vec | None, _Vec | None, _Vec | None, float | None, float | None, int, int]


def _position_target(
    msg: MAVLinkMessage, time_s: float, frames: frozenset[int], xyz: tuple[float, float, float]
) -> _TargetFields | Rejected:
    mask = int(msg.type_mask)
    frame = int(msg.coordinate_frame)
    if frame not in frames:
        return Rejected(f"coordinate frame {frame} unsupported")
    pos = _group(xyz, mask, (IGNORE_X, IGNORE_Y, IGNORE_Z), "position")
    vel = _group((msg.vx, msg.vy, msg.vz), mask, (IGNORE_VX, IGNORE_VY, IGNORE_VZ), "velocity")
    acc = _group((msg.afx, msg.afy, msg.afz), mask, (IGNORE_AX, IGNORE_AY, IGNORE_AZ), "acceleration")
    yaw = _scalar(msg.yaw, not mask & IGNORE_YAW, "yaw")
    yaw_rate = _scalar(msg.yaw_rate, not mask & IGNORE_YAW_RATE, "yaw_rate")
    # the first refused group, in this order (one check each, so that each is narrowed)
    if isinstance(pos, Rejected):
        return pos
    if isinstance(vel, Rejected):
        return vel
    if isinstance(acc, Rejected):
        return acc
    if isinstance(yaw, Rejected):
        return yaw
    if isinstance(yaw_rate, Rejected):
        return yaw_rate
    if mask & FORCE_SET and acc is not None:
        return Rejected("force setpoints unsupported")
    if pos is None and vel is None and acc is None:
        return Rejected("invalid setpoint: no position, velocity or acceleration")
    return pos, vel, acc, yaw, yaw_rate, mask, frame


def decode_local_ned(
    msg: MAVLinkMessage, time_s: float, current_yaw_rad: float = 0.0
) -> OffboardSetpoint | Rejected:
    out = _position_target(msg, time_s, LOCAL_FRAMES, (msg.x, msg.y, msg.z))
    if isinstance(out, Rejected):
        return out
    pos, vel, acc, yaw, yaw_rate, mask, frame = out
    if frame == M.MAV_FRAME_BODY_NED:
        if not math.isfinite(current_yaw_rad):
            return Rejected("BODY_NED setpoint but vehicle yaw unknown")
        pos = None  # PX4 ignores position in BODY_NED
        vel = _rotate_yaw(vel, current_yaw_rad)
        acc = _rotate_yaw(acc, current_yaw_rad)
        if vel is None and acc is None:
            return Rejected("invalid setpoint: BODY_NED with position only")
        frame = M.MAV_FRAME_LOCAL_NED
    return OffboardSetpoint(
        time_s=time_s,
        type_mask=mask,
        frame=frame,
        position_ned_m=pos,
        velocity_ned_m_s=vel,
        acceleration_ned_m_s2=acc,
        yaw_rad=yaw,
        yaw_rate_rad_s=yaw_rate,
    )


def decode_global_int(msg: MAVLinkMessage, time_s: float) -> OffboardSetpoint | Rejected:
    out = _position_target(msg, time_s, GLOBAL_INT_FRAMES, (msg.lat_int, msg.lon_int, msg.alt))
    if isinstance(out, Rejected):
        return out
    pos, vel, acc, yaw, yaw_rate, mask, frame = out
    lat = lon = alt = None
    if pos is not None:
        lat = None if math.isnan(pos[0]) else pos[0] * 1e-7
        lon = None if math.isnan(pos[1]) else pos[1] * 1e-7
        alt = None if math.isnan(pos[2]) else pos[2]
    return OffboardSetpoint(
        time_s=time_s,
        type_mask=mask,
        frame=frame,
        velocity_ned_m_s=vel,
        acceleration_ned_m_s2=acc,
        yaw_rad=yaw,
        yaw_rate_rad_s=yaw_rate,
        lat_deg=lat,
        lon_deg=lon,
        alt_m=alt,
    )


def decode_attitude_target(msg: MAVLinkMessage, time_s: float) -> OffboardSetpoint | Rejected:
    mask = int(msg.type_mask)
    if mask & ATT_THRUST_BODY:
        return Rejected("thrust_body setpoints unsupported")
    q: tuple[float, float, float, float] | None = None
    if not mask & ATT_IGNORE_ATTITUDE:
        qv = tuple(float(v) for v in msg.q)
        if not all(math.isfinite(v) for v in qv):
            return Rejected("attitude quaternion has NaN/inf but is used")
        norm = math.sqrt(sum(v * v for v in qv))
        if not 0.9 <= norm <= 1.1:
            return Rejected(f"attitude quaternion norm {norm:.3f} is not 1")
        q = (qv[0] / norm, qv[1] / norm, qv[2] / norm, qv[3] / norm)
    rates_used = [not mask & b for b in (ATT_IGNORE_ROLL_RATE, ATT_IGNORE_PITCH_RATE, ATT_IGNORE_YAW_RATE)]
    rates = None
    if any(rates_used):
        vals = []
        for v, u, axis in zip(
            (msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate), rates_used, ("roll", "pitch", "yaw")
        ):
            if u and not math.isfinite(v):
                return Rejected(f"body {axis} rate is {v} but used")
            vals.append(float(v) if u else math.nan)
        rates = (vals[0], vals[1], vals[2])
    thrust = None
    if not mask & ATT_IGNORE_THROTTLE:
        if not math.isfinite(msg.thrust) or not -1.0 <= msg.thrust <= 1.0:
            return Rejected(f"thrust {msg.thrust} outside [-1, 1]")
        thrust = float(msg.thrust)
    if q is None and rates is None:
        return Rejected("invalid attitude setpoint: neither attitude nor rates")
    return OffboardSetpoint(
        time_s=time_s,
        type_mask=mask,
        frame=M.MAV_FRAME_BODY_FRD,
        attitude_quaternion=q,
        body_rate_rad_s=rates,
        thrust=thrust,
    )


def decode(msg: MAVLinkMessage, time_s: float, current_yaw_rad: float = 0.0) -> OffboardSetpoint | Rejected:
    t = msg.get_type()
    if t == "SET_POSITION_TARGET_LOCAL_NED":
        return decode_local_ned(msg, time_s, current_yaw_rad)
    if t == "SET_POSITION_TARGET_GLOBAL_INT":
        return decode_global_int(msg, time_s)
    if t == "SET_ATTITUDE_TARGET":
        return decode_attitude_target(msg, time_s)
    return Rejected(f"{t} is not a setpoint message")
