"""What every flight controller shares: its output record, the gain-schedule hook, and the
multi-rate scheduling with the non-finite-input guard.

A controller is called once per plant tick with `update(ref, state, t_s)`. It keeps its own
schedule: the outer (position) loop and the inner (attitude) loop each run only when due at
their configured rates; on the other ticks the last output is returned unchanged (a zero-order
hold, as a real autopilot's actuator output is). Inputs that are NaN or infinite are never
propagated: the controller holds its last safe output and flags it (`ControlOutput.fault`).

The mass the position loops use is estimated in flight when the gains file's [hover_thrust] is
enabled (`hover_thrust.HoverThrustEstimator`, PX4's hover thrust estimator), shared here so every
cascade (SMC, STSMC, fuzzy-STSMC, PID) gets the same one; `set_landed` tells it when the ground
holds the vehicle up.

The two halves of the cascade can also run alone, as they do when the loops live on two
computers (PX4 offboard with attitude setpoints): `position_loop` runs only the outer loop and
returns its `AttitudeSetpoint` (the companion's half), `attitude_loop` runs only the inner loop
on a given setpoint (the autopilot's half; a body-rate setpoint is flown by integrating the rates
into the attitude reference). `update` is the two in one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Protocol, runtime_checkable

from flightcore.control.attitude_target import AttitudeSetpoint, thrust_and_attitude
from flightcore.control.gains import AXES, GainSet, HoverThrustConfig, StsmcAxisGains
from flightcore.control.hover_thrust import HoverThrustEstimator, hover_thrust_step, resolve_hover_thrust
from flightcore.jit import JIT_ENABLED, kernel
from flightcore.mixer import Mixer, mixer_forward
from flightcore.params import VehicleParams
from flightcore.rotations import euler_rates, wrap_angle
from flightcore.types import Reference, Vec3, Vec4, VehicleState

_EPS_T = 1e-9  # tolerance when deciding whether a loop is due (float tick times)
# A body-rate setpoint is flown as an attitude reference integrated from the rates; the
# reference may lead the measured attitude by at most this much (rad) per axis, so a rate the
# vehicle cannot follow (saturated rotors, a push) does not wind the reference up.
RATE_REF_MAX_LEAD_RAD = 0.3


@runtime_checkable
class GainSchedule(Protocol):
    """Online gain tuning for the STSMC (the fuzzy tuner of Section 4.4 plugs in here).

    Called every time an axis's law runs, for each axis in ('x','y','z','phi','theta','psi'):
    abs_error = |e| (m or rad), abs_surface = |S| with this tick's error and the gains in force
    (the previous tick's), base = the axis's fixed gains. Must return gains with kd > 0
    (docs/thesis.md slip 4); the controller flags and holds its last output otherwise.
    """

    def gains(
        self, axis: str, abs_error: float, abs_surface: float, base: StsmcAxisGains
    ) -> StsmcAxisGains: ...


@dataclass(frozen=True, slots=True)
class ControlOutput:
    """One controller output, with what the log and the plots need.

    u: (U1 N, U2 N m, U3 N m, U4 N m) as demanded after the controller's own limits;
    rotor_cmd_rad_s: the mixer's rotor speeds (clipped to [w_min, w_max], desaturated);
    desired_euler_rad: (phi_d, theta_d, psi_d) handed to the inner loop;
    virtual_n: (Ux, Uy, Uz) of eqs 3.56-3.61 (N); gains: per-axis gains, flattened in the
    order of the controller's `gain_names`; sliding: one sliding variable (or loop error) per axis
    in AXES order; fault: None, or why the output is a held one; mass_kg: the mass the
    position loop used (the in-flight estimate, or the nominal mass).
    """

    t_s: float
    u: Vec4
    rotor_cmd_rad_s: Vec4
    desired_euler_rad: Vec3
    virtual_n: Vec3
    gains: tuple[float, ...]
    sliding: tuple[float, ...]
    fault: str | None = None
    mass_kg: float = math.nan


@runtime_checkable
class Controller(Protocol):
    """What `flightcore.loop.simulate` and the CLI drive."""

    name: str
    params: VehicleParams  # the controller's nominal model (may differ from the plant's truth)
    gain_names: tuple[str, ...]
    outer_rate_hz: float
    inner_rate_hz: float

    def reset(self, state: VehicleState | None = None) -> None: ...

    def set_rates(self, outer_rate_hz: float | None = None, inner_rate_hz: float | None = None) -> None: ...

    def update(self, ref: Reference, state: VehicleState, t_s: float) -> ControlOutput: ...

    def set_landed(self, landed: bool) -> None:
        """The land detector's verdict, before each update (a lockstep run from a hover never
        calls it: in the air). Online estimates (the mass) learn only in the air."""
        ...


def check_rate_hz(name: str, value: float) -> float:
    """`value` as a float if it is a finite positive rate (Hz); else ValueError naming `name`."""
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, float))
        or not (math.isfinite(value) and value > 0.0)
    ):
        raise ValueError(f"{name}: must be a positive number of Hz, got {value!r}")
    return float(value)


def _nonfinite_input(ref: Reference, state: VehicleState, t_s: float) -> str | None:
    """Name of the first non-finite input group, or None. One sum per group: NaN and +-inf
    both survive addition, so `s - s != 0` catches either at the cost of a few adds."""
    p, v, e, er, br = (
        state.position_m,
        state.velocity_m_s,
        state.euler_rad,
        state.euler_rate_rad_s,
        state.body_rate_rad_s,
    )
    s = (
        p[0]
        + p[1]
        + p[2]
        + v[0]
        + v[1]
        + v[2]
        + e[0]
        + e[1]
        + e[2]
        + er[0]
        + er[1]
        + er[2]
        + br[0]
        + br[1]
        + br[2]
        + t_s
    )
    if s - s != 0.0:
        return "non-finite state"
    w = state.rotor_speed_rad_s
    s = w[0] + w[1] + w[2] + w[3]
    if s - s != 0.0:
        return "non-finite rotor speeds in state"
    rp, rv, ra = ref.position_m, ref.velocity_m_s, ref.acceleration_m_s2
    s = (
        rp[0]
        + rp[1]
        + rp[2]
        + rv[0]
        + rv[1]
        + rv[2]
        + ra[0]
        + ra[1]
        + ra[2]
        + ref.yaw_rad
        + ref.yaw_rate_rad_s
        + ref.yaw_acc_rad_s2
    )
    if s - s != 0.0:
        return "non-finite reference"
    return None


@kernel
def loop_dt(t_s: float, last_t: float, rate_hz: float) -> float:
    """The time step a loop due at t_s integrates over (last_t: its previous tick, NaN for
    none). The one implementation of the loops' schedule, with `loop_advance` (the controllers
    and the compiled flight call them)."""
    period = 1.0 / rate_hz
    if last_t != last_t:
        return period
    dt = t_s - last_t
    # A real-time caller may stall or repeat a time: keep the integrators sane.
    if not dt > 0.0:
        return period
    return dt if dt < 5.0 * period else 5.0 * period


@kernel
def loop_advance(next_t: float, t_s: float, rate_hz: float) -> float:
    """When a loop that ran at t_s is next due (next_t: when it was due; -inf before its first)."""
    period = 1.0 / rate_hz
    nxt = next_t + period if next_t != -math.inf else t_s + period
    if nxt <= t_s + _EPS_T:  # fell behind (e.g. a stall): skip missed ticks, no burst
        nxt = t_s + period
    return nxt


def sign(x: float) -> float:
    """sign() of the thesis's reaching laws, with sign(0) = 0."""
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


class ScheduledController:
    """Base of the cascades: rate scheduling, the hold-on-fault guard, mixer, hover output.

    Subclasses implement `_reset_laws()`, `_outer(ref, state, dt_s)` (position loop) and
    `_inner(ref, state, dt_s, t_s) -> ControlOutput` (attitude loop and mixer).
    """

    name = "base"
    gain_names: tuple[str, ...] = ()

    def __init__(
        self,
        params: VehicleParams,
        gains: GainSet,
        outer_rate_hz: float | None = None,
        inner_rate_hz: float | None = None,
        hover_thrust: HoverThrustConfig | bool | None = None,
    ) -> None:
        """Rates and the mass estimate default to the gain file's ([rates], [hover_thrust]);
        hover_thrust as in `hover_thrust.resolve_hover_thrust`."""
        if not isinstance(params, VehicleParams):
            raise TypeError(f"params: expected VehicleParams, got {type(params).__name__}")
        self.params = params
        self.mixer = Mixer(params, yaw_reserve_frac=gains.limits.yaw_reserve_frac)
        self.outer_rate_hz = check_rate_hz(
            "outer_rate_hz", gains.outer_rate_hz if outer_rate_hz is None else outer_rate_hz
        )
        self.inner_rate_hz = check_rate_hz(
            "inner_rate_hz", gains.inner_rate_hz if inner_rate_hz is None else inner_rate_hz
        )
        self.fault_count = 0
        self.position_fault: str | None = None  # why the last position_loop() tick was skipped
        # Not enabled: the position loops use the nominal mass (the thesis's laws as written)
        # until set_mass_estimation(True), which then uses these settings.
        self._hover_thrust_config = resolve_hover_thrust(hover_thrust, gains)
        self.hover_thrust: HoverThrustEstimator | None = None
        self.set_mass_estimation(self._hover_thrust_config.enabled)
        self.landed = False
        self.reset()
        self._warm_up()

    def _warm_up(self) -> None:
        """Call this controller's kernels once, on throwaway values (no state is touched, no
        schedule asked): they load now rather than in flight (a process's first call of a
        compiled kernel starts numba, ~1 s: an offboard companion stalled that long in its
        first flying tick, past the autopilot's COM_OF_LOSS_T)."""
        if not JIT_ENABLED:
            return
        p = self.params
        loop_advance(-math.inf, loop_dt(0.0, math.nan, self.inner_rate_hz), self.inner_rate_hz)
        thrust_and_attitude(0.0, 0.0, p.weight_n, 0.0, 0.1 * p.weight_n, 2.0 * p.weight_n, 1.0)
        hover_thrust_step(
            1.0, 0.1, 0.0, False, 0.0, 0.0, 0.0, 1.0, 0.01, 0.05, 9.81, 0.3, 0.01, 0.2, 3.0, 0.5, 2.0
        )
        w = p.hover_omega_rad_s
        mixer_forward(1.0, 1.0, 1.0, w, w, w, w)
        mx = self.mixer
        kept = (mx.last_saturated, mx.last_invalid, mx.last_achieved_u)
        mx.inverse(p.weight_n, 0.0, 0.0, 0.0)
        mx.last_saturated, mx.last_invalid, mx.last_achieved_u = kept
        self._warm_laws()

    def _warm_laws(self) -> None:
        """The subclass's own law kernels, once on throwaway values (`_warm_up`)."""

    # -- configuration --------------------------------------------------------------------
    def set_rates(self, outer_rate_hz: float | None = None, inner_rate_hz: float | None = None) -> None:
        """Change loop rates (before a run; resets the schedule and the loop states)."""
        if outer_rate_hz is not None:
            self.outer_rate_hz = check_rate_hz("outer_rate_hz", outer_rate_hz)
        if inner_rate_hz is not None:
            self.inner_rate_hz = check_rate_hz("inner_rate_hz", inner_rate_hz)
        self.reset()

    def hover_output(self, t_s: float = 0.0) -> ControlOutput:
        """U1 = m g and zero torques: the safe output held before the first valid tick."""
        p = self.params
        w = p.hover_omega_rad_s
        w = min(max(w, p.omega_min_rad_s), p.omega_max_rad_s)
        return ControlOutput(
            t_s,
            (p.weight_n, 0.0, 0.0, 0.0),
            (w, w, w, w),
            (0.0, 0.0, 0.0),
            (0.0, 0.0, 0.0),
            self._gains_flat(),
            (0.0,) * len(AXES),
            mass_kg=p.mass_kg,
        )

    def reset(self, state: VehicleState | None = None) -> None:
        """Clear integrators and the schedule: the next `update` runs both loops."""
        self._next_outer = -math.inf
        self._next_inner = -math.inf
        self._last_outer_t: float | None = None
        self._last_inner_t: float | None = None
        self._rate_ref: list[float] | None = None  # body-rate setpoints: integrated attitude
        self._position_sp: AttitudeSetpoint | None = None  # position_loop's last output
        if self.hover_thrust is not None:
            self.hover_thrust.reset()
        self._reset_laws()
        self._last = self.hover_output(0.0 if state is None else state.t_s)
        self._last_thrust_n = self._last.u[0]  # U1 last demanded (mass estimate's regressor)

    @property
    def last_output(self) -> ControlOutput:
        return self._last

    def set_mass_estimation(self, enabled: bool) -> None:
        """Turn the in-flight mass estimate on (from the nominal mass) or off (nominal mass from
        the next outer tick on): PX4's MPC_USE_HTE."""
        if not enabled:
            self.hover_thrust = None
        elif self.hover_thrust is None:
            p = self.params
            self.hover_thrust = HoverThrustEstimator(
                p.mass_kg, p.gravity_m_s2, replace(self._hover_thrust_config, enabled=True)
            )

    def set_landed(self, landed: bool) -> None:
        """The land detector's verdict (PX4's vehicle_land_detected.landed): while landed the
        ground holds the vehicle up and the mass estimate must not learn from it."""
        self.landed = bool(landed)

    @property
    def mass_kg(self) -> float:
        """The mass the position loops use now: estimated in flight, or the nominal one."""
        est = self.hover_thrust
        return self.params.mass_kg if est is None else est.mass_kg

    def _outer_mass_kg(self, state: VehicleState, dt_s: float) -> float:
        """Advance the mass estimate by one outer tick (in the air only) and return the mass."""
        est = self.hover_thrust
        if est is None:
            return self.params.mass_kg
        if self.landed:
            est.restart_filter()  # learn again only a warm-up after lift-off
            return est.mass_kg
        w = state.rotor_speed_rad_s
        w2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2] + w[3] * w[3]
        # eq. 3.27: U1 = kT sum(w^2) from the rotor speeds the state reports (a plant's, or the
        # commands an estimator echoes); with none reported, the thrust last demanded.
        u1 = self.params.k_thrust_n_s2 * w2 if w2 > 0.0 else self._last_thrust_n
        phi, th = state.euler_rad[0], state.euler_rad[1]
        return est.update(state.velocity_m_s[2], u1 * math.cos(phi) * math.cos(th), dt_s)

    # -- the tick -------------------------------------------------------------------------
    def update(self, ref: Reference, state: VehicleState, t_s: float) -> ControlOutput:
        """Run whichever loops are due at t_s and return the (possibly held) output."""
        due_outer = t_s + _EPS_T >= self._next_outer
        due_inner = t_s + _EPS_T >= self._next_inner
        if not (due_outer or due_inner):
            return self._last
        problem = _nonfinite_input(ref, state, t_s)
        if problem is not None:
            return self._hold(problem)
        try:
            if due_outer:
                dt = self._dt(t_s, self._last_outer_t, self.outer_rate_hz)
                self._outer(ref, state, dt)
                self._last_outer_t = t_s
                self._next_outer = self._advance(self._next_outer, t_s, self.outer_rate_hz)
            if due_inner:
                dt = self._dt(t_s, self._last_inner_t, self.inner_rate_hz)
                out = self._inner(ref, state, dt, t_s)
                self._last_inner_t = t_s
                self._next_inner = self._advance(self._next_inner, t_s, self.inner_rate_hz)
            else:
                return self._last
        except (ArithmeticError, ValueError) as exc:  # math domain, overflow, bad schedule
            return self._hold(f"control law failed: {exc}")
        u, w = out.u, out.rotor_cmd_rad_s
        s = u[0] + u[1] + u[2] + u[3] + w[0] + w[1] + w[2] + w[3]
        if s - s != 0.0:
            return self._hold("non-finite control output")
        self._last = out
        self._last_thrust_n = u[0]
        return out

    def position_loop(self, ref: Reference, state: VehicleState, t_s: float) -> AttitudeSetpoint:
        """Only the outer loop (when due at `outer_rate_hz`): the attitude and thrust setpoint
        for an attitude loop elsewhere (PX4 in offboard). A non-finite input or a failing law
        keeps the last setpoint and says why in `position_fault` (counted in `fault_count`)."""
        if t_s + _EPS_T >= self._next_outer:
            problem = _nonfinite_input(ref, state, t_s)
            if problem is None:
                try:
                    dt = self._dt(t_s, self._last_outer_t, self.outer_rate_hz)
                    self._outer(ref, state, dt)
                except (ArithmeticError, ValueError) as exc:
                    problem = f"control law failed: {exc}"
            if problem is None:
                self._last_outer_t = t_s
                self._next_outer = self._advance(self._next_outer, t_s, self.outer_rate_hz)
                self._position_sp = self._attitude_setpoint(ref)
                self._last_thrust_n = self._position_sp.thrust_n
            else:
                self.fault_count += 1
            self.position_fault = problem
        sp = self._position_sp
        return sp if sp is not None else AttitudeSetpoint(self._last_thrust_n, (0.0, 0.0, ref.yaw_rad))

    def attitude_loop(self, setpoint: AttitudeSetpoint, state: VehicleState, t_s: float) -> ControlOutput:
        """Only the inner loop (when due at `inner_rate_hz`) and the mixer, on an attitude (or
        body-rate) setpoint from elsewhere: an offboard SET_ATTITUDE_TARGET. Non-finite input
        holds the last output, as `update` does."""
        if not t_s + _EPS_T >= self._next_inner:
            return self._last
        if not isinstance(setpoint, AttitudeSetpoint) or not setpoint.finite():
            return self._hold("non-finite attitude setpoint")
        problem = _nonfinite_input(Reference(state.position_m), state, t_s)
        if problem is not None:
            return self._hold(problem)
        dt = self._dt(t_s, self._last_inner_t, self.inner_rate_hz)
        rates = setpoint.body_rate_rad_s
        if rates is None:
            self._rate_ref = None
            euler_d, euler_rate_d = setpoint.euler_rad, None
            yaw_rate = setpoint.yaw_rate_rad_s
        else:
            euler_d, euler_rate_d = self._integrate_rates(rates, state, dt)
            yaw_rate = euler_rate_d[2]
        try:
            self._set_attitude_target(setpoint.thrust_n, euler_d, euler_rate_d, dt)
            out = self._inner(
                Reference(state.position_m, yaw_rad=euler_d[2], yaw_rate_rad_s=yaw_rate), state, dt, t_s
            )
        except (ArithmeticError, ValueError) as exc:
            return self._hold(f"control law failed: {exc}")
        self._last_inner_t = t_s
        self._next_inner = self._advance(self._next_inner, t_s, self.inner_rate_hz)
        u, w = out.u, out.rotor_cmd_rad_s
        s = u[0] + u[1] + u[2] + u[3] + w[0] + w[1] + w[2] + w[3]
        if s - s != 0.0:
            return self._hold("non-finite control output")
        self._last = out
        self._last_thrust_n = u[0]
        return out

    def _integrate_rates(self, body_rate: Vec3, state: VehicleState, dt_s: float) -> tuple[Vec3, Vec3]:
        """Desired body rates -> (attitude reference, its Euler rates): the reference starts at
        the measured attitude and moves at the Euler rates of the commanded body rates (inverse
        of eq. 3.3), at most RATE_REF_MAX_LEAD_RAD ahead of the measured attitude."""
        meas = state.euler_rad
        ref = self._rate_ref
        if ref is None:
            ref = self._rate_ref = [meas[0], meas[1], meas[2]]
        rate = euler_rates(ref[0], ref[1], body_rate)
        lim = RATE_REF_MAX_LEAD_RAD
        for i in range(3):
            v = ref[i] + rate[i] * dt_s
            lead = wrap_angle(v - meas[i])
            if lead > lim or lead < -lim:
                v = meas[i] + (lim if lead > 0.0 else -lim)
            ref[i] = wrap_angle(v) if i == 2 else v
        return (ref[0], ref[1], ref[2]), rate

    @staticmethod
    def _dt(t_s: float, last_t: float | None, rate_hz: float) -> float:
        return loop_dt(t_s, math.nan if last_t is None else last_t, rate_hz)

    @staticmethod
    def _advance(next_t: float, t_s: float, rate_hz: float) -> float:
        return loop_advance(next_t, t_s, rate_hz)

    def _hold(self, why: str) -> ControlOutput:
        self.fault_count += 1
        self._last = replace(self._last, fault=why)
        return self._last

    # -- for subclasses -------------------------------------------------------------------
    def _gains_flat(self) -> tuple[float, ...]:
        return ()

    def _reset_laws(self) -> None:
        raise NotImplementedError

    def _outer(self, ref: Reference, state: VehicleState, dt_s: float) -> None:
        raise NotImplementedError

    def _inner(self, ref: Reference, state: VehicleState, dt_s: float, t_s: float) -> ControlOutput:
        raise NotImplementedError

    def _attitude_setpoint(self, ref: Reference) -> AttitudeSetpoint:
        """What the last `_outer` tick handed the inner loop."""
        raise NotImplementedError

    def _set_attitude_target(
        self, thrust_n: float, euler_rad: Vec3, euler_rate_rad_s: Vec3 | None, dt_s: float
    ) -> None:
        """Put an outside setpoint where `_outer` would have put its own (thrust, phi_d,
        theta_d; psi_d comes to `_inner` in its reference). euler_rate_rad_s: the desired Euler
        rates when flying body rates, else None (the law derives them as after `_outer`)."""
        raise NotImplementedError
