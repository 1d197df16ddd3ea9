"""The flight core as the autopilot of an external simulator (PX4's simulator API, client side).

Types first (what crosses the simulator port, in flightcore's terms; `mavlink_bridge.simulator_api`
maps them to MAVLink), then `HilAutopilot`, the per-message logic that drives one
`flightcore.vehicle.FlightStack`, and `run_hil`, the loop over a `SimulatorPort`.

No MAVLink here: the port is a protocol, implemented by `mavlink_bridge.simulator_api.SimulatorClient`
and found by `flightcore hil` through the entry-point group `wheatcopter.mavlink`, as plants are
found (flightcore never imports mavlink_bridge, which imports flightcore).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

from flightcore.commander.failsafe import SEV_CRITICAL, SEV_INFO, SEV_WARNING
from flightcore.estimation.samples import (
    HIL_ACCEL,
    HIL_BARO,
    HIL_GYRO,
    HIL_MAG,
    HIL_RESET,
    EscSample,
    SensorFrame,
    from_hil_sensor,
    gps_from_hil,
)
from flightcore.rotations import euler_rates
from flightcore.types import Reference, Vec3, Vec4, VehicleState

if TYPE_CHECKING:
    import numpy as np
    import numpy.typing as npt

    from flightcore.airframe import Airframe
    from flightcore.commander import Commander
    from flightcore.estimation.samples import GpsSample, SensorFrame
    from flightcore.ports import Trajectory
    from flightcore.vehicle import FlightStack
    from flightcore.vehicle.estimator import Estimator
    from flightcore.vehicle.guidance import Guidance


@dataclass(frozen=True, slots=True)
class SimulatorSensors:
    """One HIL_SENSOR as it came: body FRD, hPa (converted by `from_hil_sensor`)."""

    time_us: int
    fields_updated: int
    accel_frd_m_s2: Vec3
    gyro_frd_rad_s: Vec3
    mag_frd_gauss: Vec3
    abs_pressure_hpa: float
    pressure_alt_m: float
    temperature_c: float
    sensor_id: int = 0


@dataclass(frozen=True, slots=True)
class SimulatorGps:
    """One HIL_GPS as it came: degE7, mm, cm (eph/epv), cm/s NED (integers on the wire; an
    in-process simulator hands the unrounded floats)."""

    time_us: int
    lat_e7: float
    lon_e7: float
    alt_mm: float
    eph_cm: float
    epv_cm: float
    vn_cm_s: float
    ve_cm_s: float
    vd_cm_s: float
    fix_type: int
    satellites_visible: int


@dataclass(frozen=True, slots=True)
class SimulatorTruth:
    """HIL_STATE_QUATERNION in our frames (world ENU from home, body FLU, ZYX Euler)."""

    time_us: int
    position_m: Vec3
    velocity_m_s: Vec3
    euler_rad: Vec3
    body_rate_rad_s: Vec3


@dataclass(frozen=True, slots=True)
class ActuatorCommand:
    """One HIL_ACTUATOR_CONTROLS: motor commands in [0, 1] in PX4 quad-X order
    (flightcore.airframe), the armed flag and the lockstep flag."""

    time_us: int
    controls: Vec4
    armed: bool
    lockstep: bool = True


# ------------------------------------------------------------------------------------------------
# The autopilot: one HIL_SENSOR in, exactly one HIL_ACTUATOR_CONTROLS out
# ------------------------------------------------------------------------------------------------
@runtime_checkable
class SimulatorPort(Protocol):
    """The simulator as the autopilot sees it (mavlink_bridge.simulator_api.SimulatorClient over
    TCP; `LoopbackPort`-style in-process ports in tests and studies)."""

    @property
    def connected(self) -> bool: ...

    def connect(self, timeout_s: float | None = None, armed: bool = False) -> None:
        """(Re)connect, send the HEARTBEAT and the ground-truth request; raise ConnectionError."""
        ...

    def receive(self, timeout_s: float) -> list[SimulatorSensors | SimulatorGps | SimulatorTruth]:
        """SimulatorSensors / SimulatorGps / SimulatorTruth that arrived (waits up to timeout_s)."""
        ...

    def send(self, cmd: ActuatorCommand) -> None: ...

    def close(self) -> None: ...


# PX4's simulated IMU FIFO (SimulatorMavlink.cpp) stores accel 0 in int16 of g/2048 (+-16 g) and
# gyro 0 of 2000/32768 deg/s (+-2000 deg/s): beyond that range a real sensor saturates, so the
# sample is clipped there (a touchdown on the simulator's rigid ground reads ~20 g for one sample)
# and counted. Far beyond any airframe's physics (the EKF's own plausibility bounds, 100 g and
# 100 rad/s) it is corrupt and rejected. The Earth's field is below 0.7 gauss; 10-1200 hPa is a
# MS5611's range.
FIFO_ACCEL_RANGE_M_S2 = 16.0 * 9.80665
FIFO_GYRO_RANGE_RAD_S = math.radians(2000.0)
MAX_ACCEL_M_S2 = 100.0 * 9.80665
MAX_GYRO_RAD_S = 100.0
MAX_MAG_GAUSS = 4.0
PRESSURE_RANGE_HPA = (10.0, 1200.0)
MAX_PRESSURE_STEP_HPA = 10.0  # ~100 m in one sample
MAX_TIME_STEP_S = 1.0  # a forward jump larger than this is not a simulator step
IMU_LOSS_S = 0.5  # no valid IMU for this long: the estimate is unusable (failsafe path)


class SensorLossEstimator:
    """An `Estimator` that reports unhealthy while the IMU has been lost for `IMU_LOSS_S`
    (rejected or missing HIL_SENSOR data), so the commander's position-loss failsafe (PX4's
    COM_POS_FS_DELAY -> Land; disarmed on the ground: arming refused) takes over."""

    def __init__(self, inner: Estimator, loss_s: float = IMU_LOSS_S) -> None:
        self.inner = inner
        self.name = inner.name
        self.loss_s = loss_s
        self.last_imu_t_s: float | None = None

    def observe(
        self, t_s: float, sensors: SensorFrame | None, truth: VehicleState | None, on_ground: bool
    ) -> None:
        if sensors is not None and sensors.imu:
            self.last_imu_t_s = t_s
        self.inner.observe(t_s, sensors, truth, on_ground)

    def state(self, t_s: float, rotor_speed_rad_s: Vec4) -> VehicleState:
        return self.inner.state(t_s, rotor_speed_rad_s)

    def imu_lost(self, t_s: float) -> bool:
        return self.last_imu_t_s is None or t_s - self.last_imu_t_s > self.loss_s

    def healthy(self, t_s: float) -> bool:
        return not self.imu_lost(t_s) and self.inner.healthy(t_s)


class RotorLag:
    """Rotor speeds from the commands through the airframe's first-order motor lag (rising and
    falling time constants, Gazebo-classic's motor model), exact for a command held over dt."""

    def __init__(self, tau_up_s: float, tau_down_s: float) -> None:
        self.tau_up_s, self.tau_down_s = tau_up_s, tau_down_s
        self.speed: Vec4 = (0.0, 0.0, 0.0, 0.0)
        self._cmd: Vec4 = (0.0, 0.0, 0.0, 0.0)

    def command(self, omega_rad_s: Vec4) -> None:
        self._cmd = omega_rad_s

    def advance(self, dt_s: float) -> Vec4:
        if dt_s > 0.0:
            up, down = math.exp(-dt_s / self.tau_up_s), math.exp(-dt_s / self.tau_down_s)
            self.speed = tuple(c + (w - c) * (up if c > w else down) for w, c in zip(self.speed, self._cmd))  # type: ignore[assignment]
        return self.speed


@dataclass
class HilCounters:
    sensors: int = 0
    replies: int = 0
    rejected: dict[str, int] = field(default_factory=dict)  # reason -> count
    resets: int = 0
    clock_restarts: int = 0
    duplicates: int = 0
    clipped: int = 0  # IMU samples beyond PX4's simulated FIFO range, saturated there
    stall_resends: int = 0
    connections: int = 0
    link_losses: int = 0
    gps: int = 0
    truth: int = 0
    ignored_other_ids: int = 0

    def as_dict(self) -> dict[str, int | dict[str, int]]:
        return {k: (dict(v) if isinstance(v, dict) else v) for k, v in self.__dict__.items()}


class HilAutopilot:
    """Drives one `FlightStack` from simulator messages (no I/O; `run_hil` does that).

    Clock: HIL_SENSOR time_usec (id 0), offset so the first sample is t = 0 s (the stack and the
    commander count seconds since boot; jMAVSim's Unix-epoch microseconds would otherwise start
    the commander 56 years late). A step back in time or a jump of more than MAX_TIME_STEP_S
    means a restarted simulator: the clock is re-based to continue, the estimator starts afresh,
    a STATUSTEXT says so.

    Bad input: a sample with NaN/inf in a group it flags, a value beyond what the sensor can
    report, or an impossible pressure step is rejected whole and counted (`counters.rejected`
    by reason); the stack still steps (without sensors) on its clock, and the reply is sent, so
    the simulator never deadlocks. The RESET bit (1 << 31) restarts the estimator.
    """

    def __init__(
        self,
        stack: FlightStack,
        airframe: Airframe,
        make_estimator: Callable[[], Estimator],
        *,
        say: Callable[[int, str], None] | None = None,
    ) -> None:
        self.stack = stack
        self.airframe = airframe
        self._make_estimator = make_estimator
        self.say = say or (lambda severity, text: None)
        self.counters = HilCounters()
        self._origin_us: int | None = None
        self._base_s = 0.0
        self._last_us: int | None = None
        self._last_t_s = 0.0
        self._last_pressure_hpa: float | None = None
        self._last_imu_t_s: float | None = None
        self._gps: list[SimulatorGps] = []
        self.truth: VehicleState | None = None
        self.t_s = 0.0
        self.last_command: ActuatorCommand | None = None
        self.last_sensors_accepted = False
        self._imu_was_lost = False
        self._rotor_model = RotorLag(airframe.time_constant_up_s, airframe.time_constant_down_s)

    # -- inputs ----------------------------------------------------------------------------------
    def on_gps(self, g: SimulatorGps) -> None:
        self.counters.gps += 1
        self._gps.append(g)

    def on_truth(self, s: SimulatorTruth) -> None:
        self.counters.truth += 1
        euler_rate = euler_rates(s.euler_rad[0], s.euler_rad[1], s.body_rate_rad_s)
        self.truth = VehicleState(
            self._clock(s.time_us, advance=False),
            s.position_m,
            s.velocity_m_s,
            s.euler_rad,
            euler_rate,
            s.body_rate_rad_s,
            self.stack.rotor_cmd_rad_s,
        )

    def on_link_lost(self) -> None:
        """The simulator went away: nothing stale is re-sent to the next one (motors off until
        the stack answers a fresh sample)."""
        self.counters.link_losses += 1
        self.last_command = None
        self.say(SEV_CRITICAL, "Simulator link lost: motors off until it is back")

    def _clock(self, time_us: int, advance: bool = True) -> float:
        if self._origin_us is None:
            return 0.0
        return self._base_s + (time_us - self._origin_us) * 1e-6

    def on_sensors(self, s: SimulatorSensors) -> ActuatorCommand | None:
        """The reply to one HIL_SENSOR (None for sensor ids other than 0: only id 0 drives the
        clock and lockstep, as in PX4)."""
        if s.sensor_id != 0:
            self.counters.ignored_other_ids += 1
            return None
        self.counters.sensors += 1
        t_us = int(s.time_us)
        if t_us == self._last_us:
            # the same sample again (a simulator re-sends its current one to a reconnected
            # autopilot): no time passed, so the stack does not step; the answer is its output
            self.counters.duplicates += 1
            return self._reply(t_us, self.stack.rotor_cmd_rad_s)
        if self._origin_us is None:
            self._origin_us, self._base_s = t_us, 0.0
        elif self._last_us is not None and not (0 < t_us - self._last_us <= MAX_TIME_STEP_S * 1e6):
            # a restarted (or reset-in-time) simulator: continue our clock one nominal step later
            self.counters.clock_restarts += 1
            self._origin_us, self._base_s = t_us, self._last_t_s + 0.004
            self._restart_estimator(f"simulator clock jumped by {(t_us - self._last_us) * 1e-6:+.3f} s")
        t_s = self._clock(t_us)
        dt_s = t_s - self._last_t_s if self._last_us is not None else 0.0
        self._last_us, self._last_t_s, self.t_s = t_us, t_s, t_s
        frame = None
        if s.fields_updated & HIL_RESET:
            self.counters.resets += 1
            self._restart_estimator("simulator reset")
        else:
            why = self._reject_reason(s)
            if why is None:
                s = self._clip_to_fifo_range(s)
                # the IMU sample covers the time since the previous one (not since the previous
                # message: a simulator may send baro- or mag-only messages in between)
                imu_dt = t_s - self._last_imu_t_s if self._last_imu_t_s is not None else 0.0
                frame = from_hil_sensor(
                    t_s,
                    imu_dt,
                    s.fields_updated,
                    s.accel_frd_m_s2,
                    s.gyro_frd_rad_s,
                    s.mag_frd_gauss,
                    s.abs_pressure_hpa,
                    s.pressure_alt_m,
                    s.temperature_c,
                )
                if frame.baro:
                    self._last_pressure_hpa = s.abs_pressure_hpa
                if frame.imu:
                    self._last_imu_t_s = t_s
            else:
                r = self.counters.rejected
                r[why] = r.get(why, 0) + 1
                if sum(r.values()) in (1, 10, 100, 1000):
                    self.say(SEV_WARNING, f"HIL_SENSOR rejected ({why}); {sum(r.values())} so far")
        self.last_sensors_accepted = frame is not None
        if self._gps:
            fixes = tuple(
                gps_from_hil(
                    t_s,
                    g.lat_e7,
                    g.lon_e7,
                    g.alt_mm,
                    g.eph_cm,
                    g.epv_cm,
                    g.vn_cm_s,
                    g.ve_cm_s,
                    g.vd_cm_s,
                    g.fix_type,
                    g.satellites_visible,
                )
                for g in self._gps
            )
            self._gps.clear()
            frame = replace(frame, gps=fixes) if frame is not None else SensorFrame(gps=fixes)
        # The simulator reports no rotor speeds (PX4 fakes its ESC telemetry from the controls);
        # the airframe's motor lag turns the commands into the speeds the rotors have now, as
        # ESC telemetry would report them (the mass estimate learns from these: commanded
        # speeds make it run heavy, flightcore.vehicle.estimator).
        esc = EscSample(t_s, self._rotor_model.advance(dt_s))
        frame = replace(frame, esc=esc) if frame is not None else SensorFrame(esc=esc)
        truth = self.truth
        if truth is not None and truth.t_s != t_s:
            truth = replace(truth, t_s=t_s)
        try:
            rotor_cmd = self.stack.step(t_s, frame, truth)
        except ValueError as exc:  # the truth estimator before its first HIL_STATE_QUATERNION
            self.say(SEV_WARNING, f"flight stack: {exc}")
            rotor_cmd = (0.0, 0.0, 0.0, 0.0)
        self._rotor_model.command(rotor_cmd)
        self._watch_imu(t_s)
        return self._reply(t_us, rotor_cmd)

    def _reply(self, t_us: int, rotor_cmd: Vec4) -> ActuatorCommand:
        armed = bool(self.stack.armed)
        cmd = ActuatorCommand(t_us, self.airframe.commands_from_rotor_speeds(rotor_cmd, armed), armed, True)
        self.last_command = cmd
        self.counters.replies += 1
        return cmd

    def _watch_imu(self, t_s: float) -> None:
        est = self.stack.estimator
        lost = isinstance(est, SensorLossEstimator) and est.imu_lost(t_s) and t_s > IMU_LOSS_S
        if lost and not self._imu_was_lost:
            self.say(SEV_CRITICAL, f"Sensor loss: no valid IMU sample for {IMU_LOSS_S:g} s")
        elif self._imu_was_lost and not lost:
            self.say(SEV_INFO, "Sensors back")
        self._imu_was_lost = lost

    def _restart_estimator(self, why: str) -> None:
        self.stack.estimator = self._make_estimator()
        self._last_pressure_hpa = None
        self._last_imu_t_s = None
        self.say(SEV_WARNING, f"{why}: estimator restarted")

    def _clip_to_fifo_range(self, s: SimulatorSensors) -> SimulatorSensors:
        a, g = s.accel_frd_m_s2, s.gyro_frd_rad_s
        ra, rg = FIFO_ACCEL_RANGE_M_S2, FIFO_GYRO_RANGE_RAD_S
        if max(abs(x) for x in a) <= ra and max(abs(x) for x in g) <= rg:
            return s
        self.counters.clipped += 1
        return replace(
            s,
            accel_frd_m_s2=(min(max(a[0], -ra), ra), min(max(a[1], -ra), ra), min(max(a[2], -ra), ra)),
            gyro_frd_rad_s=(min(max(g[0], -rg), rg), min(max(g[1], -rg), rg), min(max(g[2], -rg), rg)),
        )

    def _reject_reason(self, s: SimulatorSensors) -> str | None:
        f = s.fields_updated
        groups = []
        if f & HIL_ACCEL == HIL_ACCEL:
            groups.append(("accel", s.accel_frd_m_s2, MAX_ACCEL_M_S2))
        if f & HIL_GYRO == HIL_GYRO:
            groups.append(("gyro", s.gyro_frd_rad_s, MAX_GYRO_RAD_S))
        if f & HIL_MAG == HIL_MAG:
            groups.append(("mag", s.mag_frd_gauss, MAX_MAG_GAUSS))
        for name, v, limit in groups:
            if not all(math.isfinite(x) for x in v):
                return f"non-finite {name}"
            if max(abs(x) for x in v) > limit:
                return f"impossible {name}"
        if f & HIL_BARO == HIL_BARO:
            p = s.abs_pressure_hpa
            if not (math.isfinite(p) and math.isfinite(s.pressure_alt_m) and math.isfinite(s.temperature_c)):
                return "non-finite baro"
            if not PRESSURE_RANGE_HPA[0] <= p <= PRESSURE_RANGE_HPA[1]:
                return "pressure beyond sensor range"
            if (
                self._last_pressure_hpa is not None
                and abs(p - self._last_pressure_hpa) > MAX_PRESSURE_STEP_HPA
            ):
                return "impossible pressure jump"
        return None


def run_hil(
    port: SimulatorPort,
    autopilot: HilAutopilot,
    *,
    duration_s: float = math.inf,
    stall_s: float = 0.5,
    reconnect_timeout_s: float = 30.0,
    on_step: Callable[[HilAutopilot], None] | None = None,
    stop: Callable[[], bool] | None = None,
) -> None:
    """The autopilot's loop: exactly one reply per HIL_SENSOR; after `stall_s` wall seconds with
    no sample the last reply is sent again (a simulator that missed one would wait forever);
    a lost link is reconnected (retrying for `reconnect_timeout_s`), nothing stale re-sent.
    `on_step` runs after every reply (logging, the GCS server's poll)."""
    if not port.connected:
        port.connect(armed=bool(autopilot.stack.armed))
        autopilot.counters.connections += 1
    last_rx = time.monotonic()
    while autopilot.t_s < duration_s and not (stop is not None and stop()):
        if not port.connected:
            autopilot.on_link_lost()
            port.connect(timeout_s=reconnect_timeout_s, armed=bool(autopilot.stack.armed))
            autopilot.counters.connections += 1
            autopilot.say(SEV_INFO, "Simulator link back")
            last_rx = time.monotonic()
            continue
        events = port.receive(0.05)
        if events:
            last_rx = time.monotonic()
        for e in events:
            if isinstance(e, SimulatorSensors):
                cmd = autopilot.on_sensors(e)
                if cmd is not None:
                    try:
                        port.send(cmd)
                    except ConnectionError:
                        break
                    if on_step is not None:
                        on_step(autopilot)
            elif isinstance(e, SimulatorGps):
                autopilot.on_gps(e)
            elif isinstance(e, SimulatorTruth):
                autopilot.on_truth(e)
        if not events and time.monotonic() - last_rx > stall_s and port.connected:
            if autopilot.last_command is not None:
                try:
                    port.send(autopilot.last_command)
                except ConnectionError:
                    continue
                autopilot.counters.stall_resends += 1
            last_rx = time.monotonic()


class SettledTrajectory:
    """Guidance for a lockstep study flown on the EKF: armed and idling on the ground for
    `settle_s` (the estimator converges: GPS fused, heading from the magnetometer, biases), then
    the trajectory from its t = 0 (a study that starts on a 0.1 s old estimate measures the
    estimator's start-up, not the controller). settle_s = 0: the trajectory from t = 0, in the
    air (flightcore.vehicle.TrajectoryGuidance)."""

    armed = True

    def __init__(self, trajectory: Trajectory, settle_s: float) -> None:
        if not (math.isfinite(settle_s) and settle_s >= 0.0):
            raise ValueError(f"settle time must be >= 0 s, got {settle_s!r}")
        self.trajectory = trajectory
        self.settle_s = float(settle_s)
        self._flying = settle_s == 0.0

    @property
    def landed_state(self) -> int:
        from flightcore.commander.landing import LANDED_IN_AIR, LANDED_ON_GROUND

        return LANDED_IN_AIR if self._flying else LANDED_ON_GROUND

    def update(
        self,
        t_s: float,
        estimate: VehicleState,
        rotor_speed_rad_s: Vec4 | None = None,
        *,
        gps: GpsSample | None = None,
        estimator_healthy: bool = True,
    ) -> Reference | None:
        if t_s + 1e-9 < self.settle_s:
            return None
        self._flying = True
        return self.trajectory.sample(t_s - self.settle_s)


# ------------------------------------------------------------------------------------------------
# Building the vehicle, and its log
# ------------------------------------------------------------------------------------------------
LINK_GROUP = "wheatcopter.mavlink"  # entry points: simulator-client, vehicle-server
COMMANDER_RATE_HZ = 50.0  # as `sitl run`: PX4's navigator / position controller rate
GCS_POLL_S = 0.01  # the GCS/API links are served every 10 ms of HIL time (as `sitl run`)


class HilError(Exception):
    """`flightcore hil` cannot start (a bad option or file: exit 2; the system refused: 1)."""

    def __init__(self, message: str, exit_code: int = 2) -> None:
        super().__init__(message)
        self.exit_code = exit_code


def load_link(name: str) -> Any:
    """The MAVLink edge registered as `name` in `wheatcopter.mavlink` (mavlink_bridge provides
    `simulator-client` and `vehicle-server`): flightcore never imports mavlink_bridge."""
    from flightcore.ports import registered

    found = registered(LINK_GROUP)
    if name not in found:
        raise HilError(
            f"no MAVLink edge {name!r} registered in entry-point group {LINK_GROUP} "
            "(install the wheatcopter package: pip install -e .)",
            exit_code=1,
        )
    return found[name].load()


@dataclass
class HilVehicle:
    """What `flightcore hil` flies: the stack, the autopilot logic, the commander (None when a
    fixed trajectory is flown) and the log."""

    stack: FlightStack
    autopilot: HilAutopilot
    commander: Commander | None
    log: HilLog


def build_hil_vehicle(
    airframe: Airframe,
    *,
    controller: str = "fuzzy-stsmc",
    estimator: str = "ekf",
    home: tuple[float, float, float],
    trajectory: Trajectory | None = None,
    settle_s: float = 0.0,
    say: Callable[[int, str], None] | None = None,
) -> HilVehicle:
    """One FlightStack for the airframe: the commander (missions, GCS) or a fixed trajectory
    from t = 0 (the lockstep studies), the estimator behind the sensor-loss watch."""
    from flightcore.commander import Commander
    from flightcore.control.registry import make_controller
    from flightcore.vehicle import FlightStack, make_estimator

    params = airframe.vehicle_params()
    try:
        ctrl = make_controller(controller, params)
    except (KeyError, ValueError) as exc:
        raise HilError(f"--controller {controller}: {exc}") from None
    commander = Commander(params, *home)
    frame = commander.frame

    def new_estimator() -> SensorLossEstimator:
        return SensorLossEstimator(make_estimator(estimator, frame))

    try:
        est = new_estimator()
    except ValueError as exc:
        raise HilError(f"--estimator {estimator}: {exc}") from None
    guidance: Guidance
    rate: float | None
    hil_commander: Commander | None = commander
    if trajectory is None:
        guidance, rate = commander, COMMANDER_RATE_HZ
    else:
        guidance, rate, hil_commander = SettledTrajectory(trajectory, settle_s), None, None
    stack = FlightStack(ctrl, est, guidance, params=params, guidance_rate_hz=rate)

    autopilot = HilAutopilot(stack, airframe, new_estimator, say=say)
    return HilVehicle(stack, autopilot, hil_commander, HilLog())


@dataclass
class HilLog:
    """One row per reply: clock, truth (HIL_STATE_QUATERNION, NaN before the first), estimate,
    reference, motor commands, mode and armed state."""

    t: list[float] = field(default_factory=list)
    time_us: list[int] = field(default_factory=list)
    truth_pos: list[tuple[float, ...]] = field(default_factory=list)
    truth_eul: list[tuple[float, ...]] = field(default_factory=list)
    est_pos: list[tuple[float, ...]] = field(default_factory=list)
    est_eul: list[tuple[float, ...]] = field(default_factory=list)
    ref_pos: list[tuple[float, ...]] = field(default_factory=list)
    ref_yaw: list[float] = field(default_factory=list)
    controls: list[tuple[float, ...]] = field(default_factory=list)
    rotor_cmd: list[tuple[float, ...]] = field(default_factory=list)
    armed: list[bool] = field(default_factory=list)
    mode: list[int] = field(default_factory=list)

    def record(self, ap: HilAutopilot, mode_code: int = -1) -> None:
        stack = ap.stack
        nan3 = (math.nan,) * 3
        self.t.append(ap.t_s)
        self.time_us.append(ap.last_command.time_us if ap.last_command else -1)
        tr = ap.truth
        self.truth_pos.append(tr.position_m if tr else nan3)
        self.truth_eul.append(tr.euler_rad if tr else nan3)
        est = stack.estimate
        self.est_pos.append(est.position_m if est else nan3)
        self.est_eul.append(est.euler_rad if est else nan3)
        ref = stack.reference
        self.ref_pos.append(ref.position_m if ref else nan3)
        self.ref_yaw.append(ref.yaw_rad if ref else math.nan)
        self.controls.append(ap.last_command.controls if ap.last_command else (math.nan,) * 4)
        self.rotor_cmd.append(stack.rotor_cmd_rad_s)
        self.armed.append(bool(stack.armed))
        self.mode.append(mode_code)

    def arrays(self) -> dict[str, npt.NDArray[Any]]:
        import numpy as np

        n = len(self.t)

        def a(rows: list[tuple[float, ...]], w: int) -> npt.NDArray[np.float64]:
            return np.array(rows, dtype=float).reshape(n, w)

        return {
            "t": np.array(self.t),
            "time_us": np.array(self.time_us, dtype=np.int64),
            "truth_position": a(self.truth_pos, 3),
            "truth_euler": a(self.truth_eul, 3),
            "est_position": a(self.est_pos, 3),
            "est_euler": a(self.est_eul, 3),
            "ref_position": a(self.ref_pos, 3),
            "ref_yaw": np.array(self.ref_yaw, dtype=float),
            "controls": a(self.controls, 4),
            "omega_cmd": a(self.rotor_cmd, 4),
            "armed": np.array(self.armed, dtype=bool),
            "mode": np.array(self.mode, dtype=np.int16),
        }

    def save(self, path: str | Path) -> None:
        import numpy as np

        # allow_pickle named: numpy's stubs would otherwise read the first array as that flag
        np.savez_compressed(path, allow_pickle=False, **self.arrays())
