"""The PID sliding surface shared by SMC and STSMC, both loops (eqs 4.4, 4.11, 4.28, 4.45, 4.62,
4.79, 4.96):

    S = Kp e + Ki int(e) dt + Kd de/dt,      e = actual - desired (eq. 4.8)

Anti-windup on the integral, two ways at once:
* clamping: |int(e)| <= integral_limit, always;
* conditional integration: while the axis's output was clipped on the previous tick (by the tilt
  or thrust limit, a torque limit or the mixer), the integral is frozen if this tick's error would
  push the output further into the limit. Every law here has u decreasing in e (the surface
  enters the law as -sign(S), -Kp de/dt, -Ki e), so "further into the limit" is
  saturation_dir * e < 0 with saturation_dir = +1 (clipped at the top) or -1 (at the bottom).
"""

from __future__ import annotations

from flightcore.jit import kernel


@kernel
def integrate_error(
    integral: float, integral_limit: float, e: float, dt_s: float, saturation_dir: float
) -> float:
    """int(e) advanced by e*dt unless frozen by conditional integration, clamped to
    +-integral_limit (the module docstring's two anti-windup rules). The one implementation:
    `PidSurface.integrate`, the SMC and STSMC laws and the compiled flight call it."""
    if saturation_dir == 0.0 or saturation_dir * e > 0.0:
        i = integral + e * dt_s
        return integral_limit if i > integral_limit else (-integral_limit if i < -integral_limit else i)
    return integral


class PidSurface:
    """State of one axis's surface: the clamped error integral (m s or rad s)."""

    __slots__ = ("integral", "integral_limit")

    def __init__(self, integral_limit: float) -> None:
        if not integral_limit > 0.0:
            raise ValueError(f"integral_limit: must be > 0, got {integral_limit!r}")
        self.integral_limit = float(integral_limit)
        self.integral = 0.0

    def reset(self) -> None:
        self.integral = 0.0

    def integrate(self, e: float, dt_s: float, saturation_dir: float = 0.0) -> float:
        """Advance int(e) by e*dt (unless frozen by conditional integration); returns it."""
        self.integral = integrate_error(self.integral, self.integral_limit, e, dt_s, saturation_dir)
        return self.integral

    def value(self, e: float, e_dot: float, kp: float, ki: float, kd: float) -> float:
        """S = kp e + ki int(e) + kd de/dt with the current integral (eq. 4.11)."""
        return kp * e + ki * self.integral + kd * e_dot
