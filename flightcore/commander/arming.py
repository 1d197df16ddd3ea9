"""Pre-arm checks and the automatic disarm timers (PX4 `HealthAndArmingChecks`, COM_DISARM_*)."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class ArmingContext:
    """Everything the pre-arm checks look at, gathered by the commander at the moment of arming."""

    estimator_healthy: bool
    gps_fix_type: int  # GPS_FIX_TYPE: 3 = 3D fix
    gps_required: bool  # COM_ARM_WO_GPS == 0
    home_set: bool
    battery_remaining: float  # 0..1, NaN = not measured
    battery_min: float  # fraction below which arming is refused
    landed: bool
    mode_can_arm: bool
    mode_reason: str = ""


def arming_failures(ctx: ArmingContext) -> list[str]:
    """The reasons arming is refused (empty list = may arm). Texts follow PX4's "Preflight Fail"."""
    out: list[str] = []
    if not ctx.landed:
        out.append("Arming denied: vehicle not landed")
    if not ctx.estimator_healthy:
        out.append("Preflight Fail: attitude/position estimate not valid")
    if ctx.gps_required and ctx.gps_fix_type < 3:
        out.append(f"Preflight Fail: GPS fix too low (fix type {ctx.gps_fix_type}, need 3D)")
    if not ctx.home_set:
        out.append("Preflight Fail: home position not set")
    # NaN = not measured (flightcore.commander.battery): no check, as PX4 with no battery configured
    if not math.isnan(ctx.battery_remaining) and ctx.battery_remaining < ctx.battery_min:
        out.append(
            f"Preflight Fail: battery low ({ctx.battery_remaining * 100:.0f}% < {ctx.battery_min * 100:.0f}%)"
        )
    if not ctx.mode_can_arm:
        out.append(f"Arming denied: {ctx.mode_reason or 'mode does not allow arming'}")
    return out


class AutoDisarm:
    """COM_DISARM_LAND (disarm this long after landing) and COM_DISARM_PRFLT (disarm when armed on
    the ground without taking off). Feed it every tick; `should_disarm` says why, or None."""

    def __init__(self) -> None:
        self._landed_since: float | None = None
        self._armed_since: float | None = None
        self._has_flown = False

    def on_arm(self, t_s: float) -> None:
        self._armed_since = t_s
        self._landed_since = None
        self._has_flown = False

    def update(
        self, t_s: float, armed: bool, landed: bool, disarm_land_s: float, disarm_preflight_s: float
    ) -> str | None:
        if not armed:
            self._landed_since = None
            self._armed_since = None
            return None
        if self._armed_since is None:
            self._armed_since = t_s
        if not landed:
            self._has_flown = True
            self._landed_since = None
            return None
        if self._landed_since is None:
            self._landed_since = t_s
        if self._has_flown:
            if disarm_land_s > 0.0 and t_s - self._landed_since >= disarm_land_s:
                return "Disarmed by landing"
        elif disarm_preflight_s > 0.0 and t_s - self._armed_since >= disarm_preflight_s:
            return "Disarmed by auto preflight disarming"
        return None
