"""Random and mutated UDP datagrams for the SITL robustness test (seeded, so reproducible).

Kinds, drawn in turn:
* random bytes of random length (0..600), sometimes starting with a MAVLink magic byte;
* valid MAVLink 1 / 2 frames, mutated: bytes flipped, truncated, extended, duplicated and glued,
  length byte changed, incompatibility flags set (unknown flags / a signature that is garbage);
* well-formed frames carrying hostile values: NaN/inf parameters, out-of-range sequence numbers
  and counts, unknown parameter names, commands for *another* system (which the vehicle must
  ignore) and requests it must answer or refuse.

Nothing here sends a well-formed command to the vehicle under test that could change its flight
(arm/disarm/mode/land): a correct vehicle keeps flying its mission through all of it.
"""

from __future__ import annotations

import math
import random
import socket
from collections.abc import Iterator

from pymavlink.dialects.v20 import common as mavlink

OTHER_SYSTEM = 42  # commands addressed here must be ignored by system 1


class _Sink:
    def write(self, _b: bytes) -> None:
        pass


def _encoder(rng: random.Random, v1: bool = False) -> mavlink.MAVLink:
    mav = mavlink.MAVLink(
        _Sink(), srcSystem=rng.choice([255, 245, 1, 0, 200]), srcComponent=rng.choice([190, 230, 0, 1, 100])
    )
    if v1:
        mav.WIRE_PROTOCOL_VERSION = "1.0"
        mav.protocol_marker = 0xFE
        mav.mavlink20 = lambda: False  # type: ignore[method-assign]
    return mav


def _hostile_value(rng: random.Random) -> float:
    return rng.choice(
        [
            math.nan,
            math.inf,
            -math.inf,
            1e38,
            -1e38,
            0.0,
            -0.0,
            21196.0,
            rng.uniform(-1e6, 1e6),
            float(rng.randint(-5, 70000)),
        ]
    )


def _seed_messages(rng: random.Random) -> list:
    """Well-formed messages whose values are hostile but that must not change the flight."""
    v = _hostile_value
    name = rng.choice([b"MIS_TAKEOFF_ALT", b"NO_SUCH_PARAM", b"\xff\xfe\x00bad", b"", b"A" * 16]).ljust(
        16, b"\0"
    )[:16]
    return [
        mavlink.MAVLink_heartbeat_message(
            rng.randint(0, 40),
            rng.randint(0, 20),
            rng.randint(0, 255),
            rng.randint(0, 2**32 - 1),
            rng.randint(0, 8),
            3,
        ),
        # Commands for another system: must be ignored, whatever they say.
        mavlink.MAVLink_command_long_message(
            OTHER_SYSTEM,
            1,
            rng.choice([400, 176, 21, 20, 22, 300]),
            0,
            v(rng),
            v(rng),
            v(rng),
            v(rng),
            v(rng),
            v(rng),
            v(rng),
        ),
        mavlink.MAVLink_command_int_message(
            OTHER_SYSTEM,
            1,
            rng.randint(0, 20),
            rng.choice([192, 176]),
            0,
            0,
            v(rng),
            v(rng),
            v(rng),
            v(rng),
            rng.randint(-(2**31), 2**31 - 1),
            rng.randint(-(2**31), 2**31 - 1),
            v(rng),
        ),
        # Requests the vehicle must answer or refuse without harm.
        mavlink.MAVLink_command_long_message(
            1,
            rng.choice([0, 1, 100]),
            rng.choice([512, 511, 520, 519, 521, 9999]),
            0,
            v(rng),
            v(rng),
            v(rng),
            v(rng),
            v(rng),
            v(rng),
            v(rng),
        ),
        mavlink.MAVLink_param_request_read_message(1, 1, name, rng.randint(-32768, 32767)),
        mavlink.MAVLink_param_set_message(OTHER_SYSTEM, 1, name, v(rng), rng.randint(0, 12)),
        mavlink.MAVLink_mission_request_list_message(1, 1, rng.randint(0, 255)),
        mavlink.MAVLink_mission_request_int_message(1, 1, rng.randint(0, 65535), rng.randint(0, 255)),
        mavlink.MAVLink_mission_ack_message(1, 1, rng.randint(0, 255), rng.randint(0, 255)),
        mavlink.MAVLink_mission_item_int_message(
            1,
            1,
            rng.randint(0, 65535),
            rng.randint(0, 255),
            rng.randint(0, 65535),
            0,
            1,
            v(rng),
            v(rng),
            v(rng),
            v(rng),
            rng.randint(-(2**31), 2**31 - 1),
            rng.randint(-(2**31), 2**31 - 1),
            v(rng),
            rng.randint(0, 255),
        ),
        mavlink.MAVLink_mission_count_message(OTHER_SYSTEM, 1, rng.randint(0, 65535), 0),
        mavlink.MAVLink_set_position_target_local_ned_message(
            0, OTHER_SYSTEM, 1, rng.randint(0, 255), rng.randint(0, 65535), *(v(rng) for _ in range(11))
        ),
        mavlink.MAVLink_request_data_stream_message(1, 1, rng.randint(0, 255), rng.randint(0, 65535), 1),
        mavlink.MAVLink_ping_message(rng.randint(0, 2**63), rng.randint(0, 2**32 - 1), 0, 0),
        mavlink.MAVLink_file_transfer_protocol_message(0, 1, 1, list(rng.randbytes(251))),
    ]


def _mutate(frame: bytes, rng: random.Random) -> bytes:
    b = bytearray(frame)
    op = rng.randrange(8)
    if op == 0 and b:  # flip 1..4 random bytes
        for _ in range(rng.randint(1, 4)):
            b[rng.randrange(len(b))] ^= 1 << rng.randrange(8)
    elif op == 1 and len(b) > 1:  # truncate
        del b[rng.randrange(1, len(b)) :]
    elif op == 2:  # trailing garbage
        b += rng.randbytes(rng.randint(1, 40))
    elif op == 3:  # two frames glued, the first one damaged
        b = bytearray(b[: max(1, len(b) // 2)]) + bytearray(frame)
    elif op == 4 and len(b) > 1:  # wrong length byte
        b[1] = rng.randrange(256)
    elif op == 5 and len(b) > 2 and b[0] == 0xFD:  # incompat flags: "signed" without a signature
        b[2] = rng.choice([0x01, 0x02, 0xFF])
    elif op == 6:  # many copies (a flood in one datagram)
        b = bytearray(frame * rng.randint(2, 20))
    else:  # zero the CRC
        if len(b) >= 2:
            b[-2:] = b"\0\0"
    return bytes(b)


def frame_pool(size: int, rng: random.Random) -> list[bytes]:
    """`size` well-formed frames with hostile values (MAVLink 1 and 2, many sender ids)."""
    pool: list[bytes] = []
    while len(pool) < size:
        mav = _encoder(rng, v1=rng.random() < 0.3)
        for msg in _seed_messages(rng):
            try:
                pool.append(msg.pack(mav))
            except Exception:  # a value pymavlink refuses to pack (e.g. out of its field range)
                continue
    return pool[:size]


def datagrams(n: int, seed: int = 0) -> Iterator[bytes]:
    """`n` datagrams: random, mutated valid frames, and well-formed hostile frames, in turn."""
    rng = random.Random(seed)
    pool = frame_pool(min(n, 3000), rng)
    for i in range(n):
        kind = i % 3
        if kind == 0:
            data = rng.randbytes(rng.choice([0, 1, 2, 5, 11, 12, 20, 64, 280, 600]))
            if data and rng.random() < 0.5:
                data = bytes([rng.choice([0xFE, 0xFD])]) + data[1:]
            yield data
        elif kind == 1:
            yield _mutate(rng.choice(pool), rng)
        else:
            yield rng.choice(pool)


def blast(ports: list[int], n: int, seed: int = 0, host: str = "127.0.0.1") -> int:
    """Send `n` datagrams round-robin to `ports`; return how many were sent."""
    sent = 0
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 1 << 20)
        for i, data in enumerate(datagrams(n, seed)):
            try:
                s.sendto(data, (host, ports[i % len(ports)]))
                sent += 1
            except OSError:  # e.g. a 0-byte datagram refused on some stacks, or ECONNREFUSED
                pass
    return sent
