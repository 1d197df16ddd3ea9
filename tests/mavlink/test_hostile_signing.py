"""Issue 16 findings 1 and 2: hostile but well-formed *signed* frames.

Expected behaviour (MAVLink spec, https://mavlink.io/en/guide/message_signing.html, "Accepting
signed packets" and "Timestamp handling"): a packet is rejected when its 48-bit signature does not
match, or when its timestamp is not newer than the last one of the same logical stream
(SystemID, ComponentID, LinkID); the stream's timestamp is updated only "after a correctly signed
packet is decoded". So a frame whose signature fails must never move the replay window, and the
replay state is the vehicle's (a frame accepted once is a replay on any of its links).
"""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import common as mavlink

from mavlink_bridge.connection import LinkConfig
from mavlink_bridge.server import VehicleServer
from mavlink_bridge.signing import SigningConfig

from .fake_backend import FakeBackend
from .mavlink_harness import Harness, command_long

M = mavlink
KEY = bytes(range(32))
JUNK_KEY = bytes(32 * [0xAB])
TS_MAX = 2**48 - 1


def _signed_both_links():
    backend = FakeBackend()
    links = [
        LinkConfig(
            "gcs",
            "127.0.0.1",
            0,
            None,
            "normal",
            SigningConfig(KEY, accept_unsigned=False, link_id=0, initial_timestamp=10_000),
        ),
        LinkConfig(
            "api",
            "127.0.0.1",
            0,
            None,
            "onboard",
            SigningConfig(KEY, accept_unsigned=False, link_id=1, initial_timestamp=10_000),
        ),
    ]
    return Harness(VehicleServer(backend, links).open(), backend)


def _signer(h, link, key, timestamp, sysid=255, compid=190, link_id=0):
    c = h.client(link, sysid=sysid, compid=compid, signing_key=key)
    c.mav.signing.link_id = link_id
    c.mav.signing.timestamp = timestamp
    return c


def _arms(h) -> int:
    return sum(1 for n, *_ in h.backend.calls if n == "arm")


def test_f01_forged_max_timestamp_does_not_lock_out_the_gcs():
    """Finding 1: a keyless sender with the GCS's ids (255/190, link 0), timestamp 2^48-1 and a junk
    signature must not move the replay window: the genuine GCS's next signed frame is accepted."""
    h = _signed_both_links()
    try:
        gcs = _signer(h, "gcs", KEY, 20_000)
        forger = _signer(h, "gcs", JUNK_KEY, TS_MAX - 1)  # pymavlink adds 1 before signing
        forger.send(command_long(command=400, params=(1,)))
        h.step(3)
        assert _arms(h) == 0
        gcs.send(command_long(command=400, params=(1,)))
        h.step(3)
        assert _arms(h) == 1
        sig = h.server.counters()["links"]["gcs"]["signing"]
        assert sig["rejected_bad_signature"] == 1
    finally:
        h.close()


def test_f02_frame_accepted_on_one_link_is_a_replay_on_the_other():
    """Finding 2: the replay state covers the vehicle, not one link: the same signed bytes sent to
    the API link and then to the GCS link act once."""
    h = _signed_both_links()
    try:
        api = _signer(h, "api", KEY, 20_000, sysid=245)
        frame = api.pack(command_long(command=400, params=(1,)))
        api.send_raw(frame)
        h.step(350)  # past the 3 s command-retry window, so a replay is not taken for a retry
        gcs = h.client("gcs", sysid=245)
        gcs.send_raw(frame)
        h.step(3)
        assert _arms(h) == 1
        assert h.server.counters()["links"]["gcs"]["signing"]["rejected_bad_signature"] == 1
        # the genuine sender's next (newer) frame still goes through on either link
        gcs.send_raw(api.pack(command_long(command=400, params=(0,))))  # (an identical command
        h.step(3)  # would be a retry)
        assert len(h.backend.calls) == 2
    finally:
        h.close()


# --- the rest of the class: other forged timestamps / ids, other replayed messages ----------------
@pytest.mark.parametrize("forged_ts", [0, 20_001, 2**32, 2**47, TS_MAX - 1])
@pytest.mark.parametrize("ids", [(255, 190, 0), (245, 190, 1), (255, 0, 0)])
def test_hostile_forged_frame_never_moves_the_window(forged_ts, ids):
    """Same source as finding 1: whatever the forged timestamp and ids, the genuine sender with
    those ids is still accepted afterwards (and the forgery is counted, never acted on)."""
    sysid, compid, link_id = ids
    h = _signed_both_links()
    try:
        forger = _signer(h, "gcs", JUNK_KEY, forged_ts, sysid, compid, link_id)
        forger.send(command_long(command=400, params=(1,)))
        h.step(2)
        genuine = _signer(h, "gcs", KEY, 20_000, sysid, compid, link_id)
        genuine.send(command_long(command=400, params=(1,)))
        h.step(2)
        assert _arms(h) == 1
    finally:
        h.close()


_REPLAYED = {
    "arm": lambda: command_long(command=400, params=(1,)),
    "set_mode": lambda: command_long(command=176, params=(1, 4, 3)),
    "param_set": lambda: M.MAVLink_param_set_message(1, 1, b"MPC_XY_CRUISE", 7.0, 9),
    "mission_clear": lambda: M.MAVLink_mission_clear_all_message(1, 1, 0),
    "set_mode_msg": lambda: M.MAVLink_set_mode_message(1, 1, 4 << 16),
}


@pytest.mark.parametrize("name", sorted(_REPLAYED))
@pytest.mark.parametrize("first,second", [("api", "gcs"), ("gcs", "api"), ("gcs", "gcs")])
def test_hostile_signed_replay_rejected_on_every_link(name, first, second):
    """Same source as finding 2: a signed frame accepted once is rejected as a replay on any link."""
    h = _signed_both_links()
    try:
        sender = _signer(h, first, KEY, 20_000, sysid=245)
        frame = sender.pack(_REPLAYED[name]())
        sender.send_raw(frame)
        h.step(2)
        h.client(second, sysid=245).send_raw(frame)
        h.step(2)
        links = h.server.counters()["links"]
        assert sum(link["frames_in"] for link in links.values()) == 1
        assert links[second]["signing"]["rejected_bad_signature"] == 1
    finally:
        h.close()
