"""PX4-like vehicle logic without I/O: modes, arming, landing, battery, failsafes, missions.

`Commander` (commander.py) implements `flightcore.api.vehicle.VehicleBackend` and produces,
once per tick, the reference the flight core tracks. One module per concept:
modes, arming, landing, battery, failsafe, mission, camera, navigator (references), geo
(WGS-84 <-> local ENU), frames (ENU/FLU <-> NED/FRD), params (PX4-named parameters).
"""

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from flightcore.commander.commander import Commander

__all__ = ["Commander"]


def __getattr__(name: str) -> object:
    # Loaded on first use: the flight stack reads the landed-state numbers (commander.landing)
    # without paying for the whole commander (lockstep studies have none).
    if name == "Commander":
        from flightcore.commander.commander import Commander

        return Commander
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
