"""Flight controllers: the thesis's SMC and STSMC cascades (PID sliding surfaces) and a PX4-style
cascaded PID baseline, all with one interface (`base.Controller`).

One module per concept: `gains` (frozen per-axis gain records, gains.toml), `surface` (the PID
sliding surface with anti-windup), `smc` / `stsmc` (the per-axis laws), `attitude_target`
(Ux, Uy, Uz -> U1, phi_d, theta_d for any yaw), `cascade` (outer + inner loop + mixer), `pid`,
`base` (output record, gain-schedule hook, multi-rate scheduling), `registry` (names ->
factories). The control law imports no I/O.
"""

from flightcore.control.base import Controller, ControlOutput, GainSchedule
from flightcore.control.cascade import CascadeController
from flightcore.control.gains import (
    AXES,
    AxisLimits,
    CascadeLimits,
    GainError,
    PidGains,
    SmcAxisGains,
    StsmcAxisGains,
    default_gains,
    load_gains,
)
from flightcore.control.pid import CascadePid
from flightcore.control.registry import (
    UnknownControllerError,
    controller_names,
    make_controller,
    register_controller,
)

__all__ = [
    "AXES",
    "AxisLimits",
    "CascadeController",
    "CascadeLimits",
    "CascadePid",
    "ControlOutput",
    "Controller",
    "GainError",
    "GainSchedule",
    "PidGains",
    "SmcAxisGains",
    "StsmcAxisGains",
    "UnknownControllerError",
    "controller_names",
    "default_gains",
    "load_gains",
    "make_controller",
    "register_controller",
]
