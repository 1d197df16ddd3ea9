"""The fake HERO9 and our Open GoPro encoders against GoPro's published BLE bytes, independently of the
backend: each row is (characteristic written, request as the spec prints it with its header byte,
response characteristic, response as printed). Rows are copied from the "Commands Quick Reference",
"Settings Quick Reference" and "Keep Alive" tables of gopro/OpenGoPro docs/specs/ble_versions/ble_2_0.md
(the TLV API that HERO9 Black implements from firmware v01.70.00); the version answer is the spec's
"06:51:00:01:XX:01:YY = vXX.YY" with Open GoPro 2.0, the lens row is setting 122 option 101 (Wide) in
the same TLV format. The fake is driven with the raw spec bytes and its raw notifications are compared
byte for byte, so neither side goes through the backend."""

from __future__ import annotations

import time

import pytest

from survey.capture.gopro import protocol as gp
from survey.capture.gopro.fake import FakeHero9

SPEC_ROWS = [
    # (write on, request, answer on, response)            spec table / row
    (gp.COMMAND, "03:01:01:01", gp.COMMAND_RESPONSE, "02:01:00"),  # Set shutter: on
    (gp.COMMAND, "03:17:01:01", gp.COMMAND_RESPONSE, "02:17:00"),  # AP Control: WiFi AP on
    (gp.COMMAND, "03:17:01:00", gp.COMMAND_RESPONSE, "02:17:00"),  # AP Control: WiFi AP off
    (gp.COMMAND, "04:3E:02:03:E9", gp.COMMAND_RESPONSE, "02:3E:00"),  # Presets: Load Group Photo
    (gp.COMMAND, "04:3E:02:03:E8", gp.COMMAND_RESPONSE, "02:3E:00"),  # Presets: Load Group Video
    (gp.COMMAND, "01:50", gp.COMMAND_RESPONSE, "02:50:00"),  # Analytics: set third party client
    (gp.COMMAND, "01:51", gp.COMMAND_RESPONSE, "06:51:00:01:02:01:00"),  # Open GoPro: get version (2.0)
    (gp.SETTINGS, "03:5B:01:42", gp.SETTINGS_RESPONSE, "02:5B:00"),  # Keep Alive
    (gp.SETTINGS, "03:7A:01:65", gp.SETTINGS_RESPONSE, "02:7A:00"),  # Photo lens (122) Wide (101)
]


def _raw(hexs: str) -> bytes:
    return bytes.fromhex(hexs.replace(":", ""))


@pytest.mark.parametrize("write_uuid,request_hex,answer_uuid,response_hex", SPEC_ROWS)
def test_fake_answers_each_published_request_with_the_published_bytes(
    write_uuid, request_hex, answer_uuid, response_hex
):
    with FakeHero9(encoding_s=0.05) as cam:
        got: list[tuple[str, bytes]] = []
        cam.ble.connect(1.0)
        for u in (gp.COMMAND_RESPONSE, gp.SETTINGS_RESPONSE, gp.QUERY_RESPONSE):
            cam.ble.start_notify(u, lambda uuid, pkt: got.append((uuid, bytes(pkt))))
        cam.ble.write(write_uuid, _raw(request_hex))
        assert got and got[0] == (answer_uuid, _raw(response_hex)), [(u[4:8], p.hex(":")) for u, p in got]
        time.sleep(0.1)  # let a shutter's encoding finish before the fake stops


def test_fake_refuses_what_the_spec_says_a_hero9_lacks():
    """Setting 122 has no option 0x10 on HERO9 (19, 100, 101, 102 only): status 2, invalid parameter;
    a shutter while the camera is busy encoding is refused (status 1, error)."""
    with FakeHero9(encoding_s=0.5) as cam:
        got: list[bytes] = []
        cam.ble.connect(1.0)
        for u in (gp.COMMAND_RESPONSE, gp.SETTINGS_RESPONSE):
            cam.ble.start_notify(u, lambda uuid, pkt: got.append(bytes(pkt)))
        cam.ble.write(gp.SETTINGS, _raw("03:7A:01:10"))
        assert got[-1] == _raw("02:7A:02")
        cam.ble.write(gp.COMMAND, _raw("03:01:01:01"))
        assert got[-1] == _raw("02:01:00")
        deadline = time.monotonic() + 1.0
        while not cam.encoding and time.monotonic() < deadline:
            time.sleep(0.005)
        cam.ble.write(gp.COMMAND, _raw("03:01:01:01"))
        assert got[-1] == _raw("02:01:01")
        time.sleep(0.6)


def test_our_encoders_write_the_published_bytes():
    """What the backend writes (protocol.py) is the spec's bytes, header included."""
    assert gp.packets(gp.shutter(True)) == [_raw("03:01:01:01")]
    assert gp.packets(gp.shutter(False)) == [_raw("03:01:01:00")]
    assert gp.packets(gp.set_ap(True)) == [_raw("03:17:01:01")]
    assert gp.packets(gp.load_preset_group()) == [_raw("04:3E:02:03:E9")]
    assert gp.packets(gp.keep_alive()) == [_raw("03:5B:01:42")]
    assert gp.packets(gp.setting(gp.SETTING_PHOTO_LENS, gp.LENS_OPTIONS["wide"])) == [_raw("03:7A:01:65")]
    assert gp.packets(gp.setting(gp.SETTING_PHOTO_LENS, gp.LENS_OPTIONS["linear"])) == [_raw("03:7A:01:66")]
    assert gp.packets(gp.register_status(gp.STATUS_ENCODING)) == [_raw("02:53:0A")]


def test_spec_packet_header_rules():
    """ble_2_0.md "Packet Headers": 20-byte packets; start byte bit 7 = 0, bits 6-5 = 00 (5-bit length)
    or 01 (13-bit length); continuation packets 0b1000_CCCC counting from 0."""
    msg = bytes(range(40))  # 40 bytes: needs the 13-bit header and two continuations
    pkts = gp.packets(msg)
    assert all(len(p) <= 20 for p in pkts)
    assert pkts[0][:2] == bytes([0x20, 40])
    assert [p[0] for p in pkts[1:]] == [0x80, 0x81]
    assert b"".join([pkts[0][2:]] + [p[1:] for p in pkts[1:]]) == msg
