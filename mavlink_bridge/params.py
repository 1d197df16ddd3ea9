"""The MAVLink parameter protocol over the vehicle's parameter store (flightcore.api.parameters).

Wire encoding (docs/references.md P6): PX4 parameters are REAL32 or INT32, and INT32 values travel
*byte-wise*: the int32's four bytes are put in PARAM_VALUE.param_value's float32 as they are
(MAVSDK `ParamValue::Conversion::Bitwise`, MAVProxy `handle_px4_param_value`). `encode_wire` /
`decode_wire` implement that (signalling-NaN patterns do not survive it: `ParamDef` refuses
INT32 ranges that reach them). The store's `ParamType` is numbered as MAV_PARAM_TYPE
(tests/mavlink/test_port_numbers.py checks it against pymavlink).
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from flightcore.api.parameters import INT32, TYPE_NAMES, ParamDef, ParamError, ParamStore
from mavlink_bridge.mavtypes import MAVLinkMessage


def encode_wire(value: float, param_type: int) -> float:
    """The float that goes in PARAM_VALUE/PARAM_SET.param_value (PX4 byte-wise for INT32)."""
    if param_type == INT32:
        wire: float = struct.unpack("<f", struct.pack("<i", int(value)))[0]
        return wire
    return float(value)


def decode_wire(wire_value: float, param_type: int) -> float:
    """Inverse of `encode_wire`; INT32 returns an int. Raises ParamError for a non-float input."""
    if param_type == INT32:
        try:
            as_int: int = struct.unpack("<i", struct.pack("<f", wire_value))[0]
            return as_int
        except (struct.error, OverflowError, TypeError) as exc:
            raise ParamError(f"cannot decode INT32 from {wire_value!r}: {exc}") from exc
    return float(struct.unpack("<f", struct.pack("<f", wire_value))[0])


# --------------------------------------------------------------------------------------------
# The protocol
# --------------------------------------------------------------------------------------------


def _param_id(raw: bytes | str) -> str:
    if isinstance(raw, bytes):
        raw = raw.split(b"\x00", 1)[0].decode("ascii", errors="replace")
    return raw.split("\x00", 1)[0]


@dataclass
class _ListCursor:
    next_index: int = 0


class ParamProtocol:
    """PARAM_REQUEST_LIST (paced), PARAM_REQUEST_READ, PARAM_SET against a ParamStore.

    `send(link, msg)` sends on one link, `broadcast(msg)` on all; `statustext(text, severity)`
    announces refusals. Pacing: at most `rate_per_s` PARAM_VALUEs per second of app time per
    link (token bucket with `burst` tokens), so a list request never floods a UDP socket.
    """

    def __init__(
        self,
        store: ParamStore,
        send: Callable[[Any, MAVLinkMessage], None],
        broadcast: Callable[[MAVLinkMessage], None],
        statustext: Callable[[str, int], None],
        rate_per_s: float = 400.0,
        burst: int = 20,
    ) -> None:
        self.store = store
        self._send = send
        self._broadcast = broadcast
        self._statustext = statustext
        self.rate_per_s = rate_per_s
        self.burst = burst
        self._cursors: dict[object, _ListCursor] = {}
        self._tokens: dict[object, float] = {}
        self._last_s: float | None = None
        self.sets_refused = 0
        store.add_listener(self._announce)

    def _announce(self, name: str, _value: float) -> None:
        try:
            self._broadcast(self.value_message(self.store.definition(name)))
        except Exception:  # announcing must never break the set that triggered it
            pass

    def value_message(self, d: ParamDef) -> mavlink.MAVLink_param_value_message:
        return mavlink.MAVLink_param_value_message(
            d.name.encode("ascii"),
            encode_wire(self.store[d.name], d.type),
            int(d.type),
            len(self.store),
            self.store.index_of(d.name),
        )

    def handle(self, link: object, msg: MAVLinkMessage, src: tuple[int, int]) -> bool:
        """Handle a parameter message; True if it was one."""
        t = msg.get_type()
        if t == "PARAM_REQUEST_LIST":
            # A repeated request restarts the stream (QGC/MAVProxy retry a list that stalls).
            self._cursors[link] = _ListCursor(0)
            self._tokens.setdefault(link, float(self.burst))
            return True
        if t == "PARAM_REQUEST_READ":
            d = self.store.by_index(msg.param_index) if msg.param_index >= 0 else None
            if d is None and msg.param_index < 0:
                name = _param_id(msg.param_id)
                d = self.store.definition(name) if name in self.store else None
            if d is None:
                self._error(
                    link,
                    src,
                    _param_id(msg.param_id),
                    msg.param_index,
                    mavlink.MAV_PARAM_ERROR_DOES_NOT_EXIST,
                )
                return True
            self._send(link, self.value_message(d))
            return True
        if t == "PARAM_SET":
            name = _param_id(msg.param_id)
            if name not in self.store:
                self._error(link, src, name, -1, mavlink.MAV_PARAM_ERROR_DOES_NOT_EXIST)
                self._statustext(f"param set: no parameter {name}", mavlink.MAV_SEVERITY_WARNING)
                self.sets_refused += 1
                return True
            d = self.store.definition(name)
            problem = ""
            if msg.param_type != d.type:
                problem = f"{name} is {TYPE_NAMES[d.type]}, set sent type {msg.param_type}"
                code = mavlink.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE
            else:
                try:
                    value = decode_wire(msg.param_value, d.type)
                    problem = self.store.try_set(name, value)
                except ParamError as exc:
                    problem = str(exc)
                code = mavlink.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE
            if problem:
                # PARAM_ERROR for clients that know it; the PARAM_VALUE with the unchanged value
                # tells older clients (MAVSDK compares value and type) that the set failed.
                self.sets_refused += 1
                self._error(link, src, name, self.store.index_of(name), code)
                self._statustext(f"param: {problem}"[:200], mavlink.MAV_SEVERITY_WARNING)
                # The kept value, on every link (a successful set is announced by _announce).
                self._broadcast(self.value_message(d))
            return True
        return False

    def _error(self, link: object, src: tuple[int, int], name: str, index: int, code: int) -> None:
        self._send(
            link,
            mavlink.MAVLink_param_error_message(
                src[0], src[1], name.encode("ascii", errors="replace")[:16], index, code
            ),
        )

    def poll(self, now_s: float) -> None:
        """Send the next paced PARAM_VALUEs of any list streams in progress."""
        dt = 0.0 if self._last_s is None else max(0.0, now_s - self._last_s)
        self._last_s = now_s
        done = []
        for link, cursor in self._cursors.items():
            tokens = min(float(self.burst), self._tokens.get(link, float(self.burst)) + dt * self.rate_per_s)
            while tokens >= 1.0 and cursor.next_index < len(self.store):
                d = self.store.by_index(cursor.next_index)
                assert d is not None  # next_index < len(self.store)
                self._send(link, self.value_message(d))
                cursor.next_index += 1
                tokens -= 1.0
            self._tokens[link] = tokens
            if cursor.next_index >= len(self.store):
                done.append(link)
        for link in done:
            del self._cursors[link]

    @property
    def streaming(self) -> bool:
        return bool(self._cursors)
