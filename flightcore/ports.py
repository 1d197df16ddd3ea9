"""The ports the flight core runs against. Anything with these methods plugs in.

A `Plant` is the vehicle as the control loop sees it: the built-in SITL plants (sitl.plant) or a
MAVLink endpoint. It takes rotor-speed commands and returns the state after `dt_s`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Protocol, runtime_checkable

from flightcore.params import VehicleParams
from flightcore.types import Reference, Vec4, VehicleState, Wrench

if TYPE_CHECKING:
    from importlib.metadata import EntryPoint

# Disturbance schedule: time (s) -> external wrench. Pure, so lockstep runs are deterministic.
Disturbance = Callable[[float], Wrench]


@runtime_checkable
class Plant(Protocol):
    """Simulated or real vehicle: state out, rotor-speed commands in."""

    params: VehicleParams  # the TRUE parameters (may differ from the controller's nominal ones)

    def reset(self, state: VehicleState) -> None: ...

    def step(self, rotor_cmd_rad_s: Vec4, dt_s: float) -> VehicleState:
        """Hold the command for dt_s, integrate, and return the new state."""
        ...

    @property
    def state(self) -> VehicleState: ...


@runtime_checkable
class Trajectory(Protocol):
    """A time-parameterised reference: flat outputs and their derivatives."""

    @property
    def duration_s(self) -> float: ...

    def sample(self, t_s: float) -> Reference: ...


def registered(group: str) -> dict[str, EntryPoint]:
    """The entry points of `group`, by name: how flightcore finds what lives in the packages that
    depend on it (plants, winds, its MAVLink edges) without importing them."""
    from importlib.metadata import entry_points

    return {ep.name: ep for ep in entry_points(group=group)}


def load_plant_class(name: str) -> type:
    """Find a plant registered under entry-point group `wheatcopter.plants` (e.g. thesis, full)."""
    found = registered("wheatcopter.plants")
    if name not in found:
        raise ValueError(f"unknown plant {name!r}; registered plants: {', '.join(sorted(found)) or 'none'}")
    cls: type = found[name].load()
    return cls
