"""`--camera gopro`: a GoPro HERO9 Black (or later) driven the way GoPro documents it for HERO9:
commands over BLE, media over the camera's Wi-Fi AP (HTTP, http://10.5.5.9:8080).

Why not `open_gopro.WirelessGoPro` itself (docs/capture.md, "Why not the open-gopro SDK"): 0.22.0, the
newest on PyPI, pins packaging 25 / protobuf 6 / rich 14 (it would downgrade the project's install), its
`open()` did not complete against the loopback HERO9 through its own BLE seam (pre-COHN cameras hang it,
gopro/OpenGoPro #927), and its `download_file` writes straight into the target (no temp file, no size
check, no fsync). So this backend speaks the ~10 documented messages itself (`protocol`), over a
`BleTransport` (bleak, which the `gopro` extra installs, on a real companion; the loopback fake in
tests) and httpx for the HTTP side.

Per flight (`configure`): connect (bounded by `open_timeout_s`), register for status pushes 8 busy,
10 encoding, 33 SD, 34 remaining photos, 70 battery; set the date/time (0x0D, 1 s, UTC); check API
version 2.0; Wi-Fi AP on; photo preset group 1001; photo lens (setting 122: 101 Wide / 102 Linear);
GPS on (83); auto power-down never (59); read the lens back from GET /gopro/camera/state; refuse a full
or missing SD card and a battery under `min_battery_pct`; list the media already on the card; then a
keep-alive (setting 91 = 0x42) every 3 s. Per shot (`trigger`): wait for 8 and 10 to clear; BLE
shutter `03:01:01:01` -> `02:01:00`; encoding 10 rises and falls (pushes); GET /gopro/media/list
(retried: HERO9's HTTP server is down while encoding) and diff against the known files -> the new
file. `fetch`: GET /videos/DCIM/<dir>/<file>, size check against the list's "s", temp file, fsync,
rename. Never on HERO9: the HTTP shutter, /gopro/media/last_captured, USB control, COHN.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import replace
from datetime import UTC, datetime
from pathlib import Path
from typing import Protocol

from survey.camera import GOPRO_HERO9_LINEAR, GOPRO_HERO9_WIDE
from survey.capture.gopro import protocol as gp
from survey.capture.port import (
    HERO9_WIDE_IDENTITY,
    CameraError,
    CameraIdentity,
    CameraStatus,
    Shot,
    write_atomically,
)

KEEP_ALIVE_S = 3.0
RESPONSE_TIMEOUT_S = 2.0


class BleTransport(Protocol):
    """What the backend needs from a BLE stack (bleak on a companion, a fake in tests)."""

    def connect(self, timeout_s: float) -> None: ...
    def start_notify(self, uuid: str, callback: Callable[[str, bytes], None]) -> None: ...
    def write(self, uuid: str, data: bytes) -> None: ...
    def read(self, uuid: str) -> bytes: ...
    def disconnect(self) -> None: ...
    @property
    def is_connected(self) -> bool: ...


class GoProCamera:
    """The `Camera` port for a HERO9 Black+ over Open GoPro (BLE commands, Wi-Fi AP HTTP media)."""

    def __init__(
        self,
        ble: BleTransport,
        http_base_url: str = "http://10.5.5.9:8080",
        lens: str = "wide",
        open_timeout_s: float = 30.0,
        encoding_timeout_s: float = 10.0,
        http_timeout_s: float = 5.0,
        media_wait_s: float = 5.0,
        min_battery_pct: int = 10,
        http_client=None,
        clock: Callable[[], float] = time.time,
    ) -> None:
        import httpx

        if lens not in ("wide", "linear"):
            raise ValueError(f"lens must be wide or linear, got {lens!r}")
        self.ble = ble
        self.lens = lens
        self.open_timeout_s = open_timeout_s
        self.encoding_timeout_s = encoding_timeout_s
        self.media_wait_s = media_wait_s
        self.min_battery_pct = min_battery_pct
        self.clock = clock
        self.http = http_client or httpx.Client(base_url=http_base_url.rstrip("/"), timeout=http_timeout_s)
        geometry = GOPRO_HERO9_WIDE if lens == "wide" else GOPRO_HERO9_LINEAR
        self.identity: CameraIdentity = replace(
            HERO9_WIDE_IDENTITY, lens=lens.capitalize(), geometry=geometry
        )
        self.statuses: dict[int, int] = {}
        self.wire: list[str] = []  # every BLE write and HTTP request, in order ("ble GP-0072 03:01:01:01")
        self.keep_alives = 0
        self._known: set[str] = set()
        self._sizes: dict[str, int] = {}
        self._responses: dict[str, list[gp.Response]] = {}
        self._reasm = {u: gp.Reassembler() for u in gp.RESPONSE_OF.values()}
        self._cv = threading.Condition()
        self._lock = threading.RLock()  # one BLE conversation at a time
        self._ka_stop = threading.Event()
        self._ka_thread: threading.Thread | None = None
        self._configured = False
        self.clock_offset_s: float | None = None

    # -- BLE plumbing -------------------------------------------------------------------------------------
    def _on_notify(self, uuid: str, packet: bytes) -> None:
        asm = self._reasm.get(uuid)
        if asm is None:
            return
        self.wire.append(f"ble {gp.CHAR_NAMES.get(uuid, uuid)} <- {gp.hexs(packet)}")
        msg = asm.feed(packet)
        if msg is None:
            return
        try:
            r = gp.parse_response(msg)
        except ValueError:
            return
        with self._cv:
            if uuid == gp.QUERY_RESPONSE and r.id in (
                gp.PUSH_STATUS,
                gp.QUERY_REGISTER_STATUS,
                gp.QUERY_GET_STATUS,
            ):
                self.statuses.update(gp.parse_statuses(r.payload))
            if r.id != gp.PUSH_STATUS:
                self._responses.setdefault(uuid, []).append(r)
            self._cv.notify_all()

    def _request(
        self,
        uuid: str,
        payload: bytes,
        what: str,
        timeout_s: float = RESPONSE_TIMEOUT_S,
        must_succeed: bool = True,
    ) -> gp.Response:
        rsp_uuid = gp.RESPONSE_OF[uuid]
        want_id = payload[0]
        with self._lock:
            for pkt in gp.packets(payload):
                self.wire.append(f"ble {gp.CHAR_NAMES[uuid]} -> {gp.hexs(pkt)}")
                try:
                    self.ble.write(uuid, pkt)
                except Exception as exc:
                    raise CameraError(
                        f"GoPro: BLE write of {what} failed: {exc} (camera asleep or out of range?)"
                    ) from exc
            deadline = time.monotonic() + timeout_s
            with self._cv:
                while True:
                    got = self._responses.get(rsp_uuid, [])
                    for i, r in enumerate(got):
                        if r.id == want_id:
                            del got[i]
                            if must_succeed and not r.ok:
                                raise CameraError(
                                    f"GoPro refused {what}: {gp.RESULT_NAMES.get(r.status, r.status)} "
                                    f"(response {r.id:02x}:{r.status:02x})",
                                    retryable=False,
                                )
                            return r
                    if not self.ble.is_connected:
                        raise CameraError(f"GoPro: BLE link dropped waiting for the answer to {what}")
                    left = deadline - time.monotonic()
                    if left <= 0:
                        raise CameraError(f"GoPro: no answer to {what} within {timeout_s:g} s")
                    self._cv.wait(min(left, 0.1))

    def _wait_status(self, cond: Callable[[dict[int, int]], bool], timeout_s: float, what: str) -> None:
        deadline = time.monotonic() + timeout_s
        with self._cv:
            while not cond(self.statuses):
                if not self.ble.is_connected:
                    raise CameraError(f"GoPro: BLE link dropped while waiting for {what}")
                left = deadline - time.monotonic()
                if left <= 0:
                    raise CameraError(f"GoPro: {what} not seen within {timeout_s:g} s")
                self._cv.wait(min(left, 0.1))

    # -- HTTP plumbing --------------------------------------------------------------------------------------
    def _get(self, path: str, what: str, retry_s: float = 0.0, **params):
        import httpx

        deadline = time.monotonic() + retry_s
        while True:
            self.wire.append(
                f"http GET {path}" + (f"?{'&'.join(f'{k}={v}' for k, v in params.items())}" if params else "")
            )
            try:
                r = self.http.get(path, params=params or None)
                if r.status_code == 200:
                    return r
                err = f"HTTP {r.status_code}"
                if r.status_code == 404:
                    raise CameraError(f"GoPro: {what}: {path} not found (404)", retryable=False)
            except httpx.HTTPError as exc:
                err = f"{type(exc).__name__}: {exc}"
            if time.monotonic() >= deadline:
                raise CameraError(
                    f"GoPro: {what} failed: {err} (Wi-Fi AP joined? HERO9's server is down while encoding)"
                )
            time.sleep(0.1)

    def _media(self, retry_s: float) -> dict[str, int]:
        body = self._get("/gopro/media/list", "media list", retry_s=retry_s).json()
        files: dict[str, int] = {}
        for d in body.get("media", []):
            for f in d.get("fs", []):
                name = f"{d['d']}/{f['n']}"
                files[name] = int(f.get("s", 0) or 0)
        return files

    # -- the port -----------------------------------------------------------------------------------------------
    def configure(self) -> None:
        done = threading.Event()
        error: list[BaseException] = []

        def opening() -> None:
            try:
                self._open()
            except BaseException as exc:  # handed to the caller's thread
                error.append(exc)
            finally:
                done.set()

        th = threading.Thread(target=opening, name="gopro-open", daemon=True)
        th.start()
        if not done.wait(self.open_timeout_s):
            raise CameraError(
                f"GoPro: opening the camera did not finish within {self.open_timeout_s:g} s "
                f"(paired? in range? BLE awake?)"
            )
        if error:
            e = error[0]
            raise e if isinstance(e, CameraError) else CameraError(f"GoPro: opening failed: {e!r}")
        self._configured = True
        self._start_keep_alive()

    def _open(self) -> None:
        try:
            self.ble.connect(self.open_timeout_s)
        except Exception as exc:
            raise CameraError(f"GoPro: BLE connect failed: {exc}") from exc
        for uuid in gp.RESPONSE_OF.values():
            self.ble.start_notify(uuid, self._on_notify)
        self._request(
            gp.QUERY,
            gp.register_status(
                gp.STATUS_BUSY,
                gp.STATUS_ENCODING,
                gp.STATUS_SD,
                gp.STATUS_REMAINING_PHOTOS,
                gp.STATUS_BATTERY_PCT,
            ),
            "register status updates",
        )
        # Best practice (ble_2_0): nothing but status queries while busy or encoding (a reconnect
        # after a drop mid-shot lands here while the photo is still encoding).
        self._wait_status(
            lambda st: not st.get(gp.STATUS_BUSY) and not st.get(gp.STATUS_ENCODING),
            self.encoding_timeout_s,
            "camera ready (status 8 and 10 clear)",
        )
        now = datetime.fromtimestamp(self.clock(), UTC)
        r = self._request(gp.COMMAND, gp.set_date_time(now), "set date/time", must_succeed=False)
        self.clock_offset_s = 0.0 if r.ok else None  # unknown: EXIF times are not used for geotags anyway
        v = self._request(gp.COMMAND, gp.command(gp.CMD_GET_VERSION), "get API version")
        if len(v.payload) >= 4 and (v.payload[1], v.payload[3]) != (2, 0):
            raise CameraError(
                f"GoPro: Open GoPro API {v.payload[1]}.{v.payload[3]}, need 2.0 "
                f"(HERO9 needs firmware >= v01.70.00)",
                retryable=False,
            )
        self._request(gp.COMMAND, gp.set_ap(True), "Wi-Fi AP on")
        self._request(gp.COMMAND, gp.load_preset_group(), "photo preset group 1001")
        self._request(
            gp.SETTINGS,
            gp.setting(gp.SETTING_PHOTO_LENS, gp.LENS_OPTIONS[self.lens]),
            f"photo lens {self.lens} (setting 122)",
        )
        self._request(gp.SETTINGS, gp.setting(gp.SETTING_GPS, 1), "GPS on (setting 83)")
        self._request(
            gp.SETTINGS,
            gp.setting(gp.SETTING_AUTO_POWER_DOWN, gp.APD_NEVER),
            "auto power-down never (setting 59)",
        )
        state = self._get("/gopro/camera/state", "camera state", retry_s=5.0).json()
        lens_now = int(state.get("settings", {}).get(str(gp.SETTING_PHOTO_LENS), -1))
        if lens_now != gp.LENS_OPTIONS[self.lens]:
            raise CameraError(
                f"GoPro: photo lens reads back {lens_now}, asked {gp.LENS_OPTIONS[self.lens]}",
                retryable=False,
            )
        with self._cv:
            self.statuses.update({int(k): int(v) for k, v in state.get("status", {}).items()})
        self._check_storage_power()
        media = self._media(retry_s=5.0)
        self._known = set(media)
        self._sizes.update(media)

    def _check_storage_power(self) -> None:
        st = self.statuses
        sd = st.get(gp.STATUS_SD, 0)
        if sd != 0:
            raise CameraError(
                f"GoPro: SD card {gp.SD_STATUS_NAMES.get(sd, sd)} (status 33 = {sd})", retryable=False
            )
        if st.get(gp.STATUS_REMAINING_PHOTOS, 1) <= 0:
            raise CameraError("GoPro: SD card full (status 34: 0 photos remaining)", retryable=False)
        batt = st.get(gp.STATUS_BATTERY_PCT)
        if batt is not None and batt < self.min_battery_pct:
            raise CameraError(
                f"GoPro: battery low ({batt} % < {self.min_battery_pct} %, status 70)", retryable=False
            )

    def _start_keep_alive(self) -> None:
        self._ka_stop.clear()

        def loop() -> None:
            while not self._ka_stop.wait(KEEP_ALIVE_S):
                try:
                    self._request(gp.SETTINGS, gp.keep_alive(), "keep-alive")
                    self.keep_alives += 1
                except CameraError:
                    pass  # the next shot reconnects; a missed keep-alive shows as a BLE drop there

        self._ka_thread = threading.Thread(target=loop, name="gopro-keep-alive", daemon=True)
        self._ka_thread.start()

    def _reconnect(self) -> None:
        """The camera fell asleep or the link dropped: connect and configure again (once)."""
        self._ka_stop.set()
        try:
            self.ble.disconnect()
        except Exception:
            pass
        with self._cv:
            self._responses.clear()
        known = set(self._known)
        self._open()
        self._known |= known
        self._start_keep_alive()

    def trigger(self, seq: int) -> Shot:
        if not self._configured:
            raise CameraError("GoPro: not configured")
        if not self.ble.is_connected:
            self._reconnect()
        self._check_storage_power()
        start = len(self.wire)
        self._wait_status(
            lambda s: not s.get(gp.STATUS_BUSY) and not s.get(gp.STATUS_ENCODING),
            5.0,
            "camera ready (status 8 and 10 clear)",
        )
        with self._cv:
            self.statuses[gp.STATUS_ENCODING] = self.statuses.get(gp.STATUS_ENCODING, 0)
            seen_encoding = [False]
        t0 = time.monotonic()
        try:
            self._request(gp.COMMAND, gp.shutter(True), "shutter")
        except CameraError as exc:
            if self.ble.is_connected or not exc.retryable:
                raise
            return self._recover_after_drop(seq, t0, start, exc)
        t_ack = time.monotonic()
        # Encoding rises then falls; a photo faster than the push is accepted when the file shows up.
        deadline = time.monotonic() + self.encoding_timeout_s
        with self._cv:
            while time.monotonic() < deadline:
                if self.statuses.get(gp.STATUS_ENCODING):
                    seen_encoding[0] = True
                elif seen_encoding[0]:
                    break
                if not self.ble.is_connected:
                    raise CameraError(
                        "GoPro: BLE link dropped during the shot (the photo may exist: the "
                        "next media list shows it)"
                    )
                self._cv.wait(0.05)
            else:
                if self.statuses.get(gp.STATUS_ENCODING):
                    raise CameraError(f"GoPro: still encoding after {self.encoding_timeout_s:g} s")
        media = self._media(retry_s=self.media_wait_s)
        new = sorted(set(media) - self._known)
        wait_until = time.monotonic() + self.media_wait_s
        while not new and time.monotonic() < wait_until:
            time.sleep(0.2)
            media = self._media(retry_s=self.media_wait_s)
            new = sorted(set(media) - self._known)
        if not new:
            raise CameraError(
                "GoPro: no new file on the card after the shot (trigger without a photo)", retryable=False
            )
        self._known |= set(new)
        self._sizes.update(media)
        name = new[-1]
        t_done = time.monotonic()
        extra = {"other_new_files": new[:-1]} if len(new) > 1 else {}
        return Shot(seq, name, media[name], t0, t_ack, t_done, tuple(self.wire[start:]), extra)

    def _recover_after_drop(self, seq: int, t0: float, start: int, exc: CameraError) -> Shot:
        """The BLE link died between the shutter command and its answer: the photo may or may not
        exist. Reconnect and look at the card: a new file is this shot's; none means no photo."""
        known_before = set(self._known)
        self._reconnect()
        self._wait_status(lambda s: not s.get(gp.STATUS_ENCODING), self.encoding_timeout_s, "encoding done")
        media = self._media(retry_s=self.media_wait_s)
        new = sorted(set(media) - known_before)
        if not new:
            raise CameraError(
                f"GoPro: {exc}; reconnected, and the card has no new file: no photo for trigger {seq}",
                retryable=False,
            )
        self._known = known_before | set(new)
        self._sizes.update(media)
        t = time.monotonic()
        return Shot(
            seq,
            new[-1],
            media[new[-1]],
            t0,
            t,
            t,
            tuple(self.wire[start:]),
            {"recovered": f"BLE dropped mid-shot ({exc}); the file was found after reconnecting"},
        )

    def fetch(self, shot: Shot, dest: Path) -> Path:
        import httpx

        d, _, f = shot.camera_file.partition("/")
        expected = shot.size_bytes or self._sizes.get(shot.camera_file)
        path = f"/videos/DCIM/{d}/{f}"
        self.wire.append(f"http GET {path}")
        try:
            r = self.http.get(path)
        except httpx.HTTPError as exc:
            raise CameraError(f"GoPro: download of {shot.camera_file} failed: {exc}") from exc
        if r.status_code != 200:
            raise CameraError(
                f"GoPro: download of {shot.camera_file}: HTTP {r.status_code}", retryable=r.status_code != 404
            )
        return write_atomically(Path(dest), r.content, expected)

    def status(self) -> CameraStatus:
        s = self.statuses
        return CameraStatus(
            ready=self._configured and self.ble.is_connected and not s.get(gp.STATUS_BUSY),
            busy=bool(s.get(gp.STATUS_BUSY)),
            encoding=bool(s.get(gp.STATUS_ENCODING)),
            battery_pct=s.get(gp.STATUS_BATTERY_PCT),
            remaining_photos=s.get(gp.STATUS_REMAINING_PHOTOS),
            sd_ok=s.get(gp.STATUS_SD, 0) == 0,
            detail=f"{self.identity.model} {self.identity.lens}",
        )

    def close(self) -> None:
        self._ka_stop.set()
        if self._ka_thread is not None:
            self._ka_thread.join(1.0)
        try:
            if self.ble.is_connected:
                self.ble.disconnect()
        except Exception:
            pass
        self.http.close()
        self._configured = False


def bleak_transport(address: str | None) -> BleTransport:
    """A bleak-backed transport for a real camera (needs the `gopro` extra: pip install '.[gopro]')."""
    try:
        from survey.capture.gopro.bleak_ble import BleakTransport
    except ImportError as exc:
        raise ValueError(f"--camera gopro needs bleak (pip install '.[gopro]'): {exc}") from None
    if not address:
        raise ValueError("--camera gopro needs --gopro-ble ADDRESS (pair the camera first; docs/capture.md)")
    return BleakTransport(address)
