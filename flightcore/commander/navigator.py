"""Reference generation for the commander: the `Reference` the flight core tracks, tick by tick.

Three sources, whichever the current mode asks for:
- `Leg`: a smooth move from the current reference (position AND velocity, so a re-plan mid-move
  has no velocity step) to a target at rest, per axis a cubic from the flight core's trajectory
  solver (`flightcore.trajectory.cubic_coefficients`, Appendix E's boundary conditions with a
  non-zero start velocity). Its duration is the longest of: horizontal distance at the cruise
  speed, vertical distance at the climb/descent limit, yaw change at the yaw-rate limit, where
  each limit bounds the cubic's PEAK rate (1.5x its mean), as PX4's MPC_XY_CRUISE bounds speed;
  and the durations that keep its peak acceleration (6 L / T^2) within MPC_ACC_HOR /
  MPC_ACC_UP_MAX.
- `Kinematic`: a velocity command followed with an acceleration limit and integrated to a
  position (offboard velocity/acceleration setpoints, the landing descent).
- a fixed hold point.
Time is an argument; nothing here reads a clock.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from flightcore.rotations import wrap_angle
from flightcore.trajectory import cubic_coefficients
from flightcore.types import ZERO3, Reference, Vec3

_PEAK = 1.5  # peak / mean speed of a rest-to-rest cubic
_YAW_ACC = 2.0  # rad/s^2: yaw acceleration of velocity-mode references (no yaw-rate steps)


@dataclass(frozen=True, slots=True)
class SpeedLimits:
    horizontal_m_s: float
    up_m_s: float
    down_m_s: float
    yaw_rate_rad_s: float
    acc_m_s2: float = 3.0  # horizontal acceleration limit (MPC_ACC_HOR); also the braking rate
    acc_z_m_s2: float = 4.0  # vertical acceleration limit (MPC_ACC_UP_MAX)


class Leg:
    """Cubic move from (p0, v0, yaw0) at t0 to (pf, 0, yawf), reached at t0 + duration."""

    def __init__(
        self,
        t0_s: float,
        p0: Vec3,
        v0: Vec3,
        pf: Vec3,
        yaw0: float,
        yawf: float,
        limits: SpeedLimits,
        min_duration_s: float = 0.5,
    ) -> None:
        dz = pf[2] - p0[2]
        dyaw = wrap_angle(yawf - yaw0)
        vz_lim = limits.up_m_s if dz >= 0.0 else limits.down_m_s
        # Starting while moving: time to brake at acc_m_s2, then plan from the stopping point.
        speed0 = math.sqrt(v0[0] ** 2 + v0[1] ** 2 + v0[2] ** 2)
        t_brake = speed0 / limits.acc_m_s2
        sx, sy, sz = (pf[i] - (p0[i] + 0.5 * v0[i] * t_brake) for i in range(3))
        # A rest-to-rest cubic over distance L in time T peaks at 1.5 L / T in speed and at
        # 6 L / T^2 in acceleration (at both ends): bound both.
        lh, lv = math.hypot(sx, sy), abs(sz)
        t = max(
            min_duration_s,
            t_brake + _PEAK * lh / limits.horizontal_m_s,
            t_brake + math.sqrt(6.0 * lh / limits.acc_m_s2),
            t_brake + _PEAK * lv / vz_lim,
            t_brake + math.sqrt(6.0 * lv / limits.acc_z_m_s2),
            _PEAK * abs(dyaw) / limits.yaw_rate_rad_s,
        )
        self.t0_s = t0_s
        self.duration_s = t
        self.target = pf
        self.yaw_target = yaw0 + dyaw
        self._coef = [cubic_coefficients(0.0, t, a, b, v, 0.0) for a, b, v in zip(p0, pf, v0)]
        self._coef.append(cubic_coefficients(0.0, t, yaw0, yaw0 + dyaw, 0.0, 0.0))

    def done(self, t_s: float) -> bool:
        return t_s - self.t0_s >= self.duration_s

    def sample(self, t_s: float) -> Reference:
        tau = min(max(t_s - self.t0_s, 0.0), self.duration_s)
        end = tau >= self.duration_s
        out = []
        for c0, c1, c2, c3 in self._coef:
            if end:
                out.append((c0 + tau * (c1 + tau * (c2 + tau * c3)), 0.0, 0.0, 0.0))
            else:
                out.append(
                    (
                        c0 + tau * (c1 + tau * (c2 + tau * c3)),
                        c1 + tau * (2.0 * c2 + 3.0 * c3 * tau),
                        2.0 * c2 + 6.0 * c3 * tau,
                        6.0 * c3,
                    )
                )
        x, y, z, w = out
        if end:
            return Reference(self.target, yaw_rad=self.yaw_target)
        return Reference(
            (x[0], y[0], z[0]), (x[1], y[1], z[1]), (x[2], y[2], z[2]), (x[3], y[3], z[3]), w[0], w[1], w[2]
        )


class Kinematic:
    """Follow a commanded velocity (or acceleration) with an acceleration limit, integrate to a
    position. `floor_z` stops a descent at the ground. Call `step(t)` once per tick."""

    def __init__(
        self,
        t_s: float,
        p0: Vec3,
        v0: Vec3,
        yaw: float,
        acc_xy_m_s2: float,
        acc_z_m_s2: float,
        floor_z_m: float | None = None,
        yaw_rate_max_rad_s: float = math.radians(45.0),
    ) -> None:
        self._t = t_s
        self.p = list(p0)
        self.v = list(v0)
        self.a = [0.0, 0.0, 0.0]
        self.yaw = yaw
        self.yaw_rate = 0.0
        self.acc_xy = acc_xy_m_s2
        self.acc_z = acc_z_m_s2
        self.floor_z = floor_z_m
        self.v_cmd: Vec3 = tuple(v0)  # type: ignore[assignment]
        self.a_cmd: Vec3 | None = None
        self.yaw_rate_cmd = 0.0
        self.yaw_target: float | None = None  # slewed to at yaw_rate_max (no yaw steps)
        self.yaw_rate_max = yaw_rate_max_rad_s
        self.at_floor = False

    def command(
        self,
        v_cmd: Vec3 | None = None,
        a_cmd: Vec3 | None = None,
        yaw: float | None = None,
        yaw_rate: float | None = None,
    ) -> None:
        if v_cmd is not None:
            self.v_cmd, self.a_cmd = v_cmd, None
        elif a_cmd is not None:
            self.a_cmd = a_cmd
        if yaw is not None:
            self.yaw_target, self.yaw_rate_cmd = self.yaw + wrap_angle(yaw - self.yaw), 0.0
        elif yaw_rate is not None:
            self.yaw_target = None
            self.yaw_rate_cmd = max(-self.yaw_rate_max, min(self.yaw_rate_max, yaw_rate))

    def step(self, t_s: float, v_z_cmd: Callable[[float], float] | None = None) -> Reference:
        dt = t_s - self._t
        if dt > 0.0:
            self._t = t_s
            if self.a_cmd is not None:
                self.a = list(self.a_cmd)
            else:
                cmd = list(self.v_cmd)
                if v_z_cmd is not None:
                    cmd[2] = v_z_cmd(self.p[2])
                dvx, dvy, dvz = cmd[0] - self.v[0], cmd[1] - self.v[1], cmd[2] - self.v[2]
                dvh = math.hypot(dvx, dvy)
                lim_h = self.acc_xy * dt
                if dvh > lim_h:
                    dvx, dvy = dvx * lim_h / dvh, dvy * lim_h / dvh
                lim_z = self.acc_z * dt
                dvz = max(-lim_z, min(lim_z, dvz))
                self.a = [dvx / dt, dvy / dt, dvz / dt]
            for i in range(3):
                self.p[i] += self.v[i] * dt + 0.5 * self.a[i] * dt * dt
                self.v[i] += self.a[i] * dt
            if self.yaw_target is not None:
                # Second-order slew: rate limited, acceleration limited, braking onto the target.
                err = self.yaw_target - self.yaw
                want = math.copysign(min(self.yaw_rate_max, math.sqrt(2.0 * _YAW_ACC * abs(err))), err)
                dr = max(-_YAW_ACC * dt, min(_YAW_ACC * dt, want - self.yaw_rate))
                self.yaw_rate += dr
                if abs(err) <= abs(self.yaw_rate) * dt:
                    self.yaw, self.yaw_rate = self.yaw_target, 0.0
                else:
                    self.yaw += self.yaw_rate * dt
            else:
                self.yaw_rate = self.yaw_rate_cmd
                self.yaw += self.yaw_rate * dt
            if self.floor_z is not None and self.p[2] <= self.floor_z:
                self.p[2] = self.floor_z
                self.v[2] = 0.0
                self.a[2] = 0.0
                self.at_floor = True
        return Reference(
            (self.p[0], self.p[1], self.p[2]),
            (self.v[0], self.v[1], self.v[2]),
            (self.a[0], self.a[1], self.a[2]),
            ZERO3,
            self.yaw,
            self.yaw_rate,
            0.0,
        )


class Hold:
    """A fixed reference (a hold point, or one streamed offboard position+velocity sample)."""

    def __init__(
        self, position: Vec3, yaw: float, velocity: Vec3 = ZERO3, acceleration: Vec3 = ZERO3
    ) -> None:
        self.ref = Reference(position, velocity, acceleration, ZERO3, yaw)

    def sample(self, t_s: float) -> Reference:
        return self.ref


def landing_speed(height_m: float, v_max_dn: float, v_land: float, alt1_m: float, alt2_m: float) -> float:
    """PX4's landing speed schedule: MPC_Z_VEL_MAX_DN above MPC_LAND_ALT1, MPC_LAND_SPEED below
    MPC_LAND_ALT2, linear in between."""
    if height_m >= alt1_m:
        return v_max_dn
    if height_m <= alt2_m or alt1_m <= alt2_m:
        return v_land
    return v_land + (v_max_dn - v_land) * (height_m - alt2_m) / (alt1_m - alt2_m)
