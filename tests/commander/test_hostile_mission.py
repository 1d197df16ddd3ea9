"""Issue 16 findings 4-7: hostile but well-formed missions and takeoff commands."""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import common as mavlink

from flightcore.api.vehicle import FlightMode, MissionItem
from flightcore.commander import Commander
from flightcore.params import VehicleParams
from flightcore.types import VehicleState

from .commander_loop import HOME, airborne

MIS = mavlink.MAV_FRAME_MISSION
REL = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT


def do(seq, cmd, p1=0.0, p2=0.0):
    return MissionItem(seq, MIS, cmd, int(seq == 0), 1, p1, p2, 0.0, 0.0, 0, 0, 0.0)


def _texts(events):
    return [e.data["text"] for e in events if e.kind == "statustext"]


def _run_mission(items, ticks=200, dt=0.01):
    c = Commander(VehicleParams(), *HOME)
    c.update(0.0, VehicleState.at_rest(t_s=0.0))
    assert c.check_mission(items).result == mavlink.MAV_MISSION_ACCEPTED
    c.set_mission(items)
    assert c.start_mission().result == 0
    events = []
    for k in range(1, ticks):
        c.update(k * dt, VehicleState.at_rest(t_s=k * dt))
        events += c.drain_events()
    return c, events


def test_f04_do_jump_loop_without_a_waypoint_gives_up_and_holds():
    """Finding 4: three items (two DO items and a DO_JUMP back, 1000 repeats) with no navigation
    item inside the loop. PX4 (`src/modules/navigator/mission.cpp` read_mission_item: at most 10
    jumps while looking for the next item) says "DO JUMP is cycling, giving up" and does not
    execute the mission; here the vehicle holds (AUTO.LOITER) after a bounded number of items."""
    items = [do(0, 178, 1, 5.0), do(1, 178, 1, 6.0), do(2, 177, 0, 1000)]
    c, events = _run_mission(items)
    reached = [e for e in events if e.kind == "mission_item_reached"]
    assert len(reached) <= 3 * 11
    assert any("DO JUMP is cycling, giving up" in t for t in _texts(events))
    assert c.mode is FlightMode.AUTO_LOITER


_CYCLES = {
    "two_jumps_only": [do(0, 177, 1, 1000), do(1, 177, 0, 1000)],
    "nested_jumps": [do(0, 178, 1, 5.0), do(1, 177, 0, 1000), do(2, 177, 0, 1000)],
    "camera_loop": [do(0, 206, 5.0), do(1, 206, 0.0), do(2, 177, 0, 65535)],
    "jump_over_the_end_back": [
        do(0, 178, 1, 5.0),
        do(1, 177, 3, 500),
        do(2, 178, 1, 4.0),
        do(3, 177, 0, 500),
    ],
}


@pytest.mark.parametrize("name", sorted(_CYCLES))
def test_hostile_do_jump_cycles_are_abandoned(name):
    """Rest of the class (same PX4 source as finding 4): any loop with no navigation item inside."""
    c, events = _run_mission(_CYCLES[name])
    assert sum(e.kind == "mission_item_reached" for e in events) <= 4 * 11
    assert any("DO JUMP is cycling" in t for t in _texts(events)) and c.mode is FlightMode.AUTO_LOITER


def test_do_jump_around_a_navigation_item_still_repeats_exactly():
    """A loop with a navigation item inside (NAV_DELAY 0 s) is not a cycle: DO_JUMP's p2 repeats."""
    items = [do(0, mavlink.MAV_CMD_NAV_DELAY, 0.0), do(1, 177, 0, 20)]
    c, events = _run_mission(items, ticks=150)
    reached = [e.data["seq"] for e in events if e.kind == "mission_item_reached"]
    assert reached.count(0) == 21 and reached.count(1) == 21
    assert not any("cycling" in t for t in _texts(events))


@pytest.mark.parametrize("rel_alt_m", [2.0, 0.0, 4.9])
def test_f07_in_air_takeoff_below_current_height_completes_to_hold(rel_alt_m):
    """Finding 7: NAV_TAKEOFF in the air to below the current height. PX4
    (`src/modules/navigator/takeoff.cpp set_takeoff_position`: "Already higher than takeoff
    altitude") does not go down: it takes the current altitude as the target, so the takeoff
    completes at once and the vehicle holds (AUTO.LOITER), never AUTO.TAKEOFF forever."""
    cl = airborne(5.0)
    z0 = cl.plant.state.position_m[2]
    assert cl.cmd.takeoff(altitude_amsl_m=cl.cmd.frame.home_alt_m + rel_alt_m).result == 0
    assert cl.run_until(lambda: cl.cmd.mode is FlightMode.AUTO_LOITER, 5.0), cl.cmd.mode
    assert any("Already higher than takeoff altitude" in t for t in cl.texts())
    assert abs(cl.plant.state.position_m[2] - z0) < 0.5  # it did not descend
