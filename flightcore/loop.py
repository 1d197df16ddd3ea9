"""Deterministic lockstep closed loop: trajectory -> flight stack -> plant, one fixed tick at a time.

`simulate` drives anything that implements `flightcore.ports.Plant` (the SITL plants, or later a
MAVLink-backed vehicle) with a `flightcore.vehicle.FlightStack` built from anything that
implements `flightcore.control.base.Controller`, flying the true state (`TruthEstimator`) along
the trajectory (`TrajectoryGuidance`). The
plant ticks at `plant_rate_hz` (>= 1 kHz); the controller keeps its own outer/inner schedule and
holds its output between its ticks. Tick k is at t = k / plant_rate_hz (an integer count, never an
accumulated float), so two runs with the same inputs give bit-identical logs.

Per tick, in this order: sample the reference at t, the controller computes from the state at t,
the log records (t, state, reference, output), the plant integrates from t to t + dt.

Two paths fly this loop. The compiled flight (flightcore.compiled_flight): when numba compiles
and the configuration is one it supports (the SMC, STSMC, fuzzy-STSMC and PID cascades, the thesis
and rigid-body plants without a disturbance schedule, the trajectories of flightcore.trajectory,
the true state, no on_tick callback) the whole loop runs in one compiled call, calling the same
kernels as the per-tick path, and writes the log into preallocated arrays. Anything else flies
the per-tick path below: FlightStack (TruthEstimator, TrajectoryGuidance) and plant.step each
tick. Logging there appends references to the tuples the state and the output already hold (no
copies, no numpy in the tick) and converts to arrays once at the end.
"""

from __future__ import annotations

import gc
import math
import sys
import time
from array import array
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from itertools import chain
from pathlib import Path
from typing import Any, TextIO, TypeVar

import numpy as np

from flightcore.compiled_flight import ENGINES, engine_from_env, finish, log_columns, prepare
from flightcore.control.base import Controller, ControlOutput, check_rate_hz
from flightcore.ports import Disturbance, Plant, Trajectory
from flightcore.types import Reference, VehicleState
from flightcore.vehicle import FlightStack, TrajectoryGuidance, TruthEstimator

CSV_BASE_COLUMNS: tuple[str, ...] = (
    "t",
    "x",
    "y",
    "z",
    "phi",
    "theta",
    "psi",
    "x_ref",
    "y_ref",
    "z_ref",
    "phi_ref",
    "theta_ref",
    "psi_ref",
    "u1",
    "u2",
    "u3",
    "u4",
    "omega1",
    "omega2",
    "omega3",
    "omega4",
)
SLIDING_COLUMNS: tuple[str, ...] = ("s_x", "s_y", "s_z", "s_phi", "s_theta", "s_psi")
MASS_COLUMN = "mass_kg"  # the mass the position loop used (estimated in flight, or nominal)


@dataclass
class SimLog:
    """Every signal of one closed-loop run, one row per plant tick (SI units, ENU, ZYX Euler).

    position/velocity/euler/euler_rate: the plant's state at t; ref_position/ref_velocity: the
    trajectory's; ref_euler: (phi_d, theta_d) the controller handed its inner loop (they exist
    only as its outputs, held between its ticks) and psi_ref = the trajectory's yaw_rad sampled
    every tick (the controller's held psi_d would lag the reference by up to one inner period
    and add that lag to every controller's psi ITAE);
    u: U1..U4 demanded; omega_cmd: rotor commands; omega: the rotor speeds the plant had;
    virtual: Ux, Uy, Uz; gains: one column per `gain_names`; sliding: one per axis;
    mass_kg: the mass the position loop used (the in-flight estimate, or the nominal mass;
    empty for a log written before it was recorded).
    """

    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    euler: np.ndarray
    euler_rate: np.ndarray
    ref_position: np.ndarray
    ref_velocity: np.ndarray
    ref_euler: np.ndarray
    u: np.ndarray
    omega_cmd: np.ndarray
    omega: np.ndarray
    virtual: np.ndarray
    gains: np.ndarray
    gain_names: tuple[str, ...]
    sliding: np.ndarray
    controller: str = ""
    plant: str = ""
    fault_ticks: int = 0
    first_fault: str | None = None
    wall_time_s: float = 0.0
    meta: dict[str, Any] = field(default_factory=dict)
    mass_kg: np.ndarray = field(default_factory=lambda: np.empty(0))

    @property
    def sim_time_s(self) -> float:
        if len(self.t) == 0:
            return 0.0
        return float(self.t[-1] - self.t[0] + (self.t[1] - self.t[0] if len(self.t) > 1 else 0.0))

    @property
    def state6(self) -> np.ndarray:
        """(N, 6): x, y, z, phi, theta, psi."""
        return np.hstack([self.position, self.euler])

    @property
    def ref6(self) -> np.ndarray:
        """(N, 6): x_ref, y_ref, z_ref, phi_ref, theta_ref, psi_ref."""
        return np.hstack([self.ref_position, self.ref_euler])

    @property
    def columns(self) -> tuple[str, ...]:
        mass = (MASS_COLUMN,) if len(self.mass_kg) == len(self.t) else ()
        return CSV_BASE_COLUMNS + self.gain_names + SLIDING_COLUMNS + mass

    def table(self) -> np.ndarray:
        """All CSV columns as one (N, C) array, in `columns` order."""
        cols = [
            self.t[:, None],
            self.position,
            self.euler,
            self.ref_position,
            self.ref_euler,
            self.u,
            self.omega_cmd,
            self.gains,
            self.sliding,
        ]
        if len(self.mass_kg) == len(self.t):
            cols.append(self.mass_kg[:, None])
        return np.hstack(cols)

    def to_csv(self, path: str | Path) -> Path:
        """Write every tick with a header naming the columns (see `columns`).

        phi_ref, theta_ref are the controller's desired angles (held between its inner ticks);
        psi_ref is the trajectory's yaw at that tick (see the class docstring).
        """
        from flightcore.log_stream import CsvLogStream

        with CsvLogStream(path) as stream:
            stream.write(self)
        return stream.path


# SimLog's per-tick arrays (one row per plant tick), in field order: what a slice, a saved log
# or a comparison of two logs goes through.
SIMLOG_ARRAYS: tuple[str, ...] = (
    "t",
    "position",
    "velocity",
    "euler",
    "euler_rate",
    "ref_position",
    "ref_velocity",
    "ref_euler",
    "u",
    "omega_cmd",
    "omega",
    "virtual",
    "gains",
    "sliding",
    "mass_kg",
)


class _Progress:
    """A one-line progress report on stderr, rewritten in place at most every 0.5 s."""

    def __init__(self, total_s: float, stream: TextIO, label: str) -> None:
        self.total_s = total_s
        self.stream = stream
        self.label = label
        self.t0 = time.perf_counter()
        self.last = 0.0

    def update(self, t_s: float, force: bool = False) -> None:
        now = time.perf_counter()
        if not force and now - self.last < 0.5:
            return
        self.last = now
        wall = now - self.t0
        rate = t_s / wall if wall > 0 else 0.0
        pct = 100.0 * t_s / self.total_s if self.total_s > 0 else 100.0
        self.stream.write(
            f"\r{self.label}: {t_s:7.1f}/{self.total_s:.1f} s simulated "
            f"({pct:5.1f} %), {rate:5.1f}x real time"
        )
        self.stream.flush()

    def done(self, t_s: float) -> None:
        self.update(t_s, force=True)
        self.stream.write("\n")
        self.stream.flush()


def check_loop_rates(
    controller: Controller,
    plant_rate_hz: float,
    inner_rate_hz: float | None = None,
    outer_rate_hz: float | None = None,
) -> float:
    """Set the controller's loop rates (if given) and check they fit the plant rate; the plant
    rate in Hz. Raises ValueError naming the rates (a controller cannot tick faster than the plant)."""
    rate = check_rate_hz("plant_rate_hz", plant_rate_hz)
    if inner_rate_hz is not None or outer_rate_hz is not None:
        controller.set_rates(outer_rate_hz=outer_rate_hz, inner_rate_hz=inner_rate_hz)
    if max(controller.inner_rate_hz, controller.outer_rate_hz) > rate + 1e-9:
        raise ValueError(
            f"controller rates ({controller.outer_rate_hz:g} Hz outer, "
            f"{controller.inner_rate_hz:g} Hz inner) exceed the plant rate "
            f"{rate:g} Hz"
        )
    return rate


_T = TypeVar("_T")


def _buf(values: array[float], width: int) -> np.ndarray:
    """(N, width) view of a flat float buffer (no copy; numpy keeps the buffer alive)."""
    return np.frombuffer(values, dtype=float).reshape(-1, width)


def _arr(rows: Sequence[Sequence[float]], width: int) -> np.ndarray:
    """(len(rows), width) float array from a list of equal-length tuples (fast path)."""
    n = len(rows)
    if n == 0 or width == 0:
        return np.zeros((n, width))
    return np.fromiter(chain.from_iterable(rows), dtype=float, count=n * width).reshape(n, width)


_NOTHING = object()


def _dedupe(items: list[_T]) -> tuple[list[_T], np.ndarray]:
    """(distinct consecutive objects, index of each item's object): identity, not equality."""
    uniq: list[_T] = []
    idx: list[int] = []
    last: object = _NOTHING  # not None: None is an item too (a tick without a controller output)
    j = -1
    push_u, push_i = uniq.append, idx.append
    for it in items:
        if it is not last:
            push_u(it)
            last = it
            j += 1
        push_i(j)
    return uniq, np.array(idx, dtype=np.intp)


def _gains_array(rows: list[tuple[float, ...]], width: int) -> np.ndarray:
    """Like _arr, converting each distinct gains tuple once (fixed gains: one row)."""
    uniq, idx = _dedupe(rows)
    out: np.ndarray = _arr(uniq, width)[idx]
    return out


def initial_state_for(trajectory: Trajectory, plant: Plant) -> VehicleState:
    """At rest on the reference's start point and heading, rotors at the true hover speed."""
    ref = trajectory.sample(0.0)
    p = plant.params
    w = min(max(p.hover_omega_rad_s, p.omega_min_rad_s), p.omega_max_rad_s)
    return VehicleState.at_rest(ref.position_m, ref.yaw_rad, 0.0, (w, w, w, w))


def simulate(
    plant: Plant,
    controller: Controller,
    trajectory: Trajectory,
    duration_s: float | None = None,
    plant_rate_hz: float = 1000.0,
    inner_rate_hz: float | None = None,
    outer_rate_hz: float | None = None,
    disturbance: Disturbance | None = None,
    initial_state: VehicleState | None = None,
    progress: bool | None = None,
    progress_stream: TextIO | None = None,
    plant_name: str = "",
    on_tick: Callable[[float], None] | None = None,
    on_chunk: Callable[[SimLog], None] | None = None,
    chunk_s: float = 10.0,
    engine: str | None = None,
) -> SimLog:
    """Fly `trajectory` for `duration_s` (default: the trajectory's) and log every tick.

    inner/outer_rate_hz: override the controller's loop rates. disturbance: an external-wrench
    schedule given to the plant (plants that take one have a `disturbance` attribute).
    progress: None = a progress line on stderr only when stderr is a terminal.
    on_chunk: called with the log of each `chunk_s` of simulated time as soon as it is flown (and
    the rest at the end), so a long flight's CSV is written while it flies (on the compiled
    path: the same blocks, handed over once the flight is flown).
    engine: "auto" (default: FLIGHTCORE_ENGINE, else auto) flies the compiled flight
    (flightcore.compiled_flight) when numba compiles and the configuration is one it supports,
    else the per-tick path; "python" always the per-tick path; "compiled" the compiled flight
    whenever supported, even with numba off (its loop then runs as plain Python).
    """
    if duration_s is None:
        duration_s = trajectory.duration_s
    if (
        isinstance(duration_s, bool)
        or not isinstance(duration_s, (int, float))
        or not (math.isfinite(duration_s) and duration_s > 0.0)
    ):
        raise ValueError(f"duration_s: must be a positive number of seconds, got {duration_s!r}")
    rate = check_loop_rates(controller, plant_rate_hz, inner_rate_hz, outer_rate_hz)
    if disturbance is not None:
        if not hasattr(plant, "disturbance"):
            raise TypeError(f"{type(plant).__name__} takes no disturbance schedule")
        plant.disturbance = disturbance
    state0 = initial_state if initial_state is not None else initial_state_for(trajectory, plant)
    plant.reset(state0)
    stack = FlightStack(controller, TruthEstimator(), TrajectoryGuidance(trajectory))
    state = plant.state
    n = int(round(duration_s * rate))
    dt = 1.0 / rate
    if progress is None:
        stream = progress_stream or sys.stderr
        progress = bool(getattr(stream, "isatty", lambda: False)())
    bar = (
        _Progress(n * dt, progress_stream or sys.stderr, f"{getattr(controller, 'name', 'controller')}")
        if progress
        else None
    )
    engine = engine_from_env() if engine is None else engine
    if engine not in ENGINES:
        raise ValueError(f"engine: expected one of {', '.join(ENGINES)}, got {engine!r}")
    flight = prepare(plant, controller, trajectory, n, dt, state, engine, on_tick is not None)
    if flight is not None:
        wall0 = time.perf_counter()
        if plant.fly_compiled(flight):  # type: ignore[attr-defined]
            wall = time.perf_counter() - wall0
            finish(flight, controller)
            log = SimLog(
                **log_columns(flight),
                gain_names=tuple(controller.gain_names),
                controller=getattr(controller, "name", type(controller).__name__),
                plant=plant_name,
                wall_time_s=wall,
                meta=_loop_meta(controller, rate, n * dt),
            )
            if on_chunk is not None:
                chunk_ticks = max(1, int(round(chunk_s * rate)))
                for start in range(0, n, chunk_ticks):
                    end = min(n, start + chunk_ticks)
                    on_chunk(_slice(log, start, end, _loop_meta(controller, rate, (end - start) / rate)))
            if bar is not None:
                bar.done(n * dt)
            return log
        # a controller tick faulted: fly it again per tick, from the start (that path holds,
        # flags and counts faults)
        plant.reset(state0)
        state = plant.state

    # One row per tick into the flight recorder (flat float buffers; outputs kept by reference).
    rec = FlightRecorder()
    record = rec.append
    fly, step = stack.step, plant.step
    report_every = max(1, int(rate))  # check the progress clock once per simulated second
    chunk_ticks = max(1, int(round(chunk_s * rate)))
    emitted = 0
    # The tick allocates only acyclic objects (tuples, frozen records): the cyclic garbage
    # collector has nothing to find, but its passes over the growing log cost ~20 % of a run.
    gc_was_enabled = gc.isenabled()
    gc.disable()
    try:
        wall0 = time.perf_counter()
        for k in range(n):
            t = k * dt
            cmd = fly(t, None, state)
            record(t, state, stack.reference, stack.output)
            state = step(cmd, dt)
            if bar is not None and k % report_every == 0:
                bar.update(t)
            if on_chunk is not None and (k + 1) % chunk_ticks == 0:
                on_chunk(
                    rec.log(controller, start=emitted, end=k + 1, plant_name=plant_name, plant_rate_hz=rate)
                )
                emitted = k + 1
            if on_tick is not None:
                on_tick(t)
        if on_chunk is not None and emitted < n:
            on_chunk(rec.log(controller, start=emitted, end=n, plant_name=plant_name, plant_rate_hz=rate))
        wall = time.perf_counter() - wall0
        if bar is not None:
            bar.done(n * dt)
        return rec.log(
            controller,
            plant_name=plant_name,
            plant_rate_hz=rate,
            fault_ticks=stack.fault_ticks,
            first_fault=stack.first_fault,
            wall_time_s=wall,
            share=True,
            meta=_loop_meta(controller, rate, n * dt),
        )
    finally:
        # after the log owns only flat arrays (the outputs dropped), so re-enabling is cheap
        rec.clear_outputs()
        if gc_was_enabled:
            gc.enable()


_NAN3 = (math.nan,) * 3


def _slice(log: SimLog, start: int, end: int, meta: dict[str, Any]) -> SimLog:
    """Rows start..end-1 of a log as a log of their own (copies)."""
    rows = {name: getattr(log, name)[start:end].copy() for name in SIMLOG_ARRAYS}
    return SimLog(**rows, gain_names=log.gain_names, controller=log.controller, plant=log.plant, meta=meta)


def _loop_meta(controller: Controller, plant_rate_hz: float, duration_s: float) -> dict[str, float]:
    return {
        "plant_rate_hz": plant_rate_hz,
        "inner_rate_hz": controller.inner_rate_hz,
        "outer_rate_hz": controller.outer_rate_hz,
        "duration_s": duration_s,
    }


class FlightRecorder:
    """The flight log's recorder, one row per tick: time, the true state, the reference (None: no
    reference, e.g. disarmed) and the controller output (None: the controller did not run). The
    one recorder behind `simulate` and `sitl run`'s flight log.

    `append` extends flat float buffers with the tuples the state and reference already hold (no
    per-float objects, no numpy in the tick) and keeps outputs by reference; `log` converts each
    distinct output object once (a controller returns the same one between its ticks)."""

    def __init__(self) -> None:
        self._t = array("d")
        self._pos, self._vel, self._eul, self._eul_rate = array("d"), array("d"), array("d"), array("d")
        self._rotor, self._rpos, self._rvel, self._ryaw = array("d"), array("d"), array("d"), array("d")
        self._outs: list[ControlOutput | None] = []

    def __len__(self) -> int:
        return len(self._t)

    def append(
        self, t_s: float, state: VehicleState, reference: Reference | None, output: ControlOutput | None
    ) -> None:
        self._t.append(t_s)
        self._pos.extend(state.position_m)
        self._vel.extend(state.velocity_m_s)
        self._eul.extend(state.euler_rad)
        self._eul_rate.extend(state.euler_rate_rad_s)
        self._rotor.extend(state.rotor_speed_rad_s)
        if reference is None:
            self._rpos.extend(_NAN3)
            self._rvel.extend(_NAN3)
            self._ryaw.append(math.nan)
        else:
            self._rpos.extend(reference.position_m)
            self._rvel.extend(reference.velocity_m_s)
            self._ryaw.append(reference.yaw_rad)
        self._outs.append(output)

    def clear_outputs(self) -> None:
        """Drop the kept output objects (after the last `log`): only flat buffers stay."""
        self._outs = []

    def log(
        self,
        controller: Controller,
        *,
        start: int = 0,
        end: int | None = None,
        plant_name: str = "",
        plant_rate_hz: float | None = None,
        fault_ticks: int = 0,
        first_fault: str | None = None,
        wall_time_s: float = 0.0,
        meta: dict[str, Any] | None = None,
        share: bool = False,
    ) -> SimLog:
        """Rows start..end-1 (default: all) as a SimLog; rows without an output are NaN in the
        output columns. meta: default the loop rates and the duration (plant_rate_hz given).
        share: the log's arrays view the recorder's buffers (no copy of a long flight; the
        recorder must take no more rows after that) instead of copying them."""
        end = len(self._t) if end is None else end
        whole = share and start == 0 and end == len(self._t)

        def rows(buf: array[float], width: int) -> np.ndarray:
            return _buf(buf if whole else buf[start * width : end * width], width)

        gain_names = tuple(controller.gain_names)
        width_g = len(gain_names)
        uniq, idx = _dedupe(self._outs[start:end])
        nan4, nan6, nang = (math.nan,) * 4, (math.nan,) * 6, (math.nan,) * width_g
        ref_euler = _arr([o.desired_euler_rad if o is not None else _NAN3 for o in uniq], 3)[idx]
        ref_euler[:, 2] = rows(self._ryaw, 1).reshape(-1)  # psi_ref: the reference's, every tick
        if meta is None:
            meta = (
                {}
                if plant_rate_hz is None
                else _loop_meta(controller, plant_rate_hz, (end - start) / plant_rate_hz)
            )
        return SimLog(
            t=rows(self._t, 1).reshape(-1),
            position=rows(self._pos, 3),
            velocity=rows(self._vel, 3),
            euler=rows(self._eul, 3),
            euler_rate=rows(self._eul_rate, 3),
            ref_position=rows(self._rpos, 3),
            ref_velocity=rows(self._rvel, 3),
            ref_euler=ref_euler,
            u=_arr([o.u if o is not None else nan4 for o in uniq], 4)[idx],
            omega_cmd=_arr([o.rotor_cmd_rad_s if o is not None else nan4 for o in uniq], 4)[idx],
            omega=rows(self._rotor, 4),
            virtual=_arr([o.virtual_n if o is not None else _NAN3 for o in uniq], 3)[idx],
            gains=_gains_array([o.gains if o is not None else nang for o in uniq], width_g)[idx],
            gain_names=gain_names,
            sliding=_arr([o.sliding if o is not None else nan6 for o in uniq], 6)[idx],
            mass_kg=np.array([o.mass_kg if o is not None else math.nan for o in uniq], dtype=float)[idx],
            controller=getattr(controller, "name", type(controller).__name__),
            plant=plant_name,
            fault_ticks=fault_ticks,
            first_fault=first_fault,
            wall_time_s=wall_time_s,
            meta=meta,
        )
