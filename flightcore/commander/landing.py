"""Landed-state detection, reported as MAV_LANDED_STATE (EXTENDED_SYS_STATE.landed_state).

PX4's multicopter land detector declares "landed" after low vertical and horizontal speed near the
ground has persisted for LNDMC_TRIG_TIME (1 s) while descending; takeoff is detected when the
vehicle leaves the ground. Our vehicle knows its height above the home ground from the estimate
and what the commander is asking for (`Intent`); touchdown is declared (after `trigger_time_s`
of the same evidence) when, while landing or idling, the vehicle is still (vertical and
horizontal speed small) and either

* near the ground by the estimate (height below `ground_height_m`), or
* on low thrust (PX4's ground contact: collective thrust below `low_thrust_ratio` of hover,
  `LNDMC_LOW_T_THR`), which does not trust the estimated height: an estimate that sank below
  the ground still lands;

and, as a last resort that trusts neither the speed estimate nor the controller, while landing
the descent reference has sat at its floor (`LAND_OVERSHOOT_M` below the estimated ground) for
`floor_timeout_s` with the estimate below `in_air_height_m` (a bad controller bouncing on the
ground under a diverging estimate; PX4 has no analogue, ours). Once ON_GROUND the commander
stops giving a reference, so the motors idle and nothing pushes the vehicle back up until a new
takeoff.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

# MAV_LANDED_STATE (MAVLink common)
LANDED_UNDEFINED = 0
LANDED_ON_GROUND = 1
LANDED_IN_AIR = 2
LANDED_TAKEOFF = 3
LANDED_LANDING = 4


class Intent(enum.Enum):
    """What the commander's current reference does, as the land detector needs to know it."""

    IDLE = "idle"  # disarmed or idling on the ground
    TAKEOFF = "takeoff"
    FLY = "fly"
    LAND = "land"


@dataclass(frozen=True, slots=True)
class LandDetectorConfig:
    ground_height_m: float = 0.3  # below this the vehicle may be on the ground
    leave_ground_height_m: float = 0.5  # above this it has left the ground
    in_air_height_m: float = 1.0  # takeoff counts as complete above this (or when told)
    max_vz_m_s: float = 0.3  # LNDMC_Z_VEL_MAX (PX4 0.5; tighter because we also need height)
    max_vxy_m_s: float = 0.5  # LNDMC_XY_VEL_MAX (PX4 1.5)
    trigger_time_s: float = 1.0  # LNDMC_TRIG_TIME
    low_thrust_ratio: float = 0.3  # LNDMC_LOW_T_THR: "low thrust" below this fraction of hover
    floor_timeout_s: float = 3.0  # landing reference at its floor this long -> on the ground


class LandDetector:
    def __init__(self, config: LandDetectorConfig = LandDetectorConfig()) -> None:
        self.config = config
        self._state = LANDED_ON_GROUND
        self._maybe_landed_since: float | None = None
        self._floor_since: float | None = None

    @property
    def state(self) -> int:
        return self._state

    @property
    def landed(self) -> bool:
        return self._state == LANDED_ON_GROUND

    def reset(self) -> None:
        self._state = LANDED_ON_GROUND
        self._maybe_landed_since = None
        self._floor_since = None

    def update(
        self,
        t_s: float,
        armed: bool,
        height_m: float,
        vz_m_s: float,
        vxy_m_s: float,
        intent: Intent,
        thrust_ratio: float = 1.0,
        ref_at_floor: bool = False,
        ref_height_m: float = math.inf,
    ) -> int:
        """thrust_ratio: collective thrust / hover thrust (sum w_i^2 / 4 w_hover^2, eq. 3.5);
        ref_at_floor: the landing reference has reached its lowest allowed height;
        ref_height_m: the height the current reference asks for (inf: unknown / not given)."""
        c = self.config
        if not armed:
            self.reset()
            return self._state
        if self._state == LANDED_ON_GROUND:
            # Only a reference can lift the vehicle: with the motors idling (intent IDLE) an
            # estimate that drifts upwards is not a takeoff (the vehicle stays landed, idle).
            if intent in (Intent.TAKEOFF, Intent.FLY) and (
                height_m > c.leave_ground_height_m or (height_m > 0.1 and vz_m_s > 0.2)
            ):
                self._state = LANDED_TAKEOFF
            return self._state
        if self._state == LANDED_TAKEOFF:
            if intent is Intent.LAND:
                self._state = LANDED_LANDING
            elif height_m > c.in_air_height_m and intent is not Intent.TAKEOFF:
                self._state = LANDED_IN_AIR
        elif self._state == LANDED_IN_AIR and intent is Intent.LAND:
            self._state = LANDED_LANDING
        elif self._state == LANDED_LANDING and intent is not Intent.LAND:
            self._state = LANDED_IN_AIR
        # Touchdown: near the ground and still, for trigger_time_s, while landing (or descending
        # onto the ground in any mode, which is how a crash-landing also ends up ON_GROUND).
        still = abs(vz_m_s) < c.max_vz_m_s and vxy_m_s < c.max_vxy_m_s
        low_thrust = thrust_ratio < c.low_thrust_ratio  # NaN compares False: not low
        if (
            (height_m < c.ground_height_m or low_thrust)
            and still
            and (intent in (Intent.LAND, Intent.IDLE) or self._asked_to_ground(intent, ref_height_m))
        ):
            if self._maybe_landed_since is None:
                self._maybe_landed_since = t_s
            elif t_s - self._maybe_landed_since >= c.trigger_time_s:
                self._touchdown()
                return self._state
        else:
            self._maybe_landed_since = None
        if intent is Intent.LAND and ref_at_floor:
            if self._floor_since is None:
                self._floor_since = t_s
            elif t_s - self._floor_since >= c.floor_timeout_s and height_m < c.in_air_height_m:
                self._touchdown()
        else:
            self._floor_since = None
        return self._state

    def _asked_to_ground(self, intent: Intent, ref_height_m: float) -> bool:
        """PX4's land detector runs in every mode (`MulticopterLandDetector.cpp`): a FLY reference
        (Hold, reposition, offboard) that puts the vehicle on the ground (at or below
        `ground_height_m`, like PX4's "commanded descent that does not move") lands it too.
        A hover above `ground_height_m` never does."""
        return intent is Intent.FLY and ref_height_m < self.config.ground_height_m

    def _touchdown(self) -> None:
        self._state = LANDED_ON_GROUND
        self._maybe_landed_since = None
        self._floor_since = None
