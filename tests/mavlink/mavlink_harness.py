"""Loopback harness: a VehicleServer on free ports around a FakeBackend, raw pymavlink clients,
and a manual app clock (the server never reads the wall clock). The `harness` fixture is
registered in conftest.py; tests import the helpers from here (a unique module name, so it
never collides with another directory's conftest)."""

from __future__ import annotations

import contextlib
import socket
import threading
import time

from pymavlink.dialects.v20 import common as mavlink

from mavlink_bridge.connection import LinkConfig
from mavlink_bridge.server import VehicleServer

from .fake_backend import FakeBackend


class _Null:
    def write(self, _b):
        pass


class Client:
    """A GCS/SDK on a bound UDP socket that talks to one link of the server."""

    def __init__(self, server_addr, sysid=245, compid=190, signing_key=None, sign=True):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.addr = self.sock.getsockname()
        self.server_addr = server_addr
        self.mav = mavlink.MAVLink(_Null(), srcSystem=sysid, srcComponent=compid)
        self.mav.robust_parsing = True
        if signing_key is not None:
            self.mav.signing.secret_key = signing_key
            self.mav.signing.sign_outgoing = sign
            self.mav.signing.link_id = 7
            self.mav.signing.timestamp = 1
        self.inbox: list = []
        self.raw: list[bytes] = []

    def send(self, msg) -> None:
        self.sock.sendto(self.pack(msg), self.server_addr)

    def pack(self, msg) -> bytes:
        buf = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        return buf

    def send_raw(self, data: bytes) -> None:
        self.sock.sendto(data, self.server_addr)

    def drain(self) -> list:
        got = []
        while True:
            try:
                data, _ = self.sock.recvfrom(65535)
            except (BlockingIOError, ConnectionRefusedError):
                break
            self.raw.append(data)
            for m in self.mav.parse_buffer(data) or []:
                if m.get_type() not in ("BAD_DATA",):
                    got.append(m)
        self.inbox.extend(got)
        return got

    def close(self):
        self.sock.close()


class Harness:
    def __init__(self, server: VehicleServer, backend: FakeBackend):
        self.server = server
        self.backend = backend
        self.t = 0.0
        self.clients: list[Client] = []

    def client(self, link="api", **kw) -> Client:
        c = Client(self.server.link(link).local_address, **kw)
        self.clients.append(c)
        return c

    def step(self, n=1, dt=0.01) -> None:
        for _ in range(n):
            self.t += dt
            self.backend.time_boot_ms = int(self.t * 1000)
            self.server.poll(self.t)
            for c in self.clients:  # keep client socket buffers from overflowing
                c.drain()

    def wait(self, client: Client, msg_type: str, cond=lambda m: True, max_steps=300, dt=0.01):
        """Step the server until `client` has received a matching message (and return it)."""
        for i in range(max_steps):
            for m in client.inbox:
                if m.get_type() == msg_type and cond(m):
                    client.inbox.remove(m)
                    return m
            self.step(1, dt)
            if i % 50 == 49:
                time.sleep(0.001)  # let the loopback deliver (it normally is immediate)
            client.drain()
        raise AssertionError(
            f"no {msg_type} matching within {max_steps} steps; got "
            f"{sorted({m.get_type() for m in client.inbox})}"
        )

    def collect(self, client: Client, steps: int, dt=0.01) -> list:
        client.inbox.clear()
        for _ in range(steps):
            self.step(1, dt)
            client.drain()
        time.sleep(0.002)
        client.drain()
        out, client.inbox = client.inbox, []
        return out

    def close(self):
        for c in self.clients:
            c.close()
        self.server.close()


def make_links(**gcs_kw):
    return [
        LinkConfig("gcs", "127.0.0.1", 0, None, "normal", **gcs_kw),
        LinkConfig("api", "127.0.0.1", 0, None, "onboard"),
    ]


def command_long(client_target=(1, 1), command=0, params=(0,) * 7, confirmation=0):
    p = list(params) + [0.0] * (7 - len(params))
    return mavlink.MAVLink_command_long_message(client_target[0], client_target[1], command, confirmation, *p)


@contextlib.contextmanager
def realtime_server(links_for_port, listen=None):
    """A `VehicleServer` over a `FakeBackend`, polled every 4 ms by a thread on the wall clock, for
    clients that run in real time (MAVSDK, mavutil). `links_for_port(port)` builds the links; `port`
    is a free loopback port the client listens on. `listen(port)`, if given, opens that client
    before the server starts sending (mavutil takes its target from the first heartbeat it hears)
    and is closed on exit. Yields (port, listener, backend, server)."""
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    backend = FakeBackend()
    server = VehicleServer(backend, links_for_port(port)).open()
    listener = listen(port) if listen is not None else None
    stop = threading.Event()

    def loop():
        t0 = time.monotonic()
        while not stop.is_set():
            t = time.monotonic() - t0
            backend.time_boot_ms = int(t * 1000)
            server.poll(t)
            time.sleep(0.004)

    th = threading.Thread(target=loop, daemon=True)
    th.start()
    try:
        yield port, listener, backend, server
    finally:
        stop.set()
        th.join(2.0)
        if listener is not None:
            listener.close()
        server.close()
