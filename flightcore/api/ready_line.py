"""The one line a vehicle process prints once its MAVLink links are open (`sitl run`, `flightcore
hil`), and its parser: the format lives here only, so the processes that print it and the tools that
wait for it (the field demo, the test harnesses) cannot drift apart.

    <program>: ready sysid=<N> gcs=<host>:<port>-><host>:<port> api=<host>:<port>-><host>:<port>
    <program>: ready sysid=<N> (no network)

The program name is one or two words (`sitl`, `flightcore hil`). Each link is
`local address -> first remote address`; the local port is the one a ground station
or MAVSDK reaches the vehicle on (it may be an OS-assigned port when the bind port is 0).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

Endpoint = tuple[str, int]

READY_RE = re.compile(
    r"(?<![\w.-])(?P<program>\w[\w.-]*(?: \w[\w.-]*)?): ready sysid=(?P<sysid>\d+)(?: \(no network\)|"
    r" gcs=(?P<gl>[\w.:-]+?):(?P<glp>\d+)->(?P<gr>[\w.:-]+?):(?P<grp>\d+)"
    r" api=(?P<al>[\w.:-]+?):(?P<alp>\d+)->(?P<ar>[\w.:-]+?):(?P<arp>\d+))"
)


@dataclass(frozen=True, slots=True)
class ReadyLine:
    """What the ready line says: the system id and, with a network, both links' endpoints."""

    program: str
    system_id: int
    gcs_local: Endpoint | None = None
    gcs_remote: Endpoint | None = None
    api_local: Endpoint | None = None
    api_remote: Endpoint | None = None

    def __post_init__(self) -> None:
        links = (self.gcs_local, self.gcs_remote, self.api_local, self.api_remote)
        if any(e is None for e in links) and any(e is not None for e in links):
            raise ValueError(f"ready line: give all four link endpoints or none, got {links!r}")

    @property
    def networked(self) -> bool:
        return self.gcs_local is not None

    def format(self) -> str:
        head = f"{self.program}: ready sysid={self.system_id}"
        if (
            self.gcs_local is None
            or self.gcs_remote is None
            or self.api_local is None
            or self.api_remote is None
        ):
            return f"{head} (no network)"
        (gh, gp), (grh, grp), (ah, ap), (arh, arp) = (
            self.gcs_local,
            self.gcs_remote,
            self.api_local,
            self.api_remote,
        )
        return f"{head} gcs={gh}:{gp}->{grh}:{grp} api={ah}:{ap}->{arh}:{arp}"

    def __str__(self) -> str:
        return self.format()


def parse_ready_line(line: str) -> ReadyLine | None:
    """The ready line found in `line` (e.g. one line of a vehicle's output), or None."""
    m = READY_RE.search(line)
    if m is None:
        return None
    sysid = int(m["sysid"])
    if m["gl"] is None:
        return ReadyLine(m["program"], sysid)
    return ReadyLine(
        m["program"],
        sysid,
        (m["gl"], int(m["glp"])),
        (m["gr"], int(m["grp"])),
        (m["al"], int(m["alp"])),
        (m["ar"], int(m["arp"])),
    )
