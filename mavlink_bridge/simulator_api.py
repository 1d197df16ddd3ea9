"""PX4's simulator MAVLink API (HIL): the message mapping and the TCP transport, both sides.

The contract (docs/references.md H, from PX4 `SimulatorMavlink.cpp`, jMAVSim and Gazebo-classic):
the **simulator is the TCP server** (127.0.0.1:4560 + instance), the **autopilot the client**
(connect with retry, TCP_NODELAY). The simulator sends HIL_SENSOR (250 Hz), HIL_GPS and, on
request (MAV_CMD_SET_MESSAGE_INTERVAL 511 for msg 115), HIL_STATE_QUATERNION; the autopilot sends
one HEARTBEAT (autopilot 12 = PX4) and exactly one HIL_ACTUATOR_CONTROLS per HIL_SENSOR.

This module translates MAVLink numbers and frames to flightcore's at the boundary, so the flight
core never sees MAVLink (frames in flightcore: world ENU, body FLU; on the wire: NED, FRD):

    HIL_SENSOR   acc (m/s^2 specific force, FRD), gyro (rad/s FRD), mag (gauss FRD),
                 abs_pressure (hPa: x100 -> Pa, as PX4), temperature (degC),
                 fields_updated: a group is used only when all its bits are set (PX4's
                 `SensorSource`: ACCEL 0b111, GYRO 0b111000, MAG 0b111000000, BARO bits 9, 11, 12);
                 bit 31 = simulator reset. Decoded as it came (`SimulatorSensors`); the flight
                 core converts it (flightcore.estimation.samples.from_hil_sensor)
    HIL_GPS      lat/lon degE7, alt mm (MSL), eph/epv cm (PX4 reads them x1e-2 as metres),
                 vn/ve/vd/vel cm/s, cog cdeg (65535 unknown), fix_type, satellites
    HIL_STATE_QUATERNION  attitude w,x,y,z body FRD -> NED; rates rad/s FRD; lat/lon degE7,
                 alt mm; vx/vy/vz cm/s NED; xacc..zacc mG
    HIL_ACTUATOR_CONTROLS controls[0..3] in [0, 1], PX4 quad-X order; mode 129 armed / 1
                 disarmed (MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | SAFETY_ARMED); flags bit 0 lockstep

Transport: `SimulatorConnection` (one TCP stream, MAVLink 2 framing, a pymavlink parser that
survives garbage and counts it), `connect_simulator` (the autopilot side, with retry) and
`SimulatorListener` (the simulator side, 127.0.0.1 only). `SimulatorClient` is the autopilot's
port as `flightcore.hil` drives it: decoded, flightcore-typed events in, actuator commands out.
"""

from __future__ import annotations

import math
import select
import socket
import time
from collections.abc import Sequence
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from flightcore.commander.geo import LocalFrame
from flightcore.estimation.samples import GpsSample
from flightcore.hil import ActuatorCommand, SimulatorGps, SimulatorSensors, SimulatorTruth
from flightcore.types import Vec3
from mavlink_bridge.mavtypes import MAVLinkCodec, MAVLinkMessage

M = mavlink
DEFAULT_PORT = 4560
SIMULATOR_SYSTEM_ID, SIMULATOR_COMPONENT_ID = 1, 51  # jMAVSim's compid; Gazebo uses 200
AUTOPILOT_SYSTEM_ID, AUTOPILOT_COMPONENT_ID = 1, 1

# HIL_SENSOR_UPDATED_FLAGS and PX4's groups (SimulatorMavlink.hpp SensorSource)
ACCEL_BITS = 0b111
GYRO_BITS = 0b111 << 3
MAG_BITS = 0b111 << 6
BARO_BITS = (1 << 9) | (1 << 11) | (1 << 12)  # abs_pressure, pressure_alt, temperature
DIFF_PRESS_BITS = 1 << 10
RESET_BIT: int = M.HIL_SENSOR_UPDATED_RESET  # 1 << 31
ALL_SENSOR_BITS = ACCEL_BITS | GYRO_BITS | MAG_BITS | BARO_BITS  # 0x1BFF, what jMAVSim sends

MODE_CUSTOM: int = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED  # 1
MODE_ARMED: int = M.MAV_MODE_FLAG_SAFETY_ARMED  # 128
FLAG_LOCKSTEP: int = M.HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP  # 1
HIL_STATE_QUATERNION_ID: int = M.MAVLINK_MSG_ID_HIL_STATE_QUATERNION  # 115
GROUND_TRUTH_INTERVAL_US = 5000  # what PX4 requests
_G_MG = 9.80665 / 1000.0  # m/s^2 per mG
_I16 = 32767


# ------------------------------------------------------------------------------------------------
# Frames: FLU <-> FRD (body), ENU <-> NED (world)
# ------------------------------------------------------------------------------------------------
def flu_to_frd(v: Vec3) -> Vec3:
    return (v[0], -v[1], -v[2])


frd_to_flu = flu_to_frd  # its own inverse


def enu_to_ned(v: Vec3) -> Vec3:
    return (v[1], v[0], -v[2])


ned_to_enu = enu_to_ned


def _matrix_to_quaternion(r: Sequence[Sequence[float]]) -> tuple[float, float, float, float]:
    """Rotation matrix (rows) -> unit quaternion (w, x, y, z), Shepperd's method."""
    tr = r[0][0] + r[1][1] + r[2][2]
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = (0.25 * s, (r[2][1] - r[1][2]) / s, (r[0][2] - r[2][0]) / s, (r[1][0] - r[0][1]) / s)
    elif r[0][0] > r[1][1] and r[0][0] > r[2][2]:
        s = 2.0 * math.sqrt(1.0 + r[0][0] - r[1][1] - r[2][2])
        q = ((r[2][1] - r[1][2]) / s, 0.25 * s, (r[0][1] + r[1][0]) / s, (r[0][2] + r[2][0]) / s)
    elif r[1][1] > r[2][2]:
        s = 2.0 * math.sqrt(1.0 + r[1][1] - r[0][0] - r[2][2])
        q = ((r[0][2] - r[2][0]) / s, (r[0][1] + r[1][0]) / s, 0.25 * s, (r[1][2] + r[2][1]) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + r[2][2] - r[0][0] - r[1][1])
        q = ((r[1][0] - r[0][1]) / s, (r[0][2] + r[2][0]) / s, (r[1][2] + r[2][1]) / s, 0.25 * s)
    if q[0] < 0.0:
        q = (-q[0], -q[1], -q[2], -q[3])
    return q


def _quaternion_to_matrix(q: Sequence[float]) -> tuple[Vec3, Vec3, Vec3]:
    w, x, y, z = q
    n = math.sqrt(w * w + x * x + y * y + z * z) or 1.0
    w, x, y, z = w / n, x / n, y / n, z / n
    return (
        (1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
        (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
        (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)),
    )


def quaternion_ned_frd(euler_enu_flu_rad: Vec3) -> tuple[float, float, float, float]:
    """Attitude quaternion body FRD -> NED (HIL_STATE_QUATERNION) from our ZYX Euler angles
    (body FLU -> ENU, eq. 3.1): R_ned_frd = P R Q with P = ENU->NED, Q = FRD->FLU."""
    from flightcore.rotations import rotation_matrix

    r = rotation_matrix(*euler_enu_flu_rad)
    # P swaps the first two rows and negates the third; Q negates the 2nd and 3rd columns
    rows = (r[1], r[0], tuple(-c for c in r[2]))
    return _matrix_to_quaternion(tuple((row[0], -row[1], -row[2]) for row in rows))


def euler_enu_flu(q_ned_frd: Sequence[float]) -> Vec3:
    """Inverse of `quaternion_ned_frd`: our ZYX Euler angles (phi, theta, psi)."""
    a = _quaternion_to_matrix(q_ned_frd)
    rows = (a[1], a[0], tuple(-c for c in a[2]))
    r = tuple((row[0], -row[1], -row[2]) for row in rows)
    phi = math.atan2(r[2][1], r[2][2])
    theta = -math.asin(max(-1.0, min(1.0, r[2][0])))
    psi = math.atan2(r[1][0], r[0][0])
    return (phi, theta, psi)


# ------------------------------------------------------------------------------------------------
# Encoding (the simulator's side) and decoding (the autopilot's side)
# ------------------------------------------------------------------------------------------------
def hil_sensor(
    mav: MAVLinkCodec,
    time_us: int,
    accel_flu: Vec3,
    gyro_flu: Vec3,
    mag_flu: Vec3,
    pressure_pa: float,
    pressure_alt_m: float,
    temperature_c: float,
    fields_updated: int,
) -> MAVLinkMessage:
    a, g, m = flu_to_frd(accel_flu), flu_to_frd(gyro_flu), flu_to_frd(mag_flu)
    return mav.hil_sensor_encode(
        int(time_us),
        a[0],
        a[1],
        a[2],
        g[0],
        g[1],
        g[2],
        m[0],
        m[1],
        m[2],
        pressure_pa / 100.0,
        0.0,
        pressure_alt_m,
        temperature_c,
        int(fields_updated),
        0,
    )


def decode_hil_sensor(msg: MAVLinkMessage) -> SimulatorSensors:
    """HIL_SENSOR as it came (FRD, hPa; flightcore.estimation.samples.from_hil_sensor converts
    and applies the fields_updated groups)."""
    return SimulatorSensors(
        int(msg.time_usec),
        int(msg.fields_updated),
        (msg.xacc, msg.yacc, msg.zacc),
        (msg.xgyro, msg.ygyro, msg.zgyro),
        (msg.xmag, msg.ymag, msg.zmag),
        float(msg.abs_pressure),
        float(msg.pressure_alt),
        float(msg.temperature),
        int(getattr(msg, "id", 0)),
    )


def hil_gps(mav: MAVLinkCodec, time_us: int, g: GpsSample) -> MAVLinkMessage:
    vn, ve, vd = g.velocity_ned_m_s
    ground = math.hypot(vn, ve)
    cog = 65535 if ground < 0.1 else int(round(math.degrees(math.atan2(ve, vn)) % 360.0 * 100.0)) % 36000

    def cm_s(v: float) -> int:
        return max(-_I16, min(_I16, int(round(v * 100.0))))

    return mav.hil_gps_encode(
        int(time_us),
        int(g.fix_type),
        int(round(g.lat_deg * 1e7)),
        int(round(g.lon_deg * 1e7)),
        int(round(g.alt_amsl_m * 1000.0)),
        min(65535, int(round(g.eph_m * 100.0))),
        min(65535, int(round(g.epv_m * 100.0))),
        min(65535, int(round(ground * 100.0))),
        cm_s(vn),
        cm_s(ve),
        cm_s(vd),
        cog,
        int(g.satellites),
        0,
        0,
    )


def decode_hil_gps(msg: MAVLinkMessage) -> SimulatorGps:
    """HIL_GPS as it came (degE7, mm, cm, cm/s; flightcore.estimation.samples.gps_from_hil
    converts it with the autopilot's clock)."""
    return SimulatorGps(
        int(msg.time_usec),
        int(msg.lat),
        int(msg.lon),
        int(msg.alt),
        int(msg.eph),
        int(msg.epv),
        int(msg.vn),
        int(msg.ve),
        int(msg.vd),
        int(msg.fix_type),
        int(msg.satellites_visible),
    )


def hil_state_quaternion(
    mav: MAVLinkCodec,
    time_us: int,
    frame: LocalFrame,
    position_enu_m: Vec3,
    velocity_enu_m_s: Vec3,
    euler_rad: Vec3,
    body_rate_flu_rad_s: Vec3,
    accel_flu_m_s2: Vec3 = (0.0, 0.0, 0.0),
) -> MAVLinkMessage:
    lat, lon, alt = frame.to_geodetic(position_enu_m)
    vn, ve, vd = enu_to_ned(velocity_enu_m_s)
    p, q, r = flu_to_frd(body_rate_flu_rad_s)
    ax, ay, az = flu_to_frd(accel_flu_m_s2)

    def i16(v: float) -> int:
        return max(-_I16, min(_I16, int(round(v))))

    return mav.hil_state_quaternion_encode(
        int(time_us),
        quaternion_ned_frd(euler_rad),
        p,
        q,
        r,
        int(round(lat * 1e7)),
        int(round(lon * 1e7)),
        int(round(alt * 1000.0)),
        i16(vn * 100),
        i16(ve * 100),
        i16(vd * 100),
        0,
        0,
        i16(ax / _G_MG),
        i16(ay / _G_MG),
        i16(az / _G_MG),
    )


def decode_hil_state_quaternion(msg: MAVLinkMessage, frame: LocalFrame) -> SimulatorTruth:
    pos = frame.to_local(msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3)
    return SimulatorTruth(
        int(msg.time_usec),
        pos,
        ned_to_enu((msg.vx * 0.01, msg.vy * 0.01, msg.vz * 0.01)),
        euler_enu_flu(tuple(msg.attitude_quaternion)),
        frd_to_flu((msg.rollspeed, msg.pitchspeed, msg.yawspeed)),
    )


def hil_actuator_controls(mav: MAVLinkCodec, cmd: ActuatorCommand) -> MAVLinkMessage:
    controls = [0.0] * 16
    if cmd.armed:  # PX4: controls are 0 when disarmed
        for i, u in enumerate(cmd.controls[:16]):
            controls[i] = min(max(float(u), 0.0), 1.0) if math.isfinite(u) else 0.0
    mode = MODE_CUSTOM | (MODE_ARMED if cmd.armed else 0)
    return mav.hil_actuator_controls_encode(
        int(cmd.time_us), controls, mode, FLAG_LOCKSTEP if cmd.lockstep else 0
    )


def decode_hil_actuator_controls(msg: MAVLinkMessage) -> ActuatorCommand:
    c4 = msg.controls
    return ActuatorCommand(
        int(msg.time_usec),
        (float(c4[0]), float(c4[1]), float(c4[2]), float(c4[3])),
        bool(msg.mode & MODE_ARMED),
        bool(msg.flags & FLAG_LOCKSTEP),
    )


def autopilot_heartbeat(mav: MAVLinkCodec, armed: bool) -> MAVLinkMessage:
    """The one HEARTBEAT PX4 sends on this link: type 0, autopilot PX4, base_mode 128 if armed."""
    return mav.heartbeat_encode(M.MAV_TYPE_GENERIC, M.MAV_AUTOPILOT_PX4, MODE_ARMED if armed else 0, 0, 0)


def request_ground_truth(mav: MAVLinkCodec, interval_us: int = GROUND_TRUTH_INTERVAL_US) -> MAVLinkMessage:
    return mav.command_long_encode(
        0,
        0,
        M.MAV_CMD_SET_MESSAGE_INTERVAL,
        0,
        float(HIL_STATE_QUATERNION_ID),
        float(interval_us),
        0,
        0,
        0,
        0,
        0,
    )


# ------------------------------------------------------------------------------------------------
# Transport
# ------------------------------------------------------------------------------------------------
class SimulatorLinkError(ConnectionError):
    """The simulator link is closed or cannot be opened."""


class SimulatorConnection:
    """One TCP stream carrying MAVLink 2. `receive` never blocks longer than its timeout and
    never raises on bad bytes (they are counted in `bad_frames`); `closed` after EOF/error."""

    def __init__(self, sock: socket.socket, system_id: int, component_id: int) -> None:
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        sock.setblocking(False)
        self.sock = sock
        self.mav = M.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self.mav.robust_parsing = True
        self.closed = False
        self.bad_frames = 0
        self.sent = 0
        self.received = 0

    def send(self, msg: MAVLinkMessage) -> None:
        if self.closed:
            raise SimulatorLinkError("simulator link is closed")
        data = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        try:
            self.sock.setblocking(True)
            self.sock.settimeout(5.0)
            self.sock.sendall(data)
        except OSError as exc:
            self.close()
            raise SimulatorLinkError(f"simulator link lost while sending: {exc}") from None
        finally:
            if not self.closed:
                self.sock.setblocking(False)
        self.sent += 1

    def receive(self, timeout_s: float = 0.0) -> list[MAVLinkMessage]:
        """Messages that arrived (waits up to timeout_s for the first bytes)."""
        if self.closed:
            return []
        if timeout_s > 0.0:
            ready, _, _ = select.select([self.sock], [], [], timeout_s)
            if not ready:
                return []
        out = []
        while True:
            try:
                data = self.sock.recv(65536)
            except BlockingIOError:
                break
            except OSError:
                self.close()
                break
            if not data:
                self.close()
                break
            try:
                msgs = self.mav.parse_buffer(data) or []
            except M.MAVError:
                self.bad_frames += 1
                msgs = []
            for m in msgs:
                if m.get_type() == "BAD_DATA":
                    self.bad_frames += 1
                else:
                    out.append(m)
            if len(data) < 65536:
                break
        self.received += len(out)
        return out

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            try:
                self.sock.close()
            except OSError:
                pass


def connect_simulator(
    host: str,
    port: int = DEFAULT_PORT,
    timeout_s: float = 30.0,
    retry_interval_s: float = 0.05,
    system_id: int = AUTOPILOT_SYSTEM_ID,
    component_id: int = AUTOPILOT_COMPONENT_ID,
) -> SimulatorConnection:
    """The autopilot's side: connect, retrying until accepted (PX4 retries every 500 us; we
    wait retry_interval_s), for at most timeout_s."""
    deadline = time.monotonic() + timeout_s
    last: Exception | None = None
    while True:
        s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        try:
            s.settimeout(max(0.05, min(1.0, deadline - time.monotonic())))
            s.connect((host, port))
            return SimulatorConnection(s, system_id, component_id)
        except OSError as exc:
            last = exc
            s.close()
        if time.monotonic() >= deadline:
            raise SimulatorLinkError(
                f"no simulator accepted a connection on tcp:{host}:{port} within {timeout_s:g} s ({last})"
            )
        time.sleep(retry_interval_s)


class SimulatorListener:
    """The simulator's side: bind host:port (127.0.0.1 by default, never the wildcard unless
    asked) and accept autopilots one at a time."""

    def __init__(self, port: int = DEFAULT_PORT, host: str = "127.0.0.1") -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self.sock.bind((host, port))
        except OSError as exc:
            self.sock.close()
            raise SimulatorLinkError(
                f"cannot listen on tcp:{host}:{port}: {exc.strerror or exc} (is another simulator running?)"
            ) from None
        self.sock.listen(1)
        self.address = self.sock.getsockname()

    def accept(self, timeout_s: float | None = None) -> SimulatorConnection | None:
        ready, _, _ = select.select([self.sock], [], [], timeout_s)
        if not ready:
            return None
        conn, _ = self.sock.accept()
        return SimulatorConnection(conn, SIMULATOR_SYSTEM_ID, SIMULATOR_COMPONENT_ID)

    def close(self) -> None:
        self.sock.close()


# ------------------------------------------------------------------------------------------------
# The autopilot's port (flightcore.hil.SimulatorPort)
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class SimulatorAddress:
    host: str
    port: int

    @classmethod
    def parse(cls, url: str) -> SimulatorAddress:
        """tcp:HOST:PORT (or tcp:HOST, port 4560)."""
        scheme, _, rest = url.partition(":")
        if scheme != "tcp" or not rest:
            raise ValueError(f"--connect {url!r}: expected tcp:HOST:PORT (the PX4 simulator API is TCP)")
        host, _, port = rest.rpartition(":") if rest.count(":") else (rest, "", str(DEFAULT_PORT))
        try:
            p = int(port)
        except ValueError:
            raise ValueError(f"--connect {url!r}: port {port!r} is not a number") from None
        if not 0 < p < 65536:
            raise ValueError(f"--connect {url!r}: port {p} outside 1..65535")
        return cls(host or "127.0.0.1", p)


class SimulatorClient:
    """flightcore.hil.SimulatorPort over TCP: connect/reconnect, HEARTBEAT and the ground-truth
    request on every (re)connection, decoded events in, HIL_ACTUATOR_CONTROLS out."""

    def __init__(
        self, url: str, frame: LocalFrame, ground_truth: bool = True, connect_timeout_s: float = 30.0
    ) -> None:
        self.address = SimulatorAddress.parse(url)
        self.frame = frame
        self.ground_truth = ground_truth
        self.connect_timeout_s = connect_timeout_s
        self.conn: SimulatorConnection | None = None
        self.connections = 0
        self._bad_before = 0
        self.ignored: dict[str, int] = {}

    @property
    def connected(self) -> bool:
        return self.conn is not None and not self.conn.closed

    @property
    def bad_frames(self) -> int:
        return self._bad_before + (self.conn.bad_frames if self.conn else 0)

    def connect(self, timeout_s: float | None = None, armed: bool = False) -> None:
        if self.conn is not None:
            self._bad_before += self.conn.bad_frames
            self.conn.close()
        self.conn = connect_simulator(
            self.address.host, self.address.port, self.connect_timeout_s if timeout_s is None else timeout_s
        )
        self.connections += 1
        # the interval request first: a simulator starts on the HEARTBEAT (TCP keeps the order),
        # so the ground truth's schedule never depends on when the request happens to be read
        if self.ground_truth:
            self.conn.send(request_ground_truth(self.conn.mav))
        self.conn.send(autopilot_heartbeat(self.conn.mav, armed))

    def receive(self, timeout_s: float) -> list[SimulatorSensors | SimulatorGps | SimulatorTruth]:
        """SimulatorSensors / SimulatorGps / SimulatorTruth events, in arrival order."""
        if self.conn is None:
            return []
        out: list[SimulatorSensors | SimulatorGps | SimulatorTruth] = []
        for m in self.conn.receive(timeout_s):
            t = m.get_type()
            if t == "HIL_SENSOR":
                out.append(decode_hil_sensor(m))
            elif t == "HIL_GPS":
                out.append(decode_hil_gps(m))
            elif t == "HIL_STATE_QUATERNION":
                out.append(decode_hil_state_quaternion(m, self.frame))
            else:
                self.ignored[t] = self.ignored.get(t, 0) + 1
        return out

    def send(self, cmd: ActuatorCommand) -> None:
        if self.conn is None:
            raise SimulatorLinkError("not connected")
        self.conn.send(hil_actuator_controls(self.conn.mav, cmd))

    def close(self) -> None:
        if self.conn is not None:
            self.conn.close()


def sensor_fields(imu: bool, mag: bool, baro: bool) -> int:
    """fields_updated for a sample with these groups fresh (as Gazebo-classic sets them)."""
    return (ACCEL_BITS | GYRO_BITS if imu else 0) | (MAG_BITS if mag else 0) | (BARO_BITS if baro else 0)
