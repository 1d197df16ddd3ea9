"""MAVLink 2 message signing, with a per-link policy.

A link with a `SigningConfig` signs everything it sends with the shared 32-byte key and checks
the signature of everything it receives. What it does with *unsigned* frames is the link's
policy: `accept_unsigned=True` lets them through (counted), `False` drops them (counted as
`rejected`). A frame that carries a *wrong* signature (bad key, replayed timestamp) is always
dropped, whatever the policy: pymavlink alone would hand wrongly signed frames to the
allow-unsigned callback too, which would let a forger in on an unsigned-accepting link.

**MAVSDK cannot sign** (MAVSDK 4.1 has no signing code in `cpp/src/mavsdk/core`; docs/references.md P6):
it accepts signed frames without checking them, but its own frames are unsigned. So a link that
MAVSDK uses must have signing off or `accept_unsigned=True`; with `accept_unsigned=False` MAVSDK
still sees telemetry but every command and mission upload times out. `px4_sitl_links` therefore
makes the API link (14540, where MAVSDK connects) accept unsigned and the GCS link (QGC /
MAVProxy, which can sign) reject it.
"""

from __future__ import annotations

import hashlib
import hmac
import time
from dataclasses import dataclass, field
from typing import Any

from mavlink_bridge.mavtypes import MAVLinkCodec

# Signing timestamps count 10 µs units since 2015-01-01 00:00 UTC (MAVLink signing spec).
SIGNING_EPOCH_UNIX_S = 1420070400


class SigningKeyError(ValueError):
    """The signing key given is not 32 bytes (64 hex digits)."""


def parse_key(key: str | bytes) -> bytes:
    """A 32-byte secret key from 64 hex digits (or the raw 32 bytes)."""
    if isinstance(key, (bytes, bytearray)):
        if len(key) != 32:
            raise SigningKeyError(f"signing key must be 32 bytes, got {len(key)}")
        return bytes(key)
    text = key.strip().lower().removeprefix("0x")
    try:
        raw = bytes.fromhex(text)
    except ValueError:
        raise SigningKeyError(
            "signing key must be 64 hex digits (32 bytes); it contains a non-hexadecimal character"
        ) from None
    if len(raw) != 32:
        raise SigningKeyError(f"signing key must be 64 hex digits (32 bytes), got {len(text)} digits")
    return raw


def timestamp_now() -> int:
    """The signing timestamp for the current wall-clock time (10 µs units since 2015)."""
    return int(max(0.0, time.time() - SIGNING_EPOCH_UNIX_S) * 100_000)


@dataclass(frozen=True, slots=True)
class SigningConfig:
    """Signing on one link. `initial_timestamp` None = now (wall clock, read once at open);
    give a number for reproducible bytes in lockstep runs."""

    key: bytes
    sign_outgoing: bool = True
    accept_unsigned: bool = True
    link_id: int = 0
    initial_timestamp: int | None = None
    # Message ids let through unsigned even when accept_unsigned is False (PX4 lets RADIO_STATUS
    # through); empty by default.
    unsigned_allowed_msgids: frozenset[int] = field(default_factory=frozenset)

    def __post_init__(self) -> None:
        object.__setattr__(self, "key", parse_key(self.key))
        if not 0 <= self.link_id <= 255:
            raise SigningKeyError(f"link_id {self.link_id} outside 0..255")


@dataclass
class SigningCounters:
    accepted_signed: int = 0
    accepted_unsigned: int = 0
    rejected_unsigned: int = 0
    rejected_bad_signature: int = 0


# A new stream is accepted if its timestamp is at most one minute behind ours (MAVLink signing
# spec; pymavlink's 6000 * 1000 in 10 µs units).
NEW_STREAM_MAX_AGE = 6_000_000
SIGNATURE_BLOCK_LEN = 13


class ReplayGuard:
    """The vehicle's one replay state for signed frames, shared by all its links.

    MAVLink signing spec (mavlink.io/en/guide/message_signing.html, "Accepting signed packets",
    "Timestamp handling"): reject a packet whose 48-bit signature does not match, or whose timestamp
    is not newer than the last of its logical stream (SystemID, ComponentID, LinkID); update the
    stream's timestamp only after a correctly signed packet. pymavlink 2.4.50's `check_signature`
    records the timestamp *before* it checks the signature, so one keyless frame with timestamp
    2^48-1 locks the real sender out (issue 16 finding 1); and its state is per `MAVLink` object,
    so a frame accepted on one link is accepted again on another (finding 2). `install` replaces the
    check on one parser object (an instance attribute; pymavlink itself is not patched).
    """

    def __init__(self) -> None:
        self.stream_timestamps: dict[tuple[int, int, int], int] = {}

    def install(self, mav: MAVLinkCodec) -> None:
        mav.check_signature = lambda msgbuf, src_system, src_component: self.check(
            mav.signing, msgbuf, src_system, src_component
        )

    def check(self, signing: Any, msgbuf: bytes | bytearray, src_system: int, src_component: int) -> bool:
        """True if `msgbuf` (a whole signed frame) verifies under `signing.secret_key` and is newer
        than its stream; only then are the stream's and the link's timestamps moved."""
        if len(msgbuf) < SIGNATURE_BLOCK_LEN or signing.secret_key is None:
            return False
        expected = hashlib.sha256(bytes(signing.secret_key) + bytes(msgbuf[:-6])).digest()[:6]
        if not hmac.compare_digest(expected, bytes(msgbuf[-6:])):
            return False  # verify first: a forged frame never touches the replay state
        link_id = msgbuf[-SIGNATURE_BLOCK_LEN]
        timestamp = int.from_bytes(bytes(msgbuf[-12:-6]), "little")
        key = (link_id, src_system, src_component)
        last = self.stream_timestamps.get(key)
        if last is not None:
            if timestamp <= last:
                return False  # replay (on this link or any other of the vehicle)
        elif timestamp + NEW_STREAM_MAX_AGE < signing.timestamp:
            return False  # a "new" stream more than a minute old
        self.stream_timestamps[key] = timestamp
        signing.timestamp = max(signing.timestamp, timestamp)
        return True


def apply_signing(
    mav: MAVLinkCodec,
    config: SigningConfig | None,
    counters: SigningCounters,
    guard: ReplayGuard | None = None,
) -> None:
    """Configure a pymavlink `MAVLink` object's signing state for `config` (None = off); signed
    frames are checked by `guard` (the vehicle's shared replay state; a private one if None)."""
    s = mav.signing
    (guard or ReplayGuard()).install(mav)
    if config is None:
        s.secret_key = None
        s.sign_outgoing = False
        s.allow_unsigned_callback = None
        return
    s.secret_key = config.key
    s.sign_outgoing = config.sign_outgoing
    s.link_id = config.link_id
    s.timestamp = timestamp_now() if config.initial_timestamp is None else int(config.initial_timestamp)
    seen_bad = [s.badsig_count]

    def allow_unsigned(mav_: MAVLinkCodec, msgid: int) -> bool:
        # pymavlink calls this for unsigned frames *and* for frames whose signature failed;
        # the badsig counter tells the two apart.
        if mav_.signing.badsig_count != seen_bad[0]:
            seen_bad[0] = mav_.signing.badsig_count
            counters.rejected_bad_signature += 1
            return False
        if config.accept_unsigned or msgid in config.unsigned_allowed_msgids:
            counters.accepted_unsigned += 1
            return True
        counters.rejected_unsigned += 1
        return False

    s.allow_unsigned_callback = allow_unsigned
