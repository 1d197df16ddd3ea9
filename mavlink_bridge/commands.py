"""The command protocol: COMMAND_LONG / COMMAND_INT / SET_MODE -> the vehicle's `CommandTarget`
ports (flightcore.api.vehicle), one ACK each.

PX4 semantics (docs/references.md P3; `Commander.cpp handle_command`):

* exactly one COMMAND_ACK per command, from the addressed component, with `target_system` /
  `target_component` = the *sender's* header ids (docs/references.md P7.4);
* commands addressed to system 1 (or 0 = broadcast) and component 1 or 0 are the autopilot's;
* retries are idempotent: MAVSDK resends the very same packet after 0.5 s (confirmation stays 0)
  up to 3 times, so a command equal to the sender's previous one (same id, same params,
  confirmation not lower) within `retry_window_s` of app time, whose earlier execution was
  ACCEPTED and whose effect still holds (still armed / disarmed / in the mode it set), is
  answered with the cached result and *not* executed again. A refused command, or one whose
  effect has since been undone (the vehicle auto-disarmed), is evaluated afresh;
* a parameter that must carry a value but is NaN -> DENIED, with a STATUSTEXT naming it;
* anything we do not implement -> UNSUPPORTED.

Message requests (REQUEST_MESSAGE 512, SET/GET_MESSAGE_INTERVAL 511/510 and the legacy
REQUEST_* commands MAVSDK alternates with, docs/references.md P2c) are served by a `RequestHandler`
(the server), never de-duplicated: a retry means the reply got lost, so it is sent again.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar, Protocol

from pymavlink.dialects.v20 import common as mavlink

from flightcore.api.vehicle import (
    GLOBAL_FRAMES,
    CameraPort,
    CommandOutcome,
    CommandPort,
    CommandResult,
    FlightMode,
    ParameterPort,
    StatePort,
    VehicleTelemetry,
)
from mavlink_bridge.mavtypes import MAVLinkMessage

M = mavlink
FORCE_MAGIC = 21196  # COMPONENT_ARM_DISARM param2: skip checks / disarm in flight
INT32_MAX = 2**31 - 1

# Legacy request commands -> the message they ask for (PX4 mavlink_receiver.cpp).
LEGACY_REQUESTS = {
    M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: M.MAVLINK_MSG_ID_AUTOPILOT_VERSION,  # 520
    M.MAV_CMD_REQUEST_PROTOCOL_VERSION: 300,  # 519
    M.MAV_CMD_GET_HOME_POSITION: M.MAVLINK_MSG_ID_HOME_POSITION,  # 410
    M.MAV_CMD_REQUEST_CAMERA_INFORMATION: M.MAVLINK_MSG_ID_CAMERA_INFORMATION,  # 521
    M.MAV_CMD_REQUEST_CAMERA_SETTINGS: M.MAVLINK_MSG_ID_CAMERA_SETTINGS,  # 522
    M.MAV_CMD_REQUEST_STORAGE_INFORMATION: M.MAVLINK_MSG_ID_STORAGE_INFORMATION,  # 525
    M.MAV_CMD_REQUEST_CAMERA_CAPTURE_STATUS: M.MAVLINK_MSG_ID_CAMERA_CAPTURE_STATUS,  # 527
    M.MAV_CMD_REQUEST_FLIGHT_INFORMATION: M.MAVLINK_MSG_ID_FLIGHT_INFORMATION,  # 528
}
CAMERA_COMMANDS = frozenset(
    {
        M.MAV_CMD_DO_SET_CAM_TRIGG_DIST,
        M.MAV_CMD_DO_DIGICAM_CONTROL,
        M.MAV_CMD_DO_TRIGGER_CONTROL,
        M.MAV_CMD_IMAGE_START_CAPTURE,
        M.MAV_CMD_IMAGE_STOP_CAPTURE,
        M.MAV_CMD_DO_SET_CAM_TRIGG_INTERVAL,
    }
)


@dataclass(frozen=True, slots=True)
class Command:
    """A COMMAND_LONG or COMMAND_INT, normalised. For COMMAND_INT in a global frame, param5/6
    are degrees (x, y / 1e7; INT32_MAX = unset = NaN); otherwise x, y as numbers."""

    command: int
    params: tuple[float, float, float, float, float, float, float]
    source: tuple[int, int]
    target_system: int = 1
    target_component: int = 1
    confirmation: int = 0
    frame: int | None = None  # None for COMMAND_LONG

    @property
    def is_int(self) -> bool:
        return self.frame is not None

    def p(self, i: int) -> float:
        """param i (1-based)."""
        return self.params[i - 1]


def _floats7(p: tuple[float, ...]) -> tuple[float, float, float, float, float, float, float]:
    return (float(p[0]), float(p[1]), float(p[2]), float(p[3]), float(p[4]), float(p[5]), float(p[6]))


def decode_command(msg: MAVLinkMessage) -> Command:
    hdr = msg.get_header()
    src = (hdr.srcSystem, hdr.srcComponent)
    if msg.get_type() == "COMMAND_INT":

        def deg(v: int) -> float:
            return math.nan if v == INT32_MAX else v * 1e-7

        if msg.frame in GLOBAL_FRAMES:
            x, y = deg(msg.x), deg(msg.y)
        else:
            x = math.nan if msg.x == INT32_MAX else float(msg.x)
            y = math.nan if msg.y == INT32_MAX else float(msg.y)
        params = (msg.param1, msg.param2, msg.param3, msg.param4, x, y, msg.z)
        return Command(
            msg.command, _floats7(params), src, msg.target_system, msg.target_component, 0, msg.frame
        )
    params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
    return Command(
        msg.command, _floats7(params), src, msg.target_system, msg.target_component, msg.confirmation, None
    )


def command_ack(cmd: Command, result: int, command_id: int | None = None) -> MAVLinkMessage:
    return M.MAVLink_command_ack_message(
        cmd.command if command_id is None else command_id, result, 0, 0, cmd.source[0], cmd.source[1]
    )


def _px4_mode(main_f: float, sub_f: float) -> FlightMode | None:
    """DO_SET_MODE param2/param3 (floats) -> FlightMode, PX4 style; None if unknown."""
    if not math.isfinite(main_f):
        return None
    main = int(main_f)
    sub = int(sub_f) if math.isfinite(sub_f) else 0
    if main == 4 and sub == 0:
        sub = 4  # AUTO with no sub mode = Mission (PX4)
    if main != 4:
        sub = 0  # only AUTO has sub modes we run (POSCTL sub 1 = Orbit is not one)
    try:
        return FlightMode.from_custom_mode(((main & 0xFF) << 16) | ((sub & 0xFF) << 24))
    except ValueError:
        return None


def _nan_or(v: float) -> float | None:
    return None if v is None or not math.isfinite(v) else v


class RequestHandler(Protocol):
    """What the server provides for the message-request commands (on the link `link`)."""

    # link: the server's own link object, passed back to it as it is
    def request_message(self, link: Any, msgid: int, params: tuple[float, ...], cmd: Command) -> int: ...

    def set_message_interval(self, link: Any, msgid: int, interval_us: float) -> int: ...

    def get_message_interval(self, link: Any, msgid: int) -> int: ...


@dataclass
class _Last:
    command: int
    key: tuple[object, ...]
    confirmation: int
    result: CommandResult
    time_s: float
    holds: Callable[[VehicleTelemetry], bool] | None = None  # telemetry -> does the effect still hold?


def _key(params: tuple[float, ...], frame: int | None) -> tuple[object, ...]:
    return tuple("nan" if math.isnan(p) else p for p in params) + (frame,)


class CommandTarget(CommandPort, CameraPort, StatePort, ParameterPort, Protocol):
    """The vehicle ports the command service uses: commands and camera commands, the telemetry
    snapshot (does an accepted command's effect still hold, for retries; home altitude for
    relative altitudes) and the parameters (MPC_XY_CRUISE, DO_CHANGE_SPEED's default)."""


class CommandDispatcher:
    """Executes autopilot commands against the vehicle and de-duplicates retries."""

    def __init__(
        self,
        backend: CommandTarget,
        requests: RequestHandler,
        statustext: Callable[[str, int], None],
        retry_window_s: float = 3.0,
    ) -> None:
        self.backend = backend
        self.requests = requests
        self.statustext = statustext
        self.retry_window_s = retry_window_s
        self._last: dict[tuple[int, int, int], _Last] = {}
        self.executed = 0
        self.duplicates = 0
        self.backend_errors = 0

    # --- entry points ----------------------------------------------------------------------------
    def handle(self, cmd: Command, link: object, now_s: float) -> CommandResult:
        """The result to ACK for an autopilot command (already known to be addressed to us)."""
        request = self._request(cmd, link)
        if request is not None:
            return request
        if cmd.command not in self._HANDLERS:
            return CommandResult(CommandOutcome.UNSUPPORTED, f"command {cmd.command} unsupported")
        slot = (cmd.source[0], cmd.source[1], cmd.target_component)
        key = _key(cmd.params, cmd.frame)
        last = self._last.get(slot)
        if (
            last is not None
            and last.command == cmd.command
            and last.key == key
            and cmd.confirmation >= last.confirmation
            and now_s - last.time_s <= self.retry_window_s
            and last.result.result == CommandOutcome.ACCEPTED
            and self._still_holds(last)
        ):
            self.duplicates += 1
            last.confirmation = cmd.confirmation
            return last.result
        result = self._execute(cmd)
        self._last[slot] = _Last(cmd.command, key, cmd.confirmation, result, now_s, self._effect(cmd))
        return result

    def _still_holds(self, last: _Last) -> bool:
        if last.holds is None:
            return True
        try:
            return bool(last.holds(self.backend.telemetry()))
        except Exception:
            return False

    @staticmethod
    def _effect(cmd: Command) -> Callable[[VehicleTelemetry], bool] | None:
        """What an accepted command leaves true, for the retry check (None: nothing to check)."""
        c = cmd.command
        if c == M.MAV_CMD_COMPONENT_ARM_DISARM and math.isfinite(cmd.p(1)):
            want = round(cmd.p(1)) == 1
            return lambda t: bool(t.armed) == want
        modes = {
            M.MAV_CMD_NAV_TAKEOFF: FlightMode.AUTO_TAKEOFF,
            M.MAV_CMD_NAV_LAND: FlightMode.AUTO_LAND,
            M.MAV_CMD_NAV_RETURN_TO_LAUNCH: FlightMode.AUTO_RTL,
            M.MAV_CMD_MISSION_START: FlightMode.AUTO_MISSION,
            M.MAV_CMD_DO_REPOSITION: FlightMode.AUTO_LOITER,
        }
        if c in modes:
            mode = modes[c]
            return lambda t: t.mode is mode
        if c == M.MAV_CMD_DO_SET_MODE and math.isfinite(cmd.p(2)):
            wanted = _px4_mode(cmd.p(2), cmd.p(3))
            return lambda t: t.mode is wanted
        return None

    def handle_set_mode(self, msg: MAVLinkMessage) -> CommandResult:
        """The legacy SET_MODE message (#11): base_mode must have CUSTOM_MODE_ENABLED."""
        if not msg.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return self._deny(
                CommandOutcome.UNSUPPORTED, f"SET_MODE without custom mode (base_mode {msg.base_mode})"
            )
        try:
            mode = FlightMode.from_custom_mode(msg.custom_mode)
        except ValueError:
            main, sub = (msg.custom_mode >> 16) & 0xFF, (msg.custom_mode >> 24) & 0xFF
            if main == 4 and sub == 0:
                mode = FlightMode.AUTO_MISSION
            else:
                return self._deny(CommandOutcome.UNSUPPORTED, f"unknown PX4 mode {main}/{sub}")
        return self._call(self.backend.set_mode, mode)

    # --- internals ---------------------------------------------------------------------------------
    def _request(self, cmd: Command, link: object) -> CommandResult | None:
        c = cmd.command
        if c == M.MAV_CMD_REQUEST_MESSAGE:
            if not math.isfinite(cmd.p(1)):
                return self._deny(CommandOutcome.DENIED, "REQUEST_MESSAGE: param1 (message id) is NaN")
            return CommandResult(self.requests.request_message(link, int(cmd.p(1)), cmd.params, cmd))
        if c in LEGACY_REQUESTS:
            if c == M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES and cmd.p(1) == 0.0:
                return CommandResult(CommandOutcome.ACCEPTED)  # param1 0 = "do not send" (spec)
            return CommandResult(self.requests.request_message(link, LEGACY_REQUESTS[c], cmd.params, cmd))
        if c == M.MAV_CMD_SET_MESSAGE_INTERVAL:
            if not (math.isfinite(cmd.p(1)) and math.isfinite(cmd.p(2))):
                return self._deny(
                    CommandOutcome.DENIED, "SET_MESSAGE_INTERVAL: message id or interval is NaN"
                )
            return CommandResult(self.requests.set_message_interval(link, int(cmd.p(1)), cmd.p(2)))
        if c == M.MAV_CMD_GET_MESSAGE_INTERVAL:
            if not math.isfinite(cmd.p(1)):
                return self._deny(CommandOutcome.DENIED, "GET_MESSAGE_INTERVAL: message id is NaN")
            return CommandResult(self.requests.get_message_interval(link, int(cmd.p(1))))
        return None

    def _deny(self, result: int, reason: str) -> CommandResult:
        self.statustext(reason, M.MAV_SEVERITY_WARNING)
        return CommandResult(result, reason)

    def _call(self, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> CommandResult:
        try:
            out = fn(*args, **kwargs)
        except Exception as exc:  # the backend promises not to raise; never let it kill the link
            self.backend_errors += 1
            self.statustext(
                f"{getattr(fn, '__name__', 'command')} failed: {type(exc).__name__}: {exc}"[:150],
                M.MAV_SEVERITY_ERROR,
            )
            return CommandResult(CommandOutcome.FAILED, str(exc))
        if not isinstance(out, CommandResult):
            self.backend_errors += 1
            return CommandResult(CommandOutcome.FAILED, f"backend returned {out!r}")
        if out.result != CommandOutcome.ACCEPTED and out.reason:
            self.statustext(out.reason, M.MAV_SEVERITY_WARNING)
        return out

    def _execute(self, cmd: Command) -> CommandResult:
        self.executed += 1
        return self._HANDLERS[cmd.command](self, cmd)

    # Each handler: PX4 semantics of docs/references.md P3b.
    def _arm_disarm(self, cmd: Command) -> CommandResult:
        if not math.isfinite(cmd.p(1)):
            return self._deny(CommandOutcome.DENIED, "ARM_DISARM: param1 (arm) is NaN")
        force = math.isfinite(cmd.p(2)) and round(cmd.p(2)) == FORCE_MAGIC
        arm = round(cmd.p(1))
        if arm == 1:
            return self._call(self.backend.arm, force=force)
        if arm == 0:
            return self._call(self.backend.disarm, force=force)
        return self._deny(CommandOutcome.DENIED, f"ARM_DISARM: param1 {cmd.p(1)} is not 0 or 1")

    def _do_set_mode(self, cmd: Command) -> CommandResult:
        if not (math.isfinite(cmd.p(1)) and math.isfinite(cmd.p(2))):
            return self._deny(CommandOutcome.DENIED, "DO_SET_MODE: base mode or main mode is NaN")
        # The SAFETY_ARMED bit of param1 is ignored (MAVSDK sends 129, pymavlink 81 or 29).
        if not int(cmd.p(1)) & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return self._deny(
                CommandOutcome.UNSUPPORTED, f"DO_SET_MODE: base mode {cmd.p(1):g} lacks CUSTOM_MODE_ENABLED"
            )
        mode = _px4_mode(cmd.p(2), cmd.p(3))
        if mode is None:
            return self._deny(
                CommandOutcome.UNSUPPORTED, f"DO_SET_MODE: unknown PX4 mode {cmd.p(2):g}/{cmd.p(3):g}"
            )
        return self._call(self.backend.set_mode, mode)

    def _takeoff(self, cmd: Command) -> CommandResult:
        # param7 = AMSL altitude (NaN -> vehicle uses current + MIS_TAKEOFF_ALT); param4 = yaw
        # (radians, as PX4's navigator reads it; NaN = keep); lat/lon NaN = here.
        return self._call(
            self.backend.takeoff,
            altitude_amsl_m=self._amsl(cmd, cmd.p(7)),
            yaw_rad=_nan_or(cmd.p(4)),
            lat_deg=_nan_or(cmd.p(5)),
            lon_deg=_nan_or(cmd.p(6)),
        )

    def _land(self, cmd: Command) -> CommandResult:
        return self._call(self.backend.land)

    def _rtl(self, cmd: Command) -> CommandResult:
        return self._call(self.backend.return_to_launch)

    def _mission_start(self, cmd: Command) -> CommandResult:
        first = int(cmd.p(1)) if math.isfinite(cmd.p(1)) else 0
        last = int(cmd.p(2)) if math.isfinite(cmd.p(2)) else -1
        if first < -1:
            return self._deny(CommandOutcome.DENIED, f"MISSION_START: first item {first} < -1")
        return self._call(self.backend.start_mission, first_seq=max(first, 0), last_seq=last)

    def _reposition(self, cmd: Command) -> CommandResult:
        flags = int(cmd.p(2)) if math.isfinite(cmd.p(2)) else 0
        if flags != M.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE:
            return self._deny(
                CommandOutcome.UNSUPPORTED, f"DO_REPOSITION: flags {flags} (only CHANGE_MODE=1 supported)"
            )
        if cmd.is_int and cmd.frame not in (
            M.MAV_FRAME_GLOBAL,
            M.MAV_FRAME_GLOBAL_INT,
            M.MAV_FRAME_GLOBAL_RELATIVE_ALT,
            M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        ):
            return self._deny(CommandOutcome.UNSUPPORTED, f"DO_REPOSITION: frame {cmd.frame} unsupported")
        speed = cmd.p(1)
        return self._call(
            self.backend.reposition,
            _nan_or(cmd.p(5)),
            _nan_or(cmd.p(6)),
            self._amsl(cmd, cmd.p(7)),
            yaw_rad=_nan_or(cmd.p(4)),
            ground_speed_m_s=speed if math.isfinite(speed) and speed > 0 else None,
        )

    def _amsl(self, cmd: Command, z: float) -> float | None:
        """z as AMSL: relative-altitude COMMAND_INT frames are converted with home altitude."""
        if not math.isfinite(z):
            return None
        if cmd.frame in (M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
            try:
                return self.backend.telemetry().home_alt_amsl_m + z
            except Exception:
                return None
        return z

    def _set_mission_current(self, cmd: Command) -> CommandResult:
        if not math.isfinite(cmd.p(1)):
            return self._deny(CommandOutcome.DENIED, "DO_SET_MISSION_CURRENT: param1 (seq) is NaN")
        return self._call(self.backend.set_mission_current, int(cmd.p(1)))

    def _change_speed(self, cmd: Command) -> CommandResult:
        speed = cmd.p(2)
        if not math.isfinite(speed):
            return self._deny(CommandOutcome.DENIED, "DO_CHANGE_SPEED: param2 (speed) is NaN")
        if speed == -1.0:
            return CommandResult(CommandOutcome.ACCEPTED)  # -1 = no change
        if speed == -2.0:  # -2 = back to the default cruise speed
            default = self.backend.parameters.get("MPC_XY_CRUISE")
            if default is None:
                return self._deny(CommandOutcome.DENIED, "DO_CHANGE_SPEED: no MPC_XY_CRUISE default")
            speed = float(default)
        if speed < 0:
            return self._deny(CommandOutcome.DENIED, f"DO_CHANGE_SPEED: speed {speed} < 0")
        return self._call(self.backend.change_speed, speed)

    def _camera(self, cmd: Command) -> CommandResult:
        if cmd.command == M.MAV_CMD_DO_SET_CAM_TRIGG_DIST and not math.isfinite(cmd.p(1)):
            return self._deny(CommandOutcome.DENIED, "DO_SET_CAM_TRIGG_DIST: param1 (distance) is NaN")
        return self._call(self.backend.camera_command, cmd.command, cmd.params)

    _HANDLERS: ClassVar[dict[int, Callable[[CommandDispatcher, Command], CommandResult]]] = {
        M.MAV_CMD_COMPONENT_ARM_DISARM: _arm_disarm,
        M.MAV_CMD_DO_SET_MODE: _do_set_mode,
        M.MAV_CMD_NAV_TAKEOFF: _takeoff,
        M.MAV_CMD_NAV_LAND: _land,
        M.MAV_CMD_NAV_RETURN_TO_LAUNCH: _rtl,
        M.MAV_CMD_MISSION_START: _mission_start,
        M.MAV_CMD_DO_REPOSITION: _reposition,
        M.MAV_CMD_DO_SET_MISSION_CURRENT: _set_mission_current,
        M.MAV_CMD_DO_CHANGE_SPEED: _change_speed,
        **dict.fromkeys(CAMERA_COMMANDS, _camera),
    }
    # Every command id this dispatcher answers other than CommandOutcome.UNSUPPORTED.
    HANDLED = (
        frozenset(_HANDLERS)
        | frozenset(LEGACY_REQUESTS)
        | frozenset(
            {M.MAV_CMD_REQUEST_MESSAGE, M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAV_CMD_GET_MESSAGE_INTERVAL}
        )
    )
