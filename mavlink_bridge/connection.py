"""UDP links laid out like PX4 SITL's, each with its own MAVLink encoder.

PX4 SITL (docs/references.md P0; `ROMFS/px4fmu_common/init.d-posix/px4-rc.mavlink`), instance N:

    link   vehicle binds        vehicle first sends to     stream mode
    GCS    UDP 18570 + N        127.0.0.1:14550            normal   (QGC, MAVProxy listen here)
    API    UDP 14580 + N        127.0.0.1:14540 + N        onboard  (MAVSDK udpin://:14540)

The *clients* normally bind (QGC 14550, MAVSDK `udpin://0.0.0.0:14540`), and the vehicle pushes
to those default remotes; clients that connect the other way (`udpout://127.0.0.1:14580`,
pymavlink `udpout:`) are served because every link replies to whatever address a datagram came
from. A link remembers every peer it heard from (for `peer_timeout_s` of app time) and sends to
all of them plus the default remote, always from its one bound socket (never change the source
port: MAVSDK forgets a remote after 10 s of silence, docs/references.md P7.10).

Each link has its own pymavlink `MAVLink` object (MAVLink 2, sysid 1), so sequence numbers are
contiguous per link and per component, signing state is per link, and nothing is forwarded
between links (docs/references.md P0). Sockets are non-blocking; `receive()` returns what has arrived and
never waits, so the app's clock (lockstep `--speed`) drives everything.

Robustness: each UDP datagram is parsed on its own (the parser buffer is reset in between, so a
truncated frame cannot swallow the next good one); garbage, bad CRCs, truncated frames, unknown
message ids and signature rejections are counted in `LinkCounters` and dropped; no exception
escapes `receive()` or `send()`.
"""

from __future__ import annotations

import errno
import socket
from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mavlink

from mavlink_bridge.mavtypes import MAVLinkMessage
from mavlink_bridge.signing import ReplayGuard, SigningConfig, SigningCounters, apply_signing

SYSTEM_ID = 1
AUTOPILOT_COMPONENT_ID: int = mavlink.MAV_COMP_ID_AUTOPILOT1  # 1
CAMERA_COMPONENT_ID: int = mavlink.MAV_COMP_ID_CAMERA  # 100
MAX_DATAGRAM = 65535

Address = tuple[str, int]


@dataclass(frozen=True, slots=True)
class LinkConfig:
    """One UDP link. `remote` = where to push before anyone has spoken (None: only reply).

    `stream_mode` picks PX4's default stream rates: "onboard" (API link) or "normal" (GCS).
    """

    name: str
    bind_host: str = "127.0.0.1"
    bind_port: int = 0
    remote: Address | None = ("127.0.0.1", 14550)
    stream_mode: str = "normal"
    signing: SigningConfig | None = None
    peer_timeout_s: float = 60.0
    max_peers: int = 16

    def __post_init__(self) -> None:
        if self.stream_mode not in ("normal", "onboard"):
            raise ValueError(
                f"link {self.name}: stream_mode {self.stream_mode!r} is not 'normal' or 'onboard'"
            )
        if not 0 <= self.bind_port <= 65535:
            raise ValueError(f"link {self.name}: bind port {self.bind_port} outside 0..65535")


def px4_sitl_links(
    instance: int = 0,
    *,
    gcs_port: int = 14550,
    api_port: int = 14540,
    host: str = "127.0.0.1",
    bind_host: str = "127.0.0.1",
    signing_key: bytes | None = None,
    initial_timestamp: int | None = None,
    gcs_accept_unsigned: bool = False,
    api_accept_unsigned: bool = True,
) -> list[LinkConfig]:
    """PX4 SITL's two links for `instance` (see module docstring).

    With a signing key, both links sign; the GCS link rejects unsigned frames and the API link
    accepts them, because MAVSDK cannot sign (mavlink_bridge.signing).
    """
    gcs_sign = api_sign = None
    if signing_key is not None:
        gcs_sign = SigningConfig(
            signing_key, accept_unsigned=gcs_accept_unsigned, link_id=0, initial_timestamp=initial_timestamp
        )
        api_sign = SigningConfig(
            signing_key, accept_unsigned=api_accept_unsigned, link_id=1, initial_timestamp=initial_timestamp
        )
    return [
        LinkConfig("gcs", bind_host, 18570 + instance, (host, gcs_port), "normal", gcs_sign),
        LinkConfig("api", bind_host, 14580 + instance, (host, api_port + instance), "onboard", api_sign),
    ]


@dataclass
class LinkCounters:
    datagrams_in: int = 0
    frames_in: int = 0
    bad_frames: int = 0
    bad_reasons: Counter[str] = field(default_factory=Counter)
    unknown_msgids: Counter[int] = field(default_factory=Counter)
    messages_in: Counter[str] = field(default_factory=Counter)
    messages_out: Counter[str] = field(default_factory=Counter)
    frames_out: int = 0
    send_errors: int = 0
    encode_errors: int = 0
    peers_refused: int = 0  # datagrams from a new address while the peer table was full
    signing: SigningCounters = field(default_factory=SigningCounters)


def reason_key(reason: str) -> str:
    """A bounded counter key for a pymavlink parse error: its leading words, without the
    numbers (which random input makes unbounded)."""
    if "signature" in reason:
        return "signature rejected"
    words: list[str] = []
    for w in reason.split():
        if any(ch.isdigit() for ch in w) or "'" in w or len(words) == 4:
            break
        words.append(w)
    return " ".join(words) or "unparsable"


class _NullFile:
    def write(self, _data: bytes) -> None:  # pymavlink wants a file; we send ourselves
        pass


class Link:
    """A bound UDP socket, its MAVLink encoder and the peers it has heard from."""

    def __init__(
        self,
        config: LinkConfig,
        tap: Callable[[float, bytes], None] | None = None,
        system_id: int = SYSTEM_ID,
        replay_guard: ReplayGuard | None = None,
        own_component_ids: Iterable[int] = (AUTOPILOT_COMPONENT_ID, CAMERA_COMPONENT_ID),
    ) -> None:
        """`replay_guard`: the vehicle's signing replay state, shared by all its links.
        `own_component_ids`: the components this vehicle sends from; a frame from (system_id, one of
        them) is our own echoed back. A vehicle without its own camera leaves the camera's id out, so a
        companion camera (component 100 on the same system, `survey capture`) is heard."""
        if not 1 <= system_id <= 255:
            raise ValueError(f"link {config.name}: system id {system_id} outside 1..255")
        self.config = config
        self.name = config.name
        self.system_id = system_id
        self.own_component_ids = frozenset(own_component_ids)
        self.counters = LinkCounters()
        self.mav = mavlink.MAVLink(_NullFile(), srcSystem=system_id, srcComponent=AUTOPILOT_COMPONENT_ID)
        self.mav.robust_parsing = True
        apply_signing(self.mav, config.signing, self.counters.signing, replay_guard)
        self._seq: dict[int, int] = {}
        self._peers: dict[Address, float] = {}
        self._signed_peers: set[Address] = set()
        self._tap = tap
        self._now_s = 0.0
        self.sock: socket.socket | None = None

    # --- lifecycle ----------------------------------------------------------------------------
    def open(self) -> None:
        if self.sock is not None:
            return
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            # No SO_REUSEADDR: two vehicles on one port would silently split the traffic.
            sock.bind((self.config.bind_host, self.config.bind_port))
        except OSError as exc:
            sock.close()
            raise OSError(
                exc.errno,
                f"link {self.name}: cannot bind UDP "
                f"{self.config.bind_host}:{self.config.bind_port}: {exc.strerror}",
            ) from exc
        sock.setblocking(False)
        self.sock = sock

    def close(self) -> None:
        if self.sock is not None:
            self.sock.close()
            self.sock = None

    @property
    def local_address(self) -> Address:
        assert self.sock is not None, "link not open"
        addr: tuple[str, int] = self.sock.getsockname()
        return addr

    def peers(self) -> list[Address]:
        return list(self._peers)

    # --- receive ------------------------------------------------------------------------------
    def receive(self, now_s: float, max_datagrams: int = 1000) -> list[tuple[object, Address]]:
        """Parse every datagram waiting (up to `max_datagrams`); return (message, sender)."""
        self._now_s = now_s
        out: list[tuple[object, Address]] = []
        if self.sock is None:
            return out
        for _ in range(max_datagrams):
            try:
                data, addr = self.sock.recvfrom(MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                break
            except ConnectionRefusedError:
                # ICMP port unreachable from an earlier send to a remote nobody listens on.
                continue
            except OSError as exc:
                if exc.errno in (errno.EAGAIN, errno.EWOULDBLOCK):
                    break
                self.counters.send_errors += 1
                break
            self.counters.datagrams_in += 1
            msgs = self._parse_datagram(data)
            if msgs:
                self._remember(addr, now_s, any(getattr(m, "_signed", False) for m in msgs))
            for m in msgs:
                out.append((m, addr))
        self._expire_peers(now_s)
        return out

    def _parse_datagram(self, data: bytes) -> list[object]:
        mav = self.mav
        good: list[object] = []
        try:
            msgs = mav.parse_buffer(data) or []
            leftover = len(mav.buf) - mav.buf_index
        except Exception as exc:  # robust_parsing should prevent this; never let it escape
            msgs, leftover = [], 0
            self._bad(f"parser: {type(exc).__name__}")
        # A datagram carries whole frames: anything left in the parser is a truncated frame.
        mav.buf = bytearray()
        mav.buf_index = 0
        mav.expected_length = mavlink.HEADER_LEN_V1 + 2
        if leftover:
            self._bad("truncated frame")
        for m in msgs:
            t = m.get_type()
            if t == "BAD_DATA":
                reason = str(getattr(m, "reason", ""))
                self._bad(reason_key(reason))
                continue
            if t.startswith("UNKNOWN_"):
                # A well-formed frame of a message this dialect lacks: not bad, just not ours.
                unknown = self.counters.unknown_msgids
                msgid = int(t[8:])
                unknown[msgid if msgid in unknown or len(unknown) < 64 else -1] += 1  # bounded
                continue
            hdr = m.get_header()
            if hdr.srcSystem == self.system_id and hdr.srcComponent in self.own_component_ids:
                # Our own frames echoed back (a forwarding GCS): never act on them.
                self.counters.bad_reasons["own frame echoed"] += 1
                continue
            if hdr.srcSystem == 0:
                self._bad("sysid 0")
                continue
            if getattr(m, "_signed", False):
                self.counters.signing.accepted_signed += 1
            self.counters.frames_in += 1
            self.counters.messages_in[t] += 1
            if self._tap is not None:
                self._tap(self._now_s, bytes(m.get_msgbuf()))
            good.append(m)
        return good

    def _bad(self, reason: str) -> None:
        self.counters.bad_frames += 1
        self.counters.bad_reasons[reason] += 1

    def _remember(self, addr: Address, now_s: float, signed: bool = False) -> None:
        """Keep the partners that were there first (issue 16 #9): with the table full, a new
        unsigned sender's frames are still acted on, but it is not added, so nothing is sent to
        it (no telemetry, no replies) until a place frees; a flood of sockets therefore cannot
        push an established GCS out. A sender that proves the key (a verified signed frame) takes
        the place of the stalest unsigned peer. Silent peers expire after `peer_timeout_s`."""
        if addr in self._peers:
            self._peers[addr] = now_s
            if signed:
                self._signed_peers.add(addr)
            return
        if len(self._peers) >= self.config.max_peers:
            unsigned = [a for a in self._peers if a not in self._signed_peers]
            if not signed or not unsigned:
                self.counters.peers_refused += 1
                return
            del self._peers[min(unsigned, key=self._peers.__getitem__)]
        self._peers[addr] = now_s
        if signed:
            self._signed_peers.add(addr)

    def _expire_peers(self, now_s: float) -> None:
        timeout = self.config.peer_timeout_s
        for addr in [a for a, t in self._peers.items() if now_s - t > timeout]:
            del self._peers[addr]
            self._signed_peers.discard(addr)

    # --- send ---------------------------------------------------------------------------------
    def destinations(self) -> list[Address]:
        dests = list(self._peers)
        if self.config.remote is not None and self.config.remote not in self._peers:
            dests.append(self.config.remote)
        return dests

    def pack(self, msg: MAVLinkMessage, component_id: int = AUTOPILOT_COMPONENT_ID) -> bytes | None:
        """Encode `msg` from `component_id` with this link's seq counter and signing."""
        mav = self.mav
        mav.srcComponent = component_id
        mav.seq = self._seq.get(component_id, 0)
        try:
            buf: bytes = msg.pack(mav)
        except Exception:  # a value that does not fit its field: count, never crash
            self.counters.encode_errors += 1
            self.counters.bad_reasons[f"encode {msg.get_type()}"] += 1
            return None
        finally:
            mav.srcComponent = AUTOPILOT_COMPONENT_ID
        self._seq[component_id] = (mav.seq + 1) % 256
        return buf

    def send(
        self,
        msg: MAVLinkMessage,
        component_id: int = AUTOPILOT_COMPONENT_ID,
        to: Iterable[Address] | None = None,
    ) -> bool:
        buf = self.pack(msg, component_id)
        if buf is None or self.sock is None:
            return False
        self.counters.frames_out += 1
        self.counters.messages_out[msg.get_type()] += 1
        if self._tap is not None:
            self._tap(self._now_s, buf)
        for addr in self.destinations() if to is None else to:
            try:
                self.sock.sendto(buf, addr)
            except (BlockingIOError, InterruptedError, ConnectionRefusedError):
                self.counters.send_errors += 1
            except OSError:
                self.counters.send_errors += 1
        return True
