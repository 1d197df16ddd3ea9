"""The loopback fake HERO9 (`fake.FakeHero9`) plugged into GoPro's SDK through the SDK's own seams:
`WirelessGoPro(ble_adapter=..., wifi_adapter=...)`. Used by tests/gopro_sdk and `benchmarks.gopro`.

- `fake_ble_adapter(cam)` -> a `BLEController` subclass (the SDK's BLE client abstraction, the class
  its bleak wrapper implements) whose GATT table is GoPro's services and whose reads, writes and
  notifications go to and come from the fake's BLE side; the fake ending the link (a drop mid-shot,
  the camera falling asleep) calls the SDK's disconnect callback, as bleak does.
- `JoinedWifi` -> a `WifiController` that is already on the camera's access point (the fake's HTTP
  server is on 127.0.0.1; the backend is given its URL as `http_base_url`).

Needs the `gopro` extra (open-gopro), like `sdk_backend`.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from typing import Any

from open_gopro.models.constants.uuids import GoProUUID
from open_gopro.network.ble.controller import BLEController
from open_gopro.network.ble.services import Characteristic, CharProps, GattDB, Service
from open_gopro.network.wifi.controller import SsidState, WifiController

from survey.capture.gopro.fake import FakeHero9

# GoPro's services and characteristics, as a HERO9 advertises them (protocol.py's GP-XXXX table)
GATT_TABLE = (
    (
        GoProUUID.S_WIFI_ACCESS_POINT,
        (GoProUUID.WAP_SSID, GoProUUID.WAP_PASSWORD, GoProUUID.WAP_POWER, GoProUUID.WAP_STATE),
    ),
    (
        GoProUUID.S_CONTROL_QUERY,
        (
            GoProUUID.CQ_COMMAND,
            GoProUUID.CQ_COMMAND_RESP,
            GoProUUID.CQ_SETTINGS,
            GoProUUID.CQ_SETTINGS_RESP,
            GoProUUID.CQ_QUERY,
            GoProUUID.CQ_QUERY_RESP,
        ),
    ),
    (GoProUUID.S_CAMERA_MANAGEMENT, (GoProUUID.CM_NET_MGMT_COMM, GoProUUID.CN_NET_MGMT_RESP)),
)
NOTIFYING = (
    GoProUUID.CQ_COMMAND_RESP,
    GoProUUID.CQ_SETTINGS_RESP,
    GoProUUID.CQ_QUERY_RESP,
    GoProUUID.CN_NET_MGMT_RESP,
)


def dashed(uuid: Any) -> str:
    """The SDK's BleUUID as the fake's lower-case dashed string."""
    h = str(uuid.hex).replace("-", "").lower()
    return f"{h[:8]}-{h[8:12]}-{h[12:16]}-{h[16:20]}-{h[20:]}"


def fake_ble_adapter(cam: FakeHero9, writes: list[tuple[str, bytes]] | None = None) -> type:
    """A `BLEController` class (the SDK instantiates it) bound to `cam`; every packet the SDK writes
    is appended to `writes` as (characteristic name, bytes)."""

    class FakeBleAdapter(BLEController):
        def __init__(self, exception_handler: Callable[..., Any] | None = None) -> None:
            super().__init__(exception_handler)
            self._handles: dict[str, int] = {}
            self._disconnected: Callable[[Any], None] | None = None
            self._loop: asyncio.AbstractEventLoop | None = None

        async def scan(self, token: Any, timeout: int = 5, service_uuids: Any = None) -> str:
            return "GoPro 4500"  # the fake's serial ends in 4500 (HERO9_WIDE_IDENTITY)

        async def connect(self, disconnect_cb: Callable[[Any], None], device: Any, timeout: int = 15) -> str:
            self._loop = asyncio.get_running_loop()
            self._disconnected = disconnect_cb

            def dropped() -> None:  # from the fake's threads: into the SDK's loop, as bleak does
                if self._loop is not None and self._disconnected is not None:
                    self._loop.call_soon_threadsafe(self._disconnected, None)

            cam.ble.connect(float(timeout))
            cam.ble.on_drop = dropped
            return "fake-hero9"

        async def pair(self, handle: Any) -> None:
            return None

        async def enable_notifications(self, handle: Any, handler: Callable[[int, bytearray], None]) -> None:
            loop = asyncio.get_running_loop()

            def deliver(uuid: str, pkt: bytes) -> None:
                loop.call_soon_threadsafe(handler, self._handles[uuid], bytearray(pkt))

            for u in NOTIFYING:
                cam.ble.start_notify(dashed(u), deliver)

        async def discover_chars(self, handle: Any, uuids: Any = None) -> Any:
            services, h = [], 10
            for service, chars in GATT_TABLE:
                start, cs = h, []
                for c in chars:
                    notify = c in NOTIFYING or c is GoProUUID.WAP_STATE
                    props = CharProps.NOTIFY if notify else CharProps.WRITE_YES_RSP | CharProps.READ
                    cs.append(Characteristic(handle=h, uuid=c, props=props, init_descriptors=[]))
                    self._handles[dashed(c)] = h
                    h += 2
                services.append(Service(uuid=service, start_handle=start, init_chars=cs))
            return GattDB(services)

        async def read(self, handle: Any, uuid: Any) -> bytes:
            return cam.ble.read(dashed(uuid))

        async def write(self, handle: Any, uuid: Any, data: bytes) -> None:
            if writes is not None:
                writes.append((uuid.name, bytes(data)))
            cam.ble.write(dashed(uuid), bytes(data))

        async def disconnect(self, handle: Any) -> None:
            cam.ble.on_drop = None
            cam.ble.disconnect()
            if self._disconnected is not None:
                self._disconnected(None)

    return FakeBleAdapter


class JoinedWifi(WifiController):
    """Already on the camera's access point: the loopback fake serves its HTTP on 127.0.0.1."""

    async def connect(self, ssid: str, password: str, timeout: float = 15) -> bool:
        return True

    async def disconnect(self) -> bool:
        return True

    def current(self) -> tuple[str | None, Any]:
        return "GP25504500", SsidState.CONNECTED

    def available_interfaces(self) -> list[str]:
        return ["lo"]

    def power(self, power: bool) -> bool:
        return True

    @property
    def is_on(self) -> bool:
        return True
