"""Issue 16 finding 9: a flood of HEARTBEATs from many source sockets must not push a
dial-in client out of a link's peer table.

Expected behaviour: PX4 (`src/modules/mavlink/mavlink_main.cpp`, UDP) keeps one remote partner per
instance and does not switch on every new sender; docs/references.md P0, P7.10 (MAVSDK forgets a
remote after 10 s, and a vehicle must keep serving the GCSs it has). So the peers that were there
first keep their place until they fall silent for `peer_timeout_s`, and a peer that proves the key
(a verified signed frame) always gets one.
"""

from __future__ import annotations

import socket

import pytest
from pymavlink.dialects.v20 import common as mavlink

from mavlink_bridge.connection import LinkConfig
from mavlink_bridge.server import VehicleServer
from mavlink_bridge.signing import SigningConfig

from .fake_backend import FakeBackend
from .mavlink_harness import Harness, _Null

M = mavlink
KEY = bytes(range(32))


def _flood(h, link: str, n: int, signed_key=None):
    """HEARTBEATs from `n` distinct source sockets; returns the sockets (caller closes)."""
    dest = h.server.link(link).local_address
    socks = []
    for i in range(n):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", 0))
        mav = M.MAVLink(_Null(), srcSystem=100 + i % 100, srcComponent=190)
        if signed_key is not None:
            mav.signing.secret_key, mav.signing.sign_outgoing, mav.signing.timestamp = signed_key, True, 5
            mav.signing.link_id = i % 200
        s.sendto(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(mav), dest)
        socks.append(s)
        if i % 50 == 49:
            h.step(1)
    h.step(2)
    return socks


def _telemetry_per_s(h, c) -> float:
    msgs = h.collect(c, 100)  # 1 s of app time
    return sum(m.get_type() == "ATTITUDE" for m in msgs) / 1.0


def test_f09_heartbeat_flood_does_not_evict_the_dial_in_client(harness):
    """Finding 9: 200 source sockets; the client that dialled in first stays in the table and
    keeps its telemetry rate."""
    c = harness.client("api")
    c.send(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
    harness.step(5)
    before = _telemetry_per_s(harness, c)
    socks = _flood(harness, "api", 200)
    try:
        assert c.addr in harness.server.link("api").peers()
        assert _telemetry_per_s(harness, c) >= 0.9 * before
        assert len(harness.server.link("api").peers()) <= 16
    finally:
        for s in socks:
            s.close()


def _signed_harness():
    backend = FakeBackend()
    links = [
        LinkConfig(
            "gcs",
            "127.0.0.1",
            0,
            None,
            "normal",
            SigningConfig(KEY, accept_unsigned=True, link_id=0, initial_timestamp=1),
        ),
        LinkConfig("api", "127.0.0.1", 0, None, "onboard"),
    ]
    return Harness(VehicleServer(backend, links).open(), backend)


@pytest.mark.parametrize("n", [17, 64, 500])
@pytest.mark.parametrize("link", ["gcs", "api"])
def test_hostile_floods_of_any_size_keep_the_first_partners(n, link):
    """Rest of the class (same source): floods of different sizes on either link; the first 3
    partners all keep their place and the table stays bounded."""
    h = _signed_harness()
    try:
        first = [h.client(link, sysid=240 + i) for i in range(3)]
        for c in first:
            c.send(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
        h.step(3)
        socks = _flood(h, link, n)
        peers = h.server.link(link).peers()
        assert all(c.addr in peers for c in first) and len(peers) <= 16
        for s in socks:
            s.close()
    finally:
        h.close()


def test_hostile_signed_newcomer_gets_a_place_in_a_flooded_table():
    """A GCS that proves the key is never locked out by an unsigned flood that came first."""
    h = _signed_harness()
    try:
        socks = _flood(h, "gcs", 40)
        good = h.client("gcs", sysid=255, signing_key=KEY)
        good.send(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
        h.step(3)
        assert good.addr in h.server.link("gcs").peers()
        for s in socks:
            s.close()
    finally:
        h.close()
