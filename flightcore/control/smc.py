"""Classical sliding-mode control on the PID surface, one axis (Section 4.2.3).

Every axis of the thesis has the same shape. With the axis dynamics written as

    qdd = b u + f(x)        (x, y, z: b = 1/m, f = 0, eqs 4.7/4.24/4.41 with Ux, Uy, Uz;
                             phi: b = 1/Ixx, f = a1 thd psd + a2 thd (eq. 4.58);
                             theta: b = 1/Iyy, f = a3 phd psd - a4 phd (eq. 4.75);
                             psi: b = 1/Izz, f = a5 phd thd (eq. 4.92))

and the constant-rate reaching law S' = -Q sign(S) (eq. 4.17), S' = 0 gives the law

    u = 1/(Kd b) * ( -Q sign(S) + Kd (qdd_d - f) - Kp de/dt - Ki e )

which is eq. 4.19 (x), 4.36 (y), 4.53 (z), 4.70 (phi), 4.87 (theta) and 4.104 (psi); `inertia`
below is 1/b (m or I). sign(S) is the thesis's discontinuous switch by default
(boundary_layer = 0): the chattering it causes is part of what the fuzzy-STSMC comparison
measures. boundary_layer > 0 swaps it for sat(S/boundary_layer), documented but not the default.
"""

from __future__ import annotations

from flightcore.control.gains import AxisLimits, SmcAxisGains
from flightcore.control.surface import PidSurface, integrate_error
from flightcore.jit import kernel


@kernel
def smc_law(
    kp: float,
    ki: float,
    kd: float,
    k: float,
    boundary_layer: float,
    e: float,
    e_dot: float,
    acc_ref: float,
    drift: float,
    inertia: float,
    dt_s: float,
    saturation_dir: float,
    integral: float,
    integral_limit: float,
) -> tuple[float, float, float]:
    """(u, S, new int(e)) of eq. 4.19 and siblings: the one implementation of the SMC axis law
    (`SmcAxis.update` and the compiled flight call it)."""
    integral = integrate_error(integral, integral_limit, e, dt_s, saturation_dir)
    s = kp * e + ki * integral + kd * e_dot  # eq. 4.11
    if boundary_layer > 0.0:
        sw = s / boundary_layer
        sw = 1.0 if sw > 1.0 else (-1.0 if sw < -1.0 else sw)
    else:
        sw = 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)
    # eq. 4.19: u = m/Kd (-Q sign(S) + Kd qdd_d - Kp e' - Ki e), with -Kd f for the attitude
    return inertia / kd * (-k * sw + kd * (acc_ref - drift) - kp * e_dot - ki * e), s, integral


class SmcAxis:
    """One axis of the SMC: its surface state and the last sliding variable."""

    __slots__ = ("last_s", "surface")

    def __init__(self, limits: AxisLimits) -> None:
        self.surface = PidSurface(limits.integral_limit)
        self.last_s = 0.0

    def reset(self) -> None:
        self.surface.reset()
        self.last_s = 0.0

    def update(
        self,
        g: SmcAxisGains,
        e: float,
        e_dot: float,
        acc_ref: float,
        drift: float,
        inertia: float,
        dt_s: float,
        saturation_dir: float,
    ) -> float:
        """u (N or N m) of eq. 4.19 and siblings; advances the surface integral by dt_s."""
        surf = self.surface
        u, self.last_s, surf.integral = smc_law(
            g.kp,
            g.ki,
            g.kd,
            g.k,
            g.boundary_layer,
            e,
            e_dot,
            acc_ref,
            drift,
            inertia,
            dt_s,
            saturation_dir,
            surf.integral,
            surf.integral_limit,
        )
        return u
