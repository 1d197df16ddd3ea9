"""`--camera gopro`: a GoPro HERO9 Black (or later) through GoPro's own SDK, `open-gopro`
(`open_gopro.WirelessGoPro`, the `gopro` extra, pinned 0.22.0; it runs in its own venv,
`make setup-gopro`, because its pins would downgrade the base install: docs/capture.md).

The SDK is asyncio; the `Camera` port is synchronous. So the backend owns one event loop on its own
thread ("gopro-sdk") and every call of the port runs one coroutine there, bounded by a timeout
(`_call`): a hang of the SDK becomes a `CameraError` naming the step, never a stuck capture process.

Per flight (`configure`): `WirelessGoPro(interfaces={BLE, WIFI_AP})` opened within `open_timeout_s`
(the SDK's opening: pair-finish, keep-alive task, status 8/10 registration, third-party client,
local date/time, API version 2.0, Wi-Fi AP on and joined); then the set date/time a HERO9 takes
(0x0D, UTC, 1 s; the SDK's own 0x0F is HERO11+), photo preset group 1001, photo lens (setting 122:
101 Wide / 102 Linear), GPS on (83), auto power-down never (59); the lens read back from
GET /gopro/camera/state with SD status (33), photos left (34) and battery (70) checked; the media
list as the baseline. The SDK then sends the keep-alive (setting 91 = 0x42) every `keep_alive_s`
(3 s, the documented best practice) while BLE is up.

Per shot (`trigger`): BLE shutter (`ble_command.set_shutter(ENABLE)`; the SDK holds it until status
8 busy and 10 encoding are clear and returns once encoding has started), then
`http_command.get_media_list()` (the SDK holds it until encoding has cleared; HERO9's HTTP server is
down while encoding, and the SDK retries a refused connection), the diff against the files known
-> the new file, its size from `get_media_metadata` (the SDK's media-list model drops the list's
"s"), and the state (SD, photos left, battery) for the next shot. `fetch`: the SDK's
`download_file` into a temp file beside the destination, then our size check, fsync and atomic
rename (`port.commit_file`: the SDK streams straight into the file it is given).

The COHN workaround (`cohn_workaround=True`, the default): `WirelessGoPro.open()` always opens its
COHN (camera on the home network, HERO12+) feature and waits for the camera's answer to a COHN status
query. A camera without COHN answers it with a bare error (gopro/OpenGoPro #927), after which 0.22.0
routes the responses to the wrong requests and `open()` does not complete for minutes (its source:
each of its 5 opening attempts waits 30 s for the COHN answer). The backend replaces the instance's
`cohn` feature by `NoCohn` (a feature that is not supported and is ready at once) before `open()`:
no COHN query goes out. With the workaround off, the timeout around `open()` still turns the hang
into a clear error that names this cause.

Never on HERO9: the HTTP shutter, /gopro/media/last_captured, USB control, COHN.
"""

from __future__ import annotations

import asyncio
import logging
import shutil
import tempfile
import threading
import time
from collections.abc import Awaitable, Callable
from dataclasses import replace
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import requests
from open_gopro import WirelessGoPro
from open_gopro.features.base_feature import BaseFeature
from open_gopro.models import proto
from open_gopro.models.constants import StatusId, Toggle
from open_gopro.models.constants.settings import AutoPowerDown, Gps, PhotoLens
from open_gopro.network.ble import BleakWrapperController

from survey.camera import GOPRO_HERO9_LINEAR, GOPRO_HERO9_WIDE
from survey.capture.port import (
    HERO9_WIDE_IDENTITY,
    CameraError,
    CameraIdentity,
    CameraStatus,
    Shot,
    commit_file,
    temp_path_for,
)

KEEP_ALIVE_S = 3.0  # Open GoPro best practice: a keep-alive every 3.0 s after connecting
LENS_OPTIONS = {"wide": PhotoLens.WIDE, "linear": PhotoLens.LINEAR}  # setting 122: 101, 102
STATUS_BUSY, STATUS_ENCODING, STATUS_SD, STATUS_REMAINING_PHOTOS, STATUS_BATTERY_PCT = 8, 10, 33, 34, 70
SETTING_PHOTO_LENS = 122
SD_STATUS_NAMES = {0: "OK", 1: "full", 2: "removed", 3: "format error", 4: "busy", 8: "swapped"}
SHUTTER_ID = 0x01

log = logging.getLogger(__name__)


class NoCohn(BaseFeature):
    """Stands in for the SDK's COHN feature on cameras without COHN (HERO9-HERO11): not supported,
    ready at once, no credentials; it sends nothing, so `open()` does not wait for a COHN answer."""

    @property
    def is_supported(self) -> bool:
        return False

    async def open(self, loop: Any, gopro: Any, *args: Any, **kwargs: Any) -> None:
        self._loop, self._gopro = loop, gopro

    async def wait_until_ready(self) -> None:
        return None

    async def close(self) -> None:
        return None

    @property
    def credentials(self) -> None:
        return None

    @property
    async def is_configured(self) -> bool:
        return False


class _Wire:
    """Every BLE packet and HTTP request of the backend, with the companion's monotonic time."""

    def __init__(self) -> None:
        self.entries: list[tuple[float, str, str, bytes]] = []  # (mono, "->"|"<-"|"http", char|path, data)

    def add(self, direction: str, what: str, data: bytes = b"") -> None:
        self.entries.append((time.monotonic(), direction, what, data))

    def text(self, start: int = 0) -> list[str]:
        out = []
        for _, d, what, data in self.entries[start:]:
            if d == "http":
                out.append(f"http {what}")
            elif d == "read":
                out.append(f"ble {what} read ({len(data)} bytes)")  # AP SSID / password: not logged
            else:
                out.append(f"ble {what} {d} {data.hex(':')}")
        return out


def _recording(adapter: type, wire: _Wire) -> type:
    """The SDK's BLE adapter class with every written and notified packet logged in `wire`."""

    class Recording(adapter):
        _gatt: Any = None

        async def discover_chars(self, handle: Any, uuids: Any = None) -> Any:
            self._gatt = await super().discover_chars(handle, uuids)
            return self._gatt

        async def read(self, handle: Any, uuid: Any) -> bytes:
            data = await super().read(handle, uuid)
            wire.add("read", _char_name(uuid), bytes(data))
            return bytes(data)

        async def write(self, handle: Any, uuid: Any, data: bytes) -> None:
            wire.add("->", _char_name(uuid), bytes(data))
            await super().write(handle, uuid, data)

        async def enable_notifications(self, handle: Any, handler: Callable[[int, bytearray], None]) -> None:
            def logged(h: int, data: bytearray) -> None:
                uuid = self._gatt.handle2uuid(h) if self._gatt is not None else h
                wire.add("<-", _char_name(uuid), bytes(data))
                handler(h, data)

            await super().enable_notifications(handle, logged)

    return Recording


def _char_name(uuid: Any) -> str:
    """GoPro's characteristics by their short name (GP-0072 ...), others by the SDK's name."""
    h = str(getattr(uuid, "hex", uuid)).replace("-", "").lower()
    if h.startswith("b5f9") and h.endswith("aa8d11e390460002a5d5c51b"):
        return f"GP-{h[4:8].upper()}"
    return str(getattr(uuid, "name", uuid))


class _SurveyGoPro(WirelessGoPro):
    """`WirelessGoPro` with the camera's HTTP base URL given (a loopback fake in tests, 10.5.5.9:8080
    on a camera's AP) and every HTTP request logged."""

    def __init__(self, base_url: str, wire: _Wire, cohn_workaround: bool, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self._survey_base_url = base_url.rstrip("/") + "/"
        self._survey_wire = wire
        if cohn_workaround:
            self.cohn = NoCohn()

    @property
    def _base_url(self) -> str:
        return self._survey_base_url

    @property
    def _requests_session(self) -> requests.Session:
        s = requests.Session()  # the SDK's own choice: one session per request

        def logged(r: requests.Response, *args: Any, **kwargs: Any) -> None:
            path = r.request.path_url if r.request is not None else r.url
            self._survey_wire.add("http", f"{r.request.method if r.request else 'GET'} {path}")

        s.hooks["response"].append(logged)
        return s


class SdkGoProCamera:
    """The `Camera` port for a HERO9 Black+ over GoPro's SDK (BLE commands, Wi-Fi AP HTTP media)."""

    def __init__(
        self,
        target: str | None = None,
        http_base_url: str = "http://10.5.5.9:8080",
        lens: str = "wide",
        open_timeout_s: float = 30.0,
        encoding_timeout_s: float = 10.0,
        media_wait_s: float = 15.0,
        min_battery_pct: int = 10,
        keep_alive_s: float = KEEP_ALIVE_S,
        cohn_workaround: bool = True,
        wifi_interface: str | None = None,
        ble_adapter: type | None = None,
        wifi_adapter: type | None = None,
        clock: Callable[[], float] = time.time,
    ) -> None:
        if lens not in LENS_OPTIONS:
            raise ValueError(f"lens must be wide or linear, got {lens!r}")
        if open_timeout_s <= 0:
            raise ValueError(f"open_timeout_s must be > 0, got {open_timeout_s}")
        self.target = target
        self.http_base_url = http_base_url
        self.lens = lens
        self.open_timeout_s = open_timeout_s
        self.encoding_timeout_s = encoding_timeout_s
        self.media_wait_s = media_wait_s
        self.min_battery_pct = min_battery_pct
        self.keep_alive_s = keep_alive_s
        self.cohn_workaround = cohn_workaround
        self.wifi_interface = wifi_interface
        self.ble_adapter = ble_adapter or BleakWrapperController
        self.wifi_adapter = wifi_adapter
        self.clock = clock
        geometry = GOPRO_HERO9_WIDE if lens == "wide" else GOPRO_HERO9_LINEAR
        self.identity: CameraIdentity = replace(
            HERO9_WIDE_IDENTITY, lens=lens.capitalize(), geometry=geometry
        )
        self._wire = _Wire()
        self.statuses: dict[int, int] = {}
        self.opens = 0
        self._known: set[str] = set()
        self._sizes: dict[str, int] = {}
        self._gopro: _SurveyGoPro | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self._lock = threading.RLock()  # one port call at a time
        self._tmp = Path(tempfile.mkdtemp(prefix="gopro-sdk-"))  # the SDK's COHN database file
        self._configured = False
        self.clock_set = False

    # -- the event loop ------------------------------------------------------------------------------------
    @property
    def wire(self) -> list[str]:
        return self._wire.text()

    def _ensure_loop(self) -> asyncio.AbstractEventLoop:
        if self._loop is None:
            self._loop = asyncio.new_event_loop()
            self._thread = threading.Thread(target=self._loop.run_forever, name="gopro-sdk", daemon=True)
            self._thread.start()
        return self._loop

    def _call(self, make: Callable[[], Awaitable[Any]], timeout_s: float, what: str) -> Any:
        """Run `make()` on the SDK's loop; a timeout or an SDK exception is a CameraError naming `what`."""
        loop = self._ensure_loop()

        async def bounded() -> Any:
            return await asyncio.wait_for(make(), timeout_s)

        fut = asyncio.run_coroutine_threadsafe(bounded(), loop)
        try:
            return fut.result(timeout_s + 5.0)
        except CameraError:
            raise
        except TimeoutError as exc:
            fut.cancel()
            raise CameraError(f"GoPro: {what} did not finish within {timeout_s:g} s") from exc
        except Exception as exc:
            raise CameraError(f"GoPro: {what} failed: {type(exc).__name__}: {exc}") from exc

    # -- opening -------------------------------------------------------------------------------------------
    def _new_sdk(self) -> _SurveyGoPro:
        self._tmp.mkdir(parents=True, exist_ok=True)
        kwargs: dict[str, Any] = {
            "target": self.target,
            "interfaces": {WirelessGoPro.Interface.BLE, WirelessGoPro.Interface.WIFI_AP},
            "cohn_db": self._tmp / "cohn_db.json",
            "host_wifi_interface": self.wifi_interface,
            "ble_adapter": _recording(self.ble_adapter, self._wire),
            "keep_alive_interval": self.keep_alive_s,
        }
        if self.wifi_adapter is not None:
            kwargs["wifi_adapter"] = self.wifi_adapter
        return _SurveyGoPro(self.http_base_url, self._wire, self.cohn_workaround, **kwargs)

    def _open_sdk(self) -> None:
        """A fresh `WirelessGoPro`, opened within `open_timeout_s`; the clear error says what the SDK
        was waiting for when the time ran out."""
        self._close_sdk()
        holder: list[_SurveyGoPro] = []

        async def opening() -> None:
            g = self._new_sdk()  # built on the loop: the SDK makes its asyncio objects here
            holder.append(g)
            await g.open(timeout=max(1, int(self.open_timeout_s)), retries=2)

        try:
            self._call(opening, self.open_timeout_s, "opening the camera (WirelessGoPro.open)")
        except CameraError as exc:
            g = holder[0] if holder else None
            why = self._open_diagnosis(g)  # before closing: what the SDK was still waiting for
            if g is not None:
                self._gopro = g
                self._close_sdk()
            raise CameraError(f"{exc}: {why}", retryable=exc.retryable) from exc
        self._gopro = holder[0]
        self.opens += 1

    def _open_diagnosis(self, g: _SurveyGoPro | None) -> str:
        cohn = getattr(g, "cohn", None) if g is not None else None
        ready = getattr(cohn, "_ready_event", None)
        if g is not None and g.is_ble_connected and ready is not None and not ready.is_set():
            return (
                "BLE is connected but the SDK is still waiting for the camera's answer to its COHN "
                "(camera on the home network) status query; cameras before HERO12, HERO9 included, have "
                "no COHN and answer with an error after which open-gopro 0.22.0 does not complete "
                "(gopro/OpenGoPro #927): use the COHN workaround (the default; do not pass "
                "--gopro-no-cohn-workaround)"
            )
        if g is not None and g.is_ble_connected:
            return "BLE is connected but the camera did not finish the opening sequence (asleep? busy?)"
        return "no BLE connection (camera off, out of range, not paired with this companion, or asleep)"

    def _close_sdk(self) -> None:
        g, self._gopro = self._gopro, None
        if g is None or self._loop is None:
            return
        try:
            self._call(g.close, 10.0, "closing the SDK")
        except CameraError as exc:
            log.warning("%s", exc)

    @property
    def _g(self) -> _SurveyGoPro:
        if self._gopro is None:
            raise CameraError("GoPro: not open")
        return self._gopro

    # -- the port ------------------------------------------------------------------------------------------
    def configure(self) -> None:
        with self._lock:
            self._open_sdk()
            self._setup()
            self._configured = True

    def _setup(self) -> None:
        g = self._g

        async def setup() -> dict[str, Any]:
            # 0x0D: the set date/time HERO9 has (the SDK's 0x0F with time zone is HERO11+); UTC, 1 s
            now = datetime.fromtimestamp(self.clock(), UTC).replace(tzinfo=None)
            self.clock_set = (await g.ble_command.set_date_time(date_time=now)).ok
            steps: tuple[tuple[str, Callable[[], Awaitable[Any]]], ...] = (
                (
                    "photo preset group 1001",
                    lambda: g.ble_command.load_preset_group(
                        group=proto.EnumPresetGroup.PRESET_GROUP_ID_PHOTO
                    ),
                ),
                (
                    f"photo lens {self.lens} (setting 122)",
                    lambda: g.ble_setting.photo_lens.set(LENS_OPTIONS[self.lens]),
                ),
                ("GPS on (setting 83)", lambda: g.ble_setting.gps.set(Gps.ON)),
                (
                    "auto power-down never (setting 59)",
                    lambda: g.ble_setting.auto_power_down.set(AutoPowerDown.NEVER),
                ),
            )
            for what, step in steps:
                r = await step()
                if not r.ok:
                    raise CameraError(f"GoPro refused {what}: {r.status}", retryable=False)
            state = await self._state(g)
            media = await self._media(g)
            return {"state": state, "media": media}

        got = self._call(setup, self.open_timeout_s, "configuring the camera")
        settings = got["state"]["settings"]
        lens_now = settings.get(SETTING_PHOTO_LENS, -1)
        if lens_now != int(LENS_OPTIONS[self.lens]):
            raise CameraError(
                f"GoPro: photo lens reads back {lens_now}, asked {int(LENS_OPTIONS[self.lens])}",
                retryable=False,
            )
        self.statuses.update(got["state"]["status"])
        self._check_storage_power()
        self._known = set(got["media"])

    @staticmethod
    async def _state(g: _SurveyGoPro) -> dict[str, dict[int, int]]:
        r = await g.http_command.get_camera_state()
        if not r.ok:
            raise CameraError(f"GoPro: GET /gopro/camera/state answered {r.status}")
        out: dict[str, dict[int, int]] = {"status": {}, "settings": {}}
        for k, v in r.data.items():
            kind = "status" if isinstance(k, StatusId) else "settings"
            try:
                out[kind][int(k)] = int(v)
            except (TypeError, ValueError):
                continue
        return out

    @staticmethod
    async def _media(g: _SurveyGoPro) -> set[str]:
        r = await g.http_command.get_media_list()
        if not r.ok:
            raise CameraError(f"GoPro: GET /gopro/media/list answered {r.status}")
        return {f.filename for f in r.data.files}

    def _check_storage_power(self) -> None:
        st = self.statuses
        sd = st.get(STATUS_SD, 0)
        if sd != 0:
            raise CameraError(
                f"GoPro: SD card {SD_STATUS_NAMES.get(sd, sd)} (status 33 = {sd})", retryable=False
            )
        if st.get(STATUS_REMAINING_PHOTOS, 1) <= 0:
            raise CameraError("GoPro: SD card full (status 34: 0 photos remaining)", retryable=False)
        batt = st.get(STATUS_BATTERY_PCT)
        if batt is not None and batt < self.min_battery_pct:
            raise CameraError(
                f"GoPro: battery low ({batt} % < {self.min_battery_pct} %, status 70)", retryable=False
            )

    def _reconnect(self) -> None:
        """The camera fell asleep or the link dropped: a fresh SDK instance, opened and configured
        again; the files known before stay known."""
        known = set(self._known)
        self._open_sdk()
        self._setup()
        self._known |= known

    def trigger(self, seq: int) -> Shot:
        with self._lock:
            if not self._configured:
                raise CameraError("GoPro: not configured")
            if not self._g.is_ble_connected:
                self._reconnect()
            self._check_storage_power()
            start = len(self._wire.entries)
            known_before = set(self._known)
            t0 = time.monotonic()
            try:
                self._call(self._shutter, self.encoding_timeout_s, "shutter")
            except CameraError as exc:
                if self._gopro is not None and self._gopro.is_ble_connected:
                    raise
                return self._recover_after_drop(seq, t0, start, known_before, exc)
            t_ack = self._ack_time(start, t0)
            new, size = self._call(
                lambda: self._new_file(known_before),
                self.encoding_timeout_s + self.media_wait_s,
                "waiting for the new file (encoding, media list)",
            )
            if not new:
                raise CameraError(
                    "GoPro: no new file on the card after the shot (trigger without a photo)", retryable=False
                )
            return self._shot(seq, new, size, t0, t_ack, start, {})

    async def _shutter(self) -> None:
        """`set_shutter(ENABLE)` until the camera takes it. The SDK holds the shutter until it has seen
        status 8/10 clear, but a camera that turned busy a moment before (its push not yet seen)
        refuses it (`02:01:01`), after which the SDK would wait for an encoding that never starts:
        the refusal is read off the wire, and the shutter pressed again once the camera is ready."""
        g = self._g
        deadline = time.monotonic() + self.encoding_timeout_s - 0.5
        refusals: list[int] = []
        while True:
            mark = len(self._wire.entries)
            task = asyncio.ensure_future(g.ble_command.set_shutter(shutter=Toggle.ENABLE))
            refused = False
            while not task.done():
                if not g.is_ble_connected:  # the SDK would wait out its 5 s write timeout
                    task.cancel()
                    raise CameraError("GoPro: BLE link dropped during the shot")
                answer = self._response(mark, "GP-0073", SHUTTER_ID)
                if answer is not None and answer[1] != 0:
                    task.cancel()
                    refusals.append(answer[1])
                    refused = True
                    break
                await asyncio.wait({task}, timeout=0.02)
            if not refused:
                r = task.result()
                if r.ok:
                    return
                refusals.append(-1)
            if time.monotonic() >= deadline:
                raise CameraError(
                    f"GoPro refused the shutter {len(refusals)} times (last status {refusals[-1]}: "
                    f"busy or encoding?) within {self.encoding_timeout_s:g} s"
                )
            await asyncio.sleep(0.1)

    def _response(self, start: int, char: str, msg_id: int) -> tuple[float, int] | None:
        """(time, status) of the first short response `<len> <id> <status>` to `msg_id` on `char`
        notified since wire entry `start`."""
        for mono, d, what, data in self._wire.entries[start:]:
            if d == "<-" and what == char and len(data) >= 3 and data[0] < 0x20 and data[1] == msg_id:
                return mono, data[2]
        return None

    async def _new_file(self, known_before: set[str]) -> tuple[list[str], int | None]:
        g = self._g
        deadline = time.monotonic() + self.media_wait_s
        while True:
            media = await self._media(g)  # held by the SDK until encoding has cleared
            new = sorted(media - known_before)
            if new or time.monotonic() >= deadline:
                break
            await asyncio.sleep(0.2)
        if not new:
            return [], None
        info = await g.http_command.get_media_metadata(path=new[-1])
        size = int(info.data.file_size) if info.ok else None
        state = await self._state(g)
        self.statuses.update(state["status"])
        self._known = known_before | set(new)
        if size is not None:
            self._sizes[new[-1]] = size
        return new, size

    def _ack_time(self, start: int, t0: float) -> float:
        """When the camera acknowledged the shutter that it took (`02:01:00`)."""
        for mono, d, what, data in self._wire.entries[start:]:
            if d == "<-" and what == "GP-0073" and len(data) >= 3 and data[1] == SHUTTER_ID and data[2] == 0:
                return mono
        return t0

    def _shot(
        self, seq: int, new: list[str], size: int | None, t0: float, t_ack: float, start: int, extra: dict
    ) -> Shot:
        if len(new) > 1:
            extra = {**extra, "other_new_files": new[:-1]}
        return Shot(seq, new[-1], size, t0, t_ack, time.monotonic(), tuple(self._wire.text(start)), extra)

    def _recover_after_drop(
        self, seq: int, t0: float, start: int, known_before: set[str], exc: CameraError
    ) -> Shot:
        """The BLE link died between the shutter command and its answer: the photo may or may not
        exist. Reconnect and look at the card: a new file is this shot's; none means no photo."""
        self._known = known_before
        self._reconnect()  # the baseline media list of the new session is taken after encoding cleared
        new = sorted(self._known - known_before)
        if not new:
            raise CameraError(
                f"{exc}; reconnected, and the card has no new file: no photo for trigger {seq}",
                retryable=False,
            )
        size = self._call(lambda: self._size_of(new[-1]), self.media_wait_s, f"media info of {new[-1]}")
        return self._shot(
            seq,
            new,
            size,
            t0,
            time.monotonic(),
            start,
            {"recovered": f"BLE dropped mid-shot ({exc}); the file was found after reconnecting"},
        )

    async def _size_of(self, name: str) -> int | None:
        info = await self._g.http_command.get_media_metadata(path=name)
        size = int(info.data.file_size) if info.ok else None
        if size is not None:
            self._sizes[name] = size
        return size

    def fetch(self, shot: Shot, dest: Path) -> Path:
        with self._lock:
            dest = Path(dest)
            expected = shot.size_bytes or self._sizes.get(shot.camera_file)
            if expected is None and self._gopro is not None:
                expected = self._call(
                    lambda: self._size_of(shot.camera_file), self.media_wait_s, "media info"
                )
            tmp = temp_path_for(dest)

            async def download() -> None:
                r = await self._g.http_command.download_file(camera_file=shot.camera_file, local_file=tmp)
                if not r.ok:
                    raise CameraError(f"GoPro: download of {shot.camera_file} answered {r.status}")

            try:
                if self._gopro is None or not self._gopro.is_ble_connected:
                    self._reconnect()
                self._call(download, 60.0, f"download of {shot.camera_file}")
            except CameraError:
                tmp.unlink(missing_ok=True)
                raise
            return commit_file(tmp, dest, expected)

    def status(self) -> CameraStatus:
        s = self.statuses
        g = self._gopro
        return CameraStatus(
            ready=self._configured and g is not None and g.is_ble_connected and not s.get(STATUS_BUSY),
            busy=bool(s.get(STATUS_BUSY)),
            encoding=bool(s.get(STATUS_ENCODING)),
            battery_pct=s.get(STATUS_BATTERY_PCT),
            remaining_photos=s.get(STATUS_REMAINING_PHOTOS),
            sd_ok=s.get(STATUS_SD, 0) == 0,
            detail=f"{self.identity.model} {self.identity.lens} (open-gopro)",
        )

    def close(self) -> None:
        with self._lock:
            self._close_sdk()
            if self._loop is not None:
                self._loop.call_soon_threadsafe(self._loop.stop)
                if self._thread is not None:
                    self._thread.join(5.0)
                self._loop = None
            shutil.rmtree(self._tmp, ignore_errors=True)
            self._configured = False
