"""Does GoPro's own SDK (`open-gopro`) open against the fake HERO9? Its code, through its own seams.

    python -m venv /tmp/ogvenv && /tmp/ogvenv/bin/pip install open-gopro==0.22.0 piexif pillow
    PYTHONPATH=$PWD /tmp/ogvenv/bin/python -m tools.gopro_sdk_probe [--timeout 60]

Not part of the project's install (the SDK's pins would downgrade it: docs/capture.md, "Why not the
open-gopro SDK"); run it in a throwaway environment. It plugs the loopback fake HERO9
(`survey.capture.gopro.fake`) into `WirelessGoPro(ble_adapter=..., wifi_adapter=...)` (the SDK's test
seams: a `BLEController` whose GATT table is GoPro's services, a `WifiController` that is "already
joined"), points the SDK's `_base_url` at the fake's HTTP server, and calls `open()` three times, the
fake answering the SDK's COHN status query (`f5:6f:08:01`, which the SDK always sends) in each of the
ways a camera might: a COHN status (HERO12+ cameras), a bare error `f5:02` (what gopro/OpenGoPro #927
reports from a pre-COHN HERO10), or nothing. The fake answers pair-finish with ResponseGeneric{SUCCESS}.
Prints, per case, whether `open()` returned and after how long, and every BLE packet the SDK wrote.
"""

from __future__ import annotations

import argparse
import asyncio
import sys
import time
from collections.abc import Callable
from typing import Any

from survey.capture.gopro import protocol as gp
from survey.capture.gopro.fake import FakeHero9

PAIR_FINISH = bytes([0x03, 0x01])  # feature 0x03 (network management), action 0x01
PAIR_FINISH_OK = bytes([0x03, 0x81, 0x08, 0x01])  # action 0x81 + ResponseGeneric{result: SUCCESS}
COHN_QUERY = bytes([0xF5, 0x6F])
COHN_REPLIES = {
    "cohn status (HERO12+)": bytes([0xF5, 0xEF, 0x08, 0x00]),  # NotifyCOHNStatus{status: 0}
    "bare error f5:02 (#927, pre-COHN)": bytes([0xF5, 0x02]),
    "no reply": b"",
}
NET_MGMT = gp.gp_uuid(0x0091)
NET_MGMT_RESPONSE = gp.gp_uuid(0x0092)


def _dashed(uuid: Any) -> str:
    h = str(uuid.hex).replace("-", "").lower()
    return f"{h[:8]}-{h[8:12]}-{h[12:16]}-{h[16:20]}-{h[20:]}"


def probe(cohn_reply: bytes, timeout_s: float) -> dict[str, Any]:
    """One `open()` of the SDK against a fresh fake; returns what happened."""
    from open_gopro import WirelessGoPro
    from open_gopro.models.constants.uuids import GoProUUID as U
    from open_gopro.network.ble.controller import BLEController
    from open_gopro.network.ble.services import (
        Characteristic,
        CharProps,
        GattDB,
        Service,
    )
    from open_gopro.network.wifi.controller import SsidState, WifiController

    cam = FakeHero9(encoding_s=0.3).start()
    writes: list[str] = []
    plain_handle = cam.handle

    def handle(uuid: str, msg: bytes) -> None:
        if uuid == NET_MGMT and msg[:2] == PAIR_FINISH:
            cam.ble.notify(NET_MGMT_RESPONSE, PAIR_FINISH_OK)
        elif uuid == gp.QUERY and msg[:2] == COHN_QUERY:
            if cohn_reply:
                cam.ble.notify(gp.QUERY_RESPONSE, cohn_reply)
        else:
            plain_handle(uuid, msg)

    cam.handle = handle  # type: ignore[method-assign]

    class FakeBleAdapter(BLEController):
        def __init__(self, exception_handler: Callable[..., Any] | None = None) -> None:
            super().__init__(exception_handler)
            self._handles: dict[str, int] = {}
            self._disconnected: Callable[[Any], None] | None = None

        async def scan(self, token: Any, timeout: int = 5, service_uuids: Any = None) -> str:
            return "GoPro 1234"

        async def connect(self, disconnect_cb: Callable[[Any], None], device: Any, timeout: int = 15) -> str:
            cam.ble.connect(float(timeout))
            self._disconnected = disconnect_cb
            return "handle"

        async def pair(self, handle: Any) -> None:
            return None

        async def enable_notifications(self, handle: Any, handler: Callable[[int, bytearray], None]) -> None:
            loop = asyncio.get_running_loop()

            def deliver(uuid: str, pkt: bytes) -> None:
                loop.call_soon_threadsafe(handler, self._handles[uuid], bytearray(pkt))

            for u in (U.CQ_COMMAND_RESP, U.CQ_SETTINGS_RESP, U.CQ_QUERY_RESP, U.CN_NET_MGMT_RESP):
                cam.ble.start_notify(_dashed(u), deliver)

        async def discover_chars(self, handle: Any, uuids: Any = None) -> Any:
            table = (
                (U.S_WIFI_ACCESS_POINT, (U.WAP_SSID, U.WAP_PASSWORD, U.WAP_POWER, U.WAP_STATE)),
                (
                    U.S_CONTROL_QUERY,
                    (
                        U.CQ_COMMAND,
                        U.CQ_COMMAND_RESP,
                        U.CQ_SETTINGS,
                        U.CQ_SETTINGS_RESP,
                        U.CQ_QUERY,
                        U.CQ_QUERY_RESP,
                    ),
                ),
                (U.S_CAMERA_MANAGEMENT, (U.CM_NET_MGMT_COMM, U.CN_NET_MGMT_RESP)),
            )
            services, h = [], 10
            for service, chars in table:
                start, cs = h, []
                for c in chars:
                    notify = "Resp" in c.name or c is U.WAP_STATE
                    props = CharProps.NOTIFY if notify else CharProps.WRITE_YES_RSP | CharProps.READ
                    cs.append(Characteristic(handle=h, uuid=c, props=props, init_descriptors=[]))
                    self._handles[_dashed(c)] = h
                    h += 2
                services.append(Service(uuid=service, start_handle=start, init_chars=cs))
            return GattDB(services)

        async def read(self, handle: Any, uuid: Any) -> bytes:
            return cam.ble.read(_dashed(uuid))

        async def write(self, handle: Any, uuid: Any, data: bytes) -> None:
            writes.append(f"{uuid.name} {bytes(data).hex(':')}")
            cam.ble.write(_dashed(uuid), bytes(data))

        async def disconnect(self, handle: Any) -> None:
            cam.ble.disconnect()
            if self._disconnected is not None:
                self._disconnected(None)

    class JoinedWifi(WifiController):
        async def connect(self, ssid: str, password: str, timeout: float = 15) -> bool:
            return True

        async def disconnect(self) -> bool:
            return True

        def current(self) -> tuple[str | None, Any]:
            return "GP25501234", SsidState.CONNECTED

        def available_interfaces(self) -> list[str]:
            return ["wlan0"]

        def power(self, power: bool) -> bool:
            return True

        @property
        def is_on(self) -> bool:
            return True

    class LoopbackGoPro(WirelessGoPro):
        @property
        def _base_url(self) -> str:
            return cam.url + "/"

    async def _one_photo(sdk: Any) -> str:
        """The SDK's own photo path on HERO9 (its demos/photo.py): media list, BLE shutter, media list
        again (the SDK waits for encoding to clear), the new file, its download."""
        from open_gopro.models.constants import Toggle

        before = {f.filename for f in (await sdk.http_command.get_media_list()).data.files}
        t = time.monotonic()
        await sdk.ble_command.set_shutter(shutter=Toggle.ENABLE)
        after = {f.filename for f in (await sdk.http_command.get_media_list()).data.files}
        new = sorted(after - before)
        if len(new) != 1:
            return f"shutter gave {len(new)} new files"
        import tempfile
        from pathlib import Path

        with tempfile.TemporaryDirectory() as tmp:
            local = Path(tmp) / "photo.jpg"
            await sdk.http_command.download_file(camera_file=new[0], local_file=local)
            size = local.stat().st_size
        ok = size == len(cam.media[new[0]])
        return (
            f"photo {new[0]} in {time.monotonic() - t:.2f} s, downloaded {size} bytes "
            f"({'same as' if ok else 'NOT'} the card's)"
        )

    async def run() -> dict[str, Any]:
        import tempfile
        from pathlib import Path

        with tempfile.TemporaryDirectory() as tmp:  # the SDK keeps a COHN database file: not in the cwd
            return await _open_and_shoot(Path(tmp) / "cohn_db.json")

    async def _open_and_shoot(cohn_db: Any) -> dict[str, Any]:
        sdk = LoopbackGoPro(ble_adapter=FakeBleAdapter, wifi_adapter=JoinedWifi, cohn_db=cohn_db)
        t0 = time.monotonic()
        try:
            await asyncio.wait_for(sdk.open(timeout=10, retries=2), timeout_s)
            outcome = f"opened in {time.monotonic() - t0:.2f} s"
            photo = await asyncio.wait_for(_one_photo(sdk), timeout_s)
            outcome += f"; {photo}"
            await asyncio.wait_for(sdk.close(), 10.0)
        except TimeoutError:
            outcome = f"not open after {timeout_s:.0f} s"
        except Exception as exc:
            outcome = f"raised {type(exc).__name__}: {exc}"
        return {
            "outcome": outcome,
            "wall_s": round(time.monotonic() - t0, 2),
            "ble_writes": list(writes),
            "http_requests": list(cam.http_log),
        }

    try:
        return asyncio.run(run())
    finally:
        cam.stop()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--timeout", type=float, default=60.0, help="seconds to wait for open() (default 60)")
    args = ap.parse_args(argv)
    try:
        import open_gopro
    except ImportError:
        print("open-gopro is not installed here; see the usage at the top of this file", file=sys.stderr)
        return 2
    from importlib.metadata import version

    print(f"open-gopro {version('open-gopro')} ({open_gopro.__name__})")
    for name, reply in COHN_REPLIES.items():
        r = probe(reply, args.timeout)
        print(f"\nCOHN status query answered with: {name}\n  open(): {r['outcome']} ({r['wall_s']} s)")
        print("  BLE writes: " + ", ".join(r["ble_writes"]))
        print(f"  HTTP requests: {r['http_requests'] or 'none'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
