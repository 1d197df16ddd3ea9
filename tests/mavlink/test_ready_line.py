"""The vehicle processes' ready line: one format, printed and parsed by flightcore.api.ready_line."""

import pytest
from hypothesis import given
from hypothesis import strategies as st

from flightcore.api.ready_line import READY_RE, ReadyLine, parse_ready_line

hosts = st.sampled_from(["127.0.0.1", "0.0.0.0", "10.1.2.3", "localhost"])
ports = st.integers(0, 65535)
endpoints = st.tuples(hosts, ports)


@given(
    st.sampled_from(["sitl", "flightcore hil"]),
    st.integers(1, 255),
    endpoints,
    endpoints,
    endpoints,
    endpoints,
)
def test_round_trip(program, sysid, gl, gr, al, ar):
    line = ReadyLine(program, sysid, gl, gr, al, ar)
    assert parse_ready_line(line.format()) == line
    assert parse_ready_line("2026-01-01 stderr: " + line.format() + "\n") == line  # found inside a line


def test_literal_lines():
    line = "sitl: ready sysid=1 gcs=127.0.0.1:18570->127.0.0.1:14550 api=127.0.0.1:14580->127.0.0.1:14540"
    r = parse_ready_line(line)
    assert r == ReadyLine(
        "sitl", 1, ("127.0.0.1", 18570), ("127.0.0.1", 14550), ("127.0.0.1", 14580), ("127.0.0.1", 14540)
    )
    assert r is not None and r.networked and r.format() == line
    offline = parse_ready_line("sitl: ready sysid=3 (no network)")
    assert offline == ReadyLine("sitl", 3) and not offline.networked
    assert READY_RE.search(line) is not None


@pytest.mark.parametrize(
    "line",
    ["", "sitl: starting", "sitl: ready sysid=x (no network)", "sitl: ready sysid=1 gcs=127.0.0.1:18570"],
)
def test_other_lines_are_not_ready_lines(line):
    assert parse_ready_line(line) is None


def test_partial_endpoints_are_refused():
    with pytest.raises(ValueError, match="all four"):
        ReadyLine("sitl", 1, ("127.0.0.1", 1))
