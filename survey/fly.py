"""`survey fly PLAN --connect URL`: fly a survey plan on a MAVLink vehicle and record its photos.

The ground-station side of a survey flight, on pymavlink, as QGroundControl does it for PX4:

1. wait for the vehicle's HEARTBEAT (component 1) on ``--connect`` (``udpin:127.0.0.1:14550`` is
   where PX4 SITL and ``sitl run`` push their GCS link; ``udp:``/``udpout:``/serial URLs work too);
2. wait until it is ready to fly (HOME_POSITION and the SYS_STATUS pre-arm health bit, QGC's
   "Ready to fly"), or go on after ``--ready-timeout`` and let the arming check say why not;
3. upload the plan's mission items with the MISSION_ITEM_INT protocol (MISSION_COUNT, answer each
   MISSION_REQUEST_INT, MISSION_ACK; the count is re-sent when the vehicle does not ask);
4. arm (MAV_CMD_COMPONENT_ARM_DISARM) and start (MAV_CMD_MISSION_START, which puts PX4 in
   AUTO.MISSION);
5. while it flies, print a progress line (current item, position, speed, battery, photos) and
   record every photo: CAMERA_TRIGGER (the autopilot's trigger, time and sequence only) paired with
   the vehicle's own GLOBAL_POSITION_INT and ATTITUDE at that moment. That pairing is the point:
   the thesis's GoPro HERO9 reports no positions (it is not a MAVLink camera; docs/thesis.md slip 10), so
   the companion pairs each shot with the vehicle's position itself. Where a MAVLink camera also
   sends CAMERA_IMAGE_CAPTURED (``sitl run``'s camera component does), its position is kept beside
   ours as a cross-check;
6. wait for the landing and the disarm (commanding RTL if the mission ends in the air), then write
   the capture list: mission id, index, time, lat/lon/alt, attitude, and the photo's GSD and ground
   footprint from ``--camera`` at the height it was taken (``survey plan``'s camera model).

Errors exit non-zero with one line naming the problem: 2 a bad plan or option, 3 no heartbeat,
4 mission refused (the MISSION_ACK result), 5 arming/start refused (with the vehicle's
STATUSTEXT), 6 the flight did not finish within ``--timeout`` (captures so far are still written).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, TextIO

from pymavlink.dialects.v20 import common as mavlink

from survey.camera import PRESETS, CameraError, camera_by_name
from survey.mission import MissionError, MissionItem
from survey.subcommand import add_subcommand, run_standalone

M = mavlink

EXIT_BAD_INPUT, EXIT_NO_VEHICLE, EXIT_MISSION_REFUSED, EXIT_ARM_REFUSED, EXIT_TIMEOUT = 2, 3, 4, 5, 6

GCS_SYSTEM_ID, GCS_COMPONENT_ID = 255, M.MAV_COMP_ID_MISSIONPLANNER  # QGC's ids (255, 190)
AUTOPILOT = M.MAV_COMP_ID_AUTOPILOT1
# MAV_FRAME of a survey item -> the _INT frame MISSION_ITEM_INT carries (x/y in degE7).
INT_FRAMES = {
    M.MAV_FRAME_GLOBAL: M.MAV_FRAME_GLOBAL_INT,
    M.MAV_FRAME_GLOBAL_RELATIVE_ALT: M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    M.MAV_FRAME_GLOBAL_TERRAIN_ALT: M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
}
LINK_LOST_S = 15.0  # wall seconds without a message from the vehicle: give up


def enum_name(enum: str, value: int) -> str:
    """`value`'s name in pymavlink's MAVLink enum table `enum`, prefix dropped ("?" if unknown),
    e.g. enum_name("MAV_RESULT", 2) == "DENIED"."""
    entry = M.enums[enum].get(value)
    if entry is None or entry.name.endswith("_ENUM_END"):
        return "?"
    prefix = "MAV_MISSION_" if enum == "MAV_MISSION_RESULT" else enum + "_"
    return entry.name.removeprefix(prefix)


class FlyError(Exception):
    """The flight could not be flown; `exit_code` says which step failed."""

    def __init__(self, message: str, exit_code: int) -> None:
        super().__init__(message)
        self.exit_code = exit_code

    report: FlightReport | None = None  # what was flown before the error, when the flight started


# ------------------------------------------------------------------------------------------------
# Pure parts: the plan as wire items, a capture record
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class WireItem:
    """One MISSION_ITEM_INT (x, y in degE7 for global frames; z metres)."""

    seq: int
    frame: int
    command: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float


def _deg_e7(v: float) -> int:
    return 0 if math.isnan(v) else int(round(v * 1e7))


def wire_items(items: Iterable[MissionItem]) -> list[WireItem]:
    """Survey mission items -> MISSION_ITEM_INT fields. A NaN position (LAND here) becomes 0, 0,
    which PX4 reads as "at the current position"."""
    out = []
    for seq, it in enumerate(items):
        p1, p2, p3, p4, p5, p6, p7 = it.params
        if it.frame in INT_FRAMES:
            frame, x, y = INT_FRAMES[it.frame], _deg_e7(p5), _deg_e7(p6)
        else:  # MAV_FRAME_MISSION: params 5, 6 are plain numbers
            frame = it.frame
            x = 0 if math.isnan(p5) else int(round(p5))
            y = 0 if math.isnan(p6) else int(round(p6))
        out.append(
            WireItem(
                seq,
                frame,
                it.command,
                int(it.autocontinue),
                p1,
                p2,
                p3,
                p4,
                x,
                y,
                0.0 if math.isnan(p7) else p7,
            )
        )
    return out


@dataclass(frozen=True)
class Capture:
    """One photo: where and how the vehicle was when it was taken."""

    mission_id: str
    index: int  # 0-based, in order of triggering
    trigger_seq: int
    time_boot_s: float  # vehicle clock
    time_utc: str  # ISO 8601 (vehicle's SYSTEM_TIME when it sends one, else this computer's clock)
    lat: float  # degrees
    lon: float
    alt_amsl_m: float
    relative_alt_m: float  # above home
    roll_deg: float
    pitch_deg: float
    yaw_deg: float  # heading, clockwise from North
    position_source: str
    gsd_mm_px: float | None
    footprint_m: tuple[float, float] | None  # ground width, height at this height
    camera_reported: dict | None = None  # CAMERA_IMAGE_CAPTURED position, when a camera sent one

    def to_dict(self) -> dict:
        """JSON-ready: a value the vehicle never sent (NaN) becomes null."""
        d = {
            k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in asdict(self).items()
        }
        d["footprint_m"] = list(self.footprint_m) if self.footprint_m else None
        return d


@dataclass
class FlightReport:
    mission_id: str
    plan: str
    connect: str
    camera: str
    crop_height_m: float
    items: int
    reached: list[int] = field(default_factory=list)
    captures: list[Capture] = field(default_factory=list)
    expected_photos: int | None = None
    duration_s: float = 0.0  # vehicle time from start to disarm
    wall_s: float = 0.0
    completed: bool = False
    statustext: list[str] = field(default_factory=list)
    error: str | None = None

    def to_dict(self) -> dict:
        return {
            "mission_id": self.mission_id,
            "plan": self.plan,
            "connect": self.connect,
            "camera": self.camera,
            "crop_height_m": self.crop_height_m,
            "items": self.items,
            "reached": self.reached,
            "expected_photos": self.expected_photos,
            "n_captures": len(self.captures),
            "duration_s": round(self.duration_s, 3),
            "wall_s": round(self.wall_s, 3),
            "completed": self.completed,
            "error": self.error,
            "position_source": "each shot paired with the vehicle's GLOBAL_POSITION_INT and ATTITUDE at "
            "its CAMERA_TRIGGER (or, from a camera-only vehicle, CAMERA_IMAGE_CAPTURED): "
            "the HERO9 reports no positions (docs/thesis.md slip 10)",
            "captures": [c.to_dict() for c in self.captures],
            "statustext": self.statustext[-50:],
        }


def write_captures(report: FlightReport, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(report.to_dict(), indent=2, allow_nan=False) + "\n")
    os.replace(tmp, path)  # a crash mid-write never leaves half a file
    return path


def read_captures(path: str | Path) -> dict:
    """A capture list written by `survey fly --captures-out` (raises ValueError naming the problem)."""
    try:
        doc = json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: not a capture list: {exc}") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("captures"), list):
        raise ValueError(f"{path}: not a capture list (no 'captures' array)")
    return doc


def default_mission_id(plan_path: str | Path, now: datetime | None = None) -> str:
    now = now or datetime.now(UTC)
    stem = "".join(c if c.isalnum() or c in "_.-" else "-" for c in Path(plan_path).stem) or "mission"
    return f"{stem}-{now:%Y%m%dT%H%M%SZ}"


# ------------------------------------------------------------------------------------------------
# The ground station
# ------------------------------------------------------------------------------------------------
class GroundStation:
    """One pymavlink connection, pumped from the caller's thread: `pump(t)` reads for up to t
    seconds, beats our HEARTBEAT at 1 Hz, and keeps the vehicle's latest messages by type."""

    def __init__(self, url: str, log: Callable[[str], None]) -> None:
        os.environ.setdefault("MAVLINK20", "1")
        from pymavlink import mavutil

        self.mavutil = mavutil
        self.url = url
        self.log = log
        try:
            self.conn = mavutil.mavlink_connection(
                url,
                source_system=GCS_SYSTEM_ID,
                source_component=GCS_COMPONENT_ID,
                dialect="common",
                autoreconnect=True,
            )
        except Exception as exc:  # bad URL, port in use, no such serial device
            raise FlyError(f"cannot open {url}: {exc}", EXIT_BAD_INPUT) from None
        self.m = mavutil.mavlink
        self.latest: dict[str, Any] = {}
        self.statustext: list[str] = []
        self.handlers: list[Callable[[Any], None]] = []
        self.target_system = AUTOPILOT
        self._last_beat = 0.0
        self.last_heard = time.monotonic()
        self._last_beat_vehicle_s = 0.0
        self.vehicle_time_s = 0.0  # the vehicle's time since boot, from its messages

    def close(self) -> None:
        try:
            self.conn.close()
        except Exception:
            pass

    def beat(self) -> None:
        """Our HEARTBEAT at 1 Hz of the *vehicle's* clock (and at least 1 Hz of ours): a simulated
        vehicle at --speed 10 would otherwise hear from us every 10 of its seconds and declare the
        GCS link lost (PX4's COM_DL_LOSS_T)."""
        now = time.monotonic()
        if now - self._last_beat >= 1.0 or self.vehicle_time_s - self._last_beat_vehicle_s >= 0.5:
            self._last_beat = now
            self._last_beat_vehicle_s = self.vehicle_time_s
            try:
                self.conn.mav.heartbeat_send(
                    self.m.MAV_TYPE_GCS, self.m.MAV_AUTOPILOT_INVALID, 0, 0, self.m.MAV_STATE_ACTIVE
                )
            except OSError:
                pass  # udpin: before the vehicle has spoken there is nobody to send to

    def pump(self, seconds: float) -> list:
        """Read messages for `seconds` (wall); returns those from the vehicle's system."""
        deadline = time.monotonic() + seconds
        got = []
        while True:
            self.beat()
            left = deadline - time.monotonic()
            try:
                msg = self.conn.recv_match(blocking=True, timeout=max(0.0, min(left, 0.05)))
            except (OSError, ConnectionError):
                msg = None
            if msg is not None and msg.get_type() != "BAD_DATA":
                if msg.get_srcSystem() == self.target_system or msg.get_type() == "HEARTBEAT":
                    self.last_heard = time.monotonic()
                    self._keep(msg)
                    got.append(msg)
            if time.monotonic() >= deadline:
                return got

    def _keep(self, msg) -> None:
        t = msg.get_type()
        if t == "HEARTBEAT" and msg.get_srcComponent() != AUTOPILOT:
            self.latest.setdefault("HEARTBEAT_OTHER", msg)
            for h in self.handlers:
                h(msg)
            return
        self.latest[t] = msg
        boot_ms = getattr(msg, "time_boot_ms", None)
        if boot_ms is not None and boot_ms / 1e3 > self.vehicle_time_s:
            self.vehicle_time_s = boot_ms / 1e3
            self.beat()
        if t == "STATUSTEXT":
            text = msg.text if isinstance(msg.text, str) else msg.text.decode("ascii", "replace")
            self.statustext.append(text.rstrip("\0"))
            self.log(f"vehicle: {text.rstrip(chr(0))}")
        for h in self.handlers:
            h(msg)

    def wait(self, mtype: str, cond: Callable[[Any], bool] = lambda m: True, timeout_s: float = 5.0):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for msg in self.pump(min(0.1, max(0.0, deadline - time.monotonic()))):
                if msg.get_type() == mtype and cond(msg):
                    return msg
        return None

    def wait_heartbeat(self, timeout_s: float):
        def is_vehicle(h) -> bool:
            return h.get_srcComponent() == AUTOPILOT and h.autopilot != self.m.MAV_AUTOPILOT_INVALID

        hb = self.wait("HEARTBEAT", is_vehicle, timeout_s)
        if hb is None:
            raise FlyError(
                f"no vehicle heartbeat on {self.url} within {timeout_s:g} s (is the vehicle "
                f"running and sending its MAVLink stream to this address?)",
                EXIT_NO_VEHICLE,
            )
        self.target_system = hb.get_srcSystem()
        self.latest["HEARTBEAT"] = hb
        return hb

    def command(self, command: int, *params: float, timeout_s: float = 1.5, retries: int = 4) -> int:
        """COMMAND_LONG with retries (confirmation counter incremented, as MAVSDK does); the result."""
        p = [float(v) for v in params] + [0.0] * (7 - len(params))
        for attempt in range(retries):
            self.conn.mav.command_long_send(self.target_system, AUTOPILOT, command, attempt, *p)
            ack = self.wait("COMMAND_ACK", lambda a: a.command == command, timeout_s)
            if ack is not None and ack.result != self.m.MAV_RESULT_IN_PROGRESS:
                return int(ack.result)
        raise FlyError(f"no COMMAND_ACK for command {command} after {retries} tries", EXIT_NO_VEHICLE)

    def upload(self, items: list[WireItem], timeout_s: float = 30.0, retry_s: float = 1.5) -> int:
        """MISSION_ITEM_INT upload; returns the MISSION_ACK type (0 = accepted)."""
        m = self.m
        mission_type = m.MAV_MISSION_TYPE_MISSION
        deadline = time.monotonic() + timeout_s
        last_activity = 0.0
        sent_count = False
        while time.monotonic() < deadline:
            if not sent_count or time.monotonic() - last_activity > retry_s:
                # (re)start: the vehicle asks for item 0 again, so a lost MISSION_COUNT or item heals
                self.conn.mav.mission_count_send(self.target_system, AUTOPILOT, len(items), mission_type)
                sent_count = True
                last_activity = time.monotonic()
            for msg in self.pump(0.05):
                t = msg.get_type()
                if (
                    t in ("MISSION_REQUEST_INT", "MISSION_REQUEST")
                    and getattr(msg, "mission_type", 0) == mission_type
                ):
                    if not 0 <= msg.seq < len(items):
                        continue
                    it = items[msg.seq]
                    self.conn.mav.mission_item_int_send(
                        self.target_system,
                        AUTOPILOT,
                        it.seq,
                        it.frame,
                        it.command,
                        1 if it.seq == 0 else 0,
                        it.autocontinue,
                        it.param1,
                        it.param2,
                        it.param3,
                        it.param4,
                        it.x,
                        it.y,
                        it.z,
                        mission_type,
                    )
                    last_activity = time.monotonic()
                elif t == "MISSION_ACK" and getattr(msg, "mission_type", 0) == mission_type:
                    return int(msg.type)
        raise FlyError(
            f"mission upload of {len(items)} items did not finish within {timeout_s:g} s",
            EXIT_MISSION_REFUSED,
        )


# ------------------------------------------------------------------------------------------------
# The flight
# ------------------------------------------------------------------------------------------------
def fly(
    plan_path: str | Path,
    connect: str,
    *,
    timeout_s: float = 1800.0,
    heartbeat_timeout_s: float = 30.0,
    ready_timeout_s: float = 60.0,
    mission_id: str | None = None,
    camera: str = "gopro-hero9-thesis",
    crop_height_m: float = 1.0,
    progress_interval_s: float = 2.0,
    captures_out: str | Path | None = None,
    log: Callable[[str], None] | None = None,
) -> FlightReport:
    """Fly `plan_path` on the vehicle at `connect`; returns the report (raises FlyError)."""
    from survey.plan_cli import load_mission_file

    say = log or (lambda s: print(s, file=sys.stderr, flush=True))
    try:
        cam = camera_by_name(camera)
    except CameraError as exc:
        raise FlyError(str(exc), EXIT_BAD_INPUT) from None
    if not math.isfinite(crop_height_m) or crop_height_m < 0:
        raise FlyError(f"--crop-height must be >= 0 m, got {crop_height_m!r}", EXIT_BAD_INPUT)
    plan_path = Path(plan_path)
    if not plan_path.is_file():
        raise FlyError(f"{plan_path}: plan file not found", EXIT_BAD_INPUT)
    try:
        loaded, problems = load_mission_file(plan_path)
    except MissionError as exc:
        raise FlyError(str(exc), EXIT_BAD_INPUT) from None
    if loaded is None or problems:
        raise FlyError(f"{plan_path}: not a usable mission: " + "; ".join(problems), EXIT_BAD_INPUT)
    items = wire_items(loaded.items)
    mid = mission_id or default_mission_id(plan_path)
    report = FlightReport(
        mid,
        str(plan_path),
        connect,
        cam.name,
        crop_height_m,
        len(items),
        expected_photos=loaded.describe().get("expected_photos"),
    )
    t_wall0 = time.monotonic()

    def finish(error: FlyError | None) -> None:
        report.wall_s = time.monotonic() - t_wall0
        report.error = str(error) if error else None
        report.statustext = list(gcs.statustext) if gcs is not None else []
        if captures_out is not None:
            write_captures(report, captures_out)

    gcs: GroundStation | None = None
    try:
        gcs = GroundStation(connect, say)
        say(f"fly: waiting for a vehicle on {connect} ...")
        hb = gcs.wait_heartbeat(heartbeat_timeout_s)
        say(f"fly: vehicle sysid {gcs.target_system} (autopilot {hb.autopilot}, type {hb.type})")
        _wait_ready(gcs, ready_timeout_s, say)
        say(f"fly: uploading {len(items)} mission items ({plan_path.name}) ...")
        result = gcs.upload(items)
        if result != 0:
            raise FlyError(
                f"mission refused: MISSION_ACK {enum_name('MAV_MISSION_RESULT', result)} ({result})"
                + _texts(gcs, 5),
                EXIT_MISSION_REFUSED,
            )
        say("fly: mission accepted")
        _fly_mission(
            gcs,
            report,
            cam,
            crop_height_m,
            timeout_s - (time.monotonic() - t_wall0),
            progress_interval_s,
            say,
            captures_out,
        )
    except FlyError as exc:
        finish(exc)
        if gcs is not None:
            gcs.close()
        exc.report = report
        raise
    except KeyboardInterrupt:  # Ctrl-C or SIGTERM: keep what was recorded
        finish(FlyError("interrupted", 130))
        if gcs is not None:
            gcs.close()
        raise
    finish(None)
    gcs.close()
    return report


def _texts(gcs: GroundStation, n: int, since: int = 0) -> str:
    texts = gcs.statustext[since:][-n:]
    return f"; vehicle says: {' | '.join(texts)}" if texts else ""


def _wait_ready(gcs: GroundStation, timeout_s: float, say: Callable[[str], None]) -> None:
    deadline = time.monotonic() + timeout_s
    announced = False
    while time.monotonic() < deadline:
        gcs.pump(0.1)
        st = gcs.latest.get("SYS_STATUS")
        if (
            "HOME_POSITION" in gcs.latest
            and st is not None
            and st.onboard_control_sensors_health & M.MAV_SYS_STATUS_PREARM_CHECK
        ):
            say("fly: vehicle ready to fly (home set, pre-arm checks pass)")
            return
        if not announced:
            say("fly: waiting for the vehicle to be ready (home position, pre-arm checks) ...")
            announced = True
    say(f"fly: vehicle not reported ready within {timeout_s:g} s; trying to arm anyway")


def _fly_mission(
    gcs: GroundStation,
    report: FlightReport,
    cam,
    crop_height_m: float,
    timeout_s: float,
    progress_interval_s: float,
    say: Callable[[str], None],
    captures_out: str | Path | None = None,
) -> None:
    m = gcs.m
    shots: dict[int, Capture] = {}  # by trigger time (usec): trigger and image message meet there
    camera_msgs: dict[int, Any] = {}
    boot_to_unix: list[float] = []
    t_start_boot: list[float] = []
    state: dict[str, Any] = {
        "completed": False,
        "airborne": False,
        "disarmed_after_flight": False,
        "disarmed_on_ground": False,
        "seen_trigger": False,
        "last_boot_s": 0.0,
    }

    def utc_of(boot_s: float) -> str:
        if boot_to_unix:
            return datetime.fromtimestamp(boot_s + boot_to_unix[0], UTC).isoformat(timespec="milliseconds")
        return datetime.now(UTC).isoformat(timespec="milliseconds")

    def announce(c: Capture) -> None:
        yaw = f"{round(c.yaw_deg) % 360}" if math.isfinite(c.yaw_deg) else "?"
        say(f"fly: photo {c.index + 1} at {c.lat:.7f}, {c.lon:.7f}, {c.relative_alt_m:.2f} m (yaw {yaw} deg)")

    def make_capture(usec: int, seq: int, trigger: str) -> Capture:
        gp = gcs.latest.get("GLOBAL_POSITION_INT")
        att = gcs.latest.get("ATTITUDE")
        boot_s = usec / 1e6
        if gp is not None:
            lat, lon, alt, rel = gp.lat / 1e7, gp.lon / 1e7, gp.alt / 1000.0, gp.relative_alt / 1000.0
            src = f"vehicle GLOBAL_POSITION_INT at {trigger}"
        else:
            lat = lon = alt = rel = math.nan
            src = "none (no GLOBAL_POSITION_INT yet)"
        roll, pitch, yaw = (
            (math.degrees(att.roll), math.degrees(att.pitch), round(math.degrees(att.yaw), 3) % 360.0)
            if att is not None
            else (math.nan,) * 3
        )
        h = rel - crop_height_m
        gsd = cam.gsd_mm_px(h) if math.isfinite(h) and h > 0 else None
        fp = cam.footprint_m(h) if math.isfinite(h) and h > 0 else None
        return Capture(
            report.mission_id,
            len(shots),
            seq,
            boot_s,
            utc_of(boot_s),
            lat,
            lon,
            alt,
            rel,
            roll,
            pitch,
            yaw,
            src,
            gsd,
            tuple(fp) if fp else None,
        )

    def recorded() -> None:
        """Keep the report current, and on disk after every photo: a killed GCS loses nothing."""
        report.captures = sorted(shots.values(), key=lambda c: c.index)
        if captures_out is not None:
            write_captures(report, captures_out)

    def on_message(msg) -> None:
        t = msg.get_type()
        if t == "SYSTEM_TIME" and msg.time_unix_usec > 0 and not boot_to_unix:
            boot_to_unix.append(msg.time_unix_usec / 1e6 - msg.time_boot_ms / 1e3)
        elif t == "GLOBAL_POSITION_INT":
            state["last_boot_s"] = msg.time_boot_ms / 1e3
            if msg.relative_alt > 1000:  # 1 m up: flying, even from a vehicle without EXTENDED_SYS_STATE
                state["airborne"] = True
        elif t == "CAMERA_TRIGGER":
            state["seen_trigger"] = True
            if msg.time_usec not in shots:
                shots[msg.time_usec] = make_capture(msg.time_usec, msg.seq, "CAMERA_TRIGGER")
                announce(shots[msg.time_usec])
            elif shots[msg.time_usec].trigger_seq < 0:  # its image report came first
                from dataclasses import replace

                shots[msg.time_usec] = replace(shots[msg.time_usec], trigger_seq=msg.seq)
            if msg.time_usec in camera_msgs:
                _attach_camera(shots, msg.time_usec, camera_msgs.pop(msg.time_usec))
            recorded()
        elif t == "CAMERA_IMAGE_CAPTURED":
            # Matched to its trigger by timestamp: time_utc is UTC (µs) from a real camera and from
            # `sitl run`, mapped back to the vehicle's boot clock with SYSTEM_TIME (within 2 ms); an
            # unmatched one (another clock) is left out: our pairing does not depend on it.
            key = _boot_usec_of(msg.time_utc, boot_to_unix, shots)
            if key is not None and key != msg.time_utc:
                msg.time_utc = key
            if msg.time_utc in shots:
                _attach_camera(shots, msg.time_utc, msg)
                recorded()
            elif not state["seen_trigger"]:
                # A camera that reports its photos while the autopilot sends no CAMERA_TRIGGER: the
                # photo's report is the trigger, paired with the vehicle's pose in the same way.
                shots[msg.time_utc] = make_capture(msg.time_utc, -1, "CAMERA_IMAGE_CAPTURED")
                _attach_camera(shots, msg.time_utc, msg)
                announce(shots[msg.time_utc])
                recorded()
            else:
                camera_msgs[msg.time_utc] = msg
        elif t == "MISSION_ITEM_REACHED":
            if msg.seq not in report.reached:
                report.reached.append(msg.seq)
        elif t == "MISSION_CURRENT" and getattr(msg, "mission_state", 0) == M.MISSION_STATE_COMPLETE:
            state["completed"] = True
        elif t == "EXTENDED_SYS_STATE":
            if msg.landed_state not in (M.MAV_LANDED_STATE_UNDEFINED, M.MAV_LANDED_STATE_ON_GROUND):
                state["airborne"] = True
        elif t == "HEARTBEAT" and msg.get_srcComponent() == AUTOPILOT:
            if not msg.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED:
                state["disarmed_after_flight" if state["airborne"] else "disarmed_on_ground"] = True
            else:
                state["disarmed_on_ground"] = False

    gcs.handlers.append(on_message)
    n_texts = len(gcs.statustext)
    result = gcs.command(m.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    if result != m.MAV_RESULT_ACCEPTED:
        gcs.pump(0.3)  # the STATUSTEXT that says why follows the ACK
        raise FlyError(
            f"arming refused: COMMAND_ACK {enum_name('MAV_RESULT', result)} ({result})"
            + _texts(gcs, 5, n_texts),
            EXIT_ARM_REFUSED,
        )
    say("fly: armed")
    n_texts = len(gcs.statustext)
    # param1 first item 0, param2 last item: the whole mission (QGC sends 0, count - 1)
    result = gcs.command(m.MAV_CMD_MISSION_START, 0, report.items - 1)
    if result != m.MAV_RESULT_ACCEPTED:
        gcs.pump(0.3)
        raise FlyError(
            f"mission start refused: COMMAND_ACK {enum_name('MAV_RESULT', result)} ({result})"
            + _texts(gcs, 5, n_texts),
            EXIT_ARM_REFUSED,
        )
    say("fly: mission started (AUTO.MISSION)")
    t0 = time.monotonic()
    gcs.pump(0.2)
    state["disarmed_on_ground"] = False  # heartbeats from before the arming
    t_start_boot.append(state["last_boot_s"])
    last_print = 0.0
    rtl_sent_at: float | None = None
    while True:
        gcs.pump(0.1)
        now = time.monotonic()
        if now - last_print >= progress_interval_s:
            last_print = now
            say(_progress_line(gcs, report, len(shots)))
        if state["disarmed_after_flight"]:
            break
        if state["disarmed_on_ground"] and now - t0 > 2.0:
            raise FlyError(
                "the vehicle disarmed without taking off" + _texts(gcs, 5, n_texts), EXIT_ARM_REFUSED
            )
        if state["completed"] and rtl_sent_at is None:
            rtl_sent_at = now
        if rtl_sent_at is not None and state["airborne"] and now - rtl_sent_at > 10.0 and rtl_sent_at > 0:
            ext = gcs.latest.get("EXTENDED_SYS_STATE")
            if ext is not None and ext.landed_state == 2:  # IN_AIR: the plan ends without LAND/RTL
                say("fly: mission complete in the air; commanding return to launch")
                gcs.command(m.MAV_CMD_NAV_RETURN_TO_LAUNCH)
                rtl_sent_at = -1.0
        if now - gcs.last_heard > LINK_LOST_S:
            report.captures = sorted(shots.values(), key=lambda c: c.index)
            raise FlyError(
                f"vehicle link lost: nothing heard for {LINK_LOST_S:g} s; last: "
                + _progress_line(gcs, report, len(shots)).removeprefix("fly: ")
                + _texts(gcs, 3),
                EXIT_NO_VEHICLE,
            )
        if now - t0 > timeout_s:
            report.captures = sorted(shots.values(), key=lambda c: c.index)
            report.duration_s = state["last_boot_s"] - t_start_boot[0]
            raise FlyError(
                f"the flight did not finish within {timeout_s:.0f} s (wall): "
                + _progress_line(gcs, report, len(shots)).removeprefix("fly: "),
                EXIT_TIMEOUT,
            )
    gcs.pump(0.3)  # late CAMERA_IMAGE_CAPTURED / STATUSTEXT
    report.captures = sorted(shots.values(), key=lambda c: c.index)
    report.duration_s = state["last_boot_s"] - t_start_boot[0]
    report.completed = state["completed"]
    report.reached.sort()
    say(
        f"fly: landed and disarmed after {report.duration_s:.1f} s vehicle time; "
        f"{len(report.captures)} photos recorded (plan expects {report.expected_photos})"
    )


def _boot_usec_of(time_utc_us: int, boot_to_unix: list[float], shots: dict[int, Capture]) -> int | None:
    """The trigger time (boot µs) a UTC camera time belongs to, or the time itself when it is not UTC."""
    if time_utc_us < 10**15 or not boot_to_unix:  # before 2001: a boot-clock time, not UTC
        return time_utc_us
    boot_us = time_utc_us - int(round(boot_to_unix[0] * 1e6))
    near = [u for u in shots if abs(u - boot_us) <= 2000]
    return min(near, key=lambda u: abs(u - boot_us)) if near else boot_us


def _attach_camera(shots: dict[int, Capture], usec: int, msg) -> None:
    from dataclasses import replace

    c = shots[usec]
    shots[usec] = replace(
        c,
        camera_reported={
            "image_index": int(msg.image_index),
            "lat": msg.lat / 1e7,
            "lon": msg.lon / 1e7,
            "alt_amsl_m": msg.alt / 1000.0,
            "relative_alt_m": msg.relative_alt / 1000.0,
            "capture_result": int(msg.capture_result),
        },
    )


def _progress_line(gcs: GroundStation, report: FlightReport, n_photos: int) -> str:
    cur = gcs.latest.get("MISSION_CURRENT")
    gp = gcs.latest.get("GLOBAL_POSITION_INT")
    st = gcs.latest.get("SYS_STATUS")
    item = f"item {cur.seq + 1}/{report.items}" if cur is not None else f"item ?/{report.items}"
    if gp is not None:
        speed = math.hypot(gp.vx, gp.vy) / 100.0
        pos = (
            f"t {gp.time_boot_ms / 1000:7.1f} s  {gp.lat / 1e7:.7f}, {gp.lon / 1e7:.7f}  "
            f"alt {gp.relative_alt / 1000:5.2f} m  {speed:4.2f} m/s"
        )
        stale_s = gcs.vehicle_time_s - gp.time_boot_ms / 1000
        if stale_s > 3.0:  # PX4 stops GLOBAL_POSITION_INT when its position estimate is invalid
            pos += f" (no position for {stale_s:.0f} s)"
    else:
        pos = "position ?"
    batt = f"batt {st.battery_remaining:3d} %" if st is not None and st.battery_remaining >= 0 else "batt ?"
    return f"fly: {item} (reached {len(report.reached)})  {pos}  {batt}  photos {n_photos}"


# ------------------------------------------------------------------------------------------------
# Command line
# ------------------------------------------------------------------------------------------------
def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("plan", metavar="PLAN", help="a QGroundControl .plan or QGC WPL file (survey plan)")
    p.add_argument(
        "--connect",
        default="udpin:127.0.0.1:14550",
        metavar="URL",
        help="the vehicle's MAVLink: udpin:HOST:PORT (listen; PX4 SITL's GCS link pushes to "
        "14550), udp:/udpout:HOST:PORT, or a serial device (default udpin:127.0.0.1:14550)",
    )
    p.add_argument(
        "--timeout",
        type=float,
        default=1800.0,
        metavar="S",
        help="give up when the flight has not ended after S wall seconds (default 1800)",
    )
    p.add_argument(
        "--heartbeat-timeout",
        type=float,
        default=30.0,
        metavar="S",
        help="wait this long for the vehicle's heartbeat (default 30)",
    )
    p.add_argument(
        "--ready-timeout",
        type=float,
        default=60.0,
        metavar="S",
        help="wait this long for home and pre-arm checks before trying to arm (default 60)",
    )
    p.add_argument("--mission-id", help="capture list's mission id (default: plan name + UTC time)")
    p.add_argument(
        "--camera",
        default="gopro-hero9-thesis",
        choices=sorted(PRESETS),
        help="the camera the plan was made for: GSD and footprint of each photo "
        "(default gopro-hero9-thesis, the thesis preset's)",
    )
    p.add_argument(
        "--crop-height",
        type=float,
        default=1.0,
        metavar="M",
        help="crop height: the camera's height over the canopy is altitude minus this (1)",
    )
    p.add_argument("--captures-out", metavar="FILE.json", help="write the capture list here")
    p.add_argument(
        "--progress-interval",
        type=float,
        default=2.0,
        metavar="S",
        help="seconds between progress lines (default 2)",
    )
    p.add_argument("--json", action="store_true", help="print the report as JSON on stdout")
    p.set_defaults(func=_handle)


def _sigterm(signum, frame) -> None:
    raise KeyboardInterrupt


def _handle(args: argparse.Namespace) -> int:
    import signal

    if threading_main():
        signal.signal(signal.SIGTERM, _sigterm)  # a killed `survey fly` still writes its captures
    for name in ("timeout", "heartbeat_timeout", "ready_timeout", "progress_interval"):
        v = getattr(args, name)
        if not math.isfinite(v) or v <= 0:
            print(f"survey fly: error: --{name.replace('_', '-')} must be > 0, got {v!r}", file=sys.stderr)
            return EXIT_BAD_INPUT
    try:
        report = fly(
            args.plan,
            args.connect,
            timeout_s=args.timeout,
            heartbeat_timeout_s=args.heartbeat_timeout,
            ready_timeout_s=args.ready_timeout,
            mission_id=args.mission_id,
            camera=args.camera,
            crop_height_m=args.crop_height,
            progress_interval_s=args.progress_interval,
            captures_out=args.captures_out,
        )
    except FlyError as exc:
        print(f"survey fly: error: {exc}", file=sys.stderr)
        if args.captures_out and exc.report is not None and exc.report.captures:
            print(
                f"survey fly: the {len(exc.report.captures)} photos recorded so far are in "
                f"{args.captures_out}",
                file=sys.stderr,
            )
        return exc.exit_code
    except KeyboardInterrupt:
        print("survey fly: interrupted (the vehicle keeps flying its mission)", file=sys.stderr)
        return 130
    if args.json:
        print(json.dumps(report.to_dict(), indent=2, allow_nan=False))
    else:
        _print_table(report, args.captures_out)
    return 0


def _print_table(report: FlightReport, out: str | None, stream: TextIO = sys.stdout) -> None:
    from tabulate import tabulate

    rows = [
        (
            c.index,
            f"{c.time_boot_s:.1f}",
            f"{c.lat:.7f}",
            f"{c.lon:.7f}",
            f"{c.relative_alt_m:.2f}",
            f"{c.yaw_deg:.0f}",
            f"{c.gsd_mm_px:.2f}" if c.gsd_mm_px else "-",
            f"{c.footprint_m[0]:.1f} x {c.footprint_m[1]:.1f}" if c.footprint_m else "-",
        )
        for c in report.captures
    ]
    print(
        tabulate(
            rows,
            headers=("photo", "t (s)", "lat", "lon", "alt (m)", "yaw (deg)", "GSD (mm/px)", "footprint (m)"),
            disable_numparse=True,
        ),
        file=stream,
    )
    print(
        f"\nmission {report.mission_id}: {len(report.captures)} photos (plan expects "
        f"{report.expected_photos}), {len(report.reached)} items reached, {report.duration_s:.1f} s flown"
        + (f"; capture list in {out}" if out else ""),
        file=stream,
    )


def threading_main() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


def register(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add `survey fly` to the survey CLI."""
    return add_subcommand(
        subparsers, "fly", "fly a plan on a MAVLink vehicle and record its photos", __doc__, add_arguments
    )


def main(argv: Iterable[str] | None = None) -> int:
    return run_standalone("survey fly", add_arguments, argv, description=__doc__.split("\n\n")[0])


if __name__ == "__main__":
    raise SystemExit(main())
