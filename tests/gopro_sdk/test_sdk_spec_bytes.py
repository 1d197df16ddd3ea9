"""What GoPro's SDK itself writes, against GoPro's published BLE bytes: each request row of the spec's
quick-reference tables that a survey flight uses (tests/capture/test_gopro_spec_vectors.py, copied
from gopro/OpenGoPro docs/specs/ble_versions/ble_2_0.md) must be a message the SDK wrote during
`configure` + one shot, and every packet the SDK wrote must carry a header the spec's packet-header
table allows (the SDK uses the 13-bit form `001LLLLL LLLLLLLL` for every request)."""

from __future__ import annotations

from datetime import UTC, datetime

from survey.capture.gopro import fake as fake_mod
from survey.capture.gopro import protocol as gp
from tests.capture.test_gopro_spec_vectors import SPEC_ROWS
from tests.gopro_sdk.conftest import messages_written, sdk_camera

# the rows of a survey flight (AP off and the video group are not part of one)
FLIGHT_REQUESTS = {
    "03:01:01:01",
    "03:17:01:01",
    "04:3E:02:03:E9",
    "01:50",
    "01:51",
    "03:5B:01:42",
    "03:7A:01:65",
}


def test_sdk_writes_the_published_request_bytes(fake):
    cam = sdk_camera(fake)
    cam.configure()
    cam.trigger(0)
    cam.close()
    written = {u: messages_written(fake, u) for u in (gp.COMMAND, gp.SETTINGS, gp.QUERY)}
    rows = [r for r in SPEC_ROWS if r[1] in FLIGHT_REQUESTS]
    assert len(rows) == len(FLIGHT_REQUESTS)
    for write_uuid, request_hex, _, _ in rows:
        spec = bytes.fromhex(request_hex.replace(":", ""))
        assert spec[0] == len(spec) - 1  # the spec prints a 5-bit header: the length
        assert gp.hexs(spec[1:]) in written[write_uuid], (request_hex, written[write_uuid])
    # GPS on (83 = 0x53) and auto power-down never (59 = 0x3B): the same TLV form as the lens row
    assert {"53:01:01", "3b:01:00"} <= set(written[gp.SETTINGS])
    # status registrations for busy (8) and encoding (10): query 0x53 with the status ids
    assert {"53:08", "53:0a"} <= set(written[gp.QUERY])


def test_sdk_packet_headers_follow_the_spec(fake):
    cam = sdk_camera(fake)
    cam.configure()
    cam.trigger(0)
    cam.close()
    checked = 0
    for uuid, pkt in fake.ble_log:
        if uuid not in (gp.COMMAND, gp.SETTINGS, gp.QUERY, fake_mod.NET_MGMT):
            continue
        b0 = pkt[0]
        assert not b0 & 0x80, pkt.hex(":")  # a start packet (no request here needs a continuation)
        kind = (b0 >> 5) & 0x03
        assert kind in (0, 1), pkt.hex(":")  # 5-bit or 13-bit general header
        n = b0 & 0x1F if kind == 0 else ((b0 & 0x1F) << 8) | pkt[1]
        assert n == len(pkt) - (1 if kind == 0 else 2), pkt.hex(":")
        checked += 1
    assert checked >= 15


def test_sdk_set_date_time_is_the_spec_layout(fake):
    """0x0D: `0d 07 <year hi> <year lo> <month> <day> <hour> <minute> <second>` (ble_2_0, Set Date
    Time); the backend hands the SDK UTC."""
    t = datetime(2026, 12, 18, 13, 41, 59, tzinfo=UTC)
    cam = sdk_camera(fake, clock=t.timestamp)
    cam.configure()
    cam.close()
    assert "0d:07:07:ea:0c:12:0d:29:3b" in messages_written(fake, gp.COMMAND)
