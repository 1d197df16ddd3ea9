"""`sitl serve --simulator-api` against PX4's simulator API (docs/references.md H), driven by a bare
socket and the stock pymavlink parser (not our client): heartbeat gate, free-run, lockstep one step per actuator
message, wait-forever vs step-timeout, ground truth on request, the armed bit, loopback bind."""

from __future__ import annotations

import socket
import threading
import time

import pytest
from pymavlink.dialects.v20 import common as mavlink

from flightcore.airframe import load_airframe
from flightcore.commander.geo import LocalFrame
from sitl.simulator_server import SimulatedVehicle, SimulatorApiServer

FRAME = LocalFrame(10.42, 37.89, 2450.0)


class RawAutopilot:
    """A PX4-shaped autopilot made of a socket and pymavlink's stock parser."""

    def __init__(self, port: int) -> None:
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=5)
        self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        self.parser = mavlink.MAVLink(None)

    def send(self, msg) -> None:
        self.sock.sendall(msg.pack(self.mav))

    def recv(self, timeout_s: float) -> list:
        self.sock.settimeout(timeout_s)
        try:
            data = self.sock.recv(65536)
        except TimeoutError:
            return []
        return self.parser.parse_buffer(data) or []

    def collect(self, seconds: float) -> list:
        out, end = [], time.monotonic() + seconds
        while time.monotonic() < end:
            out += self.recv(max(0.01, end - time.monotonic()))
        return out

    def reply(self, controls=(0.0, 0.0, 0.0, 0.0), mode=129) -> None:
        self.send(self.mav.hil_actuator_controls_encode(0, list(controls) + [0.0] * 12, mode, 1))

    def close(self) -> None:
        self.sock.close()


@pytest.fixture
def serve():
    servers = []

    def start(**kw):
        vehicle = SimulatedVehicle(
            load_airframe("thesis"), frame=FRAME, seed=1, sensor_noise=kw.pop("sensor_noise", "none")
        )
        srv = SimulatorApiServer(vehicle, port=0, **kw)
        th = threading.Thread(target=srv.serve, daemon=True)
        th.start()
        servers.append((srv, th))
        return srv

    yield start
    for srv, th in servers:
        srv.stop()
        th.join(5)
        srv.close()


def _sensors(msgs):
    return [m for m in msgs if m.get_type() == "HIL_SENSOR"]


def test_binds_loopback_and_waits_for_a_heartbeat(serve):
    srv = serve(free_run=True, speed=1.0)
    assert srv.address[0] == "127.0.0.1"
    ap = RawAutopilot(srv.address[1])
    assert _sensors(ap.collect(0.4)) == []  # nothing before a HEARTBEAT (as jMAVSim)
    ap.send(ap.mav.heartbeat_encode(0, 12, 0, 0, 0))
    free = _sensors(ap.collect(1.0))
    # free-run: ~250 Hz of wall time, 4 ms steps of time_usec
    assert 50 <= len(free) <= 300  # (fewer on a loaded machine: the pace is a ceiling)
    steps = {b.time_usec - a.time_usec for a, b in zip(free, free[1:])}
    assert steps == {4000}
    ap.close()


def test_lockstep_one_step_per_actuator_message_and_wait_forever(serve):
    srv = serve(free_run=False, step_timeout_s=None)
    ap = RawAutopilot(srv.address[1])
    ap.send(ap.mav.heartbeat_encode(0, 12, 0, 0, 0))
    first = _sensors(ap.collect(0.3))
    assert [m.time_usec for m in first] == [0]  # lockstep from the first sample
    assert _sensors(ap.collect(0.5)) == []  # no reply, no step: it waits
    for _ in range(2):  # two messages -> two steps (jMAVSim counts them)
        ap.reply()
    got = _sensors(ap.collect(0.3))
    assert [m.time_usec for m in got] == [4000, 8000]
    assert srv.counters.lockstep_steps == 2 and srv.counters.timeout_steps == 0
    ap.close()


def test_step_timeout_steps_anyway(serve):
    srv = serve(free_run=False, step_timeout_s=0.1)
    ap = RawAutopilot(srv.address[1])
    ap.send(ap.mav.heartbeat_encode(0, 12, 0, 0, 0))
    ap.reply()
    got = _sensors(ap.collect(0.75))
    assert len(got) >= 5  # ~ every 0.1 s of silence (Gazebo-classic: 1 s)
    assert srv.counters.timeout_steps >= 4
    ap.close()


def test_ground_truth_on_request_and_acked(serve):
    srv = serve(free_run=False)
    ap = RawAutopilot(srv.address[1])
    ap.send(ap.mav.heartbeat_encode(0, 12, 0, 0, 0))
    ap.send(ap.mav.command_long_encode(0, 0, 511, 0, 115, 8000, 0, 0, 0, 0, 0))
    msgs = []
    for _ in range(100):
        msgs += ap.collect(0.01)
        ap.reply()
    msgs += ap.collect(0.2)
    acks = [m for m in msgs if m.get_type() == "COMMAND_ACK"]
    assert acks and acks[0].command == 511 and acks[0].result == 0
    truth = [m for m in msgs if m.get_type() == "HIL_STATE_QUATERNION"]
    steps = [m.time_usec for m in _sensors(msgs)]
    assert len(truth) == pytest.approx(len(steps) * 4000 / 8000, abs=2)  # every 8 ms
    q = truth[-1].attitude_quaternion
    assert q == pytest.approx([1, 0, 0, 0], abs=1e-6)  # at rest facing north
    ap.close()


def test_armed_bit_is_honoured(serve):
    srv = serve(free_run=False)
    ap = RawAutopilot(srv.address[1])
    ap.send(ap.mav.heartbeat_encode(0, 12, 0, 0, 0))
    ap.collect(0.2)
    ap.reply((0.9,) * 4, mode=1)  # disarmed: the rotors stay stopped
    ap.collect(0.2)
    assert srv.vehicle.rotor_cmd == (0.0, 0.0, 0.0, 0.0)
    ap.reply((0.9,) * 4, mode=129)
    ap.collect(0.2)
    w = load_airframe("thesis").motor.omega_rad_s(0.9)
    assert srv.vehicle.rotor_cmd == pytest.approx((w,) * 4)
    ap.close()
    time.sleep(0.5)
    assert srv.counters.disconnects == 1
    assert srv.vehicle.rotor_cmd == (0.0, 0.0, 0.0, 0.0)  # the ESCs lost their signal
