"""The compiled flight: `flightcore.loop.simulate`'s lockstep loop in one compiled call.

When the configuration is one it supports (`prepare`: a cascade that
`flightcore.control.compiled.supports`, a trajectory of `flightcore.trajectory` that
`compiled_trajectory` describes, a plant whose `supports_compiled_flight()` says so: the
thesis or rigid-body plant itself without a disturbance, no per-tick callback) `simulate`
hands the plant a `CompiledFlight`: the controller's arrays, the trajectory's arrays and
preallocated log arrays. The plant's `fly_compiled` runs its own loop
kernel (sitl.plant.flight), which per tick does what the per-tick path does: sample the
reference (`trajectory_sample`), run the controller (`controller_tick`), log the row, step the plant
(its RK4 kernel) — calling the same kernels the classes call, so the two paths give the same
numbers (tests/speed/test_reference_logs.py flies both against the pre-kernel logs).

Anything else (another controller, estimator or trajectory, a disturbance, on_tick) flies the
per-tick path; so does a flight in which a controller tick would hold and flag its output (a
fault): the loop kernel stops there and `simulate` flies the whole flight again per tick.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

import numpy as np

from flightcore.control import compiled as cc
from flightcore.jit import JIT_ENABLED
from flightcore.trajectory import CompiledTrajectory, compiled_trajectory
from flightcore.types import VehicleState

# log_state columns: position 3, velocity 3, Euler 3, Euler rates 3, rotor speeds 4
STATE_COLS = 16
# log_ref columns: reference position 3, velocity 3, yaw
REF_COLS = 7
ENGINES = ("auto", "compiled", "python")


def engine_from_env() -> str:
    """FLIGHTCORE_ENGINE (auto | compiled | python; default auto): which loop `simulate` flies.
    auto: compiled when numba compiles and the configuration is supported; compiled: also
    when numba is off (the loop kernel then runs as plain Python: slow, for checking it)."""
    engine = os.environ.get("FLIGHTCORE_ENGINE", "auto") or "auto"
    if engine not in ENGINES:
        raise ValueError(f"FLIGHTCORE_ENGINE: expected one of {', '.join(ENGINES)}, got {engine!r}")
    return engine


@dataclass
class CompiledFlight:
    """Everything a plant's `fly_compiled` needs: n ticks of dt, the controller's arrays, the
    trajectory's, and the log arrays it fills (`log_idx[k]`: the row of `log_out` that was the
    controller's output at tick k)."""

    n: int
    dt_s: float
    controller: cc.CascadeArrays
    trajectory: CompiledTrajectory
    log_state: np.ndarray
    log_ref: np.ndarray
    log_out: np.ndarray
    log_idx: np.ndarray
    n_out: int = 0  # rows of log_out written

    def kernel_args(self) -> tuple[Any, ...]:
        """The arguments after the plant's own, in the loop kernels' order."""
        return (
            self.n,
            self.dt_s,
            *self.trajectory,
            *self.controller.args(),
            self.log_state,
            self.log_ref,
            self.log_out,
            self.log_idx,
        )


def prepare(
    plant: Any,
    controller: Any,
    trajectory: Any,
    n: int,
    dt_s: float,
    state0: VehicleState,
    engine: str,
    per_tick_callbacks: bool,
) -> CompiledFlight | None:
    """A CompiledFlight for this configuration, or None (the per-tick path flies it). Resets
    the controller from state0 as the flight stack does on the first tick (take-off)."""
    if engine == "python" or per_tick_callbacks or (engine == "auto" and not JIT_ENABLED):
        return None
    supported = getattr(plant, "supports_compiled_flight", None)
    if supported is None or not supported():
        return None
    if not cc.supports(controller):
        return None
    traj = compiled_trajectory(trajectory)
    if traj is None:
        return None
    # FlightStack's first tick: reset from the state at lift-off, told it is in the air
    controller.reset(state0)
    controller.set_landed(False)
    arrays = cc.pack(controller)
    return CompiledFlight(
        n,
        dt_s,
        arrays,
        traj,
        np.empty((n, STATE_COLS)),
        np.empty((n, REF_COLS)),
        np.empty((n, arrays.out.shape[0])),
        np.empty(n, dtype=np.int64),
    )


def finish(flight: CompiledFlight, controller: Any) -> None:
    """After a complete flight: the controller's state back into the object (`unpack`)."""
    cc.unpack(controller, flight.controller, float(flight.controller.cs[cc.S_LAST_INNER]))


def log_columns(flight: CompiledFlight) -> dict[str, Any]:
    """The SimLog arrays of the flight (SimLog's field names)."""
    n, dt = flight.n, flight.dt_s
    st, rf = flight.log_state, flight.log_ref
    outs = flight.log_out[: flight.n_out][flight.log_idx]
    ref_euler = outs[:, cc.O_DES : cc.O_DES + 3].copy()
    ref_euler[:, 2] = rf[:, 6]  # psi_ref: the reference's, every tick (SimLog docstring)
    ng = flight.controller.n_gains
    return {
        "t": np.arange(n, dtype=np.float64) * dt,  # t = k / rate: the per-tick loop's k * dt
        "position": st[:, 0:3],
        "velocity": st[:, 3:6],
        "euler": st[:, 6:9],
        "euler_rate": st[:, 9:12],
        "ref_position": rf[:, 0:3],
        "ref_velocity": rf[:, 3:6],
        "ref_euler": ref_euler,
        "u": outs[:, cc.O_U : cc.O_U + 4],
        "omega_cmd": outs[:, cc.O_W : cc.O_W + 4],
        "omega": st[:, 12:16],
        "virtual": outs[:, cc.O_VIRT : cc.O_VIRT + 3],
        "gains": outs[:, cc.O_GAINS : cc.O_GAINS + ng],
        "sliding": outs[:, cc.O_SLIDE : cc.O_SLIDE + 6],
        "mass_kg": outs[:, cc.O_MASS],
    }
