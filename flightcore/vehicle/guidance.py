"""Where the flight stack's reference comes from: the commander (modes, missions, offboard), a
fixed trajectory flown from t = 0 (the lockstep studies of Chapter 6), or none at all (a stack
that only estimates: replays of a prescribed flight through the sensors and the EKF).

A `Guidance` is advanced once per guidance tick with the estimate; it returns the reference to
track, or None when the motors must stop (disarmed) or idle (armed on the ground), and reports
whether the vehicle is armed and the land detector's state (MAV_LANDED_STATE numbers,
flightcore.commander.landing). `flightcore.commander.Commander` is one.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from flightcore.commander.landing import LANDED_IN_AIR, LANDED_UNDEFINED
from flightcore.estimation.samples import GpsSample
from flightcore.ports import Trajectory
from flightcore.types import Reference, Vec4, VehicleState


@runtime_checkable
class Guidance(Protocol):
    """The reference source of a `FlightStack`."""

    @property
    def armed(self) -> bool: ...

    @property
    def landed_state(self) -> int: ...

    def update(
        self,
        t_s: float,
        estimate: VehicleState,
        rotor_speed_rad_s: Vec4 | None = None,
        *,
        gps: GpsSample | None = None,
        estimator_healthy: bool = True,
    ) -> Reference | None: ...


class TrajectoryGuidance:
    """A trajectory from t = 0: armed and in the air throughout (a lockstep run starts in flight,
    at rest on the reference's start point; `flightcore.loop.simulate`)."""

    armed = True
    landed_state = LANDED_IN_AIR

    def __init__(self, trajectory: Trajectory) -> None:
        self.trajectory = trajectory
        self._sample = trajectory.sample

    def update(
        self,
        t_s: float,
        estimate: VehicleState,
        rotor_speed_rad_s: Vec4 | None = None,
        *,
        gps: GpsSample | None = None,
        estimator_healthy: bool = True,
    ) -> Reference:
        return self._sample(t_s)


class NoGuidance:
    """Never armed, never a reference, landed state unknown: the stack only estimates (a
    prescribed flight replayed through the sensors, tools.reports.estimator_report). Unknown, not
    ON_GROUND, so the estimator is never told the vehicle stands on the ground."""

    armed = False
    landed_state = LANDED_UNDEFINED

    def update(
        self,
        t_s: float,
        estimate: VehicleState,
        rotor_speed_rad_s: Vec4 | None = None,
        *,
        gps: GpsSample | None = None,
        estimator_healthy: bool = True,
    ) -> None:
        return None
