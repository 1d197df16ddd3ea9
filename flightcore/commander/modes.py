"""The PX4 flight-mode state machine: which mode changes are allowed, and why one is refused.

Follows PX4's mode requirements (`src/modules/commander/ModeUtil/mode_requirements.cpp` and the
mode pages on docs.px4.io): every mode we fly needs a local position estimate; AUTO.MISSION needs
a valid mission; AUTO.RTL needs home; OFFBOARD needs a setpoint younger than COM_OF_LOSS_T
(`offboardCheck.cpp`); AUTO.LAND and AUTO.RTL cannot be armed into. Manual modes (MANUAL,
ALTCTL, STABILIZED, ACRO) need a stick input this vehicle does not have, so they are refused as
PX4 refuses them without RC ("No manual control input"). POSCTL is offered as a position hold
(the sticks it would read are centred).
"""

from __future__ import annotations

from dataclasses import dataclass

from flightcore.api.vehicle import FlightMode

SUPPORTED_MODES = frozenset(
    {
        FlightMode.POSCTL,
        FlightMode.AUTO_TAKEOFF,
        FlightMode.AUTO_LOITER,
        FlightMode.AUTO_MISSION,
        FlightMode.AUTO_RTL,
        FlightMode.AUTO_LAND,
        FlightMode.OFFBOARD,
    }
)
MANUAL_MODES = frozenset({FlightMode.MANUAL, FlightMode.ALTCTL, FlightMode.STABILIZED, FlightMode.ACRO})
NOT_ARMABLE = frozenset({FlightMode.AUTO_LAND, FlightMode.AUTO_RTL})


@dataclass(frozen=True, slots=True)
class ModeContext:
    armed: bool
    landed: bool
    local_position_valid: bool
    home_set: bool
    mission_valid: bool
    offboard_setpoint_age_s: float | None  # None: never received
    offboard_loss_timeout_s: float


def mode_refusal(target: FlightMode, ctx: ModeContext) -> str | None:
    """None if switching to `target` is allowed now, else the reason (a STATUSTEXT line)."""
    if target in MANUAL_MODES:
        return f"Mode {target.name} requires manual control input (no RC on this vehicle)"
    if target not in SUPPORTED_MODES:
        return f"Mode {target.name} is not supported"
    if not ctx.local_position_valid:
        return f"Mode {target.name} requires a local position estimate"
    if target is FlightMode.AUTO_MISSION and not ctx.mission_valid:
        return "Mode AUTO_MISSION requires a valid mission (upload one first)"
    if target is FlightMode.AUTO_RTL and not ctx.home_set:
        return "Mode AUTO_RTL requires a home position"
    if target is FlightMode.OFFBOARD:
        age = ctx.offboard_setpoint_age_s
        if age is None:
            return "Mode OFFBOARD requires a setpoint stream (none received)"
        if age > ctx.offboard_loss_timeout_s:
            return (
                f"Mode OFFBOARD requires a setpoint stream (last setpoint {age:.1f} s ago "
                f"> COM_OF_LOSS_T {ctx.offboard_loss_timeout_s:.1f} s)"
            )
    return None


def arming_refusal_for_mode(mode: FlightMode, ctx: ModeContext) -> str | None:
    """Modes that cannot be armed into (PX4: Land, Return; a stale offboard stream; no mission)."""
    if mode in NOT_ARMABLE:
        return f"arming in {mode.name} is not allowed"
    return mode_refusal(mode, ctx)
