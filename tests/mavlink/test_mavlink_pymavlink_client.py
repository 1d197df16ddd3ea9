"""A stock pymavlink `mavutil` ground station against the server (threaded, real-time clock):
it must see a PX4 vehicle (mode names, MAVLink 2 switch), arm, change mode by name, and fetch
parameters - the client quirks P7.1, P7.7, P7.8 and P7.9 of docs/references.md."""

from __future__ import annotations

import time

import pytest
from pymavlink import mavutil

from flightcore.api.parameters import INT32
from flightcore.api.vehicle import FlightMode
from mavlink_bridge.connection import LinkConfig
from mavlink_bridge.params import decode_wire

from .mavlink_harness import realtime_server


def _realtime(links_for_port):
    def listen(port):
        return mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190)

    with realtime_server(links_for_port, listen) as (_, conn, backend, server):
        yield conn, backend, server


@pytest.fixture
def realtime_vehicle():
    yield from _realtime(lambda port: [LinkConfig("gcs", "127.0.0.1", 0, ("127.0.0.1", port), "normal")])


KEY = bytes(range(32))


@pytest.fixture
def signed_vehicle():
    from mavlink_bridge.signing import SigningConfig

    yield from _realtime(
        lambda port: [
            LinkConfig(
                "gcs",
                "127.0.0.1",
                0,
                ("127.0.0.1", port),
                "normal",
                SigningConfig(KEY, accept_unsigned=False),
            )
        ]
    )


def test_mavutil_sees_px4_arms_sets_mode_and_fetches_params(realtime_vehicle):
    conn, backend, server = realtime_vehicle
    hb = conn.wait_heartbeat(timeout=5)
    assert hb is not None and conn.target_system == 1  # target_component stays 0 (broadcast)
    conn.recv_match(type="SYS_STATUS", blocking=True, timeout=3)
    assert conn.WIRE_PROTOCOL_VERSION == "2.0" or conn.mavlink20()
    assert conn.flightmode == "LOITER"
    conn.arducopter_arm()
    ack = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=3)
    assert ack.command == 400 and ack.result == 0 and ack.target_system == 255
    conn.motors_armed_wait()  # from the heartbeat's SAFETY_ARMED bit
    conn.set_mode("TAKEOFF")  # a string: the workaround for MAVProxy's px4_map bug (docs/references.md P7.9)
    ack = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=3)
    assert ack.command == 176 and ack.result == 0
    deadline = time.monotonic() + 3
    while conn.flightmode != "TAKEOFF" and time.monotonic() < deadline:
        conn.recv_match(type="HEARTBEAT", blocking=True, timeout=1)
    assert conn.flightmode == "TAKEOFF" and backend.mode is FlightMode.AUTO_TAKEOFF
    conn.param_fetch_all()
    n = len(backend.parameters)
    deadline = time.monotonic() + 5
    while len(conn.params) < n and time.monotonic() < deadline:
        conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=1)
    assert len(conn.params) == n
    assert conn.params["MPC_XY_CRUISE"] == 5.0
    assert decode_wire(conn.params["CAL_GYRO0_ID"], INT32) == 1311244


def test_mavutil_signing_on_a_reject_unsigned_link(signed_vehicle):
    conn, backend, server = signed_vehicle
    assert conn.wait_heartbeat(timeout=5) is not None  # the vehicle's signed beats are readable
    conn.arducopter_arm()  # unsigned: dropped
    assert conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=1.0) is None
    assert backend.calls == []
    conn.setup_signing(KEY, sign_outgoing=True)
    conn.arducopter_arm()
    ack = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=3)
    assert ack is not None and ack.result == 0 and ack._signed
    sig = server.counters()["links"]["gcs"]["signing"]
    assert sig["rejected_unsigned"] >= 1 and sig["accepted_signed"] >= 1
