"""Failsafes: GCS link loss, offboard setpoint loss, geofence breach and low battery.

Each monitor is latched: it fires once when its condition starts (and again only after the
condition has cleared), and every decision carries the STATUSTEXT that announces it. Actions are
PX4's per parameter (values from PX4's parameter metadata):

- GCS link loss after COM_DL_LOSS_T s without a GCS HEARTBEAT -> NAV_DLL_ACT
  (0 disabled, 1 Hold, 2 Return, 3 Land, 5 Terminate, 6 Disarm). Only after a GCS was heard once.
- Offboard loss after COM_OF_LOSS_T s without a valid setpoint while in OFFBOARD -> COM_OBL_RC_ACT
  (0 Position, 1 Altitude, 2 Manual: all a position hold without RC; 3 Return, 4 Land, 5 Hold,
  6 Terminate, 7 Disarm).
- Geofence: horizontal distance from home > GF_MAX_HOR_DIST or height above home >
  GF_MAX_VER_DIST (0 = off) -> GF_ACTION (0 None, 1 Warning, 2 Hold, 3 Return, 4 Terminate, 5 Land).
- Battery: below BAT_LOW_THR a warning; below BAT_CRIT_THR / BAT_EMERGEN_THR the action of
  COM_LOW_BAT_ACT (0 Warning, 2 Land at critical, 3 Return at critical and Land at emergency).
- Position estimate lost for COM_POS_FS_DELAY s in the air -> Land (PX4 descends on its
  altitude estimate when it has no position; our land reference works the same way).
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable
from dataclasses import dataclass

from flightcore.api.vehicle import FlightMode
from flightcore.types import Vec3

# MAV_SEVERITY
SEV_EMERGENCY, SEV_ALERT, SEV_CRITICAL, SEV_ERROR, SEV_WARNING, SEV_NOTICE, SEV_INFO = range(7)


class Action(enum.Enum):
    NONE = 0
    WARN = 1
    POSITION = 2  # POSCTL hold (what PX4's "Position mode" is with centred sticks)
    HOLD = 3
    RTL = 4
    LAND = 5
    TERMINATE = 6
    DISARM = 7


_DLL = {0: Action.NONE, 1: Action.HOLD, 2: Action.RTL, 3: Action.LAND, 5: Action.TERMINATE, 6: Action.DISARM}
_OBL = {
    0: Action.POSITION,
    1: Action.POSITION,
    2: Action.POSITION,
    3: Action.RTL,
    4: Action.LAND,
    5: Action.HOLD,
    6: Action.TERMINATE,
    7: Action.DISARM,
}
_GF = {0: Action.NONE, 1: Action.WARN, 2: Action.HOLD, 3: Action.RTL, 4: Action.TERMINATE, 5: Action.LAND}
_WORDS = {
    Action.NONE: "no action",
    Action.WARN: "warning only",
    Action.POSITION: "Position hold",
    Action.HOLD: "Hold",
    Action.RTL: "Return",
    Action.LAND: "Land",
    Action.TERMINATE: "Terminate",
    Action.DISARM: "Disarm",
}


@dataclass(frozen=True, slots=True)
class FailsafeInputs:
    t_s: float
    armed: bool
    landed: bool
    mode: FlightMode
    last_gcs_heartbeat_s: float | None  # None: no GCS heard yet
    last_offboard_setpoint_s: float | None
    position_rel_home_m: Vec3  # ENU from home
    battery_remaining: float  # 0..1, NaN = not measured (no battery failsafe)
    estimator_healthy: bool = True


@dataclass(frozen=True, slots=True)
class FailsafeDecision:
    source: str  # "gcs_link", "offboard", "geofence", "battery"
    action: Action
    severity: int
    text: str


def _overrides(action: Action, mode: FlightMode) -> bool:
    """Whether `action` should replace what `mode` is doing: never downgrade a landing or a return
    (PX4 keeps landing if the fence is crossed during Land, and keeps returning during RTL)."""
    if action in (Action.NONE, Action.WARN):
        return False
    if mode is FlightMode.AUTO_LAND:
        return action in (Action.TERMINATE, Action.DISARM)
    if mode is FlightMode.AUTO_RTL:
        return action in (Action.LAND, Action.TERMINATE, Action.DISARM)
    return True


class FailsafeMonitor:
    def __init__(self) -> None:
        self._gcs_lost = False
        self._offboard_lost = False
        self._fence_breached = False
        self._battery_level = 0  # 0 ok, 1 low, 2 critical, 3 emergency
        self._unhealthy_since: float | None = None
        self._position_lost = False

    def update(self, x: FailsafeInputs, param: Callable[[str], float]) -> list[FailsafeDecision]:
        out: list[FailsafeDecision] = []
        airborne = x.armed and not x.landed

        # --- GCS link ---------------------------------------------------------------------
        if x.last_gcs_heartbeat_s is not None:
            silent = x.t_s - x.last_gcs_heartbeat_s
            timeout = param("COM_DL_LOSS_T")
            if not self._gcs_lost and silent > timeout:
                self._gcs_lost = True
                act = _DLL.get(int(param("NAV_DLL_ACT")), Action.NONE)
                if airborne and act is not Action.NONE:
                    out.append(
                        FailsafeDecision(
                            "gcs_link",
                            act if _overrides(act, x.mode) else Action.WARN,
                            SEV_CRITICAL,
                            f"Failsafe: GCS connection lost ({silent:.0f} s > COM_DL_LOSS_T), "
                            f"activating {_WORDS[act]} (NAV_DLL_ACT={int(param('NAV_DLL_ACT'))})",
                        )
                    )
                else:
                    out.append(FailsafeDecision("gcs_link", Action.WARN, SEV_WARNING, "GCS connection lost"))
            elif self._gcs_lost and silent <= timeout:
                self._gcs_lost = False
                out.append(FailsafeDecision("gcs_link", Action.NONE, SEV_INFO, "GCS connection regained"))

        # --- offboard ------------------------------------------------------------------------
        if x.mode is FlightMode.OFFBOARD and x.armed:
            age = math.inf if x.last_offboard_setpoint_s is None else x.t_s - x.last_offboard_setpoint_s
            if not self._offboard_lost and age > param("COM_OF_LOSS_T"):
                self._offboard_lost = True
                act = _OBL.get(int(param("COM_OBL_RC_ACT")), Action.POSITION)
                out.append(
                    FailsafeDecision(
                        "offboard",
                        act,
                        SEV_CRITICAL,
                        f"Failsafe: no offboard setpoint for {age:.1f} s (COM_OF_LOSS_T), "
                        f"activating {_WORDS[act]} (COM_OBL_RC_ACT={int(param('COM_OBL_RC_ACT'))})",
                    )
                )
        else:
            self._offboard_lost = False

        # --- geofence --------------------------------------------------------------------
        px, py, pz = x.position_rel_home_m
        max_h, max_v = param("GF_MAX_HOR_DIST"), param("GF_MAX_VER_DIST")
        hor = math.hypot(px, py)
        breach = ""
        if max_h > 0.0 and hor > max_h:
            breach = f"horizontal distance {hor:.1f} m > GF_MAX_HOR_DIST {max_h:.1f} m"
        elif max_v > 0.0 and pz > max_v:
            breach = f"height {pz:.1f} m > GF_MAX_VER_DIST {max_v:.1f} m"
        if breach and not self._fence_breached and x.armed:
            self._fence_breached = True
            act = _GF.get(int(param("GF_ACTION")), Action.NONE)
            if act is not Action.NONE:
                if not airborne and act not in (Action.WARN,):
                    act = Action.WARN
                out.append(
                    FailsafeDecision(
                        "geofence",
                        act if (act is Action.WARN or _overrides(act, x.mode)) else Action.WARN,
                        SEV_CRITICAL,
                        f"Geofence breached: {breach}, activating {_WORDS[act]} "
                        f"(GF_ACTION={int(param('GF_ACTION'))})",
                    )
                )
        elif not breach:
            self._fence_breached = False

        # --- position estimate ---------------------------------------------------------------
        if x.estimator_healthy or not airborne:
            if self._position_lost and x.estimator_healthy:
                out.append(
                    FailsafeDecision("estimator", Action.NONE, SEV_INFO, "Position estimate recovered")
                )
            self._unhealthy_since = None
            self._position_lost = False if x.estimator_healthy else self._position_lost
        else:
            if self._unhealthy_since is None:
                self._unhealthy_since = x.t_s
            if not self._position_lost and x.t_s - self._unhealthy_since >= param("COM_POS_FS_DELAY"):
                self._position_lost = True
                act = Action.LAND if _overrides(Action.LAND, x.mode) else Action.WARN
                out.append(
                    FailsafeDecision(
                        "estimator", act, SEV_CRITICAL, "Failsafe: position estimate lost, activating Land"
                    )
                )

        # --- battery ---------------------------------------------------------------------
        rem = x.battery_remaining
        if math.isnan(rem):  # not measured (flightcore.commander.battery): no battery failsafe,
            return out  # and the level reached so far is kept until a reading comes back
        level = (
            3
            if rem < param("BAT_EMERGEN_THR")
            else 2
            if rem < param("BAT_CRIT_THR")
            else 1
            if rem < param("BAT_LOW_THR")
            else 0
        )
        if level > self._battery_level:
            self._battery_level = level
            mode_code = int(param("COM_LOW_BAT_ACT"))
            act = Action.WARN
            if level == 2 and mode_code == 2:
                act = Action.LAND
            elif level == 2 and mode_code == 3:
                act = Action.RTL
            elif level == 3 and mode_code in (2, 3):
                act = Action.LAND
            if not airborne or not _overrides(act, x.mode):
                act = Action.WARN if act is not Action.NONE else act
            name = {1: "Low", 2: "Critical", 3: "Emergency"}[level]
            sev = SEV_WARNING if level == 1 else SEV_CRITICAL if level == 2 else SEV_EMERGENCY
            what = "" if act is Action.WARN else f", activating {_WORDS[act]} (COM_LOW_BAT_ACT={mode_code})"
            out.append(
                FailsafeDecision(
                    "battery", act, sev, f"{name} battery level: {rem * 100:.0f}% remaining{what}"
                )
            )
        elif level < self._battery_level and level == 0:
            self._battery_level = 0  # recharged / new pack (simulation reset)
        return out
