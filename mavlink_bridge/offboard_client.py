"""The companion's MAVLink link to a PX4 autopilot, for `flightcore offboard`: connect, heartbeat
both ways, telemetry in (LOCAL_POSITION_NED, ATTITUDE, HEARTBEAT, EXTENDED_SYS_STATE), modes and
arming by command, SET_ATTITUDE_TARGET out. It implements `flightcore.offboard.AutopilotLink`.

    link = PX4OffboardLink.connect("udpin:0.0.0.0:14540")        # PX4 SITL's API link
    link = PX4OffboardLink.connect("serial:/dev/ttyAMA0:921600")   # TELEM2 on a real vehicle

One thread: `next_state` reads until the next LOCAL_POSITION_NED (PX4 publishes it only while
its local position is valid, contract section 2b) and returns the autopilot's state at that
sample's time: position and velocity from it, attitude from the ATTITUDE sample nearest in
`time_boot_ms`, extrapolated by its rates to the position's time (the two streams are not sent
together). Time is the autopilot's `time_boot_ms`, so the companion's loop runs on the
autopilot's clock (also in faster-than-real-time SITL). Our HEARTBEAT (MAV_TYPE_ONBOARD_CONTROLLER,
component 191) goes out at 1 Hz of wall time from inside the same loop.

Commands never block the setpoint stream: `request_mode` / `request_arm` send COMMAND_LONG and
return; the caller watches the autopilot's HEARTBEAT for the result (PX4 acknowledges a mode
change before it shows it), and the last COMMAND_ACK per command is kept (`last_ack`), so a
refusal (TEMPORARILY_REJECTED: no setpoint stream, no position estimate) can be reported.

Modes by name are PX4's custom modes (contract section 1; `FlightMode`): OFFBOARD 6/0, HOLD =
AUTO.LOITER 4/3, LAND = AUTO.LAND 4/6, RTL = AUTO.RTL 4/5, POSCTL 3/0.
"""

from __future__ import annotations

import math
import re
import time
from dataclasses import dataclass, field
from typing import Any

from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from flightcore.api.vehicle import FlightMode
from flightcore.commander import frames
from flightcore.offboard import AutopilotState, LinkError
from flightcore.rotations import euler_rates
from flightcore.types import VehicleState
from mavlink_bridge.mavtypes import MAVLinkMessage

M = mavlink
COMPANION_COMPONENT_ID: int = M.MAV_COMP_ID_ONBOARD_COMPUTER  # 191
HEARTBEAT_PERIOD_S = 1.0
MODE_NAMES: dict[str, FlightMode] = {
    "OFFBOARD": FlightMode.OFFBOARD,
    "HOLD": FlightMode.AUTO_LOITER,
    "LAND": FlightMode.AUTO_LAND,
    "RTL": FlightMode.AUTO_RTL,
    "POSCTL": FlightMode.POSCTL,
}
# SET_ATTITUDE_TARGET: attitude + thrust with the body yaw rate as feed-forward (roll and pitch
# rates ignored). MAVSDK's set_attitude sends 7 (all rates ignored).
ATTITUDE_WITH_YAW_RATE_MASK: int = (
    M.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE | M.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
)
TELEMETRY_RATES_HZ = {
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 100.0,
    M.MAVLINK_MSG_ID_ATTITUDE: 100.0,
    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 5.0,
}


def mavutil_address(url: str) -> tuple[str, int | None]:
    """A connection URL as pymavlink's (device, baud). Accepts pymavlink's own forms
    (udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, /dev/ttyX), `serial:DEVICE[:BAUD]`, and
    MAVSDK's (udp://[HOST]:PORT = listen, udpin://, udpout://, tcp://, serial://DEVICE[:BAUD])."""
    if not isinstance(url, str) or not url.strip():
        raise LinkError(f"connection URL {url!r} is empty")
    u = url.strip()
    m = re.fullmatch(r"serial:(?://)?(/[^:]+|[A-Za-z]+\d*)(?::(\d+))?", u)
    if m:
        return m.group(1), int(m.group(2) or 57600)
    m = re.fullmatch(r"(udp|udpin|udpout|tcp)://([^:/]*):(\d+)", u)
    if m:
        kind, host, port = m.groups()
        if kind == "udp":
            kind = "udpin"
        return f"{kind}:{host or '0.0.0.0'}:{port}", None
    m = re.fullmatch(r"(udpin|udpout|udp|tcp|tcpin):([^:]+):(\d+)", u)
    if m:
        return u, None
    if u.startswith("/dev/") or re.fullmatch(r"COM\d+", u):
        return u, 57600
    raise LinkError(
        f"connection URL {url!r} not understood; use udpin:HOST:PORT, udpout:HOST:PORT, "
        "tcp:HOST:PORT, serial:/dev/DEVICE:BAUD or MAVSDK's udp://:PORT"
    )


@dataclass
class _Attitude:
    t_s: float
    euler_rad: tuple[float, float, float]  # ENU/FLU
    body_rate_rad_s: tuple[float, float, float]  # FLU


@dataclass
class _Seen:
    attitudes: list[_Attitude] = field(default_factory=list)
    heartbeat_wall_s: float | None = None
    armed: bool = False
    mode: str = "UNKNOWN"
    landed_state: int = 0
    statustext: list[str] = field(default_factory=list)


class PX4OffboardLink:
    """One MAVLink connection to one PX4 autopilot (see the module docstring)."""

    def __init__(self, connection: Any, target_system: int = 1, target_component: int = 1) -> None:
        self.conn = connection
        self.target_system = target_system
        self.target_component = target_component
        self._seen = _Seen()
        self.last_ack: dict[int, int] = {}
        self.params: dict[str, float] = {}
        self._next_heartbeat_wall = 0.0
        self._t0_wall = time.monotonic()
        self.bad_messages = 0
        self._last_position_t_s: float | None = None
        self.skipped = 0  # position samples dropped because a newer one had arrived

    # -- connecting -------------------------------------------------------------------------------
    @classmethod
    def connect(cls, url: str, timeout_s: float = 30.0, source_system: int = 1) -> PX4OffboardLink:
        """Open the link and wait for the autopilot's first HEARTBEAT; then ask for the
        telemetry rates this loop needs (SET_MESSAGE_INTERVAL)."""
        device, baud = mavutil_address(url)
        try:
            kw = {"baud": baud} if baud else {}
            conn = mavutil.mavlink_connection(
                device,
                source_system=source_system,
                source_component=COMPANION_COMPONENT_ID,
                dialect="common",
                autoreconnect=True,
                **kw,
            )
        except Exception as exc:  # serial open errors, bad host names, ports in use
            raise LinkError(f"cannot open {url}: {exc}") from None
        link = cls(conn)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            link._heartbeat_if_due()
            msg = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.2)
            if (
                msg is not None
                and msg.autopilot != M.MAV_AUTOPILOT_INVALID
                and msg.get_srcComponent() == M.MAV_COMP_ID_AUTOPILOT1
            ):
                link.target_system = msg.get_srcSystem()
                link._on_heartbeat(msg)
                for msgid, hz in TELEMETRY_RATES_HZ.items():
                    link._command(M.MAV_CMD_SET_MESSAGE_INTERVAL, msgid, 1e6 / hz)
                return link
        conn.close()
        raise LinkError(f"no autopilot HEARTBEAT on {url} within {timeout_s:.0f} s")

    def close(self) -> None:
        try:
            self.conn.close()
        except OSError:
            pass

    # -- AutopilotLink ------------------------------------------------------------------------------
    def next_state(self, timeout_s: float) -> AutopilotState | None:
        """Read until the next LOCAL_POSITION_NED (or `timeout_s` of wall time: None)."""
        deadline = time.monotonic() + timeout_s
        while True:
            self._heartbeat_if_due()
            left = deadline - time.monotonic()
            if left <= 0.0:
                return None
            try:
                msg = self.conn.recv_match(blocking=True, timeout=min(left, 0.1))
            except Exception:  # a garbled frame from a serial line: count it, keep reading
                self.bad_messages += 1
                continue
            if msg is None:
                continue
            state = self._handle(msg)
            if state is not None:
                return self._freshest(state)

    def _freshest(self, state: AutopilotState) -> AutopilotState:
        """Read what has already arrived without waiting; if newer position samples are among it,
        the newest wins (a loop that fell behind must not fly on stale samples: `skipped`)."""
        while True:
            try:
                msg = self.conn.recv_match(blocking=False)
            except Exception:
                self.bad_messages += 1
                continue
            if msg is None:
                return state
            newer = self._handle(msg)
            if newer is not None:
                self.skipped += 1
                state = newer

    def send_attitude_target(
        self,
        time_s: float,
        q_ned_frd: tuple[float, float, float, float],
        thrust: float,
        body_yaw_rate_frd_rad_s: float,
    ) -> None:
        """SET_ATTITUDE_TARGET: attitude (LOCAL_NED -> BODY_FRD), normalised thrust, body yaw
        rate as feed-forward (mask ATTITUDE_WITH_YAW_RATE_MASK)."""
        self.conn.mav.set_attitude_target_send(
            int(time_s * 1000.0) & 0xFFFFFFFF,
            self.target_system,
            self.target_component,
            ATTITUDE_WITH_YAW_RATE_MASK,
            [float(c) for c in q_ned_frd],
            0.0,
            0.0,
            float(body_yaw_rate_frd_rad_s),
            float(thrust),
        )

    def request_mode(self, name: str) -> None:
        mode = MODE_NAMES.get(name)
        if mode is None:
            raise LinkError(f"mode {name!r} unknown; modes: {', '.join(MODE_NAMES)}")
        self._command(
            M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode.main_mode, mode.sub_mode
        )

    def request_arm(self) -> None:
        self._command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)

    def request_param(self, name: str) -> None:
        self.conn.mav.param_request_read_send(
            self.target_system, self.target_component, name.encode("ascii"), -1
        )

    def mode_refusal(self) -> str | None:
        """Why the last mode or arm command was refused (its COMMAND_ACK), if it was."""
        for cmd, word in ((M.MAV_CMD_DO_SET_MODE, "mode change"), (M.MAV_CMD_COMPONENT_ARM_DISARM, "arming")):
            r = self.last_ack.get(cmd)
            if r is not None and r != M.MAV_RESULT_ACCEPTED and r != M.MAV_RESULT_IN_PROGRESS:
                name = M.enums["MAV_RESULT"][r].name if r in M.enums["MAV_RESULT"] else str(r)
                texts = "; ".join(self._seen.statustext[-2:])
                return f"{word} refused ({name})" + (f": {texts}" if texts else "")
        return None

    # -- internals --------------------------------------------------------------------------------
    def _command(self, command: int, *params: float) -> None:
        p = list(params) + [0.0] * (7 - len(params))
        self.last_ack.pop(command, None)
        self.conn.mav.command_long_send(self.target_system, self.target_component, command, 0, *p)

    def _heartbeat_if_due(self) -> None:
        now = time.monotonic()
        if now >= self._next_heartbeat_wall:
            self._next_heartbeat_wall = now + HEARTBEAT_PERIOD_S
            self.conn.mav.heartbeat_send(
                M.MAV_TYPE_ONBOARD_CONTROLLER, M.MAV_AUTOPILOT_INVALID, 0, 0, M.MAV_STATE_ACTIVE
            )

    def _on_heartbeat(self, msg: MAVLinkMessage) -> None:
        s = self._seen
        s.heartbeat_wall_s = time.monotonic()
        s.armed = bool(msg.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
        try:
            s.mode = FlightMode.from_custom_mode(int(msg.custom_mode)).name
        except (ValueError, KeyError):
            s.mode = f"UNKNOWN({msg.custom_mode})"

    def _handle(self, msg: MAVLinkMessage) -> AutopilotState | None:
        t = msg.get_type()
        if t == "BAD_DATA":
            self.bad_messages += 1
            return None
        if msg.get_srcSystem() != self.target_system:
            return None
        comp = msg.get_srcComponent()
        if t == "HEARTBEAT":
            if comp == M.MAV_COMP_ID_AUTOPILOT1:
                self._on_heartbeat(msg)
        elif t == "ATTITUDE":
            rpy = (msg.roll, msg.pitch, msg.yaw)
            rates = (msg.rollspeed, msg.pitchspeed, msg.yawspeed)
            if all(math.isfinite(v) for v in (*rpy, *rates)):
                a = self._seen.attitudes
                a.append(
                    _Attitude(
                        msg.time_boot_ms / 1000.0, frames.euler_ned_to_enu(rpy), frames.flu_to_frd(rates)
                    )
                )  # FRD <-> FLU is its own inverse
                del a[:-8]
        elif t == "EXTENDED_SYS_STATE":
            self._seen.landed_state = int(msg.landed_state)
        elif t == "COMMAND_ACK":
            self.last_ack[int(msg.command)] = int(msg.result)
        elif t == "STATUSTEXT":
            self._seen.statustext.append(str(msg.text))
            del self._seen.statustext[:-20]
        elif t == "PARAM_VALUE":
            name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode("ascii", "replace")
            self.params[name.rstrip("\x00")] = float(msg.param_value)
        elif t == "LOCAL_POSITION_NED":
            return self._state_at(msg)
        return None

    def _state_at(self, msg: MAVLinkMessage) -> AutopilotState | None:
        t_s = msg.time_boot_ms / 1000.0
        if (
            self._last_position_t_s is not None
            and t_s <= self._last_position_t_s
            and self._last_position_t_s - t_s < 10.0
        ):
            return None  # a repeat (or out of order); a jump back of >10 s is a reboot
        self._last_position_t_s = t_s
        pos = (msg.x, msg.y, msg.z)
        vel = (msg.vx, msg.vy, msg.vz)
        s = self._seen
        if not all(math.isfinite(v) for v in (*pos, *vel)):
            self.bad_messages += 1
            return None
        hb_age = math.inf if s.heartbeat_wall_s is None else time.monotonic() - s.heartbeat_wall_s
        estimate = None
        if s.attitudes:
            att = min(s.attitudes, key=lambda a: abs(a.t_s - t_s))
            phi, theta, psi = att.euler_rad
            er = euler_rates(phi, theta, att.body_rate_rad_s)
            dt = t_s - att.t_s
            if abs(dt) <= 0.1:  # align the attitude with the position sample
                euler = (phi + er[0] * dt, theta + er[1] * dt, psi + er[2] * dt)
                estimate = VehicleState(
                    t_s, frames.ned_to_enu(pos), frames.ned_to_enu(vel), euler, er, att.body_rate_rad_s
                )
        return AutopilotState(
            time_s=t_s,
            estimate=estimate,
            armed=s.armed,
            mode=s.mode,
            landed_state=s.landed_state,
            heartbeat_age_s=hb_age,
        )
