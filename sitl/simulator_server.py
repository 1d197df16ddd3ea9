"""`sitl serve --simulator-api`: the built-in plant and sensors as a PX4 simulator-API server.

The simulator's side of PX4's simulator API (docs/references.md H) (the jMAVSim / Gazebo-classic role), so a PX4 SITL
binary (`simulator_mavlink start -c 4560`) or `flightcore hil` can fly the thesis quadcopter:

1. listen on 127.0.0.1:4560 (+ instance), accept one autopilot at a time;
2. wait for its HEARTBEAT (jMAVSim sends no sensor data before one);
3. free-run: HIL_SENSOR every step (250 Hz, 4 ms) paced by the wall clock, until the first
   HIL_ACTUATOR_CONTROLS arrives (`free_run=False` skips this: the first sample waits for its
   reply, for autopilots that are ready when they connect, and makes runs repeatable);
4. lockstep: exactly one physics step per HIL_ACTUATOR_CONTROLS received (jMAVSim counts them;
   their time_usec is not used). If none arrives, `step_timeout_s=None` waits forever (jMAVSim),
   a number steps anyway with the last command after that many wall seconds (Gazebo-classic: 1 s);
5. per step: HIL_SENSOR with the groups that updated (IMU every step, mag 50 Hz, baro 20 Hz, as
   Gazebo-classic sets `fields_updated`), HIL_GPS when a fix is delivered (8 Hz, 110 ms receiver
   delay: `sitl.sensors`), HIL_STATE_QUATERNION at the interval MAV_CMD_SET_MESSAGE_INTERVAL(115)
   asked for (acked with COMMAND_ACK), a HEARTBEAT every simulated second.

Motor commands: controls[0..3] in PX4 quad-X order, mapped to rotor speeds through the airframe's
curve (flightcore.airframe); the armed bit of `mode` is honoured (Gazebo-classic does): disarmed
stops the rotors. When the autopilot disconnects its ESCs lose their signal: the rotors stop
(and, waiting forever, time stands still until an autopilot is back: its first reply resumes).

Time: `time_usec` starts at `time_origin_us` (0 = since simulator start) and adds exactly the step
per physics step; all randomness comes from `seed`, so with `free_run=False` one seed gives the
same samples whatever the wall clock does.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TextIO

import numpy as np

from flightcore.airframe import Airframe
from flightcore.commander.geo import LocalFrame
from flightcore.estimation.samples import GpsSample
from flightcore.ports import load_plant_class
from flightcore.types import Vec4, VehicleState
from mavlink_bridge import simulator_api as api
from sitl.sensors import SensorConfig, SensorSuite

DEFAULT_RATE_HZ = 250.0
HEARTBEAT_PERIOD_S = 1.0


@dataclass
class ServerCounters:
    connections: int = 0
    heartbeats_received: int = 0
    actuator_messages: int = 0
    lockstep_steps: int = 0
    free_run_steps: int = 0
    timeout_steps: int = 0
    sensor_messages: int = 0
    gps_messages: int = 0
    truth_messages: int = 0
    bad_frames: int = 0
    disconnects: int = 0

    def as_dict(self) -> dict:
        return dict(self.__dict__)


@dataclass
class TruthLog:
    """The simulated vehicle's true state after every step (time_us = simulator time), and the
    motor commands it held over that step."""

    t_us: list = field(default_factory=list)
    pos: list = field(default_factory=list)
    vel: list = field(default_factory=list)
    eul: list = field(default_factory=list)
    rotor: list = field(default_factory=list)
    controls: list = field(default_factory=list)

    def record(self, t_us: int, s: VehicleState, controls: Vec4) -> None:
        self.t_us.append(t_us)
        self.pos.append(s.position_m)
        self.vel.append(s.velocity_m_s)
        self.eul.append(s.euler_rad)
        self.rotor.append(s.rotor_speed_rad_s)
        self.controls.append(controls)

    def arrays(self) -> dict[str, np.ndarray]:
        n = len(self.t_us)
        return {
            "time_us": np.array(self.t_us, dtype=np.int64),
            "t": np.array(self.t_us, dtype=np.int64) * 1e-6,
            "position": np.array(self.pos, dtype=float).reshape(n, 3),
            "velocity": np.array(self.vel, dtype=float).reshape(n, 3),
            "euler": np.array(self.eul, dtype=float).reshape(n, 3),
            "omega": np.array(self.rotor, dtype=float).reshape(n, 4),
            "controls": np.array(self.controls, dtype=float).reshape(n, 4),
        }


class SimulatedVehicle:
    """Plant + sensors + airframe curve, stepped one fixed step at a time (no I/O)."""

    def __init__(
        self,
        airframe: Airframe,
        *,
        plant: str = "full",
        sensor_noise: str = "px4-sitl",
        seed: int = 0,
        frame: LocalFrame,
        rate_hz: float = DEFAULT_RATE_HZ,
        initial_state: VehicleState | None = None,
        disturbance=None,
        record: bool = False,
    ) -> None:
        self.airframe = airframe
        self.params = airframe.vehicle_params()
        self.plant = load_plant_class(plant)(self.params)
        if disturbance is not None:
            self.plant.disturbance = disturbance
        self.plant.reset(initial_state or VehicleState.at_rest((0.0, 0.0, 0.0), math.pi / 2.0))
        self.frame = frame
        self.sensors = SensorSuite(SensorConfig.preset(sensor_noise), frame, seed=seed)
        self.step_us = int(round(1e6 / rate_hz))
        if abs(self.step_us - 1e6 / rate_hz) > 1e-9:
            raise ValueError(f"rate {rate_hz} Hz is not a whole number of microseconds per step")
        self.dt_s = self.step_us * 1e-6
        self.steps = 0
        self.rotor_cmd: Vec4 = (0.0, 0.0, 0.0, 0.0)
        self.controls: Vec4 = (0.0, 0.0, 0.0, 0.0)
        self.state = self.plant.state
        self._last_accel = (0.0, 0.0, self.params.gravity_m_s2)
        self._last_gyro = (0.0, 0.0, 0.0)
        self._last_mag = (0.0, 0.0, 0.0)
        self._last_baro = (101325.0, 0.0, 15.0)
        self.log = TruthLog() if record else None
        if self.log is not None:
            self.log.record(0, self.state, self.controls)

    @property
    def time_us(self) -> int:
        """Simulator time since start: exactly `steps` steps."""
        return self.steps * self.step_us

    def command(self, controls: Vec4, armed: bool) -> None:
        """Hold these motor commands from the next step on (PX4 order, [0, 1])."""
        self.controls = tuple(controls) if armed else (0.0, 0.0, 0.0, 0.0)  # type: ignore[assignment]
        self.rotor_cmd = self.airframe.rotor_speeds_from_commands(controls, armed)

    def step(self) -> None:
        self.steps += 1
        self.state = self.plant.step(self.rotor_cmd, self.dt_s)
        if self.log is not None:
            self.log.record(self.time_us, self.state, self.controls)

    def sample(self) -> tuple[tuple, list[GpsSample]]:
        """The sensors at the current state: (HIL_SENSOR fields, GPS fixes delivered now)."""
        s = self.sensors.sample(self.state)
        imu, mag, baro = bool(s.imu), bool(s.mag), bool(s.baro)
        if imu:
            self._last_accel, self._last_gyro = s.imu[-1].accel_flu_m_s2, s.imu[-1].gyro_flu_rad_s
        if mag:
            self._last_mag = s.mag[-1].field_flu_gauss
        if baro:
            b = s.baro[-1]
            self._last_baro = (b.pressure_pa, b.altitude_amsl_m, b.temperature_c)
        fields = api.sensor_fields(imu, mag, baro)
        return (self._last_accel, self._last_gyro, self._last_mag, *self._last_baro, fields), list(s.gps)


class SimulatorApiServer:
    """Serve one `SimulatedVehicle` on the PX4 simulator API (module docstring)."""

    def __init__(
        self,
        vehicle: SimulatedVehicle,
        *,
        port: int = api.DEFAULT_PORT,
        host: str = "127.0.0.1",
        step_timeout_s: float | None = None,
        free_run: bool = True,
        speed: float | None = 1.0,
        time_origin_us: int = 0,
        status: TextIO | None = None,
    ) -> None:
        if step_timeout_s is not None and not (math.isfinite(step_timeout_s) and step_timeout_s > 0):
            raise ValueError(
                f"step timeout must be a positive number of seconds or None, got {step_timeout_s!r}"
            )
        if speed is not None and not (math.isfinite(speed) and speed > 0.0):
            raise ValueError(f"speed must be > 0 or None (lockstep as fast as possible), got {speed!r}")
        self.vehicle = vehicle
        self.listener = api.SimulatorListener(port, host)
        self.step_timeout_s = step_timeout_s
        self.free_run = free_run
        self.speed = speed
        self.time_origin_us = int(time_origin_us)
        self.counters = ServerCounters()
        self.status = status
        self.truth_interval_us: int | None = None
        self._next_truth_us = 0
        self._next_heartbeat_us = 0
        self._conn: api.SimulatorConnection | None = None
        self._lockstep = False
        self._pace_origin: tuple[float, int] | None = None
        self._pending: list = []  # messages received after the last step's actuator message
        self._stop = threading.Event()
        self.stop_on_disconnect = False
        self.on_step: Callable[[SimulatorApiServer], None] | None = None

    @property
    def address(self) -> tuple[str, int]:
        return self.listener.address

    @property
    def time_us(self) -> int:
        return self.time_origin_us + self.vehicle.time_us

    def stop(self) -> None:
        self._stop.set()

    def close(self) -> None:
        if self._conn is not None:
            self._conn.close()
        self.listener.close()

    # -- the loop ------------------------------------------------------------------------------
    def serve(self, duration_s: float = math.inf) -> None:
        """Serve until `duration_s` simulated seconds have passed or `stop()`."""
        end_steps = math.inf if math.isinf(duration_s) else round(duration_s / self.vehicle.dt_s)
        while not self._stop.is_set() and self.vehicle.steps < end_steps:
            if self._conn is None or self._conn.closed:
                if self._conn is not None:
                    self._lost()
                self._conn = self.listener.accept(timeout_s=0.2)
                if self._conn is None:
                    continue
                self.counters.connections += 1
                self._say(f"autopilot connected (connection {self.counters.connections})")
                if not self._await_heartbeat():
                    continue
                self._send_sample()  # the first sample of this connection (no step)
                if not self._lockstep and not self.free_run:
                    self._lockstep = True  # lockstep from the first sample
                continue
            self._serve_step()
        if self._conn is not None:
            self.counters.bad_frames += self._conn.bad_frames

    def disconnect(self) -> None:
        """Drop the autopilot's connection (tests: a link that dies)."""
        if self._conn is not None:
            self._conn.close()

    def _lost(self) -> None:
        self._pace_origin = None
        self.counters.disconnects += 1
        assert self._conn is not None  # only a live connection is lost
        self.counters.bad_frames += self._conn.bad_frames
        self._conn = None
        # the ESCs lose their signal: rotors stop; in lockstep time stands still until the next
        # autopilot's first reply
        self.vehicle.command((0.0, 0.0, 0.0, 0.0), armed=False)
        self._say(f"autopilot disconnected at t={self.time_us * 1e-6:.3f} s: motors stopped")
        if self.stop_on_disconnect:
            self._stop.set()

    def _await_heartbeat(self) -> bool:
        assert self._conn is not None  # called once the autopilot connected
        while not self._stop.is_set():
            msgs = self._conn.receive(0.2)
            if self._conn.closed:
                self._lost()
                return False
            got = False
            for m in msgs:
                got |= self._handle(m) == "HEARTBEAT"
            if got:
                return True
        return False

    def _serve_step(self) -> None:
        conn = self._conn
        assert conn is not None  # served only while connected
        if self._lockstep:
            deadline = None if self.step_timeout_s is None else time.monotonic() + self.step_timeout_s
            while True:
                wait = 0.2 if deadline is None else max(0.0, min(0.2, deadline - time.monotonic()))
                if self._receive_until_actuator(wait):
                    break
                if conn.closed or self._stop.is_set():
                    return
                if deadline is not None and time.monotonic() >= deadline:
                    self.counters.timeout_steps += 1
                    break
        else:  # free-run, paced by the wall clock (times speed)
            period = self.vehicle.dt_s / (self.speed or 1.0)
            if self._receive_until_actuator(period):
                self._lockstep = True
            else:
                if conn.closed:
                    return
                self.counters.free_run_steps += 1
        if self._lockstep and self.speed is not None:  # lockstep no faster than speed x real time
            self._pace()
        self.vehicle.step()
        if self._lockstep:
            self.counters.lockstep_steps += 1
        if self.on_step is not None:
            self.on_step(self)
        if conn.closed:
            return
        self._send_sample()

    def _pace(self) -> None:
        now = time.monotonic()
        if self._pace_origin is None:
            self._pace_origin = (now, self.vehicle.steps)
        wall0, steps0 = self._pace_origin
        assert self.speed is not None  # paced only with a speed (None: as fast as possible)
        due = wall0 + (self.vehicle.steps - steps0) * self.vehicle.dt_s / self.speed
        if due > now:
            time.sleep(due - now)
        elif now - due > 0.5:  # far behind (a stall): do not race to catch up
            self._pace_origin = (now, self.vehicle.steps)

    def _receive_until_actuator(self, timeout_s: float) -> bool:
        """Handle what arrives within timeout_s; True at the first HIL_ACTUATOR_CONTROLS (any
        after it stay queued in the parser for the next steps)."""
        conn = self._conn
        assert conn is not None  # received only while connected
        pending = self._pending
        while pending:
            if self._handle(pending.pop(0)) == "HIL_ACTUATOR_CONTROLS":
                self._pending = pending
                return True
        t_end = time.monotonic() + timeout_s
        while True:
            msgs = conn.receive(max(0.0, t_end - time.monotonic()))
            for i, m in enumerate(msgs):
                if self._handle(m) == "HIL_ACTUATOR_CONTROLS":
                    self._pending = msgs[i + 1 :]
                    return True
            if conn.closed or time.monotonic() >= t_end:
                self._pending = []
                return False

    def _handle(self, m) -> str:
        t = m.get_type()
        if t == "HIL_ACTUATOR_CONTROLS":
            cmd = api.decode_hil_actuator_controls(m)
            self.counters.actuator_messages += 1
            self.vehicle.command(cmd.controls, cmd.armed)
        elif t == "HEARTBEAT":
            self.counters.heartbeats_received += 1
        elif t == "COMMAND_LONG" and m.command == api.M.MAV_CMD_SET_MESSAGE_INTERVAL:
            result = api.M.MAV_RESULT_UNSUPPORTED
            if int(m.param1) == api.HIL_STATE_QUATERNION_ID:
                iv = int(m.param2)
                self.truth_interval_us = None if iv < 0 else (iv or api.GROUND_TRUTH_INTERVAL_US)
                if self.truth_interval_us is not None:  # on multiples of the interval
                    self._next_truth_us = -(-self.time_us // self.truth_interval_us) * self.truth_interval_us
                result = api.M.MAV_RESULT_ACCEPTED
            assert self._conn is not None
            self._send(self._conn.mav.command_ack_encode(m.command, result))
        return t

    def _send(self, msg) -> None:
        assert self._conn is not None  # sent only while connected
        try:
            self._conn.send(msg)
        except api.SimulatorLinkError:
            pass  # noticed as closed on the next receive

    def _send_sample(self) -> None:
        v, conn = self.vehicle, self._conn
        assert conn is not None  # sent only while connected
        t_us = self.time_us
        (accel, gyro, mag, p_pa, alt_m, temp_c, fields), fixes = v.sample()
        if t_us >= self._next_heartbeat_us:
            self._next_heartbeat_us = t_us + int(HEARTBEAT_PERIOD_S * 1e6)
            self._send(
                conn.mav.heartbeat_encode(api.M.MAV_TYPE_GENERIC, api.M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            )
        for g in fixes:
            self._send(api.hil_gps(conn.mav, t_us, g))
            self.counters.gps_messages += 1
        if self.truth_interval_us is not None and t_us >= self._next_truth_us:
            self._next_truth_us += self.truth_interval_us
            if self._next_truth_us <= t_us:  # fell behind (an interval shorter than the step)
                self._next_truth_us = t_us + self.truth_interval_us
            s = v.state
            self._send(
                api.hil_state_quaternion(
                    conn.mav, t_us, v.frame, s.position_m, s.velocity_m_s, s.euler_rad, s.body_rate_rad_s
                )
            )
            self.counters.truth_messages += 1
        # HIL_SENSOR last: it is what the autopilot answers
        self._send(api.hil_sensor(conn.mav, t_us, accel, gyro, mag, p_pa, alt_m, temp_c, fields))
        self.counters.sensor_messages += 1

    def _say(self, text: str) -> None:
        if self.status is not None:
            try:
                print(f"sitl serve: {text}", file=self.status, flush=True)
            except (OSError, ValueError):
                pass


def write_truth_log(vehicle: SimulatedVehicle, path: str) -> None:
    if vehicle.log is None:
        raise ValueError("the vehicle kept no log (record=True)")
    # allow_pickle named: numpy's stubs would otherwise read the first array as that flag
    np.savez_compressed(path, allow_pickle=False, **vehicle.log.arrays(), airframe=vehicle.airframe.name)


def start_state(airframe: Airframe, trajectory: str | None, hover_rotors: bool = True) -> VehicleState:
    """Where the vehicle starts: home facing north with the rotors stopped, or at rest on a
    trajectory's first point and heading, the rotors at hover speed (flightcore.loop's lockstep
    start, `initial_state_for`) or stopped (a start that waits on the ground first)."""
    if trajectory is None:
        return VehicleState.at_rest((0.0, 0.0, 0.0), math.pi / 2.0)
    from flightcore.scenarios import make_trajectory

    ref = make_trajectory(trajectory).sample(0.0)
    p = airframe.vehicle_params()
    w = min(max(p.hover_omega_rad_s, p.omega_min_rad_s), p.omega_max_rad_s) if hover_rotors else 0.0
    return VehicleState.at_rest(ref.position_m, ref.yaw_rad, 0.0, (w, w, w, w))


class LoopbackPort:
    """`flightcore.hil.SimulatorPort` in-process: the same `SimulatedVehicle`, the same sample
    schedule and the same autopilot logic as over TCP, without MAVLink (float64 values, no
    wire quantisation): the "same flight in-process" that HIL over TCP is compared with."""

    def __init__(
        self,
        vehicle: SimulatedVehicle,
        ground_truth: bool = True,
        truth_interval_us: int = api.GROUND_TRUTH_INTERVAL_US,
    ) -> None:
        self.vehicle = vehicle
        self.ground_truth = ground_truth
        self.truth_interval_us = truth_interval_us
        self._next_truth_us = 0
        self._outbox: list = []
        self.connected = False
        self._awaiting = False

    def connect(self, timeout_s: float | None = None, armed: bool = False) -> None:
        self.connected = True
        self._queue_sample()

    def _queue_sample(self) -> None:
        from flightcore.hil import SimulatorGps, SimulatorSensors, SimulatorTruth

        v = self.vehicle
        t_us = v.steps * v.step_us
        (accel, gyro, mag, p_pa, alt_m, temp_c, fields), fixes = v.sample()
        for g in fixes:  # as hil_gps would encode it, without the integer rounding
            vn, ve, vd = g.velocity_ned_m_s
            self._outbox.append(
                SimulatorGps(
                    t_us,
                    g.lat_deg * 1e7,
                    g.lon_deg * 1e7,
                    g.alt_amsl_m * 1e3,
                    g.eph_m * 100.0,
                    g.epv_m * 100.0,
                    vn * 100.0,
                    ve * 100.0,
                    vd * 100.0,
                    g.fix_type,
                    g.satellites,
                )
            )
        if self.ground_truth and t_us >= self._next_truth_us:
            self._next_truth_us += self.truth_interval_us
            if self._next_truth_us <= t_us:
                self._next_truth_us = t_us + self.truth_interval_us
            s = v.state
            self._outbox.append(
                SimulatorTruth(t_us, s.position_m, s.velocity_m_s, s.euler_rad, s.body_rate_rad_s)
            )
        self._outbox.append(
            SimulatorSensors(
                t_us,
                fields,
                api.flu_to_frd(accel),
                api.flu_to_frd(gyro),
                api.flu_to_frd(mag),
                p_pa / 100.0,
                alt_m,
                temp_c,
            )
        )

    def receive(self, timeout_s: float) -> list:
        out, self._outbox = self._outbox, []
        return out

    def send(self, cmd) -> None:
        self.vehicle.command(cmd.controls, cmd.armed)
        self.vehicle.step()
        self._queue_sample()

    def close(self) -> None:
        self.connected = False
