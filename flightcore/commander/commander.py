"""The commander: PX4's vehicle logic (modes, arming, landing, failsafes, missions, offboard) with
no I/O and no MAVLink encoding. It implements `flightcore.api.vehicle.VehicleBackend` (every
port the MAVLink services use) and is the guidance of the flight stack
(`flightcore.vehicle.FlightStack`), which once per commander tick calls

    ref = commander.update(t_s, estimate, rotor_speed_rad_s, gps=latest_gps_sample)

and applies the motor policy: no reference -> motors stopped (disarmed) or idling (armed on the
ground), a reference -> the controller tracks it.

Time is always an argument (`t_s`, seconds since boot); commands arriving between ticks act at the
time of the last tick. Frames: ENU/FLU inside, with the local origin at home (z = 0 on the home
ground); NED/FRD only in `telemetry()` and in decoding offboard setpoints (`frames.py`).
Every public method is quick and never raises for bad input: refusals are results with reasons.
A lock makes the public methods safe to call from a MAVLink thread beside the simulation loop.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Iterable, Sequence
from dataclasses import replace
from typing import TypeGuard

from flightcore import rotations
from flightcore.api.parameters import ParamDef, ParamStore
from flightcore.api.vehicle import (
    CommandOutcome,
    CommandResult,
    CoordinateFrame,
    FlightMode,
    MissionCheck,
    MissionItem,
    MissionOutcome,
    OffboardSetpoint,
    SensorHealth,
    VehicleEvent,
    VehicleTelemetry,
)
from flightcore.commander import frames
from flightcore.commander.arming import ArmingContext, AutoDisarm, arming_failures
from flightcore.commander.battery import BatteryPort, BatteryReading, NotMeasured
from flightcore.commander.camera import CAMERA_COMMANDS, CameraTrigger, CapturePose
from flightcore.commander.failsafe import (
    SEV_CRITICAL,
    SEV_INFO,
    SEV_NOTICE,
    SEV_WARNING,
    Action,
    FailsafeInputs,
    FailsafeMonitor,
)
from flightcore.commander.geo import GeoError, LocalFrame
from flightcore.commander.landing import LANDED_ON_GROUND, Intent, LandDetector
from flightcore.commander.mission import (
    MISSION_STATE_NO_MISSION,
    MissionExecutor,
    check_distances,
    check_mission,
)
from flightcore.commander.modes import ModeContext, arming_refusal_for_mode, mode_refusal
from flightcore.commander.navigator import Hold, Kinematic, Leg, SpeedLimits, landing_speed
from flightcore.commander.params import COMMANDER_PARAMS, ensure_registered
from flightcore.control.attitude_target import AttitudeSetpoint, thrust_from_normalised
from flightcore.estimation.samples import GpsSample
from flightcore.params import VehicleParams
from flightcore.types import ZERO3, Reference, Vec3, Vec4, VehicleState

MAX_RANGE_M = 50_000.0  # farthest target from home a command may set (horizontal)
MAX_HEIGHT_M = 10_000.0  # highest target above home
LAND_OVERSHOOT_M = 0.5  # how far below the estimated home ground a landing reference may go

# The POSITION_TARGET_TYPEMASK bits the commander reads itself (the bridge decodes the others)
_FORCE, _YAW_IGN, _YAW_RATE_IGN = 512, 1024, 2048  # afx..afz are a force; ignore yaw; ignore yaw rate


def _finite(*values: object) -> bool:
    """Every value is a finite real number (not a bool). Plain floats take the short path: the
    commander checks a whole state (16 values) per estimate, 500 times a second."""
    isfinite = math.isfinite
    for v in values:
        if type(v) is float:
            if not isfinite(v):
                return False
        elif not (isinstance(v, (int, float)) and not isinstance(v, bool) and isfinite(v)):
            return False
    return True


def _given(v: object) -> TypeGuard[float]:
    """MAVLink 'not set' is NaN (or None from the decoder)."""
    return v is not None and isinstance(v, (int, float)) and not math.isnan(v)


class _MissionPort:
    """The `MissionHost` view of the commander (keeps the executor's needs off the public API)."""

    def __init__(self, c: Commander) -> None:
        self._c = c

    @property
    def t_s(self) -> float:
        return self._c._t_s

    @property
    def landed(self) -> bool:
        return self._c._land.state == LANDED_ON_GROUND

    def position(self) -> Vec3:
        return self._c._estimate.position_m

    def yaw(self) -> float:
        return self._c._ref_yaw()

    def param(self, name: str) -> float:
        return self._c._p(name)

    def start_leg(self, target: Vec3, yaw: float | None, takeoff: bool = False) -> None:
        self._c._start_leg(target, yaw, takeoff=takeoff)

    def leg_done(self) -> bool:
        return self._c._leg_done()

    def hold_here(self) -> None:
        self._c._hold_here()

    def start_land(self) -> None:
        self._c._start_land()

    def set_cruise(self, speed_m_s: float | None) -> None:
        self._c._cruise_override = None if speed_m_s is None else min(speed_m_s, self._c._p("MPC_XY_VEL_MAX"))

    def camera_command(self, command: int, params: tuple[float, ...]) -> None:
        r = self._c._camera.command(command, params)
        if r.result != CommandOutcome.ACCEPTED:
            self._c._say(SEV_WARNING, f"Mission camera item refused: {r.reason}")

    def reached(self, seq: int) -> None:
        self._c._events.append(VehicleEvent("mission_item_reached", {"seq": seq}))

    def finished(self, return_to_launch: bool) -> None:
        self._c._mission_finished(return_to_launch)

    def abandoned(self, reason: str) -> None:
        self._c._say(SEV_CRITICAL, reason)
        self._c._set_mode_internal(FlightMode.AUTO_LOITER)


class Commander:
    """PX4-like vehicle logic. See the module docstring for how the app drives it."""

    def __init__(
        self,
        vehicle: VehicleParams,
        home_lat_deg: float,
        home_lon_deg: float,
        home_alt_amsl_m: float,
        *,
        parameters: ParamStore | None = None,
        extra_params: Iterable[ParamDef] = (),
        battery: BatteryPort | None = None,
        start_time_s: float = 0.0,
        initial_mode: FlightMode = FlightMode.AUTO_LOITER,
    ) -> None:
        self.vehicle = vehicle
        self.frame = LocalFrame(home_lat_deg, home_lon_deg, home_alt_amsl_m)
        self._store = ensure_registered(
            parameters if parameters is not None else ParamStore(), (*COMMANDER_PARAMS, *extra_params)
        )
        self._lock = threading.RLock()
        self._t_s = float(start_time_s)
        self._armed = False
        self._mode = initial_mode
        self._estimate = VehicleState.at_rest(t_s=self._t_s)
        self._estimate_t_s = self._t_s  # time of _estimate (observe_estimate may be newer than _t_s)
        # Not ready until the first update() brings an estimator's word (PX4: no arming before
        # the EKF reports a valid attitude and position).
        self._estimator_healthy = False
        self._health = SensorHealth()
        self._gps: GpsSample | None = None
        self._land = LandDetector()
        self._autodisarm = AutoDisarm()
        self._failsafe = FailsafeMonitor()
        self._camera = CameraTrigger()
        # The battery is measured, never simulated here (flightcore.commander.battery).
        self._battery_port: BatteryPort = battery if battery is not None else NotMeasured()
        self._battery = BatteryReading(self._t_s)
        self._events: list[VehicleEvent] = []
        self._mission_items: tuple[MissionItem, ...] = ()
        self._mission = MissionExecutor((), self.frame)
        self._port = _MissionPort(self)
        self._last_gcs_hb_s: float | None = None
        self._offboard: OffboardSetpoint | None = None
        self._offboard_rx_s: float | None = None  # commander time the last valid setpoint arrived
        self._offboard_applied: OffboardSetpoint | None = None
        self._attitude_sp: AttitudeSetpoint | None = None  # offboard attitude / rate target (ENU)
        self._source: Leg | Kinematic | Hold | None = None
        self._intent = Intent.IDLE
        self._last_ref: Reference | None = None
        self._cruise_override: float | None = None
        self._takeoff_target_z: float | None = None
        self._rtl_phase: str | None = None
        self._rtl_wait_until = 0.0
        self._throttle = 0.0
        self._takeoff_yaw: float | None = None
        self._said_once: set[str] = set()
        self._failsafe_active = False
        self._battery = self._read_battery()

    # ==========================================================================================
    # VehicleBackend: parameters, state, events
    # ==========================================================================================
    @property
    def parameters(self) -> ParamStore:
        return self._store

    @property
    def armed(self) -> bool:
        return self._armed

    @property
    def mode(self) -> FlightMode:
        return self._mode

    @property
    def landed_state(self) -> int:
        return self._land.state

    @property
    def battery(self) -> BatteryReading:
        """The battery reading the last update() took (NaN fields: not measured)."""
        return self._battery

    @property
    def mission_executor(self) -> MissionExecutor:
        return self._mission

    @property
    def attitude_setpoint(self) -> AttitudeSetpoint | None:
        """In OFFBOARD on an attitude or body-rate target (SET_ATTITUDE_TARGET): the setpoint
        the attitude loop flies, bypassing the position loop, as PX4 does (its mc_pos_control
        is off in that offboard mode); else None. The reference `update` returns meanwhile
        follows the estimate, so leaving OFFBOARD brakes and holds from the current motion."""
        with self._lock:
            if self._armed and self._mode is FlightMode.OFFBOARD:
                return self._attitude_sp
            return None

    def drain_events(self) -> Sequence[VehicleEvent]:
        with self._lock:
            out, self._events = self._events, []
            return out

    def on_gcs_heartbeat(self, time_s: float) -> None:
        with self._lock:
            if _finite(time_s):
                self._last_gcs_hb_s = max(float(time_s), self._last_gcs_hb_s or -math.inf)

    def observe_estimate(self, t_s: float, estimate: VehicleState) -> None:
        """A fresher estimate between `update` ticks, for telemetry only (PX4 streams
        LOCAL_POSITION_NED / ATTITUDE from the estimator's latest output, not at the commander's
        rate: an offboard companion's position loop flies on it). The vehicle logic still runs
        on what `update` gets."""
        with self._lock:
            if self._state_ok(estimate) and _finite(t_s) and t_s >= self._estimate_t_s:
                self._estimate = estimate
                self._estimate_t_s = float(t_s)

    def telemetry(self) -> VehicleTelemetry:
        with self._lock:
            e = self._estimate
            pos_ned = frames.enu_to_ned(e.position_m)
            vel_ned = frames.enu_to_ned(e.velocity_m_s)
            rpy = frames.euler_enu_to_ned(e.euler_rad)
            q = rotations.quaternion_from_euler(*rpy)
            lat, lon, alt = self._geodetic(e.position_m)
            g = self._gps
            b = self._battery
            ms = self._mission
            heading = int(round(math.degrees(rpy[2]))) % 360
            return VehicleTelemetry(
                time_boot_ms=int(max(self._t_s, self._estimate_t_s) * 1000.0),
                armed=self._armed,
                mode=self._mode,
                landed_state=self._land.state,
                position_ned_m=pos_ned,
                velocity_ned_m_s=vel_ned,
                attitude_rpy_rad=rpy,
                body_rate_frd_rad_s=frames.flu_to_frd(e.body_rate_rad_s),
                attitude_quaternion=q,
                lat_deg=lat,
                lon_deg=lon,
                alt_amsl_m=alt,
                relative_alt_m=alt - self.frame.home_alt_m,
                home_lat_deg=self.frame.home_lat_deg,
                home_lon_deg=self.frame.home_lon_deg,
                home_alt_amsl_m=self.frame.home_alt_m,
                gps_fix_type=g.fix_type if g else 3,
                gps_satellites=g.satellites if g else 10,
                gps_lat_deg=g.lat_deg if g else lat,
                gps_lon_deg=g.lon_deg if g else lon,
                gps_alt_amsl_m=g.alt_amsl_m if g else alt,
                gps_eph_m=g.eph_m if g else 0.9,
                gps_epv_m=g.epv_m if g else 1.78,
                battery_voltage_v=b.voltage_v,
                battery_current_a=b.current_a,
                battery_remaining_pct=int(round(b.remaining * 100.0)) if b.measured else -1,
                battery_consumed_mah=b.consumed_mah,
                throttle_pct=int(round(self._throttle * 100.0)),
                health=self._health_now(),
                mission_current_seq=ms.current,
                mission_count=len(self._mission_items),
                mission_state=ms.state if self._mission_items else MISSION_STATE_NO_MISSION,
                groundspeed_m_s=math.hypot(vel_ned[0], vel_ned[1]),
                climb_rate_m_s=-vel_ned[2],
                heading_deg=heading,
                failsafe=self._armed and self._failsafe_active,
            )

    # ==========================================================================================
    # VehicleBackend: commands
    # ==========================================================================================
    def arm(self, force: bool = False) -> CommandResult:
        with self._lock:
            if self._armed:
                return CommandResult(CommandOutcome.ACCEPTED)
            if not force:
                failures = self._arming_failures()
                if failures:
                    for f in failures:
                        self._say(SEV_CRITICAL, f)
                    return CommandResult(CommandOutcome.TEMPORARILY_REJECTED, "; ".join(failures))
            self._do_arm(forced=force)
            return CommandResult(CommandOutcome.ACCEPTED)

    def disarm(self, force: bool = False) -> CommandResult:
        with self._lock:
            if not self._armed:
                return CommandResult(CommandOutcome.ACCEPTED)
            if not force and self._land.state != LANDED_ON_GROUND:
                reason = "Disarming denied: not landed"
                self._say(SEV_CRITICAL, reason)
                return CommandResult(CommandOutcome.TEMPORARILY_REJECTED, reason)
            self._do_disarm("Disarmed by external command" + (" (forced)" if force else ""))
            return CommandResult(CommandOutcome.ACCEPTED)

    def set_mode(self, mode: FlightMode) -> CommandResult:
        with self._lock:
            if not isinstance(mode, FlightMode):
                return CommandResult(CommandOutcome.DENIED, f"not a flight mode: {mode!r}")
            if mode is self._mode:
                return CommandResult(CommandOutcome.ACCEPTED)
            problem = mode_refusal(mode, self._mode_context())
            if problem:
                self._say(SEV_CRITICAL, problem)
                code = (
                    CommandOutcome.TEMPORARILY_REJECTED
                    if mode
                    in (
                        FlightMode.POSCTL,
                        FlightMode.AUTO_TAKEOFF,
                        FlightMode.AUTO_LOITER,
                        FlightMode.AUTO_MISSION,
                        FlightMode.AUTO_RTL,
                        FlightMode.AUTO_LAND,
                        FlightMode.OFFBOARD,
                    )
                    else CommandOutcome.UNSUPPORTED
                )
                return CommandResult(code, problem)
            self._failsafe_active = False
            self._enter_mode(mode)
            return CommandResult(CommandOutcome.ACCEPTED)

    def takeoff(
        self,
        altitude_amsl_m: float | None = None,
        yaw_rad: float | None = None,
        lat_deg: float | None = None,
        lon_deg: float | None = None,
    ) -> CommandResult:
        with self._lock:
            for name, v in (
                ("altitude", altitude_amsl_m),
                ("yaw", yaw_rad),
                ("latitude", lat_deg),
                ("longitude", lon_deg),
            ):
                if v is not None and (not isinstance(v, (int, float)) or math.isinf(v)):
                    return CommandResult(CommandOutcome.DENIED, f"takeoff: {name} {v!r} is not a number")
            here_z = self._estimate.position_m[2]
            if _given(altitude_amsl_m):
                target_z = float(altitude_amsl_m) - self.frame.home_alt_m
            else:
                # PX4: NaN altitude = current altitude + MIS_TAKEOFF_ALT (contract section 3b);
                # on the ground "current" is the home ground, not the estimate's noise.
                base = 0.0 if self._land.state == LANDED_ON_GROUND else here_z
                target_z = base + self._p("MIS_TAKEOFF_ALT")
            if not 0.0 <= target_z <= MAX_HEIGHT_M:
                return CommandResult(
                    CommandOutcome.DENIED,
                    f"takeoff: altitude {target_z:.1f} m above home is out of range [0, {MAX_HEIGHT_M:.0f}]",
                )
            if target_z < here_z + 0.5 and self._land.state == LANDED_ON_GROUND:
                reason = f"Takeoff denied: target {target_z:.1f} m is not above the vehicle ({here_z:.1f} m)"
                self._say(SEV_CRITICAL, reason)
                return CommandResult(CommandOutcome.DENIED, reason)
            problem = mode_refusal(FlightMode.AUTO_TAKEOFF, self._mode_context())
            if problem:
                self._say(SEV_CRITICAL, problem)
                return CommandResult(CommandOutcome.TEMPORARILY_REJECTED, problem)
            self._takeoff_target_z = target_z
            self._takeoff_yaw = frames.yaw_ned_to_enu(yaw_rad) if _given(yaw_rad) else None
            self._enter_mode(FlightMode.AUTO_TAKEOFF, force_restart=True)
            return CommandResult(CommandOutcome.ACCEPTED)

    def land(self) -> CommandResult:
        return self.set_mode(FlightMode.AUTO_LAND)

    def return_to_launch(self) -> CommandResult:
        return self.set_mode(FlightMode.AUTO_RTL)

    def start_mission(self, first_seq: int = 0, last_seq: int = -1) -> CommandResult:
        with self._lock:
            if not self._mission.valid:
                reason = "Mission start denied: no valid mission"
                self._say(SEV_CRITICAL, reason)
                return CommandResult(CommandOutcome.DENIED, reason)
            if _finite(first_seq) and 0 <= int(first_seq) < len(self._mission_items):
                self._mission.set_current(int(first_seq))
            if self._mode is not FlightMode.AUTO_MISSION:
                r = self.set_mode(FlightMode.AUTO_MISSION)
                if r.result != CommandOutcome.ACCEPTED:
                    return r
            if not self._armed:  # PX4's MISSION_START arms (contract section 3b)
                r = self.arm()
                if r.result != CommandOutcome.ACCEPTED:
                    return r
            return CommandResult(CommandOutcome.ACCEPTED)

    def set_mission_current(self, seq: int) -> CommandResult:
        with self._lock:
            if not _finite(seq) or not self._mission.set_current(int(seq)):
                return CommandResult(
                    CommandOutcome.DENIED,
                    f"mission item {seq!r} does not exist ({len(self._mission_items)} items)",
                )
            if self._mode is FlightMode.AUTO_MISSION and self._armed:
                self._mission.start()
            return CommandResult(CommandOutcome.ACCEPTED)

    def reposition(
        self,
        lat_deg: float | None,
        lon_deg: float | None,
        alt_amsl_m: float | None,
        yaw_rad: float | None = None,
        ground_speed_m_s: float | None = None,
    ) -> CommandResult:
        with self._lock:
            for name, v in (
                ("latitude", lat_deg),
                ("longitude", lon_deg),
                ("altitude", alt_amsl_m),
                ("yaw", yaw_rad),
                ("speed", ground_speed_m_s),
            ):
                if v is not None and (not isinstance(v, (int, float)) or math.isinf(v)):
                    return CommandResult(CommandOutcome.DENIED, f"reposition: {name} {v!r} is not a number")
            if not self._armed or self._land.state == LANDED_ON_GROUND:
                return CommandResult(
                    CommandOutcome.TEMPORARILY_REJECTED, "Reposition denied: vehicle not flying"
                )
            here = self._ref_position()
            x, y, z = here
            if _given(lat_deg) and _given(lon_deg):
                try:
                    x, y, _ = self.frame.to_local(float(lat_deg), float(lon_deg), self.frame.home_alt_m)
                except GeoError as exc:
                    return CommandResult(CommandOutcome.DENIED, f"reposition: {exc}")
            if _given(alt_amsl_m):
                z = float(alt_amsl_m) - self.frame.home_alt_m
                if not 0.0 <= z <= MAX_HEIGHT_M:
                    return CommandResult(
                        CommandOutcome.DENIED,
                        f"reposition: altitude {alt_amsl_m} m AMSL is below home "
                        f"or more than {MAX_HEIGHT_M:.0f} m above it",
                    )
            if math.hypot(x, y) > MAX_RANGE_M:
                return CommandResult(
                    CommandOutcome.DENIED,
                    f"reposition: target {math.hypot(x, y) / 1000:.1f} km from home "
                    f"is beyond {MAX_RANGE_M / 1000:.0f} km",
                )
            yaw = frames.yaw_ned_to_enu(yaw_rad) if _given(yaw_rad) else None
            if self._mode is not FlightMode.AUTO_LOITER:
                self._set_mode_internal(FlightMode.AUTO_LOITER)
            speed = float(ground_speed_m_s) if _given(ground_speed_m_s) and ground_speed_m_s > 0 else None
            self._start_leg((x, y, z), yaw, speed_override=speed)
            return CommandResult(CommandOutcome.ACCEPTED)

    def change_speed(self, speed_m_s: float) -> CommandResult:
        with self._lock:
            if not _finite(speed_m_s):
                return CommandResult(CommandOutcome.DENIED, f"change speed: {speed_m_s!r} is not a number")
            if speed_m_s <= 0.0:  # -1: back to the default
                self._cruise_override = None
            else:
                self._cruise_override = min(float(speed_m_s), self._p("MPC_XY_VEL_MAX"))
            return CommandResult(CommandOutcome.ACCEPTED)

    def camera_command(self, command: int, params: tuple[float, ...]) -> CommandResult:
        with self._lock:
            try:
                values = tuple(float(v) if v is not None else math.nan for v in params)
            except (TypeError, ValueError):
                return CommandResult(
                    CommandOutcome.DENIED, f"camera command {command}: parameters are not numbers"
                )
            if command not in CAMERA_COMMANDS:
                return CommandResult(CommandOutcome.UNSUPPORTED, f"camera command {command} not supported")
            return self._camera.command(command, values)

    # ==========================================================================================
    # VehicleBackend: offboard
    # ==========================================================================================
    def offboard_setpoint(self, setpoint: OffboardSetpoint) -> None:
        with self._lock:
            problem = self._offboard_problem(setpoint)
            if problem:
                self._say(SEV_WARNING, f"Offboard setpoint rejected: {problem}", once_key=problem)
                return
            self._offboard = setpoint
            self._offboard_rx_s = self._t_s
            if (
                self._armed
                and self._mode is FlightMode.OFFBOARD
                and (setpoint.attitude_quaternion is not None or setpoint.body_rate_rad_s is not None)
            ):
                # Straight to the attitude loop, not at the next commander tick (PX4 publishes
                # the attitude setpoint as the message arrives): 20 ms less delay.
                self._offboard_applied = setpoint
                self._attitude_sp = self._attitude_setpoint_of(setpoint)

    def _offboard_problem(self, sp: OffboardSetpoint) -> str:
        if not isinstance(sp, OffboardSetpoint):
            return "not a setpoint"
        if sp.attitude_quaternion is not None or sp.body_rate_rad_s is not None or sp.thrust is not None:
            # SET_ATTITUDE_TARGET: attitude + thrust, or (attitude ignored) body rates + thrust;
            # a rate axis the mask ignores is NaN (flown as 0 rad/s when only rates are given).
            if sp.attitude_quaternion is not None:
                if not _finite(*sp.attitude_quaternion):
                    return "attitude quaternion is not finite"
                try:
                    rotations.euler_from_quaternion(sp.attitude_quaternion)
                except ValueError as exc:
                    return str(exc)
            elif (
                sp.body_rate_rad_s is None
                or len(sp.body_rate_rad_s) != 3
                or all(not _given(r) for r in sp.body_rate_rad_s)
            ):
                return "attitude target with neither attitude nor body rates"
            if sp.body_rate_rad_s is not None:
                for r in sp.body_rate_rad_s:
                    if not isinstance(r, (int, float)) or math.isinf(r) or (_given(r) and abs(r) > 100.0):
                        return f"body rates {sp.body_rate_rad_s!r} out of range"
            if not (sp.thrust is not None and _finite(sp.thrust) and 0.0 <= sp.thrust <= 1.0):
                return f"thrust {sp.thrust!r} must be in [0, 1] (throttle may not be ignored)"
            return ""
        if sp.lat_deg is not None or sp.lon_deg is not None:
            if not (
                sp.lat_deg is not None
                and sp.lon_deg is not None
                and _finite(sp.lat_deg, sp.lon_deg)
                and -90 <= sp.lat_deg <= 90
                and -180 <= sp.lon_deg <= 360
            ):
                return f"global setpoint lat/lon {sp.lat_deg!r}, {sp.lon_deg!r} invalid"
            if sp.alt_m is not None and not (
                isinstance(sp.alt_m, (int, float)) and (math.isnan(sp.alt_m) or abs(sp.alt_m) < MAX_RANGE_M)
            ):
                return f"global setpoint altitude {sp.alt_m!r} invalid"
            try:
                x, y, _ = self.frame.to_local(sp.lat_deg, sp.lon_deg, self.frame.home_alt_m)
            except GeoError as exc:
                return str(exc)
            if math.hypot(x, y) > MAX_RANGE_M:
                return "global setpoint too far from home"
            return ""
        groups = [
            g for g in (sp.position_ned_m, sp.velocity_ned_m_s, sp.acceleration_ned_m_s2) if g is not None
        ]
        if not groups:
            return "no position, velocity or acceleration"
        for g in groups:
            if len(g) != 3 or not _finite(*g):
                return f"non-finite setpoint component in {g!r}"
            if max(abs(c) for c in g) > MAX_RANGE_M:
                return f"setpoint component out of range in {g!r}"
        if sp.type_mask & _FORCE and sp.acceleration_ned_m_s2 is not None:
            return "force setpoints are not supported"
        if sp.frame not in (
            CoordinateFrame.LOCAL_NED,
            CoordinateFrame.BODY_NED,
            CoordinateFrame.GLOBAL_INT,
            CoordinateFrame.GLOBAL_RELATIVE_ALT_INT,
            CoordinateFrame.GLOBAL_TERRAIN_ALT_INT,
        ):
            return f"coordinate frame {sp.frame} unsupported"
        for v in (sp.yaw_rad, sp.yaw_rate_rad_s):
            if v is not None and isinstance(v, float) and math.isinf(v):
                return "infinite yaw"
        return ""

    # ==========================================================================================
    # VehicleBackend: mission storage
    # ==========================================================================================
    def check_mission(self, items: Sequence[MissionItem]) -> MissionCheck:
        with self._lock:
            try:
                return self._mission_check(list(items))
            except Exception as exc:  # never raise into the protocol layer
                return MissionCheck(MissionOutcome.ERROR, f"mission check failed: {exc}")

    def set_mission(self, items: Sequence[MissionItem]) -> None:
        with self._lock:
            items = tuple(items)
            if self._mission_check(items).result != MissionOutcome.ACCEPTED:
                self._say(SEV_WARNING, "Mission not stored: it did not pass the upload check")
                return
            was_running = self._mode is FlightMode.AUTO_MISSION and self._armed
            self._mission_items = items
            self._mission = MissionExecutor(items, self.frame)
            if was_running:
                self._say(SEV_NOTICE, "Mission changed in flight, holding")
                self._set_mode_internal(FlightMode.AUTO_LOITER)

    def _mission_check(self, items: Sequence[MissionItem]) -> MissionCheck:
        """The upload check plus the waypoint-distance limits (MIS_DIST_1WP, MIS_DIST_WPS)."""
        check = check_mission(items, self.frame.home_alt_m)
        if check.result != MissionOutcome.ACCEPTED:
            return check
        return (
            check_distances(items, self.frame, self._p("MIS_DIST_1WP"), self._p("MIS_DIST_WPS"), MAX_RANGE_M)
            or check
        )

    def mission(self) -> Sequence[MissionItem]:
        with self._lock:
            return self._mission_items

    def clear_mission(self) -> None:
        with self._lock:
            self._mission_items = ()
            self._mission = MissionExecutor((), self.frame)
            if self._mode is FlightMode.AUTO_MISSION:
                self._set_mode_internal(FlightMode.AUTO_LOITER)

    # ==========================================================================================
    # The per-tick entry point
    # ==========================================================================================
    def update(
        self,
        t_s: float,
        estimate: VehicleState,
        rotor_speed_rad_s: Vec4 | None = None,
        *,
        gps: GpsSample | None = None,
        estimator_healthy: bool = True,
        health: SensorHealth | None = None,
    ) -> Reference | None:
        """Advance the vehicle logic to `t_s` with the latest estimate; return the reference to
        track now, or None when the motors should stop (disarmed) or idle (armed on the ground).

        `rotor_speed_rad_s`: the rotors' actual speeds (throttle, land detector; default: the
        estimate's). The battery is read from the port given at construction.
        `gps`: the newest receiver fix (raw GPS telemetry, arming check), if one came in.
        """
        with self._lock:
            if not _finite(t_s):
                return self._last_ref if self._armed else None
            self._t_s = max(self._t_s, float(t_s))
            if self._state_ok(estimate):
                self._estimate = estimate
                self._estimate_t_s = max(self._estimate_t_s, self._t_s)
                self._estimator_healthy = bool(estimator_healthy)
            else:
                self._estimator_healthy = False
            if gps is not None:
                self._gps = gps
            if health is not None:
                self._health = health
            rotors = rotor_speed_rad_s if rotor_speed_rad_s is not None else self._estimate.rotor_speed_rad_s
            self._battery = self._read_battery()
            self._throttle = self._throttle_of(rotors) if self._armed else 0.0

            e = self._estimate
            before = self._land.state
            last = self._last_ref
            at_floor = (
                self._intent is Intent.LAND
                and last is not None
                and last.position_m[2] <= -LAND_OVERSHOOT_M + 1e-6
            )
            self._land.update(
                self._t_s,
                self._armed,
                e.position_m[2],
                e.velocity_m_s[2],
                math.hypot(e.velocity_m_s[0], e.velocity_m_s[1]),
                self._intent,
                thrust_ratio=self._thrust_ratio_of(rotors) if self._armed else 0.0,
                ref_at_floor=at_floor,
                ref_height_m=last.position_m[2] if last is not None else math.inf,
            )
            if before != self._land.state and self._land.state == LANDED_ON_GROUND and self._armed:
                self._say(SEV_INFO, "Landing detected")
            why = self._autodisarm.update(
                self._t_s,
                self._armed,
                self._land.state == LANDED_ON_GROUND,
                self._p("COM_DISARM_LAND"),
                self._p("COM_DISARM_PRFLT"),
            )
            if why:
                self._do_disarm(why)
                if self._mode in (FlightMode.AUTO_LAND, FlightMode.AUTO_RTL):
                    # Land and Return cannot be armed into; leave them so the next arm works
                    # (MAVSDK's arm() only leaves Mission and Return by itself).
                    self._mode = FlightMode.AUTO_LOITER

            self._run_failsafes()
            ref = self._run_mode()
            self._run_camera()
            self._last_ref = ref
            return ref

    # ==========================================================================================
    # internals
    # ==========================================================================================
    def _p(self, name: str) -> float:
        return float(self._store[name])

    def _say(self, severity: int, text: str, once_key: str | None = None) -> None:
        if once_key is not None:
            if once_key in self._said_once:
                return
            self._said_once.add(once_key)
        self._events.append(VehicleEvent("statustext", {"severity": severity, "text": text[:200]}))

    @staticmethod
    def _state_ok(s: object) -> bool:
        if not isinstance(s, VehicleState):
            return False
        try:
            return _finite(s.t_s, *s.position_m, *s.velocity_m_s, *s.euler_rad, *s.body_rate_rad_s)
        except TypeError:
            return False

    def _estimate_finite(self) -> bool:
        return self._state_ok(self._estimate)

    def _geodetic(self, position_m: Vec3) -> tuple[float, float, float]:
        try:
            return self.frame.to_geodetic(position_m)
        except GeoError:
            return self.frame.home_lat_deg, self.frame.home_lon_deg, self.frame.home_alt_m

    def _health_now(self) -> SensorHealth:
        h = self._health
        if not self._estimator_healthy:
            h = replace(h, local_position_ok=False, global_position_ok=False)
        if self._gps is not None and self._gps.fix_type < 3:
            h = replace(h, gps=False, global_position_ok=False)
        return replace(h, prearm_check=self._armed or not self._arming_failures())

    def _arming_failures(self) -> list[str]:
        mode_problem = arming_refusal_for_mode(self._mode, self._mode_context())
        return arming_failures(
            ArmingContext(
                estimator_healthy=self._estimator_healthy and self._estimate_finite(),
                gps_fix_type=self._gps.fix_type if self._gps else 3,
                gps_required=int(self._p("COM_ARM_WO_GPS")) == 0,
                home_set=True,
                battery_remaining=self._battery.remaining,
                battery_min=max(self._p("COM_ARM_BAT_MIN"), self._p("BAT_LOW_THR")),
                landed=self._land.state == LANDED_ON_GROUND,
                mode_can_arm=mode_problem is None,
                mode_reason=mode_problem or "",
            )
        )

    def _thrust_ratio_of(self, rotors: Vec4) -> float:
        """Collective thrust over hover thrust, sum w_i^2 / (4 w_hover^2) (eq. 3.5); NaN if unknown."""
        try:
            ratio = sum(w * w for w in rotors) / (4.0 * self.vehicle.hover_omega_rad_s**2)
        except (TypeError, ZeroDivisionError):
            return math.nan
        return ratio if math.isfinite(ratio) else math.nan

    def _throttle_of(self, rotors: Vec4) -> float:
        lo, hi = self.vehicle.omega_min_rad_s, self.vehicle.omega_max_rad_s
        try:
            mean = sum(abs(w) for w in rotors) / 4.0
        except TypeError:
            return 0.0
        return min(1.0, max(0.0, (mean - lo) / (hi - lo))) if math.isfinite(mean) else 0.0

    def _read_battery(self) -> BatteryReading:
        """The port's reading now; one that is not a reading, or names no usable charge, counts
        as not measured (a broken power module must not trip a failsafe nor crash the tick)."""
        try:
            r = self._battery_port.read(self._t_s)
        except (ArithmeticError, LookupError, OSError, TypeError, ValueError) as exc:  # reported, not raised
            self._say(SEV_WARNING, f"battery read failed: {exc}", once_key="battery-read")
            return BatteryReading(self._t_s)
        if not isinstance(r, BatteryReading):
            return BatteryReading(self._t_s)
        if not r.measured and not math.isnan(r.remaining):  # e.g. 1.7 or -inf: not a charge
            return replace(r, remaining=math.nan)
        return r

    def _mode_context(self) -> ModeContext:
        age = None if self._offboard_rx_s is None else self._t_s - self._offboard_rx_s
        return ModeContext(
            armed=self._armed,
            landed=self._land.state == LANDED_ON_GROUND,
            local_position_valid=self._estimator_healthy and self._estimate_finite(),
            home_set=True,
            mission_valid=self._mission.valid,
            offboard_setpoint_age_s=age,
            offboard_loss_timeout_s=self._p("COM_OF_LOSS_T"),
        )

    # -- arming ---------------------------------------------------------------------------------
    def _do_arm(self, forced: bool) -> None:
        self._armed = True
        self._autodisarm.on_arm(self._t_s)
        self._land.reset()
        self._say(SEV_INFO, "Armed by external command" + (" (forced)" if forced else ""))
        self._source, self._intent = None, Intent.IDLE
        self._enter_mode(self._mode, force_restart=True)

    def _do_disarm(self, why: str) -> None:
        self._armed = False
        self._failsafe_active = False
        self._source, self._intent, self._last_ref = None, Intent.IDLE, None
        self._rtl_phase = None
        self._takeoff_target_z, self._takeoff_yaw = None, None  # a new flight takes MIS_TAKEOFF_ALT
        self._say(SEV_INFO, why)
        if self._mode is FlightMode.AUTO_MISSION:
            self._mission.pause()
        self._land.reset()

    # -- modes ----------------------------------------------------------------------------------
    def _set_mode_internal(self, mode: FlightMode) -> None:
        """Mode change decided by the vehicle itself (failsafe, end of takeoff/mission)."""
        self._enter_mode(mode)

    def _enter_mode(self, mode: FlightMode, force_restart: bool = False) -> None:
        previous = self._mode
        self._mode = mode
        self._attitude_sp = None
        if previous is FlightMode.AUTO_MISSION and mode is not FlightMode.AUTO_MISSION:
            self._mission.pause()
        if mode is FlightMode.OFFBOARD:
            self._offboard_applied = None
        if not self._armed:
            if mode is not FlightMode.AUTO_TAKEOFF:
                self._takeoff_target_z = None
            return
        flying = self._land.state != LANDED_ON_GROUND
        if mode in (FlightMode.AUTO_LOITER, FlightMode.POSCTL):
            if flying:
                self._brake_and_hold()
            else:
                self._source, self._intent = None, Intent.IDLE
        elif mode is FlightMode.AUTO_TAKEOFF:
            z = self._takeoff_target_z
            if z is None:
                z = (self._estimate.position_m[2] if flying else 0.0) + self._p("MIS_TAKEOFF_ALT")
            if flying and z < self._estimate.position_m[2]:
                # PX4 navigator/takeoff.cpp: never descend for a takeoff; the current altitude is
                # the target, so the takeoff completes to Hold (issue 16 #7).
                self._say(SEV_CRITICAL, "Already higher than takeoff altitude")
                z = self._estimate.position_m[2]
            self._takeoff_target_z = z
            here = self._ref_position() if flying else self._estimate.position_m
            yaw = self._takeoff_yaw
            self._start_leg((here[0], here[1], max(z, here[2])), yaw, takeoff=True)
            self._say(SEV_INFO, f"Takeoff to {z:.1f} m above home")
        elif mode is FlightMode.AUTO_LAND:
            if flying:
                self._start_land()
                self._say(SEV_INFO, "Landing at current position")
            else:
                self._source, self._intent = None, Intent.IDLE
        elif mode is FlightMode.AUTO_RTL:
            if flying:
                self._rtl_phase = "climb"
                self._rtl_begin_phase()
            else:
                self._say(SEV_NOTICE, "Already landed, not executing RTL")
                self._source, self._intent = None, Intent.IDLE
        elif mode is FlightMode.AUTO_MISSION:
            if previous is not FlightMode.AUTO_MISSION or force_restart:
                self._mission.start()
                self._say(SEV_INFO, f"Executing mission from item {self._mission.current}")
        elif mode is FlightMode.OFFBOARD:
            if flying:
                self._brake_and_hold()

    def _mission_finished(self, return_to_launch: bool) -> None:
        if return_to_launch:
            self._say(SEV_INFO, "Mission finished, returning to launch")
            self._set_mode_internal(FlightMode.AUTO_RTL)
        elif self._land.state == LANDED_ON_GROUND:
            self._say(SEV_INFO, "Mission finished, landed")
        else:
            self._say(SEV_INFO, "Mission finished, loitering")
            self._set_mode_internal(FlightMode.AUTO_LOITER)

    # -- reference sources ----------------------------------------------------------------------
    def _limits(self, speed_override: float | None = None) -> SpeedLimits:
        cruise = speed_override or self._cruise_override or self._p("MPC_XY_CRUISE")
        return SpeedLimits(
            min(cruise, self._p("MPC_XY_VEL_MAX")),
            self._p("MPC_Z_VEL_MAX_UP"),
            self._p("MPC_Z_VEL_MAX_DN"),
            math.radians(self._p("MPC_YAWRAUTO_MAX")),
            self._p("MPC_ACC_HOR"),
            self._p("MPC_ACC_UP_MAX"),
        )

    def _ref_position(self) -> Vec3:
        return self._last_ref.position_m if self._last_ref is not None else self._estimate.position_m

    def _ref_yaw(self) -> float:
        return self._last_ref.yaw_rad if self._last_ref is not None else self._estimate.euler_rad[2]

    def _start_leg(
        self, target: Vec3, yaw: float | None, takeoff: bool = False, speed_override: float | None = None
    ) -> None:
        if self._last_ref is not None and self._land.state != LANDED_ON_GROUND:
            p0, v0 = self._last_ref.position_m, self._last_ref.velocity_m_s
        else:
            p0, v0 = self._estimate.position_m, ZERO3
        # Last line of defence (commands validate their targets): keep the leg finite.
        target = (
            max(-MAX_RANGE_M, min(MAX_RANGE_M, target[0])),
            max(-MAX_RANGE_M, min(MAX_RANGE_M, target[1])),
            max(-LAND_OVERSHOOT_M, min(MAX_HEIGHT_M, target[2])),
        )
        yaw0 = self._ref_yaw()
        limits = self._limits(speed_override)
        if takeoff:
            limits = replace(limits, up_m_s=min(self._p("MPC_TKO_SPEED"), limits.up_m_s))
        self._source = Leg(self._t_s, p0, v0, target, yaw0, yaw0 if yaw is None else yaw, limits)
        self._intent = Intent.TAKEOFF if takeoff else Intent.FLY

    def _leg_done(self) -> bool:
        return isinstance(self._source, Leg) and self._source.done(self._t_s)

    def _hold_here(self) -> None:
        self._source = Hold(self._ref_position(), self._ref_yaw())
        self._intent = Intent.FLY

    def _brake_and_hold(self) -> None:
        """Stop smoothly where the current motion brakes to (PX4's Hold/Position behaviour)."""
        if self._last_ref is None:
            self._hold_here()
            return
        p, v = self._last_ref.position_m, self._last_ref.velocity_m_s
        speed = math.sqrt(sum(c * c for c in v))
        if speed < 0.05:
            self._hold_here()
            return
        t_brake = speed / self._p("MPC_ACC_HOR")
        stop = tuple(p[i] + 0.5 * v[i] * t_brake for i in range(3))
        self._start_leg((stop[0], stop[1], max(stop[2], 0.0)), None)

    def _start_land(self) -> None:
        p = self._ref_position()
        v = self._last_ref.velocity_m_s if self._last_ref is not None else ZERO3
        # Keep descending through the estimate's zero (PX4 descends at MPC_LAND_SPEED until the land
        # detector fires): a vertical estimate error must not leave the vehicle hovering above
        # the ground or stop it short of it. The floor only bounds the reference.
        k = Kinematic(
            self._t_s,
            p,
            (v[0], v[1], v[2]),
            self._ref_yaw(),
            self._p("MPC_ACC_HOR"),
            self._p("MPC_ACC_UP_MAX"),
            floor_z_m=-LAND_OVERSHOOT_M,
        )
        k.command(v_cmd=(0.0, 0.0, -self._p("MPC_LAND_SPEED")))
        self._source = k
        self._intent = Intent.LAND

    def _land_vz(self, z: float) -> float:
        return -landing_speed(
            z,
            self._p("MPC_Z_VEL_MAX_DN"),
            self._p("MPC_LAND_SPEED"),
            self._p("MPC_LAND_ALT1"),
            self._p("MPC_LAND_ALT2"),
        )

    def _sample_source(self) -> Reference | None:
        s = self._source
        if s is None:
            return None
        if isinstance(s, Kinematic):
            return s.step(self._t_s, self._land_vz if self._intent is Intent.LAND else None)
        return s.sample(self._t_s)

    # -- per-mode behaviour ---------------------------------------------------------------------
    def _run_mode(self) -> Reference | None:
        if not self._armed:
            return None
        landed = self._land.state == LANDED_ON_GROUND
        m = self._mode
        if m is FlightMode.AUTO_TAKEOFF:
            if (
                self._leg_done()
                and self._takeoff_target_z is not None
                and abs(self._estimate.position_m[2] - self._takeoff_target_z)
                <= max(self._p("NAV_MC_ALT_RAD"), 0.05)
            ):
                self._say(SEV_INFO, "Takeoff complete, holding")
                self._takeoff_target_z, self._takeoff_yaw = None, None
                self._mode = FlightMode.AUTO_LOITER
                self._hold_here()
        elif m is FlightMode.AUTO_MISSION:
            self._mission.update(self._port)
        elif m is FlightMode.AUTO_RTL:
            self._run_rtl()
        elif m is FlightMode.OFFBOARD:
            self._run_offboard()
        elif (
            m in (FlightMode.AUTO_LOITER, FlightMode.POSCTL, FlightMode.AUTO_LAND)
            and landed
            and self._intent is not Intent.TAKEOFF
        ):
            self._source, self._intent = None, Intent.IDLE
        # OFFBOARD on an attitude target flies the companion's thrust, not a position reference
        # (PX4's mc_pos_control is off there): landed then means low commanded thrust, and the
        # companion's takeoff from the ground must not be idled away.
        attitude_offboard = m is FlightMode.OFFBOARD and self._attitude_sp is not None
        if landed and self._intent is Intent.FLY and not attitude_offboard:
            # Touchdown under a FLY reference (Hold or offboard put on the ground; issue 16 #3):
            # PX4's mc_pos_control idles once landed, so drop it; COM_DISARM_LAND follows.
            self._source, self._intent = None, Intent.IDLE
        if landed and self._intent is Intent.LAND:
            # Touchdown in any mode (AUTO_LAND, a mission's NAV_LAND, RTL's last phase): the
            # landing reference is dropped, so the motors idle (and auto-disarm follows after
            # COM_DISARM_LAND) instead of the controller chasing a reference below the ground.
            # Only a new takeoff command gives a reference again.
            self._source, self._intent = None, Intent.IDLE
        if landed and self._source is None:
            return None
        return self._sample_source()

    def _run_rtl(self) -> None:
        ph = self._rtl_phase
        if ph is None or ph == "land":
            return
        if ph == "wait":
            if self._p("RTL_LAND_DELAY") >= 0.0 and self._t_s >= self._rtl_wait_until:
                self._rtl_phase = "land"
                self._start_land()
            return
        if self._leg_done():
            self._rtl_phase = {"climb": "return", "return": "descend", "descend": "wait"}[ph]
            self._rtl_begin_phase()

    def _rtl_begin_phase(self) -> None:
        p = self._ref_position()
        ret_alt = max(p[2], self._p("RTL_RETURN_ALT"))
        ph = self._rtl_phase
        if ph == "climb":
            self._say(SEV_INFO, f"RTL: climbing to {ret_alt:.1f} m, then returning home")
            self._start_leg((p[0], p[1], ret_alt), None)
        elif ph == "return":
            self._start_leg((0.0, 0.0, p[2]), None)
        elif ph == "descend":
            self._start_leg((0.0, 0.0, min(p[2], self._p("RTL_DESCEND_ALT"))), None)
        elif ph == "wait":
            self._hold_here()
            self._rtl_wait_until = self._t_s + max(0.0, self._p("RTL_LAND_DELAY"))
            if self._p("RTL_LAND_DELAY") == 0.0:
                self._rtl_phase = "land"
                self._start_land()
                self._say(SEV_INFO, "RTL: landing at home")

    def _run_offboard(self) -> None:
        sp = self._offboard
        if sp is not None and (sp.attitude_quaternion is not None or sp.body_rate_rad_s is not None):
            if sp is not self._offboard_applied or self._attitude_sp is None:
                self._offboard_applied = sp
                self._attitude_sp = self._attitude_setpoint_of(sp)
            # The position loop is bypassed; its reference follows the vehicle so that leaving
            # OFFBOARD (Hold, a failsafe) brakes from the current motion, as PX4's does.
            e = self._estimate
            self._source = Hold(e.position_m, e.euler_rad[2], e.velocity_m_s)
            self._intent = Intent.FLY
            return
        self._attitude_sp = None
        if sp is None or sp is self._offboard_applied:
            return
        self._offboard_applied = sp
        p0 = self._ref_position()
        yaw_cmd = (
            frames.yaw_ned_to_enu(sp.yaw_rad) if _given(sp.yaw_rad) and not sp.type_mask & _YAW_IGN else None
        )
        yaw_rate = (
            -sp.yaw_rate_rad_s if _given(sp.yaw_rate_rad_s) and not sp.type_mask & _YAW_RATE_IGN else None
        )

        def to_enu(v: Vec3, frame: int) -> Vec3:
            if frame == CoordinateFrame.BODY_NED:  # rotate by heading only (PX4)
                yaw_ned = frames.euler_enu_to_ned(self._estimate.euler_rad)[2]
                c, s = math.cos(yaw_ned), math.sin(yaw_ned)
                v = (c * v[0] - s * v[1], s * v[0] + c * v[1], v[2])
            return frames.ned_to_enu(v)

        if sp.lat_deg is not None and sp.lon_deg is not None:  # both or neither (validated)
            try:
                x, y, _ = self.frame.to_local(sp.lat_deg, sp.lon_deg, self.frame.home_alt_m)
            except GeoError:
                return
            z: float = p0[2]
            if _given(sp.alt_m):
                # Terrain-relative = home-relative over a flat field (no terrain model).
                z = (
                    sp.alt_m
                    if sp.frame
                    in (CoordinateFrame.GLOBAL_RELATIVE_ALT_INT, CoordinateFrame.GLOBAL_TERRAIN_ALT_INT)
                    else sp.alt_m - self.frame.home_alt_m
                )
            self._offboard_goto((x, y, max(z, 0.0)), yaw_cmd)
            return
        pos = (
            to_enu(sp.position_ned_m, CoordinateFrame.LOCAL_NED)
            if sp.position_ned_m is not None and sp.frame != CoordinateFrame.BODY_NED
            else None
        )
        vel = to_enu(sp.velocity_ned_m_s, sp.frame) if sp.velocity_ned_m_s is not None else None
        acc = to_enu(sp.acceleration_ned_m_s2, sp.frame) if sp.acceleration_ned_m_s2 is not None else None
        if pos is not None and vel is not None:
            # Position with velocity feed-forward: the client streams a trajectory; track it as is.
            self._source = Hold(pos, yaw_cmd if yaw_cmd is not None else self._ref_yaw(), vel, acc or ZERO3)
            self._intent = Intent.FLY
        elif pos is not None:
            self._offboard_goto(pos, yaw_cmd)
        elif vel is not None:
            self._kinematic_source().command(v_cmd=vel, yaw=yaw_cmd, yaw_rate=yaw_rate)
        elif acc is not None:
            self._kinematic_source().command(a_cmd=acc, yaw=yaw_cmd, yaw_rate=yaw_rate)

    def _attitude_setpoint_of(self, sp: OffboardSetpoint) -> AttitudeSetpoint:
        """SET_ATTITUDE_TARGET (NED/FRD, normalised thrust) -> the attitude loop's setpoint (ENU/FLU,
        N): thrust as PX4 hands it to its mixer (`thrust_from_normalised`); with an attitude, a
        used body yaw rate is the yaw feed-forward (PX4's yaw_sp_move_rate); without one, the
        body rates (an ignored axis: 0 rad/s)."""
        assert sp.thrust is not None  # the setpoint check refuses a target without thrust
        u1 = thrust_from_normalised(float(sp.thrust), self.vehicle)
        rates = sp.body_rate_rad_s
        if sp.attitude_quaternion is not None:
            euler = frames.euler_ned_to_enu(rotations.euler_from_quaternion(sp.attitude_quaternion))
            yaw_rate = -rates[2] if rates is not None and _given(rates[2]) else 0.0
            return AttitudeSetpoint(u1, euler, yaw_rate)
        assert rates is not None  # the setpoint check refuses neither attitude nor body rates
        p, q, r = (float(v) if _given(v) else 0.0 for v in rates)
        return AttitudeSetpoint(u1, body_rate_rad_s=(p, -q, -r))  # FRD -> FLU

    def _offboard_goto(self, target: Vec3, yaw: float | None) -> None:
        s = self._source
        if (
            isinstance(s, Leg)
            and max(abs(a - b) for a, b in zip(s.target, target)) < 0.01
            and (yaw is None or abs(s.yaw_target - yaw) < 1e-3)
        ):
            return  # same target streamed again: keep the leg
        if self._land.state == LANDED_ON_GROUND and target[2] < self._land.config.ground_height_m:
            # On the ground and asked to stay there (or below): idle, no takeoff (PX4 takes off
            # only for a setpoint above the vehicle, mc_pos_control's takeoff state machine).
            self._source, self._intent = None, Intent.IDLE
            return
        self._start_leg(
            (target[0], target[1], max(target[2], 0.0)), yaw, takeoff=self._land.state == LANDED_ON_GROUND
        )

    def _kinematic_source(self) -> Kinematic:
        if not isinstance(self._source, Kinematic) or self._intent is Intent.LAND:
            p = self._ref_position()
            v = self._last_ref.velocity_m_s if self._last_ref is not None else ZERO3
            self._source = Kinematic(
                self._t_s,
                p,
                v,
                self._ref_yaw(),
                self._p("MPC_ACC_HOR"),
                self._p("MPC_ACC_UP_MAX"),
                floor_z_m=0.0,
                yaw_rate_max_rad_s=math.radians(self._p("MPC_YAWRAUTO_MAX")),
            )
        self._intent = Intent.FLY
        return self._source

    # -- failsafes --------------------------------------------------------------------------------
    def _run_failsafes(self) -> None:
        x = FailsafeInputs(
            self._t_s,
            self._armed,
            self._land.state == LANDED_ON_GROUND,
            self._mode,
            self._last_gcs_hb_s,
            self._offboard_rx_s,
            self._estimate.position_m,
            self._battery.remaining,
            self._estimator_healthy and self._estimate_finite(),
        )
        for d in self._failsafe.update(x, self._p):
            self._say(d.severity, d.text)
            self._apply_failsafe(d.action)

    def _apply_failsafe(self, action: Action) -> None:
        if action in (Action.NONE, Action.WARN):
            return
        self._failsafe_active = True
        if action in (Action.TERMINATE, Action.DISARM):
            self._do_disarm(
                "Flight termination: motors stopped" if action is Action.TERMINATE else "Disarmed by failsafe"
            )
            return
        target = {
            Action.POSITION: FlightMode.POSCTL,
            Action.HOLD: FlightMode.AUTO_LOITER,
            Action.RTL: FlightMode.AUTO_RTL,
            Action.LAND: FlightMode.AUTO_LAND,
        }[action]
        if target is not self._mode:
            self._set_mode_internal(target)

    # -- camera -----------------------------------------------------------------------------------
    def _run_camera(self) -> None:
        if not self._camera.busy:
            return
        e = self._estimate
        lat, lon, alt = self._geodetic(e.position_m)
        rpy = frames.euler_enu_to_ned(e.euler_rad)
        pose = CapturePose(
            self._t_s,
            e.position_m[0],
            e.position_m[1],
            lat,
            lon,
            alt,
            alt - self.frame.home_alt_m,
            rotations.quaternion_from_euler(*rpy),
        )
        self._events.extend(self._camera.update(pose))
