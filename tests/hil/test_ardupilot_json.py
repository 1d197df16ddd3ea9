"""`sitl serve --ardupilot-json`: the plant behind ArduPilot's JSON SITL interface, driven by a
test client written from ArduPilot's published layout (libraries/SITL/examples/JSON/readme.md:
little-endian uint16 magic 18458 | uint16 frame_rate | uint32 frame_count | uint16 pwm[16]; 29569
with pwm[32]; the reply a JSON line framed by newlines), not through sitl.ardupilot_json's own
packing."""

from __future__ import annotations

import json
import math
import socket
import struct
import threading

import pytest

from flightcore.airframe import load_airframe
from sitl.ardupilot_json import ArduPilotJsonBackend, ArduPilotJsonServer
from sitl.cli import main as sitl_main

G = 9.81  # the thesis airframe's gravity (Table 3.1)


def servo_packet(count: int, pwm: list[int], rate: int = 1000, channels: int = 16) -> bytes:
    magic = 18458 if channels == 16 else 29569
    pwm = (pwm + [0] * channels)[:channels]
    return struct.pack(f"<HHI{channels}H", magic, rate, count, *pwm)


class Client:
    def __init__(self, addr):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.settimeout(2.0)
        self.addr = addr

    def ask(self, data: bytes, timeout_s: float = 2.0):
        self.sock.settimeout(timeout_s)
        self.sock.sendto(data, self.addr)
        try:
            raw, _ = self.sock.recvfrom(65536)
        except TimeoutError:
            return None
        text = raw.decode("ascii")
        assert text.startswith("\n") and text.endswith("\n")  # framed by newlines
        return json.loads(text)


@pytest.fixture
def server():
    backend = ArduPilotJsonBackend(load_airframe("thesis"), plant="full")
    srv = ArduPilotJsonServer(backend, port=0)
    th = threading.Thread(target=srv.serve, daemon=True)
    th.start()
    yield srv, Client(srv.address)
    srv.stop()
    th.join(5.0)
    srv.close()


def _norm(v):
    return math.sqrt(sum(x * x for x in v))


def test_at_rest_the_reply_has_the_required_fields_in_ardupilot_frames(server):
    _, c = server
    r = c.ask(servo_packet(1, [1000] * 4))
    assert set(r) >= {"timestamp", "imu", "position", "velocity", "quaternion"}
    assert set(r["imu"]) >= {"gyro", "accel_body"}
    assert r["timestamp"] == pytest.approx(0.001)  # one step of 1 / frame_rate
    ax, ay, az = r["imu"]["accel_body"]
    assert (ax, ay) == pytest.approx((0.0, 0.0), abs=1e-6) and az == pytest.approx(-G, rel=1e-6)
    # home facing north: body FRD aligned with NED, the identity quaternion [w, x, y, z]
    assert r["quaternion"] == pytest.approx([1.0, 0.0, 0.0, 0.0], abs=1e-9)
    assert r["position"] == pytest.approx([0.0, 0.0, 0.0], abs=1e-9)


def test_full_throttle_climbs_with_the_thrust_table_3_1_gives(server):
    _, c = server
    r = None
    for k in range(1, 401):  # 0.4 s at 1 kHz, all four motors at PWM 2000
        r = c.ask(servo_packet(k, [2000] * 4))
    assert r["timestamp"] == pytest.approx(0.4)
    # thrust 4 kT w_max^2 (kT 3.13e-5, w_max 385 rad/s at u = 1) on 0.65 kg, straight up
    a_up = 4 * 3.13e-5 * 385.0**2 / 0.65
    assert -r["imu"]["accel_body"][2] == pytest.approx(a_up, rel=0.05)
    assert r["velocity"][2] < -3.0 and r["position"][2] < -0.5  # NED: up is negative
    assert abs(r["velocity"][0]) < 1e-6 and abs(r["velocity"][1]) < 1e-6
    assert _norm(r["quaternion"]) == pytest.approx(1.0, abs=1e-9)


def test_motor_order_is_ardupilot_quad_x(server):
    # motors 1 and 4 (front-right, rear-right) faster: the right side rises -> roll left, negative
    # roll about FRD x, so the gyro's x reads negative
    _, c = server
    r = None
    for k in range(1, 101):
        r = c.ask(servo_packet(k, [1700, 1500, 1500, 1700]))
    assert r["imu"]["gyro"][0] < -0.1
    assert abs(r["imu"]["gyro"][1]) < 0.2 * abs(r["imu"]["gyro"][0])


def test_duplicate_frame_gets_the_same_answer_without_a_step(server):
    srv, c = server
    a = c.ask(servo_packet(7, [2000] * 4))
    b = c.ask(servo_packet(7, [2000] * 4))
    assert a == b
    d = c.ask(servo_packet(9, [2000] * 4))  # frame 8 lost
    assert d["timestamp"] == pytest.approx(0.002)
    k = srv.backend.counters
    assert (k.steps, k.duplicates, k.lost_frames) == (2, 1, 1)


def test_frame_count_going_back_restarts_the_physics(server):
    srv, c = server
    for k in range(100, 300):
        r = c.ask(servo_packet(k, [2000] * 4))
    assert r["position"][2] < -0.05
    r = c.ask(servo_packet(1, [1000] * 4))  # ArduPilot restarted
    assert r["timestamp"] == pytest.approx(0.001)
    assert r["position"] == pytest.approx([0.0, 0.0, 0.0], abs=1e-6)
    assert srv.backend.counters.resets == 1


def test_thirty_two_channels_and_the_frame_rate_set_the_step(server):
    _, c = server
    r = c.ask(servo_packet(1, [1000] * 4, rate=400, channels=32))
    assert r["timestamp"] == pytest.approx(1.0 / 400.0)
    r = c.ask(servo_packet(2, [1000] * 4, rate=1200))
    assert r["timestamp"] == pytest.approx(1.0 / 400.0 + 1.0 / 1200.0)


@pytest.mark.parametrize(
    "packet, reason",
    [
        (b"\x1a\x48", "short"),
        (struct.pack("<HHI16H", 12345, 1000, 1, *([1500] * 16)), "magic"),
        (struct.pack("<HHI16H", 18458, 1000, 1, *([1500] * 16))[:-2], "length"),
        (struct.pack("<HHI16H", 29569, 1000, 1, *([1500] * 16)), "length"),  # 32-channel magic, 16
        (struct.pack("<HHI16H", 18458, 0, 1, *([1500] * 16)), "frame_rate"),
    ],
)
def test_bad_packets_get_no_reply_are_counted_and_serving_goes_on(server, packet, reason):
    srv, c = server
    assert c.ask(packet, timeout_s=0.3) is None
    assert srv.backend.counters.bad_packets == {reason: 1}
    assert srv.backend.last_error
    r = c.ask(servo_packet(1, [1000] * 4))  # the next good packet is answered as the first
    assert r["timestamp"] == pytest.approx(0.001)
    assert srv.backend.counters.steps == 1


def test_undriven_outputs_stop_their_rotors():
    b = ArduPilotJsonBackend(load_airframe("thesis"), plant="full")
    b.handle(servo_packet(1, [0, 0, 0, 0]))
    assert (
        b.plant.state.rotor_speed_rad_s == (0.0, 0.0, 0.0, 0.0) or max(b.plant.state.rotor_speed_rad_s) < 1e-9
    )
    b.handle(servo_packet(2, [1000, 1000, 1000, 1000]))  # driven at PWM min: the idle speed
    assert min(b.plant.state.rotor_speed_rad_s) > 0.0


def test_cli_serves_json_and_says_where(capsys):
    done = {}

    def run():
        done["rc"] = sitl_main(["serve", "--ardupilot-json", "--port", "0", "--duration", "0.002", "--quiet"])

    th = threading.Thread(target=run, daemon=True)
    th.start()
    err = ""
    for _ in range(400):  # it waits for packets; its port is printed first
        err += capsys.readouterr().err
        if "udp:127.0.0.1:" in err or not th.is_alive():
            break
        th.join(0.05)
    assert "ArduPilot JSON on udp:127.0.0.1:" in err, err
    port = int(err.split("udp:127.0.0.1:")[1].split()[0])
    c = Client(("127.0.0.1", port))
    assert c.ask(servo_packet(1, [1000] * 4))["timestamp"] == pytest.approx(0.001)
    assert c.ask(servo_packet(2, [1000] * 4))["timestamp"] == pytest.approx(0.002)
    th.join(5.0)
    assert done.get("rc") == 0


def test_cli_needs_exactly_one_protocol(capsys):
    with pytest.raises(SystemExit) as e:
        sitl_main(["serve", "--ardupilot-json", "--simulator-api"])
    assert e.value.code == 2
    with pytest.raises(SystemExit):
        sitl_main(["serve"])
