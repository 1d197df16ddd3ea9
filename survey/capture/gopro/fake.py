"""A fake GoPro HERO9 Black on loopback, for tests and the bench: the Open GoPro HTTP server (as the
camera's Wi-Fi AP serves it) and a BLE peripheral behind the backend's `BleTransport` seam.

HTTP (127.0.0.1 only): /gopro/version, /gopro/camera/state, keep_alive, presets set_group/load,
setting, /gopro/media/list, media/info, /videos/DCIM/<d>/<f>, media/delete/file, turbo_transfer. HERO9
rules: 404 for the HTTP shutter, /gopro/media/last_captured, /gopro/camera/control/*, /gopro/cohn/*
and date_time; **connections are closed without an answer while encoding**.

BLE: answers on GP-0073/0075/0077 in the documented format, pushes status 8/10 changes as 0x93,
keeps a log of every packet written. Shutter: `01:00`, encoding 1 for `encoding_s`, a new
GOPRxxxx.JPG (a small JPEG with GoPro-like EXIF, camera clock), encoding 0.

Also the two messages GoPro's SDK (`open-gopro`) sends on opening that the backend's own encoders do
not: pair-finish on GP-0091 (network management, answered ResponseGeneric{SUCCESS}) and the COHN
status query `f5:6f` on GP-0076, answered as `cohn_reply` says: "error" (default: the bare error
`f5:02` that gopro/OpenGoPro #927 reports from a camera without COHN, HERO9 included), "status" (a
NotifyCOHNStatus, as HERO12+ answer) or "none".

Failure switches (each has a test): `drop_ble_on_shutter`, `no_file_after_shot`,
`truncate_downloads` (first N downloads cut short), `sd_full`, `battery_pct`, `sleep_after_s`
(no keep-alive for that long -> the camera sleeps: BLE disconnects; a connect wakes it),
`clock_offset_s` (the camera's clock; set date/time 0x0D corrects it), `http_down_after_encoding_s`
(the HTTP server comes back this long after encoding has cleared).
"""

from __future__ import annotations

import io
import json
import threading
import time
from collections.abc import Callable
from datetime import UTC, datetime
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from urllib.parse import parse_qs, urlparse

from survey.capture.gopro import protocol as gp

HERO9_ONLY_404 = (
    "/gopro/camera/shutter",
    "/gopro/media/last_captured",
    "/gopro/camera/control",
    "/gopro/cohn",
    "/gopro/camera/get_date_time",
    "/gopro/camera/set_date_time",
    "/gopro/camera/setting?setting=227",
)
# GP-0091 / GP-0092 (camera management): pair-finish request and its ResponseGeneric{result: SUCCESS}
NET_MGMT = gp.gp_uuid(0x0091)
NET_MGMT_RESPONSE = gp.gp_uuid(0x0092)
PAIR_FINISH = bytes([0x03, 0x01])  # feature 0x03 (network management), action 0x01
PAIR_FINISH_OK = bytes([0x03, 0x81, 0x08, 0x01])  # action 0x81, protobuf field 1 = 1 (SUCCESS)
# The COHN status query (feature 0xF5, action 0x6F) and the answers a camera may give
COHN_QUERY = bytes([0xF5, 0x6F])
COHN_REPLIES = {
    "error": bytes([0xF5, 0x02]),  # no such feature: the pre-COHN answer (#927)
    "status": bytes([0xF5, 0xEF, 0x08, 0x00]),  # NotifyCOHNStatus{status: 0}, HERO12+
    "none": b"",
}
HERO9_SETTING_OPTIONS = {
    122: {19, 100, 101, 102},
    83: {0, 1},
    59: {0, 4, 6, 7},
    91: {0x42},
    125: {0, 1, 2, 3},
}


def _photo_bytes(unix_s: float, n: int) -> bytes:
    import piexif
    from PIL import Image

    t = datetime.fromtimestamp(unix_s, UTC)
    img = Image.new("RGB", (320, 240), (80 + n % 100, 120, 40))
    exif = piexif.dump(
        {
            "0th": {
                piexif.ImageIFD.Make: b"GoPro",
                piexif.ImageIFD.Model: b"HERO9 Black",
                piexif.ImageIFD.Software: b"HD9.01.01.72.00",
            },
            "Exif": {
                piexif.ExifIFD.DateTimeOriginal: t.strftime("%Y:%m:%d %H:%M:%S").encode(),
                piexif.ExifIFD.FocalLength: (2757, 1000),
            },
            "GPS": {},
            "1st": {},
            "thumbnail": None,
        }
    )
    buf = io.BytesIO()
    img.save(buf, "JPEG", quality=85, exif=exif)
    return buf.getvalue()


class FakeHero9:
    def __init__(
        self,
        encoding_s: float = 0.3,
        battery_pct: int = 80,
        sd_full: bool = False,
        clock_offset_s: float = 0.0,
        sleep_after_s: float | None = None,
        files_on_card: int = 2,
        cohn_reply: str = "error",
    ) -> None:
        if cohn_reply not in COHN_REPLIES:
            raise ValueError(f"cohn_reply must be one of {sorted(COHN_REPLIES)}, got {cohn_reply!r}")
        self.cohn_reply = cohn_reply
        self.cohn_queries = 0
        self.encoding_s = encoding_s
        self.statuses = {
            gp.STATUS_BUSY: 0,
            gp.STATUS_ENCODING: 0,
            gp.STATUS_READY: 1,
            gp.STATUS_SD: 0,
            gp.STATUS_REMAINING_PHOTOS: 0 if sd_full else 2500,
            gp.STATUS_TOTAL_PHOTOS: files_on_card,
            54: 0 if sd_full else 60_000_000,
            68: 0,
            gp.STATUS_AP_MODE: 0,
            gp.STATUS_BATTERY_PCT: battery_pct,
        }
        self.settings = {122: 100, 83: 0, 59: 4, 125: 0}
        self.preset_group = 1000
        self.clock_offset_s = clock_offset_s
        self.sleep_after_s = sleep_after_s
        self.media: dict[str, bytes] = {}
        self._next_file = 1
        for _ in range(files_on_card):
            self._add_file()
        # failure switches
        self.drop_ble_on_shutter = False
        self.no_file_after_shot = False
        self.truncate_downloads = 0
        self.http_down_after_encoding_s = 0.0
        self._encoding_cleared_mono = -1e9
        # logs
        self.ble_log: list[tuple[str, bytes]] = []
        self.http_log: list[str] = []
        self.http_refused_while_encoding = 0
        self.keep_alives = 0
        self.connects = 0
        self.slept = 0
        self._lock = threading.RLock()
        self._ble = FakeBle(self)
        self._httpd: ThreadingHTTPServer | None = None
        self._last_activity = time.monotonic()
        self._sleeper: threading.Thread | None = None
        self._stop = threading.Event()

    # -- state -----------------------------------------------------------------------------------------
    def camera_time(self) -> float:
        return time.time() + self.clock_offset_s

    def _add_file(self) -> str:
        name = f"100GOPRO/GOPR{self._next_file:04d}.JPG"
        self.media[name] = _photo_bytes(self.camera_time(), self._next_file)
        self._next_file += 1
        return name

    @property
    def encoding(self) -> bool:
        return bool(self.statuses[gp.STATUS_ENCODING])

    # -- lifecycle -------------------------------------------------------------------------------------
    def start(self) -> FakeHero9:
        fake = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *a) -> None:  # quiet
                pass

            def do_GET(self) -> None:  # http.server dispatches to do_<METHOD>
                fake._http(self)

        self._httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self._httpd.daemon_threads = True
        threading.Thread(target=self._httpd.serve_forever, name="fake-gopro-http", daemon=True).start()
        self._sleeper = threading.Thread(target=self._sleep_loop, daemon=True)
        self._sleeper.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._httpd is not None:
            self._httpd.shutdown()
            self._httpd.server_close()

    def __enter__(self) -> FakeHero9:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    @property
    def url(self) -> str:
        assert self._httpd is not None
        return f"http://127.0.0.1:{self._httpd.server_address[1]}"

    @property
    def ble(self) -> FakeBle:
        return self._ble

    def _sleep_loop(self) -> None:
        while not self._stop.wait(0.05):
            if (
                self.sleep_after_s is not None
                and self._ble.is_connected
                and time.monotonic() - self._last_activity > self.sleep_after_s
            ):
                self.slept += 1
                self._ble.drop()

    # -- HTTP -------------------------------------------------------------------------------------------------
    def _http(self, h: BaseHTTPRequestHandler) -> None:
        u = urlparse(h.path)
        q = {k: v[0] for k, v in parse_qs(u.query).items()}
        self.http_log.append(h.path)
        if self.encoding or time.monotonic() - self._encoding_cleared_mono < self.http_down_after_encoding_s:
            # HERO9: "the HTTP server is not available while the camera is encoding"
            self.http_refused_while_encoding += 1
            h.close_connection = True
            try:
                h.connection.shutdown(2)
            except OSError:
                pass
            return
        if any(h.path.startswith(p) for p in HERO9_ONLY_404):
            return self._reply(h, 404, {"error": "not supported on HERO9 Black"})
        p = u.path
        if p == "/gopro/version":
            return self._reply(h, 200, {"version": "2.0"})
        if p == "/gopro/camera/state":
            return self._reply(
                h,
                200,
                {
                    "status": {str(k): v for k, v in self.statuses.items()},
                    "settings": {str(k): v for k, v in self.settings.items()},
                },
            )
        if p in (
            "/gopro/camera/keep_alive",
            "/gopro/camera/analytics/set_client_info",
            "/gopro/media/turbo_transfer",
        ):
            return self._reply(h, 200, {})
        if p == "/gopro/camera/presets/set_group":
            if q.get("id") not in ("1000", "1001", "1002"):
                return self._reply(h, 400, {"error": "unknown preset group"})
            self.preset_group = int(q["id"])
            return self._reply(h, 200, {})
        if p == "/gopro/camera/setting":
            sid, opt = int(q.get("setting", -1)), int(q.get("option", -1))
            if opt not in HERO9_SETTING_OPTIONS.get(sid, set()):
                return self._reply(h, 403, {"error": "invalid option"})
            self.settings[sid] = opt
            return self._reply(h, 200, {})
        if p == "/gopro/media/list":
            fs = [
                {"n": n.split("/")[1], "cre": "1700000000", "mod": "1700000000", "s": str(len(b))}
                for n, b in sorted(self.media.items())
            ]
            return self._reply(h, 200, {"id": "fake", "media": [{"d": "100GOPRO", "fs": fs}]})
        if p == "/gopro/media/info":
            b = self.media.get(q.get("path", ""))
            if b is None:
                return self._reply(h, 404, {"error": "no such file"})
            # the photo fields of the openapi's media info (every value a string)
            info = {"ct": "0", "cre": "1700000000", "s": str(len(b)), "gumi": f"{hash(b) & 0xFFFFFFFF:032x}"}
            info |= {"h": "240", "w": "320", "hc": "0", "eis": "0", "mp": "1", "rot": "0", "tr": "0"}
            info |= {"us": "0", "raw": "0", "wdr": "0", "hdr": "0"}
            return self._reply(h, 200, info)
        if p == "/gopro/media/delete/file":
            if self.media.pop(q.get("path", ""), None) is None:
                return self._reply(h, 404, {"error": "no such file"})
            return self._reply(h, 200, {})
        if p.startswith("/videos/DCIM/"):
            name = p[len("/videos/DCIM/") :]
            b = self.media.get(name)
            if b is None:
                return self._reply(h, 404, {"error": "no such file"})
            if self.truncate_downloads > 0:
                self.truncate_downloads -= 1
                b = b[: len(b) // 2]  # a cut transfer (the declared length is the short one)
            h.send_response(200)
            h.send_header("Content-Type", "application/octet-stream")
            h.send_header("Content-Length", str(len(b)))
            h.end_headers()
            h.wfile.write(b)
            return None
        return self._reply(h, 404, {"error": f"unknown endpoint {p}"})

    @staticmethod
    def _reply(h: BaseHTTPRequestHandler, code: int, body: dict) -> None:
        data = json.dumps(body).encode()
        h.send_response(code)
        h.send_header("Content-Type", "application/json")
        h.send_header("Content-Length", str(len(data)))
        h.end_headers()
        h.wfile.write(data)

    # -- BLE ---------------------------------------------------------------------------------------------------------
    def handle(self, uuid: str, msg: bytes) -> None:
        self._last_activity = time.monotonic()
        ble = self._ble
        if uuid == NET_MGMT:
            if msg[:2] == PAIR_FINISH:
                return ble.notify(NET_MGMT_RESPONSE, PAIR_FINISH_OK)
            return None
        if uuid == gp.QUERY and msg[:2] == COHN_QUERY:
            self.cohn_queries += 1
            reply = COHN_REPLIES[self.cohn_reply]
            return ble.notify(gp.QUERY_RESPONSE, reply) if reply else None
        if uuid == gp.COMMAND:
            cid = msg[0]
            if cid == gp.CMD_SHUTTER:
                if self.statuses[gp.STATUS_BUSY] or self.encoding:
                    return ble.notify(gp.COMMAND_RESPONSE, bytes([cid, 1]))
                if self.drop_ble_on_shutter:
                    # the photo is taken, but the link dies before the answer
                    self.drop_ble_on_shutter = False
                    self._take(answer=False)
                    ble.drop()
                    return None
                ble.notify(gp.COMMAND_RESPONSE, bytes([cid, 0]))
                return self._take(answer=True)
            if cid == gp.CMD_SET_DATE_TIME:
                p = msg[2:]
                t = datetime(p[0] << 8 | p[1], p[2], p[3], p[4], p[5], p[6], tzinfo=UTC)
                self.clock_offset_s = t.timestamp() - time.time()
                return ble.notify(gp.COMMAND_RESPONSE, bytes([cid, 0]))
            if cid == 0x0F:  # set local date/time: HERO11+
                return ble.notify(gp.COMMAND_RESPONSE, bytes([cid, 2]))
            if cid == gp.CMD_GET_VERSION:
                return ble.notify(gp.COMMAND_RESPONSE, bytes([cid, 0, 1, 2, 1, 0]))
            if cid == gp.CMD_SET_AP:
                self.statuses[gp.STATUS_AP_MODE] = msg[2]
                return ble.notify(gp.COMMAND_RESPONSE, bytes([cid, 0]))
            if cid == gp.CMD_LOAD_PRESET_GROUP:
                group = msg[2] << 8 | msg[3]
                ok = group in (1000, 1001, 1002)
                if ok:
                    self.preset_group = group
                return ble.notify(gp.COMMAND_RESPONSE, bytes([cid, 0 if ok else 2]))
            if cid == 0x50:  # third-party client
                return ble.notify(gp.COMMAND_RESPONSE, bytes([cid, 0]))
            return ble.notify(gp.COMMAND_RESPONSE, bytes([cid, 1]))
        if uuid == gp.SETTINGS:
            sid, _, val = msg[0], msg[1], msg[2] if len(msg) > 2 else -1
            if sid == gp.SETTING_KEEP_ALIVE:
                self.keep_alives += 1
            if self.encoding or val not in HERO9_SETTING_OPTIONS.get(sid, set()):
                return ble.notify(gp.SETTINGS_RESPONSE, bytes([sid, 2 if not self.encoding else 1]))
            if sid != gp.SETTING_KEEP_ALIVE:
                self.settings[sid] = val
            return ble.notify(gp.SETTINGS_RESPONSE, bytes([sid, 0]))
        if uuid == gp.QUERY:
            qid, ids = msg[0], msg[1:]
            if qid in (gp.QUERY_GET_STATUS, gp.QUERY_REGISTER_STATUS):
                if qid == gp.QUERY_REGISTER_STATUS:
                    ble.registered |= set(ids)
                body = b"".join(self._status_tlv(i) for i in ids if i in self.statuses)
                return ble.notify(gp.QUERY_RESPONSE, bytes([qid, 0]) + body)
            return ble.notify(gp.QUERY_RESPONSE, bytes([qid, 2]))
        return None

    def _status_tlv(self, sid: int) -> bytes:
        v = int(self.statuses[sid])
        n = 4 if v > 255 else 1
        return bytes([sid, n]) + v.to_bytes(n, "big")

    def _set_status(self, sid: int, value: int) -> None:
        self.statuses[sid] = value
        if sid in self._ble.registered and self._ble.is_connected:
            self._ble.notify(gp.QUERY_RESPONSE, bytes([gp.PUSH_STATUS, 0]) + self._status_tlv(sid))

    def _take(self, answer: bool) -> None:
        def encode() -> None:
            self._set_status(gp.STATUS_ENCODING, 1)
            time.sleep(self.encoding_s)
            with self._lock:
                if not self.no_file_after_shot:
                    self._add_file()
                    self.statuses[gp.STATUS_TOTAL_PHOTOS] += 1
                    self.statuses[gp.STATUS_REMAINING_PHOTOS] -= 1
                self._encoding_cleared_mono = time.monotonic()
            self._set_status(gp.STATUS_ENCODING, 0)

        threading.Thread(target=encode, daemon=True).start()


class FakeBle:
    """The fake camera's BLE side, as the backend's `BleTransport`."""

    def __init__(self, cam: FakeHero9) -> None:
        self.cam = cam
        self._connected = False
        self._callbacks: dict[str, Callable[[str, bytes], None]] = {}
        self._reasm: dict[str, gp.Reassembler] = {}
        self.registered: set[int] = set()
        self._lock = threading.Lock()
        # called when the camera ends the link (drop, sleep): a BLE stack's disconnect callback
        self.on_drop: Callable[[], None] | None = None

    def connect(self, timeout_s: float) -> None:
        self.cam.connects += 1
        self._connected = True  # connecting wakes a sleeping camera
        self.cam._last_activity = time.monotonic()
        self._callbacks.clear()
        self.registered = set()

    def start_notify(self, uuid: str, callback: Callable[[str, bytes], None]) -> None:
        self._callbacks[uuid] = callback

    def write(self, uuid: str, data: bytes) -> None:
        if not self._connected:
            raise ConnectionError("not connected")
        self.cam.ble_log.append((uuid, bytes(data)))
        msg = self._reasm.setdefault(uuid, gp.Reassembler()).feed(data)
        if msg is not None:
            self.cam.handle(uuid, msg)

    def read(self, uuid: str) -> bytes:
        return {gp.WIFI_AP_SSID: b"GP25501234", gp.WIFI_AP_PASSWORD: b"fake-pass"}.get(uuid, b"")

    def notify(self, uuid: str, msg: bytes) -> None:
        cb = self._callbacks.get(uuid)
        if cb is None or not self._connected:
            return
        for pkt in gp.packets(msg):
            cb(uuid, pkt)

    def drop(self) -> None:
        was = self._connected
        self._connected = False
        if was and self.on_drop is not None:
            self.on_drop()

    def disconnect(self) -> None:
        self._connected = False

    @property
    def is_connected(self) -> bool:
        return self._connected
