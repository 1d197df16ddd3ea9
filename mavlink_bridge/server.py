"""`VehicleServer`: all MAVLink services of one vehicle, driven by the app's clock.

    server = VehicleServer(backend, px4_sitl_links(instance=0), tlog="flight.tlog")
    with server:                       # binds the sockets
        while running:
            sim.step(...)
            server.poll(sim_time_s)    # never blocks, never sleeps, never raises

One `poll(now_s)` (now_s = app/sim time in seconds, monotonic):
 1. receives every waiting datagram on every link and dispatches it (commands -> ACK, mission,
    parameters, offboard setpoints, SET_MODE, GCS heartbeats, PING/TIMESYNC, MAVFTP NAK);
 2. takes one `VehicleTelemetry` snapshot and drains the vehicle's events (STATUSTEXT,
    MISSION_ITEM_REACHED, CAMERA_TRIGGER, CAMERA_IMAGE_CAPTURED);
 3. sends the 1 Hz heartbeat (plus an immediate one when armed / mode / failsafe changed),
    the camera component's heartbeat, MISSION_CURRENT on change, the due telemetry streams of
    each link, paced PARAM_VALUEs and mission-request retries.

All timing (stream rates, retries, peer expiry, retry de-duplication) is in app time, so a
lockstep `--speed F` run is deterministic. `sockets()` gives the sockets for a `select()` if the
app wants to sleep until traffic arrives. Any exception inside a handler is caught, counted in
`counters()["handler_errors"]` and announced, so bad input never stops the vehicle's link.
"""

from __future__ import annotations

import math
import struct
import time
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from flightcore.api.parameters import ParamStore
from flightcore.api.vehicle import CommandOutcome, FlightMode, VehicleBackend, VehicleTelemetry
from mavlink_bridge import offboard as offboard_mod
from mavlink_bridge import telemetry as tm
from mavlink_bridge.camera import CameraComponent, CameraConfig, camera_trigger
from mavlink_bridge.commands import (
    CAMERA_COMMANDS,
    LEGACY_REQUESTS,
    Command,
    CommandDispatcher,
    command_ack,
    decode_command,
)
from mavlink_bridge.connection import AUTOPILOT_COMPONENT_ID, SYSTEM_ID, Link, LinkConfig
from mavlink_bridge.heartbeat import HeartbeatScheduler, HeartbeatState, camera_heartbeat
from mavlink_bridge.mavtypes import MAVLinkMessage
from mavlink_bridge.mission import MissionProtocol
from mavlink_bridge.params import ParamProtocol
from mavlink_bridge.signing import ReplayGuard
from mavlink_bridge.tlog import TlogWriter

M = mavlink
STATUSTEXT_LEN = 50
_SETPOINTS = ("SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT", "SET_ATTITUDE_TARGET")
_PARAM_MSGS = ("PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET")
_CAMERA_ONLY_REQUESTS = frozenset(
    {
        M.MAVLINK_MSG_ID_CAMERA_INFORMATION,
        M.MAVLINK_MSG_ID_CAMERA_SETTINGS,
        M.MAVLINK_MSG_ID_STORAGE_INFORMATION,
        M.MAVLINK_MSG_ID_CAMERA_CAPTURE_STATUS,
        M.MAVLINK_MSG_ID_CAMERA_IMAGE_CAPTURED,
    }
)
FTP_OPCODE_NAK = 129
FTP_OPEN_FILE_RO = 4
FTP_ERR_UNKNOWN_COMMAND = 7
FTP_ERR_FILE_NOT_FOUND = 10


def _targets_us(
    msg: MAVLinkMessage, system_id: int, component_ids: Iterable[int] = (0, AUTOPILOT_COMPONENT_ID)
) -> bool:
    ts = getattr(msg, "target_system", 0)
    tc = getattr(msg, "target_component", 0)
    return ts in (0, system_id) and tc in component_ids


class VehicleServer:
    def __init__(
        self,
        backend: VehicleBackend,
        links: Sequence[LinkConfig],
        *,
        camera: CameraConfig | None = CameraConfig(),
        tlog: TlogWriter | str | Path | None = None,
        version: tm.VersionInfo = tm.VersionInfo(),
        retry_window_s: float = 3.0,
        mission_retry_s: float = 1.0,
        mission_max_retries: int = 5,
        param_rate_per_s: float = 400.0,
        stream_rate_scale: float = 1.0,
        heartbeat_interval_s: float = 1.0,
        system_id: int = SYSTEM_ID,
    ) -> None:
        """`system_id`: 1 as PX4 SITL instance 0 (PX4 uses instance + 1 for more vehicles)."""
        if not links:
            raise ValueError("VehicleServer needs at least one LinkConfig")
        names = [c.name for c in links]
        if len(set(names)) != len(names):
            raise ValueError(f"link names must be unique, got {names}")
        self.backend = backend
        self._owns_tlog = not isinstance(tlog, TlogWriter) and tlog is not None
        self.tlog: TlogWriter | None = (
            tlog if isinstance(tlog, TlogWriter) or tlog is None else TlogWriter(tlog)
        )
        tap = self.tlog.write if self.tlog is not None else None
        self.system_id = system_id
        replay_guard = ReplayGuard()  # one replay state for the vehicle, across links (issue 16 #2)
        # Our own components: the autopilot, and the camera only if this vehicle has one; without it a
        # companion's camera component (100, same system) is a peer, not an echo of ours.
        own = (AUTOPILOT_COMPONENT_ID,) + ((camera.component_id,) if camera is not None else ())
        self.links: list[Link] = [Link(c, tap, system_id, replay_guard, own_component_ids=own) for c in links]
        self._schedules = {
            link.name: tm.StreamSchedule(link.config.stream_mode, stream_rate_scale) for link in self.links
        }
        self.version = version
        self.camera = CameraComponent(camera) if camera is not None else None
        self._heartbeat = HeartbeatScheduler(heartbeat_interval_s)
        self._camera_beat = HeartbeatScheduler(heartbeat_interval_s)
        self.commands = CommandDispatcher(backend, self, self.statustext, retry_window_s)
        self.missions = MissionProtocol(
            backend,
            self._send_on,
            self.statustext,
            self._announce_current,
            mission_retry_s,
            mission_max_retries,
        )
        self.params = ParamProtocol(
            self._param_store(), self._send_on, self.broadcast, self.statustext, param_rate_per_s
        )
        self._snap: VehicleTelemetry | None = None
        self._wanted_once: set[int] = set()  # one-shot requests waiting for a fresh snapshot
        self.unix_at_boot_usec = int(time.time() * 1e6)
        self._now_s = 0.0
        self._after_ack: list[tuple[Link, object, int]] = []
        self._last_current: tuple[int, int, int, FlightMode] | None = None
        self._statustext_id = 0
        self._reject_notice_s: dict[str, float] = {}
        self._last_tlog_flush_s = 0.0
        self._counts: Counter[str] = Counter()
        self._open = False

    # --- lifecycle ---------------------------------------------------------------------------------
    def open(self) -> VehicleServer:
        try:
            for link in self.links:
                link.open()
        except OSError:
            self.close()
            raise
        self._open = True
        return self

    def close(self) -> None:
        for link in self.links:
            link.close()
        if self.tlog is not None:
            self.tlog.flush()
            if self._owns_tlog:
                self.tlog.close()
        self._open = False

    def __enter__(self) -> VehicleServer:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def link(self, name: str) -> Link:
        for link in self.links:
            if link.name == name:
                return link
        raise KeyError(f"no link named {name!r}; links are {[lk.name for lk in self.links]}")

    def _param_store(self) -> ParamStore:
        try:
            store = self.backend.parameters
        except Exception:
            store = None
        return store if isinstance(store, ParamStore) else ParamStore()

    # --- sending -------------------------------------------------------------------------------------
    def _send_on(self, link: Link, msg: MAVLinkMessage, component_id: int = AUTOPILOT_COMPONENT_ID) -> None:
        link.send(msg, component_id)

    def broadcast(self, msg: MAVLinkMessage, component_id: int = AUTOPILOT_COMPONENT_ID) -> None:
        for link in self.links:
            link.send(msg, component_id)

    def statustext(self, text: str, severity: int = M.MAV_SEVERITY_INFO) -> None:
        """STATUSTEXT on every link; texts over 50 characters go out in MAVLink 2 chunks."""
        raw = str(text).encode("ascii", errors="replace")
        self._counts["statustext"] += 1
        if len(raw) <= STATUSTEXT_LEN:
            self.broadcast(M.MAVLink_statustext_message(severity, raw, 0, 0))
            return
        self._statustext_id = self._statustext_id % 65535 + 1
        chunks = [
            raw[i : i + STATUSTEXT_LEN] for i in range(0, min(len(raw), 255 * STATUSTEXT_LEN), STATUSTEXT_LEN)
        ]
        for n, chunk in enumerate(chunks):
            self.broadcast(M.MAVLink_statustext_message(severity, chunk, self._statustext_id, n))

    # --- the tick --------------------------------------------------------------------------------------
    def poll(self, now_s: float) -> None:
        self._now_s = now_s
        for link in self.links:
            for msg, _addr in link.receive(now_s):
                try:
                    self._dispatch(link, msg, now_s)
                except Exception as exc:  # never let one bad message stop the vehicle's link
                    self._counts["handler_errors"] += 1
                    self._counts[f"handler_error {type(exc).__name__}"] += 1
                finally:
                    self._flush_after_ack()
        try:
            snap = self.backend.telemetry()
        except Exception:
            self._counts["telemetry_errors"] += 1
            snap = None
        if snap is not None:
            self._snap = snap  # SYSTEM_TIME's UTC is stamped when that message is built (_build)
        self._events(now_s)
        if self._snap is not None:
            self._beat(now_s, self._snap)
            self._mission_current_on_change(self._snap)
            self._streams(now_s, self._snap)
        self.params.poll(now_s)
        self.missions.poll(now_s)
        if self.tlog is not None and now_s - self._last_tlog_flush_s >= 1.0:
            self.tlog.flush()
            self._last_tlog_flush_s = now_s

    def _beat(self, now_s: float, t: VehicleTelemetry) -> None:
        state = HeartbeatState(t.mode, bool(t.armed), bool(getattr(t, "failsafe", False)))
        if self._heartbeat.due(now_s, state):
            self.broadcast(state.message())
        if self.camera is not None and self._camera_beat.due(now_s, HeartbeatState(t.mode, False)):
            self.broadcast(camera_heartbeat(), self.camera.config.component_id)

    def _streams(self, now_s: float, t: VehicleTelemetry) -> None:
        cache: dict[int, object] = {}
        for link in self.links:
            for msgid in self._schedules[link.name].due(now_s):
                if not self._available(msgid, t):
                    continue
                msg = cache.get(msgid)
                if msg is None:
                    msg = self._build(msgid, t)
                    if msg is None:
                        continue
                    cache[msgid] = msg
                link.send(msg)

    def _available(self, msgid: int, t: VehicleTelemetry) -> bool:
        # SYSTEM_TIME is always available: _build stamps the time (tm.available asks for it).
        return msgid == M.MAVLINK_MSG_ID_SYSTEM_TIME or tm.available(msgid, t)

    def _build(self, msgid: int, t: VehicleTelemetry) -> MAVLinkMessage | None:
        try:
            if msgid == M.MAVLINK_MSG_ID_SYS_STATUS:
                return tm.sys_status(t, self.bad_frames)
            if msgid == M.MAVLINK_MSG_ID_SYSTEM_TIME:
                # The vehicle's UTC is the wall clock at boot plus its own (simulated) time. Stamped
                # here, at SYSTEM_TIME's rate, not on every poll's snapshot (a copy of ~40 fields).
                t = replace(t, time_unix_usec=self.unix_at_boot_usec + t.time_boot_ms * 1000)
            return tm.BUILDERS[msgid](t)
        except Exception:
            self._counts["build_errors"] += 1
            return None

    def _mission_current_on_change(self, t: VehicleTelemetry) -> None:
        key = (t.mission_current_seq, t.mission_state, t.mission_count, t.mode)
        if key != self._last_current:
            self._last_current = key
            self.broadcast(tm.mission_current(t))

    def _announce_current(self, seq: int, state: int | None) -> None:
        """MISSION_CURRENT now (after set-current / upload / clear), MAVSDK waits for it."""
        t = self._safe_telemetry()  # fresh: the mission (count) has just changed
        if t is None:
            return
        self.broadcast(tm.mission_current(t, seq=seq, state=state))
        self._last_current = (seq, t.mission_state if state is None else state, t.mission_count, t.mode)

    def _safe_telemetry(self) -> VehicleTelemetry | None:
        try:
            self._snap = self.backend.telemetry()
        except Exception:
            self._counts["telemetry_errors"] += 1
        return self._snap

    def _events(self, now_s: float) -> None:
        try:
            events = list(self.backend.drain_events())
        except Exception:
            self._counts["event_errors"] += 1
            return
        t_ms = self._snap.time_boot_ms if self._snap is not None else int(now_s * 1000)
        for ev in events:
            try:
                data = ev.data or {}
                if ev.kind == "statustext":
                    self.statustext(str(data.get("text", "")), int(data.get("severity", M.MAV_SEVERITY_INFO)))
                elif ev.kind == "mission_item_reached":
                    self.broadcast(M.MAVLink_mission_item_reached_message(int(data["seq"])))
                elif ev.kind == "camera_trigger":
                    self.broadcast(camera_trigger(data))
                elif ev.kind == "camera_image_captured":
                    cam = self.camera or CameraComponent()
                    # time_utc is UTC (µs since 1970), as a real camera's; the event has boot time.
                    data = {**data, "time_usec": self.unix_at_boot_usec + int(data.get("time_usec", 0))}
                    msg = cam.image_captured(data, t_ms)
                    compid = self.camera.config.component_id if self.camera else AUTOPILOT_COMPONENT_ID
                    self.broadcast(msg, compid)
                else:
                    self._counts[f"unknown event {ev.kind}"] += 1
            except Exception:
                self._counts["event_errors"] += 1

    # --- dispatch ----------------------------------------------------------------------------------------
    def _dispatch(self, link: Link, msg: MAVLinkMessage, now_s: float) -> None:
        t = msg.get_type()
        hdr = msg.get_header()
        src = (hdr.srcSystem, hdr.srcComponent)
        if t == "HEARTBEAT":
            if msg.type == M.MAV_TYPE_GCS:
                self.backend.on_gcs_heartbeat(now_s)
        elif t in ("COMMAND_LONG", "COMMAND_INT"):
            self._command(link, decode_command(msg), now_s)
        elif t in _SETPOINTS:
            if _targets_us(msg, self.system_id):
                self._setpoint(msg, now_s)
        elif t in MissionProtocol.HANDLED:
            if _targets_us(msg, self.system_id):
                self.missions.handle(link, msg, src, now_s)
        elif t in _PARAM_MSGS:
            if _targets_us(msg, self.system_id):
                self.params.handle(link, msg, src)
        elif t == "SET_MODE":
            if msg.target_system == self.system_id:
                result = self.commands.handle_set_mode(msg)
                link.send(
                    M.MAVLink_command_ack_message(M.MAV_CMD_DO_SET_MODE, result.result, 0, 0, src[0], src[1])
                )
        elif t == "PING":
            if msg.target_system == 0:  # a ping request: answer it to the sender
                link.send(M.MAVLink_ping_message(msg.time_usec, msg.seq, src[0], src[1]))
        elif t == "TIMESYNC":
            if msg.tc1 == 0:
                link.send(M.MAVLink_timesync_message(int(now_s * 1e9), msg.ts1))
        elif t == "FILE_TRANSFER_PROTOCOL":
            if msg.target_system == self.system_id:
                self._ftp_nak(link, msg)
        elif t == "REQUEST_DATA_STREAM":
            self._counts["request_data_stream_ignored"] += 1  # PX4 ignores it too (docs/references.md P2c)

    def _command(self, link: Link, cmd: Command, now_s: float) -> None:
        if cmd.target_system not in (0, self.system_id):
            return
        cam_id = self.camera.config.component_id if self.camera is not None else None
        if cmd.target_component in (0, AUTOPILOT_COMPONENT_ID):
            compid = AUTOPILOT_COMPONENT_ID
        elif cam_id is not None and cmd.target_component == cam_id:
            compid = cam_id
        else:
            return  # for another component: not ours to answer
        self._counts["commands"] += 1
        try:
            result: int
            if compid == cam_id and not self._camera_accepts(cmd.command):
                result = CommandOutcome.UNSUPPORTED
            else:
                result = self.commands.handle(cmd, link, now_s).result
                if cmd.command in CAMERA_COMMANDS and self.camera is not None:
                    self.camera.note_command(cmd.command, cmd.params, result == CommandOutcome.ACCEPTED)
        except Exception as exc:  # still exactly one ACK, even if something inside broke
            self._counts["handler_errors"] += 1
            self._counts[f"handler_error {type(exc).__name__}"] += 1
            self._after_ack.clear()
            result = CommandOutcome.FAILED
        link.send(command_ack(cmd, result), compid)
        known = cmd.command in CommandDispatcher.HANDLED or cmd.command in LEGACY_REQUESTS
        self._counts[f"ack {cmd.command if known else 'other'} {result}"] += 1
        if cmd.command == M.MAV_CMD_DO_SET_MISSION_CURRENT and result == CommandOutcome.ACCEPTED:
            self._announce_current(int(cmd.p(1)), None)  # MAVSDK waits for MISSION_CURRENT.seq

    @staticmethod
    def _camera_accepts(command: int) -> bool:
        return (
            command in CAMERA_COMMANDS
            or command in LEGACY_REQUESTS
            or command in (M.MAV_CMD_REQUEST_MESSAGE, M.MAV_CMD_SET_CAMERA_MODE)
        )

    def _flush_after_ack(self) -> None:
        pending, self._after_ack = self._after_ack, []
        for link, msg, compid in pending:
            link.send(msg, compid)

    def _setpoint(self, msg: MAVLinkMessage, now_s: float) -> None:
        yaw = self._snap.attitude_rpy_rad[2] if self._snap is not None else math.nan
        out = offboard_mod.decode(msg, now_s, yaw)
        if isinstance(out, offboard_mod.Rejected):
            self._counts["offboard_rejected"] += 1
            self._counts[f"offboard_rejected {out.reason.split(' ')[0]}"] += 1
            last = self._reject_notice_s.get(out.reason)
            if last is None or now_s - last >= 5.0:  # announce, but do not spam at 20 Hz
                self._reject_notice_s[out.reason] = now_s
                self.statustext(f"offboard ignored: {out.reason}", M.MAV_SEVERITY_WARNING)
            return
        self._counts["offboard_setpoints"] += 1
        self.backend.offboard_setpoint(out)

    def _ftp_nak(self, link: Link, msg: MAVLinkMessage) -> None:
        """NAK every MAVFTP request: we have no file system. MAVProxy then stops waiting for
        @PARAM/param.pck and falls back to PARAM_REQUEST_LIST (docs/references.md P6)."""
        payload = bytes(msg.payload)
        if len(payload) < 12:
            return
        seq, session, opcode = struct.unpack_from("<HBB", payload, 0)
        err = FTP_ERR_FILE_NOT_FOUND if opcode == FTP_OPEN_FILE_RO else FTP_ERR_UNKNOWN_COMMAND
        reply = struct.pack("<HBBBBBBI", (seq + 1) & 0xFFFF, session, FTP_OPCODE_NAK, 1, opcode, 0, 0, 0)
        reply += bytes([err])
        hdr = msg.get_header()
        link.send(
            M.MAVLink_file_transfer_protocol_message(
                0, hdr.srcSystem, hdr.srcComponent, list(reply.ljust(251, b"\0"))
            )
        )

    # --- RequestHandler (for CommandDispatcher) -----------------------------------------------------
    def request_message(self, link: Link, msgid: int, params: tuple[float, ...], cmd: Command) -> int:
        t = self._snap if self._snap is not None else self._safe_telemetry()
        t_ms = t.time_boot_ms if t is not None else int(self._now_s * 1000)
        cam_id = self.camera.config.component_id if self.camera is not None else None
        if cam_id is not None and cmd.target_component == cam_id:
            assert self.camera is not None  # cam_id is its component id
            reply = self.camera.message_for(msgid, t_ms, params[1])
            if reply is None:
                return CommandOutcome.UNSUPPORTED
            self._after_ack.append((link, reply, cam_id))
            return CommandOutcome.ACCEPTED
        reply = None
        if msgid == M.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            reply = tm.autopilot_version(self.version)
        elif msgid == 300:
            reply = tm.MAVLink_protocol_version_message()
        elif msgid == M.MAVLINK_MSG_ID_HEARTBEAT and t is not None:
            reply = HeartbeatState(t.mode, t.armed, bool(getattr(t, "failsafe", False))).message()
        elif msgid in tm.BUILDERS and t is not None:
            if not self._available(msgid, t):  # perhaps only left out of the snapshot: take a fresh one
                self._wanted_once.add(msgid)
                try:
                    t = self._safe_telemetry()
                finally:
                    self._wanted_once.discard(msgid)
            if t is not None and self._available(msgid, t):
                reply = self._build(msgid, t)
        elif msgid in _CAMERA_ONLY_REQUESTS:
            return CommandOutcome.UNSUPPORTED  # component 1 is not a camera (MAVSDK asks every component)
        if reply is None:
            if msgid not in tm.BUILDERS:
                return CommandOutcome.UNSUPPORTED
            return CommandOutcome.TEMPORARILY_REJECTED
        self._after_ack.append((link, reply, AUTOPILOT_COMPONENT_ID))
        return CommandOutcome.ACCEPTED

    def set_message_interval(self, link: Link, msgid: int, interval_us: float) -> int:
        ok = self._schedules[link.name].set_interval_us(msgid, interval_us)
        return CommandOutcome.ACCEPTED if ok else CommandOutcome.FAILED

    def get_message_interval(self, link: Link, msgid: int) -> int:
        sched = self._schedules[link.name]
        if not sched.streamable(msgid) and msgid != M.MAVLINK_MSG_ID_HEARTBEAT:
            return CommandOutcome.FAILED
        us = (
            int(self._heartbeat.interval_s * 1e6)
            if msgid == M.MAVLINK_MSG_ID_HEARTBEAT
            else sched.interval_us(msgid)
        )
        self._after_ack.append((link, M.MAVLink_message_interval_message(msgid, us), AUTOPILOT_COMPONENT_ID))
        return CommandOutcome.ACCEPTED

    def wants(self, msgid: int) -> bool:
        """Some link streams `msgid`, or a one-shot request for it is being answered: a backend
        may leave out of its snapshot what is costly to compute and nobody wants (sitl's ground
        truth, for example)."""
        return msgid in self._wanted_once or any(msgid in s.interval_s for s in self._schedules.values())

    def stream_interval_us(self, link_name: str, msgid: int) -> int:
        return self._schedules[link_name].interval_us(msgid)

    # --- counters ------------------------------------------------------------------------------------
    @property
    def bad_frames(self) -> int:
        return sum(link.counters.bad_frames for link in self.links)

    def counters(self) -> dict[str, Any]:
        """A JSON-able summary: per link and overall."""
        per_link = {}
        for link in self.links:
            c = link.counters
            per_link[link.name] = {
                "local": "{}:{}".format(*link.local_address) if link.sock is not None else None,
                "peers": [f"{host}:{port}" for host, port in link.peers()],
                "datagrams_in": c.datagrams_in,
                "frames_in": c.frames_in,
                "frames_out": c.frames_out,
                "bad_frames": c.bad_frames,
                "bad_reasons": dict(c.bad_reasons),
                "unknown_msgids": {str(k): v for k, v in c.unknown_msgids.items()},
                "messages_in": dict(c.messages_in),
                "messages_out": dict(c.messages_out),
                "send_errors": c.send_errors,
                "encode_errors": c.encode_errors,
                "signing": vars(c.signing).copy(),
            }
        return {
            "bad_frames": self.bad_frames,
            "commands_executed": self.commands.executed,
            "command_duplicates": self.commands.duplicates,
            "extra_heartbeats": self._heartbeat.extra_beats,
            "mission": vars(self.missions.counters).copy(),
            "param_sets_refused": self.params.sets_refused,
            "handler_errors": self._counts["handler_errors"],
            "other": {k: v for k, v in self._counts.items() if k != "handler_errors"},
            "links": per_link,
        }
