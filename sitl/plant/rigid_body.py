"""The "full" plant: a 6-DOF rigid body with quaternion attitude and lagged rotors.

States (17): position (world ENU, m), velocity (world, m/s), attitude quaternion
q = (w, x, y, z) rotating body FLU -> world, body rates (p, q, r) rad/s, rotor speeds w1..w4.

    m v'  = R(q) (0, 0, U1) - (0, 0, m g) - c_lin v + F_ext            # eqs 3.14-3.19, + drag
    I W'  = (U2, U3, U4) + tau_g - W x (I W) - c_rot W + tau_ext        # eqs 3.35-3.40
    tau_g = J (q wr, -p wr, 0),  wr = -w1 + w2 - w3 + w4                # eq. 3.34 (Appendix C.2)
    q'    = q (x) (0, W) / 2                                            # quaternion kinematics
    w_i'  = (clip(cmd_i) - w_i) / tau_motor                            # first-order motor lag
                                          (clip: [omega_min, omega_max], exactly 0 = stopped)

The motor lag is linear with the command held over a step, so it is integrated exactly
(w_i(t) = c_i + (w_i0 - c_i) exp(-t/tau)); RK4 integrates the rest, with U1..U4 — the forward
mixer (eqs 3.5, 3.27-3.29) of the rotor speeds — taken at each stage's time. Unlike the thesis
plant there is no small-angle step: body rates are integrated (Euler's equations) and the Euler
angles/rates in the returned state come from the quaternion (ZYX, eq. 3.1) and the transfer
matrix T (eq. 3.3; cos theta floored at 1e-9 at +-90 deg).
The quaternion is renormalised after each RK4 substep. Drag coefficients come from
`VehicleParams.linear_drag_n_s_m` / `rotational_drag_nm_s_rad` (0 = off).
Ground contact: see `sitl.plant._common` (resting keeps the heading, levels the attitude).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from flightcore.jit import kernel
from flightcore.mixer import Mixer
from flightcore.params import VehicleParams
from flightcore.ports import Disturbance
from flightcore.rotations import euler_from_unit_quaternion, quaternion_from_euler, yaw_from_unit_quaternion
from flightcore.types import Vec4, VehicleState
from sitl.plant._common import check_max_step, clip_rotor_command, substeps

if TYPE_CHECKING:
    from flightcore.compiled_flight import CompiledFlight


class RigidBodyPlant:
    """Quaternion rigid body, Euler's equations, lagged rotors, drag. Implements `Plant`."""

    def __init__(
        self, params: VehicleParams, disturbance: Disturbance | None = None, max_step_s: float = 0.001
    ) -> None:
        self.params = params  # TRUE parameters
        self.disturbance = disturbance
        self.max_step_s = check_max_step(max_step_s)
        p = params
        self._inv_m = 1.0 / p.mass_kg
        self._g = p.gravity_m_s2
        self._ixx, self._iyy, self._izz = p.ixx_kg_m2, p.iyy_kg_m2, p.izz_kg_m2
        self._j = p.rotor_inertia_kg_m2
        self._forward = Mixer(p).forward  # eqs 3.5, 3.27-3.29
        # the same factors for the kernel, computed as Mixer computes them (bit-equal U)
        self._kt, self._kd = p.k_thrust_n_s2, p.k_drag_nm_s2
        self._c_rp = p.arm_length_m * p.k_thrust_n_s2 / math.sqrt(2.0)
        self._inv_tau = 1.0 / p.motor_time_constant_s
        self._c_lin = p.linear_drag_n_s_m
        self._c_rot = p.rotational_drag_nm_s_rad
        self._h_cached = -1.0
        self._decay_half = self._decay_full = 1.0
        self.reset(VehicleState.at_rest())

    # -- Plant port -------------------------------------------------------------------------
    def reset(self, state: VehicleState) -> None:
        """Start from `state` (uses Euler angles, BODY rates and rotor speeds; Euler rates are
        derived). Rotor speeds are clipped to [0, omega_max] (0 = stopped is allowed)."""
        values = (
            *state.position_m,
            *state.velocity_m_s,
            *state.euler_rad,
            *state.body_rate_rad_s,
            *state.rotor_speed_rad_s,
            state.t_s,
        )
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"reset state must be finite, got {state!r}")
        w_max = self.params.omega_max_rad_s
        rot = [min(max(float(w), 0.0), w_max) for w in state.rotor_speed_rad_s]
        self._s = [
            *map(float, state.position_m),
            *map(float, state.velocity_m_s),
            *quaternion_from_euler(*state.euler_rad),
            *map(float, state.body_rate_rad_s),
            *rot,
        ]
        self._t = float(state.t_s)
        self._rest_if_grounded()

    @property
    def on_ground(self) -> bool:
        return self._s[2] <= 0.0 and self._s[5] <= 0.0

    @property
    def state(self) -> VehicleState:
        s = self._s
        phi, th, psi, dphi, dth, dpsi = rigid_body_euler(s[6], s[7], s[8], s[9], s[10], s[11], s[12])
        return VehicleState(
            self._t,
            (s[0], s[1], s[2]),
            (s[3], s[4], s[5]),
            (phi, th, psi),
            (dphi, dth, dpsi),
            (s[10], s[11], s[12]),
            (s[13], s[14], s[15], s[16]),
        )

    def step(self, rotor_cmd_rad_s: Vec4, dt_s: float) -> VehicleState:
        cmd = clip_rotor_command(rotor_cmd_rad_s, self.params)
        n, h = substeps(dt_s, self.max_step_s)
        if h != self._h_cached:  # exact decay factors of the motor lag over h/2 and h
            self._h_cached = h
            self._decay_half = math.exp(-0.5 * h * self._inv_tau)
            self._decay_full = self._decay_half * self._decay_half
        dist = self.disturbance
        ext = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        for _ in range(n):
            if dist is not None:
                wrench = dist(self._t)
                ext = (*wrench.force_world_n, *wrench.torque_body_nm)
            self._substep(h, cmd, ext)
            self._t += h
            if self._s[2] <= 0.0:
                self._rest_if_grounded()
        return self.state

    @property
    def last_u(self) -> Vec4:
        """U1..U4 (N, N m) the rotor states deliver now (forward mixer, eqs 3.5, 3.27-3.29)."""
        s = self._s
        return self._forward((s[13], s[14], s[15], s[16]))

    def supports_compiled_flight(self) -> bool:
        """Whether `fly_compiled` flies what `step` would: exactly this class (a subclass may
        step differently) and no disturbance schedule (a Python callable)."""
        return type(self) is RigidBodyPlant and self.disturbance is None

    def fly_compiled(self, flight: CompiledFlight) -> bool:
        """Fly a whole `flightcore.compiled_flight.CompiledFlight` in one compiled call
        (sitl.plant.flight.fly_rigid_body); False: a controller tick faulted (this plant's
        state is then part-way: reset it before flying again)."""
        from sitl.plant.flight import fly_rigid_body, rigid_body_constants

        nsub, h = substeps(flight.dt_s, self.max_step_s)
        s = np.array(self._s, dtype=np.float64)
        done, n_out, t = fly_rigid_body(
            s, self._t, nsub, h, rigid_body_constants(self, h), *flight.kernel_args()
        )
        if done < flight.n:
            return False
        self._s = [float(v) for v in s]
        self._t = float(t)
        flight.n_out = int(n_out)
        return True

    # -- internals --------------------------------------------------------------------------
    def _rest_if_grounded(self) -> None:
        s = self._s
        if s[2] <= 0.0 and s[5] <= 0.0:  # ground contact: _common module docstring
            s[2] = s[3] = s[4] = s[5] = 0.0
            s[6], s[7], s[8], s[9] = rigid_body_resting_attitude(s[6], s[7], s[8], s[9])
            s[10] = s[11] = s[12] = 0.0

    def _substep(self, h: float, cmd: Vec4, ext: tuple[float, ...]) -> None:
        """One RK4 step of the rigid body (`rigid_body_substep`, the compiled kernel)."""
        s = self._s
        c1, c2, c3, c4 = cmd
        fx, fy, fz, tx, ty, tz = ext
        self._s = list(
            rigid_body_substep(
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
                fx,
                fy,
                fz,
                tx,
                ty,
                tz,
                self._decay_half,
                self._decay_full,
                self._inv_m,
                self._g,
                self._ixx,
                self._iyy,
                self._izz,
                self._j,
                self._c_lin,
                self._c_rot,
                self._kt,
                self._c_rp,
                self._kd,
            )
        )


_euler = kernel(euler_from_unit_quaternion)  # the same functions, compiled for the kernels
_yaw = kernel(yaw_from_unit_quaternion)


@kernel
def rigid_body_euler(
    qw: float, qx: float, qy: float, qz: float, p: float, q: float, r: float
) -> tuple[float, float, float, float, float, float]:
    """(phi, theta, psi, and their rates) of the attitude and body rates: ZYX angles of the
    quaternion (eq. 3.1), Euler rates = T * body rates (eq. 3.3; cos theta floored at 1e-9)."""
    phi, th, psi = _euler(qw, qx, qy, qz)
    sp, cp = math.sin(phi), math.cos(phi)
    ct = math.cos(th)
    if abs(ct) < 1e-9:
        ct = 1e-9 if ct >= 0.0 else -1e-9
    tt = math.sin(th) / ct
    return phi, th, psi, p + sp * tt * q + cp * tt * r, cp * q - sp * r, (sp * q + cp * r) / ct


@kernel
def rigid_body_resting_attitude(
    qw: float, qx: float, qy: float, qz: float
) -> tuple[float, float, float, float]:
    """The level attitude with the quaternion's heading (a resting vehicle: `_common`)."""
    psi = _yaw(qw, qx, qy, qz)
    return math.cos(0.5 * psi), 0.0, 0.0, math.sin(0.5 * psi)


_State17 = tuple[
    float,
    float,
    float,
    float,
    float,
    float,
    float,
    float,
    float,
    float,
    float,
    float,
    float,
    float,
    float,
    float,
    float,
]
_Derivs = tuple[float, float, float, float, float, float, float, float, float, float]


@kernel
def _inputs(
    w1: float, w2: float, w3: float, w4: float, inv_m: float, j: float, kt: float, c_rp: float, kd: float
) -> tuple[float, float, float, float, float]:
    """(U1/m, U2, U3, U4, J wr) from rotor speeds: eqs 3.5, 3.27-3.29 (`Mixer.forward`'s sums,
    in the same order) and 3.34."""
    s1, s2, s3, s4 = w1 * w1, w2 * w2, w3 * w3, w4 * w4
    u1 = kt * (s1 + s2 + s3 + s4)
    return (
        u1 * inv_m,
        c_rp * (s1 + s2 - s3 - s4),
        c_rp * (s1 - s2 - s3 + s4),
        -kd * (s1 + s3 - s2 - s4),
        j * (-w1 + w2 - w3 + w4),
    )


@kernel
def _f(
    vx: float,
    vy: float,
    vz: float,
    qw: float,
    qx: float,
    qy: float,
    qz: float,
    p: float,
    q: float,
    r: float,
    tm: float,
    u2: float,
    u3: float,
    u4: float,
    jwr: float,
    fx: float,
    fy: float,
    fz: float,
    tx: float,
    ty: float,
    tz: float,
    m1: float,
    g: float,
    ixx: float,
    iyy: float,
    izz: float,
    cl: float,
    cr: float,
) -> _Derivs:
    """Derivatives of (v, quaternion, body rates)."""
    # thrust along body z in the world: third column of R(q) (eq. 3.1 / 3.15)
    ax = 2.0 * (qx * qz + qw * qy) * tm + (fx - cl * vx) * m1
    ay = 2.0 * (qy * qz - qw * qx) * tm + (fy - cl * vy) * m1
    az = (1.0 - 2.0 * (qx * qx + qy * qy)) * tm - g + (fz - cl * vz) * m1
    # eq. 3.40 with the rotational drag and external torque added
    return (
        ax,
        ay,
        az,
        0.5 * (-qx * p - qy * q - qz * r),
        0.5 * (qw * p + qy * r - qz * q),
        0.5 * (qw * q - qx * r + qz * p),
        0.5 * (qw * r + qx * q - qy * p),
        (u2 + jwr * q - q * r * (izz - iyy) - cr * p + tx) / ixx,
        (u3 - jwr * p - p * r * (ixx - izz) - cr * q + ty) / iyy,
        (u4 - p * q * (iyy - ixx) - cr * r + tz) / izz,
    )


@kernel
def rigid_body_substep(
    h: float,
    x: float,
    y: float,
    z: float,
    vx: float,
    vy: float,
    vz: float,
    qw: float,
    qx: float,
    qy: float,
    qz: float,
    p: float,
    q: float,
    r: float,
    w1: float,
    w2: float,
    w3: float,
    w4: float,
    c1: float,
    c2: float,
    c3: float,
    c4: float,
    fx: float,
    fy: float,
    fz: float,
    tx: float,
    ty: float,
    tz: float,
    dh: float,
    df: float,
    m1: float,
    g: float,
    ixx: float,
    iyy: float,
    izz: float,
    j: float,
    cl: float,
    cr: float,
    kt: float,
    c_rp: float,
    kd: float,
) -> _State17:
    """One RK4 step of the rigid body; rotor speeds follow their lag exactly. The one
    implementation of the full plant's dynamics (compiled by `flightcore.jit`).

    With the command held, w_i(t) = c_i + (w_i0 - c_i) exp(-t/tau) solves the motor lag
    exactly, so RK4 needs no stages for it: U at t, t + h/2 and t + h come from the exact
    rotor speeds there (RK4's stages 2 and 3 share the midpoint input); dh, df are
    exp(-h/(2 tau)) and exp(-h/tau).
    """
    tm0, a20, a30, a40, j0 = _inputs(w1, w2, w3, w4, m1, j, kt, c_rp, kd)
    tmm, a2m, a3m, a4m, jm = _inputs(
        c1 + (w1 - c1) * dh,
        c2 + (w2 - c2) * dh,
        c3 + (w3 - c3) * dh,
        c4 + (w4 - c4) * dh,
        m1,
        j,
        kt,
        c_rp,
        kd,
    )
    e1, e2, e3, e4 = (c1 + (w1 - c1) * df, c2 + (w2 - c2) * df, c3 + (w3 - c3) * df, c4 + (w4 - c4) * df)
    tm1, a21, a31, a41, j1 = _inputs(e1, e2, e3, e4, m1, j, kt, c_rp, kd)
    hh = 0.5 * h
    k1 = _f(
        vx,
        vy,
        vz,
        qw,
        qx,
        qy,
        qz,
        p,
        q,
        r,
        tm0,
        a20,
        a30,
        a40,
        j0,
        fx,
        fy,
        fz,
        tx,
        ty,
        tz,
        m1,
        g,
        ixx,
        iyy,
        izz,
        cl,
        cr,
    )
    k2 = _f(
        vx + hh * k1[0],
        vy + hh * k1[1],
        vz + hh * k1[2],
        qw + hh * k1[3],
        qx + hh * k1[4],
        qy + hh * k1[5],
        qz + hh * k1[6],
        p + hh * k1[7],
        q + hh * k1[8],
        r + hh * k1[9],
        tmm,
        a2m,
        a3m,
        a4m,
        jm,
        fx,
        fy,
        fz,
        tx,
        ty,
        tz,
        m1,
        g,
        ixx,
        iyy,
        izz,
        cl,
        cr,
    )
    k3 = _f(
        vx + hh * k2[0],
        vy + hh * k2[1],
        vz + hh * k2[2],
        qw + hh * k2[3],
        qx + hh * k2[4],
        qy + hh * k2[5],
        qz + hh * k2[6],
        p + hh * k2[7],
        q + hh * k2[8],
        r + hh * k2[9],
        tmm,
        a2m,
        a3m,
        a4m,
        jm,
        fx,
        fy,
        fz,
        tx,
        ty,
        tz,
        m1,
        g,
        ixx,
        iyy,
        izz,
        cl,
        cr,
    )
    k4 = _f(
        vx + h * k3[0],
        vy + h * k3[1],
        vz + h * k3[2],
        qw + h * k3[3],
        qx + h * k3[4],
        qy + h * k3[5],
        qz + h * k3[6],
        p + h * k3[7],
        q + h * k3[8],
        r + h * k3[9],
        tm1,
        a21,
        a31,
        a41,
        j1,
        fx,
        fy,
        fz,
        tx,
        ty,
        tz,
        m1,
        g,
        ixx,
        iyy,
        izz,
        cl,
        cr,
    )
    h6 = h / 6.0
    # position: its derivative is the velocity of each stage
    x += h6 * (vx + 2.0 * (vx + hh * k1[0]) + 2.0 * (vx + hh * k2[0]) + vx + h * k3[0])
    y += h6 * (vy + 2.0 * (vy + hh * k1[1]) + 2.0 * (vy + hh * k2[1]) + vy + h * k3[1])
    z += h6 * (vz + 2.0 * (vz + hh * k1[2]) + 2.0 * (vz + hh * k2[2]) + vz + h * k3[2])
    d0 = h6 * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0])
    d1 = h6 * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1])
    d2 = h6 * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2])
    d3 = h6 * (k1[3] + 2.0 * (k2[3] + k3[3]) + k4[3])
    d4 = h6 * (k1[4] + 2.0 * (k2[4] + k3[4]) + k4[4])
    d5 = h6 * (k1[5] + 2.0 * (k2[5] + k3[5]) + k4[5])
    d6 = h6 * (k1[6] + 2.0 * (k2[6] + k3[6]) + k4[6])
    d7 = h6 * (k1[7] + 2.0 * (k2[7] + k3[7]) + k4[7])
    d8 = h6 * (k1[8] + 2.0 * (k2[8] + k3[8]) + k4[8])
    d9 = h6 * (k1[9] + 2.0 * (k2[9] + k3[9]) + k4[9])
    qw, qx, qy, qz = qw + d3, qx + d4, qy + d5, qz + d6
    inv = 1.0 / math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)  # renormalise
    return (
        x,
        y,
        z,
        vx + d0,
        vy + d1,
        vz + d2,
        qw * inv,
        qx * inv,
        qy * inv,
        qz * inv,
        p + d7,
        q + d8,
        r + d9,
        e1,
        e2,
        e3,
        e4,
    )
