"""Signing policy per link (docs/references.md P6), malformed-datagram robustness (fuzz), and .tlog."""

from __future__ import annotations

import random

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink

from mavlink_bridge.connection import Link, LinkConfig, px4_sitl_links
from mavlink_bridge.server import VehicleServer
from mavlink_bridge.signing import SigningConfig, SigningKeyError, parse_key

from .fake_backend import FakeBackend
from .mavlink_harness import Harness, command_long

M = mavlink
KEY = bytes(range(32))
OTHER_KEY = bytes(range(1, 33))


def signed_harness(accept_unsigned: bool, tmp_path=None):
    backend = FakeBackend()
    sign = SigningConfig(KEY, accept_unsigned=accept_unsigned, link_id=3, initial_timestamp=10_000)
    links = [
        LinkConfig("gcs", "127.0.0.1", 0, None, "normal", sign),
        LinkConfig("api", "127.0.0.1", 0, None, "onboard"),
    ]
    return Harness(VehicleServer(backend, links).open(), backend)


def _arm_acked(h, c) -> bool:
    c.inbox.clear()
    c.send(command_long(command=400, params=(1,)))
    h.step(10)
    return any(m.get_type() == "COMMAND_ACK" for m in c.inbox)


def test_parse_key_errors():
    assert parse_key(KEY.hex()) == KEY and parse_key("0x" + KEY.hex().upper()) == KEY
    with pytest.raises(SigningKeyError, match="64 hex digits"):
        parse_key("abcd")
    with pytest.raises(SigningKeyError, match="non-hex"):
        parse_key("zz" * 32)


@pytest.mark.parametrize("accept_unsigned", [False, True])
def test_signed_link_policy(accept_unsigned):
    h = signed_harness(accept_unsigned)
    try:
        good = h.client("gcs", signing_key=KEY)
        assert _arm_acked(h, good)
        ack = next(m for m in good.inbox if m.get_type() == "COMMAND_ACK")
        assert ack._signed and ack.get_header().incompat_flags & 1  # the vehicle signs outgoing
        unsigned = h.client("gcs", sysid=246)  # like MAVSDK: cannot sign
        assert _arm_acked(h, unsigned) is accept_unsigned
        forger = h.client("gcs", sysid=247, signing_key=OTHER_KEY)  # wrong key: always dropped
        assert not _arm_acked(h, forger)
        sig = h.server.counters()["links"]["gcs"]["signing"]
        assert sig["rejected_bad_signature"] >= 1
        assert sig["rejected_unsigned" if not accept_unsigned else "accepted_unsigned"] >= 1
        # the unsigned-accepting API link (MAVSDK's) is unaffected
        api = h.client("api")
        assert _arm_acked(h, api)
    finally:
        h.close()


def test_replayed_signed_frame_rejected():
    h = signed_harness(accept_unsigned=False)
    try:
        c = h.client("gcs", signing_key=KEY)
        frame = c.pack(command_long(command=400, params=(1,)))
        c.send_raw(frame)
        h.step(5)
        c.send_raw(frame)  # same timestamp again: a replay
        h.step(5)
        assert [n for n, *_ in h.backend.calls] == ["arm"]
    finally:
        h.close()


def test_px4_sitl_links_layout_and_signing_policy():
    gcs, api = px4_sitl_links(instance=2, signing_key=KEY)
    assert (gcs.bind_port, gcs.remote, gcs.stream_mode) == (18572, ("127.0.0.1", 14550), "normal")
    assert (api.bind_port, api.remote, api.stream_mode) == (14582, ("127.0.0.1", 14542), "onboard")
    assert gcs.signing.accept_unsigned is False and api.signing.accept_unsigned is True  # MAVSDK cannot sign
    plain = px4_sitl_links()
    assert plain[0].signing is None and plain[1].bind_port == 14580


def test_vehicle_pushes_to_default_remote_before_anyone_speaks():
    # QGC/MAVSDK udpin: the client binds, the vehicle sends first (docs/references.md P0)
    import socket

    listener = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    listener.bind(("127.0.0.1", 0))
    listener.settimeout(2.0)
    backend = FakeBackend()
    links = [LinkConfig("gcs", "127.0.0.1", 0, listener.getsockname(), "normal")]
    with VehicleServer(backend, links) as server:
        server.poll(0.0)
        data, addr = listener.recvfrom(65535)
        assert addr == server.link("gcs").local_address  # always from the bound socket
        msgs = M.MAVLink(None).parse_buffer(data)
        assert msgs[0].get_type() == "HEARTBEAT" and msgs[0].get_srcSystem() == 1
    listener.close()


def _mutations(rng: random.Random, good: list[bytes], n: int):
    for _ in range(n):
        kind = rng.randrange(6)
        g = bytearray(rng.choice(good))
        if kind == 0:
            yield bytes(rng.randrange(256) for _ in range(rng.randrange(1, 300)))  # garbage
        elif kind == 1:
            yield bytes(g[: rng.randrange(1, len(g))])  # truncated
        elif kind == 2:
            for _ in range(rng.randrange(1, 4)):
                g[rng.randrange(len(g))] = rng.randrange(256)  # bit rot (CRC should catch)
            yield bytes(g)
        elif kind == 3:
            g[1] = rng.randrange(256)  # lying length
            yield bytes(g)
        elif kind == 4:
            g[2] |= rng.choice((1, 2, 0x80))  # incompat flags: signed/unknown
            yield bytes(g)
        else:
            yield bytes(g) + bytes(rng.randrange(256) for _ in range(rng.randrange(1, 20)))  # trailing junk


def test_fuzz_10k_datagrams_counted_survived_and_good_traffic_still_served(harness):
    c = harness.client("api")
    good = [
        c.pack(command_long(command=400, params=(1,))),
        c.pack(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)),
        c.pack(M.MAVLink_mission_count_message(1, 1, 3, 0)),
        c.pack(M.MAVLink_param_set_message(1, 1, b"MPC_XY_CRUISE", 7.0, 9)),
        c.pack(
            M.MAVLink_set_position_target_local_ned_message(0, 1, 1, 1, 2552, 1, 2, 3, 0, 0, 0, 0, 0, 0, 0, 0)
        ),
    ]
    rng = random.Random(1234)
    sent = 0
    for _batch in range(10_000 // 200):
        for d in _mutations(rng, good, 200):
            c.send_raw(d)
            sent += 1
        harness.step(1)
    harness.step(20)
    counters = harness.server.counters()
    assert sent == 10_000
    assert counters["handler_errors"] == 0
    assert counters["bad_frames"] > 3_000  # most mutations are caught as bad frames and counted
    link = counters["links"]["api"]
    assert link["datagrams_in"] == 10_000
    # counters keyed by reason stay small whatever the input (no unbounded memory)
    assert set(link["bad_reasons"]) <= {
        "Bad prefix",
        "truncated frame",
        "invalid MAVLink CRC in",
        "invalid incompat_flags",
        "invalid MAVLink message length",
        "signature rejected",
        "sysid 0",
    }, link["bad_reasons"]
    assert len(link["unknown_msgids"]) <= 65
    # the vehicle still answers a clean command after the storm
    c.inbox.clear()
    c.send(command_long(command=M.MAV_CMD_DO_SET_MODE, params=(1, 4, 3)))
    ack = harness.wait(c, "COMMAND_ACK", lambda m: m.command == 176)
    assert ack.result == M.MAV_RESULT_ACCEPTED


def test_truncated_frame_does_not_swallow_next_datagram(harness):
    c = harness.client("api")
    frame = c.pack(command_long(command=400, params=(1,)))
    c.send_raw(frame[:7])
    c.send_raw(frame)
    harness.step(3)
    assert [n for n, *_ in harness.backend.calls] == ["arm"]
    assert harness.server.counters()["links"]["api"]["bad_reasons"]["truncated frame"] == 1


def test_backend_telemetry_exception_does_not_stop_the_link(harness):
    c = harness.client("api")
    harness.backend.raise_in_telemetry = True
    c.send(command_long(command=400, params=(1,)))
    harness.step(5)
    assert any(m.get_type() == "COMMAND_ACK" for m in c.inbox)
    assert harness.server.counters()["other"]["telemetry_errors"] >= 1


def test_tlog_readable_by_mavutil_both_directions(tmp_path):
    from pymavlink import mavutil

    path = tmp_path / "flight.tlog"
    backend = FakeBackend()
    links = [
        LinkConfig("gcs", "127.0.0.1", 0, None, "normal"),
        LinkConfig("api", "127.0.0.1", 0, None, "onboard"),
    ]
    server = VehicleServer(
        backend,
        links,
        tlog=path,
    ).open()
    h = Harness(server, backend)
    c = h.client("api")
    c.send(command_long(command=400, params=(1,)))
    h.step(150)
    h.close()
    log = mavutil.mavlink_connection(str(path))
    types, srcs, stamps = [], set(), []
    while True:
        m = log.recv_match()
        if m is None:
            break
        types.append(m.get_type())
        srcs.add((m.get_srcSystem(), m.get_srcComponent()))
        stamps.append(m._timestamp)
    assert "COMMAND_LONG" in types and "COMMAND_ACK" in types and "HEARTBEAT" in types
    assert (245, 190) in srcs and (1, 1) in srcs and (1, 100) in srcs
    assert "BAD_DATA" not in types
    assert stamps == sorted(stamps) and stamps[-1] - stamps[0] == pytest.approx(1.5, abs=0.05)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.binary(min_size=0, max_size=300), min_size=1, max_size=5))
def test_parser_never_raises_and_counts_property(datagrams):
    link = Link(LinkConfig("x", remote=None))
    returned = 0
    for d in datagrams:
        msgs = link._parse_datagram(d)
        assert all(m.get_type() not in ("BAD_DATA",) for m in msgs)
        if not {0xFD, 0xFE} & set(d):  # no MAVLink start byte: nothing can be a frame
            assert msgs == []
        returned += len(msgs)
    c = link.counters
    # every frame handed on is counted once, by type; every refused one once, with its reason
    assert c.frames_in == returned == sum(c.messages_in.values())
    assert c.bad_frames == sum(c.bad_reasons.values())


def test_replies_reach_every_peer_that_spoke(harness):
    a = harness.client("api", sysid=245)
    b = harness.client("api", sysid=200, compid=1)  # e.g. a pymavlink udpout: script
    a.send(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
    b.send(command_long(command=400, params=(1,)))
    harness.step(120)
    for c in (a, b):
        assert any(m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1 for m in c.inbox)
    acks_a = [m for m in a.inbox if m.get_type() == "COMMAND_ACK"]
    acks_b = [m for m in b.inbox if m.get_type() == "COMMAND_ACK"]
    # the ACK names b's ids; a GCS filters acks by target (MAVSDK does)
    assert acks_b and (acks_b[0].target_system, acks_b[0].target_component) == (200, 1)
    assert all(x.target_system == 200 for x in acks_a)
    assert len(harness.server.link("api").peers()) == 2


def test_link_config_validation():
    with pytest.raises(ValueError, match="stream_mode"):
        LinkConfig("gcs", stream_mode="fast")
    with pytest.raises(ValueError, match="unique"):
        VehicleServer(FakeBackend(), [LinkConfig("a"), LinkConfig("a")])


def test_bind_failure_names_the_link():
    import socket

    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    try:
        with pytest.raises(OSError, match=r"link gcs: cannot bind UDP 127.0.0.1:\d+"):
            VehicleServer(FakeBackend(), [LinkConfig("gcs", "127.0.0.1", port, None)]).open()
    finally:
        s.close()
