"""The flight stack: one object that every loop drives (lockstep studies, `sitl run`, the commander
tests, HIL, offboard). It owns the estimator, the guidance (commander or trajectory), the
reference it holds between guidance ticks, the landed state the controller is told, the controller
(with its mixer) and the motor policy; it takes a sensor sample and/or the true state and returns
the rotor commands.

    stack = FlightStack(controller, EkfEstimator(frame), commander, guidance_rate_hz=50.0,
                        estimate_rate_hz=500.0)
    rotor_cmd_rad_s = stack.step(t_s, sensors=frame_of_samples, truth=None)

Per step, in causal order (the caller supplies the clock: t_s, seconds since boot, monotonic):

    estimator   observe the samples that arrived (and the truth, if known)
    estimate    when due (estimate_rate_hz; None = every step): the state at t_s
    guidance    when due (guidance_rate_hz; None = every step): modes, failsafes, missions ->
                the reference, or None (motors stopped or idling)
    motors      the motor policy below -> rotor speeds (rad/s, the mixer's rotor order)

A guidance with an `attitude_setpoint` that is not None (the commander in OFFBOARD on
SET_ATTITUDE_TARGET) has the controller's attitude loop fly it (`attitude_loop`), bypassing the
position loop, as PX4 does; a guidance with `observe_estimate` is handed every fresh estimate (the
commander's telemetry then streams the latest estimate, as PX4's does, not the guidance tick's).

Motor policy (the one place that decides it; PX4's: disarmed = stopped, armed on the ground
without a setpoint = idle): no reference and disarmed -> 0; no reference and armed -> every rotor at
omega_min (idle); a reference -> the controller's rotor speeds, after a reset on the first flying
step of each flight (fresh integrators from the state at lift-off). The controller is told it is
landed (the mass estimate must not learn from a ground that holds the vehicle up) when the land
detector says ON_GROUND, or TAKEOFF/LANDING below GROUND_CONTACT_HEIGHT_M (PX4's hover thrust
estimator waits for 1 m above ground after take-off for the same reason). The estimator fuses its
on-ground constraint while the land detector says ON_GROUND and there is no reference.

Between guidance ticks the reference is held as a second-order extrapolation (p + v dt + a dt^2/2):
the controller's faster outer loop sees the smooth trajectory, not a 20 ms staircase.
"""

from __future__ import annotations

import enum
import math
from typing import TYPE_CHECKING, Any, Protocol, cast

from flightcore.commander.landing import LANDED_LANDING, LANDED_ON_GROUND, LANDED_TAKEOFF
from flightcore.control.base import Controller, ControlOutput
from flightcore.estimation.samples import GpsSample, SensorFrame
from flightcore.params import VehicleParams
from flightcore.types import Reference, Vec4, VehicleState
from flightcore.vehicle.estimator import Estimator
from flightcore.vehicle.guidance import Guidance

if TYPE_CHECKING:
    from flightcore.control.attitude_target import AttitudeSetpoint
    from flightcore.mixer import Mixer

# Below this estimated height (m above home) while taking off or landing the ground may still be
# touching the vehicle: the controller's mass estimate does not learn there.
GROUND_CONTACT_HEIGHT_M = 1.0
_EPS_T = 1e-9  # tolerance when deciding whether a periodic job is due (float step times)
_STOPPED: Vec4 = (0.0, 0.0, 0.0, 0.0)


class _AttitudeGuidance(Protocol):
    """A guidance with an offboard attitude setpoint (the commander)."""

    @property
    def attitude_setpoint(self) -> AttitudeSetpoint | None: ...


class _AttitudeLoop(Protocol):
    """A controller whose attitude loop can be driven alone (the cascade controllers)."""

    def attitude_loop(self, setpoint: AttitudeSetpoint, state: VehicleState, t_s: float) -> ControlOutput: ...


class MotorState(enum.Enum):
    STOPPED = "stopped"  # disarmed: every rotor at 0
    IDLE = "idle"  # armed on the ground without a reference: every rotor at omega_min
    FLYING = "flying"  # the controller's rotor speeds


def _period_s(rate_hz: float | None) -> float | None:
    if rate_hz is not None and not (
        isinstance(rate_hz, (int, float))
        and not isinstance(rate_hz, bool)
        and math.isfinite(rate_hz)
        and rate_hz > 0.0
    ):
        raise ValueError(f"rate must be a positive number of Hz or None (every step), got {rate_hz!r}")
    return None if rate_hz is None else 1.0 / float(rate_hz)


def _next_due(t_s: float, period_s: float) -> float:
    """The first multiple of period_s after t_s: a periodic job runs at the first step at or after
    each multiple (counted, not accumulated, so jittery step times never drift the schedule)."""
    return (math.floor((t_s + _EPS_T) / period_s) + 1.0) * period_s


def extrapolate(ref: Reference, dt: float) -> Reference:
    """The reference dt seconds after it was computed, along its own derivatives."""
    p, v, a = ref.position_m, ref.velocity_m_s, ref.acceleration_m_s2
    h = 0.5 * dt * dt
    return Reference(
        (p[0] + v[0] * dt + a[0] * h, p[1] + v[1] * dt + a[1] * h, p[2] + v[2] * dt + a[2] * h),
        (v[0] + a[0] * dt, v[1] + a[1] * dt, v[2] + a[2] * dt),
        a,
        ref.jerk_m_s3,
        ref.yaw_rad + ref.yaw_rate_rad_s * dt,
        ref.yaw_rate_rad_s,
        ref.yaw_acc_rad_s2,
    )


_FLYING = MotorState.FLYING


class FlightStack:
    """Estimator -> guidance -> controller -> motor commands, stepped by the caller's clock.

    controller: a `flightcore.control.base.Controller` (its `mixer`, if it has one, is the
    stack's); None for a stack whose guidance never gives a reference (`NoGuidance`).
    estimator: an `Estimator` (EkfEstimator, TruthEstimator). guidance: a `Guidance`
    (flightcore.commander.Commander, TrajectoryGuidance, NoGuidance). params: the vehicle the
    motor policy idles (omega_min); default the controller's. guidance_rate_hz / estimate_rate_hz: how often
    the guidance runs and the estimate is refreshed (None: every step).
    """

    def __init__(
        self,
        controller: Controller | None,
        estimator: Estimator,
        guidance: Guidance,
        *,
        params: VehicleParams | None = None,
        guidance_rate_hz: float | None = None,
        estimate_rate_hz: float | None = None,
    ) -> None:
        self.controller = controller
        self.estimator = estimator
        self.guidance = guidance
        if params is None:
            if controller is None:
                raise ValueError("a FlightStack without a controller needs params= (the vehicle)")
            params = controller.params
        self.params = params
        self._guidance_period = _period_s(guidance_rate_hz)
        self._estimate_period = _period_s(estimate_rate_hz)
        self._next_guidance = self._next_estimate = -math.inf
        # Optional guidance hooks (the commander has both), looked up once, not per step.
        self._observe_estimate = getattr(guidance, "observe_estimate", None)
        self._offboard_attitude = hasattr(type(guidance), "attitude_setpoint")
        self.guidance_rate_hz = guidance_rate_hz
        self.estimate_rate_hz = estimate_rate_hz
        self._idle: Vec4 = (self.params.omega_min_rad_s,) * 4
        self.estimate: VehicleState | None = None  # what the guidance and controller fly on
        self.reference: Reference | None = None  # the guidance's, as of its last tick
        self.reference_t_s = 0.0
        self.output: ControlOutput | None = None  # the controller's, None while stopped/idle
        self.rotor_cmd_rad_s: Vec4 = _STOPPED
        self.motor_state = MotorState.STOPPED
        self.rotor_speed_rad_s: Vec4 = _STOPPED  # as last reported (ESC, truth) or commanded
        self.on_ground = False  # the estimator's on-ground constraint is on
        self.landed: bool | None = None  # what the controller was last told
        self.fault_ticks = 0
        self.first_fault: str | None = None
        self._gps: GpsSample | None = None  # newest fix since the last guidance tick

    # -- views ----------------------------------------------------------------------------------
    @property
    def mixer(self) -> Mixer | None:
        return getattr(self.controller, "mixer", None)

    @property
    def commander(self) -> Any:
        """The guidance, when it is a commander (it has modes); else None."""
        return self.guidance if hasattr(self.guidance, "mode") else None

    @property
    def armed(self) -> bool:
        return self.guidance.armed

    @property
    def landed_state(self) -> int:
        return self.guidance.landed_state

    # -- the step -------------------------------------------------------------------------------
    def step(self, t_s: float, sensors: SensorFrame | None = None, truth: VehicleState | None = None) -> Vec4:
        """Advance to t_s with what arrived since the previous step; return the rotor commands.

        sensors: samples that arrived (None: nothing new); ESC telemetry in it reports the rotor
        speeds. truth: the true state at t_s, if the caller has it (the truth estimator needs it)."""
        if sensors is not None:
            esc = sensors.esc
            if esc is not None:
                self.rotor_speed_rad_s = esc.rotor_speed_rad_s
            elif truth is not None:
                self.rotor_speed_rad_s = truth.rotor_speed_rad_s
            else:  # no telemetry: the rotors are taken to turn as commanded
                self.rotor_speed_rad_s = self.rotor_cmd_rad_s
            if sensors.gps:
                self._gps = sensors.gps[-1]
        elif truth is not None:
            self.rotor_speed_rad_s = truth.rotor_speed_rad_s
        else:
            self.rotor_speed_rad_s = self.rotor_cmd_rad_s
        est = self.estimator
        est.observe(t_s, sensors, truth, self.on_ground)
        guidance = self.guidance
        if t_s + _EPS_T >= self._next_estimate:
            if self._estimate_period is not None:
                self._next_estimate = _next_due(t_s, self._estimate_period)
            self.estimate = est.state(t_s, self.rotor_speed_rad_s)
            observe = self._observe_estimate
            if observe is not None:  # telemetry from the latest estimate, not the guidance tick's
                observe(t_s, self.estimate)
        if t_s + _EPS_T >= self._next_guidance:
            if self._guidance_period is not None:
                self._next_guidance = _next_due(t_s, self._guidance_period)
            gps, self._gps = self._gps, None
            assert self.estimate is not None  # refreshed on the first step (due at -inf)
            ref = self.reference = guidance.update(
                t_s, self.estimate, self.rotor_speed_rad_s, gps=gps, estimator_healthy=est.healthy(t_s)
            )
            self.reference_t_s = t_s
            # PX4 fuses a zero-velocity / on-ground constraint while the land detector says landed;
            # only with no reference (motors idle or stopped): a takeoff must be free to climb.
            self.on_ground = ref is None and guidance.landed_state == LANDED_ON_GROUND
        return self._motors(t_s)

    def _motors(self, t_s: float) -> Vec4:
        ref = self.reference
        if ref is None:
            self.output = None
            if self.guidance.armed:
                self.motor_state = MotorState.IDLE
                cmd = self._idle
            else:
                self.motor_state = MotorState.STOPPED
                cmd = _STOPPED
            self.rotor_cmd_rad_s = cmd
            return cmd
        est = self.estimate
        ctrl = self.controller
        if self.motor_state is not _FLYING:
            if ctrl is None:
                raise RuntimeError(
                    f"{type(self.guidance).__name__} gave a reference to a FlightStack without a controller"
                )
            # Take-off (or a new flight): fresh integrators from the state at lift-off.
            ctrl.reset(est)
            self.motor_state = _FLYING
        assert ctrl is not None and est is not None  # checked at take-off; estimated before any reference
        dt = t_s - self.reference_t_s
        if dt > 0.0:
            ref = extrapolate(ref, dt)
        state = self.guidance.landed_state
        landed = state == LANDED_ON_GROUND or (
            state in (LANDED_TAKEOFF, LANDED_LANDING) and est.position_m[2] < GROUND_CONTACT_HEIGHT_M
        )
        if landed is not self.landed:
            ctrl.set_landed(landed)
            self.landed = landed
        # OFFBOARD on SET_ATTITUDE_TARGET: the guidance's attitude (or body-rate) setpoint goes to
        # the attitude loop alone, the position loop is bypassed (PX4's offboard attitude modes).
        attitude = (
            cast(_AttitudeGuidance, self.guidance).attitude_setpoint if self._offboard_attitude else None
        )
        out = (
            ctrl.update(ref, est, t_s)
            if attitude is None
            else cast(_AttitudeLoop, ctrl).attitude_loop(attitude, est, t_s)
        )
        if out.fault is not None:
            self.fault_ticks += 1
            if self.first_fault is None:
                self.first_fault = f"t={t_s:.3f} s: {out.fault}"
        self.output = out
        cmd = self.rotor_cmd_rad_s = out.rotor_cmd_rad_s
        return cmd
