"""`BleTransport` on bleak (installed by the `gopro` extra): an asyncio loop in its own thread, so
the synchronous backend can call it. Not exercised without a camera (tests use the loopback fake)."""

from __future__ import annotations

import asyncio
import threading
from collections.abc import Callable

# imported for its ImportError alone: that tells the CLI the `gopro` extra is missing
import bleak  # noqa: F401


class BleakTransport:
    def __init__(self, address: str) -> None:
        from bleak import BleakClient

        self._loop = asyncio.new_event_loop()
        self._thread = threading.Thread(target=self._loop.run_forever, name="gopro-bleak", daemon=True)
        self._thread.start()
        self._client = BleakClient(address)

    def _run(self, coro, timeout_s: float = 10.0):
        return asyncio.run_coroutine_threadsafe(coro, self._loop).result(timeout_s)

    def connect(self, timeout_s: float) -> None:
        self._run(self._client.connect(timeout=timeout_s), timeout_s + 5.0)

    def start_notify(self, uuid: str, callback: Callable[[str, bytes], None]) -> None:
        self._run(self._client.start_notify(uuid, lambda _c, data: callback(uuid, bytes(data))))

    def write(self, uuid: str, data: bytes) -> None:
        self._run(self._client.write_gatt_char(uuid, data, response=True))

    def read(self, uuid: str) -> bytes:
        return bytes(self._run(self._client.read_gatt_char(uuid)))

    def disconnect(self) -> None:
        self._run(self._client.disconnect())

    @property
    def is_connected(self) -> bool:
        return bool(self._client.is_connected)
