"""Open GoPro BLE messages and packet framing, as documented for HERO9 Black and later
(gopro/OpenGoPro `docs/specs/ble_versions/ble_2_0.md` at 1a37cfd8; docs/references.md G2.1-G2.3).

Characteristics are `b5f9XXXX-aa8d-11e3-9046-0002a5d5c51b` ("GP-XXXX"). A message is split into
packets of at most 20 bytes (the default ATT MTU): the first packet carries a general header
(bit 7 = 0; bits 6-5 = 00: 5-bit length, 01: 13-bit length in two bytes), continuation packets a
one-byte header 0b1000_CCCC (bit 7 = 1, a 4-bit counter). Requests are
`<id> <param len> <param>...` (commands, on GP-0072) or TLV `<setting id> <len> <value>` (settings,
on GP-0074); responses are `<id> <status> <payload>` (status 0 success, 1 error, 2 invalid parameter).
Query responses and status pushes are `<query id> <status> (<status id> <len> <value>)*`.
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime

PACKET_MAX = 20


def gp_uuid(n: int) -> str:
    return f"b5f9{n:04x}-aa8d-11e3-9046-0002a5d5c51b"


WIFI_AP_SSID = gp_uuid(0x0002)
WIFI_AP_PASSWORD = gp_uuid(0x0003)
COMMAND = gp_uuid(0x0072)
COMMAND_RESPONSE = gp_uuid(0x0073)
SETTINGS = gp_uuid(0x0074)
SETTINGS_RESPONSE = gp_uuid(0x0075)
QUERY = gp_uuid(0x0076)
QUERY_RESPONSE = gp_uuid(0x0077)
RESPONSE_OF = {COMMAND: COMMAND_RESPONSE, SETTINGS: SETTINGS_RESPONSE, QUERY: QUERY_RESPONSE}
CHAR_NAMES = {
    COMMAND: "GP-0072",
    COMMAND_RESPONSE: "GP-0073",
    SETTINGS: "GP-0074",
    SETTINGS_RESPONSE: "GP-0075",
    QUERY: "GP-0076",
    QUERY_RESPONSE: "GP-0077",
    WIFI_AP_SSID: "GP-0002",
    WIFI_AP_PASSWORD: "GP-0003",
}

# Command ids (GP-0072)
CMD_SHUTTER = 0x01
CMD_SET_AP = 0x17
CMD_SET_DATE_TIME = 0x0D
CMD_LOAD_PRESET_GROUP = 0x3E
CMD_GET_VERSION = 0x51
# Query ids (GP-0076)
QUERY_GET_STATUS = 0x13
QUERY_REGISTER_STATUS = 0x53
PUSH_STATUS = 0x93
# Setting ids (GP-0074) and options (HERO9)
SETTING_KEEP_ALIVE, KEEP_ALIVE_VALUE = 91, 0x42
SETTING_PHOTO_LENS = 122
LENS_OPTIONS = {"wide": 101, "linear": 102, "narrow": 19, "max-superview": 100}
SETTING_GPS = 83
SETTING_AUTO_POWER_DOWN, APD_NEVER = 59, 0
PRESET_GROUP_PHOTO = 1001
# Status ids
STATUS_BUSY, STATUS_ENCODING = 8, 10
STATUS_SD, STATUS_REMAINING_PHOTOS, STATUS_TOTAL_PHOTOS = 33, 34, 38
STATUS_AP_MODE, STATUS_BATTERY_PCT, STATUS_READY = 69, 70, 82
RESULT_NAMES = {0: "success", 1: "error", 2: "invalid parameter"}
SD_STATUS_NAMES = {0: "OK", 1: "full", 2: "removed", 3: "format error", 4: "busy", 8: "swapped"}


def packets(payload: bytes) -> list[bytes]:
    """Split one message into BLE packets (general header + continuations)."""
    n = len(payload)
    if n < 32:
        head = bytes([n])
    elif n < 8192:
        head = bytes([0x20 | (n >> 8), n & 0xFF])
    else:
        raise ValueError(f"Open GoPro message of {n} bytes is too long")
    out, first = [], head + payload[: PACKET_MAX - len(head)]
    out.append(first)
    rest = payload[PACKET_MAX - len(head) :]
    counter = 0
    while rest:
        out.append(bytes([0x80 | (counter & 0x0F)]) + rest[: PACKET_MAX - 1])
        rest = rest[PACKET_MAX - 1 :]
        counter += 1
    return out


class Reassembler:
    """Packets of one characteristic -> whole messages."""

    def __init__(self) -> None:
        self._buf = bytearray()
        self._need = 0

    def feed(self, packet: bytes) -> bytes | None:
        if not packet:
            return None
        b0 = packet[0]
        if b0 & 0x80:  # continuation
            if not self._need:
                return None  # a stray continuation: drop it
            self._buf += packet[1:]
        else:
            kind = (b0 >> 5) & 0x03
            if kind == 0:
                self._need, body = b0 & 0x1F, packet[1:]
            elif kind == 1:
                self._need, body = ((b0 & 0x1F) << 8) | packet[1], packet[2:]
            else:
                self._need, body = (packet[1] << 8) | packet[2], packet[3:]
            self._buf = bytearray(body)
        if self._need and len(self._buf) >= self._need:
            msg = bytes(self._buf[: self._need])
            self._buf, self._need = bytearray(), 0
            return msg
        return None


def command(cmd_id: int, *params: bytes) -> bytes:
    out = bytearray([cmd_id])
    for p in params:
        out += bytes([len(p)]) + p
    return bytes(out)


def setting(setting_id: int, value: int) -> bytes:
    return bytes([setting_id, 1, value])


def shutter(on: bool = True) -> bytes:
    return command(CMD_SHUTTER, bytes([1 if on else 0]))


def keep_alive() -> bytes:
    return setting(SETTING_KEEP_ALIVE, KEEP_ALIVE_VALUE)


def load_preset_group(group: int = PRESET_GROUP_PHOTO) -> bytes:
    return command(CMD_LOAD_PRESET_GROUP, group.to_bytes(2, "big"))


def set_ap(on: bool) -> bytes:
    return command(CMD_SET_AP, bytes([1 if on else 0]))


def set_date_time(t: datetime) -> bytes:
    """0x0D: year (2 bytes), month, day, hour, minute, second (HERO9: no time zone, 1 s)."""
    return command(
        CMD_SET_DATE_TIME, bytes([t.year >> 8, t.year & 0xFF, t.month, t.day, t.hour, t.minute, t.second])
    )


def register_status(*ids: int) -> bytes:
    return bytes([QUERY_REGISTER_STATUS, *ids])


def get_status(*ids: int) -> bytes:
    return bytes([QUERY_GET_STATUS, *ids])


@dataclass(frozen=True, slots=True)
class Response:
    id: int
    status: int
    payload: bytes

    @property
    def ok(self) -> bool:
        return self.status == 0


def parse_response(msg: bytes) -> Response:
    if len(msg) < 2:
        raise ValueError(f"Open GoPro response too short: {msg.hex(':')}")
    return Response(msg[0], msg[1], msg[2:])


def parse_statuses(payload: bytes) -> dict[int, int]:
    """(id, len, value)* -> {id: value} (values big-endian)."""
    out, i = {}, 0
    while i + 2 <= len(payload):
        sid, n = payload[i], payload[i + 1]
        out[sid] = int.from_bytes(payload[i + 2 : i + 2 + n], "big") if n else 0
        i += 2 + n
    return out


def hexs(data: bytes) -> str:
    return data.hex(":")
