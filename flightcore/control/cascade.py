"""The thesis's cascade (Fig. 4.1): position loop -> thrust and attitude targets -> attitude loop
-> mixer -> rotor speeds, with SMC (Section 4.2.3) or STSMC (Section 4.3) on every axis.

One control tick (`CascadeController.update`):

1. outer loop (x, y, z; `outer_rate_hz`): errors e = p - p_d, e' = v - v_d (eq. 4.8-4.9), the
   axis law gives the virtual inputs Ux, Uy, Uz (eqs 4.19/4.36/4.53 or 4.111/4.117/4.123) with
   the mass m of the in-flight estimate (`hover_thrust.py`, eq. 3.48; held while landed), or
   the nominal mass when the estimate is off (gains.toml [hover_thrust]);
2. `attitude_target.thrust_and_attitude`: U1 = |(Ux, Uy, Uz + m g)| (eq. 3.58) and phi_d, theta_d
   in the yaw-frame form valid for every heading (docs/thesis.md slip 3), after the tilt and thrust
   limits; psi_d comes from the reference. The first and second derivatives of phi_d and theta_d
   that eqs 4.70/4.87 use come from a first-order filtered difference (time constant
   `CascadeLimits.att_ref_tau_s`, clamped), or are zero if that is 0;
3. inner loop (phi, theta, psi; `inner_rate_hz`): e = angle - desired (psi wrapped to the short
   way), e' from the Euler rates, the law gives U2, U3, U4 (eqs 4.70/4.87/4.104 or
   4.129/4.135/4.141) with the model terms a1..a5 and the gyroscopic term J wr (Section 3.1.6,
   wr = -w1 + w2 - w3 + w4 from the measured rotor speeds), each clamped to the largest torque
   the rotors can make;
4. `Mixer.inverse` (eqs 3.52-3.55, clipped and desaturated) gives the rotor-speed commands; what
   the mixer could not deliver feeds the axes' anti-windup on the next tick.

The STSMC accepts a `GainSchedule` (the fuzzy tuner's hook): asked every time an axis's law runs.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from operator import attrgetter
from typing import Any, cast

from flightcore.control.attitude_target import AttitudeSetpoint, thrust_and_attitude
from flightcore.control.base import ControlOutput, GainSchedule, ScheduledController
from flightcore.control.gains import (
    AXES,
    CascadeLimits,
    GainError,
    GainSet,
    HoverThrustConfig,
    SmcAxisGains,
    StsmcAxisGains,
    default_gains,
)
from flightcore.control.smc import SmcAxis, smc_law
from flightcore.control.stsmc import StsmcAxis, stsmc_law
from flightcore.jit import kernel
from flightcore.mixer import max_torques_nm
from flightcore.params import VehicleParams
from flightcore.rotations import wrap_angle
from flightcore.types import Reference, Vec3, VehicleState

LAWS = ("smc", "stsmc")
_STSMC_FIELDS = ("kp", "ki", "kd", "k1", "k2")
_SMC_FIELDS = ("kp", "ki", "kd", "k")


@kernel
def filtered_derivative(
    value: float, prev: float, rate: float, acc: float, dt: float, tau: float, rate_max: float, acc_max: float
) -> tuple[float, float]:
    """One step of a first-order low-pass on the difference quotient, for d/dt and d2/dt2."""
    a = dt / (tau + dt)
    raw = (value - prev) / dt
    new_rate = rate + a * (raw - rate)
    new_rate = rate_max if new_rate > rate_max else (-rate_max if new_rate < -rate_max else new_rate)
    raw_acc = (new_rate - rate) / dt
    new_acc = acc + a * (raw_acc - acc)
    new_acc = acc_max if new_acc > acc_max else (-acc_max if new_acc < -acc_max else new_acc)
    return new_rate, new_acc


class CascadeController(ScheduledController):
    """SMC or STSMC cascade for one vehicle (its nominal `params`).

    law: "smc" or "stsmc". gains: a `GainSet` (default: gains.toml). axis_gains: per-axis
    overrides ({"x": StsmcAxisGains(...), ...}) of the law's gains. gain_schedule: STSMC only.
    Rates default to the gain file's [rates]. hover_thrust: the in-flight mass estimate
    (`hover_thrust.py`): None = the gain file's [hover_thrust], False = off (the nominal mass
    throughout, the thesis's laws as written), True = on with the gain file's settings, or a
    `HoverThrustConfig`.
    """

    def __init__(
        self,
        params: VehicleParams,
        law: str = "stsmc",
        *,
        gains: GainSet | None = None,
        axis_gains: Mapping[str, StsmcAxisGains | SmcAxisGains] | None = None,
        gain_schedule: GainSchedule | None = None,
        outer_rate_hz: float | None = None,
        inner_rate_hz: float | None = None,
        limits: CascadeLimits | None = None,
        hover_thrust: HoverThrustConfig | bool | None = None,
        name: str | None = None,
    ) -> None:
        if law not in LAWS:
            raise ValueError(f"law: expected one of {', '.join(LAWS)}, got {law!r}")
        gs = gains if gains is not None else default_gains()
        self.law = law
        self.name = name or law
        table: dict[str, StsmcAxisGains | SmcAxisGains] = dict(gs.stsmc if law == "stsmc" else gs.smc)
        want = StsmcAxisGains if law == "stsmc" else SmcAxisGains
        for axis, g in (axis_gains or {}).items():
            if axis not in AXES:
                raise GainError(f"axis_gains: unknown axis {axis!r}; axes are {', '.join(AXES)}")
            if not isinstance(g, want):
                raise GainError(
                    f"axis_gains[{axis!r}]: expected {want.__name__} for law {law!r}, got {type(g).__name__}"
                )
            table[axis] = g
        if gain_schedule is not None and law != "stsmc":
            raise ValueError("gain_schedule: only the STSMC takes a gain schedule")
        self.base_gains: dict[str, StsmcAxisGains | SmcAxisGains] = table
        self.gain_schedule = gain_schedule
        self.axis_limits = gs.axis_limits
        self.limits = limits if limits is not None else gs.limits
        fields = _STSMC_FIELDS if law == "stsmc" else _SMC_FIELDS
        self.gain_names = tuple(f"{f}_{a}" for a in AXES for f in fields)
        self._fields = fields
        self._get_fields = attrgetter(*fields)  # one C call per axis in _flatten (fuzzy: every tick)
        p = params
        m, g_m_s2 = p.mass_kg, p.gravity_m_s2
        self._m = m
        self._mg = m * g_m_s2
        self._ixx, self._iyy, self._izz = p.ixx_kg_m2, p.iyy_kg_m2, p.izz_kg_m2
        # Section 3.1.6: a1, a3, a5 and the gyroscopic factors a2/wr = J/Ixx, a4/wr = J/Iyy.
        self._a1 = (p.iyy_kg_m2 - p.izz_kg_m2) / p.ixx_kg_m2
        self._a3 = (p.izz_kg_m2 - p.ixx_kg_m2) / p.iyy_kg_m2
        self._a5 = (p.ixx_kg_m2 - p.iyy_kg_m2) / p.izz_kg_m2
        self._jx = p.rotor_inertia_kg_m2 / p.ixx_kg_m2
        self._jy = p.rotor_inertia_kg_m2 / p.iyy_kg_m2
        lim = self.limits
        t_full = 4.0 * p.k_thrust_n_s2 * p.omega_max_rad_s**2
        self._u1_min = lim.thrust_min_frac * t_full
        self._u1_max = lim.thrust_max_frac * t_full
        if self._u1_max <= self._mg:
            raise GainError(
                f"limits: thrust_max_frac {lim.thrust_max_frac} leaves "
                f"{self._u1_max:.3f} N, not enough to hover {m} kg"
            )
        self._tan_tilt = math.tan(math.radians(lim.tilt_max_deg))
        self._tau_rp_max, self._tau_y_max = max_torques_nm(p)
        super().__init__(params, gs, outer_rate_hz, inner_rate_hz, hover_thrust)

    def _warm_laws(self) -> None:
        stsmc_law(1.0, 1.0, 1.0, 1.0, 1.0, 0.1, 0.0, 0.0, 0.0, 1.0, 0.01, 0.0, 0.0, 1.0, 0.0, 1.0)
        smc_law(1.0, 1.0, 1.0, 1.0, 0.0, 0.1, 0.0, 0.0, 0.0, 1.0, 0.01, 0.0, 0.0, 1.0)
        filtered_derivative(0.1, 0.0, 0.0, 0.0, 0.01, 0.02, 4.0, 60.0)

    # -- state ----------------------------------------------------------------------------
    def _reset_laws(self) -> None:
        cls = StsmcAxis if self.law == "stsmc" else SmcAxis
        # StsmcAxis or SmcAxis, each fed the same law's gains (the pairing is checked in __init__,
        # a union per element cannot say so)
        self._axes: list[Any] = [cls(self.axis_limits[a]) for a in AXES]
        self._g = [self.base_gains[a] for a in AXES]
        self._flat = self._flatten(self._g)
        self._m = self.params.mass_kg
        self._mg = self._m * self.params.gravity_m_s2
        self._sat = [0.0] * 6
        self._virtual = (0.0, 0.0, 0.0)
        self._u1 = self._mg
        self._phi_d = self._theta_d = 0.0
        self._att_prev: tuple[float, float] | None = None
        self._phi_rate = self._phi_acc = self._theta_rate = self._theta_acc = 0.0

    def _flatten(self, gains: Sequence[StsmcAxisGains | SmcAxisGains]) -> tuple[float, ...]:
        get = self._get_fields
        g0, g1, g2, g3, g4, g5 = gains
        return get(g0) + get(g1) + get(g2) + get(g3) + get(g4) + get(g5)

    def _gains_flat(self) -> tuple[float, ...]:
        return self._flat

    def current_gains(self) -> dict[str, StsmcAxisGains | SmcAxisGains]:
        """The gains each axis used on its last tick (scheduled or fixed)."""
        return dict(zip(AXES, self._g))

    def _retune(self, i: int, g: StsmcAxisGains | SmcAxisGains) -> None:
        """A changed `base_gains[axis]` (e.g. PARAM_SET FC_KP_Z) applies from this tick on.

        Bumpless for the integral: the surface's error integral is rescaled by Ki_old / Ki_new so
        the term Ki int(e) dt of eq. 4.11 (and so S) is continuous across the change (a new Ki of
        0 drops it; from Ki = 0 the integral restarts from 0); it stays within the clamp. The
        STSMC's super-twisting integral nu is in output units (N or N m) and is kept as it is."""
        old = self._g[i]
        surf = self._axes[i].surface
        if g.ki != old.ki:
            ratio = old.ki / g.ki if g.ki != 0.0 and old.ki != 0.0 else 0.0
            lim = surf.integral_limit
            surf.integral = max(-lim, min(lim, surf.integral * ratio))
        self._g[i] = g
        self._flat = self._flatten(self._g)

    def _axis_gains(self, i: int, e: float, e_dot: float) -> StsmcAxisGains | SmcAxisGains:
        """Gains for axis i this tick: fixed, or from the schedule (eq. 4.11 preview of |S|)."""
        sched = self.gain_schedule
        if sched is None:
            g = self.base_gains[AXES[i]]
            if g is not self._g[i]:
                self._retune(i, g)
            return g
        axis = AXES[i]
        # A gain schedule is the STSMC's only (refused for the SMC in __init__).
        s_prev = cast(StsmcAxis, self._axes[i]).surface_preview(cast(StsmcAxisGains, self._g[i]), e, e_dot)
        g = sched.gains(axis, abs(e), abs(s_prev), cast(StsmcAxisGains, self.base_gains[axis]))
        if not g.kd > 0.0:  # docs/thesis.md slip 4: every law divides by Kd
            raise ValueError(f"gain schedule gave kd = {g.kd!r} for axis {axis} (must be > 0)")
        self._g[i] = g
        return g

    # -- outer loop: position -> U1, phi_d, theta_d ---------------------------------------
    def _outer(self, ref: Reference, state: VehicleState, dt_s: float) -> None:
        # m of eqs 4.19-4.53 / 4.111-4.123 and of m g in eq. 3.58: estimated in flight, or nominal
        m = self._outer_mass_kg(state, dt_s)
        self._m, self._mg = m, m * self.params.gravity_m_s2
        px, py, pz = state.position_m
        vx, vy, vz = state.velocity_m_s
        rx, ry, rz = ref.position_m
        rvx, rvy, rvz = ref.velocity_m_s
        ax, ay, az = ref.acceleration_m_s2
        axes, sat = self._axes, self._sat
        ex, ey, ez = px - rx, py - ry, pz - rz  # eq. 4.8, 4.25, 4.42
        evx, evy, evz = vx - rvx, vy - rvy, vz - rvz  # eq. 4.9, 4.26, 4.43
        ux = axes[0].update(self._axis_gains(0, ex, evx), ex, evx, ax, 0.0, m, dt_s, sat[0])
        uy = axes[1].update(self._axis_gains(1, ey, evy), ey, evy, ay, 0.0, m, dt_s, sat[1])
        uz = axes[2].update(self._axis_gains(2, ez, evz), ez, evz, az, 0.0, m, dt_s, sat[2])
        self._virtual = (ux, uy, uz)
        u1, phi_d, theta_d, sx, sy, sz = thrust_and_attitude(
            ux, uy, uz + self._mg, state.euler_rad[2], self._u1_min, self._u1_max, self._tan_tilt
        )
        sat[0], sat[1], sat[2] = sx, sy, sz
        self._u1 = u1
        self._track_attitude_reference(phi_d, theta_d, dt_s)

    def _track_attitude_reference(self, phi_d: float, theta_d: float, dt_s: float) -> None:
        """New phi_d, theta_d for the inner loop, with their filtered derivatives (step 2)."""
        lim = self.limits
        tau = lim.att_ref_tau_s
        if tau > 0.0:
            if self._att_prev is not None:
                rmax, amax = lim.att_rate_ref_max_rad_s, lim.att_acc_ref_max_rad_s2
                pp, tp = self._att_prev
                self._phi_rate, self._phi_acc = filtered_derivative(
                    phi_d, pp, self._phi_rate, self._phi_acc, dt_s, tau, rmax, amax
                )
                self._theta_rate, self._theta_acc = filtered_derivative(
                    theta_d, tp, self._theta_rate, self._theta_acc, dt_s, tau, rmax, amax
                )
            self._att_prev = (phi_d, theta_d)
        self._phi_d, self._theta_d = phi_d, theta_d

    def _attitude_setpoint(self, ref: Reference) -> AttitudeSetpoint:
        return AttitudeSetpoint(self._u1, (self._phi_d, self._theta_d, ref.yaw_rad), ref.yaw_rate_rad_s)

    def _set_attitude_target(
        self, thrust_n: float, euler_rad: Vec3, euler_rate_rad_s: Vec3 | None, dt_s: float
    ) -> None:
        # The autopilot applies the thrust it is sent (PX4 offboard: no thrust floor of its own
        # beyond what the rotors can do; the mixer clips).
        self._u1 = thrust_n if thrust_n > 0.0 else 0.0
        if euler_rate_rad_s is None:
            self._track_attitude_reference(euler_rad[0], euler_rad[1], dt_s)
            return
        self._phi_d, self._theta_d = euler_rad[0], euler_rad[1]
        self._phi_rate, self._theta_rate = euler_rate_rad_s[0], euler_rate_rad_s[1]
        self._phi_acc = self._theta_acc = 0.0
        self._att_prev = (self._phi_d, self._theta_d)

    # -- inner loop: attitude -> U2, U3, U4 -> mixer --------------------------------------
    def _inner(self, ref: Reference, state: VehicleState, dt_s: float, t_s: float) -> ControlOutput:
        phi, th, psi = state.euler_rad
        dphi, dth, dpsi = state.euler_rate_rad_s
        w = state.rotor_speed_rad_s
        wr = -w[0] + w[1] - w[2] + w[3]  # eq. 3.33/3.34, as the plants use it
        axes, sat = self._axes, self._sat
        phi_d, theta_d, psi_d = self._phi_d, self._theta_d, ref.yaw_rad
        e_phi = phi - phi_d  # eq. 4.59
        e_th = th - theta_d  # eq. 4.76
        e_psi = wrap_angle(psi - psi_d)  # eq. 4.93, the short way round
        ed_phi = dphi - self._phi_rate  # eq. 4.60
        ed_th = dth - self._theta_rate  # eq. 4.77
        ed_psi = dpsi - ref.yaw_rate_rad_s  # eq. 4.94
        f_phi = self._a1 * dth * dpsi + self._jx * wr * dth  # eq. 4.58: a1 X10 X12 + a2 X10
        f_th = self._a3 * dphi * dpsi - self._jy * wr * dphi  # eq. 4.75: a3 X8 X12 - a4 X8
        f_psi = self._a5 * dphi * dth  # eq. 4.92: a5 X8 X10
        u2 = axes[3].update(
            self._axis_gains(3, e_phi, ed_phi), e_phi, ed_phi, self._phi_acc, f_phi, self._ixx, dt_s, sat[3]
        )
        u3 = axes[4].update(
            self._axis_gains(4, e_th, ed_th), e_th, ed_th, self._theta_acc, f_th, self._iyy, dt_s, sat[4]
        )
        u4 = axes[5].update(
            self._axis_gains(5, e_psi, ed_psi),
            e_psi,
            ed_psi,
            ref.yaw_acc_rad_s2,
            f_psi,
            self._izz,
            dt_s,
            sat[5],
        )
        rp, ry = self._tau_rp_max, self._tau_y_max
        s2 = s3 = s4 = 0.0
        if u2 > rp or u2 < -rp:
            u2, s2 = (rp, 1.0) if u2 > 0.0 else (-rp, -1.0)
        if u3 > rp or u3 < -rp:
            u3, s3 = (rp, 1.0) if u3 > 0.0 else (-rp, -1.0)
        if u4 > ry or u4 < -ry:
            u4, s4 = (ry, 1.0) if u4 > 0.0 else (-ry, -1.0)
        u1 = self._u1
        mixer = self.mixer
        omega = mixer.inverse(u1, u2, u3, u4)
        if mixer.last_saturated:  # what the rotors could not deliver, for anti-windup
            a1, a2, a3, a4 = mixer.last_achieved_u
            tol = 1e-9
            if a1 < u1 - tol * u1:
                sat[2] = 1.0
            if abs(a2 - u2) > tol + tol * abs(u2):
                s2 = 1.0 if u2 > a2 else -1.0
            if abs(a3 - u3) > tol + tol * abs(u3):
                s3 = 1.0 if u3 > a3 else -1.0
            if abs(a4 - u4) > tol + tol * abs(u4):
                s4 = 1.0 if u4 > a4 else -1.0
        sat[3], sat[4], sat[5] = s2, s3, s4
        if self.gain_schedule is not None:
            self._flat = self._flatten(self._g)
        return ControlOutput(
            t_s,
            (u1, u2, u3, u4),
            omega,
            (phi_d, theta_d, psi_d),
            self._virtual,
            self._flat,
            (axes[0].last_s, axes[1].last_s, axes[2].last_s, axes[3].last_s, axes[4].last_s, axes[5].last_s),
            mass_kg=self._m,
        )
