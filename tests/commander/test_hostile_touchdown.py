"""Issue 16 finding 3: touchdown outside LAND is detected, then auto-disarm.

Expected behaviour (PX4 `src/modules/land_detector/MulticopterLandDetector.cpp`
`_get_ground_contact_state`/`_get_maybe_landed_state`, which run whatever the flight mode):
ground contact = low throttle (or a commanded descent that does not move) with no vertical and no
horizontal movement; after LNDMC_TRIG_TIME the vehicle is landed, mc_pos_control idles the
motors, and the commander disarms after COM_DISARM_LAND (`commander_params.c`, default 2 s).
"""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as mavlink

from flightcore.api.vehicle import FlightMode, OffboardSetpoint
from flightcore.commander.landing import LANDED_ON_GROUND

from .commander_loop import ClosedLoop, airborne


def _airborne(alt_m: float = 3.0) -> ClosedLoop:
    return airborne(alt_m)


def _ground_contact_then_disarm(cl: ClosedLoop, limit_s: float) -> tuple[float, float]:
    """Run until disarmed; return (skid after first ground contact [m], time to disarm [s])."""
    t0 = cl.t
    touch_xy = None
    while cl.cmd.armed and cl.t - t0 < limit_s:
        cl.step()
        p = cl.plant.state.position_m
        if touch_xy is None and p[2] < 0.02:
            touch_xy = (p[0], p[1])
    p = cl.plant.state.position_m
    skid = math.hypot(p[0] - touch_xy[0], p[1] - touch_xy[1]) if touch_xy else math.inf
    return skid, cl.t - t0


def test_f03_reposition_to_ground_level_lands_and_disarms():
    """DO_REPOSITION to 0 m relative: the vehicle reaches the ground in Hold, the land detector
    declares ON_GROUND ("Landing detected"), and it disarms after COM_DISARM_LAND."""
    cl = _airborne()
    home = cl.cmd.frame
    assert cl.cmd.reposition(None, None, home.home_alt_m).result == 0
    skid, t = _ground_contact_then_disarm(cl, 20.0)
    assert not cl.cmd.armed, "still armed on the ground 20 s after a reposition to 0 m"
    assert any("Landing detected" in s for s in cl.texts())
    assert skid < 0.3
    assert t < 3.0 / 1.0 + 1.0 + cl.cmd.parameters["COM_DISARM_LAND"] + 3.0  # descent + trigger + delay


def test_f03_offboard_target_underground_lands_and_disarms():
    """An offboard position 50 m below the ground: clamped to the ground, touchdown detected in
    OFFBOARD, motors idle, auto-disarm."""
    cl = _airborne()

    def sp() -> OffboardSetpoint:
        return OffboardSetpoint(cl.t, 2552, mavlink.MAV_FRAME_LOCAL_NED, position_ned_m=(0.0, 0.0, 50.0))

    cl.cmd.offboard_setpoint(sp())
    assert cl.cmd.set_mode(FlightMode.OFFBOARD).result == 0
    t0 = cl.t
    while cl.cmd.armed and cl.t - t0 < 20.0:
        cl.cmd.offboard_setpoint(sp())  # streamed at 20 Hz, as MAVSDK does
        cl.run(0.05)
    assert not cl.cmd.armed and cl.cmd.landed_state == LANDED_ON_GROUND
    assert any("Landing detected" in s for s in cl.texts())


_LOCAL, _REL = mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT


@pytest.mark.parametrize(
    "how",
    [
        "reposition_0.1m",
        "offboard_pos_ground",
        "offboard_pos_10km_down",
        "offboard_vel_down",
        "offboard_global_rel_-50m",
    ],
)
def test_hostile_other_ways_onto_the_ground_all_land(how):
    """The rest of the class (same source): every non-LAND way of putting the vehicle on the
    ground ends ON_GROUND and disarmed."""
    cl = _airborne()
    f = cl.cmd.frame
    if how.startswith("reposition"):
        assert cl.cmd.reposition(None, None, f.home_alt_m + 0.1).result == 0
        sp = None
    else:
        sp = {
            "offboard_pos_ground": dict(type_mask=2552, frame=_LOCAL, position_ned_m=(0.0, 0.0, 0.0)),
            "offboard_pos_10km_down": dict(type_mask=2552, frame=_LOCAL, position_ned_m=(0.0, 0.0, 1e4)),
            "offboard_vel_down": dict(type_mask=2503, frame=_LOCAL, velocity_ned_m_s=(0.0, 0.0, 1.0)),
            "offboard_global_rel_-50m": dict(
                type_mask=2552, frame=_REL, lat_deg=f.home_lat_deg, lon_deg=f.home_lon_deg, alt_m=-50.0
            ),
        }[how]
        cl.cmd.offboard_setpoint(OffboardSetpoint(cl.t, **sp))
        assert cl.cmd.set_mode(FlightMode.OFFBOARD).result == 0
    t0 = cl.t
    while cl.cmd.armed and cl.t - t0 < 20.0:
        if sp is not None:
            cl.cmd.offboard_setpoint(OffboardSetpoint(cl.t, **sp))
        cl.run(0.05)
    assert not cl.cmd.armed and cl.cmd.landed_state == LANDED_ON_GROUND
