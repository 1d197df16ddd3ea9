"""PX4-style cascaded PID baseline: position P -> velocity PID -> attitude P -> body-rate PID.

The structure and the gain names are PX4's multicopter stack (docs/references.md C1):

* outer loop (`outer_rate_hz`, PX4 mc_pos_control runs at 50 Hz):
  v_sp = MPC_XY_P (p_d - p) + v_d (velocity feed-forward), horizontal norm <= MPC_XY_VEL_MAX,
  vertical in [-MPC_Z_VEL_MAX_DN, MPC_Z_VEL_MAX_UP];
  a_sp = P (v_sp - v) + I int(v_sp - v) - D dv/dt + a_d (acceleration feed-forward), with
  MPC_{XY,Z}_VEL_{P,I,D}_ACC; dv/dt is the measured velocity differentiated through a 5 Hz
  low-pass (MPC_VELD_LP). Anti-windup: the integral is clamped (|.| <= g, PX4's z limit, used
  for every axis) and frozen while its axis is saturated in the same direction.
  The thrust vector m (a_sp + g e_z) goes through the same tilt / thrust limits and the same
  yaw-frame attitude target as the SMC cascades (`attitude_target`, PX4's vertical priority);
  m is the in-flight estimate when [hover_thrust] is on (PX4 scales a_sp by its hover thrust
  estimate the same way), else the nominal mass.
* inner loop (`inner_rate_hz`; PX4 attitude ~250 Hz, rates 400+ Hz): Euler-angle error times
  MC_{ROLL,PITCH,YAW}_P gives the Euler-rate set-point (+ yaw-rate feed-forward), mapped to
  body rates through eq. 3.3's T^-1 and clipped to MC_*RATE_MAX. PX4 computes the error on
  quaternions with a yaw weight; for the tilts these missions fly (< 45 deg) the Euler form is the
  same law to first order, and it keeps this baseline comparable with the thesis's Euler-angle
  controllers. The rate PID, torque = K (P e + I int e - D dOmega/dt) with K = 1 (parallel
  form), is PX4's; its output is PX4's normalised torque, scaled here to N m by the airframe's
  unit torque (docs/references.md C1.2: 2 l T_max for roll/pitch, 4 (k_D/k_T) T_max for yaw,
  T_max = k_T w_max^2). Rate integrals are clamped to MC_RR_INT_LIM / MC_YR_INT_LIM.

Gains: PX4's defaults, except where gains.toml says otherwise and why.
"""

from __future__ import annotations

import math

from flightcore.control.attitude_target import AttitudeSetpoint, thrust_and_attitude
from flightcore.control.base import ControlOutput, ScheduledController
from flightcore.control.gains import (
    CascadeLimits,
    GainError,
    GainSet,
    HoverThrustConfig,
    PidGains,
    default_gains,
)
from flightcore.jit import kernel
from flightcore.mixer import max_torques_nm
from flightcore.params import VehicleParams
from flightcore.rotations import wrap_angle
from flightcore.types import Reference, Vec3, VehicleState

_VEL_D_CUTOFF_HZ = 5.0  # PX4 MPC_VELD_LP
_RATE_D_CUTOFF_HZ = 30.0  # PX4 IMU_DGYRO_CUTOFF default


@kernel
def _clamp(x: float, lim: float) -> float:
    return lim if x > lim else (-lim if x < -lim else x)


@kernel
def pid_velocity_setpoint(
    xy_p: float,
    z_p: float,
    xy_vel_max: float,
    z_vel_max_dn: float,
    z_vel_max_up: float,
    ex: float,
    ey: float,
    ez: float,
    rvx: float,
    rvy: float,
    rvz: float,
) -> tuple[float, float, float]:
    """v_sp = P (p_d - p) + v_d, horizontal norm <= MPC_XY_VEL_MAX, vertical in
    [-MPC_Z_VEL_MAX_DN, MPC_Z_VEL_MAX_UP] (module docstring)."""
    vx = xy_p * ex + rvx
    vy = xy_p * ey + rvy
    vz = z_p * ez + rvz
    h = math.sqrt(vx * vx + vy * vy)
    if h > xy_vel_max:
        vx, vy = vx * xy_vel_max / h, vy * xy_vel_max / h
    vz = min(max(vz, -z_vel_max_dn), z_vel_max_up)
    return vx, vy, vz


@kernel
def derivative_lowpass(prev: float, value: float, prev_value: float, dt_s: float, cutoff_hz: float) -> float:
    """One step of the difference quotient through a first-order low-pass at cutoff_hz."""
    a = dt_s / (dt_s + 1.0 / (2.0 * math.pi * cutoff_hz))
    return prev + a * ((value - prev_value) / dt_s - prev)


@kernel
def pid_axis(
    kp: float,
    ki: float,
    kd: float,
    e: float,
    integral: float,
    sat: float,
    int_lim: float,
    d_meas: float,
    dt_s: float,
) -> tuple[float, float]:
    """(new integral, P e + I - D d_meas) of one PID axis; the integral is clamped to
    +-int_lim and frozen while the axis is saturated the way e pushes (u rises with e)."""
    if sat == 0.0 or sat * e < 0.0:
        integral = _clamp(integral + ki * e * dt_s, int_lim)
    return integral, kp * e + integral - kd * d_meas


@kernel
def pid_rate_setpoint(
    roll_p: float,
    pitch_p: float,
    yaw_p: float,
    e_phi: float,
    e_th: float,
    e_psi: float,
    yaw_rate_ff: float,
    phi: float,
    th: float,
    max_p: float,
    max_q: float,
    max_r: float,
) -> tuple[float, float, float]:
    """The attitude P loop: Euler-rate set-point (+ yaw-rate feed-forward) mapped to body
    rates by eq. 3.3's T^-1, clipped to MC_*RATE_MAX (rad/s)."""
    dphi = roll_p * e_phi
    dth = pitch_p * e_th
    dpsi = yaw_p * e_psi + yaw_rate_ff
    sp, cp = math.sin(phi), math.cos(phi)
    st, ct = math.sin(th), math.cos(th)
    return (
        _clamp(dphi - st * dpsi, max_p),
        _clamp(cp * dth + sp * ct * dpsi, max_q),
        _clamp(-sp * dth + cp * ct * dpsi, max_r),
    )


class CascadePid(ScheduledController):
    """PX4-style cascade for one vehicle (its nominal `params`); same interface as the SMCs."""

    gain_names: tuple[str, ...] = ()

    def __init__(
        self,
        params: VehicleParams,
        *,
        gains: GainSet | None = None,
        pid_gains: PidGains | None = None,
        outer_rate_hz: float | None = None,
        inner_rate_hz: float | None = None,
        limits: CascadeLimits | None = None,
        hover_thrust: HoverThrustConfig | bool | None = None,
        name: str = "pid",
    ) -> None:
        gs = gains if gains is not None else default_gains()
        self.name = name
        self.gains = pid_gains if pid_gains is not None else gs.pid
        self.limits = limits if limits is not None else gs.limits
        p = params
        self._m = p.mass_kg
        self._g = p.gravity_m_s2
        t_max = p.k_thrust_n_s2 * p.omega_max_rad_s**2  # one rotor's largest thrust
        self._roll_unit_nm = 2.0 * p.arm_length_m * t_max
        self._yaw_unit_nm = 4.0 * (p.k_drag_nm_s2 / p.k_thrust_n_s2) * t_max
        lim = self.limits
        self._u1_min = lim.thrust_min_frac * 4.0 * t_max
        self._u1_max = lim.thrust_max_frac * 4.0 * t_max
        if self._u1_max <= self._m * self._g:
            raise GainError(f"limits: thrust_max_frac {lim.thrust_max_frac} cannot hover")
        tilt_deg = min(lim.tilt_max_deg, self.gains.mpc_tiltmax_air_deg)
        self._tan_tilt = math.tan(math.radians(tilt_deg))
        self._tau_rp_max, self._tau_y_max = max_torques_nm(p)
        super().__init__(params, gs, outer_rate_hz, inner_rate_hz, hover_thrust)

    def _warm_laws(self) -> None:
        pid_velocity_setpoint(1.0, 1.0, 1.0, 1.0, 1.0, 0.1, 0.1, 0.1, 0.0, 0.0, 0.0)
        derivative_lowpass(0.0, 0.1, 0.0, 0.01, 5.0)
        pid_axis(1.0, 1.0, 1.0, 0.1, 0.0, 0.0, 1.0, 0.0, 0.01)
        pid_rate_setpoint(1.0, 1.0, 1.0, 0.1, 0.1, 0.1, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0)
        _clamp(0.5, 1.0)

    def _reset_laws(self) -> None:
        self._vel_int = [0.0, 0.0, 0.0]
        self._acc_meas = [0.0, 0.0, 0.0]
        self._v_prev: tuple[float, float, float] | None = None
        self._sat = [0.0] * 6
        self._rate_int = [0.0, 0.0, 0.0]
        self._rate_d = [0.0, 0.0, 0.0]
        self._rate_prev: tuple[float, float, float] | None = None
        self._mass = self.params.mass_kg
        self._u1 = self._mass * self._g
        self._att_sp = (0.0, 0.0, 0.0)
        self._virtual = (0.0, 0.0, 0.0)
        self._err = [0.0] * 6

    # -- position P + velocity PID (PX4 PositionControl) -----------------------------------
    def _outer(self, ref: Reference, state: VehicleState, dt_s: float) -> None:
        g = self.gains
        p, v = state.position_m, state.velocity_m_s
        rp, rv, ra = ref.position_m, ref.velocity_m_s, ref.acceleration_m_s2
        ex, ey, ez = rp[0] - p[0], rp[1] - p[1], rp[2] - p[2]
        vx, vy, vz = pid_velocity_setpoint(
            g.mpc_xy_p, g.mpc_z_p, g.mpc_xy_vel_max, g.mpc_z_vel_max_dn, g.mpc_z_vel_max_up, ex, ey, ez, *rv
        )
        # measured acceleration: velocity difference through PX4's 5 Hz low-pass (MPC_VELD_LP)
        am = self._acc_meas
        if self._v_prev is not None:
            vp = self._v_prev
            for i in range(3):
                am[i] = derivative_lowpass(am[i], v[i], vp[i], dt_s, _VEL_D_CUTOFF_HZ)
        self._v_prev = v
        ev = (vx - v[0], vy - v[1], vz - v[2])
        gains_pid = ((g.mpc_xy_vel_p_acc, g.mpc_xy_vel_i_acc, g.mpc_xy_vel_d_acc),) * 2 + (
            (g.mpc_z_vel_p_acc, g.mpc_z_vel_i_acc, g.mpc_z_vel_d_acc),
        )
        acc = [0.0, 0.0, 0.0]
        vi, sat, glim = self._vel_int, self._sat, self._g
        for i in range(3):
            kp, ki, kd = gains_pid[i]
            # conditional integration: u rises with e here, so freeze when sat * e > 0
            vi[i], a_pid = pid_axis(kp, ki, kd, ev[i], vi[i], sat[i], glim, am[i], dt_s)
            acc[i] = a_pid + ra[i]
        m = self._mass = self._outer_mass_kg(state, dt_s)  # in-flight estimate, or nominal
        ux, uy, uz = m * acc[0], m * acc[1], m * acc[2]
        self._virtual = (ux, uy, uz)
        u1, phi_d, theta_d, sx, sy, sz = thrust_and_attitude(
            ux, uy, uz + m * self._g, state.euler_rad[2], self._u1_min, self._u1_max, self._tan_tilt
        )
        sat[0], sat[1], sat[2] = sx, sy, sz
        self._u1 = u1
        self._att_sp = (phi_d, theta_d, ref.yaw_rad)
        self._err[0], self._err[1], self._err[2] = -ex, -ey, -ez

    def _attitude_setpoint(self, ref: Reference) -> AttitudeSetpoint:
        return AttitudeSetpoint(self._u1, self._att_sp, ref.yaw_rate_rad_s)

    def _set_attitude_target(
        self, thrust_n: float, euler_rad: Vec3, euler_rate_rad_s: Vec3 | None, dt_s: float
    ) -> None:
        # Body rates arrive as the integrated attitude reference; the attitude P loop follows it
        # (PX4's rate loop would take them directly; this cascade has no separate entry there).
        self._u1 = thrust_n if thrust_n > 0.0 else 0.0
        self._att_sp = (euler_rad[0], euler_rad[1], euler_rad[2])

    # -- attitude P + rate PID (PX4 AttitudeControl + RateControl) -------------------------
    def _inner(self, ref: Reference, state: VehicleState, dt_s: float, t_s: float) -> ControlOutput:
        g = self.gains
        phi, th, psi = state.euler_rad
        phi_d, th_d, psi_d = self._att_sp
        e_phi, e_th, e_psi = phi_d - phi, th_d - th, wrap_angle(psi_d - psi)
        r_sp = pid_rate_setpoint(
            g.mc_roll_p,
            g.mc_pitch_p,
            g.mc_yaw_p,
            e_phi,
            e_th,
            e_psi,
            ref.yaw_rate_rad_s,
            phi,
            th,
            math.radians(g.mc_rollrate_max_deg_s),
            math.radians(g.mc_pitchrate_max_deg_s),
            math.radians(g.mc_yawrate_max_deg_s),
        )
        w = state.body_rate_rad_s
        rd = self._rate_d
        if self._rate_prev is not None:
            wp = self._rate_prev
            for i in range(3):
                rd[i] = derivative_lowpass(rd[i], w[i], wp[i], dt_s, _RATE_D_CUTOFF_HZ)
        self._rate_prev = w
        pid = (
            (g.mc_rollrate_p, g.mc_rollrate_i, g.mc_rollrate_d, g.mc_rr_int_lim, self._roll_unit_nm),
            (g.mc_pitchrate_p, g.mc_pitchrate_i, g.mc_pitchrate_d, g.mc_rr_int_lim, self._roll_unit_nm),
            (g.mc_yawrate_p, g.mc_yawrate_i, g.mc_yawrate_d, g.mc_yr_int_lim, self._yaw_unit_nm),
        )
        tau = [0.0, 0.0, 0.0]
        ri, sat = self._rate_int, self._sat
        for i in range(3):
            kp, ki, kd, ilim, unit = pid[i]
            ri[i], t_pid = pid_axis(kp, ki, kd, r_sp[i] - w[i], ri[i], sat[3 + i], ilim, rd[i], dt_s)
            tau[i] = unit * t_pid
        u2 = _clamp(tau[0], self._tau_rp_max)
        u3 = _clamp(tau[1], self._tau_rp_max)
        u4 = _clamp(tau[2], self._tau_y_max)
        s = [
            0.0 if u2 == tau[0] else math.copysign(1.0, tau[0]),
            0.0 if u3 == tau[1] else math.copysign(1.0, tau[1]),
            0.0 if u4 == tau[2] else math.copysign(1.0, tau[2]),
        ]
        u1 = self._u1
        mixer = self.mixer
        omega = mixer.inverse(u1, u2, u3, u4)
        if mixer.last_saturated:
            a1, a2, a3, a4 = mixer.last_achieved_u
            for i, (want, got) in enumerate(((u2, a2), (u3, a3), (u4, a4))):
                if abs(got - want) > 1e-9 + 1e-9 * abs(want):
                    s[i] = 1.0 if want > got else -1.0
            if a1 < u1 * (1.0 - 1e-9):
                sat[2] = 1.0
        sat[3], sat[4], sat[5] = s
        err = self._err
        err[3], err[4], err[5] = -e_phi, -e_th, -e_psi
        return ControlOutput(
            t_s, (u1, u2, u3, u4), omega, self._att_sp, self._virtual, (), tuple(err), mass_kg=self._mass
        )
