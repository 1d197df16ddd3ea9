"""`survey capture`: the companion process that takes, geotags, keeps and posts the survey's photos.

It sits on the autopilot's onboard link (PX4: a MAVLink instance in Onboard mode; `sitl run`: the API
link) and, optionally, relays between the autopilot and a ground station (`--gcs`, what
mavlink-router does on a real companion), so the GCS sees the camera component too.

Triggers (`--trigger`):
- `autopilot` (default): PX4's simple-camera mode (TRIG_INTERFACE=3, TRIG_MODE=4): each
  CAMERA_TRIGGER (seq, time_usec on the autopilot's clock) is one photo; also Camera Protocol v2
  MAV_CMD_IMAGE_START_CAPTURE sent to our component (single shots and interval sequences, timed
  on the companion's clock, mapped to the autopilot's with TIMESYNC);
- `plan`: our own hover-and-capture at the plan's capture points (the vehicle within `--radius`
  of a point and slower than 0.3 m/s), for autopilots that send no camera messages.

Per photo, in this order: the queue records the trigger (durable) -> the camera fires -> the geotag
is interpolated at the trigger time from the autopilot's GLOBAL_POSITION_INT/ATTITUDE -> the camera
component broadcasts CAMERA_IMAGE_CAPTURED -> a worker fetches the file, writes the EXIF-geotagged
copy and the Pix4D/ODM sidecars -> the uploader posts it to `survey serve`. SIGINT/SIGTERM stops
taking photos, finishes the queue (up to `--drain-timeout`), writes the manifest and exits.
"""

from __future__ import annotations

import json
import math
import os
import queue as queue_mod
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from survey.capture.component import CompanionCamera
from survey.capture.exif import ExifError, GeotagRow, write_geotagged_copy, write_sidecars
from survey.capture.geotag import ClockMap, Geotag, Pose, PoseHistory, iso_utc
from survey.capture.port import Camera, CameraError, sha256_file
from survey.capture.queue import CaptureQueue
from survey.capture.uploader import Uploader

HIL_STATE_QUATERNION = 115
GLOBAL_POSITION_INT = 33
ATTITUDE_QUATERNION = 31
TIMESYNC_PERIOD_S = 1.0
LINK_LOST_S = 3.0  # wall seconds without the autopilot's position: say so in the geotags


@dataclass
class CaptureOptions:
    connect: str
    mission_id: str
    out: Path
    queue_path: Path | None = None
    service_url: str | None = None
    token: str | None = None
    gcs: str | None = None
    trigger: str = "autopilot"  # or "plan"
    capture_points: list[tuple[float, float]] = field(default_factory=list)  # (lat, lon) for --trigger plan
    radius_m: float = 1.0
    crop_height_m: float = 1.0
    component_id: int = 100
    want_truth: bool = False  # ask for HIL_STATE_QUATERNION (the sim camera's ground truth)
    advertise_camera: bool = True  # be the MAVLink camera component (not when the camera is one itself)
    drain_timeout_s: float = 600.0
    geotag_wait_s: float = 0.5  # wait this long for a pose sample after the trigger time


class CaptureProcess:
    def __init__(self, options: CaptureOptions, camera: Camera, log: Callable[[str], None] = print) -> None:
        os.environ.setdefault("MAVLINK20", "1")
        from pymavlink import mavutil

        self.o = options
        self.camera = camera
        self.log = log
        self.m = mavutil.mavlink
        self.conn = mavutil.mavlink_connection(
            options.connect,
            source_system=1,
            source_component=options.component_id,
            dialect="common",
            autoreconnect=True,
        )
        self.gcs = (
            mavutil.mavlink_connection(
                options.gcs, source_system=1, source_component=options.component_id, dialect="common"
            )
            if options.gcs
            else None
        )
        self.out = Path(options.out)
        (self.out / "original").mkdir(parents=True, exist_ok=True)
        (self.out / "geotagged").mkdir(parents=True, exist_ok=True)
        self.queue = CaptureQueue(options.queue_path or self.out / "queue.sqlite")
        self.poses = PoseHistory()
        self.truth = PoseHistory(
            name="HIL_STATE_QUATERNION (ground truth)", base_accuracy_h_m=0.0, base_accuracy_v_m=0.0
        )
        self.clock = ClockMap()
        self.component = CompanionCamera(camera.identity, options.component_id)
        self.component.image_count = self.queue.max_seq(options.mission_id) + 1
        self.uploader = (
            Uploader(self.queue, options.service_url, options.token, log=log) if options.service_url else None
        )
        self.system_id = 1
        self._stop = threading.Event()
        self._shots: queue_mod.Queue = queue_mod.Queue()
        self._work = threading.Event()
        self._send_lock = threading.RLock()
        self._last_truth_mono = -math.inf
        self._last_trigger: tuple[str, float] | None = None
        self._camera_done = threading.Event()
        self.camera_ready = threading.Event()
        self.fatal: CameraError | None = None
        self._lock = threading.Lock()
        self._last_pose_mono = -math.inf
        self._timesync_sent: dict[int, float] = {}
        self._next_interval_mono: float | None = None
        self._done_points: set[int] = set()
        self._own_seq = max(self.queue.max_seq(options.mission_id) + 1, 0)
        self._heard_autopilot = False
        self.counts = {"triggers": 0, "duplicates_ignored": 0, "camera_errors": 0}
        self._camera_feed = getattr(camera, "on_mavlink", None)
        if hasattr(camera, "attach"):
            camera.attach(self._to_autopilot)

    # -- MAVLink ---------------------------------------------------------------------------------------
    def _send(self, msg) -> None:
        with self._send_lock:
            for c in (self.conn, self.gcs):
                if c is None:
                    continue
                try:
                    c.mav.send(msg)
                except OSError:
                    pass  # udpin before the peer has spoken

    def _beat(self) -> None:
        m = self.m
        if self.o.advertise_camera:
            self._send(
                m.MAVLink_heartbeat_message(
                    m.MAV_TYPE_CAMERA, m.MAV_AUTOPILOT_INVALID, 0, 0, m.MAV_STATE_ACTIVE, 3
                )
            )
        else:
            self._to_autopilot(
                lambda mav: mav.heartbeat_send(
                    m.MAV_TYPE_ONBOARD_CONTROLLER, m.MAV_AUTOPILOT_INVALID, 0, 0, m.MAV_STATE_ACTIVE
                )
            )
        now = time.monotonic()
        ns = int(now * 1e9)
        self._timesync_sent[ns] = now
        del_old = [k for k, v in self._timesync_sent.items() if now - v > 10.0]
        for k in del_old:
            del self._timesync_sent[k]
        self._to_autopilot(lambda mav: mav.timesync_send(0, ns))
        if self.o.want_truth and now - self._last_truth_mono > 1.0:
            # ground truth at 50 Hz (the sim camera photographs from it), asked until it flows
            self._to_autopilot(
                lambda mav: mav.command_long_send(
                    self.system_id,
                    1,
                    m.MAV_CMD_SET_MESSAGE_INTERVAL,
                    0,
                    HIL_STATE_QUATERNION,
                    20_000,
                    0,
                    0,
                    0,
                    0,
                    0,
                )
            )

    def _to_autopilot(self, send: Callable) -> None:
        """Requests of the companion computer itself go out as MAV_COMP_ID_ONBOARD_COMPUTER (191):
        the camera component's id is for the camera's own messages (an autopilot that has a camera
        100 of its own drops frames from "itself")."""
        mav = self.conn.mav
        with self._send_lock:
            mav.srcComponent = self.m.MAV_COMP_ID_ONBOARD_COMPUTER
            try:
                send(mav)
            except OSError:
                pass
            finally:
                mav.srcComponent = self.o.component_id

    def _boot_ms(self) -> int:
        b = self.clock.boot_of_mono(time.monotonic())
        return int(b * 1000) if math.isfinite(b) else 0

    def _on_message(self, msg, from_gcs: bool = False) -> None:
        t = msg.get_type()
        if t == "BAD_DATA":
            return
        now = time.monotonic()
        if not from_gcs and self.gcs is not None:
            try:
                self.gcs.write(msg.get_msgbuf())  # relay the autopilot to the GCS
            except OSError:
                pass
        if from_gcs:
            target_comp = getattr(msg, "target_component", None)
            if target_comp not in (None, 0, self.o.component_id) or t not in ("COMMAND_LONG", "COMMAND_INT"):
                try:
                    self.conn.write(msg.get_msgbuf())  # the GCS's traffic for the autopilot
                except OSError:
                    pass
                if t not in ("COMMAND_LONG", "COMMAND_INT") or target_comp not in (0, self.o.component_id):
                    return
        src_comp = msg.get_srcComponent()
        if self._camera_feed is not None and not from_gcs:
            self._camera_feed(msg)
        if not from_gcs and src_comp == 1:
            self._heard_autopilot = True
            self.system_id = msg.get_srcSystem()
        if t == "GLOBAL_POSITION_INT":
            self.poses.add_position(
                msg.time_boot_ms / 1e3,
                msg.lat / 1e7,
                msg.lon / 1e7,
                msg.alt / 1e3,
                msg.relative_alt / 1e3,
                msg.vx / 100.0,
                msg.vy / 100.0,
            )
            self.clock.add_boot_sample(now, msg.time_boot_ms / 1e3)
            self._last_pose_mono = now
            if self.o.trigger == "plan":
                self._plan_trigger(msg)
        elif t == "ATTITUDE_QUATERNION":
            self.poses.add_attitude(msg.time_boot_ms / 1e3, (msg.q1, msg.q2, msg.q3, msg.q4))
        elif t == "ATTITUDE":
            from flightcore.rotations import quaternion_from_euler

            self.poses.add_attitude(
                msg.time_boot_ms / 1e3, quaternion_from_euler(msg.roll, msg.pitch, msg.yaw)
            )
        elif t == "HIL_STATE_QUATERNION":
            ts = msg.time_usec / 1e6
            self._last_truth_mono = now
            self.truth.add_position(ts, msg.lat / 1e7, msg.lon / 1e7, msg.alt / 1e3, 0.0)  # rel: from home
            self.truth.add_attitude(ts, tuple(msg.attitude_quaternion))
        elif t == "HOME_POSITION":
            self._home_alt_m = msg.altitude / 1e3
        elif t == "SYSTEM_TIME":
            self.clock.add_system_time(msg.time_unix_usec, msg.time_boot_ms)
        elif t == "TIMESYNC" and msg.tc1 != 0:
            sent = self._timesync_sent.pop(msg.ts1, None)
            if sent is not None:
                self.clock.add_timesync(sent, now, msg.tc1 / 1e9)
        elif t == "CAMERA_TRIGGER" and src_comp == 1 and self.o.trigger == "autopilot":
            self._trigger(int(msg.seq), "CAMERA_TRIGGER", msg.time_usec / 1e6)
        elif t in ("COMMAND_LONG", "COMMAND_INT") and self.o.advertise_camera:
            if msg.target_component in (0, self.o.component_id):
                self._command(msg)

    def _command(self, msg) -> None:
        m = self.m
        params = (
            msg.param1,
            msg.param2,
            msg.param3,
            msg.param4,
            float(msg.x if msg.get_type() == "COMMAND_INT" else msg.param5),
            float(msg.y if msg.get_type() == "COMMAND_INT" else msg.param6),
            msg.param7,
        )
        cmd = msg.command
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        reply = None
        if cmd == m.MAV_CMD_REQUEST_MESSAGE:
            reply = self.component.message_for(int(params[0]), self._boot_ms(), params[1])
            result = m.MAV_RESULT_ACCEPTED if reply is not None else m.MAV_RESULT_UNSUPPORTED
            if msg.target_component == 0 and reply is None:
                return  # a broadcast request for something a camera does not have: not ours to refuse
        elif cmd == 521:  # MAV_CMD_REQUEST_CAMERA_INFORMATION (deprecated, QGC < 4.3 still asks)
            reply, result = self.component.information(self._boot_ms()), m.MAV_RESULT_ACCEPTED
        elif cmd == 527:  # MAV_CMD_REQUEST_CAMERA_CAPTURE_STATUS
            reply, result = self.component.capture_status(self._boot_ms()), m.MAV_RESULT_ACCEPTED
        elif cmd == m.MAV_CMD_IMAGE_START_CAPTURE:
            if msg.target_component != self.o.component_id:
                return
            self.component.start_capture(params)
            result = m.MAV_RESULT_ACCEPTED
            self._ack(cmd, result, src)
            self._trigger(
                self._next_own_seq(), "MAV_CMD_IMAGE_START_CAPTURE", self.clock.boot_of_mono(time.monotonic())
            )
            if self.component.interval_s > 0:
                self._next_interval_mono = time.monotonic() + self.component.interval_s
            return
        elif cmd == m.MAV_CMD_IMAGE_STOP_CAPTURE:
            self.component.stop_capture()
            self._next_interval_mono = None
            result = m.MAV_RESULT_ACCEPTED
        elif cmd in (
            m.MAV_CMD_SET_CAMERA_MODE,
            m.MAV_CMD_STORAGE_FORMAT if hasattr(m, "MAV_CMD_STORAGE_FORMAT") else -1,
        ):
            result = (
                m.MAV_RESULT_ACCEPTED
                if cmd == m.MAV_CMD_SET_CAMERA_MODE and params[1] == 0
                else m.MAV_RESULT_DENIED
            )
        else:
            if msg.target_component == 0:
                return
            result = m.MAV_RESULT_UNSUPPORTED
        self._ack(cmd, result, src)
        if reply is not None:
            self._send(reply)

    def _ack(self, cmd: int, result: int, src: tuple[int, int]) -> None:
        self._send(self.m.MAVLink_command_ack_message(cmd, result, 0, 0, src[0], src[1]))

    def _next_own_seq(self) -> int:
        # Our own triggers (v2 commands, plan points) numbered after the autopilot's so far: one series.
        with self._lock:
            self._own_seq = max(self._own_seq, self.queue.max_seq(self.o.mission_id) + 1)
            s = self._own_seq
            self._own_seq += 1
        return s

    def _plan_trigger(self, gp) -> None:
        lat, lon = gp.lat / 1e7, gp.lon / 1e7
        speed = math.hypot(gp.vx, gp.vy) / 100.0
        if speed > 0.3:
            return
        for i, (plat, plon) in enumerate(self.o.capture_points):
            if i in self._done_points:
                continue
            dn = (lat - plat) * 111_320.0
            de = (lon - plon) * 111_320.0 * math.cos(math.radians(plat))
            if math.hypot(dn, de) <= self.o.radius_m:
                self._done_points.add(i)
                self._trigger(i, f"plan capture point {i}", gp.time_boot_ms / 1e3)

    # -- the photo path --------------------------------------------------------------------------------
    def _trigger(self, seq: int, source: str, boot_s: float) -> None:
        mono = time.monotonic()
        if (
            math.isfinite(boot_s)
            and self._last_trigger is not None
            and self._last_trigger[0] == source
            and abs(boot_s - self._last_trigger[1]) < 0.005
        ):
            # A second trigger at the very same autopilot instant: one photo, counted, not taken twice.
            # Neither PX4 nor `sitl run` sends one (one shutter per cycle); a relayed duplicate could.
            self.counts["same_instant_triggers"] = self.counts.get("same_instant_triggers", 0) + 1
            return
        self._last_trigger = (source, boot_s)
        unix = self.clock.unix_of_boot(boot_s, time.time()) if math.isfinite(boot_s) else time.time()
        # Durable first: the trigger is on disk before the shutter is pressed.
        if not self.queue.record_trigger(
            self.o.mission_id, seq, source, boot_s if math.isfinite(boot_s) else None, unix, mono
        ):
            self.counts["duplicates_ignored"] += 1
            return
        self.counts["triggers"] += 1
        self._shots.put((seq, source, boot_s, unix, mono))

    def true_pose_now(self) -> Pose | None:
        """The simulator's true pose at the trigger being taken (for `SimCamera`)."""
        boot_s = self._taking_boot_s
        if not len(self.truth) or not math.isfinite(boot_s):
            return None
        g = self.truth.at(boot_s)
        if g is None:
            return None
        home = self._home_alt_m
        if home is None:  # no HOME_POSITION yet: GLOBAL_POSITION_INT's alt - relative_alt is home's altitude
            est = self.poses.at(boot_s)
            home = est.pose.alt_amsl_m - est.pose.relative_alt_m if est is not None else math.nan
        rel = g.pose.alt_amsl_m - home
        return Pose(boot_s, g.pose.lat_deg, g.pose.lon_deg, g.pose.alt_amsl_m, rel, g.pose.q_wxyz)

    _taking_boot_s = math.nan
    _home_alt_m: float | None = None

    def _camera_loop(self) -> None:
        try:
            # Opened here, with the MAVLink loop already running: a MAVLink camera answers through it.
            try:
                self.camera.configure()
            except CameraError as exc:
                self.fatal = exc
                self._stop.set()
                return
            self.camera_ready.set()
            while not self._stop.is_set() or not self._shots.empty():
                try:
                    seq, source, boot_s, unix, mono = self._shots.get(timeout=0.2)
                except queue_mod.Empty:
                    continue
                self._take(seq, source, boot_s, unix, mono)
        finally:
            self._camera_done.set()

    def _wait_pose_after(self, boot_s: float) -> None:
        deadline = time.monotonic() + self.o.geotag_wait_s
        while time.monotonic() < deadline and self.poses.last_time_s < boot_s:
            time.sleep(0.01)
        if self.o.want_truth:
            while time.monotonic() < deadline and self.truth.last_time_s < boot_s:
                time.sleep(0.01)

    def _take(self, seq: int, source: str, boot_s: float, unix: float, received_mono_s: float) -> None:
        mid = self.o.mission_id
        if math.isfinite(boot_s):
            self._wait_pose_after(boot_s)
        self._taking_boot_s = boot_s
        try:
            shot = self.camera.trigger(seq)
        except CameraError as exc:
            self.counts["camera_errors"] += 1
            self.queue.record_failure(mid, seq, f"camera: {exc}", None)
            self.log(f"capture: #{seq} FAILED: {exc}")
            return
        geotag = self._geotag(boot_s, source)
        shot_doc = {
            "camera_file": shot.camera_file,
            "size_bytes": shot.size_bytes,
            "trigger_mono_s": shot.trigger_mono_s,
            "ack_mono_s": shot.ack_mono_s,
            "taken_mono_s": shot.taken_mono_s,
            "protocol": list(shot.protocol),
            "extra": shot.extra,
            "camera_model": self.camera.identity.model,
            "camera_serial": self.camera.identity.serial,
            "lens": self.camera.identity.lens,
            "trigger_source": source,
            # trigger heard -> shutter command sent / acknowledged: the latency that shows as an
            # along-track offset (speed x latency) when the vehicle does not hover
            "trigger_to_shutter_s": shot.trigger_mono_s - received_mono_s,
            "trigger_to_ack_s": shot.ack_mono_s - received_mono_s,
        }
        self.queue.record_shot(mid, seq, shot.camera_file, shot_doc, geotag)
        self._announce(seq, shot.camera_file, geotag)
        self.log(
            f"capture: #{seq} {shot.camera_file} at {geotag['lat']:.7f}, {geotag['lon']:.7f} "
            f"({geotag['source']})"
        )
        self._work.set()

    def _geotag(self, boot_s: float, source: str) -> dict:
        g: Geotag | None = self.poses.at(boot_s, source) if math.isfinite(boot_s) else None
        link_age = time.monotonic() - self._last_pose_mono
        if g is None:
            return {
                "lat": None,
                "lon": None,
                "alt_amsl_m": None,
                "relative_alt_m": None,
                "source": "none: no autopilot position received",
                "accuracy_h_m": None,
                "accuracy_v_m": None,
                "utc": iso_utc(time.time()),
                "boot_s": boot_s,
            }
        roll, pitch, yaw = g.roll_pitch_yaw_deg
        src = g.source
        if link_age > LINK_LOST_S:
            src += f"; autopilot link lost ({link_age:.0f} s without a position)"
        h = g.pose.relative_alt_m - self.o.crop_height_m
        geom = self.camera.identity.geometry
        unix = self.clock.unix_of_boot(boot_s, time.time())
        return {
            "lat": g.pose.lat_deg,
            "lon": g.pose.lon_deg,
            "alt_amsl_m": g.pose.alt_amsl_m,
            "relative_alt_m": g.pose.relative_alt_m,
            "roll_deg": roll,
            "pitch_deg": pitch,
            "yaw_deg": yaw,
            "q_wxyz": list(g.pose.q_wxyz),
            "source": src,
            "accuracy_h_m": g.accuracy_h_m,
            "accuracy_v_m": g.accuracy_v_m,
            "gap_s": g.gap_s,
            "boot_s": boot_s,
            "unix_s": unix,
            "utc": iso_utc(unix),
            "utc_source": self.clock.utc_source,
            "clock_uncertainty_s": self.clock.uncertainty_s if self.clock.synced else None,
            "gsd_mm_px": geom.gsd_mm_px(h) if h > 0 else None,
        }

    def _announce(self, seq: int, file_url: str, geotag: dict) -> None:
        if not self.o.advertise_camera:
            return
        ok = geotag.get("lat") is not None
        data = {
            "index": seq,
            "time_usec": int(geotag.get("unix_s", time.time()) * 1e6),
            "lat_deg": geotag["lat"] if ok else 0.0,
            "lon_deg": geotag["lon"] if ok else 0.0,
            "alt_amsl_m": geotag["alt_amsl_m"] if ok else 0.0,
            "relative_alt_m": geotag["relative_alt_m"] if ok else 0.0,
            "quaternion": geotag.get("q_wxyz", (1.0, 0.0, 0.0, 0.0)),
            "file_url": file_url,
            "capture_result": 1,
        }
        self._send(self.component.image_captured(data, self._boot_ms()))
        self._send(self.component.capture_status(self._boot_ms()))

    def _work_loop(self) -> None:
        while True:
            self._work.wait(0.5)
            self._work.clear()
            did = self.process_pending()
            if self._camera_done.is_set() and not did:
                return

    def process_pending(self) -> int:
        """Fetch `taken` photos, geotag `fetched` ones; returns how many steps were done."""
        mid_done = 0
        for row in self.queue.due("taken"):
            self._fetch(row)
            mid_done += 1
        tagged_any = False
        for row in self.queue.due("fetched"):
            tagged_any |= self._tag(row)
            mid_done += 1
        if tagged_any:
            self._sidecars()
            if self.uploader is not None:
                self.uploader.notify()
        return mid_done

    def _fetch(self, row: dict) -> None:
        from survey.capture.port import Shot

        s = row["shot"]
        shot = Shot(
            row["seq"],
            s["camera_file"],
            s.get("size_bytes"),
            s["trigger_mono_s"],
            s["ack_mono_s"],
            s["taken_mono_s"],
            tuple(s.get("protocol", ())),
            dict(s.get("extra", {})),
        )
        name = f"{row['mission_id']}_{row['seq']:04d}_{Path(s['camera_file']).name}"
        dest = self.out / "original" / name
        try:
            path = self.camera.fetch(shot, dest)
        except CameraError as exc:
            retry = 2.0 if exc.retryable and row["attempts"] < 20 else None
            self.queue.record_failure(row["mission_id"], row["seq"], f"fetch: {exc}", retry)
            self.log(f"capture: fetch of #{row['seq']} failed: {exc}" + ("" if retry else " (giving up)"))
            return
        if shot.extra != s.get("extra"):
            self.queue.update_shot(row["mission_id"], row["seq"], {**s, "extra": shot.extra})
        self.queue.record_fetched(
            row["mission_id"], row["seq"], str(path), sha256_file(path), path.stat().st_size
        )

    def _tag(self, row: dict) -> bool:
        g = row["geotag"]
        src = Path(row["original_path"])
        dest = self.out / "geotagged" / src.name
        if g.get("lat") is None:
            # No position at all: post the original as is; the service record says why.
            dest.write_bytes(src.read_bytes())
            self.queue.record_tagged(row["mission_id"], row["seq"], str(dest))
            return True
        try:
            write_geotagged_copy(
                src, dest, _row(dest.name, g), g.get("unix_s") or time.time(), self.camera.identity
            )
        except (ExifError, OSError) as exc:
            self.queue.record_failure(row["mission_id"], row["seq"], f"geotag: {exc}", 5.0)
            return False
        self.queue.record_tagged(row["mission_id"], row["seq"], str(dest))
        return True

    def _sidecars(self) -> None:
        rows = [
            _row(Path(r["tagged_path"]).name, r["geotag"])
            for r in self.queue.all(self.o.mission_id)
            if r.get("tagged_path") and r["geotag"].get("lat") is not None
        ]
        write_sidecars(self.out, rows)

    # -- running -----------------------------------------------------------------------------------------
    def run(self, until: Callable[[], bool] | None = None) -> dict:
        """Serve until `stop()` (or `until()` is true), then drain the queue; returns the summary."""
        threads = [
            threading.Thread(target=self._camera_loop, name="capture-camera", daemon=True),
            threading.Thread(target=self._work_loop, name="capture-work", daemon=True),
        ]
        for th in threads:
            th.start()
        if self.uploader is not None:
            self.uploader.start()
        self._resume_interrupted()
        self._work.set()  # resume: rows left by an earlier run (taken / fetched / tagged)
        last_beat = 0.0
        try:
            while not self._stop.is_set() and not (until and until()):
                now = time.monotonic()
                if now - last_beat >= TIMESYNC_PERIOD_S:
                    last_beat = now
                    self._beat()
                if self._next_interval_mono is not None and now >= self._next_interval_mono:
                    self._interval_shot(now)
                for conn, from_gcs in ((self.conn, False), (self.gcs, True)):
                    if conn is None:
                        continue
                    for _ in range(200):
                        try:
                            msg = conn.recv_match(blocking=False)
                        except (OSError, ConnectionError):
                            msg = None
                        if msg is None:
                            break
                        self._on_message(msg, from_gcs)
                time.sleep(0.005)
        finally:
            self._stop.set()
        summary = self._drain(threads)
        if self.fatal is not None:
            raise self.fatal
        return summary

    def _resume_interrupted(self) -> None:
        """Rows an earlier run left in `triggered`: it died between recording the trigger and the
        camera's answer. A backend that can look for the photo on the card (`recover`) gets the
        chance; otherwise the trigger is reported as failed (never silently dropped)."""
        for row in self.queue.all(self.o.mission_id):
            if row["state"] != "triggered":
                continue
            recover = getattr(self.camera, "recover", None)
            shot = recover(row["seq"]) if recover is not None else None
            if shot is None:
                self.queue.record_failure(
                    self.o.mission_id,
                    row["seq"],
                    "the companion stopped between the trigger and the shutter: no photo for this trigger",
                    None,
                )
                self.log(f"capture: #{row['seq']} lost: the companion stopped before its shutter")

    def _interval_shot(self, now: float) -> None:
        c = self.component
        self._trigger(
            self._next_own_seq(), "MAV_CMD_IMAGE_START_CAPTURE interval", self.clock.boot_of_mono(now)
        )
        if c.remaining is not None:
            c.remaining -= 1
            if c.remaining <= 0:
                c.stop_capture()
                self._next_interval_mono = None
                return
        self._next_interval_mono = now + c.interval_s

    def stop(self) -> None:
        self._stop.set()

    def _drain(self, threads: list[threading.Thread]) -> dict:
        deadline = time.monotonic() + self.o.drain_timeout_s
        for th in threads:
            th.join(max(0.1, deadline - time.monotonic()))
        if self.uploader is not None:
            while time.monotonic() < deadline and self.queue.due("tagged", now=math.inf):
                self.uploader.run_once()
                if self.queue.due("tagged", now=math.inf):
                    time.sleep(0.5)
            self.uploader.stop()
        summary = self.summary()
        self.write_manifest()
        self.camera.close()
        for c in (self.conn, self.gcs):
            if c is not None:
                c.close()
        self.queue.close()
        return summary

    def summary(self) -> dict:
        counts = self.queue.counts()
        return {
            "mission_id": self.o.mission_id,
            "states": counts,
            **self.counts,
            "posts": self.uploader.posts if self.uploader else 0,
            "clock": {
                "synced": self.clock.synced,
                "utc_source": self.clock.utc_source,
                "uncertainty_s": self.clock.uncertainty_s if self.clock.synced else None,
            },
        }

    def write_manifest(self) -> Path:
        from survey.capture.port import write_atomically

        rows = self.queue.all(self.o.mission_id)
        doc = {
            "mission_id": self.o.mission_id,
            "camera": asdict_identity(self.camera.identity),
            "summary": self.summary(),
            "captures": rows,
        }
        return write_atomically(self.out / "captures.json", json.dumps(doc, indent=2, default=_json).encode())


def asdict_identity(identity) -> dict:
    g = identity.geometry
    return {
        "vendor": identity.vendor,
        "model": identity.model,
        "serial": identity.serial,
        "firmware": identity.firmware,
        "lens": identity.lens,
        "image_px": [g.image_width_px, g.image_height_px],
        "focal_length_px": g.focal_length_px,
        "focal_length_mm": g.focal_length_mm,
        "sensor_mm": [g.sensor_width_mm, g.sensor_height_mm],
    }


def _row(name: str, g: dict) -> GeotagRow:
    roll, pitch, yaw = (g.get("roll_deg"), g.get("pitch_deg"), g.get("yaw_deg"))
    nan = math.nan
    return GeotagRow(
        name,
        g["lat"],
        g["lon"],
        g["alt_amsl_m"],
        yaw if yaw is not None else nan,
        pitch if pitch is not None else nan,
        roll if roll is not None else nan,
        g.get("accuracy_h_m") or nan,
        g.get("accuracy_v_m") or nan,
    )


def _json(v: Any):
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if hasattr(v, "item"):
        return v.item()
    raise TypeError(type(v).__name__)
