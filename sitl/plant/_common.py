"""Helpers shared by the two plants: command checking, substep sizing, ground contact.

Ground contact (both plants). The ground is the plane z = 0 (ENU, z up). After every RK4
substep, if z <= 0 and the vertical speed is <= 0 the vehicle is *resting*: z is set to 0, the
velocity and the body/Euler rates to zero and roll and pitch to zero (the landing gear holds it
level; the heading is kept). The contact is perfectly inelastic and the friction holds it in
place. So a vehicle on the ground stays there until the net vertical force (thrust, which is
vertical while resting, plus any external force) exceeds its weight; then z and vz become
positive during the substep and it lifts off. A touchdown at speed simply stops the vehicle.
"""

from __future__ import annotations

import math

from flightcore.jit import kernel
from flightcore.params import VehicleParams
from flightcore.types import Vec4


def clip_rotor_command(cmd_rad_s: Vec4, params: VehicleParams) -> Vec4:
    """Rotor-speed command clipped to [omega_min, omega_max]; NaN/inf is an error, named.

    A command of exactly 0 means "motor stopped" (disarmed: the ESC gets no PWM) and stays 0, so
    a disarmed vehicle's rotors stand still (the full plant spins them down through its motor
    lag); any other command is an ESC running at least at its idle speed omega_min."""
    if len(cmd_rad_s) != 4:
        raise ValueError(f"rotor command must have 4 speeds, got {len(cmd_rad_s)}")
    lo, hi = params.omega_min_rad_s, params.omega_max_rad_s
    c1, c2, c3, c4 = float(cmd_rad_s[0]), float(cmd_rad_s[1]), float(cmd_rad_s[2]), float(cmd_rad_s[3])
    if (c1 + c2 + c3 + c4) - (c1 + c2 + c3 + c4) != 0.0:  # a NaN or +-inf among them (or finite
        # speeds whose sum overflows: the loop then finds none to reject); unrolled for the tick
        for i, c in enumerate((c1, c2, c3, c4)):
            if c - c != 0.0:
                raise ValueError(
                    f"rotor command {i + 1} is {c!r}: the controller must give a "
                    "finite speed (flightcore.mixer.Mixer.inverse never returns NaN)"
                )
    return clip_rotor_speeds(c1, c2, c3, c4, lo, hi)


@kernel
def clip_rotor_speeds(c1: float, c2: float, c3: float, c4: float, lo: float, hi: float) -> Vec4:
    """Finite commands clipped to [lo, hi], exactly 0 kept (stopped): `clip_rotor_command`'s
    rule, the one implementation (the compiled flight calls it too)."""
    return (
        0.0 if c1 == 0.0 else (lo if c1 < lo else (hi if c1 > hi else c1)),
        0.0 if c2 == 0.0 else (lo if c2 < lo else (hi if c2 > hi else c2)),
        0.0 if c3 == 0.0 else (lo if c3 < lo else (hi if c3 > hi else c3)),
        0.0 if c4 == 0.0 else (lo if c4 < lo else (hi if c4 > hi else c4)),
    )


def substeps(dt_s: float, max_step_s: float) -> tuple[int, float]:
    """(n, h): the fewest equal RK4 substeps h <= max_step_s covering dt_s."""
    if not (dt_s > 0.0) or math.isinf(dt_s):
        raise ValueError(f"dt_s must be a positive finite time, got {dt_s!r}")
    n = max(1, math.ceil(dt_s / max_step_s - 1e-9))
    return n, dt_s / n


def check_max_step(max_step_s: float) -> float:
    if not (max_step_s > 0.0) or math.isinf(max_step_s):
        raise ValueError(f"max_step_s must be a positive finite time, got {max_step_s!r}")
    return float(max_step_s)
