"""HEARTBEAT encoding as PX4 sends it (docs/references.md P1; PX4 `streams/HEARTBEAT.hpp`).

`custom_mode = (main << 16) | (sub << 24)` (FlightMode.custom_mode), low 16 bits zero so QGC's
whole-word lookup never shows "Unknown" (docs/references.md P7.7). `base_mode` follows PX4's
vehicle_control_mode flags as pymavlink's `px4_map` lists them (docs/references.md P7.8):

    MANUAL, STABILIZED, ALTCTL, POSCTL   CUSTOM | MANUAL_INPUT | STABILIZE          = 81
    ACRO                                 CUSTOM | MANUAL_INPUT                      = 65
    AUTO.* and OFFBOARD                  CUSTOM | AUTO | GUIDED | STABILIZE         = 29
    + SAFETY_ARMED (128) when armed

`system_status`: STANDBY disarmed, ACTIVE armed, CRITICAL armed in a failsafe.
"""

from __future__ import annotations

from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from flightcore.api.vehicle import FlightMode

_MANUAL_LIKE = {FlightMode.MANUAL, FlightMode.STABILIZED, FlightMode.ALTCTL, FlightMode.POSCTL}
_CUSTOM: int = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
_AUTO_FLAGS = (
    mavlink.MAV_MODE_FLAG_AUTO_ENABLED
    | mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
    | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
)


def base_mode(mode: FlightMode, armed: bool) -> int:
    flags: int = _CUSTOM
    if mode in _MANUAL_LIKE:
        flags |= mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
    elif mode is FlightMode.ACRO:
        flags |= mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
    else:  # AUTO.* and OFFBOARD
        flags |= _AUTO_FLAGS
    if armed:
        flags |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    return flags


def system_status(armed: bool, failsafe: bool = False) -> int:
    if not armed:
        return int(mavlink.MAV_STATE_STANDBY)
    return int(mavlink.MAV_STATE_CRITICAL if failsafe else mavlink.MAV_STATE_ACTIVE)


@dataclass(frozen=True, slots=True)
class HeartbeatState:
    """What a heartbeat says; a change of it triggers an immediate extra beat."""

    mode: FlightMode
    armed: bool
    failsafe: bool = False

    def message(self) -> mavlink.MAVLink_heartbeat_message:
        return mavlink.MAVLink_heartbeat_message(
            mavlink.MAV_TYPE_QUADROTOR,
            mavlink.MAV_AUTOPILOT_PX4,
            base_mode(self.mode, self.armed),
            self.mode.custom_mode,
            system_status(self.armed, self.failsafe),
            3,
        )


def camera_heartbeat() -> mavlink.MAVLink_heartbeat_message:
    """The camera component's beat: MAV_TYPE_CAMERA, autopilot INVALID (docs/references.md P3b,
    observed with MAVSDK)."""
    return mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_CAMERA, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE, 3
    )


class HeartbeatScheduler:
    """1 Hz beats (app time) plus an immediate one when `HeartbeatState` changes."""

    def __init__(self, interval_s: float = 1.0) -> None:
        self.interval_s = interval_s
        self._next_s: float | None = None
        self._last: HeartbeatState | None = None
        self.extra_beats = 0

    def due(self, now_s: float, state: HeartbeatState) -> bool:
        changed = self._last is not None and state != self._last
        if self._next_s is None or now_s >= self._next_s or changed:
            if changed and not (self._next_s is None or now_s >= self._next_s):
                self.extra_beats += 1
            self._last = state
            # Re-phase after an extra beat: the next regular one is a full interval later.
            self._next_s = (
                now_s + self.interval_s
                if self._next_s is None or changed
                else max(self._next_s + self.interval_s, now_s + 0.5 * self.interval_s)
            )
            return True
        return False
