"""The SMC / STSMC / fuzzy-STSMC cascade as one compiled tick, for the compiled flight.

`cascade_tick` is `ScheduledController.update` of a `CascadeController` (or a
`FuzzyStsmcController` with its `FuzzyGainSchedule`) over float64 arrays instead of attributes:
the same schedule (`loop_dt`, `loop_advance`), the same non-finite guards, the same outer loop
(mass estimate `hover_thrust_step`, the axis laws `stsmc_law` / `smc_law`, `thrust_and_attitude`,
`filtered_derivative`) and inner loop (the attitude laws, torque clamps, `mixer_inverse` and its
anti-windup), calling the very kernels the classes call. `pack` copies a controller's state into
the arrays (after its `reset`), `unpack` copies the state after a flight back into it, so the
object is where the per-tick path would have left it.

Faults are not flown here: a tick that would hold the last output (a non-finite input or output,
a schedule giving kd <= 0) returns FAULT, and the caller flies the flight again on the per-tick
path, which knows how to hold, flag and count (flightcore.loop.simulate).

Arrays (index constants below): `cp` the controller's constants, `cs` its scalar state, `ax`
(6 axes x A_N) the per-axis state, `axp` (6 x X_N) per-axis constants, the fuzzy tables (pid
|e| -> Kp, Ki, Kd and st |S| -> k1, k2, one row per axis, padded to the longest, with their
lengths), and `out` the output of the last inner tick (O_* layout, gains of `gain_names`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from flightcore.control.attitude_target import thrust_and_attitude
from flightcore.control.base import ControlOutput, loop_advance, loop_dt
from flightcore.control.cascade import CascadeController, filtered_derivative
from flightcore.control.gains import AXES, SmcAxisGains, StsmcAxisGains
from flightcore.control.hover_thrust import hover_thrust_step
from flightcore.control.pid import (
    _RATE_D_CUTOFF_HZ,
    _VEL_D_CUTOFF_HZ,
    CascadePid,
    derivative_lowpass,
    pid_axis,
    pid_rate_setpoint,
    pid_velocity_setpoint,
)
from flightcore.control.pid import _clamp as pid_clamp
from flightcore.control.smc import smc_law
from flightcore.control.stsmc import stsmc_law
from flightcore.fuzzy.fast import table_lerp2, table_lerp3
from flightcore.jit import kernel
from flightcore.mixer import mixer_inverse


@kernel
def _wrap(a_rad: float) -> float:
    """`flightcore.rotations.wrap_angle` with np.fmod (numba has no math.fmod; both are C's
    exact fmod: equal results, tests/speed/test_kernels.py checks it)."""
    w = np.fmod(a_rad + math.pi, 2.0 * math.pi)
    if w <= 0.0:
        w += 2.0 * math.pi
    return float(w - math.pi)


_EPS_T = 1e-9  # base._EPS_T: tolerance when deciding whether a loop is due

HELD, NEW, FAULT = 0, 1, -1  # cascade_tick's answers

# cp: constants
(
    P_LAW,  # 0 smc, 1 stsmc
    P_FUZZY,
    P_HTE,  # in-flight mass estimate on
    P_OUTER_HZ,
    P_INNER_HZ,
    P_MASS,
    P_G,
    P_KT,
    P_U1MIN,
    P_U1MAX,
    P_TANTILT,
    P_TAU_RP,
    P_TAU_Y,
    P_ATT_TAU,
    P_RMAX,
    P_AMAX,
    P_A1,
    P_A3,
    P_A5,
    P_JX,
    P_JY,
    P_IXX,
    P_IYY,
    P_IZZ,
    P_INV_T,
    P_INV_RP,
    P_INV_Y,
    P_SMIN,
    P_SMAX,
    P_WMIN,
    P_WMAX,
    P_MKT,
    P_CRP,
    P_MKD,
    P_ALLOW_INC,
    P_YAW_RES,
    P_H_TAU,
    P_H_G,
    P_H_MINTHR,
    P_H_WALK,
    P_H_NOISE,
    P_H_CLIP,
    P_H_TLO,
    P_H_THI,
    P_KIND,  # 0 the SMC/STSMC cascade, 1 the PID cascade
    # the PID cascade's gains (flightcore.control.pid, PX4's names)
    K_XY_P,
    K_Z_P,
    K_XY_VMAX,
    K_Z_VDN,
    K_Z_VUP,
    K_XYV_P,
    K_XYV_I,
    K_XYV_D,
    K_ZV_P,
    K_ZV_I,
    K_ZV_D,
    K_ROLL_P,
    K_PITCH_P,
    K_YAW_P,
    K_RR_P,
    K_RR_I,
    K_RR_D,
    K_PR_P,
    K_PR_I,
    K_PR_D,
    K_YR_P,
    K_YR_I,
    K_YR_D,
    K_RR_LIM,
    K_YR_LIM,
    K_ROLL_UNIT,
    K_YAW_UNIT,
    K_RMAX_P,
    K_RMAX_Q,
    K_RMAX_R,
    P_N,
) = range(76)
# cs: scalar state
(
    S_NEXT_OUTER,
    S_NEXT_INNER,
    S_LAST_OUTER,  # NaN: none yet
    S_LAST_INNER,
    S_LAST_THRUST,
    S_THETA,
    S_VAR,
    S_VZF,
    S_FILTERING,
    S_TZF,
    S_WARM,
    S_UPDATES,
    S_REJECTED,
    S_M,
    S_MG,
    S_VIRT_X,
    S_VIRT_Y,
    S_VIRT_Z,
    S_U1,
    S_PHI_D,
    S_THETA_D,
    S_ATT_VALID,
    S_ATT_PP,
    S_ATT_TP,
    S_PHI_RATE,
    S_PHI_ACC,
    S_TH_RATE,
    S_TH_ACC,
    # the PID cascade's state: velocity integrals, measured acceleration, previous velocity,
    # rate integrals, filtered rate derivative, previous body rates, attitude set-point, errors
    Q_VI,
    Q_VI1,
    Q_VI2,
    Q_AM,
    Q_AM1,
    Q_AM2,
    Q_VP,
    Q_VP1,
    Q_VP2,
    Q_VP_VALID,
    Q_RI,
    Q_RI1,
    Q_RI2,
    Q_RD,
    Q_RD1,
    Q_RD2,
    Q_RP,
    Q_RP1,
    Q_RP2,
    Q_RP_VALID,
    Q_ATT,
    Q_ATT1,
    Q_ATT2,
    Q_ERR,
    Q_ERR1,
    Q_ERR2,
    Q_ERR3,
    Q_ERR4,
    Q_ERR5,
    S_N,
) = range(58)
# ax: per-axis state; A_G0.. the gains in force (stsmc kp ki kd k1 k2; smc kp ki kd k bl)
A_INT, A_NU, A_LAST_S, A_SAT, A_ELP, A_ELP_VALID, A_SLP, A_G0, A_N = 0, 1, 2, 3, 4, 5, 6, 7, 12
# axp: per-axis constants; X_B0.. the base gains (same order as A_G0..)
X_INT_LIM, X_NU_LIM, X_ALPHA, X_B0, X_N = 0, 1, 2, 3, 8
# out: the output of the last inner tick
O_U, O_W, O_DES, O_VIRT, O_MASS, O_SLIDE, O_GAINS = 0, 4, 8, 11, 14, 15, 21
_FIELDS = {"stsmc": ("kp", "ki", "kd", "k1", "k2"), "smc": ("kp", "ki", "kd", "k", "boundary_layer")}


@kernel
def _axis_u(
    i: int,
    e: float,
    e_dot: float,
    acc_ref: float,
    drift: float,
    inertia: float,
    dt_s: float,
    cp: np.ndarray,
    ax: np.ndarray,
    axp: np.ndarray,
    pid_grid: np.ndarray,
    pid_cols: np.ndarray,
    pid_len: np.ndarray,
    st_grid: np.ndarray,
    st_cols: np.ndarray,
    st_len: np.ndarray,
) -> tuple[float, bool]:
    """(u, ok) of axis i: its gains (fixed, or the fuzzy schedule's from |LP(e)| and |LP(S)|:
    FuzzyStsmcController._axis_gains) and its law. ok False: the schedule gave kd <= 0."""
    a = ax[i]
    if cp[P_FUZZY] != 0.0:
        s = a[A_G0] * e + a[A_G0 + 1] * a[A_INT] + a[A_G0 + 2] * e_dot  # StsmcAxis.surface_preview
        if a[A_ELP_VALID] == 0.0:
            e_lp, s_lp = e, s
            a[A_ELP_VALID] = 1.0
        else:
            alpha = axp[i, X_ALPHA]
            e_lp = a[A_ELP] + alpha * (e - a[A_ELP])
            s_lp = a[A_SLP] + alpha * (s - a[A_SLP])
        a[A_ELP], a[A_SLP] = e_lp, s_lp
        n = pid_len[i]
        kp, ki, kd = table_lerp3(
            abs(e_lp), pid_grid[i, :n], pid_cols[i, 0, :n], pid_cols[i, 1, :n], pid_cols[i, 2, :n]
        )
        n = st_len[i]
        k1, k2 = table_lerp2(abs(s_lp), st_grid[i, :n], st_cols[i, 0, :n], st_cols[i, 1, :n])
        if not kd > 0.0:  # docs/thesis.md slip 4: every law divides by Kd
            return 0.0, False
        a[A_G0], a[A_G0 + 1], a[A_G0 + 2], a[A_G0 + 3], a[A_G0 + 4] = kp, ki, kd, k1, k2
    if cp[P_LAW] == 1.0:
        u, s, integral, nu = stsmc_law(
            a[A_G0],
            a[A_G0 + 1],
            a[A_G0 + 2],
            a[A_G0 + 3],
            a[A_G0 + 4],
            e,
            e_dot,
            acc_ref,
            drift,
            inertia,
            dt_s,
            a[A_SAT],
            a[A_INT],
            axp[i, X_INT_LIM],
            a[A_NU],
            axp[i, X_NU_LIM],
        )
        a[A_NU] = nu
    else:
        u, s, integral = smc_law(
            a[A_G0],
            a[A_G0 + 1],
            a[A_G0 + 2],
            a[A_G0 + 3],
            a[A_G0 + 4],
            e,
            e_dot,
            acc_ref,
            drift,
            inertia,
            dt_s,
            a[A_SAT],
            a[A_INT],
            axp[i, X_INT_LIM],
        )
    a[A_INT], a[A_LAST_S] = integral, s
    return u, True


@kernel
def _track_attitude_reference(
    cp: np.ndarray, cs: np.ndarray, phi_d: float, theta_d: float, dt_s: float
) -> None:
    """CascadeController._track_attitude_reference."""
    tau = cp[P_ATT_TAU]
    if tau > 0.0:
        if cs[S_ATT_VALID] != 0.0:
            rmax, amax = cp[P_RMAX], cp[P_AMAX]
            cs[S_PHI_RATE], cs[S_PHI_ACC] = filtered_derivative(
                phi_d, cs[S_ATT_PP], cs[S_PHI_RATE], cs[S_PHI_ACC], dt_s, tau, rmax, amax
            )
            cs[S_TH_RATE], cs[S_TH_ACC] = filtered_derivative(
                theta_d, cs[S_ATT_TP], cs[S_TH_RATE], cs[S_TH_ACC], dt_s, tau, rmax, amax
            )
        cs[S_ATT_VALID], cs[S_ATT_PP], cs[S_ATT_TP] = 1.0, phi_d, theta_d
    cs[S_PHI_D], cs[S_THETA_D] = phi_d, theta_d


@kernel
def _nonfinite(t_s: float, st: np.ndarray, ref: np.ndarray) -> bool:
    """base._nonfinite_input: one sum per group (NaN and +-inf survive addition)."""
    s = 0.0
    for k in range(15):
        s += st[k]
    s += t_s
    if s - s != 0.0:
        return True
    if (st[15] + st[16] + st[17] + st[18]) - (st[15] + st[16] + st[17] + st[18]) != 0.0:
        return True
    s = 0.0
    for k in range(9):
        s += ref[k]
    s += ref[12] + ref[13] + ref[14]
    return bool(s - s != 0.0)


@kernel
def _outer_mass(cp: np.ndarray, cs: np.ndarray, st: np.ndarray, dt: float) -> float:
    """ScheduledController._outer_mass_kg (in the air): the mass estimate advanced one outer
    tick, or the nominal mass."""
    if cp[P_HTE] != 0.0:
        w2 = st[15] * st[15] + st[16] * st[16] + st[17] * st[17] + st[18] * st[18]
        u1 = cp[P_KT] * w2 if w2 > 0.0 else cs[S_LAST_THRUST]
        theta, var, vz_f, filtering, tz_f, warm, what = hover_thrust_step(
            cs[S_THETA],
            cs[S_VAR],
            cs[S_VZF],
            cs[S_FILTERING] != 0.0,
            cs[S_TZF],
            cs[S_WARM],
            st[5],
            u1 * math.cos(st[6]) * math.cos(st[7]),
            dt,
            cp[P_H_TAU],
            cp[P_H_G],
            cp[P_H_MINTHR],
            cp[P_H_WALK],
            cp[P_H_NOISE],
            cp[P_H_CLIP],
            cp[P_H_TLO],
            cp[P_H_THI],
        )
        if what == 1:
            cs[S_REJECTED] += 1.0
        else:
            cs[S_THETA], cs[S_VAR], cs[S_TZF], cs[S_WARM] = theta, var, tz_f, warm
            cs[S_VZF], cs[S_FILTERING] = vz_f, 1.0 if filtering else 0.0
            if what == 0:
                cs[S_UPDATES] += 1.0
        m = 1.0 / cs[S_THETA]
    else:
        m = cp[P_MASS]
    return float(m)


@kernel
def _mix(
    cp: np.ndarray, u1: float, u2: float, u3: float, u4: float
) -> tuple[float, float, float, float, bool, bool, float, float, float, float]:
    """`mixer_inverse` with the controller's packed mixer constants (Mixer.inverse)."""
    return mixer_inverse(
        u1,
        u2,
        u3,
        u4,
        cp[P_INV_T],
        cp[P_INV_RP],
        cp[P_INV_Y],
        cp[P_SMIN],
        cp[P_SMAX],
        cp[P_WMIN],
        cp[P_WMAX],
        cp[P_MKT],
        cp[P_CRP],
        cp[P_MKD],
        cp[P_ALLOW_INC] != 0.0,
        cp[P_YAW_RES],
    )


@kernel
def _finish_inner(
    t_s: float,
    cp: np.ndarray,
    cs: np.ndarray,
    out: np.ndarray,
    u1: float,
    u2: float,
    u3: float,
    u4: float,
    w1: float,
    w2: float,
    w3: float,
    w4: float,
    phi_d: float,
    theta_d: float,
    psi_d: float,
) -> bool:
    """The end of an inner tick shared by both cascades (ScheduledController.update): False
    for a non-finite output (held: a fault), else the inner schedule advanced and the output
    written (the caller adds its sliding/gain columns)."""
    s = u1 + u2 + u3 + u4 + w1 + w2 + w3 + w4
    if s - s != 0.0:
        return False
    cs[S_LAST_INNER] = t_s
    cs[S_NEXT_INNER] = loop_advance(cs[S_NEXT_INNER], t_s, cp[P_INNER_HZ])
    out[O_U], out[O_U + 1], out[O_U + 2], out[O_U + 3] = u1, u2, u3, u4
    out[O_W], out[O_W + 1], out[O_W + 2], out[O_W + 3] = w1, w2, w3, w4
    out[O_DES], out[O_DES + 1], out[O_DES + 2] = phi_d, theta_d, psi_d
    out[O_VIRT], out[O_VIRT + 1], out[O_VIRT + 2] = cs[S_VIRT_X], cs[S_VIRT_Y], cs[S_VIRT_Z]
    out[O_MASS] = cs[S_M]
    return True


@kernel
def cascade_tick(
    t_s: float,
    st: np.ndarray,
    ref: np.ndarray,
    cp: np.ndarray,
    cs: np.ndarray,
    ax: np.ndarray,
    axp: np.ndarray,
    pid_grid: np.ndarray,
    pid_cols: np.ndarray,
    pid_len: np.ndarray,
    st_grid: np.ndarray,
    st_cols: np.ndarray,
    st_len: np.ndarray,
    out: np.ndarray,
) -> int:
    """One `update(ref, state, t_s)` of the cascade: HELD (no new output), NEW (`out` holds
    it) or FAULT (the per-tick path would hold and flag: module docstring).

    st: the state (position 3, velocity 3, Euler 3, Euler rates 3, body rates 3, rotors 4);
    ref: the reference (`flightcore.trajectory` sample order: position, velocity,
    acceleration, jerk, yaw, yaw rate, yaw acceleration)."""
    due_outer = t_s + _EPS_T >= cs[S_NEXT_OUTER]
    due_inner = t_s + _EPS_T >= cs[S_NEXT_INNER]
    if not (due_outer or due_inner):
        return HELD
    if _nonfinite(t_s, st, ref):
        return FAULT
    if due_outer:
        dt = loop_dt(t_s, cs[S_LAST_OUTER], cp[P_OUTER_HZ])
        # -- outer loop: position -> U1, phi_d, theta_d (CascadeController._outer)
        m = _outer_mass(cp, cs, st, dt)
        mg = m * cp[P_G]
        cs[S_M], cs[S_MG] = m, mg
        ex, ey, ez = st[0] - ref[0], st[1] - ref[1], st[2] - ref[2]  # eq. 4.8, 4.25, 4.42
        evx, evy, evz = st[3] - ref[3], st[4] - ref[4], st[5] - ref[5]  # eq. 4.9, 4.26, 4.43
        ux, ok = _axis_u(
            0, ex, evx, ref[6], 0.0, m, dt, cp, ax, axp, pid_grid, pid_cols, pid_len, st_grid, st_cols, st_len
        )
        if not ok:
            return FAULT
        uy, ok = _axis_u(
            1, ey, evy, ref[7], 0.0, m, dt, cp, ax, axp, pid_grid, pid_cols, pid_len, st_grid, st_cols, st_len
        )
        if not ok:
            return FAULT
        uz, ok = _axis_u(
            2, ez, evz, ref[8], 0.0, m, dt, cp, ax, axp, pid_grid, pid_cols, pid_len, st_grid, st_cols, st_len
        )
        if not ok:
            return FAULT
        cs[S_VIRT_X], cs[S_VIRT_Y], cs[S_VIRT_Z] = ux, uy, uz
        u1, phi_d, theta_d, sx, sy, sz = thrust_and_attitude(
            ux, uy, uz + mg, st[8], cp[P_U1MIN], cp[P_U1MAX], cp[P_TANTILT]
        )
        ax[0, A_SAT], ax[1, A_SAT], ax[2, A_SAT] = sx, sy, sz
        cs[S_U1] = u1
        _track_attitude_reference(cp, cs, phi_d, theta_d, dt)
        cs[S_LAST_OUTER] = t_s
        cs[S_NEXT_OUTER] = loop_advance(cs[S_NEXT_OUTER], t_s, cp[P_OUTER_HZ])
    if not due_inner:
        return HELD
    dt = loop_dt(t_s, cs[S_LAST_INNER], cp[P_INNER_HZ])
    # -- inner loop: attitude -> U2, U3, U4 -> mixer (CascadeController._inner)
    phi, th, psi = st[6], st[7], st[8]
    dphi, dth, dpsi = st[9], st[10], st[11]
    wr = -st[15] + st[16] - st[17] + st[18]  # eq. 3.33/3.34, as the plants use it
    phi_d, theta_d, psi_d = cs[S_PHI_D], cs[S_THETA_D], ref[12]
    e_phi = phi - phi_d  # eq. 4.59
    e_th = th - theta_d  # eq. 4.76
    e_psi = _wrap(psi - psi_d)  # eq. 4.93, the short way round
    ed_phi = dphi - cs[S_PHI_RATE]  # eq. 4.60
    ed_th = dth - cs[S_TH_RATE]  # eq. 4.77
    ed_psi = dpsi - ref[13]  # eq. 4.94
    f_phi = cp[P_A1] * dth * dpsi + cp[P_JX] * wr * dth  # eq. 4.58
    f_th = cp[P_A3] * dphi * dpsi - cp[P_JY] * wr * dphi  # eq. 4.75
    f_psi = cp[P_A5] * dphi * dth  # eq. 4.92
    u2, ok = _axis_u(
        3,
        e_phi,
        ed_phi,
        cs[S_PHI_ACC],
        f_phi,
        cp[P_IXX],
        dt,
        cp,
        ax,
        axp,
        pid_grid,
        pid_cols,
        pid_len,
        st_grid,
        st_cols,
        st_len,
    )
    if not ok:
        return FAULT
    u3, ok = _axis_u(
        4,
        e_th,
        ed_th,
        cs[S_TH_ACC],
        f_th,
        cp[P_IYY],
        dt,
        cp,
        ax,
        axp,
        pid_grid,
        pid_cols,
        pid_len,
        st_grid,
        st_cols,
        st_len,
    )
    if not ok:
        return FAULT
    u4, ok = _axis_u(
        5,
        e_psi,
        ed_psi,
        ref[14],
        f_psi,
        cp[P_IZZ],
        dt,
        cp,
        ax,
        axp,
        pid_grid,
        pid_cols,
        pid_len,
        st_grid,
        st_cols,
        st_len,
    )
    if not ok:
        return FAULT
    rp, ry = cp[P_TAU_RP], cp[P_TAU_Y]
    s2 = s3 = s4 = 0.0
    if u2 > rp or u2 < -rp:
        u2, s2 = (rp, 1.0) if u2 > 0.0 else (-rp, -1.0)
    if u3 > rp or u3 < -rp:
        u3, s3 = (rp, 1.0) if u3 > 0.0 else (-rp, -1.0)
    if u4 > ry or u4 < -ry:
        u4, s4 = (ry, 1.0) if u4 > 0.0 else (-ry, -1.0)
    u1 = cs[S_U1]
    w1, w2_, w3, w4, saturated, invalid, a1, a2, a3, a4 = _mix(cp, u1, u2, u3, u4)
    if saturated:  # what the rotors could not deliver, for anti-windup
        tol = 1e-9
        if a1 < u1 - tol * u1:
            ax[2, A_SAT] = 1.0
        if abs(a2 - u2) > tol + tol * abs(u2):
            s2 = 1.0 if u2 > a2 else -1.0
        if abs(a3 - u3) > tol + tol * abs(u3):
            s3 = 1.0 if u3 > a3 else -1.0
        if abs(a4 - u4) > tol + tol * abs(u4):
            s4 = 1.0 if u4 > a4 else -1.0
    ax[3, A_SAT], ax[4, A_SAT], ax[5, A_SAT] = s2, s3, s4
    if not _finish_inner(t_s, cp, cs, out, u1, u2, u3, u4, w1, w2_, w3, w4, phi_d, theta_d, psi_d):
        return FAULT
    nf = 5 if cp[P_LAW] == 1.0 else 4  # the logged gains: stsmc kp..k2, smc kp..k
    for i in range(6):
        out[O_SLIDE + i] = ax[i, A_LAST_S]
        for j in range(nf):
            out[O_GAINS + nf * i + j] = ax[i, A_G0 + j]
    cs[S_LAST_THRUST] = u1
    return NEW


@kernel
def pid_tick(
    t_s: float,
    st: np.ndarray,
    ref: np.ndarray,
    cp: np.ndarray,
    cs: np.ndarray,
    ax: np.ndarray,
    out: np.ndarray,
) -> int:
    """`cascade_tick` for the PID cascade (flightcore.control.pid.CascadePid: _outer, _inner)."""
    due_outer = t_s + _EPS_T >= cs[S_NEXT_OUTER]
    due_inner = t_s + _EPS_T >= cs[S_NEXT_INNER]
    if not (due_outer or due_inner):
        return HELD
    if _nonfinite(t_s, st, ref):
        return FAULT
    g = cp[P_G]
    if due_outer:
        dt = loop_dt(t_s, cs[S_LAST_OUTER], cp[P_OUTER_HZ])
        # -- position P + velocity PID (CascadePid._outer)
        ex, ey, ez = ref[0] - st[0], ref[1] - st[1], ref[2] - st[2]
        vx, vy, vz = pid_velocity_setpoint(
            cp[K_XY_P], cp[K_Z_P], cp[K_XY_VMAX], cp[K_Z_VDN], cp[K_Z_VUP], ex, ey, ez, ref[3], ref[4], ref[5]
        )
        if cs[Q_VP_VALID] != 0.0:  # measured acceleration through PX4's 5 Hz low-pass
            for i in range(3):
                cs[Q_AM + i] = derivative_lowpass(cs[Q_AM + i], st[3 + i], cs[Q_VP + i], dt, _VEL_D_CUTOFF_HZ)
        cs[Q_VP], cs[Q_VP1], cs[Q_VP2], cs[Q_VP_VALID] = st[3], st[4], st[5], 1.0
        ev0, ev1, ev2 = vx - st[3], vy - st[4], vz - st[5]
        cs[Q_VI], a0 = pid_axis(
            cp[K_XYV_P], cp[K_XYV_I], cp[K_XYV_D], ev0, cs[Q_VI], ax[0, A_SAT], g, cs[Q_AM], dt
        )
        cs[Q_VI1], a1 = pid_axis(
            cp[K_XYV_P], cp[K_XYV_I], cp[K_XYV_D], ev1, cs[Q_VI1], ax[1, A_SAT], g, cs[Q_AM1], dt
        )
        cs[Q_VI2], a2 = pid_axis(
            cp[K_ZV_P], cp[K_ZV_I], cp[K_ZV_D], ev2, cs[Q_VI2], ax[2, A_SAT], g, cs[Q_AM2], dt
        )
        acc0, acc1, acc2 = a0 + ref[6], a1 + ref[7], a2 + ref[8]
        m = _outer_mass(cp, cs, st, dt)  # in-flight estimate, or nominal
        cs[S_M] = m
        ux, uy, uz = m * acc0, m * acc1, m * acc2
        cs[S_VIRT_X], cs[S_VIRT_Y], cs[S_VIRT_Z] = ux, uy, uz
        u1, phi_d, theta_d, sx, sy, sz = thrust_and_attitude(
            ux, uy, uz + m * g, st[8], cp[P_U1MIN], cp[P_U1MAX], cp[P_TANTILT]
        )
        ax[0, A_SAT], ax[1, A_SAT], ax[2, A_SAT] = sx, sy, sz
        cs[S_U1] = u1
        cs[Q_ATT], cs[Q_ATT1], cs[Q_ATT2] = phi_d, theta_d, ref[12]
        cs[Q_ERR], cs[Q_ERR1], cs[Q_ERR2] = -ex, -ey, -ez
        cs[S_LAST_OUTER] = t_s
        cs[S_NEXT_OUTER] = loop_advance(cs[S_NEXT_OUTER], t_s, cp[P_OUTER_HZ])
    if not due_inner:
        return HELD
    dt = loop_dt(t_s, cs[S_LAST_INNER], cp[P_INNER_HZ])
    # -- attitude P + rate PID (CascadePid._inner)
    phi, th, psi = st[6], st[7], st[8]
    phi_d, th_d, psi_d = cs[Q_ATT], cs[Q_ATT1], cs[Q_ATT2]
    e_phi, e_th, e_psi = phi_d - phi, th_d - th, _wrap(psi_d - psi)
    r0, r1, r2 = pid_rate_setpoint(
        cp[K_ROLL_P],
        cp[K_PITCH_P],
        cp[K_YAW_P],
        e_phi,
        e_th,
        e_psi,
        ref[13],
        phi,
        th,
        cp[K_RMAX_P],
        cp[K_RMAX_Q],
        cp[K_RMAX_R],
    )
    if cs[Q_RP_VALID] != 0.0:
        for i in range(3):
            cs[Q_RD + i] = derivative_lowpass(cs[Q_RD + i], st[12 + i], cs[Q_RP + i], dt, _RATE_D_CUTOFF_HZ)
    cs[Q_RP], cs[Q_RP1], cs[Q_RP2], cs[Q_RP_VALID] = st[12], st[13], st[14], 1.0
    cs[Q_RI], t0 = pid_axis(
        cp[K_RR_P], cp[K_RR_I], cp[K_RR_D], r0 - st[12], cs[Q_RI], ax[3, A_SAT], cp[K_RR_LIM], cs[Q_RD], dt
    )
    cs[Q_RI1], t1 = pid_axis(
        cp[K_PR_P], cp[K_PR_I], cp[K_PR_D], r1 - st[13], cs[Q_RI1], ax[4, A_SAT], cp[K_RR_LIM], cs[Q_RD1], dt
    )
    cs[Q_RI2], t2 = pid_axis(
        cp[K_YR_P], cp[K_YR_I], cp[K_YR_D], r2 - st[14], cs[Q_RI2], ax[5, A_SAT], cp[K_YR_LIM], cs[Q_RD2], dt
    )
    tau0, tau1, tau2 = cp[K_ROLL_UNIT] * t0, cp[K_ROLL_UNIT] * t1, cp[K_YAW_UNIT] * t2
    u2 = pid_clamp(tau0, cp[P_TAU_RP])
    u3 = pid_clamp(tau1, cp[P_TAU_RP])
    u4 = pid_clamp(tau2, cp[P_TAU_Y])
    s2 = 0.0 if u2 == tau0 else math.copysign(1.0, tau0)
    s3 = 0.0 if u3 == tau1 else math.copysign(1.0, tau1)
    s4 = 0.0 if u4 == tau2 else math.copysign(1.0, tau2)
    u1 = cs[S_U1]
    w1, w2, w3, w4, saturated, invalid, a1, a2, a3, a4 = _mix(cp, u1, u2, u3, u4)
    if saturated:  # CascadePid's anti-windup from what the rotors could not deliver
        if abs(a2 - u2) > 1e-9 + 1e-9 * abs(u2):
            s2 = 1.0 if u2 > a2 else -1.0
        if abs(a3 - u3) > 1e-9 + 1e-9 * abs(u3):
            s3 = 1.0 if u3 > a3 else -1.0
        if abs(a4 - u4) > 1e-9 + 1e-9 * abs(u4):
            s4 = 1.0 if u4 > a4 else -1.0
        if a1 < u1 * (1.0 - 1e-9):
            ax[2, A_SAT] = 1.0
    ax[3, A_SAT], ax[4, A_SAT], ax[5, A_SAT] = s2, s3, s4
    cs[Q_ERR + 3], cs[Q_ERR + 4], cs[Q_ERR + 5] = -e_phi, -e_th, -e_psi
    if not _finish_inner(t_s, cp, cs, out, u1, u2, u3, u4, w1, w2, w3, w4, phi_d, th_d, psi_d):
        return FAULT
    for i in range(6):
        out[O_SLIDE + i] = cs[Q_ERR + i]
    cs[S_LAST_THRUST] = u1
    return NEW


@kernel
def controller_tick(
    t_s: float,
    st: np.ndarray,
    ref: np.ndarray,
    cp: np.ndarray,
    cs: np.ndarray,
    ax: np.ndarray,
    axp: np.ndarray,
    pid_grid: np.ndarray,
    pid_cols: np.ndarray,
    pid_len: np.ndarray,
    st_grid: np.ndarray,
    st_cols: np.ndarray,
    st_len: np.ndarray,
    out: np.ndarray,
) -> int:
    """`cascade_tick` or `pid_tick`, as the arrays' P_KIND says (what the flight loops call)."""
    if cp[P_KIND] == 1.0:
        return pid_tick(t_s, st, ref, cp, cs, ax, out)
    return cascade_tick(
        t_s, st, ref, cp, cs, ax, axp, pid_grid, pid_cols, pid_len, st_grid, st_cols, st_len, out
    )


@dataclass
class CascadeArrays:
    """A controller's state and constants as `cascade_tick` reads them (`pack`)."""

    cp: np.ndarray
    cs: np.ndarray
    ax: np.ndarray
    axp: np.ndarray
    pid_grid: np.ndarray
    pid_cols: np.ndarray
    pid_len: np.ndarray
    st_grid: np.ndarray
    st_cols: np.ndarray
    st_len: np.ndarray
    out: np.ndarray
    n_gains: int

    def args(self) -> tuple[np.ndarray, ...]:
        return (
            self.cp,
            self.cs,
            self.ax,
            self.axp,
            self.pid_grid,
            self.pid_cols,
            self.pid_len,
            self.st_grid,
            self.st_cols,
            self.st_len,
            self.out,
        )


def supports(controller: object) -> bool:
    """Whether `controller_tick` flies this controller: exactly a `CascadePid`, exactly a
    `CascadeController` without a gain schedule, or exactly a `FuzzyStsmcController` with
    exactly a `FuzzyGainSchedule` (any subclass, wrapper or other schedule may change what a
    tick does: per-tick path)."""
    from flightcore.fuzzy.controller import FuzzyStsmcController
    from flightcore.fuzzy.schedule import FuzzyGainSchedule

    t = type(controller)
    if t is CascadePid:
        return True
    if t is CascadeController:
        return controller.gain_schedule is None  # type: ignore[attr-defined]
    if t is FuzzyStsmcController:
        return type(controller.gain_schedule) is FuzzyGainSchedule  # type: ignore[attr-defined]
    return False


def _tables(schedule: Any, kind: str, width: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(grids, cols, lengths) of the fuzzy schedulers of `kind` ("pid" or "st"), one per axis
    (placeholders without a schedule)."""
    if schedule is None:
        return np.zeros((6, 2)), np.zeros((6, width, 2)), np.full(6, 2, dtype=np.int64)
    from flightcore.fuzzy.fast import fast_schedulers

    fast = fast_schedulers(schedule.config)
    scheds = [fast[f"{a}-{kind}"] for a in AXES]
    nmax = max(s.grid_array.shape[0] for s in scheds)
    grid = np.zeros((6, nmax))
    cols = np.zeros((6, width, nmax))
    lens = np.zeros(6, dtype=np.int64)
    for i, s in enumerate(scheds):
        n = s.grid_array.shape[0]
        grid[i, :n] = s.grid_array
        cols[i, :, :n] = s.cols_array
        lens[i] = n
    return grid, cols, lens


def _pack_common(c: Any, cp: np.ndarray, cs: np.ndarray) -> None:
    """What every ScheduledController has: schedule, mass estimate, mixer, limits."""
    p, mx, est = c.params, c.mixer, c.hover_thrust
    cp[P_HTE] = 1.0 if est is not None else 0.0
    cp[P_OUTER_HZ], cp[P_INNER_HZ] = c.outer_rate_hz, c.inner_rate_hz
    cp[P_MASS], cp[P_G], cp[P_KT] = p.mass_kg, p.gravity_m_s2, p.k_thrust_n_s2
    cp[P_U1MIN], cp[P_U1MAX], cp[P_TANTILT] = c._u1_min, c._u1_max, c._tan_tilt
    cp[P_TAU_RP], cp[P_TAU_Y] = c._tau_rp_max, c._tau_y_max
    cp[P_INV_T], cp[P_INV_RP], cp[P_INV_Y] = mx._inv_t, mx._inv_rp, mx._inv_y
    cp[P_SMIN], cp[P_SMAX], cp[P_WMIN], cp[P_WMAX] = mx._s_min, mx._s_max, mx._w_min, mx._w_max
    cp[P_MKT], cp[P_CRP], cp[P_MKD] = mx._kt, mx._c_rp, mx._kd
    cp[P_ALLOW_INC] = 1.0 if mx.allow_thrust_increase else 0.0
    cp[P_YAW_RES] = mx.yaw_reserve_frac
    cs[S_NEXT_OUTER], cs[S_NEXT_INNER] = c._next_outer, c._next_inner
    cs[S_LAST_OUTER] = math.nan if c._last_outer_t is None else c._last_outer_t
    cs[S_LAST_INNER] = math.nan if c._last_inner_t is None else c._last_inner_t
    cs[S_LAST_THRUST] = c._last_thrust_n
    if est is not None:
        cfg = est.config
        cp[P_H_TAU], cp[P_H_G], cp[P_H_MINTHR] = cfg.filter_tau_s, est.gravity_m_s2, cfg.min_thrust_frac
        cp[P_H_WALK], cp[P_H_NOISE] = cfg.inv_mass_walk_per_kg_sqrt_s, cfg.accel_noise_m_s2
        cp[P_H_CLIP], cp[P_H_TLO], cp[P_H_THI] = cfg.innovation_clip_sigma, est._theta_lo, est._theta_hi
        cs[S_THETA], cs[S_VAR] = est._theta, est._var
        cs[S_FILTERING] = 0.0 if est._vz_f is None else 1.0
        cs[S_VZF] = 0.0 if est._vz_f is None else est._vz_f
        cs[S_TZF], cs[S_WARM] = est._tz_f, est._warmup_left_s
        cs[S_UPDATES], cs[S_REJECTED] = est.updates, est.rejected
    cs[S_VIRT_X], cs[S_VIRT_Y], cs[S_VIRT_Z] = c._virtual
    cs[S_U1] = c._u1


def _pack_pid(c: Any, cp: np.ndarray, cs: np.ndarray, ax: np.ndarray) -> None:
    g = c.gains
    cp[P_KIND] = 1.0
    cp[K_XY_P], cp[K_Z_P] = g.mpc_xy_p, g.mpc_z_p
    cp[K_XY_VMAX], cp[K_Z_VDN], cp[K_Z_VUP] = g.mpc_xy_vel_max, g.mpc_z_vel_max_dn, g.mpc_z_vel_max_up
    cp[K_XYV_P], cp[K_XYV_I], cp[K_XYV_D] = g.mpc_xy_vel_p_acc, g.mpc_xy_vel_i_acc, g.mpc_xy_vel_d_acc
    cp[K_ZV_P], cp[K_ZV_I], cp[K_ZV_D] = g.mpc_z_vel_p_acc, g.mpc_z_vel_i_acc, g.mpc_z_vel_d_acc
    cp[K_ROLL_P], cp[K_PITCH_P], cp[K_YAW_P] = g.mc_roll_p, g.mc_pitch_p, g.mc_yaw_p
    cp[K_RR_P], cp[K_RR_I], cp[K_RR_D] = g.mc_rollrate_p, g.mc_rollrate_i, g.mc_rollrate_d
    cp[K_PR_P], cp[K_PR_I], cp[K_PR_D] = g.mc_pitchrate_p, g.mc_pitchrate_i, g.mc_pitchrate_d
    cp[K_YR_P], cp[K_YR_I], cp[K_YR_D] = g.mc_yawrate_p, g.mc_yawrate_i, g.mc_yawrate_d
    cp[K_RR_LIM], cp[K_YR_LIM] = g.mc_rr_int_lim, g.mc_yr_int_lim
    cp[K_ROLL_UNIT], cp[K_YAW_UNIT] = c._roll_unit_nm, c._yaw_unit_nm
    # CascadePid._inner's math.radians of the rate limits, once
    cp[K_RMAX_P] = math.radians(g.mc_rollrate_max_deg_s)
    cp[K_RMAX_Q] = math.radians(g.mc_pitchrate_max_deg_s)
    cp[K_RMAX_R] = math.radians(g.mc_yawrate_max_deg_s)
    cs[S_M] = c._mass
    cs[Q_VI : Q_VI + 3] = c._vel_int
    cs[Q_AM : Q_AM + 3] = c._acc_meas
    if c._v_prev is not None:
        cs[Q_VP : Q_VP + 3], cs[Q_VP_VALID] = c._v_prev, 1.0
    cs[Q_RI : Q_RI + 3] = c._rate_int
    cs[Q_RD : Q_RD + 3] = c._rate_d
    if c._rate_prev is not None:
        cs[Q_RP : Q_RP + 3], cs[Q_RP_VALID] = c._rate_prev, 1.0
    cs[Q_ATT : Q_ATT + 3] = c._att_sp
    cs[Q_ERR : Q_ERR + 6] = c._err
    ax[:, A_SAT] = c._sat


def _pack_cascade(c: Any, cp: np.ndarray, cs: np.ndarray, ax: np.ndarray, axp: np.ndarray) -> None:
    law = c.law
    fields = _FIELDS[law]
    cp[P_KIND] = 0.0
    cp[P_LAW] = 1.0 if law == "stsmc" else 0.0
    cp[P_FUZZY] = 1.0 if c.gain_schedule is not None else 0.0
    lim = c.limits
    cp[P_ATT_TAU], cp[P_RMAX], cp[P_AMAX] = (
        lim.att_ref_tau_s,
        lim.att_rate_ref_max_rad_s,
        lim.att_acc_ref_max_rad_s2,
    )
    cp[P_A1], cp[P_A3], cp[P_A5], cp[P_JX], cp[P_JY] = c._a1, c._a3, c._a5, c._jx, c._jy
    cp[P_IXX], cp[P_IYY], cp[P_IZZ] = c._ixx, c._iyy, c._izz
    cs[S_M], cs[S_MG] = c._m, c._mg
    cs[S_PHI_D], cs[S_THETA_D] = c._phi_d, c._theta_d
    if c._att_prev is not None:
        cs[S_ATT_VALID] = 1.0
        cs[S_ATT_PP], cs[S_ATT_TP] = c._att_prev
    cs[S_PHI_RATE], cs[S_PHI_ACC], cs[S_TH_RATE], cs[S_TH_ACC] = (
        c._phi_rate,
        c._phi_acc,
        c._theta_rate,
        c._theta_acc,
    )
    fuzzy = c.gain_schedule is not None
    for i, a in enumerate(AXES):
        axis = c._axes[i]
        ax[i, A_INT] = axis.surface.integral
        ax[i, A_NU] = getattr(axis, "nu", 0.0)
        ax[i, A_LAST_S] = axis.last_s
        ax[i, A_SAT] = c._sat[i]
        g, base = c._g[i], c.base_gains[a]
        for j, f in enumerate(fields):
            ax[i, A_G0 + j] = getattr(g, f)
            axp[i, X_B0 + j] = getattr(base, f)
        axp[i, X_INT_LIM] = axis.surface.integral_limit
        axp[i, X_NU_LIM] = getattr(axis, "nu_limit", 0.0)
        if fuzzy:
            e_lp = c._e_lp[i]
            ax[i, A_ELP_VALID] = 0.0 if e_lp is None else 1.0
            ax[i, A_ELP] = 0.0 if e_lp is None else e_lp
            ax[i, A_SLP] = c._s_lp[i]
            axp[i, X_ALPHA] = c._alpha[i]


def pack(controller: Any) -> CascadeArrays:
    """The arrays of a (reset) controller that `supports` accepts."""
    c = controller
    cp, cs = np.zeros(P_N), np.zeros(S_N)
    ax, axp = np.zeros((6, A_N)), np.zeros((6, X_N))
    _pack_common(c, cp, cs)
    schedule = None
    if type(c) is CascadePid:
        _pack_pid(c, cp, cs, ax)
    else:
        _pack_cascade(c, cp, cs, ax, axp)
        schedule = c.gain_schedule
    pid_grid, pid_cols, pid_len = _tables(schedule, "pid", 3)
    st_grid, st_cols, st_len = _tables(schedule, "st", 2)
    n_gains = len(c.gain_names)
    out = np.zeros(O_GAINS + n_gains)
    last = c.last_output
    out[O_U : O_U + 4] = last.u
    out[O_W : O_W + 4] = last.rotor_cmd_rad_s
    out[O_DES : O_DES + 3] = last.desired_euler_rad
    out[O_VIRT : O_VIRT + 3] = last.virtual_n
    out[O_MASS] = last.mass_kg
    out[O_SLIDE : O_SLIDE + 6] = last.sliding
    out[O_GAINS : O_GAINS + n_gains] = last.gains
    return CascadeArrays(cp, cs, ax, axp, pid_grid, pid_cols, pid_len, st_grid, st_cols, st_len, out, n_gains)


def output_of(a: CascadeArrays, t_s: float) -> ControlOutput:
    """The `out` array as the ControlOutput the per-tick path would have returned at t_s."""
    o = [float(v) for v in a.out]
    return ControlOutput(
        t_s,
        (o[0], o[1], o[2], o[3]),
        (o[4], o[5], o[6], o[7]),
        (o[8], o[9], o[10]),
        (o[11], o[12], o[13]),
        tuple(o[O_GAINS : O_GAINS + a.n_gains]),
        tuple(o[O_SLIDE : O_SLIDE + 6]),
        mass_kg=o[O_MASS],
    )


def _float(v: Any) -> float:
    """A numpy scalar back to a Python float."""
    return float(v)


def unpack(controller: Any, a: CascadeArrays, last_output_t_s: float) -> None:
    """Copy the state after a compiled flight back into the controller object (the inverse of
    `pack`): it is then where `update` on every tick would have left it."""
    from flightcore.fuzzy.schedule import make_gains

    c = controller
    cs, ax = a.cs, a.ax
    f = _float
    c._next_outer, c._next_inner = f(cs[S_NEXT_OUTER]), f(cs[S_NEXT_INNER])
    c._last_outer_t = None if math.isnan(cs[S_LAST_OUTER]) else f(cs[S_LAST_OUTER])
    c._last_inner_t = None if math.isnan(cs[S_LAST_INNER]) else f(cs[S_LAST_INNER])
    c._last_thrust_n = f(cs[S_LAST_THRUST])
    est = c.hover_thrust
    if est is not None:
        est._theta, est._var = f(cs[S_THETA]), f(cs[S_VAR])
        est._vz_f = f(cs[S_VZF]) if cs[S_FILTERING] != 0.0 else None
        est._tz_f, est._warmup_left_s = f(cs[S_TZF]), f(cs[S_WARM])
        est.updates, est.rejected = int(cs[S_UPDATES]), int(cs[S_REJECTED])
    c._virtual = (f(cs[S_VIRT_X]), f(cs[S_VIRT_Y]), f(cs[S_VIRT_Z]))
    c._u1 = f(cs[S_U1])
    if type(c) is CascadePid:
        c._mass = f(cs[S_M])
        c._vel_int = [f(v) for v in cs[Q_VI : Q_VI + 3]]
        c._acc_meas = [f(v) for v in cs[Q_AM : Q_AM + 3]]
        c._v_prev = (f(cs[Q_VP]), f(cs[Q_VP1]), f(cs[Q_VP2])) if cs[Q_VP_VALID] != 0.0 else None
        c._rate_int = [f(v) for v in cs[Q_RI : Q_RI + 3]]
        c._rate_d = [f(v) for v in cs[Q_RD : Q_RD + 3]]
        c._rate_prev = (f(cs[Q_RP]), f(cs[Q_RP1]), f(cs[Q_RP2])) if cs[Q_RP_VALID] != 0.0 else None
        c._att_sp = (f(cs[Q_ATT]), f(cs[Q_ATT1]), f(cs[Q_ATT2]))
        c._err = [f(v) for v in cs[Q_ERR : Q_ERR + 6]]
        c._sat = [f(v) for v in ax[:, A_SAT]]
        c._last = output_of(a, last_output_t_s)
        return
    c._m, c._mg = f(cs[S_M]), f(cs[S_MG])
    c._phi_d, c._theta_d = f(cs[S_PHI_D]), f(cs[S_THETA_D])
    c._att_prev = (f(cs[S_ATT_PP]), f(cs[S_ATT_TP])) if cs[S_ATT_VALID] != 0.0 else None
    c._phi_rate, c._phi_acc = f(cs[S_PHI_RATE]), f(cs[S_PHI_ACC])
    c._theta_rate, c._theta_acc = f(cs[S_TH_RATE]), f(cs[S_TH_ACC])
    fuzzy = c.gain_schedule is not None
    for i in range(6):
        axis = c._axes[i]
        axis.surface.integral = f(ax[i, A_INT])
        if hasattr(axis, "nu"):
            axis.nu = f(ax[i, A_NU])
        axis.last_s = f(ax[i, A_LAST_S])
        c._sat[i] = f(ax[i, A_SAT])
        if fuzzy:
            g = ax[i, A_G0 : A_G0 + 5]
            c._g[i] = make_gains(f(g[0]), f(g[1]), f(g[2]), f(g[3]), f(g[4]))
            c._e_lp[i] = f(ax[i, A_ELP]) if ax[i, A_ELP_VALID] != 0.0 else None
            c._s_lp[i] = f(ax[i, A_SLP])
    if fuzzy:
        c._flat = c._flatten(c._g)
    c._last = output_of(a, last_output_t_s)


__all__ = [
    "FAULT",
    "HELD",
    "NEW",
    "CascadeArrays",
    "SmcAxisGains",
    "StsmcAxisGains",
    "cascade_tick",
    "controller_tick",
    "output_of",
    "pack",
    "pid_tick",
    "supports",
    "unpack",
]
