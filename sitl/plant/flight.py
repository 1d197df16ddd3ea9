"""The plants' loop kernels for `flightcore.compiled_flight`: one whole lockstep flight per call.

Per tick k (t = k dt), as `flightcore.loop.simulate` on the per-tick path: the plant's state at t
(its `state` property's kernel), the reference (`trajectory_sample`), the controller
(`controller_tick`), the log row, then the plant's `step` (`clip_rotor_speeds`, and the plant's RK4
kernel over its substeps with ground contact) with the controller's (possibly held) rotor
commands. Every piece is the kernel the Python classes call; only this loop is new.
A controller tick that would fault stops the loop (its tick is returned: the caller then flies
the flight per tick, which holds, flags and counts faults).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from flightcore.control.compiled import FAULT, NEW, O_W, controller_tick
from flightcore.jit import kernel
from flightcore.mixer import mixer_forward
from flightcore.trajectory import trajectory_sample
from sitl.plant._common import clip_rotor_speeds
from sitl.plant.rigid_body import rigid_body_euler, rigid_body_resting_attitude, rigid_body_substep
from sitl.plant.thesis import rk4_step, thesis_body_rates, thesis_resting

# thesis plant constants (pc)
(
    T_INV_M,
    T_G,
    T_A1,
    T_A3,
    T_A5,
    T_B1,
    T_B2,
    T_B3,
    T_JX,
    T_JY,
    T_KT,
    T_CRP,
    T_KD,
    T_WMIN,
    T_WMAX,
    T_N,
) = range(16)
# rigid-body plant constants (pc)
(
    R_DH,
    R_DF,
    R_INV_M,
    R_G,
    R_IXX,
    R_IYY,
    R_IZZ,
    R_J,
    R_CLIN,
    R_CROT,
    R_KT,
    R_CRP,
    R_KD,
    R_WMIN,
    R_WMAX,
    R_N,
) = range(16)


@kernel
def _tick(
    k: int,
    t: float,
    st: np.ndarray,
    kind: int,
    t0s: np.ndarray,
    t_end: float,
    coefs: np.ndarray,
    first: np.ndarray,
    last: np.ndarray,
    cp: np.ndarray,
    cs: np.ndarray,
    ax: np.ndarray,
    axp: np.ndarray,
    pg: np.ndarray,
    pcl: np.ndarray,
    pl: np.ndarray,
    sg: np.ndarray,
    scl: np.ndarray,
    sl: np.ndarray,
    out: np.ndarray,
    refa: np.ndarray,
    log_state: np.ndarray,
    log_ref: np.ndarray,
    log_out: np.ndarray,
    log_idx: np.ndarray,
    n_out: int,
) -> int:
    """Reference, controller and log row of tick k (state `st` filled by the caller): the
    new count of log_out rows, or -1 on a fault."""
    r = trajectory_sample(kind, t, t0s, t_end, coefs, first, last)
    for i in range(15):
        refa[i] = r[i]
    code = controller_tick(t, st, refa, cp, cs, ax, axp, pg, pcl, pl, sg, scl, sl, out)
    if code == FAULT:
        return -1
    if code == NEW or n_out == 0:
        log_out[n_out, :] = out
        n_out += 1
    log_idx[k] = n_out - 1
    for i in range(12):
        log_state[k, i] = st[i]
    for i in range(4):
        log_state[k, 12 + i] = st[15 + i]
    for i in range(6):
        log_ref[k, i] = r[i]
    log_ref[k, 6] = r[12]
    return n_out


@kernel
def fly_thesis(
    s: np.ndarray,
    w: np.ndarray,
    t_plant: float,
    nsub: int,
    h: float,
    pc: np.ndarray,
    n: int,
    dt: float,
    kind: int,
    t0s: np.ndarray,
    t_end: float,
    coefs: np.ndarray,
    first: np.ndarray,
    last: np.ndarray,
    cp: np.ndarray,
    cs: np.ndarray,
    ax: np.ndarray,
    axp: np.ndarray,
    pg: np.ndarray,
    pcl: np.ndarray,
    pl: np.ndarray,
    sg: np.ndarray,
    scl: np.ndarray,
    sl: np.ndarray,
    out: np.ndarray,
    log_state: np.ndarray,
    log_ref: np.ndarray,
    log_out: np.ndarray,
    log_idx: np.ndarray,
) -> tuple[int, int, float]:
    """n ticks on the thesis plant (state s: ThesisPlant._s, w: its rotor speeds, t_plant: its
    clock; updated in place / returned): (ticks flown, log_out rows, plant clock)."""
    st = np.empty(19)
    refa = np.empty(15)
    n_out = 0
    m1, g = pc[T_INV_M], pc[T_G]
    for k in range(n):
        t = k * dt
        # ThesisPlant.state
        st[0], st[1], st[2] = s[0], s[2], s[4]
        st[3], st[4], st[5] = s[1], s[3], s[5]
        st[6], st[7], st[8] = s[6], s[8], s[10]
        st[9], st[10], st[11] = s[7], s[9], s[11]
        st[12], st[13], st[14] = thesis_body_rates(s[6], s[8], s[7], s[9], s[11])
        st[15], st[16], st[17], st[18] = w[0], w[1], w[2], w[3]
        n_out = _tick(
            k,
            t,
            st,
            kind,
            t0s,
            t_end,
            coefs,
            first,
            last,
            cp,
            cs,
            ax,
            axp,
            pg,
            pcl,
            pl,
            sg,
            scl,
            sl,
            out,
            refa,
            log_state,
            log_ref,
            log_out,
            log_idx,
            n_out,
        )
        if n_out < 0:
            return k, 0, t_plant
        # ThesisPlant.step with the controller's rotor commands (held between its ticks)
        w1, w2, w3, w4 = clip_rotor_speeds(
            out[O_W], out[O_W + 1], out[O_W + 2], out[O_W + 3], pc[T_WMIN], pc[T_WMAX]
        )
        w[0], w[1], w[2], w[3] = w1, w2, w3, w4
        u1, u2, u3, u4 = mixer_forward(pc[T_KT], pc[T_CRP], pc[T_KD], w1, w2, w3, w4)  # eqs 3.5, 3.27-3.29
        wr = -w1 + w2 - w3 + w4  # eq. 3.33/3.34
        for _ in range(nsub):
            r = rk4_step(
                h,
                s[0],
                s[1],
                s[2],
                s[3],
                s[4],
                s[5],
                s[6],
                s[7],
                s[8],
                s[9],
                s[10],
                s[11],
                u1 * m1,
                0.0 * m1,
                0.0 * m1,
                0.0 * m1 - g,
                pc[T_A1],
                pc[T_A3],
                pc[T_A5],
                (u2 + 0.0) * pc[T_B1],
                (u3 + 0.0) * pc[T_B2],
                (u4 + 0.0) * pc[T_B3],
                pc[T_JX] * wr,
                pc[T_JY] * wr,
            )
            for i in range(12):
                s[i] = r[i]
            t_plant += h
            if s[4] <= 0.0 and s[5] <= 0.0:  # ThesisPlant._rest_if_grounded
                r = thesis_resting(s[0], s[2], s[10])
                for i in range(12):
                    s[i] = r[i]
    return n, n_out, t_plant


@kernel
def fly_rigid_body(
    s: np.ndarray,
    t_plant: float,
    nsub: int,
    h: float,
    pc: np.ndarray,
    n: int,
    dt: float,
    kind: int,
    t0s: np.ndarray,
    t_end: float,
    coefs: np.ndarray,
    first: np.ndarray,
    last: np.ndarray,
    cp: np.ndarray,
    cs: np.ndarray,
    ax: np.ndarray,
    axp: np.ndarray,
    pg: np.ndarray,
    pcl: np.ndarray,
    pl: np.ndarray,
    sg: np.ndarray,
    scl: np.ndarray,
    sl: np.ndarray,
    out: np.ndarray,
    log_state: np.ndarray,
    log_ref: np.ndarray,
    log_out: np.ndarray,
    log_idx: np.ndarray,
) -> tuple[int, int, float]:
    """n ticks on the rigid-body plant (state s: RigidBodyPlant._s, 17 values, t_plant: its
    clock): (ticks flown, log_out rows, plant clock)."""
    st = np.empty(19)
    refa = np.empty(15)
    n_out = 0
    for k in range(n):
        t = k * dt
        # RigidBodyPlant.state
        phi, th, psi, dphi, dth, dpsi = rigid_body_euler(s[6], s[7], s[8], s[9], s[10], s[11], s[12])
        st[0], st[1], st[2], st[3], st[4], st[5] = s[0], s[1], s[2], s[3], s[4], s[5]
        st[6], st[7], st[8], st[9], st[10], st[11] = phi, th, psi, dphi, dth, dpsi
        st[12], st[13], st[14] = s[10], s[11], s[12]
        st[15], st[16], st[17], st[18] = s[13], s[14], s[15], s[16]
        n_out = _tick(
            k,
            t,
            st,
            kind,
            t0s,
            t_end,
            coefs,
            first,
            last,
            cp,
            cs,
            ax,
            axp,
            pg,
            pcl,
            pl,
            sg,
            scl,
            sl,
            out,
            refa,
            log_state,
            log_ref,
            log_out,
            log_idx,
            n_out,
        )
        if n_out < 0:
            return k, 0, t_plant
        # RigidBodyPlant.step
        c1, c2, c3, c4 = clip_rotor_speeds(
            out[O_W], out[O_W + 1], out[O_W + 2], out[O_W + 3], pc[R_WMIN], pc[R_WMAX]
        )
        for _ in range(nsub):
            r = rigid_body_substep(
                h,
                s[0],
                s[1],
                s[2],
                s[3],
                s[4],
                s[5],
                s[6],
                s[7],
                s[8],
                s[9],
                s[10],
                s[11],
                s[12],
                s[13],
                s[14],
                s[15],
                s[16],
                c1,
                c2,
                c3,
                c4,
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
                pc[R_DH],
                pc[R_DF],
                pc[R_INV_M],
                pc[R_G],
                pc[R_IXX],
                pc[R_IYY],
                pc[R_IZZ],
                pc[R_J],
                pc[R_CLIN],
                pc[R_CROT],
                pc[R_KT],
                pc[R_CRP],
                pc[R_KD],
            )
            for i in range(17):
                s[i] = r[i]
            t_plant += h
            if s[2] <= 0.0 and s[5] <= 0.0:  # RigidBodyPlant._rest_if_grounded
                s[3] = s[4] = s[5] = 0.0
                s[2] = 0.0
                s[6], s[7], s[8], s[9] = rigid_body_resting_attitude(s[6], s[7], s[8], s[9])
                s[10] = s[11] = s[12] = 0.0
    return n, n_out, t_plant


def thesis_constants(plant: Any) -> np.ndarray:
    """`fly_thesis`'s plant constants, as the ThesisPlant holds them."""
    pc = np.zeros(T_N)
    mx = plant._mixer
    pc[T_INV_M], pc[T_G] = plant._inv_m, plant._g
    pc[T_A1], pc[T_A3], pc[T_A5] = plant._a1, plant._a3, plant._a5
    pc[T_B1], pc[T_B2], pc[T_B3] = plant._b1, plant._b2, plant._b3
    pc[T_JX], pc[T_JY] = plant._jx, plant._jy
    pc[T_KT], pc[T_CRP], pc[T_KD] = mx._kt, mx._c_rp, mx._kd
    pc[T_WMIN], pc[T_WMAX] = plant.params.omega_min_rad_s, plant.params.omega_max_rad_s
    return pc


def rigid_body_constants(plant: Any, h: float) -> np.ndarray:
    """`fly_rigid_body`'s plant constants, as the RigidBodyPlant holds them (decay over h)."""
    pc = np.zeros(R_N)
    half = math.exp(-0.5 * h * plant._inv_tau)  # RigidBodyPlant.step's exact motor-lag factors
    pc[R_DH], pc[R_DF] = half, half * half
    pc[R_INV_M], pc[R_G] = plant._inv_m, plant._g
    pc[R_IXX], pc[R_IYY], pc[R_IZZ], pc[R_J] = plant._ixx, plant._iyy, plant._izz, plant._j
    pc[R_CLIN], pc[R_CROT] = plant._c_lin, plant._c_rot
    pc[R_KT], pc[R_CRP], pc[R_KD] = plant._kt, plant._c_rp, plant._kd
    pc[R_WMIN], pc[R_WMAX] = plant.params.omega_min_rad_s, plant.params.omega_max_rad_s
    return pc
