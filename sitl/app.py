"""The `sitl run` vehicle: plant + sensors + flight stack + MAVLink server, on one deterministic
lockstep clock (sitl.lockstep).

    app = VehicleApp(AppConfig(speed=0, network=False), record=True)
    app.commander.set_mission(items); app.commander.start_mission()
    app.run_for(200.0)
    log = app.flight_log()          # flightcore.loop.SimLog + estimate/mode columns

Per 1 ms tick, in causal order (all due tasks of a tick see the plant state at that tick):

    sensors     sample the true state (IMU, GPS with delay, baro, mag)  [sitl.sensors]
    mavlink     every 10 ms: serve both links (mavlink_bridge.VehicleServer.poll)
    stack       the flight stack (flightcore.vehicle.FlightStack): the samples and the ESCs'
                rotor speeds (or the truth) -> estimator -> commander at 50 Hz (modes, failsafes,
                missions -> Reference) -> controller and motor policy -> rotor speeds
    log         at --log-rate: true state, estimate, reference, U1-U4, gains
    plant       integrate from t to t + 1 ms with the rotor command

Wall time enters only through the `Pacer` (sleeps at chunk edges for --speed F) and the console
status line; the simulated clock alone drives the vehicle, so the same seed gives the same flight
log at any speed (only datagrams from the outside world depend on wall time).
"""

from __future__ import annotations

import math
import signal
import sys
import threading
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field, fields, is_dataclass, replace
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, TextIO

import numpy as np

from flightcore import rotations
from flightcore.api.parameters import INT32, REAL32, ParamDef, ParamError, ParamStore
from flightcore.api.ready_line import ReadyLine
from flightcore.api.vehicle import FlightMode, GroundTruth
from flightcore.commander import Commander, frames
from flightcore.control.attitude_target import hover_thrust_normalised
from flightcore.control.gains import AXES, GainError
from flightcore.control.registry import make_controller as registry_make_controller
from flightcore.estimation.samples import EscSample, SensorFrame
from flightcore.loop import FlightRecorder, SimLog
from flightcore.params import ParameterError, VehicleParams
from flightcore.ports import load_plant_class
from flightcore.tomlfile import read_toml
from flightcore.types import VehicleState
from flightcore.vehicle import FlightStack, make_estimator
from sitl.battery import SimulatedBattery
from sitl.config import AppConfig
from sitl.flight_log import log_arrays, write_flight_log
from sitl.lockstep import LockstepScheduler, Pacer

if TYPE_CHECKING:
    from sitl.wind import WindModel

PLANT_RATE_HZ = 1000.0
MAVLINK_RATE_HZ = 100.0  # poll every 10 ms: PX4's fastest onboard stream (ATTITUDE) is 100 Hz
# PX4's navigator and position controller run at about 50 Hz (the stack holds the commander's
# reference between its ticks, extrapolated: flightcore.vehicle.stack).
COMMANDER_RATE_HZ = 50.0
# Start facing North (ENU psi = 90 deg = NED yaw 0), as PX4 SITL vehicles spawn.
START_YAW_ENU_RAD = math.pi / 2.0
WIND_SEED_OFFSET = 1_000_003
MODE_CODES = {m: i for i, m in enumerate(FlightMode)}  # flight-log `mode` column


class AppError(Exception):
    """The vehicle cannot start. exit_code 2: a bad option or --params file; 1: the system
    refused (a port already in use)."""

    def __init__(self, message: str, exit_code: int = 2) -> None:
        super().__init__(message)
        self.exit_code = exit_code


def _fmt_mode(mode: FlightMode) -> str:
    return mode.name.replace("AUTO_", "AUTO.")


# ------------------------------------------------------------------------------------------------
# Construction helpers
# ------------------------------------------------------------------------------------------------
def load_params_file(path: str | None) -> tuple[VehicleParams, dict[str, float], Path | None]:
    """--params FILE: TOML with [vehicle] (VehicleParams fields) and [parameters] (MAVLink names),
    or a QGC/PX4 .params file (MAVLink parameters only; see ParamStore.load_file)."""
    if path is None:
        return VehicleParams(), {}, None
    p = Path(path)
    if not p.is_file():
        raise AppError(f"--params {path}: file not found")
    if p.suffix != ".toml":
        return VehicleParams(), {}, p  # loaded into the store once it exists
    data = read_toml(p, AppError, "parameter file", label=f"--params {path}")
    unknown = sorted(set(data) - {"vehicle", "parameters"})
    if unknown:
        raise AppError(
            f"--params {path}: unknown table(s) {', '.join(unknown)} (expected [vehicle] and/or [parameters])"
        )
    try:
        vehicle = VehicleParams.from_mapping(data.get("vehicle", {}))
    except ParameterError as exc:
        raise AppError(f"--params {path}: [vehicle] {exc}") from None
    values = data.get("parameters", {})
    for name, value in values.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise AppError(f"--params {path}: [parameters] {name} = {value!r} is not a number")
    return vehicle, {k: float(v) for k, v in values.items()}, None


def make_controller(name: str, params: VehicleParams):
    """The flight core's controller by CLI name (flightcore.control.registry)."""
    try:
        return registry_make_controller(name, params)
    except (KeyError, ValueError) as exc:
        raise AppError(f"--controller {name}: {exc}") from None


class GroundTruthBackend:
    """The commander as the MAVLink server's backend, its telemetry carrying the plant's true state
    (streamed as HIL_STATE_QUATERNION on request, as PX4 SITL streams its ground truth): what a
    simulated camera photographs from (`survey capture --camera sim`)."""

    def __init__(
        self,
        commander: Commander,
        true_state: Callable[[], VehicleState],
        wants_truth: Callable[[], bool] = lambda: True,
    ) -> None:
        self._commander = commander
        self._true_state = true_state
        # Whether anyone streams or asked for HIL_STATE_QUATERNION (VehicleServer.wants): the
        # truth's geodetic conversion and copy of the snapshot were a sixth of the MAVLink
        # server's time at 100 polls a second, for a stream that is off by default.
        self.wants_truth = wants_truth

    def __getattr__(self, name: str):
        return getattr(self._commander, name)

    def telemetry(self):
        snap = self._commander.telemetry()
        if not self.wants_truth():
            return snap
        st = self._true_state()
        try:
            lat, lon, alt = self._commander.frame.to_geodetic(st.position_m)
        except ValueError:  # a non-finite state (a diverged plant): no truth this tick
            return snap
        q = rotations.quaternion_from_euler(*frames.euler_enu_to_ned(st.euler_rad))
        truth = GroundTruth(
            lat, lon, alt, frames.enu_to_ned(st.velocity_m_s), q, frames.flu_to_frd(st.body_rate_rad_s)
        )
        return replace(snap, ground_truth=truth)


# PX4-style short names for gain fields whose own name would not fit MAVLink's 16 characters
# in FC_<GAIN>_<AXIS> (FC_BOUNDARY_LAYER_THETA is 23). Short names have no underscore, so the
# parameter name splits back into (gain, axis) unambiguously.
GAIN_PARAM_SHORT: dict[str, str] = {"boundary_layer": "blayer"}
_GAIN_FIELD_BY_SHORT = {short: f for f, short in GAIN_PARAM_SHORT.items()}


def gain_param_name(field: str, axis: str) -> str:
    """FC_<GAIN>_<AXIS>, upper case: kp on x -> FC_KP_X, boundary_layer on theta -> FC_BLAYER_THETA."""
    return f"FC_{GAIN_PARAM_SHORT.get(field, field)}_{axis}".upper()


def gain_param_field(name: str) -> tuple[str, str]:
    """(gain field, axis) of a gain parameter name, the inverse of gain_param_name."""
    _, short, axis = name.split("_", 2)
    short = short.lower()
    return _GAIN_FIELD_BY_SHORT.get(short, short), axis.lower()


def gain_param_defs(controller, on_change: Callable[[str, float], None]) -> list[ParamDef]:
    """The controller's per-axis gains as MAVLink parameters FC_<GAIN>_<AXIS> (REAL32).

    Every numeric field of every axis's gains becomes a parameter; a name that MAVLink cannot
    carry (over 16 characters, or a character outside [A-Za-z0-9_]) raises ParamError naming
    it, so a new gain field never goes missing from the ground station silently.
    """
    base = getattr(controller, "base_gains", None)
    if not isinstance(base, dict):
        return []
    defs = []
    for axis in AXES:
        g = base.get(axis)
        if not is_dataclass(g) or isinstance(g, type):
            continue
        for f in fields(g):
            value = getattr(g, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                continue
            name = gain_param_name(f.name, axis)
            try:
                defs.append(
                    ParamDef(
                        name,
                        float(value),
                        REAL32,
                        0.0,
                        1e6,
                        f"{controller.name} gain {f.name} on axis {axis} (flightcore/control/gains.toml)",
                        on_change,
                    )
                )
            except ParamError as exc:
                raise ParamError(
                    f"{controller.name} gain {f.name!r} on axis {axis!r} cannot be a MAVLink "
                    f"parameter: {exc} (give it a short name in sitl.app.GAIN_PARAM_SHORT)"
                ) from None
    return defs


@dataclass
class _Extras:
    """The flight log's sitl-only columns beside flightcore's recorder: the estimate, the mode."""

    est_pos: list = field(default_factory=list)
    est_vel: list = field(default_factory=list)
    est_eul: list = field(default_factory=list)
    ref_yaw: list = field(default_factory=list)
    mode: list = field(default_factory=list)
    armed: list = field(default_factory=list)


# ------------------------------------------------------------------------------------------------
# The vehicle
# ------------------------------------------------------------------------------------------------
class VehicleApp:
    """One simulated vehicle. Build, `open()` (binds the links), run, `close()`."""

    def __init__(
        self, config: AppConfig, *, status_stream: TextIO | None = sys.stderr, record: bool | None = None
    ) -> None:
        """record: keep the flight-core log in memory (default: when --log is given); needed for
        `flight_log()` / `log_arrays()`."""
        self.config = config
        self.recording = config.log_path is not None if record is None else bool(record)
        self.status_stream = status_stream
        vehicle, param_values, params_file = load_params_file(config.params_path)
        self.vehicle_params = vehicle
        # -- plant (the true vehicle) -------------------------------------------------------------
        try:
            plant_cls = load_plant_class(config.plant)
        except ValueError as exc:
            raise AppError(f"--plant {config.plant}: {exc}") from None
        self.plant = plant_cls(vehicle)
        self.plant.reset(VehicleState.at_rest((0.0, 0.0, 0.0), START_YAW_ENU_RAD))
        self._true: VehicleState = self.plant.state  # the plant's state at the current tick
        self.wind: WindModel | None = None
        self._apply_wind()
        # -- flight core ---------------------------------------------------------------------------
        self.controller = make_controller(config.controller, vehicle)
        self.store = ParamStore()
        try:
            self.store.register(*gain_param_defs(self.controller, self._on_gain_change))
        except ParamError as exc:
            raise AppError(f"--controller {config.controller}: {exc}") from None
        if hasattr(self.controller, "set_mass_estimation"):
            self.store.register(
                ParamDef(
                    "MPC_USE_HTE",
                    1.0 if self.controller.hover_thrust is not None else 0.0,
                    INT32,
                    0,
                    1,
                    "in-flight mass (hover thrust) estimate: 0 = nominal mass, 1 = estimate "
                    "(flightcore/control/hover_thrust.py)",
                    lambda _name, value: self.controller.set_mass_estimation(bool(value)),
                )
            )
        # PX4's hover throttle: what an offboard companion scales its normalised thrust by.
        self.store.register(
            ParamDef(
                "MPC_THR_HOVER",
                hover_thrust_normalised(vehicle),
                REAL32,
                0.05,
                0.95,
                "normalised collective thrust that hovers this vehicle, m g / (4 kT w_max^2) "
                "(what SET_ATTITUDE_TARGET thrust is scaled by; informational: this vehicle's own "
                "position loop uses its mass estimate)",
            )
        )
        # The simulated pack: stepped by the "battery" task, read by the commander through its port.
        self.battery = SimulatedBattery(self.store, vehicle.k_drag_nm_s2)
        self.commander = Commander(
            vehicle,
            config.home.lat_deg,
            config.home.lon_deg,
            config.home.alt_amsl_m,
            parameters=self.store,
            battery=self.battery,
        )
        try:
            for name, value in param_values.items():
                self.store.set(name, value)
            if params_file is not None:
                self.store.load_file(params_file)
        except ParamError as exc:
            raise AppError(f"--params {config.params_path}: {exc}") from None
        # -- the clock -----------------------------------------------------------------------------------
        self.scheduler = LockstepScheduler(1.0 / PLANT_RATE_HZ)
        self._dt = 1.0 / PLANT_RATE_HZ
        # -- sensors and the flight stack ----------------------------------------------------------
        # The simulated sensors feed the EKF; `--estimator truth` flies on the plant's state.
        self.sensors = self._make_sensors() if config.estimator == "ekf" else None
        self._frame: SensorFrame | None = None  # the samples of this tick, if the sensors ran
        self.stack = FlightStack(
            self.controller,
            make_estimator(config.estimator, self.commander.frame),
            self.commander,
            params=vehicle,
            guidance_rate_hz=COMMANDER_RATE_HZ,
            estimate_rate_hz=self._estimate_rate_hz(),
        )
        # -- MAVLink -------------------------------------------------------------------------------------
        self.server = self._make_server() if config.network else None
        self._rotor_cmd = (0.0, 0.0, 0.0, 0.0)
        self._rec = FlightRecorder()
        self._extras = _Extras()
        self._stop = threading.Event()
        self._opened = False
        self._closed = False
        self._build_schedule()

    # -- construction -------------------------------------------------------------------------------
    def _apply_wind(self) -> None:
        if self.config.wind.calm:
            return
        from sitl.wind import WindModel

        w = self.config.wind
        # Its own stream of random numbers (the sensors draw from `seed`), same seed -> same gusts.
        wind = self.wind = WindModel.from_config(
            w.speed_m_s, w.from_deg, w.gust_m_s, seed=self.config.seed + WIND_SEED_OFFSET
        )
        # Drag needs the vehicle's velocity: the state at the start of the current plant step.
        self.plant.disturbance = lambda t_s: wind.wrench(t_s, self._true.velocity_m_s)

    def _make_sensors(self):
        from sitl.sensors import SensorConfig, SensorSuite

        return SensorSuite(
            SensorConfig.preset(self.config.sensor_noise), self.commander.frame, seed=self.config.seed
        )

    def _estimate_rate_hz(self) -> float:
        """The controller reads the estimate only on its loop ticks, so the estimate is refreshed
        at its fastest loop's rate (inner, 500 Hz); an outer-loop tick between two refreshes
        (200 Hz: every 5 ms) flies on an estimate 1 ms old, as an autopilot's would be. A rate
        that does not divide the plant's: every tick."""
        rate = max(self.controller.inner_rate_hz, self.controller.outer_rate_hz)
        try:
            self.scheduler.period_ticks(rate)
        except ValueError:
            return PLANT_RATE_HZ
        return rate

    def _make_server(self):
        from mavlink_bridge.connection import px4_sitl_links
        from mavlink_bridge.server import VehicleServer

        c = self.config
        unsigned = c.allow_unsigned
        links = px4_sitl_links(
            c.instance,
            gcs_port=c.gcs_remote_port,
            api_port=c.api_remote_port - c.instance,
            host=c.remote_address,
            bind_host=c.bind_address,
            signing_key=c.signing_key,
            gcs_accept_unsigned=unsigned in ("gcs", "all"),
            api_accept_unsigned=unsigned in ("api", "all"),
        )
        links = [replace(links[0], bind_port=c.gcs_local_port), replace(links[1], bind_port=c.api_local_port)]
        from mavlink_bridge.camera import CameraConfig
        from mavlink_bridge.telemetry import M

        backend = GroundTruthBackend(self.commander, lambda: self._true)
        server = VehicleServer(
            backend,
            links,
            camera=CameraConfig() if c.camera == "hero9" else None,
            tlog=c.tlog_path,
            system_id=c.system_id,
        )
        backend.wants_truth = partial(server.wants, M.MAVLINK_MSG_ID_HIL_STATE_QUATERNION)
        return server

    def _build_schedule(self) -> None:
        s = self.scheduler
        if self.sensors is not None:
            s.add("sensors", self.sensors.config.imu.rate_hz, self._sensor_task)
        if self.server is not None:
            s.add("mavlink", MAVLINK_RATE_HZ, self._mavlink_task)
        s.add("battery", COMMANDER_RATE_HZ, self._battery_task)  # before the commander reads it
        s.add("stack", PLANT_RATE_HZ, self._stack_task)
        if self.recording:
            s.add("log", self.config.log_rate_hz, self._log_task)
        s.add("plant", PLANT_RATE_HZ, self._plant_task)

    def _on_gain_change(self, name: str, value: float) -> None:
        """PARAM_SET FC_<GAIN>_<AXIS>: new base gains for that axis (validated by the gain type)."""
        field, axis = gain_param_field(name)
        base = self.controller.base_gains
        try:
            base[axis] = replace(base[axis], **{field: value})
        except (GainError, KeyError, TypeError) as exc:
            raise ValueError(str(exc)) from None

    # -- tasks (one tick each) -----------------------------------------------------------------------------
    def _sensor_task(self, t_s: float) -> None:
        assert self.sensors is not None  # scheduled only with the EKF's sensors
        self._frame = self.sensors.sample(self._true)

    def _mavlink_task(self, t_s: float) -> None:
        assert self.server is not None  # scheduled only with the network on
        self.server.poll(t_s)

    def _battery_task(self, t_s: float) -> None:
        self.battery.step(t_s, self._true.rotor_speed_rad_s, self.commander.armed)

    def _stack_task(self, t_s: float) -> None:
        frame, self._frame = self._frame, None
        if self.sensors is not None:  # the simulated ESCs report the rotors' speeds every tick
            esc = EscSample(t_s, self._true.rotor_speed_rad_s)
            # built directly: dataclasses.replace costs more than the rest of this task
            frame = (
                SensorFrame(esc=esc)
                if frame is None
                else SensorFrame(frame.imu, frame.gps, frame.baro, frame.mag, esc)
            )
        self._rotor_cmd = self.stack.step(t_s, frame, self._true)

    def _log_task(self, t_s: float) -> None:
        stack = self.stack
        ref = stack.reference
        self._rec.append(t_s, self._true, ref, stack.output)
        x, est = self._extras, stack.estimate
        assert est is not None  # logged after the stack's first step
        x.est_pos.append(est.position_m)
        x.est_vel.append(est.velocity_m_s)
        x.est_eul.append(est.euler_rad)
        x.ref_yaw.append(math.nan if ref is None else ref.yaw_rad)
        x.mode.append(MODE_CODES[self.commander.mode])
        x.armed.append(self.commander.armed)

    def _plant_task(self, t_s: float) -> None:
        self._true = self.plant.step(self._rotor_cmd, self._dt)

    # -- the flight stack's parts ---------------------------------------------------------------
    @property
    def estimator(self):
        return self.stack.estimator

    @property
    def faults(self) -> int:
        """Controller ticks that held a faulted output (ControlOutput.fault)."""
        return self.stack.fault_ticks

    # -- running -----------------------------------------------------------------------------------
    @property
    def now_s(self) -> float:
        return self.scheduler.now_s

    def open(self) -> VehicleApp:
        if self.server is not None and not self._opened:
            try:
                self.server.open()
            except OSError as exc:
                raise AppError(
                    f"{exc} (is another vehicle or PX4 SITL running? try --instance N)", exit_code=1
                ) from None
        self._opened = True
        return self

    def ready_line(self) -> str:
        c = self.config
        if self.server is None:
            return ReadyLine("sitl", c.system_id).format()
        g, a = self.server.link("gcs"), self.server.link("api")
        return ReadyLine(
            "sitl",
            c.system_id,
            g.local_address,
            (c.remote_address, c.gcs_remote_port),
            a.local_address,
            (c.remote_address, c.api_remote_port),
        ).format()

    def request_stop(self) -> None:
        """Ask the run loop to stop at the next chunk boundary (thread- and signal-safe)."""
        self._stop.set()

    def run_for(
        self, duration_s: float, speed: float | None = None, until: Callable[[], bool] | None = None
    ) -> None:
        """Advance the simulated clock by `duration_s` (at `speed`, default the config's)."""
        self.run_until(self.now_s + duration_s, speed, until)

    def run_until(
        self, t_end_s: float, speed: float | None = None, until: Callable[[], bool] | None = None
    ) -> None:
        speed = self.config.speed if speed is None else speed
        pacer = Pacer(speed) if speed > 0.0 else None
        status = self._status_printer()

        def should_stop() -> bool:
            if status is not None:
                status()
            return self._stop.is_set() or (until is not None and until())

        self.scheduler.run_until(
            t_end_s, pacer=pacer, should_stop=should_stop, chunk_ticks=round(PLANT_RATE_HZ / MAVLINK_RATE_HZ)
        )
        self.achieved_speed = pacer.achieved_speed(self.now_s) if pacer else math.nan

    def _status_printer(self) -> Callable[[], None] | None:
        interval = self.config.status_interval_s
        if not interval or self.status_stream is None:
            return None
        last = [time.monotonic()]
        last_sim = [self.now_s]
        counter = [0]

        def maybe_print() -> None:
            counter[0] += 1
            # called once per chunk (one MAVLink poll, 10 ms): the wall clock every 250 ms simulated
            if counter[0] % 25:
                return
            now = time.monotonic()
            if now - last[0] < interval:
                return
            factor = (self.now_s - last_sim[0]) / (now - last[0])
            last[0], last_sim[0] = now, self.now_s
            try:
                print(self.status_line(factor), file=self.status_stream, flush=True)
            except (OSError, ValueError):  # closed stream: keep flying
                pass

        return maybe_print

    def status_line(self, factor: float | None = None) -> str:
        t = self.commander.telemetry()
        n, e, d = t.position_ned_m
        speed = f" x{factor:.1f}" if factor is not None else ""
        return (
            f"sitl t={self.now_s:8.1f}s{speed} {_fmt_mode(t.mode):<13} "
            f"{'ARMED   ' if t.armed else 'disarmed'} N {n:7.2f} E {e:7.2f} alt {-d:6.2f} m "
            f"batt {t.battery_remaining_pct:3d}% {t.battery_voltage_v:5.2f} V"
        )

    def close(self) -> None:
        """Close the sockets, flush the tlog, write the flight log (idempotent)."""
        if self._closed:
            return
        self._closed = True
        if self.server is not None:
            self.server.close()
        if self.config.log_path is not None:
            write_flight_log(self.flight_log(), self.config.log_path, self._extra_columns())

    def __enter__(self) -> VehicleApp:
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    # -- logs ---------------------------------------------------------------------------------------
    def flight_log(self) -> SimLog:
        """The flight-core log so far as a `flightcore.loop.SimLog` (true state at log rate)."""
        if not self.recording:
            raise AppError("this vehicle keeps no flight log (build it with record=True or --log)")
        c = self.config
        return self._rec.log(
            self.controller,
            plant_name=c.plant,
            fault_ticks=self.faults,
            meta={
                "source": "sitl run",
                "log_rate_hz": c.log_rate_hz,
                "seed": c.seed,
                "estimator": c.estimator,
                "sensor_noise": c.sensor_noise,
                "home": (c.home.lat_deg, c.home.lon_deg, c.home.alt_amsl_m),
            },
        )

    def log_arrays(self) -> dict[str, np.ndarray]:
        """The flight log as name -> array, as `sitl.flight_log.load_flight_log` reads it back."""
        return log_arrays(self.flight_log(), self._extra_columns())

    def _extra_columns(self) -> dict[str, np.ndarray]:
        x = self._extras
        n = len(x.mode)
        return {
            "est_position": np.array(x.est_pos, dtype=float).reshape(n, 3),
            "est_velocity": np.array(x.est_vel, dtype=float).reshape(n, 3),
            "est_euler": np.array(x.est_eul, dtype=float).reshape(n, 3),
            "ref_yaw": np.array(x.ref_yaw, dtype=float),
            "mode": np.array(x.mode, dtype=np.int16),
            "armed": np.array(x.armed, dtype=bool),
        }

    def link_counters(self) -> dict:
        return self.server.counters() if self.server is not None else {}


# ------------------------------------------------------------------------------------------------
# `sitl run`
# ------------------------------------------------------------------------------------------------
def run_app(config: AppConfig, stream: TextIO = sys.stderr) -> int:
    """Build, open and fly the vehicle until --duration or SIGINT/SIGTERM; 0 on a clean stop."""
    app = VehicleApp(config, status_stream=stream if config.status_interval_s else None)
    previous = {}

    def on_signal(signum, _frame) -> None:
        app.request_stop()

    for sig in (signal.SIGINT, signal.SIGTERM):
        previous[sig] = signal.signal(sig, on_signal)
    try:
        app.open()
        print(app.ready_line(), file=stream, flush=True)
        app.run_until(config.duration_s)
    except AppError:
        raise
    except Exception:  # a bug, not bad input: say where, keep the logs (closed below)
        print(
            f"sitl: internal error at t={app.now_s:.3f} s simulated; logs are flushed:\n"
            f"{traceback.format_exc()}",
            file=stream,
            flush=True,
        )
        return 1
    finally:
        app.close()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    counters = app.link_counters()
    bad = counters.get("bad_frames", 0) if isinstance(counters, dict) else 0
    print(f"sitl: stopped at t={app.now_s:.1f} s simulated; bad frames {bad}", file=stream, flush=True)
    return 0
