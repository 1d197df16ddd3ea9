"""Companion offboard flight: the flight core's position loop runs on a companion computer and
streams attitude + thrust setpoints to a PX4 autopilot, which runs its own attitude and rate loops
(PX4 offboard mode with SET_ATTITUDE_TARGET; `flightcore offboard`).

The MAVLink side is not here: an `AutopilotLink` (the port below; `mavlink_bridge.offboard_client`
implements it for PX4, found as `offboard-client` in the `wheatcopter.mavlink` entry-point group by
`open_autopilot_link`, as `flightcore hil` finds its edges) gives the autopilot's state sample by
sample on the autopilot's clock and takes setpoints and mode requests. This module holds the
procedure and its safety rules:

1. refuse to start without a position estimate (the link reports none: PX4 publishes
   LOCAL_POSITION_NED only while its local position is valid) or without the hover throttle;
2. stream setpoints for `prime_s` of autopilot time before asking for OFFBOARD (PX4 accepts the
   switch only with a setpoint younger than COM_OF_LOSS_T, its docs ask for > 2 Hz for over a
   second); ask again every second until the HEARTBEAT shows OFFBOARD; then arm if disarmed;
3. fly: one `position_loop` tick and one setpoint per telemetry sample (the link's position
   stream, asked for at 100 Hz), the trajectory placed at the vehicle's position and heading;
   normalised thrust = U1 / (m g) x hover throttle (`attitude_target.normalised_from_thrust`), so
   the controller's in-flight mass estimate is the hover-thrust estimate (reported);
4. end with `then` (LAND or HOLD), streaming a level hover setpoint until the autopilot shows it.

Failures, each ending with the autopilot in control (never a silent stop in OFFBOARD):
* the autopilot leaves OFFBOARD by itself (its COM_OF_LOSS_T failsafe, RC, a GCS): the companion
  stops streaming and does not fight it (`OffboardResult.reason`);
* the link goes quiet (no telemetry for `link_timeout_s` of wall time, 1 s like PX4's default
  COM_OF_LOSS_T so both sides give up together, or no HEARTBEAT for 3 s):
  nothing can be commanded; PX4's COM_OF_LOSS_T failsafe takes over on its side, and if the
  link comes back within `recover_s` the companion commands `on_exit` (HOLD) itself;
* the position error exceeds `max_error_m` (3 m; the loop is diverging, e.g. on a link too slow
  for it): the companion commands `on_exit` (HOLD) and stops;
* Ctrl-C or any exception: `OffboardSession` (a context manager, like cflib's) commands `on_exit`
  and streams the hover setpoint until the autopilot shows it, then re-raises.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from types import TracebackType
from typing import Any, Literal, Protocol, TextIO, runtime_checkable

import numpy as np

from flightcore import rotations
from flightcore.commander import frames
from flightcore.commander.landing import LANDED_LANDING, LANDED_ON_GROUND, LANDED_TAKEOFF
from flightcore.control.attitude_target import AttitudeSetpoint, normalised_from_thrust
from flightcore.metrics import itae
from flightcore.ports import Trajectory
from flightcore.trajectory import Waypoint, WaypointTrajectory
from flightcore.types import Reference, VehicleState

ENTRY_POINT_GROUP = "wheatcopter.mavlink"  # the MAVLink edges of flightcore's commands
ENTRY_POINT_NAME = "offboard-client"
OFFBOARD, HOLD, LAND = "OFFBOARD", "HOLD", "LAND"
END_MODES = (HOLD, LAND)
# The autopilot's HEARTBEAT names modes by FlightMode name; what each request shows as.
SHOWN_AS = {OFFBOARD: ("OFFBOARD",), HOLD: ("AUTO_LOITER",), LAND: ("AUTO_LAND",)}
HEARTBEAT_TIMEOUT_S = 3.0  # MAVSDK's and QGC's link-lost time (contract section 1)
GROUND_CONTACT_HEIGHT_M = 1.0  # as the flight stack: the mass estimate learns only above it


class LinkError(Exception):
    """The link cannot be opened or used (bad URL, no autopilot)."""


class OffboardRefused(Exception):
    """The flight did not start: the vehicle is not ready (no position estimate, the autopilot
    refused OFFBOARD or arming). Nothing was commanded that needs undoing."""


@dataclass(frozen=True, slots=True)
class AutopilotState:
    """The autopilot as one telemetry sample shows it. time_s: the autopilot's clock (s since its
    boot); estimate: its state estimate at time_s in our frames (ENU/FLU), or None while it
    reports no attitude to go with the position; mode: the HEARTBEAT's (FlightMode names: OFFBOARD,
    AUTO_LOITER, ...); landed_state: MAV_LANDED_STATE; heartbeat_age_s: wall seconds since its
    last HEARTBEAT."""

    time_s: float
    estimate: VehicleState | None
    armed: bool
    mode: str
    landed_state: int
    heartbeat_age_s: float


@runtime_checkable
class AutopilotLink(Protocol):
    """What the offboard procedure needs from a link to an autopilot (PX4 frames on the wire:
    NED / FRD, normalised thrust)."""

    params: dict[str, float]

    def next_state(self, timeout_s: float) -> AutopilotState | None:
        """Block until the next position sample (None after timeout_s of wall time)."""
        ...

    def send_attitude_target(
        self,
        time_s: float,
        q_ned_frd: tuple[float, float, float, float],
        thrust: float,
        body_yaw_rate_frd_rad_s: float,
    ) -> None: ...

    def request_mode(self, name: str) -> None:
        """OFFBOARD, HOLD or LAND (non-blocking; the HEARTBEAT shows the result)."""
        ...

    def request_arm(self) -> None: ...

    def request_param(self, name: str) -> None: ...

    def mode_refusal(self) -> str | None:
        """Why the autopilot refused the last mode or arm request, if it did."""
        ...

    def close(self) -> None: ...


def open_autopilot_link(url: str, timeout_s: float = 30.0, kind: str = ENTRY_POINT_NAME) -> AutopilotLink:
    """Connect through the link registered as `kind` in the `wheatcopter.mavlink` entry-point
    group (mavlink_bridge registers offboard-client; flightcore does not import it)."""
    from flightcore.ports import registered

    found = registered(ENTRY_POINT_GROUP)
    if kind not in found:
        raise LinkError(
            f"no autopilot link {kind!r} registered (entry points {ENTRY_POINT_GROUP}: "
            f"{', '.join(sorted(found)) or 'none'}); reinstall the project: pip install -e ."
        )
    link: AutopilotLink = found[kind].load()(url, timeout_s)
    return link


# ------------------------------------------------------------------------------------------------
# setpoints
# ------------------------------------------------------------------------------------------------
def attitude_target(
    sp: AttitudeSetpoint, hover_thrust_n: float, hover_throttle: float
) -> tuple[tuple[float, float, float, float], float, float]:
    """The position loop's setpoint as SET_ATTITUDE_TARGET wants it: (q LOCAL_NED -> BODY_FRD,
    normalised thrust, body yaw rate FRD rad/s). hover_thrust_n: the U1 that hovers the
    controller's nominal model (m g); hover_throttle: the autopilot's hover throttle."""
    roll, pitch, yaw = frames.euler_enu_to_ned(sp.euler_rad)
    q = rotations.quaternion_from_euler(roll, pitch, yaw)
    thrust = normalised_from_thrust(sp.thrust_n, hover_thrust_n, hover_throttle)
    return q, thrust, -sp.yaw_rate_rad_s  # ENU yaw rate (CCW) -> FRD body z rate (CW)


def _landed(state: AutopilotState) -> bool:
    ls, est = state.landed_state, state.estimate
    if ls == LANDED_ON_GROUND:
        return True
    return (
        ls in (LANDED_TAKEOFF, LANDED_LANDING)
        and est is not None
        and est.position_m[2] < GROUND_CONTACT_HEIGHT_M
    )


@dataclass
class OffboardResult:
    """How a flight went. completed: the whole trajectory was flown; reason: why not (or None);
    end_mode: the autopilot's mode at the end; tracking: per axis x, y, z (m) RMS, max |e| and
    ITAE of the autopilot's position estimate against the reference; setpoint_rate_hz: setpoints
    per second of autopilot time while flying; hover_throttle_estimate: the controller's mass
    estimate as a hover throttle at the end."""

    completed: bool
    reason: str | None
    end_mode: str
    samples: int = 0
    flown_s: float = 0.0
    setpoint_rate_hz: float = math.nan
    hover_throttle: float = math.nan
    hover_throttle_estimate: float = math.nan
    t_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    position_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    reference_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    thrust: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def tracking(self) -> dict[str, dict[str, float]]:
        if len(self.t_s) < 2:
            return {}
        e = self.reference_m - self.position_m
        t = self.t_s - self.t_s[0]
        return {
            axis: {
                "rms_m": float(np.sqrt(np.mean(e[:, i] ** 2))),
                "max_abs_m": float(np.max(np.abs(e[:, i]))),
                "itae": float(itae(t, e[:, i])),
            }
            for i, axis in enumerate("xyz")
        }

    def summary(self) -> dict[str, Any]:
        return {
            "completed": self.completed,
            "reason": self.reason,
            "end_mode": self.end_mode,
            "samples": self.samples,
            "flown_s": round(self.flown_s, 3),
            "setpoint_rate_hz": round(self.setpoint_rate_hz, 2),
            "hover_throttle": self.hover_throttle,
            "hover_throttle_estimate": round(self.hover_throttle_estimate, 4),
            "tracking": self.tracking(),
        }


# ------------------------------------------------------------------------------------------------
# the session (safe exit) and the flight
# ------------------------------------------------------------------------------------------------
class OffboardSession:
    """Streams the companion's setpoints to one autopilot and guarantees a safe exit: leaving the
    `with` block by an exception (KeyboardInterrupt from Ctrl-C included) while the autopilot is
    in OFFBOARD commands `on_exit` (HOLD or LAND) and keeps streaming a level hover setpoint until
    the autopilot's HEARTBEAT shows it (at most `exit_timeout_s`), then lets the exception go on.

        with OffboardSession(link, controller, hover_throttle=0.5) as s:
            s.start()                      # OffboardRefused if not ready
            result = s.fly(trajectory)
    """

    # controller: a cascade controller (`flightcore.control.base.ScheduledController`: position_loop,
    # mass_kg), as `make_controller` builds it; typed Any because that returns the narrower
    # `Controller` protocol.
    def __init__(
        self,
        link: AutopilotLink,
        controller: Any,
        *,
        hover_throttle: float | None = None,
        on_exit: str = HOLD,
        then: str = LAND,
        prime_s: float = 1.0,
        link_timeout_s: float = 1.0,
        recover_s: float = 10.0,
        mode_timeout_s: float = 8.0,
        exit_timeout_s: float = 5.0,
        estimate_timeout_s: float = 15.0,
        takeoff_m: float = 2.5,
        takeoff_speed_m_s: float = 1.0,
        settle_s: float = 2.0,
        max_error_m: float = 3.0,
        log: Callable[[str], None] | None = None,
    ) -> None:
        for name, mode in (("on_exit", on_exit), ("then", then)):
            if mode not in END_MODES:
                raise ValueError(f"{name}: expected one of {', '.join(END_MODES)}, got {mode!r}")
        if hover_throttle is not None and not (
            isinstance(hover_throttle, (int, float)) and 0.05 <= hover_throttle <= 0.95
        ):
            raise ValueError(f"hover_throttle: expected a number in [0.05, 0.95], got {hover_throttle!r}")
        self.link = link
        self.controller = controller
        self.hover_throttle = hover_throttle
        self.on_exit, self.then = on_exit, then
        self.prime_s, self.link_timeout_s, self.recover_s = prime_s, link_timeout_s, recover_s
        self.mode_timeout_s, self.exit_timeout_s = mode_timeout_s, exit_timeout_s
        self.estimate_timeout_s = estimate_timeout_s
        if not (takeoff_m > 0.0 and takeoff_speed_m_s > 0.0 and settle_s >= 0.0):
            raise ValueError("takeoff_m and takeoff_speed_m_s must be > 0, settle_s >= 0")
        self.takeoff_m, self.takeoff_speed_m_s, self.settle_s = takeoff_m, takeoff_speed_m_s, settle_s
        if not max_error_m > 0.0:
            raise ValueError(f"max_error_m: must be > 0, got {max_error_m!r}")
        self.max_error_m = max_error_m
        self._log = log or (lambda _text: None)
        self.state: AutopilotState | None = None
        self.exit_mode: str | None = None  # what the safe exit commanded, if it ran
        p = controller.params
        self._hover_thrust_n = p.mass_kg * p.gravity_m_s2

    # -- context manager ------------------------------------------------------------------------
    def __enter__(self) -> OffboardSession:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> Literal[False]:
        if exc_type is not None and self.state is not None and self.state.mode == "OFFBOARD":
            why = "Ctrl-C" if exc_type is KeyboardInterrupt else f"{exc_type.__name__}: {exc}"
            self._log(f"offboard: {why}; commanding {self.on_exit}")
            try:
                self.exit_mode = self.on_exit
                self._switch(self.on_exit, self.exit_timeout_s)
            except Exception as again:  # the exit must not hide the first exception
                self._log(f"offboard: safe exit failed: {again}")
        return False

    # -- pieces -------------------------------------------------------------------------------------
    def _next(self, timeout_s: float | None = None) -> AutopilotState | None:
        st = self.link.next_state(self.link_timeout_s if timeout_s is None else timeout_s)
        if st is not None:
            self.state = st
        return st

    def _hover_setpoint(self) -> tuple[tuple[float, float, float, float], float, float]:
        """Level at the current heading; the hover throttle in the air, zero thrust on the ground."""
        st = self.state
        yaw = st.estimate.euler_rad[2] if st is not None and st.estimate is not None else 0.0
        on_ground = st is None or not st.armed or _landed(st)
        thrust_n = 0.0 if on_ground else self.controller.mass_kg * self.controller.params.gravity_m_s2
        return attitude_target(
            AttitudeSetpoint(thrust_n, (0.0, 0.0, yaw)), self._hover_thrust_n, self.hover_throttle or 0.5
        )

    def _send_hover(self) -> None:
        q, thrust, yaw_rate = self._hover_setpoint()
        self.link.send_attitude_target(self.state.time_s if self.state else 0.0, q, thrust, yaw_rate)

    def _switch(self, mode: str, timeout_s: float) -> None:
        """Ask for `mode` every second, streaming the hover setpoint, until the HEARTBEAT shows it."""
        deadline = time.monotonic() + timeout_s
        next_request = 0.0
        while time.monotonic() < deadline:
            if self.state is not None and self.state.mode in SHOWN_AS[mode]:
                return
            now = time.monotonic()
            if now >= next_request:
                self.link.request_mode(mode)
                next_request = now + 1.0
            if self._next() is not None:
                self._send_hover()
            refusal = self.link.mode_refusal()
            if refusal and mode == OFFBOARD:
                raise OffboardRefused(f"the autopilot refused OFFBOARD: {refusal}")
        shown = self.state.mode if self.state else "no telemetry"
        raise OffboardRefused(
            f"the autopilot did not switch to {mode} within {timeout_s:.0f} s "
            f"(it shows {shown}); {self.link.mode_refusal() or 'no refusal received'}"
        )

    # -- the procedure ------------------------------------------------------------------------------
    def start(self) -> AutopilotState:
        """Steps 1-2 of the module docstring: estimate, hover throttle, prime, OFFBOARD, arm."""
        deadline = time.monotonic() + self.estimate_timeout_s
        while True:
            st = self._next(min(1.0, self.estimate_timeout_s))
            if st is not None and st.estimate is not None:
                break
            if time.monotonic() > deadline:
                raise OffboardRefused(
                    "no position estimate from the autopilot (no LOCAL_POSITION_NED with ATTITUDE within "
                    f"{self.estimate_timeout_s:.0f} s): refusing to start offboard"
                )
        assert self.state is not None  # the loop above waited for one
        if self.hover_throttle is None:
            self.hover_throttle = self._read_hover_throttle()
        self._log(
            f"offboard: position estimate ok, hover throttle {self.hover_throttle:.3f}; "
            f"priming the setpoint stream"
        )
        t_prime = self.state.time_s + self.prime_s
        while self.state.time_s < t_prime:
            self._send_hover()
            if self._next() is None:
                raise OffboardRefused("telemetry stopped while priming the setpoint stream")
        self._switch(OFFBOARD, self.mode_timeout_s)
        self._log("offboard: autopilot in OFFBOARD")
        if not self.state.armed:
            deadline = time.monotonic() + self.mode_timeout_s
            next_request = 0.0
            while not self.state.armed:
                now = time.monotonic()
                if now > deadline:
                    raise OffboardRefused(
                        f"the autopilot did not arm: {self.link.mode_refusal() or 'no reason given'}"
                    )
                if now >= next_request:
                    self.link.request_arm()
                    next_request = now + 1.0
                if self._next() is not None:
                    self._send_hover()
            self._log("offboard: armed")
        return self.state

    def _read_hover_throttle(self) -> float:
        deadline = time.monotonic() + 5.0
        next_request = 0.0
        while time.monotonic() < deadline:
            if time.monotonic() >= next_request:  # PARAM_REQUEST_READ is not acknowledged: ask again
                self.link.request_param("MPC_THR_HOVER")
                next_request = time.monotonic() + 1.0
            if "MPC_THR_HOVER" in self.link.params:
                value = self.link.params["MPC_THR_HOVER"]
                if 0.05 <= value <= 0.95:
                    return float(value)
                raise OffboardRefused(f"the autopilot's MPC_THR_HOVER {value!r} is not a hover throttle")
            self._next()
        raise OffboardRefused("the autopilot did not report MPC_THR_HOVER; pass --hover-thrust")

    def fly(self, trajectory: Trajectory, duration_s: float | None = None) -> OffboardResult:
        """Steps 3-4: the trajectory, then `then`. Call after `start()`. On the ground the
        vehicle first climbs `takeoff_m` (a cubic leg, then a short hover: `_takeoff_leg`), and the
        trajectory starts from that hover point; in the air it starts where the vehicle is."""
        st = self.state
        if st is None or st.estimate is None or st.mode != "OFFBOARD" or self.hover_throttle is None:
            raise OffboardRefused("fly() before a successful start()")
        duration = trajectory.duration_s if duration_s is None else min(duration_s, trajectory.duration_s)
        ctrl = self.controller
        est0 = st.estimate
        ctrl.reset(est0)
        pre = self._takeoff_leg(est0) if _landed(st) else None
        t_pre = pre.duration_s if pre is not None else 0.0
        ref0 = trajectory.sample(0.0)
        start = pre.sample(t_pre).position_m if pre is not None else est0.position_m
        off = tuple(start[i] - ref0.position_m[i] for i in range(3))
        dyaw = est0.euler_rad[2] - ref0.yaw_rad
        t0 = st.time_s
        ts, pos, refs, thr = [], [], [], []
        reason: str | None = None
        sent_t: list[float] = []
        while True:
            t = st.time_s - t0 - t_pre
            if t >= duration:
                break
            est = st.estimate
            if est is not None:
                if t < 0.0:
                    assert pre is not None  # t < 0 only during a take-off leg
                    ref = pre.sample(t + t_pre)
                else:
                    r = trajectory.sample(t)
                    p = r.position_m
                    ref = Reference(
                        (p[0] + off[0], p[1] + off[1], p[2] + off[2]),
                        r.velocity_m_s,
                        r.acceleration_m_s2,
                        r.jerk_m_s3,
                        r.yaw_rad + dyaw,
                        r.yaw_rate_rad_s,
                        r.yaw_acc_rad_s2,
                    )
                err = math.dist(ref.position_m, est.position_m)
                if err > self.max_error_m:  # diverging (a link too slow for this loop, a push)
                    reason = f"position error {err:.1f} m > {self.max_error_m:g} m; commanding {self.on_exit}"
                    self._log(f"offboard: {reason}")
                    self.exit_mode = self.on_exit
                    self._switch(self.on_exit, self.exit_timeout_s)
                    break
                ctrl.set_landed(_landed(st))
                sp = ctrl.position_loop(ref, est, st.time_s)
                q, thrust, yaw_rate = attitude_target(sp, self._hover_thrust_n, self.hover_throttle)
                self.link.send_attitude_target(st.time_s, q, thrust, yaw_rate)
                sent_t.append(st.time_s)
                if t >= 0.0:  # the tracking figures are the trajectory's, not the climb's
                    ts.append(st.time_s)
                    pos.append(est.position_m)
                    refs.append(ref.position_m)
                    thr.append(thrust)
            nxt = self._next()
            if nxt is None:
                reason = self._link_lost()
                break
            st = nxt
            if st.mode != "OFFBOARD":
                reason = f"the autopilot left OFFBOARD (now {st.mode}); not fighting it"
                self._log(f"offboard: {reason}")
                break
            if st.heartbeat_age_s > HEARTBEAT_TIMEOUT_S:
                reason = f"no HEARTBEAT from the autopilot for {st.heartbeat_age_s:.1f} s"
                break
        completed = reason is None
        if completed:
            self._log(f"offboard: trajectory done ({duration:.1f} s); commanding {self.then}")
            self._switch(self.then, self.exit_timeout_s)
        flown = (sent_t[-1] - sent_t[0]) if len(sent_t) > 1 else 0.0
        m_nom = ctrl.params.mass_kg
        assert self.state is not None  # set before fly() began, never cleared
        return OffboardResult(
            completed=completed,
            reason=reason,
            end_mode=self.state.mode,
            samples=len(sent_t),
            flown_s=flown,
            setpoint_rate_hz=(len(sent_t) - 1) / flown if flown > 0 else math.nan,
            hover_throttle=self.hover_throttle,
            hover_throttle_estimate=self.hover_throttle * ctrl.mass_kg / m_nom,
            t_s=np.array(ts, dtype=float),
            position_m=np.array(pos, dtype=float).reshape(-1, 3),
            reference_m=np.array(refs, dtype=float).reshape(-1, 3),
            thrust=np.array(thr, dtype=float),
        )

    def _takeoff_leg(self, est: VehicleState) -> WaypointTrajectory:
        """From the ground: climb `takeoff_m` in a cubic (zero velocity at both ends, mean
        `takeoff_speed_m_s`), then hover `settle_s` where it ends, at the current heading."""
        x, y, z = est.position_m
        psi = est.euler_rad[2]
        t_up = self.takeoff_m / self.takeoff_speed_m_s
        top = z + self.takeoff_m
        return WaypointTrajectory(
            (
                Waypoint(0.0, x, y, z, psi),
                Waypoint(t_up, x, y, top, psi),
                Waypoint(t_up + self.settle_s, x, y, top, psi),
            )
        )

    def _link_lost(self) -> str:
        """No telemetry for link_timeout_s: wait up to recover_s for it to come back, then
        command on_exit (PX4's COM_OF_LOSS_T failsafe has acted on its side meanwhile)."""
        self._log(
            f"offboard: no telemetry for {self.link_timeout_s:.1f} s; link lost, "
            "the autopilot's offboard-loss failsafe (COM_OF_LOSS_T) takes over"
        )
        deadline = time.monotonic() + self.recover_s
        while time.monotonic() < deadline:
            back = self._next()
            if back is not None:
                self._log(f"offboard: link back (autopilot in {back.mode}); commanding {self.on_exit}")
                self.exit_mode = self.on_exit
                if back.mode == "OFFBOARD":
                    self._switch(self.on_exit, self.exit_timeout_s)
                else:
                    self.link.request_mode(self.on_exit)
                    self._next(1.0)
                return "link to the autopilot lost, then regained"
        return f"link to the autopilot lost for more than {self.recover_s:.0f} s"


def print_result(result: OffboardResult, stream: TextIO) -> None:
    """The flight's outcome and tracking table (tabulate)."""
    from tabulate import tabulate

    status = "completed" if result.completed else f"aborted: {result.reason}"
    print(
        f"offboard: {status}; autopilot now {result.end_mode}; {result.samples} setpoints over "
        f"{result.flown_s:.1f} s ({result.setpoint_rate_hz:.1f} Hz); hover throttle "
        f"{result.hover_throttle:.3f}, estimated {result.hover_throttle_estimate:.3f}",
        file=stream,
    )
    rows = [
        (axis, f"{m['rms_m']:.3f}", f"{m['max_abs_m']:.3f}", f"{m['itae']:.2f}")
        for axis, m in result.tracking().items()
    ]
    if rows:
        print(
            tabulate(rows, headers=("axis", "RMS error (m)", "max |error| (m)", "ITAE"), tablefmt="simple"),
            file=stream,
        )
