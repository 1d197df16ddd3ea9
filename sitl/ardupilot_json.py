"""`sitl serve --ardupilot-json`: the built-in plant behind ArduPilot's JSON SITL interface.

ArduPilot SITL started with `--model JSON:127.0.0.1` is the autopilot; the physics backend (this)
listens on UDP 9002 and answers each servo packet from the address it came from. The protocol, as
ArduPilot documents it (https://github.com/ArduPilot/ardupilot/tree/master/libraries/SITL/examples/JSON,
`libraries/SITL/SIM_JSON.cpp`):

* ArduPilot -> backend, one binary packet per physics step, little-endian:
  `uint16 magic` (18458 with 16 channels, 29569 with 32: `SERVO_32_ENABLE`), `uint16 frame_rate`
  (Hz: the step the physics must take is 1 / frame_rate), `uint32 frame_count`, `uint16 pwm[16]`
  (or `[32]`) in microseconds. Copter motors 1-4 are quad-X front-right CCW, rear-left CCW,
  front-left CW, rear-right CW: PX4's actuator order, so channels 1-4 are the airframe file's
  rotors 0-3 (`flightcore.airframe`).
* backend -> ArduPilot, one line of JSON per step, preceded and followed by a newline:
  `timestamp` (s of physics time), `imu.gyro` (rad/s, body FRD), `imu.accel_body` (specific force,
  m/s^2, body FRD: at rest level (0, 0, -g)), `position` (m, NED from the start), `velocity`
  (m/s, NED), `quaternion` ([w, x, y, z], body FRD -> NED). ArduPilot models GPS, baro and
  compass from these itself, so the backend sends the true state, no sensor noise.

Lockstep is ArduPilot's: it waits for each reply and moves its clock by the timestamps. Per packet:
a new `frame_count` steps the plant by 1 / frame_rate with the packet's motor commands held, then
replies; the same `frame_count` again (ArduPilot re-sends a frame it got no answer for) replies
the last state again without stepping; a smaller one is ArduPilot restarting: the plant goes back
to its start and the clock to 0, as ArduPilot treats a timestamp going back as a physics reset.
Skipped frame counts are counted (`lost_frames`). A packet that is not a servo packet (short,
wrong magic, wrong length for its magic, frame_rate 0) gets no reply and is counted with the
reason (`bad_packets`); the server goes on with the next one.

PWM to motor command: u = (pwm - 1000) / 1000 clamped to [0, 1] (ArduPilot's default
MOT_PWM_MIN/MAX 1000/2000), then the airframe's curve gives the rotor speed, as for PX4's
controls; pwm 0 (an output ArduPilot is not driving) stops that rotor.
"""

from __future__ import annotations

import json
import math
import socket
import struct
import threading
from collections import Counter
from dataclasses import dataclass, field
from typing import Protocol

from flightcore.airframe import PX4_TO_MIXER, Airframe
from flightcore.ports import load_plant_class
from flightcore.rotations import rotation_matrix, world_to_body
from flightcore.types import Vec3, Vec4, VehicleState
from mavlink_bridge.simulator_api import enu_to_ned, flu_to_frd, quaternion_ned_frd

DEFAULT_PORT = 9002
MAGIC_16 = 18458
MAGIC_32 = 29569
_HEADER = struct.Struct("<HHI")
_CHANNELS = {MAGIC_16: 16, MAGIC_32: 32}
PWM_MIN_US = 1000.0
PWM_MAX_US = 2000.0


class ServoPacketError(ValueError):
    """A datagram that is not one of ArduPilot's servo packets (the message says why)."""


@dataclass(frozen=True, slots=True)
class ServoFrame:
    """One decoded servo packet."""

    frame_rate_hz: int
    frame_count: int
    pwm_us: tuple[int, ...]  # 16 or 32 channels


def parse_servo_packet(data: bytes) -> ServoFrame:
    """Decode a servo packet (module docstring); ServoPacketError names what is wrong."""
    if len(data) < _HEADER.size:
        raise ServoPacketError(f"packet of {len(data)} bytes is shorter than the {_HEADER.size}-byte header")
    magic, rate, count = _HEADER.unpack_from(data)
    n = _CHANNELS.get(magic)
    if n is None:
        raise ServoPacketError(
            f"magic {magic} is neither {MAGIC_16} (16 channels) nor {MAGIC_32} (32 channels)"
        )
    want = _HEADER.size + 2 * n
    if len(data) != want:
        raise ServoPacketError(f"magic {magic} means {n} channels, {want} bytes; got {len(data)}")
    if rate == 0:
        raise ServoPacketError("frame_rate 0: no physics step to take")
    return ServoFrame(rate, count, struct.unpack_from(f"<{n}H", data, _HEADER.size))


def motor_commands(pwm_us: tuple[int, ...]) -> tuple[Vec4, tuple[bool, bool, bool, bool]]:
    """Channels 1-4 -> (motor commands u in [0, 1] in PX4 order, whether each is driven)."""
    span = PWM_MAX_US - PWM_MIN_US
    u = [min(max((p - PWM_MIN_US) / span, 0.0), 1.0) for p in pwm_us[:4]]
    driven = tuple(p != 0 for p in pwm_us[:4])
    return (u[0], u[1], u[2], u[3]), (driven[0], driven[1], driven[2], driven[3])


def specific_force_flu(
    state: VehicleState, prev_velocity_m_s: Vec3, dt_s: float, gravity_m_s2: float
) -> Vec3:
    """What an ideal accelerometer reads: R^T (a - g) in body FLU, a from the velocity change over
    the step (ground contact included), g = (0, 0, -gravity) in ENU."""
    v = state.velocity_m_s
    f_world = (
        (v[0] - prev_velocity_m_s[0]) / dt_s,
        (v[1] - prev_velocity_m_s[1]) / dt_s,
        (v[2] - prev_velocity_m_s[2]) / dt_s + gravity_m_s2,
    )
    f = world_to_body(rotation_matrix(*state.euler_rad), f_world)
    return (float(f[0]), float(f[1]), float(f[2]))


def state_reply(t_s: float, state: VehicleState, accel_flu_m_s2: Vec3) -> bytes:
    """The JSON line ArduPilot reads (module docstring), newline before and after."""
    msg = {
        "timestamp": t_s,
        "imu": {
            "gyro": list(flu_to_frd(state.body_rate_rad_s)),
            "accel_body": list(flu_to_frd(accel_flu_m_s2)),
        },
        "position": list(enu_to_ned(state.position_m)),
        "velocity": list(enu_to_ned(state.velocity_m_s)),
        "quaternion": list(quaternion_ned_frd(state.euler_rad)),
    }
    return ("\n" + json.dumps(msg, allow_nan=False) + "\n").encode("ascii")


class _Plant(Protocol):
    state: VehicleState

    def reset(self, state: VehicleState) -> None: ...

    def step(self, omega_cmd_rad_s: Vec4, dt_s: float) -> VehicleState: ...


@dataclass
class JsonCounters:
    packets: int = 0
    steps: int = 0
    duplicates: int = 0
    resets: int = 0
    lost_frames: int = 0
    bad_packets: Counter[str] = field(default_factory=Counter)

    def as_dict(self) -> dict[str, object]:
        d: dict[str, object] = dict(self.__dict__)
        d["bad_packets"] = dict(self.bad_packets)
        return d


class ArduPilotJsonBackend:
    """The physics side, without sockets: one servo packet in, one JSON line (or None) out."""

    def __init__(
        self, airframe: Airframe, *, plant: str = "full", initial_state: VehicleState | None = None
    ) -> None:
        self.airframe = airframe
        self.params = airframe.vehicle_params()
        self.plant: _Plant = load_plant_class(plant)(self.params)
        self.initial_state = initial_state or VehicleState.at_rest((0.0, 0.0, 0.0), math.pi / 2.0)
        self.counters = JsonCounters()
        self.last_error: str | None = None
        self._restart()

    def _restart(self) -> None:
        self.plant.reset(self.initial_state)
        self.t_s = 0.0
        self.frame_count: int | None = None
        self.accel_flu: Vec3 = (0.0, 0.0, self.params.gravity_m_s2)  # at rest
        self.reply = state_reply(0.0, self.plant.state, self.accel_flu)

    def handle(self, data: bytes) -> bytes | None:
        """The reply to one datagram; None (and counted) for a datagram that is not a servo
        packet."""
        c = self.counters
        try:
            frame = parse_servo_packet(data)
        except ServoPacketError as exc:
            c.bad_packets[_reason(exc)] += 1
            self.last_error = str(exc)
            return None
        c.packets += 1
        last = self.frame_count
        if last is not None and frame.frame_count == last:
            c.duplicates += 1  # a re-sent frame: the same answer, no step
            return self.reply
        if last is not None and frame.frame_count < last:
            c.resets += 1  # ArduPilot restarted
            self._restart()
        elif last is not None and frame.frame_count > last + 1:
            c.lost_frames += frame.frame_count - last - 1
        self.frame_count = frame.frame_count
        u, driven = motor_commands(frame.pwm_us)
        w = self.airframe.rotor_speeds_from_commands(u)
        # PX4 order -> mixer order, as rotor_speeds_from_commands does; undriven rotors stop
        w_l = list(w)
        for px4_i, mixer_i in enumerate(PX4_TO_MIXER):
            if not driven[px4_i]:
                w_l[mixer_i] = 0.0
        dt = 1.0 / frame.frame_rate_hz
        v0 = self.plant.state.velocity_m_s
        state = self.plant.step((w_l[0], w_l[1], w_l[2], w_l[3]), dt)
        self.t_s += dt
        c.steps += 1
        self.accel_flu = specific_force_flu(state, v0, dt, self.params.gravity_m_s2)
        self.reply = state_reply(self.t_s, state, self.accel_flu)
        return self.reply


def _reason(exc: ServoPacketError) -> str:
    """A short key for the counters: short, magic, length, frame_rate."""
    msg = str(exc)
    if msg.startswith("packet of"):
        return "short"
    if "neither" in msg:
        return "magic"
    if msg.startswith("frame_rate"):
        return "frame_rate"
    return "length"


class ArduPilotJsonServer:
    """UDP server of one `ArduPilotJsonBackend` on host:port (127.0.0.1:9002 by default)."""

    def __init__(
        self, backend: ArduPilotJsonBackend, *, port: int = DEFAULT_PORT, host: str = "127.0.0.1"
    ) -> None:
        self.backend = backend
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind((host, port))
        except OSError as exc:
            self.sock.close()
            raise OSError(f"cannot listen on udp:{host}:{port}: {exc.strerror or exc}") from None
        self.sock.settimeout(0.2)
        self._stop = threading.Event()

    @property
    def address(self) -> tuple[str, int]:
        host, port = self.sock.getsockname()[:2]
        return str(host), int(port)

    def stop(self) -> None:
        self._stop.set()

    def close(self) -> None:
        self.sock.close()

    def serve(self, duration_s: float = math.inf) -> None:
        """Answer servo packets until `duration_s` simulated seconds have passed or `stop()`."""
        while not self._stop.is_set() and self.backend.t_s < duration_s - 1e-9:
            try:
                data, addr = self.sock.recvfrom(4096)
            except TimeoutError:
                continue
            except OSError:
                if self._stop.is_set():
                    return
                raise
            reply = self.backend.handle(data)
            if reply is not None:
                self.sock.sendto(reply, addr)
