"""The thesis's quadcopter model: the 12-state state space of Section 3.1.6.

States X1..X12 = (x, x', y, y', z, z', phi, phi', theta, theta', psi, psi'), world ENU, Euler ZYX.

    x''     = (c phi s theta c psi + s phi s psi) U1/m + Fx/m          # eq. 3.46
    y''     = (c phi s theta s psi - s phi c psi) U1/m + Fy/m          # eq. 3.47
    z''     = (c phi c theta) U1/m - g + Fz/m                           # eq. 3.48
    phi''   = (U2 + tx)/Ixx + (Iyy - Izz)/Ixx theta' psi' + J theta' wr/Ixx   # eq. 3.49
    theta'' = (U3 + ty)/Iyy + (Izz - Ixx)/Iyy phi' psi' - J phi' wr/Iyy       # eq. 3.50
    psi''   = (U4 + tz)/Izz + (Ixx - Iyy)/Izz phi' theta'                     # eq. 3.51

U1..U4 come from the *actual* rotor speeds through the forward mixer (eqs 3.5, 3.27-3.29), and
the gyroscopic speed is wr = -w1 + w2 - w3 + w4 (eq. 3.33/3.34, Appendix C.2: rotors 1 and 3 spin
about +z_B, rotors 2 and 4 about -z_B, so each rotor's torque is J w_i (z_B x Omega) with the sign
of its spin). The rotor speeds are the commanded ones clipped to [omega_min, omega_max] (a command
of exactly 0 stops the rotor: `_common.clip_rotor_command`), applied
instantly (no motor lag: that is the full plant's job), held over the step.

External wrench: the force (world frame) enters eqs 3.46-3.48 divided by the TRUE mass; the
torque (body frame) is added to U2..U4. The thesis model already equates body and Euler-angle
accelerations (its small-angle step after eq. 3.45), so the torque is added the same way.

Integration: classical RK4 with equal substeps <= max_step_s; the disturbance is sampled at the
start of each substep and held over it. Ground contact: see `sitl.plant._common`.
Body rates in the returned state are T^-1 (eq. 3.3) times the Euler rates.
The maths is the `rk4_step` kernel (flightcore.jit); `benchmarks.plant` measures the step cost.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from flightcore.jit import kernel
from flightcore.mixer import Mixer
from flightcore.params import VehicleParams
from flightcore.ports import Disturbance
from flightcore.types import Vec4, VehicleState
from sitl.plant._common import check_max_step, clip_rotor_command, substeps

if TYPE_CHECKING:
    from flightcore.compiled_flight import CompiledFlight


class ThesisPlant:
    """12-state Euler-angle plant of Section 3.1.6 (eqs 3.46-3.51). Implements `Plant`."""

    def __init__(
        self, params: VehicleParams, disturbance: Disturbance | None = None, max_step_s: float = 0.001
    ) -> None:
        self.params = params  # TRUE parameters (may differ from the controller's)
        self.disturbance = disturbance
        self.max_step_s = check_max_step(max_step_s)
        self._mixer = Mixer(params)
        self._inv_m = 1.0 / params.mass_kg
        self._g = params.gravity_m_s2
        ixx, iyy, izz, j = (params.ixx_kg_m2, params.iyy_kg_m2, params.izz_kg_m2, params.rotor_inertia_kg_m2)
        # Section 3.1.6 constants: a1, a3, a5, b1..b3; a2, a4 without the wr factor.
        self._a1 = (iyy - izz) / ixx
        self._a3 = (izz - ixx) / iyy
        self._a5 = (ixx - iyy) / izz
        self._b1, self._b2, self._b3 = 1.0 / ixx, 1.0 / iyy, 1.0 / izz
        self._jx = j / ixx
        self._jy = j / iyy
        self.reset(VehicleState.at_rest())

    # -- Plant port -------------------------------------------------------------------------
    def reset(self, state: VehicleState) -> None:
        """Start from `state` (uses its Euler angles and Euler rates; body rates are ignored)."""
        (x, y, z), (vx, vy, vz) = state.position_m, state.velocity_m_s
        (phi, th, psi), (dphi, dth, dpsi) = state.euler_rad, state.euler_rate_rad_s
        self._s = [float(v) for v in (x, vx, y, vy, z, vz, phi, dphi, th, dth, psi, dpsi)]
        if not all(math.isfinite(v) for v in (*self._s, *state.rotor_speed_rad_s, state.t_s)):
            raise ValueError(f"reset state must be finite, got {state!r}")
        self._t = float(state.t_s)
        self._w = tuple(float(w) for w in state.rotor_speed_rad_s)
        self.last_u: Vec4 = self._mixer.forward(self._w)  # type: ignore[arg-type]
        self._rest_if_grounded()

    @property
    def state(self) -> VehicleState:
        x, vx, y, vy, z, vz, phi, dphi, th, dth, psi, dpsi = self._s
        p, q, r = thesis_body_rates(phi, th, dphi, dth, dpsi)
        return VehicleState(
            self._t,
            (x, y, z),
            (vx, vy, vz),
            (phi, th, psi),
            (dphi, dth, dpsi),
            (p, q, r),
            self._w,  # type: ignore[arg-type]
        )

    @property
    def on_ground(self) -> bool:
        return self._s[4] <= 0.0 and self._s[5] <= 0.0

    def step(self, rotor_cmd_rad_s: Vec4, dt_s: float) -> VehicleState:
        w = clip_rotor_command(rotor_cmd_rad_s, self.params)
        self._w = w
        u1, u2, u3, u4 = self.last_u = self._mixer.forward(w)  # eqs 3.5, 3.27-3.29
        wr = -w[0] + w[1] - w[2] + w[3]  # eq. 3.33/3.34
        n, h = substeps(dt_s, self.max_step_s)
        dist = self.disturbance
        fx = fy = fz = tx = ty = tz = 0.0
        for _ in range(n):
            if dist is not None:
                wrench = dist(self._t)
                fx, fy, fz = wrench.force_world_n
                tx, ty, tz = wrench.torque_body_nm
            self._rk4(h, u1, u2 + tx, u3 + ty, u4 + tz, wr, fx, fy, fz)
            self._t += h
            if self._s[4] <= 0.0:
                self._rest_if_grounded()
        return self.state

    def supports_compiled_flight(self) -> bool:
        """Whether `fly_compiled` flies what `step` would: exactly this class (a subclass may
        step differently) and no disturbance schedule (a Python callable)."""
        return type(self) is ThesisPlant and self.disturbance is None

    def fly_compiled(self, flight: CompiledFlight) -> bool:
        """Fly a whole `flightcore.compiled_flight.CompiledFlight` in one compiled call
        (sitl.plant.flight.fly_thesis); False: a controller tick faulted (this plant's state is
        then part-way: reset it before flying again)."""
        from sitl.plant.flight import fly_thesis, thesis_constants

        nsub, h = substeps(flight.dt_s, self.max_step_s)
        s = np.array(self._s, dtype=np.float64)
        w = np.array(self._w, dtype=np.float64)
        done, n_out, t = fly_thesis(s, w, self._t, nsub, h, thesis_constants(self), *flight.kernel_args())
        if done < flight.n:
            return False
        self._s = [float(v) for v in s]
        self._w = (float(w[0]), float(w[1]), float(w[2]), float(w[3]))
        self._t = float(t)
        self.last_u = self._mixer.forward(self._w)
        flight.n_out = int(n_out)
        return True

    # -- internals --------------------------------------------------------------------------
    def _rest_if_grounded(self) -> None:
        s = self._s
        if s[4] <= 0.0 and s[5] <= 0.0:  # ground contact: _common module docstring
            s[:] = thesis_resting(s[0], s[2], s[10])

    def _rk4(
        self, h: float, u1: float, u2: float, u3: float, u4: float, wr: float, fx: float, fy: float, fz: float
    ) -> None:
        m1 = self._inv_m
        s = self._s
        x, vx, y, vy, z, vz, phi, dphi, th, dth, psi, dpsi = rk4_step(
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
            fx * m1,
            fy * m1,
            fz * m1 - self._g,
            self._a1,
            self._a3,
            self._a5,
            u2 * self._b1,
            u3 * self._b2,
            u4 * self._b3,
            self._jx * wr,
            self._jy * wr,
        )
        self._s = [x, vx, y, vy, z, vz, phi, dphi, th, dth, psi, dpsi]


@kernel
def thesis_body_rates(
    phi: float, th: float, dphi: float, dth: float, dpsi: float
) -> tuple[float, float, float]:
    """eq. 3.3: body rates (p, q, r) = T^-1 * Euler rates."""
    sphi, cphi = math.sin(phi), math.cos(phi)
    sth, cth = math.sin(th), math.cos(th)
    return dphi - sth * dpsi, cphi * dth + sphi * cth * dpsi, -sphi * dth + cphi * cth * dpsi


@kernel
def thesis_resting(
    x: float, y: float, psi: float
) -> tuple[float, float, float, float, float, float, float, float, float, float, float, float]:
    """The state of a vehicle resting on the ground at (x, y) with heading psi (ground contact:
    `_common` module docstring): level, still, z = 0."""
    return (x, 0.0, y, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, psi, 0.0)


@kernel
def rk4_step(
    h: float,
    x: float,
    vx: float,
    y: float,
    vy: float,
    z: float,
    vz: float,
    phi: float,
    dphi: float,
    th: float,
    dth: float,
    psi: float,
    dpsi: float,
    tm: float,
    fxm: float,
    fym: float,
    fzm: float,
    a1: float,
    a3: float,
    a5: float,
    c2: float,
    c3: float,
    c4: float,
    g2: float,
    g3: float,
) -> tuple[float, float, float, float, float, float, float, float, float, float, float, float]:
    """One classical RK4 step of eqs 3.46-3.51 over h with the inputs held: the state after it.

    tm = U1/m; f*m = F/m (fzm with -g); c2..c4 = (U2..U4 + torque)/I; g2, g3 = J wr / Ixx, Iyy.
    The one implementation of the thesis plant's dynamics (compiled by `flightcore.jit`)."""
    sin, cos = math.sin, math.cos
    hh = 0.5 * h
    # stage 1
    sp, cp, st, ct, ss, cs = sin(phi), cos(phi), sin(th), cos(th), sin(psi), cos(psi)
    ax1 = (cp * st * cs + sp * ss) * tm + fxm  # eq. 3.46
    ay1 = (cp * st * ss - sp * cs) * tm + fym  # eq. 3.47
    az1 = cp * ct * tm + fzm  # eq. 3.48
    pp1 = c2 + a1 * dth * dpsi + g2 * dth  # eq. 3.49
    tt1 = c3 + a3 * dphi * dpsi - g3 * dphi  # eq. 3.50
    ss1 = c4 + a5 * dphi * dth  # eq. 3.51
    # stage 2
    vx2, vy2, vz2 = vx + hh * ax1, vy + hh * ay1, vz + hh * az1
    dp2, dt2, ds2 = dphi + hh * pp1, dth + hh * tt1, dpsi + hh * ss1
    p2, t2, s2 = phi + hh * dphi, th + hh * dth, psi + hh * dpsi
    sp, cp, st, ct, ss, cs = sin(p2), cos(p2), sin(t2), cos(t2), sin(s2), cos(s2)
    ax2 = (cp * st * cs + sp * ss) * tm + fxm
    ay2 = (cp * st * ss - sp * cs) * tm + fym
    az2 = cp * ct * tm + fzm
    pp2 = c2 + a1 * dt2 * ds2 + g2 * dt2
    tt2 = c3 + a3 * dp2 * ds2 - g3 * dp2
    ss2 = c4 + a5 * dp2 * dt2
    # stage 3
    vx3, vy3, vz3 = vx + hh * ax2, vy + hh * ay2, vz + hh * az2
    dp3, dt3, ds3 = dphi + hh * pp2, dth + hh * tt2, dpsi + hh * ss2
    p3, t3, s3 = phi + hh * dp2, th + hh * dt2, psi + hh * ds2
    sp, cp, st, ct, ss, cs = sin(p3), cos(p3), sin(t3), cos(t3), sin(s3), cos(s3)
    ax3 = (cp * st * cs + sp * ss) * tm + fxm
    ay3 = (cp * st * ss - sp * cs) * tm + fym
    az3 = cp * ct * tm + fzm
    pp3 = c2 + a1 * dt3 * ds3 + g2 * dt3
    tt3 = c3 + a3 * dp3 * ds3 - g3 * dp3
    ss3 = c4 + a5 * dp3 * dt3
    # stage 4
    vx4, vy4, vz4 = vx + h * ax3, vy + h * ay3, vz + h * az3
    dp4, dt4, ds4 = dphi + h * pp3, dth + h * tt3, dpsi + h * ss3
    p4, t4, s4 = phi + h * dp3, th + h * dt3, psi + h * ds3
    sp, cp, st, ct, ss, cs = sin(p4), cos(p4), sin(t4), cos(t4), sin(s4), cos(s4)
    ax4 = (cp * st * cs + sp * ss) * tm + fxm
    ay4 = (cp * st * ss - sp * cs) * tm + fym
    az4 = cp * ct * tm + fzm
    pp4 = c2 + a1 * dt4 * ds4 + g2 * dt4
    tt4 = c3 + a3 * dp4 * ds4 - g3 * dp4
    ss4 = c4 + a5 * dp4 * dt4

    h6 = h / 6.0
    return (
        x + h6 * (vx + 2.0 * (vx2 + vx3) + vx4),
        vx + h6 * (ax1 + 2.0 * (ax2 + ax3) + ax4),
        y + h6 * (vy + 2.0 * (vy2 + vy3) + vy4),
        vy + h6 * (ay1 + 2.0 * (ay2 + ay3) + ay4),
        z + h6 * (vz + 2.0 * (vz2 + vz3) + vz4),
        vz + h6 * (az1 + 2.0 * (az2 + az3) + az4),
        phi + h6 * (dphi + 2.0 * (dp2 + dp3) + dp4),
        dphi + h6 * (pp1 + 2.0 * (pp2 + pp3) + pp4),
        th + h6 * (dth + 2.0 * (dt2 + dt3) + dt4),
        dth + h6 * (tt1 + 2.0 * (tt2 + tt3) + tt4),
        psi + h6 * (dpsi + 2.0 * (ds2 + ds3) + ds4),
        dpsi + h6 * (ss1 + 2.0 * (ss2 + ss3) + ss4),
    )
