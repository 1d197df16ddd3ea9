"""Super-twisting sliding-mode control on the PID surface, one axis (Section 4.3, eqs 4.109-4.144).

Same structure as `smc.py` (u = 1/(Kd b) (reaching + Kd (qdd_d - f) - Kp e' - Ki e)), with the
super-twisting reaching law in place of -Q sign(S):

    S' = -k1 |S|^(1/2) sign(S) - nu,      nu = int k2 sign(S) dt

docs/thesis.md slip 5: the thesis writes the second term k2 int sign(S) dt (k2 outside the integral).
We use nu = int k2 sign(S) dt — k2 inside — which is the same for fixed gains and the usual form
when k2 changes in time (the fuzzy tuner changes it every tick): a change of k2 then changes the
rate at which nu moves, never makes nu jump. nu is kept bounded two ways, like the surface
integral: |nu| <= nu_limit (clamp), and it is frozen while the output is clipped in the direction
it would push (nu enters u with a minus sign, so frozen when saturation_dir * sign(S) < 0).

Eq. 4.111 (x) and siblings 4.117 (y), 4.123 (z), 4.129 (phi), 4.135 (theta), 4.141 (psi).
"""

from __future__ import annotations

import math

from flightcore.control.gains import AxisLimits, StsmcAxisGains
from flightcore.control.surface import PidSurface, integrate_error
from flightcore.jit import kernel


@kernel
def stsmc_law(
    kp: float,
    ki: float,
    kd: float,
    k1: float,
    k2: float,
    e: float,
    e_dot: float,
    acc_ref: float,
    drift: float,
    inertia: float,
    dt_s: float,
    saturation_dir: float,
    integral: float,
    integral_limit: float,
    nu: float,
    nu_limit: float,
) -> tuple[float, float, float, float]:
    """(u, S, new int(e), new nu) of eq. 4.111 and siblings: the one implementation of the STSMC
    axis law (`StsmcAxis.update` and the compiled flight call it)."""
    integral = integrate_error(integral, integral_limit, e, dt_s, saturation_dir)
    s = kp * e + ki * integral + kd * e_dot  # eq. 4.11
    sgn = 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)
    # eq. 4.111: u = m/Kd (-k1 |S|^1/2 sign(S) - int k2 sign(S) dt + Kd qdd_d - Kp e' - Ki e)
    u = inertia / kd * (-k1 * math.sqrt(abs(s)) * sgn - nu + kd * (acc_ref - drift) - kp * e_dot - ki * e)
    # nu' = k2 sign(S) (docs/thesis.md slip 5), explicit Euler after use; clamped, frozen into saturation.
    if saturation_dir == 0.0 or saturation_dir * sgn > 0.0:
        nu += k2 * sgn * dt_s
        nu = nu_limit if nu > nu_limit else (-nu_limit if nu < -nu_limit else nu)
    return u, s, integral, nu


class StsmcAxis:
    """One axis of the STSMC: surface integral, super-twisting integral nu, last S."""

    __slots__ = ("last_s", "nu", "nu_limit", "surface")

    def __init__(self, limits: AxisLimits) -> None:
        self.surface = PidSurface(limits.integral_limit)
        self.nu_limit = limits.nu_limit
        self.nu = 0.0
        self.last_s = 0.0

    def reset(self) -> None:
        self.surface.reset()
        self.nu = 0.0
        self.last_s = 0.0

    def surface_preview(self, g: StsmcAxisGains, e: float, e_dot: float) -> float:
        """S at this tick's error with gains g, before the integral advances (for schedules)."""
        return g.kp * e + g.ki * self.surface.integral + g.kd * e_dot

    def update(
        self,
        g: StsmcAxisGains,
        e: float,
        e_dot: float,
        acc_ref: float,
        drift: float,
        inertia: float,
        dt_s: float,
        saturation_dir: float,
    ) -> float:
        """u (N or N m) of eq. 4.111 and siblings; advances int(e) and nu by dt_s."""
        surf = self.surface
        u, self.last_s, surf.integral, self.nu = stsmc_law(
            g.kp,
            g.ki,
            g.kd,
            g.k1,
            g.k2,
            e,
            e_dot,
            acc_ref,
            drift,
            inertia,
            dt_s,
            saturation_dir,
            surf.integral,
            surf.integral_limit,
            self.nu,
            self.nu_limit,
        )
        return u
